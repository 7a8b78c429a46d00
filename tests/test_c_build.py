"""generated/ as plain C: strict compilation, float libm, no allocation, the example, freshness.

Needs gcc and nm (and make for the example); skipped with a reason when they are missing.
"""

from __future__ import annotations

import filecmp
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import C_INCLUDES, C_SOURCES, GENERATED

import prm_sync as runtime
from prm_sync import config
from prm_sync.codegen.generate import OUTPUTS, generate

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
PRECISIONS = {"double": [], "single": ["-DPRM_SINGLE"]}

GCC = shutil.which("gcc")
NM = shutil.which("nm")
MAKE = shutil.which("make")
needs_gcc = pytest.mark.skipif(GCC is None, reason="gcc not found")
needs_nm = pytest.mark.skipif(NM is None, reason="nm not found (binutils)")
needs_make = pytest.mark.skipif(MAKE is None, reason="make not found")

# The math functions generated/ may call: libm only. At -O2 gcc merges sin(x) and cos(x) of the
# same x into one sincos(x, &s, &c) call (a GNU libm function), so sincos/sincosf are allowed
# too. gcc emits no memset/memcpy calls for generated/ (checked: `nm -u` lists none), so they
# are NOT allowed: a zeroing loop turned into memset would show up here and be decided on.
LIBM_DOUBLE = {"sin", "cos", "tan", "sqrt", "atan2", "fabs", "sincos", "asin", "acos", "atan",
               "exp", "log", "pow", "hypot", "floor", "ceil", "fmod", "fmin", "fmax"}
LIBM_FLOAT = {name + "f" for name in LIBM_DOUBLE}
ALLOCATION = {"malloc", "calloc", "realloc", "free", "aligned_alloc", "posix_memalign",
              "alloca", "__builtin_alloca", "strdup"}


def sources() -> list[Path]:
    return list(C_SOURCES)


def run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


# make reads variables from the environment too: the tests set what they mean explicitly.
MAKE_ENV = {k: v for k, v in os.environ.items()
            if k not in ("CC", "CFLAGS", "WARNINGS", "LDFLAGS", "LDLIBS", "OUT", "MAKEFLAGS",
                         "MFLAGS", "MAKELEVEL")}


@pytest.fixture(scope="module")
def cfg():
    return config.load()


