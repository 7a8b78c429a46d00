/* prm_batch.h - batch loops over the checked API (one call per batch), for bindings.
 *
 * Each prm_batch_<name> calls prm_<name> of prm.h or prm_base.h on n states laid out row
 * after row (row i of X at X + PRM_N_X * i, and so on: each argument's size in prm.h); on the
 * first failing row it stores the row in *failed_row and returns its status (else
 * *failed_row = -1 and PRM_OK). theta and wrench are shared by the batch (NULL: the model's,
 * none). The Python binding calls these, with the shapes of prm_meta.json (SIGNATURES), which
 * tests/test_c_layers.py checks against this file. */
#ifndef PRM_BATCH_H
#define PRM_BATCH_H

#include "prm_base.h"

#ifdef __cplusplus
extern "C" {
#endif

prm_status prm_batch_inverse_kinematics(const prm_model *model, long n, const prm_real *X,
                                        prm_real *q, prm_real *s, long *failed_row);
prm_status prm_batch_jacobian(const prm_model *model, long n, const prm_real *X, prm_real *J0,
                              long *failed_row);
prm_status prm_batch_jacobian_dot_times_xdot(const prm_model *model, long n, const prm_real *X,
                                             const prm_real *Xdot, prm_real *Jdot0_Xdot,
                                             long *failed_row);
#if PRM_HAS_POSE_FROM_ROTATION
prm_status prm_batch_pose_from_rotation(const prm_model *model, long n, const prm_real *R,
                                        const prm_real *z, prm_real *X, long *failed_row);
#endif
prm_status prm_batch_mass_matrix(const prm_model *model, long n, const prm_real *X,
                                 const prm_real *theta, prm_real *M, long *failed_row);
prm_status prm_batch_coriolis(const prm_model *model, long n, const prm_real *X,
                              const prm_real *Xdot, const prm_real *theta, prm_real *C,
                              long *failed_row);
prm_status prm_batch_gravity(const prm_model *model, long n, const prm_real *X,
                             const prm_real *theta, const prm_real *wrench, prm_real *N,
                             long *failed_row);
prm_status prm_batch_bias(const prm_model *model, long n, const prm_real *X, const prm_real *Xdot,
                          const prm_real *theta, const prm_real *wrench, prm_real *h,
                          long *failed_row);
prm_status prm_batch_forward_dynamics(const prm_model *model, long n, const prm_real *X,
                                      const prm_real *Xdot, const prm_real *F_X,
                                      const prm_real *theta, const prm_real *wrench,
                                      prm_real *Xddot, long *failed_row);
prm_status prm_batch_regressor(const prm_model *model, long n, const prm_real *X,
                               const prm_real *Xdot, const prm_real *Xdot_r,
                               const prm_real *Xddot_r, prm_real *Y, long *failed_row);
prm_status prm_batch_actuator_forces(const prm_model *model, long n, const prm_real *X,
                                     const prm_real *F_X, prm_real *tau_a, prm_real *cond,
                                     long *failed_row);
prm_status prm_batch_base_regressor(const prm_model *model, long n, const prm_real *X,
                                    const prm_real *Xdot, const prm_real *Xdot_r,
                                    const prm_real *Xddot_r, prm_real *Y_b, long *failed_row);
/* Every output is required (unlike the one-state functions' Xddot, tau_a, cond);
 * PRM_ERR_UNSUPPORTED (failed_row 0) unless PRM_HAS_DERIVATIVES. */
prm_status prm_batch_forward_dynamics_derivatives(const prm_model *model, long n,
                                                  const prm_real *X, const prm_real *Xdot,
                                                  const prm_real *F_X, const prm_real *theta,
                                                  const prm_real *wrench, prm_real *dXddot_dX,
                                                  prm_real *dXddot_dXdot, prm_real *dXddot_dF,
                                                  prm_real *Xddot, long *failed_row);
prm_status prm_batch_actuator_forces_derivatives(const prm_model *model, long n,
                                                 const prm_real *X, const prm_real *F_X,
                                                 prm_real *dtau_dX, prm_real *dtau_dF,
                                                 prm_real *tau_a, prm_real *cond,
                                                 long *failed_row);
/* Forward kinematics reports every row's status: one failed row does not stop the
 * batch; returns the first failing status (PRM_OK if none). */
prm_status prm_batch_forward_kinematics(const prm_model *model, long n, const prm_real *q,
                                        const prm_real *X0, prm_real *X, int *iterations,
                                        prm_real *residual, int *statuses);
/* Whether each pose is in the workspace, every row's status reported (like forward
 * kinematics): statuses[i] is that of prm_inverse_kinematics (workspace box, margins,
 * strokes), then of prm_actuator_forces at F_X = 0 (limits.cond_max on J0^T J0, and
 * limits.singularity_min), cond[i] its condition estimate (NaN where not reached), and
 * measure[3 i..3 i + 2] prm_singularity's measures (NaN where it failed). Returns the first
 * failing status (PRM_OK if none). */
prm_status prm_batch_workspace(const prm_model *model, long n, const prm_real *X,
                               prm_real *cond, prm_real *measure, int *statuses);
/* PRM_GENERATION_ID (prm_config.h) of the generation this library was compiled from. */
const char *prm_generation_id(void);

#ifdef __cplusplus
}
#endif

#endif /* PRM_BATCH_H */
