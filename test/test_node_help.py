"""`--help` and `-h` on every installed executable (what `ros2 run PACKAGE EXECUTABLE --help`
runs) print its usage and exit 0 by themselves, starting nothing: no middleware (no log line of
rclpy), no simulation (`ros2 run nabi_sim sim_node --help` used to start one, a second /clock
beside a running graph). A node lists each parameter of its PARAMS table -- the table it declares
from, which run_node holds it to at every start -- with type, default, range or choices and
description; the flag is found before the `--ros-args ...` that `ros2 run` appends."""
import importlib
import inspect
import subprocess
from pathlib import Path

import pytest

from nabi_testing.graph_processes import claim_domain, isolated_env
from nabi_testing.package_check import console_scripts
from nabi_testing import require

rclpy = require("rclpy")
from ament_index_python.packages import get_package_prefix  # noqa: E402
from rclpy.node import Node  # noqa: E402

from nabi_ros.parameters import spec, type_name  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = [(package_dir.name, *script) for package_dir in sorted((ROOT / "src").glob("*/"))
           if (package_dir / "setup.py").exists() for script in console_scripts(package_dir)]
NOT_NODES = {"nabi_bear_emulator", "nabi_vn100_emulator", "hil_world_plain",  # argparse programs
             "energetics"}  # (nabi_study: the chapter 6 study, `scripts/nabi study energetics`)


def node_class(module_name: str):
    """The node class a module defines with a PARAMS table, or None (not a ROS node)."""
    module = importlib.import_module(module_name)
    classes = [c for c in vars(module).values() if inspect.isclass(c) and issubclass(c, Node)
               and c.__module__ == module.__name__ and "PARAMS" in vars(c)]
    assert len(classes) <= 1, classes
    return classes[0] if classes else None


def test_every_node_entry_point_is_covered():
    names = {script for _, script, _, _ in SCRIPTS}
    assert {"sim_node", "hil_world", "hold_peer", "gait_controller", "estimator_node",
            "bear_manager", "imu_manager", "recorder", "teleop"} | NOT_NODES <= names, names
    for _, script, module, _ in SCRIPTS:
        assert (node_class(module) is None) == (script in NOT_NODES), script


def shown(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, str) else str(value)


@pytest.mark.parametrize("package, script, module", [s[:3] for s in SCRIPTS],
                         ids=[s[1] for s in SCRIPTS])
def test_help_prints_the_parameters_and_exits_0_starting_nothing(package, script, module):
    executable = Path(get_package_prefix(package)) / "lib" / package / script
    assert executable.exists(), f"{executable}: not installed where ros2 run looks"
    env = isolated_env(claim_domain("node_help"))
    cls = node_class(module)
    for args in (["--help"], ["-h", "--ros-args", "-p", "use_sim_time:=true"]):
        # a node that started instead would not end by itself: the timeout fails the test
        out = subprocess.run([str(executable), *args], env=env, capture_output=True, text=True,
                             timeout=120)
        assert out.returncode == 0, (args, out.stderr)
        assert out.stdout.startswith("usage:"), out.stdout[:300]
        assert "Traceback" not in out.stderr and "[INFO]" not in out.stderr + out.stdout, out.stderr
        if cls is None:
            continue
        lines = out.stdout.splitlines()
        for name, entry in cls.PARAMS.items():
            s = spec(entry)
            head = [i for i, line in enumerate(lines) if line.startswith(f"  {name}  ")]
            assert len(head) == 1, f"{script} --help: {name} listed {len(head)} times"
            end = next((i for i in range(head[0] + 1, len(lines)) if not lines[i].startswith("      ")),
                       len(lines))
            text = " ".join(" ".join(lines[head[0]:end]).split())  # this parameter's lines
            assert f"{type_name(s)}, default {shown(s.default)}" in text, text
            assert (", tunable" in text) == s.tunable, text
            assert " ".join(s.description.split()[:4]) in text, text
