"""The checks of a model built from a description (docs/robots.md, "Checks"): the joints close
the loop for the platform pose at the home pose and at random poses of the workspace, nothing
that must stay away from zero comes near it, and the actuators drive the pose (mobility).
`prm_sync.codegen.pipeline.build` runs them before it returns a model; a description that
fails is refused with a `DescriptionError` naming the limb and the pose.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .description import Description, DescriptionError
from .joints import limb_kinematics
from .symbolic import skew

if TYPE_CHECKING:
    from .pipeline import RobotModel

CHECK_STATES = 40  # random workspace poses at which the loop closure is checked
CHECK_SEED = 20260
CLOSURE_TOL = 1e-9  # |condition| (a cosine) accepted as zero
REGULAR_MIN = 1e-3  # smallest |value| of a quantity that must stay away from zero
RANK_TOL = 1e-8  # relative singular value counted as zero in the mobility check



def workspace_states(desc: Description, n: int, seed: int) -> NDArray[np.float64]:
    """Random poses, uniform in the description's coordinate ranges.

    Parameters
    ----------
    desc : Description
    n : int
        Number of poses.
    seed : int

    Returns
    -------
    ndarray, shape (n, n_x)

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> from prm_sync.codegen.closure import workspace_states
    >>> workspace_states(desc, 5, 0).shape
    (5, 3)
    """
    rng = np.random.default_rng(seed)
    lo = np.array([c.lower for c in desc.coordinates], dtype=np.float64)
    hi = np.array([c.upper for c in desc.coordinates], dtype=np.float64)
    return lo + (hi - lo) * rng.uniform(size=(n, desc.n_x))


def _fmt(x: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in x) + "]"


def check_description(m: RobotModel) -> None:
    """Check that the joints close the loop over the workspace (docs/robots.md, "Checks").

    Also that nothing is singular, the home pose is within the strokes, and the actuators
    determine the pose.

    Parameters
    ----------
    m : RobotModel
        A model of `build`.

    Raises
    ------
    DescriptionError
        Naming the limb, field and reason of the first failure.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> from prm_sync.codegen import pipeline
    >>> model = pipeline.build(desc)
    >>> pipeline.check_description(model)        # the 2RPU-2SPR passes
    """
    desc = m.description
    states = np.vstack([np.array(desc.home())[None, :],
                        workspace_states(desc, CHECK_STATES, CHECK_SEED)])
    # The rotation of a `matrix` pose must be a rotation.
    if desc.matrix is not None:
        f = ca.Function("RtR", [m.X], [m.R.T @ m.R - ca.DM.eye(3), ca.det(m.R)])
        for x in states:
            E, det = (np.array(o, float) for o in f(x))
            if np.max(np.abs(E)) > 1e-9 or det.item() < 0:
                raise DescriptionError(desc.source, "pose.matrix", "R(X) is not a rotation "
                                       f"(|R^T R - I| = {np.max(np.abs(E)):.3g}, det = "
                                       f"{det.item():.3g} at X = {_fmt(x)})")
    for limb, lk in zip(desc.limbs, m.limbs):
        # (real before regular: where no real solution exists the rest is NaN)
        groups = [("conditions", lk.conditions), ("real", lk.real), ("regular", lk.regular)]
        exprs = [e for _, items in groups for _, e, _ in items]
        if not exprs:
            continue
        f = ca.Function("c", [m.X], [ca.vertcat(*exprs)])
        for x in states:
            values = np.array(f(x), float).ravel()
            k = 0
            for kind, items in groups:
                for fld, _, reason in items:
                    v = values[k]
                    k += 1
                    bad = (not np.isfinite(v)
                           or (kind == "conditions" and abs(v) > CLOSURE_TOL)
                           or (kind == "regular" and abs(v) < REGULAR_MIN)
                           or (kind == "real" and v < 0))
                    if bad:
                        raise DescriptionError(
                            desc.source, fld, f"the joints cannot close the loop: {reason} "
                            f"(value {v:.3g} at X = {_fmt(x)})" if kind != "regular"
                            else f"{reason} (value {v:.3g} at X = {_fmt(x)})",
                            limb=limb.name)
    # The actuated coordinates at the home pose are inside their strokes.
    qf = ca.Function("q", [m.X], [m.q])
    q_home = np.array(qf(states[0]), float).ravel()
    for limb, qv in zip(desc.limbs, q_home):
        if not limb.stroke[0] <= qv <= limb.stroke[1]:
            raise DescriptionError(desc.source, "stroke", f"at the home pose the actuated "
                                   f"coordinate is {qv:.6g} {limb.type.unit}, outside the "
                                   f"stroke [{limb.stroke[0]:g}, {limb.stroke[1]:g}]",
                                   limb=limb.name)
    # The passive joints are within their limits at the home pose (the limits' margins).
    for limb, lk in zip(desc.limbs, m.limbs):
        if not lk.limits:
            continue
        f = ca.Function("limits", [m.X], [ca.vertcat(*[e for _, e, _ in lk.limits])])
        for (fld, _, reason), v in zip(lk.limits, np.array(f(states[0]), float).ravel()):
            if not v >= 0:
                raise DescriptionError(desc.source, fld, f"at the home pose {reason} "
                                       f"(margin {v:.3g})", limb=limb.name)
    _check_mobility(m, states)


def constraint_gradients(m: RobotModel) -> ca.Function:
    """The gradient of every loop-closure condition with respect to a platform twist.

    Parameters
    ----------
    m : RobotModel

    Returns
    -------
    casadi.Function
        X -> G (c x 6): with respect to a twist [dp; dphi] of the platform (fixed frame), at
        the pose of X. Its null space is the motion that the passive joints allow the
        platform.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> from prm_sync.codegen import pipeline
    >>> model = pipeline.build(desc)
    >>> G = pipeline.constraint_gradients(model)(desc.home())
    >>> G.shape
    (6, 6)
    """
    desc = m.description
    delta = ca.SX.sym("delta", 6)
    p = m.p + delta[:3]
    R = (ca.SX.eye(3) + skew(delta[3:])) @ m.R
    rows = []
    for limb in desc.limbs:
        lk = limb_kinematics(limb, p, R)
        rows += [e for _, e, _ in lk.conditions]
    if not rows:
        return ca.Function("G", [m.X], [ca.DM.zeros(0, 6)])
    G = ca.jacobian(ca.vertcat(*rows), delta)
    G = ca.substitute(G, delta, ca.DM.zeros(6))
    return ca.Function("G", [m.X], [G])


def point_platform(desc: Description) -> bool:
    """Whether the platform is a point of a planar robot: every limb a planar RRR joined to it
    at the platform frame's origin, and the platform's centre there (its turn about the normal
    is decoupled: docs/robots.md section 2).

    Parameters
    ----------
    desc : Description

    Returns
    -------
    bool

    Examples
    --------
    >>> from importlib import resources
    >>> from prm_sync.codegen import description
    >>> from prm_sync.codegen.closure import point_platform
    >>> robots = resources.files("prm_sync.examples") / "robots"
    >>> point_platform(description.load(robots / "fivebar.toml"))
    True
    >>> point_platform(description.load(robots / "4rrr.toml"))
    False
    """
    return (all(limb.type.chain == "planar" and not any(limb.platform) for limb in desc.limbs)
            and not any(desc.platform.com))


def _rank(A: np.ndarray) -> int:
    if A.size == 0:
        return 0
    sv = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(sv > RANK_TOL * max(sv[0], 1e-300)))


def _check_mobility(m: RobotModel, states: np.ndarray) -> None:
    desc = m.description
    n = desc.n_x
    G_f = constraint_gradients(m)
    point = point_platform(desc)
    f = ca.Function("k", [m.X], [m.J_p, m.J_q, m.J0])
    for x in states:
        G = np.array(G_f(x), float)
        J_p, J_q, J0 = (np.array(o, float) for o in f(x))
        if _rank(J_p) != n:
            raise DescriptionError(desc.source, "pose", f"the platform pose does not depend on "
                                   f"the {n} task coordinates independently (rank of dp, "
                                   f"dR / dX is {_rank(J_p)} at X = {_fmt(x)})")
        # A point platform of a planar robot (every limb's revolute at the platform origin,
        # the platform's centre there): its turn about the normal is decoupled (no joint or
        # gravity has a moment about it) and taken as zero, as an SPS rod's spin.
        twist = 5 if point else 6
        G, J_q = G[:, :twist], J_q[:, :twist]
        free = twist - _rank(G)
        if free != n:
            raise DescriptionError(desc.source, "pose", f"the limbs' passive joints leave the "
                                   f"platform {free} degrees of freedom, but the description "
                                   f"has {n} task coordinates (at X = {_fmt(x)}): the pose "
                                   "expressions fix motions that no joint constrains"
                                   + (" (RSS, RUS, SPS and UPS limbs constrain no motion: six of "
                                      "them need six task coordinates)" if all(
                                          limb.type.platform == "S" and limb.type.base in "US"
                                          or limb.type.chain in ("rod", "universal")
                                          for limb in desc.limbs) else "")
                                   if free > n else "the joints constrain motions that the "
                                   "pose expressions allow")
        if _rank(np.vstack([G, J_q])) != twist or _rank(J0) != n:
            raise DescriptionError(desc.source, "limbs", "the actuators do not determine the "
                                   f"platform pose (rank of J0 is {_rank(J0)} of {n} at "
                                   f"X = {_fmt(x)})")


# --------------------------------------------------------------------------------------------

def sampler(desc: Description) -> Callable[[np.random.Generator, int], NDArray[np.float64]]:
    """Random poses of the workspace, for `prm_sync.codegen.base_parameters.compute`.

    Parameters
    ----------
    desc : Description

    Returns
    -------
    callable
        ``sample(rng, n)`` -> ndarray of shape (n, n_x).

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> from prm_sync.codegen.pipeline import sampler
    >>> sampler(desc)(np.random.default_rng(0), 4).shape
    (4, 3)
    """
    # One coordinate after the other, as the 2RPU-2SPR's own sampler draws them.
    return lambda rng, n: np.column_stack([rng.uniform(c.lower, c.upper, n)
                                           for c in desc.coordinates])
