"""`make generate CONFIG=...`: the toolchain regenerates for another robot's geometry."""

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from prm_sync import Model, config
from prm_sync.codegen.generate import generate

ROOT = Path(__file__).resolve().parent.parent


def limb_lengths(cfg: config.RobotConfig, X: np.ndarray) -> np.ndarray:
    """docs/model.md section 2 in numpy: d_i = |p + R a_i - b_i|."""
    z, a, b = X
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    R = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]]) @ np.array(
        [[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    p = np.array([0.0, -z * np.tan(a), z])
    g = cfg.geometry
    out = []
    for phi in np.deg2rad([0, 90, 180, 270]):
        u = np.array([np.cos(phi), np.sin(phi), 0.0])
        out.append(np.linalg.norm(p + R @ (g.r_a * u) - g.r_b * u))
    return np.array(out)


@pytest.fixture(scope="module")
def other(tmp_path_factory):
    """The default robot.toml with another geometry (and nothing else changed)."""
    text = config.DEFAULT_CONFIG.read_text()
    for key, value in (("r_a", 0.15), ("r_b", 0.30), ("e1", 0.2), ("e2", 0.18)):
        text, n = re.subn(rf"^{key} = [0-9.]+", f"{key} = {value}", text, flags=re.M)
        assert n == 1, key
    tmp = tmp_path_factory.mktemp("other_robot")
    path = tmp / "other.toml"
    path.write_text(text)
    cfg = config.load(path)
    assert (cfg.geometry.r_a, cfg.geometry.r_b) == (0.15, 0.30)
    generate(cfg, tmp / "generated")
    return cfg, tmp


def test_generated_for_the_other_geometry(other):
    cfg, tmp = other
    header = (tmp / "generated" / "prm_config.h").read_text()
    assert f'PRM_GEOMETRY_HASH "{cfg.geometry_hash()}"' in header
    assert "#define PRM_R_B 0.3\n" in header
    assert cfg.geometry_hash() != config.load().geometry_hash()


def test_the_example_built_on_it_computes_the_other_robot(other):
    if shutil.which("gcc") is None or shutil.which("make") is None:
        pytest.skip("gcc or make is not installed")
    cfg, tmp = other
    subprocess.run(["make", "-s", "-C", str(ROOT / "examples"), f"GEN={tmp / 'generated'}",
                    f"OUT={tmp / 'bin'}", str(tmp / "bin" / "embedded_loop")], check=True,
                   capture_output=True, text=True)
    out = subprocess.run([str(tmp / "bin" / "embedded_loop")], check=True, capture_output=True,
                         text=True).stdout
    rows = {}
    for line in out.splitlines():
        f = line.split()
        rows.setdefault(int(f[1]), {})[f[2]] = np.array([float(v) for v in f[3:]])
    assert rows
    for values in rows.values():
        # achieved 1.4e-16 (2026-12-15)
        np.testing.assert_allclose(values["q"], limb_lengths(cfg, values["X"]), rtol=5e-15)


def test_the_runtime_refuses_a_configuration_it_was_not_built_for(other):
    cfg, _ = other
    with pytest.raises(config.ConfigError, match="prm-sync generate --config"):
        Model(cfg)
