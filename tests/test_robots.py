"""Robots from descriptions (examples/robots/): the generic pipeline against today's model, the
SymPy Lagrange reference and Pinocchio's constrained dynamics; property checks; refused
descriptions (docs/robots.md)."""

import copy
import dataclasses
import tomllib
from pathlib import Path

import casadi as ca
import lagrange_reference
import numpy as np
import pytest

from prm_sync import config
from prm_sync.codegen import base_parameters, description, pipeline, verify
from prm_sync.codegen.description import DescriptionError
from prm_sync.codegen.emit_c import emit_kernel

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "examples" / "robots"
NAMES = ("2rpu_2spr", "3rps", "6ups")
#: Issue 16's goals for the 2RPU-2SPR's kernels, in emitted operations (the hand-written
#: model's: regressor 3166, plant_acceleration 3240).
OP_GOALS = {"regressor": 2400, "plant_acceleration": 2400}
#: The description-built kernels against the hand-written model (tests/reference, Jacobian
#: form, world-frame inertias) and the SymPy/Lagrange reference: a different formulation of the
#: same equations (codegen/dynamics.py), so equal to rounding. Achieved (50 states, random
#: theta, 2026-12-15): 1.1e-15 against the hand-written model (Jdot0 Xdot; Y 5.3e-16, plant
#: 8.1e-16), 3.1e-15 against SymPy/Lagrange (C Xdot; M 4.2e-16).
TOL_SAME_MODEL = 1e-13


@pytest.fixture(scope="module")
def robots():
    """name -> (description, model, Pinocchio reference), each built once."""
    out = {}
    for name in NAMES:
        desc = description.load(ROBOTS / f"{name}.toml")
        model = pipeline.build(desc)
        out[name] = (desc, model, verify.PinocchioReference(model))
    return out


def rel_err(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b)))


# --- the 2RPU-2SPR: the same model as today ------------------------------------------------

def test_the_2rpu_2spr_description_is_robot_toml(robots):
    desc = robots["2rpu_2spr"][0]
    from_cfg = description.from_config(config.load())
    assert dataclasses.replace(from_cfg, source="") == dataclasses.replace(desc, source="")


def test_the_2rpu_2spr_from_its_description_is_todays_model(robots, sym, theta):
    """Every dynamics kernel of the body-frame form equals the hand-written model's, and the
    fused products equal Y theta and Y^T S of its regressor (numpy products)."""
    model = robots["2rpu_2spr"][1]
    rng = np.random.default_rng(13)
    worst = {}
    for x in pipeline.workspace_states(model.description, 50, 13):
        v, vr, ar, f = (rng.normal(size=3) for _ in range(4))
        th = theta * rng.uniform(0.5, 1.5, theta.size)
        w, tau_a = rng.normal(size=6), rng.normal(size=4)
        for name, args in (("mass_matrix", (x, th)), ("coriolis", (x, v, th)),
                           ("gravity", (x, th, w)), ("regressor", (x, v, vr, ar)),
                           ("bias", (x, v, th, w)), ("forward_dynamics", (x, v, f, th, w)),
                           ("plant_acceleration", (x, v, tau_a, f, th)),
                           ("energy", (x, v, th)), ("jacobian", (x,)),
                           ("jacobian_dot_times_xdot", (x, v)),
                           ("actuator_forces", (x, f))):
            got, want = model[name](*args), sym[name](*args)
            if not isinstance(got, tuple):
                got, want = (got,), (want,)
            worst[name] = max([worst.get(name, 0.0)] + [rel_err(a, b)
                                                        for a, b in zip(got, want)])
        Y = np.array(sym["regressor"](x, v, vr, ar))
        S = rng.normal(size=3)
        y_theta, yt_s = (np.array(o).ravel()
                         for o in model["regressor_products"](x, v, vr, ar, th, S))
        worst["Y theta"] = max(worst.get("Y theta", 0.0), rel_err(y_theta, Y @ th))
        worst["Y^T S"] = max(worst.get("Y^T S", 0.0), rel_err(yt_s, Y.T @ S))
        C_xdot = np.array(model["coriolis"](x, v, th)) @ v
        worst["C Xdot"] = max(worst.get("C Xdot", 0.0),
                              rel_err(C_xdot, np.array(sym["coriolis"](x, v, th)) @ v))
    print("max relative error, description-built vs hand-written:", worst)
    assert max(worst.values()) <= TOL_SAME_MODEL, worst


