"""What the start scripts (start_sim, start_hil, start_robot) do alike around the Supervisor.

Where the workspace's install/ is (``NABI_WORKSPACE``, else the current directory), the one
line that refuses a graph some of whose nodes are not built, SIGINT and SIGTERM asking the
Supervisor to stop, starting the nodes in order, and the closing line with the graph's exit
code. No ROS.
"""
from __future__ import annotations

import os
import signal
import sys
from pathlib import Path
from typing import Iterable

from nabi_bringup.supervisor import NodeSpec, Supervisor


def install_dir() -> Path:
    """The workspace's install/ (``$NABI_WORKSPACE/install``, else ``./install``)."""
    return Path(os.environ.get("NABI_WORKSPACE", ".")) / "install"


def refuse_missing(script: str, missing: Iterable[NodeSpec]) -> bool:
    """Print the line naming the nodes of `missing` (not built) for `script`; True if any."""
    missing = list(missing)
    if not missing:
        return False
    names = ", ".join(f"{s.name} ({s.package}/{s.executable})" for s in missing)
    print(f"[nabi] {script}: not built: {names}; run scripts/nabi build. Nothing started.",
          file=sys.stderr, flush=True)
    return True


def stop_on_signals(supervisor: Supervisor) -> None:
    """SIGINT and SIGTERM ask the supervisor to stop the graph (in its stages)."""
    signal.signal(signal.SIGINT, supervisor.request_stop)
    signal.signal(signal.SIGTERM, supervisor.request_stop)


def start_all(supervisor: Supervisor, specs: Iterable[NodeSpec]) -> None:
    """Start the nodes of `specs` in their order."""
    for spec in specs:
        supervisor.start(spec)


def graph_stopped(outcome) -> int:
    """Print why the graph stopped (stderr if it failed) and return its exit code."""
    stream = sys.stderr if outcome.exit_code else sys.stdout
    print(f"[nabi] graph stopped: {outcome.reason}", file=stream, flush=True)
    return outcome.exit_code
