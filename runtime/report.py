"""Summary metrics of simulation runs, the summary tables and the check of the paper's claims."""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .results import LABELS, SimulationResult

LAST_WINDOW = 4.0  # s: "over the last 4 s"

#: (name, series getter, component labels, display scale, unit). e and eps are the true errors
#: (from X_d - X), which equal the controller's logged e and eps without sensor noise.
QUANTITIES = (
    ("e", lambda r: r.tracking_error, ("z", "alpha", "beta"), (1e3, 1e3, 1e3),
     ("mm", "mrad", "mrad")),
    ("eps", lambda r: r.sync_error, ("1", "2", "3"), (1e3,) * 3, ("mm|mrad",) * 3),
    ("e_star", lambda r: r.e_star, ("1", "2", "3"), (1e3,) * 3, ("mm|mrad",) * 3),
    ("joint_error", lambda r: r.joint_error, ("1", "2", "3", "4"), (1e3,) * 4, ("mm",) * 4),
    ("force_error", lambda r: r.force_error, ("1", "2", "3", "4"), (1.0,) * 4, ("N",) * 4),
)


def quantities(r: SimulationResult) -> tuple:
    """QUANTITIES for the robot of a run: its task coordinates (names, mm or mrad) and its
    actuators; those of the 2RPU-2SPR are QUANTITIES."""
    n_x, n_q = len(r.task_coordinates), r.stop_tau_a.size
    if tuple(r.task_coordinates) == ("z", "alpha", "beta") and n_q == 4:
        return QUANTITIES
    units = tuple(f"m{u}" if u in ("m", "rad") else "1e-3" for u in r.coordinate_units)
    mixed = "|".join(dict.fromkeys(units))
    idx = tuple(str(k) for k in range(1, n_x + 1))
    limbs = tuple(str(k) for k in range(1, n_q + 1))
    return (("e", QUANTITIES[0][1], tuple(r.task_coordinates), (1e3,) * n_x, units),
            ("eps", QUANTITIES[1][1], idx, (1e3,) * n_x, (mixed,) * n_x),
            ("e_star", QUANTITIES[2][1], idx, (1e3,) * n_x, (mixed,) * n_x),
            ("joint_error", QUANTITIES[3][1], limbs, (1e3,) * n_q, ("mm",) * n_q),
            ("force_error", QUANTITIES[4][1], limbs, (1.0,) * n_q, ("N",) * n_q))


def metrics(r: SimulationResult) -> list[dict]:
    """RMS and maximum |.| of every component over the run and over its last 4 s."""
    rows = []
    t_end = r.t[-1] if r.t.size else 0.0
    windows = {"all": np.ones(r.t.size, bool), "last4s": r.t >= t_end - LAST_WINDOW}
    for name, get, comps, scales, units in quantities(r):
        data = get(r)
        for j, comp in enumerate(comps):
            for window, mask in windows.items():
                x = data[mask, j] * scales[j]
                rows.append(dict(controller=r.variant, quantity=name, component=comp,
                                 window=window, unit=units[j],
                                 rms=float(np.sqrt(np.mean(x**2))) if x.size else np.nan,
                                 max=float(np.max(np.abs(x))) if x.size else np.nan))
    return rows


def final_masses(r: SimulationResult) -> dict[str, tuple[float, float]]:
    """Final estimate and true value of the three masses of the paper's Fig. 16."""
    out = {}
    for name in ("m_platform", "m_lower_1", "m_upper_1"):
        _, series, true = r.estimate(name)
        out[name] = (float(series[-1]) if series.size else float("nan"), true)
    return out


