"""One way of reporting, and results as data (issue 30, items 3 and 4).

- The parser itself (`prm_sync.cli.build_parser`), walked: every option of every command has
  help text that states its default where it has one (and a default stated as a literal is the
  option's), every command takes -q/-v before or after its name.
- Progress and messages go to stderr only: stdout of simulate and sweep holds the results, the
  same with and without -q; -q leaves stderr empty; a bar is drawn on a terminal, lines
  otherwise; the excitation design reports IPOPT's iterations (its own log with -v) on stderr.
- `SimulationResult.to_dataframe` / `to_xarray`: columns named after the series with units,
  checked against the result's arrays and against the units written out here from the model's
  conventions (and, for every description in examples/robots/, from the description itself);
  a clear error naming the extra when pandas/xarray/pyarrow are missing.
- CSV and Parquet round trips of `write_series` and `prm-sync series`, exact to the bit.
- Wrapped tables (`prm_sync.reporting.wrap_table`, identify's table) keep full names.

Commands run in children of one warm interpreter (tests/forkrun.py) where that runner exists,
else as fresh interpreters; the terminal test needs a pty of its own and starts one.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import logging
import math
import os
import pty
import re
import select
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from prm_sync import Model, cli, config, reporting, simulate
from prm_sync.results import SimulationResult

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "examples" / "robots"

try:  # one warm interpreter for the command lines (tests/forkrun.py)
    from forkrun import ForkRunner
except ImportError:  # pragma: no cover - an older tree: fresh interpreters
    ForkRunner = None


class _Fresh:
    """`ForkRunner.run`'s interface with a fresh interpreter per command."""

    def run(self, argv, *, cwd, env=None, timeout=120):
        return subprocess.run([sys.executable, "-m", "prm_sync", *argv], cwd=cwd, env=env,
                              capture_output=True, text=True, timeout=timeout,
                              stdin=subprocess.DEVNULL)


@pytest.fixture(scope="module")
def runner():
    if ForkRunner is None:
        yield _Fresh()
        return
    with ForkRunner() as r:
        yield r


# ---------------------------------------------------------------------------------------------
# The parser, walked


