"""The operator of `scripts/nabi hil`: arms the robot as a person at the robot does.

On the robot the chains start disarmed (BEAR damping) and the gait controller passive; a person
arms each chain (`<chain>/enable true`), asks for `stand` (`gait/set`) and then for a gait. This
does the same through the same services, in its own rclpy context and thread (the start script's
process; rclpy's signal handlers off, as `graph_alarm`), and says what it did and when on stdout.
It never retries an enable that a chain refused for a fault: that is the operator's decision.
"""
from __future__ import annotations

import threading
import time

import rclpy
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import SetBool

from nabi_model.names import LEG_NAMES
from nabi_msgs.msg import GaitState
from sensor_msgs.msg import JointState
from nav_msgs.msg import Odometry
from nabi_msgs.srv import SetGait
from nabi_ros.qos import ARRIVAL_QOS, DEFAULT_QOS


class HilOperator:
    """Arm both chains, stand up, then enter ``gait`` (if any) once balancing."""

    def __init__(self, namespace: str = "", gait: str | None = None, timeout_s: float = 60.0):
        self.gait = gait
        self.timeout_s = timeout_s
        self.events: list[tuple[float, str]] = []
        self._context = rclpy.Context()
        # args=[]: not the start script's command line (as graph_alarm's node)
        rclpy.init(args=[], context=self._context, signal_handler_options=SignalHandlerOptions.NO)
        self._node = rclpy.create_node("nabi_hil_operator", namespace=namespace or None,
                                       context=self._context)
        self._state: GaitState | None = None
        self._state_sub = self._node.create_subscription(GaitState, "gait/state", self._on_state, DEFAULT_QOS)
        self._seen: dict[str, float] = {}
        # raw: only arrival matters (no decoding of 1 kHz joint states); dropped once the graph
        # is up, so that the operator costs the graph nothing afterwards
        self._watch = [self._node.create_subscription(kind, topic, lambda _m, t=topic: self._saw(t),
                                                      ARRIVAL_QOS, raw=True)
                       for topic, kind in (("joint_states", JointState), ("odom", Odometry))]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="hil_operator", daemon=True)
        self.failed: str | None = None

    def start(self) -> "HilOperator":
        self._thread.start()
        return self

    def _on_state(self, msg: GaitState) -> None:
        self._state = msg
        self._saw("gait/state")

    def _saw(self, topic: str) -> None:
        self._seen[topic] = time.monotonic()

    def _graph_up(self) -> bool:
        """The robot's combined joint states, the estimate and the controller's state all
        arriving (within the last 0.2 s): the graph is up, as an operator would check."""
        now = time.monotonic()
        return all(now - self._seen.get(t, -1e9) < 0.2 for t in ("joint_states", "odom", "gait/state"))

    def _say(self, what: str) -> None:
        self.events.append((time.time(), what))
        print(f"[nabi] hil operator: {what}", flush=True)

    def _spin_until(self, condition, timeout_s: float) -> bool:
        executor = rclpy.executors.SingleThreadedExecutor(context=self._context)
        executor.add_node(self._node)
        try:
            deadline = time.monotonic() + timeout_s
            while not self._stop.is_set() and time.monotonic() < deadline:
                if condition():
                    return True
                executor.spin_once(timeout_sec=0.05)
            return False
        finally:
            executor.remove_node(self._node)

    def _call(self, client, request, what: str):
        if not self._spin_until(client.service_is_ready, self.timeout_s):
            raise TimeoutError(f"{what}: service {client.srv_name} not there after "
                               f"{self.timeout_s:.0f} s")
        future = client.call_async(request)
        if not self._spin_until(future.done, 10.0):
            raise TimeoutError(f"{what}: no answer from {client.srv_name}")
        return future.result()

    def _run(self) -> None:
        try:
            if not self._spin_until(self._graph_up, self.timeout_s):
                raise TimeoutError(f"joint_states, odom and gait/state not all flowing after "
                                   f"{self.timeout_s:.0f} s")
            for sub in self._watch:
                self._node.destroy_subscription(sub)
            self._watch = []
            self._say("graph up: joint_states, odom and gait/state flowing")
            for leg in LEG_NAMES:
                client = self._node.create_client(SetBool, f"{leg}/enable")
                reply = self._call(client, SetBool.Request(data=True), f"arming {leg}")
                if not reply.success:
                    raise RuntimeError(f"{leg}/enable refused: {reply.message}")
                self._say(f"armed {leg}: {reply.message}")
            gait_set = self._node.create_client(SetGait, "gait/set")
            # the controller refuses stand until it has joint states and an estimate
            deadline = time.monotonic() + self.timeout_s
            while True:
                reply = self._call(gait_set, SetGait.Request(gait="stand"), "standing up")
                if reply.success:
                    break
                if time.monotonic() > deadline:
                    raise RuntimeError(f"gait/set stand refused: {reply.message}")
                self._spin_until(lambda: False, 0.2)
            self._say(f"stand: {reply.message}")
            if self.gait and self.gait != "stand":
                def balancing() -> bool:
                    s = self._state
                    return s is not None and s.gait == "stand" and s.phase == "balance"
                if not self._spin_until(balancing, self.timeout_s):
                    raise TimeoutError(f"not balancing {self.timeout_s:.0f} s after stand")
                reply = self._call(gait_set, SetGait.Request(gait=self.gait), f"entering {self.gait}")
                self._say(f"{self.gait}: {reply.message}")
            self._node.destroy_subscription(self._state_sub)  # done: cost the graph nothing
        except Exception as exc:  # noqa: BLE001 - an operator who gives up says why
            if not self._stop.is_set():
                self.failed = f"{type(exc).__name__}: {exc}"
                self._say(f"gave up: {self.failed}")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._node.destroy_node()
        rclpy.try_shutdown(context=self._context)
