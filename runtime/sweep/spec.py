"""Sweep specs: parsing and validation, and the draws of the [random] settings.

The spec (TOML; `examples/sweep_noise.toml` is one)::

    [sweep]
    config = "my_robot.toml"  # optional, relative to the spec file (default: robotconfig/...)
    seeds = 3                 # seeds per point: first_seed, first_seed + 1, ...; or a list [1, 7]
    first_seed = 1            # optional (default: the config's simulation.seed)
    samples = 20              # draws of the [random] settings (required with [random])
    random_seed = 0           # seed of the generator of those draws (default 0)

    [fixed]                   # one value for every run
    duration = 8.0

    [grid]                    # the Cartesian product of these lists
    variant = ["smc", "high_gain", "high_frequency"]
    noise = [5.0, 10.0, 40.0]

    [random]                  # `samples` draws, each combined with every grid point
    mass_scale = { uniform = [0.8, 1.2] }
    rho = { loguniform = [1.0, 100.0] }    # also normal = [mean, std] and choice = [a, b, ...]
    m_platform_scale = { uniform = [1.0, 2.0] }  # one parameter of one body of the plant

    [cluster]                 # optional: where to run (not part of the run ids), e.g.
    kind = "slurm"            # local, slurm, pbs or ssh; options such as --queue override
    queue = "short"           # these (prm_sync.sweep.cluster_settings: the keys)
    walltime = "02:00:00"
    cores = 8

Runs: every grid point x every random draw x every seed. The draws do not depend on the grid or on
the order of the keys (one generator per key, seeded by random_seed and the key's name), and the
first n draws stay the same when `samples` grows, so a larger study extends a smaller one.
The settings a spec may give are those of `settings.SETTINGS`, in the domains of
``prm_sync.config.settings.BOUNDS``, with the sizes of the configuration's robot (the
built-in 2RPU-2SPR, or a robot of a description whose compiled model the model cache has:
``prm-sync generate --config FILE``), and ``<parameter>_scale`` for any parameter of the
robot's model (``<m|Ixx|Iyy|Izz>_<body>`` with the model's body names, and a robot with real
actuators' ``mx_<body>``, ``Fc_<limb>``, ...: `settings.parameter_scales`); for a robot with
actuator models or joint damping also ``actuator_parameters`` ("adapt", "fixed", "none": a
column of the table where the spec gives it); seeds (and random_seed) are 64-bit unsigned
integers.
Reading a spec (and so ``--dry-run``) also refuses what would make runs fail in
`prm_sync.simulate` before they start, for every duration, period and disturbance hold the
grid, [fixed], the draws or the configuration give: a run shorter than one period, more than
``MAX_STEPS`` periods, a duration that is not a whole number of periods, a log larger than
simulate's ``MAX_LOG_BYTES``, a hold that is not whole periods. The message names the spec
file and the keys.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from prm_sync import config
from prm_sync import library as libraries
from prm_sync.config.settings import BOUNDS, MAX_STEPS

from ..errors import BadValue, LibraryError
from .cluster_settings import parse_cluster_section
from .errors import SpecError as SpecError
from .plant import config_of, model_meta, plant_model
from .settings import (
    ACTUATOR_SETTING,
    PARAMETER_PREFIXES,
    SCALE_SUFFIX,
    SETTINGS,
    Setting,
    canonical,
    has_actuator_parameters,
    robot_settings,
)

DISTRIBUTIONS = ("uniform", "loguniform", "normal", "choice")
#: The most runs one spec may expand to. The expansion is lazy (iter_tasks) and a sweep keeps
#: about 8 bytes per run, but 1e7 rows are already a 15 GB CSV table: split bigger studies.
MAX_RUNS = 10_000_000
SWEEP_KEYS = ("config", "seeds", "first_seed", "samples", "random_seed")


@dataclass(frozen=True)
class Spec:
    """A validated sweep spec; `expand` lists its runs.

    Parameters
    ----------
    source : str
        Where it was read from (for messages).
    config : str
        The robot configuration as canonical JSON.
    config_source : str
        The configuration file.
    fixed : dict
        Settings with one value for every run.
    grid : dict of str to list
        Settings whose Cartesian product is swept.
    random : dict of str to (str, object)
        Settings drawn `samples` times: (distribution, parameters).
    samples : int
        Number of random draws.
    random_seed : int
        Seed of the draws.
    seeds : tuple of int
        Disturbance seeds per point.
    cluster : dict, optional
        The [cluster] section (where to run).
    extra : tuple of str, optional
        ``actuator_parameters`` if the spec gives it, then the per-parameter scale settings
        it gives (``m_platform_scale``, ...), in the order of the model's parameters: table
        columns after those of `SETTINGS`.

    Examples
    --------
    >>> from prm_sync.sweep import parse_spec
    >>> spec = parse_spec({"sweep": {"seeds": 3}, "grid": {"variant": ["smc", "high_gain"]}})
    >>> spec.swept, spec.seeds
    (['variant'], (1, 2, 3))
    """

    source: str
    config: str                   # the robot configuration as canonical JSON
    config_source: str
    fixed: dict[str, Any]
    grid: dict[str, list[Any]]
    random: dict[str, tuple[str, Any]]
    samples: int
    random_seed: int
    seeds: tuple[int, ...]
    cluster: dict[str, Any] = field(default_factory=dict)  # [cluster]: where to run, not what
    extra: tuple[str, ...] = ()   # actuator_parameters, per-parameter scales, after SETTINGS

    @property
    def swept(self) -> list[str]:
        """The settings that vary across the runs (grid and random keys)."""
        return [k for k in (*SETTINGS, *self.extra) if k in self.grid or k in self.random]

    @property
    def settings(self) -> dict[str, Setting]:
        """The settings of the spec's robot (`prm_sync.sweep.settings.robot_settings`)."""
        return _robot_settings(self.config)


