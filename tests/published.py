"""The numbers the README publishes, produced by the command line: one place that computes them.

tests/published.toml holds them as recorded once (with the date and the commit), the README's
tables can be printed from it (`python tools/published.py`), and tests/test_published.py
recomputes them here and compares (regression pins: the code still produces what the README
shows; whether it is right is for the independent checks of the other tests).

Every figure comes from a command-line run, so that computing it also exercises the command's
success path: `prm-sync simulate --controller all` (the demo's three runs and summary.csv),
`prm-sync adaptation` (its table), `prm-sync model` (the operation counts); the noise study
of the demo (AS-High-Frequency at noise 10 and 40) runs through `simulate()` as the demo does.
"""

from __future__ import annotations

import contextlib
import csv
import io
import re
import tomllib
from pathlib import Path

import numpy as np

PUBLISHED = Path(__file__).resolve().parent / "published.toml"
VARIANTS = ("smc", "high_gain", "high_frequency")
NOISE_LEVELS = (5.0, 10.0, 40.0)
MASSES = ("m_platform", "m_lower_1", "m_upper_1")


def load() -> dict:
    return tomllib.loads(PUBLISHED.read_text())


def cli(*args: str) -> tuple[int, str]:
    """`prm-sync ARGS` in this process: (exit status, stdout)."""
    from prm_sync.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main([str(a) for a in args])
    return status, out.getvalue()


def demo(out: Path) -> dict:
    """The demo's scenario: `prm-sync simulate --controller all --out OUT`, and the noise study.

    Returns the figures (as in published.toml) and, for the tests, what produced them:
    status, stdout, results, noise_runs, summary (the rows of summary.csv)."""
    from prm_sync import Model, SimulationResult, simulate
    from prm_sync.report import check_claims, judge_claims

    status, stdout = cli("simulate", "--controller", "all", "--out", out)
    results = {v: SimulationResult.load(out / f"{v}.npz") for v in VARIANTS}
    model = Model()
    # The demo's noise 5 run has the settings of its AS-High-Frequency run (noise 5 is the
    # configured one): the same run.
    noise_runs = {n: results["high_frequency"] if n == 5.0 else
                  simulate(model, variant="high_frequency", noise=n) for n in NOISE_LEVELS}
    with open(out / "summary.csv", newline="") as f:
        summary = list(csv.DictReader(f))

    def row(controller, quantity, component, window, noise=5.0):
        (r,) = [r for r in summary if (r["controller"], r["quantity"], r["component"],
                                       r["window"], float(r["noise"])) ==
                (controller, quantity, component, window, noise)]
        return float(r["rms"]), float(r["max"])

    figures: dict = {"demo": {}, "claims": {}}
    for v, r in results.items():
        last = r.t >= r.t[-1] - 4.0
        figures["demo"][v] = {
            "rms_e_z_mm": row(v, "e", "z", "all")[0],
            "rms_eps_2": row(v, "eps", "2", "all")[0],
            "rms_force_error_last4s_N": float(np.sqrt(np.mean(r.force_error[last] ** 2))),
            "max_e_z_last4s_m": float(np.abs(r.e[last, 0]).max()),
            "max_e_alpha_last4s_rad": float(np.abs(r.e[last, 1]).max()),
            "final_estimates_kg": [row(v, "final_estimate", m, "end")[0] for m in MASSES],
        }
    figures["demo"]["noise"] = {"rms_e_z_last4s_mm": [
        float(np.sqrt(np.mean((1e3 * r.e[r.t >= r.t[-1] - 4.0, 0]) ** 2)))
        for r in noise_runs.values()]}
    claims = check_claims(results, noise_runs)
    # The whole-run verdict of each claim (the claims are judged per window; docs/model.md)
    figures["claims"]["verdicts"] = [{"holds": "HOLDS", "fails": "DOES NOT HOLD"}.get(
        c.split()[-1], c.split()[-1]) for c in claims if c.strip().startswith("whole run")]
    # ... and per window: the verdicts (holds / fails) and the numbers each was decided on (the
    # README's claim 4 is the last 4 s: "[4, 8) s")
    windows: dict = {}
    values: dict = {}
    for j in judge_claims(results, noise_runs):
        windows.setdefault(j.window, []).append(j.word)
        values[f"{j.claim} {j.window}"] = [float(x) for x in j.values.values()]
    figures["claims"]["windows"] = windows
    figures["claims"]["values"] = values
    return dict(figures=figures, status=status, stdout=stdout, results=results,
                noise_runs=noise_runs, summary=summary, claims=claims)


