"""Least squares on the stacked samples: the base parameters with their standard errors,
condition numbers and warnings (`least_squares`, `identify`, `Identification`).

Units: masses kg, first moments kg m, inertias kg m^2, friction N s/m and N, damping
N m s/rad (`KIND_UNITS`; each base parameter has the unit of the standard parameter that
defines it); forces N, N m.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import theta_layout
from .. import units as _units
from ..library import force_units as library_force_units
from ..model import Model, ModelError

if TYPE_CHECKING:  # only in annotations: both modules build on this one
    from .consistent import Consistent
    from .validation import Validation

#: Warn when the condition number of the column-scaled regressor exceeds this.
COND_WARNING = 1e4
#: A base parameter whose standard error exceeds this fraction of its value is reported as
#: poorly determined.
POOR_RELATIVE_SE = 0.3
#: Relative precision of data and arithmetic: the residual's standard deviation is taken as
#: at least this fraction of the RMS force (an exact fit has rounding-level residuals).
NUMERICAL_FLOOR = 1e-9


def base_regressor(model: Model, X: Any, Xdot: Any, Xdot_r: Any, Xddot_r: Any) -> np.ndarray:
    """The base regressor Y_b with Y_b beta = Y theta (`Model.base_regressor`).

    Parameters
    ----------
    model : Model
        The model.
    X : array_like, shape (n_x,) or (n, n_x)
        Pose in the task coordinates (the 2RPU-2SPR's [z, alpha, beta], m, rad, rad).
    Xdot, Xdot_r : array_like, shape (n_x,) or (n, n_x)
        Velocity and reference velocity (the coordinates' units per s).
    Xddot_r : array_like, shape (n_x,) or (n, n_x)
        Reference acceleration (per s^2).

    Returns
    -------
    ndarray, shape (n_x, n_base) or (n, n_x, n_base)

    Raises
    ------
    ModelError
        For a bad input or a pose outside the workspace.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.identification import base_regressor
    >>> base_regressor(Model(), [0.75, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]).shape
    (3, 18)
    """
    return model.base_regressor(X, Xdot, Xdot_r, Xddot_r)


#: The unit of each kind of parameter (`prm_sync.theta_layout.KINDS`) for a prismatic
#: actuator (q in m); a direct drive's "rotor inertia" is its moving mass (kg); a rotary
#: actuator's (q in rad) friction is in N m s/rad and N m (`parameter_units`).
KIND_UNITS = {"mass": "kg", "inertia": "kg m^2", "first_moment": "kg m",
              "inertia_origin": "kg m^2", "product": "kg m^2", "actuator_inertia": "kg m^2",
              "viscous": "N s/m", "coulomb": "N", "offset": "N", "damping": "N m s/rad"}


def parameter_units(model: Model) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The units of the standard and of the base parameters.

    Parameters
    ----------
    model : Model
        The model (its parameter kinds, `Model.theta_kinds`, and base map).

    Returns
    -------
    tuple of (tuple of str, tuple of str)
        Per standard parameter (n_theta), then per base parameter (n_base; the unit of the
        standard parameter that defines it): 'kg' for a mass, 'kg m' for a first moment,
        'kg m^2' for an inertia or a rotor's inertia (kg for a direct linear drive's moving
        mass), 'N s/m', 'N' and 'N m s/rad' for viscous, Coulomb or constant friction and
        damping (`KIND_UNITS`); 'N m s/rad' and 'N m' for a rotary actuator's friction
        (`Model.actuator_units`).

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.identification import parameter_units
    >>> std, base = parameter_units(Model())
    >>> std[:2], len(base)
    (('kg', 'kg m^2'), 18)
    """
    names = model.library.meta.THETA_NAMES
    kinds = tuple(getattr(model.library.meta, "THETA_KINDS", ()) or ())
    if len(kinds) != len(names):  # a model generated before theta had kinds
        kinds = tuple("mass" if n.startswith("m_") else "inertia" for n in names)
    std = [KIND_UNITS.get(k, "") for k in kinds]
    transmissions = list(getattr(model.library.meta, "TRANSMISSIONS", ()) or ())
    q_units = model.actuator_units
    limb = -1  # the actuator block [Ia, Fv, Fc, Fo] of each limb in turn
    for i, k in enumerate(kinds):
        if k == "actuator_inertia":
            limb += 1
            rotary = limb < len(q_units) and q_units[limb] == "rad"
            if not rotary and limb < len(transmissions) and transmissions[limb][0] == "direct":
                std[i] = "kg"  # a direct linear drive's moving mass
        elif k in ("viscous", "coulomb", "offset") and 0 <= limb < len(q_units):
            u = q_units[limb]
            std[i] = _units.viscous(u) if k == "viscous" else _units.effort(u)
    return tuple(std), tuple(std[i] for i in model.base_map.independent)


def force_units(model: Model) -> tuple[str, ...]:
    """The unit of the generalised force of each task coordinate: N for a coordinate in m,
    N m for one in rad, J/UNIT otherwise.

    Parameters
    ----------
    model : Model
        The model (its `Model.coordinate_units`).

    Returns
    -------
    tuple of str, one per task coordinate

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.identification import force_units
    >>> force_units(Model())
    ('N', 'N m', 'N m')
    """
    return library_force_units(model.coordinate_units)


@dataclass
class Identification:
    """Least-squares base parameters and what goes with them.

    Parameters
    ----------
    beta : ndarray, shape (n_base,)
        The estimates, in the units of `units`.
    std_error : ndarray, shape (n_base,)
        Their standard errors.
    cond : float
        Condition number of the stacked weighted regressor.
    cond_scaled : float
        The same with unit-norm columns (insensitive to the parameters' units).
    residual_rms : ndarray, shape (n_x,)
        RMS residual per task component (`force_units`).
    n_samples : int
        Samples used.
    notes : list of str
        What was derived from the log, and how.
    names, units : tuple of str
        The base parameters' definitions (e.g. "Iyy_upper_1 + Iyy_lower_1") and units.
    cov : ndarray, shape (n_base, n_base)
        Covariance of beta.
    weights : ndarray, shape (n_x,)
        The row weights used (1/N, 1/(N m)).
    warnings, poorly_determined : list of str
        Warnings, and the combinations of the smallest singular values of the scaled
        regressor, as text.
    information : ndarray, shape (n_base, n_base)
        The information matrix (inverse covariance).
    method, path : str
        "exact" or "filtered", and the log's file.
    force_units : tuple of str
        The unit of each row's force (`force_units`), for the text.
    consistent : Consistent, optional
        The physically consistent standard parameters (`consistent_parameters`), if computed.
    validation : list of Validation
        The predictions on other logs (`validate`).

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> result = idn.identify_log(model, log)
    >>> result.method, result.n_samples, result.beta.shape
    ('exact', 500, (18,))
    >>> bool(abs(result.beta - model.base_parameters()).max() < 1e-6)   # exact data
    True
    """

    beta: np.ndarray
    std_error: np.ndarray
    cond: float
    cond_scaled: float
    residual_rms: np.ndarray
    n_samples: int
    notes: list[str]
    names: tuple[str, ...] = field(default=())
    units: tuple[str, ...] = field(default=())
    cov: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    weights: np.ndarray = field(default_factory=lambda: np.ones(0))
    warnings: list[str] = field(default_factory=list)
    poorly_determined: list[str] = field(default_factory=list)
    information: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    method: str = ""
    path: str = ""
    consistent: Consistent | None = None
    validation: list[Validation] = field(default_factory=list)
    force_units: tuple[str, ...] = field(default=())

    def table(self, reference: np.ndarray | None = None) -> str:
        """The estimates as a text table (what ``prm-sync identify`` prints).

        Parameters
        ----------
        reference : array_like, shape (n_base,), optional
            Values to compare with (e.g. ``model.base_parameters()``): adds the columns
            "configured" and "(LS-cfg)/se".

        Returns
        -------
        str
            A line per base parameter (name, unit, estimate, standard error, and the consistent
            estimate if computed), then the samples, condition numbers, residual RMS, the
            validations, notes and warnings.

        Examples
        --------
        >>> import tempfile
        >>> from prm_sync import Model, simulate
        >>> from prm_sync import identification as idn
        >>> model = Model()
        >>> log = tempfile.mkdtemp() + "/run.npz"
        >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
        >>> idn.identify_log(model, log).table().splitlines()[1].split()
        ['m_platform', 'kg', '12.75', '...', '12.75']
        """
        from ..reporting import wrap_table

        names = self.names or tuple(f"beta[{i}]" for i in range(self.beta.size))
        units = self.units or ("",) * self.beta.size
        head = ["base parameter", "unit", "LS estimate", "std err"]
        widths = [56, 11, 12, 10]
        cons = self.consistent.beta if self.consistent is not None else None
        if cons is not None:
            head.append("consistent")
            widths.append(12)
        if reference is not None:
            head += ["configured", "(LS-cfg)/se"]
            widths += [12, 12]
        rows = []
        for i, name in enumerate(names):
            row = [name, units[i], f"{self.beta[i]:.5g}", f"{self.std_error[i]:.3g}"]
            if cons is not None:
                row.append(f"{cons[i]:.5g}")
            if reference is not None:
                z = ((self.beta[i] - reference[i]) / self.std_error[i] if self.std_error[i]
                     else 0.0)
                row += [f"{reference[i]:.5g}", f"{z:.2f}"]
            rows.append(row)
        # A long name (a base parameter regrouping many) wraps onto further lines, indented.
        lines = wrap_table(head, rows, widths, "<<" + ">" * (len(widths) - 2)).splitlines()
        lines.append(f"{self.method} log, {self.n_samples} samples; condition number "
                     f"{self.cond:.4g} (unit columns {self.cond_scaled:.4g}); residual RMS "
                     f"{np.array2string(self.residual_rms, precision=3)} "
                     f"[{', '.join(self.force_units or ('',) * self.residual_rms.size)}]")
        if self.consistent is not None:
            c = self.consistent
            lines.append(f"consistent estimate: {c.active} constraints active, base-parameter "
                         f"distance {c.distance:.3g} standard errors (Mahalanobis), QP "
                         f"{c.iterations} iterations")
        for v in self.validation:
            lines.append(v.text())
        lines += [f"note: {n}" for n in self.notes]
        lines += [f"poorly determined: {p}" for p in self.poorly_determined]
        lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Everything, as JSON-ready Python values (``prm-sync identify --json``).

        Returns
        -------
        dict
            log, method, n_samples, base_parameters (name, unit, estimate, std_error each),
            covariance, cond, cond_scaled, residual_rms, weights, notes, warnings,
            poorly_determined, consistent (if computed) and validation.

        Examples
        --------
        >>> import tempfile
        >>> from prm_sync import Model, simulate
        >>> from prm_sync import identification as idn
        >>> model = Model()
        >>> log = tempfile.mkdtemp() + "/run.npz"
        >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
        >>> d = idn.identify_log(model, log, consistent=False).to_dict()
        >>> d["method"], d["base_parameters"][0]["name"], "consistent" in d
        ('exact', 'm_platform', False)
        """
        d: dict[str, Any] = {
            "log": self.path, "method": self.method, "n_samples": self.n_samples,
            "base_parameters": [
                {"name": n, "unit": u, "estimate": float(b), "std_error": float(s)}
                for n, u, b, s in zip(self.names, self.units, self.beta, self.std_error)],
            "covariance": self.cov.tolist(), "cond": self.cond,
            "cond_scaled": self.cond_scaled, "residual_rms": self.residual_rms.tolist(),
            "weights": self.weights.tolist(), "notes": self.notes, "warnings": self.warnings,
            "poorly_determined": self.poorly_determined,
        }
        if self.consistent is not None:
            d["consistent"] = self.consistent.to_dict()
        d["validation"] = [v.to_dict() for v in self.validation]
        return d

    def to_json(self) -> str:
        """`to_dict` as JSON text (NaN allowed).

        Returns
        -------
        str

        Examples
        --------
        >>> import tempfile
        >>> from prm_sync import Model, simulate
        >>> from prm_sync import identification as idn
        >>> model = Model()
        >>> log = tempfile.mkdtemp() + "/run.npz"
        >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
        >>> import json
        >>> json.loads(idn.identify_log(model, log, consistent=False).to_json())["n_samples"]
        500
        """
        return json.dumps(self.to_dict(), indent=2, allow_nan=True)


def _combination(v: np.ndarray, names: tuple[str, ...], limit: int = 4) -> str:
    """'0.71 beta[3] (m_lower_1) - 0.70 beta[6] (m_upper_1)' for a unit vector v."""
    order = np.argsort(-np.abs(v))[:limit]
    parts = []
    for k, i in enumerate(order):
        if abs(v[i]) < 0.05 * abs(v[order[0]]):
            break
        sign = "-" if v[i] < 0 else ("+" if k else "")
        parts.append(f"{sign} {abs(v[i]):.2f} [{names[i]}]".strip())
    return " ".join(parts)


def identify(model: Model, X: Any, Xdot: Any, Xddot: Any, F_X: Any,
             weights: Any = None) -> Identification:
    """Least-squares base parameters from samples of the motion and the applied forces.

    Solves F_X = Y_b(X, Xdot, Xdot, Xddot) beta in the least-squares sense, stacked over the
    samples (`least_squares`).

    Parameters
    ----------
    model : Model
        The model (its base regressor).
    X : array_like, shape (n, n_x)
        Poses in the task coordinates (the 2RPU-2SPR's [z, alpha, beta], m, rad, rad).
    Xdot : array_like, shape (n, n_x)
        Task velocities (the coordinates' units per s).
    Xddot : array_like, shape (n, n_x)
        Task accelerations (per s^2).
    F_X : array_like, shape (n, n_x)
        Task forces (`force_units`: N, N m); from actuator forces, F_X = J0(X)^T tau_a.
    weights : None, "auto" or array_like, shape (n_x,), optional
        Row weights, as for `least_squares`.

    Returns
    -------
    Identification

    Raises
    ------
    ModelError
        If the arrays' shapes differ from (n, n_x), a row is not finite, there are too few
        samples, the weights are bad, a sample is outside the model's domain, or the data
        leave a base parameter unidentified (rank deficient).

    Examples
    --------
    Exact forces at random states recover the configured base parameters:

    >>> import numpy as np
    >>> from prm_sync import Model
    >>> from prm_sync.identification import identify
    >>> model = Model()
    >>> rng = np.random.default_rng(0)
    >>> X = np.column_stack([rng.uniform(0.7, 0.8, 50), rng.uniform(-0.2, 0.2, (50, 2))])
    >>> V, A = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    >>> F_X = model.regressor(X, V, V, A) @ model.theta             # exact dynamics
    >>> est = identify(model, X, V, A, F_X)
    >>> bool(np.allclose(est.beta, model.base_parameters(), rtol=1e-8))
    True
    """
    X, Xdot, Xddot, F_X = (np.ascontiguousarray(a, dtype=float) for a in (X, Xdot, Xddot, F_X))
    n, n_x = X.shape[0], model.n_x
    for name, a in (("X", X), ("Xdot", Xdot), ("Xddot", Xddot), ("F_X", F_X)):
        if a.ndim != 2 or a.shape != (n, n_x):
            raise ModelError(f"{name}: expected shape ({n}, {n_x}) like X, got {a.shape}")
        if not np.all(np.isfinite(a)):
            row = int(np.argwhere(~np.isfinite(a))[0][0])
            raise ModelError(f"{name}: row {row} is not finite: {a[row].tolist()}", row=row)
    enough_samples(model, n, "")
    W = model.base_regressor(X, Xdot, Xdot, Xddot)
    return least_squares(model, W, F_X, weights=weights)


def enough_samples(model: Model, n: int, where: str = "") -> None:
    """Check that n samples of n_x equations each can determine the n_base base parameters.

    Parameters
    ----------
    model : Model
        The model (n_x, n_base).
    n : int
        Samples.
    where : str, optional
        Prefix of the message (the log's name and ": ").

    Raises
    ------
    ModelError
        If ``n * n_x < n_base + 1`` (no degree of freedom left for the residual) or n is
        below ``n_base // n_x + 1``.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.identification.regression import enough_samples
    >>> enough_samples(Model(), 7)
    >>> enough_samples(Model(), 6, "log.csv: ")
    Traceback (most recent call last):
        ...
    prm_sync.errors.ModelError: log.csv: too few samples: 6, at least 7 are needed ...
    """
    need = model.n_base // model.n_x + 1
    if n * model.n_x < model.n_base + 1 or n < need:
        raise ModelError(f"{where}too few samples: {n}, at least {need} are needed for "
                         f"{model.n_base} base parameters from {model.n_x} equations each")


def least_squares(model: Model, W: np.ndarray, F: np.ndarray, *, weights: Any = None,
                  noise_std: np.ndarray | None = None, where: str = "") -> Identification:
    """Weighted least squares on W beta = F.

    Parameters
    ----------
    model : Model
        The model (the base parameters' names and units).
    W : ndarray, shape (n, n_x, n_base)
        The base regressor per sample.
    F : ndarray, shape (n, n_x)
        The forces (`force_units`).
    weights : None, "auto" or array_like, shape (n_x,), optional
        None: 1 per component; "auto": 1 / the residual RMS of each component from an
        unweighted first pass (Gautier's weighting by the noise of each equation); or n_x
        positive numbers.
    noise_std : ndarray, shape (n_x,), optional
        The stated noise of F per component (N, N m): turns on the check of the residual
        against it (a warning when the model does not explain the data).
    where : str, optional
        Prefix of the messages (the log's name).

    Returns
    -------
    Identification

    Raises
    ------
    ModelError
        For too few samples, bad weights, or a rank-deficient regressor (naming the
        unidentifiable combinations of base parameters).

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> reg = idn.prepare(model, idn.load_log(model, log))
    >>> idn.least_squares(model, reg.W, reg.F).n_samples
    500
    """
    n, n_x, n_base = W.shape
    names = model.base_map.names
    enough_samples(model, n, where)
    if weights is None:
        w = np.ones(n_x)
    elif isinstance(weights, str) and weights == "auto":
        first = least_squares(model, W, F, where=where)
        floor = NUMERICAL_FLOOR * max(float(np.sqrt(np.mean(F**2))), 1e-300)
        w = 1.0 / np.maximum(first.residual_rms, floor)
        w = w / w.max()
    else:
        try:
            w = np.asarray(weights, float)
        except (TypeError, ValueError):
            w = np.zeros(0)
        if w.shape != (n_x,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise ModelError(f"weights: expected {n_x} positive numbers, got {weights!r}")
    A = (W * w[None, :, None]).reshape(-1, n_base)
    b = (F * w).reshape(-1)
    cols = np.linalg.norm(A, axis=0)
    zero = np.flatnonzero(cols == 0)
    if zero.size:
        raise ModelError(f"{where}rank-deficient log: the data do not excite "
                         + ", ".join(f"[{names[i]}]" for i in zero)
                         + " (their regressor columns are zero)")
    As = A / cols
    U, s, Vt = np.linalg.svd(As, full_matrices=False)
    tol = max(As.shape) * np.finfo(float).eps * s[0] * 10
    if s[-1] <= tol:
        null = [Vt[k] / cols for k in range(len(s)) if s[k] <= tol]
        combos = "; ".join(_combination(v / np.linalg.norm(v), names) for v in null)
        raise ModelError(f"{where}rank-deficient log: rank {int(np.sum(s > tol))} of {n_base}; "
                         f"the data do not determine these combinations of base parameters "
                         f"(unit coefficients): {combos}. Use a trajectory that excites "
                         "them (prm-sync excitation)")
    # beta = diag(1/cols) V diag(1/s) U^T b
    beta = (Vt.T @ ((U.T @ b) / s)) / cols
    r = b - A @ beta
    dof = A.shape[0] - n_base
    # The residual variance, at least (NUMERICAL_FLOOR x the RMS force)^2: data and
    # arithmetic are not more precise than that, even when the fit is exact.
    sigma2 = max(float(r @ r) / dof, (NUMERICAL_FLOOR * float(np.sqrt(np.mean(b**2)))) ** 2)
    Ainv = Vt.T / s  # (A/cols)^+ covariance factor
    cov = sigma2 * (Ainv @ Ainv.T) / np.outer(cols, cols)
    se = np.sqrt(np.diag(cov))
    resid = F - np.einsum("nij,j->ni", W, beta)
    rms = np.sqrt(np.mean(resid**2, axis=0))
    std_units, units = parameter_units(model)
    # Inverse covariance (an exact fit, sigma2 = 0, keeps A^T A: only its shape is used then).
    info = (A.T @ A) / sigma2 if sigma2 > 0 else A.T @ A  # sigma2 = 0 only for F = 0
    result = Identification(
        beta=beta, std_error=se, cond=float(np.linalg.cond(A)), cond_scaled=float(s[0] / s[-1]),
        residual_rms=rms, n_samples=n, notes=[], names=names, units=units, cov=cov,
        weights=w, information=info, force_units=force_units(model))
    # Poorly determined: relative standard error above POOR_RELATIVE_SE, and the directions
    # of the smallest singular values.
    rel = se / np.maximum(np.abs(beta), 1e-300)
    for i in np.flatnonzero(rel > POOR_RELATIVE_SE):
        result.poorly_determined.append(
            f"[{names[i]}] = {beta[i]:.4g} +- {se[i]:.2g} {units[i]} (relative standard error "
            f"{rel[i]:.2g})")
    for k in range(min(2, len(s))):
        v = Vt[-1 - k] / cols
        result.poorly_determined.append(
            f"singular value {s[-1 - k] / s[0]:.2g} of the largest (unit columns): "
            + _combination(v / np.linalg.norm(v), names))
    if result.cond_scaled > COND_WARNING:
        result.warnings.append(
            f"condition number {result.cond_scaled:.3g} (unit columns) above {COND_WARNING:g}: "
            "the trajectory excites some combinations weakly; the estimates of those are "
            "sensitive to noise and model errors (see 'poorly determined')")
    if noise_std is not None:
        stated = np.asarray(noise_std, float)
        scale = float(np.sqrt(np.mean(F**2)))
        far = rms > 3 * stated + 1e-9 * scale
        if np.any(far):
            comp = ", ".join(f"component {j}: {rms[j]:.3g} against {stated[j]:.3g}"
                             for j in np.flatnonzero(far))
            result.warnings.append(
                f"the residual is far above the stated noise ({comp}, in N or N m): the model "
                "does not explain the data (unmodelled friction or disturbance, wrong "
                "geometry, misaligned time stamps)")
    _check_physical(model, result)
    return result


def _check_physical(model: Model, result: Identification) -> None:
    """Warn for base parameters that must be positive (or non-negative) for any physical robot
    and are not: those whose definition adds, with positive coefficients, only masses and
    principal inertias (positive), or the rotor inertias, friction and damping coefficients
    (non-negative). Coefficients below 1e-9 of a row's largest are rounding of the base map."""
    P = model.base_map.P
    kinds = tuple(getattr(model.library.meta, "THETA_KINDS", ()) or ())
    if len(kinds) != P.shape[1]:
        kinds = tuple("mass" if u == "kg" else "inertia" for u in parameter_units(model)[0])
    for i, row in enumerate(P):
        big = np.abs(row) > 1e-9 * np.abs(row).max()
        used = {kinds[j] for j in np.flatnonzero(big)}
        if not (np.all(row[big] > 0) and all(theta_layout.SIGN.get(k) == 1 for k in used)):
            continue
        strict = bool(used & {"mass", "inertia"})
        if (result.beta[i] > 0) if strict else (result.beta[i] >= 0):
            continue
        kind = ("mass" if result.units[i] == "kg" else "inertia") if strict else "coefficient"
        need = "positive" if strict else "non-negative"
        result.warnings.append(
            f"the {kind} estimate [{result.names[i]}] = {result.beta[i]:.4g} "
            f"{result.units[i]} is not physical (it must be {need})")
