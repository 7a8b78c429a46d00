"""`Model`: the compiled kinematics and dynamics, numpy in and out.

Every method takes one state (X of shape (n_x,)) or a batch (shape (n, n_x)); a batch is
looped in C. Inputs are checked for shape and dtype here and for finiteness and validity in
C; any failure raises `ModelError` (a ValueError) naming the argument, the row and the value.

Conventions: the sizes are the loaded model's, read from its generated metadata. The pose X
has n_x = `Model.n_x` task coordinates (`Model.task_coordinates`, units
`Model.coordinate_units`), velocities and accelerations their units per s and s^2; q are the
lengths d_1..d_m of the m = `Model.n_q` >= n_x actuated limbs (`Model.limb_names`), each
within its own stroke (m); theta are the `Model.n_theta` inertial parameters, per body
[m, Ixx, Iyy, Izz] (kg, kg m^2) in the order of `Model.body_names`, of which `Model.n_base`
combinations are identifiable; a task force F_X has one entry per coordinate (N for a
length, N m for an angle); actuator forces tau_a are in N. The examples use the built-in
2RPU-2SPR (docs/model.md): X = [z, alpha, beta] (m, rad, rad), F_X = [f_z, n_alpha, n_beta],
n_x = 3, n_q = 4 limbs, n_theta = 36 (bodies platform, lower_1, upper_1, ..., lower_4,
upper_4) and n_base = 18; a robot of a description (docs/robots.md) has its own.

One concept, one module, though over 800 lines: `Model` is the Python face of one compiled
model, one method per kernel (each checking its arguments and documenting shapes, units,
errors and an example), and the named tuples its methods return.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal, NamedTuple, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from prm_sync.config import BODY_NAMES, TASK_COORDINATES, ConfigError, RobotConfig
from prm_sync.config import load as load_config

from . import _fastpath, theta_layout
from . import library as libraries
from .arrays import array as _array
from .arrays import checked_out as _checked_out
from .arrays import nonfinite as _nonfinite
from .arrays import short as _short
from .derivatives import ActuatorForcesDerivatives, ForwardDynamicsDerivatives
from .errors import ModelError, Status, status_name
from .library import BaseParameterMap

#: A float64 array: what every method of `Model` returns.
FloatArray = NDArray[np.float64]

__all__ = ["BaseParameterMap", "FKResult", "FloatArray", "ForcesResult", "IKResult", "Model",
           "ModelError"]


class IKResult(NamedTuple):
    """What `Model.inverse_kinematics` returns (a tuple: ``q, s = ...`` works).

    Attributes
    ----------
    q : ndarray
        Limb lengths d_i (m), shape (n_q,) or (n, n_q).
    s : ndarray
        Unit limb vectors s_i = L_i / d_i in the fixed frame, one row per limb: shape
        (n_q, 3) or (n, n_q, 3).

    Examples
    --------
    >>> from prm_sync import Model
    >>> ik = Model().inverse_kinematics([0.75, 0.0, 0.0])
    >>> ik.q.shape, ik.s.shape
    ((4,), (4, 3))
    """

    q: FloatArray
    s: FloatArray


class FKResult(NamedTuple):
    """What ``Model.forward_kinematics(..., return_info=True)`` returns (a tuple).

    Attributes
    ----------
    X : ndarray
        The pose in the task coordinates, shape (n_x,) or (n, n_x): the solution, or
        the best iterate of a row that did not converge.
    iterations : int or ndarray
        Gauss-Newton steps taken (an int, or one per row).
    residual : float or ndarray
        norm(q(X) - q) at X (m), a float or one per row; a row converged if it is at most
        ``limits.fk_residual_max``.

    Examples
    --------
    >>> from prm_sync import Model
    >>> model = Model()
    >>> q = model.inverse_kinematics([0.75, 0.1, 0.0]).q
    >>> X, iterations, residual = model.forward_kinematics(q, [0.75, 0, 0], return_info=True)
    >>> X.round(9), residual < 1e-12
    (array([0.75, 0.1 , 0.  ]), True)
    """

    X: FloatArray
    iterations: int | NDArray[np.intc]
    residual: float | FloatArray


class ForcesResult(NamedTuple):
    """What ``Model.actuator_forces(..., return_cond=True)`` returns (a tuple).

    Attributes
    ----------
    tau_a : ndarray
        Minimum-norm actuator forces (N), shape (n_q,) or (n, n_q).
    cond : float or ndarray
        Frobenius condition estimate of J0^T J0 (dimensionless), one per row.

    Examples
    --------
    >>> from prm_sync import Model
    >>> tau_a, cond = Model().actuator_forces([0.75, 0, 0], [100.0, 0, 0], return_cond=True)
    >>> tau_a.round(3), cond > 1
    (array([25.426, 25.426, 25.426, 25.426]), True)
    """

    tau_a: FloatArray
    cond: float | FloatArray


class Model:
    """The manipulator model compiled from a generation, with the parameters of a configuration.

    The geometry is compiled into the C code: ``Model(config)`` finds the compiled model of the
    configuration's geometry (the built-in one, or one made by ``prm-sync generate``, see
    `prm_sync.library`), or takes the directory of a generated model as `library`. Inertial
    parameters and validity limits are taken from the configuration at run time.

    Every method takes one state (X of shape (n_x,)) or a batch (shape (n, n_x), looped in C)
    and returns float64 arrays, with the leading dimension n for a batch. A single state given
    with a batch is broadcast over it.

    Parameters
    ----------
    config : RobotConfig, str, Path or None, optional
        The robot: a configuration (`prm_sync.config.load`), the path of a TOML file like
        ``robotconfig/robot.toml``, or None for the paper's robot.
    library : str, Path, Library or None, optional
        The compiled model: a directory written by ``prm-sync generate --out DIR``, or a
        loaded `prm_sync.library.Library`. None (the default) finds it by the geometry hash
        of `config`: the built-in model, then the model cache.
    theta : array_like, shape (n_theta,), optional
        Inertial parameters (kg, kg m^2) instead of the configured ones, e.g. an identified,
        physically consistent estimate to simulate the plant with
        (`prm_sync.identification.load_parameters`).

    Attributes
    ----------
    config : RobotConfig
        The configuration: geometry, inertial parameters, limits, gains, scenario.
    library : Library
        The compiled model in use.
    theta : ndarray
        The inertial parameters in use (the configured "true" ones unless `theta` was
        given), shape (n_theta,), read-only: they are copied into C once.

    Raises
    ------
    ModelError
        If `config` is not a configuration, a path or None, or `theta` is not n_theta finite
        numbers.
    prm_sync.config.ConfigError
        If the configuration file is invalid, no compiled model of its geometry exists (run
        ``prm-sync generate --config FILE``), or `library` was generated for another geometry.
    LibraryError
        If the compiled library cannot be loaded (run ``make build``).

    See Also
    --------
    prm_sync.simulate : a closed-loop run of this model.
    prm_sync.Controller : the controller, one period at a time.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import Model
    >>> model = Model()                       # the paper's robot
    >>> model
    Model('.../robot.toml': n_x=3, n_q=4, n_theta=36, n_base=18; built-in model)
    >>> X = np.array([0.75, 0.0, 0.0])        # home pose: z = 0.75 m, alpha = beta = 0
    >>> model.mass_matrix(X).diagonal().round(4)
    array([17.102 ,  9.0498,  0.194 ])
    >>> model.mass_matrix(np.tile(X, (5, 1))).shape   # a batch of 5 poses
    (5, 3, 3)
    """

    def __init__(self, config: RobotConfig | str | Path | None = None, *,
                 library: str | Path | libraries.Library | None = None,
                 theta: ArrayLike | None = None):
        if not (config is None or isinstance(config, (RobotConfig, str, Path))):
            raise ModelError(f"config: expected a RobotConfig, a path or None, got "
                             f"{_short(config)}")
        cfg = config if isinstance(config, RobotConfig) else load_config(config)
        wanted = cfg.geometry_hash()
        if isinstance(library, libraries.Library):
            lib = library
        elif library is not None:
            lib = libraries.load(library)
        else:
            found = libraries.find(wanted)
            if found is None:
                raise ConfigError(
                    f"{cfg.source}: no compiled model for its geometry (hash {wanted}; the "
                    f"built-in model has {libraries.builtin().geometry_hash}): run "
                    f"`prm-sync generate --config {cfg.source}` (then Model() finds it), or "
                    "pass library=DIR for a model generated with --out DIR")
            lib = found
        if lib.geometry_hash != wanted:
            raise ConfigError(
                f"{cfg.source}: geometry hash {wanted} differs from that of the compiled model "
                f"({lib.origin}: {lib.geometry_hash}): run "
                f"`prm-sync generate --config {cfg.source}` and load that")
        if cfg.n_theta != lib.n_theta or cfg.n_task != lib.n_x:
            raise ConfigError(
                f"{cfg.source}: {cfg.n_theta} inertial parameters and {cfg.n_task} task "
                f"coordinates, the compiled model has {lib.n_theta} and {lib.n_x}")
        self.config: RobotConfig = cfg
        self.library: libraries.Library = lib
        self._ffi, self._lib = lib.ffi, lib.lib
        # A description's robot has its inertial parameters in the description, compiled
        # into the model (meta.THETA); the 2RPU-2SPR's are the configuration's [bodies].
        self.theta: FloatArray = (np.array(lib.meta.THETA, dtype=float) if cfg.facts is not None
                                  else cfg.theta())
        if theta is not None:
            th, _, single = _array(theta, "theta", (lib.n_theta,))
            if not single or not np.all(np.isfinite(th)):
                raise ModelError(f"theta: expected {lib.n_theta} finite numbers, got "
                                 f"{_short(theta)}")
            self.theta = th.reshape(-1).copy()
            # the plant's check of the C (prm_simulate), with the parameter's name
            why = theta_layout.physical_problem(self.theta, lib.meta.THETA_KINDS,
                                                lib.meta.THETA_NAMES)
            if why is not None:
                raise ModelError(f"theta: not a physical plant: {why} (PRM_ERR_DOMAIN)",
                                 Status.ERR_DOMAIN)
        self.theta.setflags(write=False)  # copied into C once: changing it would not reach C
        self._c = self._ffi.new("prm_model *")
        self._c[0] = self._lib.prm_model_default()  # the compiled workspace box, if any
        self._c.theta = list(self.theta)
        lim = cfg.limits
        if self.has_alpha_max:
            self._c.limits.alpha_max = lim.alpha_max
        self._c.limits.cond_max = lim.cond_max
        if len(lim.strokes) != lib.n_q:  # a configuration of another robot than the library's
            raise ModelError(f"limits: {len(lim.strokes)} actuator strokes for a model of "
                             f"{lib.n_q} actuators")
        self._c.limits.stroke_min = [lo for lo, _ in lim.strokes]
        self._c.limits.stroke_max = [hi for _, hi in lim.strokes]
        self._c.limits.fk_tolerance = lim.fk_tolerance
        self._c.limits.fk_residual_max = lim.fk_residual_max
        self._c.limits.fk_max_iterations = lim.fk_max_iterations
        self._c.limits.singularity_min = lim.singularity_min
        # single-state calls bound to self._c: in C (prm_sync._fastcall) unless not built
        self._fastcall = _fastpath.fastcall_active() and _fastpath.has_entry_points(lib)
        self._fast = _fastpath.bind(lib, self._c, self._fastcall)

    def __repr__(self) -> str:
        return (f"Model({self.config.source!r}: n_x={self.n_x}, n_q={self.n_q}, "
                f"n_theta={self.n_theta}, n_base={self.n_base}; {self.library.origin})")

    # Sizes of the compiled model (from the code generator's metadata).
    @property
    def n_x(self) -> int:
        """Number n_x of task coordinates, `task_coordinates` (the 2RPU-2SPR: 3, z, alpha and
        beta)."""
        return self.library.n_x

    @property
    def n_q(self) -> int:
        """Number n_q of actuators, one per actuated limb, n_q >= n_x (the 2RPU-2SPR: 4)."""
        return self.library.n_q

    @property
    def n_theta(self) -> int:
        """Number of standard inertial parameters: [m, Ixx, Iyy, Izz] per body of `body_names`
        (the 2RPU-2SPR: 36, of 9 bodies)."""
        return self.library.n_theta

    @property
    def n_base(self) -> int:
        """Number of base (identifiable) parameters, `base_map` (the 2RPU-2SPR: 18 of 36)."""
        return self.library.n_base

    @property
    def has_alpha_max(self) -> bool:
        """Whether the model bounds abs(alpha) by limits.alpha_max (the 2RPU-2SPR); a robot of
        a description is bounded by the box of its coordinate ranges instead."""
        return bool(getattr(self.library.meta, "HAS_ALPHA_MAX", True))

    @property
    def task_coordinates(self) -> tuple[str, ...]:
        """Names of the task coordinates (of the generated model)."""
        return tuple(getattr(self.library.meta, "TASK_COORDINATES",
                             TASK_COORDINATES))

    @property
    def coordinate_units(self) -> tuple[str, ...]:
        """Units of the task coordinates (of the generated model), e.g. ("m", "rad", "rad")."""
        return tuple(getattr(self.library.meta, "COORDINATE_UNITS", ("m", "rad", "rad")))

    @property
    def limb_names(self) -> tuple[str, ...]:
        """Names of the actuated limbs, in the order of q and tau_a (of the generated model)."""
        return tuple(self.library.meta.LIMB_NAMES)

    @property
    def actuator_units(self) -> tuple[str, ...]:
        """Unit of each actuated coordinate, in the limbs' order: "m" (a limb length or a
        slider's position) or "rad" (a crank angle), from the generated model
        (`prm_sync.units`).

        Examples
        --------
        >>> from prm_sync import Model
        >>> Model().actuator_units
        ('m', 'm', 'm', 'm')
        """
        return tuple(self.library.meta.ACTUATOR_UNITS)

    @property
    def effort_units(self) -> tuple[str, ...]:
        """Unit of each actuator's effort, in the limbs' order: "N" (a coordinate in m) or
        "N m" (in rad).

        Examples
        --------
        >>> from prm_sync import Model
        >>> Model().effort_units
        ('N', 'N', 'N', 'N')
        """
        return tuple(self.library.meta.EFFORT_UNITS)

    @property
    def margin_names(self) -> tuple[tuple[str, str, str, str], ...]:
        """The pose's margins of the generated model (prm_margins): per margin (limb, kind,
        field, reason), kind "real" (a real solution of the limb's inverse kinematics) or
        "limit" (a passive joint within its limit); empty for a robot without any.

        Examples
        --------
        >>> from prm_sync import Model
        >>> Model().margin_names
        ()
        """
        return tuple(self.library.meta.MARGINS)

    def margins(self, X: ArrayLike) -> FloatArray:
        """The pose's margins (`margin_names`), each >= 0 where the pose is fine: a negative
        one is why the model returns ``ERR_NO_SOLUTION`` or ``ERR_JOINT_LIMIT`` there.

        Parameters
        ----------
        X : array_like, shape (n_x,)
            A finite pose (not checked against the workspace: this is for diagnosis).

        Returns
        -------
        ndarray, shape (len(margin_names),)
            NaN for the limits of a limb that cannot reach (meaningless there).

        Raises
        ------
        ModelError
            If X is not n_x finite numbers.

        Examples
        --------
        >>> from prm_sync import Model
        >>> Model().margins([0.75, 0.0, 0.0]).shape
        (0,)
        """
        x = np.ascontiguousarray(X, dtype=float).reshape(-1)
        if x.shape != (self.n_x,) or not np.all(np.isfinite(x)):
            raise ModelError(f"margins: X: expected {self.n_x} finite numbers, got {_short(X)}")
        out = np.zeros(max(len(self.margin_names), 1))
        ffi = self._ffi
        status = self._lib.prm_margins(self._c, ffi.from_buffer("double[]", x),
                                       ffi.from_buffer("double[]", out))
        if status != Status.OK:
            raise ModelError(f"margins: {self.status_text(status)} ({status_name(status)})",
                             status)
        return out[:len(self.margin_names)]

    def margin_problem(self, X: ArrayLike, kind: str | None = None) -> str:
        """The negative margins of a pose in words, naming the limb and the field, e.g.
        "limb 3 cannot reach the pose (field 'length': no real crank angle ...)".

        Parameters
        ----------
        X : array_like, shape (n_x,)
        kind : {"real", "limit"}, optional
            Only margins of this kind.

        Returns
        -------
        str
            Empty if every margin is non-negative (or X is not finite).

        Examples
        --------
        >>> from prm_sync import Model
        >>> Model().margin_problem([0.75, 0.0, 0.0])
        ''
        """
        try:
            m = self.margins(X)
        except ModelError:
            return ""
        parts = []
        for (limb, k, fld, why), v in zip(self.margin_names, m):
            if k == "limit" and np.isnan(v):  # its limb cannot reach: said by its "real"
                continue
            if (kind is None or k == kind) and not v >= 0:
                what = "cannot reach the pose" if k == "real" else "has a passive joint " \
                    "beyond its limit"
                parts.append(f"limb {limb} {what} (field {fld!r}: {why}; margin {v:.3g})")
        return "; ".join(parts)

    @property
    def joint_point_names(self) -> tuple[tuple[str, str, str, str], ...]:
        """The points of `joint_points`: per point (name, limb, kind, joint), from the
        generated model (prm_meta.json's JOINT_POINTS, `prm_sync.codegen.joint_points`).

        kind is "origin" (the platform's, limb ""), "base", "slider", "elbow", "elbow_a",
        "elbow_b", "platform", "platform_a" or "platform_b"; joint "R", "U", "S" or "" (none
        there). Empty for a model generated before the kernel.

        Examples
        --------
        >>> from prm_sync import Model
        >>> Model().joint_point_names[:2]
        (('platform', '', 'origin', ''), ('1.base', '1', 'base', 'S'))
        """
        return tuple(self.library.meta.JOINT_POINTS)

    @property
    def joint_links(self) -> tuple[tuple[int, int, str], ...]:
        """The links between the points of `joint_points`: (from, to, kind), kind "limb" (an
        actuated prismatic limb), "slider", "link", "crank", "rod" or "axle" (a Delta's bar
        between its rods' ends).

        Examples
        --------
        >>> from prm_sync import Model
        >>> Model().joint_links[0]
        (1, 2, 'limb')
        """
        return tuple(self.library.meta.JOINT_LINKS)

    def joint_points(self, X: ArrayLike) -> FloatArray:
        """The mechanism's points at a pose (`joint_point_names`), from the generated
        kinematics (``prm_joint_points``): the platform origin, then per limb its joints.

        Parameters
        ----------
        X : array_like, shape (n_x,) or (n, n_x)
            Pose in the task coordinates (`task_coordinates`).

        Returns
        -------
        ndarray, shape (n_points, 3) or (n, n_points, 3)
            Positions in the fixed frame (m), one row per point.

        Raises
        ------
        ModelError
            For a bad shape, a NaN or infinite X, a pose that is not valid (as
            `jacobian`), or a model generated before the kernel (``ERR_UNSUPPORTED``:
            regenerate it).

        Examples
        --------
        >>> from prm_sync import Model
        >>> P = Model().joint_points([0.75, 0.0, 0.0])
        >>> P.shape, (P[0] + 0.0).round(3).tolist()  # the platform origin p (+ 0.0: no -0.0)
        ((9, 3), [0.0, 0.0, 0.75])
        """
        n_points = len(self.joint_point_names)
        fn = getattr(self._lib, "prm_joint_points", None)
        if fn is None or n_points == 0:
            raise ModelError(f"joint_points: the compiled model ({self.library.origin}) was "
                             "generated before the joint-points kernel: regenerate it with "
                             "`prm-sync generate`", Status.ERR_UNSUPPORTED)
        x, _, single = _array(X, "X", (self.n_x,))
        rows = x.reshape(-1, self.n_x)
        out = np.empty((rows.shape[0], n_points, 3))
        ffi = self._ffi
        for i, row in enumerate(rows):
            status = fn(self._c, ffi.from_buffer("double[]", row),
                        ffi.from_buffer("double[]", out[i]))
            if status != Status.OK:
                raise ModelError(self._explain("joint_points", status, -1 if single else i,
                                               {"X": row}), status, i)
        return out[0] if single else out

    @property
    def body_names(self) -> tuple[str, ...]:
        """The bodies in the order of theta (4 or 10 parameters each, `theta_blocks`)."""
        return tuple(getattr(self.library.meta, "BODY_NAMES", BODY_NAMES))

    @property
    def theta_kinds(self) -> tuple[str, ...]:
        """What each entry of theta is (`prm_sync.theta_layout`), "mass", "inertia", ...,
        "viscous", "coulomb" (of the generated model)."""
        return tuple(self.library.meta.THETA_KINDS)

    @property
    def theta_blocks(self) -> tuple[tuple[str, str, int, int], ...]:
        """The blocks of theta, (body or limb name, kind, start, size) with the kinds
        "principal" (4), "full" (10), "actuator" (4) and "damping" (2)."""
        return tuple(self.library.meta.THETA_BLOCKS)

    @property
    def transmission_ratios(self) -> np.ndarray:
        """Each actuator's ratio k in motor rad per unit of q (2 pi / lead for a ball screw,
        1 for a direct drive or an ideal actuator); the motor torque is tau_a / k."""
        return np.array([r for _, r in self.library.meta.TRANSMISSIONS], dtype=float)

    @property
    def workspace(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(X_min, X_max) of the workspace box (a robot of a description), else None."""
        if self.has_alpha_max:
            return None
        lim = self._c.limits
        return (np.array(self._ffi.unpack(lim.X_min, self.n_x)),
                np.array(self._ffi.unpack(lim.X_max, self.n_x)))

    @property
    def c_model(self) -> Any:
        """The cffi ``prm_model *`` (for callers of the C API through this binding)."""
        return self._c

    @property
    def ffi(self) -> Any:
        """The cffi FFI of the compiled model (for callers of its C API)."""
        return self._ffi

    @property
    def lib(self) -> Any:
        """The compiled C library, with the ``prm_*`` functions and constants of the C API."""
        return self._lib

    # -- plumbing ------------------------------------------------------------------------

    def _rows(self, args: dict[str, tuple[Any, tuple[int, ...]]]
              ) -> tuple[dict[str, FloatArray], int, bool]:
        arrays: dict[str, FloatArray] = {}
        sizes: dict[str, int] = {}
        for name, (value, shape) in args.items():
            a, m, one = _array(value, name, shape)
            arrays[name] = a
            if not one:
                sizes[name] = m
        if len(set(sizes.values())) > 1:
            raise ModelError(f"batch sizes differ: {sizes}")
        n = next(iter(sizes.values()), 1)
        for name, a in arrays.items():  # a single state broadcasts over a batch
            if a.shape[0] != n:
                arrays[name] = np.ascontiguousarray(np.broadcast_to(a, (n,) + a.shape[1:]))
        return arrays, n, not sizes

    def _shared(self, value: Any, name: str, shape: tuple[int, ...]
                ) -> tuple[Any, FloatArray | None]:
        if value is None:
            return self._ffi.NULL, None
        if np.ndim(value) != len(shape):
            raise ModelError(f"{name}: expected shape {shape}, got {np.shape(value)}")
        a, n, one = _array(value, name, shape)
        if not one:
            raise ModelError(f"{name}: expected shape {shape}, got {np.shape(value)}")
        return self._ffi.from_buffer("double[]", a), a

    def _call(self, fname: str, rows: dict[str, FloatArray], n: int,
              shared: list[tuple[Any, FloatArray | None]], outputs: list[FloatArray],
              scalars: dict[str, FloatArray] | None = None) -> None:
        ffi = self._ffi
        scalars = scalars or {}
        ptrs = [ffi.from_buffer("double[]", a) for a in rows.values()]
        ptrs += [ffi.from_buffer("double[]", s) for s in scalars.values()]
        ptrs += [p for p, _ in shared]
        ptrs += [ffi.from_buffer("double[]", o) for o in outputs]
        failed = ffi.new("long *")  # per call: concurrent calls must not share it
        status = getattr(self._lib, "prm_batch_" + fname)(self._c, n, *ptrs, failed)
        if status != 0:
            row = int(failed[0])
            values = {k: v[row] for k, v in rows.items()}
            values.update({k: v[row] for k, v in scalars.items()})
            values.update({k: v.reshape(-1) for k, (_, v) in zip(("theta", "wrench"), shared)
                           if v is not None})
            out_row = [o[row] for o in outputs] if row >= 0 else []
            raise ModelError(self._explain(fname, status, row, values, out_row), status, row)

    def status_text(self, status: int) -> str:
        """The C library's one-line description of a status (``prm_status_string``).

        Parameters
        ----------
        status : int
            A status code (`Status`), also one the library does not know.

        Returns
        -------
        str
            The description, e.g. ``'a limb length is outside the actuator stroke'``.

        Examples
        --------
        >>> from prm_sync import Model, Status
        >>> Model().status_text(Status.ERR_STROKE)
        'a limb length is outside the actuator stroke'
        """
        return str(self._ffi.string(self._lib.prm_status_string(status)).decode())

    def _explain(self, fname: str, status: int, row: int, values: dict[str, Any],
                 outputs: list[np.ndarray] | None = None) -> str:
        """The message of a failed call: function, row, status and the values that caused it."""
        where = f"{fname}: row {row}: " if row >= 0 else f"{fname}: "
        text = self.status_text(status)
        lim = self.config.limits
        listed = ", ".join(f"{k} = {_short(np.asarray(v))}" for k, v in values.items())
        pose = next((k for k in ("X", "X0") if k in values), None)
        if status == Status.ERR_NONFINITE:
            detail = _nonfinite(values) or listed
        elif status == Status.ERR_SINGULAR_ALPHA and pose is not None:
            X = values[pose]
            detail = (f"{listed}: |alpha| of {pose} = {abs(float(X[1]))!r} >= "
                      f"alpha_max = {lim.alpha_max!r}")
        elif status == Status.ERR_SINGULAR_ALPHA:
            detail = f"{listed}: the resulting abs(alpha) >= alpha_max = {lim.alpha_max!r}"
        elif status == Status.ERR_WORKSPACE and pose is not None:
            detail = f"{listed}: {self.outside_workspace(values[pose])}"
        elif status == Status.ERR_STROKE:
            q = values.get("q")
            if q is None and outputs:  # inverse kinematics: the lengths it computed
                q = outputs[0]
            detail = listed
            if q is not None:
                detail += "; " + lim.stroke_problem(np.asarray(q, dtype=float).ravel(),
                                                    self.limb_names, digits=6)
        elif status in (Status.ERR_NO_SOLUTION, Status.ERR_JOINT_LIMIT) and pose is not None:
            why = self.margin_problem(values[pose], "real" if status == Status.ERR_NO_SOLUTION
                                      else "limit")
            detail = f"{listed}: {why}" if why else listed
        elif status == Status.ERR_ILL_CONDITIONED and fname == "actuator_forces":
            cond = float(outputs[1][0]) if outputs else float("nan")
            detail = (f"{listed}; cond(J0^T J0) = {cond:.4g} > cond_max = {lim.cond_max:.4g} "
                      "(a singular or near-singular pose)")
        elif status == Status.ERR_ILL_CONDITIONED and fname in ("forward_dynamics",
                                                               "forward_dynamics_derivatives"):
            detail = listed + "; " + self._mass_matrix_diagnosis(values)
        elif status == Status.ERR_DOMAIN and fname == "pose_from_rotation":
            detail = (f"{listed}: R must be a rotation Rx(alpha) Ry(beta) (orthonormal to 1e-6, "
                      "R[0, 1] = 0)")
        elif status == Status.ERR_DOMAIN and pose is not None:
            q = self.limb_lengths(values[pose])
            lengths = zip(q, self.actuator_units)  # angles have no such check
            short = [f"d_{i + 1} = {d:.3g} m" for i, (d, u) in enumerate(lengths)
                     if u == "m" and not d > 1e-6]
            detail = (f"{listed}: a limb of zero length ({', '.join(short)}): its direction is "
                      "undefined (a degenerate pose below the base)" if short else
                      f"{listed}: check the model's limits ({lim})")
        elif status == Status.ERR_DOMAIN:
            detail = f"{listed}: check the model's limits ({lim})"
        elif status == Status.ERR_NONFINITE_OUTPUT:
            detail = f"{listed}: the arithmetic overflowed for these finite inputs"
        else:
            detail = listed
        return f"{where}{text} ({status_name(status)}): {detail}"

    def outside_workspace(self, X: ArrayLike) -> str:
        """Which coordinates of a pose lie outside the workspace box, with the bounds.

        Parameters
        ----------
        X : array_like, shape (n_x,)
            A pose.

        Returns
        -------
        str
            The coordinates outside the box of the description's coordinate ranges, or
            "no workspace box" for a model without one (the built-in 2RPU-2SPR).

        Examples
        --------
        >>> from prm_sync import Model
        >>> Model().outside_workspace([0.75, 0.0, 0.0])
        'no workspace box'
        """
        box = self.workspace
        if box is None:
            return "no workspace box"
        X = np.asarray(X, dtype=float).reshape(-1)
        out = [f"{n} = {x:.6g} {u} not in [{lo:g}, {hi:g}]" for n, u, x, lo, hi in
               zip(self.task_coordinates, self.coordinate_units, X, *box)
               if not lo <= x <= hi]
        return ", ".join(out) + " (the workspace box of the description's coordinate ranges)"

    def limb_lengths(self, X: ArrayLike) -> FloatArray:
        """Limb lengths d_i(X) (m; a crank's angle in rad, `actuator_units`) for one pose,
        also outside the stroke.

        Unlike `inverse_kinematics`, this does not raise where a limb is outside the stroke or
        the pose is invalid: it is for diagnosing such poses.

        Parameters
        ----------
        X : array_like, shape (n_x,)
            Pose in the task coordinates (`task_coordinates`; the 2RPU-2SPR: [z, alpha,
            beta] in m, rad, rad).

        Returns
        -------
        ndarray, shape (n_q,)
            d_1..d_m, m = n_q (m); NaN where they cannot be evaluated (e.g. a non-finite X).

        Examples
        --------
        >>> from prm_sync import Model
        >>> Model().limb_lengths([2.0, 0.0, 0.0]).round(4)    # far beyond the stroke
        array([2.0048, 2.0048, 2.0048, 2.0048])
        """
        ffi = self._ffi
        q, s = np.full(self.n_q, np.nan), np.empty(self.n_q * 3)
        self._lib.prm_batch_inverse_kinematics(
            self._c, 1, ffi.from_buffer("double[]", np.ascontiguousarray(X, dtype=float)),
            ffi.from_buffer("double[]", q), ffi.from_buffer("double[]", s), ffi.new("long *"))
        return q

    def _mass_matrix_diagnosis(self, values: dict[str, Any]) -> str:
        """Why M(X, theta) cannot be solved with: its eigenvalues and condition."""
        theta = values.get("theta")
        try:
            M = self.mass_matrix(values["X"], theta)
        except ModelError:
            return "M(X, theta) could not be evaluated"
        ev = np.linalg.eigvalsh(M)
        cond_max = self.config.limits.cond_max
        what = ("is not positive definite" if ev[0] <= 0 else
                f"has condition {ev[-1] / ev[0]:.4g} (cond_max = {cond_max:.4g})")
        return f"M(X, theta) {what}: eigenvalues {ev.tolist()}"

    @staticmethod
    def _out(single: bool, *arrays: FloatArray) -> Any:
        res = tuple(a[0] if single else a for a in arrays)
        return res[0] if len(res) == 1 else res

    def _out_arrays(self, fname: str, out: Any, names: list[str],
                    shapes: list[tuple[int, ...]], n: int, single: bool,
                    inputs: dict[str, Any]) -> list[FloatArray]:
        """The arrays the C writes into, of shape (n, *shape): views of the caller's `out`
        (an array, or a tuple with an array or None per output; None: allocate), checked."""
        given = out if isinstance(out, tuple) else (out,)
        if len(given) != len(names) or (len(names) > 1 and not isinstance(out, tuple)):
            raise ModelError(f"{fname}: out: expected "
                             + (f"a tuple of {len(names)} arrays ({', '.join(names)})"
                                if len(names) > 1 else "an array")
                             + f", got {_short(out)}")
        others = [(f"the input {k}", v) for k, v in inputs.items()]
        arrays: list[FloatArray] = []
        for name, shape, o in zip(names, shapes, given):
            if o is None:
                arrays.append(np.empty((n, *shape)))
                continue
            _checked_out(f"{fname}: out ({name})", o, shape if single else (n, *shape), others)
            others.append((f"the output {name}", o))
            arrays.append(o.reshape((n, *shape)))  # a view: the C writes into `out`
        return arrays

    def _invoke(self, fname: str, *args: Any, out: Any = None) -> Any:
        """Call prm_batch_<fname> with the arguments in the order of its signature (rows, then
        shared), with conversion, broadcasting and explained errors: the general path, after
        the method's fast path (prm_sync._fastpath) for plain single states returned None.
        Returns the output, or a tuple of outputs; with `out`, the caller's arrays, written
        in place."""
        sig = self.library.signature(fname)
        n_rows = len(sig["rows"])
        rows, n, single = self._rows({name: (v, tuple(shape)) for (name, shape), v
                                      in zip(sig["rows"], args[:n_rows])})
        shared = [self._shared(v, name, tuple(shape)) for (name, shape), v
                  in zip(sig["shared"], args[n_rows:])]
        shapes = [tuple(shape) for _, shape in sig["outputs"]]
        if out is None:
            outs = [np.empty((n, *shape)) for shape in shapes]
        else:
            inputs = {**rows, **{name: a for (name, _), (_, a) in zip(sig["shared"], shared)}}
            outs = self._out_arrays(fname, out, [name for name, _ in sig["outputs"]], shapes,
                                    n, single, inputs)
        self._call(fname, rows, n, shared, outs)
        res = [o[0] for o in outs] if single else outs
        if out is not None:  # the caller's own arrays (not views of them)
            given = out if isinstance(out, tuple) else (out,)
            res = [g if g is not None else r for g, r in zip(given, res)]
        return res[0] if len(res) == 1 else tuple(res)

    # -- kinematics ----------------------------------------------------------------------

    def inverse_kinematics(self, X: ArrayLike, *,
                           out: tuple[FloatArray, FloatArray] | None = None
                           ) -> IKResult:
        """Limb lengths and unit limb vectors at a pose (docs/model.md section 2).

        Parameters
        ----------
        X : array_like, shape (n_x,) or (n, n_x)
            Pose in the task coordinates (`task_coordinates`; the 2RPU-2SPR: [z, alpha,
            beta] in m, rad, rad).
        out : tuple of two ndarrays, optional
            Where to write q and s: float64 arrays of their shapes (C-contiguous, writeable,
            not overlapping X); the result holds them (no allocation per call).

        Returns
        -------
        IKResult
            ``(q, s)``: the actuated coordinates q, shape (n_q,) or (n, n_q) (limb lengths in
            m, or crank angles in rad: `actuator_units`), and unit limb vectors s (an RSS
            limb's: its rod's), shape (n_q, 3) or (n, n_q, 3), in the fixed frame.

        Raises
        ------
        ModelError
            For a bad shape or dtype; a NaN or infinite X (``ERR_NONFINITE``);
            a pose that is not valid (the 2RPU-2SPR: abs(alpha) >= ``limits.alpha_max``,
            ``ERR_SINGULAR_ALPHA``; a robot of a description: outside its workspace box,
            ``ERR_WORKSPACE``); a limb that cannot reach the pose (``ERR_NO_SOLUTION``) or a
            passive joint beyond its limit (``ERR_JOINT_LIMIT``), the message naming the limb
            and the field (`margin_problem`); an actuated coordinate outside its own stroke,
            ``limits.strokes[i]`` (``ERR_STROKE``, the message names the limb); a limb of
            zero length (``ERR_DOMAIN``).

        Examples
        --------
        >>> from prm_sync import Model
        >>> q, s = Model().inverse_kinematics([0.75, 0.0, 0.0])
        >>> q.round(5)
        array([0.76277, 0.76277, 0.76277, 0.76277])
        >>> s.shape
        (4, 3)
        """
        r = self._fast["inverse_kinematics"](X, out)
        q, s = self._invoke("inverse_kinematics", X, out=out) if r is None else r
        return IKResult(q, s)

    def jacobian(self, X: ArrayLike, *,
                 out: FloatArray | None = None) -> FloatArray:
        """The inverse Jacobian J0 with qdot = J0 Xdot.

        Parameters
        ----------
        X : array_like, shape (n_x,) or (n, n_x)
            Pose in the task coordinates (`task_coordinates`; the 2RPU-2SPR: [z, alpha,
            beta] in m, rad, rad).
        out : ndarray, optional
            Where to write the result: a float64 array of the result's shape, C-contiguous,
            writeable, not overlapping the inputs; it is returned (no allocation per call).

        Returns
        -------
        ndarray, shape (n_q, n_x) or (n, n_q, n_x)
            J0: row i maps Xdot to the limb velocity qdot_i (m/s). Its transpose
            maps actuator forces to task forces, F_X = J0^T tau_a.

        Raises
        ------
        ModelError
            For a bad shape or dtype, a non-finite X, a pose that is not valid (as for
            `inverse_kinematics`) or a
            limb of zero length (the limb stroke is not checked here).

        Examples
        --------
        >>> from prm_sync import Model
        >>> J0 = Model().jacobian([0.75, 0.1, 0.0])
        >>> J0.shape
        (4, 3)
        """
        res: FloatArray | None = self._fast["jacobian"](X, out)
        if res is None:
            res = self._invoke("jacobian", X, out=out)
        return res

    def jacobian_dot_times_xdot(self, X: ArrayLike, Xdot: ArrayLike, *,
                                out: FloatArray | None = None) -> FloatArray:
        """Jdot0 Xdot, so that qddot = J0 Xddot + Jdot0 Xdot.

        Parameters
        ----------
        X : array_like, shape (n_x,) or (n, n_x)
            Pose in the task coordinates (`task_coordinates`; the 2RPU-2SPR: [z, alpha,
            beta] in m, rad, rad).
        Xdot : array_like, shape (n_x,) or (n, n_x)
            Task velocity (the coordinates' units per s).
        out : ndarray, optional
            Where to write the result: a float64 array of the result's shape, C-contiguous,
            writeable, not overlapping the inputs; it is returned (no allocation per call).

        Returns
        -------
        ndarray, shape (n_q,) or (n, n_q)
            The velocity-product part of the limb accelerations (m/s^2).

        Raises
        ------
        ModelError
            As `jacobian`, also for a non-finite Xdot or an overflowing result
            (``ERR_NONFINITE_OUTPUT``).

        Examples
        --------
        >>> from prm_sync import Model
        >>> Model().jacobian_dot_times_xdot([0.75, 0.0, 0.0], [0.0, 0.0, 0.0])
        array([0., 0., 0., 0.])
        """
        res: FloatArray | None = self._fast["jacobian_dot_times_xdot"](X, Xdot, out)
        if res is None:
            res = self._invoke("jacobian_dot_times_xdot", X, Xdot, out=out)
        return res

    def pose_from_rotation(self, R: ArrayLike, z: ArrayLike) -> FloatArray:
        """The pose X = [z, alpha, beta] of a platform rotation R = Rx(alpha) Ry(beta) (eq. 2).

        Parameters
        ----------
        R : array_like, shape (3, 3) or (n, 3, 3)
            Rotation matrix of the platform in the fixed frame.
        z : float or array_like, shape (n,)
            Height of the platform centre (m); one value is used for every R of a batch.

        Returns
        -------
        ndarray, shape (n_x,) or (n, n_x)
            X = [z, alpha, beta] (m, rad, rad).

        Raises
        ------
        ModelError
            If R is not a rotation of the form Rx(alpha) Ry(beta) (orthonormal to 1e-6 and
            R[0, 1] = 0: ``ERR_DOMAIN``), an input is not finite, the resulting abs(alpha) >=
            ``limits.alpha_max``, or the number of z values differs from the batch;
            ``ERR_UNSUPPORTED`` for a model generated without this map (a description
            without ``[pose] from_rotation = true``).

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync import Model
        >>> Model().pose_from_rotation(np.eye(3), 0.75)
        array([0.75, 0.  , 0.  ])
        """
        if "pose_from_rotation" not in self.library.meta.SIGNATURES:
            raise ModelError(f"pose_from_rotation: the model of "
                             f"{getattr(self.library.meta, 'ROBOT', '?')} has no sensor map "
                             "X(R, z) (its description has no [pose] from_rotation = true): "
                             f"{self.status_text(Status.ERR_UNSUPPORTED)} "
                             "(PRM_ERR_UNSUPPORTED)", Status.ERR_UNSUPPORTED)
        rows, n, single = self._rows({"R": (R, (3, 3))})
        za, nz, one = _array(z, "z", ())
        za = za.reshape(-1)
        if one and not single:
            za = np.full(n, za[0])
        elif nz != n:
            raise ModelError(f"z: expected a scalar or {n} values, got shape {np.shape(z)}")
        X = np.empty((n, self.n_x))
        self._call("pose_from_rotation", rows, n, [], [X], scalars={"z": za})
        out: FloatArray = self._out(single, X)
        return out

    @overload
    def forward_kinematics(self, q: ArrayLike, X0: ArrayLike, *,
                           return_info: Literal[False] = ...) -> FloatArray: ...

    @overload
    def forward_kinematics(self, q: ArrayLike, X0: ArrayLike, *,
                           return_info: Literal[True]) -> FKResult: ...

    def forward_kinematics(self, q: ArrayLike, X0: ArrayLike, *,
                           return_info: bool = False) -> FloatArray | FKResult:
        """The pose X with q(X) = q, by Gauss-Newton (with step halving) from X0.

        A success is never a wrong pose: it requires norm(q(X) - q) <= ``limits.fk_residual_max``
        and cond(J0^T J0) <= ``limits.cond_max`` at X. For the 2RPU-2SPR the solution has
        z >= 0 (the mirror image below the base has the same limb lengths) and beta wrapped
        into [-pi, pi] (prm_config.h says which models do: PRM_FK_MIRROR, PRM_FK_WRAP_INDEX).

        Parameters
        ----------
        q : array_like, shape (n_q,) or (n, n_q)
            Limb lengths (m), each within its limb's stroke ``limits.strokes[i]``.
        X0 : array_like, shape (n_x,) or (n, n_x)
            Starting pose in the task coordinates, a valid one (the 2RPU-2SPR: abs(alpha) <
            ``limits.alpha_max``; a robot of a description: inside its workspace box).
        return_info : bool, optional
            If True, return an `FKResult` with the iteration counts and residuals, and do not
            raise for rows that did not converge (check ``residual`` yourself).

        Returns
        -------
        ndarray or FKResult
            X, shape (n_x,) or (n, n_x); with ``return_info=True`` the
            named tuple ``(X, iterations, residual)``.

        Raises
        ------
        ModelError
            For a bad input (shape, non-finite, an X0 that is not valid, q outside the
            stroke); if a row did not converge (``ERR_NO_CONVERGENCE``, unless
            ``return_info``; the message has the iterations, the residual and the best X); if
            the solution is ill-conditioned (``ERR_ILL_CONDITIONED``: not locally unique).

        Examples
        --------
        >>> from prm_sync import Model
        >>> model = Model()
        >>> q = model.inverse_kinematics([0.75, 0.1, -0.05]).q
        >>> model.forward_kinematics(q, [0.7, 0.0, 0.0]).round(12)
        array([ 0.75,  0.1 , -0.05])
        >>> info = model.forward_kinematics(q, [0.7, 0.0, 0.0], return_info=True)
        >>> info.residual < 1e-12, info.iterations > 0
        (True, True)
        """
        ffi = self._ffi
        rows, n, single = self._rows({"q": (q, (self.n_q,)), "X0": (X0, (self.n_x,))})
        X = np.empty((n, self.n_x))
        iters = np.empty(n, dtype=np.intc)
        resid = np.empty(n)
        statuses = np.empty(n, dtype=np.intc)
        self._lib.prm_batch_forward_kinematics(
            self._c, n, ffi.from_buffer("double[]", rows["q"]),
            ffi.from_buffer("double[]", rows["X0"]), ffi.from_buffer("double[]", X),
            ffi.from_buffer("int[]", iters), ffi.from_buffer("double[]", resid),
            ffi.from_buffer("int[]", statuses))
        bad = np.flatnonzero(statuses)
        no_conv = Status.ERR_NO_CONVERGENCE
        if bad.size and not (return_info and np.all(statuses[bad] == no_conv)):
            row = int(bad[0])
            values = {"q": rows["q"][row], "X0": rows["X0"][row]}
            code = int(statuses[row])
            msg = self._explain("forward_kinematics", code, row, values)
            if code == no_conv:
                msg += (f"; {int(iters[row])} iterations, residual {resid[row]:.3g} m > "
                        f"fk_residual_max = {self.config.limits.fk_residual_max}, best "
                        f"X = {X[row].tolist()}")
            elif code == Status.ERR_ILL_CONDITIONED:
                msg += (f"; at the solution X = {X[row].tolist()} cond(J0^T J0) exceeds "
                        f"cond_max = {self.config.limits.cond_max:.4g}: not locally unique")
            raise ModelError(msg, code, row)
        if return_info:
            if single:
                return FKResult(X[0], int(iters[0]), float(resid[0]))
            return FKResult(X, iters, resid)
        return X[0] if single else X

    # -- dynamics ------------------------------------------------------------------------

    def mass_matrix(self, X: ArrayLike, theta: ArrayLike | None = None, *,
                    out: FloatArray | None = None) -> FloatArray:
        """The task-space mass matrix M(X) of F_X = M Xddot + C Xdot + N (docs/model.md 4).

        Parameters
        ----------
        X : array_like, shape (n_x,) or (n, n_x)
            Pose in the task coordinates (`task_coordinates`; the 2RPU-2SPR: [z, alpha,
            beta] in m, rad, rad).
        theta : array_like, shape (n_theta,), optional
            Inertial parameters (kg, kg m^2; order of `prm_sync.config.THETA_NAMES`); None
            (the default) uses the configured ones, `Model.theta`.
        out : ndarray, optional
            Where to write the result: a float64 array of the result's shape, C-contiguous,
            writeable, not overlapping the inputs; it is returned (no allocation per call).

        Returns
        -------
        ndarray, shape (n_x, n_x) or (n, n_x, n_x)
            M, symmetric, rows and columns in the order of the task coordinates (kg, kg m
            or kg m^2 entries by their units); positive definite for physical parameters.

        Raises
        ------
        ModelError
            For a bad shape or dtype, a non-finite X or theta, a pose that is not valid, a
            limb of zero length, or an overflowing result.

        Examples
        --------
        >>> from prm_sync import Model
        >>> Model().mass_matrix([0.75, 0.0, 0.0]).round(3) + 0.0  # + 0.0: no -0.0 to print
        array([[17.102,  0.   ,  0.   ],
               [ 0.   ,  9.05 ,  0.   ],
               [ 0.   ,  0.   ,  0.194]])
        """
        res: FloatArray | None = self._fast["mass_matrix"](X, theta, out)
        if res is None:
            res = self._invoke("mass_matrix", X, theta, out=out)
        return res

    def coriolis(self, X: ArrayLike, Xdot: ArrayLike,
                 theta: ArrayLike | None = None, *,
                 out: FloatArray | None = None) -> FloatArray:
        """The Coriolis and centrifugal matrix C(X, Xdot), with Mdot - 2C skew-symmetric.

        Parameters
        ----------
        X : array_like, shape (n_x,) or (n, n_x)
            Pose in the task coordinates (`task_coordinates`; the 2RPU-2SPR: [z, alpha,
            beta] in m, rad, rad).
        Xdot : array_like, shape (n_x,) or (n, n_x)
            Task velocity (the coordinates' units per s).
        theta : array_like, shape (n_theta,), optional
            Inertial parameters; None uses the configured ones.
        out : ndarray, optional
            Where to write the result: a float64 array of the result's shape, C-contiguous,
            writeable, not overlapping the inputs; it is returned (no allocation per call).

        Returns
        -------
        ndarray, shape (n_x, n_x) or (n, n_x, n_x)
            C, so that C Xdot is the velocity-product part of F_X (N or N m per coordinate).

        Raises
        ------
        ModelError
            As `mass_matrix`, also for a non-finite Xdot.

        Examples
        --------
        >>> from prm_sync import Model
        >>> Model().coriolis([0.75, 0.0, 0.0], [0.0, 0.0, 0.0])
        array([[0., 0., 0.],
               [0., 0., 0.],
               [0., 0., 0.]])
        """
        res: FloatArray | None = self._fast["coriolis"](X, Xdot, theta, out)
        if res is None:
            res = self._invoke("coriolis", X, Xdot, theta, out=out)
        return res

    def gravity(self, X: ArrayLike, theta: ArrayLike | None = None,
                wrench: ArrayLike | None = None, *,
                out: FloatArray | None = None) -> FloatArray:
        """The gravity term N(X), minus an external platform wrench mapped by J_p^T.

        Parameters
        ----------
        X : array_like, shape (n_x,) or (n, n_x)
            Pose in the task coordinates (`task_coordinates`; the 2RPU-2SPR: [z, alpha,
            beta] in m, rad, rad).
        theta : array_like, shape (n_theta,), optional
            Inertial parameters; None uses the configured ones.
        wrench : array_like, shape (6,), optional
            External wrench [f_e, n_e] on the platform (N, N m, fixed frame); None: none.
        out : ndarray, optional
            Where to write the result: a float64 array of the result's shape, C-contiguous,
            writeable, not overlapping the inputs; it is returned (no allocation per call).

        Returns
        -------
        ndarray, shape (n_x,) or (n, n_x)
            N (N for a length coordinate, N m for an angle).

        Raises
        ------
        ModelError
            As `mass_matrix`, also for a non-finite wrench.

        Examples
        --------
        >>> from prm_sync import Model
        >>> Model().gravity([0.75, 0.0, 0.0]).round(2) + 0.0  # + 0.0: no -0.0 to print
        array([168.2,   0. ,   0. ])
        """
        res: FloatArray | None = self._fast["gravity"](X, theta, wrench, out)
        if res is None:
            res = self._invoke("gravity", X, theta, wrench, out=out)
        return res

    def bias(self, X: ArrayLike, Xdot: ArrayLike, theta: ArrayLike | None = None,
             wrench: ArrayLike | None = None, *,
             out: FloatArray | None = None) -> FloatArray:
        """The bias forces h = C(X, Xdot) Xdot + N(X), in one call.

        Parameters
        ----------
        X : array_like, shape (n_x,) or (n, n_x)
            Pose in the task coordinates (`task_coordinates`; the 2RPU-2SPR: [z, alpha,
            beta] in m, rad, rad).
        Xdot : array_like, shape (n_x,) or (n, n_x)
            Task velocity (the coordinates' units per s).
        theta : array_like, shape (n_theta,), optional
            Inertial parameters; None uses the configured ones.
        wrench : array_like, shape (6,), optional
            External platform wrench [f_e, n_e] (N, N m); None: none.
        out : ndarray, optional
            Where to write the result: a float64 array of the result's shape, C-contiguous,
            writeable, not overlapping the inputs; it is returned (no allocation per call).

        Returns
        -------
        ndarray, shape (n_x,) or (n, n_x)
            h (N for a length coordinate, N m for an angle).

        Raises
        ------
        ModelError
            As `coriolis`, also for an overflowing result (it is quadratic in Xdot).

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync import Model
        >>> model = Model()
        >>> X, Xdot = np.array([0.75, 0.1, -0.05]), np.array([0.01, 0.2, -0.1])
        >>> h = model.bias(X, Xdot)
        >>> bool(np.allclose(h, model.coriolis(X, Xdot) @ Xdot + model.gravity(X)))
        True
        """
        res: FloatArray | None = self._fast["bias"](X, Xdot, theta, wrench, out)
        if res is None:
            res = self._invoke("bias", X, Xdot, theta, wrench, out=out)
        return res

    def forward_dynamics(self, X: ArrayLike, Xdot: ArrayLike, F_X: ArrayLike,
                         theta: ArrayLike | None = None,
                         wrench: ArrayLike | None = None, *,
                         out: FloatArray | None = None) -> FloatArray:
        """The task acceleration Xddot = M^-1 (F_X - C Xdot - N).

        M is factorised by a scaled Cholesky decomposition, so it must be positive definite
        with a condition estimate within ``limits.cond_max``.

        Parameters
        ----------
        X : array_like, shape (n_x,) or (n, n_x)
            Pose in the task coordinates (`task_coordinates`; the 2RPU-2SPR: [z, alpha,
            beta] in m, rad, rad).
        Xdot : array_like, shape (n_x,) or (n, n_x)
            Task velocity (the coordinates' units per s).
        F_X : array_like, shape (n_x,) or (n, n_x)
            Task-space force, one entry per coordinate (N for a length, N m for an angle;
            the 2RPU-2SPR: [f_z, n_alpha, n_beta]); from actuator forces, F_X = J0^T tau_a.
        theta : array_like, shape (n_theta,), optional
            Inertial parameters; None uses the configured ones.
        wrench : array_like, shape (6,), optional
            External platform wrench (N, N m); None: none.
        out : ndarray, optional
            Where to write the result: a float64 array of the result's shape, C-contiguous,
            writeable, not overlapping the inputs; it is returned (no allocation per call).

        Returns
        -------
        ndarray, shape (n_x,) or (n, n_x)
            Xddot (the coordinates' units per s^2).

        Raises
        ------
        ModelError
            As `bias`, and ``ERR_ILL_CONDITIONED`` if M is not positive definite or too badly
            conditioned (the message gives its eigenvalues).

        Examples
        --------
        >>> from prm_sync import Model
        >>> model = Model()
        >>> X = [0.75, 0.0, 0.0]
        >>> model.forward_dynamics(X, [0, 0, 0], model.gravity(X)).round(12) + 0.0  # still
        array([0., 0., 0.])
        """
        res: FloatArray | None = self._fast["forward_dynamics"](X, Xdot, F_X, theta,
                                                                 wrench, out)
        if res is None:
            res = self._invoke("forward_dynamics", X, Xdot, F_X, theta, wrench, out=out)
        return res

    def _require_derivatives(self, name: str) -> None:
        """ModelError (ERR_UNSUPPORTED) naming the option unless the derivative kernels are
        emitted."""
        meta = self.library.meta
        if not meta.HAS_DERIVATIVES or name not in meta.SIGNATURES:
            raise ModelError(
                f"{name}: the model of {meta.ROBOT} ({self.library.origin}) was generated "
                "without the derivative kernels: generate it with `prm-sync generate "
                "--derivatives --out DIR` (or prm_sync.codegen.generate.generate(cfg, DIR, "
                "derivatives=True)) and load Model(config, library=DIR): "
                f"{self.status_text(Status.ERR_UNSUPPORTED)} (PRM_ERR_UNSUPPORTED)",
                Status.ERR_UNSUPPORTED)

    def forward_dynamics_derivatives(self, X: ArrayLike, Xdot: ArrayLike, F_X: ArrayLike,
                                     theta: ArrayLike | None = None,
                                     wrench: ArrayLike | None = None
                                     ) -> ForwardDynamicsDerivatives:
        """The partial derivatives of Xddot = FD(X, Xdot, F_X) (`forward_dynamics`).

        dXddot/dX = -M^-1 d(M a + C Xdot + N)/dX at a = Xddot, dXddot/dXdot = -M^-1
        d(C Xdot)/dXdot and dXddot/dF_X = M^-1, from the emitted kernel of the Jacobians of
        the inverse dynamics and the checked Cholesky factor of M
        (``prm_forward_dynamics_derivatives``, docs/c_api.rst). With Coulomb friction,
        sign(qdot) counts as constant.

        Parameters
        ----------
        X : array_like, shape (n_x,) or (n, n_x)
            Pose in the task coordinates (`task_coordinates`).
        Xdot : array_like, shape (n_x,) or (n, n_x)
            Task velocity.
        F_X : array_like, shape (n_x,) or (n, n_x)
            Task-space force (N for a length, N m for an angle); F_X = J0^T tau_a.
        theta : array_like, shape (n_theta,), optional
            Inertial parameters; None uses the configured ones.
        wrench : array_like, shape (6,), optional
            External platform wrench (N, N m); None: none.

        Returns
        -------
        ForwardDynamicsDerivatives
            The named tuple ``(dXddot_dX, dXddot_dXdot, dXddot_dF, Xddot)``: three arrays of
            shape (n_x, n_x) (one state) or (n, n_x, n_x) (a batch), entry [i, j] the
            derivative of Xddot_i by the j-th entry, and Xddot.

        Raises
        ------
        ModelError
            As `forward_dynamics`; ``ERR_UNSUPPORTED`` for a model generated without the derivative
            kernels (``prm-sync generate --derivatives``).

        Examples
        --------
        Generate the built-in robot with the derivative kernels (``prm-sync generate
        --derivatives --out DIR``; needs casadi and a C compiler), then linearise the dynamics
        about a state (x' = A x + B F for x = (X, Xdot)):

        >>> import pathlib, tempfile
        >>> import numpy as np
        >>> from prm_sync import Model, config, library
        >>> from prm_sync.codegen import generate
        >>> cfg, out = config.load(), pathlib.Path(tempfile.mkdtemp())
        >>> _ = generate.generate(cfg, out, derivatives=True)
        >>> _ = library.compile_model(out, dispatch=False, optimization="-O1")  # quicker
        >>> model = Model(cfg, library=out)
        >>> X, Xdot, F = [0.75, 0.05, 0.0], [0.1, 0.0, -0.2], [90.0, 1.0, 0.0]
        >>> dX, dXdot, dF, Xddot = model.forward_dynamics_derivatives(X, Xdot, F)
        >>> A = np.block([[np.zeros((3, 3)), np.eye(3)], [dX, dXdot]])
        >>> B = np.vstack([np.zeros((3, 3)), dF])
        >>> eps = 1e-6                                    # a central difference in X[0]
        >>> col = (model.forward_dynamics(np.add(X, [eps, 0, 0]), Xdot, F)
        ...        - model.forward_dynamics(np.subtract(X, [eps, 0, 0]), Xdot, F)) / (2 * eps)
        >>> bool(np.allclose(col, dX[:, 0], rtol=1e-6, atol=1e-6))
        True
        >>> dtau_dX, dtau_dF, tau_a = model.actuator_forces_derivatives(X, F)
        >>> dtau_dF.shape                                 # J0 (J0^T J0)^-1
        (4, 3)
        >>> batch = model.forward_dynamics_derivatives([X, X], [Xdot, Xdot], [F, F])
        >>> batch.dXddot_dX.shape
        (2, 3, 3)
        """
        self._require_derivatives("forward_dynamics_derivatives")
        res = self._fast["forward_dynamics_derivatives"](X, Xdot, F_X, theta, wrench, None)
        if res is None:
            res = self._invoke("forward_dynamics_derivatives", X, Xdot, F_X, theta, wrench)
        return ForwardDynamicsDerivatives(*res)

    def actuator_forces_derivatives(self, X: ArrayLike, F_X: ArrayLike
                                    ) -> ActuatorForcesDerivatives:
        """The partial derivatives of the minimum-norm tau_a = J0 (J0^T J0)^-1 F_X
        (`actuator_forces`).

        Parameters
        ----------
        X : array_like, shape (n_x,) or (n, n_x)
            Pose in the task coordinates (`task_coordinates`).
        F_X : array_like, shape (n_x,) or (n, n_x)
            Task-space force (N for a length, N m for an angle).

        Returns
        -------
        ActuatorForcesDerivatives
            The named tuple ``(dtau_dX, dtau_dF, tau_a)``: dtau_a/dX at F_X and dtau_a/dF_X
            = J0 (J0^T J0)^-1, shape (n_q, n_x) or (n, n_q, n_x), and tau_a.

        Raises
        ------
        ModelError
            As `actuator_forces`; ``ERR_UNSUPPORTED`` for a model generated without the derivative
            kernels (``prm-sync generate --derivatives``).

        Examples
        --------
        `forward_dynamics_derivatives` shows a model generated with the derivative kernels;
        the built-in model is generated without them:

        >>> from prm_sync import Model
        >>> Model().actuator_forces_derivatives([0.75, 0.0, 0.0], [90.0, 0.0, 0.0])
        Traceback (most recent call last):
        ...
        prm_sync.errors.ModelError: actuator_forces_derivatives: the model of 2RPU-2SPR ...
        without the derivative kernels: generate it with `prm-sync generate --derivatives ...
        """
        self._require_derivatives("actuator_forces_derivatives")
        res = self._fast["actuator_forces_derivatives"](X, F_X, None)
        if res is None:
            res = self._invoke("actuator_forces_derivatives", X, F_X)
        dtau_dX, dtau_dF, tau_a, _ = res
        return ActuatorForcesDerivatives(dtau_dX, dtau_dF, tau_a)

    def regressor(self, X: ArrayLike, Xdot: ArrayLike, Xdot_r: ArrayLike,
                  Xddot_r: ArrayLike, *,
                  out: FloatArray | None = None) -> FloatArray:
        """The regressor Y with Y theta = M Xddot_r + C(X, Xdot) Xdot_r + N (docs/model.md 5).

        The dynamics are linear in the inertial parameters; with Xdot_r = Xdot and Xddot_r =
        Xddot, Y theta = F_X. The controllers evaluate it at the reference velocity and
        acceleration.

        Parameters
        ----------
        X : array_like, shape (n_x,) or (n, n_x)
            Pose in the task coordinates (`task_coordinates`; the 2RPU-2SPR: [z, alpha,
            beta] in m, rad, rad).
        Xdot : array_like, shape (n_x,) or (n, n_x)
            Task velocity (the coordinates' units per s).
        Xdot_r : array_like, shape (n_x,) or (n, n_x)
            Reference velocity (units per s).
        Xddot_r : array_like, shape (n_x,) or (n, n_x)
            Reference acceleration (units per s^2).
        out : ndarray, optional
            Where to write the result: a float64 array of the result's shape, C-contiguous,
            writeable, not overlapping the inputs; it is returned (no allocation per call).

        Returns
        -------
        ndarray, shape (n_x, n_theta) or (n, n_x, n_theta)
            Y; its columns follow `prm_sync.config.THETA_NAMES`.

        Raises
        ------
        ModelError
            As `coriolis`, for any of the inputs.

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync import Model
        >>> model = Model()
        >>> X, Xdot = np.array([0.75, 0.1, -0.05]), np.array([0.01, 0.2, -0.1])
        >>> Y = model.regressor(X, Xdot, Xdot, np.zeros(3))
        >>> Y.shape
        (3, 36)
        >>> bool(np.allclose(Y @ model.theta, model.bias(X, Xdot)))
        True
        """
        res: FloatArray | None = self._fast["regressor"](X, Xdot, Xdot_r, Xddot_r, out)
        if res is None:
            res = self._invoke("regressor", X, Xdot, Xdot_r, Xddot_r, out=out)
        return res

    def base_regressor(self, X: ArrayLike, Xdot: ArrayLike, Xdot_r: ArrayLike,
                       Xddot_r: ArrayLike, *,
                       out: FloatArray | None = None) -> FloatArray:
        """The reduced regressor Y_b with Y_b beta = Y theta, beta = `base_parameters` (theta).

        Only n_base combinations of the parameters are identifiable; Y_b has one column per
        combination (`base_map` names them).

        Parameters
        ----------
        X, Xdot, Xdot_r, Xddot_r : array_like, shape (n_x,) or (n, n_x)
            As for `regressor`.
        out : ndarray, optional
            Where to write the result: a float64 array of the result's shape, C-contiguous,
            writeable, not overlapping the inputs; it is returned (no allocation per call).

        Returns
        -------
        ndarray, shape (n_x, n_base) or (n, n_x, n_base)
            Y_b.

        Raises
        ------
        ModelError
            As `regressor`.

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync import Model
        >>> model = Model()
        >>> X, V = np.array([0.75, 0.1, -0.05]), np.array([0.01, 0.2, -0.1])
        >>> Yb = model.base_regressor(X, V, V, np.zeros(3))
        >>> Yb.shape
        (3, 18)
        >>> bool(np.allclose(Yb @ model.base_parameters(), model.regressor(X, V, V, [0, 0, 0])
        ...                  @ model.theta))
        True
        """
        res: FloatArray | None = self._fast["base_regressor"](X, Xdot, Xdot_r,
                                                               Xddot_r, out)
        if res is None:
            res = self._invoke("base_regressor", X, Xdot, Xdot_r, Xddot_r, out=out)
        return res

    def base_parameters(self, theta: ArrayLike | None = None) -> FloatArray:
        """The base parameters beta = P theta of a parameter vector.

        Parameters
        ----------
        theta : array_like, shape (n_theta,) or (n, n_theta), optional
            Inertial parameters; None (the default) uses the configured ones.

        Returns
        -------
        ndarray, shape (n_base,) or (n, n_base)
            beta, in the order of ``base_map.names``.

        Raises
        ------
        ModelError
            If theta is not real numbers (strings, complex, bools, None are refused), has
            another shape, or holds NaN or an infinity (named with its position).

        Examples
        --------
        >>> from prm_sync import Model
        >>> model = Model()
        >>> beta = model.base_parameters()
        >>> beta.shape, model.base_map.names[7]
        ((18,), 'Iyy_upper_1 + Iyy_lower_1')
        """
        if theta is None:
            configured: FloatArray = self.theta @ self.base_map.P.T
            return configured
        th, _, single = _array(theta, "theta", (self.n_theta,))
        if not np.all(np.isfinite(th)):
            raise ModelError(f"base_parameters: {_nonfinite({'theta': th[0] if single else th})}")
        out: FloatArray = th @ self.base_map.P.T
        return out[0] if single else out

    @property
    def base_map(self) -> BaseParameterMap:
        """The generated base parameters, with names, defining indices and P (beta = P theta)."""
        return self.library.base_map

    @overload
    def actuator_forces(self, X: ArrayLike, F_X: ArrayLike, *,
                        return_cond: Literal[False] = ...,
                        out: FloatArray | None = None) -> FloatArray: ...

    @overload
    def actuator_forces(self, X: ArrayLike, F_X: ArrayLike, *,
                        return_cond: Literal[True],
                        out: FloatArray | None = None) -> ForcesResult: ...

    def actuator_forces(self, X: ArrayLike, F_X: ArrayLike, *,
                        return_cond: bool = False,
                        out: FloatArray | None = None) -> FloatArray | ForcesResult:
        """Minimum-norm actuator forces tau_a = J0 (J0^T J0)^-1 F_X, so J0^T tau_a = F_X.

        With more actuators than coordinates (n_q > n_x: the 2RPU-2SPR's 4 and 3, redundant
        actuation), of the forces that produce F_X this is the one of least Euclidean norm;
        with n_q = n_x it is the only one.

        Parameters
        ----------
        X : array_like, shape (n_x,) or (n, n_x)
            Pose in the task coordinates (`task_coordinates`; the 2RPU-2SPR: [z, alpha,
            beta] in m, rad, rad).
        F_X : array_like, shape (n_x,) or (n, n_x)
            Task-space force, one entry per coordinate (N for a length, N m for an angle;
            the 2RPU-2SPR: [f_z, n_alpha, n_beta]).
        return_cond : bool, optional
            If True, also return the condition estimate of J0^T J0.
        out : ndarray, optional
            Where to write tau_a: a float64 array of its shape, C-contiguous, writeable, not
            overlapping the inputs; it is returned (no allocation per call for tau_a).

        Returns
        -------
        ndarray or ForcesResult
            tau_a, shape (n_q,) or (n, n_q) (N); with ``return_cond=True`` the named tuple
            ``(tau_a, cond)``, cond a float (one state) or shape (n,).

        Raises
        ------
        ModelError
            For a bad or non-finite input, an invalid pose, or ``ERR_ILL_CONDITIONED`` where
            cond(J0^T J0) > ``limits.cond_max`` (a singular or near-singular pose).

        Examples
        --------
        >>> from prm_sync import Model
        >>> model = Model()
        >>> X = [0.75, 0.0, 0.0]
        >>> model.actuator_forces(X, model.gravity(X)).round(3)    # the static forces
        array([42.766, 42.766, 42.766, 42.766])
        """
        outs = None if out is None else (out, None)
        r = self._fast["actuator_forces"](X, F_X, outs)
        tau, cond = self._invoke("actuator_forces", X, F_X, out=outs) if r is None else r
        if not return_cond:
            return tau  # type: ignore[no-any-return]
        if cond.ndim == 1:  # one state: a scalar
            return ForcesResult(tau, float(cond[0]))
        return ForcesResult(tau, cond[:, 0])
