"""The rotary example robots of issue 29 compiled (tests/example_robots.py): the Delta, the
6-RUS, the planar five-bar and the redundantly actuated 4-RRR. Their closed loops against the
numpy loop are tests/test_robot_loops.py's; here: the pose's margins against a numpy model
written from the description (the crank's circle against the rod's sphere, the crank angle
in closed form, the passive joints' cones and ranges), PRM_ERR_NO_SOLUTION and
PRM_ERR_JOINT_LIMIT naming the limb from the Model and from a simulation whose trajectory
leaves the reachable set, identification of the Delta's base parameters from the simulator's
exact log, and a small sweep of the Delta.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from example_robots import robot

from prm_sync import Model, ModelError, simulate
from prm_sync.codegen import description
from prm_sync.errors import Status

ROBOTS = ("delta", "6rus", "fivebar", "4rrr")
#: Poses drawn within home +- this many widths of the workspace box (the 4-RRR's box is
#: small against its reach)
DRAW = {"4rrr": 4.0}


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by angle about a unit axis (Rodrigues)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _pose(name: str, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """p and R of the robot's coordinates, from its description's [pose]."""
    z = np.array([0.0, 0.0, 1.0])
    if name == "delta":
        return np.array(X[:3]), np.eye(3)
    if name == "fivebar":
        return np.array([X[0], X[1], 0.0]), np.eye(3)
    if name == "4rrr":
        return np.array([X[0], X[1], 0.0]), _rot(z, X[2])
    x, y, zz, roll, pitch, yaw = X  # 6-RUS: Rz(yaw) Ry(pitch) Rx(roll)
    return np.array([x, y, zz]), (_rot(z, yaw) @ _rot(np.array([0.0, 1, 0]), pitch)
                                  @ _rot(np.array([1.0, 0, 0]), roll))


class Numpy:
    """The limbs' kinematics written from the description: limb i's crank turns about u by q
    from r0 (arm_axis), its elbow E = b + arm R_u(q) r0 at the rod's length from the platform
    point P = p + R c (the Delta's: the midpoints of its parallelogram's rod ends)."""

    def __init__(self, name: str, model: Model) -> None:
        cfg = model.config
        self.name, self.desc = name, description.for_config(cfg)
        self.home = np.array(self.desc.home())
        self.q_home = model.inverse_kinematics(self.home)[0]
        # the branch: which root of the closed form the description's working mode is at home
        self.sign = [min((1.0, -1.0), key=lambda g: abs(math.remainder(
            self.crank(i, self.home, g) - q, 2 * math.pi))) for i, q in enumerate(self.q_home)]
        self.d_home = [self.direction(i, self.home, q) for i, q in enumerate(self.q_home)]

    def point(self, i: int, X: np.ndarray) -> np.ndarray:
        p, R = _pose(self.name, X)
        return p + R @ np.array(self.desc.limbs[i].platform)

    def reaches(self, i: int, X: np.ndarray) -> bool:
        """A point of the crank's circle at the rod's length from P."""
        limb = self.desc.limbs[i]
        d = self.point(i, X) - np.array(limb.base)
        u = np.array(limb.base_axis)
        h = d @ u
        rho = np.linalg.norm(d - h * u)
        return bool((rho - limb.arm) ** 2 + h * h <= limb.length ** 2
                    <= (rho + limb.arm) ** 2 + h * h)

    def crank(self, i: int, X: np.ndarray, sign: float | None = None) -> float:
        """A cos q + B sin q = K in closed form: q = atan2(B, A) + sign acos(K / |(A, B)|),
        the sign of the limb's branch."""
        limb = self.desc.limbs[i]
        d = self.point(i, X) - np.array(limb.base)
        u, r0 = np.array(limb.base_axis), np.array(limb.arm_axis)
        A, B = d @ r0, d @ np.cross(u, r0)
        K = (d @ d + limb.arm ** 2 - limb.length ** 2) / (2 * limb.arm)
        phi, c = math.atan2(B, A), math.acos(K / math.hypot(A, B))
        return phi + (self.sign[i] if sign is None else sign) * c

    def direction(self, i: int, X: np.ndarray, q: float) -> np.ndarray:
        limb = self.desc.limbs[i]
        u = np.array(limb.base_axis)
        E = np.array(limb.base) + limb.arm * _rot(u, q) @ np.array(limb.arm_axis)
        d = self.point(i, X) - E
        assert abs(np.linalg.norm(d) - limb.length) < 1e-9  # the loop closes
        return d / np.linalg.norm(d)

    def limits(self, i: int, X: np.ndarray) -> dict[str, list[float]]:
        """The margins of limb i's passive-joint limits by field (cos of the angle from the
        home direction minus cos of the cone; an angle's distances to its range's ends)."""
        limb = self.desc.limbs[i]
        q = self.crank(i, X)
        d, d0 = self.direction(i, X, q), self.d_home[i]
        u = np.array(limb.base_axis)
        out: dict[str, list[float]] = {}
        if limb.elbow_cone is not None:  # the socket turns with the crank
            out["elbow_cone"] = [d @ (_rot(u, q - self.q_home[i]) @ d0)
                                 - math.cos(limb.elbow_cone)]
        if limb.platform_cone is not None:  # the socket turns with the platform
            out["platform_cone"] = [d @ (_pose(self.name, X)[1] @ d0)
                                    - math.cos(limb.platform_cone)]
        if limb.elbow_range is not None:
            r = _rot(u, q) @ np.array(limb.arm_axis)
            theta = math.atan2(u @ np.cross(r, d), r @ d)
            lo, hi = limb.elbow_range
            out["elbow_range"] = [theta - lo, hi - theta]
        return out

    def first_problem(self, X: np.ndarray, limits: bool = True
                      ) -> tuple[str, int, str] | None:
        """(kind, limb, field) of the pose's problem if exactly one limb has exactly one;
        None for a fine pose; "many" otherwise. A limb that cannot reach comes first (the
        C's order); limits=False: those alone."""
        bad = [("real", i, "length") for i in range(len(self.desc.limbs))
               if not self.reaches(i, X)]
        if not bad and limits:
            bad = [("limit", i, f) for i in range(len(self.desc.limbs))
                   for f, v in self.limits(i, X).items() if min(v) < 0]
        return None if not bad else bad[0] if len(bad) == 1 else ("many", -1, "")


