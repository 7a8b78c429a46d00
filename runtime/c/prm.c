/* prm.c - checked C API over the generated kernels (see prm.h).
 * Hand-written; copied verbatim into generated/ by `make generate`. */
#include "prm.h"
#include "prm_base.h"
#include "prm_internal.h"
#include "prm_kernels.h"

#include <stddef.h>

#ifdef PRM_SINGLE
#define PRM_ROTATION_TOL 1e-4f
#define PRM_FLOOR floorf
#else
#define PRM_ROTATION_TOL 1e-6
#define PRM_FLOOR floor
#endif

/* The largest usable alpha_max is below pi/2 (in float this literal rounds to just above
 * pi/2, and the test is strict). */
#define PRM_HALF_PI PRM_LIT(1.5707963267948966)
#define PRM_TWO_PI PRM_LIT(6.283185307179586)
#define PRM_PI PRM_LIT(3.141592653589793)
/* Step halvings per forward-kinematics iteration before it gives up on a step. */
#define PRM_FK_HALVINGS 40
/* Shortest limb length at which the limb still has a direction: sqrt(eps) times the length
 * scale of the geometry (r_a + r_b for the 2RPU-2SPR; prm_config.h). */
#define PRM_LIMB_MIN (PRM_SQRT(PRM_EPS) * (prm_real)(PRM_LIMB_SCALE))
/* Sizes (prm_config.h): task coordinates, actuators. */
#define NX PRM_N_X
#define NQ PRM_N_Q

#define TRY(expr) \
    do { prm_status status_ = (expr); if (status_ != PRM_OK) return status_; } while (0)

/* Which actuated coordinates are lengths (m: 0 <= stroke_min, the zero-length check) and
 * which are angles (rad: a crank's, any stroke); prm_config.h. */
static const int q_is_length[NQ] = PRM_Q_IS_LENGTH_INIT;
#if PRM_N_MARGINS > 0
/* The pose's margins (prm_k_margins): each one's limb and kind (0: a real solution,
 * 1: a passive-joint limit); prm_config.h. */
static const int margin_kind[PRM_N_MARGINS] = PRM_MARGIN_KIND_INIT;
static const int margin_limb[PRM_N_MARGINS] = PRM_MARGIN_LIMB_INIT;
#endif

/* The limits must be usable; NaN fails every comparison below. */
static prm_status check_limits(const prm_model *model)
{
    const prm_limits *l;
    if (model == NULL) return PRM_ERR_NULL;
    l = &model->limits;
#if PRM_HAS_ALPHA_MAX
    if (!(l->alpha_max > PRM_LIT(0.0) && l->alpha_max < PRM_HALF_PI)) return PRM_ERR_DOMAIN;
#else
    {
        int i;  /* the workspace box: lower < upper (either may be infinite), no NaN */
        for (i = 0; i < NX; ++i) {
            if (!(l->X_min[i] < l->X_max[i])) return PRM_ERR_DOMAIN;
        }
    }
#endif
    if (!(l->cond_max >= PRM_LIT(1.0))) return PRM_ERR_DOMAIN;
    if (!(l->singularity_min >= PRM_LIT(0.0))) return PRM_ERR_DOMAIN;
    {
        int i;  /* every actuator's own stroke */
        for (i = 0; i < NQ; ++i) {
            if (!(isfinite(l->stroke_min[i]) &&
                  (!q_is_length[i] || l->stroke_min[i] >= PRM_LIT(0.0)) &&
                  l->stroke_max[i] > l->stroke_min[i])) {
                return PRM_ERR_DOMAIN;
            }
        }
    }
    if (!(isfinite(l->fk_tolerance) && l->fk_tolerance >= PRM_LIT(0.0))) return PRM_ERR_DOMAIN;
    if (!(isfinite(l->fk_residual_max) && l->fk_residual_max >= PRM_LIT(0.0))) {
        return PRM_ERR_DOMAIN;
    }
    if (l->fk_max_iterations < 0) return PRM_ERR_DOMAIN;
    return PRM_OK;
}

static prm_status check_stroke(const prm_model *model, const prm_real q[NQ])
{
    int i;
    for (i = 0; i < NQ; ++i) {
        if (!(q[i] >= model->limits.stroke_min[i] && q[i] <= model->limits.stroke_max[i])) {
            return PRM_ERR_STROKE;
        }
    }
    return PRM_OK;
}

/* The task coordinates inside their bounds: |alpha| < alpha_max (the 2RPU-2SPR), or the
 * workspace box X_min <= X <= X_max of a description's coordinate ranges. */
static prm_status check_coordinates(const prm_limits *l, const prm_real X[NX])
{
#if PRM_HAS_ALPHA_MAX
    if (!(PRM_FABS(X[PRM_ALPHA_INDEX]) < l->alpha_max)) return PRM_ERR_SINGULAR_ALPHA;
#endif
#if PRM_WORKSPACE_BOX
    int i;
    for (i = 0; i < NX; ++i) {
        if (!(X[i] >= l->X_min[i] && X[i] <= l->X_max[i])) return PRM_ERR_WORKSPACE;
    }
#endif
    (void)l;
    (void)X;
    return PRM_OK;
}

/* A finite pose: |alpha| < alpha_max (or inside the box), then (q, s receive the inverse
 * kinematics) every limb length within its own stroke if `stroke`, else merely finite: a pose so
 * far away that a limb length overflows would make the kernels divide by infinity and return
 * silent zeros.
 * Finally no limb may be (numerically) of zero length: its direction s_i = L_i / d_i would
 * be rounding noise. The limits must have been checked. */
/* The pose's margins, in their order: the first negative (or NaN) one gives its status,
 * PRM_ERR_NO_SOLUTION (a limb's inverse kinematics has no real solution: its q would be NaN)
 * or PRM_ERR_JOINT_LIMIT (a passive joint beyond its limit). */