def _shown(value: Any) -> str:
    """A value for a message, at most about 80 characters (a 400-digit integer is cut)."""
    text = repr(value)
    return text if len(text) <= 80 else f"{text[:60]}... ({len(text)} characters)"


def _fail(source: str, section: str, key: str, value: Any, why: str) -> SpecError:
    return SpecError(f"{source}: [{section}] {key} = {_shown(value)}: {why}")


def _seed_problem(value: Any) -> str | None:
    """Why a seed is not one a run takes (a 64-bit unsigned integer: BOUNDS["seed"])."""
    if isinstance(value, bool) or not isinstance(value, int):
        return "not an integer"
    why = BOUNDS["seed"].problem(value)
    return None if why is None else f"{why} (a seed is a 64-bit unsigned integer)"


def _seeds(source: str, sweep: dict[str, Any], default_first: int) -> tuple[int, ...]:
    value = sweep.get("seeds", 1)
    first = sweep.get("first_seed", default_first)
    if isinstance(first, bool) or not isinstance(first, int) or first < 0:
        raise _fail(source, "sweep", "first_seed", first, "expected a non-negative integer")
    if (why := _seed_problem(first)) is not None:
        raise _fail(source, "sweep", "first_seed", first, why)
    if isinstance(value, bool):
        raise _fail(source, "sweep", "seeds", value, "expected a count or a list of seeds")
    if isinstance(value, int):
        if value < 1:
            raise _fail(source, "sweep", "seeds", value, "the number of seeds must be at least 1")
        if value > MAX_RUNS:
            raise _fail(source, "sweep", "seeds", value,
                        f"more seeds than the {MAX_RUNS:,} runs a sweep may have")
        if (why := _seed_problem(first + value - 1)) is not None:
            raise _fail(source, "sweep", "seeds", value, f"the last seed, first_seed + "
                        f"{value - 1} = {_shown(first + value - 1)}, {why}")
        return tuple(range(first, first + value))
    if isinstance(value, list) and value:
        for i, s in enumerate(value):
            if isinstance(s, bool) or not isinstance(s, int) or s < 0:
                raise _fail(source, "sweep", "seeds", value,
                            f"element {i} ({_shown(s)}) is not a non-negative integer")
            if (why := _seed_problem(s)) is not None:
                raise _fail(source, "sweep", "seeds", value, f"element {i} ({_shown(s)}) {why}")
        if len(set(value)) != len(value):
            raise _fail(source, "sweep", "seeds", value, "duplicate seeds")
        if "first_seed" in sweep:
            raise _fail(source, "sweep", "first_seed", first,
                        "only with a number of seeds, not with a list")
        return tuple(value)
    raise _fail(source, "sweep", "seeds", value,
                "expected a count (at least 1) or a non-empty list of seeds")


