/* prm_control.h - adaptive robust synchronous controllers and a closed-loop simulation.
 *
 * Control law (MODEL.md section 6), evaluated once per period dt:
 *   e = X_d - X, eps = H e, e* = e + P eps + Q int(eps), edot* = edot + P epsdot + Q eps
 *   Xdot_r = Xdot_d + P epsdot + Q eps + Lambda e*,  Xddot_r = Xddot_d + P epsddot + Q epsdot
 *            + Lambda edot*,  S = Xdot_r - Xdot
 *   u = Y(X, Xdot, Xdot_r, Xddot_r) theta_hat + K S + u_aux,  tau_a = J0 (J0^T J0)^-1 u
 * Discretisation: int(eps) and theta_hat advance by forward Euler after the control is
 * computed; epsddot uses the backward difference (Xdot_k - Xdot_{k-1}) / dt of the measured
 * velocity (zero at the first step), or is dropped (PRM_EPSDDOT_ZERO).
 * Robust terms, with |S| the Euclidean norm and s_min a guard at S = 0:
 *   PRM_SMC             u_aux = rho S / max(|S|, s_min)
 *   PRM_HIGH_GAIN       u_aux = rho^2 S / delta                      (delta > 0)
 *   PRM_HIGH_FREQUENCY  u_aux = rho^2 S / max(rho |S| + delta, rho s_min)
 * so that with delta = 0 AS-High-Frequency equals AS-SMC.
 */
#ifndef PRM_CONTROL_H
#define PRM_CONTROL_H

#include "prm.h"

#ifdef __cplusplus
extern "C" {
#endif

enum { PRM_SMC = 0, PRM_HIGH_GAIN = 1, PRM_HIGH_FREQUENCY = 2 };
enum { PRM_EPSDDOT_BACKWARD = 0, PRM_EPSDDOT_ZERO = 1 };

typedef struct {
    prm_real P[3], Q[3], K[3], Lambda[3];  /* diagonal gains */
    prm_real rho, delta, s_min;
    prm_real Gamma[PRM_N_THETA];           /* diagonal adaptation gain */
    prm_real dt;                           /* control period (s) */
    int variant;                           /* PRM_SMC, PRM_HIGH_GAIN, PRM_HIGH_FREQUENCY */
    int epsddot;                           /* PRM_EPSDDOT_BACKWARD or PRM_EPSDDOT_ZERO */
} prm_controller_params;

/* The controller's own state, owned by the caller. */
typedef struct {
    prm_real int_eps[3];               /* integral of eps */
    prm_real theta_hat[PRM_N_THETA];   /* parameter estimate */
    prm_real Xdot_prev[3];             /* for the backward-difference acceleration */
    int has_prev;
} prm_controller_state;

/* Intermediate signals of one step (for logging). */
typedef struct {
    prm_real e[3], eps[3], e_star[3], S[3], u[3];
} prm_controller_signals;

/* Desired trajectory X_d(t) = offset + amplitude * sin(omega t), per component. */
typedef struct {
    prm_real offset[3], amplitude[3], omega[3];
} prm_trajectory;

typedef struct {
    long n_steps;        /* control periods to run */
    prm_real noise;      /* tau_d ~ U[-noise, noise]^3, drawn once per period */
    unsigned long long seed;
    prm_real force_max;  /* |tau_a| above this stops the run (PRM_ERR_SATURATED) */
    long log_every;      /* log one sample every log_every periods (>= 1) */
} prm_sim_settings;

/* Caller-owned log buffers, each with room for capacity samples (NULL: not logged).
 * Row sizes: t 1, X/Xdot/X_d/e/eps/e_star/S/u 3, q/q_d/tau_a/tau_a_d 4, theta_hat 36. */
typedef struct {
    long capacity, count;
    prm_real *t, *X, *Xdot, *X_d, *e, *eps, *e_star, *S, *u, *q, *q_d, *tau_a, *tau_a_d;
    prm_real *theta_hat;
} prm_log;

/* Where and why a run stopped (status PRM_OK: it ran all n_steps). */
typedef struct {
    int status;
    long step;          /* periods completed */
    prm_real t;         /* time reached */
    prm_real X[3], Xdot[3];
} prm_sim_result;

int prm_controller_init(const prm_controller_params *params, const prm_real theta_hat0[36],
                        prm_controller_state *state);
int prm_controller_step(const prm_model *model, const prm_controller_params *params,
                        prm_controller_state *state, const prm_real X[3], const prm_real Xdot[3],
                        const prm_real X_d[3], const prm_real Xdot_d[3], const prm_real Xddot_d[3],
                        prm_real tau_a[4], prm_controller_signals *signals /* may be NULL */);

void prm_trajectory_eval(const prm_trajectory *traj, prm_real t, prm_real X_d[3],
                         prm_real Xdot_d[3], prm_real Xddot_d[3]);

/* Uniform double in [0, 1) from a splitmix64 state (reproducible across platforms). */
double prm_random_uniform(unsigned long long *state);

/* Closed loop: controller every period, plant (model->theta) by RK4 with tau_a held and
 * F_X = J0(X)^T tau_a - tau_d. Starts from X0, Xdot0 and the given controller state. */
int prm_simulate(const prm_model *model, const prm_controller_params *params,
                 prm_controller_state *state, const prm_trajectory *traj,
                 const prm_sim_settings *settings, const prm_real X0[3], const prm_real Xdot0[3],
                 prm_log *log, prm_sim_result *result);

#ifdef __cplusplus
}
#endif

#endif /* PRM_CONTROL_H */