static prm_status check_margins(const prm_real X[NX])
{
#if PRM_N_MARGINS > 0
    prm_real m[PRM_N_MARGINS];
    int k;
    prm_k_margins(X, m);
    for (k = 0; k < PRM_N_MARGINS; ++k) {
        if (!(m[k] >= PRM_LIT(0.0))) {
            return margin_kind[k] ? PRM_ERR_JOINT_LIMIT : PRM_ERR_NO_SOLUTION;
        }
    }
#endif
    (void)X;
    return PRM_OK;
}

static prm_status check_workspace(const prm_model *model, const prm_real X[NX], prm_real q[NQ],
                                  prm_real s[3 * NQ], int stroke)
{
    int i;
    TRY(check_coordinates(&model->limits, X));
    TRY(check_margins(X));
    prm_k_inverse_kinematics(X, q, s);
    if (stroke) {
        TRY(check_stroke(model, q));
    } else if (!prm_all_finite(q, NQ) || !prm_all_finite(s, 3 * NQ)) {
        return PRM_ERR_NONFINITE_OUTPUT;
    }
    for (i = 0; i < NQ; ++i) {
        if (q_is_length[i] && !(q[i] > PRM_LIMB_MIN)) return PRM_ERR_DOMAIN;
    }
    return PRM_OK;
}

/* Limits, then a finite pose with |alpha| < alpha_max and finite limb lengths. */
static prm_status check_pose(const prm_model *model, const prm_real *X)
{
    prm_real q[NQ], s[3 * NQ];
    prm_status status = check_limits(model);
    if (status != PRM_OK) return status;
    if (!prm_all_finite(X, NX)) return PRM_ERR_NONFINITE;
    return check_workspace(model, X, q, s, 0);
}

static prm_status check_vector(const prm_real *v, int n)
{
    return prm_all_finite(v, n) ? PRM_OK : PRM_ERR_NONFINITE;
}

/* theta/wrench: NULL selects the default; otherwise it must be finite. */
static prm_status resolve_optional(const prm_real *given, const prm_real *fallback, int n,
                                   const prm_real **out)
{
    *out = given != NULL ? given : fallback;
    return prm_all_finite(*out, n) ? PRM_OK : PRM_ERR_NONFINITE;
}

static const prm_real *zero_wrench(prm_real buf[6])
{
    int i;
    for (i = 0; i < 6; ++i) buf[i] = PRM_LIT(0.0);
    return buf;
}

static prm_status finish(const prm_real *out, int n)
{
    return prm_all_finite(out, n) ? PRM_OK : PRM_ERR_NONFINITE_OUTPUT;
}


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
    case PRM_ERR_SINGULAR_ALPHA:
        return "|alpha| is at or beyond limits.alpha_max (tan and sec are singular at pi/2)";
    case PRM_ERR_ILL_CONDITIONED:
        return "ill-conditioned: J0^T J0 or M is singular, not positive definite, or its "
               "condition estimate is above limits.cond_max (or a singularity measure is "
               "below limits.singularity_min)";
    case PRM_ERR_NO_CONVERGENCE: return "forward kinematics did not converge";
    case PRM_ERR_STROKE: return "a limb length is outside the actuator stroke";
    case PRM_ERR_DOMAIN: return "an argument or a limit is outside its domain";
    case PRM_ERR_NONFINITE_OUTPUT: return "the result is not finite (overflow)";
    case PRM_ERR_SATURATED: return "an actuator force exceeded force_max";
    case PRM_ERR_INTERRUPTED: return "the run was interrupted";
    case PRM_ERR_WORKSPACE:
        return "a task coordinate is outside the workspace box [limits.X_min, limits.X_max]";
    case PRM_ERR_UNSUPPORTED: return "this robot's model does not have this function";
    case PRM_ERR_NO_SOLUTION:
        return "a limb's inverse kinematics has no real solution at the pose (it cannot reach)";
    case PRM_ERR_JOINT_LIMIT: return "a passive joint is beyond its limit at the pose";
    case PRM_ERR_INFEASIBLE:
        return "no actuator efforts within their limits produce the task force";
    case PRM_ERR_ITERATION_LIMIT:
        return "the force distribution reached its iteration limit";
    default: return "unknown status";
    }
}

prm_status prm_check_model(const prm_model *model)
{
    TRY(check_limits(model));
    return check_vector(model->theta, PRM_N_THETA);
}

prm_status prm_inverse_kinematics(const prm_model *model, const prm_real X[PRM_N_X],
                                  prm_real q[PRM_N_Q], prm_real s[3 * PRM_N_Q])
{
    if (model == NULL || X == NULL || q == NULL || s == NULL) return PRM_ERR_NULL;
    TRY(check_limits(model));
    TRY(check_vector(X, NX));
    TRY(check_workspace(model, X, q, s, 1));
    TRY(finish(q, NQ));
    return finish(s, 3 * NQ);
}

prm_status prm_margins(const prm_model *model, const prm_real X[PRM_N_X],
                       prm_real margin[PRM_MARGINS_SIZE])
{
    if (model == NULL || X == NULL || margin == NULL) return PRM_ERR_NULL;
    TRY(check_limits(model));
    TRY(check_vector(X, NX));
#if PRM_N_MARGINS > 0
    {
        int k, j;
        prm_k_margins(X, margin);
        /* A limit's expression means nothing for a limb with no real solution (it is NaN
         * there): NaN on purpose, so that the limb's real margin alone says why. */
        for (k = 0; k < PRM_N_MARGINS; ++k) {
            if (margin_kind[k] || margin[k] >= PRM_LIT(0.0)) continue;
            TRY(finish(&margin[k], 1));
            for (j = 0; j < PRM_N_MARGINS; ++j) {
                if (margin_kind[j] && margin_limb[j] == margin_limb[k]) margin[j] = (prm_real)NAN;
            }
        }
        for (k = 0; k < PRM_N_MARGINS; ++k) {
            if (!margin_kind[k] || margin[k] == margin[k]) TRY(finish(&margin[k], 1));
        }
        return PRM_OK;
    }
#else
    margin[0] = PRM_LIT(0.0);  /* no margins: nothing can fail */
    return PRM_OK;
#endif
}

