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

import contextlib
import json
import os
import platform
import re
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from cffi import FFI

HERE = Path(__file__).resolve().parent
C_DIR = HERE / "c"  # the hand-written C: checked API, controllers, simulator
#: The hand-written C sources and headers, compiled with every generated model.
C_SOURCES = ("prm.c", "prm_control.c", "prm_batch.c")
#: The emitted sources (codegen.generate writes them; prm_config.h first in the cdef).
GENERATED_SOURCES = ("prm_kernels.c", "prm_lanes.c")
#: Hand-written headers (C_DIR) whose declarations the binding exposes, in include order.
CDEF_HEADERS = ("prm.h", "prm_control.h", "prm_base.h", "prm_batch.h")
# No -ffast-math: the runtime must reproduce the symbolic model to 1e-12. The strict warning
# flags are checked on the C sources by the tests; cffi's own wrapper is not pedantic-clean.
CFLAGS = ["-O2", "-std=c99", "-fno-fast-math"]
#: The optimisation levels `make_ffi` accepts instead of CFLAGS' -O2 (the tests build the
#: example robots at -O1: half the compile, the same results, tests/example_robots.py)
OPTIMIZATIONS = ("-O1", "-O2", "-O3")
#: On x86-64, the kernels are also built for x86-64-v3 (AVX2, FMA) and picked at load time by
#: the CPU (PRM_KERNEL in prm_real.h). Contraction to FMA is allowed for that build only (the
#: baseline has no FMA instruction); it changes the rounding of the kernels, a difference the
#: tests bound (tests/test_dispatch.py). PRM_SYNC_DISPATCH=0 at build time: baseline only.
DISPATCH_FLAGS = ["-DPRM_DISPATCH", "-ffp-contract=fast"]
BUILTIN_MODULE = "prm_sync._prm"
#: The fast caller (CPython + NumPy C API), one for every model: runtime/ext/_fastcall.c.
FASTCALL_MODULE = "prm_sync._fastcall"
FASTCALL_SOURCE = HERE / "ext" / "_fastcall.c"


def _default_generated() -> Path:
    """generated/ of the repository (beside runtime/), or prm_sync/generated when installed."""
    repo = HERE.parent / "generated"
    return repo if (repo / "prm_config.h").exists() else HERE / "generated"


def header_cdef(generated: Path, real: str = "double") -> str:
    """The cdef, read from the headers, so the C API is declared in one place.

    cffi parses plain declarations and integer #defines; comments, include guards, the
    C++ guards and the other preprocessor lines are dropped, and the integer constants of
    the headers (PRM_N_THETA, PRM_TRAJ_MAX_TERMS, ...) stay #defines.

    Parameters
    ----------
    generated : Path
        A generated model's directory (its prm_config.h).
    real : {"double", "float"}, optional
        The C type of ``prm_real``.

    Returns
    -------
    str
        Declarations for ``cffi.FFI.cdef``.

    Examples
    --------
    >>> from prm_sync.build_ffi import _default_generated, header_cdef
    >>> cdef = header_cdef(_default_generated())
    >>> "int prm_mass_matrix(" in cdef, "#define PRM_N_THETA 36" in cdef
    (True, True)
    """
    parts = [f"typedef {real} prm_real;"]  # "float" for a -DPRM_SINGLE build
    parts.append("#define PRM_LANES ...")  # prm_real.h's, by platform: the compiler's value
    macros: dict[str, int] = {}
    for name in ("prm_config.h",) + CDEF_HEADERS:
        # prm_config.h is the generation's; the declarations are the runtime's own.
        path = (generated if name == "prm_config.h" else C_DIR) / name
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


#: Prefix of the uniform trampolines `int prm_fc_<name>(void *const *args)` (see `trampolines`).
TRAMPOLINE_PREFIX = "prm_fc_"


