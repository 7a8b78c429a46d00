/* prm_distribute.c - redundancy resolution with actuator limits and a preload (see
 * prm_distribute.h and docs/redundancy.md). Hand-written; copied verbatim into generated/ by
 * `make generate`. */
#include "prm_distribute.h"
#include "prm_internal.h"
#ifndef PRM_DISTRIBUTE_ONLY
#include "prm_kernels.h"
#endif

#include <stddef.h>

#define NX PRM_N_X
#define NQ PRM_N_Q
#define K PRM_DISTRIBUTE_K
/* Arrays of the null-space coordinates need a size of at least 1 (C has no empty arrays). */
#define KA (K > 0 ? K : 1)
/* A limit counts as violated beyond this many rounding errors of the efforts involved. */
#define FEAS_TOL (PRM_LIT(64.0) * PRM_EPS)

#if PRM_N_Q < PRM_N_X
#error "prm_distribute needs at least as many actuators as task coordinates"
#endif

static long binomial(int m, int j)
{
    long c = 1;
    int i;
    for (i = 1; i <= j; ++i) c = c * (m - j + i) / i;
    return c;
}

int prm_distribute_max_iterations(void)
{
    long s = 1, bound;
    int j;
    for (j = 1; j <= K; ++j) s += binomial(NQ, j) << j;
    bound = (long)(K + 1) * s;
    return bound > 1000000000L ? 1000000000 : (int)bound;
}

static prm_status distribution_domain(const prm_distribution *d)
{
    int i;
    if (d->max_iterations < 0) return PRM_ERR_DOMAIN;
    if (d->method != PRM_DISTRIBUTE_AUTO && d->method != PRM_DISTRIBUTE_ACTIVE_SET) {
        return PRM_ERR_DOMAIN;
    }
    for (i = 0; i < NQ; ++i) {
        const prm_real lo = d->tau_min[i], hi = d->tau_max[i], w = d->weight[i];
        /* Judged on the values that are not NaN (NaN is PRM_ERR_NONFINITE, checked after). */
        if (lo > hi || lo == (prm_real)INFINITY || hi == -(prm_real)INFINITY) {
            return PRM_ERR_DOMAIN;
        }
        if (!isnan(w) && !(w > 0)) return PRM_ERR_DOMAIN;
    }
    return PRM_OK;
}

prm_status prm_distribution_check(const prm_distribution *dist)
{
    int i;
    prm_status status;
    if (dist == NULL) return PRM_ERR_NULL;
    status = distribution_domain(dist);
    if (status != PRM_OK) return status;
    for (i = 0; i < NQ; ++i) {
        if (isnan(dist->tau_min[i]) || isnan(dist->tau_max[i])) return PRM_ERR_NONFINITE;
    }
    return prm_all_finite(dist->preload, NQ) && prm_all_finite(dist->weight, NQ)
               ? PRM_OK : PRM_ERR_NONFINITE;
}

/* The null-space form of the problem: tau = tau0 + N y, N^T W N = I, J0^T N = 0. */
typedef struct {
    prm_real tau0[NQ];
    prm_real N[NQ][KA];
} null_form;

/* Householder QR of B = W^-1/2 J0 = Q [R; 0]: tau0 = p + W^-1/2 Q1 R^-T (F - J0^T p) and
 * N = W^-1/2 Q2. PRM_ERR_ILL_CONDITIONED if R has a (relatively) zero diagonal. */
