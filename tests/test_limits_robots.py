"""Per-actuator strokes and force limits, and the export of every example robot.

A 3-RPS (examples/robots/3rps.toml) whose limb 2 has a narrower stroke than the others is
generated and compiled (once, kept under build/test-models like the example robots): its
inverse kinematics refuses exactly the poses at which limb 2 leaves its own stroke, by an
independent numpy computation of the limb lengths from the pose equations of the description
(the other limbs stay inside theirs over the whole workspace box); forward kinematics checks
each q[i] against its own limb's stroke. Its configuration gives one force limit per actuator
([limits] force_max = [..]): a run stops at the first period where limb 3's force exceeds its
own limit, by the forces logged in a run without the limit, although limb 2's force exceeded
that value earlier. The export kit of each example robot compiles under the strict flags and
its main.c ends 0.1 s of the scenario where the simulator does; its Cortex-M4F image
(firmware/Makefile) builds and ends 1 s of the scenario on QEMU where the host's float build
does (needs gcc-arm-none-eabi, libnewlib-arm-none-eabi, qemu-system-arm: skipped with the
reason where they are missing, a failure under CI).
"""

from __future__ import annotations

import importlib.util
import math
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from example_robots import ROBOTS, compiled, robot

from prm_sync import Model, ModelError, config, simulate
from prm_sync.codegen import description, generate
from prm_sync.errors import Status

ROOT = Path(__file__).resolve().parent.parent
CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")
NARROW = (0.55, 0.68)  # limb 2's stroke; the others keep the description's [0.4, 1.0]
FORCE_3 = 90.0  # limb 3's force limit (N); the others 1e5


def _edit(tmp: Path, desc_edit, cfg_edit) -> Path:
    (tmp / "3rps.toml").write_text(desc_edit((ROBOTS / "3rps.toml").read_text()))
    path = tmp / "3rps_config.toml"
    path.write_text(cfg_edit((ROBOTS / "3rps_config.toml").read_text()))
    return path


def _narrow_limb_2(text: str) -> str:
    old = 'base_axis = { angle_deg = 210.0 }\n'
    assert text.count(old) == 1  # limb 2 of the example
    return text.replace(old, old + f"stroke = [{NARROW[0]}, {NARROW[1]}]\n")


def _force_list(text: str) -> str:
    assert "force_max = 1.0e5\n" in text
    return text.replace("force_max = 1.0e5\n", f"force_max = [1.0e5, 1.0e5, {FORCE_3}]\n")


@pytest.fixture(scope="module")
def narrow(tmp_path_factory):
    """(config, Model, generated directory) of the 3-RPS with limb 2's stroke narrowed."""
    path = _edit(tmp_path_factory.mktemp("narrow"), _narrow_limb_2, _force_list)
    cfg = config.load(path)
    out = compiled(cfg, "3rps-narrow", generate.build(cfg))
    return cfg, Model(cfg, library=out), out


def _limb_lengths(desc_path: Path, X: np.ndarray) -> np.ndarray:
    """The 3-RPS's limb lengths |p + R a_i - b_i| (rows of X), from the description's points
    and the pose equations of its header comment, in numpy."""
    data = tomllib.loads(desc_path.read_text())
    r_a = 0.15  # [pose.define] r_a
    z, a, b = X[:, 0], X[:, 1], X[:, 2]
    g = np.arctan2(-np.sin(a) * np.sin(b), np.cos(a) + np.cos(b))
    p = np.stack([r_a / 2 * (np.sin(a) * np.sin(b) * np.sin(g)
                             + (np.cos(b) - np.cos(a)) * np.cos(g)),
                  r_a * np.sin(g) * np.cos(b), z], axis=1)

    def rot(axis, t):
        c, s = np.cos(t), np.sin(t)
        one, zero = np.ones_like(t), np.zeros_like(t)
        rows = {"x": [[one, zero, zero], [zero, c, -s], [zero, s, c]],
                "y": [[c, zero, s], [zero, one, zero], [-s, zero, c]],
                "z": [[c, -s, zero], [s, c, zero], [zero, zero, one]]}[axis]
        return np.moveaxis(np.array(rows), -1, 0)

    R = rot("x", a) @ rot("y", b) @ rot("z", g)
    out = []
    for limb in data["limbs"]:
        def point(v):
            t = math.radians(v["angle_deg"])
            return np.array([v["radius"] * math.cos(t), v["radius"] * math.sin(t), 0.0])
        out.append(np.linalg.norm(p + R @ point(limb["platform"]) - point(limb["base"]),
                                  axis=1))
    return np.stack(out, axis=1)


