"""The documentation: the reference builds without a warning, every public object has a
complete numpydoc docstring, and every docstring example runs (doctest).

The reference build (sphinx-build -W, what `make docs` runs) takes 10-30 s on this machine;
the doctests of all modules together about a minute, dominated by the examples that start a
Dask cluster, generate C or draw figures.
"""

from __future__ import annotations

import doctest
import importlib
import os
import subprocess
import sys
from pathlib import Path

import docstring_audit
import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCTEST_FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


# -- the reference ------------------------------------------------------------------------------

@pytest.fixture(scope="session")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The reference, built once per test session (every page test reads this build)."""
    pytest.importorskip("sphinx")
    pytest.importorskip("myst_parser")
    out = tmp_path_factory.mktemp("docs")
    res = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b",
                          "html", str(ROOT / "docs"), str(out / "html"),
                          "-d", str(out / "doctrees")],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-5000:]
    assert "WARNING" not in res.stderr and "ERROR" not in res.stderr, res.stderr[-5000:]
    return out / "html"


#: Page -> HTML ids it must have: the objects a user looks up.
PAGES = {
    "index.html": [],
    "model.html": ["the-model-kinematics-dynamics-regressor-and-controllers-of-the-2rpu-2spr-"
                   "manipulator", "dynamics"],
    "tutorials.html": ["the-model-and-its-dynamics", "embedding-the-exported-c-in-a-firmware-loop"],
    "api/model.html": ["prm_sync.Model", "prm_sync.Model.mass_matrix",
                       "prm_sync.Model.forward_kinematics", "prm_sync.model.FKResult"],
    "api/simulate.html": ["prm_sync.simulate"],
    "api/controller.html": ["prm_sync.Controller", "prm_sync.Controller.step"],
    "api/results.html": ["prm_sync.SimulationResult", "prm_sync.SimulationResult.e",
                         "prm_sync.SimulationResult.to_dataframe",
                         "prm_sync.result_data.columns"],
    "api/identification.html": ["module-prm_sync.identification",
                                "prm_sync.identification.identify",
                                "prm_sync.identification.load_log",
                                "prm_sync.identification.prepare",
                                "prm_sync.identification.consistent_parameters",
                                "prm_sync.qp.solve_qp"],
    "api/sweep.html": ["module-prm_sync.sweep", "prm_sync.sweep.execute.run_sweep",
                       "prm_sync.sweep.execute.local_cluster", "prm_sync.sweep.spec.parse_spec",
                       "prm_sync.sweep.clusters.job_script", "prm_sync.sweep.db.SqliteTable",
                       "prm_sync.sweep.export.export_table"],
    "api/study.html": ["prm_sync.study.run_study", "prm_sync.scenarios.scenario_settings"],
    "api/export.html": ["prm_sync.export.export", "prm_sync.export.normalize_prefix"],
    "api/codegen.html": ["prm_sync.codegen.description.load", "prm_sync.codegen.pipeline.build",
                         "prm_sync.codegen.verify.compare_with_pinocchio"],
    "robots.html": [],
    "design.html": ["the-workspace", "singularity-measures-and-their-scaling"],
    "api/design.html": ["prm_sync.design.workspace_map.workspace",
                        "prm_sync.design.measures.singularity",
                        "prm_sync.design.force.force_capability"],
    "api/config.html": ["prm_sync.config.load", "prm_sync.config.Geometry"],
    "api/errors.html": ["prm_sync.ModelError", "prm_sync.Status"],
    "api/reporting.html": ["prm_sync.reporting.configured", "prm_sync.reporting.Progress",
                           "prm_sync.reporting.wrap_table"],
    "c_api.html": ["c.prm_status", "c.prm_model", "c.prm_inverse_kinematics",
                   "c.prm_controller_step", "c.prm_simulate", "c.prm_base_regressor",
                   "c.prm_real"],
    "cli.html": ["cli-generate", "cli-simulate", "cli-identify", "cli-sweep", "cli-export",
                 "cli-study", "cli-sweep-export", "cli-workspace"],
    "citing.html": [],
    "changelog.html": [],
}


@pytest.mark.parametrize("page", sorted(PAGES))
def test_reference_has_the_page(built: Path, page: str) -> None:
    path = built / page
    assert path.is_file(), f"no {page} in the built reference"
    html = path.read_text()
    for anchor in PAGES[page]:
        assert f'id="{anchor}"' in html, f"{page} has no {anchor}"


def test_c_api_page_comes_from_the_header_comments(built: Path) -> None:
    html = (built / "c_api.html").read_text()
    # the file comment of prm.h and the comment before prm_forward_kinematics
    assert "The checks run in this order" in html
    assert "Gauss-Newton with step halving" in html


def test_cli_page_lists_every_subcommand_and_option(built: Path) -> None:
    from prm_sync.cli import build_parser

    html = (built / "cli.html").read_text()
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, p in sub.choices.items():
        assert f'id="cli-{name}"' in html
        for action in p._actions:
            for option in action.option_strings:
                assert option in html, f"prm-sync {name} {option} is not on the CLI page"


# -- docstrings ---------------------------------------------------------------------------------

def test_every_public_object_has_a_complete_docstring() -> None:
    incomplete = docstring_audit.report()
    assert not incomplete, "\n".join(f"{k}: {', '.join(v)}" for k, v in incomplete.items())


def test_the_audit_sees_the_public_api() -> None:
    names = {e.name for e in docstring_audit.entries()}
    for name in ("prm_sync.model.Model.mass_matrix", "prm_sync.simulation.simulate",
                 "prm_sync.controller.Controller.step",
                 "prm_sync.identification.regression.identify",
                 "prm_sync.sweep.execute.run_sweep", "prm_sync.config.robot.load",
                 "prm_sync.results.SimulationResult.save"):
        assert name in names
    assert len(names) > 200


def _modules() -> list[str]:
    return [m.__name__ for m in docstring_audit.modules()]


@pytest.mark.parametrize("module", _modules())
def test_docstring_examples_run(module: str, tmp_path: Path,
                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # examples that write files write them here
    # As in an activated virtual environment (examples that run prm-sync as a command).
    monkeypatch.setenv("PATH", f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    mod = importlib.import_module(module)
    finder = doctest.DocTestFinder()
    runner = doctest.DocTestRunner(optionflags=DOCTEST_FLAGS)
    tests = [t for t in finder.find(mod, module) if t.examples]
    for t in tests:
        runner.run(t)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {module}"


def test_status_enum_matches_the_header() -> None:
    """Status is built from the header; the declaration that type checkers see (under
    TYPE_CHECKING in errors.py) must list the same members and values."""
    import ast

    import prm_sync.errors
    from prm_sync import Status
    from prm_sync.errors import header_statuses

    assert header_statuses() == {s.name: s.value for s in Status}
    tree = ast.parse(Path(prm_sync.errors.__file__).read_text())
    stub = next(n for n in ast.walk(tree) if isinstance(n, ast.ClassDef) and n.name == "Status")
    declared = {t.id: v.value for a in stub.body if isinstance(a, ast.Assign)
                for t, v in [(a.targets[0], a.value)] if isinstance(t, ast.Name)
                and isinstance(v, ast.Constant)}
    assert declared == header_statuses()
