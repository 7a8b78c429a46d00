"""`out=` on the Model methods and Controller.step, and Controller.step_inputs: the same numbers
as the allocating calls, written into the caller's arrays, no array allocated per call, and a
clear error for an array that does not fit or aliases an input."""

import tracemalloc

import numpy as np
import pytest
from conftest import reachable_poses

from prm_sync import Controller, Model, ModelError


@pytest.fixture(scope="module")
def model():
    return Model()


def calls(model, rng, n=None):
    """{method: (args, kwargs)} at random reachable states (a batch of n, or one state)."""
    X = reachable_poses(rng, n or 1)
    size = (n, model.n_x) if n else (model.n_x,)
    X = X if n else X[0]
    V, A = rng.uniform(-0.5, 0.5, size), rng.uniform(-2, 2, size)
    F = rng.uniform(-50, 50, size) + np.array([170.0, 0, 0])
    return {"jacobian": (X,), "jacobian_dot_times_xdot": (X, V), "mass_matrix": (X,),
            "coriolis": (X, V), "gravity": (X,), "bias": (X, V),
            "forward_dynamics": (X, V, F), "regressor": (X, V, V, A),
            "base_regressor": (X, V, V, A), "actuator_forces": (X, F)}


@pytest.mark.parametrize("batch", [None, 7])
def test_out_gives_the_same_numbers_in_the_callers_array(model, rng, batch):
    for name, args in calls(model, rng, batch).items():
        expected = getattr(model, name)(*args)
        out = np.full(expected.shape, np.nan)
        got = getattr(model, name)(*args, out=out)
        assert got is out, name
        assert np.array_equal(out, expected), name
    X = calls(model, rng, batch)["jacobian"][0]
    q, s = model.inverse_kinematics(X)
    oq, os_ = np.empty(q.shape), np.empty(s.shape)
    ik = model.inverse_kinematics(X, out=(oq, os_))
    assert ik.q is oq and ik.s is os_ and np.array_equal(oq, q) and np.array_equal(os_, s)


@pytest.mark.parametrize("batch", [None, 10])
def test_out_allocates_no_array(model, rng, batch):
    """The peak of traced memory during one call: with out= it stays below the size of the
    result (only small transient objects), without it the result's buffer shows."""
    args = calls(model, rng, batch)["regressor"]
    out = np.empty(model.regressor(*args).shape)
    model.regressor(*args, out=out)  # warm up
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        model.regressor(*args, out=out)
        with_out = tracemalloc.get_traced_memory()[1] - base
        tracemalloc.reset_peak()
        model.regressor(*args)
        without = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    # measured: one state 872 B with out= against 1888 B without (Y: 864 B); a batch of 10
    # 1544 B against 10168 B (8640 B); the general path's own small objects differ a little
    assert without - with_out >= 0.9 * out.nbytes, (with_out, without)


@pytest.mark.parametrize("bad, why", [
    (np.empty(4), "expected a float64 array of shape"),
    (np.empty(3, dtype=np.float32), "float32"),
    (np.empty(6)[::2], "C-contiguous"),
    ([0.0, 0.0, 0.0], "list"),
])
def test_out_that_does_not_fit_is_named(model, bad, why):
    X = [0.75, 0.05, -0.05]
    with pytest.raises(ModelError, match=r"forward_dynamics: out \(Xddot\)") as err:
        model.forward_dynamics(X, [0, 0, 0], [170.0, 0, 0], out=bad)
    assert why in str(err.value)
    ro = np.empty(3)
    ro.flags.writeable = False
    with pytest.raises(ModelError, match="writeable"):
        model.forward_dynamics(X, [0, 0, 0], [170.0, 0, 0], out=ro)
    with pytest.raises(ModelError, match=r"inverse_kinematics: out: expected a tuple of 2"):
        model.inverse_kinematics(X, out=np.empty(4))


def test_out_aliasing_an_input_is_refused(model):
    X = np.array([0.75, 0.05, -0.05])
    expected = model.forward_dynamics(X, np.zeros(3), np.array([170.0, 1, 2]))
    x = X.copy()
    with pytest.raises(ModelError, match="overlaps"):
        model.forward_dynamics(x, np.zeros(3), np.array([170.0, 1, 2]), out=x)
    buf = np.zeros(9)
    buf[:3] = X
    with pytest.raises(ModelError, match="overlaps"):  # a view of the same memory
        model.forward_dynamics(buf[:3], np.zeros(3), np.array([170.0, 1, 2]), out=buf[1:4])
    # the same owner without overlap is fine (the general path checks exactly)
    model.forward_dynamics(buf[:3], np.zeros(3), np.array([170.0, 1, 2]), out=buf[3:6])
    assert np.array_equal(buf[3:6], expected)
    assert np.array_equal(x, X)  # the refused call wrote nothing


def test_controller_out_and_step_inputs_follow_step(model, rng):
    """Three controllers fed the same sequence: step, step(out=) and step_inputs agree bit
    for bit over 200 periods, and out/inputs are the caller's/controller's arrays."""
    a, b, c = Controller(model), Controller(model), Controller(model)
    tau_b = np.empty(model.n_q)
    X_d = np.array([0.75, 0.0, 0.0])
    for k in range(200):
        X = X_d + rng.normal(0, 1e-3, 3)
        V = rng.normal(0, 1e-2, 3)
        Xd, Vd, Ad = X_d + 0.01 * np.sin(k / 20), np.full(3, 0.01), np.zeros(3)
        ta = a.step(X, V, Xd, Vd, Ad)
        assert b.step(X, V, Xd, Vd, Ad, out=tau_b) is tau_b
        c.inputs[:] = [X, V, Xd, Vd, Ad]
        tc = c.step_inputs()
        assert np.array_equal(ta, tau_b) and np.array_equal(ta, tc)
    assert np.array_equal(a.theta_hat, c.theta_hat)
    with pytest.raises(AttributeError):
        c.inputs = np.zeros((5, 3))


def test_controller_bad_out_and_bad_inputs(model):
    ctrl = Controller(model)
    X, z = np.array([0.75, 0.0, 0.0]), np.zeros(3)
    with pytest.raises(ModelError, match=r"step: out: expected a float64 array of shape \(4,\)"):
        ctrl.step(X, z, X, z, z, out=np.empty(3))
    buf = np.zeros(4)
    with pytest.raises(ModelError, match="overlaps the input X"):
        ctrl.step(buf[:3], z, X, z, z, out=buf)
    before = ctrl.theta_hat
    ctrl.inputs[:] = [X, z, X, z, z]
    ctrl.inputs[0, 1] = np.nan
    with pytest.raises(ModelError, match="X"):
        ctrl.step_inputs()
    assert np.array_equal(ctrl.theta_hat, before)  # the state is unchanged
