/* prm_control.c - controllers and closed loop (see prm_control.h).
 * Hand-written; copied verbatim into generated/ by `make generate`. */
#include "prm_control.h"
#include "prm_internal.h"
#include "prm_kernels.h"
#include "prm_lanes.h"

#include <stddef.h>

#define N_TH PRM_N_THETA
#define NX PRM_N_X  /* task coordinates */
#define NQ PRM_N_Q  /* actuators */
/* Largest accepted plant parameter of prm_simulate (kg, kg m^2): keeps M and its
 * determinant far from overflow in the plant kernel. */
#define PRM_THETA_PLANT_MAX ((prm_real)PRM_THETA_MAX) /* prm_config.h */

/* A finite value outside its domain. Domains are judged on the finite values only: prm.h
 * orders PRM_ERR_DOMAIN before PRM_ERR_NONFINITE, so a NaN or an infinity is left to the
 * finiteness checks that follow. */
#define OUT_OF(valid, x) (isfinite(x) && !(valid(x)))

/* The controller parameters' domains come from the one bounds table (PRM_VALID_* of
 * prm_config.h). */
static prm_status params_domain(const prm_controller_params *p)
{
    int i;
    if (OUT_OF(PRM_VALID_DT, p->dt) || OUT_OF(PRM_VALID_S_MIN, p->s_min) ||
        OUT_OF(PRM_VALID_RHO, p->rho) || OUT_OF(PRM_VALID_DELTA, p->delta) ||
        OUT_OF(PRM_VALID_SIGMA, p->sigma)) {
        return PRM_ERR_DOMAIN;
    }
    if (isfinite(p->sigma) && isfinite(p->dt) && p->sigma * p->dt > 1) {
        return PRM_ERR_DOMAIN;  /* the leakage step would overshoot */
    }
    for (i = 0; i < NX; ++i) {
        if (OUT_OF(PRM_VALID_P, p->P[i]) || OUT_OF(PRM_VALID_Q, p->Q[i]) ||
            OUT_OF(PRM_VALID_K, p->K[i]) || OUT_OF(PRM_VALID_LAMBDA, p->Lambda[i])) {
            return PRM_ERR_DOMAIN;
        }
    }
    if (p->variant < PRM_SMC || p->variant > PRM_HIGH_FREQUENCY) return PRM_ERR_DOMAIN;
    if (p->variant == PRM_HIGH_GAIN && isfinite(p->delta) && !(p->delta > 0)) {
        return PRM_ERR_DOMAIN;
    }
    if (p->epsddot != PRM_EPSDDOT_BACKWARD && p->epsddot != PRM_EPSDDOT_ZERO) {
        return PRM_ERR_DOMAIN;
    }
    if (p->parameters != PRM_PARAMS_STANDARD && p->parameters != PRM_PARAMS_BASE) {
        return PRM_ERR_DOMAIN;
    }
    if (p->smc_norm != PRM_SMC_NORM_EUCLIDEAN && p->smc_norm != PRM_SMC_NORM_COMPONENTWISE) {
        return PRM_ERR_DOMAIN;
    }
    if (p->distribution != PRM_DISTRIBUTION_PSEUDO_INVERSE &&
        (p->distribution != PRM_DISTRIBUTION_LIMITS ||
         prm_distribution_check(&p->dist) == PRM_ERR_DOMAIN)) {
        return PRM_ERR_DOMAIN;
    }
    for (i = 0; i < N_TH; ++i) {
        if (OUT_OF(PRM_VALID_GAMMA, p->Gamma[i])) return PRM_ERR_DOMAIN;
    }
    return PRM_OK;
}

static int params_finite(const prm_controller_params *p)
{
    return prm_all_finite(p->P, NX) && prm_all_finite(p->Q, NX) && prm_all_finite(p->K, NX) &&
           prm_all_finite(p->Lambda, NX) && prm_all_finite(p->Gamma, N_TH) &&
           isfinite(p->rho) && isfinite(p->delta) && isfinite(p->s_min) && isfinite(p->dt) &&
           isfinite(p->sigma) &&
           (p->distribution != PRM_DISTRIBUTION_LIMITS ||
            prm_distribution_check(&p->dist) == PRM_OK);
}

static prm_status check_params(const prm_controller_params *p)
{
    prm_status status;
    if (p == NULL) return PRM_ERR_NULL;
    status = params_domain(p);
    if (status != PRM_OK) return status;
    return params_finite(p) ? PRM_OK : PRM_ERR_NONFINITE;
}

static int check_state_finite(const prm_controller_state *st)
{
    return prm_all_finite(st->int_eps, NX) && prm_all_finite(st->theta_hat, N_TH) &&
           prm_all_finite(st->Xdot_prev, NX) && prm_all_finite(st->theta_hat0, N_TH);
}

prm_status prm_controller_init(const prm_controller_params *params,
                               const prm_real theta_hat0[PRM_N_THETA], prm_controller_state *state)
{
    int i;
    prm_status status;
    if (state == NULL || theta_hat0 == NULL || params == NULL) return PRM_ERR_NULL;
    status = check_params(params);
    if (status != PRM_OK) return status;
    if (!prm_all_finite(theta_hat0, N_TH)) return PRM_ERR_NONFINITE;
    for (i = 0; i < NX; ++i) {
        state->int_eps[i] = PRM_LIT(0.0);
        state->Xdot_prev[i] = PRM_LIT(0.0);
    }
    for (i = 0; i < N_TH; ++i) state->theta_hat[i] = state->theta_hat0[i] = theta_hat0[i];
    state->has_prev = 0;
    return PRM_OK;
}

/* H v with H = I - 1 1^T / n (for n = 3, (1/3)[[2,-1,-1],[-1,2,-1],[-1,-1,2]]): v minus
 * its mean. */
static void sync_error(const prm_real v[NX], prm_real out[NX])
{
    prm_real mean = v[0];
    int i;
    for (i = 1; i < NX; ++i) mean += v[i];
    mean /= (prm_real)NX;
    for (i = 0; i < NX; ++i) out[i] = v[i] - mean;
}

/* The next controller state, computed by control_law and committed only on success. */
typedef struct {
    prm_real int_eps[NX];
    prm_real theta_hat[N_TH];
} next_state;

/* What the law computes before the regressor: the errors and the reference motion. */
typedef struct {
    prm_real e[NX], eps[NX], e_star[NX], Xdot_r[NX], Xddot_r[NX], S[NX];
} reference;

/* Standard parameters theta, or the base parameters beta (Y_b is PRM_N_X x PRM_N_BASE). */
static int n_params(const prm_controller_params *p)
{
    return p->parameters == PRM_PARAMS_BASE ? PRM_N_BASE : N_TH;
}

