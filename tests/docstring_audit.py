"""The public API of prm_sync and what its docstrings must hold (used by tests/test_docs.py).

Public: every module of the package except generated code and private modules (a leading
underscore); in a module, the names of its ``__all__`` if it has one, else every name without
a leading underscore that the module defines (not imports); in a public class, every method
and property it defines without a leading underscore.

Required (numpydoc sections):
- every public module, class, function, method and property has a docstring;
- a function or method that takes parameters (besides self/cls) has a ``Parameters`` section;
- one that returns something (an annotation other than None) has ``Returns`` (or ``Yields``);
- every public class, function and method (not properties, not dunders) has an
  ``Examples`` section with at least one ``>>>`` line; these run as doctests.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
from collections.abc import Iterator
from dataclasses import dataclass
from types import ModuleType

import prm_sync

#: Modules that are not documented API: emitted code and the package's entry point.
SKIP_MODULES = ("prm_sync.generated", "prm_sync.__main__")


@dataclass(frozen=True)
class Entry:
    name: str  # dotted name
    kind: str  # module, class, function, method, property
    obj: object


def modules() -> list[ModuleType]:
    """Every public module of prm_sync (imports codegen only if casadi is installed)."""
    out = [prm_sync]
    # config and codegen are mapped onto the package by setuptools' package-dir, so they are
    # not found under prm_sync.__path__ in an editable install: walk them by name.
    found = [info.name for info in pkgutil.walk_packages(prm_sync.__path__, "prm_sync.")]
    for sub in ("prm_sync.config", "prm_sync.codegen"):
        if sub.endswith("codegen") and importlib.util.find_spec("casadi") is None:
            continue
        package = importlib.import_module(sub)
        found += [sub] + [i.name for i in pkgutil.walk_packages(package.__path__, sub + ".")]
    for name in dict.fromkeys(found):
        if any(part.startswith("_") for part in name.split(".")[1:]):
            continue
        if name.startswith(SKIP_MODULES):
            continue
        if name.startswith("prm_sync.codegen") and importlib.util.find_spec("casadi") is None:
            continue
        out.append(importlib.import_module(name))
    return out


def _public_names(module: ModuleType) -> list[str]:
    if hasattr(module, "__all__"):
        return [n for n in module.__all__ if not n.startswith("_")]
    names = []
    for n, obj in vars(module).items():
        if n.startswith("_"):
            continue
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == module.__name__:
            names.append(n)
    return names


def entries() -> Iterator[Entry]:
    """Every public object of the package, once (by the module that defines it)."""
    seen: set[int] = set()
    for module in modules():
        yield Entry(module.__name__, "module", module)
        for n in _public_names(module):
            obj = getattr(module, n)
            if not (inspect.isfunction(obj) or inspect.isclass(obj)):
                continue
            if id(obj) in seen or obj.__module__ != module.__name__:
                continue  # re-exported: documented where it is defined
            seen.add(id(obj))
            qual = f"{module.__name__}.{n}"
            if inspect.isclass(obj):
                yield Entry(qual, "class", obj)
                for m, member in vars(obj).items():
                    if m.startswith("_"):
                        continue
                    if isinstance(member, property):
                        yield Entry(f"{qual}.{m}", "property", member)
                    elif isinstance(member, (staticmethod, classmethod)):
                        yield Entry(f"{qual}.{m}", "method", member.__func__)
                    elif inspect.isfunction(member) and member.__module__ == module.__name__:
                        # (not methods a base class generates, like matplotlib's Artist.set)
                        yield Entry(f"{qual}.{m}", "method", member)
            else:
                yield Entry(qual, "function", obj)


def _has_section(doc: str, section: str) -> bool:
    return re.search(rf"^\s*{section}\n\s*-{{3,}}\s*$", doc, re.M) is not None


def problems(entry: Entry) -> list[str]:
    """What the docstring of entry lacks (empty when it is complete)."""
    doc = inspect.getdoc(entry.obj) if entry.kind != "property" else entry.obj.__doc__
    if not doc or not doc.strip():
        return ["no docstring"]
    out = []
    if entry.kind in ("function", "method"):
        func = entry.obj
        try:
            sig = inspect.signature(func)
        except (TypeError, ValueError):
            sig = None
        if sig is not None:
            params = [p for p in sig.parameters.values() if p.name not in ("self", "cls")]
            if params and not _has_section(doc, "Parameters"):
                out.append("no Parameters section")
            ret = sig.return_annotation
            returns = ret is not inspect.Signature.empty and ret not in (None, "None")
            if returns and not (_has_section(doc, "Returns") or _has_section(doc, "Yields")):
                out.append("no Returns section")
    if entry.kind in ("class", "function", "method"):
        if not _has_section(doc, "Examples") or ">>>" not in doc:
            out.append("no Examples section with >>>")
    return out


def report() -> dict[str, list[str]]:
    return {e.name: p for e in entries() if (p := problems(e))}


if __name__ == "__main__":
    bad = report()
    total = sum(1 for _ in entries())
    for name, p in bad.items():
        print(f"{name}: {', '.join(p)}")
    print(f"{len(bad)} of {total} public objects incomplete")