def _robot_settings(config_json: str) -> dict[str, Setting]:
    return robot_settings(model_meta(config_json), config_of(config_json).controller.parameters)


def _distribution(source: str, key: str, value: Any,
                  table: dict[str, Setting]) -> tuple[str, Any]:
    if not isinstance(value, dict) or len(value) != 1 or next(iter(value)) not in DISTRIBUTIONS:
        raise _fail(source, "random", key, value,
                    f"expected a table with one of {', '.join(DISTRIBUTIONS)}, e.g. "
                    f"{key} = {{ uniform = [low, high] }}")
    kind, params = next(iter(value.items()))
    setting = table[key]
    if kind == "choice":
        if not isinstance(params, list) or not params:
            raise _fail(source, "random", key, value, "choice: expected a non-empty list")
        out = []
        for i, p in enumerate(params):
            try:
                out.append(canonical(key, p, table))
            except BadValue as exc:
                raise _fail(source, "random", key, value, f"choice element {i}: {exc}") from None
        return kind, out
    if setting.kind != "number":
        raise _fail(source, "random", key, value,
                    f"{kind} needs a numeric setting; {key} takes only choice = [...]")
    if (not isinstance(params, list) or len(params) != 2
            or not all(isinstance(p, (int, float)) and not isinstance(p, bool)
                       and _finite(p) for p in params)):
        raise _fail(source, "random", key, value, f"{kind}: expected two finite numbers")
    a, b = map(float, params)
    if kind in ("uniform", "loguniform") and a > b:
        raise _fail(source, "random", key, value, f"{kind}: expected [low, high] with low <= high")
    if kind == "loguniform" and a <= 0:
        raise _fail(source, "random", key, value, "loguniform: the bounds must be positive")
    if kind == "normal" and b < 0:
        raise _fail(source, "random", key, value, "normal: expected [mean, std] with std >= 0")
    return kind, [a, b]


def _finite(x: float) -> bool:
    try:
        return math.isfinite(x)
    except OverflowError:  # an integer beyond the range of a float
        return False


def _key_stream(random_seed: int, key: str) -> np.random.Generator:
    salt = int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "little")
    return np.random.default_rng([random_seed, salt])


def iter_draws(spec_source: str, random: dict[str, tuple[str, Any]], samples: int,
               random_seed: int, raw: dict[str, Any],
               settings: dict[str, Setting] | None = None) -> Iterator[dict[str, Any]]:
    """The draws of the [random] settings, one at a time (one generator per key, independent
    of the others: draw i of a key is the i-th value of its generator).

    Parameters
    ----------
    spec_source : str
        The spec's name, for messages.
    random : dict of str to (str, object)
        Setting -> (distribution, parameters), as in `Spec.random`.
    samples : int
        Number of draws.
    random_seed : int
        Seed of the draws.
    raw : dict
        The [random] section as written (for messages).
    settings : dict of str to Setting, optional
        The robot's settings (`Spec.settings`; default `SETTINGS`).

    Yields
    ------
    dict
        `samples` dicts of drawn settings; one {} without random settings.

    Raises
    ------
    SpecError
        If a draw falls outside the setting's domain.

    Examples
    --------
    >>> from prm_sync.sweep.spec import iter_draws
    >>> d = iter_draws("spec", {"noise": ("uniform", [0.0, 10.0])}, 3, 0, {})
    >>> all(0 <= x["noise"] <= 10 for x in d)
    True
    """
    if not random:
        yield {}
        return
    streams = [(key, kind, params, _key_stream(random_seed, key))
               for key, (kind, params) in random.items()]
    log_bounds = {key: (math.log(p[0]), math.log(p[1])) for key, kind, p, _ in streams
                  if kind == "loguniform"}
    for i in range(samples):
        out: dict[str, Any] = {}
        for key, kind, params, rng in streams:
            if kind == "choice":
                v = params[int(rng.integers(len(params)))]
            elif kind == "uniform":
                v = float(rng.uniform(params[0], params[1]))
            elif kind == "loguniform":
                v = float(math.exp(rng.uniform(*log_bounds[key])))
            else:
                v = float(rng.normal(params[0], params[1]))
            try:
                out[key] = canonical(key, v, settings)
            except BadValue as exc:
                raise _fail(spec_source, "random", key, raw.get(key, dict([random[key]])),
                            f"sample {i} drew {v!r}, which {exc}: narrow the distribution"
                            ) from None
        yield out