static prm_status null_space_form(const prm_real J0[NQ * NX], const prm_real F[NX],
                                  const prm_distribution *d, null_form *out)
{
    prm_real A[NQ][NX], Q[NQ][NQ], s[NQ], g[NX], c[NX], v[NQ], rmax = PRM_LIT(0.0);
    int i, j, l;
    for (i = 0; i < NQ; ++i) {
        s[i] = PRM_LIT(1.0) / PRM_SQRT(d->weight[i]);
        for (j = 0; j < NX; ++j) A[i][j] = s[i] * J0[NX * i + j];
        for (j = 0; j < NQ; ++j) Q[i][j] = i == j ? PRM_LIT(1.0) : PRM_LIT(0.0);
    }
    for (j = 0; j < NX; ++j) {
        prm_real norm = PRM_LIT(0.0), alpha, vv = PRM_LIT(0.0);
        for (i = j; i < NQ; ++i) norm += A[i][j] * A[i][j];
        norm = PRM_SQRT(norm);
        if (norm == 0) continue;  /* a zero column: reported by the rank test below */
        alpha = A[j][j] > 0 ? -norm : norm;
        for (i = j; i < NQ; ++i) v[i] = A[i][j];
        v[j] -= alpha;
        for (i = j; i < NQ; ++i) vv += v[i] * v[i];
        for (l = j + 1; l < NX; ++l) {  /* A <- H A on the remaining columns */
            prm_real dot = PRM_LIT(0.0);
            for (i = j; i < NQ; ++i) dot += v[i] * A[i][l];
            dot *= PRM_LIT(2.0) / vv;
            for (i = j; i < NQ; ++i) A[i][l] -= dot * v[i];
        }
        for (l = 0; l < NQ; ++l) {  /* Q <- Q H */
            prm_real dot = PRM_LIT(0.0);
            for (i = j; i < NQ; ++i) dot += Q[l][i] * v[i];
            dot *= PRM_LIT(2.0) / vv;
            for (i = j; i < NQ; ++i) Q[l][i] -= dot * v[i];
        }
        A[j][j] = alpha;
        for (i = j + 1; i < NQ; ++i) A[i][j] = PRM_LIT(0.0);
    }
    for (j = 0; j < NX; ++j) {
        if (PRM_FABS(A[j][j]) > rmax) rmax = PRM_FABS(A[j][j]);
    }
    for (j = 0; j < NX; ++j) {
        if (!(PRM_FABS(A[j][j]) > PRM_DISTRIBUTE_RANK_TOL * rmax)) return PRM_ERR_ILL_CONDITIONED;
    }
    /* g = F - J0^T p, then R^T c = g (forward substitution) */
    for (j = 0; j < NX; ++j) {
        g[j] = F[j];
        for (i = 0; i < NQ; ++i) g[j] -= J0[NX * i + j] * d->preload[i];
    }
    for (j = 0; j < NX; ++j) {
        prm_real r = g[j];
        for (l = 0; l < j; ++l) r -= A[l][j] * c[l];
        c[j] = r / A[j][j];
    }
    for (i = 0; i < NQ; ++i) {
        prm_real t = PRM_LIT(0.0);
        for (j = 0; j < NX; ++j) t += Q[i][j] * c[j];
        out->tau0[i] = d->preload[i] + s[i] * t;
        for (j = 0; j < K; ++j) out->N[i][j] = s[i] * Q[i][NX + j];
#if K == 0
        out->N[i][0] = PRM_LIT(0.0);
#endif
    }
    return PRM_OK;
}

/* Slack of actuator i's lower (upper = 0) or upper (1) limit at tau_i: >= 0 when it holds. */
static prm_real slack(const prm_distribution *d, int i, int upper, prm_real tau_i)
{
    return upper ? d->tau_max[i] - tau_i : tau_i - d->tau_min[i];
}

/* The tolerance of actuator i's limits at tau_i (a few rounding errors of the values). */
static prm_real tolerance(const prm_distribution *d, const null_form *f, int i, prm_real tau_i)
{
    prm_real b = PRM_LIT(0.0);
    if (isfinite(d->tau_min[i]) && PRM_FABS(d->tau_min[i]) > b) b = PRM_FABS(d->tau_min[i]);
    if (isfinite(d->tau_max[i]) && PRM_FABS(d->tau_max[i]) > b) b = PRM_FABS(d->tau_max[i]);
    return FEAS_TOL * (b + PRM_FABS(f->tau0[i]) + PRM_FABS(tau_i));
}

#if K == 1
/* k = 1: the interval of y that every actuator's limits allow; y = clamp(0, y_lo, y_hi). */
static prm_status closed_form(const prm_distribution *d, const null_form *f, prm_real *y)
{
    prm_real lo = -(prm_real)INFINITY, hi = (prm_real)INFINITY;
    int i;
    for (i = 0; i < NQ; ++i) {
        const prm_real a = f->N[i][0];
        const prm_real l = d->tau_min[i] - f->tau0[i], u = d->tau_max[i] - f->tau0[i];
        if (a > 0) {
            if (l / a > lo) lo = l / a;
            if (u / a < hi) hi = u / a;
        } else if (a < 0) {
            if (u / a > lo) lo = u / a;
            if (l / a < hi) hi = l / a;
        } else if (l > tolerance(d, f, i, f->tau0[i]) || -u > tolerance(d, f, i, f->tau0[i])) {
            return PRM_ERR_INFEASIBLE;  /* an actuator the null space does not move */
        }
    }
    if (lo > hi) {
        /* Empty, or a single point made empty by rounding. */
        if (lo - hi > FEAS_TOL * (PRM_FABS(lo) + PRM_FABS(hi))) return PRM_ERR_INFEASIBLE;
        *y = PRM_LIT(0.5) * (lo + hi);
    } else {
        *y = lo > 0 ? lo : (hi < 0 ? hi : PRM_LIT(0.0));
    }
    return PRM_OK;
}
#endif

