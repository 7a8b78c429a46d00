"""Rotary actuators through the compiled runtime (issue 29): the 6-RSS generated and compiled,
its actuated coordinates in rad and efforts in N m from the metadata, the pose's margins and
the statuses PRM_ERR_NO_SOLUTION (a limb that cannot reach) and PRM_ERR_JOINT_LIMIT, strokes
that are angle ranges. Its closed loops are tests/test_robot_loops.py's (example "6rss")."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from example_robots import compiled, robot

from prm_sync import Model, ModelError, config, units
from prm_sync.codegen import description, generate, joints, pipeline
from prm_sync.config import ConfigError
from prm_sync.errors import Status

ROOT = Path(__file__).resolve().parents[1]
RSS = ROOT / "examples" / "robots" / "6rss.toml"


def test_the_units_table_is_the_joint_library() -> None:
    """prm_sync.units (the configuration's reader: no CasADi) agrees with LimbType.unit."""
    for name, t in joints.LIMB_TYPES.items():
        assert units.limb_unit(name) == t.unit, name
    assert units.effort("rad") == "N m" and units.effort("m") == "N"
    with pytest.raises(ValueError, match="unknown actuator unit"):
        units.effort("deg")


@pytest.fixture(scope="module")
def rss():
    t0 = time.perf_counter()
    built = robot("6rss")
    print(f"6-RSS generated and compiled (or reused) in {time.perf_counter() - t0:.1f} s")
    return built


def test_the_compiled_model_has_rad_and_n_m(rss) -> None:
    cfg, model, sym = rss
    assert model.actuator_units == ("rad",) * 6 and model.effort_units == ("N m",) * 6
    assert cfg.limits.actuator_units == ("rad",) * 6
    assert [m[:3] for m in model.margin_names] == [(str(i), "real", "length")
                                                  for i in range(1, 7)]
    assert model.lib.PRM_N_MARGINS == 6
    # the compiled strokes are the description's angle ranges, negative lower ends included
    assert model.library.meta.STROKES == ((-1.2, 1.2),) * 6


def _numpy_pose(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """p and R = Rz(yaw) Ry(pitch) Rx(roll) of the 6-RSS's coordinates [x, y, z, roll, pitch,
    yaw] (examples/robots/6rss.toml), written from the description."""
    x, y, z, a, b, c = X
    Rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    Ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    Rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    return np.array([x, y, z]), Rz @ Ry @ Rx


def _reaches(X: np.ndarray) -> list[bool]:
    """Whether each limb can reach its platform point: the crank's circle (centre b, radius
    arm, in the plane normal to u) has points at the rod's length from P, i.e.
    (rho - arm)^2 + h^2 <= length^2 <= (rho + arm)^2 + h^2 with h and rho P - b's axial and
    radial parts (independent of the joint library's closed form)."""
    desc = description.load(RSS)
    p, R = _numpy_pose(X)
    out = []
    for limb in desc.limbs:
        d = p + R @ np.array(limb.platform) - np.array(limb.base)
        u = np.array(limb.base_axis)
        h = d @ u
        rho = np.linalg.norm(d - h * u)
        out.append((rho - limb.arm) ** 2 + h * h <= limb.length ** 2
                   <= (rho + limb.arm) ** 2 + h * h)
    return out


def _wide(model: Model) -> Model:
    """The model with its workspace box opened (the description's box keeps every limb
    reachable, so the statuses of the margins need poses outside it)."""
    for i in range(model.n_x):
        model.c_model.limits.X_min[i] = -10.0
        model.c_model.limits.X_max[i] = 10.0
    return model


def test_the_margins_are_the_symbolic_ones_and_the_reach(rss) -> None:
    cfg, model, sym = rss
    built = generate.build(cfg)[1]
    f = built["margins"]
    rng = np.random.default_rng(29)
    signs = set()
    for _ in range(200):
        X = np.array([*rng.uniform(-0.15, 0.15, 2), rng.uniform(0.05, 0.45),
                      *rng.uniform(-0.5, 0.5, 3)])
        m = model.margins(X)
        np.testing.assert_allclose(m, np.ravel(f(X)), rtol=1e-12, atol=1e-15)
        assert [bool(v >= 0) for v in m] == _reaches(X), X
        signs |= {bool(v >= 0) for v in m}
    assert signs == {True, False}  # both kinds of pose were drawn


def test_a_pose_with_no_solution_names_the_limb(rss) -> None:
    cfg, model, sym = rss
    wide = _wide(Model(cfg, library=model.library))
    # limb 1 alone cannot reach: the platform pushed away from its base joint
    X = np.array([-0.19, 0.08, 0.26, 0.0, 0.0, 0.0])
    assert _reaches(X) == [False, True, True, True, True, True]
    zero = np.zeros(6)
    calls = {"inverse_kinematics": lambda: wide.inverse_kinematics(X),
             "jacobian": lambda: wide.jacobian(X),
             "mass_matrix": lambda: wide.mass_matrix(X),
             "actuator_forces": lambda: wide.actuator_forces(X, zero),
             "forward_dynamics": lambda: wide.forward_dynamics(X, zero, zero),
             "regressor": lambda: wide.regressor(X, zero, zero, zero)}
    for name, call in calls.items():
        with pytest.raises(ModelError, match="limb 1 cannot reach the pose") as err:
            call()
        assert err.value.status == Status.ERR_NO_SOLUTION, name
        assert "no real crank angle" in str(err.value) and "limb 2" not in str(err.value)
    assert "no real solution" in wide.status_text(Status.ERR_NO_SOLUTION)
    # the same pose through the C directly: the status, not NaN nor NONFINITE_OUTPUT
    ffi = wide.ffi
    q, s = np.zeros(6), np.zeros(18)
    assert wide.lib.prm_inverse_kinematics(
        wide.c_model, ffi.from_buffer("double[]", X), ffi.from_buffer("double[]", q),
        ffi.from_buffer("double[]", s)) == wide.lib.PRM_ERR_NO_SOLUTION
    # inside the box the description's workspace check comes first (the order of prm.h)
    with pytest.raises(ModelError) as err:
        model.mass_matrix(X)
    assert err.value.status == Status.ERR_WORKSPACE


def test_the_controller_stops_where_a_limb_cannot_reach(rss) -> None:
    from prm_sync import Controller
    from prm_sync.errors import RunStopped
    cfg, model, sym = rss
    wide = _wide(Model(cfg, library=model.library))
    ctrl = Controller(wide)
    X = np.array([-0.19, 0.08, 0.26, 0.0, 0.0, 0.0])
    home, zero = np.array([0.0, 0.0, 0.26, 0.0, 0.0, 0.0]), np.zeros(6)
    with pytest.raises(RunStopped) as err:
        ctrl.step(X, zero, home, zero, zero)
    assert err.value.status == Status.ERR_NO_SOLUTION
    assert "limb 1" in str(err.value)


def test_kernels_equal_the_symbolic_model(rss) -> None:
    cfg, model, sym = rss
    desc = description.for_config(cfg)
    for x in pipeline.workspace_states(desc, 6, 5):
        q, s = model.inverse_kinematics(x)
        np.testing.assert_allclose(q, np.ravel(sym["inverse_kinematics"](x)[0]), rtol=1e-12,
                                   atol=1e-13)
        np.testing.assert_allclose(model.jacobian(x), np.array(sym["jacobian"](x)),
                                   rtol=1e-11, atol=1e-11)


def test_strokes_are_angle_ranges_for_rad_only(tmp_path: Path) -> None:
    """A crank's stroke may be negative; a prismatic limb's may not (the messages name the
    limb and the unit); the C's check of the limits agrees."""
    text = RSS.read_text().replace("stroke = [-1.2, 1.2]", "stroke = [-4.0, 1.2]")
    (tmp_path / "bad.toml").write_text(text)
    (tmp_path / "c.toml").write_text('description = "bad.toml"\n')
    with pytest.raises(ConfigError, match=r"limb '1': stroke = \[-4.0, 1.2\] \(a crank angle "
                                          r"range, rad\): element 0 \(-4(\.0)?\) must be at least"):
        config.load(tmp_path / "c.toml")
    ups = (ROOT / "examples" / "robots" / "6ups.toml").read_text()
    assert "stroke = " in ups
    import re
    ups = re.sub(r"stroke = \[[^\]]*\]", "stroke = [-0.1, 0.9]", ups, count=1)
    (tmp_path / "ups.toml").write_text(ups)
    (tmp_path / "u.toml").write_text('description = "ups.toml"\n')
    with pytest.raises(ConfigError, match=r"stroke = \[-0.1, 0.9\] \(a limb length range, m\): "
                                          "element 0 .* must be positive"):
        config.load(tmp_path / "u.toml")


def test_the_c_refuses_a_negative_length_stroke_only(rss) -> None:
    cfg, model, sym = rss
    assert model.lib.prm_check_model(model.c_model) == 0  # the 6-RSS's [-1.2, 1.2] rad
    prismatic = Model()
    c = prismatic.ffi.new("prm_model *", prismatic.c_model[0])
    c.limits.stroke_min[0] = -0.1
    assert prismatic.lib.prm_check_model(c) == prismatic.lib.PRM_ERR_DOMAIN


def test_messages_label_rad_and_n_m(rss) -> None:
    cfg, model, sym = rss
    lim = cfg.limits
    assert lim.stroke_problem([1.5, 0, 0, 0, 0, 0]) == (
        "crank angles outside the stroke [-1.2, 1.2] rad: q_1 = 1.5 rad")
    assert lim.force_problem([60.0, 0, 0, 0, 0, 0]) == (
        "tau_1 = 60 N m beyond force_max = 50 N m")


def test_margins_list_every_real_condition_before_any_limit(tmp_path: Path) -> None:
    """The table the C checks in order: a limb without a solution is NO_SOLUTION before a
    limit's expression (meaningless there) is read."""
    text = RSS.read_text().replace("branch = -1\n", "branch = -1\nplatform_cone = 0.6\n")
    (tmp_path / "cone.toml").write_text(text)
    model = pipeline.build(description.load(tmp_path / "cone.toml"), only=())
    table = [(i, kind, fld) for i, kind, fld, _, _ in generate.margin_table(model)]
    assert table == [(i, "real", "length") for i in range(6)] + [
        (i, "limit", "platform_cone") for i in range(6)]


def _cone_robot(tmp_path: Path, cone: float) -> tuple[config.RobotConfig, Model, dict]:
    """The 3-RPS (whose kernels compile in seconds) with a cone limit on its platform ball
    joints, generated and compiled."""
    robots = ROOT / "examples" / "robots"
    text = (robots / "3rps.toml").read_text().replace(
        'type = "RPS"\n', f'type = "RPS"\nplatform_cone = {cone!r}\n')
    (tmp_path / "3rps_cone.toml").write_text(text)
    (tmp_path / "3rps_cone_config.toml").write_text(
        (robots / "3rps_config.toml").read_text().replace('"3rps.toml"', '"3rps_cone.toml"'))
    cfg = config.load(tmp_path / "3rps_cone_config.toml")
    built = generate.build(cfg)
    return cfg, Model(cfg, library=compiled(cfg, "3rps_cone", built)), built[1].functions


def test_a_joint_limit_gives_its_status(tmp_path: Path) -> None:
    """A passive-joint limit from the description (the 3-RPS with platform_cone = 0.1 rad:
    each limb within 0.1 rad of its home direction in the platform) gives PRM_ERR_JOINT_LIMIT
    where exactly one limb leaves it, naming the limb and the field, from every pose-taking
    function and the controller; its margin is the cone's, computed here from the kernel's
    limb directions and the pose's rotation."""
    from prm_sync import Controller
    from prm_sync.errors import RunStopped
    cone = 0.1
    cfg, model, fns = _cone_robot(tmp_path, cone)
    assert [m[:3] for m in model.margin_names] == [(str(i), "limit", "platform_cone")
                                                  for i in (1, 2, 3)]
    home = np.array([0.6, 0.0, 0.0])
    _, s0 = model.inverse_kinematics(home)
    R0 = np.array(fns["pose"](home)[1])

    def angles(X):  # each limb's angle from its home direction, in the platform's frame
        _, s = (np.asarray(v) for v in fns["inverse_kinematics"](X))
        R = np.array(fns["pose"](X)[1])
        return np.arccos(np.clip(np.einsum("ij,ij->i", s, (R @ R0.T @ s0.T).T), -1, 1))
    found = None
    for a in np.linspace(-0.25, 0.25, 51):
        for b in np.linspace(-0.25, 0.25, 51):
            X = np.array([0.6, a, b])
            inside = angles(X) <= cone
            if list(inside) == [True, True, False]:
                found = X
                break
        if found is not None:
            break
    assert found is not None
    X = found
    ang = angles(X)
    np.testing.assert_allclose(model.margins(X), np.cos(ang) - math.cos(cone), rtol=0,
                               atol=1e-12)
    zero = np.zeros(3)
    for call in (lambda: model.inverse_kinematics(X), lambda: model.mass_matrix(X),
                 lambda: model.actuator_forces(X, zero), lambda: model.jacobian(X)):
        with pytest.raises(ModelError, match=r"limb 3 has a passive joint beyond its limit "
                                             r"\(field 'platform_cone'") as err:
            call()
        assert err.value.status == Status.ERR_JOINT_LIMIT
        assert "limb 1" not in str(err.value)
    assert "beyond its limit" in model.status_text(Status.ERR_JOINT_LIMIT)
    with pytest.raises(RunStopped, match="limb 3") as err:
        Controller(model).step(X, zero, home, zero, zero)
    assert err.value.status == Status.ERR_JOINT_LIMIT


def test_figures_report_results_and_kit_show_rad_and_n_m(rss, tmp_path: Path) -> None:
    """What the figures, the report, a saved result and the kit write, read back."""
    from prm_sync import SimulationResult, export, figures, simulate
    from prm_sync.report import quantities
    cfg, model, sym = rss
    r = simulate(model, duration=0.05)
    assert r.ok and r.actuator_units == ("rad",) * 6 and r.effort_units == ("N m",) * 6
    r.save(tmp_path / "run.npz")
    back = SimulationResult.load(tmp_path / "run.npz")
    assert back.actuator_units == ("rad",) * 6
    q = {name: units_ for name, _, _, _, units_ in quantities(back)}
    assert q["joint_error"] == ("mrad",) * 6 and q["force_error"] == ("N m",) * 6
    assert q["e"] == ("mm", "mm", "mm", "mrad", "mrad", "mrad")
    labels = [ax.get_ylabel() for ax in figures.joint_errors(back).axes]
    assert labels and all(lab.endswith("(mrad)") for lab in labels if lab)
    labels = [ax.get_ylabel() for ax in figures.force_errors(back).axes]
    assert labels and all(lab.endswith("(N m)") for lab in labels if lab)
    kit = tmp_path / "kit"
    export.export(kit, model.library.origin, cfg=cfg)
    text = (kit / "EMBEDDING.md").read_text()
    assert "in the limbs' order (1, 2, 3, 4, 5, 6; rad)" in text
    assert "actuator torques `tau_a` along them (N m)" in text
    assert "`PRM_ERR_NO_SOLUTION`" in text and "a crank angle `q[i]` (rad)" in text
    assert "actuator torques (N m) held over the period" in (kit / "main.c").read_text()
    assert "each actuator's force limit (N m)" in (kit / "prm_params.h").read_text()
    assert "#define PRM_Q_IS_LENGTH_INIT {0, 0, 0, 0, 0, 0}" in (
        kit / "prm_config.h").read_text()


def test_friction_parameters_of_a_crank_are_in_n_m() -> None:
    """parameter_units: a rotary actuator's viscous and Coulomb friction in N m s/rad and
    N m, its rotor inertia in kg m^2 also for a direct drive; a prismatic one's as before."""
    from types import SimpleNamespace

    from prm_sync.identification import parameter_units
    kinds = ("mass", "inertia", "inertia", "inertia") + (
        "actuator_inertia", "viscous", "coulomb", "offset") * 2
    meta = SimpleNamespace(THETA_NAMES=tuple(f"p{i}" for i in range(len(kinds))),
                           THETA_KINDS=kinds, TRANSMISSIONS=(("direct", 1.0), ("direct", 1.0)))
    fake = SimpleNamespace(library=SimpleNamespace(meta=meta), actuator_units=("rad", "m"),
                           base_map=SimpleNamespace(independent=tuple(range(len(kinds)))))
    std, _ = parameter_units(fake)
    assert std[4:8] == ("kg m^2", "N m s/rad", "N m", "N m")
    assert std[8:] == ("kg", "N s/m", "N", "N")