/* The law up to the regressor's arguments X, Xdot, Xdot_r, Xddot_r. */
static void control_reference(const prm_controller_params *p, const prm_controller_state *st,
                              const prm_real X[NX], const prm_real Xdot[NX],
                              const prm_real X_d[NX], const prm_real Xdot_d[NX],
                              const prm_real Xddot_d[NX], reference *r)
{
    prm_real edot[NX], eddot[NX], epsdot[NX], epsddot[NX], edot_star[NX];
    int i;
    for (i = 0; i < NX; ++i) {
        r->e[i] = X_d[i] - X[i];
        edot[i] = Xdot_d[i] - Xdot[i];
        /* Xddot is not measured: backward difference of the measured velocity. */
        eddot[i] = st->has_prev ? Xddot_d[i] - (Xdot[i] - st->Xdot_prev[i]) / p->dt
                                : Xddot_d[i];
    }
    sync_error(r->e, r->eps);
    sync_error(edot, epsdot);
    sync_error(eddot, epsddot);
    for (i = 0; i < NX; ++i) {
        if (p->epsddot == PRM_EPSDDOT_ZERO) epsddot[i] = PRM_LIT(0.0);
        r->e_star[i] = r->e[i] + p->P[i] * r->eps[i] + p->Q[i] * st->int_eps[i];
        edot_star[i] = edot[i] + p->P[i] * epsdot[i] + p->Q[i] * r->eps[i];
        r->Xdot_r[i] = Xdot_d[i] + p->P[i] * epsdot[i] + p->Q[i] * r->eps[i]
                       + p->Lambda[i] * r->e_star[i];
        r->Xddot_r[i] = Xddot_d[i] + p->P[i] * epsddot[i] + p->Q[i] * epsdot[i]
                        + p->Lambda[i] * edot_star[i];
        r->S[i] = r->Xdot_r[i] - Xdot[i];
    }
}

/* The task-space control u = Y theta_hat + K S + u_aux, from the regressor Y. */
static void control_force(const prm_controller_params *p, const prm_controller_state *st,
                          const reference *r, const prm_real *Y, prm_real u[NX])
{
    const int n = n_params(p);
    prm_real norm_S, gain;
    int i, j;
    norm_S = r->S[0] * r->S[0];
    for (i = 1; i < NX; ++i) norm_S += r->S[i] * r->S[i];
    norm_S = PRM_SQRT(norm_S);
    switch (p->variant) {
    case PRM_HIGH_GAIN:
        gain = p->rho * p->rho / p->delta;
        break;
    case PRM_HIGH_FREQUENCY: {
        prm_real den = p->rho * norm_S + p->delta, floor_ = p->rho * p->s_min;
        /* rho = 0 switches the robust term off (with delta = 0 the formula would be 0/0) */
        gain = p->rho > 0 ? p->rho * p->rho / (den > floor_ ? den : floor_) : PRM_LIT(0.0);
        break;
    }
    default:
        gain = p->rho / (norm_S > p->s_min ? norm_S : p->s_min);
        break;
    }
    for (i = 0; i < NX; ++i) {
        prm_real y_theta = PRM_LIT(0.0), g = gain;
        for (j = 0; j < n; ++j) y_theta += Y[n * i + j] * st->theta_hat[j];
        if (p->variant == PRM_SMC && p->smc_norm == PRM_SMC_NORM_COMPONENTWISE) {
            const prm_real a = PRM_FABS(r->S[i]);  /* rho sign(S_i), boundary layer s_min */
            g = p->rho / (a > p->s_min ? a : p->s_min);
        }
        u[i] = y_theta + p->K[i] * r->S[i] + g * r->S[i];
    }
}

/* Forward Euler for the integral and the adaptive law theta_hat_dot = Gamma Y^T S
 * - sigma (theta_hat - theta_hat0) (with sigma = 0, exactly the paper's law); the signals. */
static void control_update(const prm_controller_params *p, const prm_controller_state *st,
                           const reference *r, const prm_real *Y, const prm_real u[NX],
                           prm_controller_signals *sig, next_state *next)
{
    const int n = n_params(p);
    int i, j;
    for (j = 0; j < N_TH; ++j) {
        prm_real ys = PRM_LIT(0.0);
        if (j < n) {
            ys = Y[j] * r->S[0];
            for (i = 1; i < NX; ++i) ys += Y[n * i + j] * r->S[i];
        }
        next->theta_hat[j] = st->theta_hat[j] + p->dt * p->Gamma[j] * ys
                             - p->dt * p->sigma * (st->theta_hat[j] - st->theta_hat0[j]);
    }
    for (i = 0; i < NX; ++i) {
        next->int_eps[i] = st->int_eps[i] + p->dt * r->eps[i];
        sig->e[i] = r->e[i];
        sig->eps[i] = r->eps[i];
        sig->e_star[i] = r->e_star[i];
        sig->S[i] = r->S[i];
        sig->u[i] = u[i];
    }
}

/* The regressor of the controller's parameter set (standard or base). */
static void regressor_of(const prm_controller_params *p, const prm_real X[NX],
                         const prm_real Xdot[NX], const reference *r, prm_real *Y)
{
    if (n_params(p) == N_TH) {
        prm_k_regressor(X, Xdot, r->Xdot_r, r->Xddot_r, Y);
    } else {
        prm_k_base_regressor(X, Xdot, r->Xdot_r, r->Xddot_r, Y);
    }
}

/* With PRM_DISTRIBUTION_LIMITS, the efforts within the limits in place of the minimum-norm
 * ones of the kernel (tau_a unchanged otherwise); their status. */
static prm_status distribute_control(const prm_controller_params *p, const prm_real X[NX],
                              const prm_real u[NX], prm_real tau_a[NQ])
{
    prm_real J0[NQ * NX], tau[NQ];
    int i;
    prm_status status;
    if (p->distribution != PRM_DISTRIBUTION_LIMITS) return PRM_OK;
    prm_k_jacobian(X, J0);  /* the matrix of prm_k_actuator_forces */
    status = prm_distribute(J0, u, &p->dist, tau, NULL);
    if (status == PRM_OK) {
        for (i = 0; i < NQ; ++i) tau_a[i] = tau[i];
    }
    return status;
}

/* The control law on validated inputs: tau_a, the signals and the next state (the state
 * itself is not touched). Returns cond(J0^T J0); *dist the distribution's status. */
static prm_real control_law(const prm_controller_params *p, const prm_controller_state *st,
                            const prm_real X[NX], const prm_real Xdot[NX], const prm_real X_d[NX],
                            const prm_real Xdot_d[NX], const prm_real Xddot_d[NX],
                            prm_real tau_a[NQ], prm_controller_signals *sig, next_state *next,
                            prm_status *dist)
{
    reference r;
    prm_real u[NX], Y[NX * N_TH], cond[1];
    control_reference(p, st, X, Xdot, X_d, Xdot_d, Xddot_d, &r);
    regressor_of(p, X, Xdot, &r, Y);
    control_force(p, st, &r, Y, u);
    prm_k_actuator_forces(X, u, tau_a, cond);
    *dist = distribute_control(p, X, u, tau_a);
    control_update(p, st, &r, Y, u, sig, next);
    return cond[0];
}

/* Checks of the outcome of control_law at the measured pose X: conditioning (cond_max and
 * singularity_min), the distribution (dist, its status), then finiteness of everything. */
