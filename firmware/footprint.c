/* footprint.c - instructions and stack per entry point of the model, on the emulated board.
 *
 * Run under QEMU with -icount shift=0: every instruction advances the virtual clock by 1 ns,
 * and SysTick (processor clock, 25 MHz on mps2) counts down once per 40 instructions. The
 * ratio is calibrated here with a loop of a known instruction count and printed. Each entry
 * point is called along the configured scenario (prm_params.h: the controller closed around
 * the robot stand-in of main.c) and timed call by call; the mean over many calls averages
 * out the 40-instruction tick. Stack: the region below the caller's stack pointer is painted
 * with a pattern before a call and searched for the deepest overwritten word after it.
 *
 * The force distribution with limits (prm_distribute.h) is timed on the controller's u at
 * the sampled periods, with limits around the pseudo-inverse's efforts tau_pi (+-a, so the
 * problem is feasible) and a preload far outside them, so that limits are active: once with
 * the method for the robot's k (prm_distribute: the closed form for k <= 1), once with the
 * active set forced (prm_distribute_active_set).
 *
 * Output, one line per entry point (integers only):
 *     calibration insn_per_tick <n>
 *     entry <name> calls <n> insn_mean <n> insn_max <n> stack <bytes>
 *     distribute iterations_max <n> bound <n> active_max <n> failed <n>
 *     done status <first non-OK status or 0>
 */
#include <stdint.h>
#include <stdio.h>

#include "prm_base.h"
#include "prm_control.h"
#include "prm_distribute.h"
#include "prm_kernels.h"
#include "prm_params.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define TICK_MASK 0xFFFFFFu

/* FOOTPRINT_MIX: a short run for an instruction trace (QEMU -singlestep -d exec): the calls
 * of prm_controller_step and prm_trajectory_eval are bracketed by calls of mix_step and
 * mix_trajectory, so the trace shows which instructions they executed. */
#ifdef FOOTPRINT_MIX
#define FOOTPRINT_PERIODS 4
__attribute__((noinline)) void mix_step(void);
__attribute__((noinline)) void mix_trajectory(void);
__attribute__((noinline)) void mix_step(void) { __asm volatile(""); }
__attribute__((noinline)) void mix_trajectory(void) { __asm volatile(""); }
#define MIX(f) f()
#else
#define MIX(f) ((void)0)
#endif
#ifndef FOOTPRINT_PERIODS
#define FOOTPRINT_PERIODS 2000 /* 0.2 s of the scenario */
#endif
#define PAINT_BYTES 16384u
#define PAINT 0xC5A5C5A5u
#define SAMPLE_EVERY 20 /* the checked API and stack: every 20th period */

typedef struct {
    const char *name;
    unsigned long calls, max_ticks;
    unsigned long long ticks;
    uint32_t stack;
} entry;

enum {
    E_CONTROLLER_INIT, E_CONTROLLER_STEP, E_TRAJECTORY_EVAL, E_PLANT_PERIOD, E_PLANT_ACCELERATION,
    E_INVERSE_KINEMATICS, E_JACOBIAN, E_MASS_MATRIX, E_REGRESSOR, E_FORWARD_DYNAMICS,
    E_ACTUATOR_FORCES, E_FORWARD_KINEMATICS, E_SIMULATE_PERIOD, E_DISTRIBUTE,
    E_DISTRIBUTE_ACTIVE_SET, N_ENTRIES
};

static entry entries[N_ENTRIES] = {
    {"prm_controller_init", 0, 0, 0, 0}, {"prm_controller_step", 0, 0, 0, 0}, {"prm_trajectory_eval", 0, 0, 0, 0},
    {"plant_rk4_period", 0, 0, 0, 0}, {"prm_k_plant_acceleration", 0, 0, 0, 0},
    {"prm_inverse_kinematics", 0, 0, 0, 0}, {"prm_jacobian", 0, 0, 0, 0},
    {"prm_mass_matrix", 0, 0, 0, 0}, {"prm_regressor", 0, 0, 0, 0},
    {"prm_forward_dynamics", 0, 0, 0, 0}, {"prm_actuator_forces", 0, 0, 0, 0},
    {"prm_forward_kinematics", 0, 0, 0, 0}, {"prm_simulate_period", 0, 0, 0, 0},
    {"prm_distribute", 0, 0, 0, 0}, {"prm_distribute_active_set", 0, 0, 0, 0}};

/* The arguments of every call, in static storage: the calls below take no arguments, so
 * that one timing and painting harness serves them all. */
static prm_model model;
static prm_controller_params params = PRM_CONTROLLER_PARAMS_INIT;
static const prm_trajectory traj = PRM_TRAJECTORY_INIT;
static prm_controller_state state;
static prm_controller_signals sig;
/* Sizes from prm_config.h: any robot's export (out holds the largest result, Y). */
#define NX PRM_N_X
#define NQ PRM_N_Q
static prm_real X[NX] = PRM_X0_INIT, Xdot[NX] = PRM_XDOT0_INIT, X_d[NX], Xdot_d[NX],
    Xddot_d[NX];
