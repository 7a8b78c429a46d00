"""Configuration loading: the defaults are the paper's, bad values are named precisely."""

import copy

import numpy as np
import pytest

from prm_sync import config
from prm_sync.config import ConfigError, from_dict, load, load_dict


@pytest.fixture(scope="module")
def raw():
    return load_dict()


def edited(raw, key, value):
    data = copy.deepcopy(raw)
    node = data
    *path, last = key.split(".")
    for part in path:
        node = node[part]
    if value is DELETE:
        del node[last]
    else:
        node[last] = value
    return data


DELETE = object()


def test_defaults_are_the_papers_tables():
    cfg = load()
    assert (cfg.geometry.r_a, cfg.geometry.r_b, cfg.geometry.e1, cfg.geometry.e2) == (
        0.2, 0.339, 0.23, 0.22)
    assert cfg.platform.mass == 12.75 and cfg.lower.mass == 0.95 and cfg.upper.mass == 1.1
    # the products are rounded once: achieved 1.8e-16 relative
    np.testing.assert_allclose(cfg.platform.inertia, 0.1 * np.array([0.77, 1.07, 1.83]),
                               rtol=2e-15)
    np.testing.assert_allclose(cfg.lower.inertia, 0.01 * np.array([2.88, 2.89, 0.05]),
                               rtol=2e-15)
    np.testing.assert_allclose(cfg.upper.inertia, 0.01 * np.array([2.65, 2.67, 0.03]),
                               rtol=2e-15)
    c = cfg.controller
    assert c.P == (0.3,) * 3 and c.Q == (0.5,) * 3
    assert c.K == (600, 300, 300) and c.Lambda == (100, 50, 50)
    assert (c.rho, c.delta) == (10, 0.5)
    assert cfg.simulation.period == 1e-4 and cfg.simulation.duration == 8


def test_theta_order_is_body_then_m_ixx_iyy_izz():
    cfg = load()
    theta = cfg.theta()
    assert theta.shape == (36,)
    assert config.THETA_NAMES[:5] == ("m_platform", "Ixx_platform", "Iyy_platform",
                                          "Izz_platform", "m_lower_1")
    assert theta[0] == 12.75 and theta[4] == 0.95 and theta[8] == 1.1 and theta[32] == 1.1
    assert theta[11] == cfg.upper.inertia[2]


def test_config_is_frozen():
    cfg = load()
    with pytest.raises(AttributeError):
        cfg.geometry.r_a = 1.0  # type: ignore[misc]


def test_gamma_four_values_expand_to_36(raw):
    cfg = from_dict(edited(raw, "controller.Gamma", [1.0, 2.0, 3.0, 4.0]))
    assert cfg.controller.Gamma == (1.0, 2.0, 3.0, 4.0) * 9


