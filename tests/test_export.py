"""`prm-sync export`: the kit for a firmware project.

The kit's files; its parameter initializers against the runtime's; CMake and the Makefile
fragment on the host in double and single precision (C99, strict warnings); the headers as
C++17; main.c runs the controller and is the runtime's closed loop; symbol prefixes, with two
robots in one program. Needs gcc (and make, cmake, g++ for those tests): skipped with the
reason where they are missing, a failure under CI.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from prm_sync import Model, config
from prm_sync import export as kit_export
from prm_sync.cli import main as cli
from prm_sync.simulation import Controller, c_trajectory, controller_params

STRICT = ["-Wall", "-Wextra", "-pedantic", "-Werror"]
SINGLE_STRICT = STRICT + ["-Wdouble-promotion"]
PRECISIONS = ("double", "single")
CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")
LIBRARY = list(kit_export.LIBRARY_SOURCES)
KIT_FILES = {"prm_config.h", "prm_kernels.h", "prm_kernels.c", "prm_lanes.h", "prm_lanes.c",
             "prm_batch.h", "prm_batch.c", "prm_distribute.h", "prm_distribute.c",
             "prm.h", "prm.c", "prm_base.h", "prm_control.h", "prm_control.c", "prm_real.h",
             "prm_internal.h",
             "prm_prefix.h", "prm_params.h", "CMakeLists.txt", "prm.mk", "EMBEDDING.md",
             "main.c", "prm.hpp", "package-config.cmake", "controller_example.cpp"}


def need(*tools: str) -> None:
    """Skip (fail under CI) when a tool is missing."""
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        why = f"not installed: {', '.join(missing)} (.ci/run installs them)"
        if CI:
            pytest.fail(why)
        pytest.skip(why)


def run(cmd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)


def ok(res: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert res.returncode == 0, f"{' '.join(res.args)}\n{res.stdout}\n{res.stderr}"
    return res


ENV = {k: v for k, v in os.environ.items()
       if k not in ("CC", "CXX", "CFLAGS", "CXXFLAGS", "LDFLAGS", "LDLIBS", "MAKEFLAGS",
                    "MFLAGS", "MAKELEVEL", "AR", "CMAKE_GENERATOR")}


def parse_main(text: str) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {"ticks": []}
    for line in text.splitlines():
        w = line.split()
        if w[0] == "t":
            out["ticks"].append(float(w[1]))
        elif w[0] == "final":
            out.update({k: [float(v)] for k, v in zip(w[1::2], w[2::2])})
        else:
            out[w[0]] = [float(v) for v in w[1:]]
    return out


@pytest.fixture(scope="module")
def kit(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("kit")
    assert cli(["export", str(out)]) == 0
    return out


# -- the files ---------------------------------------------------------------------------------

def test_kit_holds_the_library_build_files_guide_and_main(kit):
    assert {p.name for p in kit.iterdir()} == KIT_FILES
    for name in ("CMakeLists.txt", "prm.mk", "EMBEDDING.md", "main.c", "prm_params.h",
                 "package-config.cmake", "controller_example.cpp"):
        text = (kit / name).read_text()
        assert not re.search(r"@[A-Z][A-Z0-9_]*@", text), f"{name}: unreplaced placeholder"
    guide = (kit / "EMBEDDING.md").read_text()
    for section in ("## One control tick", "## Units and conventions", "## Statuses",
                    "## Threading", "## Stack", "## Tuning Gamma",
                    "## Footprint on a Cortex-M4F and a Cortex-M7"):
        assert section in guide
    assert "prm_controller_step" in guide and "estimates from instruction counts" in guide
    # The built-in robot's guide: its pose, its 36 parameters and 18 base ones, its footprint.
    assert "`X = [z, alpha, beta]` in (m, rad, rad)" in guide
    assert "`theta`: 36 inertial parameters" in guide and "or all 36, or 18 for" in guide
    assert "not this robot's" not in guide
    # Its name, the pose statuses of its C (alpha_max, no workspace box: the kit's
    # prm_config.h) and robot.toml's Gamma.
    assert "dynamics of the `2RPU-2SPR` manipulator" in guide
    header = (kit / "prm_config.h").read_text()
    assert re.search(r"#define PRM_HAS_ALPHA_MAX 1\b", header)
    assert re.search(r"#define PRM_WORKSPACE_BOX 0\b", header)
    statuses = guide.split("## Statuses")[1].split("\n## ")[0]
    assert "| `PRM_ERR_SINGULAR_ALPHA` | abs(alpha) >= `limits.alpha_max` |" in statuses
    assert "PRM_ERR_WORKSPACE" not in statuses and "| `PRM_ERR_STROKE` |" in statuses
    assert "the configuration's\n   `[2, 0.02, 0.02, 0.02]` per body" in guide
    assert "this kit's: 0)" in guide  # robot.toml's sigma: the paper's law
    assert "Gamma (PRM_N_THETA = 36 entries" in (kit / "prm_params.h").read_text()
    assert "(here z (m), alpha (rad), beta (rad))" in (kit / "main.c").read_text()
    # The default prefix renames nothing.
    code = re.sub(r"/\*.*?\*/", "", (kit / "prm_prefix.h").read_text(), flags=re.S)
    assert "#define prm_" not in code


def test_templates_hold_only_placeholders():
    """No configured value in a template: every number of prm_params.h comes from the
    configuration (the templates' numbers are limited to documentation)."""
    from importlib import resources

    text = resources.files("prm_sync").joinpath("templates", "prm_params.h.in").read_text()
    code = "\n".join(ln for ln in re.sub(r"/\*.*?\*/", "", text, flags=re.S).splitlines()
                     if ln.startswith("#define"))
    assert not re.search(r"\b\d+\.\d*|\b\d+e", code), code


C_DUMP = r"""
#include <stdio.h>
#include "prm_params.h"
static void row(const char *name, const prm_real *v, int n)
{
    int i;
    printf("%s", name);
    for (i = 0; i < n; ++i) printf(" %.17g", (double)v[i]);
    printf("\n");
}
int main(void)
{
    static const prm_controller_params p = PRM_CONTROLLER_PARAMS_INIT;
    static const prm_trajectory tr = PRM_TRAJECTORY_INIT;
    static const prm_real th0[PRM_N_THETA] = PRM_THETA_HAT0_INIT;
    static const prm_real X0[3] = PRM_X0_INIT, V0[3] = PRM_XDOT0_INIT;
    static const prm_sim_settings s = PRM_SIM_SETTINGS_INIT;
    int j;
    row("P", p.P, 3); row("Q", p.Q, 3); row("K", p.K, 3); row("Lambda", p.Lambda, 3);
    row("rho", &p.rho, 1); row("delta", &p.delta, 1); row("s_min", &p.s_min, 1);
    row("Gamma", p.Gamma, PRM_N_THETA); row("dt", &p.dt, 1);
    printf("modes %d %d %d\n", p.variant, p.epsddot, p.parameters);
    row("theta_hat0", th0, PRM_N_THETA); row("X0", X0, 3); row("Xdot0", V0, 3);
    row("offset", tr.offset, 3);
    for (j = 0; j < 3; ++j) {
        printf("n_terms %d\n", tr.n_terms[j]);
        row("s", tr.s[j], PRM_TRAJ_MAX_TERMS); row("c", tr.c[j], PRM_TRAJ_MAX_TERMS);
        row("w", tr.w[j], PRM_TRAJ_MAX_TERMS);
    }
    printf("settings %ld %.17g %llu %.17g %ld\n", s.n_steps, (double)s.noise, s.seed,
           (double)s.force_max[PRM_N_Q - 1], s.log_every);
    return 0;
}
"""


def dump_params(directory: Path, tmp: Path) -> dict[str, list]:
    src = tmp / "dump.c"
    src.write_text(C_DUMP)
    exe = tmp / "dump"
    ok(run(["gcc", "-std=c99", *STRICT, f"-I{directory}", "-o", exe, src]))
    out: dict[str, list] = {}
    for line in ok(run([exe])).stdout.splitlines():
        w = line.split()
        out.setdefault(w[0], []).append([float(v) for v in w[1:]])
    return out


@pytest.mark.parametrize("parameters", ["standard", "base"])
def test_params_initializers_equal_the_runtime(tmp_path, parameters):
    """PRM_CONTROLLER_PARAMS_INIT & co. are what the runtime sets up for the same
    configuration (prm_sync.simulation.controller_params, Controller, simulate)."""
    need("gcc")
    data = config.load_dict()
    data["controller"]["parameters"] = parameters
    data["controller"]["variant"] = "high_frequency"
    cfg = config.from_dict(data, "base.toml")
    kit_export.export(tmp_path / "kit", cfg=cfg)
    got = dump_params(tmp_path / "kit", tmp_path)
    model = Model(cfg)
    p = controller_params(model)
    ffi = model.ffi
    for name in ("P", "Q", "K", "Lambda", "Gamma"):
        assert got[name][0] == list(ffi.unpack(getattr(p, name), len(got[name][0]))), name
    for name in ("rho", "delta", "s_min", "dt"):
        assert got[name][0] == [getattr(p, name)], name
    assert got["modes"][0] == [p.variant, p.epsddot, p.parameters]
    assert got["theta_hat0"][0] == Controller(model).theta_hat.tolist()
    traj = c_trajectory(model, cfg.trajectory)
    assert got["offset"][0] == list(traj.offset)
    for j in range(3):
        assert got["n_terms"][j] == [traj.n_terms[j]]
        for key in ("s", "c", "w"):
            assert got[key][j] == list(getattr(traj, key)[j]), (key, j)
    Xd0 = ffi.new("double[3]")
    model.lib.prm_trajectory_eval(traj, 0.0, Xd0, ffi.new("double[3]"), ffi.new("double[3]"))
    assert got["X0"][0] == (np.array(list(Xd0)) + cfg.simulation.initial_offset).tolist()
    assert got["Xdot0"][0] == [0.0, 0.0, 0.0]
    sim = cfg.simulation
    assert got["settings"][0] == [round(sim.duration / sim.period), sim.noise, sim.seed,
                                  cfg.limits.force_max, 10]


def test_export_refuses_a_configuration_of_another_geometry(tmp_path):
    data = config.load_dict()
    data["geometry"]["r_a"] = 0.21
    cfg = config.from_dict(data, "other.toml")
    with pytest.raises(kit_export.ExportError, match="geometry"):
        kit_export.export(tmp_path, cfg=cfg)


@pytest.mark.parametrize("name, want", [("left", "left_"), ("left_", "left_"),
                                        ("R2d2_arm", "R2d2_arm_"), ("prm", "prm_")])
def test_prefix_is_normalized(name, want):
    assert kit_export.normalize_prefix(name) == want


@pytest.mark.parametrize("name", ["", "_left", "left__arm", "2left", "le-ft", "left arm"])
def test_bad_prefix_is_a_command_error(tmp_path, capsys, name):
    assert cli(["export", str(tmp_path / "k"), "--prefix", name]) == 2
    assert "--prefix" in capsys.readouterr().err
    assert not (tmp_path / "k").exists()


# -- host builds -------------------------------------------------------------------------------

def cmake_build(kit: Path, build: Path, prec: str) -> subprocess.CompletedProcess:
    flags = " ".join(SINGLE_STRICT if prec == "single" else STRICT)
    res = run(["cmake", "-S", kit, "-B", build, f"-DCMAKE_C_FLAGS={flags}",
               f"-DPRM_SINGLE={'ON' if prec == 'single' else 'OFF'}"], env=ENV)
    if res.returncode:
        return res
    return run(["cmake", "--build", build, "-j2"], env=ENV)


USER_MAKEFILE = """\
PRM_SINGLE := {single}
PRM_BUILD := {build}/lib
PRM_CFLAGS := -O0 {warnings}
include {kit}/prm.mk
{build}/main.o: $(PRM_MAIN) $(PRM_HEADERS)
\t$(CC) -std=c99 {warnings} $(PRM_CPPFLAGS) -c $< -o $@
{build}/app: {build}/main.o $(PRM_LIB)
\t$(CC) -o $@ $^ $(PRM_LDLIBS)
"""


def make_build(kit: Path, build: Path, prec: str) -> subprocess.CompletedProcess:
    build.mkdir(parents=True, exist_ok=True)
    warnings = " ".join(SINGLE_STRICT if prec == "single" else STRICT)
    (build / "Makefile").write_text(USER_MAKEFILE.format(
        single=int(prec == "single"), build=build, warnings=warnings, kit=kit))
    return run(["make", "-s", "-j2", "-C", build, f"{build}/app", "CC=gcc", "AR=ar"], env=ENV)


@pytest.fixture(scope="module")
def host_builds(kit, tmp_path_factory) -> dict[tuple[str, str], Path]:
    """main.c built with CMake and with the Makefile fragment, in both precisions, in
    parallel: {(tool, precision): program}."""
    need("gcc", "make", "cmake")
    tmp = tmp_path_factory.mktemp("host")
    jobs = {}
    with ThreadPoolExecutor(2) as pool:
        for prec in PRECISIONS:
            jobs[("cmake", prec)] = pool.submit(cmake_build, kit, tmp / f"cmake_{prec}", prec)
            jobs[("make", prec)] = pool.submit(make_build, kit, tmp / f"make_{prec}", prec)
        results = {k: j.result() for k, j in jobs.items()}
    for key, res in results.items():
        ok(res)
        assert "warning" not in (res.stdout + res.stderr).lower(), (key, res.stderr)
    return {("cmake", p): tmp / f"cmake_{p}" / "prm_main" for p in PRECISIONS} | {
        ("make", p): tmp / f"make_{p}" / "app" for p in PRECISIONS}


@pytest.mark.parametrize("tool", ["cmake", "make"])
@pytest.mark.parametrize("prec", PRECISIONS)
def test_kit_builds_and_main_runs_the_controller(host_builds, tool, prec):
    res = ok(run([host_builds[(tool, prec)]], timeout=60))
    out = parse_main(res.stdout)
    assert out["status"] == [0.0] and out["step"] == [10000.0] and out["t"][0] == 1.0
    assert out["ticks"] == pytest.approx([k / 10 for k in range(10)])
    assert len(out["X"]) == 3 and len(out["theta_hat"]) == 36
    assert all(np.isfinite(out["theta_hat"]))


def test_cmake_and_make_builds_agree(host_builds):
    for prec in PRECISIONS:
        a = ok(run([host_builds[("cmake", prec)]])).stdout
        b = ok(run([host_builds[("make", prec)]])).stdout
        assert a == b, prec


def test_cmake_single_precision_option_reaches_the_library(host_builds):
    """PRM_SINGLE is a PUBLIC definition of the target: main.c prints 9 digits in float."""
    single = parse_main(ok(run([host_builds[("cmake", "single")]])).stdout)
    double = parse_main(ok(run([host_builds[("cmake", "double")]])).stdout)
    assert single["X"] != double["X"]
    lines = ok(run([host_builds[("cmake", "single")]])).stdout.splitlines()
    assert max(len(v) for v in lines[-3].split()[1:]) <= 16  # "%.9g"


def runtime_closed_loop(model: Model, seconds: float):
    """prm_simulate of the runtime for the configured scenario, no log: final status,
    X, Xdot and theta_hat."""
    cfg = model.config
    ffi, lib = model.ffi, model.lib
    ctl = Controller(model)
    traj = c_trajectory(model, cfg.trajectory)
    settings = ffi.new("prm_sim_settings *")
    settings.n_steps = round(seconds / cfg.simulation.period)
    settings.noise, settings.seed = cfg.simulation.noise, cfg.simulation.seed
    settings.force_max, settings.log_every = list(cfg.limits.force_limits), 1
    X0 = np.array(kit_export.scenario_start(cfg))
    Xdot0 = np.zeros(3)
    result = ffi.new("prm_sim_result *")
    status = lib.prm_simulate(model.c_model, ctl.params, ctl.state, traj, settings,
                              ffi.from_buffer("double[]", X0), ffi.from_buffer("double[]", Xdot0),
                              ffi.NULL, result)
    return (status, np.array(list(result.X)), np.array(list(result.Xdot)), ctl.theta_hat)


def test_main_is_the_runtimes_closed_loop(host_builds, cfg):
    """main.c's tick loop (trajectory, prm_controller_step, the robot stand-in) ends 1 s of
    the paper scenario where the runtime's prm_simulate does."""
    out = parse_main(ok(run([host_builds[("cmake", "double")]])).stdout)
    status, X, Xdot, theta_hat = runtime_closed_loop(Model(cfg), 1.0)
    assert status == 0
    np.testing.assert_allclose(out["X"], X, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["Xdot"], Xdot, rtol=0, atol=1e-10)
    np.testing.assert_allclose(out["theta_hat"], theta_hat, rtol=1e-10, atol=1e-14)


# -- C++ ---------------------------------------------------------------------------------------

CXX_PROGRAM = r"""
#include "prm_batch.h"
#include "prm_control.h"
#include "prm_kernels.h"
#include "prm_params.h"
#include <cstdio>

int main()
{
    static const prm_controller_params params = PRM_CONTROLLER_PARAMS_INIT;
    static const prm_trajectory traj = PRM_TRAJECTORY_INIT;
    static const prm_real theta_hat0[PRM_N_THETA] = PRM_THETA_HAT0_INIT;
    const prm_model model = prm_model_default();
    prm_controller_state state;
    prm_real X[3] = PRM_X0_INIT, Xdot[3] = PRM_XDOT0_INIT, Xd[3], Vd[3], Ad[3], tau[4];
    prm_status status = prm_controller_init(&params, theta_hat0, &state);
    if (status == PRM_OK) status = prm_trajectory_eval(&traj, 0, Xd, Vd, Ad);
    if (status == PRM_OK)
        status = prm_controller_step(&model, &params, &state, X, Xdot, Xd, Vd, Ad, tau, nullptr);
    std::printf("%d %s %g\n", static_cast<int>(status), prm_status_string(status),
                static_cast<double>(tau[0]));
    return static_cast<int>(status);
}
"""


@pytest.mark.parametrize("prec", PRECISIONS)
def test_headers_compile_as_cxx17_and_link_the_c_library(host_builds, kit, tmp_path, prec):
    need("g++")
    defs = ["-DPRM_SINGLE"] if prec == "single" else []
    for header in sorted(p.name for p in kit.glob("*.h")):
        src = tmp_path / f"{header}.cpp"
        src.write_text(f'#include "{header}"\n')
        ok(run(["g++", "-std=c++17", *STRICT, *defs, f"-I{kit}", "-c", src, "-o",
                tmp_path / f"{header}.o"]))
    src = tmp_path / "program.cpp"
    src.write_text(CXX_PROGRAM)
    lib = host_builds[("cmake", prec)].parent / "libprm.a"
    exe = tmp_path / "program"
    ok(run(["g++", "-std=c++17", *STRICT, *defs, f"-I{kit}", "-o", exe, src, lib, "-lm"]))
    assert ok(run([exe])).stdout.startswith("0 ")


# -- prefixes: two robots in one program ---------------------------------------------------------

ROBOT_WRAPPER = r"""
#include <stddef.h>

#include "prm_control.h"
#include "prm_kernels.h"
#include "prm_params.h"

/* 0.1 s of this robot's scenario without disturbance: final z; status in *status. */
double {name}_run(int *status)
{{
    static const prm_controller_params params = PRM_CONTROLLER_PARAMS_INIT;
    static const prm_trajectory traj = PRM_TRAJECTORY_INIT;
    static const prm_real theta_hat0[PRM_N_THETA] = PRM_THETA_HAT0_INIT;
    const prm_model model = prm_model_default();
    prm_controller_state state;
    prm_sim_settings settings = PRM_SIM_SETTINGS_INIT;
    prm_sim_result result;
    const prm_real X0[3] = PRM_X0_INIT, Xdot0[3] = PRM_XDOT0_INIT;
    settings.n_steps = 1000;
    *status = prm_controller_init(&params, theta_hat0, &state);
    if (*status == PRM_OK)
        *status = prm_simulate(&model, &params, &state, &traj, &settings, X0, Xdot0, NULL,
                               &result);
    return (double)result.X[0];
}}

double {name}_r_a(void) {{ return PRM_R_A; }}
const char *{name}_prefix(void) {{ return PRM_PREFIX; }}
/* The renamed names are callable too. */
const char *{name}_ok_text(void) {{ return {name}_status_string(PRM_OK); }}
"""

TWO_ROBOTS_MAIN = r"""
#include <stdio.h>
double left_run(int *status);
double right_run(int *status);
double left_r_a(void);
double right_r_a(void);
const char *left_prefix(void);
const char *right_prefix(void);
const char *left_ok_text(void);
const char *right_ok_text(void);
int main(void)
{
    int sl = -1, sr = -1;
    double zl = left_run(&sl), zr = right_run(&sr);
    printf("left %s %d %.17g %.17g\nright %s %d %.17g %.17g\n", left_prefix(), sl, zl,
           left_r_a(), right_prefix(), sr, zr, right_r_a());
    printf("ok %s | %s\n", left_ok_text(), right_ok_text());
    return sl != 0 || sr != 0;
}
"""

TWO_ROBOTS_MAKEFILE = """\
LEFT_BUILD := {build}/left
LEFT_CFLAGS := -O0 {warnings}
RIGHT_BUILD := {build}/right
RIGHT_CFLAGS := -O0 {warnings}
include {left}/prm.mk
include {right}/prm.mk
{build}/left_run.o: {build}/left_run.c $(LEFT_HEADERS)
\t$(CC) -std=c99 {warnings} $(LEFT_CPPFLAGS) -c $< -o $@
{build}/right_run.o: {build}/right_run.c $(RIGHT_HEADERS)
\t$(CC) -std=c99 {warnings} $(RIGHT_CPPFLAGS) -c $< -o $@
{build}/both: {build}/main.c {build}/left_run.o {build}/right_run.o $(LEFT_LIB) $(RIGHT_LIB)
\t$(CC) -std=c99 {warnings} -o $@ $^ -lm
"""


TWO_ROBOTS_CMAKE = """\
cmake_minimum_required(VERSION 3.13)
project(two_robots C)
add_subdirectory({left} left)
add_subdirectory({right} right)
add_library(left_robot STATIC left_run.c)
target_link_libraries(left_robot PRIVATE left)
add_library(right_robot STATIC right_run.c)
target_link_libraries(right_robot PRIVATE right)
add_executable(both main.c)
target_link_libraries(both PRIVATE left_robot right_robot)
"""


@pytest.fixture(scope="module")
def two_robots(tmp_path_factory) -> Path:
    """The built-in robot as left_ and a robot of another geometry (generated) as right_,
    built with their Makefile fragments into one program."""
    need("gcc", "make", "nm")
    pytest.importorskip("casadi")
    tmp = tmp_path_factory.mktemp("two_robots")
    other = tmp / "other.toml"
    other.write_text(config.DEFAULT_CONFIG.read_text().replace(
        "r_a = 0.2 ", "r_a = 0.18"))
    assert config.load(other).geometry.r_a == 0.18
    assert cli(["export", str(tmp / "left"), "--prefix", "left"]) == 0
    assert cli(["export", str(tmp / "right"), "--prefix", "right_", "--config", str(other)]) == 0
    build = tmp / "build"
    build.mkdir()
    for name in ("left", "right"):
        (build / f"{name}_run.c").write_text(ROBOT_WRAPPER.format(name=name))
    (build / "main.c").write_text(TWO_ROBOTS_MAIN)
    (build / "Makefile").write_text(TWO_ROBOTS_MAKEFILE.format(
        build=build, warnings=" ".join(STRICT), left=tmp / "left", right=tmp / "right"))
    ok(run(["make", "-s", "-j2", "-C", build, f"{build}/both", "CC=gcc", "AR=ar"], env=ENV))
    if shutil.which("cmake") is not None or CI:
        # The same with CMake: a wrapper target per robot (EMBEDDING.md), right in float.
        project = tmp / "cmake"
        project.mkdir()
        for name in ("left", "right"):
            shutil.copy(build / f"{name}_run.c", project)
        shutil.copy(build / "main.c", project)
        (project / "CMakeLists.txt").write_text(TWO_ROBOTS_CMAKE.format(left=tmp / "left",
                                                                        right=tmp / "right"))
        ok(run(["cmake", "-S", project, "-B", project / "b", "-DRIGHT_SINGLE=ON",
                f"-DCMAKE_C_FLAGS={' '.join(STRICT)}"], env=ENV))
        ok(run(["cmake", "--build", project / "b", "-j2"], env=ENV))
    return tmp


def test_two_robots_with_different_prefixes_link_and_run(two_robots):
    res = ok(run([two_robots / "build" / "both"], timeout=60))
    left, right, texts = (line.split() for line in res.stdout.splitlines())
    assert texts[0] == "ok" and len(texts) > 2
    assert left[:3] == ["left", "left_", "0"] and right[:3] == ["right", "right_", "0"]
    assert float(left[4]) == 0.2 and float(right[4]) == 0.18  # each its own geometry
    assert abs(float(left[3]) - 0.755) < 0.01 and abs(float(right[3]) - 0.755) < 0.01
    assert float(left[3]) != float(right[3])


def test_two_robots_link_with_cmake_in_different_precisions(two_robots):
    """add_subdirectory of both kits: distinct targets and options; left in double, right
    in float, each behind a wrapper target of its own."""
    need("cmake")
    make = ok(run([two_robots / "build" / "both"])).stdout.splitlines()
    cmake = ok(run([two_robots / "cmake" / "b" / "both"], timeout=60)).stdout.splitlines()
    assert cmake[0] == make[0]  # left: the same double build
    right_make, right_cmake = make[1].split(), cmake[1].split()
    assert right_cmake[:3] == ["right", "right_", "0"]
    assert float(right_cmake[3]) == pytest.approx(float(right_make[3]), abs=1e-5)  # float
    assert right_cmake[3] != right_make[3]


def test_prefixed_libraries_define_only_prefixed_symbols(two_robots):
    for name in ("left", "right"):
        lib = two_robots / "build" / name / f"lib{name}.a"
        res = ok(run(["nm", "--defined-only", "--extern-only", lib]))
        symbols = {ln.split()[-1] for ln in res.stdout.splitlines() if len(ln.split()) == 3}
        assert symbols, lib
        assert all(s.startswith(f"{name}_") for s in symbols), sorted(
            s for s in symbols if not s.startswith(f"{name}_"))
        assert {f"{name}_controller_step", f"{name}_k_regressor", f"{name}_simulate",
                f"{name}_generation_id"} <= symbols
    header = (two_robots / "left" / "prm_prefix.h").read_text()
    assert "#define prm_controller_step" in header and "#define prm_model " in header
