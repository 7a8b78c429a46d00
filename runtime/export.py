"""`prm-sync export DIR`: the C of a model as a kit for a firmware project, in one folder.

The folder holds the emitted kernels and configuration header, the hand-written checked
API, batch loops, controllers, simulator and their headers (every header also compiles as C++),
and, rendered from the templates of prm_sync/templates (which hold only placeholders):

- prm_params.h    the configuration's controller parameters and scenario as initializers
                  (PRM_CONTROLLER_PARAMS_INIT, PRM_THETA_HAT0_INIT, PRM_TRAJECTORY_INIT, ...),
                  from the same configuration the model was generated from;
- prm_prefix.h    the symbol prefix: with ``--prefix NAME_``, one #define per public symbol
                  (prm_controller_step -> NAME_controller_step, prm_k_* -> NAME_k_*, the
                  types too), so two robots link into one program;
- CMakeLists.txt  a static library target (option <NAME>_SINGLE for single precision) with
                  install rules: the library, the headers under include/<name>/ and the
                  CMake package <name> (find_package(<name>), target <name>::<name>);
- package-config.cmake  that package's <name>Config.cmake;
- prm.mk          the same as a plain Makefile fragment;
- EMBEDDING.md    the guide: one control tick, units, statuses, threading, stack, Gamma,
                  footprint on Cortex-M4F/M7, C++;
- main.c          a minimal program: the controller in a fixed-period loop;
- controller_example.cpp  the controller in the shape of a ros2_control controller (C++17,
                  through prm.hpp, the header-only C++ wrapper copied from prm_sync/cpp).
"""

from __future__ import annotations

import math
import re
import textwrap
from collections.abc import Iterable
from functools import lru_cache
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

import numpy as np

from . import config, fileio, theta_layout
from . import units as _units
from .build_ffi import C_SOURCES, GENERATED_SOURCES
from .errors import ExportError as ExportError
from .library import META_FILE, Meta, builtin_meta, force_units, read_meta
from .names import c_comment, c_string

C_SUFFIXES = (".c", ".h")
#: The C++ wrapper's headers (prm_sync/cpp), copied into the kit beside the C.
CXX_SUFFIXES = (".hpp",)
DEFAULT_PREFIX = "prm_"
#: The library's sources, in build order (main.c is not one of them).
LIBRARY_SOURCES = GENERATED_SOURCES + C_SOURCES
#: Kit files rendered from templates: output name -> template name.
TEMPLATES = {
    "prm_params.h": "prm_params.h.in",
    "CMakeLists.txt": "CMakeLists.txt.in",
    "prm.mk": "prm.mk.in",
    "EMBEDDING.md": "EMBEDDING.md.in",
    "main.c": "main.c.in",
    "package-config.cmake": "package-config.cmake.in",
    "controller_example.cpp": "controller_example.cpp.in",
}
PREFIX_TEMPLATE = "prm_prefix.h.in"
#: Measured footprint (firmware/measure.py --write), inserted into EMBEDDING.md.
FOOTPRINT = "footprint.md"
_PLACEHOLDER = re.compile(r"@([A-Z][A-Z0-9_]*)@")
_PREFIX = re.compile(r"[A-Za-z][A-Za-z0-9]*(?:_[A-Za-z0-9]+)*_?")
#: C keywords (C99, C11, C23) and C++ keywords: not a prefix's stem, which names the
#: library (CMake target, lib<stem>.a) and the <STEM>_ variables.
KEYWORDS = frozenset("""
auto break case char const continue default do double else enum extern float for goto if
inline int long register restrict return short signed sizeof static struct switch typedef
union unsigned void volatile while _Alignas _Alignof _Atomic _Bool _Complex _Generic
_Imaginary _Noreturn _Static_assert _Thread_local alignas alignof bool constexpr false
nullptr static_assert thread_local true typeof typeof_unqual asm catch class const_cast
delete dynamic_cast explicit export friend mutable namespace new noexcept operator private
protected public reinterpret_cast static_cast template this throw try typeid typename using
virtual wchar_t char8_t char16_t char32_t concept consteval constinit co_await co_return
co_yield decltype requires and and_eq bitand bitor compl not not_eq or or_eq xor xor_eq
""".split())
#: Target names CMake reserves (add_library(<stem>) fails with them).
CMAKE_RESERVED = frozenset({"all", "clean", "help", "install", "test", "package",
                            "package_source", "preinstall", "edit_cache", "rebuild_cache",
                            "depend", "list_install_components", "ALL_BUILD", "ZERO_CHECK",
                            "RUN_TESTS", "INSTALL", "PACKAGE"})
PREFIX_RULE = ("letters, digits and single underscores, starting with a letter, at most 32 "
               "characters; not prm_* (but prm itself, the default), not a C or C++ keyword, "
               "not a CMake target name (all, test, install, ...), and no identifier of the "
               "library's C may start with it (e.g. check_, lane_), and no part after an "
               "underscore may begin a library name (left_k_ would clash with left_'s kit)")




