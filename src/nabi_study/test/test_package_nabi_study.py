"""This package's package.xml declares what it, its tests and its benchmarks import, its
executables resolve, and its cores know nothing of ROS (STYLE.md rule 1)."""
from pathlib import Path

from nabi_testing.isolation import check_cores_ros_free
from nabi_testing.package_check import check_package

PACKAGE_DIR = Path(__file__).resolve().parents[1]
CORES = ("nabi_study/core/**/*.py",)


def test_manifest_is_honest():
    assert check_package(PACKAGE_DIR) == []


def test_cores_know_nothing_of_ros():
    assert check_cores_ros_free(PACKAGE_DIR, CORES) == []