def format_table(r: SimulationResult) -> str:
    lines = [f"{r.label}: {r.reason}",
             f"  {'quantity':<14}{'unit':<9}{'RMS all':>11}{'max all':>11}"
             f"{'RMS last4s':>12}{'max last4s':>12}"]
    rows = metrics(r)
    for k in range(0, len(rows), 2):
        a, b = rows[k], rows[k + 1]
        lines.append(f"  {a['quantity'] + '_' + a['component']:<14}{a['unit']:<9}"
                     f"{a['rms']:>11.4g}{a['max']:>11.4g}{b['rms']:>12.4g}{b['max']:>12.4g}")
    masses = ", ".join(f"{k} = {v:.4g} kg (true {t:.4g})"
                       for k, (v, t) in final_masses(r).items())
    lines.append(f"  final mass estimates: {masses}")
    return "\n".join(lines)


def estimates_table(results: dict[str, SimulationResult]) -> list[dict]:
    """The final estimates of every parameter the paper reports (Figs. 16-18) against the
    paper's numbers and the plant's true values: one row per parameter, with each run's final
    estimate and its deviation from the paper's (relative). Under the base-parameter law a
    parameter regrouped away has no estimate (NaN)."""
    from .scenarios import PAPER_ESTIMATES

    rows = []
    for name, paper in PAPER_ESTIMATES.items():
        row: dict = dict(parameter=name, paper=paper)
        for v, r in results.items():
            try:
                _, series, true = r.estimate(name)
            except KeyError:
                series, true = np.array([]), float(r.theta[r.theta_names.index(name)])
            row["true"] = true
            row[v] = float(series[-1]) if series.size else math.nan
        rows.append(row)
    return rows


def format_estimates(results: dict[str, SimulationResult]) -> str:
    """estimates_table as text: true value (Table 1), the paper's, and each run's final
    estimate with its deviation from the paper's."""
    rows = estimates_table(results)
    runs = list(results)
    lines = [f"{'parameter':<14}{'Table 1':>10}{'paper':>10}"
             + "".join(f"{LABELS[v]:>26}" for v in runs)]
    for row in rows:
        cells = "".join(f"{row[v]:>16.4g} ({row[v] / row['paper'] - 1:+6.1%})" for v in runs)
        lines.append(f"{row['parameter']:<14}{row['true']:>10.4g}{row['paper']:>10.4g}{cells}")
    return "\n".join(lines)


def write_csv(results: list[SimulationResult], path: Path) -> None:
    fields = ["controller", "noise", "status", "quantity", "component", "window", "unit",
              "rms", "max"]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for r in results:
            for row in metrics(r):
                w.writerow(dict(row, noise=r.noise, status=r.status))
            for k, (v, _) in final_masses(r).items():
                w.writerow(dict(controller=r.variant, noise=r.noise, status=r.status,
                                quantity="final_estimate", component=k, window="end",
                                unit="kg", rms=v, max=v))


#: The windows in which each claim is judged: (label, start, end) in s, end excluded; the
#: last is the whole run. The first 0.5 s are the transient from the initial error.
CLAIM_WINDOWS = (("[0, 0.5) s", 0.0, 0.5), ("[0.5, 2) s", 0.5, 2.0), ("[2, 4) s", 2.0, 4.0),
                 ("[4, 8) s", 4.0, 8.0), ("whole run", 0.0, math.inf))
#: The paper's robust gain rho (Table 2), against which claim 4 sets the noise.
RHO_PAPER = 10.0
#: Claim 4: degraded means an RMS error above rho at least this many times the largest below.
DEGRADED_FACTOR = 2.0
SHORT = {"smc": "SMC", "high_gain": "HG", "high_frequency": "HF"}


@dataclass(frozen=True)
class Claim:
    number: int
    text: str        # the paper's claim
    measure: str     # the number compared, with its unit
    criterion: str   # when it holds
    needs_noise_runs: bool = False