prm_status prm_jacobian(const prm_model *model, const prm_real X[PRM_N_X],
                        prm_real J0[PRM_N_Q * PRM_N_X])
{
    if (model == NULL || X == NULL || J0 == NULL) return PRM_ERR_NULL;
    TRY(check_pose(model, X));
    prm_k_jacobian(X, J0);
    return finish(J0, NQ * NX);
}

prm_status prm_jacobian_dot_times_xdot(const prm_model *model, const prm_real X[PRM_N_X],
                                       const prm_real Xdot[PRM_N_X], prm_real Jdot0_Xdot[PRM_N_Q])
{
    if (model == NULL || X == NULL || Xdot == NULL || Jdot0_Xdot == NULL) return PRM_ERR_NULL;
    TRY(check_limits(model));
    TRY(check_vector(X, NX));
    TRY(check_vector(Xdot, NX));
    TRY(check_pose(model, X));
    prm_k_jacobian_dot_times_xdot(X, Xdot, Jdot0_Xdot);
    return finish(Jdot0_Xdot, NQ);
}

prm_status prm_joint_points(const prm_model *model, const prm_real X[PRM_N_X],
                            prm_real points[3 * PRM_N_JOINT_POINTS])
{
    if (model == NULL || X == NULL || points == NULL) return PRM_ERR_NULL;
    TRY(check_pose(model, X));
    prm_k_joint_points(X, points);
    return finish(points, 3 * PRM_N_JOINT_POINTS);
}

prm_status prm_pose_from_rotation(const prm_model *model, const prm_real R[9], prm_real z,
                                  prm_real X[PRM_N_X])
{
#if PRM_HAS_POSE_FROM_ROTATION
    int i, j, k;
    prm_real zz[1];
    if (model == NULL || R == NULL || X == NULL) return PRM_ERR_NULL;
    TRY(check_limits(model));
    TRY(check_vector(R, 9));
    /* R must be a rotation of the form Rx(alpha) Ry(beta): orthonormal with R[0][1] = 0
     * (PRM_ERR_DOMAIN, before a non-finite z: the order of prm.h). */
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            prm_real dot = PRM_LIT(0.0);
            for (k = 0; k < 3; ++k) dot += R[3 * k + i] * R[3 * k + j];
            if (!(PRM_FABS(dot - (i == j ? PRM_LIT(1.0) : PRM_LIT(0.0))) <= PRM_ROTATION_TOL)) {
                return PRM_ERR_DOMAIN;
            }
        }
    }
    if (!(PRM_FABS(R[1]) <= PRM_ROTATION_TOL)) return PRM_ERR_DOMAIN;
    /* ... and proper: an orthonormal R with det -1 is a reflection, no pose (found by the
     * fuzzer's result oracle, at beta = -pi/2 with two entries negated). */
    if (!(R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6])
          + R[2] * (R[3] * R[7] - R[4] * R[6]) > PRM_LIT(0.0))) {
        return PRM_ERR_DOMAIN;
    }
    if (!isfinite(z)) return PRM_ERR_NONFINITE;
    zz[0] = z;
    prm_k_pose_from_rotation(R, zz, X);
    TRY(finish(X, NX));
    return check_pose(model, X);
#else
    (void)model;
    (void)R;
    (void)z;
    (void)X;
    return PRM_ERR_UNSUPPORTED;  /* the description has no [pose] from_rotation */
#endif
}

/* Cholesky factor (lower, row-major) of the symmetric NX x NX A, from its lower triangle;
 * 0 unless every pivot is positive (NaN fails). The sums run in index order, so for NX = 3
 * this is the unrolled factorisation of before, operation for operation. */
static int cholesky(const prm_real A[NX * NX], prm_real L[NX * NX])
{
    prm_real d;
    int i, j, k;
    for (j = 0; j < NX; ++j) {
        d = A[NX * j + j];
        for (k = 0; k < j; ++k) d -= L[NX * j + k] * L[NX * j + k];
        if (!(d > PRM_LIT(0.0))) return 0;
        L[NX * j + j] = PRM_SQRT(d);
        for (i = j + 1; i < NX; ++i) {
            d = A[NX * i + j];
            for (k = 0; k < j; ++k) d -= L[NX * i + k] * L[NX * j + k];
            L[NX * i + j] = d / L[NX * j + j];
            L[NX * j + i] = PRM_LIT(0.0);
        }
    }
    return 1;
}

/* x = (L L^T)^-1 b */
static void cholesky_solve(const prm_real L[NX * NX], const prm_real b[NX], prm_real x[NX])
{
    prm_real y[NX], acc;
    int i, k;
    for (i = 0; i < NX; ++i) {
        acc = b[i];
        for (k = 0; k < i; ++k) acc -= L[NX * i + k] * y[k];
        y[i] = acc / L[NX * i + i];
    }
    for (i = NX - 1; i >= 0; --i) {
        acc = y[i];
        for (k = i + 1; k < NX; ++k) acc -= L[NX * k + i] * x[k];
        x[i] = acc / L[NX * i + i];
    }
}

/* x = A^-1 b for a symmetric A that must be finite, positive definite and have a Frobenius
 * condition estimate ||A||_F ||A^-1||_F <= cond_max (written to *cond when not NULL; +Inf
 * when A is not positive definite). A is scaled by its largest |entry| first, so a huge or
 * a tiny (denormal) A neither overflows nor underflows in the factorisation; x itself may
 * still overflow, which the caller detects. PRM_ERR_ILL_CONDITIONED otherwise. */
