"""prm_sync._fastcall against the Python template of prm_sync._fastpath: one contract, two
implementations. For every single-state function of the built-in model and every form of
argument (plain, list, other dtype, byte order, shape, strides, alignment, subclass) and of
`out` (fresh, read-only, overlapping an input directly, through a view or through a foreign
owner, between two outputs), both return None (the general path decides) or both return the
same bits. Also: the Controller's step from both, the Caller's own argument checks, and that
repeated calls leak no references."""

import sys

import numpy as np
import pytest
from conftest import reachable_poses

from prm_sync import Controller, Model, _fastpath
from prm_sync.library import Library


@pytest.fixture(scope="module")
def pair():
    """(model with the C callers, model with the Python template)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(_fastpath.ENV_SWITCH, "1")
        c = Model()
        mp.setenv(_fastpath.ENV_SWITCH, "0")
        py = Model()
    assert c._fastcall and not py._fastcall
    return c, py


def plain_args(model, name, rng):
    """Valid plain arguments of one function: rows then shared (theta, wrench as arrays)."""
    sig = model.library.signature(name)
    X = reachable_poses(rng, 1)[0].copy()
    args = []
    for arg, shape in sig["rows"]:
        if arg == "X":
            args.append(X.copy())
        else:
            args.append(rng.uniform(-0.3, 0.3, shape) + (170.0 if arg == "F_X" else 0.0))
    for arg, shape in sig["shared"]:
        args.append(model.theta.copy() if arg == "theta" else rng.uniform(-1, 1, shape))
    return args


def misaligned(a):
    """A C-contiguous, writeable float64 copy of a that is not 8-byte aligned."""
    raw = np.zeros(a.nbytes + 1, dtype=np.uint8)
    b = raw[1:].view(np.float64).reshape(a.shape)
    b[...] = a
    return b


def input_forms(a):
    """(label, a variant of the array a, accepted by the fast path?)."""
    big = np.zeros(a.size + 4)
    big[2:2 + a.size] = a.ravel()
    strided = np.zeros(2 * a.size)
    strided[::2] = a.ravel()
    ro = a.copy()
    ro.flags.writeable = False
    yield "plain", a.copy(), True
    yield "read-only", ro, True
    yield "contiguous view", big[2:2 + a.size].reshape(a.shape), True
    yield "list", a.tolist(), False
    yield "float32", a.astype(np.float32), False
    yield "big-endian", a.astype(">f8"), False
    yield "int64", np.round(a).astype(np.int64), False
    yield "batch of one", a[None, ...].copy(), False
    yield "flat" if a.ndim > 1 else "2-D", a.reshape(-1) if a.ndim > 1 else a[None, :], False
    yield "strided", strided[::2].reshape(a.shape), False
    yield "misaligned", misaligned(a), False
    yield "subclass", a.copy().view(Sub), False


class Sub(np.ndarray):
    """An ndarray subclass: its methods may differ, so only exact ndarrays are plain."""


def results_equal(a, b):
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(
            np.array_equal(x, y, equal_nan=True) for x, y in zip(a, b))
    return np.array_equal(a, b, equal_nan=True)


def both(pair, name, args, out_c=None, out_py=None):
    """The C caller's and the Python template's answers on the same arguments."""
    c, py = pair
    return c._fast[name](*args, out_c), py._fast[name](*args, out_py)


FUNCTIONS = [n for n, s in Model().library.meta.SIGNATURES.items() if not s["scalar_row"]]


@pytest.mark.parametrize("name", FUNCTIONS)
def test_every_input_form_same_answer(pair, name, rng):
    """Each input replaced by each form: both accept (same bits, fresh arrays) or both refuse;
    the misaligned form is refused by C only (its C would read doubles across words), and
    the method still answers through the general path, with the plain form's numbers."""
    c, py = pair
    args = plain_args(c, name, rng)
    want_c, want_py = both(pair, name, args)
    assert want_c is not None and results_equal(want_c, want_py)
    for i, a in enumerate(args):
        for label, form, accepted in input_forms(np.asarray(a)):
            trial = list(args)
            trial[i] = form
            got_c, got_py = both(pair, name, trial)
            where = f"{name} argument {i} {label}"
            if label == "misaligned":
                assert got_c is None and results_equal(got_py, want_py), where
            elif accepted:
                assert results_equal(got_c, want_c) and results_equal(got_py, want_py), where
            else:
                assert got_c is None and got_py is None, where
    sig = c.library.signature(name)
    n_rows = len(sig["rows"])
    for i in range(n_rows, len(args)):  # theta, wrench: None takes the configured / zero
        trial = list(args)
        trial[i] = None
        got_c, got_py = both(pair, name, trial)
        assert got_c is not None and results_equal(got_c, got_py), f"{name} {i} None"


