"""The layout of theta (prm_sync.theta_layout): the configuration's reading of a description's
TOML agrees with the code generator's, the gains and the initial estimate follow the blocks,
and the configuration's new [controller] keys are checked."""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from prm_sync import config, theta_layout
from prm_sync.codegen import description

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "examples" / "robots"
DESCRIPTIONS = sorted(p for p in ROBOTS.glob("*.toml")
                      if not p.stem.endswith(("_config", "_sweep")))


def test_the_layout_knows_the_joint_library_s_bodies():
    """theta_layout's roles (the configuration's reader, no casadi) are the joint library's,
    and the bodies it keeps at four parameters are those the description reader forces so."""
    from prm_sync.codegen.joints import LIMB_TYPES

    for name, t in LIMB_TYPES.items():
        assert theta_layout.limb_roles(name) == t.roles, name
        four = theta_layout.FOUR_PARAMETERS.get(name, ())
        assert set(four) == set(t.symmetric_roles), name
    # written out: the bodies symmetric about their limb, with zero spin
    assert LIMB_TYPES["Delta"].roles == ("crank", "rod_a", "rod_b")
    assert {n: t.symmetric_roles for n, t in LIMB_TYPES.items() if t.symmetric_roles} == {
        "SPS": ("lower", "upper"), "RSS": ("rod",), "Delta": ("rod_a", "rod_b")}


@pytest.mark.parametrize("path", DESCRIPTIONS, ids=lambda p: p.stem)
def test_the_configuration_reads_the_layout_the_generator_makes(path):
    """The TOML-only reading (robotconfig, no casadi) and the checked reader agree on every
    example, on its all-ten-parameter variant, and with actuators added to one limb only."""
    data = tomllib.loads(path.read_text())
    variants = [data]
    full = copy.deepcopy(data)
    full["dynamics"] = {**full.get("dynamics", {}), "inertial": "full"}
    variants.append(full)
    one = copy.deepcopy(data)
    one["limbs"][-1]["actuator"] = {"transmission": "gear", "ratio": 20.0, "viscous": 3.0}
    first_type = one["limbs"][0].get("type", one.get("limb_defaults", {}).get("type"))
    if first_type not in ("RSS", "Delta", "RRR", "RUS"):  # (refused: not modelled)
        one["limbs"][0]["platform_damping"] = 0.1
    variants.append(one)
    for v in variants:
        desc = description.from_dict(copy.deepcopy(v), str(path))
        kinds, ratios = theta_layout.description_layout(v)
        assert kinds == desc.theta_kinds
        assert ratios == pytest.approx([a.ratio for a in desc.actuators()], rel=1e-15)
        assert [b[1:] for b in desc.parameter_blocks()] == list(theta_layout.blocks(kinds))
        assert len(desc.theta_names) == len(kinds) == desc.theta().size


def test_a_full_body_s_parameters_are_about_its_frame_origin():
    """m c and I_o = I_c + m (|c|^2 - c c^T), from the parallel-axis theorem written out here."""
    m, c = 2.0, np.array([0.1, -0.2, 0.3])
    I_c = np.array([[0.05, 0.01, -0.002], [0.01, 0.06, 0.003], [-0.002, 0.003, 0.07]])
    b = description.BodySpec("b", m, (I_c[0, 0], I_c[1, 1], I_c[2, 2]), tuple(c),
                             (I_c[0, 1], I_c[0, 2], I_c[1, 2]), full=True)
    pi = np.array(b.parameters())
    I_o = I_c.copy()
    for i in range(3):
        for j in range(3):
            I_o[i, j] += m * ((c @ c if i == j else 0.0) - c[i] * c[j])
    assert pi[0] == m and np.allclose(pi[1:4], m * c, rtol=0, atol=1e-15)
    assert np.allclose(pi[4:], [I_o[0, 0], I_o[0, 1], I_o[1, 1], I_o[0, 2], I_o[1, 2],
                                I_o[2, 2]], rtol=0, atol=1e-15)
    # physical: its pseudo-inertia is positive definite; the centre far outside is not
    assert np.linalg.eigvalsh(theta_layout.pseudo_inertia(pi))[0] > 0
    bad = pi.copy()
    bad[0] = 0.2  # the same first moment with a tenth of the mass: c = 10x as far
    assert np.linalg.eigvalsh(theta_layout.pseudo_inertia(bad))[0] < 0