def _wide(model: Model) -> Model:
    """The model with its workspace box opened (the description's keeps every limb reachable
    and within its limits)."""
    wide = Model(model.config, library=model.library)
    for i in range(wide.n_x):
        wide.c_model.limits.X_min[i] = -10.0
        wide.c_model.limits.X_max[i] = 10.0
    return wide


def _box(model: Model) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = model.workspace
    return np.asarray(lo, float), np.asarray(hi, float)


@pytest.fixture(scope="module", params=ROBOTS)
def example(request):
    cfg, model, _ = robot(request.param)
    return request.param, model, Numpy(request.param, model)


def test_the_margins_are_the_numpy_reach_and_limits(example) -> None:
    """At poses drawn in a few times the workspace box: each limb's real margin >= 0 iff its
    crank's circle meets the rod's sphere, its limits' margins the numpy ones (NaN for a limb
    that cannot reach), and both signs of both kinds drawn."""
    name, model, ref = example
    lo, hi = _box(model)
    rng = np.random.default_rng(29)
    seen: set[tuple[str, bool]] = set()
    wide = DRAW.get(name, 1.5)
    for _ in range(300):
        X = ref.home + rng.uniform(-wide, wide, model.n_x) * (hi - lo)
        m = model.margins(X)
        limbs = {i: ref.reaches(i, X) for i in range(len(ref.desc.limbs))}
        by_field: dict[tuple[int, str], list[float]] = {}
        for (limb, kind, fld, _), v in zip(model.margin_names, m):
            i = int(limb) - 1  # the limbs are named 1..n in their order
            if kind == "real":
                assert (v >= 0) == limbs[i], (X, limb)
                seen.add(("real", limbs[i]))
            elif limbs[i]:
                by_field.setdefault((i, fld), []).append(v)
            else:
                assert math.isnan(v), (X, limb, fld)
        for (i, fld), got in by_field.items():
            want = ref.limits(i, X)[fld]
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-10, err_msg=f"{X} {i} {fld}")
            seen.add(("limit", min(want) >= 0))
    assert seen == {(k, s) for k in ("real", "limit") for s in (True, False)}, seen


def _ray_problem(model: Model, ref: Numpy, kind: str, limits: bool = True, seed: int = 1
                 ) -> tuple[np.ndarray, np.ndarray, int, str]:
    """A direction from home along which the first problem is of `kind` and of one limb:
    (the first pose past it, the direction, the limb, the field), found by numpy; with
    limits=False the first limb that cannot reach, whatever the limits before it."""
    lo, hi = _box(model)
    rng = np.random.default_rng(seed)
    for _ in range(40):
        v = rng.normal(size=model.n_x) * (hi - lo)
        v /= np.abs(v / (hi - lo)).max()  # to the box's boundary at s = 0.5
        for s in np.linspace(0.0, 3.0, 301)[1:]:
            p = ref.first_problem(ref.home + s * v, limits)
            if p is not None:
                break
        if p is not None and p[0] == kind:
            return ref.home + s * v, v, p[1], p[2]
    raise AssertionError(f"no ray from home meets a {kind} problem first")


