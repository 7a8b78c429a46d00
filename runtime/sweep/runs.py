"""The runs of a spec: their ids, expansion into tasks, and running one task.

A task is a plain dict {run_id, settings, seed, config} (the configuration as JSON): Dask ships
it to a worker, which builds the Model itself (`plant_model`, cached per worker process).
`iter_tasks` expands a spec lazily (one task at a time, a few microseconds each), so a spec of
millions of runs costs no memory before it runs; `expand` is the same as a list, for small
specs. `run_chunk` runs several tasks in one Dask task (short runs cost less per run).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import queue
import threading
import time
from collections.abc import Iterator
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from prm_sync import theta_layout

from ..errors import Status
from ..report import metric_values
from .ids import IdSet
from .plant import config_of, model_meta, plant_model
from .settings import ACTUATOR_SETTING, PER_BODY, SCALE_SUFFIX, SETTINGS, defaults
from .spec import Spec, iter_draws
from .tableformat import MASSES, TIMEOUT, Layout, layout_for


def config_digest(config_json: str) -> str:
    """A short hash of a configuration's JSON (part of every run id).

    Parameters
    ----------
    config_json : str
        The robot configuration as canonical JSON (`Spec.config`).

    Returns
    -------
    str
        16 hexadecimal digits of its SHA-256.

    Examples
    --------
    >>> from prm_sync.sweep import config_digest
    >>> len(config_digest('{"a": 1}'))
    16
    """
    if '"description"' in config_json:
        # a robot of a description: its description's digest, not where the file is (a
        # folder moved keeps its table's run ids; a changed description changes them)
        facts = config_of(config_json).facts
        if facts is not None:
            data = json.loads(config_json)
            data["description"] = f"digest {facts.digest}"
            config_json = json.dumps(data, sort_keys=True, default=str)
    return hashlib.sha256(config_json.encode()).hexdigest()[:16]


def run_id(settings: dict[str, Any], seed: int, config: str = "") -> str:
    """The stable id of a run: a hash of every setting, the seed and the configuration digest.

    Parameters
    ----------
    settings : dict
        A value for every key of `SETTINGS`, and of the per-parameter scales a spec gives
        (``m_platform_scale``, ...: keys ending in ``_scale`` besides those of `SETTINGS`).
    seed : int
        The disturbance seed.
    config : str, optional
        The configuration digest (`config_digest`).

    Returns
    -------
    str
        16 hexadecimal digits; the same settings, seed and configuration give the same id.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.sweep import defaults, run_id
    >>> settings = defaults(config.load())
    >>> run_id(settings, 1) == run_id(dict(settings), 1) != run_id(settings, 2)
    True
    """
    text = json.dumps({"config": config, "seed": int(seed),
                       "settings": {k: settings[k] for k in _id_keys(settings)}},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _extra_keys(settings: dict[str, Any]) -> list[str]:
    """The settings after SETTINGS: actuator_parameters, the per-parameter scales."""
    return [k for k in settings if k not in SETTINGS
            and (k == ACTUATOR_SETTING or k.endswith(SCALE_SUFFIX))]


def _id_keys(settings: dict[str, Any]) -> list[str]:
    """The settings a run id hashes: those of SETTINGS, then actuator_parameters and the
    per-parameter scales (a spec without them keeps the ids it had before they existed)."""
    return [*SETTINGS, *_extra_keys(settings)]


def _id_parts(settings: dict[str, Any], config: str) -> tuple[bytes, bytes]:
    """The text that run_id hashes, around the seed: prefix + str(seed) + suffix (the same
    bytes as json.dumps with sorted keys, built once per setting instead of once per run)."""
    head = '{"config": ' + json.dumps(config) + ', "seed": '
    tail = ', "settings": ' + json.dumps({k: settings[k] for k in _id_keys(settings)},
                                         sort_keys=True) + "}"
    return head.encode(), tail.encode()


def _unique_draws(spec: Spec) -> Iterator[dict[str, Any]]:
    """The spec's draws in order, without repeats (a choice can draw the same values twice)."""
    if not spec.random:
        yield {}
        return
    seen = IdSet()
    for draw in iter_draws(spec.source, spec.random, spec.samples, spec.random_seed, {},
                           spec.settings):
        digest = hashlib.sha256(json.dumps(draw, sort_keys=True).encode()).digest()
        key = int.from_bytes(digest[:8], "little")
        if key not in seen:
            seen.add(key)
            yield draw


