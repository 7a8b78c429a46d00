"""The layers of the C: basics (prm_real.h, prm_prefix.h) -> emitted C (generated/) ->
hand-written C (runtime/c, the kit's templates, fuzzer, firmware, examples).

Emitted C may include only emitted headers and the basics, so that no generated file sits
above hand-written code; the include graph of all of it has no cycle. The batch loops, which
call the checked API, are therefore hand-written (runtime/c/prm_batch.c); their declarations
and row strides are checked here against the table the binding reads (codegen/signatures.py).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from prm_sync import config
from prm_sync.codegen import generate
from prm_sync.codegen.signatures import Signature, signatures

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "generated"
C_DIR = ROOT / "runtime" / "c"
#: Hand-written headers the emitted C may include: the scalar type, restrict, PRM_KERNEL,
#: PRM_LANES and the symbol prefix; nothing of the API.
BASICS = frozenset({"prm_real.h", "prm_prefix.h"})
_INCLUDE = re.compile(r'^[ \t]*#[ \t]*include[ \t]*"([^"]+)"', re.M)


def includes(text: str) -> list[str]:
    """The quoted #include names of a C file (system <...> includes are not the project's)."""
    return _INCLUDE.findall(re.sub(r"/\*.*?\*/", "", text, flags=re.S))


def hand_written_files() -> dict[str, str]:
    """name -> text of every hand-written C file of the project (templates without .in; the
    texts of two versions of one file, joined)."""
    files: dict[str, str] = {}
    sources = [*C_DIR.glob("*.[ch]"), *(ROOT / "fuzz").glob("*.c"),
               *(ROOT / "firmware").glob("*.c"), *(ROOT / "examples").glob("*.c"),
               *(ROOT / "runtime" / "ext").glob("*.c")]
    templates = [p for p in (ROOT / "runtime" / "templates").glob("*.in")
                 if p.name[:-3].endswith((".c", ".h"))]
    for path in sources + templates:
        # The kit's prm_prefix.h.in replaces runtime/c/prm_prefix.h: check both versions.
        name = path.name.removesuffix(".in")
        files[name] = files.get(name, "") + path.read_text()
    return files


def layer_violations(emitted: dict[str, str], hand: dict[str, str]) -> list[str]:
    """Every broken rule of the layering, as a message (none: the layers hold).

    emitted and hand map file names to texts; an include must name a file of either (or a
    system header, with <...>), emitted files include only emitted ones and BASICS, the
    basics only basics, and the graph has no cycle.
    """
    known = set(emitted) | set(hand)
    graph = {name: includes(text) for name, text in {**hand, **emitted}.items()}
    errors = []
    for name, deps in graph.items():
        for dep in deps:
            if dep not in known:
                errors.append(f"{name} includes {dep}, which is no file of the project")
            elif name in emitted and dep not in emitted and dep not in BASICS:
                errors.append(f"{name} (emitted) includes the hand-written {dep}")
            elif name in BASICS and dep not in BASICS:
                errors.append(f"{name} (basic) includes {dep}")
    state: dict[str, int] = {}  # 1: on the path, 2: done

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for dep in graph.get(node, []):
            if state.get(dep) == 1:
                errors.append("include cycle: " + " -> ".join(path[path.index(dep):] + [dep]))
            elif dep in graph and dep not in state:
                visit(dep, path + [dep])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    return errors


def emitted_files(directory: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in directory.glob("*.[ch]")}


def test_the_checker_finds_an_upward_include_and_a_cycle():
    hand = {"prm.h": '#include "prm_real.h"\n#include "prm_config.h"\n',
            "prm_real.h": '#include "prm_prefix.h"\n', "prm_prefix.h": "",
            "a.h": '#include "b.h"\n', "b.h": '#include "a.h"\n'}
    emitted = {"prm_config.h": "", "prm_kernels.h": '#include "prm_real.h"\n',
               "prm_batch.h": '/* #include "prm.h" in a comment is no include */\n'
                              '#include <stddef.h>\n#  include "prm.h"\n'}
    errors = layer_violations(emitted, hand)
    assert errors == ["prm_batch.h (emitted) includes the hand-written prm.h",
                      "include cycle: a.h -> b.h -> a.h"]
    assert layer_violations({"x.c": '#include "missing.h"\n'}, {}) == [
        "x.c includes missing.h, which is no file of the project"]
    assert layer_violations({}, {"prm_real.h": '#include "prm.h"\n', "prm.h": ""}) == [
        "prm_real.h (basic) includes prm.h"]


