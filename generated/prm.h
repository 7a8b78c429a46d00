/* prm.h - C API of the 2RPU-2SPR parallel manipulator model.
 *
 * Conventions
 *   X = [z, alpha, beta] (m, rad), q = limb lengths d_1..d_4 (m), theta = 36 inertial
 *   parameters, per body [m, Ixx, Iyy, Izz] in the order platform, lower_1, upper_1, ...,
 *   lower_4, upper_4. Matrices are dense and row-major. All buffers are owned by the caller;
 *   outputs must not alias inputs. Nothing here allocates, and there is no global state:
 *   every function is reentrant.
 *
 *   Every function returns a prm_status. On a non-zero status the outputs are unspecified
 *   (but never read by the library); on PRM_OK every output is finite.
 *   Where theta is NULL, model->theta (the configured true parameters) is used; where the
 *   wrench is NULL, no external wrench acts on the platform.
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
    PRM_ERR_ILL_CONDITIONED = 4,  /* cond(J0^T J0) > limits.cond_max, or M not positive definite */
    PRM_ERR_NO_CONVERGENCE = 5,   /* forward kinematics did not reach limits.fk_residual_max */
    PRM_ERR_STROKE = 6,           /* a limb length lies outside [stroke_min, stroke_max] */
    PRM_ERR_DOMAIN = 7,           /* an argument is outside its domain (R not a rotation, n < 0) */
    PRM_ERR_NONFINITE_OUTPUT = 8, /* finite inputs gave a non-finite result */
    PRM_ERR_SATURATED = 9         /* an actuator force exceeded the configured force_max */
} prm_status;

/* Validity limits, checked on every call. */
typedef struct {
    prm_real alpha_max;         /* |alpha| must stay below this (< pi/2) */
    prm_real cond_max;          /* largest accepted condition estimate of J0^T J0 */
    prm_real stroke_min;        /* actuator stroke: limb length range (m) */
    prm_real stroke_max;
    prm_real fk_tolerance;      /* forward kinematics: stop when the step norm is below this */
    prm_real fk_residual_max;   /* ... and succeed only if |q(X) - q| is below this (m) */
    int fk_max_iterations;
} prm_limits;

/* The constant part of the model (cf. Pinocchio's Model); geometry is compiled in. */
typedef struct {
    prm_real theta[PRM_N_THETA];
    prm_limits limits;
} prm_model;

/* Outcome of a forward kinematics solve. */
typedef struct {
    int iterations;
    prm_real residual;  /* |q(X) - q| at the returned X */
} prm_fk_info;

/* A model with the parameters and limits of the configuration this code was generated from. */
prm_model prm_model_default(void);
const char *prm_status_string(int status);

/* Kinematics */
int prm_inverse_kinematics(const prm_model *model, const prm_real X[3], prm_real q[4],
                           prm_real s[12]);
int prm_jacobian(const prm_model *model, const prm_real X[3], prm_real J0[12]);
int prm_jacobian_dot_times_xdot(const prm_model *model, const prm_real X[3],
                                const prm_real Xdot[3], prm_real Jdot0_Xdot[4]);
int prm_pose_from_rotation(const prm_model *model, const prm_real R[9], prm_real z,
                           prm_real X[3]);
int prm_forward_kinematics(const prm_model *model, const prm_real q[4], const prm_real X0[3],
                           prm_real X[3], prm_fk_info *info /* may be NULL */);

/* Dynamics: F_X = M Xddot + C Xdot + N */
int prm_mass_matrix(const prm_model *model, const prm_real X[3], const prm_real *theta,
                    prm_real M[9]);
int prm_coriolis(const prm_model *model, const prm_real X[3], const prm_real Xdot[3],
                 const prm_real *theta, prm_real C[9]);
int prm_gravity(const prm_model *model, const prm_real X[3], const prm_real *theta,
                const prm_real *wrench, prm_real N[3]);
int prm_bias(const prm_model *model, const prm_real X[3], const prm_real Xdot[3],
             const prm_real *theta, const prm_real *wrench, prm_real h[3]);
int prm_forward_dynamics(const prm_model *model, const prm_real X[3], const prm_real Xdot[3],
                         const prm_real F_X[3], const prm_real *theta, const prm_real *wrench,
                         prm_real Xddot[3]);
int prm_regressor(const prm_model *model, const prm_real X[3], const prm_real Xdot[3],
                  const prm_real Xdot_r[3], const prm_real Xddot_r[3],
                  prm_real Y[3 * PRM_N_THETA]);
/* Minimum-norm actuator forces tau_a = J0 (J0^T J0)^-1 F_X; cond may be NULL. */
int prm_actuator_forces(const prm_model *model, const prm_real X[3], const prm_real F_X[3],
                        prm_real tau_a[4], prm_real *cond);

#ifdef __cplusplus
}
#endif

#endif /* PRM_H */
