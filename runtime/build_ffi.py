"""Compile a generated model and the hand-written C into a cffi extension (API mode).

Used three ways, never at import of the runtime:
- `python -m prm_sync.build_ffi` (make build): the built-in model of the repository,
  generated/ + runtime/c/, into `prm_sync._prm` beside the sources;
- setup.py's cffi_modules (pip install / wheel builds): the same, relative to the project;
- `prm-sync generate --out DIR` (prm_sync.library.compile_model): a user's generated model
  into `DIR/_prm_<geometry hash>.so`.

This file is also executed stand-alone by cffi's setuptools hook, so it imports nothing from
the package.
"""

from __future__ import annotations

import re
import shutil
import sys
import tempfile
from pathlib import Path

from cffi import FFI

HERE = Path(__file__).resolve().parent
C_DIR = HERE / "c"  # the hand-written C: checked API, controllers, simulator
#: The hand-written C sources and headers, compiled with every generated model.
C_SOURCES = ("prm.c", "prm_control.c")
#: The emitted sources (codegen.generate writes them; prm_config.h first in the cdef).
GENERATED_SOURCES = ("prm_kernels.c", "prm_batch.c")
#: Headers whose declarations the binding exposes, in include order.
CDEF_HEADERS = ("prm.h", "prm_control.h", "prm_base.h", "prm_batch.h")
# No -ffast-math: the runtime must reproduce the symbolic model to 1e-12. The strict warning
# flags are checked on the C sources by the tests; cffi's own wrapper is not pedantic-clean.
CFLAGS = ["-O2", "-std=c99", "-fno-fast-math"]
BUILTIN_MODULE = "prm_sync._prm"


def _default_generated() -> Path:
    """generated/ of the repository (beside runtime/), or prm_sync/generated when installed."""
    repo = HERE.parent / "generated"
    return repo if (repo / "prm_config.h").exists() else HERE / "generated"


def header_cdef(generated: Path, real: str = "double") -> str:
    """The cdef, read from the headers, so the C API is declared in one place.

    cffi parses plain declarations and integer #defines; comments, include guards, the
    C++ guards and the other preprocessor lines are dropped, and the integer constants of
    the headers (PRM_N_THETA, PRM_TRAJ_MAX_TERMS, ...) stay #defines.
    """
    parts = [f"typedef {real} prm_real;"]  # "float" for a -DPRM_SINGLE build
    macros: dict[str, int] = {}
    for name in ("prm_config.h",) + CDEF_HEADERS:
        path = (generated if (generated / name).exists() else C_DIR) / name
        text = path.read_text()
        # Integer constants (sizes) survive as #defines, which cffi understands.
        found = re.findall(r"^#define (PRM_\w+) (\d+)\s*(?:/\*.*)?$", text, flags=re.M)
        macros.update((k, int(v)) for k, v in found)
        parts += [f"#define {k} {v}" for k, v in found]
        if name == "prm_config.h":
            continue
        text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
        text = re.sub(r"#ifdef __cplusplus.*?#endif", "", text, flags=re.S)
        parts.append("\n".join(_conditional_lines(text.splitlines(), macros, path)))
    return "\n".join(parts)


def _conditional_lines(lines: list[str], macros: dict[str, int], path: Path) -> list[str]:
    """The lines of a header without preprocessor lines, keeping only the branches of
    `#if NAME` / `#if !NAME` (... `#else` ... `#endif`) that the integer macros of
    prm_config.h select (robot-specific members such as limits.alpha_max); #ifndef/#ifdef
    (the include guards) keep their contents."""
    out, stack = [], []  # stack: whether each enclosing branch is kept
    for ln in lines:
        d = ln.strip()
        if d.startswith("#if "):
            expr = d[4:].strip()
            neg = expr.startswith("!")
            key = expr.lstrip("!").strip()
            if key not in macros:
                raise ValueError(f"{path}: #if {expr}: unknown macro (prm_config.h)")
            stack.append(bool(macros[key]) != neg)
        elif d.startswith(("#ifndef", "#ifdef")):
            stack.append(True)
        elif d.startswith("#else"):
            stack[-1] = not stack[-1]
        elif d.startswith("#endif"):
            stack.pop()
        elif not d.startswith("#") and all(stack):
            out.append(ln)
    return out


def c_sources(generated: Path) -> list[Path]:
    """Every C source of a model: the emitted ones and the hand-written ones."""
    return [generated / s for s in GENERATED_SOURCES] + [C_DIR / s for s in C_SOURCES]


def make_ffi(generated: Path | None = None, module: str = BUILTIN_MODULE,
             relative_to: Path | None = None) -> FFI:
    """The FFI builder of a generated model (sources relative to relative_to if given:
    setuptools refuses absolute source paths)."""
    generated = Path(generated) if generated is not None else _default_generated()
    sources = c_sources(generated)
    dirs = [generated, C_DIR]
    if relative_to is not None:
        sources = [p.relative_to(relative_to) for p in sources]
        dirs = [p.relative_to(relative_to) for p in dirs]
    ffi = FFI()
    ffi.cdef(header_cdef(generated))
    ffi.set_source(module, '#include "prm_control.h"\n#include "prm_batch.h"\n',
                   sources=[str(p) for p in sources], include_dirs=[str(d) for d in dirs],
                   extra_compile_args=CFLAGS, libraries=["m"])
    return ffi


def ffibuilder() -> FFI:
    """For setup.py's cffi_modules: the built-in model, paths relative to the project."""
    return make_ffi(HERE.parent / "generated", relative_to=HERE.parent)


def compile_extension(generated: Path, module: str, target_dir: Path) -> Path:
    """Compile into target_dir/<module>.<ext suffix>; the intermediate files go to a temporary
    directory. Returns the extension's path."""
    generated = Path(generated).resolve()  # cffi compiles in its temporary directory
    with tempfile.TemporaryDirectory(prefix="prm-sync-build-") as tmp:
        built = Path(make_ffi(generated, module).compile(tmpdir=tmp, verbose=False))
        target = Path(target_dir) / built.name
        for stale in Path(target_dir).glob(module.rsplit(".", 1)[-1] + ".*.so"):
            stale.unlink()  # one extension per module, never a stale twin
        shutil.copyfile(built, target)
    return target


def main() -> int:
    target = compile_extension(_default_generated(), BUILTIN_MODULE, HERE)
    print(f"built {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
