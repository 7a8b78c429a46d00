/* prm_batch.c - batch loops over the checked API (prm_batch.h). */
#include "prm_batch.h"

#include <stddef.h>

prm_status prm_batch_inverse_kinematics(const prm_model *model, long n, const prm_real *X,
                                        prm_real *q, prm_real *s, long *failed_row)
{
    long i;
    if (failed_row == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_status status = prm_inverse_kinematics(model, X + PRM_N_X * i, q + PRM_N_Q * i,
                                                   s + (3 * PRM_N_Q) * i);
        if (status != PRM_OK) { *failed_row = i; return status; }
    }
    *failed_row = -1;
    return PRM_OK;
}

prm_status prm_batch_jacobian(const prm_model *model, long n, const prm_real *X, prm_real *J0,
                              long *failed_row)
{
    long i;
    if (failed_row == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_status status = prm_jacobian(model, X + PRM_N_X * i, J0 + (PRM_N_Q * PRM_N_X) * i);
        if (status != PRM_OK) { *failed_row = i; return status; }
    }
    *failed_row = -1;
    return PRM_OK;
}

prm_status prm_batch_jacobian_dot_times_xdot(const prm_model *model, long n, const prm_real *X,
                                             const prm_real *Xdot, prm_real *Jdot0_Xdot,
                                             long *failed_row)
{
    long i;
    if (failed_row == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_status status = prm_jacobian_dot_times_xdot(model, X + PRM_N_X * i, Xdot + PRM_N_X * i,
                                                        Jdot0_Xdot + PRM_N_Q * i);
        if (status != PRM_OK) { *failed_row = i; return status; }
    }
    *failed_row = -1;
    return PRM_OK;
}

#if PRM_HAS_POSE_FROM_ROTATION
prm_status prm_batch_pose_from_rotation(const prm_model *model, long n, const prm_real *R,
                                        const prm_real *z, prm_real *X, long *failed_row)
{
    long i;
    if (failed_row == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_status status = prm_pose_from_rotation(model, R + 9 * i, z[i], X + PRM_N_X * i);
        if (status != PRM_OK) { *failed_row = i; return status; }
    }
    *failed_row = -1;
    return PRM_OK;
}
#endif

prm_status prm_batch_mass_matrix(const prm_model *model, long n, const prm_real *X,
                                 const prm_real *theta, prm_real *M, long *failed_row)
{
    long i;
    if (failed_row == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_status status = prm_mass_matrix(model, X + PRM_N_X * i, theta,
                                            M + (PRM_N_X * PRM_N_X) * i);
        if (status != PRM_OK) { *failed_row = i; return status; }
    }
    *failed_row = -1;
    return PRM_OK;
}

prm_status prm_batch_coriolis(const prm_model *model, long n, const prm_real *X,
                              const prm_real *Xdot, const prm_real *theta, prm_real *C,
                              long *failed_row)
{
    long i;
    if (failed_row == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_status status = prm_coriolis(model, X + PRM_N_X * i, Xdot + PRM_N_X * i, theta,
                                         C + (PRM_N_X * PRM_N_X) * i);
        if (status != PRM_OK) { *failed_row = i; return status; }
    }
    *failed_row = -1;
    return PRM_OK;
}

prm_status prm_batch_gravity(const prm_model *model, long n, const prm_real *X,
                             const prm_real *theta, const prm_real *wrench, prm_real *N,
                             long *failed_row)
{
    long i;
    if (failed_row == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_status status = prm_gravity(model, X + PRM_N_X * i, theta, wrench, N + PRM_N_X * i);
        if (status != PRM_OK) { *failed_row = i; return status; }
    }
    *failed_row = -1;
    return PRM_OK;
}

prm_status prm_batch_forward_dynamics_derivatives(const prm_model *model, long n,
                                                  const prm_real *X, const prm_real *Xdot,
                                                  const prm_real *F_X, const prm_real *theta,
                                                  const prm_real *wrench, prm_real *dXddot_dX,
                                                  prm_real *dXddot_dXdot, prm_real *dXddot_dF,
                                                  prm_real *Xddot, long *failed_row)
{
    long i;
    if (failed_row == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_status status = prm_forward_dynamics_derivatives(model, X + PRM_N_X * i,
                                                             Xdot + PRM_N_X * i, F_X + PRM_N_X * i,
                                                             theta, wrench,
                                                             dXddot_dX + PRM_N_X * PRM_N_X * i,
                                                             dXddot_dXdot + PRM_N_X * PRM_N_X * i,
                                                             dXddot_dF + PRM_N_X * PRM_N_X * i,
                                                             Xddot + PRM_N_X * i);
        if (status != PRM_OK) { *failed_row = i; return status; }
    }
    *failed_row = -1;
    return PRM_OK;
}

prm_status prm_batch_actuator_forces_derivatives(const prm_model *model, long n,
                                                 const prm_real *X, const prm_real *F_X,
                                                 prm_real *dtau_dX, prm_real *dtau_dF,
                                                 prm_real *tau_a, prm_real *cond,
                                                 long *failed_row)
{
    long i;
    if (failed_row == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_status status = prm_actuator_forces_derivatives(model, X + PRM_N_X * i,
                                                            F_X + PRM_N_X * i,
                                                            dtau_dX + PRM_N_Q * PRM_N_X * i,
                                                            dtau_dF + PRM_N_Q * PRM_N_X * i,
                                                            tau_a + PRM_N_Q * i, cond + i);
        if (status != PRM_OK) { *failed_row = i; return status; }
    }
    *failed_row = -1;
    return PRM_OK;
}