def normalize_prefix(name: str) -> str:
    """The symbol prefix, ending in one underscore: ``"left"`` and ``"left_"`` give ``"left_"``.

    Accepted (`PREFIX_RULE`): a C identifier prefix that starts with a letter and has no
    double underscore (those and a leading underscore are reserved to the implementation),
    that is not a keyword or a CMake target name, and that renames every symbol to a name
    the library's C does not use: ``prm_`` itself (the default, renaming nothing) is
    accepted, any other prefix starting with ``prm`` is not (``prm_k_`` would rename
    ``prm_step`` to ``prm_k_step``, itself renamed again), nor one that begins an identifier
    of the library (``check_`` would clash with its ``check_state``).

    Parameters
    ----------
    name : str
        The prefix, with or without its final underscore.

    Returns
    -------
    str

    Raises
    ------
    ExportError
        If `name` is not such a prefix.

    Examples
    --------
    >>> from prm_sync.export import normalize_prefix
    >>> normalize_prefix("left"), normalize_prefix("right_")
    ('left_', 'right_')
    """
    if not isinstance(name, str) or len(name.removesuffix("_")) > 32 or not _PREFIX.fullmatch(
            name):
        raise ExportError(f"--prefix {str(name)[:40]!r}: expected a C identifier prefix such "
                          f"as left_ ({PREFIX_RULE})")
    prefix = name if name.endswith("_") else name + "_"
    stem = prefix[:-1]
    if prefix == DEFAULT_PREFIX:
        return prefix
    why = None
    if stem.lower().startswith("prm"):
        why = "the library's own names start with prm_ and PRM_ (renaming chains)"
    elif stem in KEYWORDS or stem.lower() in KEYWORDS:
        why = f"{stem} is a C or C++ keyword"
    elif stem in CMAKE_RESERVED or stem.upper().startswith(("CMAKE", "MAKE")):
        why = f"{stem} is a name CMake or make reserves"
    else:
        clash = next((i for i in library_identifiers() if i.startswith(prefix)), None)
        parts = stem.split("_")
        # Two kits link into one program: left_k_ would rename prm_inverse_kinematics to
        # left_k_inverse_kinematics, which left_'s kit has (its prm_k_inverse_kinematics).
        twin = next(((f"{'_'.join(parts[:j])}_", f"{'_'.join(parts[:j])}_{x}")
                     for j in range(1, len(parts)) for x in sorted(renamed_suffixes())
                     if x.startswith("_".join(parts[j:]) + "_")), None)
        if clash is not None:
            why = f"the library's C has an identifier {clash} that it would clash with"
        elif twin is not None:
            why = (f"the kit of prefix {twin[0]} would define {twin[1]} too, so the two "
                   "could not link into one program")
    if why is not None:
        raise ExportError(f"--prefix {name!r}: {why} (accepted: {PREFIX_RULE})")
    return prefix


@lru_cache(maxsize=1)
def _identifiers() -> frozenset[str]:
    texts = [_templates().joinpath(TEMPLATES[name]).read_text()
             for name in ("main.c", "controller_example.cpp")]
    for folder in (resources.files("prm_sync").joinpath("c"),
                   resources.files("prm_sync.generated")):
        texts += [f.read_text() for f in _c_files(folder)]
    texts += [f.read_text() for f in _cxx_files()]
    names: set[str] = set()
    for text in texts:
        code = re.sub(r'/\*.*?\*/|//[^\n]*|"(?:\\.|[^"\\\n])*"', " ", text, flags=re.S)
        names.update(re.findall(r"\b[A-Za-z_][A-Za-z0-9_]*\b", code))
    return frozenset(names)


@lru_cache(maxsize=1)
def library_identifiers() -> frozenset[str]:
    """Every identifier of the library's C, its C++ wrapper and the kit's main.c and C++
    example (not the prm_* ones).

    Read from the code (comments and string literals removed) of the hand-written C and
    C++ and the built-in model's emitted C; another robot's emitted C has the same names.

    Returns
    -------
    frozenset of str

    Examples
    --------
    >>> from prm_sync.export import library_identifiers
    >>> "check_state" in library_identifiers(), "prm_controller_step" in library_identifiers()
    (True, False)
    """
    return frozenset(n for n in _identifiers() if not n.lower().startswith("prm_"))


@lru_cache(maxsize=1)
def renamed_suffixes() -> frozenset[str]:
    """What follows ``prm_`` in each of the library's names that a prefix renames.

    Returns
    -------
    frozenset of str

    Examples
    --------
    >>> from prm_sync.export import renamed_suffixes
    >>> "k_inverse_kinematics" in renamed_suffixes()
    True
    """
    return frozenset(n[4:] for n in _identifiers() if n.startswith("prm_"))


def _templates() -> Traversable:
    return resources.files("prm_sync").joinpath("templates")


def render(template: str, values: dict[str, str]) -> str:
    """Replace every ``@NAME@`` placeholder of a template.

    Parameters
    ----------
    template : str
        The template text.
    values : dict of str to str
        Placeholder name -> text.

    Returns
    -------
    str

    Raises
    ------
    KeyError
        If a placeholder has no value.

    Examples
    --------
    >>> from prm_sync.export import render
    >>> render("#define N @N@", {"N": "3"})
    '#define N 3'
    """
    missing = sorted(set(_PLACEHOLDER.findall(template)) - set(values))
    if missing:
        raise KeyError(f"template placeholders without a value: {missing}")
    return _PLACEHOLDER.sub(lambda m: values[m[1]], template)


def _footprint(meta: Meta) -> str:
    text = _templates().joinpath(FOOTPRINT).read_text().rstrip("\n")
    if meta.ROBOT == builtin_meta().ROBOT and meta.N_X == builtin_meta().N_X:
        return text
    # The recorded figures are the built-in robot's: say so, and how to measure this one.
    return (f"These figures are the built-in {builtin_meta().ROBOT}'s, not this robot's "
            f"({c_comment(meta.ROBOT)}): `make firmware CONFIG=your_config.toml` in the "
            "repository (firmware/measure.py --config) measures this kit the same way.\n\n"
            + text)


