"""Cores and drivers know nothing of ROS; importing them starts nothing (STYLE.md 1, 12)."""
import json
import subprocess
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[1]
MODULES = ["nabi_hw.core.bear_registers", "nabi_hw.core.bear_protocol",
           "nabi_hw.core.vn100_protocol", "nabi_hw.core.clock_sync",
           "nabi_hw.drivers.transport", "nabi_hw.drivers.reconnect", "nabi_hw.drivers.bear_bus",
           "nabi_hw.drivers.vn100", "nabi_hw.emulators.pty_server", "nabi_hw.emulators.bear",
           "nabi_hw.emulators.vn100", "nabi_hw.config", "nabi_hw.bear_commands",
           "nabi_hw.bear_limits", "nabi_hw.bear_backend", "nabi_hw.merge"]

PROBE = """
import importlib, json, os, sys, threading
fds = len(os.listdir('/proc/self/fd'))
for m in json.loads(sys.argv[1]):
    importlib.import_module(m)
print(json.dumps({"ros": sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'launch')),
                  "serial": 'serial' in sys.modules,
                  "threads": threading.active_count(),
                  "new_fds": len(os.listdir('/proc/self/fd')) - fds}))
"""


def test_imports_pull_in_no_ros_start_no_threads_open_nothing():
    env_path = f"{PKG}:{PKG.parent / 'nabi_msgs'}"
    out = subprocess.run([sys.executable, "-c", PROBE, json.dumps(MODULES)], capture_output=True,
                         text=True, timeout=60, env={"PYTHONPATH": env_path, "PATH": "/usr/bin"})
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report == {"ros": [], "serial": False, "threads": 1, "new_fds": 0}
