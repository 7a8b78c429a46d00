/* prm_control.h - adaptive robust synchronous controllers and a closed-loop simulation.
 *
 * Control law (docs/model.md section 6), evaluated once per period dt, for n = PRM_N_X task
 * coordinates and PRM_N_Q >= n actuators (sizes of prm_config.h; the comments give the
 * 2RPU-2SPR's 3, 4 and 36), with the synchronization coupling H = I - 1 1^T / n:
 *   e = X_d - X, eps = H e, e* = e + P eps + Q int(eps), edot* = edot + P epsdot + Q eps
 *   Xdot_r = Xdot_d + P epsdot + Q eps + Lambda e*,  Xddot_r = Xddot_d + P epsddot + Q epsdot
 *            + Lambda edot*,  S = Xdot_r - Xdot
 *   u = Y(X, Xdot, Xdot_r, Xddot_r) theta_hat + K S + u_aux,  tau_a = J0 (J0^T J0)^-1 u
 *   (or, with distribution = PRM_DISTRIBUTION_LIMITS, the efforts of prm_distribute.h:
 *   J0^T tau_a = u within the limits and preload of params.dist)
 * Adaptive law: theta_hat_dot = Gamma Y^T S - sigma (theta_hat - theta_hat0) (sigma = 0: the
 * paper's law). Discretisation: int(eps) and theta_hat advance by forward Euler after the
 * control is computed; epsddot uses the backward difference (Xdot_k - Xdot_{k-1}) / dt of
 * the measured velocity (zero at the first step), or is dropped (PRM_EPSDDOT_ZERO).
 * Robust terms, with |S| the Euclidean norm and s_min a guard at S = 0:
 *   PRM_SMC             u_aux = rho S / max(|S|, s_min)
 *   PRM_HIGH_GAIN       u_aux = rho^2 S / delta                      (delta > 0)
 *   PRM_HIGH_FREQUENCY  u_aux = rho^2 S / max(rho |S| + delta, rho s_min)
 * so that with delta = 0 AS-High-Frequency equals AS-SMC. With smc_norm =
 * PRM_SMC_NORM_COMPONENTWISE, AS-SMC takes the sign per component instead of S/|S|:
 *   u_aux,i = rho S_i / max(|S_i|, s_min)   (the other variants are unchanged).
 *
 * Errors (prm_status of prm.h; checked in the order of prm.h: NULL, DOMAIN, NONFINITE,
 * workspace, mathematics, NONFINITE_OUTPUT). Usable controller parameters: everything
 * finite, dt > 0, s_min > 0, rho >= 0, delta >= 0 (> 0 for PRM_HIGH_GAIN), Gamma >= 0,
 * 0 <= sigma <= 1 / dt, a known variant, epsddot mode, smc_norm and distribution (with
 * PRM_DISTRIBUTION_LIMITS, dist as prm_distribution_check accepts it); otherwise
 * PRM_ERR_NONFINITE or PRM_ERR_DOMAIN. With PRM_DISTRIBUTION_LIMITS, a period whose u no
 * efforts within the limits produce returns PRM_ERR_INFEASIBLE (prm_controller_step) or stops
 * the run with it (prm_simulate), after the check of cond(J0^T J0).
 */
#ifndef PRM_CONTROL_H
#define PRM_CONTROL_H

#include "prm.h"
#include "prm_distribute.h"