static prm_status solve_spd(const prm_real A[NX * NX], const prm_real b[NX], prm_real cond_max,
                            prm_real x[NX], prm_real *cond, prm_real *inverse)
{
    prm_real scale = PRM_LIT(0.0), As[NX * NX], L[NX * NX], col[NX], e[NX];
    prm_real norm_a = PRM_LIT(0.0), norm_inv = PRM_LIT(0.0), c;
    int i, j;
    if (cond != NULL) *cond = (prm_real)HUGE_VAL;
    if (!prm_all_finite(A, NX * NX)) return PRM_ERR_ILL_CONDITIONED;
    for (i = 0; i < NX * NX; ++i) {
        if (PRM_FABS(A[i]) > scale) scale = PRM_FABS(A[i]);
    }
    if (!(scale > PRM_LIT(0.0))) return PRM_ERR_ILL_CONDITIONED;
    for (i = 0; i < NX * NX; ++i) {
        As[i] = A[i] / scale;
        norm_a += As[i] * As[i];
    }
    if (!cholesky(As, L)) return PRM_ERR_ILL_CONDITIONED;
    for (j = 0; j < NX; ++j) {  /* columns of As^-1 */
        for (i = 0; i < NX; ++i) e[i] = i == j ? PRM_LIT(1.0) : PRM_LIT(0.0);
        cholesky_solve(L, e, col);
        for (i = 0; i < NX; ++i) norm_inv += col[i] * col[i];
        if (inverse != NULL) {  /* A^-1 = As^-1 / scale, symmetric */
            for (i = 0; i < NX; ++i) inverse[NX * i + j] = col[i] / scale;
        }
    }
    c = PRM_SQRT(norm_a) * PRM_SQRT(norm_inv);
    if (!isfinite(c)) c = (prm_real)HUGE_VAL;
    if (cond != NULL) *cond = c;
    if (!(c <= cond_max)) return PRM_ERR_ILL_CONDITIONED;
    cholesky_solve(L, b, x);
    for (i = 0; i < NX; ++i) x[i] /= scale;
    return PRM_OK;
}

static prm_real norm(const prm_real *v, int n)
{
    prm_real acc = PRM_LIT(0.0);
    int i;
    for (i = 0; i < n; ++i) acc += v[i] * v[i];
    return PRM_SQRT(acc);
}

/* |q - q(X)|, +Inf when it is not finite; qk receives q(X). */
static prm_real fk_residual(const prm_real q[NQ], const prm_real X[NX], prm_real qk[NQ])
{
    prm_real s[3 * NQ], r[NQ], res;
    int i;
    prm_k_inverse_kinematics(X, qk, s);
    for (i = 0; i < NQ; ++i) r[i] = q[i] - qk[i];
    res = norm(r, NQ);
    return isfinite(res) ? res : (prm_real)HUGE_VAL;
}

/* J0^T J0 and J0^T r at X. */
static void normal_equations(const prm_real X[NX], const prm_real r[NQ], prm_real A[NX * NX],
                             prm_real g[NX])
{
    prm_real J[NQ * NX];
    int i, j, k;
    prm_k_jacobian(X, J);
    for (i = 0; i < NX; ++i) {
        g[i] = PRM_LIT(0.0);
        for (k = 0; k < NQ; ++k) g[i] += J[NX * k + i] * r[k];
        for (j = 0; j < NX; ++j) {
            A[NX * i + j] = PRM_LIT(0.0);
            for (k = 0; k < NQ; ++k) A[NX * i + j] += J[NX * k + i] * J[NX * k + j];
        }
    }
}

/* Where a Gauss-Newton iterate may go: finite, and (the 2RPU-2SPR) |alpha| < alpha_max,
 * where tan and sec are regular. A description's workspace box does not bound the iterates. */
static int fk_admissible(const prm_limits *lim, const prm_real X[NX])
{
    if (!prm_all_finite(X, NX)) return 0;
#if PRM_HAS_ALPHA_MAX
    if (!(PRM_FABS(X[PRM_ALPHA_INDEX]) < lim->alpha_max)) return 0;
#endif
    (void)lim;
    return 1;
}

/* Gauss-Newton on q(X) = q (NQ equations, NX unknowns, J0 = dq/dX) from Xk, at most max_it
 * steps, each halved until the residual does not grow and the iterate stays admissible.
 * Xk (finite), qk = q(Xk) and *res stay those of the best iterate. Returns the number of
 * steps taken. */
static int gauss_newton(const prm_limits *lim, const prm_real q[NQ], prm_real Xk[NX],
                        prm_real qk[NQ], prm_real *res, int max_it)
{
    prm_real Xt[NX], qt[NQ], r[NQ], A[NX * NX], g[NX], dx[NX], res_t, step;
    int it, i, h, accepted, stalled, iterations = 0;
    for (it = 1; it <= max_it && *res > PRM_LIT(0.0); ++it) {
        for (i = 0; i < NQ; ++i) r[i] = q[i] - qk[i];
        normal_equations(Xk, r, A, g);
        if (solve_spd(A, g, (prm_real)HUGE_VAL, dx, NULL, NULL) != PRM_OK ||
            !prm_all_finite(dx, NX)) {
            break;
        }
        accepted = 0;
        step = PRM_LIT(1.0);
        res_t = *res;
        for (h = 0; h < PRM_FK_HALVINGS; ++h) {
            for (i = 0; i < NX; ++i) Xt[i] = Xk[i] + step * dx[i];
            if (fk_admissible(lim, Xt)) {
                res_t = fk_residual(q, Xt, qt);
                if (res_t <= *res) {
                    accepted = 1;
                    break;
                }
            }
            step *= PRM_LIT(0.5);
        }
        if (!accepted) break;  /* no descent along the step: converged or stuck */
        for (i = 0; i < NX; ++i) Xk[i] = Xt[i];
        for (i = 0; i < NQ; ++i) qk[i] = qt[i];
        iterations = it;
        stalled = res_t == *res;  /* stagnation: the next step would be the same */
        *res = res_t;
        if (stalled || step * norm(dx, NX) < lim->fk_tolerance) break;
    }
    return iterations;
}

/* Steps that polish a solution moved by the wrapping of an angle (which rounds in float). */
#define PRM_FK_POLISH 5

