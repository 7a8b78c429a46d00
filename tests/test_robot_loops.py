"""Every example robot (examples/robots/) generated from its description, compiled, and run in
closed loop: its scenario with all three controllers, the C loop against the numpy loop of
tests/reference/numpy_loop.py (written from the equations, n coordinates) over 0.2 s.

Each robot's model is generated and compiled once per session (the 6-UPS's kernels take the
longest); the 2RPU-2SPR is the built-in model, its Functions those of its description.
"""

from pathlib import Path

import numpy as np
import pytest
from example_robots import CONFIGS, LOOP_ROBOTS, robot
from reference.numpy_loop import closed_loop

from prm_sync import ModelError, build_ffi, simulate
from prm_sync.codegen import description, pipeline
from prm_sync.config import VARIANTS
from prm_sync.errors import Status

#: Periods of the C loop against the numpy loop (the scenarios' period is 1e-4 s): 0.2 s with one
#: controller per robot, in turn (`loop_steps`), 0.05 s with the other two. A wrong formula
#: shows at the first periods; the long run is for drift of the adaptation, and each robot
#: and each controller still has one. The numpy loop is the cost (it was 8 % of the suite's
#: time with 0.2 s everywhere).
LOOP_STEPS = 2000
SHORT_STEPS = 500


def loop_steps(name: str, variant: str) -> int:
    """LOOP_STEPS for one controller of each robot (the robots' order picks which), else
    SHORT_STEPS."""
    long_variant = VARIANTS[LOOP_ROBOTS.index(name) % len(VARIANTS)]
    return LOOP_STEPS if variant == long_variant else SHORT_STEPS
#: Relative bounds of the C loop against the numpy loop (X, Xdot, u), 1e-9 unless given:
#: the rotary examples' within ~100x of what they achieve, the worst of the three
#: controllers (measured: five-bar u 1.5e-15, Delta 3.3e-15, 6-RUS 1.6e-15 of their peaks,
#: X and Xdot below 1e-16; the 4-RRR's AS-SMC u 6.7e-12, Xdot 1.4e-13: its four actuators'
#: minimum-norm forces round differently)
LOOP_BOUND = {"fivebar": 1e-13, "delta": 1e-12, "6rus": 1e-12, "4rrr": 1e-9}


@pytest.fixture(scope="module", params=list(LOOP_ROBOTS))
def example(request):
    return (request.param, *robot(request.param))


def test_the_model_has_the_description_sizes_and_names(example):
    name, cfg, model, sym = example
    desc = description.for_config(cfg)
    assert (model.n_x, model.n_q, model.n_theta) == (desc.n_x, desc.n_q, len(desc.theta_names))
    assert model.theta_kinds == desc.theta_kinds
    assert model.theta_blocks == tuple(desc.parameter_blocks())
    assert model.task_coordinates == desc.coordinate_names
    assert model.body_names == tuple(b.name for b in desc.bodies())
    np.testing.assert_array_equal(model.theta, desc.theta())
    assert model.lib.PRM_N_X == desc.n_x and model.lib.PRM_N_Q == desc.n_q
    # The compiled kernels are the description's Functions (C against CasADi).
    rng = np.random.default_rng(3)
    for x in pipeline.workspace_states(desc, 5, 4):
        f = rng.normal(size=desc.n_x)
        tau, cond = sym["actuator_forces"](x, f)
        np.testing.assert_allclose(model.actuator_forces(x, f), np.ravel(tau), rtol=1e-12,
                                   atol=1e-9)
        np.testing.assert_allclose(model.mass_matrix(x), np.array(sym["mass_matrix"](
            x, model.theta)), rtol=1e-12, atol=1e-12)


def test_forward_kinematics_recovers_workspace_poses(example):
    name, cfg, model, sym = example
    desc = description.for_config(cfg)
    X = pipeline.workspace_states(desc, 20, 11)
    q, _ = model.inverse_kinematics(X)
    home = np.tile(desc.home(), (len(X), 1))
    np.testing.assert_allclose(model.forward_kinematics(q, home), X, rtol=0, atol=1e-9)


def test_the_workspace_is_the_description_box(example):
    name, cfg, model, sym = example
    desc = description.for_config(cfg)
    if cfg.description is None:  # the built-in robot keeps alpha_max (docs/model.md)
        assert model.workspace is None and model.has_alpha_max
        return
    lo, hi = model.workspace
    np.testing.assert_array_equal(lo, [c.lower for c in desc.coordinates])
    np.testing.assert_array_equal(hi, [c.upper for c in desc.coordinates])
    X = np.array(desc.home())
    X[0] = desc.coordinates[0].upper + 1e-3
    with pytest.raises(ModelError, match=rf"{desc.coordinates[0].name} = .* not in") as err:
        model.mass_matrix(X)
    assert err.value.status == Status.ERR_WORKSPACE
    with pytest.raises(ModelError, match="no sensor map") as err:
        model.pose_from_rotation(np.eye(3), 0.6)
    assert err.value.status == Status.ERR_UNSUPPORTED
    out = np.empty(model.n_x)
    ffi = model.ffi
    assert model.lib.prm_pose_from_rotation(
        model.c_model, ffi.from_buffer("double[]", np.eye(3).ravel().copy()), 0.6,
        ffi.from_buffer("double[]", out)) == model.lib.PRM_ERR_UNSUPPORTED


