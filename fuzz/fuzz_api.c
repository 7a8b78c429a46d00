/* fuzz_api.c - a deterministic fuzzer of the C API (prm.h, prm_control.h, prm_base.h).
 *
 * Plain C99, no libFuzzer: a splitmix64 generator mixes a corpus of extreme values (0, -0,
 * denormals, +-DBL_MAX, +-1e308, +-Inf, NaN, values at and around +-pi/2 and +-alpha_max,
 * the stroke ends, ...) with random workspace values, and calls every function of the API
 * with them, sometimes with NULL pointers, sometimes with a model whose limits or parameters
 * are mutated. It aborts (exit status 134) on the first broken promise:
 *   - a status the function does not document (DOCUMENTED below: the sets of prm.h's
 *     "Statuses per function", prm_base.h and prm_control.h);
 *   - PRM_OK with an output that is NaN or infinite;
 *   - prm_forward_kinematics: PRM_OK with |q(X) - q| > fk_residual_max, z < 0 or |alpha| >=
 *     alpha_max, or PRM_ERR_NO_CONVERGENCE without a finite best iterate;
 *   - prm_controller_step: a state changed on failure, or not finite after success;
 *   - prm_simulate: a result that disagrees with the return value, a non-finite logged
 *     sample, more samples than the capacity, a non-finite controller state;
 *   - a wrong result with PRM_OK (the result oracles): unit limb vectors and lengths in the
 *     stroke; the pose of prm_pose_from_rotation reproduces R; M Xddot + C Xdot + N = F_X
 *     for prm_forward_dynamics; Y theta = M Xddot_r + C Xdot_r + N and Y_b beta = Y theta;
 *     J0^T tau_a = F_X for prm_actuator_forces;
 * and a crash or a sanitizer report ends it too. Build it with the sanitizers:
 *
 *   gcc -std=c99 -fsanitize=address,undefined -fno-sanitize-recover=all -g -O1 \
 *       -Igenerated -Iruntime/c fuzz/fuzz_api.c generated/\*.c runtime/c/\*.c -lm -o fuzz_api
 *   ./fuzz_api [FUZZ_ITERATIONS=200000] [SEED=1]
 *
 * First it runs a fixed corpus (every extreme value in every coordinate of every argument of
 * the pose functions) and prints one line per input class with the statuses it produced;
 * then FUZZ_ITERATIONS random calls, and a table of calls per function and status.
 */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "prm_base.h"
#include "prm_control.h"
#include "prm_kernels.h"

#define N_STATUS 17
#define MAX_LOG 8

/* -- random numbers --------------------------------------------------------------------- */

static unsigned long long rng_state = 1;

static unsigned long long next_u64(void)
{
    unsigned long long z = (rng_state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

/* A second stream for the draws of fields added later (smc_norm, the open choices of
 * prm_simulate): side() switches between the two, so that the first stream, and hence the
 * cases every seed gave before, stay the same. */
static unsigned long long side_state = 0x5EEDULL;

static void side(void)
{
    const unsigned long long t = rng_state;
    rng_state = side_state;
    side_state = t;
}

static double uniform(double lo, double hi)
{
    return lo + (hi - lo) * ((double)(next_u64() >> 11) * (1.0 / 9007199254740992.0));
}

static int below(int n) { return (int)(next_u64() % (unsigned long long)n); }
static int chance(double p) { return uniform(0.0, 1.0) < p; }

/* -- the corpus of extreme values ---------------------------------------------------------- */

static double corpus[64];
static const char *corpus_name[64];
static int n_corpus = 0;

static void add(double v, const char *name)
{
    corpus[n_corpus] = v;
    corpus_name[n_corpus++] = name;
}

static void build_corpus(const prm_model *m)
{
    const double half_pi = 1.5707963267948966, amax = (double)m->limits.alpha_max;
    add(0.0, "0");
    add(-0.0, "-0");
    add(1e-310, "1e-310 (denormal)");
    add(-1e-310, "-1e-310 (denormal)");
    add(4.9406564584124654e-324, "smallest denormal");
    add(DBL_MIN, "DBL_MIN");
    add(1e308, "1e308");
    add(-1e308, "-1e308");
    add(DBL_MAX, "DBL_MAX");
    add(-DBL_MAX, "-DBL_MAX");
    add(1e154, "1e154 (square overflows)");
    add(1e30, "1e30");
    add(-1e30, "-1e30");
    add(HUGE_VAL, "+Inf");
    add(-HUGE_VAL, "-Inf");
    add(nan(""), "NaN");
    add(half_pi, "pi/2");
    add(-half_pi, "-pi/2");
    add(nextafter(half_pi, 0.0), "pi/2 - ulp");
    add(nextafter(half_pi, 4.0), "pi/2 + ulp");
    add(amax, "alpha_max");
    add(-amax, "-alpha_max");
    add(nextafter(amax, 0.0), "alpha_max - ulp");
    add(-nextafter(amax, 0.0), "-(alpha_max - ulp)");
    add(nextafter(amax, 4.0), "alpha_max + ulp");
    add(3.141592653589793, "pi");
    add(1.0, "1");
    add(-1.0, "-1");
    add((double)m->limits.stroke_min[0], "stroke_min[0]");
    add((double)m->limits.stroke_max[0], "stroke_max[0]");
    add(-0.75, "-0.75 (mirror z)");
    add(0.75, "0.75");
    add(1e-12, "1e-12");
}

/* A value: a corpus entry, a workspace-like value, a wide random one, or a log-uniform
 * magnitude over the whole double range. */
static double any_value(void)
{
    switch (below(5)) {
    case 0: return corpus[below(n_corpus)];
    case 1: return uniform(-1.5, 1.5);
    case 2: return uniform(-100.0, 100.0);
    case 3: return (chance(0.5) ? 1.0 : -1.0) * pow(10.0, uniform(-320.0, 308.0));
    default: return uniform(-0.3, 0.3);
    }
}

/* Fill v[n] with typical values from [lo, hi], each replaced by an extreme one with
 * probability p. */
static void fill(prm_real *v, int n, double lo, double hi, double p)
{
    int i;
    for (i = 0; i < n; ++i) v[i] = (prm_real)(chance(p) ? any_value() : uniform(lo, hi));
}

static void pose(prm_real X[3], double p)
{
    fill(X, 3, -0.3, 0.3, p);
    if (!chance(p)) X[0] = (prm_real)uniform(0.6, 0.9);
}

/* Sometimes NULL. */
#define MAYBE(ptr) (chance(0.02) ? NULL : (ptr))

/* -- checks ------------------------------------------------------------------------------ */

/* The functions of the API, as indices of the tables below. */
enum {
    F_IK, F_J, F_JDOT, F_POSE, F_FK, F_M, F_C, F_N, F_H, F_FD, F_Y, F_TAU, F_CHECK, F_STATUS,
    F_DEFAULT, F_INIT, F_STEP, F_TRAJ, F_RAND, F_SIM, F_YB, F_BETA, F_DRAWS, F_PLANT,
    F_SAMPLE, N_FN
};

static long calls[32][N_STATUS];
static const char *fn_name[32];

static int finite_n(const prm_real *v, int n)
{
    int i;
    if (v == NULL) return 1;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) return 0;
    }
    return 1;
}

