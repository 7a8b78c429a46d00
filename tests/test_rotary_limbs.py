"""The rotary limb library beyond RSS (issue 29): the Delta limb (a crank and a parallelogram of
two rods), the planar RRR limb and the RUS limb. For each example robot: the closed-form crank
angles against a bracketed root search of the loop equations written from the geometry (each
rod's or link's ends, not the model's expressions), the forward dynamics against Pinocchio's
constrained dynamics, the structural properties, the refusals naming the limb and the field,
and the passive joints' limits as margins."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from prm_sync import theta_layout
from prm_sync.codegen import description, pipeline, verify
from prm_sync.codegen.closure import workspace_states
from prm_sync.codegen.description import DescriptionError

pytest.importorskip("pinocchio")

ROBOTS = Path(__file__).resolve().parents[1] / "examples" / "robots"
EXAMPLES = ["delta", "fivebar", "4rrr", "6rus"]


def _data(name: str) -> dict[str, Any]:
    with open(ROBOTS / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


_MODELS: dict[str, pipeline.RobotModel] = {}


def _model(name: str) -> pipeline.RobotModel:
    """The example's model, built once per test session (the 6-RUS takes a while)."""
    if name not in _MODELS:
        _MODELS[name] = pipeline.build(description.load(ROBOTS / f"{name}.toml"))
    return _MODELS[name]


def _rodrigues(u: np.ndarray, q: float) -> np.ndarray:
    U = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return np.eye(3) + math.sin(q) * U + (1 - math.cos(q)) * U @ U


def _ends(limb: description.LimbSpec, p: np.ndarray, R: np.ndarray
          ) -> list[tuple[np.ndarray, np.ndarray]]:
    """(elbow-side offset in the crank's rotation, platform end) of each rod or link: a Delta
    limb's two rods end +-width/2 along the crank axis at the elbow and at the platform."""
    a = p + R @ np.array(limb.platform, float)
    if limb.type.chain != "parallelogram":
        return [(np.zeros(3), a)]
    assert limb.width is not None and limb.base_axis is not None
    half = 0.5 * limb.width * np.array(limb.base_axis, float)
    # the platform's offset: the crank axis at the home pose, fixed on the translating platform
    return [(half, a + half), (-half, a - half)]


def _loop_angle(limb: description.LimbSpec, p: np.ndarray, R: np.ndarray) -> tuple[float,
                                                                                    float]:
    """The crank angle closing the first rod's loop |P_end - c_end(q)| = l on the limb's
    branch (the half period from the direction of P - b projected on the crank plane, as
    tests/test_rotary.py), and the worst residual of every rod's loop at that angle."""
    assert limb.base_axis is not None and limb.arm_axis is not None
    assert limb.arm is not None and limb.length is not None
    u, r0, b = (np.array(v, float) for v in (limb.base_axis, limb.arm_axis, limb.base))
    ends = _ends(limb, p, R)

    def gap(q: float, k: int = 0) -> float:
        off, P = ends[k]
        c = b + limb.arm * _rodrigues(u, q) @ r0 + off  # the offset is along u: unturned
        return float(np.sum((P - c) ** 2) - limb.length ** 2)
    w = p + R @ np.array(limb.platform, float) - b
    phi = math.atan2(w @ np.cross(u, r0), w @ r0)
    lo, hi = (phi, phi + math.pi) if limb.branch > 0 else (phi - math.pi, phi)
    q = float(brentq(gap, lo + 1e-12, hi - 1e-12, xtol=1e-15, rtol=1e-15, maxiter=200))
    return q, max(abs(gap(q, k)) for k in range(len(ends)))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _flipped(name: str) -> dict[str, Any]:
    """The example in its other working modes: every branch flipped, the strokes open."""
    data = _data(name)
    for limb in data["limbs"]:
        limb["branch"] = -limb.get("branch", data["limb_defaults"].get("branch"))
        limb["stroke"] = [-3.1416, 3.1416]
        limb.pop("elbow_range", None)
    data["limb_defaults"].pop("elbow_range", None)
    return data


