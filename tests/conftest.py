"""Shared fixtures: the configuration, the symbolic model and random workspace states."""

import numpy as np
import pytest

import robotconfig

# The workspace of the tests (MODEL.md section 8: z 0.7-0.8 m, angles within 0.25 rad).
Z_RANGE = (0.65, 0.85)
ANGLE_RANGE = (-0.25, 0.25)


def random_poses(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.column_stack([
        rng.uniform(*Z_RANGE, n), rng.uniform(*ANGLE_RANGE, n), rng.uniform(*ANGLE_RANGE, n)
    ])


@pytest.fixture(scope="session")
def cfg():
    return robotconfig.load()


@pytest.fixture(scope="session")
def sym(cfg):
    from codegen.model import build_model

    return build_model(cfg)


@pytest.fixture(scope="session")
def theta(cfg):
    return cfg.theta()


@pytest.fixture
def rng():
    return np.random.default_rng(20201)