def test_the_2rpu_2spr_kernels_meet_the_op_count_goals(robots, sym):
    """Fewer operations by structure (issue 16): the emitted kernels against its goals, and
    the fused products cheaper than the regressor and a matrix product in C."""
    model = robots["2rpu_2spr"][1]
    ops = {name: emit_kernel(model[name]).op_total
           for name in ("regressor", "plant_acceleration", "regressor_products")}
    print(ops)
    for name, goal in OP_GOALS.items():
        assert ops[name] <= goal, (name, ops[name], goal)
    n_x, n_theta = model.X.shape[0], model.theta.shape[0]
    # Y theta and Y^T S from Y, as the controller's loops do them: n_x n_theta multiplications
    # and n_x (n_theta - 1) + n_theta (n_x - 1) additions.
    products = 2 * n_x * n_theta + n_x * (n_theta - 1) + n_theta * (n_x - 1)
    assert ops["regressor_products"] < ops["regressor"] + products


def test_the_2rpu_2spr_from_its_description_equals_lagrange(robots, cfg, theta):
    model = robots["2rpu_2spr"][1]
    ref = lagrange_reference.build(cfg)
    rng = np.random.default_rng(8)
    worst = {"M": 0.0, "C Xdot": 0.0, "N": 0.0, "T": 0.0, "V": 0.0}
    for x in pipeline.workspace_states(model.description, 50, 8):
        v = rng.normal(size=3)
        th = theta * rng.uniform(0.5, 1.5, theta.size)
        M = np.array(model["mass_matrix"](x, th))
        worst["M"] = max(worst["M"], rel_err(M, ref.mass_matrix(x, th)))
        c = np.array(model["coriolis"](x, v, th)) @ v
        worst["C Xdot"] = max(worst["C Xdot"], rel_err(c, ref.coriolis_times_xdot(x, v, th)))
        N = np.array(model["gravity"](x, th, np.zeros(6))).ravel()
        worst["N"] = max(worst["N"], rel_err(N, ref.gravity(x, th)))
        T, V = (float(o) for o in model["energy"](x, v, th))
        worst["T"] = max(worst["T"], abs(T - ref.kinetic_energy(x, v, th))
                         / abs(ref.kinetic_energy(x, v, th)))
        worst["V"] = max(worst["V"], abs(V - ref.potential_energy(x, th))
                         / abs(ref.potential_energy(x, th)))
    print("max relative error, description-built vs SymPy/Lagrange:", worst)
    assert max(worst.values()) <= TOL_SAME_MODEL, worst


# --- every robot: Pinocchio --------------------------------------------------------------------

@pytest.mark.parametrize("name", NAMES)
def test_forward_dynamics_equal_pinocchios_constrained_dynamics(robots, name):
    _, model, ref = robots[name]
    worst = verify.compare_with_pinocchio(model, ref, n_states=25, seed=1)
    print(name, worst)
    # The mapped tree state satisfies Pinocchio's loop closures (positions and velocities).
    assert worst["position residual"] <= 1e-12 and worst["velocity residual"] <= 1e-12, worst
    assert worst["qddot"] <= 1e-10 and worst["Xddot"] <= 1e-10, worst


@pytest.mark.parametrize("name", ("3rps", "6ups"))
def test_pinocchio_constraint_dynamics_agree(robots, name):
    """The trees with only spherical platform joints also go through
    pinocchio.constraintDynamics itself (proximal), not only the null-space solve."""
    _, model, ref = robots[name]
    worst = verify.compare_with_pinocchio(model, ref, n_states=5, seed=2,
                                          use_pin_dynamics=True)
    assert worst["qddot"] <= 1e-10 and worst["Xddot"] <= 1e-10, worst


