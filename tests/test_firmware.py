"""The exported kit on real microcontroller targets: Cortex-M4F and Cortex-M7 images.

firmware/Makefile builds the kit in single precision with arm-none-eabi-gcc
(-Wdouble-promotion -Werror) into a firmware image per CPU; QEMU runs them (mps2-an386,
mps2-an500, semihosting). The images must build warning-free, reach no double precision from
the controller path, and end 1 s of the paper scenario (the kit's main.c) where the host's
float build of the same sources does. firmware/measure.py does the work; EMBEDDING.md's
figures must still be the measured ones.

Needs gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm (Debian packages; .ci/run
installs them): skipped with the reason where they are missing, a failure under CI.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


def _load_measure():
    spec = importlib.util.spec_from_file_location("prm_firmware_measure",
                                                  ROOT / "firmware" / "measure.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


measure = _load_measure()
CPUS = list(measure.CPUS)


@pytest.fixture(scope="module")
def firmware(tmp_path_factory):
    """Both CPUs built, run and analysed (in parallel), and the host float build's run."""
    missing = measure.missing_tools() + [t for t in ("gcc",) if shutil.which(t) is None]
    if missing:
        why = (f"not installed: {', '.join(missing)} (Debian: gcc-arm-none-eabi "
               "libnewlib-arm-none-eabi qemu-system-arm; .ci/run installs them)")
        if CI:
            pytest.fail(why)
        pytest.skip(why)
    out = tmp_path_factory.mktemp("firmware")
    kit = measure.export_kit(out / "kit")
    with ThreadPoolExecutor(3) as pool:
        jobs = {cpu: pool.submit(measure.measure_cpu, kit, cpu, out / cpu, False)
                for cpu in CPUS}
        host = measure.build_host_float(kit, out / "host_float")
        assert host.returncode == 0, host.stderr
        assert host.stderr == ""
        run = measure._run([str(out / "host_float")], timeout=120)
        assert run.returncode == 0, run.stdout + run.stderr
        results = {cpu: job.result() for cpu, job in jobs.items()}
    return {"out": out, "kit": kit, "host": measure.parse_main(run.stdout), **results}


@pytest.mark.parametrize("cpu", CPUS)
def test_image_builds_warning_free(firmware, cpu):
    r = firmware[cpu]
    assert r.build.returncode == 0, r.build.stdout + r.build.stderr
    assert r.build.stdout.strip() == "" and r.build.stderr.strip() == "", r.build.stderr
    out = firmware["out"] / cpu
    assert {"scenario.elf", "footprint.elf"} <= {p.name for p in out.iterdir()}
    # The library is the kit's, built through its Makefile fragment with the CPU's flags.
    assert (out / "lib" / "libprm.a").is_file()
    attributes = measure._run([measure.CROSS + "readelf", "-A",
                               str(out / "scenario.elf")]).stdout
    assert "Tag_CPU_arch: v7E-M" in attributes
    assert ("VFPv4-D16" if cpu == "m4" else "FPv5/FP-D16") in attributes  # the FPU
    assert "Tag_ABI_VFP_args: VFP registers" in attributes  # -mfloat-abi=hard


@pytest.mark.parametrize("cpu", CPUS)
def test_no_double_precision_on_the_controller_path(firmware, cpu):
    """What prm_controller_init, prm_controller_step and prm_trajectory_eval reach in the
    image calls no double-precision soft-float routine and no double libm function, and
    executes no double-precision FPU instruction; the analysis does see the double of
    prm_simulate's disturbance generator (so it is not blind)."""
    r = firmware[cpu]
    assert r.double == {"soft_float": [], "double_libm": [], "f64_instructions": [],
                        "indirect_calls": []}, r.double
    assert {"__aeabi_dmul", "__aeabi_ul2d"} <= set(r.double_simulate["soft_float"])
    reach = {f.name for f in measure.reachable(r.funcs, list(measure.CONTROLLER_PATH)).values()}
    assert {"prm_k_regressor", "prm_k_actuator_forces", "sinf", "cosf"} <= reach
    assert "prm_random_uniform" not in reach and "printf" not in reach


@pytest.mark.parametrize("cpu", CPUS)
def test_emulated_scenario_matches_the_host_float_build(firmware, cpu):
    """1 s of the paper scenario (the kit's main.c: controller and plant in float) on the
    emulated board ends within 1e-4 (relative) of the host's float build, every tick OK."""
    r, host = firmware[cpu], firmware["host"]
    assert r.scenario is not None, r.scenario_run.stdout + r.scenario_run.stderr
    s = r.scenario
    assert (s.status, s.step, s.t) == (0, 10000, 1.0)
    assert (host.status, host.step) == (0, 10000)
    assert len(s.ticks) == 10 and len(s.theta_hat) == 36
    for name in ("X", "Xdot", "theta_hat"):
        rel = measure.relative(getattr(s, name), getattr(host, name))
        assert rel <= 1e-4, (name, rel, getattr(s, name), getattr(host, name))
    # The estimate did adapt (it is not still theta_hat0), on the target as on the host.
    assert measure.relative(s.theta_hat, host.theta_hat) < 1e-2 * measure.relative(
        s.theta_hat, [float(v) for v in _theta_hat0(firmware["kit"])])


