"""nabi_testing's own manifest, and its two checks able to fail: an undeclared import in a
package's tests and a core module importing rclpy are each reported."""
from pathlib import Path

from nabi_testing import workspace_root
from nabi_testing.isolation import check_cores_ros_free
from nabi_testing.package_check import check_package

PACKAGE_DIR = Path(__file__).resolve().parents[1]

MANIFEST = """<?xml version="1.0"?>
<package format="3">
  <name>fake_pkg</name><version>0.0.0</version><description>d</description>
  <maintainer email="m@example.org">m</maintainer><license>BSD-3-Clause</license>
  <exec_depend>python3-numpy</exec_depend>
  <export><build_type>ament_python</build_type></export>
</package>
"""
SETUP_CFG = "[develop]\nscript_dir=$base/lib/fake_pkg\n[install]\ninstall_scripts=$base/lib/fake_pkg\n"


def fake_package(tmp_path: Path) -> Path:
    package = tmp_path / "fake_pkg"
    (package / "fake_pkg" / "core").mkdir(parents=True)
    (package / "test").mkdir()
    (package / "package.xml").write_text(MANIFEST)
    (package / "setup.cfg").write_text(SETUP_CFG)
    (package / "setup.py").write_text("from setuptools import setup\nsetup(name='fake_pkg')\n")
    (package / "fake_pkg" / "__init__.py").write_text("")
    (package / "fake_pkg" / "core" / "__init__.py").write_text("")
    (package / "fake_pkg" / "core" / "maths.py").write_text("import numpy\n")
    (package / "test" / "helper.py").write_text("X = 1\n")
    (package / "test" / "test_it.py").write_text("import helper\nimport numpy\n")
    return package


def test_manifest_is_honest():
    assert check_package(PACKAGE_DIR) == []


def test_the_workspace_is_found():
    assert (workspace_root() / "src" / "nabi_testing" / "package.xml").is_file()


def test_an_honest_fake_package_passes_and_an_undeclared_test_import_is_reported(tmp_path):
    package = fake_package(tmp_path)
    assert check_package(package) == []  # (helper: a module beside the tests, not a dependency)
    (package / "test" / "test_it.py").write_text("import helper\nimport yaml\n")
    assert check_package(package) == ["imports yaml but package.xml does not declare python3-yaml"]


def test_a_core_importing_rclpy_is_reported(tmp_path, monkeypatch):
    package = fake_package(tmp_path)
    monkeypatch.syspath_prepend(str(package))
    monkeypatch.setenv("PYTHONPATH", str(package))
    assert check_cores_ros_free(package, ("fake_pkg/core/**/*.py",)) == []
    (package / "fake_pkg" / "core" / "maths.py").write_text("def f():\n    import rclpy\n")
    assert check_cores_ros_free(package, ("fake_pkg/core/**/*.py",)) == [
        "fake_pkg/core/maths.py imports rclpy"]
    assert check_cores_ros_free(package, ("fake_pkg/nothing/*.py",))  # patterns that match nothing
