"""Shared fixtures of the nabi_estimation tests: one robot model per session."""
import sys
from pathlib import Path

import numpy as np
import pytest

TEST_DIR = Path(__file__).resolve().parent
sys.path.insert(0, str(TEST_DIR.parent / "benchmarks"))  # scenarios.py (simulator runs)


@pytest.fixture(scope="session")
def pin_model():
    from nabi_model.model import load_pinocchio

    return load_pinocchio()


@pytest.fixture(scope="session")
def kinematics(pin_model):
    from nabi_model.kinematics import LegKinematics

    return LegKinematics(pin_model)


@pytest.fixture(scope="session")
def q_stand(pin_model):
    """The six joint angles of the "stand" keyframe, rad."""
    return np.array(pin_model.referenceConfigurations["stand"])[7:].copy()