def test_the_pinocchio_comparison_sees_a_wrong_body(robots):
    """Not vacuous: 5 % more mass on one upper body of the Pinocchio tree is seen."""
    _, model, _ = robots["3rps"]
    ref = verify.PinocchioReference(model)
    j = ref.model.getJointId("P_2")
    inertia = ref.model.inertias[j]
    ref.model.inertias[j] = type(inertia)(1.05 * inertia.mass, inertia.lever, inertia.inertia)
    ref.data = ref.model.createData()
    worst = verify.compare_with_pinocchio(model, ref, n_states=3, seed=1)
    assert worst["qddot"] > 1e-4, worst


# --- every robot: properties ----------------------------------------------------------------

@pytest.mark.parametrize("name", NAMES)
def test_model_properties(robots, name):
    _, model, _ = robots[name]
    err = verify.property_errors(model, n_states=20)
    print(name, err)
    assert err["M asymmetry"] <= 1e-14
    assert err["M min eig / max eig"] > 1e-4  # positive definite, and not nearly singular
    assert err["Mdot - 2C skew"] <= 1e-12
    assert err["Y theta"] <= 1e-12


@pytest.mark.parametrize("name", NAMES)
def test_energy_of_the_unforced_plant_is_conserved(robots, name):
    _, model, _ = robots[name]
    drift, travelled = verify.energy_drift(model, duration=0.2, dt=1e-3)
    print(name, drift, travelled)
    assert travelled > 0.05  # it really moved (it falls)
    assert drift <= 1e-9


@pytest.mark.parametrize("name", NAMES)
def test_base_parameters(robots, name):
    desc, model, _ = robots[name]
    bp = pipeline.base(model)
    X, V, Vr, Ar = verify.random_states(desc, 10, 5)
    th = desc.theta() * np.random.default_rng(5).uniform(0.5, 1.5, desc.theta().size)
    beta = np.array(model["base_parameters"](th)).ravel()
    for x, v, vr, ar in zip(X, V, Vr, Ar):
        Y = np.array(model["regressor"](x, v, vr, ar))
        Yb = np.array(model["base_regressor"](x, v, vr, ar))
        assert rel_err(Yb @ beta, Y @ th) <= 1e-10
        S = np.random.default_rng(6).normal(size=desc.n_x)
        yb_beta, ybt_s = (np.array(o).ravel()
                          for o in model["base_regressor_products"](x, v, vr, ar, beta, S))
        assert rel_err(yb_beta, Y @ th) <= 1e-10 and rel_err(ybt_s, Yb.T @ S) <= 1e-13
    stacked = base_parameters.stacked_regressor(model["regressor"], 40, 9,
                                                pipeline.sampler(desc))
    assert np.linalg.matrix_rank(stacked) == bp.n_base
    assert len(bp.names()) == bp.n_base and all(bp.names())
    if name == "2rpu_2spr":  # the 18 of docs/model.md section 3
        assert bp.independent == (0, 1, 2, 3, 4, 7, 8, 10, 12, 13, 16, 20, 22, 23, 24, 28,
                                  29, 32)