static prm_status check_control(const prm_model *model, const prm_real X[NX], prm_real cond,
                                prm_status dist, const prm_real tau_a[NQ],
                                const prm_controller_signals *sig, const next_state *next)
{
    if (!(cond <= model->limits.cond_max)) return PRM_ERR_ILL_CONDITIONED;
    if (prm_check_singularity(model, X) != PRM_OK) return PRM_ERR_ILL_CONDITIONED;
    if (dist != PRM_OK) return dist;
    if (!prm_all_finite(tau_a, NQ) || !prm_all_finite(sig->e, NX) ||
        !prm_all_finite(sig->eps, NX) || !prm_all_finite(sig->e_star, NX) ||
        !prm_all_finite(sig->S, NX) || !prm_all_finite(sig->u, NX) ||
        !prm_all_finite(next->int_eps, NX) || !prm_all_finite(next->theta_hat, N_TH)) {
        return PRM_ERR_NONFINITE_OUTPUT;
    }
    return PRM_OK;
}

static void commit(prm_controller_state *st, const next_state *next, const prm_real Xdot[NX])
{
    int i;
    for (i = 0; i < N_TH; ++i) st->theta_hat[i] = next->theta_hat[i];
    for (i = 0; i < NX; ++i) {
        st->int_eps[i] = next->int_eps[i];
        st->Xdot_prev[i] = Xdot[i];
    }
    st->has_prev = 1;
}

/* Usable limits and a pose inside the workspace (via the checked inverse kinematics);
 * q receives the limb lengths. PRM_ERR_NONFINITE for a non-finite pose. */
static prm_status check_pose(const prm_model *model, const prm_real X[NX], prm_real q[NQ])
{
    prm_real s[3 * NQ];
    prm_status status = prm_inverse_kinematics(model, X, q, s);
    /* The inverse kinematics' own overflow is a pose outside the workspace. */
    return status == PRM_ERR_NONFINITE_OUTPUT ? PRM_ERR_STROKE : status;
}

prm_status prm_controller_step(const prm_model *model, const prm_controller_params *params,
                               prm_controller_state *state, const prm_real X[NX],
                               const prm_real Xdot[NX], const prm_real X_d[NX],
                               const prm_real Xdot_d[NX], const prm_real Xddot_d[NX],
                               prm_real tau_a[NQ], prm_controller_signals *signals)
{
    prm_status status, dist;
    int i;
    prm_real cond, q[NQ], tau[NQ];
    prm_controller_signals sig;
    next_state next;
    if (model == NULL || params == NULL || state == NULL || X == NULL || Xdot == NULL ||
        X_d == NULL || Xdot_d == NULL || Xddot_d == NULL || tau_a == NULL) {
        return PRM_ERR_NULL;
    }
    status = prm_check_model(model);
    if (status == PRM_ERR_DOMAIN) return status;  /* model->theta is not used here */
    status = check_params(params);
    if (status != PRM_OK) return status;
    if (!prm_all_finite(X, NX) || !prm_all_finite(Xdot, NX) || !prm_all_finite(X_d, NX) ||
        !prm_all_finite(Xdot_d, NX) || !prm_all_finite(Xddot_d, NX) || !check_state_finite(state)) {
        return PRM_ERR_NONFINITE;
    }
    status = check_pose(model, X, q);
    if (status != PRM_OK) return status;
    if (check_pose(model, X_d, q) != PRM_OK) return PRM_ERR_DOMAIN;  /* as prm_simulate */
    cond = control_law(params, state, X, Xdot, X_d, Xdot_d, Xddot_d, tau, &sig, &next, &dist);
    status = check_control(model, X, cond, dist, tau, &sig, &next);
    if (status != PRM_OK) return status;
    commit(state, &next, Xdot);
    for (i = 0; i < NQ; ++i) tau_a[i] = tau[i];
    if (signals != NULL) *signals = sig;
    return PRM_OK;
}

static void trajectory_at(const prm_trajectory *traj, prm_real t, prm_real X_d[NX],
                          prm_real Xdot_d[NX], prm_real Xddot_d[NX])
{
    int i, k;
    for (i = 0; i < NX; ++i) {
        X_d[i] = traj->offset[i];
        Xdot_d[i] = PRM_LIT(0.0);
        Xddot_d[i] = PRM_LIT(0.0);
        for (k = 0; k < traj->n_terms[i]; ++k) {
            const prm_real w = traj->w[i][k], sn = PRM_SIN(w * t), cs = PRM_COS(w * t);
            const prm_real pos = traj->s[i][k] * sn + traj->c[i][k] * cs;
            X_d[i] += pos;
            Xdot_d[i] += w * (traj->s[i][k] * cs - traj->c[i][k] * sn);
            Xddot_d[i] -= w * w * pos;
        }
    }
}

static prm_status trajectory_domain(const prm_trajectory *traj)
{
    int i;
    for (i = 0; i < NX; ++i) {
        if (traj->n_terms[i] < 0 || traj->n_terms[i] > PRM_TRAJ_MAX_TERMS) return PRM_ERR_DOMAIN;
    }
    return PRM_OK;
}

/* The domain (n_terms) first, then the values (the order of prm.h). */
static int trajectory_finite(const prm_trajectory *traj)
{
    int i;
    if (!prm_all_finite(traj->offset, NX)) return 0;
    for (i = 0; i < NX; ++i) {
        const int n = traj->n_terms[i];
        if (!prm_all_finite(traj->s[i], n) || !prm_all_finite(traj->c[i], n) ||
            !prm_all_finite(traj->w[i], n)) {
            return 0;
        }
    }
    return 1;
}

static prm_status check_trajectory(const prm_trajectory *traj)
{
    prm_status status = trajectory_domain(traj);
    if (status != PRM_OK) return status;
    return trajectory_finite(traj) ? PRM_OK : PRM_ERR_NONFINITE;
}

prm_status prm_trajectory_eval(const prm_trajectory *traj, prm_real t, prm_real X_d[NX],
                               prm_real Xdot_d[NX], prm_real Xddot_d[NX])
{
    prm_status status;
    if (traj == NULL || X_d == NULL || Xdot_d == NULL || Xddot_d == NULL) return PRM_ERR_NULL;
    status = check_trajectory(traj);
    if (status != PRM_OK) return status;
    if (!isfinite(t)) return PRM_ERR_NONFINITE;
    trajectory_at(traj, t, X_d, Xdot_d, Xddot_d);
    return prm_all_finite(X_d, NX) && prm_all_finite(Xdot_d, NX) && prm_all_finite(Xddot_d, NX)
               ? PRM_OK : PRM_ERR_NONFINITE_OUTPUT;
}

