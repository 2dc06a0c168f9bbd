"""Process supervision for the start scripts (they replace launch files).

Each node runs as its own process in its own process group. The supervisor starts them, watches
them, and on the first unexpected death names the dead node, stops the rest (SIGINT, then
SIGTERM, then SIGKILL after bounded waits) and reports failure. A node listed in `finishers` may
end the graph with status 0 (the simulator does, after `--duration` of simulated time). Ctrl-C
stops everything cleanly. It only ever signals processes it started, by their process ids.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: `ros2 run <package> <executable>` plus its ROS arguments."""
    name: str
    package: str
    executable: str
    ros_args: tuple[str, ...] = ()
    delivered_by: str = ""  # who delivers it, said when it is missing

    def path(self, install_prefix: Path) -> Path:
        return install_prefix / "lib" / self.package / self.executable


@dataclass
class Outcome:
    exit_code: int
    reason: str
    dead_node: str | None = None
    returncodes: dict[str, int | None] = field(default_factory=dict)


class Supervisor:
    def __init__(self, install_prefix: Path, poll_s: float = 0.05, stop_timeout_s: float = 5.0):
        self._install = install_prefix
        self._poll_s = poll_s
        self._stop_timeout_s = stop_timeout_s
        self._procs: dict[str, subprocess.Popen] = {}
        self._stop_requested = False

    def available(self, specs: list[NodeSpec]) -> tuple[list[NodeSpec], list[NodeSpec]]:
        present = [s for s in specs if os.access(s.path(self._install), os.X_OK)]
        missing = [s for s in specs if s not in present]
        return present, missing

    def start(self, spec: NodeSpec, env: dict | None = None) -> None:
        cmd = [sys.executable, str(spec.path(self._install))]
        if spec.ros_args:
            cmd += ["--ros-args", *spec.ros_args]
        self._procs[spec.name] = subprocess.Popen(cmd, env=env, start_new_session=True)
        print(f"[nabi] started {spec.name} (pid {self._procs[spec.name].pid}): "
              f"{spec.package}/{spec.executable}", flush=True)

    def request_stop(self, *_args) -> None:
        self._stop_requested = True

    def wait(self, finishers: tuple[str, ...] = ()) -> Outcome:
        """Block until a node dies, a finisher ends, or a stop is requested; then stop all."""
        outcome = Outcome(0, "stopped on request")
        while not self._stop_requested:
            ended = {n: p.returncode for n, p in self._procs.items() if p.poll() is not None}
            if ended:
                name, code = next(iter(ended.items()))
                if name in finishers and code == 0:
                    outcome = Outcome(0, f"{name} finished")
                else:
                    outcome = Outcome(1, f"node {name} died with exit status {code}", dead_node=name)
                break
            time.sleep(self._poll_s)
        outcome.returncodes = self.stop_all()
        return outcome

    def stop_all(self) -> dict[str, int | None]:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [p for p in self._procs.values() if p.poll() is None]
            if not alive:
                break
            for proc in alive:
                try:
                    os.killpg(proc.pid, sig)  # the node's own group: it and anything it started
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + self._stop_timeout_s
            while time.monotonic() < deadline and any(p.poll() is None for p in alive):
                time.sleep(self._poll_s)
        return {name: proc.poll() for name, proc in self._procs.items()}