prm_status prm_forward_kinematics(const prm_model *model, const prm_real q[PRM_N_Q],
                                  const prm_real X0[PRM_N_X], prm_real X[PRM_N_X],
                                  prm_fk_info *info)
{
    prm_real Xk[NX], qk[NQ], r[NQ], A[NX * NX], g[NX], dx[NX], res, cond;
#if PRM_FK_MIRROR || defined(PRM_FK_WRAP_INDEX)
    prm_real Xt[NX], qt[NQ], res_t;
#endif
    const prm_limits *lim;
    int i, iterations;
    prm_status status;
    if (info != NULL) {
        info->iterations = 0;
        info->residual = (prm_real)HUGE_VAL;
    }
    if (model == NULL || q == NULL || X0 == NULL || X == NULL) return PRM_ERR_NULL;
    TRY(check_limits(model));
    TRY(check_vector(q, NQ));
    TRY(check_vector(X0, NX));
    lim = &model->limits;
#if PRM_HAS_ALPHA_MAX
    if (!(PRM_FABS(X0[PRM_ALPHA_INDEX]) < lim->alpha_max)) return PRM_ERR_SINGULAR_ALPHA;
#endif
    TRY(check_stroke(model, q));
    for (i = 0; i < NX; ++i) Xk[i] = X0[i];
    res = fk_residual(q, Xk, qk);
    iterations = gauss_newton(lim, q, Xk, qk, &res, lim->fk_max_iterations);
#if PRM_FK_MIRROR
    if (res <= lim->fk_residual_max && Xk[0] < PRM_LIT(0.0)) {
        /* The mirror image below the base, -X = [-z, -alpha, -beta], has the same limb
         * lengths (exactly: the kernels are odd in alpha and beta); the platform is above it. */
        for (i = 0; i < NX; ++i) Xt[i] = -Xk[i];
        res_t = fk_residual(q, Xt, qt);
        if (res_t <= lim->fk_residual_max) {
            for (i = 0; i < NX; ++i) Xk[i] = Xt[i];
            res = res_t;
        }
    }
#endif
#ifdef PRM_FK_WRAP_INDEX
#define W PRM_FK_WRAP_INDEX
    if (res <= lim->fk_residual_max && PRM_FABS(Xk[W]) > PRM_PI &&
        PRM_FABS(Xk[W]) < PRM_LIT(1e6)) {
        /* the angle in [-pi, pi], polished by a few steps where the wrapping rounded */
        for (i = 0; i < NX; ++i) Xt[i] = Xk[i];
        Xt[W] -= PRM_TWO_PI * PRM_FLOOR(Xt[W] / PRM_TWO_PI + PRM_LIT(0.5));
        if (PRM_FABS(Xt[W]) > PRM_PI) Xt[W] = Xt[W] > 0 ? PRM_PI : -PRM_PI;
        res_t = fk_residual(q, Xt, qt);
        iterations += gauss_newton(lim, q, Xt, qt, &res_t, PRM_FK_POLISH);
        if (res_t <= lim->fk_residual_max && PRM_FABS(Xt[W]) <= PRM_PI) {
            for (i = 0; i < NX; ++i) Xk[i] = Xt[i];
            res = res_t;
        }
    }
#undef W
#endif
    for (i = 0; i < NX; ++i) X[i] = Xk[i];
    if (info != NULL) {
        info->iterations = iterations;
        info->residual = res;
    }
    if (!(res <= lim->fk_residual_max)) return PRM_ERR_NO_CONVERGENCE;
    /* A solution where J0^T J0 is ill-conditioned is not locally unique. */
    for (i = 0; i < NQ; ++i) r[i] = PRM_LIT(0.0);
    normal_equations(Xk, r, A, g);
    status = solve_spd(A, g, lim->cond_max, dx, &cond, NULL);
    if (status != PRM_OK) return status;
    return finish(X, NX);
}

prm_status prm_mass_matrix(const prm_model *model, const prm_real X[PRM_N_X], const prm_real *theta,
                           prm_real M[PRM_N_X * PRM_N_X])
{
    const prm_real *th;
    if (model == NULL || X == NULL || M == NULL) return PRM_ERR_NULL;
    TRY(check_limits(model));
    TRY(check_vector(X, NX));
    TRY(resolve_optional(theta, model->theta, PRM_N_THETA, &th));
    TRY(check_pose(model, X));
    prm_k_mass_matrix(X, th, M);
    return finish(M, NX * NX);
}

prm_status prm_coriolis(const prm_model *model, const prm_real X[PRM_N_X],
                        const prm_real Xdot[PRM_N_X], const prm_real *theta,
                        prm_real C[PRM_N_X * PRM_N_X])
{
    const prm_real *th;
    if (model == NULL || X == NULL || Xdot == NULL || C == NULL) return PRM_ERR_NULL;
    TRY(check_limits(model));
    TRY(check_vector(X, NX));
    TRY(check_vector(Xdot, NX));
    TRY(resolve_optional(theta, model->theta, PRM_N_THETA, &th));
    TRY(check_pose(model, X));
    prm_k_coriolis(X, Xdot, th, C);
    return finish(C, NX * NX);
}

prm_status prm_gravity(const prm_model *model, const prm_real X[PRM_N_X], const prm_real *theta,
                       const prm_real *wrench, prm_real N[PRM_N_X])
{
    const prm_real *th, *wr;
    prm_real zero[6];
    if (model == NULL || X == NULL || N == NULL) return PRM_ERR_NULL;
    TRY(check_limits(model));
    TRY(check_vector(X, NX));
    TRY(resolve_optional(theta, model->theta, PRM_N_THETA, &th));
    TRY(resolve_optional(wrench, zero_wrench(zero), 6, &wr));
    TRY(check_pose(model, X));
    prm_k_gravity(X, th, wr, N);
    return finish(N, NX);
}

