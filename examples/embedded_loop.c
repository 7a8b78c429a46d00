/* embedded_loop.c - the generated model in a fixed-step loop, as firmware would call it.
 *
 * 1000 ticks of 1 ms along the desired trajectory X_d(t) (prm_trajectory_eval). Per tick:
 * inverse kinematics, the Jacobian J0, the mass matrix M (configured parameters) and the
 * regressor Y with Xdot = Xdot_r = dX_d/dt and Xddot_r = d^2X_d/dt^2. Every status is
 * checked.
 *
 * Every size is the generated header's (prm_config.h): n = PRM_N_X task coordinates,
 * m = PRM_N_Q actuators, PRM_N_THETA inertial parameters. The trajectory is
 *   - with -DPRM_EXAMPLE_PARAMS, the configuration's: prm_params.h of a folder written by
 *     `prm-sync export DIR [--config FILE]` (the Makefile sets it for KIT=DIR), any robot;
 *   - otherwise the built-in 2RPU-2SPR's default, X = [z, alpha, beta] with
 *     X_d = offset + amplitude sin(omega t) (the [trajectory] of robotconfig/robot.toml,
 *     written below); another robot is refused at compile time.
 *
 * Uses only the model's C and libm; no allocation, stack buffers only. Build with
 * -DPRM_SINGLE for single precision. Output, at a few ticks, one quantity per line:
 *     tick <k> <name> <values...>     (matrices row-major, "%.17g"; X n values, q m,
 *                                      J0 m x n, M n x n, Y n x PRM_N_THETA)
 */
#include <stdio.h>
#include <stdlib.h>

#include "prm_control.h"
#ifdef PRM_EXAMPLE_PARAMS
#include "prm_params.h"
#endif

#define N_TICKS 1000
#define DT PRM_LIT(0.001) /* s */

#ifdef PRM_EXAMPLE_PARAMS
static const prm_trajectory TRAJECTORY = PRM_TRAJECTORY_INIT;
#else
#if PRM_N_X != 3 || PRM_N_Q != 4
#error "embedded_loop.c: the trajectory written here is the 2RPU-2SPR's; for another robot build against its kit: prm-sync export DIR --config FILE, then make KIT=DIR"
#endif
/* offset, terms per coordinate, sine amplitudes, cosine amplitudes, angular frequencies
 * (pi/2, pi/2, pi/4 rad/s). */
static const prm_trajectory TRAJECTORY = {
    {PRM_LIT(0.75), PRM_LIT(0.0), PRM_LIT(0.0)}, {1, 1, 1},
    {{PRM_LIT(0.04)}, {PRM_LIT(0.12)}, {PRM_LIT(0.12)}}, {{PRM_LIT(0.0)}},
    {{PRM_LIT(1.5707963267948966)}, {PRM_LIT(1.5707963267948966)},
     {PRM_LIT(0.7853981633974483)}}};
#endif

/* Ticks at which the results are printed. */
static const int REPORT[] = {0, 250, 500, 999};

/* Stop with a message on any non-OK status. */
static void check(int status, const char *what, int tick)
{
    if (status != PRM_OK) {
        fprintf(stderr, "tick %d: %s failed: %s (status %d)\n", tick, what,
                prm_status_string(status), status);
        exit(1);
    }
}

static void print_values(int tick, const char *name, const prm_real *v, int n)
{
    int i;
    printf("tick %d %s", tick, name);
    for (i = 0; i < n; ++i) printf(" %.17g", (double)v[i]);
    printf("\n");
}

int main(void)
{
    const prm_model model = prm_model_default();
    const int n_report = (int)(sizeof REPORT / sizeof REPORT[0]);
    int tick, next = 0;

    for (tick = 0; tick < N_TICKS; ++tick) {
        prm_real t = (prm_real)tick * DT;
        prm_real X[PRM_N_X], Xdot[PRM_N_X], Xddot[PRM_N_X];
        prm_real q[PRM_N_Q], s[3 * PRM_N_Q] /* limb directions in 3-D */;
        prm_real J0[PRM_N_Q * PRM_N_X], M[PRM_N_X * PRM_N_X], Y[PRM_N_X * PRM_N_THETA];

        check(prm_trajectory_eval(&TRAJECTORY, t, X, Xdot, Xddot), "prm_trajectory_eval", tick);
        check(prm_inverse_kinematics(&model, X, q, s), "prm_inverse_kinematics", tick);
        check(prm_jacobian(&model, X, J0), "prm_jacobian", tick);
        check(prm_mass_matrix(&model, X, NULL, M), "prm_mass_matrix", tick);
        check(prm_regressor(&model, X, Xdot, Xdot, Xddot, Y), "prm_regressor", tick);

        if (next < n_report && tick == REPORT[next]) {
            ++next;
            print_values(tick, "t", &t, 1);
            print_values(tick, "X", X, PRM_N_X);
            print_values(tick, "q", q, PRM_N_Q);
            print_values(tick, "J0", J0, PRM_N_Q * PRM_N_X);
            print_values(tick, "M", M, PRM_N_X * PRM_N_X);
            print_values(tick, "Y", Y, PRM_N_X * PRM_N_THETA);
        }
    }
    return 0;
}
