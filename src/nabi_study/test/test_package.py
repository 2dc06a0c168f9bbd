"""This package's package.xml declares what it imports, and its executables resolve."""
import sys
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(PACKAGE_DIR.parents[1] / "test"))
from package_check import check_package  # noqa: E402


def test_manifest_is_honest():
    assert check_package(PACKAGE_DIR) == []