CLAIMS = (
    Claim(1, "AS-SMC and AS-High-Frequency track better than AS-High-Gain, especially e_1",
          "RMS e_z = z_d - z (mm)", "SMC < HG and HF < HG"),
    Claim(2, "AS-High-Gain has the larger synchronization error eps_2",
          "RMS eps_2 (1e-3, m and rad mixed)", "HG > SMC and HG > HF"),
    Claim(3, "AS-High-Frequency has the smallest force errors",
          "RMS tau_a - tau_a,d over the actuators (N)", "HF < SMC and HF < HG"),
    Claim(4, "Robustness degrades when the noise exceeds rho = 10",
          "RMS e_z of AS-High-Frequency (mm) per noise amplitude",
          f"RMS at every noise > {RHO_PAPER:g} at least {DEGRADED_FACTOR:g} x the largest "
          f"RMS at noise <= {RHO_PAPER:g}", needs_noise_runs=True),
)


@dataclass(frozen=True)
class Verdict:
    """One claim in one window: the numbers compared and whether it holds (None: not
    decidable, e.g. no samples in the window or a run missing)."""

    claim: int
    window: str
    values: dict[str, float]
    holds: bool | None

    @property
    def word(self) -> str:
        return {True: "holds", False: "fails", None: "n/a"}[self.holds]


def _window(r: SimulationResult, start: float, end: float) -> np.ndarray:
    return (r.t >= start - 1e-12) & (r.t < end - 1e-12)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x ** 2))) if x.size else math.nan


#: Per claim 1-3: the number compared for one run in one window (mask of its samples).
_MEASURES: dict[int, Callable[[SimulationResult, np.ndarray], float]] = {
    1: lambda r, m: _rms(r.tracking_error[m, 0]) * 1e3,
    2: lambda r, m: _rms(r.sync_error[m, 1]) * 1e3,
    3: lambda r, m: _rms(r.force_error[m]),
}


def _measure(r: SimulationResult, start: float, end: float,
             f: Callable[[SimulationResult, np.ndarray], float]) -> float:
    """f of the run's samples in [start, end). A run that stopped early (saturated, left the
    workspace, diverged) before the window's end did not get through it: inf. A window after
    the end of a completed run, or a run interrupted before it: NaN (not decidable)."""
    from .errors import Status

    if not r.ok and r.stop_time < end - 1e-12:
        return math.nan if r.status == Status.ERR_INTERRUPTED else math.inf
    return f(r, _window(r, start, end))


def _decide(claim: int, v: dict[str, float]) -> bool | None:
    """The criterion on the numbers; None if one is missing (NaN) or if more than one run
    stopped early (inf), which leaves the comparison open."""
    if not v or any(math.isnan(x) for x in v.values()) or sum(
            math.isinf(x) for x in v.values()) > 1:
        return None
    if claim == 1:
        return v["SMC"] < v["HG"] and v["HF"] < v["HG"]
    if claim == 2:
        return v["HG"] > v["SMC"] and v["HG"] > v["HF"]
    if claim == 3:
        return v["HF"] < v["SMC"] and v["HF"] < v["HG"]
    big = [x for k, x in v.items() if float(k.split()[-1]) > RHO_PAPER]
    small = [x for k, x in v.items() if float(k.split()[-1]) <= RHO_PAPER]
    if not big or not small or math.isinf(max(small)):
        return None
    return min(big) >= DEGRADED_FACTOR * max(small)


def judge_claims(results: dict[str, SimulationResult],
                 noise_runs: dict[float, SimulationResult] | None = None,
                 windows: tuple[tuple[str, float, float], ...] = CLAIM_WINDOWS
                 ) -> list[Verdict]:
    """Each of the paper's four claims in each window: the numbers and the verdict.

    results: one run per controller (variant -> result); noise_runs: AS-High-Frequency runs
    by noise amplitude (claim 4). A run that stopped early counts as an infinite error in
    the windows it did not get through (a saturated AS-High-Gain run tracks worse than a
    completed AS-SMC run). A claim whose runs are missing, a window without samples, or two
    runs stopped early in one comparison, is not decidable (holds None)."""
    out = []
    for claim in CLAIMS:
        for label, start, end in windows:
            values: dict[str, float] = {}
            if claim.needs_noise_runs:
                for n, r in sorted((noise_runs or {}).items()):
                    values[f"noise {n:g}"] = _measure(r, start, end, _MEASURES[1])
            elif all(v in results for v in SHORT):
                for v, short in SHORT.items():
                    values[short] = _measure(results[v], start, end, _MEASURES[claim.number])
            out.append(Verdict(claim.number, label, values, _decide(claim.number, values)))
    return out


