"""prm-sync export-model: the MJCF in MuJoCo and the URDF in Pinocchio against the generated model.

MuJoCo: at 25 workspace states with random velocities and actuator forces, (1) the exported
model's own quantities (MuJoCo's mass matrix, bias, passive and actuator forces, the closures'
site Jacobians and their velocity-product accelerations) solved as hard constraints equal the
generated forward dynamics; (2) MuJoCo's solver itself, moving fast (its frictionloss sliding)
and at rest (its frictionloss off), agrees to its softness, and the softness extrapolated to
zero agrees much closer. URDF: Pinocchio's model has the description's masses, the home pose's
frames, and pin.constraintDynamics with the sidecar's closures equals the generated model.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from prm_sync import config
from prm_sync.codegen import description, pipeline
from prm_sync.codegen.closure import workspace_states
from prm_sync.codegen.export_model import Tree, mjcf, urdf

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "examples" / "robots"
_MODELS: dict[str, tuple] = {}


def robot(name: str) -> tuple:
    """(description, model with forward_dynamics and jacobian, Tree)."""
    if name not in _MODELS:
        desc = (description.from_config(config.load()) if name == "2rpu_2spr"
                else description.load(ROBOTS / f"{name}.toml"))
        model = pipeline.build(desc, only=("forward_dynamics", "jacobian"))
        _MODELS[name] = (desc, model, Tree(model))
    return _MODELS[name]


def states(desc, n=25, seed=1):
    """(X, Xdot, tau_a) at n workspace states."""
    rng = np.random.default_rng(seed)
    for x in workspace_states(desc, n, seed):
        yield x, rng.normal(scale=0.3, size=desc.n_x), rng.normal(scale=30.0, size=desc.n_q)


def generated(model, desc, x, xd, tau):
    J0 = np.array(model["jacobian"](x), float)
    return np.array(model["forward_dynamics"](x, xd, J0.T @ tau, desc.theta(), np.zeros(6)),
                    float).ravel()


# --------------------------------------------------------------------------------------------
# MJCF in MuJoCo

def _mj(tree):
    mujoco = pytest.importorskip("mujoco")
    m = mujoco.MjModel.from_xml_string(mjcf(tree))
    return mujoco, m, mujoco.MjData(m)


def _set(m, d, tree, x, xd, tau):
    qpos, qvel, _ = tree.mujoco_state(x, xd)
    for name, qp in qpos.items():
        j = m.joint(name)
        d.qpos[m.jnt_qposadr[j.id]: m.jnt_qposadr[j.id] + qp.size] = qp
        d.qvel[m.jnt_dofadr[j.id]: m.jnt_dofadr[j.id] + qvel[name].size] = qvel[name]
    d.ctrl[:] = tau / m.actuator_gear[:, 0]


def _task(m, tree, x, xd, qacc):
    """Xddot from the platform's free-joint acceleration."""
    joints, J, bias = tree.velocity_map(x, xd)
    assert joints[0][0] == "platform_free"
    a = qacc[m.jnt_dofadr[m.joint("platform_free").id]:][:6]
    return np.linalg.lstsq(J[:6], a - bias[:6], rcond=None)[0]


def _hard(mujoco, m, d, tree):
    """qacc of the exported model with its closures rigid: MuJoCo's M, qfrc_smooth (bias,
    damping, actuators), frictionloss as the plant's -Fc sign(qdot), the closures' site
    Jacobians and velocity-product accelerations (mj_objectAcceleration at qacc = 0)."""
    nv = m.nv
    M = np.zeros((nv, nv))
    mujoco.mj_fullM(m, d, M)
    f = d.qfrc_smooth.copy() - m.dof_frictionloss * np.sign(d.qvel)
    d2 = mujoco.MjData(m)
    d2.qpos[:], d2.qvel[:] = d.qpos, d.qvel
    mujoco.mj_forward(m, d2)
    d2.qacc[:] = 0.0
    mujoco.mj_rnePostConstraint(m, d2)
    rows, drift = [], []
    for c in tree.closures:
        jac, acc = [], []
        for s in (c.site1, c.site2):
            sid = m.site(s.name).id
            jp, jr = np.zeros((3, nv)), np.zeros((3, nv))
            mujoco.mj_jacSite(m, d, jp, jr, sid)
            a = np.zeros(6)
            mujoco.mj_objectAcceleration(m, d2, mujoco.mjtObj.mjOBJ_SITE, sid, a, 0)
            jac.append((jp, jr))
            acc.append(a)
        rows.append(jac[0][0] - jac[1][0])
        drift.append(acc[0][3:] - acc[1][3:])
        if c.kind == "weld":
            rows.append(jac[0][1] - jac[1][1])
            drift.append(acc[0][:3] - acc[1][:3])
    J, g = np.vstack(rows), np.concatenate(drift)
    _, S, Vt = np.linalg.svd(J)
    Z = Vt[int(np.sum(S > 1e-10 * S[0])):].T
    a_p = -np.linalg.pinv(J, rcond=1e-10) @ g
    return a_p + Z @ np.linalg.solve(Z.T @ M @ Z, Z.T @ (f - M @ a_p))


