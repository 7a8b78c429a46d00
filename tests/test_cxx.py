"""C and C++ users: prm_status returns, the kit as a CMake package, prm.hpp and the C++ example.

- Every status-returning function of the C headers returns ``prm_status``.
- The kit configures, builds (strict warnings) and installs into a temporary prefix; a
  consumer project (C and C++) finds it with ``find_package(prm <version> REQUIRED)``, links
  ``prm::prm`` and runs, with the kit's folder deleted (only the install is seen); another
  minor version is refused.
- prm.hpp (g++ -std=c++17 -Wall -Wextra -pedantic -Werror): its results equal the Python
  binding's; a NaN state gives PRM_ERR_NONFINITE as a std::error_code and as prm::error,
  and leaves the controller's state unchanged; bad parameters give PRM_ERR_DOMAIN; the step
  path allocates nothing (operator new counted); it builds with -fno-exceptions, in single
  precision (also -Wdouble-promotion) and under a prefix's namespace; EMBEDDING.md's C++
  snippet compiles and runs.
- controller_example.cpp (the ros2_control shape) ends 0.2 s of the scenario where the
  runtime's prm_simulate does; a NaN sensor reading stops it with PRM_ERR_NONFINITE.

Needs gcc, g++ and cmake: skipped with the reason where they are missing, a failure under CI
(.ci/run installs them).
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

from prm_sync import Model
from prm_sync import export as kit_export
from prm_sync.build_ffi import C_DIR
from prm_sync.cli import main as cli
from prm_sync.simulation import Controller, c_trajectory

STRICT = ["-Wall", "-Wextra", "-pedantic", "-Werror"]
CXX = ["g++", "-std=c++17", *STRICT]
CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")
ENV = {k: v for k, v in os.environ.items()
       if k not in ("CC", "CXX", "CFLAGS", "CXXFLAGS", "LDFLAGS", "LDLIBS", "MAKEFLAGS",
                    "MFLAGS", "MAKELEVEL", "AR", "CMAKE_GENERATOR", "CMAKE_PREFIX_PATH")}
#: Public C functions that return something other than a status.
NOT_STATUS = {"prm_model_default", "prm_status_string", "prm_random_uniform",
              "prm_generation_id"}


def need(*tools: str) -> None:
    """Skip (fail under CI) when a tool is missing."""
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        why = f"not installed: {', '.join(missing)} (.ci/run installs them)"
        if CI:
            pytest.fail(why)
        pytest.skip(why)


def run(cmd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=ENV,
                          timeout=300, **kw)


def ok(res: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert res.returncode == 0, f"{' '.join(res.args)}\n{res.stdout}\n{res.stderr}"
    assert "warning" not in (res.stdout + res.stderr).lower(), res.stderr
    return res


def lines(text: str) -> dict[str, list[str]]:
    """Output lines "key v1 v2 ..." as {key: [v1, v2, ...]}."""
    return {w[0]: w[1:] for w in (ln.split() for ln in text.splitlines()) if w}


# -- the C API's return type -----------------------------------------------------------------

def test_every_status_returning_function_returns_prm_status():
    declared = {}
    for header in ("prm.h", "prm_base.h", "prm_batch.h", "prm_control.h"):
        code = re.sub(r"/\*.*?\*/", "", (C_DIR / header).read_text(), flags=re.S)
        code = re.sub(r"#ifdef __cplusplus.*?#endif", "", code, flags=re.S)
        for ret, name in re.findall(r"^([A-Za-z_][\w \*]*?)\s*\b(prm_\w+)\s*\(", code, re.M):
            declared[name] = ret.strip()
    assert len(declared) > 30
    wrong = {n: r for n, r in declared.items() if n not in NOT_STATUS and r != "prm_status"}
    assert wrong == {}
    assert declared["prm_status_string"] == "const char *"


# -- the kit, installed -----------------------------------------------------------------------

@pytest.fixture(scope="module")
def kit(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("kit")
    assert cli(["export", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def installed(kit, tmp_path_factory) -> Path:
    """The kit configured, built (strict warnings) and installed into a prefix; the kit's
    sources and build folder are then deleted, so that only the install remains."""
    need("gcc", "cmake")
    tmp = tmp_path_factory.mktemp("install")
    src, build, prefix = tmp / "kit", tmp / "build", tmp / "prefix"
    shutil.copytree(kit, src)
    ok(run(["cmake", "-S", src, "-B", build, f"-DCMAKE_C_FLAGS={' '.join(STRICT)}",
            "-DPRM_MAIN=OFF"]))
    ok(run(["cmake", "--build", build, "-j2"]))
    ok(run(["cmake", "--install", build, "--prefix", prefix]))
    shutil.rmtree(src)
    shutil.rmtree(build)
    return prefix


def test_install_holds_the_library_headers_and_package(installed, kit):
    include = installed / "include" / "prm"
    headers = {p.name for p in kit.glob("*.h")} | {"prm.hpp"}
    assert {p.name for p in include.iterdir()} == headers
    assert len(list(installed.glob("lib*/libprm.a"))) == 1
    [package] = installed.glob("lib*/cmake/prm")
    assert {"prmConfig.cmake", "prmConfigVersion.cmake", "prmTargets.cmake"} <= {
        p.name for p in package.iterdir()}


TICK_C = r"""
#include <stdio.h>