@pytest.mark.parametrize(
    ("key", "value", "expect"),
    [
        ("geometry.r_a", DELETE, "missing key [geometry.r_a]"),
        ("geometry.r_a", -0.2, "[geometry.r_a] = -0.2: must be positive"),
        ("geometry.r_b", 0.0, "[geometry.r_b] = 0.0: must be positive"),
        ("geometry.e1", "0.23", "[geometry.e1] = '0.23': expected a number"),
        ("geometry.r_a", 0.5, "[geometry.r_a] = 0.5: must be smaller than geometry.r_b"),
        ("geometry.r_a", float("nan"), "must be finite"),
        ("geometry.gravity", [0, 0], "expected a list of 3 numbers"),
        ("bodies.platform.mass", 0, "[bodies.platform.mass] = 0: must be positive"),
        ("bodies.lower.mass", -1.0, "[bodies.lower.mass] = -1.0: must be positive"),
        ("bodies.upper.inertia", [0.1, -0.1, 0.1], "element 1 (-0.1) must be positive"),
        ("bodies.upper.inertia", [0.01, 0.01, 0.5], "violate the triangle inequality"),
        ("bodies.platform.inertia", [1.0, 0.1, 0.1], "violate the triangle inequality"),
        ("limits.alpha_max", 1.6, "[limits.alpha_max] = 1.6: must be below pi/2"),
        ("limits.stroke", [1.0, 0.5], "expected [min, max] with min < max"),
        ("limits.fk_max_iterations", 0, "must be at least 1"),
        ("limits.fk_max_iterations", 2.5, "expected an integer"),
        ("controller.variant", "pid", "expected one of smc, high_gain, high_frequency"),
        ("controller.K", [600, 300], "expected a list of 3 numbers"),
        ("controller.K", [600, 0, 300], "element 1 (0) must be positive"),
        ("controller.Gamma", [1.0] * 5, "expected a list of 4 or 36 numbers"),
        ("controller.epsddot", "exact", "expected one of backward_difference, zero"),
        ("controller.parameters", "all", "expected one of standard, base"),
        ("controller.Gamma", [1.0] * 18, "expected a list of 4 or 36 numbers"),
        ("simulation.period", 0.0, "must be positive"),
        ("simulation.period", 10.0, "must not exceed simulation.duration"),
        ("simulation.seed", -1, "must be at least 0"),
        ("simulation.noise", -5.0, "must not be negative"),
        ("trajectory.omega", [1.0, True, 1.0], "is not a finite number"),
    ],
)
def test_bad_values_name_file_key_and_value(raw, key, value, expect):
    with pytest.raises(ConfigError) as err:
        from_dict(edited(raw, key, value), "my_robot.toml")
    message = str(err.value)
    assert message.startswith("my_robot.toml: ")
    assert expect in message


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(ConfigError, match="cannot read configuration"):
        load(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[geometry\nr_a = 1")
    with pytest.raises(ConfigError, match=r"bad\.toml: not valid TOML"):
        load(bad)


def test_geometry_hash_tracks_geometry_only(raw):
    base = from_dict(raw)
    heavier = from_dict(edited(raw, "bodies.platform.mass", 20.0))
    wider = from_dict(edited(raw, "geometry.r_b", 0.4))
    assert base.geometry_hash() == heavier.geometry_hash() != wider.geometry_hash()
    assert base.model_hash() != heavier.model_hash()


def test_trajectory_terms_and_their_errors(raw):
    data = copy.deepcopy(raw)
    data["trajectory"] = {"offset": [0.75, 0, 0],
                          "terms": [[[0.01, 0.0, 1.0], [0.0, 0.02, 2.0]], [], [[0.1, 0, 3]]]}
    tr = from_dict(data).trajectory
    assert tr.terms[0] == ((0.01, 0.0, 1.0), (0.0, 0.02, 2.0)) and tr.terms[1] == ()
    X, V, A = tr.evaluate([0.0])
    np.testing.assert_allclose(X[0], [0.77, 0, 0], rtol=2e-15, atol=0)  # achieved 0
    np.testing.assert_allclose(V[0], [0.01, 0, 0.3], rtol=2e-15, atol=0)  # 1.9e-16
    with pytest.raises(AttributeError, match="one sine term per coordinate"):
        tr.amplitude  # noqa: B018
    bad = [({"terms": [[], []]}, "expected 3 lists"),
           ({"terms": [[[1, 2]], [], []]}, r"\[trajectory.terms\[0\]\[0\]\] = \[1, 2\]"),
           ({"terms": [[[1, 2, -3]], [], []]}, "w >= 0"),
           ({"terms": [[[0, 0, 1]] * 9, [], []]}, "at most 8"),
           ({"terms": [[], [], []], "omega": [1, 1, 1]}, "either terms or amplitude")]
    for extra, expect in bad:
        data["trajectory"] = {"offset": [0.75, 0, 0], **extra}
        with pytest.raises(ConfigError, match=expect):
            from_dict(data, "t.toml")


def test_load_trajectory_file(tmp_path):
    f = tmp_path / "traj.toml"
    f.write_text("[trajectory]\noffset = [0.75, 0, 0]\nterms = [[[0.01, 0, 1]], [], []]\n")
    assert config.load_trajectory(f).terms[0] == ((0.01, 0.0, 1.0),)
    f.write_text("x = 1\n")
    with pytest.raises(ConfigError, match="missing table"):
        config.load_trajectory(f)


#: What prm_sync.config offered before it was split into modules (issue 26): __all__ and the
#: other public names that code imports from it.
PUBLIC_BEFORE_THE_SPLIT = (
    "BODY_NAMES", "PARAMS_PER_BODY", "TASK_COORDINATES", "N_TASK", "N_THETA", "THETA_NAMES",
    "VARIANTS", "EPSDDOT_MODES", "DISTURBANCE_SPACES", "SMC_NORMS", "hold_periods",
    "hold_problem", "PARAMETER_SETS", "ConfigError", "Body", "Geometry", "Limits",
    "ControllerGains", "DescriptionFacts", "Simulation", "Trajectory", "RobotConfig",
    "DEFAULT_CONFIG", "from_dict", "load", "load_dict", "load_trajectory",
    "trajectory_from_dict", "MAX_TRAJECTORY_TERMS", "read_toml", "for_description",
    "TrajectorySample", "BOUNDS", "Bound", "SettingError", "finite_number", "shown",
)


def test_the_package_still_offers_every_public_name():
    missing = [n for n in PUBLIC_BEFORE_THE_SPLIT if not hasattr(config, n)]
    assert not missing, f"prm_sync.config lost {missing}"
    assert sorted(config.__all__) == sorted(PUBLIC_BEFORE_THE_SPLIT[:31])


def test_config_error_is_defined_once():
    from prm_sync.config import reader, robot, settings, trajectory

    assert config.ConfigError is settings.ConfigError is reader.ConfigError
    assert robot.ConfigError is trajectory.ConfigError is settings.ConfigError
    assert issubclass(config.ConfigError, config.SettingError)
    assert issubclass(config.ConfigError, ValueError)
    with pytest.raises(config.ConfigError, match=r"t\.toml: \[geometry\.r_a\] = -1\.0"):
        from_dict(edited(load_dict(), "geometry.r_a", -1.0), "t.toml")


def test_the_default_file_is_the_package_data():
    # DEFAULT_CONFIG moved with load() into config/robot.py: still the robot.toml beside it.
    from pathlib import Path

    from prm_sync.config import settings

    assert config.DEFAULT_CONFIG.name == "robot.toml"
    assert config.DEFAULT_CONFIG.parent == Path(settings.__file__).parent
    assert config.load().source == str(config.DEFAULT_CONFIG)