#if K > 0
/* The dual active-set method (Goldfarb-Idnani) on min |y|^2 / 2 subject to the limits as
 * n_c . y >= b_c: constraint c = 2 i + upper of actuator i, n_c = +-N_i. */
typedef struct {
    int n;              /* active constraints */
    int c[KA];          /* their indices */
    prm_real u[KA + 1]; /* their multipliers (and that of the one being added) */
    prm_real Qa[KA][KA], Ra[KA][KA];  /* columns of Qa: orthonormal basis of their normals;
                                         [n_1 .. n_q] = Qa Ra */
} active_set;

static void normal_of(const null_form *f, int c, prm_real n[KA])
{
    const int i = c / 2;
    int j;
    for (j = 0; j < K; ++j) n[j] = (c & 1) ? -f->N[i][j] : f->N[i][j];
}

static prm_real dot_k(const prm_real *a, const prm_real *b)
{
    prm_real s = PRM_LIT(0.0);
    int j;
    for (j = 0; j < K; ++j) s += a[j] * b[j];
    return s;
}

/* The QR factors of the active normals (Gram-Schmidt, twice for orthogonality to rounding). */
static void factor(const null_form *f, active_set *a)
{
    int q, j, l, pass;
    for (q = 0; q < a->n && q < K; ++q) {
        prm_real n[KA], w[KA], norm;
        normal_of(f, a->c[q], n);
        /* column q of Ra above and on its diagonal: only the upper triangle is ever read */
        for (j = 0; j < K; ++j) w[j] = n[j];
        for (pass = 0; pass < 2; ++pass) {
            for (l = 0; l < q; ++l) {
                prm_real h = PRM_LIT(0.0);
                for (j = 0; j < K; ++j) h += a->Qa[j][l] * w[j];
                for (j = 0; j < K; ++j) w[j] -= h * a->Qa[j][l];
                /* set, then add: no zeroing loop (gcc makes one a memset call, beyond libm) */
                a->Ra[l][q] = pass == 0 ? h : a->Ra[l][q] + h;
            }
        }
        norm = PRM_SQRT(dot_k(w, w));
        a->Ra[q][q] = norm;
        for (j = 0; j < K; ++j) a->Qa[j][q] = norm > 0 ? w[j] / norm : PRM_LIT(0.0);
    }
}

/* z = (I - Qa Qa^T) n (twice) and r = Ra^-1 Qa^T n: the primal and dual step directions. */
static void directions(const active_set *a, const prm_real n[KA], prm_real z[KA],
                       prm_real r[KA])
{
    prm_real h[KA];
    int j, l, pass;
    for (j = 0; j < K; ++j) z[j] = n[j];
    for (l = 0; l < a->n; ++l) h[l] = PRM_LIT(0.0);
    for (pass = 0; pass < 2; ++pass) {
        for (l = 0; l < a->n; ++l) {
            prm_real t = PRM_LIT(0.0);
            for (j = 0; j < K; ++j) t += a->Qa[j][l] * z[j];
            for (j = 0; j < K; ++j) z[j] -= t * a->Qa[j][l];
            h[l] += t;
        }
    }
    for (l = a->n - 1; l >= 0; --l) {
        prm_real t = h[l];
        for (j = l + 1; j < a->n; ++j) t -= a->Ra[l][j] * r[j];
        r[l] = t / a->Ra[l][l];
    }
}

static void drop(active_set *a, int l)
{
    int j;
    for (j = l; j + 1 < a->n; ++j) {
        a->c[j] = a->c[j + 1];
        a->u[j] = a->u[j + 1];
    }
    --a->n;
}