@pytest.mark.parametrize("flip", [False, True], ids=["named", "flipped"])
@pytest.mark.parametrize("name", EXAMPLES)
def test_inverse_kinematics_solve_the_loops_on_the_branch(name: str, flip: bool) -> None:
    desc = (description.from_dict(_flipped(name), f"{name}_flipped.toml") if flip
            else description.load(ROBOTS / f"{name}.toml"))
    m = pipeline.build(desc, only=("inverse_kinematics",))
    f = ca.Function("f", [m.X], [m.q, m.p, m.R])
    for x in workspace_states(desc, 25, 7):
        q, p, R = (np.array(o, float) for o in f(x))
        for limb, qi in zip(desc.limbs, q.ravel()):
            ref, residual = _loop_angle(limb, p.ravel(), R)
            assert residual < 1e-12, (name, limb.name, x)
            assert abs(_wrap(qi - ref)) < 1e-10, (name, limb.name, x, qi, ref)
            assert limb.stroke[0] <= qi <= limb.stroke[1]


@pytest.mark.parametrize("name", EXAMPLES)
def test_dynamics_equal_pinocchio(name: str) -> None:
    m = _model(name)
    ref = verify.PinocchioReference(m)
    worst = verify.compare_with_pinocchio(m, ref, n_states=25, seed=1)
    assert worst["position residual"] < 1e-12 and worst["velocity residual"] < 1e-12, worst
    assert worst["qddot"] < 1e-10 and worst["Xddot"] < 1e-10, worst
    proximal = verify.compare_with_pinocchio(m, ref, n_states=25, seed=2,
                                             use_pin_dynamics=True)
    assert proximal["qddot"] < 1e-10 and proximal["Xddot"] < 1e-10, proximal


@pytest.mark.parametrize("name", EXAMPLES)
def test_structural_properties(name: str) -> None:
    err = verify.property_errors(_model(name), n_states=20)
    assert err["M asymmetry"] < 1e-14
    assert err["M min eig / max eig"] > 1e-6
    assert err["Mdot - 2C skew"] < 1e-12
    assert err["Y theta"] < 1e-12, err


@pytest.mark.parametrize("name", EXAMPLES)
def test_workspace_checks_pass(name: str) -> None:
    m = _model(name)
    pipeline.check_description(m)
    desc = m.description
    assert {limb.type.unit for limb in desc.limbs} == {"rad"}
    roles = [tuple(b.name.rsplit("_", 1)[0] for b in limb.bodies) for limb in desc.limbs]
    assert roles == [theta_layout.limb_roles(limb.type.name) for limb in desc.limbs]


def _refused(data: dict[str, Any], name: str = "bad.toml") -> DescriptionError:
    with pytest.raises(DescriptionError) as exc:
        pipeline.build(description.from_dict(data, name), only=("inverse_kinematics",))
    return exc.value


# --------------------------------------------------------------------------------------------
# The Delta

def test_delta_pinocchio_reference_sees_the_rods() -> None:
    """The comparison can fail: a reference whose second rods are heavier disagrees."""
    data = _data("delta")
    data["limb_defaults"]["rod_b"] = {**data["limb_defaults"]["rod_b"], "mass": 0.15}
    other = pipeline.build(description.from_dict(data, "heavier.toml"))
    worst = verify.compare_with_pinocchio(_model("delta"), verify.PinocchioReference(other),
                                          n_states=3, seed=1)
    assert worst["qddot"] > 1e-4


def test_delta_bodies_and_base_parameters() -> None:
    """Three bodies per limb; the two rods' regressor columns coincide (parallel rods at a
    constant offset), so the base parameters regroup them under readable names."""
    m = _model("delta")
    desc = m.description
    assert [b.name for b in desc.bodies()[1:4]] == ["crank_1", "rod_a_1", "rod_b_1"]
    assert len(desc.theta_names) == 4 * (1 + 3 * 3)
    lk = m.limbs[0]
    crank, rod_a, rod_b = lk.bodies
    f = ca.Function("f", [m.X], [rod_a.r - rod_b.r, lk.s])
    limb = desc.limbs[0]
    for x in workspace_states(desc, 5, 4):
        d, s = (np.array(o, float).ravel() for o in f(x))
        assert np.allclose(d, limb.width * np.array(limb.base_axis), atol=1e-15)
    Y = m["regressor"]
    rng = np.random.default_rng(5)
    names = desc.theta_names
    for x in workspace_states(desc, 5, 5):
        Yv = np.array(Y(x, *rng.normal(size=(3, 3))), float)
        for prefix in ("m", "Ixx", "Iyy", "Izz"):
            ia, ib = names.index(f"{prefix}_rod_a_2"), names.index(f"{prefix}_rod_b_2")
            assert np.allclose(Yv[:, ia], Yv[:, ib], rtol=0, atol=1e-12)
    bp = pipeline.base(m)
    assert bp.n_base == 10
    joined = [n for n in bp.names() if "rod_a_1" in n]
    assert any("m_crank_1" in n and "m_rod_b_1" in n for n in joined), bp.names()
    assert all("rod_a_2" not in n or "rod_b_2" in n for n in bp.names())


