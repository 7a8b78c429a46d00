/* prm.h - C API of a parallel manipulator model (the 2RPU-2SPR of the paper by default).
 *
 * Conventions
 *   Sizes come from prm_config.h: PRM_N_X task coordinates X, PRM_N_Q actuated coordinates
 *   q (limb lengths in m; for a rotary actuator, an RSS crank, an angle in rad and its effort
 *   tau_a a torque in N m: PRM_Q_IS_LENGTH_INIT, prm_meta.json's ACTUATOR_UNITS; s is then
 *   the rod's direction), PRM_N_THETA inertial parameters theta, per body [m, Ixx, Iyy, Izz] in the order
 *   platform, then each limb's two bodies. For the 2RPU-2SPR: X = [z, alpha, beta] (m, rad),
 *   q = limb lengths d_1..d_4 (m), theta = 36 parameters (platform, lower_1, upper_1, ...,
 *   lower_4, upper_4); the comments below use it as the example. A robot generated from a
 *   description (docs/robots.md) has its own sizes and names (prm_config.h, prm_meta.json);
 *   instead of alpha_max, its task coordinates are bounded by the workspace box
 *   limits.X_min <= X <= limits.X_max (PRM_ERR_WORKSPACE), and prm_pose_from_rotation
 *   returns PRM_ERR_UNSUPPORTED unless its description has [pose] from_rotation = true.
 *   Matrices are dense and row-major. All buffers are owned by the caller;
 *   outputs must not alias inputs. Nothing here allocates, and there is no global state:
 *   every function is reentrant.
 *
 *   Where theta is NULL, model->theta (the configured true parameters) is used; where the
 *   wrench is NULL, no external wrench acts on the platform.
 *
 * Errors
 *   Every function returns a prm_status. On PRM_OK every output is finite (never NaN or
 *   Inf). On a non-zero status the outputs are unspecified unless stated below (they may hold
 *   partial results or NaN), but they are never read by the library.
 *
 *   The checks run in this order, and the first that fails is returned:
 *     1. PRM_ERR_NULL      a required pointer is NULL (optional ones are marked "may be NULL");
 *     2. PRM_ERR_DOMAIN    the model's limits are unusable (see prm_check_model), or an
 *                          argument is outside its domain (R not a rotation, ...);
 *     3. PRM_ERR_NONFINITE an input (or theta, model->theta where used, the wrench) is NaN
 *                          or infinite;
 *     4. the validity of a pose X:
 *        PRM_ERR_SINGULAR_ALPHA  |alpha| >= limits.alpha_max (< pi/2: tan and sec are
 *                                singular at pi/2, and huge just below it);
 *        PRM_ERR_WORKSPACE       (a robot of a description, PRM_WORKSPACE_BOX, instead of
 *                                the alpha check) a coordinate outside [X_min, X_max];
 *        PRM_ERR_NO_SOLUTION     (every pose-taking function, a robot with margins:
 *                                PRM_N_MARGINS > 0) a limb's inverse kinematics has no real
 *                                solution at X, e.g. an RSS crank and rod that cannot reach
 *                                the platform point: the first negative margin of kind
 *                                "real" (prm_margins, prm_config.h's table), checked before
 *                                anything is evaluated at X, so such a pose never gives NaN;
 *        PRM_ERR_JOINT_LIMIT     (likewise) a passive joint beyond its limit from the
 *                                description: the first negative margin of kind "limit"
 *                                (every "real" margin comes first in the table);
 *        PRM_ERR_STROKE          a limb length d_i(X) lies outside its own stroke
 *                                [stroke_min[i], stroke_max[i]] (also when it overflows). Checked where the limb lengths
 *                                are the point: prm_inverse_kinematics, the q of
 *                                prm_forward_kinematics, and the robot's pose in
 *                                prm_controller_step and prm_simulate (prm_control.h);
 *        the other functions evaluate the model at any pose with |alpha| < alpha_max whose
 *        limb lengths are finite, and return PRM_ERR_NONFINITE_OUTPUT for a pose so far
 *        away (|z| ~ 1e154 or more) that a limb length overflows;
 *        PRM_ERR_DOMAIN          (every pose-taking function) a limb of numerically zero
 *                                length (a length coordinate, PRM_Q_IS_LENGTH_INIT; an
 *                                angle has no such check), d_i <= sqrt(eps) (r_a + r_b): a pose below the
 *                                base where a platform joint meets a base joint, at which
 *                                the limb direction s_i = L_i / d_i is undefined;
 *     5. the mathematics:
 *        PRM_ERR_ILL_CONDITIONED a matrix the function inverts is singular, indefinite or
 *                                has a Frobenius condition estimate ||A||_F ||A^-1||_F
 *                                above limits.cond_max: J0^T J0 (prm_actuator_forces,
 *                                prm_forward_kinematics at its solution, the controllers),
 *                                M (prm_forward_dynamics: M must be positive definite);
 *                                also a singularity measure of prm_singularity below
 *                                limits.singularity_min > 0 (prm_actuator_forces, the
 *                                controllers);
 *        PRM_ERR_NO_CONVERGENCE  forward kinematics did not reach limits.fk_residual_max;
 *     6. PRM_ERR_NONFINITE_OUTPUT finite inputs gave a non-finite result: the arithmetic
 *                                overflowed (e.g. Xdot = 1e200 in prm_bias, which is
 *                                quadratic in Xdot).
 *   PRM_ERR_SATURATED and PRM_ERR_INTERRUPTED are reported by prm_simulate only (see
 *   prm_control.h); PRM_ERR_INFEASIBLE and PRM_ERR_ITERATION_LIMIT by the force distribution
 *   with limits (prm_distribute.h) and the controllers that use it.
 *   prm_status_string() gives a one-line description of any status.
 *
 *   Statuses per function (besides PRM_ERR_NULL, and PRM_ERR_DOMAIN for unusable limits
 *   or, where a pose is taken, a limb of zero length, which any of them can return; and,
 *   where a pose is taken, NO_SOLUTION and JOINT_LIMIT for a robot with margins):
 *     prm_margins                  NONFINITE, NONFINITE_OUTPUT (no pose check: it is the
 *                                  diagnosis of one; the limits' margins of a limb with no
 *                                  real solution are NaN)
 *     prm_inverse_kinematics       NONFINITE, SINGULAR_ALPHA, STROKE, NONFINITE_OUTPUT
 *     prm_jacobian                 NONFINITE, SINGULAR_ALPHA, NONFINITE_OUTPUT
 *     prm_jacobian_dot_times_xdot  same as prm_jacobian
 *     prm_joint_points             same as prm_jacobian
 *     prm_pose_from_rotation       NONFINITE, DOMAIN (R not of the form Rx Ry),
 *                                  SINGULAR_ALPHA (of the resulting pose), NONFINITE_OUTPUT
 *     prm_forward_kinematics       NONFINITE, SINGULAR_ALPHA (X0), STROKE (q),
 *                                  NO_CONVERGENCE, ILL_CONDITIONED (J0^T J0 at the solution),
 *                                  NONFINITE_OUTPUT
 *     prm_mass_matrix, prm_coriolis, prm_gravity, prm_bias, prm_regressor
 *                                  NONFINITE, SINGULAR_ALPHA, NONFINITE_OUTPUT
 *     prm_forward_dynamics         the same and ILL_CONDITIONED (M)
 *     prm_actuator_forces          the same and ILL_CONDITIONED (J0^T J0)
 *     prm_forward_dynamics_derivatives, prm_actuator_forces_derivatives
 *                                  those of prm_forward_dynamics, prm_actuator_forces;
 *                                  UNSUPPORTED unless PRM_HAS_DERIVATIVES
 */