@pytest.mark.parametrize("name", NAMES)
def test_kinematics_by_finite_differences(robots, name):
    desc, model, _ = robots[name]
    ik, J0f, Jd = model["inverse_kinematics"], model["jacobian"], model[
        "jacobian_dot_times_xdot"]
    X, V, A, _ = verify.random_states(desc, 10, 6)
    for x, v, acc in zip(X, 0.3 * V, A):
        q = lambda t, x=x, v=v, acc=acc: np.array(ik(x + v * t + 0.5 * acc * t * t)[0]).ravel()  # noqa: E731
        h = 1e-5
        J0 = np.array(J0f(x))
        np.testing.assert_allclose(J0 @ v, (q(h) - q(-h)) / (2 * h), rtol=1e-7, atol=1e-8)
        h = 1e-4
        qdd = J0 @ acc + np.array(Jd(x, v)).ravel()
        np.testing.assert_allclose(qdd, (q(h) - 2 * q(0) + q(-h)) / h**2, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("name", NAMES)
def test_actuator_forces_are_the_minimum_norm_solution(robots, name):
    desc, model, _ = robots[name]
    rng = np.random.default_rng(4)
    for x in pipeline.workspace_states(desc, 10, 4):
        F = 50 * rng.normal(size=desc.n_x)
        tau, cond = (np.array(o).ravel() for o in model["actuator_forces"](x, F))
        J0 = np.array(model["jacobian"](x))
        np.testing.assert_allclose(J0.T @ tau, F, rtol=1e-11, atol=1e-9)
        np.testing.assert_allclose(tau, np.linalg.lstsq(J0.T, F, rcond=None)[0], rtol=1e-9,
                                   atol=1e-9)
        assert cond[0] >= np.linalg.cond(J0.T @ J0) * (1 - 1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_forward_kinematics_recovers_the_pose(robots, name):
    desc, model, _ = robots[name]
    rng = np.random.default_rng(3)
    span = np.array([c.upper - c.lower for c in desc.coordinates])
    for x in pipeline.workspace_states(desc, 5, 3):
        q = np.array(model["inverse_kinematics"](x)[0]).ravel()
        start = x + 0.05 * span * rng.choice([-1.0, 1.0], desc.n_x)
        np.testing.assert_allclose(np.array(model["forward_kinematics"](q, start)).ravel(), x,
                                   atol=1e-10)


def test_3rps_parasitic_motion_in_closed_form(robots):
    """docs/robots.md: with gamma, x, y of the closed form, every spherical joint stays in the
    plane of its limb, and R is a zero-torsion rotation (its axis is horizontal)."""
    desc = robots["3rps"][0]
    r_a = 0.15
    for z, a, b in pipeline.workspace_states(desc, 30, 11):
        g = np.arctan2(-np.sin(a) * np.sin(b), np.cos(a) + np.cos(b))
        p = np.array([r_a / 2 * (np.sin(a) * np.sin(b) * np.sin(g)
                                 + (np.cos(b) - np.cos(a)) * np.cos(g)),
                      r_a * np.sin(g) * np.cos(b), z])
        ca_, sa, cb, sb, cg, sg = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g), np.sin(g)
        R = (np.array([[1, 0, 0], [0, ca_, -sa], [0, sa, ca_]])
             @ np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
             @ np.array([[cg, -sg, 0], [sg, cg, 0], [0, 0, 1]]))
        for phi in np.deg2rad([0.0, 120.0, 240.0]):
            a_i = r_a * np.array([np.cos(phi), np.sin(phi), 0.0])
            t_i = np.array([-np.sin(phi), np.cos(phi), 0.0])
            assert abs((p + R @ a_i) @ t_i) <= 1e-15
        assert abs(R[1, 0] - R[0, 1]) <= 1e-15  # axis z component of the rotation vector
        pm, Rm = (np.array(o) for o in robots["3rps"][1]["pose"]([z, a, b]))
        np.testing.assert_allclose(pm.ravel(), p, atol=1e-15)
        np.testing.assert_allclose(Rm, R, atol=1e-15)


# --- refused descriptions --------------------------------------------------------------------

def raw(name):
    return tomllib.loads((ROBOTS / f"{name}.toml").read_text())


def refused(data, source="bad.toml"):
    with pytest.raises(DescriptionError) as info:
        pipeline.build(description.from_dict(data, source))
    return info.value


def test_a_limb_whose_joints_cannot_close_the_loop_is_refused():
    data = raw("3rps")
    data["limbs"][1]["base_axis"] = {"angle_deg": 120.0}  # radial, not tangent: no closure
    err = refused(data)
    assert (err.limb, err.field) == ("2", "base_axis")
    assert "cannot close the loop" in err.reason and "s.u = 0" in err.reason
    assert str(err).startswith("bad.toml: limb '2': field 'base_axis'")


def test_a_platform_joint_that_cannot_close_the_loop_is_refused():
    data = raw("2rpu_2spr")
    data["limbs"][2]["platform_axis"] = [1.0, 0.0, 0.0]  # SPR revolute along the limb
    err = refused(data)
    assert (err.limb, err.field) == ("3", "platform_axis")
    assert "cannot close the loop" in err.reason


def test_an_unknown_joint_type_is_refused():
    data = raw("6ups")
    data["limbs"][4]["type"] = "UPX"
    err = refused(data)
    assert (err.limb, err.field) == ("5", "type")
    assert err.reason.startswith("unknown joint type; did you mean 'UPU'?")
    assert "known: RPU, SPR, UPS, RPS, UPU, SPS, PRS, PUS" in err.reason
    assert "'UPX'" in str(err)


def test_a_missing_inertia_is_refused():
    data = raw("2rpu_2spr")
    data["limbs"][3]["upper"] = {"mass": 1.1, "com": 0.22}
    err = refused(data)
    assert (err.limb, err.field, err.reason) == ("4", "upper.inertia", "missing")
    data = raw("3rps")
    del data["platform"]["inertia"]
    err = refused(data)
    assert (err.limb, err.field, err.reason) == (None, "platform.inertia", "missing")


def test_a_pose_expression_with_an_unknown_symbol_is_refused():
    data = raw("2rpu_2spr")
    data["pose"]["position"][1] = "-z*tan(alfa)"
    err = refused(data)
    assert err.field == "pose.position[1]" and err.limb is None
    assert "unknown symbol 'alfa'" in err.reason and "alpha" in err.reason
    data = raw("3rps")
    data["pose"]["define"]["gamma"] = "atan2(-sin(alpha)*sin(beta), __import__('os'))"
    err = refused(data)
    assert err.field == "pose.define.gamma" and "unknown function '__import__'" in err.reason
    data["pose"]["define"]["gamma"] = "alpha.real"
    assert "Attribute is not allowed" in refused(data).reason
    data["pose"]["define"]["gamma"] = "exp(alpha)"
    assert "unknown function 'exp'" in refused(data).reason


def test_other_refusals_name_the_limb_field_and_reason():
    data = raw("6ups")  # SPS needs bodies symmetric about the limb
    for limb in data["limbs"]:
        limb["type"] = "SPS"
        del limb["base_axis"]
    data["limbs"][2]["lower"] = {"mass": 1.2, "inertia": [0.02, 0.021, 0.001], "com": 0.2}
    err = refused(data)
    assert (err.limb, err.field) == ("3", "lower.inertia") and "Ixx = Iyy" in err.reason
    data = raw("3rps")  # RPS limbs without the plane constraint: UPS leaves 6 DOF for 3 X
    data["limb_defaults"]["type"] = "UPS"
    err = refused(data)
    assert err.field == "pose" and "6 degrees of freedom" in err.reason
    data = raw("3rps")
    data["limbs"][0]["stroke"] = [0.7, 1.0]
    err = refused(data)
    assert (err.limb, err.field) == ("1", "stroke") and "outside the stroke" in err.reason
    data = raw("3rps")
    data["limbs"][0]["base_axes"] = [1.0, 0.0, 0.0]
    err = refused(data)
    assert (err.limb, err.field) == ("1", "base_axes") and "did you mean 'base_axis'" in err.reason
    data = raw("3rps")
    data["limbs"][2]["platform_axis"] = [1.0, 0.0, 0.0]
    err = refused(data)
    assert (err.limb, err.field) == ("3", "platform_axis") and "not used by a RPS" in err.reason
    data = raw("3rps")
    del data["limbs"][0]["base_axis"]
    err = refused(data)
    assert (err.limb, err.field) == ("1", "base_axis") and err.reason.startswith("missing")


def test_an_sps_robot_is_modelled_with_zero_spin(robots):
    """SPS (the stated convention): a Gough-Stewart with spherical base joints and bodies
    symmetric about the limb gives the same forward dynamics as Pinocchio, whose limbs keep
    their spin degree of freedom (with zero spin rate)."""
    data = copy.deepcopy(raw("6ups"))
    for limb in data["limbs"]:
        limb["type"] = "SPS"
        del limb["base_axis"]
    data["limb_defaults"]["lower"]["inertia"] = [0.02, 0.02, 0.001]
    data["limb_defaults"]["upper"]["inertia"] = [0.012, 0.012, 0.0005]
    model = pipeline.build(description.from_dict(data, "sps.toml"), only=FEW)
    worst = verify.compare_with_pinocchio(model, verify.PinocchioReference(model), n_states=5)
    assert worst["qddot"] <= 1e-10 and worst["Xddot"] <= 1e-10, worst


def test_a_configuration_can_point_to_a_description(tmp_path):
    """A configuration naming a description has its sizes from it (n coordinates, the
    parameters of its bodies, its stroke) and must not give what the description gives."""
    scenario = (ROBOTS / "3rps_config.toml").read_text()
    path = tmp_path / "robot.toml"
    path.write_text(scenario.replace('description = "3rps.toml"',
                                     f'description = "{ROBOTS / "3rps.toml"}"'))
    cfg = config.load(path)
    desc = description.for_config(cfg)
    assert desc.name == "3-RPS" and cfg.facts is not None
    assert cfg.task_coordinates == desc.coordinate_names and cfg.n_theta == desc.theta().size
    assert cfg.limits.stroke == desc.limbs[0].stroke and cfg.limits.alpha_max is None
    assert cfg.limits.cond_max == desc.cond_max
    assert cfg.geometry_hash() == config.for_description(ROBOTS / "3rps.toml"
                                                              ).geometry_hash()
    assert description.for_config(config.load()) == description.from_config(
        config.load())
    with pytest.raises(config.ConfigError, match="Model\\(config\\).theta"):
        cfg.theta()
    text = path.read_text()
    for extra, key in (("[geometry]\nr_a = 0.2\n", "geometry"),
                       ("[bodies.platform]\nmass = 1.0\n", "bodies")):
        path.write_text(text + extra)
        with pytest.raises(config.ConfigError, match=rf"\[{key}\] is given by the desc"):
            config.load(path)
    for key in ("alpha_max", "cond_max", "stroke"):
        path.write_text(text.replace("force_max = ", f"{key} = 1.0\nforce_max = "))
        with pytest.raises(config.ConfigError, match=rf"\[limits.{key}\] is given by"):
            config.load(path)
    path.write_text(text.replace("P = [0.3, 0.3, 0.3]", "P = [0.3, 0.3]"))
    with pytest.raises(config.ConfigError, match=r"controller.P"):
        config.load(path)
    path.write_text(text.replace(str(ROBOTS / "3rps.toml"), "missing.toml"))
    with pytest.raises(config.ConfigError, match=r"\[description\].*no such file"):
        config.load(path)


def test_expressions_are_parsed_not_evaluated():
    from prm_sync.codegen import expressions

    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [expressions.parse("sqrt(x**2 + 1) - 2*pi/atan2(1, x) + -x", {
        "x": x})])
    v = 0.3
    assert float(f(v)) == pytest.approx(np.sqrt(v**2 + 1) - 2 * np.pi / np.arctan2(1, v) - v)
    for bad in ("x if x else 1", "[x]", "x < 1", "lambda: 1", "f(x)", "sin(x, x)", "", "1e999"):
        with pytest.raises(expressions.ExpressionError):
            expressions.parse(bad, {"x": x})


