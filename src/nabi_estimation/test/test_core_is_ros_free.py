"""STYLE.md 1 and 12: the estimation cores import no ROS and do no work at import time."""
import ast
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parents[1] / "nabi_estimation" / "core"
MODULES = sorted(p.stem for p in CORE.glob("*.py") if p.stem != "__init__")
ROS_ROOTS = {"rclpy", "rosidl_runtime_py", "builtin_interfaces", "std_msgs", "sensor_msgs",
             "nav_msgs", "geometry_msgs", "diagnostic_msgs", "nabi_msgs"}


@pytest.mark.parametrize("module", MODULES)
def test_core_module_imports_no_ros(module):
    tree = ast.parse((CORE / f"{module}.py").read_text())
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    assert not roots & ROS_ROOTS, f"{module} imports {roots & ROS_ROOTS}"


def test_importing_the_cores_loads_nothing_heavy():
    """No model is built and neither pinocchio, mujoco nor scipy is imported at import time."""
    import subprocess
    import sys

    modules = ", ".join(f"nabi_estimation.core.{m}" for m in MODULES)
    code = (f"import sys, {modules}; "
            "print(sorted(m for m in ('pinocchio', 'mujoco', 'scipy', 'filterpy') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"