def out_arrays(model, name):
    return [np.empty(shape) for _, shape in model.library.signature(name)["outputs"]]


@pytest.mark.parametrize("name", FUNCTIONS)
def test_out_forms_same_answer(pair, name, rng):
    """`out` in each form: written and returned (the same objects) by both, or refused by
    both; every refusal is one the general path then checks exactly."""
    c, py = pair
    args = plain_args(c, name, rng)
    want = both(pair, name, args)[0]
    n_out = len(out_arrays(c, name))

    def pack(arrays):
        return arrays[0] if n_out == 1 else tuple(arrays)

    def check(make, accepted, label):
        out_c, out_py = make(), make()
        got_c, got_py = both(pair, name, args, pack(out_c), pack(out_py))
        if not accepted:
            assert got_c is None and got_py is None, f"{name} out {label}"
            return
        assert results_equal(got_c, want) and results_equal(got_py, want), f"{name} {label}"
        for got, outs in ((got_c, out_c), (got_py, out_py)):
            returned = (got,) if n_out == 1 else got
            for r, o in zip(returned, outs):
                assert o is None or r is o, f"{name} out {label}: not the given array"

    check(lambda: out_arrays(c, name), True, "fresh")
    for j in range(n_out):
        def read_only(j=j):
            outs = out_arrays(c, name)
            outs[j].flags.writeable = False
            return outs

        def other_dtype(j=j):
            outs = out_arrays(c, name)
            outs[j] = outs[j].astype(np.float32)
            return outs

        def strided(j=j):
            outs = out_arrays(c, name)
            outs[j] = np.empty((2 * outs[j].size,))[::2].reshape(outs[j].shape)
            return outs

        # an output in the same owning array as the first input (two outputs' room: one
        # for each implementation's call)
        n_in, n_o = args[0].size, out_arrays(c, name)[j].size
        owner = np.empty(n_in + 2 * n_o)
        views = iter([owner[n_in + k * n_o:n_in + (k + 1) * n_o] for k in range(2)])

        def view_of_input(j=j, views=views):
            outs = out_arrays(c, name)
            outs[j] = next(views).reshape(outs[j].shape)
            return outs

        def foreign_owner(j=j):  # np.frombuffer of a bytearray: not an ndarray owner
            outs = out_arrays(c, name)
            outs[j] = np.frombuffer(bytearray(outs[j].nbytes)).reshape(outs[j].shape)
            return outs

        check(read_only, False, f"{j} read-only")
        check(other_dtype, False, f"{j} float32")
        if out_arrays(c, name)[j].size > 1:  # one element is contiguous at any stride
            check(strided, False, f"{j} strided")
        saved = args[0]
        args[0] = owner[:n_in].reshape(saved.shape)
        args[0][...] = saved
        check(view_of_input, False, f"{j} view of an input's owner")
        args[0] = saved
        check(foreign_owner, False, f"{j} foreign owner")
        if n_out > 1:
            def partly_none(j=j):
                outs = out_arrays(c, name)
                outs[j] = None
                return outs
            check(partly_none, True, f"{j} None")
    if n_out > 1:
        def shared_owner():
            outs = out_arrays(c, name)
            owner = np.empty(sum(o.size for o in outs))
            k = 0
            for j, o in enumerate(outs):
                outs[j] = owner[k:k + o.size].reshape(o.shape)
                k += o.size
            return outs
        check(shared_owner, False, "two outputs in one owner")
        wrong = both(pair, name, args, tuple(out_arrays(c, name))[:-1],
                     tuple(out_arrays(c, name))[:-1])
        assert wrong == (None, None)  # too few outputs: the general path explains
        # only a tuple, as the general path requires (which refuses a list or a generator)
        for container in (list, lambda a: (x for x in a)):
            assert both(pair, name, args, container(out_arrays(c, name)),
                        container(out_arrays(c, name))) == (None, None), f"{name} {container}"

        class Result(tuple):  # a tuple subclass, as an earlier result (a NamedTuple) is
            pass

        out_c, out_py = Result(out_arrays(c, name)), Result(out_arrays(c, name))
        got_c, got_py = both(pair, name, args, out_c, out_py)
        assert results_equal(got_c, want) and results_equal(got_py, want), name
        assert all(r is o for r, o in zip(got_c + got_py, out_c + out_py)), name
    same = np.asarray(args[0])  # an input given as out (when the shapes agree)
    if n_out == 1 and same.shape == out_arrays(c, name)[0].shape:
        assert both(pair, name, args, same, same) == (None, None)


