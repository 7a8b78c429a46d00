/* prm.c - checked C API over the generated kernels (see prm.h).
 * Hand-written; copied verbatim into generated/ by `make generate`. */
#include "prm.h"
#include "prm_kernels.h"

#include <stddef.h>

#ifdef PRM_SINGLE
#define PRM_ROTATION_TOL 1e-4f
#else
#define PRM_ROTATION_TOL 1e-6
#endif

static int all_finite(const prm_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) return 0;
    }
    return 1;
}

/* Checks shared by every function that takes a pose X. */
static int check_pose(const prm_model *model, const prm_real *X)
{
    if (model == NULL || X == NULL) return PRM_ERR_NULL;
    if (!all_finite(X, 3)) return PRM_ERR_NONFINITE;
    if (!(PRM_FABS(X[1]) < model->limits.alpha_max)) return PRM_ERR_SINGULAR_ALPHA;
    return PRM_OK;
}

static int check_vector(const prm_real *v, int n)
{
    if (v == NULL) return PRM_ERR_NULL;
    return all_finite(v, n) ? PRM_OK : PRM_ERR_NONFINITE;
}

/* theta/wrench: NULL selects the default; otherwise it must be finite. */
static int resolve_optional(const prm_real *given, const prm_real *fallback, int n,
                            const prm_real **out)
{
    *out = given != NULL ? given : fallback;
    return all_finite(*out, n) ? PRM_OK : PRM_ERR_NONFINITE;
}

static const prm_real *zero_wrench(prm_real buf[6])
{
    int i;
    for (i = 0; i < 6; ++i) buf[i] = PRM_LIT(0.0);
    return buf;
}

static int finish(const prm_real *out, int n)
{
    return all_finite(out, n) ? PRM_OK : PRM_ERR_NONFINITE_OUTPUT;
}

#define TRY(expr) do { int status_ = (expr); if (status_ != PRM_OK) return status_; } while (0)

prm_model prm_model_default(void)
{
    prm_model model = PRM_MODEL_INIT;
    return model;
}

const char *prm_status_string(int status)
{
    switch (status) {
    case PRM_OK: return "ok";
    case PRM_ERR_NULL: return "a required pointer is NULL";
    case PRM_ERR_NONFINITE: return "an input is NaN or infinite";
    case PRM_ERR_SINGULAR_ALPHA: return "|alpha| is at or beyond limits.alpha_max";
    case PRM_ERR_ILL_CONDITIONED: return "ill-conditioned: cond(J0^T J0) above limits.cond_max";
    case PRM_ERR_NO_CONVERGENCE: return "forward kinematics did not converge";
    case PRM_ERR_STROKE: return "a limb length is outside the actuator stroke";
    case PRM_ERR_DOMAIN: return "an argument is outside its domain";
    case PRM_ERR_NONFINITE_OUTPUT: return "the result is not finite";
    case PRM_ERR_SATURATED: return "an actuator force exceeded force_max";
    default: return "unknown status";
    }
}

static int check_stroke(const prm_model *model, const prm_real q[4])
{
    int i;
    for (i = 0; i < 4; ++i) {
        if (!(q[i] >= model->limits.stroke_min && q[i] <= model->limits.stroke_max)) {
            return PRM_ERR_STROKE;
        }
    }
    return PRM_OK;
}

int prm_inverse_kinematics(const prm_model *model, const prm_real X[3], prm_real q[4],
                           prm_real s[12])
{
    TRY(check_pose(model, X));
    if (q == NULL || s == NULL) return PRM_ERR_NULL;
    prm_k_inverse_kinematics(X, q, s);
    TRY(finish(q, 4));
    TRY(finish(s, 12));
    return check_stroke(model, q);
}

int prm_jacobian(const prm_model *model, const prm_real X[3], prm_real J0[12])
{
    TRY(check_pose(model, X));
    if (J0 == NULL) return PRM_ERR_NULL;
    prm_k_jacobian(X, J0);
    return finish(J0, 12);
}

int prm_jacobian_dot_times_xdot(const prm_model *model, const prm_real X[3],
                                const prm_real Xdot[3], prm_real Jdot0_Xdot[4])
{
    TRY(check_pose(model, X));
    TRY(check_vector(Xdot, 3));
    if (Jdot0_Xdot == NULL) return PRM_ERR_NULL;
    prm_k_jacobian_dot_times_xdot(X, Xdot, Jdot0_Xdot);
    return finish(Jdot0_Xdot, 4);
}