@pytest.mark.parametrize("name", ["delta", "fivebar"])
def test_translating_platform_tree_has_redundant_constraints(name: str) -> None:
    """With the platform on a translation joint the parallelograms' (and the planar chains')
    point contacts are redundant; the null-space method and the proximal solver agree."""
    m = _model(name)
    ref = verify.PinocchioReference(m, platform="translation")
    q, v, _ = ref.tree_state(m.description.home(), [0.1] * m.description.n_x)
    _, J, _ = ref.constraint_terms(q, v)
    sv = np.linalg.svd(J, compute_uv=False)
    assert (J.shape[0], int(np.sum(sv > 1e-10 * sv[0]))) == {"delta": (18, 15),
                                                             "fivebar": (6, 5)}[name]
    worst = verify.compare_with_pinocchio(m, ref, n_states=25, seed=1)
    assert worst["qddot"] < 1e-10 and worst["Xddot"] < 1e-10, worst
    proximal = verify.compare_with_pinocchio(m, ref, n_states=25, seed=1,
                                             use_pin_dynamics=True)
    assert proximal["qddot"] < 1e-10 and proximal["Xddot"] < 1e-10, proximal
    with pytest.raises(ValueError, match="turns"):
        verify.PinocchioReference(_model("4rrr"), platform="translation")


def test_delta_platform_does_not_turn() -> None:
    m = _model("delta")
    f = ca.Function("R", [m.X], [m.R, m.J_p[3:, :]])
    R, Jw = (np.array(o, float) for o in f(m.description.home()))
    assert np.array_equal(R, np.eye(3)) and not Jw.any()


def test_delta_on_a_rotating_platform_is_refused() -> None:
    data = _data("delta")
    data["coordinates"].append({"name": "yaw", "unit": "rad", "range": [-0.1, 0.1]})
    data["pose"]["rotation"] = [["z", "yaw"]]
    with pytest.raises(DescriptionError) as exc:
        description.from_dict(data, "delta_yaw.toml")
    e = exc.value
    assert (e.limb, e.field) == ("1", "pose.rotation") and "yaw" in e.reason
    # a constant rotation is a platform frame turned once: accepted, the rods' platform
    # offsets follow it
    data = _data("delta")
    data["pose"]["rotation"] = [["z", "0.5"]]
    desc = description.from_dict(data, "delta_turned.toml")
    axis = np.array(desc.limbs[0].platform_axis)
    c, s = math.cos(0.5), math.sin(0.5)
    assert np.allclose(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ axis,
                       desc.limbs[0].base_axis, atol=1e-15)


