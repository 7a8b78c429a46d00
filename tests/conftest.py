"""Shared fixtures: the configuration, the symbolic model and random workspace states.

Also the CI rule: with CI=true a skipped test is a failure (a dependency the suite needs, such
as gcc, the sanitizer runtimes or Dask, is missing from the CI image), except skips whose
reason starts with one of ALLOWED_SKIPS (the platform, e.g. POSIX signals on win32, or a
privilege the runner may lack, e.g. mounting a file system); see pytest_runtest_makereport.
"""

from pathlib import Path

import numpy as np
import pytest

# With CI=true a skip for a missing dependency is a failure: the hook lives in ci_skips.py (so
# that tests/test_ci_skips.py can load it into a pytest run of its own).
from ci_skips import ALLOWED_SKIPS, IN_CI, pytest_runtest_makereport  # noqa: F401

from prm_sync import build_ffi, config

ROOT = Path(__file__).resolve().parent.parent
GENERATED = ROOT / "generated"  # the emitted C of the built-in model
C_DIR = build_ffi.C_DIR  # the hand-written C (runtime/c)
#: Every C source of the built-in model, and the include flags to compile them.
C_SOURCES = tuple(build_ffi.c_sources(GENERATED))
C_INCLUDES = (f"-I{GENERATED}", f"-I{C_DIR}")

#: Test files that take minutes of one worker, run first: pytest-xdist's loadfile hands out
#: the files in collection order, and the longest file collected last (test_wheel.py,
#: alphabetically) left the other worker idle at the end of the suite.
FIRST = ("test_wheel.py", "test_limits_robots.py", "test_sanitizers.py", "test_docs.py")


#: `make check` (pytest -m check): the inner loop (goal: under a minute on 2 cores;
#: 66-71 s). The model,
#: the C API and its statuses, the controllers and their C loop against numpy, the configuration and
#: the run settings, the errors (test_robustness, test_inputs; the command line's own,
#: test_cli_errors, take 45 s of subprocesses: make test), a short loop of each kind; the
#: tests of these files marked `slow` (compiles of other variants, sanitizers of whole
#: programs) stay in `make test` only. Every C entry of tools/mutations.toml is caught by it
#: (`python tools/mutation.py --suite check`).
CHECK_FILES = frozenset({
    "test_model.py", "test_controller.py", "test_c_layers.py", "test_c_build.py",
    "test_config.py", "test_robustness.py", "test_inputs.py", "test_structure.py",
    "test_interrupts.py", "test_fastcall.py", "test_run_settings.py", "test_theta_layout.py",
    "test_dispatch.py", "test_long_runs.py", "test_workspace.py",
    "test_lockstep.py", "test_symbolic.py", "test_sanitizers.py", "test_atomic_writes.py",
})


def pytest_collection_modifyitems(config, items):
    """The files of `FIRST` before the others, each file's tests in their order; the
    `check` marker on the tests of `CHECK_FILES` that are not marked `slow`."""
    rank = {name: k for k, name in enumerate(FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(FIRST)))  # a stable sort
    for item in items:
        if item.path.name in CHECK_FILES and item.get_closest_marker("slow") is None:
            item.add_marker(pytest.mark.check)


# The workspace of the tests (docs/model.md section 8: z 0.7-0.8 m, angles within 0.25 rad).
Z_RANGE = (0.65, 0.85)
ANGLE_RANGE = (-0.25, 0.25)


def random_poses(rng: np.random.Generator, n: int) -> np.ndarray:
    """Poses around the paper's trajectory (z 0.65-0.85 m, angles within 0.25 rad)."""
    return np.column_stack([
        rng.uniform(*Z_RANGE, n), rng.uniform(*ANGLE_RANGE, n), rng.uniform(*ANGLE_RANGE, n)
    ])


# The box the robot reaches inside its stroke (tests/test_robustness.py finds limb lengths in
# the stroke up to |alpha| ~ 1.09, |beta| ~ 1.44 and z 0.37-1.1 m); reachable_poses samples it
# and keeps the poses a robot can take.
REACH_Z = (0.50, 1.05)
REACH_ALPHA = 0.9
REACH_BETA = 1.4