#ifndef PRM_H
#define PRM_H

#include "prm_real.h"
#include "prm_config.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum {
    PRM_OK = 0,
    PRM_ERR_NULL = 1,             /* a required pointer is NULL */
    PRM_ERR_NONFINITE = 2,        /* an input is NaN or infinite */
    PRM_ERR_SINGULAR_ALPHA = 3,   /* |alpha| >= limits.alpha_max (tan, sec singular at pi/2) */
    PRM_ERR_ILL_CONDITIONED = 4,  /* J0^T J0 or M singular, not positive definite, or its
                                     condition estimate above limits.cond_max; or a
                                     singularity measure below limits.singularity_min */
    PRM_ERR_NO_CONVERGENCE = 5,   /* forward kinematics did not reach limits.fk_residual_max */
    PRM_ERR_STROKE = 6,           /* a limb length d_i lies outside its stroke
                                     [stroke_min[i], stroke_max[i]] */
    PRM_ERR_DOMAIN = 7,           /* an argument or limit is outside its domain (R not a
                                     rotation, n_steps < 0, alpha_max >= pi/2, ...) */
    PRM_ERR_NONFINITE_OUTPUT = 8, /* finite inputs gave a non-finite result (overflow) */
    PRM_ERR_SATURATED = 9,        /* an actuator force exceeded the configured force_max */
    PRM_ERR_INTERRUPTED = 10,     /* the caller asked a running simulation to stop */
    PRM_ERR_WORKSPACE = 11,       /* a task coordinate outside [limits.X_min, limits.X_max]
                                     (robots of a description, PRM_WORKSPACE_BOX) */
    PRM_ERR_UNSUPPORTED = 12,     /* this robot's model has no such function (e.g.
                                     prm_pose_from_rotation without PRM_HAS_POSE_FROM_ROTATION) */
    PRM_ERR_NO_SOLUTION = 13,     /* a limb's inverse kinematics has no real solution at the
                                     pose (a margin of kind "real" is negative) */
    PRM_ERR_JOINT_LIMIT = 14,     /* a passive joint is beyond its limit at the pose (a margin
                                     of kind "limit" is negative) */
    PRM_ERR_INFEASIBLE = 15,      /* no actuator efforts within their limits produce the task
                                     force (prm_distribute.h) */
    PRM_ERR_ITERATION_LIMIT = 16  /* the force distribution's active-set method reached its
                                     iteration limit (prm_distribute.h) */
} prm_status;

