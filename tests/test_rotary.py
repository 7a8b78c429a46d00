"""Rotary-actuated limbs (RSS, issue 29, symbolic stage): the crank angle's closed-form inverse
kinematics against a numerical solve of the loop, the dynamics against Pinocchio's constrained
dynamics, the structural properties, the reader's and the checks' refusals, and what code
generation writes for it (the compiled model: tests/test_rotunits.py)."""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from prm_sync import config
from prm_sync.codegen import description, generate, pipeline, verify
from prm_sync.codegen.closure import workspace_states
from prm_sync.codegen.description import DescriptionError

pytest.importorskip("pinocchio")

ROOT = Path(__file__).resolve().parents[1]
PATH = ROOT / "examples" / "robots" / "6rss.toml"


def _data() -> dict[str, Any]:
    with open(PATH, "rb") as f:
        return tomllib.load(f)


def _full_geared() -> dict[str, Any]:
    """The 6-RSS with ten-parameter cranks (off-axis centre, products) and a full platform,
    each crank driven through a gear with rotor inertia and friction."""
    d = _data()
    d["limb_defaults"]["crank"] = {"mass": 0.3, "com": [0.002, 0.04, -0.003],
                                   "inertia": [4e-4, 1e-4, 4.5e-4, 2e-6, -3e-6, 1e-6]}
    d["limb_defaults"]["actuator"] = {"transmission": "gear", "ratio": 30.0,
                                      "rotor_inertia": 2e-5, "viscous": 0.05,
                                      "coulomb": 0.1, "offset": 0.02}
    d["platform"]["com"] = [0.01, -0.005, 0.02]
    d["platform"]["parameters"] = "full"
    return d


@pytest.fixture(scope="module")
def model() -> pipeline.RobotModel:
    return pipeline.build(description.load(PATH))


@pytest.fixture(scope="module")
def geared() -> pipeline.RobotModel:
    return pipeline.build(description.from_dict(_full_geared(), "6rss_geared.toml"))


def _loop_angle(limb: description.LimbSpec, P: np.ndarray, branch: float) -> float:
    """The crank angle closing |P - c(q)| = l on the branch, by a bracketed root search.

    w.r(q) = rho cos(q - phi) is monotone on each half period from phi (the direction of
    P - b projected on the crank plane): branch +1 is the half (phi, phi + pi), -1 the other.
    The elbow is rotated by Rodrigues' formula, independently of the model's expressions."""
    assert limb.base_axis is not None and limb.arm_axis is not None
    assert limb.arm is not None and limb.length is not None
    u, r0, b = (np.array(v, float) for v in (limb.base_axis, limb.arm_axis, limb.base))
    U = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])

    def gap(q: float) -> float:
        Rq = np.eye(3) + math.sin(q) * U + (1 - math.cos(q)) * U @ U
        c = b + limb.arm * Rq @ r0
        return float(np.sum((P - c) ** 2) - limb.length ** 2)
    w = P - b
    phi = math.atan2(w @ np.cross(u, r0), w @ r0)
    lo, hi = (phi, phi + math.pi) if branch > 0 else (phi - math.pi, phi)
    eps = 1e-12
    return float(brentq(gap, lo + eps, hi - eps, xtol=1e-15, rtol=1e-15, maxiter=200))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize("branch", [-1, 1])
def test_inverse_kinematics_solves_the_loop_on_its_branch(branch: int) -> None:
    data = _data()
    data["limb_defaults"]["branch"] = branch
    if branch == 1:  # the folded working mode, q near -160 deg
        data["limb_defaults"]["stroke"] = [-3.1, -2.0]
    desc = description.from_dict(data, "6rss.toml")
    m = pipeline.build(desc, only=("inverse_kinematics",))
    f = ca.Function("f", [m.X], [m.q, m.p, m.R])
    for x in workspace_states(desc, 25, 7):
        q, p, R = (np.array(o, float) for o in f(x))
        for limb, qi in zip(desc.limbs, q.ravel()):
            P = p.ravel() + R @ np.array(limb.platform, float)
            ref = _loop_angle(limb, P, branch)
            assert abs(_wrap(qi - ref)) < 1e-10, (limb.name, x, qi, ref)
            assert -math.pi < qi <= math.pi


def test_branch_is_the_working_mode(model: pipeline.RobotModel) -> None:
    """branch = -1 (the example's): the elbow is outward and near the horizontal at home;
    flipping the branch changes the angle, not the loop."""
    desc = model.description
    q = np.array(ca.Function("q", [model.X], [model.q])(desc.home()), float).ravel()
    assert np.all(np.abs(q) < 0.3)
    assert all(lo <= v <= hi for v, (lo, hi) in zip(q, (limb.stroke for limb in desc.limbs)))


