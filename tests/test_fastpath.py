"""The single-state fast paths (prm_sync._fastpath, in C and in Python) and Controller.step's:
results that are the caller's own, arrays changed in place between two calls (checked again,
never a stale pointer), inputs in every form, and aliasing through memory owners that are not
plain arrays. Every result is compared with the general path (the same method on a batch of
one state, which converts and loops in C) or with a fresh Controller fed copies."""

import threading

import numpy as np
import pytest
from conftest import reachable_poses

from prm_sync import Controller, Model, ModelError


@pytest.fixture(scope="module", params=["fastcall", "python"])
def model(request):
    """The built-in model with each implementation of the fast paths: prm_sync._fastcall
    (which `make build` and the wheel build, so it must be there) and the Python template."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PRM_SYNC_FASTCALL", "1" if request.param == "fastcall" else "0")
        m = Model()
    assert m._fastcall == (request.param == "fastcall")
    return m


def states(model, rng, n):
    """n reachable states (X, Xdot, F_X), each a float64 array of its own."""
    X = reachable_poses(rng, n)
    V = rng.uniform(-0.5, 0.5, (n, model.n_x))
    F = rng.uniform(-50, 50, (n, model.n_x)) + np.array([170.0, 0, 0])
    return [(X[k].copy(), V[k].copy(), F[k].copy()) for k in range(n)]


def batch_of_one(model, X, V, F):
    """forward_dynamics by the general path: a batch of one state."""
    return model.forward_dynamics(X[None, :], V[None, :], F[None, :])[0]


def test_results_are_new_arrays(model, rng):
    """Without out, each call returns its own array: a later call does not change it."""
    (X1, V1, F1), (X2, V2, F2) = states(model, rng, 2)
    a = model.forward_dynamics(X1, V1, F1)
    b = model.forward_dynamics(X2, V2, F2)
    assert a is not b and not np.shares_memory(a, b)
    assert np.array_equal(a, batch_of_one(model, X1, V1, F1))
    assert np.array_equal(b, batch_of_one(model, X2, V2, F2))
    a[:] = np.nan  # the caller owns it: writing into it changes no later result
    assert np.array_equal(model.forward_dynamics(X1, V1, F1), batch_of_one(model, X1, V1, F1))
    q, s = model.inverse_kinematics(X1)  # two outputs
    q2, s2 = model.inverse_kinematics(X2)
    assert not np.shares_memory(q, q2) and not np.shares_memory(s, s2)
    assert np.array_equal(q, model.inverse_kinematics(X1[None, :]).q[0])


def test_threads_get_their_own_results(model, rng):
    """cffi releases the GIL during the C call (the Python template; the C caller holds
    it): calls from several threads at once must not write into one buffer (a shared output
    buffer fails this: measured 16 wrong results of 8000). Each thread's results equal the
    general path's."""
    work = states(model, rng, 50)
    want = [batch_of_one(model, *s) for s in work]
    bad: list[int] = []

    def run():
        for _ in range(40):
            for k, s in enumerate(work):
                if not np.array_equal(model.forward_dynamics(*s), want[k]):
                    bad.append(k)

    threads = [threading.Thread(target=run) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert bad == []


def test_out_given_again_and_changed_in_place(model, rng):
    """The same out array over several calls, then made read-only, then given another dtype
    in place, then restored, then other arrays: each call writes the right numbers or refuses
    as the checks say."""
    work = states(model, rng, 3)
    out = np.empty(model.n_x)
    for s in work:
        assert model.forward_dynamics(*s, out=out) is out
        assert np.array_equal(out, batch_of_one(model, *s))
    out.flags.writeable = False
    with pytest.raises(ModelError, match=r"forward_dynamics: out \(Xddot\).*writeable"):
        model.forward_dynamics(*work[0], out=out)
    out.flags.writeable = True
    out.dtype = np.int64  # the same object, another dtype
    with pytest.raises(ModelError, match=r"out \(Xddot\): expected a float64 array.*int64"):
        model.forward_dynamics(*work[0], out=out)
    out.dtype = np.float64
    model.forward_dynamics(*work[1], out=out)
    assert np.array_equal(out, batch_of_one(model, *work[1]))
    other = np.empty(model.n_x)  # another array after the kept one
    model.forward_dynamics(*work[2], out=other)
    assert np.array_equal(other, batch_of_one(model, *work[2]))
    view = np.zeros(2 * model.n_x)[model.n_x:]  # a view, then the first array again
    model.forward_dynamics(*work[0], out=view)
    model.forward_dynamics(*work[2], out=out)
    assert np.array_equal(view, batch_of_one(model, *work[0]))
    assert np.array_equal(out, batch_of_one(model, *work[2]))


def test_out_aliasing_through_a_memoryview_is_refused(model, rng):
    """An input whose base is an ndarray that is itself a view of a memoryview (np.frombuffer)
    is not judged by the owners' identity but checked exactly: an out overlapping it is
    refused (before, the fast path and model._checked_out took the two bases for distinct
    owners and let the C write over its input)."""
    X, V, F = states(model, rng, 1)[0]
    buf = np.zeros(2 * model.n_x)
    x = np.frombuffer(memoryview(buf), dtype=float)[: model.n_x]
    x[:] = X
    with pytest.raises(ModelError, match="overlaps"):
        model.forward_dynamics(x, V, F, out=buf[1: 1 + model.n_x])
    ctrl = Controller(model)
    tau = np.zeros(model.n_q + model.n_x)
    xs = np.frombuffer(memoryview(tau), dtype=float)[: model.n_x]
    xs[:] = X
    z = np.zeros(model.n_x)
    before = ctrl.theta_hat
    with pytest.raises(ModelError, match="step: out overlaps the input X"):
        ctrl.step(xs, z, X, z, z, out=tau[1: 1 + model.n_q])
    assert np.array_equal(ctrl.theta_hat, before)


def step_sequence(model, rng, n=60):
    """n controller inputs (X, Xdot, X_d, Xdot_d, Xddot_d) near the home pose."""
    X_d = np.array([0.75, 0.0, 0.0])
    out = []
    for k in range(n):
        X = X_d + rng.normal(0, 1e-3, model.n_x)
        out.append((X, rng.normal(0, 1e-2, model.n_x), X_d + 0.01 * np.sin(k / 10),
                    np.full(model.n_x, 0.01), rng.normal(0, 0.1, model.n_x)))
    return out


@pytest.mark.parametrize("how", ["same arrays, written in place", "new arrays",
                                 "non-contiguous views", "another dtype", "lists",
                                 "mixed, with out"])
def test_step_matches_a_fresh_controller_on_copies(model, rng, how):
    """Controller.step fed the same sequence in different forms gives, bit for bit, what a
    fresh controller fed plain copies gives (tau_a and the final estimate)."""
    seq = step_sequence(model, rng)
    ref, ctrl = Controller(model), Controller(model)
    want = [ref.step(*(np.array(a, dtype=float) for a in args)) for args in seq]
    bufs = [np.empty(model.n_x) for _ in range(5)]
    wide = [np.zeros(2 * model.n_x) for _ in range(5)]
    out = np.empty(model.n_q)
    for k, args in enumerate(seq):
        if how == "same arrays, written in place":
            for b, a in zip(bufs, args):
                b[:] = a
            given = bufs
        elif how == "new arrays":
            given = [a.copy() for a in args]
        elif how == "non-contiguous views":
            for w, a in zip(wide, args):
                w[::2] = a
            given = [w[::2] for w in wide]
        elif how == "another dtype":
            given = [a.astype(">f8") if i % 2 else a.astype(np.longdouble)  # exact values
                     for i, a in enumerate(args)]
        elif how == "lists":
            given = [a.tolist() for a in args]
        else:  # some arrays kept from call to call, some new, some views; out reused
            for b, a in zip(bufs, args):
                b[:] = a
            given = [bufs[0], args[1].copy(), wide[2][::2], bufs[3], args[4].tolist()]
            wide[2][::2] = args[2]
        if how == "mixed, with out":
            assert ctrl.step(*given, out=out) is out
            got = out
        else:
            got = ctrl.step(*given)
        assert np.array_equal(got, want[k]), (how, k)
    assert np.array_equal(ctrl.theta_hat, ref.theta_hat)


def test_step_out_kept_then_changed_in_place(model):
    """step's out: the same array again, then read-only, then another dtype in place:
    refused with the checks' messages, out unchanged and the state unchanged."""
    X, z = np.array([0.75, 0.01, 0.0]), np.zeros(3)
    ref, ctrl = Controller(model), Controller(model)
    out = np.empty(model.n_q)
    for _ in range(3):
        assert np.array_equal(ctrl.step(X, z, X, z, z, out=out), ref.step(X, z, X, z, z))
    before, kept = ctrl.theta_hat, out.copy()
    out.flags.writeable = False
    with pytest.raises(ModelError, match="step: out: must be C-contiguous and writeable"):
        ctrl.step(X, z, X, z, z, out=out)
    out.flags.writeable = True
    out.dtype = np.int64
    with pytest.raises(ModelError, match=r"step: out: expected a float64 array.*int64"):
        ctrl.step(X, z, X, z, z, out=out)
    out.dtype = np.float64
    assert np.array_equal(out, kept) and np.array_equal(ctrl.theta_hat, before)
    assert np.array_equal(ctrl.step(X, z, X, z, z, out=out), ref.step(X, z, X, z, z))


def test_step_error_on_the_fast_path_names_the_argument(model):
    """A non-finite float64 argument fails in C on the fast path; the message names it and
    gives the values, as on the converting path (lists), and the state is unchanged."""
    X, z = np.array([0.75, 0.0, 0.0]), np.zeros(3)
    bad = np.array([0.0, np.nan, 0.0])
    ctrl = Controller(model)
    before = ctrl.theta_hat
    with pytest.raises(ModelError) as fast:
        ctrl.step(X, bad, X, z, z)
    with pytest.raises(ModelError) as converted:
        ctrl.step(X.tolist(), bad.tolist(), X.tolist(), [0, 0, 0], [0, 0, 0])
    assert str(fast.value) == str(converted.value)
    assert "Xdot" in str(fast.value) and "nan" in str(fast.value)
    assert np.array_equal(ctrl.theta_hat, before)
