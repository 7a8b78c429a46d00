"""Every option of every command, taken from the parser itself: a bad value is refused with
exit status 2 and a message naming that option (and no other), before any work (issue 31).

Bad values, by what the parser knows of the option: a word for a number, "nan" for a real
number, a value outside the option's bound in the one bounds table (prm_sync.config.settings
BOUNDS, for the options that set a bounded setting), an unknown choice. Options whose values
are files, folders, names or host lists are covered by tests/test_cli_errors.py.
"""

from __future__ import annotations

import argparse
import math

import pytest

from prm_sync import cli
from prm_sync.config.settings import BOUNDS

#: The required positional arguments of a command (placeholders: a bad option must be refused
#: whatever they are).
POSITIONAL = {"identify": ["log.csv"], "sweep": ["spec.toml"], "sweep-figures": ["table.csv"],
              "sweep-export": ["table.csv"], "export": ["kit"],
              "workspace": ["--out", "ws"]}  # (a required option)
#: option dest -> its key in BOUNDS, where the names differ
BOUND_OF = {("excitation", "period"): "excitation_period",
            ("excitation", "harmonics"): "excitation_harmonics",
            ("excitation", "samples"): "excitation_samples",
            ("excitation", "max_iter"): "excitation_max_iter",
            ("study", "seeds"): "study_seeds", ("study", "workers"): "study_workers"}
NUMBER_TYPES = {"finite", "periods", "int", "float"}


def _commands() -> dict[str, argparse.ArgumentParser]:
    parser = cli.build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def _options():
    for name, parser in _commands().items():
        for action in parser._actions:
            if action.option_strings and not isinstance(action, argparse._HelpAction):
                yield name, action


def _bound_violation(command: str, dest: str) -> str | None:
    """A value just outside the option's bound, if it sets a bounded setting."""
    b = BOUNDS.get(BOUND_OF.get((command, dest), dest))
    if b is None or b.kind not in ("number", "integer", "vector"):
        return None
    if b.lower is not None:
        v = b.lower if b.strict else b.lower - (1 if b.kind == "integer" else 1e-3)
        return str(int(v)) if b.kind == "integer" else repr(float(v))
    if b.upper is not None and not math.isinf(b.upper):
        v = b.upper + (1 if b.kind == "integer" else abs(b.upper) * 1e-3 + 1e-3)
        return str(int(v)) if b.kind == "integer" else repr(float(v))
    return None


def _cases():
    for command, action in _options():
        opt = action.option_strings[-1] if action.option_strings[-1].startswith("--") \
            else action.option_strings[0]
        kind = getattr(action.type, "__name__", None)
        if action.nargs == 0:
            continue  # a flag
        if action.choices is not None:
            yield pytest.param(command, opt, "no-such-choice", id=f"{command}{opt}-choice")
        elif kind in NUMBER_TYPES:
            yield pytest.param(command, opt, "many", id=f"{command}{opt}-word")
            if kind in ("finite", "float"):
                yield pytest.param(command, opt, "nan", id=f"{command}{opt}-nan")
            bad = _bound_violation(command, action.dest)
            if bad is not None:
                yield pytest.param(command, opt, bad, id=f"{command}{opt}-bound")


CASES = list(_cases())


def test_the_walk_covers_the_numeric_and_choice_options():
    commands = {c.values[0] for c in CASES}
    assert {"simulate", "figures", "demo", "study", "identify", "sweep", "excitation",
            "adaptation"} <= commands
    bounded = [c for c in CASES if c.id.endswith("-bound")]
    assert len(bounded) >= 20, [c.id for c in bounded]


@pytest.mark.parametrize("command, option, value", CASES)
def test_a_bad_value_is_refused_naming_its_option(command, option, value, tmp_path, capsys,
                                                  monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing a command might write lands in the repository
    argv = [command, *POSITIONAL.get(command, []), option, value]
    try:
        status = cli.main(argv)
    except SystemExit as exc:  # argparse's own refusal
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2, (argv, status, err)
    message = err[err.index("error:"):]  # after argparse's usage lines, if any
    assert option in message, (argv, err)
    others = {o for _, a in _options() for o in a.option_strings
              if o.startswith("--") and o != option and o not in option
              and f"{o} " in message}
    assert not others, (argv, err)
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == [], list(tmp_path.iterdir())  # refused before work
