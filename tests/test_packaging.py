"""The installed package: one import name, a self-contained wheel, the layering, the README.

- sdist -> wheel -> a fresh virtual environment, used from outside the repository;
- a generated model with another number of base parameters works end to end;
- the runtime imports neither casadi nor sympy;
- every Python block of the README runs as written.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tarfile
import zipfile

import numpy as np
import pytest
from conftest import ROOT

from prm_sync import Model, Status, simulate
from prm_sync.identification import identify
from prm_sync.library import builtin


def run(cmd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


# -- one source of truth ---------------------------------------------------------------------

def test_status_enum_is_the_c_enum():
    lib = builtin().lib
    c_names = {n for n in dir(lib) if n == "PRM_OK" or n.startswith("PRM_ERR_")}
    assert {"PRM_" + s.name for s in Status} == c_names
    for s in Status:
        assert getattr(lib, "PRM_" + s.name) == s.value


def test_a_library_of_another_generation_is_refused(tmp_path, gravity_free):
    """A compiled library and a metadata module of different generations do not load."""
    from prm_sync.errors import LibraryError
    from prm_sync.library import load

    _, out = gravity_free
    bad = tmp_path / "model"
    bad.mkdir()
    for f in out.iterdir():
        if f.is_file():
            (bad / f.name).write_bytes(f.read_bytes())
    meta = json.loads((bad / "prm_meta.json").read_text())
    meta["GENERATION_ID"] = "0123456789abcdef"
    (bad / "prm_meta.json").write_text(json.dumps(meta))
    with pytest.raises(LibraryError, match="generation 0123456789abcdef"):
        load(bad)


# -- a model with 14 base parameters ------------------------------------------------------------

def test_gravity_free_robot_end_to_end(gravity_free):
    cfg, out = gravity_free
    model = Model(cfg)  # found through the model cache that `generate --out` registered
    assert model.library.origin == str(out)
    assert Model(cfg, library=out).library is model.library
    rng = np.random.default_rng(3)
    n = 80
    X = np.column_stack([rng.uniform(0.7, 0.8, n), rng.uniform(-0.2, 0.2, (n, 2))])
    V, Vr, Ar = (rng.normal(size=(n, 3)) for _ in range(3))
    # Independent count: the numerical rank of the stacked full regressor.
    Y = model.regressor(X, V, Vr, Ar)
    rank = np.linalg.matrix_rank(Y.reshape(-1, model.n_theta), tol=1e-9 * np.abs(Y).max())
    assert model.n_base == rank == 14
    Yb = model.base_regressor(X, V, Vr, Ar)
    assert Yb.shape == (n, 3, 14)
    np.testing.assert_allclose(np.einsum("nij,j->ni", Yb, model.base_parameters()),
                               np.einsum("nij,j->ni", Y, model.theta), rtol=0, atol=1e-12)
    F = np.einsum("nij,j->ni", model.regressor(X, V, V, Ar), model.theta)
    est = identify(model, X, V, Ar, F)
    np.testing.assert_allclose(est.beta, model.base_parameters(), rtol=1e-10)  # 4.0e-12
    assert len(est.names) == 14
    r = simulate(model, duration=0.2, parameters="base", noise=0.0)
    assert r.ok, r.reason
    assert r.beta_hat.shape == (r.t.size, 14)


# -- the layering ------------------------------------------------------------------------------

RUNTIME_MODULES = ("prm_sync", "prm_sync.model", "prm_sync.simulation", "prm_sync.results",
                   "prm_sync.identification", "prm_sync.report", "prm_sync.figures",
                   "prm_sync.sweep", "prm_sync.cli", "prm_sync.library", "prm_sync.export")


def test_the_runtime_loads_neither_casadi_nor_sympy():
    code = ("import sys\n" + "".join(f"import {m}\n" for m in RUNTIME_MODULES)
            + "import prm_sync\nprm_sync.Model().mass_matrix([0.75, 0.0, 0.0])\n"
            + "print(sorted(m for m in ('casadi', 'sympy') if m in sys.modules))")
    res = run([sys.executable, "-c", code], cwd="/")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


# -- the README ------------------------------------------------------------------------------

def readme_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)


def test_readme_has_python_blocks():
    assert len(readme_blocks()) >= 2


@pytest.mark.parametrize("index", range(len(readme_blocks())))
def test_readme_python_block_runs(index, tmp_path):
    block = readme_blocks()[index]
    # As from a checkout (examples/ at hand), in a scratch directory for the files it writes,
    # with the environment as it is (no venv on PATH: a block calls the interpreter it runs in).
    (tmp_path / "examples").symlink_to(ROOT / "examples", target_is_directory=True)
    res = run([sys.executable, "-c", block], cwd=tmp_path, timeout=300)
    assert res.returncode == 0, f"README block {index + 1}:\n{block}\n{res.stderr[-3000:]}"


# -- sdist -> wheel -> fresh environment --------------------------------------------------------

@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The wheel built from the sdist, installed with the codegen extra into a new venv."""
    pytest.importorskip("build")
    tmp = tmp_path_factory.mktemp("package")
    dist = tmp / "dist"
    res = run([sys.executable, "-m", "build", "--sdist", "--outdir", str(dist), str(ROOT)])
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    (sdist,) = dist.glob("prm_sync-*.tar.gz")
    res = run([sys.executable, "-m", "build", "--wheel", "--outdir", str(dist), str(sdist)])
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    (wheel,) = dist.glob("prm_sync-*.whl")
    venv = tmp / "venv"
    assert run([sys.executable, "-m", "venv", str(venv)]).returncode == 0
    res = run([str(venv / "bin" / "pip"), "install", "--quiet", "--disable-pip-version-check",
               f"{wheel}[codegen]"])
    assert res.returncode == 0, res.stderr[-3000:]
    return {"sdist": sdist, "wheel": wheel, "bin": venv / "bin", "tmp": tmp}