#include "prm_control.h"
#include "prm_params.h"

int main(void)
{
    static const prm_controller_params params = PRM_CONTROLLER_PARAMS_INIT;
    static const prm_trajectory traj = PRM_TRAJECTORY_INIT;
    static const prm_real theta_hat0[PRM_N_THETA] = PRM_THETA_HAT0_INIT;
    const prm_model model = prm_model_default();
    const prm_real X[PRM_N_X] = PRM_X0_INIT, Xdot[PRM_N_X] = PRM_XDOT0_INIT;
    prm_real Xd[PRM_N_X], Vd[PRM_N_X], Ad[PRM_N_X], tau[PRM_N_Q];
    prm_controller_state state;
    prm_status status = prm_controller_init(&params, theta_hat0, &state);
    if (status == PRM_OK) status = prm_trajectory_eval(&traj, 0, Xd, Vd, Ad);
    if (status == PRM_OK)
        status = prm_controller_step(&model, &params, &state, X, Xdot, Xd, Vd, Ad, tau, NULL);
    printf("status %d %s\n", (int)status, prm_status_string(status));
    printf("tau %.17g\n", (double)tau[0]);
    return status != PRM_OK;
}
"""

CONSUMER = """\
cmake_minimum_required(VERSION 3.13)
project(consumer LANGUAGES C CXX)
find_package(prm {version} REQUIRED)
if(prm_SINGLE)
  message(FATAL_ERROR "prm_SINGLE: the installed kit is double precision")
endif()
add_executable(tick tick.c)
set_target_properties(tick PROPERTIES C_STANDARD 99 C_EXTENSIONS OFF)
target_link_libraries(tick PRIVATE prm::prm)
add_executable(controller controller_example.cpp)
set_target_properties(controller PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON
                      CXX_EXTENSIONS OFF)