def test_the_strokes_per_limb_reach_the_generated_model(narrow):
    cfg, model, out = narrow
    want = ((0.4, 1.0), NARROW, (0.4, 1.0))
    assert cfg.limits.strokes == want
    assert model.library.meta.STROKES == want
    header = (out / "prm_config.h").read_text()
    assert f"#define PRM_STROKE_MIN_INIT {{0.4, {NARROW[0]}, 0.4}}" in header
    assert f"#define PRM_STROKE_MAX_INIT {{1.0, {NARROW[1]}, 1.0}}" in header
    assert list(model.c_model.limits.stroke_min) == [lo for lo, _ in want]
    assert list(model.c_model.limits.stroke_max) == [hi for _, hi in want]
    with pytest.raises(config.ConfigError, match="different strokes"):
        cfg.limits.stroke  # noqa: B018  (no shared stroke to give)


def test_inverse_kinematics_refuses_exactly_where_limb_2_leaves_its_stroke(narrow):
    cfg, model, _ = narrow
    lo, hi = model.workspace
    rng = np.random.default_rng(27)
    X = lo + (hi - lo) * rng.random((400, model.n_x))
    d = _limb_lengths(Path(cfg.description), X)
    keep = np.all(np.abs(d[:, 1:2] - np.array(NARROW)) > 1e-9, axis=1)  # not on a bound
    X, d = X[keep], d[keep]
    # Over the whole box the other limbs stay inside [0.4, 1.0]: only limb 2 can refuse.
    assert np.all((d[:, [0, 2]] > 0.4) & (d[:, [0, 2]] < 1.0))
    outside = (d[:, 1] < NARROW[0]) | (d[:, 1] > NARROW[1])
    assert 50 < outside.sum() < len(X) - 50  # both kinds, plenty of each
    refused = np.zeros(len(X), dtype=bool)
    for k, x in enumerate(X):
        try:
            q, _ = model.inverse_kinematics(x)
        except ModelError as exc:
            refused[k] = True
            assert exc.status == Status.ERR_STROKE
            text = str(exc)
            assert "d_2 = " in text and "limb 2: stroke [0.55, 0.68] m" in text, text
            assert "d_1 = " not in text and "d_3 = " not in text, text
        else:
            np.testing.assert_allclose(q, d[k], rtol=1e-12)
    np.testing.assert_array_equal(refused, outside)
    # limb_lengths does not check the strokes: the lengths everywhere
    np.testing.assert_allclose([model.limb_lengths(x) for x in X], d, rtol=1e-12)


def test_forward_kinematics_checks_each_length_against_its_own_limb(narrow):
    _, model, _ = narrow
    ffi, lib = model.ffi, model.lib
    home = np.array(model.library.meta.HOME)
    X = ffi.new("double[]", model.n_x)

    def status(q):
        return lib.prm_forward_kinematics(model.c_model, ffi.new("double[]", list(q)),
                                          ffi.new("double[]", list(home)), X, ffi.NULL)

    q0 = _limb_lengths(Path(model.config.description), home[None, :])[0]
    assert status(q0) == Status.OK
    for limb, value, bad in ((0, 0.9, False), (2, 0.45, False), (1, 0.9, True),
                             (1, 0.5, True), (0, 1.05, True)):
        q = q0.copy()
        q[limb] = value
        assert (status(q) == Status.ERR_STROKE) == bad, (limb, value)


