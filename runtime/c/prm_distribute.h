/* prm_distribute.h - redundancy resolution with actuator limits and a preload.
 *
 * For m = PRM_N_Q actuators and n = PRM_N_X task coordinates (m >= n; the 2RPU-2SPR: 4 and
 * 3), the actuator efforts tau that produce the task force F, F = J0^T tau (J0 = dq/dX, the
 * PRM_N_Q x PRM_N_X Jacobian of prm_jacobian: the matrix the minimum-norm kernel
 * prm_k_actuator_forces uses), solve
 *
 *   minimise   sum_i w_i (tau_i - p_i)^2
 *   subject to J0^T tau = F,  tau_min_i <= tau_i <= tau_max_i   (i = 1..m)
 *
 * with weights w_i > 0 and the preload p (PRM_N_Q efforts, N or N m). The preload is the
 * effort each actuator should carry when the task needs none: the solution without active
 * limits is tau0 = p + W^-1 J0 (J0^T W^-1 J0)^-1 (F - J0^T p), i.e. the minimum-norm
 * efforts plus the W-projection of p onto the null space of J0^T: an internal
 * (antagonistic) force that produces no task force. A lower bound tau_min_i > 0 keeps an
 * actuator loaded (a cable in tension, a screw without backlash) whatever p is. With w = 1,
 * p = 0 and no active limit, tau is the pseudo-inverse's tau = J0 (J0^T J0)^-1 F (to
 * rounding).
 *
 * Method (docs/redundancy.md). With the QR factorisation of W^-1/2 J0, tau = tau0 + N y where
 * the k = m - n columns of N span the null space of J0^T (N^T W N = I), so the problem is
 * the least-distance problem min |y|^2 subject to tau_min - tau0 <= N y <= tau_max - tau0.
 *   k = 0: tau = tau0 (no freedom): PRM_OK if within the limits, else PRM_ERR_INFEASIBLE.
 *   k = 1 (the paper's robot): the feasible y form an interval [y_lo, y_hi] (one bound per
 *         actuator); y = clamp(0, y_lo, y_hi): exact, no iteration.
 *   k >= 2: the dual active-set method of Goldfarb and Idnani on y, from y = 0 (the
 *         unconstrained minimum). Each full step adds a violated limit and strictly raises
 *         the objective, and the point after it is the minimiser on its active set, so no
 *         active set recurs; an active set holds at most k limits with independent normals,
 *         at most one of each actuator's two, so there are at most
 *         S = sum_{j=1..k} C(m, j) 2^j of them, and between two full steps at most k
 *         partial steps drop limits. Hence at most prm_distribute_max_iterations()
 *         = (k + 1) (S + 1) steps (the last group detects infeasibility). For the 4 x 3 robot
 *         with the active-set method forced, 18; for m = 6, n = 3, 932.
 * The returned tau is clamped into [tau_min, tau_max] component by component (it moves a
 * limit-active effort by a rounding error at most), so the limits hold exactly and
 * J0^T tau = F to rounding.
 *
 * Statuses (prm_status of prm.h, checked in its order): PRM_ERR_NULL; PRM_ERR_DOMAIN for a
 * setting outside its domain (some tau_min_i > tau_max_i, tau_min_i = +Inf, tau_max_i = -Inf,
 * a weight not > 0, max_iterations < 0, an unknown method); PRM_ERR_NONFINITE for a NaN
 * anywhere or an infinite J0, F, preload or weight (the limits may be infinite: no limit);
 * PRM_ERR_ILL_CONDITIONED if J0 is rank-deficient (a diagonal of the QR factor below
 * PRM_DISTRIBUTE_RANK_TOL times the largest); PRM_ERR_INFEASIBLE if no efforts within the
 * limits produce F; PRM_ERR_ITERATION_LIMIT if the active-set method took max_iterations steps
 * without an answer (never with the default bound: see above); PRM_ERR_NONFINITE_OUTPUT for an
 * overflow. On a non-zero status tau is unspecified; info is filled whenever the arguments
 * passed the checks.
 *
 * Time: no allocation, no recursion; the closed form costs O(m^2 n) flops, the active-set
 * method at most prm_distribute_max_iterations() steps of O(m k + k^3) flops each.
 */
#ifndef PRM_DISTRIBUTE_H
#define PRM_DISTRIBUTE_H