target_link_libraries(controller PRIVATE prm::prm)
"""


def consumer(tmp: Path, kit: Path, version: str) -> Path:
    tmp.mkdir()
    (tmp / "CMakeLists.txt").write_text(CONSUMER.format(version=version))
    (tmp / "tick.c").write_text(TICK_C)
    shutil.copy(kit / "controller_example.cpp", tmp)
    return tmp


def test_find_package_links_an_installed_kit(installed, kit, tmp_path, cfg):
    need("gcc", "g++", "cmake")
    src = consumer(tmp_path / "consumer", kit, kit_export.kit_version())
    build = tmp_path / "build"
    flags = " ".join(STRICT)
    ok(run(["cmake", "-S", src, "-B", build, f"-DCMAKE_PREFIX_PATH={installed}",
            f"-DCMAKE_C_FLAGS={flags}", f"-DCMAKE_CXX_FLAGS={flags}"]))
    ok(run(["cmake", "--build", build, "-j2"]))
    tick = lines(ok(run([build / "tick"])).stdout)
    assert tick["status"] == ["0", "ok"]
    # The first tick's force, as the runtime's controller computes it.
    model = Model(cfg)
    ctl = Controller(model)
    X0 = np.array(kit_export.scenario_start(cfg))
    Xd, Vd, Ad = desired(model, 0.0)
    tau = ctl.step(X0, np.zeros(3), Xd, Vd, Ad)
    assert float(tick["tau"][0]) == pytest.approx(float(np.asarray(tau).ravel()[0]),
                                                  rel=1e-12, abs=1e-12)
    out = lines(ok(run([build / "controller", "0.05"])).stdout)
    assert out["final"][:2] == ["step", "500"]


def test_find_package_refuses_another_minor_version(installed, kit, tmp_path):
    need("gcc", "g++", "cmake")
    major = kit_export.kit_version().split(".")[0]
    src = consumer(tmp_path / "consumer", kit, f"{major}.999")
    res = run(["cmake", "-S", src, "-B", tmp_path / "build",
               f"-DCMAKE_PREFIX_PATH={installed}"])
    assert res.returncode != 0
    assert "prmConfigVersion.cmake" in res.stderr or "version" in res.stderr.lower()


# -- prm.hpp ----------------------------------------------------------------------------------

def desired(model: Model, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """X_d, Xdot_d, Xddot_d of the configured trajectory at t (prm_trajectory_eval)."""
    ffi, lib = model.ffi, model.lib
    traj = c_trajectory(model, model.config.trajectory)
    out = [np.zeros(3) for _ in range(3)]
    bufs = [ffi.from_buffer("double[]", a) for a in out]
    assert lib.prm_trajectory_eval(traj, t, *bufs) == 0
    return out[0], out[1], out[2]


WRAPPER = r"""
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <string>

#include "prm.hpp"
#include "prm_params.h"

static long allocations = 0;
void *operator new(std::size_t n)
{
    ++allocations;
    if (void *p = std::malloc(n ? n : 1)) return p;
    throw std::bad_alloc();
}
void operator delete(void *p) noexcept { std::free(p); }
void operator delete(void *p, std::size_t) noexcept { std::free(p); }

static void row(const char *name, const prm_real *v, std::size_t n)
{
    std::printf("%s", name);
    for (std::size_t i = 0; i < n; ++i) std::printf(" %.17g", static_cast<double>(v[i]));
    std::printf("\n");
}