ADAPTATION_ROW = re.compile(
    r"(AS-SMC|AS-High-Gain|AS-High-Frequency)\s+(standard|base)\s+(\S+)\s+(\S+)\s+"
    r"(\S+) -> (\S+)\s+(\S+)\s+(\S+)$")


def adaptation() -> dict:
    """`prm-sync adaptation`: its rows, each [RMS e_z last 4 s (mm), RMS e_alpha (mrad),
    identifiable error at the start, at the end, median relative error of beta_hat]."""
    status, stdout = cli("adaptation")
    rows = {}
    for line in stdout.splitlines():
        m = ADAPTATION_ROW.fullmatch(line.strip())
        if m:
            rows[f"{m[1]} {m[2]}"] = [float(m[k]) for k in range(3, 8)]
    return dict(rows=rows, status=status, stdout=stdout)


def operation_counts() -> dict:
    """`prm-sync model`: the operation counts it prints, by kernel."""
    status, stdout = cli("model")
    ops = {m[1]: int(m[2]) for m in re.finditer(r"^  (\w+)\s+(\d+)$", stdout, flags=re.M)}
    return dict(ops=ops, status=status, stdout=stdout)


def record(path: Path = PUBLISHED, commit: str = "", date: str = "",
           verification: str = "") -> str:
    """published.toml's text with freshly computed pins (tools/published.py --record)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        d = demo(Path(tmp))["figures"]
    a = adaptation()["rows"]
    ops = operation_counts()["ops"]

    def num(x: float) -> str:
        return repr(float(x))

    lines = [
        "# The numbers the README publishes, as the code produced them once (regression pins).",
        "# tests/test_published.py recomputes each through the command line and compares it to",
        "# `tolerance` (relative); `python tools/published.py` prints the README's tables from",
        "# here, `python tools/published.py --record` rewrites the pins after a deliberate",
        "# change. [verification] holds the achieved figures of the independent checks (each",
        "# test states its own beside its tolerance).",
        "",
        "[meta]",
        f'date = "{date}"',
        f'commit = "{commit}"',
        "tolerance = 0.01",
        "",
    ]
    for v in VARIANTS:
        lines.append(f"[demo.{v}]")
        for k, val in d["demo"][v].items():
            lines.append(f"{k} = [{', '.join(num(x) for x in val)}]" if isinstance(val, list)
                         else f"{k} = {num(val)}")
        lines.append("")
    noise = ", ".join(num(x) for x in d["demo"]["noise"]["rms_e_z_last4s_mm"])
    verdicts = ", ".join(f'"{v}"' for v in d["claims"]["verdicts"])
    lines += ["[demo.noise]  # AS-High-Frequency at noise 5, 10 and 40",
              f"rms_e_z_last4s_mm = [{noise}]",
              "", "[claims]", f"verdicts = [{verdicts}]  # the whole run",
              "", "[claims.windows]  # per window, claims 1-4"]
    lines += [f'"{w}" = [{", ".join(chr(34) + x + chr(34) for x in v)}]'
              for w, v in d["claims"]["windows"].items()]
    lines += ["", "[claims.values]  # per claim and window: SMC, HG, HF (claim 4: noise 5, 10, "
              "40)"]
    lines += [f'"{k}" = [{", ".join(num(x) for x in v)}]'
              for k, v in d["claims"]["values"].items()]
    lines += ["", "[adaptation]  # RMS e_z last 4 s (mm), RMS e_alpha (mrad), identifiable "
              "error start, end, median |beta err|"]
    for k, val in a.items():
        lines.append(f'"{k}" = [{", ".join(num(x) for x in val)}]')
    lines += ["", "[ops]"] + [f"{k} = {v}" for k, v in ops.items()]
    if verification:
        lines += ["", verification.strip()]
    return "\n".join(lines) + "\n"
