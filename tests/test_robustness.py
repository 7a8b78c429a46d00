"""Bad input, singular poses and faults: documented errors, never a crash, a silent NaN or a hang.

1. Property tests (hypothesis) over the reachable workspace: the runtime equals the CasADi
   reference; every pose outside it (|alpha| >= alpha_max, a limb outside the stroke) and
   every non-finite input gives the documented status and names the argument (and the row).
2. Extreme floats (NaN, +-Inf, subnormals, +-1e308) into every Model method: a finite result
   or a ModelError with one of the function's documented statuses, nothing else.
3. Singular and near-singular poses: the base plane z = 0 (J0 loses rank), limbs of zero
   length, and, since no pose inside the stroke comes near cond_max = 1e8 (the largest
   condition estimate of J0^T J0 there is about 4.2e3), a test model with cond_max = 1e3;
   M that is not positive definite, or overflows.
4. Forward kinematics from far starts converges to a pose with q(X) = q or says it did not.
5. Simulations driven out of the workspace, into saturation and into divergence stop with
   the documented reason and keep their data; the command line exits 1 and prints it.
6. Settings and result files: bad values name the setting (or the file and the entry).
7. The C API directly: NULL pointers, unusable limits, the controller state on failure.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from prm_sync import Model, ModelError, SimulationResult, config, simulate
from prm_sync.library import builtin
from prm_sync.simulation import Controller

ffi, lib = builtin().ffi, builtin().lib

ROOT = Path(__file__).resolve().parent.parent

PROPERTY = settings(max_examples=300, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
FUZZ = settings(max_examples=500, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])

# Statuses (prm.h)
OK, NULL, NONFINITE, SINGULAR_ALPHA, ILL, NO_CONVERGENCE, STROKE, DOMAIN, NONFINITE_OUT, SAT = \
    range(10)

# Norm-wise relative agreement with the CasADi reference, as in tests/test_model.py: bit for
# bit except the forward dynamics (Cholesky against CasADi's adjugate), worst 5.0e-16 over the
# 300 examples below (2026-12-15).
RTOL = 1e-14


@pytest.fixture(scope="module")
def model(cfg):
    return Model(cfg)


class Reference(dict):
    """The CasADi Functions (with a short repr: hypothesis prints its arguments)."""

    def __repr__(self) -> str:
        return "<CasADi reference>"


@pytest.fixture(scope="module")
def ref(sym):
    return Reference(sym.functions)


def config_with(cfg_source: Path | None = None, **limits) -> config.RobotConfig:
    raw = config.load_dict(cfg_source)
    raw["limits"].update(limits)
    return config.from_dict(raw, "<test>")


@pytest.fixture(scope="module")
def wide_model():
    """The stroke opened to [0.01, 10] m: the base plane z = 0 comes within reach."""
    return Model(config_with(stroke=[0.01, 10.0]))


def rel_err(got, want) -> float:
    got, want = np.asarray(got, float), np.asarray(want, float)
    return float(np.abs(got - want).max() / max(1.0, np.abs(want).max()))


def dm(f: ca.Function, *args) -> list[np.ndarray]:
    out = f(*args)
    out = out if isinstance(out, (list, tuple)) else [out]
    return [np.array(o.full()) for o in out]


def rotation(alpha: float, beta: float) -> np.ndarray:
    ca_, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    Rx = np.array([[1, 0, 0], [0, ca_, -sa], [0, sa, ca_]])
    Ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    return Rx @ Ry


def in_workspace(model: Model, X) -> bool:
    try:
        model.inverse_kinematics(np.asarray(X, float))
    except ModelError:
        return False
    return True


# -- strategies ------------------------------------------------------------------------------

def reals(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


vec3 = st.tuples(reals(-3, 3), reals(-3, 3), reals(-3, 3)).map(np.array)
# The reachable workspace: the box of the robot's motion, filtered by the stroke.
workspace_pose = st.tuples(reals(0.5, 1.05), reals(-0.6, 0.6), reals(-0.9, 0.9)).map(np.array)
extreme = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True)
extreme3 = st.tuples(extreme, extreme, extreme).map(lambda t: np.array(t, dtype=float))


# -- 1. the runtime equals the reference over the workspace -----------------------------------

@PROPERTY
@given(X=workspace_pose, Xdot=vec3, Xr=vec3, Xrr=vec3, F=vec3.map(lambda v: 100 * v),
       scale=reals(0.5, 1.5), wrench=st.tuples(*[reals(-50, 50)] * 6).map(np.array),
       dX0=st.tuples(*[reals(-0.05, 0.05)] * 3).map(np.array))
def test_runtime_equals_casadi_over_the_workspace(model, ref, X, Xdot, Xr, Xrr, F, scale,
                                                  wrench, dX0):
    sym = ref
    assume(in_workspace(model, X))
    theta = model.theta * scale
    q, s = model.inverse_kinematics(X)
    want_q, want_s = dm(sym["inverse_kinematics"], X)
    assert rel_err(q, want_q.ravel()) <= RTOL and rel_err(s, want_s) <= RTOL
    checks = {
        "jacobian": (model.jacobian(X), (X,)),
        "jacobian_dot_times_xdot": (model.jacobian_dot_times_xdot(X, Xdot), (X, Xdot)),
        "mass_matrix": (model.mass_matrix(X, theta), (X, theta)),
        "coriolis": (model.coriolis(X, Xdot, theta), (X, Xdot, theta)),
        "gravity": (model.gravity(X, theta, wrench), (X, theta, wrench)),
        "bias": (model.bias(X, Xdot, theta, wrench), (X, Xdot, theta, wrench)),
        "forward_dynamics": (model.forward_dynamics(X, Xdot, F, theta, wrench),
                             (X, Xdot, F, theta, wrench)),
        "regressor": (model.regressor(X, Xdot, Xr, Xrr), (X, Xdot, Xr, Xrr)),
    }
    for name, (got, args) in checks.items():
        (want,) = dm(sym[name], *args)
        assert rel_err(got, want.reshape(np.shape(got))) <= RTOL, name
    tau, cond = model.actuator_forces(X, F, return_cond=True)
    want_tau, want_cond = dm(sym["actuator_forces"], X, F)
    assert rel_err(tau, want_tau.ravel()) <= RTOL
    assert cond == pytest.approx(want_cond.item(), rel=1e-14, abs=0)  # bit for bit here
    R = rotation(X[1], X[2])
    assert rel_err(model.pose_from_rotation(R, X[0]), X) <= 1e-15  # achieved 5.6e-17
    assert rel_err(model.forward_kinematics(q, X + dX0), X) <= 2e-14  # achieved 6.7e-16


# -- 1b. outside the workspace and non-finite input: the documented error --------------------

POSE_CALLS = {  # name -> call with the pose X (and fixed finite other arguments)
    "inverse_kinematics": lambda m, X: m.inverse_kinematics(X),
    "jacobian": lambda m, X: m.jacobian(X),
    "jacobian_dot_times_xdot": lambda m, X: m.jacobian_dot_times_xdot(X, [0.1, 0.2, 0.3]),
    "mass_matrix": lambda m, X: m.mass_matrix(X),
    "coriolis": lambda m, X: m.coriolis(X, [0.1, 0.2, 0.3]),
    "gravity": lambda m, X: m.gravity(X),
    "bias": lambda m, X: m.bias(X, [0.1, 0.2, 0.3]),
    "forward_dynamics": lambda m, X: m.forward_dynamics(X, [0.1, 0.2, 0.3], [1.0, 2.0, 3.0]),
    "regressor": lambda m, X: m.regressor(X, [0.1, 0.2, 0.3], [0.1, 0.2, 0.3], [1, 2, 3]),
    "actuator_forces": lambda m, X: m.actuator_forces(X, [1.0, 2.0, 3.0]),
}


@PROPERTY
@given(X=st.tuples(reals(0.5, 1.0), reals(0, 1e6), reals(-3, 3)).map(np.array),
       sign=st.sampled_from([-1.0, 1.0]))
def test_alpha_at_or_beyond_alpha_max_is_singular_alpha(model, cfg, X, sign):
    X = X.copy()
    X[1] = sign * (cfg.limits.alpha_max + X[1])
    for name, call in POSE_CALLS.items():
        with pytest.raises(ModelError) as err:
            call(model, X)
        assert err.value.status == SINGULAR_ALPHA, name
        assert "alpha_max" in str(err.value) and "X" in str(err.value), name
    q = model.inverse_kinematics([0.75, 0.0, 0.0])[0]
    with pytest.raises(ModelError, match="X0") as err:
        model.forward_kinematics(q, X)
    assert err.value.status == SINGULAR_ALPHA


@PROPERTY
@given(X=st.tuples(reals(-2.0, 3.0), reals(-1.3, 1.3), reals(-3.2, 3.2)).map(np.array))
def test_limbs_outside_the_stroke_are_stroke_errors(model, cfg, X):
    lo, hi = cfg.limits.stroke
    q_true = np.array(dm(build_ik(), X)[0]).ravel()
    outside = not np.all((q_true >= lo) & (q_true <= hi))
    if not outside:
        # bit for bit (the same kernel); the default atol = 1e-8 of np.allclose would hide a
        # difference of 10 um
        np.testing.assert_allclose(model.inverse_kinematics(X)[0], q_true, rtol=1e-14, atol=0)
        return
    with pytest.raises(ModelError) as err:
        model.inverse_kinematics(X)
    assert err.value.status == STROKE
    msg = str(err.value)
    assert "stroke" in msg and "d_" in msg and "X = " in msg
    bad = [i for i, d in enumerate(q_true) if not lo <= d <= hi]
    assert all(f"d_{i + 1} = " in msg for i in bad), msg
    # forward kinematics refuses those limb lengths, the controller that pose
    with pytest.raises(ModelError) as err:
        model.forward_kinematics(q_true, [0.75, 0.0, 0.0])
    assert err.value.status == STROKE and "q = " in str(err.value)
    with pytest.raises(ModelError) as err:
        Controller(model, "smc").step(X, np.zeros(3), [0.75, 0, 0], np.zeros(3), np.zeros(3))
    assert err.value.status == STROKE and "stroke" in str(err.value)


_IK = {}


def build_ik():
    if "f" not in _IK:
        from reference.handwritten_model import build_model

        _IK["f"] = build_model(config.load())["inverse_kinematics"]
    return _IK["f"]


ARGS = {  # name -> (call(model, **args), argument names, shapes)
    "jacobian_dot_times_xdot": (lambda m, a: m.jacobian_dot_times_xdot(a["X"], a["Xdot"]),
                                ("X", "Xdot")),
    "coriolis": (lambda m, a: m.coriolis(a["X"], a["Xdot"], a["theta"]), ("X", "Xdot", "theta")),
    "gravity": (lambda m, a: m.gravity(a["X"], a["theta"], a["wrench"]),
                ("X", "theta", "wrench")),
    "forward_dynamics": (lambda m, a: m.forward_dynamics(a["X"], a["Xdot"], a["F_X"],
                                                         a["theta"], a["wrench"]),
                         ("X", "Xdot", "F_X", "theta", "wrench")),
    "regressor": (lambda m, a: m.regressor(a["X"], a["Xdot"], a["Xdot_r"], a["Xddot_r"]),
                  ("X", "Xdot", "Xdot_r", "Xddot_r")),
    "actuator_forces": (lambda m, a: m.actuator_forces(a["X"], a["F_X"]), ("X", "F_X")),
    "forward_kinematics": (lambda m, a: m.forward_kinematics(a["q"], a["X0"]), ("q", "X0")),
}
SIZES = {"X": 3, "Xdot": 3, "F_X": 3, "Xdot_r": 3, "Xddot_r": 3, "theta": 36, "wrench": 6,
         "q": 4, "X0": 3}
PER_ROW = {"X", "Xdot", "F_X", "Xdot_r", "Xddot_r", "q", "X0"}


@FUZZ
@given(fn=st.sampled_from(sorted(ARGS)), data=st.data(),
       bad=st.sampled_from([math.nan, math.inf, -math.inf]), batch=st.booleans())
def test_nonfinite_inputs_name_the_argument_and_the_row(model, fn, data, bad, batch):
    call, names = ARGS[fn]
    arg = data.draw(st.sampled_from(names))
    n, row = (6, data.draw(st.integers(0, 5))) if batch and arg in PER_ROW else (1, None)
    X = np.tile([0.75, 0.05, -0.05], (n, 1))
    values = {"X": X, "Xdot": np.full((n, 3), 0.1), "F_X": np.full((n, 3), 10.0),
              "Xdot_r": np.full((n, 3), 0.2), "Xddot_r": np.full((n, 3), 0.3),
              "theta": model.theta.copy(), "wrench": np.zeros(6),
              "q": np.tile(model.inverse_kinematics(X[0])[0], (n, 1)), "X0": X + 0.01}
    if n == 1:
        values = {k: v[0] if k in PER_ROW else v for k, v in values.items()}
    pos = data.draw(st.integers(0, SIZES[arg] - 1))
    target = values[arg]
    if target.ndim == 2:
        target[row, pos] = bad
    else:
        target[pos] = bad
    with pytest.raises(ModelError) as err:
        call(model, values)
    msg = str(err.value)
    assert err.value.status == NONFINITE, msg
    assert f"{arg} = " in msg and "not finite" in msg, msg
    if row is not None:
        assert err.value.row == row and f"row {row}" in msg, msg


# -- 2. extreme floats: a finite result or a documented error --------------------------------

DOCUMENTED = {  # per Model method: the statuses it may raise for finite or non-finite input
    "inverse_kinematics": {NONFINITE, SINGULAR_ALPHA, STROKE, NONFINITE_OUT, DOMAIN},
    "jacobian": {NONFINITE, SINGULAR_ALPHA, NONFINITE_OUT, DOMAIN},
    "jacobian_dot_times_xdot": {NONFINITE, SINGULAR_ALPHA, NONFINITE_OUT, DOMAIN},
    "mass_matrix": {NONFINITE, SINGULAR_ALPHA, NONFINITE_OUT, DOMAIN},
    "coriolis": {NONFINITE, SINGULAR_ALPHA, NONFINITE_OUT, DOMAIN},
    "gravity": {NONFINITE, SINGULAR_ALPHA, NONFINITE_OUT, DOMAIN},
    "bias": {NONFINITE, SINGULAR_ALPHA, NONFINITE_OUT, DOMAIN},
    "forward_dynamics": {NONFINITE, SINGULAR_ALPHA, NONFINITE_OUT, DOMAIN, ILL},
    "regressor": {NONFINITE, SINGULAR_ALPHA, NONFINITE_OUT, DOMAIN},
    "actuator_forces": {NONFINITE, SINGULAR_ALPHA, NONFINITE_OUT, DOMAIN, ILL},
    "pose_from_rotation": {NONFINITE, SINGULAR_ALPHA, NONFINITE_OUT, DOMAIN},
    "forward_kinematics": {NONFINITE, SINGULAR_ALPHA, STROKE, NO_CONVERGENCE, ILL},
}


@FUZZ
@given(X=extreme3, V=extreme3, F=extreme3, R=st.tuples(*[extreme] * 9).map(np.array),
       z=extreme, q=st.tuples(*[extreme] * 4).map(np.array), theta_scale=extreme,
       batch=st.booleans())
def test_extreme_floats_give_a_finite_result_or_a_documented_error(model, X, V, F, R, z, q,
                                                                   theta_scale, batch):
    with np.errstate(over="ignore", invalid="ignore"):
        theta = model.theta * theta_scale if math.isfinite(theta_scale) else None
    calls = {
        "inverse_kinematics": lambda: model.inverse_kinematics(X),
        "jacobian": lambda: model.jacobian(X),
        "jacobian_dot_times_xdot": lambda: model.jacobian_dot_times_xdot(X, V),
        "mass_matrix": lambda: model.mass_matrix(X, theta),
        "coriolis": lambda: model.coriolis(X, V, theta),
        "gravity": lambda: model.gravity(X, theta, np.concatenate([F, V])),
        "bias": lambda: model.bias(X, V, theta),
        "forward_dynamics": lambda: model.forward_dynamics(X, V, F, theta),
        "regressor": lambda: model.regressor(X, V, F, V),
        "actuator_forces": lambda: model.actuator_forces(X, F),
        "pose_from_rotation": lambda: model.pose_from_rotation(R.reshape(3, 3), z),
        "forward_kinematics": lambda: model.forward_kinematics(q, X),
    }
    if batch:  # the same values as row 2 of a batch of valid rows
        good = np.array([0.75, 0.05, -0.05])
        Xb, Vb, Fb = (np.vstack([good, good, a, good]) for a in (X, V, F))
        calls["jacobian"] = lambda: model.jacobian(Xb)
        calls["coriolis"] = lambda: model.coriolis(Xb, Vb)
        calls["forward_dynamics"] = lambda: model.forward_dynamics(Xb, Vb, Fb)
    for name, call in calls.items():
        try:
            out = call()
        except ModelError as exc:
            assert exc.status in DOCUMENTED[name], (name, exc.status, str(exc))
            if batch and name in ("jacobian", "coriolis", "forward_dynamics"):
                assert exc.row == 2, (name, str(exc))
            continue
        for o in out if isinstance(out, tuple) else (out,):
            assert np.all(np.isfinite(o)), (name, X, V, F)


STEP_ARGS = ("X", "Xdot", "X_d", "Xdot_d", "Xddot_d")
STEP_ERRORS = {NONFINITE, SINGULAR_ALPHA, STROKE, ILL, NONFINITE_OUT, DOMAIN}


def test_controller_step_with_extreme_floats(model, ref, cfg):
    """Each argument of a step is a moderate value (a pose of the reachable box, X_d near X,
    velocities and accelerations of order 1) or an extreme float (NaN, +-Inf, subnormals,
    +-1e308). A failed step raises a documented status and leaves the state alone; a
    successful one is finite, and with all arguments moderate it equals one period of the
    independent numpy control law (tests/reference/numpy_loop.py over the CasADi Functions).
    Both paths are reached: asserted on the counts of each outcome."""
    from reference.numpy_loop import ControllerState, Gains, control_law

    gains = Gains.of(cfg, "high_frequency")
    outcomes: dict[str, int] = {}

    @FUZZ
    @given(extreme_args=st.sets(st.sampled_from(STEP_ARGS)), data=st.data())
    def step(extreme_args, data):
        def draw(name, moderate):
            return data.draw(extreme3 if name in extreme_args else moderate, label=name)

        X = draw("X", workspace_pose)
        X_d = draw("X_d", st.tuples(*[reals(-0.01, 0.01)] * 3).map(lambda d: X + np.array(d)))
        Xdot, Xdot_d, Xddot_d = (draw(n, vec3) for n in ("Xdot", "Xdot_d", "Xddot_d"))
        c = Controller(model, "high_frequency")
        before = c.theta_hat
        try:
            tau = c.step(X, Xdot, X_d, Xdot_d, Xddot_d)
        except ModelError as exc:
            assert exc.status in STEP_ERRORS, (exc.status, str(exc))
            assert np.array_equal(c.theta_hat, before)  # a failed step leaves the state alone
            outcomes[exc.status_name] = outcomes.get(exc.status_name, 0) + 1
            return
        assert np.all(np.isfinite(tau)) and np.all(np.isfinite(c.theta_hat))
        outcomes["ok"] = outcomes.get("ok", 0) + 1
        if not extreme_args:
            want, _, _, nxt = control_law(ref, gains, ControllerState(before, np.zeros(3), None),
                                          X, Xdot, X_d, Xdot_d, Xddot_d)
            assert rel_err(tau, want) <= 1e-14, (tau, want)  # achieved 4.1e-16
            assert rel_err(c.theta_hat, nxt.theta_hat) <= 5e-15  # achieved 1.9e-16
            outcomes["checked"] = outcomes.get("checked", 0) + 1

    step()
    print("controller step outcomes over", FUZZ.max_examples, "examples:", outcomes)
    failed = sum(v for k, v in outcomes.items() if k not in ("ok", "checked"))
    assert outcomes.get("checked", 0) >= 50 and outcomes["ok"] >= 100 and failed >= 100, outcomes


# -- 3. singular and near-singular poses ---------------------------------------------------

# Inside the stroke the largest Frobenius condition estimate of J0^T J0 found (sampling and
# local search) is about 4.2e3 at [0.370, 1.089, 1.438]; at the home pose it is 53. The default
# cond_max = 1e8 is therefore never reached in the workspace: a test model lowers it to 1e3.
NEAR_SINGULAR = np.array([0.42491338, 1.01852427, 1.31880109])  # cond ~ 2.9e3, in the stroke


def test_no_pose_in_the_stroke_is_near_singular_for_the_default_cond_max(model, cfg):
    rng = np.random.default_rng(5)
    X = np.column_stack([rng.uniform(0.3, 1.1, 4000), rng.uniform(-1.39, 1.39, 4000),
                         rng.uniform(-np.pi, np.pi, 4000)])
    conds = [model.actuator_forces(x, np.zeros(3), return_cond=True)[1] for x in X
             if in_workspace(model, x)]
    assert len(conds) > 300 and max(conds) < 1e4 < cfg.limits.cond_max


def test_near_singular_pose_with_a_lower_cond_max(model):
    strict = Model(config_with(cond_max=1e3))
    assert in_workspace(strict, NEAR_SINGULAR)
    tau, cond = model.actuator_forces(NEAR_SINGULAR, [0, 0, 100.0], return_cond=True)
    assert 2e3 < cond < 4e3 and np.all(np.isfinite(tau))  # fine for the default model
    with pytest.raises(ModelError, match=r"cond\(J0\^T J0\) = 2\d{3} > cond_max = 1000") as err:
        strict.actuator_forces(NEAR_SINGULAR, [0, 0, 100.0])
    assert err.value.status == ILL
    with pytest.raises(ModelError, match="cond") as err:
        Controller(strict, "smc").step(NEAR_SINGULAR, np.zeros(3), NEAR_SINGULAR, np.zeros(3),
                                       np.zeros(3))
    assert err.value.status == ILL
    q = strict.inverse_kinematics(NEAR_SINGULAR)[0]
    with pytest.raises(ModelError, match="not locally unique") as err:
        strict.forward_kinematics(q, NEAR_SINGULAR + 0.01)
    assert err.value.status == ILL
    # a simulation that starts there stops in its first period, saying so
    r = simulate(strict, X0=NEAR_SINGULAR, trajectory=dict(offset=NEAR_SINGULAR.tolist()),
                 duration=0.01)
    assert r.status == ILL and r.stop_step == 0 and "cond(J0^T J0)" in r.reason


def test_the_base_plane_is_singular(model, wide_model):
    X = np.array([0.0, 0.0, 0.0])
    with pytest.raises(ModelError) as err:  # the default stroke excludes it
        model.inverse_kinematics(X)
    assert err.value.status == STROKE
    assert np.all(np.isfinite(wide_model.inverse_kinematics(X)[0]))
    J0 = wide_model.jacobian(X)  # J0 itself is fine: its z column is zero
    np.testing.assert_allclose(J0[:, 0], 0.0, atol=1e-15)
    with pytest.raises(ModelError, match=r"cond\(J0\^T J0\) = (nan|inf)") as err:
        wide_model.actuator_forces(X, [0, 0, 100.0])
    assert err.value.status == ILL
    # Approaching it level (alpha = beta = 0), J0 = z K shrinks uniformly: its condition
    # number stays that of the home pose (53) while the forces grow like 1/z. Only the
    # singular pose itself is ill-conditioned; the stroke keeps the others out of reach.
    for z in (0.1, 1e-3, 1e-6):
        tau, cond = wide_model.actuator_forces([z, 0, 0], [0, 0, 100.0], return_cond=True)
        assert cond == pytest.approx(53.0495, rel=1e-4)
    tau_small = wide_model.actuator_forces([1e-6, 0, 0], [0, 0, 100.0])
    tau_big = wide_model.actuator_forces([1e-3, 0, 0], [0, 0, 100.0])
    assert np.abs(tau_small).max() == pytest.approx(1e3 * np.abs(tau_big).max(), rel=1e-3)
    # tilted, the base plane is not singular: the platform is then out of the base plane
    assert wide_model.actuator_forces([0.0, 0.3, 0.2], [0, 0, 100.0], return_cond=True)[1] < 100
    # the dynamics need M, not J0: M stays positive definite there
    assert np.all(np.isfinite(wide_model.forward_dynamics(X, np.zeros(3), [0, 0, 100.0])))


def test_a_limb_of_zero_length_is_a_domain_error(model, cfg):
    """Below the base limb 2's platform joint can meet its base joint: d_2 = 0, s_2 undefined."""
    g = cfg.geometry
    a0 = math.acos(g.r_a / g.r_b)
    X = np.array([-g.r_a * math.sin(a0), a0, 0.0])
    for name in ("jacobian", "mass_matrix", "regressor", "forward_dynamics"):
        with pytest.raises(ModelError, match=r"a limb of zero length \(d_2 = ") as err:
            POSE_CALLS[name](model, X)
        assert err.value.status == DOMAIN, name
    X[0] += 1e-3  # a millimetre away the model is defined again
    assert np.all(np.isfinite(model.jacobian(X)))


