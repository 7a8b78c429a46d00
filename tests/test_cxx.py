"""C and C++ users: prm_status returns, the kit as a CMake package, prm.hpp and the C++ example.

For the built-in robot and the 3-RPS of examples/robots/3rps.toml (ROBOTS), each kit built
once and on first use (`Kits`):

- Every status-returning function of the C headers returns ``prm_status``.
- The kit configures, builds (strict warnings) and installs into a temporary prefix; a
  consumer project (C and C++) finds it with ``find_package(prm <version> REQUIRED)``, links
  ``prm::prm`` and runs, with the kit's folder deleted (only the install is seen); its first
  tick is the runtime controller's. Another minor version is refused.
- prm.hpp (g++ -std=c++17 -Wall -Wextra -pedantic -Werror): its results equal the Python
  binding's (the plant's period: an RK4 written here from the model's forward dynamics); a
  NaN state gives PRM_ERR_NONFINITE as a std::error_code and as prm::error, and leaves the
  controller's state unchanged; bad parameters give PRM_ERR_DOMAIN; the step path allocates
  nothing (operator new counted). For the built-in robot also: it builds with
  -fno-exceptions and in single precision (also -Wdouble-promotion -Wconversion);
  EMBEDDING.md's C++ snippet compiles and runs; a kit exported with --prefix left_ and
  installed in single precision is find_package(left), left::left, namespace left, category
  left_status, and left_SINGLE says so.
- controller_example.cpp (the ros2_control shape), built by the consumer project with
  strict warnings, ends 0.2 s of the scenario where `prm_sync.simulate` does, with the
  tracking error of the trajectory written here from the configuration; a NaN sensor reading
  stops it with PRM_ERR_NONFINITE. The kit's own option PRM_CXX_EXAMPLE builds the same
  program (3-RPS).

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
from example_robots import robot as example_robot

from prm_sync import Model, config, simulate
from prm_sync import export as kit_export
from prm_sync.build_ffi import C_DIR
from prm_sync.cli import main as cli
from prm_sync.simulation import Controller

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


# -- the kits of the robots, installed ---------------------------------------------------------

#: The built-in robot and a description of examples/robots/.
ROBOTS = ("2rpu_2spr", "3rps")
BUILTIN = ROBOTS[0]


class Kits:
    """The robots' kits, each step made once per module and only when a test needs it
    (whatever the order of the tests): the model, the exported kit, its install and the
    consumer project built against the install."""

    def __init__(self, tmp: pytest.TempPathFactory) -> None:
        self.tmp = tmp
        self._done: dict[tuple[str, str], object] = {}

    def _once(self, step: str, name: str, make):
        """make()'s value, or its exception (a failure, a skip), the same every time."""
        if (step, name) not in self._done:
            try:
                self._done[step, name] = make()
            except BaseException as exc:  # pytest's skip and fail are BaseExceptions
                self._done[step, name] = exc
        done = self._done[step, name]
        if isinstance(done, BaseException):
            raise done
        return done

    def robot(self, name: str) -> tuple[config.RobotConfig, Model, Path | None]:
        """(configuration, Model, generated directory; None: the built-in model)."""
        def make():
            if name == BUILTIN:
                cfg = config.load()
                return cfg, Model(cfg), None
            pytest.importorskip("casadi")  # generates the description's C
            cfg, model, _ = example_robot(name)
            return cfg, model, Path(model.library.origin)
        return self._once("robot", name, make)

    def kit(self, name: str) -> Path:
        """The folder `prm-sync export` writes for the robot."""
        def make():
            cfg, _, generated = self.robot(name)
            out = self.tmp.mktemp(f"kit-{name}")
            kit_export.export(out, generated, cfg=cfg)
            return out
        return self._once("kit", name, make)

    def installed(self, name: str) -> Path:
        """The kit configured, built (strict warnings) and installed into a prefix; the kit's
        sources and build folder are then deleted, so that only the install remains. The
        3-RPS's also builds the kit's C++ example (PRM_CXX_EXAMPLE), kept as
        <prefix>/../controller_example."""
        def make():
            need("gcc", "g++", "cmake")
            tmp = self.tmp.mktemp(f"install-{name}")
            src, build, prefix = tmp / "kit", tmp / "build", tmp / "prefix"
            shutil.copytree(self.kit(name), src)
            example = name != BUILTIN
            flags = " ".join(STRICT)
            cxx = [f"-DCMAKE_CXX_FLAGS={flags}", "-DPRM_CXX_EXAMPLE=ON"] if example else []
            ok(run(["cmake", "-S", src, "-B", build, f"-DCMAKE_C_FLAGS={flags}",
                    "-DPRM_MAIN=OFF", *cxx]))
            ok(run(["cmake", "--build", build, "-j2"]))
            ok(run(["cmake", "--install", build, "--prefix", prefix]))
            if example:
                shutil.copy(build / "prm_controller_example", tmp / "controller_example")
            shutil.rmtree(src)
            shutil.rmtree(build)
            return prefix
        return self._once("installed", name, make)

    def consumer(self, name: str) -> Path:
        """The build folder of a consumer project of the install (tick, controller)."""
        def make():
            prefix = self.installed(name)
            tmp = self.tmp.mktemp(f"consumer-{name}")
            src = consumer_project(tmp / "src", self.kit(name), kit_export.kit_version())
            build = tmp / "build"
            flags = " ".join(STRICT)
            ok(run(["cmake", "-S", src, "-B", build, f"-DCMAKE_PREFIX_PATH={prefix}",
                    f"-DCMAKE_C_FLAGS={flags}", f"-DCMAKE_CXX_FLAGS={flags}"]))
            ok(run(["cmake", "--build", build, "-j2"]))  # no warning (ok)
            return build
        return self._once("consumer", name, make)