prm_status prm_bias(const prm_model *model, const prm_real X[PRM_N_X], const prm_real Xdot[PRM_N_X],
                    const prm_real *theta, const prm_real *wrench, prm_real h[PRM_N_X])
{
    const prm_real *th, *wr;
    prm_real zero[6];
    if (model == NULL || X == NULL || Xdot == NULL || h == NULL) return PRM_ERR_NULL;
    TRY(check_limits(model));
    TRY(check_vector(X, NX));
    TRY(check_vector(Xdot, NX));
    TRY(resolve_optional(theta, model->theta, PRM_N_THETA, &th));
    TRY(resolve_optional(wrench, zero_wrench(zero), 6, &wr));
    TRY(check_pose(model, X));
    prm_k_bias(X, Xdot, th, wr, h);
    return finish(h, NX);
}

/* prm_forward_dynamics after its NULL checks, in the order of prm.h: Xddot, and M^-1 into
 * Minv unless NULL (from the same checked factor); *th and *wr the parameters and the wrench
 * used (zero: room for a zero wrench). */
static prm_status forward_dynamics_checked(const prm_model *model, const prm_real X[NX],
                                           const prm_real Xdot[NX], const prm_real F_X[NX],
                                           const prm_real *theta, const prm_real *wrench,
                                           prm_real zero[6], const prm_real **th,
                                           const prm_real **wr, prm_real Xddot[NX],
                                           prm_real *Minv)
{
    prm_real M[NX * NX], h[NX], rhs[NX];
    int i;
    TRY(check_limits(model));
    TRY(check_vector(X, NX));
    TRY(check_vector(Xdot, NX));
    TRY(check_vector(F_X, NX));
    TRY(resolve_optional(theta, model->theta, PRM_N_THETA, th));
    TRY(resolve_optional(wrench, zero_wrench(zero), 6, wr));
    TRY(check_pose(model, X));
    /* M and C Xdot + N separately, then a checked solve: the kernel's adjugate inverse
     * cannot tell an indefinite M, and its determinant overflows (to a silent 0) first. */
    prm_k_mass_matrix(X, *th, M);
    prm_k_bias(X, Xdot, *th, *wr, h);
    TRY(finish(M, NX * NX));
    /* An overflow of C Xdot + N (h, rhs) shows in Xddot: it is reported after the check of
     * M, the mathematics before the output (the order of prm.h). */
    for (i = 0; i < NX; ++i) rhs[i] = F_X[i] - h[i];
    TRY(solve_spd(M, rhs, model->limits.cond_max, Xddot, NULL, Minv));
    return finish(Xddot, NX);
}

prm_status prm_forward_dynamics(const prm_model *model, const prm_real X[PRM_N_X],
                                const prm_real Xdot[PRM_N_X], const prm_real F_X[PRM_N_X],
                                const prm_real *theta, const prm_real *wrench,
                                prm_real Xddot[PRM_N_X])
{
    const prm_real *th, *wr;
    prm_real zero[6];
    if (model == NULL || X == NULL || Xdot == NULL || F_X == NULL || Xddot == NULL) {
        return PRM_ERR_NULL;
    }
    return forward_dynamics_checked(model, X, Xdot, F_X, theta, wrench, zero, &th, &wr, Xddot,
                                    NULL);
}

/* Checks shared by the two regressors. */
static prm_status check_regressor_args(const prm_model *model, const prm_real *X,
                                       const prm_real *Xdot, const prm_real *Xdot_r,
                                       const prm_real *Xddot_r, const prm_real *out)
{
    if (model == NULL || X == NULL || Xdot == NULL || Xdot_r == NULL || Xddot_r == NULL ||
        out == NULL) {
        return PRM_ERR_NULL;
    }
    TRY(check_limits(model));
    TRY(check_vector(X, NX));
    TRY(check_vector(Xdot, NX));
    TRY(check_vector(Xdot_r, NX));
    TRY(check_vector(Xddot_r, NX));
    return check_pose(model, X);
}

prm_status prm_regressor(const prm_model *model, const prm_real X[PRM_N_X],
                         const prm_real Xdot[PRM_N_X], const prm_real Xdot_r[PRM_N_X],
                         const prm_real Xddot_r[PRM_N_X], prm_real Y[PRM_N_X * PRM_N_THETA])
{
    TRY(check_regressor_args(model, X, Xdot, Xdot_r, Xddot_r, Y));
    prm_k_regressor(X, Xdot, Xdot_r, Xddot_r, Y);
    return finish(Y, NX * PRM_N_THETA);
}

/* prm_base.h */
prm_status prm_base_regressor(const prm_model *model, const prm_real X[PRM_N_X],
                              const prm_real Xdot[PRM_N_X], const prm_real Xdot_r[PRM_N_X],
                              const prm_real Xddot_r[PRM_N_X], prm_real Y_b[PRM_N_X * PRM_N_BASE])
{
    TRY(check_regressor_args(model, X, Xdot, Xdot_r, Xddot_r, Y_b));
    prm_k_base_regressor(X, Xdot, Xdot_r, Xddot_r, Y_b);
    return finish(Y_b, NX * PRM_N_BASE);
}

prm_status prm_base_parameters(const prm_model *model, const prm_real *theta,
                               prm_real beta[PRM_N_BASE])
{
    const prm_real *th;
    if (model == NULL || beta == NULL) return PRM_ERR_NULL;
    TRY(check_limits(model));
    TRY(resolve_optional(theta, model->theta, PRM_N_THETA, &th));
    prm_k_base_parameters(th, beta);
    return finish(beta, PRM_N_BASE);
}

/* The singular values of the m x n matrix a (row-major; overwritten) by one-sided Jacobi
 * (Hestenes): rotate column pairs until they are orthogonal, then the column norms; sorted
 * into sv[0..n-1], largest first. A fixed number of sweeps bounds the time. */