static void dump(const char *name, const prm_real *v, int n)
{
    int i;
    fprintf(stderr, "  %s =", name);
    if (v == NULL) {
        fprintf(stderr, " NULL\n");
        return;
    }
    for (i = 0; i < n; ++i) fprintf(stderr, " %.17g", (double)v[i]);
    fprintf(stderr, "\n");
}

static void fail(const char *fn, const char *why, int status)
{
    fprintf(stderr, "FUZZ FAILURE in %s: %s (status %d: %s)\n", fn, why, status,
            prm_status_string(status));
}

/* The statuses each function documents. Every pose-taking function of prm.h can also
 * return PRM_ERR_NULL and PRM_ERR_DOMAIN (unusable limits, a limb of zero length). */
#define S(status) (1u << (status))
#define ARGS (S(PRM_OK) | S(PRM_ERR_NULL) | S(PRM_ERR_DOMAIN) | S(PRM_ERR_NONFINITE))
#define POSE (ARGS | S(PRM_ERR_SINGULAR_ALPHA) | S(PRM_ERR_NONFINITE_OUTPUT))
static const unsigned documented[N_FN] = {
    /* prm.h */
    [F_IK] = POSE | S(PRM_ERR_STROKE),
    [F_J] = POSE,
    [F_JDOT] = POSE,
    [F_POSE] = POSE,
    [F_FK] = POSE | S(PRM_ERR_STROKE) | S(PRM_ERR_NO_CONVERGENCE) | S(PRM_ERR_ILL_CONDITIONED),
    [F_M] = POSE, [F_C] = POSE, [F_N] = POSE, [F_H] = POSE, [F_Y] = POSE,
    [F_FD] = POSE | S(PRM_ERR_ILL_CONDITIONED),
    [F_TAU] = POSE | S(PRM_ERR_ILL_CONDITIONED),
    [F_CHECK] = ARGS,
    [F_STATUS] = S(PRM_OK),   /* recorded as 0: the string is checked */
    [F_DEFAULT] = S(PRM_OK),  /* prm_check_model of the default model */
    /* prm_control.h */
    [F_INIT] = ARGS,
    [F_STEP] = POSE | S(PRM_ERR_STROKE) | S(PRM_ERR_ILL_CONDITIONED) |
               S(PRM_ERR_INFEASIBLE),  /* distribution = PRM_DISTRIBUTION_LIMITS */
    [F_TRAJ] = ARGS | S(PRM_ERR_NONFINITE_OUTPUT),
    [F_RAND] = S(PRM_OK),     /* recorded as 0: the draw is checked */
    [F_SIM] = POSE | S(PRM_ERR_STROKE) | S(PRM_ERR_ILL_CONDITIONED) | S(PRM_ERR_SATURATED) |
              S(PRM_ERR_INTERRUPTED) | S(PRM_ERR_INFEASIBLE),
    /* prm_base.h: as prm_regressor; beta = P theta as the functions taking theta */
    [F_YB] = POSE,
    [F_BETA] = ARGS | S(PRM_ERR_NONFINITE_OUTPUT),
    /* prm_control.h: the closed loop's parts */
    [F_DRAWS] = ARGS,
    [F_PLANT] = ARGS | S(PRM_ERR_NONFINITE_OUTPUT),
    [F_SAMPLE] = POSE | S(PRM_ERR_STROKE),
};

static int record(int id, const char *fn, int status)
{
    fn_name[id] = fn;
    if (status < 0 || status >= N_STATUS || !(documented[id] & S(status))) {
        fail(fn, "a status this function does not document", status);
        abort();
    }
    ++calls[id][status];
    return status;
}

