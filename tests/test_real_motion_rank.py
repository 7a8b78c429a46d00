"""Base parameters identifiable from real motion, for every example robot (issue 29).

The base parameters come from Y(X, Xdot, Xdot_r, Xddot_r) with Xdot_r independent of Xdot;
identification sees Xdot_r = Xdot only. The two agree when C is a function of M (the
Christoffel C): then Y delta = 0 for every motion iff M(delta) = 0 and N(delta) = 0. With the
Slotine-Li body form the 6-RSS had one parameter more (26) than a real motion identifies (25):
each rod, between spherical joints, is in M and N point masses at its elbow and at its
platform joint, and those are crank and platform parameters; the platform's body-form C has
a skew part S(Xdot) (S(v) v = 0) that the point masses do not have. The references here are
independent of the code under test: that combination written from the description's
numbers, and a Christoffel C from M by automatic differentiation.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from example_robots import robot

from prm_sync import config
from prm_sync.codegen import base_parameters, description, pipeline

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "examples" / "robots"
#: every description of examples/robots (the scenarios and sweeps are not descriptions)
DESCRIPTIONS = sorted(p.name for p in ROBOTS.glob("*.toml")
                      if not p.stem.endswith(("_config", "_sweep")))
#: A singular value of the column-normalised Y_b stacked at 200 states below this times the
#: largest is rank-deficient (base_parameters.RANK_TOL); the smallest measured is 3.6e-5
#: (the 6-RSS), the deficient direction was 1.2e-16.
RANK_TOL = base_parameters.RANK_TOL


def stacked(fn, desc, n, seed, real):
    """Y stacked at n random workspace states, Xdot_r = Xdot if real."""
    rng = np.random.default_rng(seed)
    X = pipeline.sampler(desc)(rng, n).T
    V, Vr, A = (rng.normal(size=X.shape) for _ in range(3))
    Y = np.array(fn.map(n)(X, V, V if real else Vr, A))
    w = Y.shape[1] // n
    return np.vstack([Y[:, w * k: w * (k + 1)] for k in range(n)])


def load(name):
    return (description.from_config(config.load()) if name == "paper"
            else description.load(ROBOTS / name))


#: None left: the 6-UPS with ball screws had the body form's C-only parameter of
#: ten-parameter limb bodies (an upper body's mass at its frame's origin, a platform joint, is
#: platform mass and inertia in M and N), 107 base parameters and 106 from real motion; the
#: Christoffel C, which pipeline.needs_christoffel now takes for ten-parameter bodies, gives
#: 106 and 106.
KNOWN: dict[str, str] = {}  # descriptions whose base parameters real motion cannot identify


@pytest.mark.parametrize("name", ["paper", *[
    pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=KNOWN[n])) if n in KNOWN else n
    for n in DESCRIPTIONS]])
def test_base_parameters_are_identifiable_from_real_motion(name):
    desc = load(name)
    model = pipeline.build(desc, only=("regressor",))
    bp = base_parameters.compute(model["regressor"], sample=pipeline.sampler(desc),
                                 theta_names=desc.theta_names)
    Yb = stacked(model["regressor"], desc, 200, 7, real=True)[:, list(bp.independent)]
    s = np.linalg.svd(Yb / np.max(np.abs(Yb), axis=0), compute_uv=False)
    assert s[-1] > RANK_TOL * s[0], (name, bp.n_base, s[-3:] / s[0])


def rss_rod_as_point_masses(desc):
    """The 6-RSS's combination (standard parameters) that M and N do not see, from the
    description: each rod of unit mass as point masses at its elbow and platform joint
    (m_b = com/l at the platform, 1 - m_b at the elbow, the transverse inertia com (l - com)
    that makes the two equal), minus the same point masses as crank and platform parameters."""
    names = desc.theta_names
    d = np.zeros(len(names))
    h, inertia = np.zeros(3), np.zeros((3, 3))
    for limb in desc.limbs:
        crank, rod = limb.bodies
        m_b = rod.com / limb.length
        m_a = 1.0 - m_b
        d[names.index(f"m_{rod.name}")] = 1.0
        d[names.index(f"Ixx_{rod.name}")] = d[names.index(f"Iyy_{rod.name}")] = (
            rod.com * (limb.length - rod.com))
        d[names.index(f"m_{crank.name}")] = -m_a * limb.arm / crank.com
        d[names.index(f"Ixx_{crank.name}")] = -m_a * limb.arm * (limb.arm - crank.com)
        a = np.array(limb.platform)
        h += m_b * a
        inertia += m_b * (a @ a * np.eye(3) - np.outer(a, a))
    assert np.allclose(h, 0.0, atol=1e-15)  # the platform's centre stays
    assert np.allclose(inertia, np.diag(np.diag(inertia)), atol=1e-15)  # principal
    d[names.index("m_platform")] = -len(desc.limbs) * m_b
    for k, ax in enumerate("xyz"):
        d[names.index(f"I{ax}{ax}_platform")] = -inertia[k, k]
    return d


@pytest.mark.parametrize("christoffel", [False, True])
def test_the_6rss_combination_is_seen_only_by_the_body_forms_skew_part(christoffel):
    desc = description.load(ROBOTS / "6rss.toml")
    m = pipeline.build(desc, only=("regressor",), christoffel=christoffel)
    d = rss_rod_as_point_masses(desc)
    Y = m["regressor"]
    real, free = (stacked(Y, desc, 50, 3, real=r) for r in (True, False))
    def share(Y):  # |Y d| against the sum of the terms' magnitudes
        return np.max(np.abs(Y @ d)) / np.max(np.abs(Y) @ np.abs(d))
    # measured: 6e-17 for both forms with Xdot_r = Xdot (M and N do not see it)
    assert share(real) <= 1e-13
    if christoffel:  # the model's C (the default for rotary limbs): measured 5e-17
        assert share(free) <= 1e-13
    else:  # the body form's skew part: measured 8.4e-4
        assert share(free) >= 1e-4


@pytest.mark.parametrize("name", ["6rss.toml", "6rus.toml"])
def test_rotary_robots_C_is_the_christoffel_C_of_M(name):
    desc = description.load(ROBOTS / name)
    m = pipeline.build(desc, only=("regressor",))
    X, Xd, th = m.X, m.Xdot, m.theta
    n = X.shape[0]
    dM = [ca.jacobian(m.M[:, j], X) for j in range(n)]  # dM[j][i, k] = dM_ij / dX_k
    Cc = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(n):
            Cc[i, j] = sum(0.5 * (dM[j][i, k] + dM[k][i, j] - dM[k][j, i]) * Xd[k]
                           for k in range(n))
    f = ca.Function("f", [X, Xd, th], [m.C, Cc, ca.jtimes(m.M, X, Xd)])
    rng = np.random.default_rng(11)
    for x in pipeline.sampler(desc)(rng, 5):
        C, C_ref, Mdot = (e.full() for e in f(x, rng.normal(size=n), desc.theta()))
        # measured: 9e-16 of max|C| (6-RSS); the body form differed by 0.025 N m s
        assert np.max(np.abs(C - C_ref)) <= 1e-12 * np.max(np.abs(C_ref))
        S = Mdot - 2 * C
        assert np.max(np.abs(S + S.T)) <= 1e-12 * np.max(np.abs(Mdot))


def cli(*argv):
    p = subprocess.run([sys.executable, "-m", "prm_sync", *map(str, argv)], capture_output=True,
                       text=True, cwd=ROOT, env=os.environ.copy(), timeout=600)
    return p.returncode, p.stdout, p.stderr


def test_the_6rss_is_identified_from_the_simulators_exact_log(tmp_path):
    """tests/test_identification_robots.py's pattern: design, simulate, identify by the CLI."""
    cfg, model, _ = robot("6rss")
    traj = tmp_path / "excitation.toml"
    code, _, err = cli("excitation", "--config", cfg.source, "--out", traj, "--harmonics", "3",
                       "--samples", "20", "--max-iter", "10", "--period", "2")
    assert code == 0, err
    lib = model.library.origin
    code, _, err = cli("simulate", "--config", cfg.source, "--library", lib, "--trajectory",
                       traj, "--duration", "2", "--controller", "smc", "--out", tmp_path / "sim")
    assert code == 0, err
    log = tmp_path / "sim" / "smc.npz"
    code, out, err = cli("identify", log, "--config", cfg.source, "--library", lib, "--json")
    assert code == 0, err  # was: "rank-deficient log: rank 25 of 26"
    report = json.loads(out)
    assert report["method"] == "exact" and report["n_samples"] == 2000
    truth = model.base_parameters()
    est = np.array([p["estimate"] for p in report["base_parameters"]])
    assert est.shape == truth.shape == (25,)
    err = np.abs(est - truth)
    # Three base parameters are zero for the configured rods (Ixx + Iyy = 0.045 m_rod - ...):
    # against the largest there; the others relative. measured: 1.5e-15 of max|beta|, the
    # others median 1.5e-13, worst 6.9e-13
    big = np.abs(truth) > 1e-6 * np.max(np.abs(truth))
    assert np.sum(~big) == 3 and np.max(err[~big]) <= 1e-12 * np.max(np.abs(truth))
    rel = err[big] / np.abs(truth[big])
    assert np.median(rel) <= 1e-8 and rel.max() <= 1e-6, rel
