"""tf2_msgs, stood in for where the PyPI wheels carry none (issue 18 item 2): /tf and /tf_static
carry the standard tf2_msgs/msg/TFMessage -- the same name and definition as upstream, so the
same type hash, which is what rviz, Foxglove and bag readers match -- and the workspace builds its
own tf2_msgs only where no installed prefix has one, so that a full ROS install's wins and
nothing of ours shadows it (scripts/nabi: --packages-skip; the package's CMakeLists: installs
nothing)."""
import importlib.machinery
import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# tf2_msgs/msg/TFMessage of ROS 2 Jazzy (ros2/geometry2 0.36), as the Jazzy type-hash table of
# copper-rs (components/payloads/cu_ros_payloads/all_rihs.md, extracted from a Jazzy install)
# lists it; the same table's geometry_msgs/msg/Point hash is the one of the wheels here
# (checked below), so the table is Jazzy's.
UPSTREAM_JAZZY_HASHES = {
    "tf2_msgs/msg/TFMessage": "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
    "geometry_msgs/msg/Point": "RIHS01_6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881",
}


def nabi_script():
    """scripts/nabi as a module (it is a script without a .py suffix)."""
    loader = importlib.machinery.SourceFileLoader("nabi_script", str(ROOT / "scripts" / "nabi"))
    spec = importlib.util.spec_from_loader("nabi_script", loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def installed_type_hash(type_name: str) -> str:
    from ament_index_python.packages import get_package_share_directory
    package, kind, name = type_name.split("/")
    description = Path(get_package_share_directory(package)) / kind / f"{name}.json"
    hashes = json.loads(description.read_text())["type_hashes"]
    return next(h["hash_string"] for h in hashes if h["type_name"] == type_name)


@pytest.mark.parametrize("type_name", sorted(UPSTREAM_JAZZY_HASHES))
def test_type_hash_is_upstream_jazzys(type_name):
    assert installed_type_hash(type_name) == UPSTREAM_JAZZY_HASHES[type_name]


def test_the_python_type_is_the_standard_one():
    from geometry_msgs.msg import TransformStamped
    from rclpy.serialization import deserialize_message, serialize_message
    from tf2_msgs.msg import TFMessage
    msg = TFMessage(transforms=[TransformStamped(child_frame_id="base_link")])
    msg.transforms[0].header.frame_id = "odom"
    msg.transforms[0].transform.rotation.w = 1.0
    back = deserialize_message(serialize_message(msg), TFMessage)
    assert back.transforms[0].header.frame_id == "odom" and back.transforms[0].child_frame_id == "base_link"


def fake_prefix(root: Path, package: str) -> Path:
    marker = root / "share" / "ament_index" / "resource_index" / "packages" / package
    marker.parent.mkdir(parents=True)
    marker.touch()
    return root


def test_build_skips_a_stand_in_another_prefix_has(tmp_path):
    nabi = nabi_script()
    other = fake_prefix(tmp_path / "opt_ros_jazzy", "tf2_msgs")
    environ = {"AMENT_PREFIX_PATH": os.pathsep.join([str(nabi.INSTALL), str(other)])}
    if nabi.installed_elsewhere("tf2_msgs", {}) is not None:
        pytest.skip("this environment has a tf2_msgs of its own")
    assert nabi.installed_elsewhere("tf2_msgs", environ) == other
    assert nabi.skipped_stand_ins(environ) == {"tf2_msgs": other}
    # the workspace's own install/ (which holds the stand-in once built) is not "elsewhere"
    assert (nabi.INSTALL / "share" / "ament_index" / "resource_index" / "packages" / "tf2_msgs").is_file()
    assert nabi.skipped_stand_ins({"AMENT_PREFIX_PATH": str(nabi.INSTALL)}) == {}
    assert nabi.skipped_stand_ins({}) == {}


@pytest.mark.skipif(shutil.which("cmake") is None, reason="no cmake")
@pytest.mark.parametrize("other_installed", [True, False])
def test_cmake_installs_nothing_beside_another_tf2_msgs(tmp_path, other_installed):
    """A plain `colcon build` in an environment that has tf2_msgs (a sourced full ROS install):
    the package's configure step says so and its install step installs nothing. Without one it
    goes on to rosidl (here only as far as the configure step, which finds rosidl)."""
    prefixes = [sys.prefix]  # the wheels' prefix only: the built workspace has a tf2_msgs too
    if other_installed:
        prefixes.insert(0, str(fake_prefix(tmp_path / "other", "tf2_msgs")))
    env = dict(os.environ, AMENT_PREFIX_PATH=os.pathsep.join(p for p in prefixes if p))
    build, install = tmp_path / "build", tmp_path / "install"
    configure = subprocess.run(
        ["cmake", "-S", str(ROOT / "src" / "tf2_msgs"), "-B", str(build),
         f"-DCMAKE_INSTALL_PREFIX={install}", "-DBUILD_TESTING=OFF"],
        env=env, capture_output=True, text=True, timeout=300)
    said = "tf2_msgs: using the one installed in" in configure.stdout
    if not other_installed:
        assert not said, configure.stdout
        return  # (building rosidl's type support here would take a minute: the suite built it)
    assert configure.returncode == 0, configure.stdout + configure.stderr
    assert said and str(tmp_path / "other") in configure.stdout
    subprocess.run(["cmake", "--install", str(build)], env=env, check=True, capture_output=True,
                   timeout=120)
    assert not install.exists() or not any(p.is_file() for p in install.rglob("*"))


def test_a_stand_in_built_earlier_is_removed_when_skipped(tmp_path, monkeypatch):
    """Built once (no tf2_msgs elsewhere), then another prefix gets one: what the earlier build
    installed goes, so the workspace's copy does not shadow the other prefix's."""
    nabi = nabi_script()
    install, build = tmp_path / "install", tmp_path / "build"
    monkeypatch.setattr(nabi, "INSTALL", install)
    monkeypatch.setattr(nabi, "BUILD", build)
    ours = [install / "share" / "ament_index" / "resource_index" / "packages" / "tf2_msgs",
            install / "lib" / "python3.11" / "site-packages" / "tf2_msgs" / "__init__.py"]
    outside = tmp_path / "elsewhere.txt"
    for path in ours + [outside]:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.touch()
    (build / "tf2_msgs").mkdir(parents=True)
    manifest = build / "tf2_msgs" / "install_manifest.txt"
    manifest.write_text("\n".join(str(p) for p in ours + [outside]) + "\n")
    assert nabi.remove_installed("tf2_msgs") == 2
    assert not any(p.exists() for p in ours) and outside.exists() and not manifest.exists()
    assert nabi.remove_installed("tf2_msgs") == 0
