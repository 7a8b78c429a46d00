/* control_loop.c - the adaptive robust synchronous controller in a fixed-step loop.
 *
 * 10000 control periods: each period, the controller turns the measured X, Xdot and the
 * desired trajectory sample into actuator forces; a stand-in for the real robot integrates
 * the model over the period by RK4 with the forces held (F_X = J0(X)^T tau_a), as
 * prm_simulate does, here without disturbance.
 *
 * Every size is the generated header's (prm_config.h): n = PRM_N_X task coordinates,
 * m = PRM_N_Q actuators, PRM_N_THETA inertial parameters. The scenario (gains, period,
 * trajectory, start, initial estimate) is
 *   - with -DPRM_EXAMPLE_PARAMS, the configuration's: prm_params.h of a folder written by
 *     `prm-sync export DIR [--config FILE]` (the Makefile sets it for KIT=DIR), any robot;
 *   - otherwise the built-in 2RPU-2SPR's (robotconfig/robot.toml, paper Table 2) with
 *     AS-High-Frequency at 10 kHz, written below; another robot is refused at compile time.
 *
 * Uses only the model's C and libm; no allocation. Prints every 1000 periods and at the end:
 *     t <t> e <e_1 .. e_n> tau <tau_1 .. tau_m>        ("%.17g")
 */
#include <stdio.h>
#include <stdlib.h>

#include "prm_control.h"
#ifdef PRM_EXAMPLE_PARAMS
#include "prm_params.h"
#endif

#define N_PERIODS 10000

static void check(int status, const char *what, long k)
{
    if (status != PRM_OK) {
        fprintf(stderr, "period %ld: %s failed: %s (status %d)\n", k, what,
                prm_status_string(status), status);
        exit(1);
    }
}

/* The scenario: controller parameters, desired trajectory, initial estimate and pose. */
static void scenario(const prm_model *model, prm_controller_params *params,
                     prm_trajectory *traj, prm_real theta_hat0[PRM_N_THETA],
                     prm_real X0[PRM_N_X])
{
#ifdef PRM_EXAMPLE_PARAMS
    static const prm_controller_params p = PRM_CONTROLLER_PARAMS_INIT;
    static const prm_trajectory tr = PRM_TRAJECTORY_INIT;
    static const prm_real th0[PRM_N_THETA] = PRM_THETA_HAT0_INIT;
    static const prm_real x0[PRM_N_X] = PRM_X0_INIT;
    int i;
    (void)model;
    *params = p;
    *traj = tr;
    for (i = 0; i < PRM_N_THETA; ++i) theta_hat0[i] = th0[i];
    for (i = 0; i < PRM_N_X; ++i) X0[i] = x0[i];
#else
#if PRM_N_X != 3 || PRM_N_Q != 4
#error "control_loop.c: the scenario written here is the 2RPU-2SPR's; for another robot build against its kit: prm-sync export DIR --config FILE, then make KIT=DIR"
#endif
    /* The gains of robotconfig/robot.toml (paper Table 2), AS-High-Frequency at 10 kHz. */
    static const prm_controller_params p = {
        {PRM_LIT(0.3), PRM_LIT(0.3), PRM_LIT(0.3)}, {PRM_LIT(0.5), PRM_LIT(0.5), PRM_LIT(0.5)},
        {PRM_LIT(600.0), PRM_LIT(300.0), PRM_LIT(300.0)},
        {PRM_LIT(100.0), PRM_LIT(50.0), PRM_LIT(50.0)},
        PRM_LIT(10.0), PRM_LIT(0.5), PRM_LIT(1e-9), {0}, PRM_LIT(1e-4), PRM_HIGH_FREQUENCY,
        PRM_EPSDDOT_BACKWARD, PRM_PARAMS_STANDARD, PRM_LIT(0.0) /* sigma: no leakage */,
        PRM_SMC_NORM_EUCLIDEAN,
        PRM_DISTRIBUTION_PSEUDO_INVERSE /* or _LIMITS with the dist below */,
        {{0}, {0}, {0}, {0}, 0, PRM_DISTRIBUTE_AUTO} /* dist: prm_distribute.h */};
    /* The default trajectory X_d = offset + s sin(w t), one term per coordinate. */
    static const prm_trajectory tr = {
        {PRM_LIT(0.75), PRM_LIT(0.0), PRM_LIT(0.0)}, {1, 1, 1},
        {{PRM_LIT(0.04)}, {PRM_LIT(0.12)}, {PRM_LIT(0.12)}}, {{PRM_LIT(0.0)}},
        {{PRM_LIT(1.5707963267948966)}, {PRM_LIT(1.5707963267948966)},
         {PRM_LIT(0.7853981633974483)}}};
    /* Gamma per body [m, Ixx, Iyy, Izz], the same for every body. */
    static const prm_real gamma_body[] = {PRM_LIT(2.0), PRM_LIT(0.02), PRM_LIT(0.02),
                                          PRM_LIT(0.02)};
    static const prm_real offset0[PRM_N_X] = {PRM_LIT(0.005), PRM_LIT(0.02), PRM_LIT(-0.02)};
    const int per_body = (int)(sizeof gamma_body / sizeof gamma_body[0]);
    prm_real Xd[PRM_N_X], Vd[PRM_N_X], Ad[PRM_N_X];
    int i;
    *params = p;
    *traj = tr;
    for (i = 0; i < PRM_N_THETA; ++i) {
        params->Gamma[i] = gamma_body[i % per_body];
        theta_hat0[i] = PRM_LIT(0.7) * model->theta[i]; /* initial estimate: 70 % */
    }
    check(prm_trajectory_eval(traj, PRM_LIT(0.0), Xd, Vd, Ad), "prm_trajectory_eval", 0);
    for (i = 0; i < PRM_N_X; ++i) X0[i] = Xd[i] + offset0[i]; /* X(0) = X_d(0) + offset0 */
#endif
}

