"""Algorithm cores know nothing of ROS (STYLE.md rule 1).

Core modules: every module under a `core/` package, the `nabi_model` package, and the serial
drivers and device emulators of nabi_hw. None may import rclpy, directly or through another
module. Checked twice: statically on the source (direct imports, even inside functions), and
by importing every core module in a fresh interpreter and watching sys.modules.
"""
import ast
import json
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
CORE_GLOBS = ("*/*/core/**/*.py", "nabi_msgs/nabi_model/**/*.py",
              "nabi_hw/nabi_hw/drivers/**/*.py", "nabi_hw/nabi_hw/emulators/**/*.py")
ROS_MODULES = ("rclpy", "rosidl_runtime_py", "launch", "launch_ros")


def core_files() -> list[Path]:
    files = {p for pattern in CORE_GLOBS for p in SRC.glob(pattern)}
    return sorted(files)


def module_name(path: Path) -> str:
    package_root = path.relative_to(SRC).parts[1:]  # drop the colcon package folder
    parts = list(package_root)
    parts[-1] = parts[-1][:-3]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_roots(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    return roots


def test_there_are_core_modules_to_check():
    assert len(core_files()) >= 5, "the core globs no longer match the package layout"


def test_no_core_module_imports_ros_directly():
    offenders = {str(p.relative_to(SRC)): sorted(imported_roots(p) & set(ROS_MODULES))
                 for p in core_files()}
    offenders = {k: v for k, v in offenders.items() if v}
    assert not offenders, f"core modules importing ROS: {offenders}"


def test_no_core_module_pulls_in_rclpy_transitively():
    modules = [module_name(p) for p in core_files()]
    probe = """
import importlib, json, sys
modules, ros_roots = json.loads(sys.argv[1])
report = {}
for name in modules:
    try:
        importlib.import_module(name)
    except Exception as exc:
        report[name] = f"import failed: {type(exc).__name__}: {exc}"
        continue
    ros = sorted(m for m in sys.modules if m.split(".")[0] in ros_roots)
    if ros:
        report[name] = "pulled in " + ", ".join(ros[:3])
        break
print(json.dumps(report))
"""
    out = subprocess.run([sys.executable, "-c", probe, json.dumps([modules, ROS_MODULES])], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert not report, f"core modules that fail to import or pull in ROS: {report}"