@pytest.mark.parametrize("variant", VARIANTS)
def test_the_c_loop_equals_the_numpy_loop(example, variant):
    """The scenario with each controller (0.2 s or 0.05 s, `loop_steps`): the C loop
    (prm_simulate) against the numpy loop over the CasADi Functions of the same description."""
    name, cfg, model, sym = example
    steps = loop_steps(name, variant)
    r = simulate(model, variant=variant, duration=steps * cfg.simulation.period)
    assert r.ok, (name, variant, r.reason)
    ref = closed_loop(sym.functions, cfg, steps, variant=variant, theta=model.theta)
    bound = LOOP_BOUND.get(name, 1e-9)
    scale = max(1.0, float(np.abs(ref.X).max()))
    assert np.abs(r.stop_X - ref.X).max() <= bound * scale, (name, variant)
    assert np.abs(r.stop_Xdot - ref.Xdot).max() <= bound * max(1.0, np.abs(ref.Xdot).max())
    # The logged controls (one sample per ms) are the numpy loop's of the same periods.
    every = r.settings["log_every"]
    u_ref = ref.log_u[::every][: len(r.series["u"])]
    assert np.abs(r.series["u"] - u_ref).max() <= bound * max(1.0, np.abs(u_ref).max())
    print(name, variant, np.abs(r.stop_X - ref.X).max())


@pytest.mark.parametrize("name", [n for n, c in CONFIGS.items()
                                  if c is not None and n in LOOP_ROBOTS])
def test_the_scenario_runs_with_every_controller(name):
    """The whole scenario (its configured duration) with each controller, inside the
    workspace and the force limit, tracking to within the initial offset (the 2RPU-2SPR's,
    the paper's scenario, is tested by tests/test_claims.py and tests/test_controller.py)."""
    cfg, model, sym = robot(name)
    for variant in VARIANTS:
        r = simulate(model, variant=variant, log_every=100)
        assert r.ok, (name, variant, r.reason)
        last = r.series["t"] >= r.series["t"][-1] - 1.0
        err = np.abs(r.tracking_error[last]).max(axis=0)
        assert np.all(err < np.abs(cfg.simulation.initial_offset) + 1e-3), (variant, err)
        print(name, variant, "max |e| over the last second", err)