#if PRM_HAS_SINGULARITY
#define PRM_SVD_SWEEPS 30
static void singular_values(prm_real *a, int m, int n, prm_real *sv)
{
    int sweep, i, j, k;
    for (sweep = 0; sweep < PRM_SVD_SWEEPS; ++sweep) {
        int rotated = 0;
        for (i = 0; i < n - 1; ++i) {
            for (j = i + 1; j < n; ++j) {
                prm_real al = PRM_LIT(0.0), be = PRM_LIT(0.0), ga = PRM_LIT(0.0);
                prm_real zeta, t, c, sn;
                for (k = 0; k < m; ++k) {
                    al += a[k * n + i] * a[k * n + i];
                    be += a[k * n + j] * a[k * n + j];
                    ga += a[k * n + i] * a[k * n + j];
                }
                if (!(PRM_FABS(ga) > PRM_EPS * PRM_SQRT(al * be))) continue;
                rotated = 1;
                zeta = (be - al) / (PRM_LIT(2.0) * ga);
                t = (zeta >= PRM_LIT(0.0) ? PRM_LIT(1.0) : PRM_LIT(-1.0))
                    / (PRM_FABS(zeta) + PRM_SQRT(PRM_LIT(1.0) + zeta * zeta));
                c = PRM_LIT(1.0) / PRM_SQRT(PRM_LIT(1.0) + t * t);
                sn = c * t;
                for (k = 0; k < m; ++k) {
                    prm_real ai = a[k * n + i], aj = a[k * n + j];
                    a[k * n + i] = c * ai - sn * aj;
                    a[k * n + j] = sn * ai + c * aj;
                }
            }
        }
        if (!rotated) break;
    }
    for (j = 0; j < n; ++j) {
        prm_real ss = PRM_LIT(0.0);
        for (k = 0; k < m; ++k) ss += a[k * n + j] * a[k * n + j];
        sv[j] = PRM_SQRT(ss);
    }
    for (i = 1; i < n; ++i) {  /* insertion sort, largest first */
        prm_real v = sv[i];
        for (j = i; j > 0 && sv[j - 1] < v; --j) sv[j] = sv[j - 1];
        sv[j] = v;
    }
}

#define NW PRM_N_CONSTRAINT_ROWS
/* The measures of prm_singularity at a finite X (no checks). */
static void singularity_measures(const prm_real X[NX], prm_real measure[3])
{
    prm_real A[NQ * NX], W[NW * 6], sv[NQ > NW ? NQ : NW];
    prm_k_singularity(X, A, W);
    singular_values(A, NQ, NX, sv);
    measure[0] = sv[NX - 1];
    measure[1] = sv[0] > PRM_LIT(0.0) ? sv[NX - 1] / sv[0] : PRM_LIT(0.0);
#if PRM_CONSTRAINT_RANK > 0 && PRM_CONSTRAINTS_MODELLED
    {
        prm_real Wt[6 * NW];
        int i, j;
        for (i = 0; i < NW; ++i) {
            for (j = 0; j < 6; ++j) Wt[j * NW + i] = W[i * 6 + j];
        }
        singular_values(Wt, 6, NW, sv);
        measure[2] = sv[PRM_CONSTRAINT_RANK - 1];
    }
#else
    measure[2] = PRM_CONSTRAINTS_MODELLED ? PRM_LIT(1.0) : PRM_LIT(-1.0);
#endif
}
#endif

prm_status prm_singularity(const prm_model *model, const prm_real X[PRM_N_X],
                           prm_real measure[3])
{
    if (model == NULL || X == NULL || measure == NULL) return PRM_ERR_NULL;
    TRY(check_limits(model));
    TRY(check_vector(X, NX));
#if PRM_HAS_SINGULARITY
    singularity_measures(X, measure);
    return finish(measure, 3);
#else
    return PRM_ERR_UNSUPPORTED;
#endif
}

/* limits.singularity_min (0: no check, the default) against the robot's own measures. */
prm_status prm_check_singularity(const prm_model *model, const prm_real X[PRM_N_X])
{
#if PRM_HAS_SINGULARITY
    prm_real m[3];
    if (!(model->limits.singularity_min > PRM_LIT(0.0))) return PRM_OK;
    singularity_measures(X, m);
    if (!(m[0] >= model->limits.singularity_min)) return PRM_ERR_ILL_CONDITIONED;
    if (PRM_CONSTRAINTS_MODELLED && !(m[2] >= model->limits.singularity_min)) {
        return PRM_ERR_ILL_CONDITIONED;
    }
#else
    (void)model; (void)X;
#endif
    return PRM_OK;
}

prm_status prm_actuator_forces(const prm_model *model, const prm_real X[PRM_N_X],
                               const prm_real F_X[PRM_N_X], prm_real tau_a[PRM_N_Q], prm_real *cond)
{
    prm_real c[1];
    if (model == NULL || X == NULL || F_X == NULL || tau_a == NULL) return PRM_ERR_NULL;
    TRY(check_limits(model));
    TRY(check_vector(X, NX));
    TRY(check_vector(F_X, NX));
    TRY(check_pose(model, X));
    prm_k_actuator_forces(X, F_X, tau_a, c);
    if (cond != NULL) *cond = c[0];
    if (!(c[0] <= model->limits.cond_max)) return PRM_ERR_ILL_CONDITIONED;
    TRY(prm_check_singularity(model, X));
    return finish(tau_a, NQ);
}

#if PRM_HAS_DERIVATIVES
/* out = -A B for n x n A (row-major) and n x n B */
static void neg_product(const prm_real A[NX * NX], const prm_real B[NX * NX],
                        prm_real out[NX * NX])
{
    int i, j, k;
    for (i = 0; i < NX; ++i) {
        for (j = 0; j < NX; ++j) {
            prm_real acc = PRM_LIT(0.0);
            for (k = 0; k < NX; ++k) acc += A[NX * i + k] * B[NX * k + j];
            out[NX * i + j] = -acc;
        }
    }
}
#endif