int prm_pose_from_rotation(const prm_model *model, const prm_real R[9], prm_real z,
                           prm_real X[3])
{
    int i, j, k;
    prm_real zz[1];
    if (model == NULL || X == NULL) return PRM_ERR_NULL;
    TRY(check_vector(R, 9));
    if (!isfinite(z)) return PRM_ERR_NONFINITE;
    /* R must be a rotation of the form Rx(alpha) Ry(beta): orthonormal with R[0][1] = 0. */
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            prm_real dot = PRM_LIT(0.0);
            for (k = 0; k < 3; ++k) dot += R[3 * k + i] * R[3 * k + j];
            if (PRM_FABS(dot - (i == j ? PRM_LIT(1.0) : PRM_LIT(0.0))) > PRM_ROTATION_TOL) {
                return PRM_ERR_DOMAIN;
            }
        }
    }
    if (PRM_FABS(R[1]) > PRM_ROTATION_TOL) return PRM_ERR_DOMAIN;
    zz[0] = z;
    prm_k_pose_from_rotation(R, zz, X);
    TRY(finish(X, 3));
    return PRM_FABS(X[1]) < model->limits.alpha_max ? PRM_OK : PRM_ERR_SINGULAR_ALPHA;
}

/* Solve A x = b for a symmetric positive definite 3x3 A (Cholesky); 0 if A is not SPD. */
static int solve_spd3(const prm_real A[9], const prm_real b[3], prm_real x[3])
{
    prm_real l00, l10, l11, l20, l21, l22, y0, y1, y2, d;
    d = A[0];
    if (!(d > PRM_LIT(0.0))) return 0;
    l00 = PRM_SQRT(d);
    l10 = A[3] / l00;
    l20 = A[6] / l00;
    d = A[4] - l10 * l10;
    if (!(d > PRM_LIT(0.0))) return 0;
    l11 = PRM_SQRT(d);
    l21 = (A[7] - l20 * l10) / l11;
    d = A[8] - l20 * l20 - l21 * l21;
    if (!(d > PRM_LIT(0.0))) return 0;
    l22 = PRM_SQRT(d);
    y0 = b[0] / l00;
    y1 = (b[1] - l10 * y0) / l11;
    y2 = (b[2] - l20 * y0 - l21 * y1) / l22;
    x[2] = y2 / l22;
    x[1] = (y1 - l21 * x[2]) / l11;
    x[0] = (y0 - l10 * x[1] - l20 * x[2]) / l00;
    return 1;
}

static prm_real norm(const prm_real *v, int n)
{
    prm_real acc = PRM_LIT(0.0);
    int i;
    for (i = 0; i < n; ++i) acc += v[i] * v[i];
    return PRM_SQRT(acc);
}

int prm_forward_kinematics(const prm_model *model, const prm_real q[4], const prm_real X0[3],
                           prm_real X[3], prm_fk_info *info)
{
    prm_real qk[4], s[12], J[12], r[4], A[9], g[3], dx[3];
    int it, i, j, k, status = PRM_ERR_NO_CONVERGENCE;
    TRY(check_pose(model, X0));
    TRY(check_vector(q, 4));
    if (X == NULL) return PRM_ERR_NULL;
    TRY(check_stroke(model, q));
    for (i = 0; i < 3; ++i) X[i] = X0[i];
    if (info != NULL) {
        info->iterations = 0;
        info->residual = PRM_LIT(0.0);
    }
    /* Gauss-Newton on q(X) = q: 4 equations, 3 unknowns, J0 = dq/dX. */
    for (it = 1; it <= model->limits.fk_max_iterations; ++it) {
        prm_k_inverse_kinematics(X, qk, s);
        prm_k_jacobian(X, J);
        for (i = 0; i < 4; ++i) r[i] = q[i] - qk[i];
        for (i = 0; i < 3; ++i) {
            g[i] = PRM_LIT(0.0);
            for (k = 0; k < 4; ++k) g[i] += J[3 * k + i] * r[k];
            for (j = 0; j < 3; ++j) {
                A[3 * i + j] = PRM_LIT(0.0);
                for (k = 0; k < 4; ++k) A[3 * i + j] += J[3 * k + i] * J[3 * k + j];
            }
        }
        if (!solve_spd3(A, g, dx) || !all_finite(dx, 3)) break;
        for (i = 0; i < 3; ++i) X[i] += dx[i];
        if (info != NULL) info->iterations = it;
        if (!all_finite(X, 3) || !(PRM_FABS(X[1]) < model->limits.alpha_max)) break;
        if (norm(dx, 3) < model->limits.fk_tolerance) break;
    }
    if (all_finite(X, 3) && PRM_FABS(X[1]) < model->limits.alpha_max) {
        prm_k_inverse_kinematics(X, qk, s);
        for (i = 0; i < 4; ++i) r[i] = q[i] - qk[i];
        if (info != NULL) info->residual = norm(r, 4);
        if (all_finite(r, 4) && norm(r, 4) <= model->limits.fk_residual_max) status = PRM_OK;
    }
    return status;
}