def test_forward_dynamics_needs_a_positive_definite_mass_matrix(model):
    X, V, F = np.array([0.75, 0.1, -0.1]), np.array([0.3, -0.2, 0.1]), np.array([10, 200, -30.])
    with pytest.raises(ModelError, match="not positive definite: eigenvalues") as err:
        model.forward_dynamics(X, V, F, -model.theta)
    assert err.value.status == ILL
    with pytest.raises(ModelError) as err:
        model.forward_dynamics(X, V, F, np.zeros(36))
    assert err.value.status == ILL
    # M is still evaluated for any theta (it is linear in theta)
    np.testing.assert_allclose(model.mass_matrix(X, -model.theta), -model.mass_matrix(X))
    # Xddot is invariant when theta and F_X scale together: the solve neither overflows nor
    # underflows (an adjugate inverse would divide by an infinite determinant and return 0).
    ref = model.forward_dynamics(X, V, F)
    for s in (1e120, 1e250, 1e-290):
        assert rel_err(model.forward_dynamics(X, V, F * s, model.theta * s), ref) < 1e-12, s


def test_alpha_just_below_alpha_max_and_huge_values(model, cfg):
    below = np.nextafter(cfg.limits.alpha_max, 0)
    X = np.array([0.75, below, 0.0])
    assert np.all(np.isfinite(model.mass_matrix(X)))
    for z in (1e200, 1e308, -1e308):  # limb lengths overflow: never silent zeros
        with pytest.raises(ModelError) as err:
            model.jacobian([z, 0.1, 0.1])
        assert err.value.status == NONFINITE_OUT, z
    with pytest.raises(ModelError, match="overflowed") as err:  # quadratic in Xdot
        model.bias([0.75, 0.1, 0.1], [1e200, 1e200, 1e200])
    assert err.value.status == NONFINITE_OUT
    assert np.all(np.isfinite(model.coriolis([0.75, 0.1, 0.1], [1e200] * 3)))  # linear
    for tiny in (5e-324, 1e-310, -0.0):
        assert np.all(np.isfinite(model.coriolis([0.75, tiny, tiny], [tiny, 1.0, tiny])))