static prm_real tau_a[NQ], tau_d[NX], t_now, out[NX * PRM_N_THETA], q[NQ], s[3 * NQ],
    X_fk[NX];
static unsigned long long rng = PRM_SEED;
static int status, first_error;

static void note(int st)
{
    if (st != PRM_OK && first_error == PRM_OK) first_error = st;
}

static const prm_real theta_hat0[PRM_N_THETA] = PRM_THETA_HAT0_INIT;

static void call_controller_init(void)
{
    status = prm_controller_init(&params, theta_hat0, &state);
}

static void call_controller_step(void)
{
    MIX(mix_step);
    status = prm_controller_step(&model, &params, &state, X, Xdot, X_d, Xdot_d, Xddot_d,
                                 tau_a, &sig);
    MIX(mix_step);
}

static void call_trajectory_eval(void)
{
    MIX(mix_trajectory);
    status = prm_trajectory_eval(&traj, t_now, X_d, Xdot_d, Xddot_d);
    MIX(mix_trajectory);
}

/* The robot stand-in of main.c: one RK4 period with tau_a held. */
static void call_plant_period(void)
{
    static const prm_real c[4] = {0, 0.5, 0.5, 1};
    const prm_real h = params.dt;
    prm_real kx[4][NX], kv[4][NX], Xs[NX], Vs[NX];
    int k, i;
    for (k = 0; k < 4; ++k) {
        for (i = 0; i < NX; ++i) {
            Xs[i] = k == 0 ? X[i] : X[i] + c[k] * h * kx[k - 1][i];
            Vs[i] = k == 0 ? Xdot[i] : Xdot[i] + c[k] * h * kv[k - 1][i];
            kx[k][i] = Vs[i];
        }
        prm_k_plant_acceleration(Xs, Vs, tau_a, tau_d, model.theta, kv[k]);
    }
    for (i = 0; i < NX; ++i) {
        X[i] += h / 6 * (kx[0][i] + 2 * kx[1][i] + 2 * kx[2][i] + kx[3][i]);
        Xdot[i] += h / 6 * (kv[0][i] + 2 * kv[1][i] + 2 * kv[2][i] + kv[3][i]);
    }
}

static void call_plant_acceleration(void)
{
    prm_k_plant_acceleration(X, Xdot, tau_a, tau_d, model.theta, out);
}

static void call_inverse_kinematics(void) { status = prm_inverse_kinematics(&model, X, q, s); }
static void call_jacobian(void) { status = prm_jacobian(&model, X, out); }
static void call_mass_matrix(void) { status = prm_mass_matrix(&model, X, NULL, out); }

static void call_regressor(void)
{
    status = prm_regressor(&model, X, Xdot, Xdot_d, Xddot_d, out);
}

static void call_forward_dynamics(void)
{
    prm_real F[NX] = {0};
    status = prm_forward_dynamics(&model, X, Xdot, F, NULL, NULL, out);
}

static void call_actuator_forces(void)
{
    status = prm_actuator_forces(&model, X, sig.u, out, NULL);
}

static void call_forward_kinematics(void)
{
    status = prm_forward_kinematics(&model, q, X_d, X_fk, NULL);
}

/* The force distribution: J0 and u of the current period, the settings of set_distribution. */
static prm_distribution dist;
static prm_distribute_info dist_info;
static prm_real J0[NQ * NX], tau_dist[NQ];
static int dist_iterations_max, dist_active_max, dist_failed;

/* Limits tau_pi +- a around the pseudo-inverse's efforts (feasible), a = 0.1 (1 + max
 * |tau_pi|), and a preload tau_pi + 10 a (+1, -1, +1, ...) beyond them: limits become
 * active. 0 if the pose or u is unusable (then nothing is timed). */
static int set_distribution(int method)
{
    prm_real tau_pi[NQ], a = 0;
    int i;
    if (prm_jacobian(&model, X, J0) != PRM_OK) return 0;
    if (prm_actuator_forces(&model, X, sig.u, tau_pi, NULL) != PRM_OK) return 0;
    for (i = 0; i < NQ; ++i) {
        const prm_real m = tau_pi[i] < 0 ? -tau_pi[i] : tau_pi[i];
        if (m > a) a = m;
    }
    a = (prm_real)0.1 * (1 + a);
    for (i = 0; i < NQ; ++i) {
        dist.tau_min[i] = tau_pi[i] - a;
        dist.tau_max[i] = tau_pi[i] + a;
        dist.preload[i] = tau_pi[i] + (i % 2 ? -10 : 10) * a;
        dist.weight[i] = 1;
    }
    dist.max_iterations = 0;
    dist.method = method;
    return 1;
}

static void call_distribute(void)
{
    const int st = prm_distribute(J0, sig.u, &dist, tau_dist, &dist_info);
    /* A problem the limits make infeasible is counted, not an error of the run. */
    if (st != PRM_OK) ++dist_failed;
    if (dist_info.iterations > dist_iterations_max) dist_iterations_max = dist_info.iterations;
    if (st == PRM_OK && dist_info.active > dist_active_max) dist_active_max = dist_info.active;
}

