"""The derivative kernels (prm_forward_dynamics_derivatives, prm_actuator_forces_derivatives).

Models generated with the option (``generate.build(cfg, derivatives=True)``, as
``prm-sync generate --derivatives``) of the built-in 2RPU-2SPR and of the 3-RPS of
examples/robots/, compiled once into build/test-models/ (tests/example_robots.py): the
built-in's forward-dynamics derivative kernel is one function, the 3-RPS's is emitted in two
parts with a wrapper (as a kernel above codegen.derivatives.SPLIT_OPS is, the 6-UPS's: its
split is forced here, `SPLIT`), so both emissions are tested. (The 6-UPS with its
derivatives takes 75 s of CPU to compile, too much of the suite's budget; its figures are
benchmarks/derivatives.py's.) Compared
against

- finite differences of the compiled model's own forward dynamics and actuator forces: the
  fourth-order central difference (f(x-2h) - 8 f(x-h) + 8 f(x+h) - f(x+2h)) / 12h with h =
  1e-3 for X (m, rad) and Xdot (m/s, rad/s), whose truncation (h^4 f^(5)/30) and rounding
  (about 1e-16 |f| / h) stay near 1e-11 relative here, and h = 1 N for F_X (Xddot is affine in
  F_X: the difference is exact up to rounding);
- Pinocchio's constrained-dynamics derivatives, ``computeConstraintDynamicsDerivatives``
  after ``constraintDynamics`` on the tree of codegen.verify, mapped to the task coordinates
  (prm_sync.codegen.verify_derivatives): it gives d qddot / d(q, v, tau) of the tree at fixed
  joint torques, so the comparison is of dXddot/dX at fixed tau_a (the model's dXddot/dX at
  fixed F_X plus M^-1 d(J0^T tau_a)/dX), dXddot/dXdot and dXddot/dtau_a = M^-1 J0^T;

to 1e-8 (largest entry's difference over the largest entry).
"""

from __future__ import annotations

import json
from importlib import resources

import numpy as np
import pytest
from example_robots import CONFIGS, compiled

from prm_sync import Model, ModelError, Status, config
from prm_sync.codegen import derivatives as derivative_kernels
from prm_sync.codegen import generate, verify_derivatives

ROBOTS = ("2rpu_2spr", "3rps")
#: Robots whose forward-dynamics derivative kernel is emitted in two parts whatever its size.
SPLIT = {"3rps"}
N_STATES = 3
#: The steps of the central differences (module docstring).
H_STATE, H_FORCE = 1e-3, 1.0
TOL = 1e-8
_MODELS: dict[str, tuple] = {}


def derivative_model(name: str) -> tuple:
    """(Model, symbolic model) of an example robot generated with the derivative kernels."""
    if name not in _MODELS:
        cfg = config.load(CONFIGS[name])
        built = generate.build(cfg, derivatives=True)
        with pytest.MonkeyPatch.context() as patch:
            if name in SPLIT:  # the kernel in two parts (codegen.generate reads SPLIT_OPS)
                patch.setattr(derivative_kernels, "SPLIT_OPS", 0)
                files, _ = generate.render(cfg, built)
                assert "SPLIT_OPS" in files["prm_kernels.c"], "the kernel was not split"
            # "derivatives_" first: the store's stale-build cleanup globs "<robot>-*"
            library = compiled(cfg, f"derivatives_{name}", built)
        _MODELS[name] = (Model(cfg, library=library), built[1])
    return _MODELS[name]


def _states(name: str, n: int = N_STATES, seed: int = 7):
    model, sym = derivative_model(name)
    X, Xdot, tau_a = verify_derivatives.states(sym.description, n, seed)
    # pulled towards home by 10 %: the differences' X +- 2h stay inside a workspace box
    home = np.asarray(sym.description.home(), float)
    X = home + 0.9 * (X - home)
    F = np.einsum("nqx,nq->nx", model.jacobian(X), tau_a)  # F_X = J0^T tau_a
    return model, sym, X, Xdot, F, tau_a


def _central(f, x: np.ndarray, h: float) -> np.ndarray:
    """df/dx by the fourth-order central difference, one column per entry of x."""
    cols = []
    for e in np.eye(len(x)) * h:
        cols.append((-f(x + 2 * e) + 8 * f(x + e) - 8 * f(x - e) + f(x - 2 * e)) / (12 * h))
    return np.column_stack(cols)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(np.asarray(a) - b).max() / np.abs(b).max())


