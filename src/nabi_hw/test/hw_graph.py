"""Test helpers for graph tests: real node and emulator processes, an rclpy test node in the
test process, and waiting for conditions (never fixed sleeps as assertions).

Every process is started in its own session with output to a log file (a pipe could fill and
block it) and is stopped by :meth:`Processes.stop_all` (SIGINT, then SIGTERM, then SIGKILL,
by pid). Each graph gets its own ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST.
"""
from __future__ import annotations

import copy
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import yaml

PKG_ROOT = Path(__file__).resolve().parents[1]
SRC = PKG_ROOT.parent
SHIPPED_CONFIG = PKG_ROOT / "config" / "hardware.yaml"
from nabi_testing.graph_processes import claim_domain


def domain_id(index: int) -> int:
    """The ROS domain of graph `index`, claimed so no other test process uses it meanwhile."""
    return claim_domain(("nabi_hw", index))


def graph_namespace(index: int) -> str:
    """A namespace of the graph's own: a domain shared by chance with another run on this
    machine still cannot mix their topics."""
    return f"/nabi_hw_{os.getpid()}_{index}"


def wait_for(cond, timeout_s: float, what: str, interval_s: float = 0.02, detail=None):
    """Poll ``cond()`` until truthy; fail naming ``what`` (and ``detail()``) after timeout."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = cond()
        if value:
            return value
        if time.monotonic() > deadline:
            extra = f"\n{detail()}" if detail is not None else ""
            raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}{extra}")
        time.sleep(interval_s)


def write_config(tmp: Path, ports: dict[str, str], **bear) -> Path:
    """The shipped hardware.yaml with the ports replaced and ``bear`` keys overridden."""
    d = yaml.safe_load(SHIPPED_CONFIG.read_text())
    d = copy.deepcopy(d)
    for chain in ("front", "back"):
        if chain in ports:
            d["chains"][chain]["port"] = ports[chain]
    if "imu" in ports:
        d["imu"]["port"] = ports["imu"]
    joint_states = bear.pop("joint_states", {})
    chains = bear.pop("chains", {})
    d["bear"].update(bear)
    d["joint_states"].update(joint_states)
    for chain, values in chains.items():
        d["chains"][chain].update(values)
    path = tmp / "hardware.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


class Processes:
    def __init__(self, log_dir: Path, domain: int):
        self.log_dir = log_dir
        self.env = dict(os.environ)
        paths = [str(SRC / "nabi_hw"), str(SRC / "nabi_msgs"), str(SRC / "nabi_bringup")]
        self.env["PYTHONPATH"] = os.pathsep.join(paths + [self.env.get("PYTHONPATH", "")])
        self.env["ROS_DOMAIN_ID"] = str(domain)
        self.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.env["PYTHONUNBUFFERED"] = "1"
        self.env.pop("ROS_LOCALHOST_ONLY", None)
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs: dict[str, Path] = {}

    def start(self, name: str, *argv: str) -> subprocess.Popen:
        log = self.log_dir / f"{name}.log"
        with open(log, "wb") as f:
            proc = subprocess.Popen([sys.executable, *argv], stdout=f, stderr=subprocess.STDOUT,
                                    env=self.env, start_new_session=True)
        self.procs[name] = proc
        self._logs[name] = log
        return proc

    def log(self, name: str, tail: int = 3000) -> str:
        try:
            return self._logs[name].read_text(errors="replace")[-tail:]
        except OSError:
            return ""

    def logs(self) -> str:
        return "\n".join(f"--- {n} (rc {p.poll()}) ---\n{self.log(n, 1500)}"
                         for n, p in self.procs.items())

    def start_emulator(self, name: str, module: str, link: str, *args: str,
                       timeout_s: float = 30.0) -> subprocess.Popen:
        proc = self.start(name, "-m", module, "--link", link, *args)
        wait_for(lambda: "ready" in self.log(name) or proc.poll() is not None, timeout_s,
                 f"{name} ready", detail=lambda: self.log(name))
        assert proc.poll() is None, self.log(name)
        return proc

    def alive(self, name: str) -> bool:
        return self.procs[name].poll() is None

    def stop(self, name: str) -> int | None:
        proc = self.procs[name]
        for sig, wait_s in ((signal.SIGINT, 10.0), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            if proc.poll() is not None:
                break
            try:
                proc.send_signal(sig)
            except ProcessLookupError:
                break
            try:
                proc.wait(timeout=wait_s)
            except subprocess.TimeoutExpired:
                continue
        return proc.poll()

    def stop_all(self) -> dict[str, int | None]:
        # the nodes first (they damp the actuators on the way out), the emulators last
        order = sorted(self.procs, key=lambda n: "emu" in n)
        return {n: self.stop(n) for n in order}


class RosProbe:
    """An rclpy node in the test process, in its own context and domain, spun by a thread.

    Subscriptions keep every message (bounded) under a lock; :meth:`latest` and
    :meth:`count` read them. Services are called with :meth:`call` (waits on the future).
    """

    def __init__(self, domain: int, name: str = "hw_test_probe", namespace: str = ""):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, namespace=namespace, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._lock = threading.Lock()
        self._messages: dict[str, list] = {}
        self._counts: dict[str, int] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="ros_probe", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # shutdown races
                if self._stop.is_set():
                    return
                raise

    def subscribe(self, msg_type, topic: str, qos=None, keep: int = 200) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        qos = qos or QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)

        def store(msg):
            with self._lock:
                box = self._messages.setdefault(topic, [])
                box.append(msg)
                if len(box) > keep:
                    del box[:len(box) - keep]
                self._counts[topic] = self._counts.get(topic, 0) + 1

        self.node.create_subscription(msg_type, topic, store, qos)

    def subscribe_diagnostics(self) -> None:
        """Keep the newest DiagnosticStatus per status name (several nodes publish)."""
        from diagnostic_msgs.msg import DiagnosticArray

        self._diag: dict[str, tuple[int, str, dict, int]] = {}
        self._diag_seq = 0

        def store(array):
            with self._lock:
                for status in array.status:
                    level = status.level[0] if isinstance(status.level, bytes) \
                        else int(status.level)
                    self._diag_seq += 1
                    self._diag[status.name] = (level, status.message,
                                               {kv.key: kv.value for kv in status.values},
                                               self._diag_seq)

        self.node.create_subscription(DiagnosticArray, "diagnostics", store, 50)

    def diagnostics(self, name_contains: str):
        """(level, message, values, sequence number) of the newest status whose name contains
        ``name_contains``, or None."""
        with self._lock:
            for name, entry in self._diag.items():
                if name_contains in name:
                    return entry
        return None

    def latest(self, topic: str):
        with self._lock:
            box = self._messages.get(topic)
            return box[-1] if box else None

    def messages(self, topic: str) -> list:
        with self._lock:
            return list(self._messages.get(topic, ()))

    def count(self, topic: str) -> int:
        with self._lock:
            return self._counts.get(topic, 0)

    def call(self, srv_type, name: str, request, timeout_s: float = 30.0):
        client = self.node.create_client(srv_type, name)
        try:
            wait_for(client.service_is_ready, timeout_s, f"service {name}")
            future = client.call_async(request)
            wait_for(future.done, timeout_s, f"answer of {name}")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def read_state(path: str) -> dict | None:
    """An emulator's --state-file (written atomically), or None before the first."""
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None
