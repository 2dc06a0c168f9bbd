"""Helpers of the bringup graph tests (nabi_bringup's and the cross-package ones in test/): DDS
isolation, clean-up, a recorded `scripts/nabi sim` run."""
import os
import signal
import subprocess
import sys
from pathlib import Path

from nabi_testing import workspace_root
from nabi_testing.graph_processes import claim_domain


def domain_id(salt: int) -> int:
    """The ROS_DOMAIN_ID of test `salt`, claimed so no other test process uses it meanwhile."""
    return claim_domain(("bringup", salt))


def ros_env(salt: int) -> dict:
    return dict(os.environ, ROS_DOMAIN_ID=str(domain_id(salt)), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                PYTHONUNBUFFERED="1")


def namespace(salt: int) -> str:
    """A graph namespace no other test (or session sharing the domain) uses."""
    return f"/t{os.getpid()}_{salt}"


def stop_process(proc: subprocess.Popen, timeout_s: float = 20.0) -> int | None:
    """SIGINT the process group we started, then SIGKILL if it lingers; returns the exit status."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        except ProcessLookupError:
            pass
    return proc.returncode


class Output:
    """Collects a child's merged stdout/stderr lines in a thread (so its pipe never fills)."""

    def __init__(self, proc: subprocess.Popen):
        import threading
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self._thread.start()

    def _read(self, proc) -> None:
        for line in proc.stdout:
            self.lines.append(line.rstrip("\n"))

    def text(self) -> str:
        return "\n".join(self.lines)

    def join(self, timeout_s: float = 10.0) -> str:
        self._thread.join(timeout_s)
        return self.text()


def started_pids(text: str) -> dict[str, int]:
    """The start script's '[nabi] started NAME (pid N): ...' lines, as NAME -> N."""
    import re
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"\[nabi\] started (\w+) \(pid (\d+)\)", text)}


def alive(pid: int) -> bool:
    """True while the process exists and is not a zombie."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def run_recorded_sim(salt: int, bag: Path, ns: str, duration_s: float, *options: str,
                     timeout_s: float = 300.0) -> tuple[int | None, str]:
    """`scripts/nabi sim --headless` in lockstep at normal scheduling for `duration_s` of
    simulated time, recorded into `bag`, in namespace `ns` and test `salt`'s domain, with
    `options` added; waits for it (stopping it after `timeout_s`) and returns (exit status,
    its output). The real entry point: setup is a no-op on a built tree, then it execs python -m
    nabi_bringup.start_sim in the workspace environment, keeping this pid."""
    nabi = workspace_root() / "scripts" / "nabi"
    proc = subprocess.Popen([sys.executable, str(nabi), "sim", "--headless", "--duration",
                             str(duration_s), "--clock", "lockstep", "--scheduling", "normal",
                             "--record", str(bag), "--namespace", ns, *options],
                            env=ros_env(salt), start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    finally:
        stop_process(proc)
    return proc.returncode, out