def _theta_hat0(kit: Path) -> list[str]:
    text = (kit / "prm_params.h").read_text()
    block = text.split("#define PRM_THETA_HAT0_INIT", 1)[1].split("\n\n", 1)[0]
    return re.findall(r"PRM_LIT\(([-0-9.e]+)\)", block)


@pytest.mark.parametrize("cpu", CPUS)
def test_footprint_program_runs_and_the_stack_bound_holds(firmware, cpu):
    r = firmware[cpu]
    assert r.footprint_status == 0
    assert r.per_tick == 40  # -icount shift=0 at the mps2 boards' 25 MHz SysTick
    step = r.measured["prm_controller_step"]
    assert step.calls >= 1000 and 5_000 < step.insn_mean <= step.insn_max < 20_000
    # The static bound from the image's call graph holds what painting measured.
    names = {"plant_rk4_period": None, "prm_simulate_period": "prm_simulate",
             **measure.MEASURED_IN}
    for name, m in r.measured.items():
        root = names.get(name, name)
        if root is None:
            continue
        bound, chain, bounded = measure.worst_stack(r.funcs, root)
        assert bounded, (name, chain)
        assert 0 < m.stack <= bound + 64, (name, m.stack, bound)  # 64: the wrapper's frame


def test_frames_equal_gcc_stack_usage(firmware):
    """The frame read from each function's instructions equals gcc's -fstack-usage for every
    function of the library (so the bound for newlib's functions is read the same way)."""
    r = firmware["m4"]
    su = measure.stack_usage_files(firmware["out"] / "m4" / "lib")
    frames = {f.name: f.frame for f in r.funcs.values() if f.name in su}
    assert len(frames) > 30
    assert frames == {k: su[k] for k in frames}


def test_documented_instruction_counts_are_current(firmware):
    """EMBEDDING.md's instruction counts (runtime/templates/footprint.md, written by
    `python firmware/measure.py --write`) are within 10 % of the measured ones."""
    text = (ROOT / "runtime" / "templates" / "footprint.md").read_text()
    row = next(line for line in text.splitlines() if line.startswith("| `prm_controller_step`"))
    m4, m7 = (int(v.replace(",", "")) for v in re.search(
        r"\| ([\d,]+) / ([\d,]+) \(", row).groups())
    for cpu, documented in (("m4", m4), ("m7", m7)):
        got = firmware[cpu].measured["prm_controller_step"].insn_mean
        assert abs(got - documented) <= 0.10 * documented, (
            f"{cpu}: prm_controller_step takes {got} instructions, EMBEDDING.md says "
            f"{documented}: run `python firmware/measure.py --write`")
    kit_guide = (firmware["kit"] / "EMBEDDING.md").read_text()
    assert row in kit_guide


@pytest.mark.parametrize("cpu", CPUS)
def test_force_distribution_is_measured_within_its_bound(firmware, cpu):
    """footprint.c times prm_distribute with limits active, closed form and active set
    forced: every problem solved, iterations within the bound, the counts in the table."""
    r = firmware[cpu]
    d = r.distribute
    assert d is not None and d.failed == 0 and d.active_max >= 1
    assert d.bound == 18 and 1 <= d.iterations_max <= d.bound
    closed, active = r.measured["prm_distribute"], r.measured["prm_distribute_active_set"]
    assert closed.calls == active.calls >= 50
    assert 0 < closed.insn_max and 0 < active.insn_max
    lines = measure.distribute_lines(firmware["m4"], firmware["m7"])
    assert any(f"{d.iterations_max} iterations seen of its bound of 18" in ln for ln in lines)


def test_footprint_program_compiles_on_the_host(tmp_path):
    """footprint.c with the exported kit, checked by the host's gcc (no ARM toolchain
    needed): the force distribution's timing code is warning-free in single and double
    precision (the stack painting's 32-bit address casts aside), and the parser of its
    ``distribute`` line reads what it prints."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc not found")
    kit = measure.export_kit(tmp_path / "kit")
    for flags in ([], ["-DPRM_SINGLE", "-Wdouble-promotion"]):
        res = measure._run(["gcc", "-fsyntax-only", "-std=c99", "-Wall", "-Wextra", "-pedantic",
                            "-Werror", "-Wno-int-to-pointer-cast", *flags, f"-I{kit}",
                            str(ROOT / "firmware" / "footprint.c")])
        assert res.returncode == 0 and res.stderr == "", res.stderr
    source = (ROOT / "firmware" / "footprint.c").read_text()
    fmt = re.search(r'printf\("(distribute [^"]*)\\n"', source)[1]
    line = fmt.replace("%d", "7")
    assert measure.parse_distribute(line) == measure.DistributeRun(7, 7, 7, 7)
    assert {"prm_distribute"} <= {n for n, _ in measure.ENTRY_POINTS}