@pytest.mark.parametrize("name", ROBOTS)
def test_equal_to_finite_differences(name):
    model, _, X, Xdot, F, _ = _states(name)
    fd = model.forward_dynamics
    for x, xd, f in zip(X, Xdot, F):
        dX, dXdot, dF, Xddot = model.forward_dynamics_derivatives(x, xd, f)
        np.testing.assert_array_equal(Xddot, fd(x, xd, f))  # the same path as forward_dynamics
        assert _rel(dX, _central(lambda v, xd=xd, f=f: fd(v, xd, f), x, H_STATE)) < TOL
        assert _rel(dXdot, _central(lambda v, x=x, f=f: fd(x, v, f), xd, H_STATE)) < TOL
        assert _rel(dF, _central(lambda v, x=x, xd=xd: fd(x, xd, v), f, H_FORCE)) < TOL
        assert np.abs(dXdot).max() > 0 and np.abs(dX).max() > 0  # not trivially zero


@pytest.mark.parametrize("name", ROBOTS)
def test_equal_to_pinocchio(name):
    pytest.importorskip("pinocchio")
    from prm_sync.codegen import verify

    model, sym, X, Xdot, F, tau_a = _states(name)
    ref = verify_derivatives.TaskDerivatives(sym, verify.PinocchioReference(sym))
    for x, xd, f, t in zip(X, Xdot, F, tau_a):
        dX, dXdot, dF, Xddot = model.forward_dynamics_derivatives(x, xd, f)
        p_Xddot, p_dX, p_dXdot, p_dtau = ref(x, xd, t)
        dX_tau, dtau = ref.task_at_fixed_forces(x, t, dX, dF)  # tau_a held, as Pinocchio's
        assert _rel(Xddot, p_Xddot) < TOL
        assert _rel(dX_tau, p_dX) < TOL
        assert _rel(dXdot, p_dXdot) < TOL
        assert _rel(dtau, p_dtau) < TOL


def test_batch_equals_single():
    model, _, X, Xdot, F, _ = _states("3rps", n=4)
    nx, nq = model.n_x, model.n_q
    batch = model.forward_dynamics_derivatives(X, Xdot, F)
    assert batch.dXddot_dX.shape == (4, nx, nx) and batch.Xddot.shape == (4, nx)
    forces = model.actuator_forces_derivatives(X, F)
    assert forces.dtau_dX.shape == (4, nq, nx)
    for i in range(4):
        for one, many in ((model.forward_dynamics_derivatives(X[i], Xdot[i], F[i]), batch),
                          (model.actuator_forces_derivatives(X[i], F[i]), forces)):
            for a, b in zip(one, many):
                np.testing.assert_array_equal(a, b[i])
    # a single state broadcasts over a batch, like forward_dynamics
    wide = model.forward_dynamics_derivatives(X[0], Xdot, F[0])
    assert wide.dXddot_dXdot.shape == (4, nx, nx)
    np.testing.assert_array_equal(wide.dXddot_dXdot[2],
                                  model.forward_dynamics_derivatives(X[0], Xdot[2],
                                                                     F[0]).dXddot_dXdot)


def test_theta_and_wrench():
    """theta and the wrench enter as in forward_dynamics (the wrench's -J_p^T w depends on X)."""
    model, _, X, Xdot, F, _ = _states("2rpu_2spr", n=1)
    x, xd, f = X[0], Xdot[0], F[0]
    theta = model.theta * 1.3
    wrench = np.array([5.0, -3.0, 20.0, 1.0, 2.0, -0.5])
    dX, dXdot, dF, Xddot = model.forward_dynamics_derivatives(x, xd, f, theta, wrench)
    fd = model.forward_dynamics
    np.testing.assert_array_equal(Xddot, fd(x, xd, f, theta, wrench))
    assert _rel(dX, _central(lambda v: fd(v, xd, f, theta, wrench), x, H_STATE)) < TOL
    assert _rel(dXdot, _central(lambda v: fd(x, v, f, theta, wrench), xd, H_STATE)) < TOL
    assert _rel(dF, np.linalg.inv(model.mass_matrix(x, theta))) < 1e-12
    plain = model.forward_dynamics_derivatives(x, xd, f)
    assert _rel(plain.dXddot_dX, dX) > 1e-3  # theta and the wrench were not ignored


@pytest.mark.parametrize("name", ROBOTS)
def test_actuator_forces_derivatives(name):
    model, _, X, _, F, _ = _states(name)
    for x, f in zip(X, F):
        dX, dF, tau_a = model.actuator_forces_derivatives(x, f)
        np.testing.assert_allclose(tau_a, model.actuator_forces(x, f), rtol=1e-13, atol=1e-12)
        assert _rel(dX, _central(lambda v, f=f: model.actuator_forces(v, f), x, H_STATE)) < TOL
        assert _rel(dF, _central(lambda v, x=x: model.actuator_forces(x, v), f, H_FORCE)) < TOL
        np.testing.assert_allclose(model.jacobian(x).T @ dF, np.eye(len(x)), atol=1e-12)


