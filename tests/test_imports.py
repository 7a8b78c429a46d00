"""The package's import graph: no cycle between modules, no import of another module's private
name (issue 26). Read from the sources with `ast`, imports inside functions included; imports
under ``if TYPE_CHECKING:`` are for type checkers and do not run, so they are left out.

A submodule importing its own package (``from prm_sync import __version__`` in a submodule)
is Python's normal parent-before-child order and not counted as an edge.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from prm_sync.build_ffi import BUILTIN_MODULE, FASTCALL_MODULE

ROOT = Path(__file__).resolve().parent.parent
#: The repository's folders as the package's subpackages (pyproject.toml package-dir).
FOLDERS = {"runtime": "prm_sync", "robotconfig": "prm_sync.config",
           "codegen": "prm_sync.codegen", "generated": "prm_sync.generated"}
#: The compiled extensions (prm_sync.build_ffi): modules without a .py source.
EXTENSIONS = (BUILTIN_MODULE, FASTCALL_MODULE)


def modules() -> dict[str, Path]:
    """Module name -> source file, for every module of the package."""
    found: dict[str, Path] = {}
    for folder, package in FOLDERS.items():
        base = ROOT / folder
        for path in sorted(base.rglob("*.py")):
            parts = list(path.relative_to(base).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            name = ".".join([package, *parts])
            # runtime/ is prm_sync: its subfolders that are other subpackages are not under it
            if folder == "runtime" and parts and parts[0] in ("templates", "c", "ext"):
                continue
            found[name] = path
    return found


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If):
            test = node.test
            name = test.id if isinstance(test, ast.Name) else (
                test.attr if isinstance(test, ast.Attribute) else None)
            if name == "TYPE_CHECKING":
                for child in node.body:
                    skip.update(id(n) for n in ast.walk(child))
    return skip


def imports(name: str, path: Path, known: dict[str, Path]
            ) -> list[tuple[str, str | None, int]]:
    """(imported module, imported name or None, line) of every import that runs."""
    tree = ast.parse(path.read_text(), str(path))
    skip = _type_checking_nodes(tree)
    package = name if _is_package(path) else name.rpartition(".")[0]
    out: list[tuple[str, str | None, int]] = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("prm_sync"):
                    out.append((alias.name, None, node.lineno))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if not source.startswith("prm_sync"):
                continue
            for alias in node.names:
                sub = f"{source}.{alias.name}"
                if sub in known or sub in EXTENSIONS:  # `from pkg import module`
                    out.append((sub, None, node.lineno))
                else:
                    out.append((source, alias.name, node.lineno))
    return out


def graph() -> tuple[dict[str, set[str]], list[str]]:
    """The edges between modules, and every import of another module's private name."""
    known = modules()
    edges: dict[str, set[str]] = {m: set() for m in known}
    private: list[str] = []
    for name, path in known.items():
        for target, imported, line in imports(name, path, known):
            if target in EXTENSIONS:
                continue
            if target not in known or target == name:
                continue
            if imported is not None and imported.startswith("_") and not (
                    imported.startswith("__") and imported.endswith("__")):
                private.append(f"{path.relative_to(ROOT)}:{line}: {name} imports "
                               f"{target}.{imported}")
            if _is_package(known[target]) and name.startswith(target + "."):
                continue  # a submodule's own package
            edges[name].add(target)
    return edges, private


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def test_the_graph_is_read() -> None:
    # The checker itself: it sees imports inside functions, relative imports and modules
    # imported by `from pkg import module`.
    edges, _ = graph()
    assert "prm_sync.model" in edges["prm_sync.simulation"]
    assert "prm_sync.codegen.pipeline" in edges["prm_sync.codegen.generate"]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle() -> None:
    edges, _ = graph()
    found = cycles(edges)
    assert not found, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in found)


def test_no_import_of_private_names() -> None:
    _, private = graph()
    assert not private, "imports of another module's private names:\n" + "\n".join(private)


@pytest.mark.parametrize("snippet, expected", [
    ("from ._x import y\n", []),
    ("from .model import _array\n", ["_array"]),
])
def test_private_names_are_found(tmp_path: Path, snippet: str, expected: list[str]) -> None:
    path = tmp_path / "m.py"
    path.write_text(snippet)
    known = {"prm_sync.model": path, "prm_sync._x": path}
    got = [n for _, n, _ in imports("prm_sync.m", path, known) if n and n.startswith("_")]
    assert got == expected