def _c_files(directory: Traversable) -> list[Traversable]:
    return sorted((f for f in directory.iterdir() if f.name.endswith(C_SUFFIXES)),
                  key=lambda f: f.name)


def _cxx_files() -> list[Traversable]:
    folder = resources.files("prm_sync").joinpath("cpp")
    return sorted((f for f in folder.iterdir() if f.name.endswith(CXX_SUFFIXES)),
                  key=lambda f: f.name)


def kit_version() -> str:
    """The kit's version for CMake (``project(VERSION)``, the package's version file).

    The numeric part (up to four components) of prm-sync's version: ``0.1.0``, and
    ``0.2.0`` for ``0.2.0.dev3+g1234``; ``0`` if it has none.

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.export import kit_version
    >>> all(part.isdigit() for part in kit_version().split("."))
    True
    """
    from . import __version__

    m = re.match(r"\d+(?:\.\d+){0,3}", __version__)
    return m[0] if m else "0"


def _interface_names(meta: Meta) -> tuple[str, str]:
    """The C++ example's ros2_control interface names: "<coordinate>/position", then
    "<coordinate>/velocity" per task coordinate; "<limb>/effort" per limb."""
    states = [f"{c}/position" for c in meta.TASK_COORDINATES]
    states += [f"{c}/velocity" for c in meta.TASK_COORDINATES]
    commands = [f"{name}/effort" for name in meta.LIMB_NAMES]
    return (", ".join(c_string(s) for s in states), ", ".join(c_string(s) for s in commands))


def _load_meta(generated: str | Path | None) -> Meta:
    return builtin_meta() if generated is None else read_meta(Path(generated) / META_FILE)


# -- the symbol prefix -------------------------------------------------------------------------

def public_symbols(headers: dict[str, str]) -> list[str]:
    """Every ``prm_*`` name the headers declare (functions, kernels, types), sorted.

    Read from the code of the headers (comments and preprocessor lines removed), so a new
    function is renamed without a list to keep up to date.

    Parameters
    ----------
    headers : dict of str to str
        Header file name -> its text.

    Returns
    -------
    list of str

    Examples
    --------
    >>> from prm_sync.export import public_symbols
    >>> public_symbols({"a.h": "int prm_step(prm_model *m); /* prm_not_code */"})
    ['prm_model', 'prm_step']
    """
    names: set[str] = set()
    for text in headers.values():
        code = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
        code = "\n".join(ln for ln in code.splitlines() if not ln.lstrip().startswith("#"))
        names.update(re.findall(r"\bprm_[A-Za-z0-9_]+\b", code))
    return sorted(names)


def prefix_header(prefix: str, symbols: list[str]) -> str:
    """The text of ``prm_prefix.h``: one ``#define`` per public symbol, to its prefixed name.

    Parameters
    ----------
    prefix : str
        The prefix (`normalize_prefix`), e.g. ``"left_"``.
    symbols : list of str
        The ``prm_*`` names (`public_symbols`).

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.export import prefix_header
    >>> "#define prm_step left_step" in prefix_header("left_", ["prm_step"])
    True
    """
    width = max(len(s) for s in symbols)
    defines = "".join(f"#define {s:<{width}} {prefix}{s.removeprefix('prm_')}\n"
                      for s in symbols)
    template = _templates().joinpath(PREFIX_TEMPLATE).read_text()
    return render(template, {"PREFIX": c_comment(prefix), "PREFIX_STRING": c_string(prefix),
                             "STEM": prefix.rstrip("_"), "DEFINES": defines.rstrip("\n")})


# -- the controller parameters and the scenario --------------------------------------------------

def _lit(value: float) -> str:
    value = float(value)
    if math.isinf(value):
        return "INFINITY" if value > 0 else "(-INFINITY)"
    if not math.isfinite(value):
        raise ExportError(f"non-finite value {value!r} in the configuration")
    return f"PRM_LIT({value!r})"


def _list(values: Iterable[float]) -> str:
    return "{" + ", ".join(_lit(v) for v in values) + "}"


def _named_list(values: Iterable[float], names: Iterable[str]) -> str:
    return "{" + ",".join(f"\\\n    {_lit(v)} /* {c_comment(n)} */"
                          for v, n in zip(values, names)) + "}"