def test_each_actuator_stops_the_run_at_its_own_force_limit(narrow):
    cfg, model, _ = narrow
    assert cfg.limits.force_limits == (1e5, 1e5, FORCE_3)
    run = dict(duration=1.7, log_every=1, initial_offset=[0.0, 0.0, 0.0], noise=0.0)
    ref = simulate(model, force_max=1e5, **run)  # the keyword: one limit for all
    assert ref.ok
    tau = ref.tau_a
    k = int(np.argmax(np.abs(tau[:, 2]) > FORCE_3))
    assert abs(tau[k, 2]) > FORCE_3 and k > 100
    assert np.any(np.abs(tau[:k, 1]) > FORCE_3)  # limb 2 went beyond it before, unstopped
    r = simulate(model, **run)  # the configuration's per-actuator limits
    assert r.status == Status.ERR_SATURATED and r.stop_step == k
    np.testing.assert_array_equal(r.tau_a, tau[:k])
    np.testing.assert_array_equal(r.stop_tau_a, tau[k])
    assert f"tau_3 = {tau[k, 2]:.6g} N beyond limb 3's force_max = 90 N" in r.reason, r.reason
    assert "tau_1" not in r.reason and "tau_2" not in r.reason


def test_the_paper_robot_takes_one_force_limit_per_actuator():
    data = config.load_dict()
    data["limits"]["force_max"] = [53.0, 1e5, 1e5, 1e5]
    model = Model(config.from_dict(data, "four.toml"))
    run = dict(duration=0.05, noise=0.0, initial_offset=[0.0, 0.0, 0.0], log_every=1)
    ref = simulate(model, force_max=1e5, **run)
    over = np.abs(ref.tau_a[:, 0]) > 53.0
    k = int(np.argmax(over))
    assert over.any() and k > 0
    assert np.any(np.abs(ref.tau_a[:k, 1:]) > 53.0)  # the others beyond it before
    r = simulate(model, **run)
    assert r.status == Status.ERR_SATURATED and r.stop_step == k
    np.testing.assert_array_equal(r.tau_a, ref.tau_a[:k])
    assert f"tau_1 = {ref.tau_a[k, 0]:.6g} N beyond limb 1's force_max = 53 N" == \
        r.reason.split(": ", 1)[1].split(": ", 1)[-1], r.reason


def _facts(tmp_path, desc_edit, cfg_edit=lambda t: t):
    return config.load(_edit(tmp_path, desc_edit, cfg_edit))


def test_force_limits_of_a_description(tmp_path):
    def limits_and_limb_3(text):
        text = text.replace("[limb_defaults]\n", "[limits]\nforce_max = 500.0\n\n"
                            "[limb_defaults]\n")
        return text.replace('base_axis = { angle_deg = 330.0 }\n',
                            'base_axis = { angle_deg = 330.0 }\nforce_max = 90.0\n')

    def no_force(text):
        return text.replace("force_max = 1.0e5\n", "")

    cfg = _facts(tmp_path, limits_and_limb_3, no_force)
    assert cfg.limits.force_limits == (500.0, 500.0, 90.0)
    assert [limb.force_max for limb in description.load(tmp_path / "3rps.toml").limbs] == [
        500.0, 500.0, 90.0]
    # the configuration must not give them as well
    with pytest.raises(config.ConfigError, match=r"\[limits.force_max\] is given by the "
                                                 "description"):
        _facts(tmp_path, limits_and_limb_3)
    # none given: the configuration's (here its default)
    assert _facts(tmp_path, lambda t: t, no_force).limits.force_limits == (1e5,) * 3


