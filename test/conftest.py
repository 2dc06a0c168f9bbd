"""Shared by the cross-package tests: nabi_estimation's benchmark scripts on the import path (the
estimation tests replay their scenarios) and the robot's leg kinematics, built once."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "nabi_estimation" / "benchmarks"))


@pytest.fixture(scope="session")
def kinematics():
    from nabi_model.kinematics import LegKinematics
    from nabi_model.model import load_pinocchio
    return LegKinematics(load_pinocchio())