/* The robot: Xddot from the model with the actuator forces held. */
static void plant(const prm_model *model, const prm_real X[PRM_N_X],
                  const prm_real Xdot[PRM_N_X], const prm_real tau[PRM_N_Q],
                  prm_real Xddot[PRM_N_X], long k)
{
    prm_real J0[PRM_N_Q * PRM_N_X], F[PRM_N_X];
    int i, j;
    check(prm_jacobian(model, X, J0), "prm_jacobian", k);
    for (i = 0; i < PRM_N_X; ++i) { /* F_X = J0^T tau_a (J0 is m x n, row-major) */
        F[i] = PRM_LIT(0.0);
        for (j = 0; j < PRM_N_Q; ++j) F[i] += J0[j * PRM_N_X + i] * tau[j];
    }
    check(prm_forward_dynamics(model, X, Xdot, F, NULL, NULL, Xddot), "prm_forward_dynamics", k);
}

static void rk4(const prm_model *model, prm_real h, prm_real X[PRM_N_X],
                prm_real Xdot[PRM_N_X], const prm_real tau[PRM_N_Q], long k)
{
    prm_real kx[4][PRM_N_X], kv[4][PRM_N_X], Xs[PRM_N_X], Vs[PRM_N_X];
    const prm_real c[4] = {PRM_LIT(0.0), PRM_LIT(0.5), PRM_LIT(0.5), PRM_LIT(1.0)};
    int s, i;
    for (s = 0; s < 4; ++s) { /* the four stages */
        for (i = 0; i < PRM_N_X; ++i) {
            Xs[i] = s == 0 ? X[i] : X[i] + c[s] * h * kx[s - 1][i];
            Vs[i] = s == 0 ? Xdot[i] : Xdot[i] + c[s] * h * kv[s - 1][i];
            kx[s][i] = Vs[i];
        }
        plant(model, Xs, Vs, tau, kv[s], k);
    }
    for (i = 0; i < PRM_N_X; ++i) {
        X[i] += h / 6 * (kx[0][i] + 2 * kx[1][i] + 2 * kx[2][i] + kx[3][i]);
        Xdot[i] += h / 6 * (kv[0][i] + 2 * kv[1][i] + 2 * kv[2][i] + kv[3][i]);
    }
}

int main(void)
{
    const prm_model model = prm_model_default();
    prm_controller_params params;
    prm_trajectory traj;
    prm_controller_state state;
    prm_controller_signals sig;
    prm_real theta_hat0[PRM_N_THETA], X[PRM_N_X], Xdot[PRM_N_X];
    long k;
    int i;

    scenario(&model, &params, &traj, theta_hat0, X);
    for (i = 0; i < PRM_N_X; ++i) Xdot[i] = PRM_LIT(0.0); /* at rest */
    check(prm_controller_init(&params, theta_hat0, &state), "prm_controller_init", 0);

    for (k = 0; k < N_PERIODS; ++k) {
        prm_real X_d[PRM_N_X], Xdot_d[PRM_N_X], Xddot_d[PRM_N_X], tau[PRM_N_Q];
        check(prm_trajectory_eval(&traj, (prm_real)k * params.dt, X_d, Xdot_d, Xddot_d),
              "prm_trajectory_eval", k);
        check(prm_controller_step(&model, &params, &state, X, Xdot, X_d, Xdot_d, Xddot_d, tau,
                                  &sig), "prm_controller_step", k);
        if (k % 1000 == 0 || k == N_PERIODS - 1) {
            printf("t %.17g e", (double)((prm_real)k * params.dt));
            for (i = 0; i < PRM_N_X; ++i) printf(" %.17g", (double)sig.e[i]);
            printf(" tau");
            for (i = 0; i < PRM_N_Q; ++i) printf(" %.17g", (double)tau[i]);
            printf("\n");
        }
        rk4(&model, params.dt, X, Xdot, tau, k);
    }
    return 0;
}
