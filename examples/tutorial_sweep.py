"""Tutorial 4: a sweep on a local Dask cluster, and on an existing one.

    .venv/bin/python examples/tutorial_sweep.py [OUT_DIR]

A sweep spec (TOML) lists what varies; every grid point x random draw x seed is one run, one
closed-loop simulation in C, run as a Dask task; each run appends a row (settings, status,
metrics) to a CSV table, and running again runs only what is missing. Needs the `sweep`
extra (dask[distributed]). Everything listens on 127.0.0.1 only.
"""

import subprocess
import sys
import tempfile
from pathlib import Path

from prm_sync.sweep import draw_figures, load_spec, local_cluster, read_table, run_sweep

SPEC = """
[sweep]
seeds = 2                  # two disturbance seeds per point
samples = 2                # two draws of the [random] settings
random_seed = 0

[fixed]
duration = 0.5             # s (the paper's runs are 8 s)

[grid]
variant = ["smc", "high_frequency"]
noise = [5.0, 40.0]

[random]
mass_scale = { uniform = [0.9, 1.1] }   # the plant's masses, relative to the nominal ones
"""


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    spec_path = out / "spec.toml"
    spec_path.write_text(SPEC)
    spec = load_spec(spec_path)            # validated: errors name the key and the value

    # 1. A local cluster: prm_sync.sweep starts one (a worker process per core) and stops it.
    table = out / "local.csv"
    summary = run_sweep(spec, table, workers=2, log=None)
    print(f"local cluster: {summary['submitted']} runs, statuses {summary['statuses']}")
    # Running it again skips what the table already has.
    print("again:", run_sweep(spec, table, workers=2, log=None)["skipped"], "skipped")

    # 2. An existing cluster, by its scheduler's address. Here we start one ourselves (on
    # 127.0.0.1); on a real one, its workers must import this project's prm_sync with the
    # same compiled model. From the command line: prm-sync sweep SPEC --scheduler ADDRESS.
    with local_cluster(n_workers=2) as cluster:
        address = cluster.scheduler_address            # e.g. tcp://127.0.0.1:40123
        remote_table = out / "remote.csv"
        res = subprocess.run([sys.executable, "-m", "prm_sync", "sweep", str(spec_path),
                              "--scheduler", address, "--out", str(remote_table)],
                             capture_output=True, text=True)
        print(res.stderr.strip().splitlines()[-1])
        assert res.returncode == 0, res.stderr

    # The two tables hold the same runs (ids hash the settings, the seed and the robot).
    _, local_rows = read_table(table)
    _, remote_rows = read_table(remote_table)
    assert {r["run_id"] for r in local_rows} == {r["run_id"] for r in remote_rows}
    worst = max(local_rows, key=lambda r: float(r["e_z_rms_last4s"]))
    print(f"{len(local_rows)} rows; largest RMS e_z: {float(worst['e_z_rms_last4s']):.4f} mm "
          f"({worst['variant']}, noise {worst['noise']}, mass_scale "
          f"{float(worst['mass_scale']):.3f})")

    # Metric-against-setting figures, one per swept setting.
    for path in draw_figures(table, out / "figures", metrics=["e_z_rms_last4s"]):
        print("wrote", path)


if __name__ == "__main__":  # Dask starts worker processes, which import this file again
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="prm-sweep-")))
