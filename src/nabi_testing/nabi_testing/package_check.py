"""Checks every colcon package runs on itself: its package.xml tells the truth.

Used by each package's own `test/test_package_<name>.py` (so `colcon test` checks every package)
and by the cross-package tests. What is checked: every declared dependency imports, everything
the package imports -- its module, its tests and its benchmarks (test_depend is enough for what
only those import) -- is declared, and its console scripts resolve. Plain Python; no ROS needed
to parse, the workspace env to import.
"""
from __future__ import annotations

import ast
import configparser
import importlib
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from nabi_testing import workspace_root
from nabi_testing.isolation import imported_roots as file_imported_roots

# folders of a package besides its module whose imports must be declared too
SCANNED_FOLDERS = ("test", "benchmarks")
# Benchmarks importing a package that depends on theirs: not declarable (colcon orders packages
# by their test dependencies too, and would find a cycle). nabi_control's graph benchmarks
# (bench_graph_gaits.py, probe_turn.py) run the whole graph through nabi_bringup; their place
# is nabi_bringup's benchmarks/ (not moved in issue 16: they are the gait figures' commands).
DOWNSTREAM_BENCHMARK_IMPORTS = {"nabi_control": {"nabi_bringup"}}
# rosdep keys whose Python module has another name
ROSDEP_TO_MODULE = {"python3-numpy": "numpy", "python3-serial": "serial", "python3-yaml": "yaml",
                    "python3-matplotlib": "matplotlib", "python3-pytest": "pytest",
                    "pinocchio": "pinocchio", "python3-scipy": "scipy", "python3-filterpy": "filterpy",
                    "python3-pil": "PIL"}
MODULE_TO_ROSDEP = {v: k for k, v in ROSDEP_TO_MODULE.items()}
# Packages with no rosdep key: they come from PyPI and must be listed in requirements.in
PIP_ONLY = {"mujoco": "mujoco", "filterpy": "filterpy", "mcap": "mcap", "mcap_ros2": "mcap-ros2-support",
            "rosbags": "rosbags", "casadi": "casadi", "dask": "dask", "tqdm": "tqdm"}
BUILD_ONLY_KEYS = {"ament_cmake", "ament_cmake_python", "rosidl_default_generators",
                   "rosidl_default_runtime", "ament_cmake_pytest"}


def declared_dependencies(package_dir: Path) -> set[str]:
    root = ET.parse(package_dir / "package.xml").getroot()
    tags = ("depend", "exec_depend", "build_depend", "test_depend", "build_export_depend")
    return {el.text.strip() for tag in tags for el in root.findall(tag)}


def imported_roots(package_dir: Path) -> set[str]:
    """The top-level modules the package imports, from its module, test/ and benchmarks/, less
    its own and the modules of those folders (a test's helper beside it, a benchmark's scenarios)."""
    name = package_dir.name
    sources = list((package_dir / name).rglob("*.py"))
    local: set[str] = set()
    for folder in SCANNED_FOLDERS:
        files = list((package_dir / folder).rglob("*.py"))
        sources += files
        local |= {p.stem for p in files} | {p.parent.name for p in files}
    roots: set[str] = set()
    for source in sources:
        roots |= file_imported_roots(source)
    return roots - {name} - local


def workspace_packages() -> set[str]:
    return {p.parent.name for p in (workspace_root() / "src").glob("*/package.xml")}


def check_package(package_dir: Path) -> list[str]:
    """Return the problems found (empty list: the manifest is honest)."""
    problems: list[str] = []
    declared = declared_dependencies(package_dir)
    for key in sorted(declared - BUILD_ONLY_KEYS):
        module = ROSDEP_TO_MODULE.get(key, key)
        try:
            importlib.import_module(module)
        except ImportError as exc:
            problems.append(f"declared dependency {key} does not import as {module}: {exc}")
    requirements = (workspace_root() / "requirements.in").read_text()
    stdlib = set(sys.stdlib_module_names)
    for root in sorted(imported_roots(package_dir)):
        if root in stdlib:
            continue
        if root in PIP_ONLY:
            if not re.search(rf"^{re.escape(PIP_ONLY[root])}\b", requirements, re.M):
                problems.append(f"imports {root}, which is not in requirements.in")
            continue
        if root in ("nabi_model", "nabi_ros"):
            root = "nabi_msgs"  # installed by the nabi_msgs package
        key = MODULE_TO_ROSDEP.get(root, root)
        if key in DOWNSTREAM_BENCHMARK_IMPORTS.get(package_dir.name, ()):
            continue
        if key not in declared:
            problems.append(f"imports {root} but package.xml does not declare {key}")
    problems += check_entry_points(package_dir)
    return problems


def check_entry_points(package_dir: Path) -> list[str]:
    """Every console script must name an importable callable, and install into lib/<pkg>."""
    problems = []
    cfg = configparser.ConfigParser()
    cfg.read(package_dir / "setup.cfg")
    name = package_dir.name
    for section, key in (("develop", "script_dir"), ("install", "install_scripts")):
        if cfg.get(section, key, fallback="") != f"$base/lib/{name}":
            problems.append(f"setup.cfg [{section}] {key} must be $base/lib/{name}")
    for script, module, attr in console_scripts(package_dir):
        target = f"{module}:{attr}"
        try:
            if not callable(getattr(importlib.import_module(module), attr)):
                problems.append(f"entry point {script}: {target} is not callable")
        except (ImportError, AttributeError) as exc:
            problems.append(f"entry point {script}: {target} does not resolve: {exc}")
    return problems


def console_scripts(package_dir: Path) -> list[tuple[str, str, str]]:
    """(script, module, function) of every console script in the package's setup.py."""
    scripts = []
    tree = ast.parse((package_dir / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and "=" in node.value \
                and ":" in node.value and node.value.count("=") == 1:
            script, target = (s.strip() for s in node.value.split("="))
            module, _, attr = target.partition(":")
            scripts.append((script, module, attr))
    return scripts