def iter_tasks(spec: Spec) -> Iterator[dict[str, Any]]:
    """The runs of a spec, as tasks, lazily (every grid point x every draw x every seed).

    Parameters
    ----------
    spec : Spec
        A validated spec (`parse_spec`, `load_spec`).

    Yields
    ------
    dict
        One task per run: ``{"run_id", "settings", "seed", "config"}``, with every setting
        (the configured value where the spec gives none); draws that repeat are dropped.

    Examples
    --------
    >>> from prm_sync.sweep import parse_spec
    >>> from prm_sync.sweep.runs import iter_tasks
    >>> spec = parse_spec({"sweep": {"seeds": 2}, "grid": {"noise": [0.0, 5.0]}})
    >>> tasks = iter_tasks(spec)
    >>> sorted(next(tasks)), sum(1 for _ in tasks)
    (['config', 'run_id', 'seed', 'settings'], 3)
    """
    base = defaults(config_of(spec.config), model_meta(spec.config), spec.extra)
    keys = list(spec.grid)
    digest = config_digest(spec.config)
    for point in itertools.product(*(spec.grid[k] for k in keys)):
        for draw in _unique_draws(spec):
            settings = base | spec.fixed | dict(zip(keys, point)) | draw
            head, tail = _id_parts(settings, digest)
            for seed in spec.seeds:
                rid = hashlib.sha256(head + str(seed).encode() + tail).hexdigest()[:16]
                yield dict(run_id=rid, settings=settings, seed=seed, config=spec.config)


def count_runs(spec: Spec) -> int:
    """How many tasks `iter_tasks` yields for a spec (draws that repeat count once).

    Parameters
    ----------
    spec : Spec
        A validated spec.

    Returns
    -------
    int

    Examples
    --------
    >>> from prm_sync.sweep import parse_spec
    >>> from prm_sync.sweep.runs import count_runs
    >>> count_runs(parse_spec({"sweep": {"seeds": 3}, "grid": {"noise": [0.0, 5.0]}}))
    6
    """
    points = 1
    for values in spec.grid.values():
        points *= len(values)
    n_draws = spec.samples if not spec.random else sum(1 for _ in _unique_draws(spec))
    return points * n_draws * len(spec.seeds)


def expand(spec: Spec) -> list[dict[str, Any]]:
    """The runs of a spec, as a list of tasks (every grid point x every draw x every seed).

    For a big spec, iterate over `iter_tasks` instead.

    Parameters
    ----------
    spec : Spec
        A validated spec (`parse_spec`, `load_spec`).

    Returns
    -------
    list of dict
        One task per run: ``{"run_id", "settings", "seed", "config"}``, with every setting
        (the configured value where the spec gives none); duplicate runs are dropped.

    Examples
    --------
    >>> from prm_sync.sweep import expand, parse_spec
    >>> spec = parse_spec({"sweep": {"seeds": 2}, "grid": {"noise": [0.0, 5.0]}})
    >>> tasks = expand(spec)
    >>> len(tasks), sorted(tasks[0])
    (4, ['config', 'run_id', 'seed', 'settings'])
    """
    return list(iter_tasks(spec))