# -- 4. forward kinematics from far starts ---------------------------------------------------

@PROPERTY
@given(X=workspace_pose, X0=st.tuples(reals(-3, 3), reals(-1.39, 1.39), reals(-20, 20)))
def test_forward_kinematics_from_far_starts_converges_or_says_so(model, cfg, X, X0):
    assume(in_workspace(model, X))
    q = model.inverse_kinematics(X)[0]
    try:
        Xs, iters, resid = model.forward_kinematics(q, np.array(X0), return_info=True)
    except ModelError as exc:  # only at an ill-conditioned solution
        assert exc.status == ILL
        return
    assert np.all(np.isfinite(Xs)) and 0 <= iters <= cfg.limits.fk_max_iterations
    if resid <= cfg.limits.fk_residual_max:  # converged: the pose is right
        np.testing.assert_allclose(model.inverse_kinematics(Xs)[0], q, rtol=0, atol=1e-6)
        assert Xs[0] >= 0 and abs(Xs[1]) < cfg.limits.alpha_max and abs(Xs[2]) <= math.pi
        model.forward_kinematics(q, np.array(X0))  # and the plain call succeeds
    else:  # not converged: reported, never a success
        with pytest.raises(ModelError, match="did not converge") as err:
            model.forward_kinematics(q, np.array(X0))
        assert err.value.status == NO_CONVERGENCE and "iterations, residual" in str(err.value)


