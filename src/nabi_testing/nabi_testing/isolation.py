"""Algorithm cores know nothing of ROS (STYLE.md rule 1): the one check, called per package.

A package names its core modules by glob patterns under its folder (every module of its `core/`
package, nabi_msgs' `nabi_model`, nabi_hw's serial drivers and device emulators, ...). None may
import a ROS module, directly or through another module. Checked twice: statically on the
source (direct imports, even inside functions), and by importing every core module in a fresh
interpreter and watching sys.modules (`modules_pulling_in`, also usable for other roots: "no
model library at import time", STYLE.md rule 12).
"""
from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

ROS_MODULES = ("rclpy", "rosidl_runtime_py", "launch", "launch_ros")

_PROBE = """
import importlib, json, sys
modules, roots = json.loads(sys.argv[1])
report = {}
for name in modules:
    try:
        importlib.import_module(name)
    except Exception as exc:
        report[name] = f"import failed: {type(exc).__name__}: {exc}"
        continue
    found = sorted(m for m in sys.modules if m.split(".")[0] in roots)
    if found:
        report[name] = "pulled in " + ", ".join(found[:3])
        break
print(json.dumps(report))
"""


def imported_roots(path: Path) -> set[str]:
    """The top-level names of every absolute import in a source file, those inside functions too."""
    tree = ast.parse(path.read_text(), filename=str(path))
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    return roots


def core_files(package_dir: Path, patterns) -> list[Path]:
    """The source files of a colcon package matching `patterns` (globs under package_dir)."""
    return sorted({p for pattern in patterns for p in package_dir.glob(pattern)})


def module_name(path: Path, package_dir: Path) -> str:
    """The import name of a module file of the colcon package in package_dir."""
    parts = list(path.relative_to(package_dir).parts)
    parts[-1] = parts[-1][:-3]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def direct_imports(files, roots=ROS_MODULES) -> dict[str, list[str]]:
    """{file: the `roots` it imports} for every file importing any of them directly."""
    found = {str(p): sorted(imported_roots(p) & set(roots)) for p in files}
    return {k: v for k, v in found.items() if v}


def modules_pulling_in(modules, roots=ROS_MODULES, timeout_s: float = 120.0) -> dict[str, str]:
    """Import `modules` one after the other in a fresh interpreter: {module: what went wrong}
    for one that fails to import, or the first that pulls a module of `roots` into sys.modules."""
    out = subprocess.run([sys.executable, "-c", _PROBE, json.dumps([list(modules), list(roots)])],
                         capture_output=True, text=True, timeout=timeout_s)
    if out.returncode != 0:
        return {"<probe>": out.stderr[-2000:]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def check_cores_ros_free(package_dir: Path, patterns, roots=ROS_MODULES) -> list[str]:
    """The problems of a package's core modules (empty list: they know nothing of ROS)."""
    files = core_files(package_dir, patterns)
    if not files:
        return [f"the core patterns {list(patterns)} match nothing in {package_dir.name}: "
                "they no longer follow the package layout"]
    problems = [f"{Path(f).relative_to(package_dir)} imports {', '.join(r)}"
                for f, r in direct_imports(files, roots).items()]
    report = modules_pulling_in([module_name(p, package_dir) for p in files], roots)
    problems += [f"{module}: {what}" for module, what in report.items()]
    return problems