/* The most violated limit at y (its constraint index), or -1 if none is violated. */
static int most_violated(const prm_distribution *d, const null_form *f, const prm_real y[KA],
                         const prm_real row_norm[NQ])
{
    prm_real worst = PRM_LIT(0.0);
    int i, side, best = -1;
    for (i = 0; i < NQ; ++i) {
        const prm_real tau_i = f->tau0[i] + dot_k(f->N[i], y);
        const prm_real tol = tolerance(d, f, i, tau_i);
        for (side = 0; side < 2; ++side) {
            const prm_real s = slack(d, i, side, tau_i);
            if (s < -tol) {
                /* the distance in y beyond the limit (row_norm > 0 if it can be violated
                 * after the first step; a zero row is infeasible at once) */
                const prm_real v = row_norm[i] > 0 ? -s / row_norm[i] : (prm_real)INFINITY;
                if (v > worst) {
                    worst = v;
                    best = 2 * i + side;
                }
            }
        }
    }
    return best;
}

/* The right-hand side b_c of constraint c (n_c . y >= b_c). */
static prm_real rhs_of(const prm_distribution *d, const null_form *f, int c)
{
    const int i = c / 2;
    return (c & 1) ? f->tau0[i] - d->tau_max[i] : d->tau_min[i] - f->tau0[i];
}

static prm_status active_set_method(const prm_distribution *d, const null_form *f,
                                    int cap, prm_real y[KA], int *iterations)
{
    active_set a;
    prm_real row_norm[NQ];
    int i, j, p;
    a.n = 0;
    for (i = 0; i < KA; ++i) {  /* once, all of it: a fixed size (no memset call) */
        a.c[i] = 0;
        for (j = 0; j < KA; ++j) a.Ra[i][j] = PRM_LIT(0.0);
    }
    for (j = 0; j < K; ++j) y[j] = PRM_LIT(0.0);
    for (i = 0; i < NQ; ++i) row_norm[i] = PRM_SQRT(dot_k(f->N[i], f->N[i]));
    *iterations = 0;
    while ((p = most_violated(d, f, y, row_norm)) >= 0) {
        prm_real n_p[KA];
        normal_of(f, p, n_p);
        a.u[a.n] = PRM_LIT(0.0);  /* the multiplier of p */
        for (;;) {
            prm_real z[KA], r[KA], zz, t1 = (prm_real)INFINITY, t2 = (prm_real)INFINITY, t;
            int l = -1, dependent;
            if (*iterations >= cap) return PRM_ERR_ITERATION_LIMIT;
            ++*iterations;
            factor(f, &a);
            directions(&a, n_p, z, r);
            zz = dot_k(z, z);
            /* k active normals span the space: a new one depends on them */
            dependent = a.n >= K ||
                        !(PRM_SQRT(zz) > PRM_DISTRIBUTE_RANK_TOL * PRM_SQRT(dot_k(n_p, n_p)));
            for (j = 0; j < a.n; ++j) {
                if (r[j] > 0 && a.u[j] / r[j] < t1) {
                    t1 = a.u[j] / r[j];
                    l = j;
                }
            }
            if (!dependent) {
                const prm_real s_p = dot_k(n_p, y) - rhs_of(d, f, p);
                t2 = s_p < 0 ? -s_p / zz : PRM_LIT(0.0);
            }
            t = t1 < t2 ? t1 : t2;
            if (!(t < (prm_real)INFINITY)) return PRM_ERR_INFEASIBLE;
            for (j = 0; j < a.n; ++j) a.u[j] -= t * r[j];
            {
                const prm_real u_p = a.u[a.n] + t;
                if (!dependent) {
                    for (j = 0; j < K; ++j) y[j] += t * z[j];
                }
                if (!dependent && t2 <= t1) {  /* full step: p joins the active set */
                    a.c[a.n] = p;
                    a.u[a.n] = u_p;
                    ++a.n;
                    break;
                }
                drop(&a, l);  /* partial step: the limit l leaves */
                a.u[a.n] = u_p;
            }
        }
    }
    /* y exactly on the active set: the least-norm solution of its equations (G-I's point
     * after a full step, without the rounding of the steps). */
    if (a.n > 0) {
        prm_real w[KA];
        factor(f, &a);
        for (j = 0; j < a.n && j < K; ++j) {
            prm_real t = rhs_of(d, f, a.c[j]);
            int l;
            for (l = 0; l < j; ++l) t -= a.Ra[l][j] * w[l];
            w[j] = t / a.Ra[j][j];
        }
        for (j = 0; j < K; ++j) {
            int l;
            y[j] = PRM_LIT(0.0);
            for (l = 0; l < a.n; ++l) y[j] += a.Qa[j][l] * w[l];
        }
    }
    return PRM_OK;
}
#endif