# --- the rest of the joint library: slider (PRS, PUS) and UPU limbs against Pinocchio ------

FEW = ("forward_dynamics", "jacobian", "inverse_kinematics")


def _sliders_3prs():
    """A 3-PRS: vertical base sliders, revolute axes tangent to the base circle, links of
    0.55 m. Its links move in the same vertical planes as the 3-RPS's limbs, so the 3-RPS pose
    (the same closed-form parasitic motion) is its pose too."""
    data = raw("3rps")
    data["name"] = "3-PRS"
    data["limb_defaults"] = {
        "type": "PRS", "slider_axis": [0.0, 0.0, 1.0], "length": 0.55, "stroke": [-0.3, 0.5],
        "slider": {"mass": 1.5, "inertia": [0.002, 0.002, 0.003], "com": 0.02},
        "link": {"mass": 0.7, "inertia": [0.018, 0.018, 0.0003], "com": 0.25}}
    return data


def _tsai_3upu():
    """Tsai's translational 3-UPU: the platform-side axis of each platform universal joint is
    parallel to the first axis of its base universal joint (both tangent to the circles)."""
    data = raw("3rps")
    data["name"] = "3-UPU"
    data["coordinates"] = [{"name": "x", "unit": "m", "range": [-0.05, 0.05], "home": 0.0},
                           {"name": "y", "unit": "m", "range": [-0.05, 0.05], "home": 0.0},
                           {"name": "z", "unit": "m", "range": [0.5, 0.7], "home": 0.6}]
    data["pose"] = {"position": ["x", "y", "z"],
                    "matrix": [["1", "0", "0"], ["0", "1", "0"], ["0", "0", "1"]]}
    data["limb_defaults"]["type"] = "UPU"
    for limb in data["limbs"]:
        limb["platform_axis"] = dict(limb["base_axis"])
    return data


