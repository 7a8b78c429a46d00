"""The typed API: mypy --strict on the package, and on a user script that sees real types.

mypy cannot follow the editable install's import hook (setuptools' package-dir mapping), so
the checks run on a tree laid out as the package installs: prm_sync/ with the files of
runtime/, and config/, codegen/, generated/ beside them (symbolic links). The configuration
is pyproject.toml's [tool.mypy].

`python tests/test_typing.py` (make typecheck) runs the package check alone.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
MAPPING = {"config": "robotconfig", "codegen": "codegen", "generated": "generated"}


def package_tree(where: Path) -> Path:
    """A prm_sync/ tree as installed, of links to the repository's files; returns its parent."""
    pkg = where / "prm_sync"
    pkg.mkdir(parents=True)
    for f in (ROOT / "runtime").iterdir():
        if f.name == "__pycache__" or f.suffix == ".so":  # mypy cannot read the extension
            continue
        (pkg / f.name).symlink_to(f)
    for name, folder in MAPPING.items():
        (pkg / name).symlink_to(ROOT / folder)
    return where


def mypy(args: list[str], tree: Path, cache: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, MYPYPATH=str(tree))
    return subprocess.run([sys.executable, "-m", "mypy", "--config-file",
                           str(ROOT / "pyproject.toml"), "--cache-dir", str(cache), *args],
                          capture_output=True, text=True, cwd=tree, env=env, timeout=600)


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("mypy")
    return package_tree(tmp_path_factory.mktemp("typed"))


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("mypy-cache")


def test_package_passes_mypy_strict(tree: Path, cache: Path) -> None:
    res = mypy(["-p", "prm_sync"], tree, cache)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "Success: no issues found" in res.stdout


#: A user's script: what each call returns, as mypy sees it (the expected text of reveal_type).
USER_SCRIPT = '''
import numpy as np
from prm_sync import Controller, Model, ModelError, SimulationResult, Status, config, simulate
from prm_sync.identification import identify, identify_log
from prm_sync.study import run_study

model = Model()
X = np.array([0.75, 0.1, -0.05])
reveal_type(model)                                          # Model
reveal_type(model.mass_matrix(X))                           # float64 array
reveal_type(model.mass_matrix([[0.75, 0.0, 0.0]] * 3))      # a list is ArrayLike
reveal_type(model.inverse_kinematics(X))                    # IKResult
reveal_type(model.inverse_kinematics(X).q)
reveal_type(model.forward_kinematics(np.ones(4), X))        # float64 array
reveal_type(model.forward_kinematics(np.ones(4), X, return_info=True))   # FKResult
reveal_type(model.actuator_forces(X, np.zeros(3), return_cond=True))     # ForcesResult
reveal_type(model.regressor(X, X, X, X))
reveal_type(model.base_map)
r = simulate(model, variant="smc", duration=0.1)
reveal_type(r)                                              # SimulationResult
reveal_type(r.t)
reveal_type(r.e)
reveal_type(r.tau_a)
reveal_type(r.ok)
reveal_type(SimulationResult.load("run.npz"))
reveal_type(Controller(model).step(X, X, X, X, X))
reveal_type(identify(model, X[None], X[None], X[None], X[None]))
reveal_type(identify_log(model, "run.npz").consistent)
reveal_type(run_study(seeds=[1]))
reveal_type(config.load())
reveal_type(config.load().trajectory.evaluate([0.0, 1.0]))
reveal_type(Status.ERR_STROKE)
try:
    model.jacobian(X)
except ModelError as exc:
    reveal_type(exc.status)
'''

