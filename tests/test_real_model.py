"""The model of a real machine (issue 28: ten-parameter bodies, transmissions, friction) against
independent references: Pinocchio's constrained dynamics of a tree with the same bodies, the
actuators' reflected inertias as armatures and the friction as generalised forces; the friction
force from the description's geometry in numpy; Y theta against the compiled M, C, N and
friction; a body read with ten parameters against the same body with four; Mdot - 2C skew; the
reader's refusals; the C plant's check of a plant theta (docs/robots.md sections 1.1 and 6).
"""

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest

from prm_sync import ModelError, Status, simulate
from prm_sync.codegen import description, pipeline, verify
from prm_sync.codegen.description import DescriptionError
from prm_sync.model import Model

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "examples" / "robots"
NEW = ("3rps_geared", "6ups_screw")
#: states per robot (verify.random_states)
N_STATES = 25


def toml(name):
    with open(ROBOTS / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


@pytest.fixture(scope="module")
def models():
    """name -> (description, symbolic model), each built once (the 6-UPS in about 5 s)."""
    out = {}
    for name in NEW:
        desc = description.load(ROBOTS / f"{name}.toml")
        out[name] = (desc, pipeline.build(desc))
    return out


@pytest.fixture(scope="module")
def refs(models):
    """name -> Pinocchio reference of the symbolic model."""
    pytest.importorskip("pinocchio")
    return {name: verify.PinocchioReference(model) for name, (_, model) in models.items()}


def relative(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b))))


# --- Pinocchio -----------------------------------------------------------------------------

@pytest.mark.parametrize("name", NEW)
def test_forward_dynamics_equal_pinocchios_with_full_bodies_armature_and_friction(
        models, refs, name):
    """The generated Xddot (friction, reflected inertias, ten-parameter bodies) against the
    tree's constrained dynamics; measured 8.4e-15 (3-RPS) and 7.3e-15 (6-UPS) in qddot."""
    _, model = models[name]
    ref = refs[name]
    # the armatures are the file's rotor inertias reflected: J k^2, k = 2 pi / lead or ratio
    act = toml(name)["limb_defaults"]["actuator"]
    k = 2 * np.pi / act["lead"] if act["transmission"] == "screw" else act["ratio"]
    assert np.allclose(ref.model.armature[ref.actuated], act["rotor_inertia"] * k ** 2,
                       rtol=1e-14, atol=0)
    worst = verify.compare_with_pinocchio(model, ref, n_states=N_STATES, seed=1)
    print(name, worst)
    assert worst["position residual"] <= 1e-12 and worst["velocity residual"] <= 1e-12, worst
    assert worst["qddot"] <= 1e-10 and worst["Xddot"] <= 1e-10, worst
    # pinocchio.constraintDynamics itself (its trees have no stubs: spherical platform joints)
    worst = verify.compare_with_pinocchio(model, refs[name], n_states=3, seed=2,
                                          use_pin_dynamics=True)
    assert worst["qddot"] <= 1e-10 and worst["Xddot"] <= 1e-10, worst


def _more_armature(ref):
    arm = ref.model.armature.copy()
    arm[ref.actuated[1]] *= 1.05
    ref.model.armature = arm


def _other_product(ref):
    j = ref.model.getJointId("platform")
    body = ref.model.inertias[j]
    inertia = body.inertia.copy()
    inertia[0, 1] = inertia[1, 0] = 1.05 * inertia[0, 1]
    ref.model.inertias[j] = type(body)(body.mass, body.lever, inertia)


def _no_platform_damping(ref):
    ref._dampers = [d for d in ref._dampers if d[2] is None]


@pytest.mark.parametrize("name", NEW)
@pytest.mark.parametrize("change", (_more_armature, _other_product, _no_platform_damping))
def test_the_pinocchio_comparison_sees_a_wrong_tree(models, name, change):
    """Not vacuous: 5 % more armature on one actuator, a platform Ixy 5 % off, or the platform
    joints' damping left out, in the tree (measured in qddot: 2.8e-2 and 1.6e-2, 6.3e-4 and
    3.0e-4, 2.7e-3 and 5.1e-3 for the 3-RPS and the 6-UPS)."""
    pytest.importorskip("pinocchio")
    _, model = models[name]
    ref = verify.PinocchioReference(model)
    change(ref)
    ref.data = ref.model.createData()
    worst = verify.compare_with_pinocchio(model, ref, n_states=3, seed=1)
    assert worst["qddot"] > 1e-4 and worst["Xddot"] > 1e-4, worst