def test_failing_status_returns_none_and_keeps_out(pair):
    """A non-finite input fails in C's first checks: both return None and the out array is
    not written (a failure found later, in the output's check, may have written it: on every
    path, as the C function documents)."""
    c, py = pair
    X, V, F = np.array([0.75, 0.0, 0.0]), np.array([np.nan, 0.0, 0.0]), np.zeros(3)
    for m in (c, py):
        out = np.full(3, 7.0)
        assert m._fast["forward_dynamics"](X, V, F, None, None, out) is None
        assert np.array_equal(out, np.full(3, 7.0))


@pytest.mark.parametrize("variant", ["smc", "high_gain", "high_frequency"])
def test_controller_step_same_bits(pair, variant, rng):
    """200 periods from each implementation (step with and without out, step_inputs) give the
    same forces and the same estimate, bit for bit."""
    c, py = pair
    ctrls = [Controller(c, variant), Controller(py, variant), Controller(c, variant)]
    Caller = _fastpath._fastcall.Caller
    assert isinstance(ctrls[0]._step_fast, Caller) and not isinstance(ctrls[1]._step_fast,
                                                                      Caller)
    X = np.array([0.755, 0.02, 0.0])
    X_d, zero = np.array([0.75, 0.0, 0.0]), np.zeros(3)
    out = np.empty(c.n_q)
    for _ in range(200):
        Xdot = rng.uniform(-0.05, 0.05, 3)
        a = ctrls[0].step(X, Xdot, X_d, zero, zero)
        b = ctrls[1].step(X, Xdot, X_d, zero, zero, out=out)
        ctrls[2].inputs[:] = [X, Xdot, X_d, zero, zero]
        d = ctrls[2].step_inputs()
        assert np.array_equal(a, b) and np.array_equal(a, d)
        X = X + 1e-4 * Xdot
    assert np.array_equal(ctrls[0].theta_hat, ctrls[1].theta_hat)
    assert np.array_equal(ctrls[0].theta_hat, ctrls[2].theta_hat)


def test_no_reference_leaks(pair):
    """10,000 calls with and without out, refused and accepted: the arguments' reference
    counts come back to where they were."""
    c, _ = pair
    f = c._fast["inverse_kinematics"]
    X, outs = np.array([0.75, 0.01, 0.0]), (np.empty(c.n_q), np.empty((c.n_q, 3)))
    before = [sys.getrefcount(a) for a in (X, *outs)]
    for _ in range(10_000):
        f(X, None)
        f(X, outs)
        f(X, (outs[0], None))
        f(X.astype(np.float32), None)
        f(X, (outs[0], outs[0]))
    assert [sys.getrefcount(a) for a in (X, *outs)] == before