def _commands() -> dict[str, argparse.ArgumentParser]:
    (sub,) = [a for a in cli.build_parser()._actions
              if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def _placeholder(action: argparse.Action) -> str:
    if action.choices:
        return str(next(iter(action.choices)))
    if action.type in (int, float):
        return "1"
    return "x"


def _minimal(name: str, parser: argparse.ArgumentParser) -> list[str]:
    """The command with its required arguments (placeholders)."""
    argv = [name]
    for a in parser._actions:
        if not a.option_strings and a.nargs != "?":
            argv.append(_placeholder(a))
        elif a.option_strings and a.required:
            argv += [a.option_strings[-1], _placeholder(a)]
    return argv


def _options():
    for name, parser in _commands().items():
        for action in parser._actions:
            if action.option_strings and not isinstance(
                    action, (argparse._HelpAction, argparse._VersionAction)):
                yield name, parser, action


def test_every_option_has_help_and_its_default():
    """Help text on every option; where the option has a default (a value, not None or a flag's
    False), the help that `-h` shows states it; a default written in the text as a literal,
    ``(default: 3600)``, is the option's default."""
    missing, no_default, wrong = [], [], []
    for name, parser, a in _options():
        if not a.help or a.help == argparse.SUPPRESS:
            missing.append(f"{name} {a.option_strings[0]}")
            continue
        formatter = parser._get_formatter()
        shown = " ".join(formatter._expand_help(a).split())
        # what -h shows (whitespace aside: the lines break at spaces and hyphens)
        assert re.sub(r"\s", "", shown) in re.sub(r"\s", "", parser.format_help()), \
            (name, a.dest)
        has_default = (a.nargs != 0 and not a.required
                       and a.default not in (None, False, argparse.SUPPRESS))
        if has_default and "default" not in shown:
            no_default.append(f"{name} {a.option_strings[0]} (default {a.default!r})")
        m = re.search(r"\(default:? ([^\s);,]+)[);,]", a.help)
        if m and a.default not in (None, argparse.SUPPRESS):
            literal = m.group(1)
            same = (math.isclose(float(literal), float(a.default))
                    if isinstance(a.default, (int, float)) else literal == str(a.default))
            if not same:
                wrong.append(f"{name} {a.option_strings[0]}: help says {literal}, "
                             f"default {a.default!r}")
    assert not missing, f"options without help: {missing}"
    assert not no_default, f"options whose help does not state the default: {no_default}"
    assert not wrong, wrong


def test_every_command_takes_quiet_and_verbose():
    """-q, -qq, -v and -vv after the command's name or before it, on every command (those a
    module adds to build_parser later too: `reporting.add_options` walks the subcommands)."""
    parser = cli.build_parser()
    commands = _commands()
    assert len(commands) >= 16  # generate ... series: all of them, not an empty walk
    for name, sub in commands.items():
        argv = _minimal(name, sub)
        flags = {a.dest: a.option_strings for a in sub._actions}
        assert flags.get("quiet") == ["-q", "--quiet"] and flags.get("verbose") == ["-v",
                                                                                   "--verbose"]
        for extra, before, want in ((["-q"], [], (1, 0)), (["-qq"], [], (2, 0)),
                                    (["--verbose"], [], (0, 1)), (["-vv"], [], (0, 2)),
                                    ([], ["-q"], (1, 0)), ([], [], (0, 0))):
            args = parser.parse_args([*before, *argv, *extra])
            assert (args.quiet, args.verbose) == want, (name, before, extra)
            assert args.command == name


def test_a_command_added_later_gets_the_options():
    """The hook a new command uses: its add function in build_parser's list is enough. Shown
    on a parser built the same way (the subcommands first, `add_options` last)."""
    parser = argparse.ArgumentParser(prog="prm-sync")
    sub = parser.add_subparsers(dest="command", required=True)
    new = sub.add_parser("animate", help="an added command")
    new.add_argument("--fps", type=int, default=30, help="frames per second")
    reporting.add_options(parser)
    args = parser.parse_args(["animate", "-qv", "-q"])
    assert (args.quiet, args.verbose) == (2, 1)
    assert "frames per second (default: 30)" in " ".join(new.format_help().split())


def test_levels_of_quiet_and_verbose(capsys):
    log = logging.getLogger("prm_sync.test_reporting")
    shown = {}
    for q, v in ((0, 0), (1, 0), (2, 0), (0, 1)):
        with reporting.configured(q, v):
            log.debug("d")
            log.info("i")
            log.warning("w")
            log.error("e")
        captured = capsys.readouterr()
        assert captured.out == ""
        shown[q, v] = captured.err.splitlines()
    assert shown[0, 0] == ["i", "warning: w", "error: e"]
    assert shown[1, 0] == ["warning: w", "error: e"]
    assert shown[2, 0] == ["error: e"]
    assert shown[0, 1] == ["d", "i", "warning: w", "error: e"]
    # outside `configured` the package configures nothing: INFO goes nowhere
    log.info("not shown")
    assert capsys.readouterr().err == ""


# ---------------------------------------------------------------------------------------------
# Progress on stderr, results on stdout


def test_simulate_progress_on_stderr_results_on_stdout(runner, tmp_path):
    argv = ["simulate", "--controller", "smc", "--duration", "0.3"]
    plain = runner.run([*argv, "--out", str(tmp_path / "a")], cwd=tmp_path)
    quiet = runner.run([*argv, "--out", str(tmp_path / "b"), "-q"], cwd=tmp_path)
    assert plain.returncode == quiet.returncode == 0, (plain.stderr, quiet.stderr)
    err = plain.stderr.splitlines()
    assert len(err) == 2 and err[0] == "[1/1] simulating AS-SMC ...", plain.stderr
    assert re.fullmatch(r"\[1/1\] AS-SMC: \d+\.\d\d s, completed", err[1]), err[1]
    assert "simulating" not in plain.stdout and "[1/1]" not in plain.stdout
    # results: the run's table first, the summary written last; identical under -q
    assert plain.stdout.startswith("AS-SMC: completed")
    assert plain.stdout.rstrip().endswith(f"wrote {tmp_path / 'a' / 'summary.csv'}")
    assert quiet.stderr == ""
    assert quiet.stdout == plain.stdout.replace(str(tmp_path / "a"), str(tmp_path / "b"))


def test_sweep_progress_on_stderr_results_on_stdout(runner, tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text("[sweep]\nseeds = 2\n[fixed]\nduration = 0.05\n")
    argv = ["sweep", str(spec), "--workers", "0"]
    plain = runner.run([*argv, "--out", str(tmp_path / "a.csv")], cwd=tmp_path)
    quiet = runner.run([*argv, "--out", str(tmp_path / "b.csv"), "-q"], cwd=tmp_path)
    assert plain.returncode == quiet.returncode == 0, (plain.stderr, quiet.stderr)
    assert plain.stdout == (f"sweep: wrote 2 rows to {tmp_path / 'a.csv'} (completed: 2); "
                            "0 were already there\n")
    assert quiet.stdout == plain.stdout.replace("a.csv", "b.csv")
    err = plain.stderr.splitlines()
    assert err[0] == f"sweep: 2 runs, 0 already in {tmp_path / 'a.csv'}, 2 to run", err
    assert [ln.split()[0] for ln in err[1:]] == ["[1/2]", "[2/2]"], err
    assert all("completed" in ln and "ETA" in ln for ln in err[1:]), err
    assert quiet.stderr == ""
    with open(tmp_path / "a.csv", newline="") as f:
        assert len(list(csv.DictReader(f))) == 2


def test_a_bar_on_a_terminal(tmp_path):
    """stderr a terminal: the progress is redrawn in place (carriage returns, a bar), and is
    cleared before the result; stdout (a pipe) holds no control characters."""
    leader, follower = pty.openpty()
    env = {**os.environ, "TERM": "xterm", "COLUMNS": "100"}
    p = subprocess.Popen([sys.executable, "-m", "prm_sync", "simulate", "--controller", "all",
                          "--duration", "0.5", "--out", str(tmp_path / "out")],
                         stdout=subprocess.PIPE, stderr=follower, stdin=subprocess.DEVNULL,
                         env=env, cwd=tmp_path)
    os.close(follower)
    chunks = []
    while True:
        ready, _, _ = select.select([leader], [], [], 120)
        assert ready, "no output for 120 s"
        try:
            data = os.read(leader, 4096)
        except OSError:  # EIO: the child closed its end
            break
        if not data:
            break
        chunks.append(data)
    out = p.stdout.read().decode()
    assert p.wait(timeout=60) == 0
    os.close(leader)
    err = b"".join(chunks).decode(errors="replace")
    assert "\r" in err and "\x1b[K" in err, repr(err)
    bars = re.findall(r"\[[#.]{20}\] (\d)/3", err)
    assert bars and set(bars) <= {"0", "1", "2"}, repr(err)  # drawn before each run ended
    for label in ("AS-SMC", "AS-High-Gain", "AS-High-Frequency"):  # each run's end kept
        assert re.search(rf"\] {label}: \d+\.\d\d s, completed", err), (label, repr(err))
    assert "\r" not in out and "\x1b" not in out and out.startswith("AS-SMC: completed")


def test_progress_lines_off_a_terminal(capsys, monkeypatch):
    """Off a terminal: a line per `interval` (0: every update) and the finish line; nothing
    under -q; `working` a start line and a line every interval while the block runs."""
    clock = [0.0]
    monkeypatch.setattr(reporting.time, "monotonic", lambda: clock[0])
    with reporting.configured():
        p = reporting.Progress("design", 10, interval=5.0)
        for k in range(10):
            clock[0] = 2.0 * k  # an update every 2 s: a line at 0, 6, 12, 18 s
            p.update(k, f"iteration {k}")
        p.finish("converged")
    lines = capsys.readouterr().err.splitlines()
    assert lines == ["design: iteration 0", "design: iteration 3", "design: iteration 6",
                     "design: iteration 9", "design: converged"]
    with reporting.configured(quiet=1):
        p = reporting.Progress("design", 10, interval=0.0)
        p.update(1, "iteration 1")
        p.finish("converged")
    assert capsys.readouterr().err == ""


def test_excitation_reports_its_iterations_on_stderr(tmp_path, capfd):
    """IPOPT's iterations as progress on stderr; with -v IPOPT's own log, on stderr too (the
    file descriptor: IPOPT writes through casadi's print); stdout the result line alone."""
    pytest.importorskip("casadi", reason="the excitation design needs casadi (the codegen "
                        "extra)")
    argv = ["excitation", "--harmonics", "1", "--samples", "12", "--max-iter", "3"]
    for extra in ([], ["-v"], ["-q"]):
        out_file = tmp_path / f"exc{len(extra)}{''.join(extra)}.toml"
        assert cli.main([*argv, "--out", str(out_file), *extra]) == 0
        out, err = capfd.readouterr()
        assert out.splitlines() == [out.strip()] and out.startswith("IPOPT: ") \
            and out.rstrip().endswith(f"wrote {out_file}"), out
        if extra == ["-q"]:
            assert err == "", err
            continue
        assert "excitation: IPOPT: iteration 0 (at most 3), objective " in err, err
        ended = re.search(r"excitation: IPOPT: (\w+) after (\d+) iterations", err)
        assert ended and ended.group(1) in out and int(ended.group(2)) <= 3, err
        assert ("This is Ipopt" in err) == (extra == ["-v"]), err


# ---------------------------------------------------------------------------------------------
# Results as data

#: Standard parameters' units by the name's prefix (docs/model.md; a linear actuator's Ia is a
#: rotor inertia or a moving mass, its unit the description's).
_THETA = {"m": "kg", "mx": "kg m", "my": "kg m", "mz": "kg m", "Ixx": "kg m^2",
          "Iyy": "kg m^2", "Izz": "kg m^2", "Ixy": "kg m^2", "Ixz": "kg m^2", "Iyz": "kg m^2"}


def _force(unit: str) -> str:
    return {"m": "N", "rad": "N m"}[unit]


def _expected(coords, cu, au, theta_names, theta_units):
    """column name -> (series, component index), written from the conventions."""
    out = {}
    rates = {"X": "", "Xdot": "/s", "Xddot": "/s^2", "X_d": "", "e": "", "S": "/s"}
    for series, suffix in rates.items():
        for j, (c, u) in enumerate(zip(coords, cu)):
            out[f"{series}_{c} [{u}{suffix}]"] = (series, j)
    for series in ("u", "F_X", "tau_d"):
        for j, (c, u) in enumerate(zip(coords, cu)):
            out[f"{series}_{c} [{_force(u)}]"] = (series, j)
    mixed = "|".join(dict.fromkeys(cu))
    for series in ("eps", "e_star"):
        for j, c in enumerate(coords):
            out[f"{series}_{c} [{mixed}]"] = (series, j)
    for j, u in enumerate(au):
        out[f"q_{j + 1} [{u}]"] = ("q", j)
        out[f"q_d_{j + 1} [{u}]"] = ("q_d", j)
        out[f"tau_a_{j + 1} [{_force(u)}]"] = ("tau_a", j)
        out[f"tau_a_d_{j + 1} [{_force(u)}]"] = ("tau_a_d", j)
    for j, (name, unit) in enumerate(zip(theta_names, theta_units)):
        out[f"theta_hat_{name}" + (f" [{unit}]" if unit else "")] = ("theta_hat", j)
    return out


@pytest.fixture(scope="module")
def run():
    return simulate(duration=0.05)


def test_to_dataframe_columns_and_values(run):
    pd = pytest.importorskip("pandas", reason="pandas (the data extra) is not installed")
    model = Model()
    names = model.library.meta.THETA_NAMES
    theta_units = [_THETA[n.split("_", 1)[0]] for n in names]
    want = _expected(model.task_coordinates, model.coordinate_units, model.actuator_units,
                     names, theta_units)
    df = run.to_dataframe()
    assert isinstance(df, pd.DataFrame)
    assert set(df.columns) == set(want) and len(df.columns) == len(want)
    assert df.index.name == "t [s]" and np.array_equal(df.index.to_numpy(), run.t)
    for col, (series, j) in want.items():
        assert np.array_equal(df[col].to_numpy(), run.series[series][:, j]), col
    assert df.attrs["controller"] == run.label and df.attrs["status_name"] == run.status_name
    # samples: every column as long as the run's time
    assert len(df) == run.t.size == run.series["X"].shape[0]


def test_to_xarray_variables_dims_and_units(run):
    xr = pytest.importorskip("xarray", reason="xarray (the data extra) is not installed")
    ds = run.to_xarray()
    assert isinstance(ds, xr.Dataset)
    assert np.array_equal(ds["t"].values, run.t) and ds["t"].attrs["units"] == "s"
    assert list(ds["coordinate"].values) == ["z", "alpha", "beta"]
    assert list(ds["actuator"].values) == [1, 2, 3, 4]
    for series in run.series:
        if series == "t":
            continue
        assert np.array_equal(ds[series].values, run.series[series]), series
    assert ds["X"].dims == ("t", "coordinate") and ds["tau_a"].dims == ("t", "actuator")
    assert ds["X"].attrs["component_units"] == "m, rad, rad"
    assert ds["Xdot"].attrs["component_units"] == "m/s, rad/s, rad/s"
    assert ds["tau_a"].attrs["units"] == "N" and ds["q"].attrs["units"] == "m"
    assert ds["u"].attrs["component_units"] == "N, N m, N m"
    assert np.array_equal(ds["X"].sel(coordinate="alpha").values, run.X[:, 1])
    m = ds["theta_hat"].sel(parameter="m_platform")
    assert np.array_equal(m.values, run.series["theta_hat"][:, 0])
    assert ds.attrs["controller"] == "AS-SMC"
    assert json.loads(ds.attrs["coordinate_units"]) == ["m", "rad", "rad"]


def _described():
    return sorted(ROBOTS.glob("*_config.toml"))  # a configuration per described robot


@pytest.mark.parametrize("path", _described(), ids=lambda p: p.stem.removesuffix("_config"))
def test_columns_of_every_described_robot(path):
    """The column names for each description of examples/robots/ (a result with its sizes and
    units; the values random): the task coordinates and actuators by the description's names
    and units, cranks in rad with efforts in N m."""
    pytest.importorskip("casadi", reason="reading a description needs casadi (the codegen "
                        "extra)")
    pd = pytest.importorskip("pandas", reason="pandas (the data extra) is not installed")
    from prm_sync.codegen import description

    desc = description.for_config(config.load(path))
    coords = tuple(desc.coordinate_names)
    cu = tuple(c.unit for c in desc.coordinates)
    au = tuple(limb.type.unit for limb in desc.limbs)
    names = tuple(desc.theta_names)
    rng = np.random.default_rng(3)
    n, k, m = 7, len(coords), len(au)
    shapes = {"X": k, "Xdot": k, "X_d": k, "e": k, "eps": k, "e_star": k, "S": k, "u": k,
              "q": m, "q_d": m, "tau_a": m, "tau_a_d": m, "theta_hat": len(names), "Xddot": k,
              "F_X": k, "tau_d": k}
    series = {"t": np.arange(n) * 1e-3, **{s: rng.normal(size=(n, w)) for s, w in shapes.items()}}
    r = SimulationResult(variant="smc", period=1e-4, noise=0.0, seed=1,
                         theta=np.ones(len(names)), series=series, status=0,
                         stop_step=n, stop_time=n * 1e-3, stop_X=np.zeros(k),
                         stop_Xdot=np.zeros(k), stop_tau_a=np.zeros(m), settings={},
                         theta_names=names, task_coordinates=coords, coordinate_units=cu,
                         actuator_units=au)
    theta_units = [_THETA.get(nm.split("_", 1)[0], "") for nm in names]
    want = _expected(coords, cu, au, names, theta_units)
    df = r.to_dataframe()
    # the inertial parameters by the table above; an actuator's or joint's (friction,
    # armature) by its own rule (`theta_units_of`): those columns compared without the unit
    got = {re.sub(r" \[.*\]$", "", c) if c.startswith("theta_hat_") else c: c
           for c in df.columns}
    for name, (s, j) in want.items():
        key = re.sub(r" \[.*\]$", "", name) if name.startswith("theta_hat_") else name
        assert key in got, (path.stem, name)
        if name.startswith("theta_hat_") and name != key:  # an inertial unit: exact
            assert got[key] == name, (path.stem, got[key], name)
        assert np.array_equal(df[got[key]].to_numpy(), series[s][:, j])
    assert len(df.columns) == len(want)
    assert any(u == "rad" for u in au) == any(c.endswith("[N m]") and c.startswith("tau_a_")
                                              for c in df.columns)
    assert isinstance(df, pd.DataFrame)


def test_a_missing_extra_is_named(run, monkeypatch, tmp_path):
    from prm_sync.result_data import MissingExtra

    for module, call, extra in (("pandas", run.to_dataframe, "data"),
                                ("xarray", run.to_xarray, "data"),
                                ("pyarrow", lambda: run.write_series(tmp_path / "r.parquet"),
                                 "parquet")):
        with monkeypatch.context() as m:
            m.setitem(sys.modules, module, None)  # `import module` raises ImportError
            m.setitem(sys.modules, f"{module}.parquet", None)
            with pytest.raises(MissingExtra) as err:
                call()
        assert f"needs {module}, which is not installed" in str(err.value)
        assert f"pip install 'prm-sync[{extra}]'" in str(err.value)
    assert not (tmp_path / "r.parquet").exists()


def _columns_of(run):
    from prm_sync.result_data import columns

    return [("t [s]", run.t)] + [(c.name, run.series[c.series][:, c.index])
                                 for c in columns(run)]


def test_csv_round_trip(run, tmp_path):
    path = run.write_series(tmp_path / "run.csv")
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    want = _columns_of(run)
    assert rows[0] == [name for name, _ in want]
    values = np.array([[float(x) for x in row] for row in rows[1:]])
    assert values.shape == (run.t.size, len(want))
    for j, (name, v) in enumerate(want):
        assert np.array_equal(values[:, j], v), name  # the shortest repr: the same doubles
    pd = pytest.importorskip("pandas", reason="pandas (the data extra) is not installed")
    back = pd.read_csv(path, index_col=0)
    pd.testing.assert_frame_equal(back, run.to_dataframe(), check_exact=True)


def test_parquet_round_trip(run, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet",
                             reason="pyarrow (the parquet extra) is not installed")
    path = run.write_series(tmp_path / "run.parquet")
    table = pq.read_table(path)
    want = _columns_of(run)
    assert table.column_names == [name for name, _ in want]
    for name, v in want:
        assert np.array_equal(table.column(name).to_numpy(), v), name
    meta = json.loads(table.schema.metadata[b"prm_sync"])
    assert meta["controller"] == "AS-SMC" and meta["coordinate_units"] == ["m", "rad", "rad"]
    assert meta["status_name"] == run.status_name
    assert not [p.name for p in tmp_path.iterdir() if p.name != "run.parquet"]  # no temp left


def test_series_command(runner, run, tmp_path):
    """``prm-sync series``: CSV to a file and to stdout (the same bytes), Parquet, and the
    errors: a name that does not tell the format, Parquet to stdout, a missing directory."""
    pq = pytest.importorskip("pyarrow.parquet",
                             reason="pyarrow (the parquet extra) is not installed")
    npz = tmp_path / "run.npz"
    run.save(npz)
    loaded = SimulationResult.load(npz)
    assert loaded.theta_units == run.theta_units and "kg" in run.theta_units
    res = runner.run(["series", str(npz), "--out", str(tmp_path / "a.csv")], cwd=tmp_path)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    n_cols = len(_columns_of(run))
    assert res.stdout == (f"wrote {tmp_path / 'a.csv'} ({run.t.size} samples, {n_cols} "
                          "columns, csv)\n")
    to_stdout = runner.run(["series", str(npz), "--out", "-", "-q"], cwd=tmp_path)
    assert to_stdout.returncode == 0 and to_stdout.stderr == ""
    assert to_stdout.stdout == (tmp_path / "a.csv").read_text()
    res = runner.run(["series", str(npz), "--out", str(tmp_path / "a.pq")], cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    table = pq.read_table(tmp_path / "a.pq")
    for name, v in _columns_of(run):
        assert np.array_equal(table.column(name).to_numpy(), v), name
    for argv, needle in (([str(tmp_path / "a.txt")], f"--out {tmp_path / 'a.txt'}: cannot "
                          "tell the format"),
                         (["-", "--format", "parquet"], "--out -: only CSV goes to stdout"),
                         ([str(tmp_path / "no" / "a.csv")], f"no directory {tmp_path / 'no'}")):
        res = runner.run(["series", str(npz), "--out", *argv], cwd=tmp_path)
        assert res.returncode == 2 and res.stderr.startswith("error: ") \
            and needle in res.stderr, (argv, res.stderr)
        assert "Traceback" not in res.stderr
    res = runner.run(["series", str(tmp_path / "none.npz"), "--out", "-"], cwd=tmp_path)
    assert res.returncode == 2 and str(tmp_path / "none.npz") in res.stderr, res.stderr


# ---------------------------------------------------------------------------------------------
# Tables that wrap


def _first_column(lines: list[str], width: int) -> list[str]:
    """The first column's texts, a wrapped cell's lines joined (each further line indented by
    two spaces under it)."""
    cells: list[str] = []
    for line in lines:
        part = line[:width].rstrip()
        if part.startswith("  ") and cells:
            cells[-1] += " " + part.strip()
        else:
            cells.append(part.strip())
    return cells


def test_wrap_table_keeps_full_names():
    names = ["m_platform + m_lower_1 + m_upper_1 + 0.5 Ixx_lower_2 - 0.25 Izz_upper_3",
             "Fv_1", "a_single_word_much_longer_than_the_column_is_wide_" * 2]
    rows = [[n, f"{k + 0.5:g}"] for k, n in enumerate(names)]
    text = reporting.wrap_table(["name", "value"], rows, [24, 8])
    lines = text.splitlines()
    assert lines[0].split() == ["name", "value"]
    assert all(len(ln) <= 24 + 8 for ln in lines)
    cells = _first_column(lines[1:], 24)
    assert len(cells) == 3
    for got, name in zip(cells, names):
        assert got.replace(" ", "") == name.replace(" ", ""), (got, name)  # nothing cut
    # each value on its row's first line
    values = [ln[24:].strip() for ln in lines[1:] if ln[24:].strip()]
    assert values == ["0.5", "1.5", "2.5"]


def test_identify_table_keeps_long_base_parameter_names():
    from prm_sync.identification.regression import Identification

    names = ("m_platform + m_lower_1 + m_upper_1 + m_lower_2 + m_upper_2 + m_lower_3 "
             "+ m_upper_3 + m_lower_4 + m_upper_4", "Izz_platform")
    idn = Identification(beta=np.array([12.75, 0.183]), std_error=np.array([0.01, 0.002]),
                         cond=1.0, cond_scaled=1.0, residual_rms=np.zeros(3), n_samples=10,
                         notes=[], names=names, units=("kg", "kg m^2"), method="test")
    lines = idn.table().splitlines()
    head = lines[0]
    assert head.startswith("base parameter") and "LS estimate" in head
    rows = lines[1:1 + next(k for k, ln in enumerate(lines[1:]) if ln.startswith("test log"))]
    cells = _first_column(rows, 56)
    assert [c.replace(" ", "") for c in cells] == [n.replace(" ", "") for n in names]
    first = rows[0].split()
    assert first[-3:] == ["kg", "12.75", "0.01"]  # the numbers on the name's first line


def test_stdout_of_a_library_call_is_untouched(capsys):
    """Used as a library, outside `configured`: no progress anywhere, nothing on stdout."""
    simulate(duration=0.02)
    with contextlib.redirect_stderr(io.StringIO()) as err:
        p = reporting.Progress("x", 2, interval=0)
        p.update(1, "one")
        p.finish("done")
    assert err.getvalue() == "" and capsys.readouterr().out == ""


def test_series_without_pyarrow_names_the_extra(run, tmp_path, monkeypatch, capsys):
    npz = tmp_path / "run.npz"
    run.save(npz)
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    assert cli.main(["series", str(npz), "--out", str(tmp_path / "r.parquet")]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == (f"error: --out {tmp_path / 'r.parquet'}: Parquet output needs "
                            "pyarrow, which is not installed: pip install 'prm-sync[parquet]'\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]


def test_adaptation_progress_on_stderr_table_on_stdout(capsys):
    """`prm-sync adaptation` runs six simulations (seconds): one line on stderr as each starts;
    stdout the table alone, the same under -q."""
    assert cli.main(["adaptation"]) == 0
    out, err = capsys.readouterr()
    labels = [f"{lab}, {law} law" for lab in ("AS-SMC", "AS-High-Gain", "AS-High-Frequency")
              for law in ("standard", "base")]
    assert err.splitlines() == [f"adaptation: [{k}/6] simulating {w} ..."
                                for k, w in enumerate(labels, 1)]
    assert out.startswith("controller ") and len(out.splitlines()) == 2 + 6
    assert "simulating" not in out
    assert cli.main(["adaptation", "-q"]) == 0
    quiet_out, quiet_err = capsys.readouterr()
    assert quiet_err == ""
    # the same table but for the run times (the last column)
    assert [ln.rsplit(None, 1)[0] for ln in quiet_out.splitlines()[2:]] == \
        [ln.rsplit(None, 1)[0] for ln in out.splitlines()[2:]]
