"""Starting and stopping the node processes of a graph test (used by the packages' graph tests
and the cross-package tests), and the ROS domain each graph runs in. Only processes started here
are signalled, by process group."""
from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

# 0 is every user's default; 42-44 are kept free for interactive runs beside the tests
DOMAINS = [d for d in range(1, 102) if d not in (42, 43, 44)]
_LOCK_DIR = Path(tempfile.gettempdir()) / "nabi_ros_domains"
_claimed: dict[object, int] = {}
_locks: dict[int, object] = {}


def claim_domain(key: object) -> int:
    """A ROS_DOMAIN_ID no other process on this machine has claimed, the same one for the same
    key within this process. colcon runs two packages' tests at once: domains picked from the
    pid alone collided now and then, mixing two graphs. A claim is an exclusive lock on
    /tmp/nabi_ros_domains/<id>.lock, released when this process ends, however it ends."""
    start = os.getpid() % len(DOMAINS)
    return _claim(key, DOMAINS[start:] + DOMAINS[:start])


def _claim(key: object, order: list[int]) -> int:
    """claim_domain, trying the domains in this order."""
    if key in _claimed:
        return _claimed[key]
    # shared by every user of the machine (DDS domains are): anyone may create and lock in it
    _LOCK_DIR.mkdir(exist_ok=True)
    try:
        os.chmod(_LOCK_DIR, 0o1777)
    except OSError:  # another user's directory, already made so
        pass
    for domain in order:
        if domain in _locks:
            continue
        try:
            fd = os.open(_LOCK_DIR / f"{domain}.lock", os.O_RDWR | os.O_CREAT, 0o666)
        except OSError:  # a lock file of another user we may not open: theirs
            continue
        try:
            os.fchmod(fd, 0o666)  # the umask took write from the others
        except OSError:  # not ours: already made so by its owner
            pass
        handle = os.fdopen(fd, "r+")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _locks[domain] = handle
        _claimed[key] = domain
        return domain
    raise RuntimeError(f"every ROS domain in {order} is claimed (locks in {_LOCK_DIR})")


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


def cpu_hogs(count: int) -> list[subprocess.Popen]:
    """`count` CPU-bound processes at normal priority (a benchmark's load beside the graph).
    Each has its own process group, no stdout (a pipe read after the benchmark must not wait for
    them) and dies with the process that started it, also when that one is SIGKILLed (a
    `timeout -s KILL` used to leave them spinning). Stop them with stop_nodes."""
    import ctypes
    prctl = ctypes.CDLL("libc.so.6", use_errno=True).prctl  # looked up here, not in the child

    def _die_with_parent() -> None:  # in the child before exec: nothing but the system call
        prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG = 1
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True,
                             stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, preexec_fn=_die_with_parent)
            for _ in range(count)]


def context_switches(pid: int | str = "self") -> int:
    """Context switches (voluntary and not) of every thread of a process so far, from /proc:
    how often it slept and was woken, its middleware's threads included (benchmarks)."""
    import glob
    n = 0
    for status in glob.glob(f"/proc/{pid}/task/*/status"):
        try:
            with open(status) as f:
                for line in f:
                    if line.startswith(("voluntary_ctxt_switches", "nonvoluntary_ctxt_switches")):
                        n += int(line.split()[1])
        except OSError:
            pass  # a thread that ended meanwhile
    return n


def wait_until_spinning(domain_id: int, names, timeout_s: float = 120.0) -> None:
    """Return once every node in `names` (node names, with their namespace if any) answers its
    list_parameters service on domain `domain_id`: its constructor has finished and its loop
    spins, so its subscriptions exist. The timeout only bounds a failure (AssertionError)."""
    import time

    import rclpy
    from rcl_interfaces.srv import ListParameters
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node("_nabi_wait_until_spinning", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + timeout_s
    try:
        for name in names:
            service = f"{name if name.startswith('/') else '/' + name}/list_parameters"
            client = node.create_client(ListParameters, service)
            answered = False
            while not answered:
                assert time.monotonic() < deadline, f"{name} did not answer {service} within {timeout_s:.0f} s"
                if not client.wait_for_service(timeout_sec=0.5):
                    continue
                future = client.call_async(ListParameters.Request())
                while not future.done() and time.monotonic() < deadline:
                    executor.spin_once(timeout_sec=0.05)
                answered = future.done() and future.result() is not None
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