def pose_acceptor(model=None, *, sym=None, cfg=None):
    """accept(X) -> bool: X has its limb lengths in the stroke and cond(J0^T J0) <= cond_max.

    With a runtime Model (default: the built-in robot) its own checks decide (inverse
    kinematics raises PRM_ERR_STROKE, actuator_forces PRM_ERR_ILL_CONDITIONED); with a
    symbolic model (sym, cfg) of a geometry that has no compiled library, its CasADi
    Functions and cfg.limits.
    """
    if sym is not None:
        lo, hi = cfg.limits.stroke
        ik, forces = sym["inverse_kinematics"], sym["actuator_forces"]

        def accept(x):
            q = np.array(ik(x)[0]).ravel()
            if not (abs(x[1]) < cfg.limits.alpha_max and np.all((q >= lo) & (q <= hi))):
                return False
            cond = float(forces(x, np.zeros(3))[1])
            return bool(np.isfinite(cond) and cond <= cfg.limits.cond_max)

        return accept

    from prm_sync import Model, ModelError

    model = Model() if model is None else model

    def accept(x):
        try:
            model.inverse_kinematics(x)
            model.actuator_forces(x, np.zeros(3))  # raises above cond_max
        except ModelError:
            return False
        return True

    return accept


def reachable_poses(rng: np.random.Generator, n: int, accept=None) -> np.ndarray:
    """n poses drawn uniformly from the reachable workspace: z in REACH_Z, |alpha| <=
    REACH_ALPHA, |beta| <= REACH_BETA, kept if accept(X) (default: the built-in robot's
    stroke and conditioning limit, pose_acceptor())."""
    accept = pose_acceptor() if accept is None else accept
    out: list[np.ndarray] = []
    for _ in range(200):
        X = np.column_stack([rng.uniform(*REACH_Z, 4 * n),
                             rng.uniform(-REACH_ALPHA, REACH_ALPHA, 4 * n),
                             rng.uniform(-REACH_BETA, REACH_BETA, 4 * n)])
        out += [x for x in X if accept(x)]
        if len(out) >= n:
            return np.array(out[:n])
    raise AssertionError(f"only {len(out)} reachable poses found")


@pytest.fixture(scope="session")
def cfg():
    return config.load()


@pytest.fixture(scope="session")
def sym(cfg):
    from reference.handwritten_model import build_model

    return build_model(cfg)


@pytest.fixture(scope="session")
def theta(cfg):
    return cfg.theta()


@pytest.fixture
def rng():
    return np.random.default_rng(20201)


@pytest.fixture(scope="session", autouse=True)
def model_cache(tmp_path_factory):
    """A private model cache (prm_sync.library), so that no test sees or fills the user's."""
    import os

    path = tmp_path_factory.mktemp("prm-sync-cache")
    old = os.environ.get("PRM_SYNC_CACHE")
    os.environ["PRM_SYNC_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("PRM_SYNC_CACHE", None)
    else:
        os.environ["PRM_SYNC_CACHE"] = old


@pytest.fixture(scope="session")
def gravity_free(tmp_path_factory, model_cache):
    """A robot without gravity, generated and compiled with `prm-sync generate`: its regressor
    loses the gravity columns, so it has fewer base parameters than the built-in model.
    Returns (configuration path, generated directory)."""
    import subprocess
    import sys

    tmp = tmp_path_factory.mktemp("gravity_free")
    raw = (ROOT / "robotconfig" / "robot.toml").read_text()
    cfg = tmp / "robot.toml"
    cfg.write_text(raw.replace("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, 0.0, 0.0]"))
    assert cfg.read_text() != raw
    out = tmp / "model"
    cli = [sys.executable, "-c", "import sys; from prm_sync.cli import main; sys.exit(main())"]
    res = subprocess.run([*cli, "generate", "--config", str(cfg), "--out", str(out)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return cfg, out