int main()
{
    const prm::Model model;
    const prm::Trajectory traj{prm_trajectory PRM_TRAJECTORY_INIT};
    const prm_controller_params params = PRM_CONTROLLER_PARAMS_INIT;
    const prm::Theta theta_hat0 = PRM_THETA_HAT0_INIT;
    const prm::Pose X = {0.8, 0.1, 0.2}, Xdot = {0.01, -0.02, 0.03};

    // Results of both overloads, for the Python binding to check.
    const prm::Joints q = model.inverse_kinematics(X);
    prm::TaskMatrix M;
    if (model.mass_matrix(X, M)) return 2;
    row("q", q.data(), q.size());
    row("M", M.data(), M.size());
    const prm::Pose Xddot = model.forward_dynamics(X, Xdot, prm::Pose{1.0, 2.0, 3.0});
    row("Xddot", Xddot.data(), Xddot.size());
    const prm::PlantState next = model.plant_step(X, Xdot, q, prm::Pose{}, 1e-3);
    row("next", next.X.data(), next.X.size());

    // A NaN state: a status, and no change to the controller.
    prm::Controller ctl(params, theta_hat0);
    prm::Motion d = traj.at(0);
    prm::Joints tau;
    prm::Pose bad = X;
    bad[1] = NAN;
    if (ctl.step(model, X, Xdot, d, tau)) return 3;
    const prm::Theta before = ctl.theta_hat();
    const std::error_code ec = ctl.step(model, bad, Xdot, d, tau);
    std::printf("nan_value %d\n", ec.value());
    std::printf("nan_category %s\n", ec.category().name());
    std::printf("nan_message_is_status_string %d\n",
                ec.message() == prm_status_string(PRM_ERR_NONFINITE));
    std::printf("nan_is_nonfinite %d %d\n", ec == PRM_ERR_NONFINITE, ec == PRM_ERR_DOMAIN);
    std::printf("nan_is_invalid_argument %d\n", ec == std::errc::invalid_argument);
    std::printf("nan_state_unchanged %d\n", ctl.theta_hat() == before);
    try {
        (void)ctl.step(model, bad, Xdot, d);
        std::printf("nan_throws 0\n");
    } catch (const prm::error &e) {
        std::printf("nan_throws 1 %d %d\n", static_cast<int>(e.status()),
                    e.code() == std::error_code(PRM_ERR_NONFINITE));
        std::printf("nan_what %s\n", e.what());
        std::printf("nan_what_has_status_string %d\n",
                    std::strstr(e.what(), e.status_string()) != nullptr);
    }
    try {
        (void)model.inverse_kinematics(bad);
    } catch (const std::system_error &e) {  // prm::error is one
        std::printf("ik_system_error %d %s\n", e.code().value(), e.code().category().name());
    }
    std::printf("ok_is_false %d\n", static_cast<bool>(std::error_code(PRM_OK)));

    // Unusable parameters: the constructor throws, or reports and refuses to step.
    prm_controller_params wrong = params;
    wrong.dt = -1;
    try {
        prm::Controller c(wrong, theta_hat0);
        std::printf("domain_throws 0\n");
    } catch (const prm::error &e) {
        std::printf("domain_throws 1 %d\n", static_cast<int>(e.status()));
    }
    std::error_code init;
    prm::Controller unusable(wrong, theta_hat0, init);
    std::printf("domain_code %d %d\n", init.value(), unusable.step(model, X, Xdot, d, tau).value());

    // The step path allocates nothing, in either overload; the counter does count.
    const long start = allocations;
    prm::Motion m;
    for (int k = 0; k < 1000; ++k) {
        const prm_real t = static_cast<prm_real>(k) * params.dt;
        if (traj.at(t, m) || ctl.step(model, X, Xdot, m, tau)) return 4;
        tau = ctl.step(model, X, Xdot, traj.at(t));
    }
    std::printf("step_allocations %ld\n", allocations - start);
    const std::string text(100, 'x');
    std::printf("counter_counts %d\n", allocations > start);
    return text.empty();
}
"""


NO_EXCEPTIONS = r"""
#include <cmath>
#include <cstdio>

#include "prm.hpp"
#include "prm_params.h"

int main()
{
    const prm::Model model;
    std::error_code ec;
    prm::Controller ctl(prm_controller_params PRM_CONTROLLER_PARAMS_INIT,
                        prm::Theta PRM_THETA_HAT0_INIT, ec);
    prm::Motion d;
    prm::Joints tau;
    prm::Pose X = PRM_X0_INIT;
    if (ec || prm::Trajectory(prm_trajectory PRM_TRAJECTORY_INIT).at(0, d)) return 2;
    const int good = ctl.step(model, X, prm::Pose{}, d, tau).value();
    X[0] = INFINITY;
    std::printf("%d %d\n", good, ctl.step(model, X, prm::Pose{}, d, tau).value());
    return 0;
}
"""


PREFIXED = r"""
#include <type_traits>

#include "prm.hpp"

static_assert(std::is_same_v<left::Pose, std::array<prm_real, PRM_N_X>>);
static_assert(std::is_base_of_v<std::system_error, left::error>);
static_assert(std::is_error_code_enum<left_status>::value);  // prm_status, renamed
int tick(const left::Model &model, left::Controller &ctl, const left::Motion &d)
{
    left::Joints tau;
    return ctl.step(model, left::Pose{}, left::Pose{}, d, tau).value();
}
"""


def snippet_source(kit: Path) -> str:
    """EMBEDDING.md's C++ snippet in a function, with the X, Xdot, t and safe_stop it uses."""
    guide = (kit / "EMBEDDING.md").read_text()
    [snippet] = re.findall(r"```cpp\n(.*?)```", guide, re.S)
    includes = [ln for ln in snippet.splitlines() if ln.startswith("#include")]
    body = [ln for ln in snippet.splitlines() if not ln.startswith("#include")]
    return "\n".join(includes + [
        "#include <cstdio>", "#include <string>",
        "static void safe_stop(const std::string &why) { std::printf(\"stop %s\\n\", "
        "why.c_str()); }",
        "static int snippet(const prm::Pose &X, const prm::Pose &Xdot, prm_real t)", "{",
        *body, "    return ec.value();", "}",
        "int main() { return snippet(prm::Pose PRM_X0_INIT, prm::Pose{}, 0); }"])