prm_status prm_forward_dynamics_derivatives(const prm_model *model, const prm_real X[PRM_N_X],
                                            const prm_real Xdot[PRM_N_X],
                                            const prm_real F_X[PRM_N_X],
                                            const prm_real *theta, const prm_real *wrench,
                                            prm_real dXddot_dX[PRM_N_X * PRM_N_X],
                                            prm_real dXddot_dXdot[PRM_N_X * PRM_N_X],
                                            prm_real dXddot_dF[PRM_N_X * PRM_N_X],
                                            prm_real *Xddot)
{
#if PRM_HAS_DERIVATIVES
    const prm_real *th, *wr;
    prm_real zero[6], a[NX], R_X[NX * NX], R_Xdot[NX * NX];
    int i;
    if (model == NULL || X == NULL || Xdot == NULL || F_X == NULL || dXddot_dX == NULL ||
        dXddot_dXdot == NULL || dXddot_dF == NULL) {
        return PRM_ERR_NULL;
    }
    /* Xddot as prm_forward_dynamics computes it, and M^-1 from the same checked factor; then
     * the Jacobians R of M a + h at a = Xddot (the kernel): dXddot = -M^-1 R. */
    TRY(forward_dynamics_checked(model, X, Xdot, F_X, theta, wrench, zero, &th, &wr, a,
                                 dXddot_dF));
    prm_k_forward_dynamics_derivatives(X, Xdot, a, th, wr, R_X, R_Xdot);
    neg_product(dXddot_dF, R_X, dXddot_dX);
    neg_product(dXddot_dF, R_Xdot, dXddot_dXdot);
    if (Xddot != NULL) {
        for (i = 0; i < NX; ++i) Xddot[i] = a[i];
    }
    TRY(finish(dXddot_dF, NX * NX));
    TRY(finish(dXddot_dX, NX * NX));
    return (prm_status)finish(dXddot_dXdot, NX * NX);
#else
    (void)model;
    (void)X;
    (void)Xdot;
    (void)F_X;
    (void)theta;
    (void)wrench;
    (void)dXddot_dX;
    (void)dXddot_dXdot;
    (void)dXddot_dF;
    (void)Xddot;
    return PRM_ERR_UNSUPPORTED;  /* generated without --derivatives */
#endif
}

prm_status prm_actuator_forces_derivatives(const prm_model *model, const prm_real X[PRM_N_X],
                                           const prm_real F_X[PRM_N_X],
                                           prm_real dtau_dX[PRM_N_Q * PRM_N_X],
                                           prm_real dtau_dF[PRM_N_Q * PRM_N_X],
                                           prm_real *tau_a, prm_real *cond)
{
#if PRM_HAS_DERIVATIVES
    prm_real c[1], tau[NQ], J0[NQ * NX], G[NX * NX], Ginv[NX * NX], w[NX], zero[NX];
    prm_real A[NQ * NX], B[NX * NX], S[NX * NX];
    int i, j, k;
    if (model == NULL || X == NULL || F_X == NULL || dtau_dX == NULL || dtau_dF == NULL) {
        return PRM_ERR_NULL;
    }
    TRY(check_limits(model));
    TRY(check_vector(X, NX));
    TRY(check_vector(F_X, NX));
    TRY(check_pose(model, X));
    /* tau_a and its check as prm_actuator_forces */
    prm_k_actuator_forces(X, F_X, tau, c);
    if (cond != NULL) *cond = c[0];
    if (!(c[0] <= model->limits.cond_max)) return PRM_ERR_ILL_CONDITIONED;
    TRY(finish(tau, NQ));
    /* P = J0 (J0^T J0)^-1 = dtau_dF and w = (J0^T J0)^-1 F_X from a Cholesky factor */
    prm_k_jacobian(X, J0);
    for (i = 0; i < NX; ++i) {
        zero[i] = PRM_LIT(0.0);
        for (j = 0; j < NX; ++j) {
            prm_real acc = PRM_LIT(0.0);
            for (k = 0; k < NQ; ++k) acc += J0[NX * k + i] * J0[NX * k + j];
            G[NX * i + j] = acc;
        }
    }
    TRY(solve_spd(G, zero, (prm_real)HUGE_VAL, w, NULL, Ginv));
    for (i = 0; i < NX; ++i) {
        prm_real acc = PRM_LIT(0.0);
        for (j = 0; j < NX; ++j) acc += Ginv[NX * i + j] * F_X[j];
        w[i] = acc;
    }
    for (i = 0; i < NQ; ++i) {
        for (j = 0; j < NX; ++j) {
            prm_real acc = PRM_LIT(0.0);
            for (k = 0; k < NX; ++k) acc += J0[NX * i + k] * Ginv[NX * k + j];
            dtau_dF[NX * i + j] = acc;
        }
    }
    /* A = d(J0 w)/dX, B = d(J0^T tau_a)/dX; dtau_dX = A - P (J0^T A + B) */
    prm_k_actuator_forces_derivatives(X, w, tau, A, B);
    for (i = 0; i < NX; ++i) {
        for (j = 0; j < NX; ++j) {
            prm_real acc = B[NX * i + j];
            for (k = 0; k < NQ; ++k) acc += J0[NX * k + i] * A[NX * k + j];
            S[NX * i + j] = acc;
        }
    }
    for (i = 0; i < NQ; ++i) {
        for (j = 0; j < NX; ++j) {
            prm_real acc = A[NX * i + j];
            for (k = 0; k < NX; ++k) acc -= dtau_dF[NX * i + k] * S[NX * k + j];
            dtau_dX[NX * i + j] = acc;
        }
    }
    if (tau_a != NULL) {
        for (i = 0; i < NQ; ++i) tau_a[i] = tau[i];
    }
    TRY(finish(dtau_dF, NQ * NX));
    return (prm_status)finish(dtau_dX, NQ * NX);
#else
    (void)model;
    (void)X;
    (void)F_X;
    (void)dtau_dX;
    (void)dtau_dF;
    (void)tau_a;
    (void)cond;
    return PRM_ERR_UNSUPPORTED;  /* generated without --derivatives */
#endif
}