/* Validity limits, applied on every call. Usable limits (else PRM_ERR_DOMAIN):
 * 0 < alpha_max < pi/2, cond_max >= 1 (INFINITY: no bound), for every actuator i
 * stroke_min[i] < stroke_max[i], stroke_min[i] finite and, for a length (m; not for a crank
 * angle in rad, PRM_Q_IS_LENGTH_INIT), >= 0 (stroke_max[i] may be INFINITY), fk_tolerance and fk_residual_max finite and >= 0,
 * fk_max_iterations >= 0. NaN is never usable. */
typedef struct {
#if PRM_HAS_ALPHA_MAX
    prm_real alpha_max;         /* |alpha| must stay below this (< pi/2) */
#endif
    prm_real cond_max;          /* largest accepted condition estimate of J0^T J0 and of M */
    prm_real stroke_min[PRM_N_Q];  /* actuator strokes: q_i's range (a length in m or a
                                      crank angle in rad: PRM_Q_IS_LENGTH_INIT) */
    prm_real stroke_max[PRM_N_Q];
    prm_real fk_tolerance;      /* forward kinematics: stop when the step norm is below this */
    prm_real fk_residual_max;   /* ... and succeed only if |q(X) - q| is below this (m) */
    int fk_max_iterations;
#if PRM_WORKSPACE_BOX
    prm_real X_min[PRM_N_X];    /* workspace box: X_min < X_max (either may be infinite) */
    prm_real X_max[PRM_N_X];
#endif
    prm_real singularity_min;   /* smallest accepted singularity measure (prm_singularity:
                                   min of its Type II and constraint measures); 0: no bound */
} prm_limits;

/* The constant part of the model (cf. Pinocchio's Model); geometry is compiled in. */
typedef struct {
    prm_real theta[PRM_N_THETA];
    prm_limits limits;
} prm_model;

/* Outcome of a forward kinematics solve (filled whatever the status, once the arguments
 * passed the checks; before that iterations = 0 and residual = +Inf). */
typedef struct {
    int iterations;     /* Gauss-Newton steps taken */
    prm_real residual;  /* |q(X) - q| at the returned X (+Inf if it could not be evaluated) */
} prm_fk_info;

/* A model with the parameters and limits of the configuration this code was generated from. */
prm_model prm_model_default(void);
/* A description of any status (also of unknown values); never NULL. */
const char *prm_status_string(int status);
/* PRM_OK if model's limits are usable (see prm_limits) and model->theta is finite;
 * PRM_ERR_NULL, PRM_ERR_DOMAIN or PRM_ERR_NONFINITE otherwise. */
prm_status prm_check_model(const prm_model *model);