#ifdef __cplusplus
extern "C" {
#endif

enum { PRM_SMC = 0, PRM_HIGH_GAIN = 1, PRM_HIGH_FREQUENCY = 2 };
enum { PRM_EPSDDOT_BACKWARD = 0, PRM_EPSDDOT_ZERO = 1 };
enum { PRM_PARAMS_STANDARD = 0, PRM_PARAMS_BASE = 1 };
enum { PRM_SMC_NORM_EUCLIDEAN = 0, PRM_SMC_NORM_COMPONENTWISE = 1 };
enum { PRM_DISTURBANCE_TASK = 0, PRM_DISTURBANCE_JOINT = 1 };

typedef struct {
    prm_real P[PRM_N_X], Q[PRM_N_X], K[PRM_N_X], Lambda[PRM_N_X];  /* diagonal gains */
    prm_real rho, delta, s_min;
    prm_real Gamma[PRM_N_THETA];           /* diagonal adaptation gain */
    prm_real dt;                           /* control period (s) */
    int variant;                           /* PRM_SMC, PRM_HIGH_GAIN, PRM_HIGH_FREQUENCY */
    int epsddot;                           /* PRM_EPSDDOT_BACKWARD or PRM_EPSDDOT_ZERO */
    int parameters;                        /* PRM_PARAMS_STANDARD (theta, PRM_N_THETA) or
                                              PRM_PARAMS_BASE (beta, PRM_N_BASE; prm_base.h):
                                              then u = Y_b beta_hat + ..., beta_hat_dot =
                                              Gamma Y_b^T S on the first PRM_N_BASE entries
                                              of theta_hat and Gamma */
    prm_real sigma;                        /* leakage (sigma-modification) of the adaptive
                                              law, 1/s: theta_hat_dot = Gamma Y^T S -
                                              sigma (theta_hat - theta_hat0); 0: none (the
                                              paper's law); 0 <= sigma dt <= 1 */
    int smc_norm;                          /* AS-SMC's robust term: PRM_SMC_NORM_EUCLIDEAN
                                              (0) rho S/|S|, or PRM_SMC_NORM_COMPONENTWISE
                                              rho sign(S_i) per component */
    /* Appended (zero-initialise the struct, e.g. = {0}, or set them): how u becomes tau_a. */
    int distribution;                      /* PRM_DISTRIBUTION_PSEUDO_INVERSE (0): tau_a =
                                              J0 (J0^T J0)^-1 u; PRM_DISTRIBUTION_LIMITS:
                                              tau_a = prm_distribute(J0, u, &dist), within
                                              dist's limits (else PRM_ERR_INFEASIBLE) */
    prm_distribution dist;                 /* with PRM_DISTRIBUTION_LIMITS: the limits,
                                              preload and weights (prm_distribute.h) */
} prm_controller_params;

/* The controller's own state, owned by the caller. */
typedef struct {
    prm_real int_eps[PRM_N_X];         /* integral of eps */
    prm_real theta_hat[PRM_N_THETA];   /* parameter estimate */
    prm_real Xdot_prev[PRM_N_X];       /* for the backward-difference acceleration */
    int has_prev;
    prm_real theta_hat0[PRM_N_THETA];  /* the initial estimate: the target of the leakage */
} prm_controller_state;

/* Intermediate signals of one step (for logging). */
typedef struct {
    prm_real e[PRM_N_X], eps[PRM_N_X], e_star[PRM_N_X], S[PRM_N_X], u[PRM_N_X];
} prm_controller_signals;

/* PRM_TRAJ_MAX_TERMS (terms per coordinate) comes from prm_config.h. */

/* Desired trajectory, per task coordinate j (the 2RPU-2SPR: z, alpha, beta):
 *   X_d,j(t) = offset[j] + sum_{k < n_terms[j]} s[j][k] sin(w[j][k] t) + c[j][k] cos(w[j][k] t)
 * The paper's trajectory is one sine term per component; an excitation trajectory (Fourier
 * series) one term per harmonic. 0 <= n_terms[j] <= PRM_TRAJ_MAX_TERMS, else PRM_ERR_DOMAIN. */
typedef struct {
    prm_real offset[PRM_N_X];
    int n_terms[PRM_N_X];
    prm_real s[PRM_N_X][PRM_TRAJ_MAX_TERMS], c[PRM_N_X][PRM_TRAJ_MAX_TERMS];
    prm_real w[PRM_N_X][PRM_TRAJ_MAX_TERMS];
} prm_trajectory;

typedef struct {
    long n_steps;        /* control periods to run (>= 0) */
    prm_real noise;      /* tau_d ~ U[-noise, noise]^3, drawn once per period (finite, >= 0) */
    unsigned long long seed;
    prm_real force_max[PRM_N_Q];  /* |tau_a[i]| above force_max[i] stops the run
                                     (PRM_ERR_SATURATED); > 0, INFINITY for no limit */
    long log_every;      /* log one sample every log_every periods (>= 1) */
    const volatile int *interrupt;  /* may be NULL; read once per period: non-zero (set by
                                       another thread or a signal handler) stops the run
                                       with PRM_ERR_INTERRUPTED, its log kept */
    /* The choices the paper leaves open (docs/model.md section 8); zero is the default. */
    int disturbance_space;  /* PRM_DISTURBANCE_TASK (0): tau_d ~ U[-noise, noise]^3 acts in the
                               task space, F_X = J0^T tau_a - tau_d; PRM_DISTURBANCE_JOINT:
                               d ~ U[-noise, noise]^4 adds to the actuator forces,
                               F_X = J0^T (tau_a + d) */
    long disturbance_hold;  /* periods a draw is held (>= 0): redrawn at the periods k with
                               k % hold == 0; 0 or 1: every period */
    prm_real sensor_noise_X[PRM_N_X], sensor_noise_Xdot[PRM_N_X];
                            /* standard deviations (>= 0; m, rad and m/s, rad/s) of the
                               Gaussian noise on the X and Xdot the controller sees; the plant
                               and the logged X, Xdot stay noise-free */
    /* A given disturbance (appended: zero-initialise the struct, e.g. = {0}, or set it). */
    const prm_real *disturbance;  /* NULL: drawn as above. Else the disturbance of every
                               period, replayed: row k (PRM_N_X values tau_d in the task space,
                               PRM_N_Q values d in the joint space) acts in period k, as
                               given (noise and disturbance_hold do not apply to it; the
                               sensor noise is drawn as without it); all finite, else
                               PRM_ERR_NONFINITE */
    long disturbance_rows;  /* rows of disturbance: >= n_steps when it is not NULL, else
                               PRM_ERR_DOMAIN */
} prm_sim_settings;

/* Caller-owned log buffers, each with room for capacity (>= 0) samples (NULL: not logged;
 * set every member: a pointer left uninitialised is written to).
 * Row sizes: t 1, X/Xdot/X_d/e/eps/e_star/S/u/Xddot/F_X/tau_d PRM_N_X,
 * q/q_d/tau_a/tau_a_d PRM_N_Q, theta_hat PRM_N_THETA (for the 2RPU-2SPR: 3, 4 and 36).
 *
 * A sample describes the instant t = k dt at the start of period k, where the dynamics hold
 * exactly for the logged quantities:
 *   M(X) Xddot + C(X, Xdot) Xdot + N(X) = F_X,  F_X = J0(X)^T tau_a - tau_d,
 * with X, Xdot the plant's state at t, tau_a the actuator forces held over the period,
 * tau_d the disturbance of that period (also held) and Xddot the plant's acceleration at t
 * (the first RK4 stage). Over the period the force the plant receives is
 * J0(X(s))^T tau_a - tau_d: tau_a and tau_d are constant, J0 follows the pose.
 * With a joint-space disturbance d (PRM_N_Q components), F_X = J0(X)^T (tau_a + d) and tau_d is
 * its task-space equivalent at the sample, -J0(X)^T d (over the period the plant receives
 * J0(X(s))^T (tau_a + d)). e, eps, e_star, S and u are the controller's, computed from the
 * X and Xdot it saw: with sensor noise, it saw X_d - e. */
typedef struct {
    long capacity, count;
    prm_real *t, *X, *Xdot, *X_d, *e, *eps, *e_star, *S, *u, *q, *q_d, *tau_a, *tau_a_d;
    prm_real *theta_hat;
    prm_real *Xddot, *F_X, *tau_d;
} prm_log;

/* Where and why a run stopped (status PRM_OK: it ran all n_steps). */
typedef struct {
    int status;
    long step;          /* periods completed */
    prm_real t;         /* time reached */
    prm_real X[PRM_N_X], Xdot[PRM_N_X];
    prm_real tau_a[PRM_N_Q];  /* the forces of the last period computed: with PRM_ERR_SATURATED
                           those that saturated; zeros if no period was computed */
} prm_sim_result;

/* PRM_ERR_NULL, or the parameter checks above, or PRM_ERR_NONFINITE for theta_hat0. */
prm_status prm_controller_init(const prm_controller_params *params,
                               const prm_real theta_hat0[PRM_N_THETA],
                               prm_controller_state *state);
/* One period of the control law. Besides the checks of prm.h for the pose X (workspace:
 * PRM_ERR_SINGULAR_ALPHA with PRM_HAS_ALPHA_MAX, PRM_ERR_WORKSPACE with PRM_WORKSPACE_BOX,
 * PRM_ERR_STROKE): PRM_ERR_NONFINITE for non-finite X, Xdot, X_d,
 * Xdot_d, Xddot_d or a non-finite state; PRM_ERR_DOMAIN (after the checks of X) for a
 * desired pose X_d outside the workspace, as in prm_simulate; PRM_ERR_ILL_CONDITIONED for
 * cond(J0^T J0) > cond_max or a singularity measure of prm_singularity at X below
 * limits.singularity_min (if > 0); PRM_ERR_INFEASIBLE (distribution =
 * PRM_DISTRIBUTION_LIMITS: no efforts within params->dist's limits produce u);
 * PRM_ERR_NONFINITE_OUTPUT if tau_a, the signals or the new state would not be
 * finite. On any non-zero status the state is left unchanged. */
prm_status prm_controller_step(const prm_model *model, const prm_controller_params *params,
                               prm_controller_state *state, const prm_real X[PRM_N_X],
                               const prm_real Xdot[PRM_N_X], const prm_real X_d[PRM_N_X],
                               const prm_real Xdot_d[PRM_N_X], const prm_real Xddot_d[PRM_N_X],
                               prm_real tau_a[PRM_N_Q],
                               prm_controller_signals *signals /* may be NULL */);

/* X_d, Xdot_d, Xddot_d at time t: PRM_ERR_NULL, PRM_ERR_NONFINITE (traj or t),
 * PRM_ERR_DOMAIN (n_terms out of range) or PRM_ERR_NONFINITE_OUTPUT (overflow, e.g.
 * w = 1e200). */
prm_status prm_trajectory_eval(const prm_trajectory *traj, prm_real t, prm_real X_d[PRM_N_X],
                               prm_real Xdot_d[PRM_N_X], prm_real Xddot_d[PRM_N_X]);

/* Uniform double in [0, 1) from a splitmix64 state (reproducible across platforms);
 * -1.0 (not a valid draw) if state is NULL. */
double prm_random_uniform(unsigned long long *state);

/* The random numbers of a run, as prm_simulate draws them, for its first n periods (n >= 0):
 * disturbance (n rows of PRM_N_X values in the task space, PRM_N_Q in the joint space): the
 * disturbance of period k, tau_d or d (settings->disturbance's rows if it is not NULL);
 * sensor_X, sensor_Xdot (n rows of PRM_N_X): what is added in period k to the X and Xdot the
 * controller sees (zeros without sensor noise). Each output may be NULL. PRM_ERR_NULL
 * (settings), PRM_ERR_DOMAIN (n < 0, a setting prm_simulate refuses, or fewer
 * disturbance_rows than n) or PRM_ERR_NONFINITE (a given disturbance). */
prm_status prm_sim_draws(const prm_sim_settings *settings, long n, prm_real *disturbance,
                         prm_real *sensor_X, prm_real *sensor_Xdot);

/* One period of prm_simulate's plant (model->theta): RK4 over dt of
 *   M(X) Xddot + C(X, Xdot) Xdot + N(X) = J0(X)^T tau - tau_d
 * with tau (PRM_N_Q actuator forces, the joint disturbance included) and tau_d (PRM_N_X, the
 * task disturbance; zeros in the joint space) held, exactly as prm_simulate integrates.
 * X_next, Xdot_next receive the state after the period, Xddot (may be NULL) the acceleration
 * at its start (the logged one). PRM_ERR_NULL, PRM_ERR_DOMAIN (model limits, a plant theta
 * prm_simulate refuses, dt not > 0), PRM_ERR_NONFINITE (inputs) or PRM_ERR_NONFINITE_OUTPUT
 * (the state after the period is not finite: the plant diverged); on an error the outputs
 * are unchanged. */
prm_status prm_plant_step(const prm_model *model, const prm_real X[PRM_N_X],
                          const prm_real Xdot[PRM_N_X], const prm_real tau[PRM_N_Q],
                          const prm_real tau_d[PRM_N_X], prm_real dt, prm_real X_next[PRM_N_X],
                          prm_real Xdot_next[PRM_N_X], prm_real Xddot[PRM_N_X] /* may be NULL */);

/* What prm_simulate logs of a period besides the controller's signals, for a plant at X,
 * Xdot receiving tau and tau_d (as prm_plant_step) and, in the joint space, d (PRM_N_Q; NULL in
 * the task space): the limb lengths q at X and q_d at X_d, the ideal forces tau_a_d along
 * (X_d, Xdot_d, Xddot_d), the model's acceleration Xddot, F_X = J0(X)^T tau - tau_d and the
 * logged tau_d (-J0(X)^T d in the joint space). The checks of prm_inverse_kinematics for X
 * (then for X_d: PRM_ERR_DOMAIN), PRM_ERR_NONFINITE for the inputs, PRM_ERR_NONFINITE_OUTPUT
 * if an output is not finite (outputs then unspecified). */
prm_status prm_sim_sample(const prm_model *model, const prm_real X[PRM_N_X],
                          const prm_real Xdot[PRM_N_X], const prm_real X_d[PRM_N_X],
                          const prm_real Xdot_d[PRM_N_X], const prm_real Xddot_d[PRM_N_X],
                          const prm_real tau[PRM_N_Q], const prm_real tau_d[PRM_N_X],
                          const prm_real d[PRM_N_Q] /* may be NULL */, prm_real q[PRM_N_Q],
                          prm_real q_d[PRM_N_Q], prm_real tau_a_d[PRM_N_Q], prm_real Xddot[PRM_N_X],
                          prm_real F_X[PRM_N_X], prm_real tau_d_log[PRM_N_X]);

/* Closed loop: controller every period, plant (model->theta) by RK4 with tau_a held and
 * F_X = J0(X)^T tau_a - tau_d. Starts from X0, Xdot0 and the given controller state.
 * Random numbers: the disturbance draws (3 per draw in the task space, 4 in the joint space)
 * come from a splitmix64 state seeded with seed; the sensor noise (6 Gaussian numbers per
 * period, Box-Muller on pairs of draws: X then Xdot) from one seeded with seed + 2^63
 * (prm_sim_draws gives both). A given settings->disturbance replaces the draws.
 *
 * Invalid arguments return at once, before any period, with PRM_ERR_NULL, PRM_ERR_DOMAIN
 * (unusable limits, parameters or settings, log->capacity < 0, or a plant model->theta that
 * is not physical: each entry's sign as PRM_THETA_SIGNS_INIT of prm_config.h says (the
 * platform's mass and principal inertias > 0, the limbs' and the friction coefficients >= 0),
 * a ten-parameter body's pseudo-inertia positive definite, all within +-1e30) or
 * PRM_ERR_NONFINITE (traj, X0, Xdot0, model->theta or the controller state); result (required)
 * then holds that status, step 0, t = 0 and X0, Xdot0 (zeros where NULL). Otherwise the run stops at the first period k where
 *   - the state X, Xdot is not finite (diverged):           PRM_ERR_NONFINITE_OUTPUT
 *   - the pose X leaves the workspace:                      PRM_ERR_SINGULAR_ALPHA (with
 *                                                           PRM_HAS_ALPHA_MAX), PRM_ERR_WORKSPACE
 *                                                           (with PRM_WORKSPACE_BOX),
 *                                                           PRM_ERR_STROKE
 *   - the desired pose X_d(t) is outside the workspace:     PRM_ERR_DOMAIN
 *   - M(X0) is not usable (period 0 only):                  PRM_ERR_ILL_CONDITIONED
 *   - cond(J0^T J0) > cond_max:                             PRM_ERR_ILL_CONDITIONED
 *   - (distribution = PRM_DISTRIBUTION_LIMITS) no efforts
 *     within the limits give u:                             PRM_ERR_INFEASIBLE
 *   - a singularity measure below limits.singularity_min > 0: PRM_ERR_ILL_CONDITIONED
 *   - the control is not finite:                            PRM_ERR_NONFINITE_OUTPUT
 *   - some |tau_a[i]| > force_max[i]:                       PRM_ERR_SATURATED
 *   - *settings->interrupt became non-zero:                 PRM_ERR_INTERRUPTED
 * and result receives that status, step = k (periods completed), t = k dt and the state X,
 * Xdot at which it stopped; log->count samples (all finite) were logged before it, and the
 * controller state is that of the start of period k. A state that became non-finite in
 * period k - 1 is reported as stopping at k - 1, with the last finite state (where that
 * period started). The return value is result->status. */
prm_status prm_simulate(const prm_model *model, const prm_controller_params *params,
                        prm_controller_state *state, const prm_trajectory *traj,
                        const prm_sim_settings *settings, const prm_real X0[PRM_N_X],
                        const prm_real Xdot0[PRM_N_X], prm_log *log, prm_sim_result *result);

/* One run of prm_simulate_many: the arguments of prm_simulate. */
typedef struct {
    const prm_model *model;  /* model->theta is this run's plant */
    const prm_controller_params *params;
    prm_controller_state *state;
    const prm_trajectory *traj;
    const prm_sim_settings *settings;
    const prm_real *X0, *Xdot0;
    prm_log *log;            /* may be NULL */
    prm_sim_result *result;  /* required */
} prm_sim_run;

/* n closed-loop runs, each exactly as prm_simulate with its arguments (the same checks,
 * statuses, results and logs; the same operations on each run's values), advanced up to
 * PRM_LANES (prm_real.h) at a time in lockstep: the regressor, actuator-force and plant
 * kernels of one period are evaluated for all the runs in step in one call of the lane
 * kernels (prm_kl_*, vectorised across runs). A run that ends frees its lane for the next.
 * The runs may differ in everything (models of the same robot, controllers, trajectories,
 * settings, lengths) but must not share a state, log or result.
 * Returns PRM_ERR_DOMAIN for n < 0, PRM_ERR_NULL for runs NULL (n > 0) or any run's
 * result NULL (then no run is started), else PRM_OK: each run's status is its
 * result->status. */
prm_status prm_simulate_many(const prm_sim_run *runs, long n);

#ifdef __cplusplus
}
#endif

#endif /* PRM_CONTROL_H */