def test_gamma_follows_the_blocks():
    kinds = (tuple(k for _, k in theta_layout.PRINCIPAL) + tuple(k for _, k in theta_layout.FULL)
             + tuple(k for _, k in theta_layout.ACTUATOR) * 2
             + tuple(k for _, k in theta_layout.DAMPING) * 2)
    g = theta_layout.expand_gamma([2.0, 0.01, 0.02, 0.03], kinds, [10.0, 100.0])
    assert len(g) == len(kinds)
    assert g[:4] == (2.0, 0.01, 0.02, 0.03)
    assert g[4] == 2.0 and g[5:8] == (pytest.approx(math.sqrt(2.0 * 0.02)),) * 3
    assert g[8:14] == (pytest.approx(0.02),) * 6
    assert g[14:18] == (pytest.approx(2.0 / 10.0 ** 4), 2.0, 2.0, 2.0)
    assert g[18] == pytest.approx(2.0 / 100.0 ** 4)
    assert g[22:] == (pytest.approx(0.02),) * 4
    given = theta_layout.expand_gamma([2.0, 0.01, 0.02, 0.03], kinds, [10.0, 100.0],
                                      actuator=[1.0, 2.0, 3.0, 4.0], damping=[5.0, 6.0])
    assert given[14:22] == (1.0, 2.0, 3.0, 4.0) * 2 and given[22:] == (5.0, 6.0) * 2
    for mode in ("fixed", "none"):
        held = theta_layout.expand_gamma(g, kinds, [10.0, 100.0], mode=mode)
        assert held[:14] == g[:14] and not any(held[14:])
    with pytest.raises(ValueError, match="expected 4 values"):
        theta_layout.expand_gamma([1.0] * 5, kinds, [1.0, 1.0])
    th = np.arange(1.0, len(kinds) + 1)
    est = theta_layout.initial_estimate(th, 0.5, kinds, "none")
    assert np.array_equal(est[:14], 0.5 * th[:14]) and not est[14:].any()
    assert np.array_equal(theta_layout.initial_estimate(th, 0.5, kinds, "fixed"), 0.5 * th)


def _screw_config(tmp_path, **controller):
    data = config.load_dict(ROBOTS / "3rps_geared_config.toml")
    data["description"] = str(ROBOTS / "3rps_geared.toml")
    data["controller"].update(controller)
    path = tmp_path / "robot.toml"
    return data, path


def test_the_configuration_s_actuator_settings(tmp_path):
    data, path = _screw_config(tmp_path)
    cfg = config.from_dict(data, str(path))
    kinds, ratios = theta_layout.description_layout(
        tomllib.loads((ROBOTS / "3rps_geared.toml").read_text()))
    assert cfg.n_theta == len(kinds) == 88
    assert cfg.controller.Gamma == theta_layout.expand_gamma(
        data["controller"]["Gamma"], kinds, ratios)
    data, _ = _screw_config(tmp_path, actuator_parameters="fixed")
    cfg = config.from_dict(data, str(path))
    assert cfg.controller.actuator_parameters == "fixed"
    # Gamma is stored for "adapt"; the controller zeroes the mode's entries (a run may
    # change the mode)
    assert cfg.controller.Gamma == theta_layout.expand_gamma(
        data["controller"]["Gamma"], kinds, ratios)
    data, _ = _screw_config(tmp_path, actuator_parameters="none",
                            Gamma_actuator=[0.0, 1.0, 1.0, 1.0])
    with pytest.raises(config.ConfigError, match="Gamma_actuator.*no effect.*'none'"):
        config.from_dict(data, str(path))
    data, _ = _screw_config(tmp_path, actuator_parameters="adaptive")
    with pytest.raises(config.ConfigError, match="actuator_parameters.*adapt"):
        config.from_dict(data, str(path))
    data, _ = _screw_config(tmp_path, Gamma_actuator=[1.0, 2.0])
    with pytest.raises(config.ConfigError, match="Gamma_actuator"):
        config.from_dict(data, str(path))
    # a robot without actuator models refuses their gains and modes, naming the key
    plain = config.load_dict()
    plain["controller"]["Gamma_actuator"] = [0.0, 1.0, 1.0, 1.0]
    with pytest.raises(config.ConfigError, match="Gamma_actuator.*no actuator models"):
        config.from_dict(plain, "robot.toml")
    plain = config.load_dict()
    plain["controller"]["actuator_parameters"] = "fixed"
    with pytest.raises(config.ConfigError, match="actuator_parameters.*only \"adapt\""):
        config.from_dict(plain, "robot.toml")
