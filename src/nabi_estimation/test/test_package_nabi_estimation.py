"""This package's package.xml declares what it, its tests and its benchmarks import, its
executables resolve, and its cores know nothing of ROS, its messages included, and do no work at
import time (STYLE.md rules 1 and 12)."""
from pathlib import Path

from nabi_testing.isolation import ROS_MODULES, check_cores_ros_free, modules_pulling_in
from nabi_testing.package_check import check_package

PACKAGE_DIR = Path(__file__).resolve().parents[1]
CORES = ("nabi_estimation/core/**/*.py",)
ROS_ROOTS = (*ROS_MODULES, "builtin_interfaces", "std_msgs", "sensor_msgs", "nav_msgs",
             "geometry_msgs", "diagnostic_msgs", "nabi_msgs")



def test_manifest_is_honest():
    assert check_package(PACKAGE_DIR) == []


def test_cores_know_nothing_of_ros():
    assert check_cores_ros_free(PACKAGE_DIR, CORES, ROS_ROOTS) == []


def test_importing_the_cores_loads_nothing_heavy():
    """No model is built and neither pinocchio, mujoco nor scipy is imported at import time."""
    modules = sorted(f"nabi_estimation.core.{p.stem}" for p in (PACKAGE_DIR / "nabi_estimation" / "core").glob("*.py")
                     if p.stem != "__init__")
    assert modules_pulling_in(modules, ("pinocchio", "mujoco", "scipy", "filterpy")) == {}
