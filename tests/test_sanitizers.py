"""generated/ under AddressSanitizer and UndefinedBehaviorSanitizer: the examples and the fuzzer.

Every generated/*.c, the embedded examples (examples/*.c) and the fuzz driver
(fuzz/fuzz_api.c) are built with gcc -fsanitize=address,undefined -fno-sanitize-recover=all
-g -O1 (and the strict warning flags) and run: zero sanitizer reports, exit status 0, and
the fuzzer's promises (no PRM_OK with a non-finite output, no wrong forward-kinematics pose,
...) hold over its corpus and FUZZ_ITERATIONS random calls per seed, in double and in single
precision. Skipped, with the reason, when gcc or the sanitizer runtimes are missing (with
CI=true that skip is a failure, tests/conftest.py, and FUZZ_ITERATIONS cannot go below its
default of 400000 there).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import C_INCLUDES, C_SOURCES, IN_CI

import prm_sync as runtime

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
FUZZ = ROOT / "fuzz" / "fuzz_api.c"
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g", "-O1"]
#: The lane kernels (prm_lanes.c) under AddressSanitizer only: UBSan's instrumentation of them
#: takes gcc about 40 s a kernel, and their code, arithmetic on doubles at fixed indices, has
#: no undefined behaviour to find but an out-of-bounds access, which ASan checks.
LANES_SANITIZE = ["-fsanitize=address", "-fno-sanitize-recover=all", "-g", "-O1"]


def sanitize_flags(src: Path) -> list[str]:
    """The sanitizer flags a source of the library is compiled with."""
    return LANES_SANITIZE if src.name == "prm_lanes.c" else SANITIZE


def compile_sanitized(sources: list[Path], includes: list[str], tmp: Path,
                      defs: tuple[str, ...] = ()) -> list[Path]:
    """The sources compiled to objects in tmp, in parallel, each with sanitize_flags."""
    jobs, objects = [], []
    for src in sources:
        obj = tmp / f"{src.stem}{''.join(defs).replace('-D', '.')}.o"
        cmd = [GCC, *STRICT, *sanitize_flags(src), *defs, *includes, "-c", str(src), "-o",
               str(obj)]
        jobs.append((cmd, subprocess.Popen(cmd, stdout=subprocess.PIPE,
                                           stderr=subprocess.PIPE, text=True)))
        objects.append(obj)
    for cmd, proc in jobs:
        _, err = proc.communicate()
        assert proc.returncode == 0 and not err.strip(), f"{' '.join(cmd)}\n{err}"
    return objects
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
DEFAULT_FUZZ_ITERATIONS = 400000
FUZZ_ITERATIONS = int(os.environ.get("FUZZ_ITERATIONS", str(DEFAULT_FUZZ_ITERATIONS)))
SEEDS = (1, 2)
ENV = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:abort_on_error=0",
           UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1")
REPORT = re.compile(r"runtime error|AddressSanitizer|LeakSanitizer|UndefinedBehaviorSanitizer")
PRECISIONS = {"double": [], "single": ["-DPRM_SINGLE"]}

GCC = shutil.which("gcc")


def run(cmd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


def sanitizers_missing(tmp: Path) -> str | None:
    """Why the sanitizer build cannot run here, or None."""
    if GCC is None:
        return "gcc not found"
    src = tmp / "probe.c"
    src.write_text("int main(void) { return 0; }\n")
    res = run([GCC, *SANITIZE, str(src), "-o", str(tmp / "probe")])
    if res.returncode != 0:
        return f"gcc cannot link with -fsanitize=address,undefined (libasan/libubsan): " \
               f"{res.stderr.strip()[:200]}"
    res = run([str(tmp / "probe")], env=ENV)
    if res.returncode != 0:
        return f"sanitized programs do not run here: {res.stderr.strip()[:200]}"
    return None


@pytest.fixture(scope="module")
def objects(tmp_path_factory) -> dict[str, list[Path]]:
    """generated/*.c compiled with the sanitizers, per precision, in parallel."""
    tmp = tmp_path_factory.mktemp("sanitized")
    why = sanitizers_missing(tmp)
    if why:
        pytest.skip(why)
    return {prec: compile_sanitized(list(C_SOURCES), C_INCLUDES, tmp, tuple(defs))
            for prec, defs in PRECISIONS.items()}


def link(objects: list[Path], main: Path, exe: Path, defs: list[str]) -> Path:
    res = run([GCC, *STRICT, *SANITIZE, *defs, *C_INCLUDES, "-o", str(exe), str(main),
               *map(str, objects), "-lm"])
    assert res.returncode == 0 and not res.stderr.strip(), res.stderr
    return exe


def run_clean(cmd: list[str], timeout: float = 120) -> subprocess.CompletedProcess:
    res = run(cmd, env=ENV, timeout=timeout)
    assert not REPORT.search(res.stderr), f"sanitizer report from {cmd[0]}:\n{res.stderr}"
    assert res.returncode == 0, f"{cmd} exited {res.returncode}:\n{res.stderr[-3000:]}"
    return res


# -- the embedded examples -------------------------------------------------------------------

EXAMPLE_SOURCES = sorted(EXAMPLES.glob("*.c"))


@pytest.mark.parametrize("prec", list(PRECISIONS))
@pytest.mark.parametrize("example", EXAMPLE_SOURCES, ids=lambda p: p.stem)
@pytest.mark.slow  # make test only (tests/conftest.py CHECK_FILES)
def test_examples_run_clean_under_the_sanitizers(objects, tmp_path, example, prec):
    exe = link(objects[prec], example, tmp_path / example.stem, PRECISIONS[prec])
    res = run_clean([str(exe)])
    assert res.stdout.strip(), "the example printed nothing"


@pytest.mark.slow  # make test only (tests/conftest.py CHECK_FILES)
def test_sanitized_embedded_loop_matches_the_runtime(objects, tmp_path):
    """The instrumented build computes what the runtime computes (same code, other flags)."""
    exe = link(objects["double"], EXAMPLES / "embedded_loop.c", tmp_path / "loop", [])
    rows: dict[int, dict[str, np.ndarray]] = {}
    for line in run_clean([str(exe)]).stdout.splitlines():
        _, tick, name, *values = line.split()
        rows.setdefault(int(tick), {})[name] = np.array([float(v) for v in values])
    assert len(rows) >= 3
    model = runtime.Model()
    for tick, r in rows.items():
        X = r["X"]
        want = {"q": model.inverse_kinematics(X)[0], "J0": model.jacobian(X).ravel(),
                "M": model.mass_matrix(X).ravel()}
        for name, w in want.items():
            err = np.abs(r[name] - w).max() / max(1.0, np.abs(w).max())
            # achieved: equal (2026-12-15); the instrumented -O1 build rounds like the runtime
            assert err <= 1e-15, (tick, name, err)


# -- the fuzzer ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def fuzzers(objects, tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("fuzz")
    return {prec: link(objects[prec], FUZZ, tmp / f"fuzz_api_{prec}", defs)
            for prec, defs in PRECISIONS.items()}


def parse_corpus(stdout: str) -> dict[tuple[str, str], dict[str, int]]:
    """'corpus X[1] = NaN: ik=2 J=2 ...' -> {("X[1]", "NaN"): {"ik": 2, "J": 2, ...}}"""
    out = {}
    for line in stdout.splitlines():
        m = re.fullmatch(r"corpus (\S+) = (.+?): ((?:\w+=\d+ ?)+)", line)
        if m:
            out[(m[1], m[2])] = {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", m[3])}
    return out


POSE_FUNCTIONS = ("J", "Jdot", "M", "C", "N", "h", "fd", "Y", "tau")


def test_fuzz_corpus_statuses(fuzzers):
    """Each extreme value in each argument gives the documented status (double build)."""
    res = run_clean([str(fuzzers["double"]), "0"])
    corpus = parse_corpus(res.stdout)
    assert len(corpus) > 400, res.stdout[:2000]
    for c in range(3):
        for v in ("NaN", "+Inf", "-Inf"):  # non-finite pose: PRM_ERR_NONFINITE everywhere
            st = corpus[(f"X[{c}]", v)]
            assert {f: s for f, s in st.items() if f != "pose"} == dict.fromkeys(
                ("ik", *POSE_FUNCTIONS, "fk"), 2), (c, v, st)
            assert st["pose"] == (2 if c == 0 else 0)  # pose_from_rotation takes X[0] as z
            xdot = corpus[(f"Xdot[{c}]", v)]
            for f in ("Jdot", "C", "h", "fd", "Y"):  # the functions that take Xdot
                assert xdot[f] == 2, (c, v, f)
            assert all(xdot[f] == 0 for f in ("J", "M", "N", "tau")), (c, v, xdot)
            for f in ("fd", "tau"):
                assert corpus[(f"F_X[{c}]", v)][f] == 2, (c, v, f)
        for v in ("1e308", "DBL_MAX"):  # C Xdot (quadratic in Xdot) overflows
            assert all(corpus[(f"Xdot[{c}]", v)][f] == 8 for f in ("Jdot", "h", "fd")), (c, v)
    for v in ("alpha_max", "-alpha_max", "alpha_max + ulp", "pi/2", "-pi/2", "pi/2 - ulp",
              "1e308", "pi"):
        st = corpus[("X[1]", v)]
        assert all(st[f] == 3 for f in ("ik", *POSE_FUNCTIONS, "fk")), (v, st)
    for v in ("alpha_max - ulp", "-(alpha_max - ulp)", "0", "-0", "1e-310 (denormal)"):
        st = corpus[("X[1]", v)]
        assert all(st[f] in (0, 6) for f in POSE_FUNCTIONS) and st["ik"] in (0, 6), (v, st)
    for v in ("1e308", "-1e308", "DBL_MAX"):  # limb lengths overflow: never silent zeros
        st = corpus[("X[0]", v)]
        assert st["ik"] == 6 and all(st[f] == 8 for f in POSE_FUNCTIONS), (v, st)
    for v in ("0", "-0", "1e-310 (denormal)", "DBL_MIN", "1e-12"):  # the base plane
        assert corpus[("X[0]", v)]["ik"] == 6, v  # below the stroke
    for v in ("NaN", "+Inf"):
        assert corpus[("theta[0]", v)]["M"] == 2 and corpus[("theta[0]", v)]["fd"] == 2
        assert corpus[("q[0]", v)]["fk"] == 2 and corpus[("z[0]", v)]["pose"] == 2
    assert corpus[("theta[0]", "-1e30")]["fd"] == 4  # M not positive definite
    assert corpus[("theta[0]", "0")]["fd"] == 0  # a massless platform: M still definite
    assert corpus[("q[0]", "1e308")]["fk"] == 6 and corpus[("q[0]", "0")]["fk"] == 6
    assert corpus[("z[0]", "1e308")]["pose"] == 8


@pytest.mark.parametrize("prec", list(PRECISIONS))
@pytest.mark.parametrize("seed", SEEDS)
def test_fuzz_api_runs_clean(fuzzers, prec, seed):
    if IN_CI:  # CI runs the documented amount: a smaller FUZZ_ITERATIONS is a local shortcut
        assert FUZZ_ITERATIONS >= DEFAULT_FUZZ_ITERATIONS, (
            f"CI=true with FUZZ_ITERATIONS={FUZZ_ITERATIONS}, below the default "
            f"{DEFAULT_FUZZ_ITERATIONS}")
    res = run_clean([str(fuzzers[prec]), str(FUZZ_ITERATIONS), str(seed)])
    assert f"fuzz: {FUZZ_ITERATIONS} iterations, seed {seed}: no failures" in res.stdout
    # The result oracles (a right result, not only a finite one) ran on about a quarter of
    # the calls (97k of 400k seen); each aborts the run on a wrong result.
    checked = int(res.stdout.split("result oracles checked: ")[1].split()[0])
    assert checked >= FUZZ_ITERATIONS // 8, checked
    table = res.stdout.split("calls by status", 1)[1].splitlines()[1:]
    counts = {line[:30].strip(): [int(v) for v in line[30:].split()] for line in table}
    # every function of the API was called, and the interesting statuses were reached
    assert len(counts) >= 22, sorted(counts)
    for name, per_status in counts.items():
        assert sum(per_status) > 100, name
    # Each function returned only statuses it documents (the fuzzer aborts on any other;
    # this is the same table written from prm.h, prm_base.h and prm_control.h a second time).
    for name, per_status in counts.items():
        seen = {s for s, n in enumerate(per_status) if n}
        assert seen <= DOCUMENTED_STATUSES[name], (name, sorted(seen - DOCUMENTED_STATUSES[name]))
    assert counts["prm_forward_kinematics"][5] > 0  # no convergence
    assert counts["prm_forward_dynamics"][4] > 0  # M not positive definite
    assert counts["prm_simulate"][0] > 0 and counts["prm_simulate"][9] > 0  # saturation
    assert counts["prm_inverse_kinematics"][6] > 0  # outside the stroke


# Status numbers of prm.h: 0 OK, 1 NULL, 2 NONFINITE, 3 SINGULAR_ALPHA, 4 ILL_CONDITIONED,
# 5 NO_CONVERGENCE, 6 STROKE, 7 DOMAIN, 8 NONFINITE_OUTPUT, 9 SATURATED, 10 INTERRUPTED,
# 15 INFEASIBLE (a controller with distribution = limits).
_ARGS = {0, 1, 2, 7}
_POSE = _ARGS | {3, 8}
DOCUMENTED_STATUSES = {
    "prm_inverse_kinematics": _POSE | {6}, "prm_jacobian": _POSE,
    "prm_jacobian_dot_times_xdot": _POSE, "prm_pose_from_rotation": _POSE,
    "prm_forward_kinematics": _POSE | {4, 5, 6}, "prm_mass_matrix": _POSE,
    "prm_coriolis": _POSE, "prm_gravity": _POSE, "prm_bias": _POSE, "prm_regressor": _POSE,
    "prm_forward_dynamics": _POSE | {4}, "prm_actuator_forces": _POSE | {4},
    "prm_check_model": _ARGS, "prm_status_string": {0}, "prm_model_default": {0},
    "prm_controller_init": _ARGS, "prm_controller_step": _POSE | {4, 6, 15},
    "prm_trajectory_eval": _ARGS | {8}, "prm_random_uniform": {0},
    "prm_simulate": _POSE | {4, 6, 9, 10, 15}, "prm_base_regressor": _POSE,
    "prm_base_parameters": _ARGS | {8},
    "prm_sim_draws": _ARGS, "prm_plant_step": _ARGS | {8}, "prm_sim_sample": _POSE | {6},
}


@pytest.mark.slow  # make test only (tests/conftest.py CHECK_FILES)
def test_another_generation_fuzzes_clean(gravity_free, tmp_path):
    """A generation with another number of base parameters (14: no gravity) builds and fuzzes
    clean under the sanitizers too: no size of the built-in model is baked into the C."""
    from prm_sync.build_ffi import C_DIR, c_sources

    if (why := sanitizers_missing(tmp_path)) is not None:
        pytest.skip(why)
    _, generated = gravity_free
    assert "#define PRM_N_BASE 14" in (generated / "prm_config.h").read_text()
    exe = tmp_path / "fuzz_gravity_free"
    includes = [f"-I{generated}", f"-I{C_DIR}"]
    objects = compile_sanitized(c_sources(generated), includes, tmp_path)
    res = run([GCC, *STRICT, *SANITIZE, *includes, "-o", str(exe), str(FUZZ),
               *map(str, objects), "-lm"])
    assert res.returncode == 0 and not res.stderr.strip(), res.stderr
    iterations = max(FUZZ_ITERATIONS // 20, 1000)
    res = run_clean([str(exe), str(iterations), "3"])
    assert f"fuzz: {iterations} iterations, seed 3: no failures" in res.stdout
