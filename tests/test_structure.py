"""Structural promises of the C code, checked rather than stated.

1. "flat, branch-free" kernels (README, generated/prm_kernels.c): every statement of every
   emitted kernel is one of a handful of straight-line forms (a declaration, a load, a
   literal, one arithmetic operation or libm call, a store); no `if`, `?:`, loop, `goto`,
   comparison or logical operator can appear. The operation counts of prm_kernels.h (and of
   the README's table) are recounted from those statements. The emitter writes every
   operation it supports in that form and refuses the branching ones (fmax, if_else, ...).
2. "The checks run in this order, and the first that fails is returned" (runtime/c/prm.h,
   prm_control.h): each function is called with two faults at once, for every pair of
   faults from different steps of the documented order; the status is the earlier step's.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import pytest
from conftest import GENERATED

from prm_sync.codegen.emit_c import _BINARY, _UNARY, CodegenError, emit_kernel
from prm_sync.library import builtin

ffi, lib = builtin().ffi, builtin().lib

# -- 1. straight-line kernels ----------------------------------------------------------------

_W = r"[wr]\d+"  # temporaries w<j> and shared reciprocals r<j>
_ARRAY = r"[A-Za-z_]\w*\[\d+\]"
_LIT = r"PRM_LIT\(-?\d+(?:\.\d*)?(?:e[-+]?\d+)?\)"
# (pattern, operations it performs); anything else in a kernel body is a failure.
STATEMENTS = [
    (re.compile(rf"prm_real {_W}(?:, {_W})*;"), 0),  # temporaries
    (re.compile(r"\(void\)\w+;"), 0),  # an input no output depends on
    (re.compile(rf"{_W} = (?:{_ARRAY}|{_LIT}|{_W});"), 0),  # load, literal, copy
    (re.compile(rf"{_ARRAY} = (?:{_W}|PRM_LIT\(0\.0\));"), 0),  # store
    (re.compile(rf"{_W} = {_W} [-+*/] {_W};"), 1),
    (re.compile(rf"{_W} = -{_W};"), 1),
    (re.compile(rf"{_W} = PRM_LIT\(1\.0\) / {_W};"), 1),
    # PRM_SIGN is two comparisons and a subtraction, branch-free (prm_real.h)
    (re.compile(rf"{_W} = PRM_(?:SQRT|SIN|COS|TAN|FABS|TANH|SIGN)\({_W}\);"), 1),
    (re.compile(rf"{_W} = PRM_ATAN2\({_W}, {_W}\);"), 1),
]


def straight_line_ops(name: str, body: str) -> int:
    """The operation count of a kernel body; AssertionError at the first statement that is
    not one of STATEMENTS (a branch, a loop, a call, a comparison, ...)."""
    ops = 0
    for line in body.splitlines():
        line = line.strip()
        if not line:
            continue
        for pattern, n in STATEMENTS:
            if pattern.fullmatch(line):
                ops += n
                break
        else:
            raise AssertionError(f"{name}: not a straight-line statement: {line!r}")
    return ops


def kernel_bodies(source: str) -> dict[str, str]:
    # every definition carries PRM_KERNEL (the x86-64-v3 build of the extension, prm_real.h)
    found = re.findall(r"^PRM_KERNEL void (prm_k_\w+)\([^)]*\)\n\{\n(.*?)\n\}$", source,
                       flags=re.M | re.S)
    return dict(found)


def test_emitted_kernels_are_straight_line_code():
    source = (GENERATED / "prm_kernels.c").read_text()
    header = (GENERATED / "prm_kernels.h").read_text()
    bodies = kernel_bodies(source)
    declared = re.findall(r"^void (prm_k_\w+)\(", header, flags=re.M)
    assert sorted(bodies) == sorted(declared) and len(bodies) == 16, sorted(bodies)
    # nothing outside the kernels but the banner comment, the include and the doc comments
    rest = re.sub(r"^PRM_KERNEL void prm_k_\w+\([^)]*\)\n\{\n.*?\n\}$", "", source,
                  flags=re.M | re.S)
    rest = re.sub(r"/\*.*?\*/", "", rest, flags=re.S)
    assert rest.split() == ["#include", '"prm_kernels.h"'], rest[:500]
    stated = {m[1].lower(): int(m[2])
              for m in re.finditer(r"#define PRM_K_(\w+)_OPS (\d+)", header)}
    for name, body in bodies.items():
        assert straight_line_ops(name, body) == stated[name.removeprefix("prm_k_")], name


def test_the_emitter_writes_every_operation_branch_free():
    x = ca.SX.sym("x", 2)
    a, b = x[0], x[1]
    outs = [a + b, a - b, a * b, a / b, ca.atan2(a, b), -a, a * a, a + a, 1 / a, ca.sqrt(a),
            ca.sin(a), ca.cos(a), ca.tan(a), ca.fabs(a), ca.tanh(a), ca.sign(a)]
    f = ca.Function("every_op", [x], [ca.vertcat(*outs)], ["x"], ["y"])
    used = {f.instruction_id(k) for k in range(f.n_instructions())}
    assert set(_BINARY) | set(_UNARY) <= used  # every operation the emitter translates
    kernel = emit_kernel(f)
    (body,) = kernel_bodies(kernel.definition).values()
    assert straight_line_ops("every_op", body) == kernel.op_total == len(outs)


def test_divisions_by_one_denominator_share_its_reciprocal():
    """x/y, 3x/y and (x+1)/y share 1/y; x/(y+1) alone stays a division. The emitted
    statements say so, and the op count is the C's (one division and three multiplications
    for the three shared, one division for the other)."""
    x = ca.SX.sym("x", 2)
    a, b = x[0], x[1]
    f = ca.Function("shared", [x], [ca.vertcat(a / b, (3 * a) / b, (a + 1) / b, a / (b + 1))],
                    ["x"], ["y"])
    kernel = emit_kernel(f)
    (body,) = kernel_bodies(kernel.definition).values()
    assert len(re.findall(r"^  r0 = PRM_LIT\(1\.0\) / w\d+;$", body, flags=re.M)) == 1
    assert len(re.findall(r" \* r0;$", body, flags=re.M)) == 3
    assert len(re.findall(r"/ w\d+;$", body, flags=re.M)) == 2  # 1/y and x/(y+1)
    assert kernel.ops["div"] == 2
    assert straight_line_ops("shared", body) == kernel.op_total


def test_the_builtin_kernels_divide_once_per_denominator():
    """The plant and regressor kernels of the built-in model: CasADi's algorithm divides 75
    and 80 times by 8 and 5 distinct values; the emitted kernels hold one division for each
    (the headers' counts, which test_emitted_kernels_are_straight_line_code checks against
    the C)."""
    header = (GENERATED / "prm_kernels.h").read_text()
    divs = {m[1]: int(m[2]) for m in re.finditer(
        r"^/\* (\w+): .*\n \* ops: \d+ \(.*?div (\d+)", header, flags=re.M)}
    assert divs["plant_acceleration"] <= 8 and divs["regressor"] <= 5, divs


@pytest.mark.parametrize("name", ["fmax", "fmin", "if_else", "lt", "floor"])
def test_the_emitter_refuses_branching_operations(name):
    x = ca.SX.sym("x", 2)
    a, b = x[0], x[1]
    expr = {"fmax": ca.fmax(a, b), "fmin": ca.fmin(a, b), "if_else": ca.if_else(a > 0, a, b),
            "lt": a < b, "floor": ca.floor(a)}[name]
    with pytest.raises(CodegenError, match="unsupported operation"):
        emit_kernel(ca.Function(name, [x], [expr], ["x"], ["y"]))


# -- 2. the documented check order, two faults at once ------------------------------------------

OK, NULL, NONFINITE, SINGULAR_ALPHA, ILL, NO_CONVERGENCE, STROKE, DOMAIN, NONFINITE_OUT = range(9)

# The steps of prm.h: 1 NULL, 2 DOMAIN (limits, an argument's domain), 3 NONFINITE, 4 the
# pose (SINGULAR_ALPHA before STROKE, both before a limb-length overflow), 5 the mathematics,
# 6 NONFINITE_OUTPUT.
X_OK = [0.75, 0.05, -0.05]


def _rotation(alpha: float, beta: float) -> list[float]:
    ca_, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    return [cb, 0.0, sb, sa * sb, ca_, -sa * cb, -ca_ * sb, sa, ca_ * cb]


@dataclass
class Args:
    """The arguments of one call, valid until faults change them."""

    model: object = field(default_factory=lambda: ffi.new("prm_model *", lib.prm_model_default()))
    values: dict[str, list[float]] = field(default_factory=dict)
    null: set[str] = field(default_factory=set)

    def __post_init__(self):
        q, s = ffi.new("double[4]"), ffi.new("double[12]")
        assert lib.prm_inverse_kinematics(self.model, X_OK, q, s) == OK
        self.values = {"X": list(X_OK), "Xdot": [0.1, 0.2, 0.3], "F_X": [10.0, 20.0, 30.0],
                       "theta": list(self.model.theta), "q": list(q),
                       "X0": [v + 0.02 for v in X_OK], "R": _rotation(0.05, -0.05),
                       "z": [0.75]}

    def ptr(self, name: str, out: int = 0):
        if name in self.null:
            return ffi.NULL
        if out:
            return ffi.new("double[]", out)
        return ffi.new("double[]", self.values[name])


def fault(step: int, status: int, apply: Callable[[Args], None]):
    return step, status, apply


def set_value(name: str, index: int, value: float):
    def apply(a: Args):
        a.values[name][index] = value
    return apply


def set_limit(field_name: str, value: float):
    def apply(a: Args):
        setattr(a.model.limits, field_name, value)
    return apply


def null(name: str):
    def apply(a: Args):
        a.null.add(name)
    return apply


def negate_theta(a: Args):
    a.values["theta"] = [-v for v in a.values["theta"]]


# The faults each function can have, as (step, status, apply). Two faults of one function
# change different things, so that both are present in the combined call.
COMMON = {
    "null": fault(1, NULL, null("out")),
    "limits": fault(2, DOMAIN, set_limit("alpha_max", 2.0)),  # >= pi/2: unusable
}
ALPHA = fault(4, SINGULAR_ALPHA, set_value("X", 1, 1.45))  # |alpha| >= alpha_max = 1.4
FAR = fault(4, NONFINITE_OUT, set_value("X", 0, 1e200))  # a limb length overflows
XDOT_OVERFLOW = fault(6, NONFINITE_OUT, set_value("Xdot", 0, 1e200))  # C Xdot overflows


def call(name: str, a: Args) -> int:
    out = a.ptr("out", 108)
    m = a.model if "model" not in a.null else ffi.NULL
    X, Xd, F, th = a.ptr("X"), a.ptr("Xdot"), a.ptr("F_X"), a.ptr("theta")
    if name == "inverse_kinematics":
        return lib.prm_inverse_kinematics(m, X, out, ffi.new("double[12]"))
    if name == "jacobian":
        return lib.prm_jacobian(m, X, out)
    if name == "jacobian_dot_times_xdot":
        return lib.prm_jacobian_dot_times_xdot(m, X, Xd, out)
    if name == "pose_from_rotation":
        return lib.prm_pose_from_rotation(m, a.ptr("R"), a.values["z"][0], out)
    if name == "forward_kinematics":
        return lib.prm_forward_kinematics(m, a.ptr("q"), a.ptr("X0"), out, ffi.NULL)
    if name == "mass_matrix":
        return lib.prm_mass_matrix(m, X, th, out)
    if name == "coriolis":
        return lib.prm_coriolis(m, X, Xd, th, out)
    if name == "gravity":
        return lib.prm_gravity(m, X, th, ffi.NULL, out)
    if name == "bias":
        return lib.prm_bias(m, X, Xd, th, ffi.NULL, out)
    if name == "forward_dynamics":
        return lib.prm_forward_dynamics(m, X, Xd, F, th, ffi.NULL, out)
    if name == "regressor":
        return lib.prm_regressor(m, X, Xd, Xd, F, out)
    if name == "base_regressor":
        return lib.prm_base_regressor(m, X, Xd, Xd, F, out)
    if name == "base_parameters":
        return lib.prm_base_parameters(m, th, out)
    if name == "actuator_forces":
        return lib.prm_actuator_forces(m, X, F, out, ffi.NULL)
    raise KeyError(name)


FAULTS: dict[str, dict[str, tuple]] = {
    "inverse_kinematics": {"nonfinite X": fault(3, NONFINITE, set_value("X", 2, math.nan)),
                           "alpha": ALPHA,
                           "stroke": fault(4, STROKE, set_value("X", 0, 2.0))},
    "jacobian": {"nonfinite X": fault(3, NONFINITE, set_value("X", 2, math.nan)),
                 "alpha": ALPHA, "far": FAR},
    "jacobian_dot_times_xdot": {"nonfinite Xdot": fault(3, NONFINITE,
                                                        set_value("Xdot", 1, math.inf)),
                                "alpha": ALPHA, "overflow": XDOT_OVERFLOW},
    "pose_from_rotation": {
        "not a rotation": fault(2, DOMAIN, set_value("R", 4, 0.5)),  # finite, not orthonormal
        "nonfinite z": fault(3, NONFINITE, set_value("z", 0, math.nan)),
        "alpha": fault(4, SINGULAR_ALPHA, lambda a: a.values.update(R=_rotation(1.45, 0.1)))},
    "forward_kinematics": {
        "nonfinite q": fault(3, NONFINITE, set_value("q", 0, math.nan)),
        "alpha of X0": fault(4, SINGULAR_ALPHA, set_value("X0", 1, 1.45)),
        "stroke of q": fault(4.5, STROKE, set_value("q", 3, 2.0)),  # after alpha (prm.h)
        "ill-conditioned": fault(5, ILL, set_limit("cond_max", 1.0))},
    "mass_matrix": {"nonfinite theta": fault(3, NONFINITE, set_value("theta", 3, math.nan)),
                    "alpha": ALPHA, "far": FAR},
    "coriolis": {"nonfinite Xdot": fault(3, NONFINITE, set_value("Xdot", 0, math.nan)),
                 "alpha": ALPHA, "far": FAR},
    "gravity": {"nonfinite theta": fault(3, NONFINITE, set_value("theta", 0, -math.inf)),
                "alpha": ALPHA, "far": FAR},
    "bias": {"nonfinite theta": fault(3, NONFINITE, set_value("theta", 5, math.nan)),
             "alpha": ALPHA, "overflow": XDOT_OVERFLOW},
    "forward_dynamics": {"nonfinite F_X": fault(3, NONFINITE, set_value("F_X", 1, math.nan)),
                         "alpha": ALPHA,
                         "M indefinite": fault(5, ILL, negate_theta),
                         "overflow": XDOT_OVERFLOW},
    "regressor": {"nonfinite F_X": fault(3, NONFINITE, set_value("F_X", 2, math.inf)),
                  "alpha": ALPHA, "far": FAR},
    "base_regressor": {"nonfinite Xdot": fault(3, NONFINITE, set_value("Xdot", 2, math.nan)),
                       "alpha": ALPHA, "far": FAR},
    "base_parameters": {"nonfinite theta": fault(3, NONFINITE,
                                                 set_value("theta", 7, math.nan))},
    "actuator_forces": {"nonfinite F_X": fault(3, NONFINITE, set_value("F_X", 0, math.nan)),
                        "alpha": ALPHA,
                        "ill-conditioned": fault(5, ILL, set_limit("cond_max", 1.0)),
                        "overflow": fault(6, NONFINITE_OUT,
                                          lambda a: a.values.update(F_X=[1e308] * 3))},
}


def two_fault_cases():
    for name, own in FAULTS.items():
        faults = COMMON | own
        items = sorted(faults.items(), key=lambda kv: kv[1][0])
        for i, (first, f1) in enumerate(items):
            for second, f2 in items[i + 1:]:
                if f1[0] != f2[0]:
                    yield pytest.param(name, first, second, id=f"{name}: {first} + {second}")


@pytest.mark.parametrize("name", sorted(FAULTS))
def test_each_fault_alone_gives_its_status(name):
    a = Args()
    assert call(name, a) == OK
    for label, (_, status, apply) in (COMMON | FAULTS[name]).items():
        a = Args()
        apply(a)
        assert call(name, a) == status, label


@pytest.mark.parametrize(("name", "first", "second"), list(two_fault_cases()))
def test_the_first_failing_check_is_returned(name, first, second):
    faults = COMMON | FAULTS[name]
    a = Args()
    faults[second][2](a)  # the later one first: a fault that replaces R keeps the earlier
    faults[first][2](a)
    assert call(name, a) == faults[first][1], (first, second)


# -- the same for the controllers and the simulator (prm_control.h: "checked in the order of
# prm.h"; the desired pose X_d after the checks of X) -----------------------------------------

@dataclass
class ControlArgs:
    """The arguments of the prm_control.h functions, valid until faults change them."""

    model: object = None
    params: object = None
    state: object = None
    traj: object = None
    settings: object = None
    values: dict[str, list[float]] = field(default_factory=dict)
    null: set[str] = field(default_factory=set)

    def __post_init__(self):
        from prm_sync import Model
        from prm_sync.simulation import Controller

        c = Controller(Model())
        self.model = ffi.new("prm_model *", lib.prm_model_default())
        self.params = ffi.new("prm_controller_params *", c.params[0])
        self.state = ffi.new("prm_controller_state *", c.state[0])
        self.traj = ffi.new("prm_trajectory *", {
            "offset": [0.75, 0.0, 0.0], "n_terms": [1, 1, 1],
            "s": [[0.04], [0.12], [0.12]], "w": [[math.pi / 2], [math.pi / 2], [math.pi / 4]]})
        self.settings = ffi.new("prm_sim_settings *", {
            "n_steps": 10, "noise": 0.0, "seed": 1, "force_max": [1e5] * lib.PRM_N_Q,
            "log_every": 1})
        self.values = {"X": [0.755, 0.02, -0.02], "Xdot": [0.0, 0.0, 0.0],
                       "X_d": [0.75, 0.0, 0.0], "Xdot_d": [0.0, 0.1, 0.1],
                       "Xddot_d": [0.0, 0.0, 0.0], "theta_hat0": list(c.state.theta_hat),
                       "t": [0.5]}

    def ptr(self, name: str, out: int = 0):
        if name in self.null:
            return ffi.NULL
        return ffi.new("double[]", out) if out else ffi.new("double[]", self.values[name])


def call_control(name: str, a: ControlArgs) -> int:
    p = ffi.NULL if "params" in a.null else a.params
    if name == "controller_init":
        return lib.prm_controller_init(p, a.ptr("theta_hat0"),
                                       ffi.NULL if "out" in a.null else a.state)
    if name == "controller_step":
        return lib.prm_controller_step(a.model, p, a.state, a.ptr("X"), a.ptr("Xdot"),
                                       a.ptr("X_d"), a.ptr("Xdot_d"), a.ptr("Xddot_d"),
                                       a.ptr("out", 4), ffi.NULL)
    if name == "trajectory_eval":
        return lib.prm_trajectory_eval(a.traj, a.values["t"][0], a.ptr("out", 3),
                                       ffi.new("double[3]"), ffi.new("double[3]"))
    if name == "simulate":
        result = ffi.new("prm_sim_result *")
        status = lib.prm_simulate(a.model, p, a.state, a.traj, a.settings, a.ptr("X"),
                                  a.ptr("Xdot"), ffi.NULL, result)
        assert result.status == status
        return status
    raise KeyError(name)


def struct_field(which: str, path: str, value):
    """Set a.<which>.<path> (path like 'K[1]', 'rho', 'theta_hat[3]', 's[0][0]')."""
    def apply(a: ControlArgs):
        target = getattr(a, which)
        parts = re.findall(r"\w+|\[\d+\]", path)
        for part in parts[:-1]:
            target = target[int(part[1:-1])] if part.startswith("[") else getattr(target, part)
        last = parts[-1]
        if last.startswith("["):
            target[int(last[1:-1])] = value
        else:
            setattr(target, last, value)
    return apply


def control_value(name: str, index: int, value: float):
    def apply(a: ControlArgs):
        a.values[name][index] = value
    return apply


def control_null(name: str):
    def apply(a: ControlArgs):
        a.null.add(name)
    return apply


PARAMS_DOMAIN = fault(2, DOMAIN, struct_field("params", "K[1]", -300.0))
PARAMS_NAN = fault(3, NONFINITE, struct_field("params", "rho", math.nan))
LIMITS = fault(2, DOMAIN, struct_field("model", "limits.alpha_max", 2.0))
CONTROL_FAULTS: dict[str, dict[str, tuple]] = {
    "controller_init": {
        "null state": fault(1, NULL, control_null("out")),
        "K < 0": PARAMS_DOMAIN, "rho NaN": PARAMS_NAN,
        "theta_hat0 NaN": fault(3, NONFINITE, control_value("theta_hat0", 4, math.nan))},
    "controller_step": {
        "null tau": fault(1, NULL, control_null("out")),
        "limits": LIMITS, "K < 0": PARAMS_DOMAIN, "rho NaN": PARAMS_NAN,
        "Xdot NaN": fault(3, NONFINITE, control_value("Xdot", 1, math.nan)),
        "state NaN": fault(3, NONFINITE, struct_field("state", "theta_hat[3]", math.nan)),
        "alpha of X": fault(4, SINGULAR_ALPHA, control_value("X", 1, 1.45)),
        "stroke of X": fault(4.2, STROKE, control_value("X", 0, 2.0)),
        "X_d outside": fault(4.5, DOMAIN, control_value("X_d", 0, 3.0)),
        "ill-conditioned": fault(5, ILL, struct_field("model", "limits.cond_max", 1.0))},
    "trajectory_eval": {
        "null X_d": fault(1, NULL, control_null("out")),
        "n_terms": fault(2, DOMAIN, struct_field("traj", "n_terms[1]", -1)),
        "offset NaN": fault(3, NONFINITE, struct_field("traj", "offset[0]", math.nan)),
        "t NaN": fault(3, NONFINITE, control_value("t", 0, math.nan)),
        "overflow": fault(6, NONFINITE_OUT, struct_field("traj", "w[2][0]", 1e200))},
    "simulate": {
        "null params": fault(1, NULL, control_null("params")),
        "limits": LIMITS, "K < 0": PARAMS_DOMAIN,
        "log_every": fault(2, DOMAIN, struct_field("settings", "log_every", 0)),
        "n_terms": fault(2, DOMAIN, struct_field("traj", "n_terms[0]", 9)),
        "massless plant": fault(2, DOMAIN, struct_field("model", "theta[0]", 0.0)),
        "rho NaN": PARAMS_NAN,
        "X0 NaN": fault(3, NONFINITE, control_value("X", 2, math.nan)),
        "offset NaN": fault(3, NONFINITE, struct_field("traj", "offset[1]", math.inf)),
        "state NaN": fault(3, NONFINITE, struct_field("state", "int_eps[0]", math.nan)),
        "alpha of X0": fault(4, SINGULAR_ALPHA, control_value("X", 1, 1.45)),
        "ill-conditioned": fault(5, ILL, struct_field("model", "limits.cond_max", 1.0))},
}


def control_two_fault_cases():
    for name, faults in CONTROL_FAULTS.items():
        items = sorted(faults.items(), key=lambda kv: kv[1][0])
        for i, (first, f1) in enumerate(items):
            for second, f2 in items[i + 1:]:
                if f1[0] != f2[0]:
                    yield pytest.param(name, first, second, id=f"{name}: {first} + {second}")


@pytest.mark.parametrize("name", sorted(CONTROL_FAULTS))
def test_each_control_fault_alone_gives_its_status(name):
    assert call_control(name, ControlArgs()) == OK
    for label, (_, status, apply) in CONTROL_FAULTS[name].items():
        a = ControlArgs()
        apply(a)
        assert call_control(name, a) == status, label


@pytest.mark.parametrize(("name", "first", "second"), list(control_two_fault_cases()))
def test_the_first_failing_control_check_is_returned(name, first, second):
    faults = CONTROL_FAULTS[name]
    a = ControlArgs()
    faults[second][2](a)
    faults[first][2](a)
    assert call_control(name, a) == faults[first][1], (first, second)