EXPECTED = [
    "prm_sync.model.Model",
    "numpy.ndarray[tuple[Any, ...], numpy.dtype[numpy.float64]]",
    "numpy.ndarray[tuple[Any, ...], numpy.dtype[numpy.float64]]",
    "prm_sync.model.IKResult",
    "numpy.ndarray[tuple[Any, ...], numpy.dtype[numpy.float64]]",
    "numpy.ndarray[tuple[Any, ...], numpy.dtype[numpy.float64]]",
    "prm_sync.model.FKResult",
    "prm_sync.model.ForcesResult",
    "numpy.ndarray[tuple[Any, ...], numpy.dtype[numpy.float64]]",
    "prm_sync.library.BaseParameterMap",
    "prm_sync.results.SimulationResult",
    "numpy.ndarray[tuple[Any, ...], numpy.dtype[numpy.float64]]",
    "numpy.ndarray[tuple[Any, ...], numpy.dtype[numpy.float64]]",
    "numpy.ndarray[tuple[Any, ...], numpy.dtype[numpy.float64]]",
    "bool",
    "prm_sync.results.SimulationResult",
    "numpy.ndarray[tuple[Any, ...], numpy.dtype[numpy.float64]]",
    "prm_sync.identification.regression.Identification",
    "prm_sync.identification.consistent.Consistent | None",
    "list[prm_sync.study.Row]",
    "prm_sync.config.robot.RobotConfig",
    "prm_sync.config.trajectory.TrajectorySample",
    "Literal[prm_sync.errors.Status.ERR_STROKE]?",
    "int",
]


def test_user_script_sees_the_real_types(tree: Path, cache: Path, tmp_path: Path) -> None:
    script = tree / "user_script.py"
    script.write_text(USER_SCRIPT)
    res = mypy(["--strict", str(script)], tree, cache)
    revealed = re.findall(r'Revealed type is "(.*)"', res.stdout)
    assert len(revealed) == len(EXPECTED), res.stdout
    for got, want in zip(revealed, EXPECTED):
        # (a named tuple shows as tuple[..., fallback=prm_sync.model.IKResult])
        assert got == want or got.endswith(f"fallback={want}]"), f"expected {want}: {got}"
    # Any appears only as numpy's shape parameter (tuple[Any, ...]).
    bare = [t for t in revealed if "Any" in t.replace("tuple[Any, ...]", "")]
    assert not bare, bare
    errors = [line for line in res.stdout.splitlines() if ": error:" in line]
    assert not errors, "\n".join(errors)


def test_every_series_is_a_typed_property() -> None:
    from prm_sync._series import SeriesAccess
    from prm_sync.results import series_widths

    for name in series_widths(3, 4, 36):
        assert isinstance(getattr(SeriesAccess, name, None), property), (
            f"series {name!r} has no typed property in runtime/_series.py")


def test_series_are_listed_and_results_have_a_short_repr() -> None:
    from prm_sync import simulate

    r = simulate(duration=0.01)
    assert {"t", "e", "tau_a", "theta_hat"} <= set(dir(r))
    assert repr(r).startswith("SimulationResult(variant='smc'") and len(repr(r)) < 400
    assert r.e is r.series["e"]


def test_package_ships_py_typed() -> None:
    from importlib import resources

    assert resources.files("prm_sync").joinpath("py.typed").is_file()
    assert "py.typed" in (ROOT / "pyproject.toml").read_text()


def test_named_tuples_unpack_like_the_old_tuples() -> None:
    import numpy as np

    from prm_sync import Model
    from prm_sync.model import FKResult, ForcesResult, IKResult

    model = Model()
    X = np.array([0.75, 0.1, 0.0])
    ik = model.inverse_kinematics(X)
    q, s = ik
    assert isinstance(ik, IKResult) and isinstance(ik, tuple) and ik.q is q
    fk = model.forward_kinematics(q, X, return_info=True)
    Xs, iterations, residual = fk
    assert isinstance(fk, FKResult) and isinstance(iterations, int)
    assert isinstance(residual, float) and np.allclose(Xs, X)
    batch = model.forward_kinematics(np.tile(q, (2, 1)), np.tile(X, (2, 1)), return_info=True)
    assert batch.iterations.shape == (2,) and batch.residual.shape == (2,)
    forces = model.actuator_forces(X, [0, 0, 100.0], return_cond=True)
    assert isinstance(forces, ForcesResult) and isinstance(forces.cond, float)


def main() -> int:
    """make typecheck: mypy --strict on the package."""
    with tempfile.TemporaryDirectory(prefix="prm-sync-typecheck-") as tmp:
        where = package_tree(Path(tmp) / "tree")
        res = mypy(["-p", "prm_sync"], where, ROOT / ".cache" / "mypy")
        print(res.stdout + res.stderr, end="")
        return res.returncode


if __name__ == "__main__":
    sys.exit(main())