int prm_mass_matrix(const prm_model *model, const prm_real X[3], const prm_real *theta,
                    prm_real M[9])
{
    const prm_real *th;
    TRY(check_pose(model, X));
    TRY(resolve_optional(theta, model->theta, PRM_N_THETA, &th));
    if (M == NULL) return PRM_ERR_NULL;
    prm_k_mass_matrix(X, th, M);
    return finish(M, 9);
}

int prm_coriolis(const prm_model *model, const prm_real X[3], const prm_real Xdot[3],
                 const prm_real *theta, prm_real C[9])
{
    const prm_real *th;
    TRY(check_pose(model, X));
    TRY(check_vector(Xdot, 3));
    TRY(resolve_optional(theta, model->theta, PRM_N_THETA, &th));
    if (C == NULL) return PRM_ERR_NULL;
    prm_k_coriolis(X, Xdot, th, C);
    return finish(C, 9);
}

int prm_gravity(const prm_model *model, const prm_real X[3], const prm_real *theta,
                const prm_real *wrench, prm_real N[3])
{
    const prm_real *th, *wr;
    prm_real zero[6];
    TRY(check_pose(model, X));
    TRY(resolve_optional(theta, model->theta, PRM_N_THETA, &th));
    TRY(resolve_optional(wrench, zero_wrench(zero), 6, &wr));
    if (N == NULL) return PRM_ERR_NULL;
    prm_k_gravity(X, th, wr, N);
    return finish(N, 3);
}

int prm_bias(const prm_model *model, const prm_real X[3], const prm_real Xdot[3],
             const prm_real *theta, const prm_real *wrench, prm_real h[3])
{
    const prm_real *th, *wr;
    prm_real zero[6];
    TRY(check_pose(model, X));
    TRY(check_vector(Xdot, 3));
    TRY(resolve_optional(theta, model->theta, PRM_N_THETA, &th));
    TRY(resolve_optional(wrench, zero_wrench(zero), 6, &wr));
    if (h == NULL) return PRM_ERR_NULL;
    prm_k_bias(X, Xdot, th, wr, h);
    return finish(h, 3);
}

int prm_forward_dynamics(const prm_model *model, const prm_real X[3], const prm_real Xdot[3],
                         const prm_real F_X[3], const prm_real *theta, const prm_real *wrench,
                         prm_real Xddot[3])
{
    const prm_real *th, *wr;
    prm_real zero[6];
    TRY(check_pose(model, X));
    TRY(check_vector(Xdot, 3));
    TRY(check_vector(F_X, 3));
    TRY(resolve_optional(theta, model->theta, PRM_N_THETA, &th));
    TRY(resolve_optional(wrench, zero_wrench(zero), 6, &wr));
    if (Xddot == NULL) return PRM_ERR_NULL;
    prm_k_forward_dynamics(X, Xdot, F_X, th, wr, Xddot);
    return finish(Xddot, 3);
}

int prm_regressor(const prm_model *model, const prm_real X[3], const prm_real Xdot[3],
                  const prm_real Xdot_r[3], const prm_real Xddot_r[3],
                  prm_real Y[3 * PRM_N_THETA])
{
    TRY(check_pose(model, X));
    TRY(check_vector(Xdot, 3));
    TRY(check_vector(Xdot_r, 3));
    TRY(check_vector(Xddot_r, 3));
    if (Y == NULL) return PRM_ERR_NULL;
    prm_k_regressor(X, Xdot, Xdot_r, Xddot_r, Y);
    return finish(Y, 3 * PRM_N_THETA);
}

int prm_actuator_forces(const prm_model *model, const prm_real X[3], const prm_real F_X[3],
                        prm_real tau_a[4], prm_real *cond)
{
    prm_real c[1];
    TRY(check_pose(model, X));
    TRY(check_vector(F_X, 3));
    if (tau_a == NULL) return PRM_ERR_NULL;
    prm_k_actuator_forces(X, F_X, tau_a, c);
    if (cond != NULL) *cond = c[0];
    if (!(c[0] <= model->limits.cond_max)) return PRM_ERR_ILL_CONDITIONED;
    return finish(tau_a, 4);
}