def test_delta_refusals() -> None:
    data = _data("delta")
    data["limbs"][1]["branch"] = 2
    e = _refused(data)
    assert (e.limb, e.field) == ("2", "branch")
    data = _data("delta")
    data["limbs"][1]["branch"] = 1  # the folded mode is outside the stroke at home
    e = _refused(data)
    assert (e.limb, e.field) == ("2", "stroke") and "outside the stroke" in e.reason
    data = _data("delta")
    data["limbs"][2]["length"] = 0.3  # the platform is 0.75 m below the base
    e = _refused(data)
    assert (e.limb, e.field) == ("3", "length") and "cannot reach" in e.reason
    data = _data("delta")
    data["limbs"][0]["rod_b"] = {"mass": 0.12, "com": 0.375}
    e = _refused(data)
    assert (e.limb, e.field) == ("1", "rod_b.inertia")
    data = _data("delta")
    data["limbs"][0]["rod_a"] = {"mass": 0.12, "com": 0.375, "inertia": [0.0057, 0.0056, 2e-4]}
    e = _refused(data)
    assert (e.limb, e.field) == ("1", "rod_a.inertia") and "Ixx = Iyy" in e.reason
    data = _data("delta")
    del data["limb_defaults"]["width"]
    e = _refused(data)
    assert (e.limb, e.field) == ("1", "width")
    data = _data("delta")
    data["limbs"][0]["rod"] = data["limb_defaults"]["rod_a"]
    e = _refused(data)
    assert (e.limb, e.field) == ("1", "rod") and "crank, rod_a, rod_b" in e.reason
    data = _data("delta")
    data["limbs"][0]["base_damping"] = 0.01
    assert _refused(data).field == "base_damping"


def test_delta_without_its_third_limb_fails_mobility() -> None:
    """Two parallelograms leave the platform a turn about (u1 x s1) x (u2 x s2)."""
    data = _data("delta")
    data["limbs"] = data["limbs"][:2]
    data["coordinates"] = data["coordinates"][:2]
    data["pose"]["position"] = ["x", "y", "-0.75"]
    e = _refused(data)
    assert e.field == "pose" and "degrees of freedom" in e.reason


# --------------------------------------------------------------------------------------------
# Planar RRR limbs: the five-bar (a point platform) and the redundantly actuated 4-RRR

def test_planar_link_turns_about_the_normal_only() -> None:
    """The link's frame is [n, s x n, s] and its rates one row: only Ixx (about the normal)
    has a non-zero regressor column; the point platform's inertias have none."""
    m = _model("4rrr")
    desc = m.description
    lk = m.limbs[0]
    crank, link = lk.bodies
    f = ca.Function("f", [m.X], [link.R, crank.R])
    for x in workspace_states(desc, 3, 1):
        F, Fc = (np.array(o, float) for o in f(x))
        assert np.allclose(F.T @ F, np.eye(3), atol=1e-14)
        assert np.array_equal(F[:, 0], [0.0, 0.0, 1.0]) and np.array_equal(Fc[:, 0], F[:, 0])
    rng = np.random.default_rng(2)
    for name, zero in (("4rrr", ("Iyy_link_1", "Izz_link_1", "Iyy_crank_1", "Izz_crank_1")),
                       ("fivebar", ("Ixx_platform", "Iyy_platform", "Izz_platform",
                                    "Iyy_link_2", "Izz_link_2"))):
        mm = _model(name)
        d = mm.description
        Y = mm["regressor"]
        for x in workspace_states(d, 3, 3):
            Yv = np.array(Y(x, *rng.normal(size=(3, d.n_x))), float)
            for n in zero:
                assert not Yv[:, d.theta_names.index(n)].any(), (name, n)
            assert Yv[:, d.theta_names.index("Ixx_link_1")].any()


def test_fivebar_point_platform_passes_mobility_and_keeps_its_orientation() -> None:
    from prm_sync.codegen.closure import point_platform

    m = _model("fivebar")
    desc = m.description
    assert point_platform(desc) and not point_platform(_model("4rrr").description)
    assert desc.n_x == 2 and desc.n_q == 2
    R = np.array(ca.Function("R", [m.X], [m.R])(desc.home()), float)
    assert np.array_equal(R, np.eye(3))
    # the elbows are out: limb 1's to the left of its base, limb 2's to the right
    lk1, lk2 = m.limbs
    f = ca.Function("c", [m.X], [lk1.bodies[1].r, lk2.bodies[1].r])
    c1, c2 = (np.array(o, float).ravel() for o in f(desc.home()))
    assert c1[0] < -0.1 and c2[0] > 0.1


def test_fivebar_with_its_centre_off_the_pin_fails_mobility() -> None:
    """Off its pin the tool's turn is no longer decoupled: the model has no coordinate for
    it, so the description is refused."""
    data = _data("fivebar")
    data["platform"]["com"] = [0.01, 0.0, 0.0]
    e = _refused(data)
    assert e.field == "pose" and "3 degrees of freedom" in e.reason


