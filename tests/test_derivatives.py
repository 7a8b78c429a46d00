"""The derivative kernels (prm_forward_dynamics_derivatives, prm_actuator_forces_derivatives).

Against finite differences of the compiled model's own forward dynamics and actuator forces
(fourth-order central differences: truncation and rounding near 1e-10 relative), and
against Pinocchio's constrained-dynamics derivatives (computeConstraintDynamicsDerivatives
on the tree of codegen.verify, mapped to the task coordinates:
prm_sync.codegen.verify_derivatives) on the 2RPU-2SPR (redundant welded closures), the 6-UPS
(spherical closures) and the rotary 6-RSS, to 1e-8.
"""

from __future__ import annotations

import numpy as np
import pytest
from example_robots import robot

from prm_sync import ModelError, Status
from prm_sync.codegen import verify_derivatives

ROBOTS = ("2rpu_2spr", "6ups", "6rss")
N_STATES = 3


def _states(name: str, n: int = N_STATES, seed: int = 7):
    cfg, model, sym = robot(name)
    X, Xdot, tau_a = verify_derivatives.states(sym.description, n, seed)
    F = np.einsum("nqx,nq->nx", model.jacobian(X), tau_a)  # F_X = J0^T tau_a
    return model, sym, X, Xdot, F, tau_a


def _central(f, x: np.ndarray, h: float) -> np.ndarray:
    """df/dx by the fourth-order central difference, one column per entry of x."""
    cols = []
    for e in np.eye(len(x)) * h:
        cols.append((-f(x + 2 * e) + 8 * f(x + e) - 8 * f(x - e) + f(x - 2 * e)) / (12 * h))
    return np.column_stack(cols)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.mark.parametrize("name", ROBOTS)
def test_equal_to_finite_differences(name):
    model, _, X, Xdot, F, _ = _states(name)
    for x, xd, f in zip(X, Xdot, F):
        dX, dXdot, dF, Xddot = model.forward_dynamics_derivatives(x, xd, f)
        assert np.array_equal(Xddot, model.forward_dynamics(x, xd, f)) or \
            _rel(Xddot, model.forward_dynamics(x, xd, f)) < 1e-13
        assert _rel(dX, _central(lambda v: model.forward_dynamics(v, xd, f), x, 1e-4)) < 1e-7
        assert _rel(dXdot, _central(lambda v: model.forward_dynamics(x, v, f), xd, 1e-3)) < 1e-7
        # linear in F: the difference is exact up to rounding
        assert _rel(dF, _central(lambda v: model.forward_dynamics(x, xd, v), f, 1.0)) < 1e-9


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
        assert _rel(Xddot, p_Xddot) < 1e-9
        assert _rel(dX_tau, p_dX) < 1e-8
        assert _rel(dXdot, p_dXdot) < 1e-8
        assert _rel(dtau, p_dtau) < 1e-8


def test_batch_equals_single():
    model, _, X, Xdot, F, _ = _states("2rpu_2spr", n=4)
    batch = model.forward_dynamics_derivatives(X, Xdot, F)
    assert batch.dXddot_dX.shape == (4, 3, 3) and batch.Xddot.shape == (4, 3)
    for i in range(4):
        one = model.forward_dynamics_derivatives(X[i], Xdot[i], F[i])
        for a, b in zip(one, batch):
            np.testing.assert_array_equal(a, b[i])
    # a single state broadcasts over a batch, like forward_dynamics
    wide = model.forward_dynamics_derivatives(X[0], Xdot, F[0])
    assert wide.dXddot_dXdot.shape == (4, 3, 3)


def test_theta_and_wrench():
    """theta and the wrench enter as in forward_dynamics (the wrench's -J_p^T w depends on X)."""
    model, _, X, Xdot, F, _ = _states("2rpu_2spr", n=1)
    x, xd, f = X[0], Xdot[0], F[0]
    theta = model.theta * 1.3
    wrench = np.array([5.0, -3.0, 20.0, 1.0, 2.0, -0.5])
    dX, dXdot, dF, Xddot = model.forward_dynamics_derivatives(x, xd, f, theta, wrench)
    fd = model.forward_dynamics
    assert _rel(Xddot, fd(x, xd, f, theta, wrench)) < 1e-13
    assert _rel(dX, _central(lambda v: fd(v, xd, f, theta, wrench), x, 1e-4)) < 1e-7
    assert _rel(dF, np.linalg.inv(model.mass_matrix(x, theta))) < 1e-12
    plain = model.forward_dynamics_derivatives(x, xd, f)
    assert _rel(plain.dXddot_dX, dX) > 1e-3  # theta and the wrench were not ignored


@pytest.mark.parametrize("name", ("2rpu_2spr", "6rss"))
def test_actuator_forces_derivatives(name):
    model, _, X, _, F, _ = _states(name)
    for x, f in zip(X, F):
        dX, dF, tau_a = model.actuator_forces_derivatives(x, f)
        np.testing.assert_allclose(tau_a, model.actuator_forces(x, f), rtol=1e-13, atol=1e-12)
        assert _rel(dX, _central(lambda v: model.actuator_forces(v, f), x, 1e-4)) < 1e-7
        assert _rel(dF, _central(lambda v: model.actuator_forces(x, v), f, 1.0)) < 1e-9
        np.testing.assert_allclose(model.jacobian(x).T @ dF, np.eye(len(x)), atol=1e-12)


def test_statuses_as_forward_dynamics():
    """The checks of prm_forward_dynamics: the same status and a message naming the value."""
    model = robot("2rpu_2spr")[1]
    x, xd, f = np.array([0.75, 0.0, 0.0]), np.zeros(3), np.array([90.0, 0.0, 0.0])
    bad_theta = model.theta.copy()
    bad_theta[0] = -100.0  # a negative platform mass: M indefinite
    cases = [((np.array([0.75, np.nan, 0.0]), xd, f), Status.ERR_NONFINITE),
             ((x, xd, f, bad_theta), Status.ERR_ILL_CONDITIONED),
             ((np.array([0.75, 1.6, 0.0]), xd, f), Status.ERR_SINGULAR_ALPHA),
             ((np.array([5.0, 0.0, 0.0]), xd, f), None)]
    for args, status in cases:
        try:
            model.forward_dynamics(*args)
            expected = None
        except ModelError as exc:
            expected = exc.status
        assert expected == status
        if status is None:
            model.forward_dynamics_derivatives(*args)
            continue
        with pytest.raises(ModelError) as info:
            model.forward_dynamics_derivatives(*args)
        assert info.value.status == status
        assert "forward_dynamics_derivatives" in str(info.value)
    with pytest.raises(ModelError, match="Xdot"):
        model.forward_dynamics_derivatives(x, [0.0, 0.0], f)


def test_c_null_pointers():
    model = robot("2rpu_2spr")[1]
    ffi, lib = model.ffi, model.lib
    x = ffi.new("double[3]", [0.75, 0.0, 0.0])
    out = [ffi.new("double[9]") for _ in range(3)]
    ok = lib.prm_forward_dynamics_derivatives(model.c_model, x, x, x, ffi.NULL, ffi.NULL,
                                              *out, ffi.NULL)
    assert ok == Status.OK
    assert lib.prm_forward_dynamics_derivatives(model.c_model, x, x, x, ffi.NULL, ffi.NULL,
                                                out[0], ffi.NULL, out[2], ffi.NULL) \
        == Status.ERR_NULL
    assert lib.prm_actuator_forces_derivatives(model.c_model, x, ffi.NULL, out[0], out[1],
                                               ffi.NULL, ffi.NULL) == Status.ERR_NULL