def controller_gamma(cfg: config.RobotConfig, meta: Meta) -> list[float]:
    """The n_theta entries of ``prm_controller_params.Gamma`` for a configuration.

    As the runtime sets them (`prm_sync.simulation.controller_params`): 4 values are expanded
    by theta's layout (`prm_sync.theta_layout.expand_gamma`: per body, and the actuators' and
    joints' from ``Gamma_actuator``, ``Gamma_damping`` and the transmission ratios), and
    ``actuator_parameters`` other than "adapt" zeroes the actuators' and joints' gains; with
    ``parameters = "base"`` the first n_base entries are the base parameters' gains (from
    n_theta values, each base parameter's defining standard parameter), the rest zero.

    Parameters
    ----------
    cfg : RobotConfig
        The configuration (``[controller] Gamma`` and ``parameters``).
    meta : Meta
        The generated model's metadata (`prm_sync.library.read_meta`).

    Returns
    -------
    list of float

    Raises
    ------
    ExportError
        If Gamma has a number of values that fits neither mode.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync import export
    >>> from prm_sync.library import builtin_meta       # the built-in model's metadata
    >>> export.controller_gamma(config.load(), builtin_meta())[:4]
    [2.0, 0.02, 0.02, 0.02]
    """
    n_theta, n_base = meta.N_THETA, meta.N_BASE
    c = cfg.controller
    gamma = list(c.Gamma)
    if len(gamma) == len(theta_layout.PRINCIPAL) or (
            len(gamma) == n_theta and c.actuator_parameters != "adapt"):
        gamma = list(theta_layout.expand_gamma(
            gamma, meta.THETA_KINDS, _ratios(meta), actuator=c.Gamma_actuator,
            damping=c.Gamma_damping, mode=c.actuator_parameters))
    if cfg.controller.parameters == "base":
        if len(gamma) == n_theta:
            gamma = [gamma[i] for i in meta.BASE_INDEPENDENT]
        if len(gamma) != n_base:
            raise ExportError(f"{cfg.source}: [controller] Gamma: {len(gamma)} values; with "
                              f"parameters = 'base' expected 4, {n_base} or {n_theta}")
        gamma = gamma + [0.0] * (n_theta - n_base)
    elif len(gamma) != n_theta:
        raise ExportError(f"{cfg.source}: [controller] Gamma: {len(gamma)} values are for "
                          f"parameters = 'base'; expected 4 or {n_theta}")
    return [float(g) for g in gamma]


def theta_hat0(cfg: config.RobotConfig, meta: Meta) -> list[float]:
    """The initial estimate of the scenario, as `prm_sync.simulation.Controller` sets it.

    theta_hat_scale x theta (the actuators' and joints' entries zero with
    ``actuator_parameters = "none"``: `prm_sync.theta_layout.initial_estimate`); with
    ``parameters = "base"`` P of it, padded with zeros to n_theta.

    Parameters
    ----------
    cfg : RobotConfig
        The configuration.
    meta : Meta
        The generated model's metadata (`prm_sync.library.read_meta`).

    Returns
    -------
    list of float
        n_theta values (kg, kg m^2).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync import export
    >>> from prm_sync.library import builtin_meta       # the built-in model's metadata
    >>> len(export.theta_hat0(config.load(), builtin_meta()))
    36
    """
    # A description's robot has its parameters in the generated model (meta.THETA).
    theta = np.asarray(meta.THETA, dtype=float) if cfg.facts is not None else cfg.theta()
    th0 = theta_layout.initial_estimate(theta, cfg.simulation.theta_hat_scale, meta.THETA_KINDS,
                                        cfg.controller.actuator_parameters)
    if cfg.controller.parameters == "base":
        beta = th0 @ np.asarray(meta.BASE_P, dtype=float).T  # as Model.base_parameters
        th0 = np.concatenate([beta, np.zeros(meta.N_THETA - meta.N_BASE)])
    return [float(v) for v in th0]


def _ratios(meta: Meta) -> list[float]:
    """The actuators' transmission ratios k (motor rad per unit of q), per limb."""
    return [float(r) for _, r in meta.TRANSMISSIONS]


def scenario_start(cfg: config.RobotConfig) -> list[float]:
    """The start X(0) = X_d(0) + initial_offset of the configured scenario.

    X_d(0) as ``prm_trajectory_eval`` computes it at t = 0.

    Parameters
    ----------
    cfg : RobotConfig
        The configuration.

    Returns
    -------
    list of float
        n_x values (m, rad, rad).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.export import scenario_start
    >>> [round(x, 6) for x in scenario_start(config.load())]
    [0.755, 0.02, -0.02]
    """
    X = []
    for j, terms in enumerate(cfg.trajectory.terms):
        x = cfg.trajectory.offset[j]
        for s, c, _w in terms:
            x += s * 0.0 + c * 1.0
        X.append(x + cfg.simulation.initial_offset[j])
    return X


def _trajectory_init(cfg: config.RobotConfig, max_terms: int) -> str:
    tr = cfg.trajectory
    rows: dict[str, list[str]] = {"s": [], "c": [], "w": []}
    for terms in tr.terms:
        if len(terms) > max_terms:
            raise ExportError(f"{cfg.source}: a trajectory coordinate has {len(terms)} terms, "
                              f"at most {max_terms}")
        padded = list(terms) + [(0.0, 0.0, 0.0)] * (max_terms - len(terms))
        for key, idx in (("s", 0), ("c", 1), ("w", 2)):
            rows[key].append(_list(t[idx] for t in padded))
    n_terms = "{" + ", ".join(str(len(t)) for t in tr.terms) + "}"
    parts = [f"{_list(tr.offset)} /* offset */", f"{n_terms} /* n_terms */"]
    parts += ["{" + ", ".join(rows[k]) + f"}} /* {k} */" for k in ("s", "c", "w")]
    return "{" + ",".join(f"\\\n    {p}" for p in parts) + "}"


def _distribution_init(c: config.ControllerGains, force_limits: Iterable[float]) -> str:
    """The prm_distribution of [controller] distribution = "limits" (prm_distribute.h): lower
    limits force_min (default -force_max), upper force_max, the preload, unit weights, the
    default iteration bound, the closed form where it applies. With the pseudo-inverse the
    controllers ignore it (the same defaults, for a firmware that switches)."""
    hi = [float(v) for v in force_limits]
    lo = list(c.force_min) if c.force_min is not None else [-v for v in hi]
    preload = list(c.preload) if c.preload is not None else [0.0] * len(hi)
    return ("{" + f"{_list(lo)} /* tau_min */, {_list(hi)} /* tau_max */, "
            f"{_list(preload)} /* preload */, {_list([1.0] * len(hi))} /* weight */, "
            "0 /* max_iterations: the bound */, PRM_DISTRIBUTE_AUTO}")