def test_planar_refusals() -> None:
    data = _data("fivebar")
    data["limbs"][1]["base_axis"] = [0.0, 0.1, 1.0]
    e = _refused(data)
    assert (e.limb, e.field) == ("2", "base_axis") and "normal to the plane" in e.reason
    data = _data("fivebar")
    data["limbs"][0]["base"] = [-0.1, 0.0, 0.02]
    e = _refused(data)
    assert (e.limb, e.field) == ("1", "base") and "z = 0" in e.reason
    data = _data("4rrr")
    data["limbs"][3]["platform"] = [0.05, -0.05, 0.01]
    e = _refused(data)
    assert (e.limb, e.field) == ("4", "platform") and "plane" in e.reason
    data = _data("4rrr")
    data["limbs"][3]["platform_axis"] = [0.0, 0.0, 1.0]
    e = _refused(data)
    assert (e.limb, e.field) == ("4", "platform_axis") and "not used" in e.reason
    data = _data("fivebar")
    data["pose"]["position"] = ["x", "y", "0.01"]  # off the plane
    e = _refused(data)
    assert (e.limb, e.field) == ("1", "platform") and "plane" in e.reason
    data = _data("4rrr")
    data["pose"]["rotation"] = [["z", "phi"], ["x", "0.05"]]  # tilted out of the plane
    e = _refused(data)
    assert e.field == "platform" and "plane" in e.reason
    data = _data("fivebar")
    data["limbs"][1]["branch"] = 1  # limb 2's elbow in: outside its stroke at home
    e = _refused(data)
    assert (e.limb, e.field) == ("2", "stroke")
    data = _data("fivebar")
    data["limbs"][1]["branch"] = 0
    assert (_refused(data).limb, _refused(data).field) == ("2", "branch")
    data = _data("fivebar")
    data["limbs"][0]["length"] = 0.05
    e = _refused(data)
    assert (e.limb, e.field) == ("1", "length") and "the crank and the link cannot reach" in \
        e.reason
    data = _data("4rrr")
    data["limbs"][2]["link"] = {"mass": 0.3, "com": 0.125}
    e = _refused(data)
    assert (e.limb, e.field) == ("3", "link.inertia")


def test_planar_full_link_equals_pinocchio() -> None:
    """A ten-parameter link (its centre off the link, products of inertia) and crank."""
    data = _data("4rrr")
    data["limb_defaults"]["link"] = {"mass": 0.3, "com": [0.01, -0.004, 0.12],
                                     "inertia": [0.0016, 0.0015, 0.0002, 1e-5, -2e-5, 3e-6]}
    data["limb_defaults"]["crank"] = {"mass": 0.4, "com": [0.0, 0.11, 0.006],
                                      "inertia": [0.0021, 0.0002, 0.002, 0.0, 1e-5, 0.0]}
    m = pipeline.build(description.from_dict(data, "4rrr_full.toml"),
                       only=("forward_dynamics", "jacobian"))
    assert all(b.full for limb in m.description.limbs for b in limb.bodies)
    worst = verify.compare_with_pinocchio(m, verify.PinocchioReference(m), n_states=25, seed=6)
    assert worst["qddot"] < 1e-10 and worst["Xddot"] < 1e-10, worst


# --------------------------------------------------------------------------------------------
# RUS: the universal joint at the elbow fixes the rod's spin

def test_rus_rod_frame_is_the_universal_joint_s() -> None:
    """x = (u x s)/|u x s| is the joint's second axis (perpendicular to the crank axis u and to
    the rod), and the rod's spin is no longer free: its Izz column is not zero."""
    m = _model("6rus")
    desc = m.description
    limb, lk = desc.limbs[2], m.limbs[2]
    rod = lk.bodies[1]
    assert rod.R is not None and rod.spin_ratio is not None
    f = ca.Function("F", [m.X], [rod.R, lk.s])
    u = np.array(limb.base_axis)
    for x in workspace_states(desc, 5, 8):
        F, s = (np.array(o, float) for o in f(x))
        assert np.allclose(F.T @ F, np.eye(3), atol=1e-14)
        assert np.allclose(F[:, 2], s.ravel()) and abs(F[:, 0] @ u) < 1e-15
    rng = np.random.default_rng(9)
    Yv = np.array(m["regressor"](desc.home(), *rng.normal(size=(3, 6))), float)
    assert np.abs(Yv[:, desc.theta_names.index("Izz_rod_3")]).max() > 1e-6