/* prm_simulate over SIM_PERIODS periods from the current state (a copy of the controller). */
#define SIM_PERIODS 10
static void call_simulate(void)
{
    prm_controller_state copy = state;
    prm_sim_settings settings = PRM_SIM_SETTINGS_INIT;
    prm_sim_result result;
    settings.n_steps = SIM_PERIODS;
    status = prm_simulate(&model, &params, &copy, &traj, &settings, X, Xdot, NULL, &result);
}

static uint32_t ticks_between(uint32_t before, uint32_t after)
{
    return (before - after) & TICK_MASK; /* SysTick counts down */
}

/* Time one call; with paint, also its stack depth below this function's frame. */
static void measure(int e, void (*fn)(void), int paint)
{
    uint32_t before, after, sp, used = 0;
    volatile uint32_t *p, *lo = 0;
    __asm volatile("mov %0, sp" : "=r"(sp));
    if (paint) {
        lo = (volatile uint32_t *)(sp - PAINT_BYTES);
        for (p = lo; p < (volatile uint32_t *)sp; ++p) *p = PAINT;
    }
    before = SYST_CVR;
    fn();
    after = SYST_CVR;
    if (paint) {
        for (p = lo; p < (volatile uint32_t *)sp && *p == PAINT; ++p) {}
        used = sp - (uint32_t)(uintptr_t)p;
        if (p == lo) used = 0xFFFFFFFFu; /* deeper than the painted region: reported */
        if (used > entries[e].stack) entries[e].stack = used;
    }
    note(status);
    status = PRM_OK;
    {
        const uint32_t d = ticks_between(before, after);
        entries[e].calls += 1;
        entries[e].ticks += d;
        if (d > entries[e].max_ticks) entries[e].max_ticks = d;
    }
}

/* Instructions per SysTick tick: a loop of 2 instructions per iteration. */
static unsigned long calibrate(void)
{
    uint32_t n = 2000000u, before, after;
    before = SYST_CVR;
    __asm volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n));
    after = SYST_CVR;
    return (4000000ul + ticks_between(before, after) / 2) / ticks_between(before, after);
}

int main(void)
{
    unsigned long per_tick;
    long k;
    int e, i;

    SYST_RVR = TICK_MASK;
    SYST_CVR = 0;
    SYST_CSR = 5; /* enable, processor clock, no interrupt */
    per_tick = FOOTPRINT_PERIODS > 10 ? calibrate() : 40; /* no loop in the MIX trace */
    printf("calibration insn_per_tick %lu\n", per_tick);

    model = prm_model_default();
    for (i = 0; i < 50; ++i) measure(E_CONTROLLER_INIT, call_controller_init, i == 0);
    for (k = 0; k < FOOTPRINT_PERIODS && first_error == PRM_OK; ++k) {
        const int sample = k % SAMPLE_EVERY == 0;
        t_now = (prm_real)k * params.dt;
        measure(E_TRAJECTORY_EVAL, call_trajectory_eval, sample);
        if (sample) {
            measure(E_INVERSE_KINEMATICS, call_inverse_kinematics, 1);
            measure(E_JACOBIAN, call_jacobian, 1);
            measure(E_MASS_MATRIX, call_mass_matrix, 1);
            measure(E_REGRESSOR, call_regressor, 1);
            measure(E_FORWARD_DYNAMICS, call_forward_dynamics, 1);
            measure(E_FORWARD_KINEMATICS, call_forward_kinematics, 1);
            measure(E_SIMULATE_PERIOD, call_simulate, 1);
        }
        measure(E_CONTROLLER_STEP, call_controller_step, sample);
        if (sample) {
            measure(E_ACTUATOR_FORCES, call_actuator_forces, 1);
            measure(E_PLANT_ACCELERATION, call_plant_acceleration, 1);
            if (set_distribution(PRM_DISTRIBUTE_AUTO)) {
                measure(E_DISTRIBUTE, call_distribute, 1);
                dist.method = PRM_DISTRIBUTE_ACTIVE_SET;
                measure(E_DISTRIBUTE_ACTIVE_SET, call_distribute, 1);
            }
        }
        for (i = 0; i < NX; ++i) {
            tau_d[i] = PRM_NOISE * (prm_real)(2.0 * prm_random_uniform(&rng) - 1.0);
        }
        measure(E_PLANT_PERIOD, call_plant_period, sample);
    }
    for (e = 0; e < N_ENTRIES; ++e) {
        const entry *n = &entries[e];
        const unsigned long long per = e == E_SIMULATE_PERIOD ? SIM_PERIODS : 1;
        const unsigned long long calls = n->calls ? n->calls * per : 1;
        printf("entry %s calls %lu insn_mean %lu insn_max %lu stack %lu\n", n->name, n->calls,
               (unsigned long)((n->ticks * per_tick + calls / 2) / calls),
               (unsigned long)(n->max_ticks * per_tick / per), (unsigned long)n->stack);
    }
    printf("distribute iterations_max %d bound %d active_max %d failed %d\n",
           dist_iterations_max, prm_distribute_max_iterations(), dist_active_max, dist_failed);
    printf("done status %d\n", first_error);
    return first_error == PRM_OK ? 0 : 1;
}