@pytest.mark.parametrize(("where", "value", "words"), [
    ("limb", "-1.0", ["limb '3'", "force_max = -1.0", "must be positive"]),
    ("limb", '"big"', ["limb '3'", "force_max", "expected a number"]),
    ("limb", "nan", ["limb '3'", "force_max", "finite or inf"]),
    ("config", "[1.0e5, 2.0]", ["[limits.force_max]", "expected a list of 3 numbers"]),
    ("config", "[1.0e5, 0.0, 1.0]", ["[limits.force_max]", "element 1", "positive"]),
])
def test_bad_force_limits_name_the_key(tmp_path, where, value, words):
    def desc(text):
        return text if where != "limb" else text.replace(
            'base_axis = { angle_deg = 330.0 }\n',
            f'base_axis = {{ angle_deg = 330.0 }}\nforce_max = {value}\n')

    def cfg(text):
        text = text.replace("force_max = 1.0e5\n", "")
        return text if where != "config" else text.replace(
            "[limits]", f"[limits]\nforce_max = {value}", 1)

    with pytest.raises(config.ConfigError) as err:
        _facts(tmp_path, desc, cfg)
    for w in words:
        assert w in str(err.value), str(err.value)
    if where == "limb":  # the generator's reader refuses it too
        with pytest.raises(ValueError, match="force_max"):
            description.load(tmp_path / "3rps.toml")


def test_infinite_force_limits_are_no_limit(tmp_path):
    cfg = _facts(tmp_path, lambda t: t.replace('base_axis = { angle_deg = 330.0 }\n',
                                               'base_axis = { angle_deg = 330.0 }\n'
                                               'force_max = inf\n'),
                 lambda t: t.replace("force_max = 1.0e5\n", ""))
    assert cfg.limits.force_limits == (1e5, 1e5, math.inf)
    assert description.load(tmp_path / "3rps.toml").limbs[2].force_max == math.inf


@pytest.mark.parametrize("name", ["3rps", "6ups"])
def test_the_export_kit_of_each_example_robot_runs_its_scenario(tmp_path, name):
    """`prm-sync export` of an example robot: the kit compiles under the strict flags and
    its main.c ends 0.1 s of the scenario where the simulator does."""
    from test_sanitizers import GCC, STRICT

    from prm_sync import export

    cfg, model, _ = robot(name)
    kit = tmp_path / "kit"
    export.export(kit, Path(model.library.origin), cfg=cfg)
    guide = (kit / "EMBEDDING.md").read_text()
    meta = model.library.meta
    # The guide speaks of this robot: its coordinates, sizes and bodies, not the 2RPU-2SPR's.
    assert f"`X = [{', '.join(model.task_coordinates)}]`" in guide
    assert f"`theta`: {model.n_theta} inertial parameters" in guide
    assert ", ".join(model.body_names) in guide and "36 inertial" not in guide
    assert f"or all {meta.N_THETA}, or {meta.N_BASE} for the base" in guide
    assert "not this robot's" in guide  # the recorded footprint is the built-in robot's
    # Its name (the description's), the statuses its C returns for a pose (the kit's
    # prm_config.h says which checks are compiled in), its Gamma (its configuration's file).
    robot_name = tomllib.loads(Path(cfg.description).read_text())["name"]
    assert f"dynamics of the `{robot_name}` manipulator" in guide
    assert "2RPU-2SPR manipulator" not in guide  # (its footprint may be quoted, named)
    header = (kit / "prm_config.h").read_text()
    assert re.search(r"#define PRM_HAS_ALPHA_MAX 0\b", header)
    assert re.search(r"#define PRM_WORKSPACE_BOX 1\b", header)
    statuses = guide.split("## Statuses")[1].split("\n## ")[0]
    assert "| `PRM_ERR_WORKSPACE` |" in statuses and "SINGULAR_ALPHA" not in statuses
    assert "| `PRM_ERR_STROKE` |" in statuses
    gamma = tomllib.loads(Path(cfg.source).read_text())["controller"]["Gamma"]
    per_body = ", ".join(f"{g:g}" for g in gamma)
    assert f"the configuration's\n   `[{per_body}]` per body" in guide
    assert "no projection or leakage" not in guide
    for name_ in ("main.c", "prm_params.h"):
        assert "2RPU-2SPR" not in (kit / name_).read_text(), name_
    assert f"Gamma (PRM_N_THETA = {model.n_theta} entries" in (kit / "prm_params.h").read_text()
    assert f"(here {model.n_x} and {model.n_q})" in (kit / "main.c").read_text()
    params = (kit / "prm_params.h").read_text()
    assert "#define PRM_FORCE_MAX {" + ", ".join(
        f"PRM_LIT({v!r})" for v in cfg.limits.force_limits) + "}" in params
    sources = sorted(str(p) for p in kit.glob("*.c"))
    exe = tmp_path / "main"
    # -O1 as the test models (example_robots.OPTIMIZATION: half the compile of -O2, the same
    # loop); the kit at -O2 is compiled by tests/test_export.py and tests/test_cxx.py.
    res = subprocess.run([GCC, *STRICT, "-O1", "-DPRM_MAIN_SECONDS=0.1", *sources, "-o",
                          str(exe), "-lm"], capture_output=True, text=True)
    assert res.returncode == 0 and not res.stderr.strip(), res.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout[-2000:]
    rows = {line.split()[0]: line.split()[1:] for line in out.stdout.splitlines()}
    assert rows["final"][:4] == ["step", "1000", "status", "0"]
    X = np.array(rows["X"], dtype=float)
    r = simulate(model, duration=0.1)
    assert r.ok and X.shape == (model.n_x,)
    np.testing.assert_allclose(X, r.stop_X, rtol=0, atol=1e-12)