def task_arguments(task: dict[str, Any]) -> dict[str, Any]:
    """The keyword arguments of `prm_sync.simulate` for one task's run.

    Parameters
    ----------
    task : dict
        A task of `expand`.

    Returns
    -------
    dict
        model (the plant, `plant_model`), the controller's settings, seed, ...: the
        controller starts from theta_hat_scale times the nominal parameters (the actuators'
        and joints' zero under actuator_parameters = "none": `theta_layout.initial_estimate`),
        and Gamma of 4 values is expanded by theta's layout.

    Examples
    --------
    >>> from prm_sync.sweep import expand, parse_spec
    >>> from prm_sync.sweep.runs import task_arguments
    >>> task = expand(parse_spec({"fixed": {"duration": 0.05}}))[0]
    >>> task_arguments(task)["duration"]
    0.05
    """
    s = task["settings"]
    nominal = plant_model(task["config"])
    scales = tuple((k[:-len(SCALE_SUFFIX)], float(v)) for k, v in s.items()
                   if k.endswith(SCALE_SUFFIX) and k not in SETTINGS and v != 1.0)
    model = plant_model(task["config"], s["mass_scale"], s["inertia_scale"],
                        s["platform_mass_scale"], scales)
    c = nominal.config.controller
    mode = s.get(ACTUATOR_SETTING, c.actuator_parameters)
    given = [float(g) for g in s["Gamma"]]
    if len(given) in (PER_BODY, nominal.n_theta):  # 4 per body: expanded by theta's layout
        given = list(theta_layout.expand_gamma(
            given, nominal.theta_kinds, [float(k) for k in nominal.transmission_ratios],
            actuator=c.Gamma_actuator, damping=c.Gamma_damping, mode=mode))
    gamma = np.array(given, dtype=float)
    # the actuators' and joints' only where the robot has them (the others' runs record
    # what they did before)
    actuators = ({"actuator_parameters": mode}
                 if any(k not in theta_layout.BODY_KINDS for k in nominal.theta_kinds) else {})
    return dict(model=model, variant=s["variant"], duration=s["duration"], period=s["period"],
                noise=s["noise"], seed=task["seed"],
                theta_hat0=theta_layout.initial_estimate(nominal.theta, s["theta_hat_scale"],
                                                         nominal.theta_kinds, mode),
                rho=s["rho"], delta=s["delta"],
                K=np.asarray(s["K"], float) * s["K_scale"],
                Lambda=np.asarray(s["Lambda"], float) * s["Lambda_scale"],
                P=s["P"], Q=s["Q"], Gamma=gamma * s["Gamma_scale"], epsddot=s["epsddot"],
                disturbance_space=s["disturbance_space"],
                disturbance_hold=s["disturbance_hold"], sensor_noise_X=s["sensor_noise_X"],
                sensor_noise_Xdot=s["sensor_noise_Xdot"], smc_norm=s["smc_norm"],
                sigma=s["sigma"], **actuators)


def simulate_task(task: dict[str, Any], stop: Any = None) -> Any:
    """Run one task's closed-loop simulation.

    Parameters
    ----------
    task : dict
        A task of `expand`.
    stop : prm_sync.simulation.Stop, optional
        Set from another thread to stop the run within one control period (the run
        timeout of `run_one`).

    Returns
    -------
    SimulationResult
        The run; the controller starts from theta_hat_scale times the nominal parameters,
        the plant has the scaled ones. Made as the sweep makes it, through
        `prm_sync.simulate_many` (the lane kernels: `prm_sync.simulate` with the same
        arguments gives it to rounding).

    Raises
    ------
    ValueError
        For settings that `prm_sync.simulate` rejects.

    Examples
    --------
    >>> from prm_sync.sweep import expand, parse_spec, simulate_task
    >>> task = expand(parse_spec({"fixed": {"duration": 0.05}}))[0]
    >>> simulate_task(task).ok
    True
    """
    from ..simulation import simulate_many

    return simulate_many([task_arguments(task)], stop=stop)[0]


def summarize(r: Any) -> dict[str, Any]:
    """The status and summary metrics of a run: the table's columns besides the settings.

    Parameters
    ----------
    r : SimulationResult
        A run.

    Returns
    -------
    dict
        status ("completed" or the C status name), status_code, reason, stop_time, the
        metrics of `prm_sync.report.metrics` and the final mass estimates.

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync.sweep import summarize
    >>> row = summarize(simulate(duration=0.05))
    >>> row["status"], "e_z_rms_all" in row
    ('completed', True)
    """
    out: dict[str, Any] = dict(status="completed" if r.ok else r.status_name,
                               status_code=int(r.status), reason=r.reason,
                               stop_time=float(r.stop_time))
    for name, comp, _, window, rms, mx in metric_values(r):  # the columns of report.metrics
        k_rms, k_max = _metric_keys(name, comp, window)
        out[k_rms] = rms
        out[k_max] = mx
    for name in MASSES:  # the same in both adaptation laws: the masses are base parameters
        if name not in r.theta_names:  # a robot without these bodies (e.g. an RSS crank/rod)
            out[f"{name}_hat"] = out[f"{name}_true"] = float("nan")
            continue
        _, series, true = r.estimate(name)
        out[f"{name}_hat"] = float(series[-1]) if series.size else float("nan")
        out[f"{name}_true"] = true
    return out


@lru_cache(maxsize=1024)
def _metric_keys(name: str, comp: str, window: str) -> tuple[str, str]:
    """The rms and max column names of a metric: the same str objects for every row, which
    pickle (rows going back from a worker) then writes once per batch, not once per row."""
    return f"{name}_{comp}_rms_{window}", f"{name}_{comp}_max_{window}"