double prm_random_uniform(unsigned long long *state)
{
    unsigned long long z;
    if (state == NULL) return -1.0;
    z = (*state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    z = z ^ (z >> 31);
    return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}

/* n Gaussian numbers (n even) by Box-Muller on pairs of draws (u1, u2):
 * sqrt(-2 ln(1 - u1)) cos(2 pi u2), then the same with sin. */
static void random_normal(unsigned long long *state, prm_real *out, int n)
{
    int i;
    for (i = 0; i + 1 < n; i += 2) {
        const prm_real v = (prm_real)(1.0 - prm_random_uniform(state));  /* in (0, 1] */
        const prm_real a = PRM_LIT(6.283185307179586) * (prm_real)prm_random_uniform(state);
        const prm_real r = PRM_SQRT(PRM_LIT(-2.0) * PRM_LOG(v));
        out[i] = r * PRM_COS(a);
        out[i + 1] = r * PRM_SIN(a);
    }
}

/* Plant acceleration with the actuator forces held: F_X = J0(X)^T tau_a - tau_d (one kernel). */
static void plant(const prm_real *theta, const prm_real X[NX], const prm_real Xdot[NX],
                  const prm_real tau_a[NQ], const prm_real tau_d[NX], prm_real Xddot[NX])
{
    prm_k_plant_acceleration(X, Xdot, tau_a, tau_d, theta, Xddot);
}

static void put(prm_real *dst, long row, const prm_real *src, int n)
{
    int i;
    if (dst == NULL) return;
    for (i = 0; i < n; ++i) dst[row * n + i] = src[i];
}

/* Ideal forces: the true model's minimum-norm actuator forces along the desired motion. */
static void ideal_forces(const prm_real *theta, const prm_real X_d[NX], const prm_real Xdot_d[NX],
                         const prm_real Xddot_d[NX], prm_real tau_d_ideal[NQ])
{
    static const prm_real no_wrench[6] = {0, 0, 0, 0, 0, 0};
    prm_real M[NX * NX], h[NX], F[NX], cond[1];
    int i, j;
    prm_k_mass_matrix(X_d, theta, M);
    prm_k_bias(X_d, Xdot_d, theta, no_wrench, h);
    for (i = 0; i < NX; ++i) {
        F[i] = M[NX * i] * Xddot_d[0];
        for (j = 1; j < NX; ++j) F[i] += M[NX * i + j] * Xddot_d[j];
        F[i] += h[i];
    }
    prm_k_actuator_forces(X_d, F, tau_d_ideal, cond);
}

/* The plant's state: finite (else it diverged), then inside the workspace. */
static prm_status check_state(const prm_model *model, const prm_real X[NX], const prm_real Xdot[NX],
                              prm_real q[NQ])
{
    if (!prm_all_finite(X, NX) || !prm_all_finite(Xdot, NX)) return PRM_ERR_NONFINITE_OUTPUT;
    return check_pose(model, X, q);
}

#if PRM_N_FULL_BODIES > 0
/* A body's pseudo-inertia [[tr(I)/2 - I, h], [h^T, m]] (theta block m, h, Ixx, Ixy, Iyy,
 * Ixz, Iyz, Izz about its frame's origin) is positive definite: a 4 x 4 Cholesky. */
static int pseudo_inertia_definite(const prm_real p[10])
{
    const prm_real half = PRM_LIT(0.5) * (p[4] + p[6] + p[9]);
    prm_real J[4][4];
    int i, j, k;
    J[0][0] = half - p[4]; J[0][1] = -p[5]; J[0][2] = -p[7]; J[0][3] = p[1];
    J[1][1] = half - p[6]; J[1][2] = -p[8]; J[1][3] = p[2];
    J[2][2] = half - p[9]; J[2][3] = p[3];
    J[3][3] = p[0];
    for (j = 0; j < 4; ++j) {
        prm_real d = J[j][j];
        for (k = 0; k < j; ++k) d -= J[k][j] * J[k][j];
        if (!(d > 0)) return 0;
        d = PRM_SQRT(d);
        J[j][j] = d;
        for (i = j + 1; i < 4; ++i) {
            prm_real v = J[j][i];
            for (k = 0; k < j; ++k) v -= J[k][j] * J[k][i];
            J[j][i] = v / d;
        }
    }
    return 1;
}
#endif

/* The plant's parameters: physical so that M is positive definite everywhere (each entry's
 * sign as prm_config.h's PRM_THETA_SIGNS_INIT says: the platform's mass and inertias > 0,
 * the limbs' and the friction coefficients >= 0; a ten-parameter body's pseudo-inertia
 * positive definite; none above PRM_THETA_PLANT_MAX in magnitude), judged on the finite
 * values (their finiteness is checked after every domain, as prm.h orders). */
static prm_status plant_theta_domain(const prm_real theta[N_TH])
{
    static const signed char sign[N_TH] = PRM_THETA_SIGNS_INIT;
    int i;
    for (i = 0; i < N_TH; ++i) {
        if (!isfinite(theta[i])) continue;
        if (!(PRM_FABS(theta[i]) <= PRM_THETA_PLANT_MAX) ||
            (sign[i] == PRM_THETA_POSITIVE && !(theta[i] > 0)) ||
            (sign[i] == PRM_THETA_NONNEG && !(theta[i] >= 0))) {
            return PRM_ERR_DOMAIN;
        }
    }
#if PRM_N_FULL_BODIES > 0
    {
        static const int full[PRM_N_FULL_BODIES] = PRM_FULL_BODIES_INIT;
        int b;
        for (b = 0; b < PRM_N_FULL_BODIES; ++b) {
            if (prm_all_finite(theta + full[b], 10) &&
                !pseudo_inertia_definite(theta + full[b])) {
                return PRM_ERR_DOMAIN;
            }
        }
    }
#endif
    return PRM_OK;
}

static prm_status check_settings(const prm_sim_settings *s, const prm_log *log)
{
    int i;
    if (s->n_steps < 0 || s->log_every < 1 || !(s->noise >= 0) || !isfinite(s->noise) ||
        s->disturbance_hold < 0 ||
        (s->disturbance_space != PRM_DISTURBANCE_TASK &&
         s->disturbance_space != PRM_DISTURBANCE_JOINT)) {
        return PRM_ERR_DOMAIN;
    }
    for (i = 0; i < NQ; ++i) {
        if (!(s->force_max[i] > 0)) return PRM_ERR_DOMAIN;
    }
    for (i = 0; i < NX; ++i) {
        if (!(s->sensor_noise_X[i] >= 0) || !isfinite(s->sensor_noise_X[i]) ||
            !(s->sensor_noise_Xdot[i] >= 0) || !isfinite(s->sensor_noise_Xdot[i])) {
            return PRM_ERR_DOMAIN;
        }
    }
    if (s->disturbance != NULL && s->disturbance_rows < s->n_steps) return PRM_ERR_DOMAIN;
    if (log != NULL && log->capacity < 0) return PRM_ERR_DOMAIN;
    return PRM_OK;
}

/* Values of a disturbance row: PRM_N_Q in the joint space, PRM_N_X in the task space. */
static int disturbance_width(const prm_sim_settings *s)
{
    return s->disturbance_space == PRM_DISTURBANCE_JOINT ? NQ : NX;
}

/* A given disturbance's first n rows are finite (NULL: nothing given). */
static int disturbance_finite(const prm_sim_settings *s, long n)
{
    const int w = disturbance_width(s);
    long k;
    if (s->disturbance == NULL) return 1;
    for (k = 0; k < n; ++k) {
        if (!prm_all_finite(s->disturbance + (size_t)k * (size_t)w, w)) return 0;
    }
    return 1;
}

/* The disturbance of period k (held with tau_a over it): the given row k, or drawn from rng
 * (U[-noise, noise] per component) at the periods k with k % hold == 0 (every period for a
 * hold of 0 or 1) and else the previous draw, kept in d (joint space) or tau_d (task). */
static void disturbance_at(const prm_sim_settings *s, int joint, long k,
                           unsigned long long *rng, prm_real d[NQ], prm_real tau_d[NX])
{
    int i;
    if (s->disturbance != NULL) {
        const prm_real *row = s->disturbance + (size_t)k * (size_t)(joint ? NQ : NX);
        for (i = 0; i < (joint ? NQ : NX); ++i) {
            if (joint) d[i] = row[i]; else tau_d[i] = row[i];
        }
        return;
    }
    if (s->disturbance_hold <= 1 || k % s->disturbance_hold == 0) {
        for (i = 0; i < (joint ? NQ : NX); ++i) {
            const prm_real v = s->noise * (prm_real)(2.0 * prm_random_uniform(rng) - 1.0);
            if (joint) d[i] = v; else tau_d[i] = v;
        }
    }
}

/* This period's sensor noise: what is added to the X and Xdot the controller sees. */
static void sensor_offsets(const prm_sim_settings *s, unsigned long long *rng, prm_real oX[NX],
                           prm_real oV[NX])
{
    prm_real n[2 * NX];
    int i;
    random_normal(rng, n, 2 * NX);
    for (i = 0; i < NX; ++i) {
        oX[i] = s->sensor_noise_X[i] * n[i];
        oV[i] = s->sensor_noise_Xdot[i] * n[NX + i];
    }
}

static int sensor_noise_on(const prm_sim_settings *s)
{
    int i, on = 0;
    for (i = 0; i < NX; ++i) on |= s->sensor_noise_X[i] > 0 || s->sensor_noise_Xdot[i] > 0;
    return on;
}

prm_status prm_sim_draws(const prm_sim_settings *settings, long n, prm_real *disturbance,
                         prm_real *sensor_X, prm_real *sensor_Xdot)
{
    unsigned long long rng, rng_sensor;
    prm_real d[NQ], tau_d[NX], oX[NX], oV[NX];
    const int joint = settings != NULL && settings->disturbance_space == PRM_DISTURBANCE_JOINT;
    int i, sensed;
    long k;
    if (settings == NULL) return PRM_ERR_NULL;
    if (n < 0 || check_settings(settings, NULL) != PRM_OK ||
        (settings->disturbance != NULL && settings->disturbance_rows < n)) {
        return PRM_ERR_DOMAIN;
    }
    if (!disturbance_finite(settings, n)) return PRM_ERR_NONFINITE;
    rng = settings->seed;
    rng_sensor = settings->seed + 0x8000000000000000ULL;
    sensed = sensor_noise_on(settings);
    for (i = 0; i < NQ; ++i) d[i] = PRM_LIT(0.0);
    for (i = 0; i < NX; ++i) tau_d[i] = oX[i] = oV[i] = PRM_LIT(0.0);
    for (k = 0; k < n; ++k) {
        disturbance_at(settings, joint, k, &rng, d, tau_d);
        if (sensed) sensor_offsets(settings, &rng_sensor, oX, oV);
        if (disturbance != NULL) put(disturbance, k, joint ? d : tau_d, joint ? NQ : NX);
        put(sensor_X, k, oX, NX);
        put(sensor_Xdot, k, oV, NX);
    }
    return PRM_OK;
}

static void fill_result(prm_sim_result *result, prm_status status, long step, prm_real t,
                        const prm_real *X, const prm_real *Xdot, const prm_real *tau_a)
{
    int i;
    result->status = status;
    result->step = step;
    result->t = t;
    for (i = 0; i < NX; ++i) {
        result->X[i] = X != NULL ? X[i] : PRM_LIT(0.0);
        result->Xdot[i] = Xdot != NULL ? Xdot[i] : PRM_LIT(0.0);
    }
    for (i = 0; i < NQ; ++i) result->tau_a[i] = tau_a != NULL ? tau_a[i] : PRM_LIT(0.0);
}

/* Arguments of prm_simulate, before any period. */
static prm_status check_run(const prm_model *model, const prm_controller_params *params,
                            const prm_controller_state *state, const prm_trajectory *traj,
                            const prm_sim_settings *settings, const prm_real X0[NX],
                            const prm_real Xdot0[NX], const prm_log *log)
{
    prm_status status;
    if (model == NULL || params == NULL || state == NULL || traj == NULL || settings == NULL ||
        X0 == NULL || Xdot0 == NULL) {
        return PRM_ERR_NULL;
    }
    /* Every domain, then every value (the order of prm.h). */
    status = prm_check_model(model);
    if (status == PRM_ERR_DOMAIN) return status;
    status = params_domain(params);
    if (status != PRM_OK) return status;
    status = check_settings(settings, log);
    if (status != PRM_OK) return status;
    status = trajectory_domain(traj);
    if (status != PRM_OK) return status;
    status = plant_theta_domain(model->theta);
    if (status != PRM_OK) return status;
    if (!params_finite(params) || !trajectory_finite(traj) || !prm_all_finite(X0, NX) ||
        !prm_all_finite(Xdot0, NX) || !check_state_finite(state) ||
        !prm_all_finite(model->theta, N_TH) || !disturbance_finite(settings, settings->n_steps)) {
        return PRM_ERR_NONFINITE;
    }
    return PRM_OK;
}

/* -- The closed loop: each run's period in three parts around the kernels, so that up to
 * PRM_LANES runs (lanes) advance in lockstep, their kernels evaluated in one call. -- */

/* One run in a lane: prm_simulate's loop state. */
typedef struct {
    const prm_sim_run *run;  /* NULL: the lane is free */
    prm_real X[NX], Xdot[NX], X_d[NX], Xdot_d[NX], Xddot_d[NX], tau_a[NQ], tau_d[NX];
    prm_real q[NQ], qd[NQ], tau_last[NQ], X_prev[NX], Xdot_prev[NX];
    prm_real tau_p[NQ], d[NQ], Xm[NX], Xdotm[NX];  /* plant's forces; measured */
    prm_real Y[NX * N_TH], u[NX], cond;
    prm_status dist;  /* the distribution's status */
    prm_real kx[4][NX], kv[4][NX], Xs[NX], Vs[NX];  /* the RK4 stages */
    reference ref;
    prm_controller_signals sig;
    next_state next;
    unsigned long long rng, rng_sensor;
    int joint, sensed, computed;
    prm_status status;
    long k;
} lane;

/* Starts a run in a free lane: prm_simulate's checks before any period. 0 if the run
 * ended there (result written). */
static int lane_start(lane *L, const prm_sim_run *r)
{
    const prm_sim_settings *settings = r->settings;
    int i;
    fill_result(r->result, PRM_OK, 0, PRM_LIT(0.0), r->X0, r->Xdot0, NULL);
    if (r->log != NULL) r->log->count = 0;
    L->status = check_run(r->model, r->params, r->state, r->traj, settings, r->X0, r->Xdot0,
                          r->log);
    if (L->status != PRM_OK) {
        r->result->status = L->status;
        return 0;
    }
    L->run = r;
    L->rng = settings->seed;
    L->rng_sensor = settings->seed + 0x8000000000000000ULL;  /* a stream 2^63 draws away */
    L->joint = settings->disturbance_space == PRM_DISTURBANCE_JOINT;
    L->computed = 0;
    L->k = 0;
    L->sensed = sensor_noise_on(settings);
    for (i = 0; i < NX; ++i) {
        L->X[i] = r->X0[i];
        L->Xdot[i] = r->Xdot0[i];
        L->tau_d[i] = PRM_LIT(0.0);
    }
    for (i = 0; i < NQ; ++i) L->d[i] = PRM_LIT(0.0);
    return 1;
}

/* Where the run stopped (L->status) or ended: its result; frees the lane. */
static void lane_end(lane *L)
{
    const prm_sim_run *r = L->run;
    long k = L->k;
    int i;
    prm_status status = L->status;
    if (status == PRM_OK) status = check_state(r->model, L->X, L->Xdot, L->q);
    if (status == PRM_ERR_NONFINITE_OUTPUT && k > 0 && !(prm_all_finite(L->X, NX) &&
                                                        prm_all_finite(L->Xdot, NX))) {
        /* Diverged within the last period: report where it started, the last finite state. */
        --k;
        for (i = 0; i < NX; ++i) {
            L->X[i] = L->X_prev[i];
            L->Xdot[i] = L->Xdot_prev[i];
        }
    }
    fill_result(r->result, status, k, (prm_real)k * r->params->dt, L->X, L->Xdot,
                L->computed ? L->tau_last : NULL);
    L->run = NULL;
}

/* The period's start, up to the regressor's arguments. 0 to go on; else the run ended
 * (all periods run: L->status is PRM_OK) or stopped (L->status). */
static int lane_begin(lane *L)
{
    const prm_sim_run *r = L->run;
    const prm_sim_settings *settings = r->settings;
    const prm_model *model = r->model;
    const prm_real t = (prm_real)L->k * r->params->dt;
    int i;
    if (L->k >= settings->n_steps) return 1;
    if (settings->interrupt != NULL && *settings->interrupt != 0) {
        L->status = PRM_ERR_INTERRUPTED;
        return 1;
    }
    L->status = check_state(model, L->X, L->Xdot, L->q);
    if (L->status != PRM_OK) return 1;
    if (L->k == 0) {  /* the plant's M must be usable (positive definite, conditioned) */
        static const prm_real zero[NX] = {0};
        prm_real Xddot[NX];
        if (prm_forward_dynamics(model, L->X, L->Xdot, zero, NULL, NULL, Xddot) ==
            PRM_ERR_ILL_CONDITIONED) {
            L->status = PRM_ERR_ILL_CONDITIONED;
            return 1;
        }
    }
    trajectory_at(r->traj, t, L->X_d, L->Xdot_d, L->Xddot_d);
    if (check_pose(model, L->X_d, L->qd) != PRM_OK || !prm_all_finite(L->Xdot_d, NX) ||
        !prm_all_finite(L->Xddot_d, NX)) {
        L->status = PRM_ERR_DOMAIN;  /* the desired motion is outside the workspace */
        return 1;
    }
    for (i = 0; i < NX; ++i) {  /* what the controller sees */
        L->Xm[i] = L->X[i];
        L->Xdotm[i] = L->Xdot[i];
    }
    if (L->sensed) {
        prm_real oX[NX], oV[NX];
        sensor_offsets(settings, &L->rng_sensor, oX, oV);
        for (i = 0; i < NX; ++i) {
            L->Xm[i] += oX[i];
            L->Xdotm[i] += oV[i];
        }
    }
    control_reference(r->params, r->state, L->Xm, L->Xdotm, L->X_d, L->Xdot_d, L->Xddot_d,
                      &L->ref);
    return 0;
}

/* The logged sample of period k (before the state is committed); 0 if it is not finite. */
/* The logged quantities of a sample that are not the controller's (prm_sim_sample). 0 if
 * they are not finite. */
static int sample_of(const prm_real *theta, const prm_real X[NX], const prm_real Xdot[NX],
                     const prm_real X_d[NX], const prm_real Xdot_d[NX],
                     const prm_real Xddot_d[NX], const prm_real tau_p[NQ],
                     const prm_real tau_d[NX], const prm_real *d, prm_real tad[NQ],
                     prm_real Xddot[NX], prm_real F_X[NX], prm_real tau_d_log[NX])
{
    prm_real J0[NQ * NX];
    int i, j;
    ideal_forces(theta, X_d, Xdot_d, Xddot_d, tad);
    /* The pair that satisfies the dynamics exactly at t: the acceleration of the first RK4
     * stage and the task-space force it results from. */
    plant(theta, X, Xdot, tau_p, tau_d, Xddot);
    prm_k_jacobian(X, J0);
    for (j = 0; j < NX; ++j) {
        F_X[j] = -tau_d[j];
        tau_d_log[j] = tau_d[j];  /* joint space: -J0^T d, the task equivalent */
        for (i = 0; i < NQ; ++i) {
            F_X[j] += J0[NX * i + j] * tau_p[i];
            if (d != NULL) tau_d_log[j] -= J0[NX * i + j] * d[i];
        }
    }
    return prm_all_finite(tad, NQ) && prm_all_finite(Xddot, NX) && prm_all_finite(F_X, NX);
}

prm_status prm_sim_sample(const prm_model *model, const prm_real X[NX], const prm_real Xdot[NX],
                          const prm_real X_d[NX], const prm_real Xdot_d[NX],
                          const prm_real Xddot_d[NX], const prm_real tau[NQ],
                          const prm_real tau_d[NX], const prm_real d[NQ], prm_real q[NQ],
                          prm_real q_d[NQ], prm_real tau_a_d[NQ], prm_real Xddot[NX],
                          prm_real F_X[NX], prm_real tau_d_log[NX])
{
    prm_status status;
    if (model == NULL || X == NULL || Xdot == NULL || X_d == NULL || Xdot_d == NULL ||
        Xddot_d == NULL || tau == NULL || tau_d == NULL || q == NULL || q_d == NULL ||
        tau_a_d == NULL || Xddot == NULL || F_X == NULL || tau_d_log == NULL) {
        return PRM_ERR_NULL;
    }
    status = prm_check_model(model);
    if (status != PRM_OK) return status;
    if (plant_theta_domain(model->theta) != PRM_OK) return PRM_ERR_DOMAIN;
    if (!prm_all_finite(X, NX) || !prm_all_finite(Xdot, NX) || !prm_all_finite(X_d, NX) ||
        !prm_all_finite(Xdot_d, NX) || !prm_all_finite(Xddot_d, NX) ||
        !prm_all_finite(tau, NQ) || !prm_all_finite(tau_d, NX) ||
        (d != NULL && !prm_all_finite(d, NQ)) || !prm_all_finite(model->theta, N_TH)) {
        return PRM_ERR_NONFINITE;
    }
    status = check_pose(model, X, q);
    if (status != PRM_OK) return status;
    if (check_pose(model, X_d, q_d) != PRM_OK) return PRM_ERR_DOMAIN;
    return sample_of(model->theta, X, Xdot, X_d, Xdot_d, Xddot_d, tau, tau_d, d, tau_a_d, Xddot,
                     F_X, tau_d_log) ? PRM_OK : PRM_ERR_NONFINITE_OUTPUT;
}

static int lane_log(lane *L)
{
    const prm_sim_run *r = L->run;
    prm_log *log = r->log;
    prm_real tad[NQ], tt = (prm_real)L->k * r->params->dt, Xddot[NX], F_X[NX];
    prm_real tau_d_log[NX];
    if (!sample_of(r->model->theta, L->X, L->Xdot, L->X_d, L->Xdot_d, L->Xddot_d, L->tau_p,
                   L->tau_d, L->joint ? L->d : NULL, tad, Xddot, F_X, tau_d_log)) {
        return 0;
    }
    {
        const long row = log->count++;
        put(log->t, row, &tt, 1);
        put(log->X, row, L->X, NX);
        put(log->Xdot, row, L->Xdot, NX);
        put(log->X_d, row, L->X_d, NX);
        put(log->e, row, L->sig.e, NX);
        put(log->eps, row, L->sig.eps, NX);
        put(log->e_star, row, L->sig.e_star, NX);
        put(log->S, row, L->sig.S, NX);
        put(log->u, row, L->sig.u, NX);
        put(log->q, row, L->q, NQ);
        put(log->q_d, row, L->qd, NQ);
        put(log->tau_a, row, L->tau_a, NQ);
        put(log->tau_a_d, row, tad, NQ);
        put(log->theta_hat, row, r->state->theta_hat, N_TH);  /* the estimate used */
        put(log->Xddot, row, Xddot, NX);
        put(log->F_X, row, F_X, NX);
        put(log->tau_d, row, tau_d_log, NX);
    }
    return 1;
}

/* The period after the actuator forces: checks, disturbance, log and the committed
 * controller state. 0 to go on to the plant; else the run stopped (L->status). */
static int lane_commit(lane *L)
{
    const prm_sim_run *r = L->run;
    const prm_sim_settings *settings = r->settings;
    const prm_log *log = r->log;
    int i;
    control_update(r->params, r->state, &L->ref, L->Y, L->u, &L->sig, &L->next);
    L->dist = distribute_control(r->params, L->Xm, L->u, L->tau_a);
    L->status = check_control(r->model, L->Xm, L->cond, L->dist, L->tau_a, &L->sig, &L->next);
    if (L->status != PRM_OK) return 1;
    L->computed = 1;
    for (i = 0; i < NQ; ++i) L->tau_last[i] = L->tau_a[i];
    for (i = 0; i < NQ; ++i) {
        if (!(PRM_FABS(L->tau_a[i]) <= settings->force_max[i])) L->status = PRM_ERR_SATURATED;
    }
    if (L->status != PRM_OK) return 1;
    /* This period's disturbance, held with tau_a over it (drawn before the log so that the
     * sample records the force the plant receives), and redrawn every disturbance_hold
     * periods. */
    disturbance_at(settings, L->joint, L->k, &L->rng, L->d, L->tau_d);
    for (i = 0; i < NQ; ++i) L->tau_p[i] = L->joint ? L->tau_a[i] + L->d[i] : L->tau_a[i];
    if (log != NULL && L->k % settings->log_every == 0 && log->count < log->capacity &&
        !lane_log(L)) {
        L->status = PRM_ERR_NONFINITE_OUTPUT;
        return 1;
    }
    commit(r->state, &L->next, L->Xdotm);  /* the velocity the controller saw */
    for (i = 0; i < NX; ++i) {
        L->X_prev[i] = L->X[i];
        L->Xdot_prev[i] = L->Xdot[i];
    }
    return 0;
}

/* RK4 stage s's point (Xs, Vs; kx[s] = Vs), before the plant kernel (prm_simulate and
 * prm_plant_step: one arithmetic). */
static void rk4_point(const prm_real X[NX], const prm_real Xdot[NX], prm_real kx[4][NX],
                      prm_real kv[4][NX], int s, prm_real h, prm_real Xs[NX], prm_real Vs[NX])
{
    static const prm_real c[4] = {0, 0.5, 0.5, 1};
    int i;
    for (i = 0; i < NX; ++i) {
        Xs[i] = s == 0 ? X[i] : X[i] + c[s] * h * kx[s - 1][i];
        Vs[i] = s == 0 ? Xdot[i] : Xdot[i] + c[s] * h * kv[s - 1][i];
        kx[s][i] = Vs[i];
    }
}

/* The RK4 step from its four stages, with the forces held over the period. */
static void rk4_update(prm_real X[NX], prm_real Xdot[NX], prm_real kx[4][NX],
                       prm_real kv[4][NX], prm_real h)
{
    int i;
    for (i = 0; i < NX; ++i) {
        X[i] += h / 6 * (kx[0][i] + 2 * kx[1][i] + 2 * kx[2][i] + kx[3][i]);
        Xdot[i] += h / 6 * (kv[0][i] + 2 * kv[1][i] + 2 * kv[2][i] + kv[3][i]);
    }
}

static void stage_point(lane *L, int s)
{
    rk4_point(L->X, L->Xdot, L->kx, L->kv, s, L->run->params->dt, L->Xs, L->Vs);
}

static void rk4_step(lane *L)
{
    rk4_update(L->X, L->Xdot, L->kx, L->kv, L->run->params->dt);
}

prm_status prm_plant_step(const prm_model *model, const prm_real X[NX], const prm_real Xdot[NX],
                          const prm_real tau[NQ], const prm_real tau_d[NX], prm_real dt,
                          prm_real X_next[NX], prm_real Xdot_next[NX], prm_real Xddot[NX])
{
    prm_real kx[4][NX], kv[4][NX], Xs[NX], Vs[NX], Xn[NX], Vn[NX];
    int i, s;
    prm_status status;
    if (model == NULL || X == NULL || Xdot == NULL || tau == NULL || tau_d == NULL ||
        X_next == NULL || Xdot_next == NULL) {
        return PRM_ERR_NULL;
    }
    status = prm_check_model(model);
    if (status != PRM_OK) return status;
    if (plant_theta_domain(model->theta) != PRM_OK || OUT_OF(PRM_VALID_DT, dt)) {
        return PRM_ERR_DOMAIN;
    }
    if (!prm_all_finite(X, NX) || !prm_all_finite(Xdot, NX) || !prm_all_finite(tau, NQ) ||
        !prm_all_finite(tau_d, NX) || !isfinite(dt) || !prm_all_finite(model->theta, N_TH)) {
        return PRM_ERR_NONFINITE;
    }
    for (s = 0; s < 4; ++s) {
        rk4_point(X, Xdot, kx, kv, s, dt, Xs, Vs);
        plant(model->theta, Xs, Vs, tau, tau_d, kv[s]);
    }
    for (i = 0; i < NX; ++i) {
        Xn[i] = X[i];
        Vn[i] = Xdot[i];
    }
    rk4_update(Xn, Vn, kx, kv, dt);
    if (!prm_all_finite(Xn, NX) || !prm_all_finite(Vn, NX)) return PRM_ERR_NONFINITE_OUTPUT;
    for (i = 0; i < NX; ++i) {
        X_next[i] = Xn[i];
        Xdot_next[i] = Vn[i];
        if (Xddot != NULL) Xddot[i] = kv[0][i];
    }
    return PRM_OK;
}

/* -- The kernels of a period for the n lanes of `at` (1 <= n <= PRM_LANES): the lane
 * kernel, its unused lanes filled with the first lane's arguments (their results are not
 * read), or with single = 1 (prm_simulate; PRM_LANES 1) the single-point kernel. A run's
 * rounding thus depends on which of the two functions made it, never on the other runs in
 * step with it. -- */

#if PRM_LANES > 1
static void pack(prm_real *dst, int l, const prm_real *src, int size)
{
    int j;
    for (j = 0; j < size; ++j) dst[j * PRM_LANES + l] = src[j];
}

static void unpack(prm_real *dst, const prm_real *src, int l, int size)
{
    int j;
    for (j = 0; j < size; ++j) dst[j] = src[j * PRM_LANES + l];
}
#endif

static void lanes_regressor(lane *const at[], int n, int single, int base)
{
    int l;
    if (single) {
        regressor_of(at[0]->run->params, at[0]->Xm, at[0]->Xdotm, &at[0]->ref, at[0]->Y);
        return;
    }
#if PRM_LANES > 1
    {
        const int ny = NX * (base ? PRM_N_BASE : N_TH);
        prm_real X[NX * PRM_LANES], V[NX * PRM_LANES], R[NX * PRM_LANES], A[NX * PRM_LANES];
        prm_real Y[NX * N_TH * PRM_LANES];
        for (l = 0; l < PRM_LANES; ++l) {
            const lane *L = at[l < n ? l : 0];
            pack(X, l, L->Xm, NX);
            pack(V, l, L->Xdotm, NX);
            pack(R, l, L->ref.Xdot_r, NX);
            pack(A, l, L->ref.Xddot_r, NX);
        }
        if (base) prm_kl_base_regressor(X, V, R, A, Y); else prm_kl_regressor(X, V, R, A, Y);
        for (l = 0; l < n; ++l) unpack(at[l]->Y, Y, l, ny);
    }
#else
    (void)l;
    (void)n;
    (void)base;
#endif
}

static void lanes_actuator_forces(lane *const at[], int n, int single)
{
    int l;
    if (single) {
        prm_real cond[1];
        prm_k_actuator_forces(at[0]->Xm, at[0]->u, at[0]->tau_a, cond);
        at[0]->cond = cond[0];
        return;
    }
#if PRM_LANES > 1
    {
        prm_real X[NX * PRM_LANES], u[NX * PRM_LANES], tau[NQ * PRM_LANES], cond[PRM_LANES];
        for (l = 0; l < PRM_LANES; ++l) {
            const lane *L = at[l < n ? l : 0];
            pack(X, l, L->Xm, NX);
            pack(u, l, L->u, NX);
        }
        prm_kl_actuator_forces(X, u, tau, cond);
        for (l = 0; l < n; ++l) {
            unpack(at[l]->tau_a, tau, l, NQ);
            at[l]->cond = cond[l];
        }
    }
#else
    (void)l;
    (void)n;
#endif
}

static void lanes_plant(lane *const at[], int n, int single, int s)
{
    int l;
    if (single) {
        lane *L = at[0];
        plant(L->run->model->theta, L->Xs, L->Vs, L->tau_p, L->tau_d, L->kv[s]);
        return;
    }
#if PRM_LANES > 1
    {
        prm_real X[NX * PRM_LANES], V[NX * PRM_LANES], tau[NQ * PRM_LANES];
        prm_real tau_d[NX * PRM_LANES], theta[N_TH * PRM_LANES], A[NX * PRM_LANES];
        for (l = 0; l < PRM_LANES; ++l) {
            const lane *L = at[l < n ? l : 0];
            pack(X, l, L->Xs, NX);
            pack(V, l, L->Vs, NX);
            pack(tau, l, L->tau_p, NQ);
            pack(tau_d, l, L->tau_d, NX);
            pack(theta, l, L->run->model->theta, N_TH);
        }
        prm_kl_plant_acceleration(X, V, tau, tau_d, theta, A);
        for (l = 0; l < n; ++l) unpack(at[l]->kv[s], A, l, NX);
    }
#else
    (void)l;
    (void)n;
    (void)s;
#endif
}

/* prm_simulate_many with single (1: one lane, the single-point kernels) or PRM_LANES lanes. */
static prm_status simulate_runs(const prm_sim_run *runs, long n, int single)
{
    lane lanes[PRM_LANES];
    const int width = single ? 1 : PRM_LANES;
    lane *at[PRM_LANES], *std_at[PRM_LANES], *base_at[PRM_LANES];
    long next = 0, i;
    int l, m, n_std, n_base, s;
    if (n < 0) return PRM_ERR_DOMAIN;
    if (n > 0 && runs == NULL) return PRM_ERR_NULL;
    for (i = 0; i < n; ++i) {
        if (runs[i].result == NULL) return PRM_ERR_NULL;
    }
    for (l = 0; l < width; ++l) lanes[l].run = NULL;
    for (;;) {
        /* Free lanes take the next runs; every lane with a run starts its period. */
        m = 0;
        for (l = 0; l < width; ++l) {
            lane *L = &lanes[l];
            for (;;) {
                if (L->run == NULL) {
                    if (next >= n) break;
                    if (!lane_start(L, &runs[next++])) continue;  /* rejected: next run */
                }
                if (!lane_begin(L)) {
                    at[m++] = L;
                    break;
                }
                lane_end(L);
            }
        }
        if (m == 0) break;  /* every run has ended */
        n_std = n_base = 0;
        for (l = 0; l < m; ++l) {
            if (n_params(at[l]->run->params) == N_TH) std_at[n_std++] = at[l];
            else base_at[n_base++] = at[l];
        }
        if (n_std > 0) lanes_regressor(std_at, n_std, single, 0);
        if (n_base > 0) lanes_regressor(base_at, n_base, single, 1);
        for (l = 0; l < m; ++l) {
            control_force(at[l]->run->params, at[l]->run->state, &at[l]->ref, at[l]->Y,
                          at[l]->u);
        }
        lanes_actuator_forces(at, m, single);
        for (l = n_std = 0; l < m; ++l) {  /* the lanes that go on to the plant */
            if (lane_commit(at[l])) lane_end(at[l]); else at[n_std++] = at[l];
        }
        m = n_std;
        if (m == 0) continue;
        for (s = 0; s < 4; ++s) {
            for (l = 0; l < m; ++l) stage_point(at[l], s);
            lanes_plant(at, m, single, s);
        }
        for (l = 0; l < m; ++l) {
            rk4_step(at[l]);
            ++at[l]->k;
        }
    }
    return PRM_OK;
}

prm_status prm_simulate_many(const prm_sim_run *runs, long n)
{
    return simulate_runs(runs, n, PRM_LANES == 1);
}

prm_status prm_simulate(const prm_model *model, const prm_controller_params *params,
                        prm_controller_state *state, const prm_trajectory *traj,
                        const prm_sim_settings *settings, const prm_real X0[NX],
                        const prm_real Xdot0[NX], prm_log *log, prm_sim_result *result)
{
    prm_sim_run run;
    if (result == NULL) return PRM_ERR_NULL;
    run.model = model;
    run.params = params;
    run.state = state;
    run.traj = traj;
    run.settings = settings;
    run.X0 = X0;
    run.Xdot0 = Xdot0;
    run.log = log;
    run.result = result;
    simulate_runs(&run, 1, 1);
    return (prm_status)result->status;
}
