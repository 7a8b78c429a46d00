"""Run-time kernel dispatch (PRM_KERNEL in runtime/c/prm_real.h, build_ffi.DISPATCH_FLAGS).

On x86-64 the extension carries each kernel twice, for baseline x86-64 and for x86-64-v3
(AVX2, FMA with contraction), and the loader picks one for the CPU. The two builds round
differently; these tests bound the difference against a baseline-only build of the same
generated C, made here, and check that the exported C stays free of the attribute.
"""

import platform
import shutil
import subprocess

import numpy as np
import pytest
from conftest import GENERATED, reachable_poses

from prm_sync import Model, build_ffi, library, simulate

X86_64 = platform.machine().lower() in ("x86_64", "amd64")
pytestmark = pytest.mark.skipif(not X86_64 or not build_ffi.dispatch_default(),
                                reason="platform: kernel dispatch is built on x86-64 only")

# Relative to the largest entry of each output (rounding, not a model difference): the FMA
# build differs from the baseline by at most 1.1e-14 (actuator_forces; 4.9e-15 Jdot0 Xdot,
# under 1e-15 the others) over these 200 reachable states (measured 2026-12-15).
TOL_KERNEL = 1e-12
# The 8-s AS-SMC closed loop: the tracking errors of the two builds differ by 2.4e-16 at most
# (errors up to 0.02), the actuator forces by 6.0e-9 N against forces up to 1151 N (5e-12
# relative: the switching term amplifies rounding) (measured 2026-12-15).
TOL_LOOP_E = 1e-13
TOL_LOOP_TAU = 1e-9  # relative to max |tau_a|


def has_cpu_feature(*flags: str) -> bool:
    try:
        text = open("/proc/cpuinfo").read()
    except OSError:
        return False
    words = set(text.split())
    return all(f in words for f in flags)


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    """The built-in model's generated C compiled without dispatch, loaded as a library."""
    d = tmp_path_factory.mktemp("baseline")
    for f in GENERATED.iterdir():
        if f.is_file() and f.suffix in (".c", ".h", ".py", ".json"):
            shutil.copy(f, d / f.name)
    library.compile_model(d, dispatch=False)
    return Model(library=d)


def test_extension_has_both_builds():
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) not found")
    from prm_sync import _prm

    so = _prm.__file__
    out = subprocess.run([nm, so], capture_output=True, text=True, check=True).stdout
    kernels = {line.split()[-1] for line in out.splitlines() if " t prm_k_" in line
               or " T prm_k_" in line or " i prm_k_" in line}
    names = {k.split(".")[0] for k in kernels}
    assert names, "no prm_k_ kernel symbols in the extension"
    for name in sorted(names):
        assert f"{name}.arch_x86_64_v3" in kernels, f"{name}: no x86-64-v3 build"
        assert f"{name}.default" in kernels, f"{name}: no baseline build"


@pytest.mark.slow  # make test only (tests/conftest.py CHECK_FILES)
def test_rounding_difference_bounded(baseline, rng):
    if not has_cpu_feature("avx2", "fma"):
        pytest.skip("platform: this CPU runs the baseline build (no AVX2/FMA)")
    fast = Model()
    X = reachable_poses(rng, 200)
    Xdot = rng.uniform(-1, 1, X.shape)
    Xddot = rng.uniform(-5, 5, X.shape)
    F = rng.uniform(-50, 50, X.shape)
    cases = {
        "jacobian": (X,), "jacobian_dot_times_xdot": (X, Xdot), "mass_matrix": (X,),
        "coriolis": (X, Xdot), "gravity": (X,), "bias": (X, Xdot),
        "forward_dynamics": (X, Xdot, F), "regressor": (X, Xdot, Xdot, Xddot),
        "base_regressor": (X, Xdot, Xdot, Xddot), "actuator_forces": (X, F),
    }
    worst = {}
    for name, args in cases.items():
        a = np.asarray(getattr(fast, name)(*args))
        b = np.asarray(getattr(baseline, name)(*args))
        scale = np.max(np.abs(b), axis=tuple(range(1, b.ndim)), keepdims=True)
        worst[name] = float(np.max(np.abs(a - b) / np.maximum(scale, 1e-300)))
    assert max(worst.values()) < TOL_KERNEL, worst
    # the two builds are different code: some kernel rounds differently somewhere
    assert max(worst.values()) > 0, "the x86-64-v3 build gave the baseline's bits everywhere"


@pytest.mark.slow  # make test only (tests/conftest.py CHECK_FILES)
def test_closed_loop_difference_bounded(baseline):
    if not has_cpu_feature("avx2", "fma"):
        pytest.skip("platform: this CPU runs the baseline build (no AVX2/FMA)")
    a = simulate(Model(), variant="smc", duration=8.0)
    b = simulate(baseline, variant="smc", duration=8.0)
    assert np.max(np.abs(a.e - b.e)) < TOL_LOOP_E
    assert np.max(np.abs(a.tau_a - b.tau_a)) < TOL_LOOP_TAU * np.max(np.abs(b.tau_a))


def test_exported_c_is_portable():
    """The attribute is active only with -DPRM_DISPATCH: a plain C99 build has none."""
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc not found")
    res = subprocess.run([gcc, "-std=c99", "-E", "-dM", f"-I{build_ffi.C_DIR}", "-x", "c",
                          "-include", "prm_real.h", "/dev/null"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    line = next(ln for ln in res.stdout.splitlines() if ln.startswith("#define PRM_KERNEL"))
    assert line.strip() == "#define PRM_KERNEL"