def _hexaglide_6pus():
    """A 6-PUS: six vertical sliders on the 6-UPS base circle, links of 0.6 m."""
    data = raw("6ups")
    data["name"] = "6-PUS"
    data["limb_defaults"] = {
        "type": "PUS", "slider_axis": [0.0, 0.0, 1.0], "length": 0.6, "stroke": [-0.5, 0.6],
        "slider": {"mass": 1.5, "inertia": [0.002, 0.002, 0.003], "com": 0.0},
        "link": {"mass": 0.7, "inertia": [0.02, 0.02, 0.0004], "com": 0.3}}
    return data


@pytest.mark.parametrize("make", (_sliders_3prs, _tsai_3upu, _hexaglide_6pus))
def test_the_rest_of_the_joint_library_matches_pinocchio(make):
    model = pipeline.build(description.from_dict(make(), make.__name__), only=FEW)
    worst = verify.compare_with_pinocchio(model, verify.PinocchioReference(model), n_states=5)
    print(model.description.name, worst)
    assert worst["position residual"] <= 1e-12 and worst["velocity residual"] <= 1e-12, worst
    assert worst["qddot"] <= 1e-10 and worst["Xddot"] <= 1e-10, worst


def test_generate_from_a_description_or_a_configuration_naming_it(tmp_path, capsys):
    """`prm-sync generate --description FILE` and `--config` of a configuration naming FILE
    write the same model (the geometry hash is the description file's digest), with the
    description's sizes; giving both, or a configuration that repeats the mechanism, is a
    clear error (exit 2)."""
    from prm_sync import cli

    a, b = tmp_path / "a", tmp_path / "b"
    assert cli.main(["generate", "--description", str(ROBOTS / "3rps.toml"), "--out", str(a),
                     "--no-build"]) == 0
    assert cli.main(["generate", "--config", str(ROBOTS / "3rps_config.toml"), "--out",
                     str(b), "--no-build"]) == 0
    for name in ("prm_kernels.c", "prm_lanes.c", "prm_config.h"):
        assert (a / name).read_text() == (b / name).read_text(), name
    config_h = (a / "prm_config.h").read_text()
    assert "#define PRM_N_X 3 " in config_h and "#define PRM_N_Q 3 " in config_h
    assert "#define PRM_HAS_POSE_FROM_ROTATION 0" in config_h
    assert "#define PRM_WORKSPACE_BOX 1" in config_h
    assert "prm_k_pose_from_rotation" not in (a / "prm_kernels.h").read_text()
    assert cli.main(["generate", "--description", str(ROBOTS / "3rps.toml"), "--config",
                     str(ROBOTS / "3rps_config.toml"), "--out", str(a), "--no-build"]) == 2
    assert "not both" in capsys.readouterr().err