#include "prm.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The controllers' ways to map their task force to actuator efforts (prm_controller_params
 * .distribution): the minimum-norm pseudo-inverse (the kernel prm_k_actuator_forces; the
 * default) or prm_distribute with the limits, preload and weights of .dist. */
enum { PRM_DISTRIBUTION_PSEUDO_INVERSE = 0, PRM_DISTRIBUTION_LIMITS = 1 };
/* prm_distribution.method: the closed form for k <= 1 and the active set for k >= 2 (AUTO),
 * or the active-set method whatever k is (ACTIVE_SET; for cross-checks). */
enum { PRM_DISTRIBUTE_AUTO = 0, PRM_DISTRIBUTE_ACTIVE_SET = 1 };

/* The dimension of the null space of J0^T, m - n. */
#define PRM_DISTRIBUTE_K (PRM_N_Q - PRM_N_X)
/* Relative size of a QR diagonal below which J0 counts as rank-deficient. */
#define PRM_DISTRIBUTE_RANK_TOL (PRM_LIT(1e3) * PRM_EPS)

typedef struct {
    prm_real tau_min[PRM_N_Q];  /* lower limits (N, N m); -INFINITY: none */
    prm_real tau_max[PRM_N_Q];  /* upper limits (>= tau_min); INFINITY: none */
    prm_real preload[PRM_N_Q];  /* p: the efforts the norm is measured from (0: minimum norm) */
    prm_real weight[PRM_N_Q];   /* w > 0 of the norm (1: the Euclidean norm) */
    int max_iterations;         /* steps of the active-set method: 0 or above the bound:
                                   prm_distribute_max_iterations() */
    int method;                 /* PRM_DISTRIBUTE_AUTO (0) or PRM_DISTRIBUTE_ACTIVE_SET */
} prm_distribution;

/* What a solve did (filled once the arguments passed the checks). */
typedef struct {
    int iterations;  /* active-set steps taken (0 for the closed form) */
    int bound;       /* the iteration bound that applied (prm_distribute_max_iterations()
                        or the smaller max_iterations) */
    int active;      /* actuators at one of their limits at the solution */
} prm_distribute_info;

/* The iteration bound (k + 1) (1 + sum_{j=1..k} C(m, j) 2^j) of the active-set method for
 * this robot's m and k (a constant; see above). */
int prm_distribute_max_iterations(void);

/* PRM_OK, PRM_ERR_NULL, PRM_ERR_DOMAIN or PRM_ERR_NONFINITE for a distribution's settings
 * (the checks of prm_distribute, in its order). */
prm_status prm_distribution_check(const prm_distribution *dist);

/* The efforts tau of the problem above for a given J0 (row-major PRM_N_Q x PRM_N_X) and F. */
prm_status prm_distribute(const prm_real J0[PRM_N_Q * PRM_N_X], const prm_real F[PRM_N_X],
                          const prm_distribution *dist, prm_real tau[PRM_N_Q],
                          prm_distribute_info *info /* may be NULL */);

/* count independent problems in one call (tests, maps of force capability): problem c has
 * J0 at J0 + c PRM_N_Q PRM_N_X, F at F + c PRM_N_X, its settings at dist[c] (or dist[0] for
 * all if shared != 0), writes tau + c PRM_N_Q, status[c] and (if info is not NULL) info[c].
 * Returns PRM_ERR_NULL (nothing written) or PRM_ERR_DOMAIN for count < 0, else PRM_OK: the
 * problems' own statuses are in status[]. */
prm_status prm_distribute_many(int count, const prm_real *J0, const prm_real *F,
                               const prm_distribution *dist, int shared, prm_real *tau,
                               int *status, prm_distribute_info *info /* may be NULL */);

/* The same at a pose X, J0 = J0(X) (not compiled with -DPRM_DISTRIBUTE_ONLY: the solver
 * alone, without a model, e.g. for other sizes PRM_N_Q x PRM_N_X): first the checks of prm_actuator_forces (pose,
 * cond(J0^T J0) <= cond_max: PRM_ERR_ILL_CONDITIONED), then prm_distribute's. */
prm_status prm_distribute_forces(const prm_model *model, const prm_real X[PRM_N_X],
                                 const prm_real F[PRM_N_X], const prm_distribution *dist,
                                 prm_real tau[PRM_N_Q],
                                 prm_distribute_info *info /* may be NULL */);

#ifdef __cplusplus
}
#endif

#endif /* PRM_DISTRIBUTE_H */