def params_values(cfg: config.RobotConfig, meta: Meta) -> dict[str, str]:
    """The placeholder values of ``prm_params.h`` for a configuration.

    The controller parameters, Gamma, the initial estimate, the trajectory, X0 and the
    scenario (duration, noise, seed, disturbance, sensor noise) as C initializers.

    Parameters
    ----------
    cfg : RobotConfig
        The configuration.
    meta : Meta
        The generated model's metadata (`prm_sync.library.read_meta`).

    Returns
    -------
    dict of str to str

    Raises
    ------
    ExportError
        For a non-finite value, a bad Gamma, or a trajectory with more terms than the C
        holds.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync import export
    >>> from prm_sync.library import builtin_meta       # the built-in model's metadata
    >>> values = export.params_values(config.load(), builtin_meta())
    >>> values["VARIANT"], values["SEED"]
    ('smc', '1ULL')
    """
    c, sim, lim = cfg.controller, cfg.simulation, cfg.limits
    names = list(meta.THETA_NAMES)
    gamma_names = (list(meta.BASE_NAMES) + ["unused"] * (meta.N_THETA - meta.N_BASE)
                   if c.parameters == "base" else names)
    variant = {"smc": "PRM_SMC", "high_gain": "PRM_HIGH_GAIN",
               "high_frequency": "PRM_HIGH_FREQUENCY"}[c.variant]
    epsddot = {"backward_difference": "PRM_EPSDDOT_BACKWARD", "zero": "PRM_EPSDDOT_ZERO"}[
        c.epsddot]
    parameters = {"standard": "PRM_PARAMS_STANDARD", "base": "PRM_PARAMS_BASE"}[c.parameters]
    fields = [f"{_list(c.P)} /* P */", f"{_list(c.Q)} /* Q */", f"{_list(c.K)} /* K */",
              f"{_list(c.Lambda)} /* Lambda */", f"{_lit(c.rho)} /* rho */",
              f"{_lit(c.delta)} /* delta */", f"{_lit(c.smc_s_min)} /* s_min */",
              "PRM_GAMMA_INIT", "PRM_PERIOD", variant, epsddot, parameters,
              f"{_lit(c.sigma)} /* sigma */",
              {"euclidean": "PRM_SMC_NORM_EUCLIDEAN",
               "componentwise": "PRM_SMC_NORM_COMPONENTWISE"}[c.smc_norm],
              {"pseudo-inverse": "PRM_DISTRIBUTION_PSEUDO_INVERSE",
               "limits": "PRM_DISTRIBUTION_LIMITS"}[c.distribution],
              _distribution_init(c, lim.force_limits)]
    steps = sim.duration / sim.period
    n_steps = int(round(steps))
    log_every = max(1, round(1e-3 / sim.period))
    return {
        # A file name may hold anything: escaped for the C comments (and EMBEDDING.md's
        # inline code), as every text from outside is.
        "SOURCE": c_comment(Path(cfg.source).name).replace("`", "%60"),
        "MODEL_HASH": cfg.model_hash(),
        "GEOMETRY_HASH": cfg.geometry_hash(),
        "GENERATION_ID": meta.GENERATION_ID,
        "VARIANT": c.variant,
        "PARAMETERS": c.parameters,
        "PERIOD": _lit(sim.period),
        "PERIOD_S": f"{sim.period:g}",
        "GAMMA_INIT": _named_list(controller_gamma(cfg, meta), gamma_names),
        "CONTROLLER_PARAMS_INIT": "{" + ",".join(f"\\\n    {f}" for f in fields) + "}",
        "THETA_HAT0_INIT": _named_list(theta_hat0(cfg, meta), (
            list(meta.BASE_NAMES) + ["unused"] * (meta.N_THETA - meta.N_BASE)
            if c.parameters == "base" else names)),
        "THETA_HAT_SCALE": _lit(sim.theta_hat_scale),
        "TRAJECTORY_INIT": _trajectory_init(cfg, meta.TRAJ_MAX_TERMS),
        "X0_INIT": _list(scenario_start(cfg)),
        "XDOT0_INIT": _list([0.0] * len(cfg.trajectory.offset)),  # at rest, as simulate()
        "DURATION": repr(float(sim.duration)),
        "SCENARIO_STEPS": f"{n_steps}L",
        "NOISE": _lit(sim.noise),
        "SEED": f"{sim.seed}ULL",
        "FORCE_MAX": _list(lim.force_limits),  # one per actuator
        "EFFORT_UNIT": _units.common_of(meta.ACTUATOR_UNITS, _units.effort),
        "LOG_EVERY": f"{log_every}L",
        "DISTURBANCE_SPACE": {"task": "PRM_DISTURBANCE_TASK",
                              "joint": "PRM_DISTURBANCE_JOINT"}[sim.disturbance_space],
        "DISTURBANCE_HOLD": f"{config.hold_periods(sim.disturbance_hold, sim.period)}L",
        "SENSOR_NOISE_X": _list(sim.sensor_noise_X),
        "SENSOR_NOISE_XDOT": _list(sim.sensor_noise_Xdot),
        "N_THETA": str(meta.N_THETA),
    }