@pytest.fixture(scope="module")
def library(installed) -> Path:
    """The installed kit's static library (built with strict warnings)."""
    [lib] = installed.glob("lib*/libprm.a")
    return lib


@pytest.fixture(scope="module")
def built(kit, library, tmp_path_factory) -> dict[str, tuple[subprocess.CompletedProcess, Path]]:
    """Every C++ program of the tests (g++ -std=c++17 -Wall -Wextra -pedantic -Werror), two
    compiled at a time: name -> (the compiler's run, the program; the kit for "left")."""
    need("g++")
    tmp = tmp_path_factory.mktemp("cxx")
    left = tmp / "left"
    assert cli(["export", str(left), "--prefix", "left_"]) == 0
    single = ["-DPRM_SINGLE", "-Wdouble-promotion", "-Wconversion", "-Wshadow"]
    jobs = {  # name: source, the kit, flags, linked (else compiled only)
        "wrapper": (WRAPPER, kit, [], True),
        "no_exceptions": (NO_EXCEPTIONS, kit, ["-fno-exceptions"], True),
        "snippet": (snippet_source(kit), kit, [], True),
        "controller_example": ((kit / "controller_example.cpp").read_text(), kit, [], True),
        "single_hpp": ('#include "prm.hpp"\n', kit, single, False),
        "single_example": ('#include "controller_example.cpp"\n', kit, single, False),
        "prefixed": (PREFIXED, left, [], False),
    }

    def build(name: str) -> tuple[subprocess.CompletedProcess, Path]:
        source, folder, flags, linked = jobs[name]
        src, exe = tmp / f"{name}.cpp", tmp / name
        src.write_text(source)
        if linked:
            return run([*CXX, *flags, f"-I{folder}", "-o", exe, src, library, "-lm"]), exe
        return run([*CXX, *flags, f"-I{folder}", "-fsyntax-only", src]), src

    with ThreadPoolExecutor(2) as pool:
        out = dict(zip(jobs, pool.map(build, jobs)))
    return out | {"left": (subprocess.CompletedProcess([], 0), left)}


def program(built: dict[str, tuple[subprocess.CompletedProcess, Path]], name: str) -> Path:
    """A program of `built`, once its compilation is checked (no error, no warning)."""
    res, path = built[name]
    ok(res)
    return path


def test_wrapper_results_statuses_and_no_heap(built, cfg):
    out = lines(ok(run([program(built, "wrapper")])).stdout)
    model = Model(cfg)
    X, Xdot = np.array([0.8, 0.1, 0.2]), np.array([0.01, -0.02, 0.03])
    q = model.inverse_kinematics(X).q
    np.testing.assert_allclose(np.array(out["q"], float), q, rtol=1e-14)
    np.testing.assert_allclose(np.array(out["M"], float), model.mass_matrix(X).ravel(),
                               rtol=1e-13)
    F = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(np.array(out["Xddot"], float),
                               model.forward_dynamics(X, Xdot, F), rtol=1e-12)
    # The plant's period with the forces q (any forces will do), by the C of the binding.
    ffi, lib = model.ffi, model.lib
    Xn, Vn = np.zeros(3), np.zeros(3)
    assert lib.prm_plant_step(model.c_model, ffi.from_buffer("double[]", X),
                              ffi.from_buffer("double[]", Xdot), ffi.from_buffer("double[]", q),
                              ffi.from_buffer("double[]", np.zeros(3)), 1e-3,
                              ffi.from_buffer("double[]", Xn), ffi.from_buffer("double[]", Vn),
                              ffi.NULL) == 0
    np.testing.assert_allclose(np.array(out["next"], float), Xn, rtol=1e-14)

    assert out["nan_value"] == ["2"]  # PRM_ERR_NONFINITE
    assert out["nan_category"] == ["prm_status"]
    assert out["nan_message_is_status_string"] == ["1"]
    assert out["nan_is_nonfinite"] == ["1", "0"]
    assert out["nan_is_invalid_argument"] == ["1"]
    assert out["nan_state_unchanged"] == ["1"]
    assert out["nan_throws"] == ["1", "2", "1"]
    assert " ".join(out["nan_what"]) == "prm_controller_step: an input is NaN or infinite"
    assert out["nan_what_has_status_string"] == ["1"]
    assert out["ik_system_error"] == ["2", "prm_status"]
    assert out["ok_is_false"] == ["0"]
    assert out["domain_throws"] == ["1", "7"]  # PRM_ERR_DOMAIN
    assert out["domain_code"] == ["7", "7"]
    assert out["step_allocations"] == ["0"]
    assert out["counter_counts"] == ["1"]