MJ_ROBOTS = ["3rps", "6ups", "3rps_geared", "6ups_screw", "2rpu_2spr", "6rss", "delta",
             "fivebar", "4rrr", "6rus"]


@pytest.mark.parametrize("name", MJ_ROBOTS)
def test_mjcf_closures_hold_at_mapped_states(name):
    """The inverse kinematics puts every closure together (positions and velocities)."""
    desc, _, tree = robot(name)
    mujoco, m, d = _mj(tree)
    worst = 0.0
    for x, xd, tau in states(desc, 10):
        _set(m, d, tree, x, xd, tau)
        mujoco.mj_forward(m, d)
        eq = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        worst = max(worst, np.abs(d.efc_pos[eq]).max(), np.abs(d.efc_vel[eq]).max())
    assert worst < 1e-12


@pytest.mark.parametrize("name", MJ_ROBOTS)
def test_mjcf_dynamics_equal_the_generated_model(name):
    desc, model, tree = robot(name)
    mujoco, m, d = _mj(tree)
    worst = {"hard": 0.0, "solver": 0.0, "extrapolated": 0.0}
    eps = [(1 - dd) / dd for dd in (0.999, 0.9999)]
    off = int(mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS)

    def solver(x, xd, tau, xdd):
        """MuJoCo's own solver at two softnesses, and extrapolated to none."""
        out = []
        for dd in (0.999, 0.9999):
            m.eq_solimp[:, :2] = dd
            mujoco.mj_forward(m, d)
            out.append(_task(m, tree, x, xd, d.qacc))
        ext = (eps[0] * out[1] - eps[1] * out[0]) / (eps[0] - eps[1])  # linear in eps -> 0
        scale = np.abs(xdd).max()
        worst["solver"] = max(worst["solver"], np.abs(out[1] - xdd).max() / scale)
        worst["extrapolated"] = max(worst["extrapolated"], np.abs(ext - xdd).max() / scale)

    for x, xd, tau in states(desc):
        xdd = generated(model, desc, x, xd, tau)
        _set(m, d, tree, x, xd, tau)
        mujoco.mj_forward(m, d)
        err = np.abs(_task(m, tree, x, xd, _hard(mujoco, m, d, tree)) - xdd).max()
        worst["hard"] = max(worst["hard"], err / np.abs(xdd).max())
        # MuJoCo's solver moving fast (its frictionloss then slides: -Fc sign(qdot)) ...
        fast = 10.0 * xd
        _set(m, d, tree, x, fast, tau)
        solver(x, fast, tau, generated(model, desc, x, fast, tau))
        # ... and at rest, its frictionloss (static friction there) off: the plant's
        # Coulomb term sign(0) Fc is zero
        zero = np.zeros(desc.n_x)
        _set(m, d, tree, x, zero, tau)
        m.opt.disableflags |= off
        solver(x, zero, tau, generated(model, desc, x, zero, tau))
        m.opt.disableflags &= ~off
    print(name, worst)
    assert worst["hard"] < 1e-11
    # the over-constrained 2RPU-2SPR: its redundant welds share the softness unevenly
    soft, extrapolated = (2e-2, 1e-3) if name == "2rpu_2spr" else (1e-3, 5e-5)
    assert worst["solver"] < soft
    assert worst["extrapolated"] < extrapolated
    assert worst["extrapolated"] < 0.1 * worst["solver"]


def test_mjcf_check_fails_for_a_wrong_export():
    """The hard comparison sees a 1 % error in one body's mass and a dropped damping."""
    desc, model, tree = robot("3rps_geared")
    mujoco, m, d = _mj(tree)
    x, xd, tau = next(states(desc))
    xdd = generated(model, desc, x, xd, tau)
    for change in ("mass", "damping"):
        mm = mujoco.MjModel.from_xml_string(mjcf(tree))
        if change == "mass":
            mm.body_mass[mm.body("lower_1").id] *= 1.01
        else:
            mm.dof_damping[mm.jnt_dofadr[mm.joint("base_1").id]] = 0.0
        dd = mujoco.MjData(mm)
        _set(mm, dd, tree, x, xd, tau)
        mujoco.mj_forward(mm, dd)
        err = np.abs(_task(mm, tree, x, xd, _hard(mujoco, mm, dd, tree)) - xdd).max()
        assert err / np.abs(xdd).max() > 1e-6, change


