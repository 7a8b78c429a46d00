"""The samples of the regression F = W beta from a log (`prepare`, `Regression`): exactly from
a simulator's log, or filtered, differentiated and decimated from a measured one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from prm_sync.config.settings import finite_number

from ..model import Model, ModelError
from .filters import lowpass_kernel, trajectory_bandwidth, zero_phase_fir
from .log import Log

FORCE_MODES = ("auto", "received", "commanded")
VELOCITY_SOURCES = ("auto", "position", "velocity")
#: Default cut-off: this many times the trajectory's bandwidth, at most this fraction of
#: the sampling rate.
CUTOFF_FACTOR = 20.0
CUTOFF_MAX_FRACTION = 0.05
#: Default half-width of the window dropped about a velocity reversal of a measured log, in
#: periods of the cut-off (3 / f_c; see `prepare`).
REVERSAL_WINDOW_FACTOR = 3.0


@dataclass
class Regression:
    """Stacked samples of F = W beta (`prepare`), and how they were made.

    Parameters
    ----------
    W : ndarray, shape (n, n_x, n_base)
        The base regressor per sample.
    F : ndarray, shape (n, n_x)
        The task-space forces (`force_units`: N, N m).
    t : ndarray, shape (n,)
        Their times (s).
    method : str
        "exact" or "filtered".
    notes : list of str
        What was derived and how.
    path : str, optional
        The log's file.
    cutoff : float, optional
        The filter's cut-off (Hz), for a filtered log.
    decimation : int, optional
        Every how many samples one was kept.
    noise_std : ndarray, shape (n_x,), optional
        The stated noise of F per component after the preparation (N, N m), when the log
        states it (a simulator log's disturbance amplitude).
    force : str, optional
        The force used: "received" or "commanded".

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> reg = idn.prepare(model, idn.load_log(model, log))
    >>> reg.method, reg.W.shape, reg.F.shape
    ('exact', (500, 3, 18), (500, 3))
    """

    W: np.ndarray
    F: np.ndarray
    t: np.ndarray
    method: str
    notes: list[str]
    path: str = ""
    cutoff: float | None = None
    decimation: int = 1
    noise_std: np.ndarray | None = None
    force: str = "received"


def _forces(model: Model, log: Log, force: str, X_force: np.ndarray) -> tuple[np.ndarray, str,
                                                                              list[str]]:
    """The task-space force of each sample, and which one (received or commanded)."""
    c, notes = log.columns, list[str]()
    if force not in FORCE_MODES:
        raise ModelError(f"force: expected one of {', '.join(FORCE_MODES)}, got {force!r}")
    if force == "auto":
        force = "received" if "F_X" in c or log.has("tau_a", "tau_d") else "commanded"
    if force == "received":
        if "F_X" in c:
            return c["F_X"], force, notes
        if not log.has("tau_a", "tau_d"):
            raise ModelError(f"{log.path}: force = 'received' needs the column F_X, or tau_a "
                             "and tau_d")
        J0 = model.jacobian(X_force)
        return np.einsum("nij,ni->nj", J0, c["tau_a"]) - c["tau_d"], force, notes
    if "tau_a" in c:
        J0 = model.jacobian(X_force)
        F = np.einsum("nij,ni->nj", J0, c["tau_a"])
        notes.append("F_X = J0(X)^T tau_a: an unknown disturbance acts as noise")
        return F, force, notes
    if "F_X" in c:
        return c["F_X"], force, notes
    raise ModelError(f"{log.path}: the log has neither F_X nor tau_a (no force to identify "
                     "from)")


def _pose(model: Model, log: Log) -> tuple[np.ndarray, list[str]]:
    c = log.columns
    if "X" in c:
        return c["X"], []
    if "q" not in c:
        raise ModelError(f"{log.path}: the log has neither X nor q (the pose)")
    X0 = np.broadcast_to(np.asarray(model.config.trajectory.offset, float), (log.n, model.n_x))
    try:
        X = model.forward_kinematics(c["q"], X0)
    except ModelError as exc:
        raise ModelError(f"{log.path}: column q: forward kinematics failed at row {exc.row}: "
                         f"{exc}", row=exc.row) from None
    return X, ["X from q by the forward kinematics"]


def _sample_rate(log: Log) -> float:
    if "t" not in log.columns:
        raise ModelError(f"{log.path}: the log has no t (the sample times are needed to "
                         "differentiate)")
    t = log.columns["t"]
    dt = np.diff(t)
    if dt.size == 0:
        raise ModelError(f"{log.path}: too few samples: {log.n}")
    step = float(np.median(dt))
    bad = np.flatnonzero(~(np.abs(dt - step) <= 1e-6 * abs(step)))
    if not step > 0 or bad.size:
        i = int(bad[0]) + 1 if bad.size else 1
        raise ModelError(f"{log.path}: column t, row {i}: the samples must be equally spaced "
                         f"and increasing (step {step:g} s; t[{i - 1}] = {t[i - 1]!r}, "
                         f"t[{i}] = {t[i]!r})", row=i)
    return 1.0 / step


def prepare(model: Model, log: Log, *, force: str = "auto", cutoff: float | None = None,
            decimation: int | None = None, velocity_from: str = "auto",
            hold: bool | None = None, filtered: bool | None = None,
            reversal_window: float | None = None) -> Regression:
    """The samples of the regression F = W beta from a log.

    Exact (the log has Xddot, and the force is the one received, or no disturbance acted):
    W = Y_b(X, Xdot, Xdot, Xddot) per sample, F the logged force.

    Filtered (no Xddot; or forced with ``filtered=True``, e.g. the commanded force of a log
    with a disturbance, whose own acceleration is then in Xddot): a measured log.

    - A zero-phase FIR low-pass (`lowpass_kernel`; cut-off `cutoff` Hz, default
      ``CUTOFF_FACTOR`` x the motion's bandwidth, at most ``CUTOFF_MAX_FRACTION`` of the
      sampling rate) is applied to the pose and to the forces (parallel filtering), and to
      the velocities when they are used.
    - Velocity and acceleration are central differences of the filtered signal: from the
      pose (``velocity_from="position"``, the default when a pose is logged: encoders are
      precise, and the derivative of a filtered position with 1e-6 noise is far less noisy
      than a logged velocity) or from the logged velocity (Xdot, or qdot mapped by J0).
    - `hold` (default: when the force comes from tau_a and the log is at the configuration's
      control rate, i.e. its interval is at most 1.5 control periods): tau_a is held over
      each sample interval (a digital controller's zero-order hold), so the force of sample k
      acts from t_k to t_k+1. It is evaluated with J0 at the middle of the interval and
      filtered with a half-sample offset, which aligns it with the central differences.
    - The first and last (len(kernel) - 1) / 2 samples are dropped (the filter does not fit
      there), then the samples are decimated by `decimation` (default: the sampling rate
      over the filter's noise bandwidth 1 / sum(h^2) samples, i.e. about half the cut-off's
      Nyquist rate, so that filtered noise and the slow errors of the derived signals are
      nearly uncorrelated between the kept samples and the standard errors hold: over 40
      disturbance seeds they cover the true values as a calibrated, slightly conservative
      estimator does).

    - With Coulomb friction in the model (actuators with friction: Fc sign(qdot)): its
      regressor columns are J0_i^T sign(qdot_i) at the filtered velocity, low-pass filtered
      like the force (the force's step at a reversal is smoothed by the filter, and so must
      be the column that explains it), which costs another half kernel at each end; and the
      samples within `reversal_window` of a sign change of an actuator's filtered velocity
      are dropped: about a reversal the motion sticks, or chatters at the control rate, and
      the friction there is not sign(qdot) of a filtered velocity (measured on the geared
      3-RPS, 20 Hz cut-off, exact forces: RMS residual of the true parameters 0.18 N with
      every sample, 0.016 N dropping 1 / f_c about each reversal, 1.5e-3 N with 2 / f_c,
      2.6e-4 N with 3 / f_c, the default: below 2 / f_c the rest biases the weakly
      excited parameters by some 10 %). A real robot's stiction and Stribeck friction sit
      there too.

    Parameters
    ----------
    model : Model
        The model.
    log : Log
        The log (`load_log`, `Log.from_result`).
    force : {"auto", "received", "commanded"}, optional
        The force regressed on: the one the plant received (F_X, or J0^T tau_a - tau_d), or
        the commanded J0^T tau_a; "auto": received when the log has it.
    cutoff : float, optional
        The low-pass cut-off (Hz) of a filtered log.
    decimation : int, optional
        Keep one sample in this many (filtered log).
    velocity_from : {"auto", "position", "velocity"}, optional
        Where the velocity of a filtered log comes from.
    hold : bool, optional
        Whether the force is held over each sample interval.
    filtered : bool, optional
        Force the filtered (True) or exact (False) treatment; None: by the log's columns.
    reversal_window : float, optional
        Samples of a filtered log within this many seconds of an actuator's velocity
        reversal are dropped (a model with Coulomb friction only; default
        ``REVERSAL_WINDOW_FACTOR / cutoff``; 0 keeps them).

    Returns
    -------
    Regression

    Raises
    ------
    ModelError
        For a bad option value (named), a log without a pose or without forces, too few
        samples for the filter, or an uneven sampling rate.

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> reg = idn.prepare(model, idn.load_log(model, log), filtered=True, cutoff=40.0)
    >>> reg.method, reg.cutoff, reg.W.shape[1:]
    ('filtered', 40.0, (3, 18))
    """
    c, notes = log.columns, list[str]()
    n_x = model.n_x
    if cutoff is not None and not (finite_number(cutoff) and cutoff > 0):
        raise ModelError(f"cutoff: expected a positive number of Hz, got {cutoff!r}")
    if decimation is not None and not (isinstance(decimation, (int, np.integer))
                                       and not isinstance(decimation, bool) and decimation >= 1):
        raise ModelError(f"decimation: expected a positive integer, got {decimation!r}")
    if reversal_window is not None and not (finite_number(reversal_window)
                                            and reversal_window >= 0):
        raise ModelError(f"reversal_window: expected a non-negative number of seconds, got "
                         f"{reversal_window!r}")
    if velocity_from not in VELOCITY_SOURCES:
        raise ModelError(f"velocity_from: expected one of {', '.join(VELOCITY_SOURCES)}, got "
                         f"{velocity_from!r}")
    X, pose_notes = _pose(model, log)
    notes += pose_notes
    if force == "auto" and "F_X" not in c and log.has("tau_a", "tau_d"):
        force = "received"
    commanded_with_disturbance = (force == "commanded" and "Xddot" in c
                                  and (log.noise is None or log.noise > 0)
                                  and not ("tau_d" in c and not np.any(c["tau_d"])))
    if filtered is None:
        filtered = "Xddot" not in c or commanded_with_disturbance
    if not filtered:
        if "Xddot" not in c:
            raise ModelError(f"{log.path}: filtered = False needs the column Xddot")
        given = [k for k, v in (("cutoff", cutoff), ("decimation", decimation),
                                ("reversal_window", reversal_window)) if v is not None]
        if given:  # they would be ignored silently
            verb, them = ("apply", "them") if len(given) > 1 else ("applies", "it")
            raise ModelError(f"{log.path}: {' and '.join(given)} {verb} to a measured log "
                             "(low-pass filtered); this one is identified exactly from its "
                             f"logged Xddot: leave {them} out (or pass filtered=True to "
                             "filter it)")
        if "Xdot" not in c:
            raise ModelError(f"{log.path}: the log has Xddot but no Xdot")
        F, force, fnotes = _forces(model, log, force, X)
        W = model.base_regressor(X, c["Xdot"], c["Xdot"], c["Xddot"])
        noise_std = None
        if force == "received":
            noise_std = np.zeros(n_x)
        elif log.noise is not None:
            noise_std = np.full(n_x, log.noise / math.sqrt(3))
        t = c["t"] if "t" in c else np.arange(log.n, dtype=float)
        return Regression(W, F, t, "exact", notes + fnotes + [
            "exact: the logged acceleration and force of each sample"], log.path,
            noise_std=noise_std, force=force)

    if commanded_with_disturbance:
        notes.append("the commanded force with a disturbance: the logged Xddot contains the "
                     "disturbance's own acceleration (it would bias least squares), so the "
                     "measured-log path is used")
    rate = _sample_rate(log)
    t = c["t"]
    if log.n < 3:
        raise ModelError(f"{log.path}: too few samples for a measured log: {log.n}")
    if velocity_from == "auto":
        velocity_from = "position"
    if velocity_from == "velocity" and not ("Xdot" in c or "qdot" in c):
        raise ModelError(f"{log.path}: velocity_from = 'velocity' needs Xdot or qdot")
    band = trajectory_bandwidth(t, c["X_d"] if "X_d" in c else X)
    if cutoff is None:
        cutoff = min(max(CUTOFF_FACTOR * band, 4 * rate / log.n), CUTOFF_MAX_FRACTION * rate)
        notes.append(f"cut-off {cutoff:.4g} Hz = min({CUTOFF_FACTOR:g} x the motion's "
                     f"bandwidth {band:.3g} Hz, {CUTOFF_MAX_FRACTION:g} x the sampling rate "
                     f"{rate:.6g} Hz)")
    else:
        if not (isinstance(cutoff, (int, float)) and math.isfinite(cutoff) and cutoff > 0):
            raise ModelError(f"cutoff: expected a positive number of Hz, got {cutoff!r}")
        if cutoff < 2 * band:
            notes.append(f"cut-off {cutoff:g} Hz is below twice the motion's bandwidth "
                         f"({band:.3g} Hz): the filter distorts the motion")
    h = lowpass_kernel(cutoff, rate)
    half = (h.size - 1) // 2
    if log.n < h.size + 2 * model.n_base:
        raise ModelError(f"{log.path}: too few samples for the filter: {log.n} samples of "
                         f"{1 / rate:g} s, the low-pass at {cutoff:g} Hz needs {h.size} plus "
                         f"{2 * model.n_base}; log longer or raise --cutoff")
    period = float(model.config.simulation.period)  # the configured control period
    slower = 1.0 / rate > 1.5 * period
    if hold is None:
        # A zero-order hold over each sample holds only for a log at the control rate: a
        # force logged every 10 periods changed nine times in between.
        hold = "tau_a" in c and "F_X" not in c and not slower
        if "tau_a" in c and "F_X" not in c and slower:
            notes.append(f"force taken as sampled, not held: the log's interval "
                         f"{1 / rate:.4g} s is longer than the configuration's control period "
                         f"{period:.4g} s (the zero-order hold of --hold is for a log at the "
                         "control rate)")
    elif hold and slower:
        notes.append(f"--hold: the force is taken as held over each {1 / rate:.4g}-s sample, "
                     f"but the configuration's control period is {period:.4g} s: if the log "
                     "samples a force that changed between its samples, --no-hold is right")
    X_force = np.vstack([0.5 * (X[1:] + X[:-1]), X[-1:]]) if hold else X
    F, force, fnotes = _forces(model, log, force, X_force)
    notes += fnotes
    LF = zero_phase_fir(F, lowpass_kernel(cutoff, rate, 0.5) if hold else h)
    LX = zero_phase_fir(X, h)
    dt = 1.0 / rate
    if velocity_from == "position":
        LV = np.gradient(LX, dt, axis=0)
        notes.append("velocity and acceleration: central differences of the filtered pose")
    else:
        V = c["Xdot"] if "Xdot" in c else _xdot_from_qdot(model, X, c["qdot"])
        LV = zero_phase_fir(V, h)
        notes.append("acceleration: central differences of the filtered velocity")
    LA = np.gradient(LV, dt, axis=0)
    if decimation is None:
        decimation = max(1, int(1.0 / float(np.sum(h * h))))
    elif not (isinstance(decimation, int) and decimation >= 1):
        raise ModelError(f"decimation: expected a positive integer, got {decimation!r}")
    coulomb = _coulomb_columns(model)
    # Where both differences are central; with Coulomb friction also where its column can be
    # filtered like the force (another half kernel at each end).
    edge = max(2, half) if coulomb else 2
    keep = np.arange(edge, LX.shape[0] - edge, decimation)
    dropped = 0
    if coulomb:
        limbs = [i for _, i in coulomb]
        J0 = model.jacobian(LX)
        qdot = np.einsum("nij,nj->ni", J0, LV)[:, limbs]
        window = REVERSAL_WINDOW_FACTOR / cutoff if reversal_window is None else reversal_window
        if window > 0:
            near = _near_reversals(qdot, int(round(window * rate)))
            dropped = int(np.sum(near[keep]))
            keep = keep[~near[keep]]
    if keep.size < model.n_base // n_x + 1:
        raise ModelError(f"{log.path}: too few samples left: {keep.size} of {log.n} (the "
                         f"low-pass at {cutoff:g} Hz drops {edge + half} at each end"
                         + (f", the velocity reversals {dropped} more" if dropped else "")
                         + "); log longer or raise --cutoff")
    W = model.base_regressor(LX[keep], LV[keep], LV[keep], LA[keep])
    if coulomb:
        # Centred on each sample (the force's kernel with hold is offset by half a sample
        # to centre the held force on it too).
        W[:, :, [j for j, _ in coulomb]] = _filtered_coulomb(J0, qdot, limbs, h)[keep - half]
        notes.append("Coulomb friction: its columns sign(qdot_i) J0_i at the filtered "
                     "velocity, averaged over each sample interval, then low-pass filtered as "
                     "the force is (its jump at a velocity reversal is smoothed in the force, "
                     f"so it is in the regressor too); {edge - 2} more samples dropped at "
                     "each end")
        if window > 0:
            notes.append(f"{dropped} samples within {window:.4g} s of a velocity "
                         "reversal of an actuator dropped (there the motion sticks or "
                         "chatters, and the friction is not sign(qdot) of the filtered "
                         "velocity)")
    tt = t[half:half + LX.shape[0]][keep]
    noise_std = None
    if log.noise is not None and force == "commanded":
        noise_std = np.full(n_x, log.noise / math.sqrt(3) * float(np.linalg.norm(h)))
    elif force == "received":
        noise_std = np.zeros(n_x)
    notes.append(f"filtered: zero-phase low-pass {cutoff:.4g} Hz ({h.size} taps), "
                 f"{half} samples dropped at each end, decimated by {decimation}"
                 + (", force held over each sample (zero-order hold)" if hold else ""))
    return Regression(W, LF[keep], tt, "filtered", notes, log.path, cutoff=cutoff,
                      decimation=decimation, noise_std=noise_std, force=force)


def _coulomb_columns(model: Model) -> list[tuple[int, int]]:
    """(base column, actuator) of each Coulomb friction coefficient among the base
    parameters (a base parameter defined by theta's entry Fc_i alone)."""
    kinds = tuple(getattr(model.library.meta, "THETA_KINDS", ()) or ())
    if "coulomb" not in kinds:
        return []
    coulomb = [k for k, kind in enumerate(kinds) if kind == "coulomb"]  # in limb order
    out = []
    for j, col in enumerate(model.base_map.independent):
        if col in coulomb:
            out.append((j, coulomb.index(col)))
    return out


def _filtered_coulomb(J0: np.ndarray, qdot: np.ndarray, limbs: list[int],
                      kernel: np.ndarray) -> np.ndarray:
    """The regressor's Coulomb columns J0_i(X)^T sgn(qdot_i) (n_x each) filtered by kernel:
    (len(qdot) - len(kernel) + 1, n_x, len(limbs)); J0 (n, n_q, n_x), qdot (n, limbs).

    sgn is the mean of sign(qdot_i) over the sample's interval [k - 1/2, k + 1/2], qdot
    taken linear there: clip(4 qdot_k / abs(qdot_k+1 - qdot_k-1), -1, 1) (sign(qdot_k)
    where qdot does not change). So a reversal between two samples moves the filtered step
    by its fraction of the interval, as it does in the force."""
    step = np.zeros_like(qdot)
    step[1:-1] = np.abs(qdot[2:] - qdot[:-2])
    with np.errstate(divide="ignore", invalid="ignore"):
        sgn = np.where(step > 0, np.clip(4 * qdot / step, -1.0, 1.0), np.sign(qdot))
    cols = J0[:, limbs, :] * sgn[:, :, None]  # (n, limbs, n_x)
    out: np.ndarray = zero_phase_fir(cols, kernel).transpose(0, 2, 1)
    return out


def _near_reversals(qdot: np.ndarray, width: int) -> np.ndarray:
    """Whether each sample is within `width` samples of a sign change of a column of qdot."""
    n = qdot.shape[0]
    s = np.sign(qdot)
    change = np.flatnonzero(np.any(s[1:] != s[:-1], axis=1))  # between k and k + 1
    marks = np.zeros(n + 1)
    np.add.at(marks, np.clip(change - width + 1, 0, n), 1.0)
    np.add.at(marks, np.clip(change + width + 1, 0, n), -1.0)
    near: np.ndarray = np.cumsum(marks)[:n] > 0
    return near


def _xdot_from_qdot(model: Model, X: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """Xdot with J0 Xdot = qdot in the least-squares sense (n_q > n_x: redundant limbs)."""
    J0 = model.jacobian(X)
    return np.stack([np.linalg.lstsq(J, v, rcond=None)[0] for J, v in zip(J0, qdot)])
