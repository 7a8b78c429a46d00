"""The package: one source of truth, the layering, the README's Python.

- a generated model with another number of base parameters works end to end;
- the runtime imports neither casadi nor sympy;
- every Python block of the README runs as written, beside the shipped examples.

The built wheel (sdist -> wheel -> a fresh virtual environment, the examples, the tutorials
and the README's commands from it) is tests/test_wheel.py.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys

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
    # In a scratch directory after `prm-sync examples examples` (the examples as shipped), with
    # the environment as it is (no venv on PATH: a block calls the interpreter it runs in).
    res = run([sys.executable, "-m", "prm_sync", "examples", "examples"], cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    res = run([sys.executable, "-c", block], cwd=tmp_path, timeout=300)
    assert res.returncode == 0, f"README block {index + 1}:\n{block}\n{res.stderr[-3000:]}"
