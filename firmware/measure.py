"""Build, run and measure an exported kit on emulated Cortex-M4F and Cortex-M7 boards.

    python firmware/measure.py [--out DIR] [--write] [--config CONFIG.toml]

exports the built-in model (`prm-sync export`; with --config the robot of that
configuration, e.g. examples/robots/6ups_config.toml, generated first), builds
firmware/Makefile's images for both CPUs (single precision, -Wdouble-promotion -Werror) and
the kit's main.c for the host in float, runs main.c (1 s of the configured scenario) on QEMU
and on the host and compares them, runs footprint.elf under QEMU -icount, and analyses the
images: flash and RAM per entry point (a link that keeps only what the entry point reaches),
worst stack depth (static, from the call graph and each function's frame; and measured, by
painting), double-precision soft-float calls on the controller path, instructions per call.
It prints the Markdown table of EMBEDDING.md; --write (the built-in robot only) also stores
it in runtime/templates/footprint.md, which `prm-sync export` puts into EMBEDDING.md.

The functions are used by tests/test_firmware.py. Standard library only (plus prm_sync for
the export).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
FOOTPRINT_MD = ROOT / "runtime" / "templates" / "footprint.md"

CPUS = {
    "m4": {"machine": "mps2-an386", "name": "Cortex-M4F", "clock_mhz": 168,
           "flags": "-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -mthumb"},
    "m7": {"machine": "mps2-an500", "name": "Cortex-M7", "clock_mhz": 480,
           "flags": "-mcpu=cortex-m7 -mfpu=fpv5-sp-d16 -mfloat-abi=hard -mthumb"},
}
CROSS = "arm-none-eabi-"
QEMU = "qemu-system-arm"
ICOUNT = "shift=0,align=off,sleep=off"
LOOP_HZ = 10_000

#: Entry points of the footprint table: (symbol, what it is).
ENTRY_POINTS = (
    ("prm_controller_step", "controller, one period"),
    ("prm_controller_init", "controller, once"),
    ("prm_trajectory_eval", "desired motion, one period"),
    ("prm_k_plant_acceleration", "plant kernel (the robot stand-in calls it 4x per period)"),
    ("prm_simulate", "closed loop, controller + plant (RK4)"),
    ("prm_inverse_kinematics", "checked API"),
    ("prm_jacobian", "checked API"),
    ("prm_mass_matrix", "checked API"),
    ("prm_regressor", "checked API"),
    ("prm_forward_dynamics", "checked API"),
    ("prm_actuator_forces", "checked API"),
    ("prm_forward_kinematics", "checked API"),
    ("prm_distribute", "force distribution with limits (prm_distribute.h; limits active)"),
)
#: Measured entries timed inside another entry point's code (their flash and stack are
#: those of the entry point): footprint.c's name -> the symbol.
MEASURED_IN = {"prm_distribute_active_set": "prm_distribute"}
#: The controller path: what a firmware calls every period.
CONTROLLER_PATH = ("prm_controller_init", "prm_controller_step", "prm_trajectory_eval")

#: Double-precision arithmetic done in software (libgcc; AEABI and GCC names).
SOFT_DOUBLE = re.compile(
    r"^(__aeabi_(d[a-z0-9]*|cd[a-z0-9]*|f2d|[iu]2d|[ul]l?2d|l2d|ul2d)"
    r"|__(add|sub|mul|div|neg)df3|__extendsfdf2|__truncdfsf2|__float(un)?(si|di)df"
    r"|__fix(uns)?df(si|di)|__(eq|ne|lt|le|gt|ge|unord|cmp)df2)$")
#: Double-precision libm (the float build must call the f-suffixed functions only).
LIBM_DOUBLE = {"sin", "cos", "tan", "sqrt", "atan2", "fabs", "sincos", "floor", "asin", "acos",
               "atan", "exp", "log", "pow", "hypot", "ceil", "fmod"}


def missing_tools() -> list[str]:
    """The programs of this module that are not installed (Debian: gcc-arm-none-eabi,
    libnewlib-arm-none-eabi, qemu-system-arm)."""
    tools = [CROSS + t for t in ("gcc", "ar", "nm", "objdump", "size", "readelf")] + [QEMU, "make"]
    missing = [t for t in tools if shutil.which(t) is None]
    if not missing:
        res = subprocess.run([CROSS + "gcc", "-print-file-name=librdimon.a"],
                             capture_output=True, text=True)
        if res.returncode != 0 or not Path(res.stdout.strip()).is_absolute():
            missing.append("newlib (librdimon.a: libnewlib-arm-none-eabi)")
    return missing


def _run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


def make_env() -> dict[str, str]:
    """The environment without make variables that would override the Makefiles'."""
    return {k: v for k, v in os.environ.items()
            if k not in ("CC", "CFLAGS", "LDFLAGS", "LDLIBS", "MAKEFLAGS", "MFLAGS",
                         "MAKELEVEL", "OUT", "CPU", "KIT", "AR")}


# -- building and running ------------------------------------------------------------------

def export_kit(out: Path, config_path: Path | None = None) -> Path:
    """`prm-sync export OUT [--config CONFIG]`: the built-in model's kit, or that of the
    configuration's robot (generated here: its C sources, not compiled)."""
    from prm_sync.export import export

    if config_path is None:
        export(out)
        return out
    from prm_sync import config
    from prm_sync.codegen.generate import generate

    cfg = config.load(config_path)
    with tempfile.TemporaryDirectory(prefix="prm-firmware-gen-") as tmp:
        generate(cfg, Path(tmp))
        export(out, tmp, cfg=cfg)
    return out