def format_claims(verdicts: list[Verdict]) -> str:
    """The verdicts as one table per claim: a row per window, with the claim's criterion."""
    lines = []
    for claim in CLAIMS:
        rows = [v for v in verdicts if v.claim == claim.number]
        if not rows:
            continue
        lines.append(f"{claim.number}. {claim.text}")
        lines.append(f"   measure: {claim.measure}; holds if {claim.criterion}")
        keys = list(rows[0].values)
        if not keys:
            lines.append("   (not decidable: the runs it compares are missing)")
            continue
        lines.append(f"   {'window':<12}" + "".join(f"{k:>12}" for k in keys) + "   verdict")
        for v in rows:
            lines.append(f"   {v.window:<12}" + "".join(f"{v.values[k]:>12.4g}" for k in keys)
                         + f"   {v.word}")
    return "\n".join(lines)


def check_claims(results: dict[str, SimulationResult],
                 noise_runs: dict[float, SimulationResult] | None = None) -> list[str]:
    """The paper's claims, each judged per window (format_claims of judge_claims), as lines."""
    return format_claims(judge_claims(results, noise_runs)).splitlines()


__all__ = ["metrics", "format_table", "write_csv", "check_claims", "judge_claims",
           "estimates_table", "format_estimates",
           "format_claims", "CLAIMS", "CLAIM_WINDOWS", "Verdict", "LABELS"]


def compare_adaptation(model, variants=("smc", "high_gain", "high_frequency"),
                       trajectory=None, noise=None, n_states: int = 60) -> str:
    """The standard-parameter law against the base-parameter law: tracking and convergence.

    Convergence is measured on what is identifiable: |Y_b (beta_hat - beta)| over |Y_b beta|
    with Y_b stacked at random workspace states, and the median relative error of beta_hat.
    """
    import time

    from .simulation import simulate

    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(0.65, 0.85, n_states),
                         rng.uniform(-0.25, 0.25, (n_states, 2))])
    Yb = model.base_regressor(X, *(rng.normal(size=(n_states, model.n_x)) for _ in range(3)))
    Yb = Yb.reshape(-1, Yb.shape[-1])
    beta = model.base_parameters()
    lines = [f"{'controller':<20}{'law':<10}{'RMS e_z last 4 s':>18}{'RMS e_alpha':>13}"
             f"{'ident. error':>16}{'median |beta err|':>19}{'run (s)':>9}",
             f"{'':<20}{'':<10}{'(mm)':>18}{'(mrad)':>13}{'start -> end':>16}"
             f"{'(relative)':>19}"]
    for v in variants:
        for law in ("standard", "base"):
            start = time.perf_counter()
            r = simulate(model, variant=v, parameters=law, trajectory=trajectory, noise=noise)
            elapsed = time.perf_counter() - start
            last = r.t >= r.t[-1] - LAST_WINDOW
            rms = np.sqrt(np.mean(r.e[last] ** 2, axis=0)) * 1e3
            err = [np.linalg.norm(Yb @ (b - beta)) / np.linalg.norm(Yb @ beta)
                   for b in (r.beta_hat[0], r.beta_hat[-1])]
            rel = np.median(np.abs(r.beta_hat[-1] - beta) / np.abs(beta))
            lines.append(f"{r.label:<20}{law:<10}{rms[0]:>18.4g}{rms[1]:>13.4g}"
                         f"{err[0]:>8.3f} -> {err[1]:.4f}{rel:>15.3f}{elapsed:>9.3f}"
                         + ("" if r.ok else f"  {r.reason}"))
    return "\n".join(lines)
