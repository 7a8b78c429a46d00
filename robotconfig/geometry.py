"""The mechanism of the built-in 2RPU-2SPR: its dimensions, its bodies and their parameters.

The names here fix the order of the inertial parameter vector Theta (docs/model.md section 3)
and of the task coordinates (section 1).
"""

from __future__ import annotations

from dataclasses import dataclass

#: Bodies in the order that fixes the parameter vector Theta (docs/model.md section 3).
BODY_NAMES = (
    "platform",
    "lower_1", "upper_1", "lower_2", "upper_2",
    "lower_3", "upper_3", "lower_4", "upper_4",
)
PARAMS_PER_BODY = ("m", "Ixx", "Iyy", "Izz")
#: Task coordinates of the mechanism (docs/model.md section 1).
TASK_COORDINATES = ("z", "alpha", "beta")
N_TASK = len(TASK_COORDINATES)
N_THETA = len(BODY_NAMES) * len(PARAMS_PER_BODY)
THETA_NAMES = tuple(f"{p}_{b}" for b in BODY_NAMES for p in PARAMS_PER_BODY)


@dataclass(frozen=True)
class Body:
    """The inertial parameters of one rigid body.

    Parameters
    ----------
    mass : float
        Mass (kg).
    inertia : tuple of 3 floats
        Principal moments of inertia Ixx, Iyy, Izz at the centre of mass, in the body's own
        frame (kg m^2).

    Examples
    --------
    >>> from prm_sync import config
    >>> cfg = config.load()
    >>> cfg.platform
    Body(mass=12.75, inertia=(0.077, 0.107, 0.183))
    """

    mass: float
    inertia: tuple[float, float, float]  # principal Ixx, Iyy, Izz at the centre of mass


@dataclass(frozen=True)
class Geometry:
    """The robot's dimensions (docs/model.md section 2); compiled into the generated C.

    Parameters
    ----------
    r_a : float
        Radius of the circle of the platform joints (m).
    r_b : float
        Radius of the circle of the base joints (m).
    e1 : float
        Distance from a base joint to the centre of mass of its lower sublimb (m).
    e2 : float
        Distance from a platform joint to the centre of mass of its upper sublimb (m).
    gravity : tuple of 3 floats
        Gravitational acceleration in the fixed frame (m/s^2).

    Examples
    --------
    >>> from prm_sync import config
    >>> cfg = config.load()
    >>> cfg.geometry
    Geometry(r_a=0.2, r_b=0.339, e1=0.23, e2=0.22, gravity=(0.0, 0.0, -9.81))
    """

    r_a: float
    r_b: float
    e1: float
    e2: float
    gravity: tuple[float, float, float]
