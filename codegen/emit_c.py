"""Emit flat, branch-free C99 from a CasADi SX Function's instruction list.

Each Function becomes one C function `void prm_k_<name>(inputs..., outputs...)` with dense,
row-major arrays, scalar temporaries on the stack (their count is the Function's work size),
no branches and no allocation. The scalar type is `prm_real` and every math call and literal
goes through a macro of prm_real.h, so one source builds in double and in single precision;
the pointers are PRM_RESTRICT (restrict in C99, __restrict in C++), so the header is C++ too.

One rewrite of the algorithm: divisions that share a denominator (a limb's length, a
determinant) become one reciprocal, ``r = 1 / d``, and multiplications by it. A division
costs several multiplications (on a Cortex-M4F a double one is a library call), so the
2RPU-2SPR's plant kernel goes from 75 divisions to 8 and runs about 14 % faster on x86-64;
x * (1 / d) differs from x / d by an ulp or so. CasADi itself turns x * (1 / d) back into
x / d, so the rewrite is the emitter's (`SHARE_RECIPROCALS`).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca

from .errors import CodegenError as CodegenError

_BINARY = {ca.OP_ADD: "{} + {}", ca.OP_SUB: "{} - {}", ca.OP_MUL: "{} * {}", ca.OP_DIV: "{} / {}",
           ca.OP_ATAN2: "PRM_ATAN2({}, {})"}
_UNARY = {ca.OP_NEG: "-{}", ca.OP_SQ: "{0} * {0}", ca.OP_TWICE: "{0} + {0}",
          ca.OP_INV: "PRM_LIT(1.0) / {}", ca.OP_SQRT: "PRM_SQRT({})", ca.OP_SIN: "PRM_SIN({})",
          ca.OP_COS: "PRM_COS({})", ca.OP_TAN: "PRM_TAN({})", ca.OP_FABS: "PRM_FABS({})",
          ca.OP_TANH: "PRM_TANH({})", ca.OP_SIGN: "PRM_SIGN({})"}
# Operation classes reported in the op-count comment.
_CLASS = {ca.OP_ADD: "add", ca.OP_SUB: "add", ca.OP_NEG: "add", ca.OP_TWICE: "add",
          ca.OP_MUL: "mul", ca.OP_SQ: "mul", ca.OP_DIV: "div", ca.OP_INV: "div",
          ca.OP_SQRT: "sqrt", ca.OP_SIN: "trig", ca.OP_COS: "trig", ca.OP_TAN: "trig",
          ca.OP_ATAN2: "trig", ca.OP_FABS: "add", ca.OP_TANH: "trig", ca.OP_SIGN: "add"}


@dataclass(frozen=True)
class Port:
    """One input or output of a kernel: a dense matrix, passed as a flat row-major array.

    Parameters
    ----------
    name : str
        The argument's name.
    rows, cols : int
        Its shape.

    Examples
    --------
    >>> from prm_sync.codegen.emit_c import Port
    >>> Port("M", 3, 3).describe()
    'M[9] (3x3 row-major)'
    """

    name: str
    rows: int
    cols: int

    @property
    def size(self) -> int:
        """Number of values (rows x cols)."""
        return self.rows * self.cols

    def describe(self) -> str:
        """The argument as the C comments give it, e.g. 'q[4] (4)'.

        Returns
        -------
        str

        Examples
        --------
        >>> from prm_sync.codegen.emit_c import Port
        >>> Port("q", 4, 1).describe()
        'q[4] (4)'
        """
        shape = f"{self.rows}" if self.cols == 1 else f"{self.rows}x{self.cols} row-major"
        return f"{self.name}[{self.size}] ({shape})"


@dataclass(frozen=True)
class Kernel:
    """One emitted C kernel: its name, ports, operation counts and C text.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen.emit_c import emit_kernel
    >>> from prm_sync.codegen import description, pipeline
    >>> model = pipeline.build(description.from_config(config.load()), only=("inverse_kinematics",))
    >>> k = emit_kernel(model["inverse_kinematics"])
    >>> k.name, [p.name for p in k.inputs], [p.name for p in k.outputs]
    ('prm_k_inverse_kinematics', ['X'], ['q', 's'])
    """

    name: str  # C name
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]
    ops: Counter[str]
    n_temps: int
    declaration: str
    definition: str

    @property
    def op_total(self) -> int:
        """Total arithmetic operations (add/sub, mul, div, sqrt, trig)."""
        return sum(self.ops.values())


#: Literals must be exact enough in the float build too: abs(x) within float's normal range.
FLOAT_MAX, FLOAT_MIN_NORMAL = 3.4028234663852886e38, 1.1754943508222875e-38


def c_literal(value: float) -> str:
    """A constant as an exact C literal (``PRM_LIT(...)``, so the float build gets ``f``).

    Parameters
    ----------
    value : float
        The constant.

    Returns
    -------
    str

    Raises
    ------
    CodegenError
        If the value is not finite or outside the normal range of single precision.

    Examples
    --------
    >>> from prm_sync.codegen.emit_c import c_literal
    >>> c_literal(0.5)
    'PRM_LIT(0.5)'
    """
    if not math.isfinite(value):
        raise CodegenError(f"non-finite constant {value!r} in the expression graph")
    if value != 0 and not FLOAT_MIN_NORMAL <= abs(value) <= FLOAT_MAX:
        raise CodegenError(f"constant {value!r} is outside the range of single precision "
                           f"(normal magnitudes {FLOAT_MIN_NORMAL:g} to {FLOAT_MAX:g}): the "
                           "float build would truncate it; check the configuration's geometry")
    text = repr(float(value))  # shortest string that round-trips
    return f"PRM_LIT({text})"


def _ports(f: ca.Function, inputs: bool) -> tuple[Port, ...]:
    n = f.n_in() if inputs else f.n_out()
    name = f.name_in if inputs else f.name_out
    sp = f.sparsity_in if inputs else f.sparsity_out
    return tuple(Port(name(i), sp(i).size1(), sp(i).size2()) for i in range(n))


def _row_major(sp: ca.Sparsity) -> list[int]:
    """Row-major dense index of each structural non-zero (CasADi stores column-major)."""
    rows, cols = sp.get_triplet()
    return [r * sp.size2() + c for r, c in zip(rows, cols)]


def emit_kernel(f: ca.Function, prefix: str = "prm_k_") -> Kernel:
    """Translate one SX Function into a flat, branch-free C kernel.

    One C statement per instruction of the Function's algorithm (built with common
    subexpression elimination), and one per shared reciprocal (see the module's note);
    inputs and outputs dense and row-major.

    Parameters
    ----------
    f : casadi.Function
        An SX Function.
    prefix : str, optional
        Prefix of the C name.

    Returns
    -------
    Kernel

    Raises
    ------
    CodegenError
        If f is not an SX Function, or uses an operation or constant the emitter cannot
        write.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen.emit_c import emit_kernel
    >>> from prm_sync.codegen import description, pipeline
    >>> model = pipeline.build(description.from_config(config.load()), only=("jacobian",))
    >>> k = emit_kernel(model["jacobian"])
    >>> k.op_total, k.declaration.splitlines()[-1]
    (114, 'void prm_k_jacobian(const prm_real *PRM_RESTRICT X, prm_real *PRM_RESTRICT J0);')
    """
    lines, ops, n_temps, n_recip, inputs, outputs = _statements(f, _scalar_names)
    name = prefix + f.name()
    signature = _signature(name, inputs, outputs)
    doc = _doc(f.name(), inputs, outputs, ops, n_temps)
    body = []
    for start in range(0, n_temps, 10):
        names = ", ".join(f"w{j}" for j in range(start, min(start + 10, n_temps)))
        body.append(f"  prm_real {names};")
    if n_recip:
        body.append(f"  prm_real {', '.join(f'r{j}' for j in range(n_recip))};")
    body += [f"  {lhs};" if not rhs else f"  {lhs} = {rhs};" for lhs, rhs, _ in lines]
    definition = f"{doc}\nPRM_KERNEL {signature}\n{{\n" + "\n".join(body) + "\n}\n"
    return Kernel(name, inputs, outputs, ops, n_temps, f"{doc}\n{signature};\n", definition)


def emit_lane_kernel(f: ca.Function, prefix: str = "prm_kl_") -> Kernel:
    """Translate one SX Function into a kernel that evaluates PRM_LANES points at once.

    The same statements as `emit_kernel`, in the same order (so each lane rounds exactly as
    the single-point kernel does), on arrays of PRM_LANES values: entry j of an argument of
    lane l is ``arg[j * PRM_LANES + l]``, lane innermost, and temporary j is ``w[j][l]``.
    Each stretch of arithmetic between two math calls is one loop over the lanes, whose
    statements the compiler turns into one vector instruction each (C99, no intrinsics: a
    loop of a constant trip count without calls); each math call is a loop of its own.

    Parameters
    ----------
    f : casadi.Function
        An SX Function.
    prefix : str, optional
        Prefix of the C name.

    Returns
    -------
    Kernel
        Its ports are those of one lane; n_temps counts arrays of PRM_LANES values.

    Raises
    ------
    CodegenError
        As `emit_kernel`.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen.emit_c import emit_lane_kernel
    >>> from prm_sync.codegen import description, pipeline
    >>> model = pipeline.build(description.from_config(config.load()), only=("jacobian",))
    >>> k = emit_lane_kernel(model["jacobian"])
    >>> k.declaration.splitlines()[-1]
    'void prm_kl_jacobian(const prm_real *PRM_RESTRICT X, prm_real *PRM_RESTRICT J0);'
    >>> "for (l = 0; l < PRM_LANES; ++l)" in k.definition
    True
    """
    lines, ops, n_temps, n_recip, inputs, outputs = _statements(f, _lane_names)
    name = prefix + f.name()
    signature = _signature(name, inputs, outputs)
    doc = _doc(f.name(), inputs, outputs, ops, n_temps, lanes=True)
    body = [f"  prm_real w[{max(n_temps, 1)}][PRM_LANES];", "  int l;"]
    if n_recip:
        body.insert(1, f"  prm_real r[{n_recip}][PRM_LANES];")
    group: list[str] = []

    def flush() -> None:
        if group:
            body.append("  for (l = 0; l < PRM_LANES; ++l) {")
            body.extend(f"    {g}" for g in group)
            body.append("  }")
            group.clear()

    for lhs, rhs, call in lines:
        if lhs.startswith("(void)"):
            body.append(f"  {lhs};")
            continue
        if call:
            flush()
            body.append(f"  for (l = 0; l < PRM_LANES; ++l) {lhs} = {rhs};")
            continue
        group.append(f"{lhs} = {rhs};")
    flush()
    definition = f"{doc}\nPRM_KERNEL {signature}\n{{\n" + "\n".join(body) + "\n}\n"
    return Kernel(name, inputs, outputs, ops, n_temps, f"{doc}\n{signature};\n", definition)


def _scalar_names(kind: str, name: str, index: int) -> str:
    return f"{kind}{index}" if kind in ("w", "r") else f"{name}[{index}]"


def _lane_names(kind: str, name: str, index: int) -> str:
    if kind in ("w", "r"):
        return f"{kind}[{index}][l]"
    return f"{name}[l]" if index == 0 else f"{name}[{index} * PRM_LANES + l]"


def _signature(name: str, inputs: tuple[Port, ...], outputs: tuple[Port, ...]) -> str:
    params = [f"const prm_real *PRM_RESTRICT {p.name}" for p in inputs]
    params += [f"prm_real *PRM_RESTRICT {p.name}" for p in outputs]
    return f"void {name}({', '.join(params)})"


def _doc(name: str, inputs: tuple[Port, ...], outputs: tuple[Port, ...], ops: Counter[str],
         n_temps: int, lanes: bool = False) -> str:
    summary = ", ".join(f"{cls} {ops[cls]}" for cls in ("add", "mul", "div", "sqrt", "trig")
                        if ops[cls])
    head = f"/* {name}" + (" at PRM_LANES points, lane innermost (arg[j * PRM_LANES + l])"
                           if lanes else "")
    return (head + ": " + ", ".join(p.describe() for p in inputs) + " -> "
            + ", ".join(p.describe() for p in outputs) + "\n"
            + f" * ops: {sum(ops.values())} ({summary})" + (" per lane" if lanes else "")
            + f"; temporaries: {n_temps} */")


#: Operations whose statement calls libm (a loop of its own in a lane kernel).
_CALLS = {ca.OP_SQRT, ca.OP_SIN, ca.OP_COS, ca.OP_TAN, ca.OP_ATAN2, ca.OP_FABS, ca.OP_TANH}


def _statements(f: ca.Function, names: Callable[[str, str, int], str]
                ) -> tuple[list[tuple[str, str, bool]], Counter[str], int, int,
                           tuple[Port, ...], tuple[Port, ...]]:
    """The Function's algorithm as (lhs, rhs, calls libm) assignments, with names(kind,
    name, index) naming a temporary (kind "w"), a shared reciprocal (kind "r") or an
    argument's entry; the op counts, the numbers of temporaries and of reciprocals, and the
    ports."""
    if not f.is_a("SXFunction"):
        raise CodegenError(f"{f.name()}: only SX Functions can be emitted")
    inputs, outputs = _ports(f, True), _ports(f, False)
    in_index = [_row_major(f.sparsity_in(i)) for i in range(f.n_in())]
    out_index = [_row_major(f.sparsity_out(i)) for i in range(f.n_out())]
    for i, port in enumerate(inputs):
        if len(in_index[i]) != port.size:
            raise CodegenError(f"{f.name()}: input {port.name} must be dense")

    def w(j: int) -> str:
        return names("w", "", j)

    lines: list[tuple[str, str, bool]] = []
    ops: Counter[str] = Counter()
    written: list[set[int]] = [set() for _ in outputs]
    used = set()
    read = set()  # inputs the Function reads
    shared = _shared_denominators(f) if SHARE_RECIPROCALS else set()
    recip: dict[int, str] = {}  # writer instruction of a denominator -> its reciprocal
    writer: dict[int, int] = {}  # work slot -> the instruction that last wrote it
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        args = f.instruction_input(k)
        res = f.instruction_output(k)
        if op == ca.OP_DIV and writer[args[1]] in shared:
            # x / d for a d that several divisions share: x * (1 / d), one division for all
            d = writer[args[1]]
            if d not in recip:
                recip[d] = names("r", "", len(recip))
                lines.append((recip[d], f"PRM_LIT(1.0) / {w(args[1])}", False))
                ops["div"] += 1
            lines.append((w(res[0]), f"{w(args[0])} * {recip[d]}", False))
            ops["mul"] += 1
            used.update(res)
            writer[res[0]] = k
            continue
        if op != ca.OP_OUTPUT:
            writer.update((j, k) for j in res)
        if op == ca.OP_INPUT:
            i, nz = args
            read.add(i)
            lines.append((w(res[0]), names("arg", inputs[i].name, in_index[i][nz]), False))
        elif op == ca.OP_OUTPUT:
            i, nz = res
            lines.append((names("arg", outputs[i].name, out_index[i][nz]), w(args[0]), False))
            written[i].add(out_index[i][nz])
        elif op == ca.OP_CONST:
            lines.append((w(res[0]), c_literal(f.instruction_constant(k)), False))
        elif op in _BINARY:
            lines.append((w(res[0]), _BINARY[op].format(w(args[0]), w(args[1])), op in _CALLS))
            ops[_CLASS[op]] += 1
        elif op in _UNARY:
            lines.append((w(res[0]), _UNARY[op].format(w(args[0])), op in _CALLS))
            ops[_CLASS[op]] += 1
        else:
            raise CodegenError(f"{f.name()}: unsupported operation code {op}")
        used.update(res if op != ca.OP_OUTPUT else args)
    # Structural zeros of the outputs are written too: every output array is dense.
    for i, port in enumerate(outputs):
        for j in range(port.size):
            if j not in written[i]:
                lines.append((names("arg", port.name, j), "PRM_LIT(0.0)", False))
    # An input no output depends on (theta of the gravity kernel without gravity) is still
    # part of the signature: mark it used, for -Wunused-parameter.
    lines[:0] = [(f"(void){p.name}", "", False) for i, p in enumerate(inputs) if i not in read]
    n_temps = max((int(j) for j in used), default=-1) + 1
    return lines, ops, n_temps, len(recip), inputs, outputs


#: Divisions that share a denominator become one reciprocal and multiplications (a division
#: costs several multiplications; x * (1 / d) and x / d differ by at most an ulp or so).
SHARE_RECIPROCALS = True


def _shared_denominators(f: ca.Function) -> set[int]:
    """The instructions whose result is the denominator of two or more divisions."""
    writer: dict[int, int] = {}
    count: Counter[int] = Counter()
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        if op == ca.OP_DIV:
            count[writer[f.instruction_input(k)[1]]] += 1
        if op != ca.OP_OUTPUT:
            writer.update((j, k) for j in f.instruction_output(k))
    return {k for k, n in count.items() if n >= 2}
