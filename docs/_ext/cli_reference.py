"""Sphinx directive ``.. cli-reference:: module:function``: an argparse command line as a page.

It calls the function (which returns an `argparse.ArgumentParser`, e.g.
``prm_sync.cli:build_parser``) and renders the program's description, one section per
subcommand with its description, its usage line and every argument (flags, metavar, choices,
default, help), and the epilog. The page is made from the parser the command runs, so it
cannot drift from it.
"""

from __future__ import annotations

import argparse
import importlib
import re

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles

_SPECIAL = re.compile(r"([\\*`|_])")


def escape(text: str) -> str:
    """Text as reStructuredText that shows it verbatim (no markup)."""
    return _SPECIAL.sub(r"\\\1", text)


def _usage(parser: argparse.ArgumentParser) -> str:
    formatter = parser._get_formatter()
    formatter.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups,
                        prefix="")
    return formatter.format_help().strip()


def _argument(action: argparse.Action) -> list[str]:
    """Definition-list lines of one argument."""
    if action.option_strings:
        metavar = ""
        if action.nargs != 0:
            default_metavar = action.dest.upper()
            mv = action.metavar or (("{" + ",".join(map(str, action.choices)) + "}")
                                    if action.choices else default_metavar)
            if isinstance(mv, tuple):
                mv = " ".join(mv)
            n = action.nargs
            metavar = " " + (" ".join([mv] * n) if isinstance(n, int) else
                             f"[{mv}]" if n == "?" else f"{mv} ..." if n in ("*", "+") else mv)
        term = ", ".join(f"``{o}{metavar}``" for o in action.option_strings)
    else:
        term = f"``{action.metavar or action.dest}``"
    help_ = action.help if action.help not in (None, argparse.SUPPRESS) else ""
    if help_ and "%(" in help_:
        help_ = help_ % {**vars(action), "prog": ""}
    body = [escape(help_ or "(no description)")]
    if action.choices and not action.option_strings:
        body.append("Choices: " + ", ".join(f"``{c}``" for c in action.choices) + ".")
    elif action.choices and action.metavar:
        body.append("Choices: " + ", ".join(f"``{c}``" for c in action.choices) + ".")
    if (action.option_strings and action.default not in (None, False, argparse.SUPPRESS)
            and action.nargs != 0 and "default" not in (help_ or "")):
        body.append(f"Default: ``{action.default}``.")
    if action.required and action.option_strings:
        body.append("Required.")
    return [term, "   " + " ".join(body), ""]


def _section(title: str, char: str) -> list[str]:
    return [title, char * len(title), ""]


def render(parser: argparse.ArgumentParser) -> list[str]:
    """reST lines documenting a parser and its subcommands."""
    out: list[str] = []
    if parser.description:
        out += [escape(parser.description), ""]
    out += [".. code-block:: text", "", *[f"   {line}" for line in _usage(parser).splitlines()],
            ""]
    subparsers = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    options = [a for a in parser._actions
               if a.option_strings and not isinstance(a, argparse._SubParsersAction)]
    if options:
        out += [f"Options of ``{parser.prog}`` itself:", ""]
        for a in options:
            out += _argument(a)
    if parser.epilog:
        out += [escape(parser.epilog), ""]
    for sub in subparsers:
        helps = {c.dest: c.help for c in sub._choices_actions}
        for name, p in sub.choices.items():
            out += [f".. _cli-{name}:", ""]
            out += _section(f"{parser.prog} {name}", "-")
            text = p.description or helps.get(name) or ""
            if text:
                out += [escape(text[0].upper() + text[1:]), ""]
            out += [".. code-block:: text", "",
                    *[f"   {line}" for line in _usage(p).splitlines()], ""]
            args = [a for a in p._actions if not isinstance(a, argparse._HelpAction)]
            if args:
                out += [".. rubric:: Arguments", ""]
                for a in args:
                    out += _argument(a)
    return out


class CliReference(SphinxDirective):
    """``.. cli-reference:: prm_sync.cli:build_parser``."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        module, _, func = self.arguments[0].partition(":")
        parser = getattr(importlib.import_module(module), func)()
        container = nodes.section()
        container.document = self.state.document
        nested_parse_with_titles(self.state, StringList(render(parser), source=module),
                                 container)
        return container.children


def setup(app):  # noqa: ANN001 - the Sphinx application
    app.add_directive("cli-reference", CliReference)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}