@pytest.mark.parametrize("kind", ["real", "limit"])
def test_a_pose_past_the_reach_or_a_limit_names_the_limb(example, kind) -> None:
    """The first pose along a ray from home where one limb cannot reach (or has a passive
    joint beyond its limit), by numpy: every pose-taking function gives NO_SOLUTION (or
    JOINT_LIMIT) naming that limb and field, never NaN, and the controller stops there."""
    from prm_sync import Controller
    from prm_sync.errors import RunStopped

    name, model, ref = example
    X, _, limb, fld = _ray_problem(model, ref, kind, limits=kind == "limit")
    status = Status.ERR_NO_SOLUTION if kind == "real" else Status.ERR_JOINT_LIMIT
    words = "cannot reach the pose" if kind == "real" else "has a passive joint beyond its limit"
    wide = _wide(model)
    zero = np.zeros(model.n_x)
    for call in (lambda: wide.inverse_kinematics(X), lambda: wide.jacobian(X),
                 lambda: wide.mass_matrix(X), lambda: wide.actuator_forces(X, zero),
                 lambda: wide.forward_dynamics(X, zero, zero)):
        with pytest.raises(ModelError, match=rf"limb {limb + 1} {words} \(field '{fld}'") as e:
            call()
        assert e.value.status == status
        others = [f"limb {k}" for k in range(1, len(ref.desc.limbs) + 1) if k != limb + 1]
        assert not any(o in str(e.value) for o in others), str(e.value)
    with pytest.raises(RunStopped, match=rf"limb {limb + 1}") as e:
        Controller(wide).step(X, zero, ref.home, zero, zero)
    assert e.value.status == status
    # inside the description's box, its workspace check comes first
    with pytest.raises(ModelError) as e:
        model.mass_matrix(X)
    assert e.value.status == Status.ERR_WORKSPACE


def test_a_run_leaving_the_allowed_set_stops_naming_the_limb(example) -> None:
    """A trajectory from home along a ray (one slow sine) with the box opened: the run stops
    with JOINT_LIMIT naming the limb and field where numpy says the pose goes bad. Along
    every ray a limit comes before the reach (the elbow ranges exclude the stretched and
    folded limbs where the reach ends, and the cones are tighter still), so a run cannot
    drive a limb out of reach: one started out of reach stops at once with NO_SOLUTION."""
    name, model, ref = example
    X_bad, v, limb, fld = _ray_problem(model, ref, "limit")
    s_bad = float(np.abs(X_bad - ref.home).max() / np.abs(v).max())
    cfg = model.config
    traj = dataclasses.replace(cfg.trajectory, offset=tuple(ref.home), terms=tuple(
        ((1.5 * s_bad * vi, 0.0, 0.5),) for vi in v))
    wide = _wide(Model(dataclasses.replace(cfg, trajectory=traj), library=model.library))
    r = simulate(wide, variant="smc", duration=4.0, noise=0.0, log_every=10)
    # it stops where the platform (JOINT_LIMIT) or, a period ahead of it, the desired pose
    # (DOMAIN: X_d outside the workspace, for the same reason) crosses: at sin(0.5 t) = 1/1.5
    # (the ray's first bad pose on a grid of 0.01 box widths)
    assert r.status in (Status.ERR_JOINT_LIMIT, Status.ERR_DOMAIN), r.reason
    assert "PRM_ERR_JOINT_LIMIT" in r.reason and f"limb {limb + 1} has a passive joint " \
        f"beyond its limit (field '{fld}'" in r.reason, r.reason
    t_cross = math.asin(1 / 1.5) / 0.5
    assert abs(r.stop_time - t_cross) < 0.02, (r.stop_time, t_cross)
    with pytest.raises(AssertionError, match="no ray from home meets a real problem first"):
        _ray_problem(model, ref, "real")
    X_out, _, limb, _ = _ray_problem(model, ref, "real", limits=False)
    sim = dataclasses.replace(cfg.simulation, initial_offset=tuple(X_out - ref.home))
    wide = _wide(Model(dataclasses.replace(cfg, simulation=sim), library=model.library))
    with pytest.raises(ModelError, match=rf"X0: the start .* limb {limb + 1} cannot reach the "
                                         r"pose \(field 'length'") as e:
        simulate(wide, variant="smc", duration=0.01, noise=0.0)
    assert e.value.status == Status.ERR_NO_SOLUTION