def test_forward_kinematics_special_starts(model):
    X = np.array([0.75, 0.05, -0.05])
    q = model.inverse_kinematics(X)[0]
    # the mirror image below the base has the same limb lengths: folded back above it
    np.testing.assert_allclose(model.forward_kinematics(q, -X), X, atol=1e-12)
    np.testing.assert_allclose(model.forward_kinematics(q, X + [0, 0, 2 * np.pi]), X, atol=1e-12)
    # limb lengths no pose has: no convergence, with the best iterate and its residual
    bad = np.array([0.6, 0.6, 0.6, 1.05])
    Xs, iters, resid = model.forward_kinematics(bad, X, return_info=True)
    assert resid > 1e-3 and np.all(np.isfinite(Xs)) and iters >= 1
    with pytest.raises(ModelError, match=r"did not converge.*residual") as err:
        model.forward_kinematics(np.vstack([q, bad]), np.vstack([X, X]))
    assert err.value.row == 1


# -- 5. simulations that leave the workspace, saturate or diverge ------------------------------

def check_stopped(r, statuses: set[int], period: float = 1e-4):
    assert not r.ok and r.status in statuses, r.reason
    assert r.status_name in r.reason and "at t = " in r.reason
    assert r.stop_time == pytest.approx(r.stop_step * period)
    assert np.all(np.isfinite(r.stop_X)) and np.all(np.isfinite(r.stop_Xdot))
    n = r.t.size
    for name, series in r.series.items():
        assert series.shape[0] == n and np.all(np.isfinite(series)), name
    if n:
        assert r.t[-1] < r.stop_time + 1e-12


