"""The README's published numbers, from tests/published.toml (one source for them).

    python tools/published.py            # print the README's tables from the recorded pins
    python tools/published.py --record   # recompute every pin through the command line and
                                         # rewrite tests/published.toml (date, commit)

Recording is for a deliberate change of the numbers (then update the README from the printed
tables); tests/test_published.py fails when the code stops producing the recorded ones.
"""

from __future__ import annotations

import argparse
import datetime
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import published  # noqa: E402

LABELS = {"smc": "SMC", "high_gain": "HG", "high_frequency": "HF"}


def tables(pins: dict) -> str:
    d, claims = pins["demo"], pins["claims"]["verdicts"]

    def per(key: str, fmt: str, scale: float = 1.0) -> str:
        return ", ".join(f"{LABELS[v]} {format(d[v][key] * scale, fmt)}" for v in LABELS)

    noise = ", ".join(f"{n:g}: {v:.3g} mm" for n, v in
                      zip(published.NOISE_LEVELS, d["noise"]["rms_e_z_last4s_mm"]))
    out = [f"Recorded {pins['meta']['date']} at commit {pins['meta']['commit']}.", "",
           "| claim | our numbers | verdict |", "|---|---|---|",
           f"| AS-SMC and AS-High-Frequency track better than AS-High-Gain | RMS e_z over the "
           f"run: {per('rms_e_z_mm', '.3f')} mm | {claims[0].lower()} |",
           f"| AS-High-Gain has the larger synchronization error eps_2 | RMS eps_2: "
           f"{per('rms_eps_2', '.3f')} (x1e-3) | {claims[1].lower()} |",
           f"| AS-High-Frequency has the smallest force errors | RMS force error, last 4 s: "
           f"{per('rms_force_error_last4s_N', '.1f')} N | {claims[2].lower()} |",
           f"| Robustness degrades when the noise exceeds rho = 10 | RMS e_z last 4 s (HF): "
           f"noise {noise} | {claims[3].lower()} |", "",
           f"Largest tracking error over the last 4 s: "
           f"{per('max_e_z_last4s_m', '.2g')} m (z), {per('max_e_alpha_last4s_rad', '.2g')} "
           f"rad (alpha). Final estimates (m_platform, m_lower_1, m_upper_1; kg): "
           + "; ".join(f"{LABELS[v]} " + ", ".join(f"{m:.3g}" for m in d[v]["final_estimates_kg"])
                       for v in LABELS), "",
           "| window | claim 1 | claim 2 | claim 3 | claim 4 |", "|---|---|---|---|---|"]
    out += [f"| {w} | " + " | ".join(v) + " |"
            for w, v in pins["claims"].get("windows", {}).items()]
    out += ["",
           "| controller | law | RMS e_z, last 4 s (mm) | RMS e_alpha (mrad) | identifiable "
           "error, start -> end | median relative error of beta_hat |",
           "|---|---|---:|---:|---:|---:|"]
    for key, (ez, ea, start, end, med) in pins["adaptation"].items():
        controller, law = key.rsplit(" ", 1)
        law = "36 standard" if law == "standard" else "18 base"
        out.append(f"| {controller} | {law} | {ez:.4g} | {ea:.4g} | {start:.3f} -> {end:.4f} "
                   f"| {med:.3f} |")
    out += ["", "| kernel | ops |", "|---|---:|"]
    out += [f"| {k} | {v} |" for k, v in pins["ops"].items()]
    if "verification" in pins:
        out += ["", "Achieved by the independent checks:"]
        out += [f"- {v['what']}: {v['text']} ({v['test']})"
                for v in pins["verification"].values()]
    return "\n".join(out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", action="store_true", help="recompute and rewrite the pins")
    args = parser.parse_args()
    if args.record:
        old = published.PUBLISHED.read_text() if published.PUBLISHED.exists() else ""
        start = old.find("\n[verification]")  # the table, not the header comment
        verification = old[start + 1:] if start >= 0 else ""
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                capture_output=True, text=True).stdout.strip()
        text = published.record(commit=commit, date=datetime.date.today().isoformat(),
                                verification=verification)
        published.PUBLISHED.write_text(text)
        print(f"wrote {published.PUBLISHED}")
    print(tables(published.load()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
