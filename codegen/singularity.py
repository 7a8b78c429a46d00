"""The singularity kernel: the scaled inverse Jacobian and the limbs' constraint wrenches.

``singularity(X) -> (A, W)`` (emitted as prm_k_singularity; prm_singularity in prm.c turns it
into the measures, docs/design.md):

- A = D_q J0 D_x, the inverse Jacobian qdot = J0 Xdot made dimensionless with the
  characteristic length L (`characteristic_length`): a task coordinate in rad is scaled by
  L (its rate times L is a speed, m/s), an actuated coordinate in rad likewise (a crank's
  rate times L). A parallel (Type II) singularity is where A loses rank: sigma_min(A) = 0.
- W, one row per constraint wrench that a limb's joints transmit to the platform (a force
  or a couple the limb resists whatever its actuator does), [f, m / L] with the moment about
  the platform origin, each row of unit norm. A constraint singularity of a lower-mobility
  robot is where W loses rank below its rank at the home pose (`constraint_rank`).

The constraint wrenches are written per limb type (`CONSTRAINED`): RPS and PRS a force
through the spherical joint along the base revolute axis; SPR a force through the base
spherical joint along the platform revolute axis; RPU that force along the base axis through
the universal joint and a couple along u x v; a planar RRR a force along the plane's normal
and two couples in the plane; a Delta limb two couples normal to its crank axis. The other
limb types (UPS, SPS, RSS, RUS) transmit none; UPU is not modelled (`modelled` is False).
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from .description import Description

#: Limb types whose constraint wrenches are written here (the others transmit none, or, in
#: `UNMODELLED`, are not written).
CONSTRAINED = ("RPS", "PRS", "SPR", "RPU", "RRR", "Delta")
#: Limb types with constraint wrenches this module does not write.
UNMODELLED = ("UPU", "PUS")
#: Below this relative singular value (of the largest) a constraint direction does not count
#: in the rank at the home pose.
RANK_TOL = 1e-8


def characteristic_length(desc: Description) -> float:
    """The length L that makes angles comparable with positions (m): the mean distance of
    the limbs' platform joint centres from the platform frame's origin, or, for a point
    platform (all at the origin), the mean distance of the base joints from the base origin.

    Parameters
    ----------
    desc : Description

    Returns
    -------
    float

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, singularity
    >>> round(singularity.characteristic_length(description.from_config(config.load())), 4)
    0.2
    """
    plat = [math.sqrt(sum(c * c for c in lb.platform)) for lb in desc.limbs]
    L = sum(plat) / len(plat)
    if L > 1e-9:
        return L
    base = [math.sqrt(sum(c * c for c in lb.base)) for lb in desc.limbs]
    return max(sum(base) / len(base), 1.0e-3)


def modelled(desc: Description) -> bool:
    """Whether every limb's constraint wrenches are written (`CONSTRAINED` or none).

    Parameters
    ----------
    desc : Description

    Returns
    -------
    bool
        False if a limb type is in `UNMODELLED`.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, singularity
    >>> singularity.modelled(description.from_config(config.load()))
    True
    """
    return not any(lb.type.name in UNMODELLED for lb in desc.limbs)


def _unit(v: Any) -> Any:
    return v / ca.norm_2(v)


def _perpendicular(u: list[float]) -> tuple[ca.DM, ca.DM]:
    """Two unit vectors normal to u and to each other (constants)."""
    uu = np.asarray(u, dtype=float)
    uu = uu / np.linalg.norm(uu)
    ref = np.eye(3)[int(np.argmin(np.abs(uu)))]
    e1 = np.cross(uu, ref)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(uu, e1)
    return ca.DM(list(e1)), ca.DM(list(e2))


def _axis(v: tuple[float, float, float] | None, limb: str) -> list[float]:
    """A limb's joint axis (the description reader gives every limb type that needs one)."""
    if v is None:
        raise ValueError(f"limb {limb}: its type's constraint wrenches need a joint axis")
    return list(v)