def test_huge_disturbance_leaves_the_workspace(model):
    r = simulate(model, noise=1e9, duration=0.05, log_every=1)
    check_stopped(r, {STROKE, SINGULAR_ALPHA})
    assert "outside the stroke" in r.reason or "alpha_max" in r.reason
    assert r.stop_step >= 1 and r.t.size == r.stop_step  # every period before it is logged


def test_large_disturbance_saturates(model, cfg):
    r = simulate(model, variant="smc", noise=5000.0, duration=0.2, log_every=1)
    check_stopped(r, {SAT})
    assert f"beyond force_max = {cfg.limits.force_max:g} N" in r.reason
    assert np.max(np.abs(r.stop_tau_a)) > cfg.limits.force_max
    assert np.max(np.abs(r.tau_a)) <= cfg.limits.force_max


def test_overflowing_disturbance_diverges_and_reports_the_last_finite_state(model):
    r = simulate(model, noise=1e300, duration=0.01)
    check_stopped(r, {NONFINITE_OUT})
    assert "diverged" in r.reason and r.stop_step == 0
    np.testing.assert_allclose(r.stop_X, [0.755, 0.02, -0.02])


def test_a_trajectory_that_leaves_the_workspace_stops_the_run(model):
    r = simulate(model, duration=2.0, trajectory=dict(amplitude=[0.5, 0.0, 0.0]))
    check_stopped(r, {DOMAIN})
    assert "the desired pose X_d(t)" in r.reason and r.stop_time > 0.3 and r.t.size > 300