def conventions(meta: Meta, mode: str = "adapt") -> str:
    """The units-and-conventions list of the kit's EMBEDDING.md, for the generated robot.

    For a robot with ten-parameter bodies, actuator models or joint damping (docs/robots.md
    section 1.1) it also says what theta's blocks are, that ``tau_a`` is the force at the
    actuated joint (the motor torque is tau_a / k), and which Coulomb friction the
    controllers and the plant use.

    Parameters
    ----------
    meta : Meta
        The generated model's metadata.
    mode : {"adapt", "fixed", "none"}, optional
        The configuration's ``[controller] actuator_parameters``.

    Returns
    -------
    str
        Markdown list items (the coordinates, limbs and bodies are the model's names).

    Examples
    --------
    >>> from prm_sync.export import conventions
    >>> from prm_sync.library import builtin_meta
    >>> print(conventions(builtin_meta()).splitlines()[0])
    - Pose `X = [z, alpha, beta]` in (m, rad, rad): `Xdot` and `Xddot` are their rates (per s,
    """
    coords = ", ".join(meta.TASK_COORDINATES)
    units = ", ".join(u or "-" for u in meta.COORDINATE_UNITS)
    forces = ", ".join(force_units(meta.COORDINATE_UNITS))
    limbs = ", ".join(meta.LIMB_NAMES)
    bodies = ", ".join(meta.BODY_NAMES)
    q_units = getattr(meta, "ACTUATOR_UNITS", ("m",) * meta.N_Q)
    q_unit = _units.common(q_units)
    eff = _units.common_of(q_units, _units.effort)
    what = {"m": "actuator forces", "rad": "actuator torques"}.get(q_unit, "actuator efforts")
    per = "" if len(set(q_units)) == 1 else (
        " (per limb: " + ", ".join(f"{n} {u}" for n, u in zip(meta.LIMB_NAMES, q_units)) + ")")
    text = (f"- Pose `X = [{coords}]` in ({units}): `Xdot` and `Xddot` are their rates (per s,\n"
            f"  per s^2). `q`: one actuated coordinate per limb, in the limbs' order "
            f"({limbs}; {q_unit}){per};\n"
            f"  {what} `tau_a` along them ({eff}); the task-space force `u` in ({forces}).\n")
    kinds = set(meta.THETA_KINDS)
    if kinds <= {"mass", "inertia"}:  # four principal parameters per body, as the paper's
        return text + (f"- `theta`: {meta.N_THETA} inertial parameters, per body "
                       f"`[m, Ixx, Iyy, Izz]` (kg, kg m^2), in\n"
                       f"  the order {bodies} (`prm_params.h` names each); {meta.N_BASE} base "
                       "parameters.")
    full = [name for name, kind, _, _ in meta.THETA_BLOCKS if kind == "full"]
    theta = (f"`theta`: {meta.N_THETA} parameters (`prm_params.h` names each; THETA_BLOCKS of "
             f"`prm_meta.json`), per body in the order {bodies}: four `[m, Ixx, Iyy, Izz]` (kg, "
             "kg m^2: principal, at the centre of mass) or ten `[m, mx, my, mz, Ixx, Ixy, Iyy, "
             "Ixz, Iyz, Izz]` (kg, kg m, kg m^2: the mass, the first moment m c and the inertia "
             "tensor about the body frame's origin, docs/robots.md section 1.1; here ten for "
             f"{', '.join(full) if full else 'none'})")
    viscous = _units.common_of(q_units, _units.viscous)
    effort_word = {"m": "force", "rad": "torque"}.get(q_unit, "effort")
    if "actuator_inertia" in kinds:
        theta += (", then per limb `[Ia, Fv, Fc, Fo]` (the rotor inertia, kg m^2, or a direct "
                  f"drive's moving mass, kg; the viscous, {viscous}, Coulomb, {eff}, and "
                  f"constant, {eff}, friction at the actuated joint)")
    if "damping" in kinds:
        theta += (", then per limb `[Db, Dp]` (N m s/rad: the viscous friction of the passive "
                  "joints at the base, or slider, and at the platform)")
    items = [theta + f"; {meta.N_BASE} base parameters."]
    if "actuator_inertia" in kinds:
        ratios = ", ".join(f"{k:g}" for k in _ratios(meta))
        kinds_of = ", ".join(t for t, _ in meta.TRANSMISSIONS)
        items += [
            f"Actuators: `tau_a[i]` is the {effort_word} at limb i's actuated joint ({eff}), "
            "what the "
            "controllers compute and the plant takes. The motor torque is `tau_a[i] / k_i` (N m, "
            f"ideal efficiency), with the transmission ratios k = [{ratios}] ({kinds_of}; motor "
            f"rad per {q_unit} of q; a direct drive's k = 1: its {effort_word} is `tau_a[i]` "
            "itself): "
            "command "
            "a screw's or a gear's motor drive with `tau_a[i] / k_i`, not `tau_a[i]`. "
            "The model has the rotor's reflected inertia `Ia k^2` on q and the friction "
            "`Fv qdot + Fc sgn(qdot) + Fo` at each actuated joint.",
            "Coulomb friction: the controllers (`prm_controller_step`) use the smooth "
            f"`Fc tanh(qdot / w)`, w = {meta.COULOMB_WIDTH:g} "
            f"{_units.common_of(q_units, _units.rate)} (the description's "
            "`[dynamics] coulomb_width`): a sign in the control law would chatter, and w bounds "
            "the compensation's gain Fc / w near zero velocity. The plant "
            "(`prm_k_plant_acceleration`, so `prm_simulate` and main.c's simulated robot) uses "
            "`Fc sign(qdot)`, sign(0) = 0 (no stiction model)."]
    if kinds & {"actuator_inertia", "damping"}:
        items.append(
            "The actuators' and joints' parameters in the controller (`[controller] "
            f"actuator_parameters`, this kit's: \"{mode}\"): \"adapt\" estimates them with the "
            "rest; \"fixed\" compensates them at `theta_hat0` with zero gains; \"none\" leaves "
            "them out (their `theta_hat0` and gains zero: no friction, rotor or damping model "
            "in the controller).")
    text += "\n".join(textwrap.fill(item, 92, initial_indent="- ", subsequent_indent="  ",
                                    break_on_hyphens=False, break_long_words=False)
                      for item in items)
    return text