def test_mjcf_carries_the_actuators_and_friction():
    """gear = the ratio, armature Ia k^2, damping Fv, frictionloss Fc, bias -Fo / k, from the
    description file read independently here."""
    import tomllib

    mujoco = pytest.importorskip("mujoco")
    desc, _, tree = robot("3rps_geared")
    a = tomllib.loads((ROBOTS / "3rps_geared.toml").read_text())["limb_defaults"]["actuator"]
    m = mujoco.MjModel.from_xml_string(mjcf(tree))
    for limb in desc.limbs:
        act = m.actuator(f"motor_{limb.name}")
        dof = m.jnt_dofadr[m.joint(f"actuated_{limb.name}").id]
        assert act.gear[0] == a["ratio"]
        assert m.dof_armature[dof] == pytest.approx(a["rotor_inertia"] * a["ratio"] ** 2)
        assert m.dof_damping[dof] == a["viscous"]
        assert m.dof_frictionloss[dof] == a["coulomb"]
        assert act.biasprm[0] == pytest.approx(-a["offset"] / a["ratio"])


def test_names_are_escaped():
    """A robot name with XML's special characters is data in both formats."""
    import dataclasses
    import xml.etree.ElementTree as ET

    desc, _, tree = robot("3rps")
    evil = 'x" /><evil a="&<'
    tree.desc = dataclasses.replace(desc, name=evil)
    try:
        assert ET.fromstring(mjcf(tree)).get("model") == evil
        assert ET.fromstring(urdf(tree)[0].split("\n", 1)[1]).get("name") == evil
    finally:
        tree.desc = desc


# --------------------------------------------------------------------------------------------
# URDF in Pinocchio

def _urdf(name, tmp_path):
    pytest.importorskip("pinocchio")
    from prm_sync.urdf_closures import load

    desc, model, tree = robot(name)
    text, side = urdf(tree)
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    path.with_suffix(".closures.json").write_text(json.dumps(side))
    return desc, model, tree, load(path)


URDF_ROBOTS = ["3rps", "6ups", "3rps_geared", "6rss", "2rpu_2spr"]


@pytest.mark.parametrize("name", URDF_ROBOTS)
def test_urdf_masses_inertias_and_home_frames(name, tmp_path):
    import pinocchio as pin

    desc, _, tree, robot_ = _urdf(name, tmp_path)
    pm = robot_.model
    bodies = [desc.platform, *(b for limb in desc.limbs for b in limb.bodies)]
    total = sum(b.mass for b in bodies)
    assert sum(I.mass for I in pm.inertias) == pytest.approx(total, rel=1e-12)
    for b in bodies[1:]:  # each limb body's mass and its rotational inertia's invariants
        I = pm.inertias[pm.frames[pm.getFrameId(b.name)].parentJoint]
        assert I.mass == pytest.approx(b.mass, rel=1e-12)
        (Ixx, Iyy, Izz), (Ixy, Ixz, Iyz) = b.inertia, b.products
        I_c = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
        assert np.linalg.eigvalsh(I.inertia) == pytest.approx(np.linalg.eigvalsh(I_c),
                                                              rel=1e-9, abs=1e-15)
    # home pose: the limbs' base joints where the description puts them, the closures shut
    q, _, _ = tree.pinocchio_state(desc.home(), np.zeros(desc.n_x))
    qv = pin.neutral(pm)
    for jname, val in q.items():
        j = pm.joints[pm.getJointId(jname)]
        qv[j.idx_q: j.idx_q + j.nq] = val
    data = pm.createData()
    pin.framesForwardKinematics(pm, data, qv)
    for limb in desc.limbs:
        first = limb.bodies[0].name
        if not limb.type.slider:
            assert data.oMf[pm.getFrameId(first)].translation == pytest.approx(
                np.array(limb.base), abs=1e-14)
    for c in robot_.constraints:
        M1 = data.oMi[c.joint1_id] * c.joint1_placement
        M2 = data.oMi[c.joint2_id] * c.joint2_placement
        assert np.abs(M1.translation - M2.translation).max() < 1e-14