@pytest.fixture(scope="module")
def objects(tmp_path_factory) -> dict[tuple[str, str], tuple[list[Path], list[str]]]:
    """Every generated/*.c compiled with the strict flags, in parallel.

    Keys (precision, optimisation), values (object files, compiler stderr per source).
    """
    if GCC is None:
        pytest.skip("gcc not found")
    tmp = tmp_path_factory.mktemp("objects")
    jobs = {}
    for prec, defs in PRECISIONS.items():
        for opt in ("-O2", "-O0"):
            for src in sources():
                obj = tmp / f"{src.stem}.{prec}{opt}.o"
                cmd = [GCC, *STRICT, opt, *defs, *C_INCLUDES, "-c", str(src), "-o", str(obj)]
                jobs[(prec, opt, src.name)] = (obj, cmd, subprocess.Popen(
                    cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    out: dict[tuple[str, str], tuple[list[Path], list[str]]] = {}
    for (prec, opt, name), (obj, cmd, proc) in jobs.items():
        _, err = proc.communicate()
        assert proc.returncode == 0, f"{' '.join(cmd)}\n{err}"
        objs, errs = out.setdefault((prec, opt), ([], []))
        objs.append(obj)
        errs.append(f"{name}: {err}" if err.strip() else "")
    return out


def nm_symbols(obj_files: list[Path]) -> tuple[set[str], set[str]]:
    """(undefined, defined) symbol names over a set of object files."""
    undefined, defined = set(), set()
    for obj in obj_files:
        res = run([NM, "-u", str(obj)])
        assert res.returncode == 0, res.stderr
        undefined |= {line.split()[-1] for line in res.stdout.splitlines() if line.strip()}
        res = run([NM, "--defined-only", str(obj)])
        assert res.returncode == 0, res.stderr
        defined |= {line.split()[-1] for line in res.stdout.splitlines() if line.strip()}
    return undefined, defined


# -- strict compilation ----------------------------------------------------------------------

def test_there_are_sources():
    names = {p.name for p in sources()}
    assert {"prm.c", "prm_kernels.c"} <= names


@needs_gcc
@pytest.mark.parametrize("prec", list(PRECISIONS))
@pytest.mark.parametrize("opt", ["-O2", "-O0"])
def test_generated_compiles_warning_free(objects, prec, opt):
    """-Werror already fails on a warning; also no notes or other diagnostics at all."""
    objs, errs = objects[(prec, opt)]
    assert len(objs) == len(sources())
    assert not any(errs), "\n".join(e for e in errs if e)


@needs_gcc
@pytest.mark.parametrize("prec", list(PRECISIONS))
def test_generated_links_into_a_program(tmp_path, prec):
    """The objects link with libm alone (nothing else undefined), strict flags, C99."""
    main = tmp_path / "main.c"
    main.write_text('#include "prm.h"\nint main(void)\n{\n    prm_model m = prm_model_default();\n'
                    "    prm_real X[3] = {PRM_LIT(0.75), PRM_LIT(0.1), PRM_LIT(-0.1)}, J0[12];\n"
                    "    return prm_jacobian(&m, X, J0);\n}\n")
    exe = tmp_path / "main"
    res = run([GCC, *STRICT, "-O0", *PRECISIONS[prec], *C_INCLUDES, "-o", str(exe),
               str(main), *map(str, sources()), "-lm"])
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
    assert run([str(exe)]).returncode == 0


# -- float libm, no allocation -----------------------------------------------------------------

@needs_gcc
@needs_nm
@pytest.mark.parametrize("opt", ["-O2", "-O0"])
def test_float_build_uses_float_libm(objects, opt):
    single, _ = nm_symbols(objects[("single", opt)][0])
    double, _ = nm_symbols(objects[("double", opt)][0])
    assert not single & LIBM_DOUBLE, f"double libm calls in the float build: {single & LIBM_DOUBLE}"
    assert not double & LIBM_FLOAT, f"float libm calls in the double build: {double & LIBM_FLOAT}"
    # The kernels use sin, cos, tan, sqrt and atan2. At -O0 every one is its own call; at -O2
    # sin and cos of the same argument become one sincos(f) call.
    trig = {"sinf", "cosf"} if opt == "-O0" else {"sincosf"}
    assert trig | {"tanf", "sqrtf", "atan2f"} <= single, sorted(single)
    assert {t[:-1] for t in trig} | {"tan", "sqrt", "atan2"} <= double, sorted(double)


@needs_gcc
@needs_nm
@pytest.mark.parametrize("prec", list(PRECISIONS))
@pytest.mark.parametrize("opt", ["-O2", "-O0"])
def test_no_allocation_and_nothing_but_libm(objects, prec, opt):
    undefined, defined = nm_symbols(objects[(prec, opt)][0])
    assert not undefined & ALLOCATION, f"allocation: {sorted(undefined & ALLOCATION)}"
    external = undefined - defined  # calls between the generated files resolve among them
    libm = LIBM_FLOAT if prec == "single" else LIBM_DOUBLE
    assert external <= libm, f"symbols outside libm: {sorted(external - libm)}"


@needs_gcc
@needs_nm
@pytest.mark.parametrize("prec", list(PRECISIONS))
def test_no_writable_data(objects, prec):
    """No global or static variable anywhere in the library (prm.h promises no global state):
    every defined data symbol is read-only (nm type R/r), none in .data, .bss or common."""
    writable = []
    for obj in objects[(prec, "-O2")][0]:
        res = run([NM, "--defined-only", str(obj)])
        assert res.returncode == 0, res.stderr
        for line in res.stdout.splitlines():
            parts = line.split()
            if len(parts) == 3 and parts[1] in "DdBbGgSsCV":
                writable.append(f"{obj.name}: {parts[2]} ({parts[1]})")
    assert not writable, f"writable data in the library: {writable}"


# -- the embedded example ----------------------------------------------------------------------

def parse_example(text: str) -> dict[int, dict[str, np.ndarray]]:
    out: dict[int, dict[str, np.ndarray]] = {}
    for line in text.splitlines():
        m = re.fullmatch(r"tick (\d+) (\w+)((?: \S+)+)", line)
        assert m, f"unexpected output line: {line!r}"
        out.setdefault(int(m[1]), {})[m[2]] = np.array([float(v) for v in m[3].split()])
    return out


def norm_rel(got: np.ndarray, want: np.ndarray) -> float:
    """max|got - want| / max(1, max|want|), the measure of tests/test_model.py."""
    return float(np.abs(got - want).max() / max(1.0, np.abs(want).max()))


@pytest.fixture(scope="module")
def example_bin(tmp_path_factory) -> Path:
    if GCC is None or MAKE is None:
        pytest.skip("gcc or make not found")
    out = tmp_path_factory.mktemp("example_bin")
    res = run([MAKE, "-s", "-j2", "-C", str(EXAMPLES), f"OUT={out}", "CC=gcc"], env=MAKE_ENV)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "warning" not in res.stderr.lower(), res.stderr
    return out


@needs_make
def test_example_makefile_flags_and_overrides():
    res = run([MAKE, "-n", "-B", "-C", str(EXAMPLES), "OUT=/nonexistent/out"], env=MAKE_ENV)
    assert res.returncode == 0, res.stderr
    cmds = [line for line in res.stdout.splitlines() if " -o /nonexistent/out/" in line]
    # every generated/*.c and runtime/c/*.c (the wildcard) compiled once per precision into
    # obj/ and obj_float/, and the two programs linked from them, each in double and float
    objects = [c for c in cmds if " -c " in f" {c} "]
    programs = [c for c in cmds if " -c " not in f" {c} "]
    assert len(programs) == 4 and len(objects) == 2 * len(sources()), cmds
    for cmd in cmds:
        for flag in STRICT + ["-O2"]:
            assert f" {flag}" in f" {cmd} ", f"{flag} missing: {cmd}"
    for src in sources():
        made = [c for c in objects if c.endswith(f"/{src.name}") or f" {src} " in f" {c} "]
        assert len(made) == 2 and sum("-DPRM_SINGLE" in c for c in made) == 1, (src, made)
    for program in ("embedded_loop", "control_loop"):
        both = [c for c in programs if f"/{program}" in c]
        assert sum("-DPRM_SINGLE" in c and f"{program}_float" in c for c in both) == 1
        for cmd in both:  # linked with libm, from the objects of its precision
            assert " -lm" in f" {cmd} "
            folder = "obj_float" if "_float" in cmd.split(" -o ")[1].split()[0] else "obj"
            assert all(f"/nonexistent/out/{folder}/{src.stem}.o" in cmd for src in sources())
    res = run([MAKE, "-n", "-B", "-C", str(EXAMPLES), "CC=my-cc", "CFLAGS=-Os -g"],
              env=MAKE_ENV)
    assert res.returncode == 0, res.stderr
    cmds = [line for line in res.stdout.splitlines() if "embedded_loop" in line and "-o" in line]
    assert cmds and all(c.startswith("my-cc ") and "-Os -g" in c and "-O2" not in c
                        and "-Werror" in c for c in cmds), cmds


@needs_gcc
@needs_make
@pytest.mark.slow  # make test only (tests/conftest.py CHECK_FILES)
def test_example_double_matches_runtime(cfg, example_bin):
    res = run([str(example_bin / "embedded_loop")], timeout=30)
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
    ticks = parse_example(res.stdout)
    assert sorted(ticks) == [0, 250, 500, 999]
    rt = runtime.Model(cfg)
    tr = cfg.trajectory
    off, amp, om = (np.array(v) for v in (tr.offset, tr.amplitude, tr.omega))
    # The example hardcodes the default trajectory; the configuration must still have it.
    np.testing.assert_array_equal(off, [0.75, 0.0, 0.0])
    np.testing.assert_array_equal(amp, [0.04, 0.12, 0.12])
    np.testing.assert_allclose(om, [np.pi / 2, np.pi / 2, np.pi / 4], rtol=1e-15)
    for tick, v in ticks.items():
        assert set(v) == {"t", "X", "q", "J0", "M", "Y"}, sorted(v)
        (t,) = v["t"]
        assert t == pytest.approx(tick * 1e-3, rel=1e-15, abs=1e-18)
        X = off + amp * np.sin(om * t)
        Xdot = amp * om * np.cos(om * t)
        Xddot = -amp * om**2 * np.sin(om * t)
        assert norm_rel(v["X"], X) <= 1e-15, (tick, v["X"], X)
        want = {
            "q": rt.inverse_kinematics(X)[0],
            "J0": rt.jacobian(X).ravel(),
            "M": rt.mass_matrix(X).ravel(),
            "Y": rt.regressor(X, Xdot, Xdot, Xddot).ravel(),
        }
        for name, w in want.items():
            assert v[name].shape == w.shape, (tick, name)
            # achieved: equal (Y 5.7e-18; the example prints 17 digits) on 2026-12-15
            assert norm_rel(v[name], w) <= 5e-16, (tick, name, v[name], w)


@needs_gcc
@needs_make
@pytest.mark.slow  # make test only (tests/conftest.py CHECK_FILES)
def test_example_float_runs_and_is_close(cfg, example_bin):
    """The float build runs to the end; its outputs at its own (float) X agree with the double
    runtime to 10 float eps (achieved 0.98 for M, 0.60 for q and J0 on 2026-12-15; the float
    error analysis is in tests/test_model.py)."""
    res = run([str(example_bin / "embedded_loop_float")], timeout=30)
    assert res.returncode == 0, res.stderr
    ticks = parse_example(res.stdout)
    assert sorted(ticks) == [0, 250, 500, 999]
    rt = runtime.Model(cfg)
    eps_f = float(np.finfo(np.float32).eps)
    for tick, v in ticks.items():
        X = v["X"]
        for name, w in (("q", rt.inverse_kinematics(X)[0]), ("J0", rt.jacobian(X).ravel()),
                        ("M", rt.mass_matrix(X).ravel())):
            assert norm_rel(v[name], w) <= 10 * eps_f, (tick, name)


# -- generated/ is up to date and deterministic --------------------------------------------

def test_generated_is_up_to_date_and_deterministic(cfg, tmp_path):
    first, second = tmp_path / "first", tmp_path / "second"
    generate(cfg, first)
    generate(cfg, second)
    written = sorted(p.name for p in first.iterdir())
    assert written == sorted(OUTPUTS) == sorted(p.name for p in second.iterdir())
    _, mismatch, errors = filecmp.cmpfiles(first, second, written, shallow=False)
    assert not mismatch and not errors, f"two regenerations differ: {mismatch + errors}"
    _, mismatch, errors = filecmp.cmpfiles(first, GENERATED, written, shallow=False)
    assert not errors, f"missing from generated/: {errors}"
    assert not mismatch, (f"generated/ is stale: {mismatch} differ from a regeneration; "
                          "run `make generate`")
    # generated/ holds only what generate() writes (caches aside).
    stale = sorted(p.name for p in GENERATED.iterdir()
                   if p.name not in written and p.name != "__pycache__")
    assert not stale, f"generated/ holds files generate() does not write: {stale}"


def test_generated_holds_only_marked_emitter_output():
    """Every file of generated/ opens with the "do not edit" banner, and none is a copy of a
    file elsewhere in the repository (hand-written C lives in runtime/c only)."""
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.split()
    elsewhere = {(ROOT / f).read_bytes() for f in tracked
                 if not f.startswith("generated/") and (ROOT / f).is_file()}
    for name in OUTPUTS:
        text = (GENERATED / name).read_text()
        assert "Do not edit" in "\n".join(text.splitlines()[:4]), f"{name}: no banner"
        assert (GENERATED / name).read_bytes() not in elsewhere, f"{name} is a copy"