/* The pose's margins (prm_config.h: PRM_N_MARGINS, each one's limb and kind; prm_meta.json's
 * MARGINS names them), each >= 0 where the pose is fine, for any finite X (no pose check):
 * the diagnosis of PRM_ERR_NO_SOLUTION and PRM_ERR_JOINT_LIMIT. Without margins
 * (PRM_N_MARGINS = 0) margin[0] = 0. */
prm_status prm_margins(const prm_model *model, const prm_real X[PRM_N_X],
                       prm_real margin[PRM_MARGINS_SIZE]);

/* The singularity measures at X (docs/design.md), for any finite X (no pose check, like
 * prm_margins): measure[0] = sigma_min(A), A = D_q J0 D_x the inverse Jacobian made
 * dimensionless by the characteristic length L (PRM_SINGULARITY_LENGTH: a coordinate or
 * actuator in rad counts as L times its rate), 0 at a parallel (Type II) singularity;
 * measure[1] = sigma_min(A) / sigma_max(A) (the inverse condition number of A, in [0, 1]);
 * measure[2] = the PRM_CONSTRAINT_RANK-th singular value of the unit constraint wrenches W
 * (0 at a constraint singularity), 1 for a robot with none, -1 where they are not modelled.
 * PRM_ERR_UNSUPPORTED for a model generated without the kernel (PRM_HAS_SINGULARITY 0). */
prm_status prm_singularity(const prm_model *model, const prm_real X[PRM_N_X],
                           prm_real measure[3]);

/* Kinematics */
/* On PRM_ERR_STROKE, q and s hold the limb lengths (possibly +Inf) and directions. */
prm_status prm_inverse_kinematics(const prm_model *model, const prm_real X[PRM_N_X],
                                  prm_real q[PRM_N_Q], prm_real s[3 * PRM_N_Q]);
prm_status prm_jacobian(const prm_model *model, const prm_real X[PRM_N_X],
                        prm_real J0[PRM_N_Q * PRM_N_X]);
prm_status prm_jacobian_dot_times_xdot(const prm_model *model, const prm_real X[PRM_N_X],
                                       const prm_real Xdot[PRM_N_X], prm_real Jdot0_Xdot[PRM_N_Q]);
/* The mechanism's points at X, fixed frame (m), for drawing it: point k (prm_meta.json's
 * JOINT_POINTS[k]: its name, limb, kind and joint; JOINT_LINKS joins them) at
 * points[3k .. 3k + 2]: the platform origin, then per limb its base joint, the joints between
 * (a slider's, a crank's elbow, a Delta's rod ends) and its platform joint. */
prm_status prm_joint_points(const prm_model *model, const prm_real X[PRM_N_X],
                            prm_real points[3 * PRM_N_JOINT_POINTS]);
/* PRM_ERR_UNSUPPORTED (after the NULL checks' place, for any arguments) unless
 * PRM_HAS_POSE_FROM_ROTATION. */
prm_status prm_pose_from_rotation(const prm_model *model, const prm_real R[9], prm_real z,
                                  prm_real X[PRM_N_X]);
/* Gauss-Newton with step halving on q(X) = q from X0 (any finite X0 with |alpha| <
 * alpha_max; each q[i] must lie in its stroke). PRM_OK only if |q(X) - q| <= fk_residual_max and
 * cond(J0^T J0) <= cond_max at X, so a success is never a wrong pose. The solution is
 * returned with z >= 0 (the mirror image [-z, -alpha, -beta] below the base has the same
 * limb lengths) and with beta wrapped into [-pi, pi] when |beta| < 1e6 and the wrapped pose,
 * polished by a few steps, still meets fk_residual_max (in double precision, always). On
 * PRM_ERR_NO_CONVERGENCE, X holds the best iterate (finite) and info its residual and the
 * iteration count. */
prm_status prm_forward_kinematics(const prm_model *model, const prm_real q[PRM_N_Q],
                                  const prm_real X0[PRM_N_X], prm_real X[PRM_N_X],
                                  prm_fk_info *info /* may be NULL */);

/* Dynamics: F_X = M Xddot + C Xdot + N. M, C, N and Y are evaluated for any finite theta;
 * only prm_forward_dynamics, which solves with M, requires M positive definite. */
prm_status prm_mass_matrix(const prm_model *model, const prm_real X[PRM_N_X], const prm_real *theta,
                           prm_real M[PRM_N_X * PRM_N_X]);
prm_status prm_coriolis(const prm_model *model, const prm_real X[PRM_N_X],
                        const prm_real Xdot[PRM_N_X], const prm_real *theta,
                        prm_real C[PRM_N_X * PRM_N_X]);