def draws(spec_source: str, random: dict[str, tuple[str, Any]], samples: int,
          random_seed: int, raw: dict[str, Any],
          settings: dict[str, Setting] | None = None) -> list[dict[str, Any]]:
    """The draws of the [random] settings as a list (`iter_draws` yields them one at a time).

    Parameters
    ----------
    spec_source : str
        The spec's name, for messages.
    random : dict of str to (str, object)
        Setting -> (distribution, parameters), as in `Spec.random`.
    samples : int
        Number of draws.
    random_seed : int
        Seed of the draws.
    raw : dict
        The [random] section as written (for messages).
    settings : dict of str to Setting, optional
        The robot's settings (`Spec.settings`; default `SETTINGS`).

    Returns
    -------
    list of dict
        `samples` dicts of drawn settings; [{}] without random settings.

    Raises
    ------
    SpecError
        If a draw falls outside the setting's domain.

    Examples
    --------
    >>> from prm_sync.sweep import draws
    >>> d = draws("spec", {"noise": ("uniform", [0.0, 10.0])}, 3, 0, {})
    >>> len(d), all(0 <= x["noise"] <= 10 for x in d)
    (3, True)
    """
    return list(iter_draws(spec_source, random, samples, random_seed, raw, settings))


def parse_spec(data: dict[str, Any], source: str = "<spec>",
               base_dir: str | Path | None = None) -> Spec:
    """Validate parsed spec data (the format is in the module docstring).

    Parameters
    ----------
    data : dict
        The spec as parsed from TOML: sections sweep, fixed, grid, random, cluster.
    source : str, optional
        Its name, for messages.
    base_dir : str or Path, optional
        The folder a relative ``[sweep] config`` is taken from (default: the working
        directory).

    Returns
    -------
    Spec

    Raises
    ------
    SpecError
        For an unknown section, key or setting (a ``<parameter>_scale`` of a body the
        robot lacks: the message lists its bodies), a bad value or distribution, a bad
        [cluster] section, a spec of more than ``MAX_RUNS`` runs, or a configuration of a
        description whose model is not compiled (``prm-sync generate --config``); the
        message names the spec file, section, key and value.
    prm_sync.config.ConfigError
        For an invalid robot configuration.

    Examples
    --------
    >>> from prm_sync.sweep import expand, parse_spec
    >>> spec = parse_spec({"sweep": {"samples": 4},
    ...                    "grid": {"noise": [5.0, 10.0]},
    ...                    "random": {"mass_scale": {"uniform": [0.8, 1.2]}}})
    >>> len(expand(spec))
    8
    """
    unknown = set(data) - {"sweep", "fixed", "grid", "random", "cluster"}
    if unknown:
        raise SpecError(f"{source}: unknown section(s) {sorted(unknown)}: expected [sweep], "
                        "[fixed], [grid], [random] and [cluster]")
    for section in ("sweep", "fixed", "grid", "random", "cluster"):
        if not isinstance(data.get(section, {}), dict):
            raise SpecError(f"{source}: [{section}] must be a table, got "
                            f"{data[section]!r}")
    sweep = data.get("sweep", {})
    bad = set(sweep) - set(SWEEP_KEYS)
    if bad:
        k = sorted(bad)[0]
        raise _fail(source, "sweep", k, sweep[k], f"unknown key; expected {', '.join(SWEEP_KEYS)}")

    base = Path(base_dir) if base_dir is not None else Path.cwd()
    if "config" in sweep:
        if not isinstance(sweep["config"], str):
            raise _fail(source, "sweep", "config", sweep["config"], "expected a file name")
        path = Path(sweep["config"])
        path = path if path.is_absolute() else base / path
        if not path.is_file():  # named in full: a relative name is taken from the spec's folder
            where = os.path.normpath(path.absolute())
            what = "is a folder, not a file" if path.is_dir() else "no such file"
            raise _fail(source, "sweep", "config", sweep["config"],
                        f"{what}: {where}" + ("" if Path(sweep["config"]).is_absolute()
                                              else f" (relative to {base.absolute()})"))
        config_source = str(path)
    else:
        config_source = str(config.DEFAULT_CONFIG)
    config_data = config.load_dict(config_source)
    cfg = config.from_dict(config_data, config_source)  # ConfigError names file and key
    if cfg.description is not None:  # the tasks' configuration is read without its folder
        config_data = dict(config_data, description=str(Path(cfg.description).resolve()))
    config_json = json.dumps(config_data, sort_keys=True, default=str)
    try:  # the robot's sizes and names: its compiled model's metadata
        if cfg.description is not None and libraries.find(cfg.geometry_hash()) is None:
            raise _fail(source, "sweep", "config", sweep.get("config", config_source),
                        f"no compiled model of its robot ({cfg.description}, geometry hash "
                        f"{cfg.geometry_hash()}) in the model cache ({libraries.cache_dir()}): "
                        f"run `prm-sync generate --config {config_source}` first")
        table = _robot_settings(config_json)
    except (config.ConfigError, LibraryError) as exc:
        raise _fail(source, "sweep", "config", sweep.get("config", config_source),
                    f"its robot's compiled model: {exc}") from None
    names = model_meta(config_json).THETA_NAMES

    seen: dict[str, str] = {}
    fixed, grid, random = {}, {}, {}
    for section in ("fixed", "grid", "random"):
        for key, value in data.get(section, {}).items():
            if key == "seed":
                raise _fail(source, section, key, value,
                            "seeds are set in [sweep] (seeds = count or list, first_seed)")
            if key not in table:
                raise _fail(source, section, key, value,
                            _unknown_setting(key, model_meta(config_json)))
            if key in seen:
                raise _fail(source, section, key, value, f"already set in [{seen[key]}]")
            seen[key] = section
            if section == "fixed":
                try:
                    fixed[key] = canonical(key, value, table)
                except BadValue as exc:
                    raise _fail(source, section, key, value, str(exc)) from None
            elif section == "grid":
                if not isinstance(value, list) or not value:
                    raise _fail(source, section, key, value,
                                "expected a non-empty list of values (use [fixed] for one)")
                values = []
                for i, v in enumerate(value):
                    try:
                        c = canonical(key, v, table)
                    except BadValue as exc:
                        raise _fail(source, section, key, value,
                                    f"element {i} ({_shown(v)}): {exc}") from None
                    if c in values:
                        raise _fail(source, section, key, value, f"duplicate value {_shown(v)}")
                    values.append(c)
                grid[key] = values
            else:
                random[key] = _distribution(source, key, value, table)

    if random:
        if "samples" not in sweep:
            raise SpecError(f"{source}: [random] needs [sweep] samples = N (number of draws)")
    samples = sweep.get("samples", 1)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise _fail(source, "sweep", "samples", samples, "expected an integer of at least 1")
    if samples > 1 and not random:
        raise _fail(source, "sweep", "samples", samples,
                    "draws only make sense with a [random] section")
    if samples > MAX_RUNS:
        raise _fail(source, "sweep", "samples", samples,
                    f"more draws than the {MAX_RUNS:,} runs a sweep may have")
    random_seed = sweep.get("random_seed", 0)
    if isinstance(random_seed, bool) or not isinstance(random_seed, int) or random_seed < 0:
        raise _fail(source, "sweep", "random_seed", random_seed,
                    "expected a non-negative integer")
    if (why := _seed_problem(random_seed)) is not None:
        raise _fail(source, "sweep", "random_seed", random_seed, why)
    seeds = _seeds(source, sweep, cfg.simulation.seed)
    runs = math.prod(len(v) for v in grid.values()) * samples * len(seeds)
    if runs > MAX_RUNS:  # said before anything of that size is allocated
        sizes = " x ".join([f"{len(v)} {k}" for k, v in grid.items()]
                           + [f"{samples} samples", f"{len(seeds)} seeds"])
        raise SpecError(f"{source}: the spec expands to {runs:,} runs ({sizes}), more than the "
                        f"{MAX_RUNS:,} a sweep may have: split it into several specs")
    cluster = parse_cluster_section(data.get("cluster", {}), source)
    extra = ((ACTUATOR_SETTING,) if ACTUATOR_SETTING in seen else ()) + tuple(
        n + SCALE_SUFFIX for n in names if n + SCALE_SUFFIX in seen)
    spec = Spec(source=source, config=config_json, config_source=config_source, fixed=fixed,
                grid=grid, random=random, samples=samples, random_seed=random_seed, seeds=seeds,
                cluster=cluster, extra=extra)
    configured = {"sigma": cfg.controller.sigma, "period": cfg.simulation.period,
                  "duration": cfg.simulation.duration,
                  "disturbance_hold": cfg.simulation.disturbance_hold}
    lengths = _RunLengths(source, config_json)
    drawn = bool({"duration", "period", "disturbance_hold"} & set(random))
    if not drawn:
        lengths.check(fixed, grid, {}, configured)
    for draw in iter_draws(source, random, samples, random_seed, data.get("random", {}), table):
        _check_leakage(source, fixed, grid, draw, configured)  # every draw is validated
        if drawn:
            lengths.check(fixed, grid, draw, configured)
    return spec


