"""Independent reference dynamics of the 2RPU-2SPR manipulator, from Lagrange's equations.

The project generates M, C and N with CasADi from the Jacobian form of docs/model.md section
4. This module derives them a second, independent way: SymPy builds the kinetic energy
T(X, Xdot) and the potential energy V(X) of the nine bodies (docs/model.md sections 1-3, 7) and
differentiates them,

    M = d^2 T / dXdot^2,   c = C Xdot = sum_k d/dX_k (dT/dXdot) Xdot_k - dT/dX,   N = dV/dX,

so the only things the two share are the kinematic definitions. Geometry and gravity are numbers
from the configuration; the 36 inertial parameters Theta stay symbols (everything is linear in
them), so one derivation serves every Theta.

The derivation takes about a second, not minutes, because nothing is simplified or expanded and
no big expression is ever differentiated as a whole: every intermediate quantity (trig values,
limb vectors, centres of mass, velocities, per-body energies) is a node of a straight-line
program and is differentiated once per variable with the chain rule (_Tape). The program is
printed as plain Python (math module) source; that text is cached on disk, keyed by the
geometry and a version string, and exec'd on load.

Usage: ``model = build(); model.mass_matrix(X)``; see LagrangeModel.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

_REPO = Path(__file__).resolve().parent.parent
if str(_REPO) not in sys.path:  # robotconfig lives at the repository root, not in site-packages
    sys.path.insert(0, str(_REPO))
from prm_sync import config  # noqa: E402

#: Bump when the derivation or the generated code changes, to invalidate old caches.
VERSION = "lagrange-reference-1"

DEFAULT_CACHE_DIR = _REPO / ".cache" / "lagrange"

N_THETA = 36
_PHI = (0, sp.pi / 2, sp.pi, 3 * sp.pi / 2)  # limb angles phi_1..phi_4
_RPU_LIMBS = (1, 3)  # 0-based indices of limbs 2 and 4; limbs 1 and 3 (0, 2) are SPR

# Generated functions: name -> argument names, in the order they are called.
_SIGNATURES = {
    "mass_matrix": ("X", "th"),
    "coriolis": ("X", "Xd", "th"),
    "gravity": ("X", "th"),
    "kinetic": ("X", "Xd", "th"),
    "potential": ("X", "th"),
    "platform_jacobian": ("X",),
}


# --------------------------------------------------------------------------------------------
# Symbolic derivation
# --------------------------------------------------------------------------------------------

def _rx(c: sp.Expr, s: sp.Expr) -> sp.Matrix:
    """Rotation about x by the angle with cosine c and sine s."""
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(c: sp.Expr, s: sp.Expr) -> sp.Matrix:
    """Rotation about y by the angle with cosine c and sine s."""
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _vee(w: sp.Matrix) -> sp.Matrix:
    """Vector of a skew-symmetric matrix [w x]."""
    return sp.Matrix([w[2, 1], w[0, 2], w[1, 0]])


class _Printer(PythonCodePrinter):
    """Python printer that writes floats exactly (SymPy's default keeps only 15 digits)."""

    def _print_Float(self, expr: sp.Float) -> str:
        return repr(float(expr))


class _Tape:
    """A straight-line program of SymPy symbols with memoised exact derivatives (chain rule).

    Each intermediate quantity is a symbol with a small defining expression. Differentiating
    the big nested expressions of T directly makes SymPy redo shared subtrees over and over
    (minutes); here every node is differentiated once per variable and the result is itself a
    node, which is forward-mode differentiation carried out symbolically.
    """

    def __init__(self, variables: Sequence[sp.Symbol]):
        self.defs: dict[sp.Symbol, sp.Expr] = {}  # insertion order is a topological order
        self.deps: dict[sp.Symbol, frozenset[sp.Symbol]] = {v: frozenset([v]) for v in variables}
        self._grad: dict[tuple[sp.Symbol, sp.Symbol], sp.Expr] = {}
        self._known: dict[sp.Expr, sp.Symbol] = {}  # expression -> node, to share repeats

    def let(self, expr: sp.Expr) -> sp.Expr:
        """A node for expr (numbers and single symbols stay as they are)."""
        expr = sp.sympify(expr)
        if expr.is_Number or expr.is_Symbol:
            return expr
        if expr in self._known:
            return self._known[expr]
        sym = sp.Symbol(f"w_{len(self.defs)}")
        self.defs[sym] = self._known[expr] = expr
        self.deps[sym] = frozenset().union(*(self.deps.get(s, frozenset())
                                             for s in expr.free_symbols))
        return sym

    def depends(self, expr: sp.Expr, v: sp.Symbol) -> bool:
        return any(v in self.deps.get(s, ()) for s in expr.free_symbols)

    def grad(self, expr: sp.Expr, v: sp.Symbol) -> sp.Expr:
        """Total derivative d expr / d v, as a node (or 0)."""
        expr = sp.sympify(expr)
        if not self.depends(expr, v):
            return sp.Integer(0)
        if expr == v:
            return sp.Integer(1)
        if expr not in self.defs:
            return self.let(self._chain(expr, v))
        key = (expr, v)
        if key not in self._grad:
            self._grad[key] = self.let(self._chain(self.defs[expr], v))
        return self._grad[key]

    def _chain(self, expr: sp.Expr, v: sp.Symbol) -> sp.Expr:
        # Sorted, not set order (which follows the string hash seed), so that every process
        # generates the same program and the same rounding.
        symbols = sorted(expr.free_symbols, key=sp.default_sort_key)
        return sp.Add(*(sp.diff(expr, s) * self.grad(s, v)
                        for s in symbols if v in self.deps.get(s, ())))

    def program(self, outputs: Sequence[sp.Expr]) -> list[tuple[sp.Symbol, sp.Expr]]:
        """The node assignments outputs need, in evaluation order."""
        needed: set[sp.Symbol] = set()
        stack = [s for e in outputs for s in sp.sympify(e).free_symbols]
        while stack:
            s = stack.pop()
            if s in self.defs and s not in needed:
                needed.add(s)
                stack.extend(self.defs[s].free_symbols)
        return [(s, e) for s, e in self.defs.items() if s in needed]


class _Derivation:
    """The energies of docs/model.md sections 1-3 and their Lagrange derivatives, on a _Tape."""

    def __init__(self, geometry: config.Geometry):
        self.X = sp.symbols("z alpha beta")
        self.Xd = sp.symbols("zd alphad betad")
        self.th = sp.symbols(f"th0:{N_THETA}")
        tape = self.tape = _Tape(self.X + self.Xd + self.th)
        let = tape.let
        z, al, be = self.X
        r_a, r_b, e1, e2 = (sp.Float(v) for v in (geometry.r_a, geometry.r_b,
                                                   geometry.e1, geometry.e2))
        g = [sp.Float(v) for v in geometry.gravity]

        # Platform pose (docs/model.md section 1).
        R = (_rx(let(sp.cos(al)), let(sp.sin(al))) * _ry(let(sp.cos(be)), let(sp.sin(be))))
        R = R.applyfunc(let)
        p = sp.Matrix([0, let(-z * sp.tan(al)), z])

        # Each body as (centre of mass, orientation), in the order of config.BODY_NAMES.
        bodies: list[tuple[sp.Matrix, sp.Matrix]] = [(p, R)]
        for i, phi in enumerate(_PHI):
            u = sp.Matrix([sp.cos(phi), sp.sin(phi), 0])
            b = r_b * u
            L = (p + R * (r_a * u) - b).applyfunc(let)
            d = let(sp.sqrt(let(L.dot(L))))
            s = (L / d).applyfunc(let)
            if i in _RPU_LIMBS:
                x = sp.Matrix([1, 0, 0])
                y = s.cross(x).applyfunc(let)
            else:
                y = R[:, 1]
                x = y.cross(s).applyfunc(let)
            Ri = sp.Matrix.hstack(x, y, s)
            bodies.append(((b + e1 * s).applyfunc(let), Ri))
            bodies.append(((b + (d - e2) * s).applyfunc(let), Ri))

        T = sp.Integer(0)
        V = sp.Integer(0)
        for k, (r, Rb) in enumerate(bodies):
            m, Ixx, Iyy, Izz = self.th[4 * k: 4 * k + 4]
            v = self.dt(r)
            # Body-frame angular velocity: vee(R^T Rdot) = R^T vee(Rdot R^T), so that
            # 1/2 w_b^T diag(I) w_b equals 1/2 w^T (R diag(I) R^T) w with w the exact world one.
            wb = _vee(Rb.T * self.dt(Rb)).applyfunc(let)
            T += let(m * v.dot(v) / 2
                     + (Ixx * wb[0] ** 2 + Iyy * wb[1] ** 2 + Izz * wb[2] ** 2) / 2)
            V += let(-m * sum(gj * rj for gj, rj in zip(g, r, strict=True)))
        self.T = let(T)
        self.V = let(V)

        # Lagrange's equations: d/dt(dT/dXdot) - dT/dX + dV/dX = F, with the Xddot part split off
        # as M Xddot; what remains of the time derivative at Xddot = 0 gives c.
        dT_dXd = [tape.grad(self.T, qd) for qd in self.Xd]
        self.M = sp.Matrix(3, 3, lambda j, k: tape.grad(dT_dXd[j], self.Xd[k]))
        self.c = sp.Matrix([let(self.dt(dT_dXd[j]) - tape.grad(self.T, self.X[j]))
                            for j in range(3)])
        self.N = sp.Matrix([tape.grad(self.V, q) for q in self.X])

        # Platform Jacobian J_p = [dp/dX; dw_p/dXdot] (6x3) for the external wrench (virtual work).
        wp = _vee(self.dt(R) * R.T).applyfunc(let)
        self.Jp = sp.Matrix(6, 3, lambda j, k: tape.grad(p[j], self.X[k]) if j < 3
                            else tape.grad(wp[j - 3], self.Xd[k]))

    def dt(self, expr: Any) -> Any:
        """Total time derivative along Xdot, as a node (expr must not depend on Xdot)."""
        if isinstance(expr, sp.MatrixBase):
            return expr.applyfunc(self.dt)
        return self.tape.let(sp.Add(*(self.tape.grad(expr, q) * qd
                                      for q, qd in zip(self.X, self.Xd, strict=True))))


def _function_source(name: str, args: Sequence[str], outputs: sp.Matrix | sp.Expr,
                     der: _Derivation) -> str:
    """Plain-Python source of one numeric function: the straight-line program of its outputs."""
    is_matrix = isinstance(outputs, sp.MatrixBase)
    exprs = list(outputs) if is_matrix else [outputs]
    printer = _Printer({"fully_qualified_modules": True})
    lines = [f"def {name}({', '.join(args)}):"]
    given: set[sp.Symbol] = set()
    for a in args:
        syms = {"X": der.X, "Xd": der.Xd, "th": der.th}[a]
        given.update(syms)
        lines.append(f"    {', '.join(str(s) for s in syms)}, = {a}")
    program = der.tape.program(exprs)
    free = set().union(*(e.free_symbols for _, e in program), *(sp.sympify(e).free_symbols
                                                                for e in exprs))
    missing = free - given - set(der.tape.defs)
    if missing:  # e.g. a mass matrix that depends on Xdot would be a derivation bug
        raise RuntimeError(f"{name} depends on {sorted(map(str, missing))}")
    lines += [f"    {sym} = {printer.doprint(e)}" for sym, e in program]
    values = [printer.doprint(e) for e in exprs]
    if is_matrix:
        rows, cols = outputs.shape
        shape = f"({rows},)" if cols == 1 else f"({rows}, {cols})"
        lines.append(f"    return numpy.array([{', '.join(values)}], dtype=float).reshape{shape}")
    else:
        lines.append(f"    return float({values[0]})")
    return "\n".join(lines) + "\n"


def _derive_sources(geometry: config.Geometry) -> dict[str, str]:
    der = _Derivation(geometry)
    outputs: dict[str, sp.Matrix | sp.Expr] = {
        "mass_matrix": der.M,
        "coriolis": der.c,
        "gravity": der.N,
        "kinetic": der.T,
        "potential": der.V,
        "platform_jacobian": der.Jp,
    }
    return {name: _function_source(name, _SIGNATURES[name], outputs[name], der)
            for name in _SIGNATURES}


# --------------------------------------------------------------------------------------------
# Cache of the generated source
# --------------------------------------------------------------------------------------------

def _cache_key(cfg: config.RobotConfig) -> str:
    text = repr((VERSION, cfg.geometry_hash(), sp.__version__))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _load_sources(path: Path) -> dict[str, str] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("version") != VERSION:
        return None
    sources = data.get("sources")
    if not isinstance(sources, dict) or set(sources) != set(_SIGNATURES):
        return None
    return sources


def _store_sources(path: Path, cfg: config.RobotConfig, sources: dict[str, str]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"version": VERSION, "geometry_hash": cfg.geometry_hash(), "sources": sources}
    # Write a temporary file in the same directory and rename it: concurrent builds (several
    # pytest processes) then each leave a complete file, never a torn one.
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f)
        os.chmod(tmp, 0o644)  # mkstemp makes it private; the cache is shared like a build dir
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _compile(sources: dict[str, str]) -> dict[str, Callable[..., Any]]:
    namespace: dict[str, Any] = {"math": math, "numpy": np}
    for name, src in sources.items():
        exec(compile(src, f"<lagrange_reference:{name}>", "exec"), namespace)
    return {name: namespace[name] for name in sources}