def test_jacobian_row_is_the_derivative_of_the_angle(model: pipeline.RobotModel) -> None:
    desc = model.description
    J0f = model["jacobian"]
    qf = ca.Function("q", [model.X], [model.q])
    h = 1e-6
    for x in workspace_states(desc, 5, 3):
        J = np.array(J0f(x), float)
        fd = np.column_stack([(np.array(qf(x + h * e), float) - np.array(qf(x - h * e), float))
                              .ravel() / (2 * h) for e in np.eye(desc.n_x)])
        assert np.max(np.abs(J - fd)) < 1e-7 * max(1.0, np.max(np.abs(J)))


def test_dynamics_equal_pinocchio(model: pipeline.RobotModel) -> None:
    worst = verify.compare_with_pinocchio(model, verify.PinocchioReference(model),
                                          n_states=25, seed=1)
    assert worst["position residual"] < 1e-12 and worst["velocity residual"] < 1e-12
    assert worst["qddot"] < 1e-10 and worst["Xddot"] < 1e-10, worst
    proximal = verify.compare_with_pinocchio(model, verify.PinocchioReference(model),
                                             n_states=5, seed=2, use_pin_dynamics=True)
    assert proximal["qddot"] < 1e-10, proximal


def test_folded_working_mode_equals_pinocchio() -> None:
    """branch = +1: the cranks folded inward, q near -160 deg (near the cut at pi)."""
    data = _data()
    data["limb_defaults"]["branch"] = 1
    data["limb_defaults"]["stroke"] = [-3.1, -2.0]
    m = pipeline.build(description.from_dict(data, "6rss_folded.toml"),
                       only=("forward_dynamics", "jacobian"))
    worst = verify.compare_with_pinocchio(m, verify.PinocchioReference(m), n_states=10, seed=3)
    assert worst["qddot"] < 1e-10 and worst["Xddot"] < 1e-10, worst


def test_full_bodies_and_gears_equal_pinocchio(geared: pipeline.RobotModel) -> None:
    """Ten-parameter cranks and platform, a gear's reflected rotor inertia and the friction
    torques at the crank joints (an actuator model of issue 28, per actuated coordinate)."""
    desc = geared.description
    assert desc.has_actuators and desc.actuators()[0].ratio == 30.0
    assert all(limb.bodies[0].full and not limb.bodies[1].full for limb in desc.limbs)
    worst = verify.compare_with_pinocchio(geared, verify.PinocchioReference(geared),
                                          n_states=25, seed=4)
    assert worst["qddot"] < 1e-10 and worst["Xddot"] < 1e-10, worst


def test_pinocchio_reference_sees_the_crank(model: pipeline.RobotModel) -> None:
    """The comparison can fail: a reference whose cranks are heavier disagrees."""
    data = _data()
    data["limb_defaults"]["crank"]["mass"] = 0.6
    other = pipeline.build(description.from_dict(data, "heavier.toml"))
    worst = verify.compare_with_pinocchio(model, verify.PinocchioReference(other),
                                          n_states=3, seed=1)
    assert worst["qddot"] > 1e-4


@pytest.mark.parametrize("name", ["model", "geared"])
def test_structural_properties(name: str, request: pytest.FixtureRequest) -> None:
    m = request.getfixturevalue(name)
    err = verify.property_errors(m, n_states=20)
    assert err["M asymmetry"] < 1e-14
    assert err["M min eig / max eig"] > 1e-6
    assert err["Mdot - 2C skew"] < 1e-12
    assert err["Y theta"] < 1e-12, err


def test_crank_and_rod_bodies(model: pipeline.RobotModel) -> None:
    """The crank turns about u (its body rates one row), the rod does not spin."""
    desc = model.description
    assert [b.name for b in desc.bodies()[1:3]] == ["crank_1", "rod_1"]
    limb, lk = desc.limbs[0], model.limbs[0]
    crank, rod = lk.bodies
    assert crank.crank and crank.R is not None and rod.R is None
    x = desc.home()
    F, r = (np.array(o, float) for o in ca.Function("f", [model.X], [crank.R, crank.r])(x))
    assert np.allclose(F.T @ F, np.eye(3), atol=1e-14)
    assert np.allclose(F[:, 0], limb.base_axis)
    assert np.allclose(r.ravel(), np.array(limb.base) + limb.bodies[0].com * F[:, 1])


def _refused(data: dict[str, Any]) -> DescriptionError:
    with pytest.raises(DescriptionError) as exc:
        pipeline.build(description.from_dict(data, "bad.toml"), only=("inverse_kinematics",))
    return exc.value


def _limb3(data: dict[str, Any]) -> dict[str, Any]:
    limb: dict[str, Any] = data["limbs"][2]
    assert limb["name"] == "3"
    return limb


def test_branch_other_than_one_is_refused() -> None:
    data = _data()
    _limb3(data)["branch"] = 0
    e = _refused(data)
    assert (e.limb, e.field) == ("3", "branch") and "working mode" in e.reason


def test_missing_branch_is_refused() -> None:
    data = _data()
    del data["limb_defaults"]["branch"]
    e = _refused(data)
    assert (e.limb, e.field) == ("1", "branch")