def _unknown_setting(key: str, meta: Any) -> str:
    """Why a key is not a setting, with the names that exist (the robot's bodies and
    parameters for what looks like a parameter's scale)."""
    if key == ACTUATOR_SETTING:
        return (f"the model of {meta.ROBOT} has no actuator models or joint damping (its "
                "description gives none): nothing for actuator_parameters to choose")
    if key.endswith(SCALE_SUFFIX) and key.split("_")[0] in PARAMETER_PREFIXES:
        prefixes = sorted({n.split("_")[0] for n in meta.THETA_NAMES},
                          key=PARAMETER_PREFIXES.index)
        limbs = (f"; its limbs {', '.join(meta.LIMB_NAMES)}"
                 if has_actuator_parameters(meta) else "")
        return (f"no parameter {key[:-len(SCALE_SUFFIX)]!r} in the model of "
                f"{meta.ROBOT}: its bodies are {', '.join(meta.BODY_NAMES)}{limbs} (parameters "
                f"<{'|'.join(prefixes)}>_<body or limb>: {', '.join(meta.THETA_NAMES[:4])}, "
                "...; scaled by <parameter>_scale, e.g. "
                f"{meta.THETA_NAMES[0]}_scale)")
    known = [*SETTINGS, *([ACTUATOR_SETTING] if has_actuator_parameters(meta) else [])]
    return (f"unknown setting; expected one of {', '.join(known)}, or <parameter>_scale "
            f"for a parameter of the model of {meta.ROBOT} ({', '.join(meta.THETA_NAMES[:4])}, "
            f"...; its bodies: {', '.join(meta.BODY_NAMES)})")