@pytest.fixture(scope="module")
def kits(tmp_path_factory) -> Kits:
    return Kits(tmp_path_factory)


def desired(cfg: config.RobotConfig, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """X_d, Xdot_d, Xddot_d at t, from the configuration's [trajectory]: per coordinate
    offset + sum of s sin(w t) + c cos(w t)."""
    traj = cfg.trajectory
    X, V, A = (np.array(traj.offset, float), np.zeros(len(traj.terms)),
               np.zeros(len(traj.terms)))
    for j, terms in enumerate(traj.terms):
        for s, c, w in terms:
            X[j] += s * np.sin(w * t) + c * np.cos(w * t)
            V[j] += w * (s * np.cos(w * t) - c * np.sin(w * t))
            A[j] += -w * w * (s * np.sin(w * t) + c * np.cos(w * t))
    return X, V, A


@pytest.mark.parametrize("name", ROBOTS)
def test_install_holds_the_library_headers_and_package(kits, name):
    installed, kit = kits.installed(name), kits.kit(name)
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
    int i;
    prm_status status = prm_controller_init(&params, theta_hat0, &state);
    if (status == PRM_OK) status = prm_trajectory_eval(&traj, 0, Xd, Vd, Ad);
    if (status == PRM_OK)
        status = prm_controller_step(&model, &params, &state, X, Xdot, Xd, Vd, Ad, tau, NULL);
    printf("status %d %s\n", (int)status, prm_status_string(status));
    printf("tau");
    for (i = 0; i < PRM_N_Q; ++i) printf(" %.17g", (double)tau[i]);
    printf("\n");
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


def consumer_project(src: Path, kit: Path, version: str) -> Path:
    """A project of its own: tick.c and the kit's controller_example.cpp, linked with
    prm::prm of find_package(prm <version>)."""
    src.mkdir()
    (src / "CMakeLists.txt").write_text(CONSUMER.format(version=version))
    (src / "tick.c").write_text(TICK_C)
    shutil.copy(kit / "controller_example.cpp", src)
    return src


@pytest.mark.parametrize("name", ROBOTS)
def test_find_package_links_an_installed_kit(kits, name):
    tick = lines(ok(run([kits.consumer(name) / "tick"])).stdout)
    assert tick["status"] == ["0", "ok"]
    # The first tick's forces, as the runtime's controller computes them.
    cfg, model, _ = kits.robot(name)
    X0 = np.array(kit_export.scenario_start(cfg))
    tau = Controller(model).step(X0, np.zeros(model.n_x), *desired(cfg, 0.0))
    np.testing.assert_allclose(np.array(tick["tau"], float), np.asarray(tau).ravel(),
                               rtol=1e-12, atol=1e-12)


def test_find_package_refuses_another_minor_version(kits, tmp_path):
    installed = kits.installed(BUILTIN)
    major = kit_export.kit_version().split(".")[0]
    src = consumer_project(tmp_path / "consumer", kits.kit(BUILTIN), f"{major}.999")
    res = run(["cmake", "-S", src, "-B", tmp_path / "build",
               f"-DCMAKE_PREFIX_PATH={installed}"])
    assert res.returncode != 0
    text = " ".join(res.stderr.split())
    assert f'package "prm" that is compatible with requested version "{major}.999"' in text, text
    assert f"prmConfig.cmake, version: {kit_export.kit_version()}" in text, text


# -- prm.hpp ----------------------------------------------------------------------------------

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
    const prm::Pose X = PRM_X0_INIT, Xdot = {0.01, -0.02, 0.03};

    // Results of both overloads, for the Python binding to check.
    const prm::Joints q = model.inverse_kinematics(X);
    prm::TaskMatrix M;
    if (model.mass_matrix(X, M)) return 2;
    row("q", q.data(), q.size());
    row("M", M.data(), M.size());
    const prm::Pose Xddot = model.forward_dynamics(X, Xdot, prm::Pose{1.0, 2.0, 3.0});
    row("Xddot", Xddot.data(), Xddot.size());
    const prm::PlantState next = model.plant_step(X, Xdot, q, prm::Pose{0.5, -0.25, 0.125},
                                                  1e-3);
    row("next", next.X.data(), next.X.size());
    row("next_Xdot", next.Xdot.data(), next.Xdot.size());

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
#include <cmath>
#include <cstdio>
#include <type_traits>

#include "prm.hpp"
#include "prm_params.h"

static_assert(std::is_same_v<left::Pose, std::array<float, PRM_N_X>>);  // left_SINGLE
static_assert(std::is_base_of_v<std::system_error, left::error>);
static_assert(std::is_error_code_enum<left_status>::value);  // prm_status, renamed

int main()
{
    const left::Model model;
    left::Controller ctl(prm_controller_params PRM_CONTROLLER_PARAMS_INIT,
                         left::Theta PRM_THETA_HAT0_INIT);
    const left::Motion d = left::Trajectory(prm_trajectory PRM_TRAJECTORY_INIT).at(0);
    left::Joints tau;
    const std::error_code good = ctl.step(model, left::Pose PRM_X0_INIT, left::Pose{}, d, tau);
    left::Pose bad = PRM_X0_INIT;
    bad[0] = NAN;
    const std::error_code ec = ctl.step(model, bad, left::Pose{}, d, tau);
    std::printf("%d %d %s %s\n", good.value(), ec.value(), ec.category().name(),
                prm_status_string(PRM_OK));
    return 0;
}
"""

LEFT_CONSUMER = """\
cmake_minimum_required(VERSION 3.13)
project(left_consumer LANGUAGES CXX)
find_package(left {version} REQUIRED)
if(NOT left_SINGLE)
  message(FATAL_ERROR "left_SINGLE: the installed kit is single precision")
endif()
add_executable(prefixed prefixed.cpp)
set_target_properties(prefixed PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON
                      CXX_EXTENSIONS OFF)
target_link_libraries(prefixed PRIVATE left::left)
"""


@pytest.fixture(scope="module")
def left(tmp_path_factory) -> Path:
    """The built-in robot's kit exported with the prefix left_, built in single precision
    (LEFT_SINGLE) and installed; a consumer finds it as find_package(left), links left::left
    and builds PREFIXED. Returns the folder holding "kit", "prefix" and the program
    "prefixed"."""
    need("gcc", "g++", "cmake")
    tmp = tmp_path_factory.mktemp("left")
    kit, build, prefix = tmp / "kit", tmp / "build", tmp / "prefix"
    assert cli(["export", str(kit), "--prefix", "left_"]) == 0
    flags = " ".join(STRICT)
    ok(run(["cmake", "-S", kit, "-B", build, f"-DCMAKE_C_FLAGS={flags}", "-DLEFT_MAIN=OFF",
            "-DLEFT_SINGLE=ON"]))
    ok(run(["cmake", "--build", build, "-j2"]))
    ok(run(["cmake", "--install", build, "--prefix", prefix]))
    src = tmp / "src"
    src.mkdir()
    (src / "CMakeLists.txt").write_text(LEFT_CONSUMER.format(version=kit_export.kit_version()))
    (src / "prefixed.cpp").write_text(PREFIXED)
    ok(run(["cmake", "-S", src, "-B", tmp / "consumer", f"-DCMAKE_PREFIX_PATH={prefix}",
            f"-DCMAKE_CXX_FLAGS={flags}"]))
    ok(run(["cmake", "--build", tmp / "consumer"]))
    shutil.copy(tmp / "consumer" / "prefixed", tmp)
    return tmp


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


def compile_all(jobs: dict[str, tuple[str, Path, list[str], Path | None]], tmp: Path
                ) -> dict[str, tuple[subprocess.CompletedProcess, Path]]:
    """C++ programs (g++ -std=c++17 -Wall -Wextra -pedantic -Werror), two compiled at a time:
    name: (source, the kit, flags, the library to link; None: compile only) -> (the
    compiler's run, the program or the source)."""
    need("g++")

    def build(name: str) -> tuple[subprocess.CompletedProcess, Path]:
        source, folder, flags, library = jobs[name]
        src, exe = tmp / f"{name}.cpp", tmp / name
        src.write_text(source)
        if library is not None:
            return run([*CXX, *flags, f"-I{folder}", "-o", exe, src, library, "-lm"]), exe
        return run([*CXX, *flags, f"-I{folder}", "-fsyntax-only", src]), src

    with ThreadPoolExecutor(2) as pool:
        return dict(zip(jobs, pool.map(build, jobs)))


def library_of(kits: Kits, name: str) -> Path:
    """The installed kit's static library (built with strict warnings)."""
    [lib] = kits.installed(name).glob("lib*/libprm.a")
    return lib


@pytest.fixture(scope="module")
def wrappers(kits, tmp_path_factory) -> dict[str, tuple[subprocess.CompletedProcess, Path]]:
    """WRAPPER against each robot's installed kit: robot -> (the compiler's run, program)."""
    tmp = tmp_path_factory.mktemp("wrappers")
    return compile_all({name: (WRAPPER, kits.installed(name) / "include" / "prm", [],
                               library_of(kits, name)) for name in ROBOTS}, tmp)


@pytest.fixture(scope="module")
def built(kits, tmp_path_factory) -> dict[str, tuple[subprocess.CompletedProcess, Path]]:
    """The built-in robot's other C++ programs (compile_all)."""
    tmp = tmp_path_factory.mktemp("cxx")
    kit, library = kits.kit(BUILTIN), library_of(kits, BUILTIN)
    single = ["-DPRM_SINGLE", "-Wdouble-promotion", "-Wconversion", "-Wshadow"]
    return compile_all({
        "no_exceptions": (NO_EXCEPTIONS, kit, ["-fno-exceptions"], library),
        "snippet": (snippet_source(kit), kit, [], library),
        "single_hpp": ('#include "prm.hpp"\n', kit, single, None),
        "single_example": ('#include "controller_example.cpp"\n', kit, single, None),
    }, tmp)


def program(built: dict[str, tuple[subprocess.CompletedProcess, Path]], name: str) -> Path:
    """A program of `built` or `wrappers`, once its compilation is checked (no error, no
    warning)."""
    res, path = built[name]
    ok(res)
    return path


def plant_period(model: Model, X, Xdot, tau, tau_d, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 period of Xddot = M^-1 (F_X - C Xdot - N), F_X = J0(X)^T tau - tau_d held
    (docs/model.md's plant), written here from the model's forward dynamics and Jacobian."""
    def f(x, v):
        return v, model.forward_dynamics(x, v, model.jacobian(x).T @ tau - tau_d)
    kx1, kv1 = f(X, Xdot)
    kx2, kv2 = f(X + dt / 2 * kx1, Xdot + dt / 2 * kv1)
    kx3, kv3 = f(X + dt / 2 * kx2, Xdot + dt / 2 * kv2)
    kx4, kv4 = f(X + dt * kx3, Xdot + dt * kv3)
    return (X + dt / 6 * (kx1 + 2 * kx2 + 2 * kx3 + kx4),
            Xdot + dt / 6 * (kv1 + 2 * kv2 + 2 * kv3 + kv4))


@pytest.mark.parametrize("name", ROBOTS)
def test_wrapper_results_statuses_and_no_heap(kits, wrappers, name):
    out = lines(ok(run([program(wrappers, name)])).stdout)
    cfg, model, _ = kits.robot(name)
    X, Xdot = np.array(kit_export.scenario_start(cfg)), np.array([0.01, -0.02, 0.03])
    q = model.inverse_kinematics(X).q
    np.testing.assert_allclose(np.array(out["q"], float), q, rtol=1e-14)
    np.testing.assert_allclose(np.array(out["M"], float), model.mass_matrix(X).ravel(),
                               rtol=1e-13)
    F = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(np.array(out["Xddot"], float),
                               model.forward_dynamics(X, Xdot, F), rtol=1e-12)
    # The plant's period with the forces q (any forces will do) and a disturbance.
    Xn, Vn = plant_period(model, X, Xdot, q, np.array([0.5, -0.25, 0.125]), 1e-3)
    np.testing.assert_allclose(np.array(out["next"], float), Xn, rtol=1e-13)
    np.testing.assert_allclose(np.array(out["next_Xdot"], float), Vn, rtol=1e-9, atol=1e-12)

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


def test_wrapper_takes_the_prefix_as_namespace(left):
    """A kit exported with --prefix left_: package, target and namespace left, the category
    left_status, single precision through the package; the C symbols are left_ ones."""
    assert ok(run([left / "prefixed"])).stdout.split() == ["0", "2", "left_status", "ok"]
    assert "left::Model" in (left / "kit" / "EMBEDDING.md").read_text()
    [lib] = (left / "prefix").glob("lib*/libleft.a")
    [package] = (left / "prefix").glob("lib*/cmake/left")
    assert (package / "leftConfig.cmake").is_file()
    assert (left / "prefix" / "include" / "left" / "prm.hpp").is_file()
    need("nm")
    listing = ok(run(["nm", "--defined-only", "-g", "-P", lib])).stdout.splitlines()
    symbols = [ln.split()[0] for ln in listing if ln and not ln.endswith(":")]  # not members
    assert "left_controller_step" in symbols
    assert not [s for s in symbols if s.startswith("prm_")]


def test_embedding_guide_cxx_snippet_compiles_and_runs(built):
    assert ok(run([program(built, "snippet")])).stdout == ""


# -- the C++ controller example -----------------------------------------------------------------

SECONDS = 0.2  # of the scenario


@pytest.mark.parametrize("name", ROBOTS)
def test_example_runs_the_closed_loop_of_simulate(kits, name):
    out = lines(ok(run([kits.consumer(name) / "controller", str(SECONDS)])).stdout)
    cfg, model, _ = kits.robot(name)
    n = round(SECONDS / cfg.simulation.period)
    assert out["final"][:2] == ["step", str(n)] and out["final"][4:] == ["status", "0"]
    assert float(out["final"][3]) == n * cfg.simulation.period
    r = simulate(model, duration=SECONDS)
    assert r.ok and r.stop_step == n
    np.testing.assert_allclose(np.array(out["X"], float), r.stop_X, rtol=0, atol=1e-12)
    e = desired(cfg, n * cfg.simulation.period)[0] - r.stop_X
    np.testing.assert_allclose(np.array(out["e"], float), e, rtol=0, atol=1e-12)
    assert float(out["max_abs_e"][0]) == pytest.approx(np.abs(e).max(), abs=1e-12)
    assert np.abs(e).max() < 5e-3  # tracking, 0.2 s into the scenario


@pytest.mark.parametrize("name", ROBOTS)
def test_example_stops_on_a_nan_sensor_reading(kits, name):
    res = run([kits.consumer(name) / "controller", str(SECONDS), "100"])
    assert res.returncode == 1, res.stdout + res.stderr
    text = res.stdout.splitlines()
    assert text[0] == ("update failed at period 100: an input is NaN or infinite "
                       "(prm_status 2)")
    out = lines(res.stdout)
    cfg = kits.robot(name)[0]
    assert out["final"][:2] == ["step", "100"] and out["final"][4:] == ["status", "2"]
    assert float(out["final"][3]) == pytest.approx(100 * cfg.simulation.period, rel=1e-15)
    assert all(np.isfinite(np.array(out["X"], float)))  # the robot itself is fine


def test_kits_cxx_example_option_builds_the_same_program(kits):
    """-DPRM_CXX_EXAMPLE=ON (the 3-RPS's install) builds controller_example.cpp in the kit's
    own project: it prints what the consumer's build of the same source does."""
    kits.installed("3rps")
    exe = kits.installed("3rps").parent / "controller_example"
    mine = ok(run([exe, "0.05"])).stdout
    assert mine == ok(run([kits.consumer("3rps") / "controller", "0.05"])).stdout
    assert lines(mine)["final"][:2] == ["step", "500"]