def trampolines(cdef: str) -> tuple[str, str]:
    """Uniform entry points for prm_sync._fastcall: one per single-state function of the cdef.

    ``int prm_fc_<name>(void *const *args)`` calls ``prm_<name>(args[0], args[1], ...)``, so
    the fast caller can call any of them through one function-pointer type (calling a
    function through a pointer of another type would be undefined in C). Functions with a
    parameter that is not a pointer, and the batch functions, get none.

    Parameters
    ----------
    cdef : str
        Declarations, as from `header_cdef`.

    Returns
    -------
    tuple of str
        The declarations (for the cdef) and the definitions (for the extension's source).

    Examples
    --------
    >>> from prm_sync.build_ffi import trampolines
    >>> decl, src = trampolines("int prm_gravity(const prm_model *model, const prm_real *X, "
    ...                         "prm_real N[3]);")
    >>> decl
    'int prm_fc_gravity(void *const *args);'
    >>> "return prm_gravity(args[0], args[1], args[2]);" in src
    True
    """
    decls, defs = [], []
    for name, params in re.findall(r"^\s*(?:int|prm_status)\s+prm_(\w+)\s*\(([^;]*?)\)\s*;", cdef,
                                   flags=re.M | re.S):
        parts = [p.strip() for p in params.split(",")]
        if name.startswith("batch_") or not all(("*" in p or "[" in p) and "(" not in p
                                                for p in parts):
            continue
        decl = f"int {TRAMPOLINE_PREFIX}{name}(void *const *args)"
        call = ", ".join(f"args[{i}]" for i in range(len(parts)))
        decls.append(decl + ";")
        defs.append(f"{decl}\n{{\n    return prm_{name}({call});\n}}\n")
    return "\n".join(decls), "\n".join(defs)


def c_sources(generated: Path) -> list[Path]:
    """Every C source of a model: the emitted ones and the hand-written ones.

    Parameters
    ----------
    generated : Path
        A generated model's directory.

    Returns
    -------
    list of Path

    Examples
    --------
    >>> from pathlib import Path
    >>> from prm_sync.build_ffi import c_sources
    >>> [p.name for p in c_sources(Path("generated"))]
    ['prm_kernels.c', 'prm_lanes.c', 'prm.c', 'prm_control.c', 'prm_batch.c']
    """
    return [generated / s for s in GENERATED_SOURCES] + [C_DIR / s for s in C_SOURCES]


def dispatch_default() -> bool:
    """Whether kernels are multiversioned by default: on x86-64, unless PRM_SYNC_DISPATCH=0.

    Returns
    -------
    bool
        True on x86-64 (not Windows) unless the environment variable ``PRM_SYNC_DISPATCH``
        is ``0``.

    Examples
    --------
    >>> import os
    >>> from unittest import mock
    >>> from prm_sync.build_ffi import dispatch_default
    >>> with mock.patch.dict(os.environ, {"PRM_SYNC_DISPATCH": "0"}):
    ...     dispatch_default()
    False
    """
    if os.environ.get("PRM_SYNC_DISPATCH", "1").strip() == "0":
        return False
    return platform.machine().lower() in ("x86_64", "amd64") and sys.platform != "win32"


def _check_optimization(optimization: str) -> None:
    if optimization not in OPTIMIZATIONS:
        raise ValueError(f"optimization: expected one of {OPTIMIZATIONS}, got {optimization!r}")


def make_ffi(generated: Path | None = None, module: str = BUILTIN_MODULE,
             relative_to: Path | None = None, dispatch: bool | None = None,
             optimization: str = "-O2") -> FFI:
    """The cffi builder of a generated model (nothing is compiled yet).

    Parameters
    ----------
    generated : Path, optional
        A generated model's directory (default: the repository's generated/).
    module : str, optional
        The extension's module name.
    relative_to : Path, optional
        Give the source paths relative to this directory (setuptools refuses absolute
        source paths).
    dispatch : bool, optional
        Build the kernels for x86-64-v3 (AVX2, FMA) too, picked at load time by the CPU
        (default: `dispatch_default`, i.e. on x86-64 unless ``PRM_SYNC_DISPATCH=0``).
    optimization : {"-O1", "-O2", "-O3"}, optional
        The compiler's optimisation level in place of CFLAGS' -O2.

    Returns
    -------
    cffi.FFI
        With the cdef of `header_cdef` and the sources of `c_sources`.

    Raises
    ------
    ValueError
        For an optimisation level not in `OPTIMIZATIONS`.

    Examples
    --------
    >>> from prm_sync.build_ffi import make_ffi
    >>> type(make_ffi()).__name__
    'FFI'
    """
    if dispatch is None:
        dispatch = dispatch_default()
    _check_optimization(optimization)
    generated = Path(generated) if generated is not None else _default_generated()
    sources = c_sources(generated)
    # The runtime's headers first: a file left in an older generation's folder (its
    # prm_batch.h, before the batch loops became hand-written) cannot shadow them.
    dirs = [C_DIR, generated]
    if relative_to is not None:
        sources = [p.relative_to(relative_to) for p in sources]
        dirs = [p.relative_to(relative_to) for p in dirs]
    ffi = FFI()
    cdef = header_cdef(generated)
    decls, defs = trampolines(cdef)
    ffi.cdef(cdef + "\n" + decls)
    ffi.set_source(module, '#include "prm_control.h"\n#include "prm_batch.h"\n' + defs,
                   sources=[str(p) for p in sources], include_dirs=[str(d) for d in dirs],
                   extra_compile_args=[optimization, *CFLAGS[1:]]
                   + (DISPATCH_FLAGS if dispatch else []),
                   libraries=["m"])
    return ffi