def _candidates(key: str, fixed: dict[str, Any], grid: dict[str, list[Any]],
                draw: dict[str, Any], configured: dict[str, float]) -> list[tuple[float, str]]:
    """The values a setting takes in the runs of one draw, each with where it is set."""
    if key in draw:
        return [(draw[key], "[random]")]
    if key in grid:
        return [(v, "[grid]") for v in grid[key]]
    if key in fixed:
        return [(fixed[key], "[fixed]")]
    return [(configured[key], "the configuration")]


class _RunLengths:
    """The checks of a run's length that `prm_sync.simulate` makes before it runs (at least
    one period, at most MAX_STEPS of them, a whole number, a log of at most MAX_LOG_BYTES;
    a disturbance hold of whole periods), made for every duration and period of a spec, so
    that a spec whose runs would fail is refused before any work starts."""

    def __init__(self, source: str, config_json: str) -> None:
        self.source, self.config_json = source, config_json
        self.sample_bytes: int | None = None  # per logged sample, from the model (lazily)
        self.seen: set[tuple[float, float]] = set()
        self.seen_holds: set[tuple[float, float]] = set()

    def _sample_bytes(self) -> int:
        if self.sample_bytes is None:
            from ..results import series_widths

            m = plant_model(self.config_json)
            self.sample_bytes = 8 * sum(series_widths(m.n_x, m.n_q, m.n_theta).values())
        return self.sample_bytes

    def problem(self, duration: float, period: float) -> str | None:
        from ..simulation import MAX_LOG_BYTES

        if duration < period:
            return "a run must last at least one period"
        steps = duration / period
        if not steps <= MAX_STEPS:
            return f"{steps:.3g} periods, more than the {MAX_STEPS} a run can have"
        n = round(steps)
        if abs(steps - n) > 1e-6:
            return f"{steps:.6g} periods: a run must last a whole number of periods"
        log_every = max(1, round(1e-3 / period))  # simulate()'s default, as the sweep runs it
        samples = (n + log_every - 1) // log_every
        if samples * 8 > MAX_LOG_BYTES / 1000 and samples * self._sample_bytes() > MAX_LOG_BYTES:
            return (f"the run would log {samples:.3g} samples, "
                    f"{samples * self._sample_bytes() / 2**30:.3g} GiB, more than the "
                    f"{MAX_LOG_BYTES / 2**30:g} GiB a run may log")
        return None

    def check(self, fixed: dict[str, Any], grid: dict[str, list[Any]], draw: dict[str, Any],
              configured: dict[str, float]) -> None:
        for duration, dwhere in _candidates("duration", fixed, grid, draw, configured):
            for period, pwhere in _candidates("period", fixed, grid, draw, configured):
                if (duration, period) in self.seen:
                    continue
                why = self.problem(duration, period)
                if why is not None:
                    raise SpecError(f"{self.source}: duration = {duration!r} ({dwhere}) with "
                                    f"period = {period!r} ({pwhere}): {why}, so the runs with them "
                                    "would fail: change duration or period")
                if len(self.seen) < 100_000:
                    self.seen.add((duration, period))
        for hold, hwhere in _candidates("disturbance_hold", fixed, grid, draw, configured):
            for period, pwhere in _candidates("period", fixed, grid, draw, configured):
                if (hold, period) in self.seen_holds:
                    continue
                why = config.hold_problem(hold, period)
                if why is not None:
                    raise SpecError(f"{self.source}: disturbance_hold = {hold!r} ({hwhere}) "
                                    f"with period = {period!r} ({pwhere}): {why}, so the runs "
                                    "with them would fail")
                if len(self.seen_holds) < 100_000:
                    self.seen_holds.add((hold, period))