def _efforts(meta: Meta) -> str:
    """The actuators' efforts in words with their unit, e.g. 'actuator torques (N m)'."""
    u = _units.common(meta.ACTUATOR_UNITS)
    what = {"m": "actuator forces", "rad": "actuator torques"}.get(u, "actuator efforts")
    return f"{what} ({_units.common_of(meta.ACTUATOR_UNITS, _units.effort)})"


def _pose_statuses(meta: Meta) -> str:
    """The status-table rows of the pose checks that the generated robot's C makes."""
    rows = []
    if meta.HAS_ALPHA_MAX:
        rows.append(("PRM_ERR_SINGULAR_ALPHA", "abs(alpha) >= `limits.alpha_max`"))
    if meta.WORKSPACE_BOX:
        rows.append(("PRM_ERR_WORKSPACE", "a task coordinate `X[j]` outside "
                     "`[limits.X_min[j], limits.X_max[j]]` (the description's workspace box)"))
    margins = getattr(meta, "MARGINS", ())
    if any(k == "real" for _, k, _, _ in margins):
        rows.append(("PRM_ERR_NO_SOLUTION", "a limb cannot reach the pose: its inverse "
                     "kinematics has no real solution (a negative margin of `prm_margins`, "
                     "limbs " + ", ".join(dict.fromkeys(n for n, k, _, _ in margins
                                                        if k == "real")) + ")"))
    if any(k == "limit" for _, k, _, _ in margins):
        rows.append(("PRM_ERR_JOINT_LIMIT", "a passive joint beyond its limit (" + ", ".join(
            f"limb {n} {f}" for n, k, f, _ in margins if k == "limit") + ")"))
    q_units = getattr(meta, "ACTUATOR_UNITS", ("m",) * meta.N_Q)
    what = {"m": "a limb length", "rad": "a crank angle"}.get(_units.common(q_units),
                                                               "an actuated coordinate")
    rows.append(("PRM_ERR_STROKE", f"{what} `q[i]` ({_units.common(q_units)}) outside its own "
                 "stroke `[limits.stroke_min[i], limits.stroke_max[i]]`"))
    return "\n".join(f"| `{status}` | {means} | "
                     f"{'the same' if k else 'the robot is outside the workspace: safe stop'} |"
                     for k, (status, means) in enumerate(rows))


def _per_body(cfg: config.RobotConfig, meta: Meta) -> list[float] | None:
    """The configuration's Gamma as the four values per body it was expanded from, if so."""
    from .sweep.settings import per_body_gamma  # the sweep shows and sweeps the same four

    c = cfg.controller
    return per_body_gamma(c.Gamma, meta.THETA_KINDS, _ratios(meta), actuator=c.Gamma_actuator,
                          damping=c.Gamma_damping, mode=c.actuator_parameters)


def _values(values: Iterable[float]) -> str:
    return "`[" + ", ".join(f"{float(g):.4g}" for g in values) + "]`"


def _gamma_text(cfg: config.RobotConfig, meta: Meta) -> str:
    """The configuration's [controller] Gamma for EMBEDDING.md (as it is written there)."""
    gamma = [float(g) for g in cfg.controller.Gamma]
    per_body = _per_body(cfg, meta)
    if per_body is None:
        return f"{len(gamma)} values (`PRM_GAMMA_INIT`)"
    text = "`[" + ", ".join(f"{g:g}" for g in per_body) + "]` per body"
    blocks = [(kind, start, size) for _, kind, start, size in meta.THETA_BLOCKS
              if kind in ("actuator", "damping")]
    if blocks:
        full = list(theta_layout.expand_gamma(
            per_body, meta.THETA_KINDS, _ratios(meta), actuator=cfg.controller.Gamma_actuator,
            damping=cfg.controller.Gamma_damping, mode=cfg.controller.actuator_parameters))
        for kind, what in (("actuator", "`[Ia, Fv, Fc, Fo]`"), ("damping", "`[Db, Dp]`")):
            rows = [_values(full[start:start + size]) for k, start, size in blocks if k == kind]
            if rows:
                shown = rows[0] if len(set(rows)) == 1 else ", ".join(rows)
                text += (f", {what} = {shown}" + (" per limb" if len(set(rows)) == 1 else ""))
    return text


