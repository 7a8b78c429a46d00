/* embedded_loop.c - the generated model in a fixed-step loop, as firmware would call it.
 *
 * 1000 ticks of 1 ms along the default desired trajectory
 *     X_d(t) = offset + amplitude * sin(omega * t),   X = [z, alpha, beta]
 * (the [trajectory] defaults of robotconfig/robot.toml, hardcoded here). Per tick: inverse
 * kinematics, the Jacobian J0, the mass matrix M (configured parameters) and the regressor Y
 * with Xdot = Xdot_r = dX_d/dt and Xddot_r = d^2X_d/dt^2. Every status is checked.
 *
 * Uses only generated/ (prm.h) and libm; no allocation, stack buffers only. Build with
 * -DPRM_SINGLE for single precision. Output, at a few ticks, one quantity per line:
 *     tick <k> <name> <values...>     (matrices row-major, "%.17g")
 */
#include <stdio.h>
#include <stdlib.h>

#include "prm.h"

#define N_TICKS 1000
#define DT PRM_LIT(0.001) /* s */

static const prm_real OFFSET[3] = {PRM_LIT(0.75), PRM_LIT(0.0), PRM_LIT(0.0)};
static const prm_real AMPLITUDE[3] = {PRM_LIT(0.04), PRM_LIT(0.12), PRM_LIT(0.12)};
static const prm_real OMEGA[3] = {PRM_LIT(1.5707963267948966), PRM_LIT(1.5707963267948966),
                                  PRM_LIT(0.7853981633974483)}; /* pi/2, pi/2, pi/4 rad/s */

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

/* Desired pose, velocity and acceleration at time t. */
static void desired(prm_real t, prm_real X[3], prm_real Xdot[3], prm_real Xddot[3])
{
    int i;
    for (i = 0; i < 3; ++i) {
        prm_real s = PRM_SIN(OMEGA[i] * t), c = PRM_COS(OMEGA[i] * t);
        X[i] = OFFSET[i] + AMPLITUDE[i] * s;
        Xdot[i] = AMPLITUDE[i] * OMEGA[i] * c;
        Xddot[i] = -AMPLITUDE[i] * OMEGA[i] * OMEGA[i] * s;
    }
}

int main(void)
{
    const prm_model model = prm_model_default();
    const int n_report = (int)(sizeof REPORT / sizeof REPORT[0]);
    int tick, next = 0;

    for (tick = 0; tick < N_TICKS; ++tick) {
        prm_real t = (prm_real)tick * DT;
        prm_real X[3], Xdot[3], Xddot[3];
        prm_real q[PRM_N_Q], s[3 * PRM_N_Q], J0[3 * PRM_N_Q], M[9], Y[3 * PRM_N_THETA];

        desired(t, X, Xdot, Xddot);
        check(prm_inverse_kinematics(&model, X, q, s), "prm_inverse_kinematics", tick);
        check(prm_jacobian(&model, X, J0), "prm_jacobian", tick);
        check(prm_mass_matrix(&model, X, NULL, M), "prm_mass_matrix", tick);
        check(prm_regressor(&model, X, Xdot, Xdot, Xddot, Y), "prm_regressor", tick);

        if (next < n_report && tick == REPORT[next]) {
            ++next;
            print_values(tick, "t", &t, 1);
            print_values(tick, "X", X, 3);
            print_values(tick, "q", q, PRM_N_Q);
            print_values(tick, "J0", J0, 3 * PRM_N_Q);
            print_values(tick, "M", M, 9);
            print_values(tick, "Y", Y, 3 * PRM_N_THETA);
        }
    }
    return 0;
}