def test_caller_argument_errors(pair):
    """The Caller refuses what would make it call through a bad pointer or an impossible
    shape, with the argument named; a wrong number of arguments is a TypeError."""
    c, _ = pair
    Caller = _fastpath._fastcall.Caller
    fn = _fastpath.address(c.ffi, c.ffi.addressof(c.lib, "prm_fc_gravity"))
    model = _fastpath.address(c.ffi, c.c_model)
    ok = dict(function=fn, before=(model,), rows=((3,),), shared=((36,), (6,)), outs=((3,),),
              after=(), keep=None, name="gravity")
    Caller(**ok)
    for change, match in [({"function": 0}, "null function"),
                          ({"before": (0,)}, r"before\[0\] is a null pointer"),
                          ({"before": [model]}, "before must be a tuple"),
                          ({"rows": ((0,),)}, r"rows\[0\] has a dimension 0 < 1"),
                          ({"rows": ((1, 1, 1, 1, 1),)}, r"rows\[0\] must be a tuple"),
                          ({"rows": ((3,),) * 13}, "at most 12 shapes"),
                          ({"rows": ((3,),) * 7, "shared": ((3,),) * 6}, "at most 12 inputs"),
                          ({"before": tuple(range(1, 14))}, "at most 12 pointers in before")]:
        with pytest.raises((ValueError, TypeError), match=match):
            Caller(**(ok | change))
    # every pointer fixed (as Controller.step_inputs): True on success, None on a failure
    X, J = np.array([0.75, 0.01, 0.0]), np.empty((c.n_q, c.n_x))
    ptrs = [c.ffi.from_buffer("double[]", a) for a in (X, J)]
    fixed = Caller(_fastpath.address(c.ffi, c.ffi.addressof(c.lib, "prm_fc_jacobian")),
                   (model, *(_fastpath.address(c.ffi, p) for p in ptrs)), (), (), (), (),
                   ptrs, "jacobian")
    assert fixed() is True and np.array_equal(J, c.jacobian(X))
    X[0] = np.nan
    assert fixed() is None
    g = c._fast["gravity"]
    with pytest.raises(TypeError, match="takes 3 inputs"):
        g(np.zeros(3))
    with pytest.raises(TypeError, match="out= only"):
        g(np.zeros(3), None, None, theta=None)
    X = np.array([0.75, 0.0, 0.0])
    assert np.array_equal(g(X, None, None, out=np.empty(3)), g(X, None, None))
    assert "gravity" in repr(g)


class _OlderBuild:
    """A compiled model's lib as an extension built before the prm_fc_ entry points."""

    def __init__(self, lib):
        self._lib = lib

    def __getattr__(self, name):
        if name.startswith("prm_fc_"):
            raise AttributeError(name)
        return getattr(self._lib, name)


def test_an_extension_without_entry_points_takes_the_python_template(pair):
    """A model compiled by an earlier version (in a user's model cache) has no prm_fc_
    functions: its Model and Controller use the Python template, with the same results."""
    c, _ = pair
    b = c.library
    older = Model(library=Library(b.ffi, _OlderBuild(b.lib), b.meta, "older build"))
    assert not _fastpath.has_entry_points(older.library) and not older._fastcall
    X, V = np.array([0.75, 0.02, -0.01]), np.array([0.1, 0.0, 0.2])
    assert np.array_equal(older.bias(X, V), c.bias(X, V))
    ctrl = Controller(older)
    assert not isinstance(ctrl._step_fast, _fastpath._fastcall.Caller)
    assert ctrl._step_inputs_fast is None
    z = np.zeros(3)
    assert np.array_equal(ctrl.step(X, V, X, z, z), Controller(c).step(X, V, X, z, z))