def test_the_delta_is_identified_from_the_simulators_exact_log(tmp_path) -> None:
    """2 s of the Delta's scenario, saved and identified (the exact method: the simulator's
    X, Xdot, Xddot and F_X): its 10 base parameters, against the configured ones mapped by
    the generated base map."""
    from prm_sync import identification as idn

    cfg, model, _ = robot("delta")
    r = simulate(model, duration=2.0)
    assert r.ok, r.reason
    r.save(tmp_path / "delta.npz")
    res = idn.identify_log(model, tmp_path / "delta.npz")
    assert res.method == "exact" and res.n_samples == 2000 and model.n_base == 10
    truth = model.base_parameters()
    rel = np.abs(res.beta - truth) / np.abs(truth)
    assert rel.max() <= 1e-10, rel  # measured: worst 6.3e-13, median 1.7e-13
    # each crank's combination: its mass with its two rods' (the rods' ends at the elbow)
    assert "m_crank_1 + 1.36364*m_rod_a_1 + 1.36364*m_rod_b_1" in res.names
    assert res.consistent is not None


def test_a_small_sweep_of_the_delta(tmp_path, monkeypatch) -> None:
    """A sweep of the Delta's platform mass and one rod's (the model's parameter names),
    run in lockstep: every row completed, its plant's parameters, and a row's metrics those
    of the same run made here."""
    from prm_sync import library, sweep
    from prm_sync.report import metrics
    from prm_sync.simulation import simulate_many

    cfg, model, _ = robot("delta")
    monkeypatch.setenv("PRM_SYNC_CACHE", str(tmp_path / "cache"))  # as `generate` registers
    library.register(Path(model.library.origin), model.library.geometry_hash)
    spec = sweep.parse_spec({"sweep": {"config": str(cfg.source), "seeds": 1},
                             "fixed": {"duration": 0.05},
                             "grid": {"m_platform_scale": [1.0, 1.5],
                                      "m_rod_a_2_scale": [1.0, 2.0]}})
    rows = sweep.run_chunk(sweep.expand(spec))
    assert [r["status"] for r in rows] == ["completed"] * 4
    names = list(model.library.meta.THETA_NAMES)
    i_p, i_r = names.index("m_platform"), names.index("m_rod_a_2")
    # the table's mass columns are the platform's (and the paper's robot's limb bodies, NaN
    # here); the rod's scale reaches the plant: the runs of its two values differ
    assert sorted(float(r["m_platform_true"]) for r in rows) == [0.6, 0.6, 0.6 * 1.5, 0.6 * 1.5]
    force = {(float(r["m_platform_scale"]), float(r["m_rod_a_2_scale"])):
             float(r["force_error_2_rms_all"]) for r in rows}
    assert force[(1.0, 1.0)] != force[(1.0, 2.0)]
    row = next(r for r in rows if float(r["m_platform_scale"]) == 1.5
               and float(r["m_rod_a_2_scale"]) == 2.0)
    plant = model.theta.copy()
    plant[i_p] *= 1.5
    plant[i_r] *= 2.0
    run = simulate_many([dict(model=Model(cfg, library=model.library, theta=plant),
                              duration=0.05, seed=int(row["seed"]),
                              theta_hat0=cfg.simulation.theta_hat_scale * model.theta)])[0]
    want = {f"{m['quantity']}_{m['component']}_{s}_{m['window']}": m[s]
            for m in metrics(run) for s in ("rms", "max")}
    assert {k: float(row[k]) for k in want} == want
    assert "force_error_3_rms_all" in row and "e_z_rms_all" in row


def test_the_five_bars_kit_builds_strict_and_ends_where_the_simulator_does(tmp_path) -> None:
    """`prm-sync export` of the five-bar (the cheapest rotary kit to compile; the others'
    kits were built with their CMakeLists.txt by hand, their main.c run to the end): under
    the strict flags, 0.1 s of its scenario; its efforts named torques in N m."""
    import subprocess

    from test_sanitizers import GCC, STRICT

    from prm_sync import export

    cfg, model, _ = robot("fivebar")
    kit = tmp_path / "kit"
    export.export(kit, Path(model.library.origin), cfg=cfg)
    assert "actuator torques (N m) held over the period" in (kit / "main.c").read_text()
    assert "#define PRM_Q_IS_LENGTH_INIT {0, 0}" in (kit / "prm_config.h").read_text()
    guide = (kit / "EMBEDDING.md").read_text()
    assert "`PRM_ERR_NO_SOLUTION`" in guide and "`PRM_ERR_JOINT_LIMIT`" in guide
    exe = tmp_path / "main"
    res = subprocess.run([GCC, *STRICT, "-O1", "-DPRM_MAIN_SECONDS=0.1",
                          *sorted(str(p) for p in kit.glob("*.c")), "-o", str(exe), "-lm"],
                         capture_output=True, text=True)
    assert res.returncode == 0 and not res.stderr.strip(), res.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout[-2000:]
    rows = {line.split()[0]: line.split()[1:] for line in out.stdout.splitlines()}
    assert rows["final"][:4] == ["step", "1000", "status", "0"]
    r = simulate(model, duration=0.1)
    np.testing.assert_allclose(np.array(rows["X"], dtype=float), r.stop_X, rtol=0, atol=1e-12)
