"""Process supervision for the start scripts (they replace launch files).

Each node runs as its own process in its own process group (so a Ctrl-C in the terminal reaches
only the supervisor, which then stops the nodes in order), and is asked to die with SIGTERM should
the supervisor itself vanish (Linux PR_SET_PDEATHSIG), so no node outlives the start script. The
supervisor starts them, watches them, and on the first unexpected death names the dead node,
tells the rest (`on_failure`: the start scripts publish a diagnostics error and damping
commands), and stops the graph in stages: the command side first (controllers, estimator), then,
after `damping_grace_s`, the robot side (simulator or hardware managers: their command watchdog
has put the actuators into damping by then), and observers (the recorder) last, so the bag holds
the whole story. Each stage: SIGINT, then SIGTERM, then SIGKILL after bounded waits.

A node listed in `finishers` may end the graph with status 0 (the simulator does, after
`--duration` of simulated time). Ctrl-C or SIGTERM stops everything cleanly. A node marked
`check_exit` (the recorder: its exit status says whether the bag was finished) makes the outcome
a failure if it exits non-zero while being stopped. The supervisor only ever signals processes
it started, by their process group ids.
"""
from __future__ import annotations

import ctypes
import importlib.util
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

STAGE_COMMAND = 0   # controllers, estimator: stopped first, so commands stop
STAGE_ROBOT = 1     # simulator or hardware managers: stopped once the actuators are damping
STAGE_OBSERVER = 2  # recorder: stopped last
PR_SET_PDEATHSIG = 1


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: `ros2 run <package> <executable>` plus its ROS arguments.

    module: the Python module of the executable, run as `python -m` when the executable is not
    installed (yet): `scripts/nabi dev` runs src/ without a build.
    """
    name: str
    package: str
    executable: str
    ros_args: tuple[str, ...] = ()
    delivered_by: str = ""  # who delivers it, said when it is missing
    module: str = ""
    stage: int = STAGE_COMMAND
    check_exit: bool = False
    realtime: str = ""  # NABI_RT for this node (nabi_model.realtime), '' = the environment's
    args: tuple[str, ...] = ()  # plain arguments before --ros-args (a process without ROS)

    def path(self, install_prefix: Path) -> Path:
        return install_prefix / "lib" / self.package / self.executable

    def command(self, install_prefix: Path) -> list[str] | None:
        """The command line that runs the node, or None if it is neither installed nor importable."""
        path = self.path(install_prefix)
        if os.access(path, os.X_OK):
            cmd = [sys.executable, str(path)]
        elif self.module and _importable(self.module):
            cmd = [sys.executable, "-m", self.module]
        else:
            return None
        return cmd + list(self.args) + (["--ros-args", *self.ros_args] if self.ros_args else [])


def _importable(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ImportError:  # the parent package is missing
        return False


def _death_signal_setter() -> Callable[[], None] | None:
    """A function to run in the child before exec: SIGTERM when the supervisor dies (Linux).

    Looked up before any fork, so the child only makes one foreign call (start nodes before
    creating threads: preexec functions and threads do not mix)."""
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    return lambda: prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM))


EXIT_CONFIGURATION = 2
"""The exit status of a node (nabi_ros.run_node) and of a start script that refused its
configuration: a bad, unknown or missing parameter or file."""


@dataclass
class Outcome:
    exit_code: int
    reason: str
    dead_node: str | None = None
    returncodes: dict[str, int | None] = field(default_factory=dict)


class Supervisor:
    """on_failure(dead_node, grace_s): called once when a node dies unexpectedly, after the
    command side has been stopped and before the robot side is; it may block for up to grace_s
    (the start scripts publish damping commands meanwhile)."""

    def __init__(self, install_prefix: Path, poll_s: float = 0.05, stop_timeout_s: float = 5.0,
                 damping_grace_s: float = 1.0,
                 on_failure: Callable[[str, float], None] | None = None):
        if not damping_grace_s >= 0:
            raise ValueError(f"damping_grace_s must be >= 0, got {damping_grace_s}")
        self._install = install_prefix
        self._poll_s = poll_s
        self._stop_timeout_s = stop_timeout_s
        self._damping_grace_s = damping_grace_s
        self._on_failure = on_failure
        self._procs: dict[str, subprocess.Popen] = {}
        self._specs: dict[str, NodeSpec] = {}
        self._stop_requested = False
        self._preexec = _death_signal_setter()

    def available(self, specs: list[NodeSpec]) -> tuple[list[NodeSpec], list[NodeSpec]]:
        present = [s for s in specs if s.command(self._install) is not None]
        missing = [s for s in specs if s not in present]
        return present, missing

    def start(self, spec: NodeSpec, env: dict | None = None) -> None:
        cmd = spec.command(self._install)
        if cmd is None:
            raise FileNotFoundError(f"{spec.package}/{spec.executable} is neither installed nor importable")
        if spec.realtime:
            env = dict(os.environ if env is None else env, NABI_RT=spec.realtime)
        self._procs[spec.name] = subprocess.Popen(cmd, env=env, start_new_session=True,
                                                  preexec_fn=self._preexec)
        self._specs[spec.name] = spec
        how = f"python -m {spec.module}" if cmd[1] == "-m" else f"{spec.package}/{spec.executable}"
        rt = f" [NABI_RT={spec.realtime}]" if spec.realtime else ""
        print(f"[nabi] started {spec.name} (pid {self._procs[spec.name].pid}): {how}{rt}", flush=True)

    def returncode(self, name: str) -> int | None:
        proc = self._procs.get(name)
        return None if proc is None else proc.poll()

    @property
    def stop_requested(self) -> bool:
        return self._stop_requested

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
                elif code == EXIT_CONFIGURATION:
                    # the node said why in one line (nabi_ros.run_node); the graph exits as it did
                    outcome = Outcome(EXIT_CONFIGURATION, f"node {name} refused its configuration "
                                      f"(exit status {code})", dead_node=name)
                    print(f"[nabi] node {name} refused its configuration: stopping the graph, "
                          "robot to damping", file=sys.stderr, flush=True)
                else:
                    outcome = Outcome(1, f"node {name} died with exit status {code}", dead_node=name)
                    print(f"[nabi] node {name} died with exit status {code}: stopping the graph, "
                          "robot to damping", file=sys.stderr, flush=True)
                break
            time.sleep(self._poll_s)
        expected = {n: p.returncode for n, p in self._procs.items() if p.poll() is not None}
        outcome.returncodes = self.stop_all(failed_node=outcome.dead_node)
        if outcome.exit_code == 0:
            bad = {n: c for n, c in outcome.returncodes.items()
                   if n not in expected and self._specs[n].check_exit and c != 0}
            if bad:
                name, code = next(iter(bad.items()))
                outcome = Outcome(1, f"node {name} did not stop cleanly (exit status {code})",
                                  dead_node=name, returncodes=outcome.returncodes)
        return outcome

    def stop_all(self, failed_node: str | None = None) -> dict[str, int | None]:
        """Stop every node, stage by stage; returns their exit statuses."""
        for stage in (STAGE_COMMAND, STAGE_ROBOT, STAGE_OBSERVER):
            self._stop([p for n, p in self._procs.items() if self._stage(n) == stage])
            if stage == STAGE_COMMAND and failed_node is not None and self._on_failure is not None:
                try:
                    self._on_failure(failed_node, self._damping_grace_s)
                except Exception as exc:  # noqa: BLE001 - telling the others must never block stopping
                    print(f"[nabi] could not tell the graph that {failed_node} died: {exc}",
                          file=sys.stderr, flush=True)
        self._stop(list(self._procs.values()))  # any stage not listed above
        return {name: proc.poll() for name, proc in self._procs.items()}

    def _stage(self, name: str) -> int:
        spec = self._specs.get(name)
        return spec.stage if spec is not None else STAGE_COMMAND

    def _stop(self, procs: list[subprocess.Popen]) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [p for p in procs if p.poll() is None]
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