def test_statuses_as_forward_dynamics():
    """The checks of prm_forward_dynamics: the same status and a message naming the value."""
    model = derivative_model("2rpu_2spr")[0]
    x, xd, f = np.array([0.75, 0.0, 0.0]), np.zeros(3), np.array([90.0, 0.0, 0.0])
    bad_theta = model.theta.copy()
    bad_theta[0] = -100.0  # a negative platform mass: M indefinite
    cases = [((np.array([0.75, np.nan, 0.0]), xd, f), Status.ERR_NONFINITE),
             ((x, xd, f, bad_theta), Status.ERR_ILL_CONDITIONED),
             ((np.array([0.75, 1.6, 0.0]), xd, f), Status.ERR_SINGULAR_ALPHA)]
    for args, status in cases:
        with pytest.raises(ModelError) as plain:
            model.forward_dynamics(*args)
        assert plain.value.status == status
        with pytest.raises(ModelError) as info:
            model.forward_dynamics_derivatives(*args)
        assert info.value.status == status
        assert "forward_dynamics_derivatives" in str(info.value)
    with pytest.raises(ModelError, match="Xdot"):
        model.forward_dynamics_derivatives(x, [0.0, 0.0], f)


def test_c_null_pointers():
    model = derivative_model("2rpu_2spr")[0]
    ffi, lib = model.ffi, model.lib
    x = ffi.new("double[3]", [0.75, 0.0, 0.0])
    out = [ffi.new("double[9]") for _ in range(3)]
    assert lib.prm_forward_dynamics_derivatives(model.c_model, x, x, x, ffi.NULL, ffi.NULL,
                                                *out, ffi.NULL) == Status.OK
    assert lib.prm_forward_dynamics_derivatives(model.c_model, x, x, x, ffi.NULL, ffi.NULL,
                                                out[0], ffi.NULL, out[2], ffi.NULL) \
        == Status.ERR_NULL
    assert lib.prm_actuator_forces_derivatives(model.c_model, x, ffi.NULL, out[0], out[1],
                                               ffi.NULL, ffi.NULL) == Status.ERR_NULL


def test_without_the_option_unsupported():
    """A model generated without --derivatives (the built-in one): PRM_ERR_UNSUPPORTED from
    C, and a ModelError naming the option from Python."""
    model = Model()
    assert not model.library.meta.HAS_DERIVATIVES
    assert "forward_dynamics_derivatives" not in model.library.meta.SIGNATURES
    x = [0.75, 0.0, 0.0]
    for call in (lambda: model.forward_dynamics_derivatives(x, [0, 0, 0], [90.0, 0, 0]),
                 lambda: model.actuator_forces_derivatives(x, [90.0, 0, 0])):
        with pytest.raises(ModelError, match="--derivatives") as info:
            call()
        assert info.value.status == Status.ERR_UNSUPPORTED
    ffi, lib = model.ffi, model.lib
    xs = ffi.new("double[3]", x)
    out = [ffi.new("double[9]") for _ in range(3)]
    assert lib.prm_forward_dynamics_derivatives(model.c_model, xs, xs, xs, ffi.NULL, ffi.NULL,
                                                *out, ffi.NULL) == Status.ERR_UNSUPPORTED
    tau = [ffi.new("double[12]") for _ in range(2)]
    assert lib.prm_actuator_forces_derivatives(model.c_model, xs, xs, *tau, ffi.NULL,
                                               ffi.NULL) == Status.ERR_UNSUPPORTED
    assert lib.PRM_HAS_DERIVATIVES == 0


def test_generation_records_the_option():
    """prm_meta.json's HAS_DERIVATIVES and prm_config.h's PRM_HAS_DERIVATIVES follow the
    option; the kernels are emitted only with it (the built-in generated/ is made without)."""
    model = derivative_model("2rpu_2spr")[0]
    assert model.library.meta.HAS_DERIVATIVES and model.lib.PRM_HAS_DERIVATIVES == 1
    assert "forward_dynamics_derivatives" in model.library.meta.OPS
    package = resources.files("prm_sync.generated")
    meta = json.loads(package.joinpath("prm_meta.json").read_text())
    assert meta["HAS_DERIVATIVES"] is False and "forward_dynamics_derivatives" not in meta["OPS"]
    assert "#define PRM_HAS_DERIVATIVES 0" in package.joinpath("prm_config.h").read_text()
    assert "prm_k_forward_dynamics_derivatives" not in \
        package.joinpath("prm_kernels.c").read_text()