prm_status prm_gravity(const prm_model *model, const prm_real X[PRM_N_X], const prm_real *theta,
                       const prm_real *wrench, prm_real N[PRM_N_X]);
prm_status prm_bias(const prm_model *model, const prm_real X[PRM_N_X], const prm_real Xdot[PRM_N_X],
                    const prm_real *theta, const prm_real *wrench, prm_real h[PRM_N_X]);
/* Xddot = M^-1 (F_X - C Xdot - N), M by a scaled Cholesky factorisation: PRM_ERR_ILL_CONDITIONED
 * if M is not positive definite or its condition estimate exceeds cond_max. */
prm_status prm_forward_dynamics(const prm_model *model, const prm_real X[PRM_N_X],
                                const prm_real Xdot[PRM_N_X], const prm_real F_X[PRM_N_X],
                                const prm_real *theta, const prm_real *wrench,
                                prm_real Xddot[PRM_N_X]);
prm_status prm_regressor(const prm_model *model, const prm_real X[PRM_N_X],
                         const prm_real Xdot[PRM_N_X], const prm_real Xdot_r[PRM_N_X],
                         const prm_real Xddot_r[PRM_N_X], prm_real Y[PRM_N_X * PRM_N_THETA]);
/* Minimum-norm actuator forces tau_a = J0 (J0^T J0)^-1 F_X; cond (may be NULL) receives the
 * condition estimate of J0^T J0, also with PRM_ERR_ILL_CONDITIONED (then it may be NaN/Inf).
 * Also PRM_ERR_ILL_CONDITIONED where limits.singularity_min > 0 and a measure of
 * prm_singularity (measure[0] or a modelled measure[2]) is below it. */
prm_status prm_actuator_forces(const prm_model *model, const prm_real X[PRM_N_X],
                               const prm_real F_X[PRM_N_X], prm_real tau_a[PRM_N_Q],
                               prm_real *cond);

/* Derivatives (docs/c_api.rst, "Derivatives"): only in a model generated with
 * `prm-sync generate --derivatives` (PRM_HAS_DERIVATIVES 1); otherwise both return
 * PRM_ERR_UNSUPPORTED for any arguments. The partial derivatives of Xddot = FD(X, Xdot, F_X)
 * of prm_forward_dynamics, n x n row-major (entry [i][j] = dXddot_i/dv_j):
 * dXddot_dX = -M^-1 d(M a + C Xdot + N)/dX at a = Xddot, dXddot_dXdot = -M^-1 d(C Xdot)/dXdot
 * and dXddot_dF = M^-1, with the checks and statuses of prm_forward_dynamics (Xddot and M^-1
 * from the same scaled Cholesky factorisation and condition estimate). Xddot (may be NULL)
 * receives the acceleration, equal to prm_forward_dynamics'. With Coulomb friction,
 * sign(qdot) counts as constant (derivative 0). */
prm_status prm_forward_dynamics_derivatives(const prm_model *model, const prm_real X[PRM_N_X],
                                            const prm_real Xdot[PRM_N_X],
                                            const prm_real F_X[PRM_N_X],
                                            const prm_real *theta, const prm_real *wrench,
                                            prm_real dXddot_dX[PRM_N_X * PRM_N_X],
                                            prm_real dXddot_dXdot[PRM_N_X * PRM_N_X],
                                            prm_real dXddot_dF[PRM_N_X * PRM_N_X],
                                            prm_real *Xddot);
/* The partial derivatives of tau_a = J0 (J0^T J0)^-1 F_X of prm_actuator_forces, n_q x n_x
 * row-major: dtau_dX at F_X, and dtau_dF = J0 (J0^T J0)^-1; the checks and statuses of
 * prm_actuator_forces; tau_a and cond may be NULL. PRM_ERR_UNSUPPORTED as above. */
prm_status prm_actuator_forces_derivatives(const prm_model *model, const prm_real X[PRM_N_X],
                                           const prm_real F_X[PRM_N_X],
                                           prm_real dtau_dX[PRM_N_Q * PRM_N_X],
                                           prm_real dtau_dF[PRM_N_Q * PRM_N_X],
                                           prm_real *tau_a, prm_real *cond);

#ifdef __cplusplus
}
#endif

#endif /* PRM_H */