def test_wrapper_without_exceptions(built):
    assert ok(run([program(built, "no_exceptions")])).stdout.split() == ["0", "2"]


@pytest.mark.parametrize("name", ["single_hpp", "single_example"])
def test_wrapper_and_example_compile_in_single_precision(built, name):
    program(built, name)  # -DPRM_SINGLE -Wdouble-promotion -Wconversion -Wshadow, no warning


def test_wrapper_takes_the_prefix_as_namespace(built, tmp_path):
    program(built, "prefixed")
    assert "left::Model" in (built["left"][1] / "EMBEDDING.md").read_text()


def test_embedding_guide_cxx_snippet_compiles_and_runs(built):
    assert ok(run([program(built, "snippet")])).stdout == ""


# -- the C++ controller example -----------------------------------------------------------------

@pytest.fixture(scope="module")
def example(built) -> Path:
    return program(built, "controller_example")


def runtime_closed_loop(model: Model, seconds: float) -> np.ndarray:
    """The final X of prm_simulate (the runtime's closed loop) for the configured scenario."""
    cfg = model.config
    ffi, lib = model.ffi, model.lib
    ctl = Controller(model)
    traj = c_trajectory(model, cfg.trajectory)
    settings = ffi.new("prm_sim_settings *")
    settings.n_steps = round(seconds / cfg.simulation.period)
    settings.noise, settings.seed = cfg.simulation.noise, cfg.simulation.seed
    settings.force_max, settings.log_every = list(cfg.limits.force_limits), 1
    X0 = np.array(kit_export.scenario_start(cfg))
    result = ffi.new("prm_sim_result *")
    status = lib.prm_simulate(model.c_model, ctl.params, ctl.state, traj, settings,
                              ffi.from_buffer("double[]", X0),
                              ffi.from_buffer("double[]", np.zeros(3)), ffi.NULL, result)
    assert status == 0
    return np.array(list(result.X))


def test_example_runs_the_closed_loop_of_prm_simulate(example, cfg):
    res = ok(run([example, "0.2"]))
    out = lines(res.stdout)
    assert out["final"] == ["step", "2000", "t", "0.20000000000000001", "status", "0"]
    model = Model(cfg)
    X = runtime_closed_loop(model, 0.2)
    np.testing.assert_allclose(np.array(out["X"], float), X, rtol=0, atol=1e-12)
    e = desired(model, 0.2)[0] - X
    np.testing.assert_allclose(np.array(out["e"], float), e, rtol=0, atol=1e-12)
    assert float(out["max_abs_e"][0]) == pytest.approx(np.abs(e).max(), abs=1e-12)
    assert np.abs(e).max() < 5e-3  # tracking, 0.2 s into the scenario


def test_example_stops_on_a_nan_sensor_reading(example):
    res = run([example, "0.2", "100"])
    assert res.returncode == 1, res.stderr
    text = res.stdout.splitlines()
    assert text[0] == ("update failed at period 100: an input is NaN or infinite "
                       "(prm_status 2)")
    out = lines(res.stdout)
    assert out["final"] == ["step", "100", "t", "0.01", "status", "2"]
    assert all(np.isfinite(np.array(out["X"], float)))  # the robot itself is fine
