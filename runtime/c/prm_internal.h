/* prm_internal.h - helpers shared by the library's own sources (prm.c, prm_control.c);
 * not part of the API. */
#ifndef PRM_INTERNAL_H
#define PRM_INTERNAL_H

#include "prm.h"

#ifdef __cplusplus
extern "C" {
#endif

/* 1 if the n values are all finite (neither NaN nor infinite), else 0. Inline: it runs on
 * every input of every call (a function call cost 5 % of a controller step on a Cortex-M4). */
static inline int prm_all_finite(const prm_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) return 0;
    }
    return 1;
}

/* PRM_OK, or PRM_ERR_ILL_CONDITIONED where limits.singularity_min > 0 and the Type II or a
 * modelled constraint measure of prm_singularity at the finite X is below it (prm.c): the
 * guard of prm_actuator_forces and of the controller's step. */
prm_status prm_check_singularity(const prm_model *model, const prm_real X[PRM_N_X]);

#ifdef __cplusplus
}
#endif

#endif /* PRM_INTERNAL_H */