def _check_leakage(source: str, fixed: dict[str, Any], grid: dict[str, list[Any]],
                   draw: dict[str, Any], configured: dict[str, float]) -> None:
    """sigma * period <= 1 for every run (the leakage step would overshoot): a draw meets
    every grid point, so the largest sigma and period of the grid are the ones to check."""
    where, worst = {}, {}
    for key in ("sigma", "period"):
        for section, values in (("random", [draw.get(key)]), ("grid", grid.get(key)),
                                ("fixed", [fixed.get(key)])):
            if values is not None and values[0] is not None:
                where[key], worst[key] = f"[{section}]", max(v for v in values if v is not None)
                break
        else:
            where[key], worst[key] = "the configuration", configured[key]
    if worst["sigma"] * worst["period"] > 1:
        raise SpecError(f"{source}: sigma = {worst['sigma']!r} ({where['sigma']}) with period "
                        f"= {worst['period']!r} ({where['period']}): sigma * period must not "
                        "exceed 1 (the leakage step would overshoot)")


def load_spec(path: str | Path) -> Spec:
    """Read and validate a spec file (TOML).

    Parameters
    ----------
    path : str or Path
        The spec, e.g. ``examples/sweep_noise.toml``; a relative ``[sweep] config`` is taken
        from its folder.

    Returns
    -------
    Spec

    Raises
    ------
    SpecError
        If the file cannot be read, is not TOML, or is not a valid spec.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep import load_spec
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "spec.toml"
    >>> _ = path.write_text('[grid]\\nvariant = ["smc", "high_frequency"]\\n')
    >>> load_spec(path).grid
    {'variant': ['smc', 'high_frequency']}
    """
    path = Path(path)
    return parse_spec(config.read_toml(path, "the sweep spec", SpecError), str(path),
                      path.parent)
