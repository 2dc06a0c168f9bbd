"""The robot model package nabi_model knows nothing of ROS (STYLE.md rule 1). (nabi_msgs is an
ament_cmake package: its manifest is checked by its build, not by package_check.)"""
from pathlib import Path

from nabi_testing.isolation import check_cores_ros_free

PACKAGE_DIR = Path(__file__).resolve().parents[1]
CORES = ("nabi_model/**/*.py",)


def test_cores_know_nothing_of_ros():
    assert check_cores_ros_free(PACKAGE_DIR, CORES) == []
