"""The joints' positions at a pose: the kernel ``joint_points(X)`` that draws a mechanism.

For any description, the points of the mechanism in the fixed frame (m) at the pose X, from the
limbs' own kinematics (`prm_sync.codegen.joints.limb_kinematics`): the platform origin p, then
per limb, base side first,

- a prismatic limb (RPU, SPR, UPS, RPS, UPU, SPS): its base joint b and its platform joint
  P = p + R a_A, joined by the actuated limb;
- a slider limb (PRS, PUS): the slider's origin b, the slider joint c = b + q e and P (the
  slider moves along b-c, the link joins c to P);
- a rotary limb (RSS, RUS, RRR): the crank's axis point b, the elbow c = b + arm r(q) and P
  (crank b-c, rod or link c-P);
- a Delta limb: b, the elbow c, the rods' ends c +- w/2 u at the elbow and P +- w/2 R e_A at
  the platform (the crank b-c, two rods, and the short bars between each pair of ends), and
  P, the midpoint of the platform's pair.

`table` names them (the metadata's JOINT_POINTS and JOINT_LINKS, read by `prm_sync.drawing`);
`add_function` adds the Function ``joint_points`` (n_points x 3, one row per point) that the
generator emits to C (``prm_joint_points``), so that a drawing uses the generated kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca

from .joints import rotate

if TYPE_CHECKING:
    from .description import Description
    from .pipeline import RobotModel

#: What a point is: the platform origin, a base-side joint, a slider's joint, a crank's end
#: (a Delta's: the midpoint of its rods' elbow ends), a rod's end, a platform joint.
POINT_KINDS = ("origin", "base", "slider", "elbow", "elbow_a", "elbow_b", "platform",
               "platform_a", "platform_b")
#: What a link between two points is: an actuated prismatic limb, a slider's travel, a
#: fixed-length link or rod, a crank, the bar between a Delta's two rod ends.
LINK_KINDS = ("limb", "slider", "link", "crank", "rod", "axle")
#: The joint at a point: a revolute, universal or spherical joint, or none ("").
JOINTS = ("R", "U", "S", "")


@dataclass(frozen=True)
class JointPoint:
    """One point of `table`: its name, limb, kind and the joint there.

    Parameters
    ----------
    name : str
        "platform" for the origin, else "<limb>.<kind>".
    limb : str
        The limb's name ("" for the platform origin).
    kind : str
        One of `POINT_KINDS`.
    joint : str
        One of `JOINTS`: "R", "U", "S" or "" (no joint: the platform origin, a slider's
        origin, a Delta's crank end and platform midpoint).

    Examples
    --------
    >>> from prm_sync.codegen.joint_points import JointPoint
    >>> JointPoint("1.base", "1", "base", "S").as_list()
    ['1.base', '1', 'base', 'S']
    """

    name: str
    limb: str
    kind: str
    joint: str

    def as_list(self) -> list[str]:
        """[name, limb, kind, joint], as prm_meta.json stores it.

        Returns
        -------
        list of str

        Examples
        --------
        >>> from prm_sync.codegen.joint_points import JointPoint
        >>> JointPoint("platform", "", "origin", "").as_list()
        ['platform', '', 'origin', '']
        """
        return [self.name, self.limb, self.kind, self.joint]


def _limb_points(desc: Description) -> list[list[tuple[str, str]]]:
    """Per limb, its (kind, joint) points in order, base side first."""
    out = []
    for limb in desc.limbs:
        t = limb.type
        if t.chain == "parallelogram":
            out.append([("base", "R"), ("elbow", ""), ("elbow_a", "S"), ("elbow_b", "S"),
                        ("platform", ""), ("platform_a", "S"), ("platform_b", "S")])
        elif t.rotary:
            elbow = {"planar": "R", "universal": "U"}.get(t.chain, "S")
            out.append([("base", "R"), ("elbow", elbow), ("platform", t.platform)])
        elif t.slider:
            out.append([("base", ""), ("slider", t.base), ("platform", t.platform)])
        else:
            out.append([("base", t.base), ("platform", t.platform)])
    return out


def _limb_links(kinds: list[str], chain: str) -> list[tuple[str, str, str]]:
    """One limb's links (from kind, to kind, link kind), from its point kinds."""
    if "elbow_a" in kinds:  # a Delta's crank, two rods and the bars between their ends
        return [("base", "elbow", "crank"), ("elbow_a", "elbow_b", "axle"),
                ("elbow_a", "platform_a", "rod"), ("elbow_b", "platform_b", "rod"),
                ("platform_a", "platform_b", "axle")]
    if "elbow" in kinds:
        return [("base", "elbow", "crank"),
                ("elbow", "platform", "link" if chain == "planar" else "rod")]
    if "slider" in kinds:
        return [("base", "slider", "slider"), ("slider", "platform", "link")]
    return [("base", "platform", "limb")]


def table(desc: Description) -> tuple[list[JointPoint], list[tuple[int, int, str]]]:
    """The points of ``joint_points`` and the links between them.

    Parameters
    ----------
    desc : Description

    Returns
    -------
    points : list of JointPoint
        In the order of the kernel's rows: the platform origin, then each limb's points.
    links : list of (int, int, str)
        (from point, to point, kind of `LINK_KINDS`).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> from prm_sync.codegen.joint_points import table
    >>> points, links = table(description.from_config(config.load()))   # the 2RPU-2SPR
    >>> [p.name for p in points[:3]], links[0]
    (['platform', '1.base', '1.platform'], (1, 2, 'limb'))
    """
    points = [JointPoint("platform", "", "origin", "")]
    links: list[tuple[int, int, str]] = []
    for limb, kinds in zip(desc.limbs, _limb_points(desc)):
        index = {}
        for kind, joint in kinds:
            index[kind] = len(points)
            points.append(JointPoint(f"{limb.name}.{kind}", limb.name, kind, joint))
        for a, b, what in _limb_links([k for k, _ in kinds], limb.type.chain):
            links.append((index[a], index[b], what))
    return points, links


def expressions(model: RobotModel) -> ca.SX:
    """The points of `table` as functions of the model's X (n_points x 3, fixed frame, m).

    Parameters
    ----------
    model : RobotModel
        Its limbs' kinematics (`prm_sync.codegen.pipeline.build`).

    Returns
    -------
    casadi.SX, n_points x 3

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> from prm_sync.codegen.joint_points import expressions
    >>> m = pipeline.build(description.from_config(config.load()), only=())
    >>> P = ca.Function("P", [m.X], [expressions(m)])([0.75, 0.0, 0.0]).full()
    >>> P.shape, (P[0] + 0.0).tolist()                   # 1 + 4 limbs x 2, the origin p
    ((9, 3), [0.0, 0.0, 0.75])
    """
    desc = model.description
    rows = [model.p.T]
    for limb, lk, kinds in zip(desc.limbs, model.limbs, _limb_points(desc)):
        top = model.p + lk.a  # the platform joint centre
        at = {"base": ca.SX(ca.DM(list(limb.base))), "platform": top}
        # the base side of the link or rod: L = P - c (c = b for a prismatic limb)
        at["slider"] = at["elbow"] = top - lk.L
        if limb.type.chain == "parallelogram":
            assert limb.width is not None and limb.base_axis is not None  # the reader's
            assert limb.platform_axis is not None
            half = 0.5 * limb.width
            u = ca.DM(list(limb.base_axis))
            e = rotate(model.R, limb.platform_axis)
            at["elbow_a"], at["elbow_b"] = at["elbow"] + half * u, at["elbow"] - half * u
            at["platform_a"], at["platform_b"] = top + half * e, top - half * e
        rows += [at[kind].T for kind, _ in kinds]
    return ca.vertcat(*rows)


def add_function(model: RobotModel) -> None:
    """Add the Function ``joint_points(X) -> points`` (`expressions`) to the model.

    Parameters
    ----------
    model : RobotModel
        Changed in place: gets ``joint_points`` in ``model.functions``.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> m = pipeline.build(description.from_config(config.load()), only=("joint_points",))
    >>> m["joint_points"].size_out(0)
    (9, 3)
    """
    model.functions["joint_points"] = ca.Function(
        "joint_points", [model.X], [expressions(model)], ["X"], ["points"], {"cse": True})