#: A generic driver: the robot's scenario-like closed loop through the C API alone, with
#: every size from prm_config.h (no 3 or 4), as a firmware would run it.
DRIVER = r"""
#include "prm_control.h"
#include <stdio.h>

int main(void)
{
    prm_model model = prm_model_default();
    prm_controller_params p;
    prm_controller_state st;
    prm_trajectory traj;
    prm_sim_settings set;
    prm_sim_result res;
    prm_real X0[PRM_N_X], Xdot0[PRM_N_X], th0[PRM_N_THETA], tau[PRM_N_Q];
    const prm_real home[PRM_N_X] = HOME;
    int i, status;
    for (i = 0; i < PRM_N_X; ++i) {
        p.P[i] = PRM_LIT(0.3); p.Q[i] = PRM_LIT(0.5); p.K[i] = PRM_LIT(60.0);
        p.Lambda[i] = PRM_LIT(50.0);
        traj.offset[i] = home[i]; traj.n_terms[i] = 1; traj.s[i][0] = PRM_LIT(0.01);
        traj.c[i][0] = PRM_LIT(0.0); traj.w[i][0] = PRM_LIT(1.5);
        X0[i] = home[i]; Xdot0[i] = PRM_LIT(0.0);
        set.sensor_noise_X[i] = PRM_LIT(1e-6); set.sensor_noise_Xdot[i] = PRM_LIT(1e-5);
    }
    p.rho = 10; p.delta = PRM_LIT(0.5); p.s_min = PRM_LIT(1e-9); p.dt = PRM_LIT(1e-4);
    p.variant = PRM_HIGH_FREQUENCY; p.epsddot = PRM_EPSDDOT_BACKWARD;
    p.parameters = PRM_PARAMS_STANDARD; p.sigma = 0; p.smc_norm = PRM_SMC_NORM_EUCLIDEAN;
    p.distribution = PRM_DISTRIBUTION_PSEUDO_INVERSE;  /* p.dist is not read then */
    for (i = 0; i < PRM_N_THETA; ++i) {
        p.Gamma[i] = i % 4 == 0 ? PRM_LIT(2.0) : PRM_LIT(0.002);
        th0[i] = PRM_LIT(0.7) * model.theta[i];
    }
    set.n_steps = 500; set.noise = 5; set.seed = 1;
    for (i = 0; i < PRM_N_Q; ++i) set.force_max[i] = PRM_LIT(1e5);
    set.log_every = 1; set.interrupt = NULL; set.disturbance_space = PRM_DISTURBANCE_JOINT;
    set.disturbance_hold = 0; set.disturbance = NULL; set.disturbance_rows = 0;
    if (prm_controller_init(&p, th0, &st) != PRM_OK) return 2;
    status = prm_simulate(&model, &p, &st, &traj, &set, X0, Xdot0, NULL, &res);
    if (status != PRM_OK) return 3;
    if (prm_controller_step(&model, &p, &st, res.X, res.Xdot, home, Xdot0, Xdot0, tau, NULL)
        != PRM_OK) return 4;
    {   /* 6 runs of different lengths and seeds in lockstep, each against its own run */
        enum { RUNS = 6 };
        prm_controller_state s_many[RUNS], s_one;
        prm_sim_settings set_i[RUNS];
        prm_sim_result r_many[RUNS], r_one;
        prm_sim_run runs[RUNS];
        int k;
        for (k = 0; k < RUNS; ++k) {
            set_i[k] = set;
            set_i[k].n_steps = 50 * (k + 1);
            set_i[k].seed = (unsigned long long)k + 7;
            if (prm_controller_init(&p, th0, &s_many[k]) != PRM_OK) return 5;
            runs[k].model = &model; runs[k].params = &p; runs[k].state = &s_many[k];
            runs[k].traj = &traj; runs[k].settings = &set_i[k]; runs[k].X0 = X0;
            runs[k].Xdot0 = Xdot0; runs[k].log = NULL; runs[k].result = &r_many[k];
        }
        if (prm_simulate_many(runs, RUNS) != PRM_OK) return 6;
        for (k = 0; k < RUNS; ++k) {
            if (prm_controller_init(&p, th0, &s_one) != PRM_OK) return 7;
            prm_simulate(&model, &p, &s_one, &traj, &set_i[k], X0, Xdot0, NULL, &r_one);
            if (r_one.status != PRM_OK || r_many[k].status != PRM_OK ||
                r_one.step != r_many[k].step) return 8;
            for (i = 0; i < PRM_N_X; ++i) {
                if (r_one.X[i] != r_many[k].X[i] || r_one.Xdot[i] != r_many[k].Xdot[i]) return 9;
            }
            for (i = 0; i < PRM_N_THETA; ++i) {
                if (s_one.theta_hat[i] != s_many[k].theta_hat[i]) return 10;
            }
        }
    }
    printf("%ld %g\n", res.step, (double)res.X[0]);
    return 0;
}
"""


def test_a_description_robot_is_strict_c_and_sanitizer_clean(tmp_path):
    """The 3-RPS's emitted and hand-written C compile warning-free under the strict flags,
    and a closed loop through the C API alone (every size from prm_config.h; joint-space
    disturbance and sensor noise, so that the m- and 2n-sized draws run) is clean under
    AddressSanitizer and UBSan."""
    from test_sanitizers import (
        ENV,
        GCC,
        REPORT,
        SANITIZE,
        STRICT,
        compile_sanitized,
        sanitizers_missing,
    )

    why = sanitizers_missing(tmp_path)
    if why:
        pytest.fail(why)  # gcc with the sanitizers is part of the test environment
    cfg, model, _ = robot("3rps")
    gen = Path(model.library.origin)
    home = ", ".join(repr(v) for v in model.library.meta.HOME)
    main = tmp_path / "driver.c"
    main.write_text(DRIVER.replace("HOME", "{" + home + "}"))
    includes = [f"-I{gen}", f"-I{build_ffi.C_DIR}"]
    objects = compile_sanitized(build_ffi.c_sources(gen), includes, tmp_path)
    exe = tmp_path / "driver"
    import subprocess

    res = subprocess.run([GCC, *STRICT, *SANITIZE, *includes, str(main), *map(str, objects),
                          "-o", str(exe), "-lm"], capture_output=True, text=True)
    assert res.returncode == 0 and not res.stderr.strip(), res.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, env=ENV, timeout=120)
    assert not REPORT.search(run.stderr), run.stderr
    assert run.returncode == 0, (run.returncode, run.stderr)
    assert run.stdout.split()[0] == "500"


# The export kit of each description robot (3-RPS, 6-UPS): tests/test_limits_robots.py.
