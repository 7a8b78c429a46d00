"""Sphinx directive ``.. c-header:: PATH``: a C header's comments and declarations as a page.

The hand-written headers (runtime/c/*.h) document the C API in their comments: a file comment
on conventions and statuses, and a comment before (or after, on the same line) each
declaration. This directive renders them without Doxygen:

- the file comment becomes a literal block (it is laid out in columns);
- each function prototype becomes a ``c:function`` of Sphinx's C domain (indexed, linkable),
  with the comment before it as its description;
- each ``typedef struct``/``typedef enum`` becomes a ``c:type`` with its full definition (its
  members keep their comments) as a code block, and each anonymous ``enum { ... };`` its
  enumerators as ``c:enumerator`` entries;
- ``#define`` lines after the include guard become ``c:macro`` entries.

The comments are shown as literal text, so that ASCII mathematics such as ``|alpha|`` or
``J0^T J0`` is never read as reStructuredText markup.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import directives
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective

_COMMENT = re.compile(r"/\*.*?\*/", re.S)


@dataclass
class Item:
    """One declaration of a header and the comment that documents it."""

    kind: str  # "function", "type", "enum", "macro"
    name: str
    code: str  # the declaration (functions: without comments, on one line)
    comment: str


def _clean_comment(text: str) -> str:
    """The text of a /* ... */ comment, without the delimiters and the leading ' * '."""
    body = text.strip()[2:-2]
    lines = body.splitlines()
    out = []
    for line in lines:
        stripped = line.strip()
        if stripped.startswith("*"):
            stripped = stripped[1:]
            if stripped.startswith(" "):
                stripped = stripped[1:]
            out.append(stripped.rstrip())
        else:
            out.append(line.strip() if not out else line.rstrip())
    while out and not out[0].strip():
        out.pop(0)
    while out and not out[-1].strip():
        out.pop()
    # Keep relative indentation of continuation lines.
    return "\n".join(out)


def _split(text: str) -> tuple[str, list[tuple[list[str], str]]]:
    """(file comment, [(comments, code)]): the header split into top-level chunks.

    A chunk is the code up to a top-level ';' (or a preprocessor line), with the comments
    found just before it.
    """
    file_comment = ""
    m = re.match(r"\s*(/\*.*?\*/)", text, re.S)
    if m:
        file_comment = _clean_comment(m.group(1))
        text = text[m.end():]
    chunks: list[tuple[list[str], str]] = []
    pending: list[str] = []
    code = ""
    depth = 0
    i = 0
    while i < len(text):
        if text.startswith("/*", i):
            j = text.index("*/", i) + 2
            comment = text[i:j]
            if depth or code.strip():
                code += comment
            else:
                pending.append(_clean_comment(comment))
            i = j
            continue
        ch = text[i]
        if not code.strip() and depth == 0 and text.startswith('extern "C"', i):
            i = text.index("{", i) + 1  # the C++ guard's block: its contents are top level
            continue
        if ch == "}" and not code.strip() and depth == 0:
            i += 1  # the end of the C++ guard's block
            continue
        if ch == "#" and not code.strip() and depth == 0:
            j = text.find("\n", i)
            j = len(text) if j < 0 else j
            line = text[i:j]
            while line.endswith("\\"):
                k = text.find("\n", j + 1)
                k = len(text) if k < 0 else k
                line += text[j:k]
                j = k
            chunks.append((pending, line.strip()))
            pending = []
            i = j
            continue
        if ch == "\n" and not code.strip() and depth == 0:
            # A blank line between a comment and the code detaches a section comment.
            if text.startswith("\n\n", i) and pending:
                chunks.append((pending, ""))
                pending = []
        code += ch
        if ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
        elif ch == ";" and depth == 0:
            # A trailing comment on the same line belongs to this declaration.
            rest = text[i + 1:]
            t = re.match(r"[ \t]*(/\*.*?\*/)", rest, re.S)
            if t:
                pending.append(_clean_comment(t.group(1)))
                i += t.end()
            chunks.append((pending, code.strip()))
            pending, code = [], ""
        i += 1
    if pending:
        chunks.append((pending, ""))
    return file_comment, chunks


def parse_header(text: str) -> tuple[str, list[Item]]:
    """The file comment and the documented declarations of a header."""
    file_comment, chunks = _split(text)
    items: list[Item] = []
    guard: str | None = None
    for comments, code in chunks:
        if len(comments) > 1 and "\n" not in comments[0] and len(comments[0]) < 50:
            items.append(Item("rubric", "", "", comments[0]))  # a section title: /* Kinematics */
            comments = comments[1:]
        comment = "\n\n".join(comments)
        if not code:
            if comment:
                items.append(Item("text", "", "", comment))
            continue
        if code.startswith("#"):
            m = re.match(r"#\s*ifndef\s+(\w+)", code)
            if m and guard is None:
                guard = m.group(1)
                continue
            m = re.match(r"#\s*define\s+(\w+)(.*)", code, re.S)
            if m and m.group(1) != guard:
                items.append(Item("macro", m.group(1), code, comment))
            elif comment:
                items.append(Item("text", "", "", comment))
            continue
        if code.startswith('extern "C"') or code == "}":
            continue
        flat = " ".join(_COMMENT.sub(" ", code).split())
        m = re.match(r"typedef\s+(struct|enum)\s*\{.*\}\s*(\w+)\s*;$", flat, re.S)
        if m:
            items.append(Item("type", m.group(2), code, comment))
            continue
        m = re.match(r"enum\s*\{(.*)\}\s*;$", flat, re.S)
        if m:
            items.append(Item("enum", "", code, comment))
            continue
        m = re.match(r"(.+?)\b(\w+)\s*\((.*)\)\s*;$", flat, re.S)
        if m:
            items.append(Item("function", m.group(2), flat[:-1].strip(), comment))
            continue
        items.append(Item("code", "", code, comment))
    return file_comment, items


def _literal(text: str, indent: str = "") -> list[str]:
    """reST lines of a literal block holding text (or nothing for no text)."""
    if not text.strip():
        return []
    lines = [f"{indent}.. code-block:: text", ""]
    lines += [f"{indent}   {line}" if line.strip() else "" for line in text.splitlines()]
    lines.append("")
    return lines


def render(path: Path, title_level: str = "-") -> list[str]:
    """reST lines documenting one header."""
    file_comment, items = parse_header(path.read_text())
    out: list[str] = []
    out += _literal(file_comment)
    for item in items:
        if item.kind == "rubric":
            out += [f".. rubric:: {item.comment}", ""]
        elif item.kind == "text":
            out += _literal(item.comment)
        elif item.kind == "function":
            out += [f".. c:function:: {item.code}", ""]
            out += _literal(item.comment, "   ")
        elif item.kind == "type":
            out += [f".. c:type:: {item.name}", ""]
            out += _literal(item.comment, "   ")
            out += ["   .. code-block:: c", ""]
            out += [f"      {line}" if line.strip() else "" for line in item.code.splitlines()]
            out.append("")
        elif item.kind == "enum":
            names = re.findall(r"\b(PRM_\w+)\s*=\s*(\w+)", item.code)
            out += _literal(item.comment)
            for name, value in names:
                out += [f".. c:macro:: {name}", "", f"   = ``{value}``", ""]
        elif item.kind == "macro":
            m = re.match(r"#\s*define\s+(\w+)(.*)", item.code, re.S)
            assert m is not None
            out += [f".. c:macro:: {m.group(1)}", ""]
            value = " ".join(_COMMENT.sub(" ", m.group(2)).split())
            if value:
                out += [f"   ``{value}``", ""]
            out += _literal(item.comment, "   ")
        else:
            out += [".. code-block:: c", ""]
            out += [f"   {line}" if line.strip() else "" for line in item.code.splitlines()]
            out.append("")
            out += _literal(item.comment)
    return out


class CHeader(SphinxDirective):
    """``.. c-header:: ../runtime/c/prm.h`` (relative to the document)."""

    required_arguments = 1
    option_spec = {"no-file-comment": directives.flag}

    def run(self) -> list[nodes.Node]:
        _, path = self.env.relfn2path(self.arguments[0], self.env.docname)
        header = Path(path)
        self.env.note_dependency(path)
        lines = render(header)
        container = nodes.container()
        self.state.nested_parse(StringList(lines, source=str(header)), self.content_offset,
                                container)
        return container.children


def setup(app):  # noqa: ANN001 - the Sphinx application
    app.add_directive("c-header", CHeader)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}