def ffibuilder() -> FFI:
    """For setup.py's cffi_modules: the built-in model, paths relative to the project.

    Returns
    -------
    cffi.FFI

    Examples
    --------
    >>> from prm_sync.build_ffi import ffibuilder
    >>> type(ffibuilder()).__name__
    'FFI'
    """
    return make_ffi(HERE.parent / "generated", relative_to=HERE.parent)


def compile_extension(generated: Path, module: str, target_dir: Path,
                      dispatch: bool | None = None, optimization: str = "-O2") -> Path:
    """Compile a generated model into ``target_dir/<module>.<extension suffix>``.

    The intermediate files go to a temporary directory; an older extension of the same
    module in target_dir is replaced.

    Parameters
    ----------
    generated : Path
        A generated model's directory.
    module : str
        The extension's module name (``_prm_<geometry hash>`` for a generated model).
    target_dir : Path
        Where the extension goes.
    dispatch : bool, optional
        As for `make_ffi`.
    optimization : str, optional
        As for `make_ffi`.

    Returns
    -------
    Path
        The extension.

    Examples
    --------
    Compiling the kernels takes 10-20 s, so the call is not run here
    (``prm-sync generate`` and examples/tutorial_own_geometry.py do it):

    >>> import tempfile
    >>> from prm_sync.build_ffi import _default_generated, compile_extension
    >>> compile_extension(_default_generated(), "_prm_copy", tempfile.mkdtemp()
    ...                   ).name.startswith("_prm_copy")         # doctest: +SKIP
    True
    """
    generated = Path(generated).resolve()  # cffi compiles in its temporary directory
    with tempfile.TemporaryDirectory(prefix="prm-sync-build-") as tmp:
        built = _compile_in_child(generated, module, tmp, dispatch, optimization)
        return install_extension(built, target_dir, module)


class CompileError(RuntimeError):
    """The C compiler (run by cffi and setuptools) failed; the message holds its output.

    Examples
    --------
    >>> from prm_sync.build_ffi import CompileError
    >>> issubclass(CompileError, RuntimeError)
    True
    """


_BUILT = "prm-sync-built: "
# Run by the child: this file loaded by path (it imports nothing from the package).
_CHILD = ("import importlib.util, sys\n"
          "spec = importlib.util.spec_from_file_location('prm_sync_build_ffi', sys.argv[1])\n"
          "mod = importlib.util.module_from_spec(spec)\n"
          "spec.loader.exec_module(mod)\n"
          "mod._child(sys.argv[2])\n")


def _child(arguments: str) -> None:
    generated, module, tmp, dispatch, optimization = json.loads(arguments)
    ffi = make_ffi(Path(generated), module, dispatch=dispatch, optimization=optimization)
    print(_BUILT + str(ffi.compile(tmpdir=tmp, verbose=False)), flush=True)


def _compile_in_child(generated: Path, module: str, tmp: str, dispatch: bool | None,
                      optimization: str = "-O2") -> Path:
    """ffi.compile in a child process of its own process group (session), with the compiler
    processes setuptools starts: an interrupt of this process (KeyboardInterrupt, SIGTERM
    turned into one by prm_sync.cli) ends the whole group at once instead of leaving a
    compiler running."""
    _check_optimization(optimization)  # refused before a child is started
    arguments = json.dumps([str(generated), module, tmp, dispatch, optimization])
    posix = os.name == "posix"
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(Path(__file__).resolve()),
                             arguments], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=posix)
    try:
        out, err = proc.communicate()
    except BaseException:
        if posix:
            with contextlib.suppress(OSError):
                os.killpg(proc.pid, signal.SIGKILL)
        else:
            proc.kill()
        proc.wait()
        raise
    built = [line[len(_BUILT):] for line in out.splitlines() if line.startswith(_BUILT)]
    if proc.returncode != 0 or not built:
        output = "\n".join((err + out).strip().splitlines()[-40:])
        raise CompileError(f"compiling {generated} into {module} failed (exit status "
                           f"{proc.returncode}):\n{output}")
    return Path(built[-1])