def constraint_wrenches(model: Any) -> list[ca.SX]:
    """Each limb's constraint wrenches [f; m] (6 x 1, moment about the platform origin p).

    Parameters
    ----------
    model : RobotModel
        The symbolic model (`prm_sync.codegen.pipeline.build`).

    Returns
    -------
    list of casadi.SX
        Forces of unit direction and couples of unit moment.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline, singularity
    >>> model = pipeline.build(description.from_config(config.load()), only=("jacobian",))
    >>> len(singularity.constraint_wrenches(model))   # two RPU limbs: 2 each; two SPR: 1
    6
    """
    desc: Description = model.description
    p, R = model.p, model.R
    out: list[ca.SX] = []
    for limb, lk in zip(desc.limbs, model.limbs):
        name = limb.type.name
        top = p + lk.a  # the platform joint centre

        def force(direction: Any, through: Any) -> Any:
            f = _unit(direction)
            return ca.vertcat(f, ca.cross(through - p, f))

        def couple(direction: Any) -> Any:
            return ca.vertcat(ca.SX.zeros(3), _unit(direction))

        if name in ("RPS", "PRS"):
            out.append(force(ca.DM(_axis(limb.base_axis, limb.name)), top))
        elif name == "SPR":
            v = R @ ca.DM(_axis(limb.platform_axis, limb.name))
            out.append(force(v, ca.DM(list(limb.base))))
        elif name == "RPU":
            u = ca.DM(_axis(limb.base_axis, limb.name))
            v = R @ ca.DM(_axis(limb.platform_axis, limb.name))
            out += [force(u, top), couple(ca.cross(u, v))]
        elif name == "RRR":
            n = _axis(limb.base_axis, limb.name)
            e1, e2 = _perpendicular(n)
            out += [force(ca.DM(n), top), couple(e1), couple(e2)]
        elif name == "Delta":
            e1, e2 = _perpendicular(_axis(limb.base_axis, limb.name))
            out += [couple(e1), couple(e2)]
    return out


def scaled(model: Any) -> tuple[ca.SX, ca.SX]:
    """(A, W) of the module docstring: the scaled J0 and the scaled unit constraint wrenches
    (one zero row where there are none, so that the kernel has an output).

    Parameters
    ----------
    model : RobotModel

    Returns
    -------
    tuple of casadi.SX
        A (n_q x n_x) and W (rows x 6).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline, singularity
    >>> model = pipeline.build(description.from_config(config.load()), only=("jacobian",))
    >>> A, W = singularity.scaled(model)
    >>> A.shape, W.shape
    ((4, 3), (6, 6))
    """
    desc: Description = model.description
    L = characteristic_length(desc)
    dx = ca.DM([L if c.unit == "rad" else 1.0 for c in desc.coordinates])
    dq = ca.DM([L if lb.type.rotary else 1.0 for lb in desc.limbs])
    A = ca.diag(dq) @ model.J0 @ ca.diag(1.0 / dx)
    rows = []
    for w in constraint_wrenches(model):
        s = ca.vertcat(w[:3], w[3:] / L)
        rows.append((s / ca.norm_2(s)).T)
    W = ca.vertcat(*rows) if rows else ca.SX.zeros(1, 6)
    return A, W


def n_constraints(model: Any) -> int:
    """The number of constraint wrenches (rows of W that are wrenches; 0 for none).

    Parameters
    ----------
    model : RobotModel

    Returns
    -------
    int

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline, singularity
    >>> model = pipeline.build(description.from_config(config.load()), only=("jacobian",))
    >>> singularity.n_constraints(model)
    6
    """
    return len(constraint_wrenches(model))


def constraint_rank(model: Any, fn: ca.Function) -> int:
    """The rank of W at the home pose: the constraint measure is its rank-th singular value.

    Parameters
    ----------
    model : RobotModel
    fn : casadi.Function
        The ``singularity`` Function (`add_function`).

    Returns
    -------
    int
        0 for a robot without constraint wrenches.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline, singularity
    >>> model = pipeline.build(description.from_config(config.load()), only=("jacobian",))
    >>> singularity.add_function(model)
    >>> singularity.constraint_rank(model, model.functions["singularity"])
    3
    """
    if n_constraints(model) == 0:
        return 0
    W = np.asarray(fn(model.description.home())[1], dtype=float)
    sv = np.linalg.svd(W, compute_uv=False)
    return int(np.sum(sv > RANK_TOL * sv[0]))


def add_function(model: Any) -> None:
    """Add the Function ``singularity`` (X -> A, W) to ``model.functions``.

    Parameters
    ----------
    model : RobotModel
        Changed in place.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import generate, singularity
    >>> _, model, _ = generate.build(config.load())
    >>> A, W = model["singularity"]([0.75, 0.0, 0.0])
    >>> A.shape, W.shape, singularity.constraint_rank(model, model["singularity"])
    ((4, 3), (6, 6), 3)
    """
    A, W = scaled(model)
    model.functions["singularity"] = ca.Function("singularity", [model.X], [A, W], ["X"],
                                                 ["A", "W"], {"cse": True})
