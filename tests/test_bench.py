"""benchmarks/bench.py (not installed): every table still builds, with tiny settings.

A smoke test against bit rot, not a measurement: the standalone C program compiles with
strict flags against the current C API and its configuration header, runs simulate()'s
scenario, and the report has its tables.
"""

import importlib.util
import re
import shutil
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from prm_sync import Model
from prm_sync.build_ffi import CFLAGS

BENCH = Path(__file__).resolve().parent.parent / "benchmarks" / "bench.py"
STRICT = ("-Wall", "-Wextra", "-Werror", "-pedantic")


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("prm_bench", BENCH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # for its dataclasses
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        del sys.modules[spec.name]


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_benchmark_report_builds_with_tiny_settings(bench, cfg):
    # A configuration of its own (0.05-s runs), which the C program gets through its header.
    short = replace(cfg, simulation=replace(cfg.simulation, duration=0.05))
    tiny = bench.Settings(rounds=1, round_ns=0, n_batch=20, sim_runs=1, py_periods=3,
                          py_rounds=1, ctrl_rows=5)
    # -O0: compiles fastest (the kernels are long); the second build fills Table 4.
    text = bench.run(Model(short), tiny, flag_sets=((*CFLAGS, *STRICT, "-O0"), (*CFLAGS, "-O0")))
    for title in ("Table 1. Kernels", "Table 2. Closed loop: 0.05 s at 10000 Hz (500 periods",
                  "Table 3. One simulated period", "Table 4. What if", "Targets"):
        assert title in text
    for name in bench.KERNELS:
        assert f"| {name} " in text
    assert "n/a" not in text  # every C column was measured


def test_robot_table_skips_uncompiled_robots_and_names_them(bench, cfg, tmp_path,
                                                           monkeypatch):
    # An empty model cache has no example robot (the session's may, once another test has
    # generated one): without compile_missing (what --quick does) each is skipped and said
    # so, and the table still has the 2RPU-2SPR.
    monkeypatch.setenv("PRM_SYNC_CACHE", str(tmp_path / "cache"))
    paths = sorted(bench.ROBOTS.glob("*_config.toml"))
    assert paths
    models, notes = bench.example_models(paths, compile_missing=False, check_current=False)
    assert models == []
    assert len(notes) == len(paths)
    assert all("skipped" in n and "--compile-robots" in n for n in notes)
    short = replace(cfg, simulation=replace(cfg.simulation, duration=0.05))
    tiny = bench.Settings(rounds=1, round_ns=0, n_batch=20, sim_runs=1, py_periods=3,
                          py_rounds=1, ctrl_rows=5)
    text = "\n".join(bench.robots_table(bench.bench_robots([Model(short)], tiny), tiny, notes))
    assert re.search(r"\|\s+2RPU-2SPR\s+\|", text.splitlines()[3])  # the header row
    for label in ("regressor operations", "Model.forward_dynamics, one state",
                  "Controller.step_inputs", "simulate(model), slowest variant"):
        assert label in text
    # the 8-s loop goal does not apply to a 0.05-s run
    line = next(x for x in text.splitlines() if "slowest variant" in x)
    assert line.rstrip(" |").endswith("n/a")
    for p in paths:
        assert str(p.relative_to(bench.ROOT)) in text


TINY = dict(rounds=1, round_ns=0, n_batch=20, sim_runs=1, py_periods=3, py_rounds=1,
            ctrl_rows=5)


def test_pinocchio_table_times_a_solver_that_agrees(bench):
    """Table 1b: a Pinocchio solver is timed only if its qddot agrees with ours (mapped to
    the tree); on the 2RPU-2SPR (massless stubs) constraintDynamics gives NaN and is named
    as not timed."""
    pytest.importorskip("pinocchio")
    model = Model()
    res = bench.bench_pinocchio(model, bench.make_inputs(20), bench.Settings(**TINY))
    assert "skipped" not in res, res
    assert res["err"] <= bench.PIN_AGREEMENT and res["ours"] > 0 and res["pin"] > 0
    assert res["solver"] == "lcaba" and any("constraintDynamics" in r and "nan" in r
                                            for r in res["rejected"])
    text = "\n".join(bench.table_pinocchio({"forward_dynamics": {"py_single": 1.0}}, res))
    assert "pinocchio.lcaba(" in text and "Not timed: constraintDynamics" in text
    row = bench.pin_goal(res)
    assert row[0].startswith("forward_dynamics vs Pinocchio (lcaba")
    assert row[3] == ("PASS" if res["pin"] / res["ours"] >= bench.G_PIN_RATIO else "MISS")


def test_pinocchio_rows_say_skipped_without_pin(bench, monkeypatch):
    monkeypatch.setitem(sys.modules, "pinocchio", None)  # import pinocchio: ImportError
    res = bench.bench_pinocchio(Model(), bench.make_inputs(5), bench.Settings(**TINY))
    assert res == {"skipped": "pin (Pinocchio) is not installed"}
    text = "\n".join(bench.table_pinocchio({}, res))
    assert "Pinocchio: skipped (pin (Pinocchio) is not installed)" in text
    assert bench.pin_goal(res) == ["forward_dynamics vs Pinocchio",
                                   "skipped: pin (Pinocchio) is not installed", ">= 3x",
                                   "skipped"]