prm_status prm_batch_bias(const prm_model *model, long n, const prm_real *X, const prm_real *Xdot,
                          const prm_real *theta, const prm_real *wrench, prm_real *h,
                          long *failed_row)
{
    long i;
    if (failed_row == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_status status = prm_bias(model, X + PRM_N_X * i, Xdot + PRM_N_X * i, theta, wrench,
                                     h + PRM_N_X * i);
        if (status != PRM_OK) { *failed_row = i; return status; }
    }
    *failed_row = -1;
    return PRM_OK;
}

prm_status prm_batch_forward_dynamics(const prm_model *model, long n, const prm_real *X,
                                      const prm_real *Xdot, const prm_real *F_X,
                                      const prm_real *theta, const prm_real *wrench,
                                      prm_real *Xddot, long *failed_row)
{
    long i;
    if (failed_row == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_status status = prm_forward_dynamics(model, X + PRM_N_X * i, Xdot + PRM_N_X * i,
                                                 F_X + PRM_N_X * i, theta, wrench,
                                                 Xddot + PRM_N_X * i);
        if (status != PRM_OK) { *failed_row = i; return status; }
    }
    *failed_row = -1;
    return PRM_OK;
}

prm_status prm_batch_regressor(const prm_model *model, long n, const prm_real *X,
                               const prm_real *Xdot, const prm_real *Xdot_r,
                               const prm_real *Xddot_r, prm_real *Y, long *failed_row)
{
    long i;
    if (failed_row == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_status status = prm_regressor(model, X + PRM_N_X * i, Xdot + PRM_N_X * i,
                                          Xdot_r + PRM_N_X * i, Xddot_r + PRM_N_X * i,
                                          Y + (PRM_N_X * PRM_N_THETA) * i);
        if (status != PRM_OK) { *failed_row = i; return status; }
    }
    *failed_row = -1;
    return PRM_OK;
}

prm_status prm_batch_actuator_forces(const prm_model *model, long n, const prm_real *X,
                                     const prm_real *F_X, prm_real *tau_a, prm_real *cond,
                                     long *failed_row)
{
    long i;
    if (failed_row == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_status status = prm_actuator_forces(model, X + PRM_N_X * i, F_X + PRM_N_X * i,
                                                tau_a + PRM_N_Q * i, cond + i);
        if (status != PRM_OK) { *failed_row = i; return status; }
    }
    *failed_row = -1;
    return PRM_OK;
}

prm_status prm_batch_base_regressor(const prm_model *model, long n, const prm_real *X,
                                    const prm_real *Xdot, const prm_real *Xdot_r,
                                    const prm_real *Xddot_r, prm_real *Y_b, long *failed_row)
{
    long i;
    if (failed_row == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_status status = prm_base_regressor(model, X + PRM_N_X * i, Xdot + PRM_N_X * i,
                                               Xdot_r + PRM_N_X * i, Xddot_r + PRM_N_X * i,
                                               Y_b + (PRM_N_X * PRM_N_BASE) * i);
        if (status != PRM_OK) { *failed_row = i; return status; }
    }
    *failed_row = -1;
    return PRM_OK;
}

prm_status prm_batch_forward_kinematics(const prm_model *model, long n, const prm_real *q,
                                        const prm_real *X0, prm_real *X, int *iterations,
                                        prm_real *residual, int *statuses)
{
    long i;
    prm_status worst = PRM_OK;
    if (statuses == NULL || iterations == NULL || residual == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_fk_info info;
        statuses[i] = prm_forward_kinematics(model, q + PRM_N_Q * i, X0 + PRM_N_X * i,
                                             X + PRM_N_X * i, &info);
        iterations[i] = info.iterations;
        residual[i] = info.residual;
        if (statuses[i] != PRM_OK && worst == PRM_OK) worst = (prm_status)statuses[i];
    }
    return worst;
}

prm_status prm_batch_workspace(const prm_model *model, long n, const prm_real *X,
                               prm_real *cond, prm_real *measure, int *statuses)
{
    long i;
    int k;
    prm_status worst = PRM_OK;
    if (statuses == NULL || cond == NULL || measure == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        prm_real q[PRM_N_Q], s[3 * PRM_N_Q], F[PRM_N_X], tau[PRM_N_Q];
        const prm_real *x = X + PRM_N_X * i;
        prm_status status;
        for (k = 0; k < PRM_N_X; ++k) F[k] = PRM_LIT(0.0);
        cond[i] = (prm_real)NAN;
        status = prm_singularity(model, x, measure + 3 * i);
        if (status != PRM_OK) {
            for (k = 0; k < 3; ++k) measure[3 * i + k] = (prm_real)NAN;
            if (status == PRM_ERR_UNSUPPORTED) status = PRM_OK;  /* a model without it */
        }
        if (status == PRM_OK) status = prm_inverse_kinematics(model, x, q, s);
        if (status == PRM_OK) status = prm_actuator_forces(model, x, F, tau, cond + i);
        statuses[i] = status;
        if (status != PRM_OK && worst == PRM_OK) worst = status;
    }
    return worst;
}

const char *prm_generation_id(void) { return PRM_GENERATION_ID; }