def test_limb_that_cannot_reach_is_refused() -> None:
    data = _data()
    _limb3(data)["length"] = 0.1  # the platform point is ~0.3 m from the crank
    e = _refused(data)
    assert (e.limb, e.field) == ("3", "length") and "cannot reach" in e.reason


def test_missing_rod_inertia_is_refused() -> None:
    data = _data()
    _limb3(data)["rod"] = {"mass": 0.15, "com": 0.15}
    e = _refused(data)
    assert (e.limb, e.field) == ("3", "rod.inertia")


def test_asymmetric_or_full_rod_is_refused() -> None:
    data = _data()
    _limb3(data)["rod"] = {"mass": 0.15, "com": 0.15, "inertia": [0.0011, 0.00111, 2e-5]}
    e = _refused(data)
    assert (e.limb, e.field) == ("3", "rod.inertia") and "Ixx = Iyy" in e.reason
    data = _data()
    _limb3(data)["rod"] = {"mass": 0.15, "com": 0.15, "inertia": [0.0011, 0.0011, 2e-5],
                           "parameters": "full"}
    e = _refused(data)
    assert (e.limb, e.field) == ("3", "rod.parameters")


def test_arm_axis_not_perpendicular_is_refused() -> None:
    data = _data()
    _limb3(data)["arm_axis"] = [0.0, 1.0, 0.3]  # limb 3's u is horizontal
    _limb3(data)["base_axis"] = [1.0, 0.0, 0.0]
    data2 = copy.deepcopy(data)
    data2["limbs"][2]["arm_axis"] = [0.3, 1.0, 0.0]
    e = _refused(data2)
    assert (e.limb, e.field) == ("3", "arm_axis") and "perpendicular" in e.reason
    # normalised, not refused: a perpendicular arm_axis of any length
    _limb3(data)["arm_axis"] = [0.0, 2.0, 0.0]
    limb = description.from_dict(data, "ok.toml").limbs[2]
    assert limb.arm_axis == (0.0, 1.0, 0.0)


def test_stroke_is_in_rad_and_damping_is_refused() -> None:
    data = _data()
    _limb3(data)["stroke"] = [1.0, -1.0]
    e = _refused(data)
    assert (e.limb, e.field) == ("3", "stroke") and "(rad)" in e.reason
    data = _data()
    _limb3(data)["stroke"] = [0.5, 1.0]  # home is near q = 0
    e = _refused(data)
    assert (e.limb, e.field) == ("3", "stroke") and " rad, outside" in e.reason
    data = _data()
    _limb3(data)["base_damping"] = 0.01
    e = _refused(data)
    assert (e.limb, e.field) == ("3", "base_damping")
    data = _data()
    _limb3(data)["slider_axis"] = [0.0, 0.0, 1.0]
    assert _refused(data).field == "slider_axis"
    data = _data()
    del data["limb_defaults"]["arm"]
    assert (_refused(data).limb, _refused(data).field) == ("1", "arm")


def test_three_rss_with_three_coordinates_fail_mobility() -> None:
    """Three RSS limbs constrain nothing: a pose of three coordinates is refused."""
    data = _data()
    data["coordinates"] = [c for c in data["coordinates"] if c["name"] in ("z", "roll", "pitch")]
    data["pose"] = {"position": ["0", "0", "z"], "rotation": [["y", "pitch"], ["x", "roll"]]}
    data["limbs"] = data["limbs"][::2]
    with pytest.raises(DescriptionError) as exc:
        pipeline.build(description.from_dict(data, "3rss.toml"), only=("inverse_kinematics",))
    e = exc.value
    assert e.field == "pose"
    assert "6 degrees of freedom" in e.reason and "3 task coordinates" in e.reason
    assert "RSS" in e.reason


def test_six_rss_passes_the_checks(model: pipeline.RobotModel) -> None:
    desc = model.description
    assert desc.n_x == 6 and desc.n_q == 6
    assert [limb.type.name for limb in desc.limbs] == ["RSS"] * 6
    assert {limb.type.unit for limb in desc.limbs} == {"rad"}
    pipeline.check_description(model)  # passes again, explicitly


def test_generation_writes_the_rotary_units_and_margins() -> None:
    """Generation takes the rotary robot (the compiled model: tests/test_rotunits.py): its
    actuated coordinates in rad, efforts in N m, no zero-length check, one margin per limb."""
    import json
    cfg = config.load(ROOT / "examples" / "robots" / "6rss_config.toml")
    files, kernels = generate.render(cfg)
    meta = json.loads(files["prm_meta.json"])
    assert meta["ACTUATOR_UNITS"] == ["rad"] * 6 and meta["EFFORT_UNITS"] == ["N m"] * 6
    assert [m[:3] for m in meta["MARGINS"]] == [[str(i), "real", "length"] for i in range(1, 7)]
    header = files["prm_config.h"]
    assert "#define PRM_Q_IS_LENGTH_INIT {0, 0, 0, 0, 0, 0}" in header
    assert "#define PRM_N_MARGINS 6" in header
    assert "prm_k_margins" in {k.name for k in kernels}