def robot_name(kit: Path) -> str:
    """The robot of a kit (PRM_ROBOT_NAME of its prm_config.h)."""
    m = re.search(r'#define PRM_ROBOT_NAME "([^"]*)"', (kit / "prm_config.h").read_text())
    return m[1] if m else "?"


def build(kit: Path, cpu: str, out: Path, opt: str = "-O2") -> subprocess.CompletedProcess:
    """firmware/Makefile for one CPU: OUT/scenario.elf, OUT/footprint.elf, OUT/lib/."""
    return _run(["make", "-s", "-j2", "-C", str(HERE), f"KIT={kit}", f"CPU={cpu}",
                 f"OUT={out}", f"OPT={opt}"], env=make_env())


def build_host_float(kit: Path, out: Path, cc: str = "gcc") -> subprocess.CompletedProcess:
    """The kit's main.c for the host, single precision, the firmware's C flags."""
    from prm_sync.export import LIBRARY_SOURCES

    sources = [str(kit / "main.c")] + [str(kit / s) for s in LIBRARY_SOURCES]
    return _run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Wdouble-promotion",
                 "-Werror", "-DPRM_SINGLE", f"-I{kit}", "-o", str(out), *sources, "-lm"])


def qemu(elf: Path, cpu: str, icount: bool = False, timeout: float = 300) -> \
        subprocess.CompletedProcess:
    cmd = [QEMU, "-M", CPUS[cpu]["machine"], "-nographic", "-monitor", "none", "-serial",
           "none", "-semihosting-config", "enable=on,target=native", "-kernel", str(elf)]
    if icount:
        cmd[1:1] = ["-icount", ICOUNT]
    return _run(cmd, timeout=timeout)


@dataclass
class MainOutput:
    """What main.c prints."""
    ticks: list[dict[str, list[float]]]
    step: int
    status: int
    t: float
    X: list[float]
    Xdot: list[float]
    theta_hat: list[float]


def parse_main(text: str) -> MainOutput:
    ticks, rows, final = [], {}, None
    for line in text.splitlines():
        words = line.split()
        if not words:
            continue
        if words[0] == "t" and "e" in words and "tau" in words:
            e, tau = words.index("e"), words.index("tau")
            ticks.append({"t": [float(words[1])], "e": [float(v) for v in words[e + 1:tau]],
                          "tau": [float(v) for v in words[tau + 1:]]})
        elif words[0] == "final":
            final = dict(zip(words[1::2], words[2::2]))
        elif words[0] in ("X", "Xdot", "theta_hat"):
            rows[words[0]] = [float(v) for v in words[1:]]
        else:
            raise ValueError(f"unexpected line of main.c: {line!r}")
    if final is None or set(rows) != {"X", "Xdot", "theta_hat"}:
        raise ValueError(f"main.c output incomplete:\n{text}")
    return MainOutput(ticks, int(final["step"]), int(final["status"]), float(final["t"]),
                      rows["X"], rows["Xdot"], rows["theta_hat"])


@dataclass
class Measured:
    calls: int
    insn_mean: int
    insn_max: int
    stack: int


@dataclass
class DistributeRun:
    """footprint.c's ``distribute`` line: the most active-set iterations seen, the bound
    (prm_distribute_max_iterations), the most limits active at a solution, infeasible
    problems."""
    iterations_max: int
    bound: int
    active_max: int
    failed: int


def parse_distribute(text: str) -> DistributeRun | None:
    """The ``distribute`` line of footprint.elf's output (None if it has none).

    >>> parse_distribute("distribute iterations_max 1 bound 18 active_max 2 failed 0")
    DistributeRun(iterations_max=1, bound=18, active_max=2, failed=0)
    """
    for line in text.splitlines():
        w = line.split()
        if w and w[0] == "distribute":
            f = dict(zip(w[1::2], w[2::2]))
            return DistributeRun(int(f["iterations_max"]), int(f["bound"]),
                                 int(f["active_max"]), int(f["failed"]))
    return None


def parse_footprint(text: str) -> tuple[int, dict[str, Measured], int]:
    """(instructions per SysTick tick, entries by name, final status) of footprint.elf."""
    per_tick, entries, status = None, {}, None
    for line in text.splitlines():
        w = line.split()
        if w[:2] == ["calibration", "insn_per_tick"]:
            per_tick = int(w[2])
        elif w and w[0] == "entry":
            f = dict(zip(w[2::2], w[3::2]))
            entries[w[1]] = Measured(int(f["calls"]), int(f["insn_mean"]), int(f["insn_max"]),
                                     int(f["stack"]))
        elif w[:2] == ["done", "status"]:
            status = int(w[2])
    if per_tick is None or status is None:
        raise ValueError(f"footprint.elf output incomplete:\n{text}")
    return per_tick, entries, status


# -- the image: functions, call graph, frames ------------------------------------------------

@dataclass
class Function:
    name: str
    address: int
    size: int
    frame: int = 0                    # bytes the prologue reserves
    dynamic: bool = False             # adjusts sp by a register (not bounded statically)
    calls: set[int] = field(default_factory=set)  # addresses of called functions
    indirect: bool = False            # calls through a register
    f64: bool = False                 # executes double-precision FPU instructions


_REGLIST = re.compile(r"\{([^}]*)\}")