# --------------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------------

class LagrangeModel:
    """Numeric M, C Xdot, N and energies of one configuration; theta=None means cfg.theta()."""

    def __init__(self, cfg: config.RobotConfig, functions: dict[str, Callable[..., Any]]):
        self.config = cfg
        self.theta = cfg.theta()
        self._f = functions

    def _theta(self, theta: np.ndarray | Sequence[float] | None) -> np.ndarray:
        if theta is None:
            return self.theta
        th = np.asarray(theta, dtype=float).reshape(-1)
        if th.shape != (N_THETA,):
            raise ValueError(f"theta must have {N_THETA} elements, got {th.shape}")
        return th

    @staticmethod
    def _vec3(v: np.ndarray | Sequence[float], what: str) -> np.ndarray:
        a = np.asarray(v, dtype=float).reshape(-1)
        if a.shape != (3,):
            raise ValueError(f"{what} must have 3 elements, got {a.shape}")
        return a

    def mass_matrix(self, X: np.ndarray | Sequence[float],
                    theta: np.ndarray | Sequence[float] | None = None) -> np.ndarray:
        """M(X) = d^2 T / dXdot^2, shape (3, 3)."""
        return self._f["mass_matrix"](self._vec3(X, "X"), self._theta(theta))

    def coriolis_times_xdot(self, X: np.ndarray | Sequence[float],
                            Xdot: np.ndarray | Sequence[float],
                            theta: np.ndarray | Sequence[float] | None = None) -> np.ndarray:
        """c = C(X, Xdot) Xdot = sum_k d/dX_k (dT/dXdot) Xdot_k - dT/dX, shape (3,)."""
        return self._f["coriolis"](self._vec3(X, "X"), self._vec3(Xdot, "Xdot"),
                                   self._theta(theta))

    def gravity(self, X: np.ndarray | Sequence[float],
                theta: np.ndarray | Sequence[float] | None = None,
                wrench: np.ndarray | Sequence[float] | None = None) -> np.ndarray:
        """N(X) = dV/dX - J_p^T [f_e; n_e], shape (3,); wrench (6,) on the platform or None."""
        X = self._vec3(X, "X")
        N = self._f["gravity"](X, self._theta(theta))
        if wrench is not None:
            w = np.asarray(wrench, dtype=float).reshape(-1)
            if w.shape != (6,):
                raise ValueError(f"wrench must have 6 elements, got {w.shape}")
            N = N - self.platform_jacobian(X).T @ w
        return N

    def platform_jacobian(self, X: np.ndarray | Sequence[float]) -> np.ndarray:
        """J_p = [J_vp; J_wp] (6, 3): platform centre velocity and angular velocity per Xdot."""
        return self._f["platform_jacobian"](self._vec3(X, "X"))

    def kinetic_energy(self, X: np.ndarray | Sequence[float], Xdot: np.ndarray | Sequence[float],
                       theta: np.ndarray | Sequence[float] | None = None) -> float:
        """T(X, Xdot) of the nine bodies."""
        return self._f["kinetic"](self._vec3(X, "X"), self._vec3(Xdot, "Xdot"),
                                  self._theta(theta))

    def potential_energy(self, X: np.ndarray | Sequence[float],
                         theta: np.ndarray | Sequence[float] | None = None) -> float:
        """V(X) = -sum m g . r_com (zero at z_com = 0)."""
        return self._f["potential"](self._vec3(X, "X"), self._theta(theta))


def build(cfg: config.RobotConfig | None = None,
          cache_dir: str | Path | None = None) -> LagrangeModel:
    """Derive (or load from the cache) the reference model of a configuration.

    cache_dir defaults to $PRM_CACHE_DIR, else <repo>/.cache/lagrange.
    """
    cfg = config.load() if cfg is None else cfg
    if cache_dir is None:
        cache_dir = os.environ.get("PRM_CACHE_DIR") or DEFAULT_CACHE_DIR
    path = Path(cache_dir) / f"lagrange-{_cache_key(cfg)}.json"
    sources = _load_sources(path)
    if sources is not None:
        try:
            return LagrangeModel(cfg, _compile(sources))
        except Exception:  # a damaged cache entry is rebuilt, not fatal
            pass
    sources = _derive_sources(cfg.geometry)
    _store_sources(path, cfg, sources)
    return LagrangeModel(cfg, _compile(sources))


__all__ = ["VERSION", "LagrangeModel", "build"]