def _oneline(text: str) -> str:
    return " ".join(str(text).split())


def error_row(task: dict[str, Any], exc: BaseException) -> dict[str, Any]:
    """The table row of a run whose task raised (status "error").

    Parameters
    ----------
    task : dict
        The task.
    exc : BaseException
        What it raised.

    Returns
    -------
    dict
        run_id, the settings, the seed, status "error", status_code -1 and the exception as
        reason.

    Examples
    --------
    >>> from prm_sync.sweep import error_row, expand, parse_spec
    >>> task = expand(parse_spec({}))[0]
    >>> error_row(task, RuntimeError("worker lost"))["reason"]
    'RuntimeError: worker lost'
    """
    row = dict(run_id=task["run_id"], **task["settings"], seed=task["seed"], status="error",
               status_code=-1, reason=_oneline(f"{type(exc).__name__}: {exc}"))
    return row


def _finish(task: dict[str, Any], result: Any) -> dict[str, Any]:
    """A task's row from its result (an error row if that raises)."""
    try:
        row = dict(run_id=task["run_id"], **task["settings"], seed=task["seed"])
        row.update(summarize(result))
        if task.get("series_dir"):
            result.save(Path(task["series_dir"]) / f"{task['run_id']}.npz")
    except Exception as exc:  # the sweep goes on; the row says what happened
        row = error_row(task, exc)
    return row


def _run(tasks: list[dict[str, Any]], stop: Any = None) -> list[dict[str, Any]]:
    """The tasks' rows, their runs made in lockstep (`prm_sync.simulation.simulate_many`'s
    C call); a task whose settings are refused, or whose result cannot be read, gets an
    error row and the others go on."""
    from ..run_plan import plan, run_plans

    rows: list[dict[str, Any] | None] = [None] * len(tasks)
    plans, planned = [], []
    for i, task in enumerate(tasks):
        try:
            plans.append(plan(**task_arguments(task)))
            planned.append(i)
        except Exception as exc:  # the sweep goes on; the row says what happened
            rows[i] = error_row(task, exc)
    try:
        statuses = run_plans(plans, stop)
    except Exception as exc:
        for i in planned:
            rows[i] = error_row(tasks[i], exc)
        return [r for r in rows if r is not None]
    for i, p, status in zip(planned, plans, statuses):
        try:
            result = p.result(status)
        except Exception as exc:
            rows[i] = error_row(tasks[i], exc)
            continue
        rows[i] = _finish(tasks[i], result)
    return [r for r in rows if r is not None]


#: Seconds a run is given to return after its Stop was set (the C loop stops within one
#: period; what follows, the metrics of the samples, takes milliseconds).
STOP_GRACE = 5.0


#: What _Helper's thread is sent: the tasks, their Stop, a list for their rows, an Event set
#: when the rows are there.
_Request = tuple[list[dict[str, Any]], Any, list[list[dict[str, Any]]], threading.Event]


class _Helper(threading.local):
    """A daemon thread per calling thread (a Dask worker's, or the sweep's with --workers 0)
    that runs the tasks, a lockstep group at a time, with a wall-clock limit per run (the
    runs of a group start together: the group's time is each run's), so that the caller can
    give up on a run that does not return. A thread given up on is left behind (it may never
    return: Python cannot end it) and the next group gets a new one."""

    def __init__(self) -> None:
        self._requests: queue.SimpleQueue[_Request] | None = None

    def _loop(self, requests: queue.SimpleQueue[_Request]) -> None:
        while True:
            tasks, stop, box, done = requests.get()
            box.append(_run(tasks, stop))
            done.set()

    def run(self, tasks: list[dict[str, Any]], timeout: float
            ) -> tuple[list[dict[str, Any]], bool]:
        """The tasks' rows, and whether their thread was given up on (stuck)."""
        from ..simulation import Stop

        if self._requests is None:
            self._requests = queue.SimpleQueue()
            threading.Thread(target=self._loop, args=(self._requests,), daemon=True,
                             name="prm-sweep-run").start()
        stop, done = Stop(), threading.Event()
        box: list[list[dict[str, Any]]] = []
        self._requests.put((tasks, stop, box, done))
        if done.wait(timeout):
            return box[0], False
        stop.set()  # the simulations still in their C loop end within one period
        if done.wait(STOP_GRACE):
            rows = box[0]
            for row in rows:
                if row.get("status_code") == int(Status.ERR_INTERRUPTED):  # by the limit
                    row.update(status=TIMEOUT, reason=_oneline(
                        f"wall-clock limit of {timeout:g} s per run (run_timeout) reached; "
                        f"the simulation was stopped at t = {row['stop_time']:g} s"))
            return rows, False
        self._requests = None  # the thread is stuck: give up on it
        rows = [error_row(task, TimeoutError()) for task in tasks]
        for row in rows:
            row.update(status=TIMEOUT, reason=(
                f"wall-clock limit of {timeout:g} s per run (run_timeout) reached and the run "
                f"did not stop within {STOP_GRACE:g} s more (hung outside the simulation "
                "loop); its thread was left behind"))
        return rows, True


