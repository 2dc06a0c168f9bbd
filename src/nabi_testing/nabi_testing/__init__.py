"""nabi_testing: the helpers the packages' tests and benchmarks share, declared by each user as
`<test_depend>nabi_testing</test_depend>` (no `sys.path` reaching into another folder).

- `graph_processes`: ROS domains claimed per graph, node processes started and stopped by group,
  waiting until nodes spin;
- `bringup_graph`: running `scripts/nabi sim` recorded, its output, its processes;
- `package_check`: a package's package.xml declares what its module, tests and benchmarks import;
- `isolation`: the algorithm cores import no ROS (STYLE.md rule 1).

It depends on no package of this workspace (rclpy, imported where needed, to wait for a node):
every package, nabi_msgs included, may test-depend on this one.
"""
from __future__ import annotations

import os
from pathlib import Path


def workspace_root() -> Path:
    """The checkout this runs in: $NABI_WORKSPACE (set by scripts/nabi), else the first folder
    above this file holding scripts/nabi (a source tree, src/nabi_testing/..., or its install/)."""
    if os.environ.get("NABI_WORKSPACE"):
        return Path(os.environ["NABI_WORKSPACE"])
    here = Path(__file__).resolve()
    for folder in here.parents:
        if (folder / "scripts" / "nabi").is_file() and (folder / "src").is_dir():
            return folder
    raise RuntimeError(f"no NABi-2 workspace above {here}, and NABI_WORKSPACE is not set")


def require(module: str):
    """Import `module`, a declared dependency of this workspace (rclpy, ament_index_python): its
    absence fails the test that needs it, with what to do, rather than skipping it."""
    import importlib
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ImportError(f"{module} is a declared dependency of the NABi-2 workspace and does not "
                          f"import ({exc}): run the tests in the workspace environment "
                          "(scripts/nabi test, or scripts/nabi dev python -m pytest ...)") from exc