def _real(data, full=True):
    """A description with screw actuators (limb 1: a direct drive with a moving mass), damped
    passive joints and, if `full`, ten-parameter bodies with products of inertia and centres
    off the limb axis."""
    d = copy.deepcopy(data)
    ld = d["limb_defaults"]
    ld["actuator"] = {"transmission": "screw", "lead": 0.02, "rotor_inertia": 2e-5,
                      "viscous": 30.0, "coulomb": 5.0, "offset": 1.0}
    d["limbs"][0]["actuator"] = {"transmission": "direct", "moving_mass": 0.7, "viscous": 10.0}
    ld["base_damping"], ld["platform_damping"] = 0.05, 0.03
    if full:
        d["dynamics"] = {"inertial": "full"}
        I = d["platform"]["inertia"]
        d["platform"].update(com=[0.01, -0.02, 0.03], inertia=[
            *I, 0.1 * min(I), -0.05 * min(I), 0.07 * min(I)])
        for role in ("lower", "upper", "slider", "link"):
            if role in ld:
                b = ld[role]
                I = b["inertia"]
                b.update(com=[0.003, -0.002, -b["com"] if role == "upper" else b["com"]],
                         inertia=[*I, 0.0, 0.1 * I[2], -0.1 * I[2]])
    return d


def _3prs():
    """Sliders: vertical base sliders, revolute axes tangent to the base circle (the 3-RPS's
    pose), full sliders and links."""
    d = toml("3rps")
    d["limb_defaults"] = {
        "type": "PRS", "slider_axis": [0.0, 0.0, 1.0], "length": 0.55, "stroke": [-0.3, 0.5],
        "slider": {"mass": 1.5, "inertia": [0.002, 0.002, 0.003], "com": 0.02},
        "link": {"mass": 0.7, "inertia": [0.018, 0.018, 0.0003], "com": 0.25}}
    return _real(d)


def _3upu():
    """Tsai's translational 3-UPU: universal platform joints, so welded stubs in the tree and
    the platform joints' damping between the limb and the platform through the weld."""
    d = toml("3rps")
    d["coordinates"] = [{"name": c, "unit": "m", "range": r, "home": h} for c, r, h in (
        ("x", [-0.05, 0.05], 0.0), ("y", [-0.05, 0.05], 0.0), ("z", [0.5, 0.7], 0.6))]
    d["pose"] = {"position": ["x", "y", "z"],
                 "matrix": [["1", "0", "0"], ["0", "1", "0"], ["0", "0", "1"]]}
    d["limb_defaults"]["type"] = "UPU"
    for limb in d["limbs"]:
        limb["platform_axis"] = dict(limb["base_axis"])
    return _real(d)


def _6sps():
    """Spherical base joints, axisymmetric bodies (four parameters): the damping of the limb's
    angular velocity without its spin (the zero-spin convention)."""
    d = toml("6ups")
    for limb in d["limbs"]:
        limb["type"] = "SPS"
        del limb["base_axis"]
    d["limb_defaults"]["lower"]["inertia"] = [0.02, 0.02, 0.001]
    d["limb_defaults"]["upper"]["inertia"] = [0.012, 0.012, 0.0005]
    return _real(d, full=False)


@pytest.mark.parametrize("make", (_3prs, _3upu, _6sps))
def test_the_rest_of_the_joint_library_with_real_actuators_matches_pinocchio(make):
    """Sliders, welded stubs and SPS limbs with the new terms (measured 4.6e-15, 3.5e-15 and
    3.8e-13 in qddot: the 6-SPS's includes the spin accelerations about its small Izz; Xddot
    4.6e-15, 2.3e-15, 4.7e-15)."""
    pytest.importorskip("pinocchio")
    model = pipeline.build(description.from_dict(make(), make.__name__),
                           only=("forward_dynamics", "jacobian", "inverse_kinematics"))
    ref = verify.PinocchioReference(model)
    worst = verify.compare_with_pinocchio(model, ref, n_states=5)
    print(make.__name__, worst)
    assert worst["position residual"] <= 1e-12 and worst["velocity residual"] <= 1e-12, worst
    assert worst["qddot"] <= 1e-10 and worst["Xddot"] <= 1e-10, worst
    _no_platform_damping(ref)  # the stubs' (through the weld) and the SPS's are seen
    assert verify.compare_with_pinocchio(model, ref, n_states=2)["Xddot"] > 1e-4