def _measure():
    spec = importlib.util.spec_from_file_location("prm_firmware_measure_limits",
                                                  ROOT / "firmware" / "measure.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


# The 3-RPS only: the 6-UPS's image takes 40 s more of one core for the same code path
# (`make firmware CONFIG=examples/robots/6ups_config.toml` measures it; README table).
@pytest.mark.parametrize("name", ["3rps"])
def test_the_firmware_of_a_description_robot_runs_on_the_emulated_board(tmp_path, name):
    """firmware/Makefile's Cortex-M4F image of the robot's kit (what `python
    firmware/measure.py --config CONFIG` measures) builds warning-free in single precision,
    and its main.c ends 1 s of the scenario on QEMU where the host's float build does."""
    measure = _measure()
    missing = measure.missing_tools() + [t for t in ("gcc",) if shutil.which(t) is None]
    if missing:
        why = (f"not installed: {', '.join(missing)} (Debian: gcc-arm-none-eabi "
               "libnewlib-arm-none-eabi qemu-system-arm; .ci/run installs them)")
        if CI:
            pytest.fail(why)
        pytest.skip(why)
    from prm_sync import export

    cfg, model, _ = robot(name)
    kit = tmp_path / "kit"
    export.export(kit, Path(model.library.origin), cfg=cfg)
    assert measure.robot_name(kit) == model.library.meta.ROBOT
    built = measure.build(kit, "m4", tmp_path / "m4")
    assert built.returncode == 0, built.stdout + built.stderr
    assert "warning" not in built.stderr
    host = measure.build_host_float(kit, tmp_path / "host_float")
    assert host.returncode == 0 and host.stderr == "", host.stderr
    want = measure.parse_main(measure._run([str(tmp_path / "host_float")], timeout=120).stdout)
    run = measure.qemu(tmp_path / "m4" / "scenario.elf", "m4")
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr
    got = measure.parse_main(run.stdout)
    assert (got.step, got.status) == (round(1.0 / cfg.simulation.period), 0)
    for key in ("X", "Xdot", "theta_hat"):
        assert measure.relative(getattr(got, key), getattr(want, key)) < 1e-5, key
