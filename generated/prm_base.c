/* prm_base.c - checked API of the base-parameter kernels (see prm_base.h).
 * Hand-written; copied verbatim into generated/ by `make generate`. */
#include "prm_base.h"
#include "prm_kernels.h"

#include <stddef.h>

static int finite_n(const prm_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) return 0;
    }
    return 1;
}

int prm_base_regressor(const prm_model *model, const prm_real X[3], const prm_real Xdot[3],
                       const prm_real Xdot_r[3], const prm_real Xddot_r[3],
                       prm_real Y_b[3 * PRM_N_BASE])
{
    if (model == NULL || X == NULL || Xdot == NULL || Xdot_r == NULL || Xddot_r == NULL ||
        Y_b == NULL) {
        return PRM_ERR_NULL;
    }
    if (!finite_n(X, 3) || !finite_n(Xdot, 3) || !finite_n(Xdot_r, 3) || !finite_n(Xddot_r, 3)) {
        return PRM_ERR_NONFINITE;
    }
    if (!(PRM_FABS(X[1]) < model->limits.alpha_max)) return PRM_ERR_SINGULAR_ALPHA;
    prm_k_base_regressor(X, Xdot, Xdot_r, Xddot_r, Y_b);
    return finite_n(Y_b, 3 * PRM_N_BASE) ? PRM_OK : PRM_ERR_NONFINITE_OUTPUT;
}

int prm_base_parameters(const prm_model *model, const prm_real *theta,
                        prm_real beta[PRM_N_BASE])
{
    const prm_real *th;
    if (model == NULL || beta == NULL) return PRM_ERR_NULL;
    th = theta != NULL ? theta : model->theta;
    if (!finite_n(th, PRM_N_THETA)) return PRM_ERR_NONFINITE;
    prm_k_base_parameters(th, beta);
    return finite_n(beta, PRM_N_BASE) ? PRM_OK : PRM_ERR_NONFINITE_OUTPUT;
}