_HELPER = _Helper()


def run_one(task: dict[str, Any]) -> dict[str, Any]:
    """One task: simulate and summarize. Never raises; an exception becomes an "error" row.

    With task["series_dir"] set, the whole result is also saved there as <run_id>.npz (by
    the worker that ran it: on a remote cluster, a directory the workers can write). With
    task["run_timeout"] finite, a run still running after that many seconds (wall clock) is
    stopped and becomes a "timeout" row: with the metrics of the samples until then when the
    simulation stopped, without any when the run did not return (see _Helper).

    Parameters
    ----------
    task : dict
        A task of `expand` (what Dask sends to a worker).

    Returns
    -------
    dict
        The table row: run_id, settings, seed, `summarize` columns and elapsed_s.

    Examples
    --------
    >>> from prm_sync.sweep import expand, parse_spec, run_one
    >>> row = run_one(expand(parse_spec({"fixed": {"duration": 0.05}}))[0])
    >>> row["status"], row["elapsed_s"] > 0
    ('completed', True)
    """
    return _run_group([task])[0]


def _run_group(tasks: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Tasks run together in lockstep (at most the lanes of the library): their rows, each
    with elapsed_s the group's wall time shared equally."""
    start = time.perf_counter()
    timeout = min(t.get("run_timeout", math.inf) for t in tasks)
    if math.isinf(timeout):
        rows = _run(tasks)
    else:
        rows, stuck = _HELPER.run(tasks, timeout)
        if stuck and len(tasks) > 1:  # hung outside the C loop: find which run, alone
            return [row for t in tasks for row in _run_group([t])]
    elapsed = (time.perf_counter() - start) / len(tasks)
    for row in rows:
        row["elapsed_s"] = elapsed
    return rows


def run_chunk(tasks: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Several tasks in one (one Dask task): their rows, in order. Never raises.

    The runs are made `prm_sync.simulation.lanes()` at a time, in lockstep (one C call of
    `prm_sync.simulation.simulate_many` a group); a row's elapsed_s is its group's wall time
    divided by the group's runs, and a run_timeout applies to each run from its group's
    start (the runs of a group start together).

    Parameters
    ----------
    tasks : list of dict
        Tasks of `expand`.

    Returns
    -------
    list of dict
        One row per task (`run_one`; an error row for a task that raised).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep import expand, parse_spec
    >>> from prm_sync.sweep.runs import run_chunk
    >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05},
    ...                                     "grid": {"noise": [0.0, 5.0]}})))
    >>> [r["status"] for r in rows]
    ['completed', 'completed']
    """
    from ..simulation import lanes

    n = lanes()
    return [row for i in range(0, len(tasks), n) for row in _run_group(tasks[i:i + n])]


def task_layout(task: dict[str, Any]) -> Layout:
    """The columns of the table of a task's sweep: its robot's metrics (from its compiled
    model's metadata) and the per-parameter scales of its settings.

    Parameters
    ----------
    task : dict
        A task of `expand`.

    Returns
    -------
    prm_sync.sweep.tableformat.Layout

    Examples
    --------
    >>> from prm_sync.sweep import expand, parse_spec
    >>> from prm_sync.sweep.runs import task_layout
    >>> from prm_sync.sweep.tableformat import BUILTIN
    >>> task_layout(expand(parse_spec({}))[0]) == BUILTIN
    True
    >>> task = expand(parse_spec({"grid": {"m_lower_2_scale": [1.0, 2.0]}}))[0]
    >>> task_layout(task).extra
    ('m_lower_2_scale',)
    """
    meta = model_meta(task["config"])
    extra = tuple(_extra_keys(task["settings"]))
    return layout_for(meta.TASK_COORDINATES, meta.COORDINATE_UNITS, meta.N_Q, extra,
                      meta.ACTUATOR_UNITS)