prm_status prm_distribute(const prm_real J0[PRM_N_Q * PRM_N_X], const prm_real F[PRM_N_X],
                          const prm_distribution *dist, prm_real tau[PRM_N_Q],
                          prm_distribute_info *info)
{
    null_form f;
    prm_real y[KA];
    prm_status status;
    int i, bound, cap, iterations = 0, active = 0;
    if (J0 == NULL || F == NULL || dist == NULL || tau == NULL) return PRM_ERR_NULL;
    status = prm_distribution_check(dist);
    if (status != PRM_OK) return status;
    if (!prm_all_finite(J0, NQ * NX) || !prm_all_finite(F, NX)) return PRM_ERR_NONFINITE;
    bound = prm_distribute_max_iterations();
    cap = dist->max_iterations > 0 && dist->max_iterations < bound ? dist->max_iterations
                                                                  : bound;
    if (info != NULL) {
        info->iterations = 0;
        info->bound = cap;
        info->active = 0;
    }
    status = null_space_form(J0, F, dist, &f);
    if (status != PRM_OK) return status;
    y[0] = PRM_LIT(0.0);
#if K == 1
    if (dist->method == PRM_DISTRIBUTE_AUTO) {
        status = closed_form(dist, &f, y);
    } else {
        status = active_set_method(dist, &f, cap, y, &iterations);
    }
#elif K > 1
    status = active_set_method(dist, &f, cap, y, &iterations);
#endif
    if (info != NULL) info->iterations = iterations;
    if (status != PRM_OK) return status;
    for (i = 0; i < NQ; ++i) {
        prm_real t = f.tau0[i];
        int j;
        for (j = 0; j < K; ++j) t += f.N[i][j] * y[j];
        if (slack(dist, i, 0, t) < -tolerance(dist, &f, i, t) ||
            slack(dist, i, 1, t) < -tolerance(dist, &f, i, t)) {
            return PRM_ERR_INFEASIBLE;  /* k = 0: the one solution is beyond a limit */
        }
        /* Limits hold exactly: a limit met to rounding is met, and counted as active. */
        if (t <= dist->tau_min[i] + tolerance(dist, &f, i, t)) {
            t = dist->tau_min[i];
            ++active;
        } else if (t >= dist->tau_max[i] - tolerance(dist, &f, i, t)) {
            t = dist->tau_max[i];
            ++active;
        }
        tau[i] = t;
    }
    if (info != NULL) info->active = active;
    return prm_all_finite(tau, NQ) ? PRM_OK : PRM_ERR_NONFINITE_OUTPUT;
}

prm_status prm_distribute_many(int count, const prm_real *J0, const prm_real *F,
                               const prm_distribution *dist, int shared, prm_real *tau,
                               int *status, prm_distribute_info *info)
{
    int c;
    if (J0 == NULL || F == NULL || dist == NULL || tau == NULL || status == NULL) {
        return PRM_ERR_NULL;
    }
    if (count < 0) return PRM_ERR_DOMAIN;
    for (c = 0; c < count; ++c) {
        status[c] = (int)prm_distribute(J0 + (size_t)c * NQ * NX, F + (size_t)c * NX,
                                        shared ? dist : dist + c, tau + (size_t)c * NQ,
                                        info != NULL ? info + c : NULL);
    }
    return PRM_OK;
}

#ifndef PRM_DISTRIBUTE_ONLY
prm_status prm_distribute_forces(const prm_model *model, const prm_real X[PRM_N_X],
                                 const prm_real F[PRM_N_X], const prm_distribution *dist,
                                 prm_real tau[PRM_N_Q], prm_distribute_info *info)
{
    prm_real J0[NQ * NX];
    int status;
    prm_status settings;
    if (model == NULL || X == NULL || F == NULL || dist == NULL || tau == NULL) {
        return PRM_ERR_NULL;
    }
    /* The order of prm.h: every domain, then every value, then the pose and cond. */
    settings = prm_distribution_check(dist);
    if (settings == PRM_ERR_DOMAIN) return settings;
    status = prm_actuator_forces(model, X, F, tau, NULL);
    if (status == PRM_ERR_DOMAIN) return status;
    if (settings != PRM_OK) return settings;
    if (status != PRM_OK) return status;
    prm_k_jacobian(X, J0);
    return prm_distribute(J0, F, dist, tau, info);
}
#endif