def _count_regs(text: str) -> int:
    n = 0
    for part in _REGLIST.search(text)[1].split(","):
        part = part.strip()
        if "-" in part:
            a, b = part.split("-")
            n += int(b[1:]) - int(a[1:]) + 1
        elif part:
            n += 1
    return n


def _prologue_bytes(mnemonic: str, operands: str) -> int | None:
    """Stack bytes one instruction reserves (push, vpush, sub sp), None for any other."""
    if mnemonic in ("push", "push.w") or (mnemonic in ("stmdb", "stmdb.w")
                                          and operands.startswith("sp!")):
        return 4 * _count_regs(operands)
    if mnemonic == "vpush" or (mnemonic == "vstmdb" and operands.startswith("sp!")):
        size = 8 if re.search(r"\{\s*d", operands) else 4
        return size * _count_regs(operands)
    m = re.fullmatch(r"sp, (?:sp, )?#(\d+).*", operands)
    if mnemonic in ("sub", "sub.w", "subw") and m:
        return int(m[1])
    return None


def analyse(elf: Path) -> dict[int, Function]:
    """Every function of an image with its frame, callees and instruction classes."""
    nm = _run([CROSS + "nm", "-S", "-n", "--defined-only", str(elf)])
    if nm.returncode:
        raise RuntimeError(nm.stderr)
    funcs: dict[int, Function] = {}
    for line in nm.stdout.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2] in "tTwW" and int(parts[1], 16) > 0:
            addr = int(parts[0], 16) & ~1
            funcs.setdefault(addr, Function(parts[3], addr, int(parts[1], 16)))
    starts = sorted(funcs)
    dump = _run([CROSS + "objdump", "-d", "--no-show-raw-insn", str(elf)])
    if dump.returncode:
        raise RuntimeError(dump.stderr)
    current = None
    line_re = re.compile(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$")
    for line in dump.stdout.splitlines():
        m = re.match(r"^([0-9a-f]+) <(.+)>:$", line)
        if m:
            current = funcs.get(int(m[1], 16))
            continue
        m = line_re.match(line)
        if not m or current is None:
            continue
        mnemonic, operands = m[2], m[3].split("@")[0].strip()
        # gcc schedules the prologue into the body and shrink-wraps it behind early exits:
        # every push and stack decrement of the function counts (one prologue per function).
        size = _prologue_bytes(mnemonic, operands)
        if size is not None:
            current.frame += size
            continue
        if ".f64" in mnemonic:
            current.f64 = True
        if re.fullmatch(r"(sub|add)(\.w)?", mnemonic) and re.match(r"sp, sp, r\d", operands):
            current.dynamic = True
        target = re.match(r"([0-9a-f]+) <([^>]+)>", operands)
        if re.fullmatch(r"b(l|lx)?(eq|ne|cs|cc|mi|pl|vs|vc|hi|ls|ge|lt|gt|le)?(\.[wn])?",
                        mnemonic) and target:
            addr = int(target[1], 16)
            callee = funcs.get(addr)
            if callee is not None and callee is not current:
                current.calls.add(addr)
            elif callee is None and not current.address <= addr < current.address + \
                    current.size:
                # a branch into the middle of another function (shared tails): that function
                owner = max((s for s in starts if s <= addr), default=None)
                if owner is not None and funcs[owner] is not current:
                    current.calls.add(owner)
        elif mnemonic in ("blx", "bx") and re.fullmatch(r"r\d+|ip", operands):
            current.indirect = True
    return funcs


def by_name(funcs: dict[int, Function], name: str) -> Function:
    found = [f for f in funcs.values() if f.name == name]
    if len(found) != 1:
        raise KeyError(f"{name}: {len(found)} functions of that name in the image")
    return found[0]


def reachable(funcs: dict[int, Function], roots: list[str]) -> dict[int, Function]:
    todo = [by_name(funcs, r).address for r in roots]
    seen: dict[int, Function] = {}
    while todo:
        addr = todo.pop()
        if addr in seen:
            continue
        seen[addr] = funcs[addr]
        todo.extend(funcs[addr].calls)
    return seen


def worst_stack(funcs: dict[int, Function], root: str) -> tuple[int, list[str], bool]:
    """(bytes, deepest call chain, bounded) from root: the largest sum of frames along a
    call chain (a tail call counts as a call: an upper bound). bounded is False if a
    recursion, an indirect call or a dynamic frame was found on the way."""
    memo: dict[int, tuple[int, list[str]]] = {}
    bounded = [True]

    def visit(addr: int, path: set[int]) -> tuple[int, list[str]]:
        if addr in memo:
            return memo[addr]
        f = funcs[addr]
        if f.indirect or f.dynamic:
            bounded[0] = False
        best, chain = 0, []
        for c in sorted(f.calls):
            if c in path:
                bounded[0] = False
                continue
            depth, sub = visit(c, path | {c})
            if depth > best:
                best, chain = depth, sub
        memo[addr] = (f.frame + best, [f.name] + chain)
        return memo[addr]

    start = by_name(funcs, root).address
    depth, chain = visit(start, {start})
    return depth, chain, bounded[0]


def soft_double(funcs: dict[int, Function], roots: list[str]) -> dict[str, list[str]]:
    """What in the reach of roots computes in double: soft-float helper calls, double libm
    calls and double-precision FPU instructions (function names by kind)."""
    reach = reachable(funcs, roots)
    names = sorted({f.name for f in reach.values()})
    return {
        "soft_float": [n for n in names if SOFT_DOUBLE.match(n)],
        "double_libm": [n for n in names if n in LIBM_DOUBLE],
        "f64_instructions": sorted({f.name for f in reach.values() if f.f64}),
        "indirect_calls": sorted({f.name for f in reach.values() if f.indirect}),
    }


def stack_usage_files(directory: Path) -> dict[str, int]:
    """name -> static bytes of gcc's -fstack-usage files (.su) under a directory."""
    out: dict[str, int] = {}
    for su in directory.rglob("*.su"):
        for line in su.read_text().splitlines():
            where, size, _kind = line.rsplit("\t", 2)
            out[where.rsplit(":", 1)[-1]] = int(size)
    return out


def entry_image(lib: Path, cpu: str, entry: str, out: Path) -> tuple[int, int]:
    """(flash, RAM) bytes of what entry reaches: a link of the library and its C library
    with entry as the only root (--gc-sections keeps nothing else)."""
    res = _run([CROSS + "gcc", *CPUS[cpu]["flags"].split(), "-nostartfiles", "-T",
                str(HERE / "mps2.ld"), "-Wl,--gc-sections", f"-Wl,--entry={entry}",
                f"-Wl,--undefined={entry}", "-o", str(out), str(lib), "-lm", "-lc", "-lgcc"])
    if res.returncode:
        raise RuntimeError(res.stderr)
    size = _run([CROSS + "size", "-A", str(out)])
    sections = {}
    for line in size.stdout.splitlines():
        w = line.split()
        if len(w) == 3 and w[1].isdigit():
            sections[w[0]] = int(w[1])
    flash = sum(v for k, v in sections.items() if k in (".text", ".ARM.exidx", ".data"))
    ram = sections.get(".data", 0) + sections.get(".bss", 0)
    return flash, ram


def struct_sizes(kit: Path, cpu: str, out: Path) -> dict[str, int]:
    """sizeof of the caller-owned structs, single precision, for the target (read from an
    object's constant data: no run needed)."""
    names = ("prm_model", "prm_controller_params", "prm_controller_state",
             "prm_controller_signals", "prm_trajectory")
    src = out.with_suffix(".c")
    src.write_text('#include "prm_control.h"\n' + "".join(
        f"const unsigned long size_{n} = sizeof({n});\n" for n in names))
    obj = out.with_suffix(".o")
    res = _run([CROSS + "gcc", *CPUS[cpu]["flags"].split(), "-DPRM_SINGLE", f"-I{kit}", "-c",
                str(src), "-o", str(obj)])
    if res.returncode:
        raise RuntimeError(res.stderr)
    dump = _run([CROSS + "objdump", "-s", "-j", ".rodata", str(obj)]).stdout
    words = []
    for line in dump.splitlines():
        m = re.match(r"^ [0-9a-f]{4} ((?:[0-9a-f]{8} ?){1,4})", line)
        if m:
            words += [int.from_bytes(bytes.fromhex(w), "little") for w in m[1].split()]
    syms = _run([CROSS + "nm", "-n", str(obj)]).stdout.split("\n")
    order = [s.split()[-1].removeprefix("size_") for s in syms if "size_" in s]
    return dict(zip(order, words))


# -- the instruction mix of one period, and a cycle estimate ---------------------------------

def trace(elf: Path, cpu: str, log: Path, timeout: float = 300) -> list[tuple[int, str]]:
    """The executed instructions (address, function) of a run: QEMU with one instruction per
    translation block (-singlestep) logging each block it executes (-d exec,nochain)."""
    version = re.search(r"version (\d+)\.(\d+)", _run([QEMU, "--version"]).stdout)
    one = ("-one-insn-per-tb" if version and (int(version[1]), int(version[2])) >= (8, 1)
           else "-singlestep")  # renamed in QEMU 8.1
    res = _run([QEMU, "-M", CPUS[cpu]["machine"], one, "-d", "exec,nochain", "-D",
                str(log), "-nographic", "-monitor", "none", "-serial", "none",
                "-semihosting-config", "enable=on,target=native", "-kernel", str(elf)],
               timeout=timeout)
    if res.returncode:
        raise RuntimeError(f"{elf}: exit {res.returncode}\n{res.stdout}{res.stderr}")
    out = []
    for line in log.read_text().splitlines():
        if line.startswith("Trace "):
            w = line.split()
            out.append((int(w[3].strip("[").split("/")[1], 16), w[-1]))
    return out


def instructions(elf: Path) -> dict[int, tuple[str, str, int]]:
    """address -> (mnemonic, operands, bytes) of every instruction of an image."""
    dump = _run([CROSS + "objdump", "-d", str(elf)]).stdout
    out = {}
    for line in dump.splitlines():
        m = re.match(r"^\s*([0-9a-f]+):\t([0-9a-f ]+?)\s*\t(\S+)\s*(.*)$", line)
        if m:
            out[int(m[1], 16)] = (m[3], m[4].split(";")[0].split("@")[0].strip(),
                                  len(m[2].replace(" ", "")) // 2)
    return out


def segments(executed: list[tuple[int, str]], marker: str) -> list[list[int]]:
    """The addresses executed between pairs of calls of a marker function."""
    out, current, inside, last = [], [], False, None
    for addr, func in executed:
        if func == marker:
            if last != marker:
                if inside:
                    out.append(current)
                inside, current = not inside, []
            last = func
            continue
        last = func
        if inside:
            current.append(addr)
    return out


_LOADSTORE = re.compile(r"^(v?ldr|v?str)")


def m4_cycles(path: list[int], insns: dict[int, tuple[str, str, int]]) -> tuple[int, Counter]:
    """Cycles of an executed instruction sequence by the Cortex-M4 TRM's timings, with zero
    wait states: single-cycle ALU and FPU arithmetic; vdiv, vsqrt 14; fused and chained
    multiply-adds 3; loads and stores 2, 1 when they follow another; load/store multiple
    1 + N; taken branches 3 (1 + a refill of 2), not taken 1; mla/mls 2, sdiv/udiv 7.
    Also the count per instruction class."""
    total, classes, prev_ls = 0, Counter(), False
    for i, addr in enumerate(path):
        mnemonic, operands, size = insns[addr]
        base = re.sub(r"(\.[wn])$", "", mnemonic)
        nxt = path[i + 1] if i + 1 < len(path) else None
        taken = nxt is not None and nxt != addr + size
        ls = bool(_LOADSTORE.match(base)) and "sp!" not in operands
        if base.startswith(("vdiv", "vsqrt")):
            cost, cls = 14, "vdiv/vsqrt"
        elif base.startswith(("vmla", "vmls", "vnmla", "vnmls", "vfma", "vfms", "vfnm")):
            cost, cls = 3, "fp multiply-add"
        elif base.startswith(("vpush", "vpop", "vldm", "vstm", "push", "pop", "ldm", "stm")):
            regs = _count_regs(operands) if "{" in operands else 1
            cost, cls = 1 + regs, "load/store multiple"
            if base.startswith("pop") and "pc" in operands:
                cost += 2
        elif ls:
            cost, cls = (1 if prev_ls else 2), "load/store"
            if base.startswith(("ldrd", "strd")):
                cost += 1
        elif base.startswith("v"):
            cost, cls = 1, "fp arithmetic/move"
        elif re.fullmatch(r"(b|bl|blx|bx|cbz|cbnz)(eq|ne|cs|cc|hs|lo|mi|pl|vs|vc|hi|ls|ge|lt|"
                          r"gt|le|al)?", base):
            cost, cls = (3 if taken or base in ("bl", "blx", "bx") else 1), "branch"
        elif base.startswith(("mla", "mls")):
            cost, cls = 2, "integer"
        elif base.startswith(("sdiv", "udiv")):
            cost, cls = 7, "integer"
        else:
            cost, cls = 1, "integer"
        total += cost
        classes[cls] += 1
        prev_ls = ls
    return total, classes


@dataclass
class Mix:
    instructions: int          # per period (mean over the traced periods)
    classes: dict[str, int]    # per period
    m4_cycles: int             # per period, Cortex-M4 TRM timings, zero wait states


def controller_mix(out: Path, cpu: str) -> Mix:
    """The instruction mix of one controller period (prm_trajectory_eval +
    prm_controller_step), from a trace of footprint_mix.elf."""
    elf = out / "footprint_mix.elf"
    executed = trace(elf, cpu, out / "mix.log")
    insns = instructions(elf)
    runs = [segments(executed, "mix_step"), segments(executed, "mix_trajectory")]
    n = len(runs[0])
    if n == 0 or len(runs[1]) != n:
        raise RuntimeError(f"{elf}: no traced periods")
    cycles, classes, count = 0, Counter(), 0
    for segs in runs:
        for path in segs:
            c, k = m4_cycles(path, insns)
            cycles += c
            classes.update(k)
            count += len(path)
    (out / "mix.log").unlink()
    return Mix(round(count / n), {k: round(v / n) for k, v in classes.items()},
               round(cycles / n))


# -- the whole measurement ------------------------------------------------------------------

@dataclass
class CpuResult:
    cpu: str
    build: subprocess.CompletedProcess
    scenario: MainOutput | None = None
    scenario_run: subprocess.CompletedProcess | None = None
    per_tick: int = 0
    measured: dict[str, Measured] = field(default_factory=dict)
    footprint_status: int = -1
    flash: dict[str, tuple[int, int]] = field(default_factory=dict)
    stack: dict[str, tuple[int, list[str], bool]] = field(default_factory=dict)
    double: dict[str, list[str]] = field(default_factory=dict)
    double_simulate: dict[str, list[str]] = field(default_factory=dict)
    structs: dict[str, int] = field(default_factory=dict)
    library_ram: int = -1
    mix: Mix | None = None
    funcs: dict[int, Function] = field(default_factory=dict)
    distribute: DistributeRun | None = None


def measure_cpu(kit: Path, cpu: str, out: Path, full: bool = True) -> CpuResult:
    """Build, run the scenario and the footprint program, analyse the footprint image; full:
    also flash per entry point, the stack bound of each and the struct sizes."""
    r = CpuResult(cpu, build(kit, cpu, out))
    if r.build.returncode:
        return r
    r.scenario_run = qemu(out / "scenario.elf", cpu)
    if r.scenario_run.returncode == 0:
        r.scenario = parse_main(r.scenario_run.stdout)
    fp = qemu(out / "footprint.elf", cpu, icount=True)
    r.per_tick, r.measured, r.footprint_status = parse_footprint(fp.stdout)
    r.distribute = parse_distribute(fp.stdout)
    r.funcs = analyse(out / "footprint.elf")
    r.double = soft_double(r.funcs, list(CONTROLLER_PATH))
    r.double_simulate = soft_double(r.funcs, ["prm_simulate"])
    r.library_ram = library_static_ram(out / "lib" / "libprm.a")
    if full:
        for name, _ in ENTRY_POINTS:
            r.stack[name] = worst_stack(r.funcs, name)
            r.flash[name] = entry_image(out / "lib" / "libprm.a", cpu, name,
                                        out / f"entry_{name}.elf")
        r.flash["controller path"] = _controller_path_image(out, cpu)
        r.mix = controller_mix(out, cpu)
        r.structs = struct_sizes(kit, cpu, out / "sizes")
    return r


def library_static_ram(lib: Path) -> int:
    """Bytes of .data and .bss in the library's own objects (globals: none expected)."""
    res = _run([CROSS + "size", "-t", str(lib)])
    if res.returncode:
        raise RuntimeError(res.stderr)
    total = res.stdout.strip().splitlines()[-1].split()
    return int(total[1]) + int(total[2])


def _controller_path_image(out: Path, cpu: str) -> tuple[int, int]:
    """Flash and RAM of the three controller-path functions together."""
    res = _run([CROSS + "gcc", *CPUS[cpu]["flags"].split(), "-nostartfiles", "-T",
                str(HERE / "mps2.ld"), "-Wl,--gc-sections", "-Wl,--entry=prm_controller_step",
                *[f"-Wl,--undefined={n}" for n in CONTROLLER_PATH], "-o",
                str(out / "entry_controller_path.elf"), str(out / "lib" / "libprm.a"), "-lm",
                "-lc", "-lgcc"])
    if res.returncode:
        raise RuntimeError(res.stderr)
    size = _run([CROSS + "size", "-A", str(out / "entry_controller_path.elf")]).stdout
    sections = {w[0]: int(w[1]) for w in (ln.split() for ln in size.splitlines())
                if len(w) == 3 and w[1].isdigit()}
    return (sections.get(".text", 0) + sections.get(".ARM.exidx", 0) + sections.get(".data", 0),
            sections.get(".data", 0) + sections.get(".bss", 0))


def measure_all(out: Path, config_path: Path | None = None
                ) -> tuple[dict[str, CpuResult], MainOutput, Path]:
    kit = export_kit(out / "kit", config_path)
    host = out / "host_float"
    with concurrent.futures.ThreadPoolExecutor(3) as pool:
        jobs = {cpu: pool.submit(measure_cpu, kit, cpu, out / cpu) for cpu in CPUS}
        hb = build_host_float(kit, host)
        if hb.returncode:
            raise RuntimeError(hb.stderr)
        host_run = _run([str(host)], timeout=120)
        results = {cpu: job.result() for cpu, job in jobs.items()}
    return results, parse_main(host_run.stdout), kit


def relative(got: list[float], want: list[float]) -> float:
    """max |got - want| / max |want| over a vector."""
    scale = max(abs(w) for w in want) or 1.0
    return max(abs(g - w) for g, w in zip(got, want)) / scale


def distribute_lines(m4: CpuResult, m7: CpuResult) -> list[str]:
    """The table's row of the active set forced, and the worst cases of the distribution."""
    a4 = m4.measured.get("prm_distribute_active_set")
    a7 = m7.measured.get("prm_distribute_active_set")
    c4, d = m4.measured.get("prm_distribute"), m4.distribute
    if a4 is None or a7 is None or c4 is None or d is None:
        return []
    return [
        f"| `prm_distribute` (active set forced) | the same with `method = "
        f"PRM_DISTRIBUTE_ACTIVE_SET` | (as above) | (as above) | {a4.insn_mean:,} / "
        f"{a7.insn_mean:,} ({a4.insn_max:,} / {a7.insn_max:,}) |",
        "",
        f"- **Force distribution, worst case**: over {c4.calls} problems of the scenario "
        f"(limits around the pseudo-inverse's efforts, a preload beyond them; up to "
        f"{d.active_max} limits active, {d.failed} infeasible), `prm_distribute` took at most "
        f"{c4.insn_max:,} instructions on the M4F. For a null space of dimension k <= 1 it "
        "is the closed form, the same operations for every input but the clamping's "
        "branches: that maximum is its worst case. The active set, forced, took at most "
        f"{a4.insn_max:,} with {d.iterations_max} iterations seen of its bound of "
        f"{d.bound} (`prm_distribute_max_iterations()`); its worst case is bounded by the "
        "bound times the cost of one iteration (docs/redundancy.md).",
    ]


def _kib(n: int) -> str:
    return f"{n / 1024:.1f} KiB"


def _worst(results: dict[str, CpuResult], host: MainOutput, name: str) -> float:
    return max(relative(getattr(r.scenario, name), getattr(host, name)) for r in results.values())


def table(results: dict[str, CpuResult], host: MainOutput, robot: str = "the built-in robot",
          scenario: str = "the paper scenario") -> str:
    """The footprint section of EMBEDDING.md (Markdown), of one robot."""
    m4, m7 = results["m4"], results["m7"]
    run = scenario if robot == "the built-in robot" else f"the scenario of {scenario}"
    gcc = _run([CROSS + "gcc", "-dumpversion"]).stdout.strip()
    qemu_version = _run([QEMU, "--version"]).stdout.splitlines()[0].split("version")[-1]
    lines = [
        f"Measured with arm-none-eabi-gcc {gcc} -O2 (newlib), QEMU {qemu_version.strip()}, for "
        f"{robot} in single precision: Cortex-M4F `" + CPUS["m4"]["flags"] + "`, "
        "Cortex-M7 `" + CPUS["m7"]["flags"] + "` (`python firmware/measure.py"
        + ("" if robot == "the built-in robot" else f" --config {scenario}")
        + "` repeats it).",
        "",
        "| entry point | what | flash M4F / M7 | worst stack M4F (static / painted) | "
        "instructions per call M4F / M7 (mean, max) |",
        "| --- | --- | --- | --- | --- |",
    ]
    measured_name = {"prm_k_plant_acceleration": "prm_k_plant_acceleration",
                     "prm_simulate": "prm_simulate_period"}
    for name, what in ENTRY_POINTS:
        f4, f7 = m4.flash[name][0], m7.flash[name][0]
        st, _, bounded = m4.stack[name]
        meas = m4.measured.get(measured_name.get(name, name))
        meas7 = m7.measured.get(measured_name.get(name, name))
        painted = f"{meas.stack} B" if meas else "-"
        insn = (f"{meas.insn_mean:,} / {meas7.insn_mean:,} ({meas.insn_max:,} / "
                f"{meas7.insn_max:,})" if meas and meas7 else "-")
        if name == "prm_simulate":
            insn = (f"{meas.insn_mean:,} / {meas7.insn_mean:,} per period" if meas and meas7
                    else "-")
        lines.append(f"| `{name}` | {what} | {_kib(f4)} / {_kib(f7)} | "
                     f"{st}{'' if bounded else '+'} B / {painted} | {insn} |")
    lines += distribute_lines(m4, m7)
    cp4, cp7 = m4.flash["controller path"], m7.flash["controller path"]
    plant = m4.measured["plant_rk4_period"], m7.measured["plant_rk4_period"]
    step = m4.measured["prm_controller_step"], m7.measured["prm_controller_step"]
    traj = m4.measured["prm_trajectory_eval"], m7.measured["prm_trajectory_eval"]
    s = m4.structs
    lines += [
        "",
        f"- **Controller path** (`prm_controller_init`, `prm_controller_step`, "
        f"`prm_trajectory_eval`, with the libm and libgcc functions they reach): "
        f"{_kib(cp4[0])} flash on the M4F, {_kib(cp7[0])} on the M7. Static RAM: "
        f"{m4.library_ram} B of the library's own (no globals); what it reaches of newlib "
        f"has {cp4[1]} B (its reentrancy structure, for errno: sqrtf's error path), which a "
        f"firmware with newlib has anyway. The rest of the RAM is the caller's structs (single "
        f"precision: `prm_model` {s['prm_model']} B, `prm_controller_params` "
        f"{s['prm_controller_params']} B, `prm_controller_state` "
        f"{s['prm_controller_state']} B, `prm_trajectory` {s['prm_trajectory']} B, "
        f"`prm_controller_signals` {s['prm_controller_signals']} B) and the stack.",
        "- **No double precision on the controller path**: in the M4F image, what "
        "`prm_controller_step`, `prm_controller_init` and `prm_trajectory_eval` reach "
        "calls no double-precision soft-float routine (`__aeabi_d*`, `__aeabi_f2d`, ...), "
        "no double libm function and executes no `.f64` instruction; the same holds in the M7 "
        "image. (With `-mfpu=fpv5-d16`, the double-precision FPU of e.g. an STM32H7, newlib's "
        "multilib for it has sinf/cosf that compute in double and call the soft-float "
        "`__aeabi_l2d` in their large-argument reduction: hence `fpv5-sp-d16` here, which "
        "runs on any M7.) The simulator "
        "`prm_simulate` does use double, for its disturbance generator "
        "(`prm_random_uniform`: " + ", ".join(f"`{n}`" for n in
                                                m4.double_simulate["soft_float"]) + ").",
        f"- **Emulated run**: 1 s of {run} (`main.c`: controller and plant in "
        "float, 10,000 periods, every one `PRM_OK`) ends on the M4F and the M7 boards within "
        + ", ".join(f"{_worst(results, host, k):.1e} ({k})" for k in ("X", "Xdot", "theta_hat"))
        + " (relative) of the host's float build of the same sources (x86-64 gcc -O2).",
        "- **Stack**: static = the deepest chain of frames in the image's call graph (each "
        "function's prologue; for the library's own functions this equals gcc's "
        "`-fstack-usage`), an upper bound; painted = the deepest word overwritten below the "
        "caller's stack pointer during the calls of the footprint run (includes a small "
        "wrapper frame).",
        "- **Instructions**: counted by QEMU (`-icount shift=0`: one instruction per ns of "
        "virtual time; SysTick at the 25 MHz processor clock, calibrated to "
        f"{m4.per_tick} instructions per tick) over {step[0].calls} periods of the scenario "
        "(the checked API every 20th period). QEMU counts instructions, not cycles.",
        "",
        f"**What this means for a {LOOP_HZ // 1000}-kHz loop: estimates from instruction "
        "counts, not cycle measurements.** One period of the controller, "
        "`prm_trajectory_eval` + `prm_controller_step`, is "
        f"{traj[0].insn_mean + step[0].insn_mean:,} instructions on the M4F and "
        f"{traj[1].insn_mean + step[1].insn_mean:,} on the M7. Cycles are estimated from the "
        "instructions one period executes (an instruction trace of QEMU, `-singlestep -d "
        "exec`, of a few periods of the footprint program): on the M4F with the Cortex-M4 "
        "TRM's timings at zero wait states (FPU arithmetic 1 cycle, `vdiv`/`vsqrt` 14, fused "
        "multiply-add 3, loads and stores 2 or 1 when pipelined, taken branches 3); on the "
        "dual-issue M7 between 0.5 (best case) and 1 cycle per instruction, `vdiv`/`vsqrt` "
        "at 14.",
        "",
        "| target | cycles per 100 us | instructions | of them vdiv/vsqrt, loads/stores | "
        "estimated cycles | estimated time | share of a 10-kHz period |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    shares = {}
    for cpu in ("m4", "m7"):
        r = results[cpu]
        mix = r.mix
        mhz = CPUS[cpu]["clock_mhz"]
        budget = mhz * 1_000_000 // LOOP_HZ
        div = mix.classes.get("vdiv/vsqrt", 0)
        ls = mix.classes.get("load/store", 0) + mix.classes.get("load/store multiple", 0)
        if cpu == "m4":
            lo = hi = mix.m4_cycles
            cycles = f"{lo:,} ({lo / mix.instructions:.2f} per instruction)"
            time = f"{lo / mhz:.0f} us"
        else:
            lo = round(14 * div + 0.5 * (mix.instructions - div))
            hi = 14 * div + (mix.instructions - div)
            cycles = f"{lo:,} to {hi:,}"
            time = f"{lo / mhz:.0f} to {hi / mhz:.0f} us"
        shares[cpu] = (100 * lo / budget, 100 * hi / budget)
        share = (f"{shares[cpu][0]:.0f} %" if lo == hi else
                 f"{shares[cpu][0]:.0f} to {shares[cpu][1]:.0f} %")
        lines.append(f"| {CPUS[cpu]['name']} at {mhz} MHz | {budget:,} | {mix.instructions:,} | "
                     f"{div}, {ls:,} | {cycles} | {time} | {share} |")
    m4_share = shares["m4"][0]
    m4_div = results["m4"].mix.classes.get("vdiv/vsqrt", 0)
    m4_div_share = 100 * 14 * m4_div / results["m4"].mix.m4_cycles
    verdict = ("**10 kHz does not fit**" if m4_share >= 100 else
               "**10 kHz does not fit** with room for the drivers" if m4_share >= 70 else
               f"10 kHz fits, with {100 - m4_share:.0f} % of the period left")
    lines += [
        "",
        f"- **Cortex-M4F at 168 MHz**: the controller alone needs about {m4_share:.0f} % of a "
        "10-kHz period even from zero-wait-state memory (from flash at 168 MHz, with 5 wait "
        f"states and mostly 32-bit FPU instructions, it can only be slower): {verdict}. "
        "At 5 kHz it takes about "
        f"{m4_share / 2:.0f} %, at 2 kHz {m4_share / 5:.0f} %. The divisions and square roots "
        f"take {m4_div} per period at 14 cycles, {m4_div_share:.0f} % of the estimate (the "
        "emitter shares one reciprocal among the divisions by one value). "
        "Measure on the board (`DWT->CYCCNT`) before fixing the rate.",
        f"- **Cortex-M7 at 480 MHz**: {shares['m7'][0]:.0f} to {shares['m7'][1]:.0f} % of a "
        "10-kHz period with code and data in TCM or cache: "
        + ("10 kHz fits." if shares["m7"][1] < 100 else "10 kHz does not fit."
           if shares["m7"][0] >= 100 else "10 kHz may not fit."),
        f"- The plant stand-in of `main.c` (RK4, four plant evaluations) costs "
        f"{plant[0].insn_mean:,} instructions per period on the M4F: simulating the robot on "
        "the target is for testing, not for a real-time loop.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=None, help="build folder (default: temporary)")
    ap.add_argument("--write", action="store_true", help=f"store the table in {FOOTPRINT_MD}")
    ap.add_argument("--config", type=Path, default=None,
                    help="measure the robot of this configuration (e.g. "
                         "examples/robots/3rps_config.toml); default the built-in robot")
    args = ap.parse_args(argv)
    if args.config is not None and args.write:
        print(f"error: --write stores the built-in robot's table ({FOOTPRINT_MD}); leave it "
              "out with --config", file=sys.stderr)
        return 2
    if args.config is not None and not args.config.is_file():
        print(f"error: --config {args.config}: no such file", file=sys.stderr)
        return 2
    missing = missing_tools()
    if missing:
        print(f"missing: {', '.join(missing)}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="prm-firmware-") as tmp:
        out = args.out or Path(tmp)
        try:
            results, host, kit = measure_all(out, args.config)
        except ValueError as exc:  # a bad configuration (ConfigError, DescriptionError)
            print(f"error: {exc}", file=sys.stderr)
            return 2
        for cpu, r in results.items():
            if r.build.returncode:
                print(f"{cpu}: build failed\n{r.build.stdout}{r.build.stderr}", file=sys.stderr)
                return 1
            if r.scenario is None:
                print(f"{cpu}: scenario failed\n{r.scenario_run.stdout}", file=sys.stderr)
                return 1
            print(f"{cpu}: scenario status {r.scenario.status} step {r.scenario.step}; "
                  f"relative to the host float build: X "
                  f"{relative(r.scenario.X, host.X):.2e}, Xdot "
                  f"{relative(r.scenario.Xdot, host.Xdot):.2e}, theta_hat "
                  f"{relative(r.scenario.theta_hat, host.theta_hat):.2e}; controller path "
                  f"double: {r.double}")
        if args.config is None:
            text = table(results, host)
        else:
            text = table(results, host, f"the {robot_name(kit)}", str(args.config))
        print(text)
        if args.write:
            FOOTPRINT_MD.write_text(text)
            print(f"wrote {FOOTPRINT_MD}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
