"""The corpus of hostile inputs (tests/hostile/, format in its README.md).

Every case runs `python -m prm_sync` in a process of its own, where a crash or a traceback
would show (a child of one warm interpreter, tests/forkrun.py, but for the cases that set
environment variables, which start a fresh one), and, where it says how, the same input
through the Python API, which must raise one of the project's own exceptions naming the file,
key or argument.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest
from forkrun import ForkRunner

CORPUS = Path(__file__).resolve().parent / "hostile"
CASES = sorted(CORPUS.glob("*/*.toml"))


def _has(key: str) -> list[Path]:
    with_key = []
    for p in CASES:
        with p.open("rb") as f:
            if key in tomllib.load(f):
                with_key.append(p)
    return with_key


def _ids(paths: list[Path]) -> list[str]:
    return [f"{p.parent.name}/{p.stem}" for p in paths]
KEYS = {"about", "argv", "exit", "words", "python", "files", "bytes", "env", "timeout"}


def _case(path: Path) -> dict[str, Any]:
    with path.open("rb") as f:
        case = tomllib.load(f)
    unknown = set(case) - KEYS
    assert not unknown, f"{path}: unknown keys {sorted(unknown)}"
    assert "about" in case and "words" in case, f"{path}: needs about and words"
    assert "argv" in case or "python" in case, f"{path}: needs argv or python"
    return case


def _lay_out(case: dict[str, Any], where: Path) -> None:
    for name, text in case.get("files", {}).items():
        p = where / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text.replace("{dir}", str(where)))
    for name, hexed in case.get("bytes", {}).items():
        p = where / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(bytes.fromhex(hexed))


def _words(case: dict[str, Any], where: Path) -> list[str]:
    return [w.replace("{dir}", str(where)) for w in case["words"]]


def test_corpus_is_not_empty() -> None:
    assert len(CASES) >= 1
    for path in CASES:
        _case(path)


@pytest.fixture(scope="module")
def runner() -> Any:
    with ForkRunner() as r:
        yield r


@pytest.mark.parametrize("path", _has("argv"), ids=_ids(_has("argv")))
def test_command_line(path: Path, tmp_path: Path, runner: ForkRunner) -> None:
    case = _case(path)
    _lay_out(case, tmp_path)
    argv = [a.replace("{dir}", str(tmp_path)) for a in case["argv"]]
    env = {**os.environ, **{k: v.replace("{dir}", str(tmp_path))
                            for k, v in case.get("env", {}).items()}}
    timeout = case.get("timeout", 120)
    if "env" in case:  # what the package reads at import time must see them
        res = subprocess.run([sys.executable, "-m", "prm_sync", *argv], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=timeout,
                             stdin=subprocess.DEVNULL)
    else:
        res = runner.run(argv, cwd=tmp_path, env=env, timeout=timeout)
    shown = f"{path.name}: exit {res.returncode}\nstdout: {res.stdout[-1500:]}\n" \
            f"stderr: {res.stderr[-3000:]}"
    assert res.returncode == case.get("exit", 2), shown
    assert "Traceback" not in res.stderr, shown
    assert "error: " in res.stderr, shown
    for word in _words(case, tmp_path):
        assert word in res.stderr, f"missing {word!r}\n{shown}"


#: Runs a case's Python (its first argument, the code its second) in a process of its own (a
#: hang or a crash cannot take the suite with it) and prints what it raised as JSON.
_RUNNER = """
import json, pathlib, sys
where, code = pathlib.Path(sys.argv[1]), sys.argv[2]
try:
    exec(compile(code, "case", "exec"), {"dir": where})
except BaseException as exc:
    print(json.dumps([type(exc).__module__, type(exc).__qualname__, str(exc)]))
else:
    print(json.dumps(None))
"""


@pytest.mark.parametrize("path", _has("python"), ids=_ids(_has("python")))
def test_python_api(path: Path, tmp_path: Path, runner: ForkRunner) -> None:
    case = _case(path)
    _lay_out(case, tmp_path)
    res = runner.run_python(_RUNNER, [str(tmp_path), case["python"]], cwd=tmp_path,
                            timeout=case.get("timeout", 120))
    assert res.returncode == 0, (path.name, res.stdout[-1500:], res.stderr[-3000:])
    raised = json.loads(res.stdout.splitlines()[-1])
    assert raised is not None, f"{path.name}: raised nothing"
    module, name, message = raised
    assert module.startswith("prm_sync"), (
        f"{path.name}: {module}.{name} is not the project's: {message}")
    for word in _words(case, tmp_path):
        assert word in message, f"{path.name}: missing {word!r} in {name}: {message}"


def test_the_runner_shows_what_a_fresh_interpreter_would(runner: ForkRunner,
                                                         tmp_path: Path) -> None:
    """The warm runner hides no crash, traceback, exit code, stream or working directory."""
    res = runner.run_python("raise ValueError('boom')", [], cwd=tmp_path)
    assert res.returncode == 1 and "Traceback" in res.stderr and "boom" in res.stderr
    res = runner.run_python("import os; os.abort()", [], cwd=tmp_path)
    assert res.returncode == -6
    res = runner.run_python("import os, sys; print(os.getcwd()); sys.exit(3)", [], cwd=tmp_path)
    assert (res.returncode, res.stdout.strip()) == (3, str(tmp_path))
    res = runner.run(["simulate", "--duration", "-1"], cwd=tmp_path)
    assert res.returncode == 2 and res.stderr.startswith("error: ") and not res.stdout
    with pytest.raises(subprocess.TimeoutExpired):
        runner.run_python("import time; time.sleep(30)", [], cwd=tmp_path, timeout=0.5)
    res = runner.run(["model"], cwd=tmp_path)  # the server still serves after a timeout
    assert res.returncode == 0 and res.stdout.startswith("Model(")
