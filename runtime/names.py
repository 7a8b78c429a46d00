r"""Names in robot descriptions and configurations, and the escapers of text in emitted C.

A description's names end up in generated files: the robot's name, coordinate, limb and body
names and units in comments of ``prm_config.h`` and ``prm_params.h``, the robot's name in a
C string (``PRM_ROBOT_NAME``), all of them in the model's metadata (``prm_meta.json``, data).
Two defences, both needed:

- the readers accept only the character sets of `RULES` (docs/robots.md, "Names") and refuse
  anything else with an error naming the file and the key (`problem` says why);
- every emitter writes text into C through one escaper per context, whatever the readers
  accepted: `c_comment` for the inside of a ``/* ... */`` comment, `c_string` for a string
  literal. Neither output can end a comment, start a line, splice lines or form a trigraph.

Examples
--------
>>> from prm_sync.names import c_comment, c_string, problem
>>> problem("robot", "3-RPS (bench)") is None
True
>>> print(problem("limb", "x */ int y; /*"))
expected letters, digits and _ (at most 32 characters), got ' ' at 1
>>> print(c_comment("a */ b"), c_string('say "hi"'))
a *%2F b "say \"hi\""
"""

from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = ["Rule", "RULES", "problem", "c_comment", "c_string"]


@dataclass(frozen=True)
class Rule:
    """The accepted form of one kind of name (an entry of `RULES`).

    Parameters
    ----------
    what : str
        The character set in words, for messages and docs/robots.md.
    pattern : str
        A regular expression the whole name must match (ASCII only).
    max_length : int
        The longest accepted name.
    min_length : int, optional
        The shortest (default 1: not empty).

    Examples
    --------
    >>> from prm_sync.names import RULES
    >>> RULES["limb"].max_length
    32
    """

    what: str
    pattern: str
    max_length: int
    min_length: int = 1


#: The accepted names, by kind (docs/robots.md, "Names").
RULES: dict[str, Rule] = {
    "robot": Rule("letters, digits, space and - _ . + ( ), starting with a letter or digit",
                  r"[A-Za-z0-9 _.+()\-]", 64),
    "coordinate": Rule("an ASCII identifier: a letter or _, then letters, digits, _",
                       r"[A-Za-z_][A-Za-z0-9_]*", 32),
    "limb": Rule("letters, digits and _", r"[A-Za-z0-9_]", 32),
    "unit": Rule("letters, digits, space and / ^ * . - (not */ or /*)", r"[A-Za-z0-9 /^*.\-]",
                 16, min_length=0),
}


def problem(kind: str, value: object) -> str | None:
    r"""Why `value` is not an accepted name of this kind, or None if it is.

    Parameters
    ----------
    kind : {"robot", "coordinate", "limb", "unit"}
        The kind of name (`RULES`).
    value : object
        The value read (anything: a non-string is refused).

    Returns
    -------
    str or None
        The reason (the character set, the length, the first character at fault), for a
        message that also names the file and the key.

    Examples
    --------
    >>> from prm_sync.names import problem
    >>> problem("limb", "left_2") is None
    True
    >>> print(problem("limb", "l\x00"))
    expected letters, digits and _ (at most 32 characters), got '\x00' at 1
    >>> print(problem("unit", "m*/s"))
    expected letters, digits, space and / ^ * . - (not */ or /*) (at most 16 characters), got "*/"
    """
    rule = RULES[kind]
    if not isinstance(value, str):
        return f"expected a string ({rule.what})"
    expected = f"expected {rule.what} (at most {rule.max_length} characters)"
    if len(value) < rule.min_length:
        return f"{expected}, got an empty string"
    if len(value) > rule.max_length:
        return f"{expected}, got {len(value)} characters"
    if kind == "coordinate":
        if not re.fullmatch(rule.pattern, value, flags=re.ASCII):
            bad = next((i for i, c in enumerate(value)
                        if not re.fullmatch(r"[A-Za-z0-9_]", c)), 0)
            return f"{expected}, got {value[bad]!r} at {bad}" if value else expected
        return None
    for i, c in enumerate(value):
        if not re.fullmatch(rule.pattern, c, flags=re.ASCII):
            return f"{expected}, got {c!r} at {i}"
    if kind == "robot" and not re.fullmatch(r"[A-Za-z0-9]", value[0], flags=re.ASCII):
        return f"{expected}, got {value[0]!r} at 0"
    for pair in ("*/", "/*"):
        if pair in value:
            return f"{expected}, got \"{pair}\""
    return None


#: Characters that c_comment keeps as they are: printable ASCII but for the escape
#: character % and the backslash (no line splice), each kept only where it cannot pair up
#: with its neighbour into "*/", "/*" or "??" (a trigraph).
_COMMENT_SAFE = frozenset(chr(c) for c in range(0x20, 0x7F)) - {"%", "\\"}


def c_comment(text: str) -> str:
    r"""Text made safe for the inside of a C comment ``/* ... */``, on one line.

    Printable ASCII stays as it is, except that the second character of ``*/``, ``/*`` and
    ``??``, a ``*`` or ``/`` at either end, and every ``%``, backslash, control character
    (newline, NUL, ...) and non-ASCII character (as UTF-8 bytes) are written ``%XX`` (hex).
    So the result cannot end the comment, open a nested one, continue onto a preprocessor
    line, splice lines (backslash, ``??/``) or form a trigraph, whatever the text; ``%XX``
    reads back with `urllib.parse.unquote`.

    Parameters
    ----------
    text : str
        Any text (a name, a path).

    Returns
    -------
    str
        The text to write between ``/*`` and ``*/`` (without them).

    Examples
    --------
    >>> from urllib.parse import unquote
    >>> from prm_sync.names import c_comment
    >>> print(c_comment("x */ #define N 9 /* ??/"))
    x *%2F #define N 9 /%2A ?%3F%2F
    >>> unquote(c_comment("a\nb */")) == "a\nb */"
    True
    """
    out: list[str] = []
    prev = ""
    last = len(text) - 1
    for i, c in enumerate(text):
        # "*" and "/" at either end are escaped too: the result is safe next to any delimiter.
        edge = c in "*/" and i in (0, last)
        if c in _COMMENT_SAFE and not edge and prev + c not in ("*/", "/*", "??"):
            out.append(c)
            prev = c
        else:
            out.append("".join(f"%{b:02X}" for b in c.encode("utf-8", "surrogatepass")))
            prev = ""
    return "".join(out)


def c_string(text: str) -> str:
    r"""A C99 string literal (with its quotes) whose value is the UTF-8 bytes of `text`.

    Printable ASCII stays as it is, except ``"``, backslash and ``?`` (escaped: no trigraph);
    everything else (NUL, newline, non-ASCII bytes) is a three-digit octal escape, which
    cannot run into the next character as a hex escape would. (C99 promises literals of
    4095 characters only: a longer text is exact with gcc or clang but draws a -pedantic
    warning; the readers accept names of at most 64.)

    Parameters
    ----------
    text : str
        Any text.

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.names import c_string
    >>> print(c_string('a"b\\c??/\n\u00e9'))
    "a\"b\\c\?\?/\012\303\251"
    """
    out = ['"']
    for b in text.encode("utf-8", "surrogatepass"):
        c = chr(b)
        if c in '"\\?':
            out.append("\\" + c)
        elif 0x20 <= b < 0x7F:
            out.append(c)
        else:
            out.append(f"\\{b:03o}")
    out.append('"')
    return "".join(out)
