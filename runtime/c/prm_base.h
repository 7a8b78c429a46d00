/* prm_base.h - base (identifiable) inertial parameters.
 *
 * Only PRM_N_BASE combinations beta = P theta of the 36 parameters are identifiable; the
 * reduced regressor Y_b (PRM_N_X x PRM_N_BASE) satisfies Y_b beta = Y theta exactly. The
 * combinations are listed in prm_config.h. Same conventions and statuses as prm.h
 * (implemented in prm.c, with the same checks as prm_regressor). */
#ifndef PRM_BASE_H
#define PRM_BASE_H

#include "prm.h"

#ifdef __cplusplus
extern "C" {
#endif

prm_status prm_base_regressor(const prm_model *model, const prm_real X[PRM_N_X],
                              const prm_real Xdot[PRM_N_X], const prm_real Xdot_r[PRM_N_X],
                              const prm_real Xddot_r[PRM_N_X], prm_real Y_b[PRM_N_X * PRM_N_BASE]);
/* beta = P theta; theta NULL selects model->theta. */
prm_status prm_base_parameters(const prm_model *model, const prm_real *theta,
                               prm_real beta[PRM_N_BASE]);

#ifdef __cplusplus
}
#endif

#endif /* PRM_BASE_H */