def test_rus_pinocchio_sees_the_rod_spin() -> None:
    """The comparison can fail: a reference whose rods have another spin inertia disagrees
    (an RSS rod's Izz would not matter)."""
    data = _data("6rus")
    data["limb_defaults"]["rod"] = {**data["limb_defaults"]["rod"],
                                    "inertia": [0.00128, 0.00124, 0.0003]}
    other = pipeline.build(description.from_dict(data, "spin.toml"), only=())
    worst = verify.compare_with_pinocchio(_model("6rus"), verify.PinocchioReference(other),
                                          n_states=3, seed=1)
    assert worst["qddot"] > 1e-6


def test_rus_full_rod_and_gears_equal_pinocchio() -> None:
    """Ten-parameter rods (centre off the rod, products of inertia) and cranks, geared
    actuators with friction."""
    data = _data("6rus")
    data["limb_defaults"]["rod"] = {"mass": 0.18, "com": [0.004, -0.003, 0.12],
                                    "inertia": [0.00128, 0.00124, 0.00006, 2e-6, -1e-6, 3e-6]}
    data["limb_defaults"]["crank"] = {"mass": 0.3, "com": [0.002, 0.04, -0.003],
                                      "inertia": [4e-4, 1e-4, 4.5e-4, 2e-6, -3e-6, 1e-6]}
    data["limb_defaults"]["actuator"] = {"transmission": "gear", "ratio": 30.0,
                                         "rotor_inertia": 2e-5, "viscous": 0.05,
                                         "coulomb": 0.1, "offset": 0.02}
    m = pipeline.build(description.from_dict(data, "6rus_full.toml"),
                       only=("forward_dynamics", "jacobian"))
    assert all(b.full for limb in m.description.limbs for b in limb.bodies)
    worst = verify.compare_with_pinocchio(m, verify.PinocchioReference(m), n_states=25, seed=4)
    assert worst["qddot"] < 1e-10 and worst["Xddot"] < 1e-10, worst


def test_rus_refusals() -> None:
    data = _data("6rus")
    data["limbs"][4]["length"] = 0.1
    e = _refused(data)
    assert (e.limb, e.field) == ("5", "length") and "cannot reach" in e.reason
    data = _data("6rus")
    data["limbs"][4]["rod"] = {"mass": 0.18, "com": 0.12}
    e = _refused(data)
    assert (e.limb, e.field) == ("5", "rod.inertia")
    data = _data("6rus")
    data["limbs"][4]["branch"] = -2
    assert (_refused(data).limb, _refused(data).field) == ("5", "branch")
    data = _data("6rus")
    data["limbs"][4]["branch"] = 1  # the folded mode: outside the stroke at home
    e = _refused(data)
    assert (e.limb, e.field) == ("5", "stroke")
    data = _data("6rus")
    data["limbs"][4]["platform_axis"] = [0.0, 0.0, 1.0]
    assert _refused(data).field == "platform_axis"


# --------------------------------------------------------------------------------------------
# Passive-joint limits: margins >= 0 within them (LimbKinematics.limits)

def _margins(m: pipeline.RobotModel, x: Any) -> list[tuple[str, str, float]]:
    out = []
    for limb, lk in zip(m.description.limbs, m.limbs):
        f = ca.Function("f", [m.X], [ca.vertcat(*[e for _, e, _ in lk.limits])])
        out += [(limb.name, fld, float(v)) for (fld, _, _), v in
                zip(lk.limits, np.array(f(x), float).ravel())]
    return out


@pytest.mark.parametrize("name", EXAMPLES)
def test_examples_stay_within_their_joint_limits(name: str) -> None:
    m = _model(name)
    fields = {fld for _, fld, _ in _margins(m, m.description.home())}
    assert fields == ({"elbow_range"} if name in ("fivebar", "4rrr")
                      else {"elbow_cone", "platform_cone"})
    for x in workspace_states(m.description, 25, 11):
        assert all(v > 0 for _, _, v in _margins(m, x)), (name, x)