def _gamma_layout(meta: Meta) -> str:
    """How four values of Gamma are expanded for this robot's theta (a paragraph of
    EMBEDDING.md; empty for four principal parameters per body)."""
    if set(meta.THETA_KINDS) <= {"mass", "inertia"}:
        return ""
    text = ("For this robot four values of Gamma are expanded by theta's layout "
            "(`prm_sync.theta_layout.expand_gamma`): a ten-parameter body gets g_m for m, "
            "sqrt(g_m g_I) for its first moments and g_I, the mean of the three inertias' gains, "
            "for its inertia entries; an actuator `[controller] Gamma_actuator = [Ia, Fv, Fc, "
            "Fo]`, by default (g_m / k^4, g_m, g_m, g_m) (Y's Ia column is k^2 times a mass's); "
            "the passive joints `Gamma_damping = [Db, Dp]`, by default (g_I, g_I); "
            "`actuator_parameters` \"fixed\" or \"none\" zeroes the actuators' and joints' "
            "gains.")
    return textwrap.fill(text, 92, break_on_hyphens=False, break_long_words=False) + "\n\n"


# -- the kit -----------------------------------------------------------------------------------

def export(out: str | Path, generated: str | Path | None = None, *,
           prefix: str = DEFAULT_PREFIX,
           cfg: config.RobotConfig | None = None) -> list[Path]:
    """Write the embedding kit of a generated model into one folder (``prm-sync export``).

    The folder gets the emitted kernels and ``prm_config.h`` of the generation, the
    hand-written checked API, batch loops, controllers and simulator with their headers,
    and the C++ wrapper ``prm.hpp``, and, from the templates, ``prm_params.h`` (the
    configuration's gains and scenario as initializers), ``CMakeLists.txt``,
    ``package-config.cmake``, ``prm.mk``, ``EMBEDDING.md``, ``main.c`` and
    ``controller_example.cpp`` (see the module docstring); with a `prefix` other than
    ``prm_`` also ``prm_prefix.h``. Compile every library source with a C99 compiler and link
    libm (``-lm``); ``-DPRM_SINGLE`` builds it in single precision.

    Parameters
    ----------
    out : str or Path
        The folder to write (created if missing; files of the same names are replaced).
    generated : str or Path, optional
        A generated model's directory (``prm-sync generate --out DIR``); None: the built-in
        model.
    prefix : str, optional
        The symbol prefix (`normalize_prefix`): with ``"left_"``, ``prm_controller_step`` is
        linked as ``left_controller_step``, so two robots link into one program.
    cfg : RobotConfig, optional
        The configuration the model was generated from (default: the built-in robot.toml);
        its controller gains and scenario go into ``prm_params.h``.

    Returns
    -------
    list of Path
        The files written, sorted.

    Raises
    ------
    ExportError
        For a bad prefix, a configuration of another geometry than the model, or a value
        that cannot be written as C.
    OSError
        If the folder cannot be created or written.

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync.export import export
    >>> names = [p.name for p in export(tempfile.mkdtemp(), prefix="left")]
    >>> "prm.h" in names, "prm_params.h" in names, "prm_prefix.h" in names, "main.c" in names
    (True, True, True, True)
    """
    prefix = normalize_prefix(prefix)
    stem = prefix.rstrip("_")
    cfg = cfg if cfg is not None else config.load()
    meta = _load_meta(generated)
    if cfg.geometry_hash() != meta.GEOMETRY_HASH:
        raise ExportError(f"{cfg.source}: its geometry (hash {cfg.geometry_hash()}) is not "
                          f"that of the generated model ({meta.GEOMETRY_HASH}): export it "
                          "with --config, which generates its own C")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    emitted = (Path(generated) if generated is not None
               else resources.files("prm_sync.generated"))
    written: list[Path] = []
    headers: dict[str, str] = {}
    for source in (_c_files(emitted) + _c_files(resources.files("prm_sync").joinpath("c"))
                   + _cxx_files()):
        target = out / source.name
        data = source.read_bytes()
        fileio.write_bytes(target, data)
        if target.suffix == ".h":
            headers[target.name] = data.decode()
        written.append(target)
    if prefix != DEFAULT_PREFIX:
        fileio.write_text(out / "prm_prefix.h", prefix_header(prefix, public_symbols(headers)))
    values = params_values(cfg, meta)
    states, commands = _interface_names(meta)
    values.update({
        "VERSION": kit_version(),
        "CXX_NAMESPACE": stem,  # prm.hpp's (prm_prefix.h: PRM_CXX_NAMESPACE)
        "STATE_INTERFACES": states,
        "COMMAND_INTERFACES": commands,
        "PREFIX": prefix,
        "STEM": stem,
        "UPPER": stem.upper(),
        "SOURCES": " ".join(LIBRARY_SOURCES),
        "FOOTPRINT": _footprint(meta),
        "N_X": str(meta.N_X), "N_Q": str(meta.N_Q), "N_BASE": str(meta.N_BASE),
        "POSE": c_comment(", ".join(f"{c} ({u or '-'})" for c, u in
                                    zip(meta.TASK_COORDINATES, meta.COORDINATE_UNITS))),
        "CONVENTIONS": conventions(meta, cfg.controller.actuator_parameters),
        "EFFORTS": _efforts(meta),
        # Escaped as SOURCE: the description's name may hold anything.
        "ROBOT": c_comment(meta.ROBOT).replace("`", "%60"),
        "POSE_STATUSES": _pose_statuses(meta),
        "GAMMA_CONFIG": _gamma_text(cfg, meta),
        "GAMMA_LAYOUT": _gamma_layout(meta),
        "SIGMA": f"{float(cfg.controller.sigma):g}",
    })
    for name, template in TEMPLATES.items():
        target = out / name
        fileio.write_text(target, render(_templates().joinpath(template).read_text(), values))
        written.append(target)
    return sorted(set(written))