/* OK must mean finite outputs. */
#define EXPECT_FINITE(fn, status, out, n, inputs_dump)                                      \
    do {                                                                                     \
        if ((status) == PRM_OK && !finite_n((out), (n))) {                                   \
            fail(fn, "PRM_OK with a non-finite output " #out, status);                      \
            inputs_dump;                                                                     \
            dump(#out, (out), (n));                                                          \
            abort();                                                                         \
        }                                                                                    \
    } while (0)

static prm_model default_model;

/* Result oracles: on PRM_OK a result must also be right, not only finite. Each compares two
 * ways to the same number with a tolerance of K_TOL rounding errors of the terms involved,
 * times the condition number where a matrix is inverted. */
#define K_TOL 1e3
static long oracle_checks = 0;

static double norm_n(const prm_real *v, int n)  /* 1-norm: no overflow in squares */
{
    double s = 0;
    int i;
    for (i = 0; i < n; ++i) s += fabs((double)v[i]);
    return s;
}

/* The oracles hold in the regime of rounding errors, not of overflow: they apply where every
 * input is moderate (|v| <= bound; the model's theta the configured one, or within 0.1x-10x). */
static int moderate(const prm_real *v, int n, double bound)
{
    int i;
    if (v == NULL) return 1;
    for (i = 0; i < n; ++i) {
        if (!(fabs((double)v[i]) <= bound)) return 0;
    }
    return 1;
}

static int moderate_theta(const prm_model *m, const prm_real *theta)
{
    int i;
    const prm_real *th = theta != NULL ? theta : m->theta;
    for (i = 0; i < PRM_N_THETA; ++i) {
        double d = (double)default_model.theta[i], v = (double)th[i];
        if (!(d == 0 ? v == 0 : (v >= 0.1 * d && v <= 10 * d))) return 0;
    }
    return 1;
}

static void expect_close(const char *fn, const char *what, const double *got,
                         const double *want, int n, double tol)
{
    double d = 0;
    int i;
    ++oracle_checks;
    for (i = 0; i < n; ++i) {
        double e = fabs(got[i] - want[i]);
        if (!(e <= d)) d = e;  /* NaN propagates */
    }
    if (!(d <= tol)) {
        fprintf(stderr, "FUZZ FAILURE in %s: PRM_OK with a wrong result: %s off by %.3g "
                "(tolerance %.3g)\n", fn, what, d, tol);
        for (i = 0; i < n; ++i)
            fprintf(stderr, "  got[%d] = %.17g, want %.17g\n", i, got[i], want[i]);
        abort();
    }
}

/* -- models ------------------------------------------------------------------------------ */

static void random_model(prm_model *m)
{
    *m = default_model;
    if (chance(0.8)) return;
    if (chance(0.3)) m->limits.alpha_max = (prm_real)(chance(0.5) ? any_value()
                                                                  : uniform(0.1, 1.5707963));
    if (chance(0.3)) m->limits.cond_max = (prm_real)(chance(0.5) ? any_value()
                                                                 : pow(10.0, uniform(0, 12)));
    /* every actuator's own stroke: all of them, or one */
    if (chance(0.3)) {
        const int all = chance(0.5), k = below(PRM_N_Q);
        const prm_real v = (prm_real)(chance(0.5) ? any_value() : uniform(0.0, 0.6));
        int i;
        for (i = 0; i < PRM_N_Q; ++i) if (all || i == k) m->limits.stroke_min[i] = v;
    }
    if (chance(0.3)) {
        const int all = chance(0.5), k = below(PRM_N_Q);
        const prm_real v = (prm_real)(chance(0.5) ? any_value() : uniform(0.8, 20.0));
        int i;
        for (i = 0; i < PRM_N_Q; ++i) if (all || i == k) m->limits.stroke_max[i] = v;
    }
    if (chance(0.2)) m->limits.fk_tolerance = (prm_real)any_value();
    if (chance(0.2)) m->limits.fk_residual_max = (prm_real)any_value();
    if (chance(0.2)) m->limits.fk_max_iterations = below(80) - 2;
    if (chance(0.3)) {
        int i;
        for (i = 0; i < PRM_N_THETA; ++i) {
            if (chance(0.2)) m->theta[i] = (prm_real)any_value();
        }
    }
}

/* -- one call of each function ------------------------------------------------------------ */

static void fuzz_kinematics(const prm_model *m, int which)
{
    prm_real X[3], Xdot[3], q[4], s[12], J[12], jd[4], R[9], Xo[3];
    int st;
    pose(X, 0.15);
    fill(Xdot, 3, -2.0, 2.0, 0.15);
    switch (which) {
    case F_IK:
        st = record(F_IK, "prm_inverse_kinematics",
                    prm_inverse_kinematics(MAYBE(m), MAYBE(X), MAYBE(q), MAYBE(s)));
        EXPECT_FINITE("prm_inverse_kinematics", st, q, 4, dump("X", X, 3));
        EXPECT_FINITE("prm_inverse_kinematics", st, s, 12, dump("X", X, 3));
        if (st == PRM_OK && m != NULL) {  /* unit limb vectors, lengths in the stroke */
            int i;
            ++oracle_checks;
            for (i = 0; i < 4; ++i) {
                const prm_real *si = s + 3 * i;  /* unit vectors: squares cannot overflow */
                double len = sqrt((double)si[0] * si[0] + (double)si[1] * si[1]
                                  + (double)si[2] * si[2]);
                if (!(fabs(len - 1.0) <= K_TOL * PRM_EPS) || !(q[i] >= m->limits.stroke_min[i]
                                                                && q[i] <= m->limits.stroke_max[i])) {
                    fail("prm_inverse_kinematics", "PRM_OK with |s_i| != 1 or q outside the "
                         "stroke", st);
                    dump("X", X, 3);
                    dump("q", q, 4);
                    abort();
                }
            }
        }
        break;
    case F_J:
        st = record(F_J, "prm_jacobian", prm_jacobian(MAYBE(m), MAYBE(X), MAYBE(J)));
        EXPECT_FINITE("prm_jacobian", st, J, 12, dump("X", X, 3));
        break;
    case F_JDOT:
        st = record(F_JDOT, "prm_jacobian_dot_times_xdot",
                    prm_jacobian_dot_times_xdot(MAYBE(m), MAYBE(X), MAYBE(Xdot), MAYBE(jd)));
        EXPECT_FINITE("prm_jacobian_dot_times_xdot", st, jd, 4,
                      (dump("X", X, 3), dump("Xdot", Xdot, 3)));
        break;
    default: {
        /* R = Rx(a) Ry(b) of a random pose, sometimes perturbed or extreme */
        prm_real a = X[1], b = X[2], z = X[0];
        prm_real ca = (prm_real)cos((double)a), sa = (prm_real)sin((double)a);
        prm_real cb = (prm_real)cos((double)b), sb = (prm_real)sin((double)b);
        int i;
        R[0] = cb; R[1] = 0; R[2] = sb;
        R[3] = sa * sb; R[4] = ca; R[5] = -sa * cb;
        R[6] = -ca * sb; R[7] = sa; R[8] = ca * cb;
        for (i = 0; i < 9; ++i) {
            if (chance(0.03)) R[i] = (prm_real)any_value();
        }
        if (chance(0.1)) z = (prm_real)any_value();
        st = record(F_POSE, "prm_pose_from_rotation",
                    prm_pose_from_rotation(MAYBE(m), MAYBE(R), z, MAYBE(Xo)));
        EXPECT_FINITE("prm_pose_from_rotation", st, Xo, 3, dump("R", R, 9));
        if (st == PRM_OK) {  /* the pose reproduces its input */
            double a2 = (double)Xo[1], b2 = (double)Xo[2], want[9];
            double c1 = cos(a2), s1 = sin(a2), c2 = cos(b2), s2 = sin(b2);
            double rn = norm_n(R, 9);
            want[0] = c2; want[1] = 0; want[2] = s2;
            want[3] = s1 * s2; want[4] = c1; want[5] = -s1 * c2;
            want[6] = -c1 * s2; want[7] = s1; want[8] = c1 * c2;
            double Rd[9], zd[1];
            int k;
            for (k = 0; k < 9; ++k) Rd[k] = (double)R[k];
            expect_close("prm_pose_from_rotation", "Rx(alpha) Ry(beta) of the pose vs R", Rd,
                         want, 9, 1e-5 * rn + K_TOL * PRM_EPS);
            want[0] = (double)z;
            zd[0] = (double)Xo[0];
            expect_close("prm_pose_from_rotation", "z", zd, want, 1, 0.0);
        }
        break;
    }
    }
}

static void fuzz_forward_kinematics(const prm_model *m)
{
    prm_real Xt[3], X0[3], q[4], s[12], X[3], qx[4], sx[12], r, acc = 0;
    prm_fk_info info;
    int st, i;
    pose(Xt, 0.0);
    prm_k_inverse_kinematics(Xt, q, s);
    for (i = 0; i < 4; ++i) {
        if (chance(0.05)) q[i] = (prm_real)any_value();
        else if (chance(0.05)) q[i] += (prm_real)uniform(-0.2, 0.2);  /* inconsistent q */
    }
    switch (below(4)) {  /* start: near, far, extreme, the mirror image */
    case 0: for (i = 0; i < 3; ++i) X0[i] = Xt[i] + (prm_real)uniform(-0.05, 0.05); break;
    case 1: X0[0] = (prm_real)uniform(-3, 3); X0[1] = (prm_real)uniform(-1.4, 1.4);
            X0[2] = (prm_real)uniform(-10, 10); break;
    case 2: fill(X0, 3, -1, 1, 0.5); break;
    default: for (i = 0; i < 3; ++i) X0[i] = -Xt[i]; break;
    }
    st = record(F_FK, "prm_forward_kinematics",
                prm_forward_kinematics(MAYBE(m), MAYBE(q), MAYBE(X0), MAYBE(X),
                                       chance(0.5) ? &info : NULL));
    EXPECT_FINITE("prm_forward_kinematics", st, X, 3, (dump("q", q, 4), dump("X0", X0, 3)));
    if (st == PRM_OK && m != NULL) {
        prm_k_inverse_kinematics(X, qx, sx);
        for (i = 0; i < 4; ++i) acc += (qx[i] - q[i]) * (qx[i] - q[i]);
        r = (prm_real)sqrt((double)acc);
        if (!(r <= m->limits.fk_residual_max * (1 + 1e-6) + 1e-300) || X[0] < 0 ||
            !(fabs((double)X[1]) < (double)m->limits.alpha_max)) {
            fail("prm_forward_kinematics", "PRM_OK with a wrong pose", st);
            dump("q", q, 4);
            dump("X0", X0, 3);
            dump("X", X, 3);
            dump("q(X)", qx, 4);
            abort();
        }
    }
    if (st == PRM_ERR_NO_CONVERGENCE && !finite_n(X, 3)) {
        fail("prm_forward_kinematics", "no convergence without a finite best iterate", st);
        abort();
    }
}

static void fuzz_dynamics(const prm_model *m, int which)
{
    prm_real X[3], Xdot[3], F[3], th[PRM_N_THETA], wr[6], out[3 * PRM_N_THETA], cond, r1[3],
        r2[3];
    const prm_real *theta = NULL, *wrench = NULL;
    int st, i;
    pose(X, 0.1);
    fill(Xdot, 3, -2, 2, 0.1);
    fill(F, 3, -300, 300, 0.1);
    fill(r1, 3, -2, 2, 0.1);
    fill(r2, 3, -20, 20, 0.1);
    if (chance(0.5)) {
        for (i = 0; i < PRM_N_THETA; ++i) {
            th[i] = default_model.theta[i] * (prm_real)uniform(0.5, 1.5);
            if (chance(0.03)) th[i] = (prm_real)any_value();
        }
        theta = th;
    }
    if (chance(0.5)) {
        fill(wr, 6, -50, 50, 0.05);
        wrench = wr;
    }
#define IN_DUMP (dump("X", X, 3), dump("Xdot", Xdot, 3), dump("F_X", F, 3), \
                 dump("theta", theta, PRM_N_THETA), dump("wrench", wrench, 6))
    switch (which) {
    case F_M:
        st = record(F_M, "prm_mass_matrix", prm_mass_matrix(MAYBE(m), MAYBE(X), theta,
                                                            MAYBE(out)));
        EXPECT_FINITE("prm_mass_matrix", st, out, 9, IN_DUMP);
        break;
    case F_C:
        st = record(F_C, "prm_coriolis", prm_coriolis(MAYBE(m), MAYBE(X), MAYBE(Xdot), theta,
                                                      MAYBE(out)));
        EXPECT_FINITE("prm_coriolis", st, out, 9, IN_DUMP);
        break;
    case F_N:
        st = record(F_N, "prm_gravity", prm_gravity(MAYBE(m), MAYBE(X), theta, wrench,
                                                    MAYBE(out)));
        EXPECT_FINITE("prm_gravity", st, out, 3, IN_DUMP);
        break;
    case F_H:
        st = record(F_H, "prm_bias", prm_bias(MAYBE(m), MAYBE(X), MAYBE(Xdot), theta, wrench,
                                              MAYBE(out)));
        EXPECT_FINITE("prm_bias", st, out, 3, IN_DUMP);
        break;
    case F_FD:
        st = record(F_FD, "prm_forward_dynamics",
                    prm_forward_dynamics(MAYBE(m), MAYBE(X), MAYBE(Xdot), MAYBE(F), theta,
                                         wrench, MAYBE(out)));
        EXPECT_FINITE("prm_forward_dynamics", st, out, 3, IN_DUMP);
        if (st == PRM_OK && moderate_theta(m, theta) && moderate(Xdot, 3, 1e3) &&
            moderate(wrench, 6, 1e4)) {  /* M Xddot + C Xdot + N = F_X, M and h the same model */
            prm_real M[9], h[3];
            double got[3], want[3], scale;
            int i, j;
            if (prm_mass_matrix(m, X, theta, M) == PRM_OK &&
                prm_bias(m, X, Xdot, theta, wrench, h) == PRM_OK) {
                for (i = 0; i < 3; ++i) {  /* Cholesky is backward stable: a small residual */
                    double v = (double)h[i];
                    for (j = 0; j < 3; ++j) v += (double)M[3 * i + j] * out[j];
                    got[i] = v;
                    want[i] = (double)F[i];
                }
                scale = norm_n(F, 3) + norm_n(h, 3) + norm_n(M, 9) * norm_n(out, 3);
                expect_close("prm_forward_dynamics", "M Xddot + C Xdot + N vs F_X", got, want,
                             3, K_TOL * PRM_EPS * scale);
            }
        }
        break;
    case F_Y:
        st = record(F_Y, "prm_regressor",
                    prm_regressor(MAYBE(m), MAYBE(X), MAYBE(Xdot), MAYBE(r1), MAYBE(r2),
                                  MAYBE(out)));
        EXPECT_FINITE("prm_regressor", st, out, 3 * PRM_N_THETA, IN_DUMP);
        if (st == PRM_OK && moderate_theta(m, NULL) && moderate(Xdot, 3, 1e3) &&
            moderate(r1, 3, 1e3) && moderate(r2, 3, 1e4)) {
            /* Y theta = M Xddot_r + C(X, Xdot) Xdot_r + N (no wrench) */
            prm_real M[9], C[9], N[3], Yb[3 * PRM_N_BASE], beta[PRM_N_BASE];
            const prm_real *th0 = m->theta;
            double want[3], got[3], scale = 0;
            int i, j;
            if (prm_mass_matrix(m, X, NULL, M) == PRM_OK &&
                prm_coriolis(m, X, Xdot, NULL, C) == PRM_OK &&
                prm_gravity(m, X, NULL, NULL, N) == PRM_OK) {
                for (i = 0; i < 3; ++i) {
                    got[i] = 0;
                    want[i] = (double)N[i];
                    for (j = 0; j < 3; ++j) {
                        want[i] += (double)M[3 * i + j] * r2[j] + (double)C[3 * i + j] * r1[j];
                        scale += fabs((double)M[3 * i + j] * r2[j])
                                 + fabs((double)C[3 * i + j] * r1[j]);
                    }
                    for (j = 0; j < PRM_N_THETA; ++j) {
                        got[i] += (double)out[PRM_N_THETA * i + j] * th0[j];
                        scale += fabs((double)out[PRM_N_THETA * i + j] * th0[j]);
                    }
                }
                scale += norm_n(N, 3);
                expect_close("prm_regressor", "Y theta vs M Xddot_r + C Xdot_r + N", got, want,
                             3, K_TOL * PRM_EPS * scale);
                /* and the base regressor: Y_b beta = Y theta */
                if (prm_base_regressor(m, X, Xdot, r1, r2, Yb) == PRM_OK &&
                    prm_base_parameters(m, NULL, beta) == PRM_OK) {
                    for (i = 0; i < 3; ++i) {
                        double v = 0;
                        for (j = 0; j < PRM_N_BASE; ++j) v += (double)Yb[PRM_N_BASE * i + j] * beta[j];
                        want[i] = v;
                    }
                    expect_close("prm_base_regressor", "Y_b beta vs Y theta", got, want, 3,
                                 K_TOL * PRM_EPS * scale);
                }
            }
        }
        break;
    case F_YB:
        st = record(F_YB, "prm_base_regressor",
                    prm_base_regressor(MAYBE(m), MAYBE(X), MAYBE(Xdot), MAYBE(r1), MAYBE(r2),
                                       MAYBE(out)));
        EXPECT_FINITE("prm_base_regressor", st, out, 3 * PRM_N_BASE, IN_DUMP);
        break;
    case F_BETA:
        st = record(F_BETA, "prm_base_parameters", prm_base_parameters(MAYBE(m), theta,
                                                                       MAYBE(out)));
        EXPECT_FINITE("prm_base_parameters", st, out, PRM_N_BASE, IN_DUMP);
        break;
    default: {
        prm_real *c = chance(0.5) ? &cond : NULL;
        st = record(F_TAU, "prm_actuator_forces",
                    prm_actuator_forces(MAYBE(m), MAYBE(X), MAYBE(F), MAYBE(out), c));
        EXPECT_FINITE("prm_actuator_forces", st, out, 4, IN_DUMP);
        if (st == PRM_OK && c != NULL && !(cond <= m->limits.cond_max)) {
            fail("prm_actuator_forces", "PRM_OK with cond above cond_max", st);
            abort();
        }
        if (st == PRM_OK) {  /* J0^T tau_a = F_X: the forces produce the task force, to the
                                accuracy of a solve with J0^T J0: eps times its condition */
            prm_real J[12], tau[4], k;
            double got[3], want[3], scale;
            int i, j;
            if (prm_jacobian(m, X, J) == PRM_OK &&
                prm_actuator_forces(m, X, F, tau, &k) == PRM_OK) {
                for (i = 0; i < 3; ++i) {
                    double v = 0;
                    for (j = 0; j < 4; ++j) v += (double)J[3 * j + i] * out[j];
                    got[i] = v;
                    want[i] = (double)F[i];
                }
                scale = norm_n(F, 3) + norm_n(J, 12) * norm_n(out, 4);
                expect_close("prm_actuator_forces", "J0^T tau_a vs F_X", got, want, 3,
                             K_TOL * PRM_EPS * scale * (double)k);
            }
        }
        break;
    }
    }
#undef IN_DUMP
}

/* -- controllers and the closed loop ----------------------------------------------------- */

static void default_params(prm_controller_params *p)
{
    static const prm_real P[3] = {0.3, 0.3, 0.3}, Q[3] = {0.5, 0.5, 0.5};
    static const prm_real K[3] = {600, 300, 300}, L[3] = {100, 50, 50};
    static const prm_real G[4] = {2.0, 0.02, 0.02, 0.02};
    int i;
    for (i = 0; i < 3; ++i) {
        p->P[i] = P[i];
        p->Q[i] = Q[i];
        p->K[i] = K[i];
        p->Lambda[i] = L[i];
    }
    for (i = 0; i < PRM_N_THETA; ++i) p->Gamma[i] = G[i % 4];
    p->rho = 10;
    p->delta = 0.5;
    p->s_min = 1e-9;
    p->dt = 1e-4;
    p->sigma = chance(0.5) ? 0 : 0.1;
    p->parameters = chance(0.5) ? PRM_PARAMS_STANDARD : PRM_PARAMS_BASE;
    p->variant = below(3);
    p->epsddot = below(2);
    side();
    p->smc_norm = chance(0.02) ? below(5) - 2 : below(2);
    /* the distribution: mostly the pseudo-inverse; limits (some tight, some preloaded, now
     * and then not usable), or an unknown value */
    p->distribution = chance(0.8) ? PRM_DISTRIBUTION_PSEUDO_INVERSE
                      : chance(0.95) ? PRM_DISTRIBUTION_LIMITS : below(5) - 2;
    for (i = 0; i < PRM_N_Q; ++i) {
        p->dist.tau_min[i] = (prm_real)(chance(0.5) ? -1e5 : uniform(-300, 50));
        p->dist.tau_max[i] = (prm_real)(chance(0.5) ? 1e5 : uniform(50, 300));
        p->dist.preload[i] = (prm_real)(chance(0.5) ? 0 : uniform(-100, 100));
        p->dist.weight[i] = (prm_real)(chance(0.5) ? 1 : uniform(0.1, 10));
    }
    if (chance(0.05)) p->dist.tau_min[below(PRM_N_Q)] = (prm_real)any_value();
    if (chance(0.05)) p->dist.weight[below(PRM_N_Q)] = (prm_real)any_value();
    p->dist.max_iterations = 0;
    p->dist.method = chance(0.02) ? below(5) - 2 : below(2);
    side();
}

static void random_params(prm_controller_params *p)
{
    default_params(p);
    if (chance(0.85)) return;
    switch (below(8)) {
    case 0: p->P[below(3)] = (prm_real)any_value(); break;
    case 1: p->K[below(3)] = (prm_real)any_value(); break;
    case 2: p->Lambda[below(3)] = (prm_real)any_value(); break;
    case 3: p->Gamma[below(PRM_N_THETA)] = (prm_real)any_value(); break;
    case 4: p->rho = (prm_real)any_value(); break;
    case 5:
        if (chance(0.5)) p->delta = (prm_real)any_value();
        else p->sigma = (prm_real)any_value();
        break;
    case 6: p->dt = (prm_real)any_value(); p->s_min = (prm_real)any_value(); break;
    default:
        p->variant = below(7) - 2;
        p->epsddot = below(5) - 2;
        if (chance(0.3)) p->parameters = below(5) - 2;
        break;
    }
}

static int state_finite(const prm_controller_state *st)
{
    return finite_n(st->int_eps, 3) && finite_n(st->theta_hat, PRM_N_THETA) &&
           finite_n(st->Xdot_prev, 3);
}

static void random_state(const prm_controller_params *p, prm_controller_state *st)
{
    prm_real th0[PRM_N_THETA];
    int i;
    for (i = 0; i < PRM_N_THETA; ++i) th0[i] = PRM_LIT(0.7) * default_model.theta[i];
    if (prm_controller_init(p, th0, st) != PRM_OK) {
        prm_controller_params d;
        default_params(&d);
        (void)prm_controller_init(&d, th0, st);
    }
    if (chance(0.1)) st->theta_hat[below(PRM_N_THETA)] = (prm_real)any_value();
    if (chance(0.05)) st->int_eps[below(3)] = (prm_real)any_value();
    if (chance(0.05)) {
        st->has_prev = 1;
        fill(st->Xdot_prev, 3, -1, 1, 0.3);
    }
}

static void fuzz_controller(const prm_model *m, int which)
{
    prm_controller_params p;
    prm_controller_state st, before;
    prm_controller_signals sig;
    prm_real th0[PRM_N_THETA], X[3], Xdot[3], Xd[3], Vd[3], Ad[3], tau[4];
    int status, i, k;
    random_params(&p);
    if (which == F_INIT) {
        for (i = 0; i < PRM_N_THETA; ++i) {
            th0[i] = default_model.theta[i];
            if (chance(0.02)) th0[i] = (prm_real)any_value();
        }
        status = record(F_INIT, "prm_controller_init",
                        prm_controller_init(MAYBE(&p), MAYBE(th0), MAYBE(&st)));
        if (status == PRM_OK && !state_finite(&st)) {
            fail("prm_controller_init", "PRM_OK with a non-finite state", status);
            abort();
        }
        return;
    }
    random_state(&p, &st);
    for (k = 0; k < 3; ++k) {  /* a few consecutive steps */
        pose(X, 0.08);
        fill(Xdot, 3, -1, 1, 0.08);
        pose(Xd, 0.05);
        fill(Vd, 3, -1, 1, 0.05);
        fill(Ad, 3, -1, 1, 0.05);
        memcpy(&before, &st, sizeof st);
        status = record(F_STEP, "prm_controller_step",
                        prm_controller_step(MAYBE(m), MAYBE(&p), MAYBE(&st), MAYBE(X),
                                            MAYBE(Xdot), MAYBE(Xd), MAYBE(Vd), MAYBE(Ad),
                                            MAYBE(tau), chance(0.5) ? &sig : NULL));
        EXPECT_FINITE("prm_controller_step", status, tau, 4,
                      (dump("X", X, 3), dump("Xdot", Xdot, 3)));
        if (status != PRM_OK && memcmp(&before, &st, sizeof st) != 0) {
            fail("prm_controller_step", "the state changed on failure", status);
            abort();
        }
        if (status == PRM_OK && !state_finite(&st)) {
            fail("prm_controller_step", "PRM_OK with a non-finite state", status);
            abort();
        }
        if (status == PRM_OK && p.distribution == PRM_DISTRIBUTION_LIMITS) {
            for (i = 0; i < PRM_N_Q; ++i) {
                if (!(tau[i] >= p.dist.tau_min[i] && tau[i] <= p.dist.tau_max[i])) {
                    fail("prm_controller_step", "PRM_OK with tau_a beyond params.dist's limits",
                         status);
                    dump("tau_a", tau, PRM_N_Q);
                    abort();
                }
            }
        }
    }
}

/* The paper's trajectory, then random changes: values, extra terms, a bad term count. */
static void random_trajectory(prm_trajectory *tr, double p_value)
{
    static const prm_real amp[3] = {0.04, 0.12, 0.12};
    static const prm_real w[3] = {1.5707963267948966, 1.5707963267948966, 0.7853981633974483};
    int j, k;
    for (j = 0; j < 3; ++j) {
        tr->offset[j] = j == 0 ? (prm_real)0.75 : (prm_real)0.0;
        tr->n_terms[j] = 1;
        for (k = 0; k < PRM_TRAJ_MAX_TERMS; ++k) {
            tr->s[j][k] = k == 0 ? amp[j] : (prm_real)0.0;
            tr->c[j][k] = (prm_real)0.0;
            tr->w[j][k] = k == 0 ? w[j] : (prm_real)0.0;
        }
    }
    if (chance(0.2)) {  /* a Fourier series of small terms */
        j = below(3);
        tr->n_terms[j] = 1 + below(PRM_TRAJ_MAX_TERMS);
        for (k = 1; k < tr->n_terms[j]; ++k) {
            tr->s[j][k] = (prm_real)uniform(-0.01, 0.01);
            tr->c[j][k] = (prm_real)uniform(-0.01, 0.01);
            tr->w[j][k] = (prm_real)uniform(0, 10);
        }
    }
    if (chance(0.05)) tr->n_terms[below(3)] = chance(0.5) ? -1 : PRM_TRAJ_MAX_TERMS + 1;
    if (chance(p_value)) tr->w[below(3)][0] = (prm_real)any_value();
    if (chance(p_value)) tr->s[below(3)][0] = (prm_real)any_value();
    if (chance(p_value)) tr->c[below(3)][0] = (prm_real)any_value();
}

static void fuzz_trajectory(void)
{
    prm_trajectory tr;
    prm_real Xd[3], Vd[3], Ad[3], t = (prm_real)(chance(0.2) ? any_value() : uniform(0, 10));
    unsigned long long s = next_u64();
    double u;
    int st;
    random_trajectory(&tr, 0.3);
    if (chance(0.1)) tr.offset[below(3)] = (prm_real)any_value();
    st = record(F_TRAJ, "prm_trajectory_eval",
                prm_trajectory_eval(MAYBE(&tr), t, MAYBE(Xd), MAYBE(Vd), MAYBE(Ad)));
    EXPECT_FINITE("prm_trajectory_eval", st, Xd, 3, dump("w", tr.w[0], 3));
    EXPECT_FINITE("prm_trajectory_eval", st, Vd, 3, dump("w", tr.w[0], 3));
    EXPECT_FINITE("prm_trajectory_eval", st, Ad, 3, dump("w", tr.w[0], 3));
    u = prm_random_uniform(chance(0.1) ? NULL : &s);
    record(F_RAND, "prm_random_uniform", 0);
    if (!(u == -1.0 || (u >= 0.0 && u < 1.0))) {
        fail("prm_random_uniform", "a draw outside [0, 1) (and not the NULL marker -1)", 0);
        abort();
    }
}

static void fuzz_simulate(const prm_model *m)
{
    prm_controller_params p;
    prm_controller_state st;
    prm_trajectory tr;
    prm_sim_settings set;
    prm_sim_result res;
    prm_log log;
    static prm_real buf[17][MAX_LOG * PRM_N_THETA];
    static const int width[17] = {1, 3, 3, 3, 3, 3, 3, 3, 3, 4, 4, 4, 4, PRM_N_THETA, 3, 3, 3};
    prm_real *series[17];
    prm_real X0[3] = {0.755, 0.02, -0.02}, Xdot0[3] = {0, 0, 0};
    int status, i, j, start_finite;
    long r;
    random_params(&p);
    random_state(&p, &st);
    start_finite = state_finite(&st);
    random_trajectory(&tr, 0.1);
    if (chance(0.2)) tr.s[below(3)][0] = (prm_real)uniform(-1, 1);
    if (chance(0.2)) fill(X0, 3, -1, 1, 0.5);
    if (chance(0.2)) fill(Xdot0, 3, -50, 50, 0.3);
    set.n_steps = chance(0.05) ? below(3) - 2 : below(21);
    set.noise = (prm_real)(chance(0.2) ? any_value() : uniform(0, 50));
    set.seed = next_u64();
    {
        const int all = chance(0.5), k = below(PRM_N_Q);  /* all limits, or one actuator's */
        const prm_real v = (prm_real)(chance(0.2) ? any_value() : 1e5);
        for (i = 0; i < PRM_N_Q; ++i) set.force_max[i] = all || i == k ? v : PRM_LIT(1e5);
    }
    set.log_every = chance(0.05) ? below(2) - 1 : below(4) + 1;
    side();
    set.disturbance_space = chance(0.05) ? below(5) - 2 : below(2);
    set.disturbance_hold = chance(0.05) ? below(3) - 2 : below(6);
    {   /* a given disturbance: rows of random values, sometimes too few or not finite */
        static prm_real given[24 * 4];
        fill(given, 24 * 4, -50, 50, 0.02);
        set.disturbance = chance(0.3) ? given : NULL;
        set.disturbance_rows = chance(0.05) ? below(24) : 24;
    }
    for (i = 0; i < 3; ++i) {
        set.sensor_noise_X[i] = (prm_real)(chance(0.05) ? any_value()
                                           : chance(0.5) ? 0.0 : uniform(0, 1e-3));
        set.sensor_noise_Xdot[i] = (prm_real)(chance(0.05) ? any_value()
                                              : chance(0.5) ? 0.0 : uniform(0, 1e-2));
    }
    side();
    {
        static volatile int stop;  /* an interrupt requested before or during the run */
        stop = chance(0.05);
        set.interrupt = chance(0.5) ? &stop : NULL;
    }
    log.capacity = chance(0.05) ? -1 : below(MAX_LOG + 1);
    log.count = -7;
    for (i = 0; i < 17; ++i) series[i] = chance(0.15) ? NULL : buf[i];
    log.t = series[0]; log.X = series[1]; log.Xdot = series[2]; log.X_d = series[3];
    log.e = series[4]; log.eps = series[5]; log.e_star = series[6]; log.S = series[7];
    log.u = series[8]; log.q = series[9]; log.q_d = series[10]; log.tau_a = series[11];
    log.tau_a_d = series[12]; log.theta_hat = series[13];
    log.Xddot = series[14]; log.F_X = series[15]; log.tau_d = series[16];
    status = record(F_SIM, "prm_simulate",
                    prm_simulate(MAYBE(m), MAYBE(&p), MAYBE(&st), MAYBE(&tr), MAYBE(&set),
                                 MAYBE(X0), MAYBE(Xdot0), chance(0.1) ? NULL : &log,
                                 MAYBE(&res)));
    if (status == PRM_ERR_NULL) return;  /* result may be NULL: nothing to look at */
    if (res.status != status) {
        fail("prm_simulate", "result.status differs from the return value", status);
        abort();
    }
    if (status == PRM_OK && (!finite_n(res.X, 3) || !finite_n(res.Xdot, 3) ||
                             !finite_n(res.tau_a, 4) || res.step != set.n_steps)) {
        fail("prm_simulate", "PRM_OK with a non-finite or incomplete result", status);
        abort();
    }
    if (start_finite && !state_finite(&st)) {
        fail("prm_simulate", "the controller state became non-finite", status);
        abort();
    }
    if (log.capacity >= 0 && log.count >= 0) {
        if (log.count > log.capacity) {
            fail("prm_simulate", "more samples logged than the capacity", status);
            abort();
        }
        for (i = 0; i < 17; ++i) {
            for (r = 0; r < log.count && series[i] != NULL; ++r) {
                for (j = 0; j < width[i]; ++j) {
                    if (!isfinite(series[i][r * width[i] + j])) {
                        fail("prm_simulate", "a logged sample is not finite", status);
                        abort();
                    }
                }
            }
        }
    }
}

/* The closed loop's parts: prm_sim_draws, prm_plant_step and prm_sim_sample. */
static void fuzz_driver(const prm_model *m)
{
    prm_sim_settings set;
    static prm_real given[16 * 4], d[16 * 4], sX[16 * 3], sV[16 * 3];
    prm_real X[3], Xdot[3], Xd[3], Vd[3], Ad[3], tau[4], tau_d[3], dd[4], dt;
    prm_real Xn[3], Vn[3], A[3], q[4], qd[4], tad[4], F[3], tdl[3], *dout;
    int i, status;
    long n;
    set.n_steps = below(16);
    set.noise = (prm_real)(chance(0.1) ? any_value() : uniform(0, 50));
    set.seed = next_u64();
    for (i = 0; i < PRM_N_Q; ++i) set.force_max[i] = PRM_LIT(1e5);
    set.log_every = 1;
    set.interrupt = NULL;
    set.disturbance_space = chance(0.05) ? below(5) - 2 : below(2);
    set.disturbance_hold = chance(0.05) ? below(3) - 2 : below(6);
    for (i = 0; i < 3; ++i) {
        set.sensor_noise_X[i] = (prm_real)(chance(0.05) ? any_value() : uniform(0, 1e-3));
        set.sensor_noise_Xdot[i] = (prm_real)(chance(0.05) ? any_value() : uniform(0, 1e-2));
    }
    fill(given, 16 * 4, -50, 50, 0.02);
    set.disturbance = chance(0.3) ? given : NULL;
    set.disturbance_rows = below(17);
    n = chance(0.05) ? below(3) - 2 : below(17);
    dout = chance(0.2) ? NULL : d;
    status = record(F_DRAWS, "prm_sim_draws",
                    prm_sim_draws(MAYBE(&set), n, dout, chance(0.2) ? NULL : sX,
                                  chance(0.2) ? NULL : sV));
    if (status == PRM_OK && set.disturbance == NULL && n > 0 && dout != NULL) {
        for (i = 0; i < (set.disturbance_space ? 4 : 3); ++i) {
            if (!(fabs(d[i]) <= set.noise)) {  /* a draw is in [-noise, noise] */
                fail("prm_sim_draws", "a draw outside [-noise, noise]", status);
                abort();
            }
        }
    }
    pose(X, 0.1);
    fill(Xdot, 3, -1, 1, 0.1);
    fill(tau, 4, -500, 500, 0.1);
    fill(tau_d, 3, -10, 10, 0.1);
    dt = (prm_real)(chance(0.1) ? any_value() : 1e-4);
    status = record(F_PLANT, "prm_plant_step",
                    prm_plant_step(MAYBE(m), MAYBE(X), MAYBE(Xdot), MAYBE(tau), MAYBE(tau_d),
                                   dt, MAYBE(Xn), MAYBE(Vn), chance(0.5) ? NULL : A));
    if (status == PRM_OK && (!finite_n(Xn, 3) || !finite_n(Vn, 3))) {
        fail("prm_plant_step", "PRM_OK with a non-finite state", status);
        abort();
    }
    pose(Xd, 0.1);
    fill(Vd, 3, -1, 1, 0.1);
    fill(Ad, 3, -10, 10, 0.1);
    fill(dd, 4, -10, 10, 0.1);
    status = record(F_SAMPLE, "prm_sim_sample",
                    prm_sim_sample(MAYBE(m), MAYBE(X), MAYBE(Xdot), MAYBE(Xd), MAYBE(Vd),
                                   MAYBE(Ad), MAYBE(tau), MAYBE(tau_d), chance(0.5) ? NULL : dd,
                                   MAYBE(q), MAYBE(qd), MAYBE(tad), MAYBE(A), MAYBE(F),
                                   MAYBE(tdl)));
    if (status == PRM_OK && (!finite_n(tad, 4) || !finite_n(A, 3) || !finite_n(F, 3) ||
                             !finite_n(q, 4) || !finite_n(qd, 4))) {
        fail("prm_sim_sample", "PRM_OK with a non-finite output", status);
        abort();
    }
}

/* -- the fixed corpus ---------------------------------------------------------------------- */

/* Every corpus value in every coordinate of X (the others at a workspace pose), for each
 * pose function; and in Xdot, F_X, theta[0], q[0], z. One line per value and argument:
 *   corpus <argument>[<i>] = <value name>: <function>=<status> ... */
static void run_corpus(const prm_model *m)
{
    static const prm_real base[3] = {0.75, 0.05, -0.05};
    prm_real X[3], Xdot[3], F[3], th[PRM_N_THETA], q[4], s[12], J[12], out[3 * PRM_N_THETA],
        X0[3], Xf[3], R[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, cond;
    int v, c, i, arg;
    const char *args[] = {"X", "Xdot", "F_X", "theta", "q", "z"};
    for (arg = 0; arg < 6; ++arg) {
        for (c = 0; c < (arg == 3 || arg == 5 ? 1 : arg == 4 ? 4 : 3); ++c) {
            for (v = 0; v < n_corpus; ++v) {
                int st[12], n = 0;
                for (i = 0; i < 3; ++i) {
                    X[i] = base[i];
                    Xdot[i] = PRM_LIT(0.1);
                    F[i] = PRM_LIT(10.0);
                }
                for (i = 0; i < PRM_N_THETA; ++i) th[i] = m->theta[i];
                prm_k_inverse_kinematics(base, q, s);
                if (arg == 0) X[c] = (prm_real)corpus[v];
                if (arg == 1) Xdot[c] = (prm_real)corpus[v];
                if (arg == 2) F[c] = (prm_real)corpus[v];
                if (arg == 3) th[0] = (prm_real)corpus[v];
                if (arg == 4) q[c] = (prm_real)corpus[v];
                for (i = 0; i < 3; ++i) X0[i] = base[i] + PRM_LIT(0.02);
                st[n++] = record(F_IK, "prm_inverse_kinematics",
                                 prm_inverse_kinematics(m, X, out, s));
                EXPECT_FINITE("corpus ik", st[n - 1], out, 4, dump("X", X, 3));
                st[n++] = record(F_J, "prm_jacobian", prm_jacobian(m, X, J));
                EXPECT_FINITE("corpus jacobian", st[n - 1], J, 12, dump("X", X, 3));
                st[n++] = record(F_JDOT, "prm_jacobian_dot_times_xdot",
                                 prm_jacobian_dot_times_xdot(m, X, Xdot, out));
                EXPECT_FINITE("corpus jdot", st[n - 1], out, 4, dump("X", X, 3));
                st[n++] = record(F_M, "prm_mass_matrix", prm_mass_matrix(m, X, th, out));
                EXPECT_FINITE("corpus M", st[n - 1], out, 9, dump("X", X, 3));
                st[n++] = record(F_C, "prm_coriolis", prm_coriolis(m, X, Xdot, th, out));
                EXPECT_FINITE("corpus C", st[n - 1], out, 9, dump("X", X, 3));
                st[n++] = record(F_N, "prm_gravity", prm_gravity(m, X, th, NULL, out));
                EXPECT_FINITE("corpus N", st[n - 1], out, 3, dump("X", X, 3));
                st[n++] = record(F_H, "prm_bias", prm_bias(m, X, Xdot, th, NULL, out));
                EXPECT_FINITE("corpus h", st[n - 1], out, 3, dump("X", X, 3));
                st[n++] = record(F_FD, "prm_forward_dynamics",
                                 prm_forward_dynamics(m, X, Xdot, F, th, NULL, out));
                EXPECT_FINITE("corpus fd", st[n - 1], out, 3, dump("X", X, 3));
                st[n++] = record(F_Y, "prm_regressor", prm_regressor(m, X, Xdot, Xdot, F, out));
                EXPECT_FINITE("corpus Y", st[n - 1], out, 3 * PRM_N_THETA, dump("X", X, 3));
                st[n++] = record(F_TAU, "prm_actuator_forces",
                                 prm_actuator_forces(m, X, F, out, &cond));
                EXPECT_FINITE("corpus tau", st[n - 1], out, 4, dump("X", X, 3));
                st[n++] = record(F_FK, "prm_forward_kinematics",
                                 prm_forward_kinematics(m, q, arg == 0 ? X : X0, Xf, NULL));
                EXPECT_FINITE("corpus fk", st[n - 1], Xf, 3, dump("q", q, 4));
                st[n++] = record(F_POSE, "prm_pose_from_rotation",
                                 prm_pose_from_rotation(m, R, arg == 5 ? (prm_real)corpus[v]
                                                                       : X[0], Xf));
                EXPECT_FINITE("corpus pose", st[n - 1], Xf, 3, dump("X", X, 3));
                printf("corpus %s[%d] = %s: ik=%d J=%d Jdot=%d M=%d C=%d N=%d h=%d fd=%d Y=%d "
                       "tau=%d fk=%d pose=%d\n", args[arg], c, corpus_name[v], st[0], st[1],
                       st[2], st[3], st[4], st[5], st[6], st[7], st[8], st[9], st[10], st[11]);
            }
        }
    }
}

int main(int argc, char **argv)
{
    long iterations = argc > 1 ? strtol(argv[1], NULL, 10) : 200000;
    long it;
    int f, s;
    rng_state = argc > 2 ? strtoull(argv[2], NULL, 10) : 1ULL;
    side_state ^= rng_state * 0xD1B54A32D192ED03ULL;
    default_model = prm_model_default();
    build_corpus(&default_model);
    run_corpus(&default_model);
    for (it = 0; it < iterations; ++it) {
        prm_model m;
        int which = below(N_FN + 8);  /* the pose functions a little more often */
        random_model(&m);
        if (which >= N_FN) which = below(F_TAU + 1);
        switch (which) {
        case F_IK: case F_J: case F_JDOT: case F_POSE: fuzz_kinematics(&m, which); break;
        case F_FK: fuzz_forward_kinematics(&m); break;
        case F_CHECK:
            record(F_CHECK, "prm_check_model", prm_check_model(MAYBE(&m)));
            break;
        case F_STATUS:
            if (prm_status_string(below(40) - 20) == NULL) {
                fail("prm_status_string", "NULL", 0);
                abort();
            }
            record(F_STATUS, "prm_status_string", 0);
            break;
        case F_DEFAULT:
            m = prm_model_default();
            record(F_DEFAULT, "prm_model_default", prm_check_model(&m));
            if (prm_check_model(&m) != PRM_OK) abort();
            break;
        case F_INIT: case F_STEP: fuzz_controller(&m, which); break;
        case F_TRAJ: case F_RAND: fuzz_trajectory(); break;
        case F_DRAWS: case F_PLANT: case F_SAMPLE: fuzz_driver(&m); break;
        case F_SIM:
            if (chance(0.5)) fuzz_simulate(&m);
            else fuzz_kinematics(&m, F_J);
            break;
        default: fuzz_dynamics(&m, which); break;
        }
    }
    printf("fuzz: %ld iterations, seed %llu: no failures\n", iterations,
           argc > 2 ? strtoull(argv[2], NULL, 10) : 1ULL);
    printf("result oracles checked: %ld\n", oracle_checks);
    printf("%-30s", "calls by status");
    for (s = 0; s < N_STATUS; ++s) printf(" %7d", s);
    printf("\n");
    for (f = 0; f < N_FN; ++f) {
        if (fn_name[f] == NULL) continue;
        printf("%-30s", fn_name[f]);
        for (s = 0; s < N_STATUS; ++s) printf(" %7ld", calls[f][s]);
        printf("\n");
    }
    return 0;
}