def test_force_and_stroke_limits_are_settings(tmp_path, cfg):
    text = (ROOT / "robotconfig" / "robot.toml").read_text()
    assert "force_max = 1.0e5" in text and cfg.limits.force_max == 1e5
    path = tmp_path / "weak.toml"
    path.write_text(text.replace("force_max = 1.0e5", "force_max = 2.0e3")
                    .replace("stroke = [0.5, 1.1]", "stroke = [0.5, 0.8]"))
    weak = Model(path)
    assert weak.config.limits.force_max == 2e3
    r = simulate(weak, duration=0.5)
    check_stopped(r, {SAT})
    assert "beyond force_max = 2000 N" in r.reason
    # the keyword overrides; the desired trajectory (z_d up to 0.79 m) leaves the stroke
    r = simulate(weak, duration=3.0, force_max=math.inf)
    check_stopped(r, {DOMAIN})
    assert "limb lengths outside the stroke [0.5, 0.8] m: d_2 = 0.8" in r.reason
    # a fast start overshoots the stroke while the desired pose stays inside it
    r = simulate(weak, duration=0.5, force_max=math.inf, Xdot0=[3.0, 0.0, 0.0],
                 trajectory=dict(offset=[0.77, 0.0, 0.0], amplitude=[0.0, 0.0, 0.0]))
    check_stopped(r, {STROKE})
    assert "stroke [0.5, 0.8] m: d_2 = 0.80" in r.reason and r.stop_step > 5
    # a stop keeps its data through save and load
    r.save(tmp_path / "stopped.npz")
    back = SimulationResult.load(tmp_path / "stopped.npz")
    assert back.status == r.status and back.reason == r.reason and back.t.size == r.t.size
    np.testing.assert_array_equal(back.X, r.X)
    np.testing.assert_array_equal(back.stop_tau_a, r.stop_tau_a)


def test_the_command_line_prints_the_reason_and_exits_non_zero(tmp_path):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "prm_sync", "simulate", *args, "--out",
                               str(tmp_path / "out")], capture_output=True, text=True, cwd=ROOT)

    res = cli("--controller", "smc", "--noise", "5000", "--duration", "0.1")
    assert res.returncode == 1, res.stderr
    assert "stopped early (PRM_ERR_SATURATED)" in res.stderr and "force_max" in res.stderr
    assert "PRM_ERR_SATURATED" in res.stdout  # the table says it (the progress: on stderr)
    res = cli("--controller", "smc", "--duration", "-1")
    assert res.returncode == 2 and "duration" in res.stderr
    weak = tmp_path / "weak.toml"
    weak.write_text((ROOT / "robotconfig" / "robot.toml").read_text()
                    .replace("force_max = 1.0e5", "force_max = 10.0"))
    res = cli("--controller", "smc", "--duration", "0.1", "--config", str(weak))
    assert res.returncode == 1 and "no samples logged" in res.stdout, res.stdout + res.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "robotconfig" / "robot.toml").read_text()
                   .replace("force_max = 1.0e5", "force_max = -1.0"))
    res = cli("--config", str(bad))
    assert res.returncode == 2 and "[limits.force_max] = -1.0" in res.stderr


# -- 6. settings and result files ------------------------------------------------------------

