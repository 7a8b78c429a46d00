"""Load a URDF written by ``prm-sync export-model --format urdf`` with its loop closures.

The URDF holds the spanning tree; its sidecar ``NAME.closures.json`` (docs/export.md) the loop
closures, the armature and the actuators. `load` turns both into a Pinocchio model with its
armature set and the closures as ``pinocchio.RigidConstraintModel`` (a "point" closure is a
CONTACT_3D, a "weld" a CONTACT_6D, between two frames given as a link and a position in it;
every link frame is world-aligned at the home pose). Needs Pinocchio (``pip install pin``);
nothing else of prm-sync.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

SIDECAR_FORMAT = "prm-sync loop closures"


@dataclass
class ClosedLoopModel:
    """A Pinocchio model of the tree, its closures and the sidecar.

    Parameters
    ----------
    model : pinocchio.Model
        With ``armature`` from the sidecar.
    constraints : pinocchio.StdVec_RigidConstraintModel
    sidecar : dict
        The sidecar as read.

    Examples
    --------
    >>> import dataclasses, pathlib, tempfile
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> from prm_sync.codegen.description import ActuatorSpec
    >>> from prm_sync.codegen.export_model import export
    >>> from prm_sync.urdf_closures import load
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR, geared
    >>> gear = ActuatorSpec("gear", 50.0, 1e-4, 20.0, 5.0, 0.5)
    >>> desc = dataclasses.replace(desc, limbs=tuple(
    ...     dataclasses.replace(limb, actuator=gear) for limb in desc.limbs))
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "robot.urdf"
    >>> _ = export(desc, "urdf", out)
    >>> robot = load(out)                                   # needs pin (Pinocchio)
    >>> len(robot.constraints), robot.sidecar["armature"]["actuated_1"]   # Ia k^2
    (4, 0.25)
    """
    model: Any
    constraints: Any
    sidecar: dict[str, Any]

    def actuated(self) -> list[int]:
        """The v index of each actuated joint, in the order of the description's limbs.

        Returns
        -------
        list of int

        Examples
        --------
        >>> import dataclasses, pathlib, tempfile
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description
        >>> from prm_sync.codegen.description import ActuatorSpec
        >>> from prm_sync.codegen.export_model import export
        >>> from prm_sync.urdf_closures import load
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR, geared
        >>> gear = ActuatorSpec("gear", 50.0, 1e-4, 20.0, 5.0, 0.5)
        >>> desc = dataclasses.replace(desc, limbs=tuple(
        ...     dataclasses.replace(limb, actuator=gear) for limb in desc.limbs))
        >>> out = pathlib.Path(tempfile.mkdtemp()) / "robot.urdf"
        >>> _ = export(desc, "urdf", out)
        >>> robot = load(out)                                   # needs pin (Pinocchio)
        >>> idx_v = list(robot.model.idx_vs)                 # joint -> its first v index
        >>> [robot.model.names[idx_v.index(i)] for i in robot.actuated()]
        ['actuated_1', 'actuated_2', 'actuated_3', 'actuated_4']
        """
        return [self.model.joints[self.model.getJointId(a["joint"])].idx_v
                for a in self.sidecar["actuators"]]

    def passive_forces(self, q: NDArray[np.float64], v: NDArray[np.float64]
                       ) -> NDArray[np.float64]:
        """The joints' friction: -(damping v + coulomb sign(v)) at each joint of the sidecar's
        ``friction`` table, -b omega at each spherical joint of ``ball_damping`` (three
        revolutes x, y, z: omega = E(a, b) (adot, bdot, cdot), torques -b E^T E rates), and
        the actuators' offsets -Fo (the plant's law).

        Parameters
        ----------
        q : ndarray, shape (nq,)
        v : ndarray, shape (nv,)

        Returns
        -------
        ndarray, shape (nv,)

        Examples
        --------
        >>> import dataclasses, pathlib, tempfile
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description
        >>> from prm_sync.codegen.description import ActuatorSpec
        >>> from prm_sync.codegen.export_model import export
        >>> from prm_sync.urdf_closures import load
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR, geared
        >>> gear = ActuatorSpec("gear", 50.0, 1e-4, 20.0, 5.0, 0.5)
        >>> desc = dataclasses.replace(desc, limbs=tuple(
        ...     dataclasses.replace(limb, actuator=gear) for limb in desc.limbs))
        >>> out = pathlib.Path(tempfile.mkdtemp()) / "robot.urdf"
        >>> _ = export(desc, "urdf", out)
        >>> robot = load(out)                                   # needs pin (Pinocchio)
        >>> import numpy as np, pinocchio as pin
        >>> v = np.zeros(robot.model.nv)
        >>> f = robot.passive_forces(pin.neutral(robot.model), v)   # at rest: -Fo only
        >>> [float(f[i]) for i in robot.actuated()]
        [-0.5, -0.5, -0.5, -0.5]
        """
        out = np.zeros(self.model.nv)
        for name, f in self.sidecar["friction"].items():
            i = self.model.joints[self.model.getJointId(name)].idx_v
            out[i] -= f["damping"] * v[i] + f["coulomb"] * np.sign(v[i])
        for ball in self.sidecar.get("ball_damping", []):
            js = [self.model.joints[self.model.getJointId(n)] for n in ball["joints"]]
            a, b = q[js[0].idx_q], q[js[1].idx_q]
            E = np.array([[1.0, 0.0, np.sin(b)], [0.0, np.cos(a), -np.sin(a) * np.cos(b)],
                          [0.0, np.sin(a), np.cos(a) * np.cos(b)]])
            idx = [j.idx_v for j in js]
            out[idx] -= ball["damping"] * (E.T @ (E @ v[idx]))
        for i, a in zip(self.actuated(), self.sidecar["actuators"]):
            out[i] -= a["offset"]
        return out


def load(urdf_path: str | Path, sidecar_path: str | Path | None = None) -> ClosedLoopModel:
    """The URDF's Pinocchio model and its closures from the sidecar.

    Parameters
    ----------
    urdf_path : str or Path
    sidecar_path : str or Path, optional
        Default: beside the URDF, NAME.closures.json.

    Returns
    -------
    ClosedLoopModel

    Raises
    ------
    ValueError
        For a sidecar of another format or version, or naming a link the URDF lacks.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> from prm_sync.codegen.export_model import export
    >>> from prm_sync.urdf_closures import load
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "robot.urdf"
    >>> _ = export(description.from_config(config.load()), "urdf", out)
    >>> robot = load(out)                                   # needs pin (Pinocchio)
    >>> [c.type.name for c in robot.constraints]
    ['CONTACT_6D', 'CONTACT_6D', 'CONTACT_6D', 'CONTACT_6D']
    """
    import pinocchio as pin

    urdf_path = Path(urdf_path)
    side = Path(sidecar_path) if sidecar_path is not None else \
        urdf_path.with_suffix(".closures.json")
    data = json.loads(side.read_text())
    if data.get("format") != SIDECAR_FORMAT or data.get("version") != 1:
        raise ValueError(f"{side}: not a {SIDECAR_FORMAT!r} sidecar of version 1")
    model = pin.buildModelFromUrdf(str(urdf_path))
    model.gravity = pin.Motion(np.array(data["gravity"], float), np.zeros(3))
    arm = np.array(model.armature, float)
    for name, value in data["armature"].items():
        arm[model.joints[model.getJointId(name)].idx_v] = value
    model.armature = arm
    kinds = {"point": pin.ContactType.CONTACT_3D, "weld": pin.ContactType.CONTACT_6D}
    constraints = pin.StdVec_RigidConstraintModel()
    for c in data["closures"]:
        ends = []
        for key in ("frame1", "frame2"):
            link = c[key]["link"]
            if not model.existFrame(link):
                raise ValueError(f"{side}: closure {c['name']!r}: {key} names link {link!r}, "
                                 "not in the URDF")
            frame = model.frames[model.getFrameId(link)]
            place = frame.placement * pin.SE3(np.eye(3), np.array(c[key]["xyz"], float))
            ends.append((frame.parentJoint, place))
        (j1, p1), (j2, p2) = ends
        constraints.append(pin.RigidConstraintModel(kinds[c["type"]], model, j1, p1, j2, p2,
                                                    pin.ReferenceFrame.LOCAL))
    return ClosedLoopModel(model, constraints, data)
