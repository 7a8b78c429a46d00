"""The tutorials of examples/: they exist, the reference shows each one, and what each
writes (`WRITES`).

The tutorials run in tests/test_wheel.py, from the installed wheel in an empty directory, as a
user runs them: each in a fresh interpreter, writing into a directory given as its argument;
the test checks its exit status (the scripts assert what they show) and that it wrote what
`WRITES` says. (They ran here too, in the development environment, until that doubled a
minute of the suite.)
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
TUTORIALS = sorted(p.name for p in EXAMPLES.glob("tutorial_*.py"))

#: The files each tutorial must write (tests/test_wheel.py checks them).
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