@pytest.mark.parametrize(("kwargs", "match"), [
    (dict(duration=-1.0), "duration: must be positive, got -1.0"),
    (dict(duration=math.nan), "duration: must be finite"),
    (dict(duration=1e-5), r"duration: must be at least one period"),
    (dict(duration=1e30), "periods of"),
    (dict(duration=1e5, log_every=1), "GiB, more than"),
    (dict(period=0.0), "period: must be positive"),
    (dict(noise=-1.0), "noise: must not be negative"),
    (dict(noise=math.inf), "noise: must be finite"),
    (dict(seed=-1), "seed: must be at least 0"),
    (dict(seed=2.5), "seed: expected an integer"),
    (dict(log_every=0), "log_every: must be at least 1"),
    (dict(force_max=0.0), "force_max: must be positive"),
    (dict(force_max="big"), "force_max: expected a number"),
    (dict(trajectory=dict(offset=[0.75, 0.0])), "trajectory.offset: expected 3 real numbers"),
    (dict(trajectory=dict(omega=[1.0, math.nan, 1.0])),
     r"trajectory.omega = .*not finite at \[1\] = nan"),
    (dict(trajectory=dict(phase=[0, 0, 0])), r"trajectory: unknown key\(s\) \['phase'\]"),
    (dict(trajectory=[1, 2, 3]), "trajectory: expected a dict"),
    (dict(trajectory=dict(offset=[0.2, 0.0, 0.0])), r"trajectory.offset: .* outside the work"),
    (dict(trajectory=dict(amplitude=[1e200] * 3, omega=[1e200] * 3)), "overflows"),
    (dict(X0=[0.75, 1.45, 0.0]), r"X0: the start .* outside the workspace"),
    (dict(X0=[0.75, math.inf, 0.0]), r"X0 = .*not finite at \[1\] = inf"),
    (dict(X0=np.zeros((2, 3))), r"X0: expected shape \(3,\)"),
    (dict(Xdot0=[0.0, 0.0]), "Xdot0: expected shape"),
    (dict(theta_hat0=np.full(36, np.nan)), r"theta_hat0 = .*not finite"),
    (dict(theta_hat0=np.ones(35)), "theta_hat0: expected shape"),
    (dict(variant="pid"), "variant: expected one of"),
    (dict(rho=-1.0), "rho: must not be negative"),
    (dict(K=[600.0, 0.0, 300.0]), r"K: element 1 \(0.0\) must be positive"),
    (dict(Gamma=[1.0, 2.0]), "Gamma: expected a list of 4 or 18 or 36 numbers"),
    (dict(s_min=0.0), "s_min: must be positive"),
    (dict(variant="high_gain", delta=0.0), "PRM_ERR_DOMAIN"),
    (dict(kappa=1.0), r"unknown controller setting\(s\): \['kappa'\]"),
])
def test_bad_simulation_settings_are_named(model, kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate(model, **kwargs)


def test_controller_rejects_a_batch_and_bad_models(model):
    c = Controller(model)
    with pytest.raises(ModelError, match=r"X: expected shape \(3,\)"):
        c.step(np.zeros((2, 3)), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(ModelError, match="model: expected a prm_sync.Model"):
        Controller("robot.toml")
    with pytest.raises(ModelError, match="config: expected"):
        Model(3.5)


def test_model_inputs_name_the_offending_value(model):
    with pytest.raises(ModelError, match=r"X: expected an array of real numbers, got \[\[1, 2"):
        model.jacobian([[1, 2], [3]])
    with pytest.raises(ModelError, match=r"X: expected real numbers, got dtype bool"):
        model.jacobian([True, False, True])
    with pytest.raises(ModelError, match=r"X: expected shape \(3\) or \(n, 3\), got \(4,\) "
                                         r"\(\[1, 2, 3, 4\]\)"):
        model.jacobian([1, 2, 3, 4])
    with pytest.raises(ModelError, match=r"theta = .*not finite at \[5\] = nan"):
        model.mass_matrix([0.75, 0, 0], np.where(np.arange(36) == 5, np.nan, model.theta))
    with pytest.raises(ModelError, match=r"R must be a rotation"):
        model.pose_from_rotation(np.ones((3, 3)), 0.75)


@pytest.mark.parametrize(("value", "expect"), [
    (-1.0, "[limits.force_max] = -1.0: must be positive"),
    (0, "[limits.force_max] = 0: must be positive"),
    ("1e5", "[limits.force_max] = '1e5': expected a number"),
    (math.nan, "[limits.force_max] = nan: must be finite or inf"),
])
def test_force_max_configuration_errors(value, expect):
    raw = config.load_dict()
    raw["limits"]["force_max"] = value
    with pytest.raises(config.ConfigError) as err:
        config.from_dict(raw, "my_robot.toml")
    assert str(err.value).startswith("my_robot.toml: ") and expect in str(err.value)


def test_force_max_is_optional_and_may_be_infinite():
    raw = config.load_dict()
    del raw["limits"]["force_max"]
    assert config.from_dict(raw).limits.force_max == 1e5
    raw["limits"]["force_max"] = math.inf
    assert config.from_dict(raw).limits.force_max == math.inf


def test_bad_result_files_name_the_file_and_the_entry(model, tmp_path):
    with pytest.raises(ModelError, match=r"nope.npz: cannot read"):
        SimulationResult.load(tmp_path / "nope.npz")
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all")
    with pytest.raises(ModelError, match=r"garbage.npz: not a simulation result"):
        SimulationResult.load(garbage)
    r = simulate(model, duration=0.01)
    good = {k: np.asarray(v) for k, v in dict(
        variant=r.variant, period=r.period, noise=r.noise, seed=r.seed, theta=r.theta,
        status=r.status, stop_step=r.stop_step, stop_time=r.stop_time, stop_X=r.stop_X,
        stop_Xdot=r.stop_Xdot).items()} | dict(r.series)
    cases = {"missing": ({"X": None}, "missing entry 'X'"),
             "shape": ({"q": np.zeros((r.t.size, 3))}, r"entry 'q': expected shape \(n, 4\)"),
             "length": ({"u": np.zeros((1, 3))}, "different lengths"),
             "variant": ({"variant": np.asarray("pid")}, "entry 'variant' = 'pid'"),
             "period": ({"period": np.asarray(np.nan)}, "entry 'period' = nan is not finite"),
             "dtype": ({"theta": np.asarray(["a"] * 36)}, "entry 'theta': expected")}
    for name, (change, match) in cases.items():
        data = {k: v for k, v in (good | change).items() if v is not None}
        path = tmp_path / f"{name}.npz"
        np.savez(path, **data)
        with pytest.raises(ModelError, match=match):
            SimulationResult.load(path)
    np.savez(tmp_path / "ok.npz", **good)  # an older file without detail/stop_tau_a loads
    assert SimulationResult.load(tmp_path / "ok.npz").reason == "completed"


# -- 7. the C API directly ---------------------------------------------------------------------

def buf(n, value=0.0):
    return ffi.new("double[]", [value] * n)


def test_every_c_function_rejects_null_pointers():
    m = ffi.new("prm_model *", lib.prm_model_default())
    X = ffi.new("double[]", [0.75, 0.05, -0.05])
    v, o = buf(3, 0.1), buf(108)
    q = buf(4, 0.8)
    n = ffi.NULL
    calls = [
        lambda a: lib.prm_inverse_kinematics(a[0], a[1], a[2], a[3]),
        lambda a: lib.prm_jacobian(a[0], a[1], a[2]),
        lambda a: lib.prm_jacobian_dot_times_xdot(a[0], a[1], a[2], a[3]),
        lambda a: lib.prm_forward_kinematics(a[0], a[1], a[2], a[3], n),
        lambda a: lib.prm_mass_matrix(a[0], a[1], n, a[2]),
        lambda a: lib.prm_coriolis(a[0], a[1], a[2], n, a[3]),
        lambda a: lib.prm_gravity(a[0], a[1], n, n, a[2]),
        lambda a: lib.prm_bias(a[0], a[1], a[2], n, n, a[3]),
        lambda a: lib.prm_forward_dynamics(a[0], a[1], a[2], a[3], n, n, a[4]),
        lambda a: lib.prm_regressor(a[0], a[1], a[2], a[3], a[4], a[5]),
        lambda a: lib.prm_actuator_forces(a[0], a[1], a[2], a[3], n),
    ]
    args = [(m, X, buf(4), buf(12)), (m, X, o), (m, X, v, o), (m, q, X, o), (m, X, o), (m, X, v, o),
            (m, X, o), (m, X, v, o), (m, X, v, v, o), (m, X, v, v, v, o), (m, X, v, o)]
    for call, a in zip(calls, args):
        assert call(a) == OK
        for i in range(len(a)):
            assert call(a[:i] + (n,) + a[i + 1:]) == NULL, (call, i)
    assert lib.prm_pose_from_rotation(n, buf(9), 0.75, o) == NULL
    assert lib.prm_check_model(n) == NULL
    assert lib.prm_random_uniform(n) == -1.0
    assert lib.prm_trajectory_eval(n, 0.0, o, o, o) == NULL
    assert ffi.string(lib.prm_status_string(12345)) == b"unknown status"
    res = ffi.new("prm_sim_result *")
    assert lib.prm_simulate(m, n, n, n, n, n, n, n, res) == NULL and res.status == NULL
    assert lib.prm_simulate(m, n, n, n, n, n, n, n, n) == NULL


@pytest.mark.parametrize(("field", "value"), [
    ("alpha_max", 1.5707963267948966), ("alpha_max", 2.0), ("alpha_max", 0.0),
    ("alpha_max", math.nan), ("cond_max", 0.5), ("cond_max", math.nan), ("stroke_min", -0.1),
    ("stroke_max", 0.1), ("stroke_min", math.inf), ("fk_tolerance", math.nan),
    ("fk_residual_max", -1.0), ("fk_max_iterations", -1)])
def test_unusable_limits_are_domain_errors(field, value):
    m = ffi.new("prm_model *", lib.prm_model_default())
    assert lib.prm_check_model(m) == OK
    if field.startswith("stroke"):  # one actuator's stroke (each is checked)
        getattr(m.limits, field)[2] = value
    else:
        setattr(m.limits, field, value)
    X = ffi.new("double[]", [0.75, 0.05, -0.05])
    assert lib.prm_check_model(m) == DOMAIN
    assert lib.prm_jacobian(m, X, buf(12)) == DOMAIN
    assert lib.prm_forward_dynamics(m, X, buf(3), buf(3), ffi.NULL, ffi.NULL, buf(3)) == DOMAIN


def test_c_controller_state_is_unchanged_on_failure_and_cond_is_reported(model):
    c = Controller(model)
    before = bytes(ffi.buffer(c.state))
    bad_X = ffi.new("double[]", [0.75, 1.5, 0.0])
    z = buf(3)
    tau = buf(4)
    assert lib.prm_controller_step(model.c_model, c.params, c.state, bad_X, z, z, z, z, tau,
                                   ffi.NULL) == SINGULAR_ALPHA
    assert bytes(ffi.buffer(c.state)) == before
    c.state.theta_hat[3] = math.nan
    X = ffi.new("double[]", [0.75, 0.0, 0.0])
    assert lib.prm_controller_step(model.c_model, c.params, c.state, X, z, X, z, z, tau,
                                   ffi.NULL) == NONFINITE
    traj = ffi.new("prm_trajectory *", {"offset": [0.75, 0, 0], "n_terms": [1, 1, 1],
                                        "s": [[0.1]] * 3, "w": [[1e200]] * 3})
    assert lib.prm_trajectory_eval(traj, 0.5, buf(3), buf(3), buf(3)) == NONFINITE_OUT
    assert lib.prm_trajectory_eval(traj, math.nan, buf(3), buf(3), buf(3)) == NONFINITE


def test_c_simulate_rejects_an_unphysical_plant(model):
    m = ffi.new("prm_model *", lib.prm_model_default())
    m.theta[0] = 0.0  # a massless platform: M is singular
    c = Controller(model)
    traj = ffi.new("prm_trajectory *", {"offset": [0.75, 0, 0], "n_terms": [0, 0, 0]})
    s = ffi.new("prm_sim_settings *", {"n_steps": 10, "noise": 0.0, "seed": 1,
                                       "force_max": [1e5] * lib.PRM_N_Q, "log_every": 1})
    X0 = ffi.new("double[]", [0.75, 0.0, 0.0])
    res = ffi.new("prm_sim_result *")
    assert lib.prm_simulate(m, c.params, c.state, traj, s, X0, buf(3), ffi.NULL, res) == DOMAIN
    assert res.step == 0 and res.status == DOMAIN
    m.theta[0] = 12.75
    assert lib.prm_simulate(m, c.params, c.state, traj, s, X0, buf(3), ffi.NULL, res) == OK
    assert res.step == 10
    s.log_every = 0
    assert lib.prm_simulate(m, c.params, c.state, traj, s, X0, buf(3), ffi.NULL, res) == DOMAIN


