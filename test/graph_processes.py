"""Starting and stopping the node processes of a graph test (used by the packages' graph tests
and the cross-package tests). Only processes started here are signalled, by process group."""
from __future__ import annotations

import os
import signal
import subprocess
import sys


def isolated_env(domain_id: int) -> dict:
    """The environment of one graph test: its own DDS domain, discovery on localhost only."""
    return dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


def start_node(module: str, *ros_args: str, env: dict) -> subprocess.Popen:
    """Run `python -m module --ros-args ...` in its own process group."""
    cmd = [sys.executable, "-m", module]
    if ros_args:
        cmd += ["--ros-args", *ros_args]
    return subprocess.Popen(cmd, env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def stop_nodes(procs) -> None:
    """SIGINT every process group still running, then SIGKILL what has not ended in 10 s."""
    procs = list(procs)
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
    for proc in procs:
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