@pytest.mark.parametrize("name", URDF_ROBOTS)
def test_urdf_constraint_dynamics_equal_the_generated_model(name, tmp_path):
    import pinocchio as pin

    desc, model, tree, robot_ = _urdf(name, tmp_path)
    pm = robot_.model
    models = robot_.constraints
    datas = pin.StdVec_RigidConstraintData()
    for cm in models:
        datas.append(cm.createData())
    data = pm.createData()
    pin.initConstraintDynamics(pm, data, models, datas)
    prox = pin.ProximalSettings(1e-14, 1e-10, 100)
    free = pm.joints[pm.getJointId("platform_free")]
    pose = ca.Function("pose", [model.X], [model.p, model.R])
    R0 = np.array(pose(desc.home())[1], float)
    worst = 0.0
    for x, xd, tau in states(desc):
        xdd = generated(model, desc, x, xd, tau)
        q, v, _ = tree.pinocchio_state(x, xd)
        qv, vv = pin.neutral(pm), np.zeros(pm.nv)
        for jname in q:
            j = pm.joints[pm.getJointId(jname)]
            qv[j.idx_q: j.idx_q + j.nq] = q[jname]
            vv[j.idx_v: j.idx_v + j.nv] = v[jname]
        t = np.zeros(pm.nv)
        t[robot_.actuated()] = tau
        t += robot_.passive_forces(qv, vv)
        # the kinematics: the platform where the model puts it, every closure shut
        kin = pm.createData()
        pin.forwardKinematics(pm, kin, qv)
        p, R = (np.array(o, float) for o in pose(x))
        M_p = kin.oMi[pm.getJointId("platform_free")]
        assert np.abs(M_p.translation - p.ravel()).max() < 1e-14
        assert np.abs(M_p.rotation - R @ R0.T).max() < 1e-14
        for c in models:
            M1 = kin.oMi[c.joint1_id] * c.joint1_placement
            M2 = kin.oMi[c.joint2_id] * c.joint2_placement
            assert np.abs(M1.translation - M2.translation).max() < 1e-13
        a = pin.constraintDynamics(pm, data, qv, vv, t, models, datas, prox)
        joints, J, bias = tree.velocity_map(x, xd, "pinocchio")
        assert joints[0][0] == "platform_free"
        x_pin = np.linalg.lstsq(J[:6], a[free.idx_v: free.idx_v + 6] - bias[:6], rcond=None)[0]
        worst = max(worst, np.abs(x_pin - xdd).max() / np.abs(xdd).max())
    print(name, worst)
    assert worst < 1e-8


# --------------------------------------------------------------------------------------------
# The command

@pytest.mark.parametrize("fmt", ["mjcf", "urdf"])
def test_cli_writes_every_example(fmt, tmp_path):
    sources = sorted(p for p in ROBOTS.glob("*.toml")
                     if "coordinates" in p.read_text() and "sweep" not in p.name)
    assert len(sources) >= 5
    for src in sources[:3] + [ROBOTS / "3rps_geared_config.toml"]:
        out = tmp_path / f"{src.stem}.{'xml' if fmt == 'mjcf' else 'urdf'}"
        r = subprocess.run([sys.executable, "-m", "prm_sync", "export-model", str(src),
                            "--format", fmt, "--out", str(out)], capture_output=True,
                           text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        text = out.read_text()
        assert text.count("<joint") >= 3
        if fmt == "urdf":
            side = json.loads(out.with_suffix(".closures.json").read_text())
            assert side["closures"] and side["urdf"] == out.name
        else:
            assert re.search(r"<(connect|weld) ", text)


def test_cli_refuses_bad_input(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\ncoordinates = 3\n')
    for args in (["export-model", str(bad), "--format", "mjcf", "--out", str(tmp_path / "a")],
                 ["export-model", "--format", "sdf", "--out", str(tmp_path / "a")]):
        r = subprocess.run([sys.executable, "-m", "prm_sync", *args], capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 2
        assert ("bad.toml" in r.stderr and "coordinates" in r.stderr) or "--format" in r.stderr


def test_damping_of_a_rotary_limb_is_refused():
    """The formats would need its law on the elbow joints: refused, naming the limb."""
    import dataclasses

    from prm_sync.codegen.export_model import ExportError

    desc = description.load(ROBOTS / "6rss.toml")
    limbs = list(desc.limbs)
    limbs[2] = dataclasses.replace(limbs[2], damping=(0.01, 0.0))
    damped = dataclasses.replace(desc, limbs=tuple(limbs))
    with pytest.raises(ExportError, match=f"limb '{limbs[2].name}'"):
        Tree(pipeline.build(damped, only=(), check=False))