def test_the_repository_c_is_layered():
    emitted = emitted_files(GENERATED)
    assert {"prm_config.h", "prm_kernels.h", "prm_lanes.h"} <= set(emitted)
    hand = hand_written_files()
    assert not set(emitted) & set(hand), "a name both emitted and hand-written"
    assert layer_violations(emitted, hand) == []


@pytest.mark.parametrize("robot", ["3rps.toml"])
def test_the_generator_writes_layered_c_for_a_description(robot):
    """Not only the committed generation: what the generator writes for another robot."""
    cfg = config.for_description(ROOT / "examples" / "robots" / robot)
    files, _ = generate.render(cfg)
    emitted = {k: v for k, v in files.items() if k.endswith((".c", ".h"))}
    assert layer_violations(emitted, hand_written_files()) == []


# -- the hand-written batch loops against the binding's table ---------------------------------

def _declaration(s: Signature) -> str:
    params = ["const prm_model *model", "long n"]
    params += [f"const prm_real *{name}" for name, _ in s.rows]
    if s.scalar_row:
        params.append(f"const prm_real *{s.scalar_row}")
    params += [f"const prm_real *{name}" for name, _ in s.shared]
    params += [f"prm_real *{name}" for name, _ in s.outputs]
    params.append("long *failed_row")
    return f"int prm_batch_{s.name}({', '.join(params)})"


def _sizes() -> dict[str, int]:
    text = (GENERATED / "prm_config.h").read_text()
    return {k: int(v) for k, v in re.findall(r"^#define (PRM_N_\w+) (\d+)", text, flags=re.M)}


def _table() -> tuple[Signature, ...]:
    n = _sizes()
    return signatures(n["PRM_N_X"], n["PRM_N_Q"], n["PRM_N_THETA"], n["PRM_N_BASE"])


def test_batch_declarations_are_those_of_the_table():
    header = re.sub(r"\s+", " ", re.sub(r"/\*.*?\*/", "", (C_DIR / "prm_batch.h").read_text(),
                                        flags=re.S))
    declared = [re.sub(r"^prm_status ", "int ", d)  # the new functions return prm_status
                for d in re.findall(r"(?:int|prm_status) prm_batch_\w+\([^)]*\)", header)]
    expected = [_declaration(s) for s in _table()]
    assert [d for d in declared if "forward_kinematics" not in d] == expected
    assert "#if PRM_HAS_POSE_FROM_ROTATION int prm_batch_pose_from_rotation(" in header


def test_batch_strides_are_the_row_sizes_of_the_table():
    n = _sizes()
    source = re.sub(r"\s+", " ", (C_DIR / "prm_batch.c").read_text())
    for s in _table():
        call = re.search(rf"(?:int|prm_status) status = prm_{s.name}\(model, ([^;]*)\);",
                         source)
        assert call is not None, s.name
        args = call.group(1).split(", ")
        per_row = [*s.rows, *s.outputs]
        strided = [a for a in args if a.endswith("* i") or a.endswith("+ i")]
        assert len(strided) == len(per_row), s.name
        for arg, (name, shape) in zip(strided, per_row):
            base, _, stride = arg.partition(" + ")
            assert base == name, (s.name, arg)
            expr = stride.removesuffix("i").rstrip(" *") or "1"
            value = eval(expr, {"__builtins__": {}}, dict(n))  # PRM_N_* arithmetic only
            assert value == math.prod(shape), (s.name, arg)
        shared = [a for a in args if a in {name for name, _ in s.shared}]
        assert shared == [name for name, _ in s.shared], s.name
