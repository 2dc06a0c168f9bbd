"""A shell that did what the README says for `ros2 run` -- `. .venv/bin/activate && .
install/setup.bash` -- or `eval "$(scripts/nabi env)"` finds every ROS package and interface, the
wheels' as well as the workspace's (issue 18 item 3: AMENT_PREFIX_PATH held only install/, so
`ros2 interface show nabi_msgs/msg/JointCommand` stopped at "Unknown package 'std_msgs'" and
`ros2 pkg list` showed only the six nabi packages). ros2cli is not among the PyPI wheels: the
check does what `ros2 pkg list` and `ros2 interface show` do, through the same ament index
(ament_index_python: the packages, the 'rosidl_interfaces' resource, each package's share/) and
the .msg parser of rosidl; with a real `ros2` on the shell's PATH it runs that too. A sourced full
ROS install is left alone: the wheels are not mixed into it. Each shell starts from an empty
environment, as a new terminal would."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from nabi_testing import require

require("ament_index_python")
from ament_index_python.packages import get_package_prefix  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
INSTALL = Path(get_package_prefix("nabi_msgs"))  # the installed prefix the tests run against
VENV = Path(sys.prefix)  # the virtual environment holding the ROS wheels
NEW_TERMINAL = {"HOME": os.environ.get("HOME", "/root"), "PATH": "/usr/bin:/bin"}
SOURCED = f'. "{VENV}/bin/activate" && . "{INSTALL}/setup.bash"'
EVALUATED = f'eval "$("{sys.executable}" "{ROOT}/scripts/nabi" env)"'

# `ros2 interface show TYPE`, expanded: the type's fields, each message field's own fields
# below it, indented by a tab, through the ament index as ros2interface finds them
SHOW = r"""
import os, sys
from ament_index_python.packages import get_package_share_directory
from ament_index_python.resources import get_resource
from rosidl_adapter.parser import parse_message_string

def show(type_name, indent=""):
    package, kind, name = type_name.split("/")
    listed, _ = get_resource("rosidl_interfaces", package)
    assert f"{kind}/{name}.msg" in listed.splitlines(), f"{type_name} is not listed by {package}"
    path = os.path.join(get_package_share_directory(package), kind, name + ".msg")
    with open(path) as f:
        spec = parse_message_string(package, name, f.read())
    for field in spec.fields:
        print(f"{indent}{field.type} {field.name}")
        if not field.type.is_primitive_type():
            show(f"{field.type.pkg_name}/msg/{field.type.type}", indent + "\t")

show(sys.argv[1])
"""
PKG_LIST = "from ament_index_python import get_packages_with_prefixes as g; print('\\n'.join(sorted(g())))"


def in_new_shell(setup: str, command: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-c", f"{setup} && {command}"], env={**NEW_TERMINAL, **env},
                          capture_output=True, text=True, timeout=120, cwd=ROOT)


@pytest.mark.parametrize("setup", [SOURCED, EVALUATED], ids=["source_setup_bash", "eval_nabi_env"])
def test_interface_show_expands_the_header_of_std_msgs(setup):
    out = in_new_shell(setup, f"python -c '{SHOW}' nabi_msgs/msg/JointCommand")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    header = lines.index("std_msgs/Header header")
    assert lines[header + 1:header + 5] == ["\tbuiltin_interfaces/Time stamp", "\t\tint32 sec",
                                            "\t\tuint32 nanosec", "\tstring frame_id"], lines
    assert "float64[] position_rad" in lines


@pytest.mark.parametrize("setup", [SOURCED, EVALUATED], ids=["source_setup_bash", "eval_nabi_env"])
def test_pkg_list_holds_the_wheels_and_the_workspace(setup):
    out = in_new_shell(setup, f'python -c "{PKG_LIST}"')
    assert out.returncode == 0, out.stderr
    packages = set(out.stdout.split())
    assert {"std_msgs", "geometry_msgs", "rclpy", "builtin_interfaces"} <= packages, packages
    assert {"nabi_msgs", "nabi_sim", "nabi_control", "nabi_estimation", "nabi_hw", "nabi_bringup"} <= packages


def test_the_workspace_comes_before_the_wheels_and_nothing_is_added_twice():
    out = in_new_shell(SOURCED, f'. "{INSTALL}/setup.bash" && echo "$AMENT_PREFIX_PATH"')
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-1].split(":") == [str(INSTALL), str(VENV)]


def test_the_real_ros2cli_finds_them_where_there_is_one():
    ros2 = in_new_shell(SOURCED, "command -v ros2")
    if ros2.returncode != 0:
        pytest.skip("no ros2cli in this environment (it is not among the PyPI wheels)")
    show = in_new_shell(SOURCED, "ros2 interface show nabi_msgs/msg/JointCommand")
    assert show.returncode == 0 and "builtin_interfaces/Time stamp" in show.stdout, show.stderr
    listed = in_new_shell(SOURCED, "ros2 pkg list")
    assert "std_msgs" in listed.stdout.split(), listed.stdout


def test_a_sourced_full_ros_install_is_not_mixed_with_the_wheels(tmp_path):
    """A prefix with its own setup script that provides rclpy (what /opt/ros/jazzy looks like to
    the hook) on AMENT_PREFIX_PATH: the wheels are not appended, and the shell is told why."""
    full = tmp_path / "opt_ros_jazzy"
    (full / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (full / "share" / "ament_index" / "resource_index" / "packages" / "rclpy").touch()
    (full / "local_setup.sh").touch()
    out = in_new_shell(f'. "{INSTALL}/setup.bash"', 'echo "$AMENT_PREFIX_PATH"', AMENT_PREFIX_PATH=str(full))
    assert out.returncode == 0, out.stderr
    assert str(VENV) not in out.stdout.split(":") and str(full) in out.stdout
    assert f"{full} already provides ROS" in out.stderr


def test_another_active_virtual_environment_is_not_given_these_wheels(tmp_path):
    out = in_new_shell(f'. "{INSTALL}/setup.bash"', 'echo "$AMENT_PREFIX_PATH"', VIRTUAL_ENV=str(tmp_path))
    assert out.stdout.split()[-1] == str(INSTALL)
    assert "another virtual environment is active" in out.stderr


@pytest.mark.skipif(shutil.which("bash") is None, reason="no bash")
def test_scripts_nabi_env_prints_only_export_lines():
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "nabi"), "env"], env=NEW_TERMINAL,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines and all(line.startswith("export ") for line in lines), lines
    assert any(line.startswith("export AMENT_PREFIX_PATH=") for line in lines)