def test_cone_margin_is_the_angle_from_the_home_direction() -> None:
    """cos(angle) - cos(cone), the angle between the rod at X and at home measured from the
    geometry (the crank angle of the root search), in the crank's frame at the elbow and in
    the platform's (which only translates) at the platform; beyond the cone it is negative
    and names the limb and the field."""
    data = _data("delta")
    data["limb_defaults"]["elbow_cone"] = 0.3
    data["limb_defaults"]["platform_cone"] = 0.2
    m = pipeline.build(description.from_dict(data, "tight.toml"), only=("inverse_kinematics",))
    desc = m.description

    def rod(limb: description.LimbSpec, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q, _ = _loop_angle(limb, x, np.eye(3))
        assert limb.arm is not None and limb.length is not None
        Rq = _rodrigues(np.array(limb.base_axis), q)
        c = np.array(limb.base) + limb.arm * Rq @ np.array(limb.arm_axis)
        s = (x + np.array(limb.platform) - c) / limb.length
        return s, Rq  # the crank frame turns by Rq
    home = np.array(desc.home())
    x = np.array([0.18, -0.15, -0.62])  # a corner of the box
    found = {}
    for (limb_name, fld, v) in _margins(m, x):
        limb = next(li for li in desc.limbs if li.name == limb_name)
        s0, R0 = rod(limb, home)
        s, Rq = rod(limb, x)
        n = Rq @ R0.T @ s0 if fld == "elbow_cone" else s0
        cone = 0.3 if fld == "elbow_cone" else 0.2
        assert abs(v - (s @ n - math.cos(cone))) < 1e-12, (limb_name, fld)
        found[(limb_name, fld)] = v
    assert min(found.values()) < 0
    assert all(v > 0 for _, _, v in _margins(m, home))
    # the margins name their limb and field (what the runtime's statuses will say)
    lk = m.limbs[1]
    assert [(fld, "cone" in reason) for fld, _, reason in lk.limits] == [
        ("elbow_cone", True), ("platform_cone", True)]


def test_planar_elbow_range_margins() -> None:
    """theta - min and max - theta, theta the angle from the crank to the link about the
    normal, written from the elbow's position (the root search's angle)."""
    m = _model("fivebar")
    desc = m.description
    for x in workspace_states(desc, 5, 12):
        margins = _margins(m, x)
        for limb in desc.limbs:
            q, _ = _loop_angle(limb, np.array([*x, 0.0]), np.eye(3))
            assert limb.arm is not None and limb.elbow_range is not None
            r = _rodrigues(np.array(limb.base_axis), q) @ np.array(limb.arm_axis)
            c = np.array(limb.base) + limb.arm * r
            s = (np.array([*x, 0.0]) - c) / limb.length
            theta = math.atan2(np.cross(r, s)[2], r @ s)
            lo, hi = limb.elbow_range
            mine = [v for name, fld, v in margins if name == limb.name]
            assert np.allclose(mine, [theta - lo, hi - theta], rtol=0, atol=1e-12)


def test_prismatic_limbs_have_cones_and_base_ranges() -> None:
    """A UPS limb's cones at both ends; a 3-RPS revolute's range about its home angle."""
    data = _data("6ups")
    data["limb_defaults"]["base_cone"] = 0.4
    data["limb_defaults"]["platform_cone"] = 0.4
    m = pipeline.build(description.from_dict(data, "6ups_cones.toml"),
                       only=("inverse_kinematics",))
    home = m.description.home()
    assert [fld for _, fld, _ in _margins(m, home)][:2] == ["base_cone", "platform_cone"]
    assert all(abs(v - (1 - math.cos(0.4))) < 1e-12 for _, _, v in _margins(m, home))
    data = _data("3rps")
    data["limb_defaults"]["base_range"] = [-0.2, 0.3]
    m = pipeline.build(description.from_dict(data, "3rps_range.toml"),
                       only=("inverse_kinematics",))
    desc = m.description
    f = ca.Function("s", [m.X], [ca.horzcat(*[lk.s for lk in m.limbs])])
    S0 = np.array(f(desc.home()), float)
    for x in workspace_states(desc, 5, 13):
        S = np.array(f(x), float)
        margins = _margins(m, x)
        for i, limb in enumerate(desc.limbs):
            u = np.array(limb.base_axis)
            theta = math.atan2(u @ np.cross(S0[:, i], S[:, i]), S0[:, i] @ S[:, i])
            mine = [v for name, _, v in margins if name == limb.name]
            assert np.allclose(mine, [theta + 0.2, 0.3 - theta], rtol=0, atol=1e-12)


def test_joint_limit_refusals() -> None:
    data = _data("fivebar")
    data["limbs"][0]["elbow_range"] = [0.5, 2.8]  # limb 1's elbow bends the other way
    e = _refused(data)
    assert (e.limb, e.field) == ("1", "elbow_range") and "at the home pose" in e.reason
    data = _data("fivebar")
    data["limbs"][0]["platform_cone"] = 0.5
    e = _refused(data)
    assert (e.limb, e.field) == ("1", "platform_cone") and "RRR limb has no" in e.reason
    data = _data("delta")
    data["limbs"][2]["elbow_range"] = [-1.0, 1.0]
    e = _refused(data)
    assert (e.limb, e.field) == ("3", "elbow_range")
    data = _data("delta")
    data["limbs"][2]["base_cone"] = 0.5  # its base joint is the actuator
    assert (_refused(data).limb, _refused(data).field) == ("3", "base_cone")
    data = _data("6rus")
    data["limbs"][0]["platform_cone"] = 4.0
    e = _refused(data)
    assert (e.limb, e.field) == ("1", "platform_cone") and "(0, pi]" in e.reason
    data = _data("6rus")
    data["limbs"][0]["elbow_cone"] = 0.0
    assert _refused(data).field == "elbow_cone"
    data = _data("4rrr")
    data["limbs"][1]["elbow_range"] = [1.0, -1.0]
    e = _refused(data)
    assert (e.limb, e.field) == ("2", "elbow_range") and "min < max" in e.reason


def _tilted_rus() -> dict[str, Any]:
    """The 6-RUS with each universal joint's first axis tilted from the crank axis (fixed in
    the crank: u + 0.3 r0 + 0.2 u x r0 at q = 0)."""
    data = _data("6rus")
    desc = description.load(ROBOTS / "6rus.toml")
    for raw, limb in zip(data["limbs"], desc.limbs):
        u, r0 = np.array(limb.base_axis), np.array(limb.arm_axis)
        raw["elbow_axis"] = list(u + 0.3 * r0 + 0.2 * np.cross(u, r0))
    return data


def test_rus_tilted_first_axis_equals_pinocchio() -> None:
    """The crank's rate then adds to the rod's spin (Omega's spin row gets a J_q term); the
    Pinocchio tree has the first revolute about the tilted axis in the crank's frame."""
    m = pipeline.build(description.from_dict(_tilted_rus(), "6rus_tilted.toml"))
    rod = m.limbs[0].bodies[1]
    assert rod.q_rate is not None and rod.spin_ratio is None
    worst = verify.compare_with_pinocchio(m, verify.PinocchioReference(m), n_states=25, seed=5)
    assert worst["position residual"] < 1e-12 and worst["velocity residual"] < 1e-12, worst
    assert worst["qddot"] < 1e-10 and worst["Xddot"] < 1e-10, worst
    err = verify.property_errors(m, n_states=10)
    assert err["Mdot - 2C skew"] < 1e-12 and err["Y theta"] < 1e-12, err
    # the comparison sees the tilt: the untilted model disagrees with this tree
    other = verify.compare_with_pinocchio(_model("6rus"), verify.PinocchioReference(m),
                                          n_states=3, seed=5)
    assert other["qddot"] > 1e-6 or other["velocity residual"] > 1e-6


def test_rus_elbow_axis_refusals() -> None:
    data = _data("6rus")
    data["limbs"][1]["elbow_axis"] = [0.0, 0.0, 0.0]
    e = _refused(data)
    assert (e.limb, e.field) == ("2", "elbow_axis")
    data = _data("delta")
    data["limbs"][1]["elbow_axis"] = [0.0, 0.0, 1.0]
    e = _refused(data)
    assert (e.limb, e.field) == ("2", "elbow_axis") and "not used" in e.reason
