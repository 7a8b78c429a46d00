"""Every tutorial in examples/ runs as a user would run it, and the reference shows each one.

Each script runs in a fresh interpreter, in a temporary working directory, writing into a
directory given as its argument; the test checks its exit status (the scripts assert what
they show) and that it wrote what it says.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
TUTORIALS = sorted(p.name for p in EXAMPLES.glob("tutorial_*.py"))

#: What a tutorial needs besides the runtime, and the files it must write.
NEEDS = {
    "tutorial_sweep.py": ("distributed",),
    "tutorial_own_geometry.py": ("casadi", "gcc"),
    "tutorial_firmware.py": ("gcc",),
    "tutorial_own_robot.py": ("casadi", "gcc"),
}
WRITES = {
    "tutorial_simulation.py": ["tracking_errors.png", "noise_tracking.png", "smc.npz"],
    "tutorial_identification.py": ["simulated.npz", "robot_log.csv", "robot_log_2.csv",
                                   "theta.npz"],
    "tutorial_sweep.py": ["local.csv", "remote.csv", "figures/sweep_noise.png"],
    "tutorial_firmware.py": ["prm_c/prm.h", "control_loop_double", "control_loop_float"],
    "tutorial_own_geometry.py": ["my_robot.toml", "my_model/prm_meta.json"],
    "tutorial_own_robot.py": ["my_3rps.toml", "my_3rps_config.toml", "my_model/prm_meta.json",
                              "my_3rps_tracking.png"],
}


def test_the_tutorials_exist() -> None:
    assert set(TUTORIALS) >= {"tutorial_model.py", "tutorial_simulation.py",
                              "tutorial_identification.py", "tutorial_sweep.py",
                              "tutorial_firmware.py", "tutorial_own_geometry.py",
                              "tutorial_own_robot.py"}


def test_the_reference_includes_every_tutorial() -> None:
    page = (ROOT / "docs" / "tutorials.rst").read_text()
    included = set(re.findall(r"literalinclude:: \.\./examples/(tutorial_\w+\.py)", page))
    assert included == set(TUTORIALS)


@pytest.mark.parametrize("name", TUTORIALS)
def test_tutorial_runs(name: str, tmp_path: Path) -> None:
    for need in NEEDS.get(name, ()):
        if need == "gcc" and shutil.which("gcc") is None:
            pytest.skip("needs gcc")
        if need != "gcc" and importlib.util.find_spec(need) is None:
            pytest.skip(f"needs {need}")
    out = tmp_path / "out"
    # As in an activated virtual environment: its commands (prm-sync) are on PATH. The model
    # cache is the test session's (conftest.py), not the user's.
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
               MPLBACKEND="Agg")
    res = subprocess.run([sys.executable, str(EXAMPLES / name), str(out)], cwd=tmp_path,
                         capture_output=True, text=True, timeout=900, env=env)
    assert res.returncode == 0, f"{name}:\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    assert res.stdout.strip(), f"{name} printed nothing"
    for f in WRITES.get(name, []):
        assert (out / f).exists(), f"{name} did not write {f}"