def fastcall_extension(relative_to: Path | None = None) -> Any:
    """The setuptools Extension of prm_sync._fastcall (setup.py's ext_modules, `main`).

    Parameters
    ----------
    relative_to : Path, optional
        Give the source path relative to this directory (setuptools refuses absolute paths).

    Returns
    -------
    setuptools.Extension

    Examples
    --------
    >>> from prm_sync.build_ffi import fastcall_extension
    >>> fastcall_extension().name
    'prm_sync._fastcall'
    """
    import numpy
    from setuptools import Extension

    source = FASTCALL_SOURCE if relative_to is None else FASTCALL_SOURCE.relative_to(relative_to)
    return Extension(FASTCALL_MODULE, [str(source)], include_dirs=[numpy.get_include()],
                     extra_compile_args=["-O2"] if sys.platform != "win32" else [])


def compile_fastcall(target_dir: Path) -> Path:
    """Compile prm_sync._fastcall into ``target_dir/_fastcall.<extension suffix>``.

    Parameters
    ----------
    target_dir : Path
        Where the extension goes (runtime/ for `make build`).

    Returns
    -------
    Path
        The extension.

    Examples
    --------
    >>> from prm_sync.build_ffi import compile_fastcall
    >>> compile_fastcall(HERE).name                                 # doctest: +SKIP
    '_fastcall.cpython-311-x86_64-linux-gnu.so'
    """
    from setuptools import Distribution

    with tempfile.TemporaryDirectory(prefix="prm-sync-build-") as tmp:
        dist = Distribution({"ext_modules": [fastcall_extension()]})
        cmd = dist.get_command_obj("build_ext")
        cmd.build_lib, cmd.build_temp = str(Path(tmp) / "lib"), str(Path(tmp) / "temp")
        cmd.ensure_finalized()
        cmd.run()
        return install_extension(Path(cmd.get_ext_fullpath(FASTCALL_MODULE)), target_dir,
                        FASTCALL_MODULE)


#: The prefix of temporary files (prm_sync.fileio.TEMP_PREFIX; this file imports nothing
#: from the package).
TEMP_PREFIX = ".prm-tmp-"


def install_extension(built: Path, target_dir: Path, module: str) -> Path:
    """Copy a compiled extension into target_dir atomically, then remove any other build of
    the module there (one extension per module, never a stale twin).

    The copy goes to a temporary file beside the target, renamed over it: a failed or
    interrupted install (a full disk, Ctrl-C) leaves the earlier extension as it was, and a
    process that has the earlier one loaded keeps its (unchanged) mapping instead of crashing
    on a file rewritten in place.

    Parameters
    ----------
    built : Path
        The compiled extension.
    target_dir : Path
        The folder to install it into.
    module : str
        The module's dotted name (its last part names the stale builds to remove).

    Returns
    -------
    Path
        The installed file.

    Raises
    ------
    OSError
        If the copy fails; it names the target, not the source or the temporary file.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.build_ffi import install_extension
    >>> src, dst = pathlib.Path(tempfile.mkdtemp()), pathlib.Path(tempfile.mkdtemp())
    >>> _ = (dst / "_m.cpython-39-x86_64-linux-gnu.so").write_bytes(b"old build")
    >>> _ = (src / "_m.cpython-311-x86_64-linux-gnu.so").write_bytes(b"new build")
    >>> target = install_extension(src / "_m.cpython-311-x86_64-linux-gnu.so", dst, "pkg._m")
    >>> [p.name for p in dst.iterdir()], target.read_bytes()
    (['_m.cpython-311-x86_64-linux-gnu.so'], b'new build')
    """
    target = Path(target_dir) / built.name
    tmp = target.with_name(f"{TEMP_PREFIX}{os.getpid()}-{os.urandom(4).hex()}-{target.name}")
    try:
        with open(built, "rb") as src, open(tmp, "xb") as dst:
            shutil.copyfileobj(src, dst)
            dst.flush()
            os.fsync(dst.fileno())
        shutil.copymode(built, tmp)
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError) and exc.errno is not None and \
                exc.filename in (None, str(tmp)):
            raise type(exc)(exc.errno, exc.strerror, str(target)) from exc
        raise
    for stale in Path(target_dir).glob(module.rsplit(".", 1)[-1] + ".*.so"):
        if stale.name != target.name:
            stale.unlink()
    return target


def main() -> int:
    """``python -m prm_sync.build_ffi`` (make build): compile the built-in model in place.

    Returns
    -------
    int
        0.

    Examples
    --------
    >>> from prm_sync.build_ffi import main
    >>> main()                                                      # doctest: +SKIP
    built .../prm_sync/_prm.cpython-311-x86_64-linux-gnu.so
    0
    """
    target = compile_extension(_default_generated(), BUILTIN_MODULE, HERE)
    print(f"built {target}")
    print(f"built {compile_fastcall(HERE)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