# --- the friction force from the geometry (numpy) ------------------------------------------

def _rot(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    R = np.eye(3, dtype=complex)
    R[i, i] = R[j, j] = c
    R[i, j], R[j, i] = -s, s
    return R


def pose_3rps(X):
    """p, R of the 3-RPS from the closed form of its description's comment (r_a = 0.15)."""
    z, a, b = X
    r_a = 0.15
    g = np.arctan(-np.sin(a) * np.sin(b) / (np.cos(a) + np.cos(b)))  # cos a + cos b > 0
    p = np.array([r_a / 2 * (np.sin(a) * np.sin(b) * np.sin(g)
                             + (np.cos(b) - np.cos(a)) * np.cos(g)),
                  r_a * np.sin(g) * np.cos(b), z])
    return p, _rot("x", a) @ _rot("y", b) @ _rot("z", g)


def pose_6ups(X):
    """p, R of the 6-UPS: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    x, y, z, roll, pitch, yaw = X
    return np.array([x, y, z]), _rot("z", yaw) @ _rot("y", pitch) @ _rot("x", roll)


POSES = {"3rps_geared": pose_3rps, "6ups_screw": pose_6ups}
H = 1e-30  # complex step: derivatives to rounding


def _limb_vectors(desc, pose, X):
    p, R = pose(X)
    return [p + R @ np.array(limb.platform) - np.array(limb.base) for limb in desc.limbs], R


def _rates(desc, pose, X, Xdot):
    """Per limb (d, d_dot, s, s_dot), and the platform's omega, by complex steps along Xdot."""
    Xc = np.asarray(X, complex) + 1j * H * np.asarray(Xdot, float)
    Ls, R = _limb_vectors(desc, pose, Xc)
    out = []
    for L in Ls:
        d = np.sqrt(np.sum(L * L))  # not abs: analytic in the step
        s = L / d
        out.append((d.real, d.imag / H, s.real, s.imag / H))
    Rdot = R.imag / H
    W = Rdot @ R.real.T
    return out, np.array([W[2, 1], W[0, 2], W[1, 0]])


def friction_numpy(desc, name, X, Xdot):
    """J0^T f of the actuators plus sum b J_rel^T J_rel Xdot of the passive joints, from the
    description's geometry: f = Fv qdot + Fc sign(qdot) + Fo with q the limb lengths, and
    omega_rel the limb's angular velocity (a revolute: about its axis u; a universal joint:
    about u and the second axis, normal to u and the limb) against the base and the platform."""
    pose, n = POSES[name], desc.n_x
    X = np.asarray(X, float)
    J0 = np.array([[r[1] for r in _rates(desc, pose, X, e)[0]] for e in np.eye(n)]).T
    qdot = np.array([r[1] for r in _rates(desc, pose, X, Xdot)[0]])
    f = np.array([a.viscous * qd + a.coulomb * np.sign(qd) + a.offset
                  for a, qd in zip(desc.actuators(), qdot)])
    force = J0.T @ f

    def omegas(v):
        """omega_rel of every passive joint: linear in v."""
        limbs, w_p = _rates(desc, pose, X, v)
        out = []
        for limb, (_, _, s, sdot) in zip(desc.limbs, limbs):
            u = np.array(limb.base_axis)
            us = np.cross(u, s)
            if limb.type.base == "R":
                w = (us @ sdot) / (us @ us) * u
            else:  # U: w = a u + b n, n normal to u and s, with w x s = sdot
                n_ = us / np.linalg.norm(us)
                A = np.column_stack([np.cross(u, s), np.cross(n_, s)])
                w = np.column_stack([u, n_]) @ np.linalg.lstsq(A, sdot, rcond=None)[0]
            out += [w, w - w_p]
        return out

    J_rel = [np.column_stack(cols) for cols in zip(*(omegas(e) for e in np.eye(n)))]
    b = [v for limb in desc.limbs for v in limb.damping]
    for b_k, J in zip(b, J_rel):
        force = force + b_k * J.T @ (J @ Xdot)
    return force


def model_friction(model, X, Xdot, theta):
    """The generated friction: what the bias h = C Xdot + N + friction adds."""
    h = np.array(model["bias"](X, Xdot, theta, np.zeros(6)), float).ravel()
    C = np.array(model["coriolis"](X, Xdot, theta), float)
    N = np.array(model["gravity"](X, theta, np.zeros(6)), float).ravel()
    return h - C @ Xdot - N


@pytest.mark.parametrize("name", NEW)
def test_friction_equals_numpy_from_the_geometry(models, name):
    """Measured 2.8e-15 (3-RPS) and 1.2e-15 (6-UPS), relative to the largest friction force."""
    desc, model = models[name]
    th = desc.theta()
    worst = 0.0
    X, V, _, _ = verify.random_states(desc, N_STATES, 5)
    for x, v in zip(X, V):
        # the limbs reach the platform points (the numpy pose is the description's)
        d = np.array([r[0] for r in _rates(desc, POSES[name], x, v)[0]])
        q = np.array(model["inverse_kinematics"](x)[0], float).ravel()
        assert np.allclose(d, q, rtol=0, atol=1e-12), (d, q)
        ref = friction_numpy(desc, name, x, v)
        got = model_friction(model, x, v, th)
        worst = max(worst, np.max(np.abs(got - ref)) / np.max(np.abs(ref)))
    print(name, worst)
    assert worst <= 1e-12
    # At rest: the offsets only (sign(0) = 0)
    x = X[0]
    ref = friction_numpy(desc, name, x, np.zeros(desc.n_x))
    assert relative(model_friction(model, x, np.zeros(desc.n_x), th), ref) <= 1e-12
    assert (np.max(np.abs(ref)) > 0) == any(a.offset for a in desc.actuators())


# --- the compiled 3-RPS: Y theta, the plant's check ------------------------------------------

@pytest.fixture(scope="module")
def geared():
    from example_robots import robot

    return robot("3rps_geared")


def test_y_theta_of_the_compiled_model(geared, models):
    """Y theta = M a_r + C v_r + N + the friction of Xdot (numpy's), with the compiled
    Model's kernels; the bias is C Xdot + N + friction (measured 1.4e-14 and 5.8e-15)."""
    cfg, model, _ = geared
    desc, _ = models["3rps_geared"]
    th = model.theta
    assert np.array_equal(th, desc.theta())
    worst_y = worst_h = 0.0
    for x, v, vr, ar in zip(*verify.random_states(desc, N_STATES, 7)):
        Y = model.regressor(x, v, vr, ar)
        M, C, N = model.mass_matrix(x), model.coriolis(x, v), model.gravity(x)
        fric = friction_numpy(desc, "3rps_geared", x, v)
        worst_y = max(worst_y, relative(Y @ th, M @ ar + C @ vr + N + fric))
        worst_h = max(worst_h, relative(model.bias(x, v), C @ v + N + fric))
    print(worst_y, worst_h)
    assert worst_y <= 1e-12 and worst_h <= 1e-12


def _pseudo_inertia(pi):
    """[[tr(I)/2 1 - I, h], [h^T, m]] of (m, h, Ixx, Ixy, Iyy, Ixz, Iyz, Izz)."""
    m, hx, hy, hz, xx, xy, yy, xz, yz, zz = pi
    inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    return np.block([[0.5 * np.trace(inertia) * np.eye(3) - inertia,
                      np.array([[hx], [hy], [hz]])], [np.array([[hx, hy, hz, m]])]])


def test_the_c_plant_refuses_a_non_physical_theta(geared):
    """A full body whose first moment no mass distribution has (positive mass, the inertia
    about its origin as given: its pseudo-inertia indefinite) and a negative viscous friction
    are refused by C with PRM_ERR_DOMAIN; the nominal theta runs."""
    cfg, model, _ = geared
    names = list(model.library.meta.THETA_NAMES)  # the compiled model's
    nominal = model.theta.copy()
    assert simulate(model=Model(cfg, library=model.library, theta=nominal),
                    duration=0.01).ok
    start = names.index("m_lower_1")
    bad = nominal.copy()
    bad[names.index("mz_lower_1")] *= 1.5  # the centre 1.5 times as far, the same I_o
    assert bad[start] > 0
    assert np.linalg.eigvalsh(_pseudo_inertia(bad[start:start + 10]))[0] < 0
    assert np.linalg.eigvalsh(_pseudo_inertia(nominal[start:start + 10]))[0] > 0
    viscous = nominal.copy()
    viscous[names.index("Fv_2")] = -1.0
    for theta, name in ((bad, "m_lower_1 .. Izz_lower_1"), (viscous, "Fv_2")):
        # Python refuses it where it is given, naming the parameter ...
        with pytest.raises(ModelError, match=rf"theta: not a physical plant: {name}.*"
                           "PRM_ERR_DOMAIN") as err:
            Model(cfg, library=model.library, theta=theta)
        assert err.value.status == Status.ERR_DOMAIN
        # ... and the C refuses it too (written into the C model behind Python's back)
        plant = Model(cfg, library=model.library, theta=nominal)
        for i, v in enumerate(theta):
            plant.c_model.theta[i] = float(v)
        with pytest.raises(ModelError, match="PRM_ERR_DOMAIN"):
            simulate(model=plant, duration=0.01)


# --- ten parameters against four --------------------------------------------------------------

FNS = ("mass_matrix", "coriolis", "gravity", "regressor")


@pytest.mark.parametrize("name", ("3rps", "6ups"))
def test_a_body_read_with_ten_parameters_is_the_same_body(name):
    """The 3-RPS and the 6-UPS read with [dynamics] inertial = "full": the same M, C, N and
    Y theta as with four parameters per body (measured 5.6e-16 and 3.4e-15), in the body form
    of C (the ten-parameter reading takes the Christoffel C by default, pipeline.needs_
    christoffel: it differs from the body form's by a skew S with S(Xdot) Xdot = 0)."""
    data = toml(name)
    models = {}
    for kind in ("principal", "full"):
        d = copy.deepcopy(data)
        d["dynamics"] = {"inertial": kind}
        desc = description.from_dict(d, f"{name}.toml")
        models[kind] = (desc, pipeline.build(desc, only=FNS, christoffel=False))
    (dp, mp), (df, mf) = models["principal"], models["full"]
    assert (dp.theta().size, df.theta().size) == (4 * (1 + 2 * dp.n_q), 10 * (1 + 2 * dp.n_q))
    tp, tf = dp.theta(), df.theta()
    worst = 0.0
    for x, v, vr, ar in zip(*verify.random_states(dp, 10, 3)):
        for f in ("mass_matrix", "coriolis", "gravity"):
            args = {"mass_matrix": (x,), "coriolis": (x, v), "gravity": (x,)}[f]
            extra = (np.zeros(6),) if f == "gravity" else ()
            a = np.array(mp[f](*args, tp, *extra), float)
            b = np.array(mf[f](*args, tf, *extra), float)
            worst = max(worst, relative(b, a))
        ya = np.array(mp["regressor"](x, v, vr, ar), float) @ tp
        yb = np.array(mf["regressor"](x, v, vr, ar), float) @ tf
        worst = max(worst, relative(yb, ya))
    print(name, worst)
    assert worst <= 1e-12


# --- properties ------------------------------------------------------------------------------

@pytest.mark.parametrize("name", NEW)
def test_model_properties(models, name):
    """Mdot - 2C skew, M positive definite, Y theta (random theta within +-50 %; measured
    8.0e-15 and 2.0e-15 in the skew, 2.1e-14 and 1.0e-15 in Y theta)."""
    _, model = models[name]
    errors = verify.property_errors(model, n_states=10)
    print(name, errors)
    assert errors["Mdot - 2C skew"] <= 1e-12, errors
    assert errors["M asymmetry"] == 0.0, errors
    assert errors["M min eig / max eig"] > 0, errors
    assert errors["Y theta"] <= 1e-12, errors


# --- refused descriptions --------------------------------------------------------------------

def _limb(data, i, **keys):
    d = copy.deepcopy(data)
    d["limbs"][i].update(keys)
    return d


def _sps_full():
    d = toml("6ups")
    d["limb_defaults"]["type"] = "SPS"
    for limb in d["limbs"]:
        limb.pop("base_axis", None)
    d["limbs"][2]["upper"] = {**d["limb_defaults"]["upper"], "parameters": "full"}
    return d


def _platform(**keys):
    d = toml("3rps_geared")
    d["platform"].update(keys)
    return d


G = toml("3rps_geared")
GEAR = G["limb_defaults"]["actuator"]
REFUSED = {
    "unknown transmission": (
        _limb(G, 0, actuator={"transmission": "scew"}),
        r"limb '1': field 'actuator.transmission' = 'scew': unknown transmission; did you mean "
        r"'screw'\? \(known: direct, screw, gear\)"),
    "screw without lead": (
        _limb(G, 1, actuator={"transmission": "screw"}),
        r"limb '2': field 'actuator.lead': missing: a screw transmission needs it"),
    "lead on a gear": (
        _limb(G, 2, actuator={**GEAR, "lead": 0.01}),
        r"limb '3': field 'actuator.lead' = 0.01: not used by a gear transmission"),
    "negative viscous friction": (
        _limb(G, 1, actuator={**GEAR, "viscous": -1.0}),
        r"limb '2': field 'actuator.viscous' = -1.0: must be non-negative"),
    "rotor inertia on a direct drive": (
        _limb(G, 0, actuator={"transmission": "direct", "rotor_inertia": 1e-5}),
        r"limb '1': field 'actuator.rotor_inertia': a direct drive has no rotor"),
    "an SPS body with ten parameters": (
        _sps_full(),
        r"limb '3': field 'upper.parameters': an SPS body is symmetric .* four parameters"),
    "a tensor not positive definite": (
        _platform(inertia=[[0.04, 0.05, 0.0], [0.05, 0.042, 0.0], [0.0, 0.0, 0.07]]),
        r"field 'platform.inertia' = .*: the inertia tensor must be positive definite"),
    "products with principal parameters": (
        _limb(G, 1, upper={"mass": 0.6, "inertia": [0.01, 0.01, 0.0002, 0.0, 0.0, 1e-5],
                           "com": 0.16, "parameters": "principal"}),
        r"limb '2': field 'upper.parameters' = 'principal': a body with products of inertia "
        r"needs \"full\""),
    "a tensor not symmetric": (
        _platform(inertia=[[0.04, 0.002, -0.001], [0.0021, 0.042, 0.0015],
                           [-0.001, 0.0015, 0.07]]),
        r"field 'platform.inertia' = .*: an inertia tensor must be symmetric"),
    "a misspelt inertial": (
        {**G, "dynamics": {"inertial": "fuul"}},
        r"field 'dynamics.inertial' = 'fuul': expected \"principal\" .* or \"full\""),
}


@pytest.mark.parametrize("case", REFUSED)
def test_a_bad_real_model_description_is_refused_naming_the_field(case):
    data, message = REFUSED[case]
    with pytest.raises(DescriptionError, match=r"^bad\.toml: " + message):
        description.from_dict(data, "bad.toml")


def test_the_model_command_lists_the_actuators(geared, capsys):
    """`prm-sync model` prints each actuator's transmission and parameters and the bodies
    with ten parameters, from the compiled model (the file's values, read independently)."""
    from prm_sync.cli import main

    cfg, model, _ = geared
    assert main(["model", "--config", cfg.source, "--library", model.library.origin]) == 0
    out = capsys.readouterr().out
    act = toml("3rps_geared")["limb_defaults"]["actuator"]
    for limb in ("1", "2", "3"):
        assert (f"limb {limb}: gear, k = {act['ratio']:g}  Ia = {act['rotor_inertia']:g}  "
                f"Fv = {act['viscous']:g}  Fc = {act['coulomb']:g}") in out
    assert "bodies with ten inertial parameters: platform, lower_1, upper_1" in out