def test_wheel_installs_one_top_level_package(installed):
    with zipfile.ZipFile(installed["wheel"]) as z:
        names = {n.split("/")[0] for n in z.namelist()}
        top = z.read(next(n for n in z.namelist() if n.endswith("top_level.txt"))).decode() \
            if any(n.endswith("top_level.txt") for n in z.namelist()) else "prm_sync\n"
        members = z.namelist()
    assert {n for n in names if not n.endswith(".dist-info")} == {"prm_sync"}
    assert top.split() == ["prm_sync"]
    for needed in ("prm_sync/c/prm.h", "prm_sync/c/prm_control.c",
                   "prm_sync/generated/prm_meta.json", "prm_sync/generated/prm_kernels.c",
                   "prm_sync/config/robot.toml",
                   "prm_sync/py.typed"):  # PEP 561: type checkers read the package's hints
        assert needed in members, needed
    assert not any(m.startswith("prm_sync/bench") for m in members)
    # the compiled extensions: the built-in model (cffi) and the fast caller
    assert any(m.startswith("prm_sync/_prm.") for m in members)
    assert any(m.startswith("prm_sync/_fastcall.") for m in members)
    with tarfile.open(installed["sdist"]) as t:
        files = {"/".join(n.split("/")[1:]) for n in t.getnames()}
    assert {"runtime/c/prm.h", "generated/prm_batch.h", "generated/prm_meta.json",
            "docs/model.md", "LICENSE", "runtime/ext/_fastcall.c"} <= files


def test_the_installed_package_works_outside_the_tree(installed, tmp_path):
    bin_ = installed["bin"]
    env = dict(os.environ, PRM_SYNC_CACHE=str(tmp_path / "cache"))
    env.pop("PYTHONPATH", None)

    def cli(*args, ok=0):
        res = run([str(bin_ / "prm-sync"), *args], cwd=tmp_path, env=env, timeout=600)
        assert res.returncode == ok, f"prm-sync {' '.join(args)}:\n{res.stdout}\n{res.stderr}"
        return res.stdout

    from prm_sync import __version__

    assert cli("--version").strip() == f"prm-sync {__version__}"
    assert "operation counts" in cli("model")
    out = cli("simulate", "--duration", "0.5", "--controller", "high_frequency",
              "--out", "runs")
    assert "completed" in out and (tmp_path / "runs" / "high_frequency.npz").exists()
    res = run([str(bin_ / "python"), "-m", "prm_sync", "identify", "runs/high_frequency.npz"],
              cwd=tmp_path, env=env)
    assert res.returncode == 0, res.stderr
    assert "m_platform" in res.stdout
    code = ("from prm_sync import simulate\nimport prm_sync, sys\n"
            "r = simulate(duration=0.2, parameters='base')\n"
            "assert r.ok and r.beta_hat.shape[1] == r.base_P.shape[0], r.reason\n"
            # the wheel's lane kernels: runs in lockstep, each its single run to rounding
            "import numpy as np\nfrom prm_sync import simulate_many\n"
            "runs = [dict(duration=0.05, variant=v) for v in ('smc', 'high_gain', 'smc')]\n"
            "for a, kw in zip(simulate_many(runs), runs):\n"
            "    np.testing.assert_allclose(a.tau_a, simulate(**kw).tau_a, rtol=1e-9)\n"
            # the wheel's fast caller serves the single-state calls
            "from prm_sync import Model\nm = Model()\nassert m._fastcall\n"
            "X = np.array([0.75, 0.01, 0.0])\n"
            "assert np.array_equal(m.mass_matrix(X), m.mass_matrix(X[None])[0])\n"
            "print(prm_sync.__file__)")
    res = run([str(bin_ / "python"), "-c", code], cwd=tmp_path, env=env)
    assert res.returncode == 0, res.stderr
    assert str(ROOT) not in res.stdout and "site-packages" in res.stdout
    # Another geometry: generate, compile, load from the cache and from the directory.
    raw = (ROOT / "robotconfig" / "robot.toml").read_text()
    (tmp_path / "my.toml").write_text(raw.replace("r_a = 0.2 ", "r_a = 0.21"))
    res = run([str(bin_ / "python"), "-c", "from prm_sync import Model; Model('my.toml')"],
              cwd=tmp_path, env=env)
    assert res.returncode == 1 and "prm-sync generate --config my.toml" in res.stderr
    cli("generate", "--config", "my.toml", "--out", "mymodel")
    code = ("from prm_sync import Model\nm = Model('my.toml')\nprint(m.library.origin)\n"
            # a generated model has the fast caller's trampolines too
            "import numpy as np\nX = np.array([0.75, 0.0, 0.0])\nassert m._fastcall\n"
            "assert np.array_equal(m.inverse_kinematics(X)[0], m.inverse_kinematics([X]).q[0])\n"
            "print(Model('my.toml', library='mymodel').inverse_kinematics([0.75, 0, 0])[0]"
            ".tolist())")
    res = run([str(bin_ / "python"), "-c", code], cwd=tmp_path, env=env)
    assert res.returncode == 0, res.stderr
    origin, q = res.stdout.splitlines()
    assert origin == str(tmp_path / "mymodel")
    # The limb lengths of the new geometry, from the definition (docs/model.md section 2).
    r_a, r_b, z = 0.21, 0.339, 0.75
    np.testing.assert_allclose(np.array(q.strip("[]").split(","), float),
                               np.hypot(r_b - r_a, z), rtol=1e-15, atol=0)
