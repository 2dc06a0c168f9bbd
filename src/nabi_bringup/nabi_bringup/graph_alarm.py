"""The start scripts' own small ROS node, `nabi_supervisor`: tells the graph that a node died.

On a node's death the supervisor calls `GraphAlarm.node_died`, which publishes
- on `diagnostics`: an ERROR status naming the dead node (every node and the bag see it),
  repeated every `DIAGNOSTICS_REPEAT_S` for the grace period: published once, it was lost to a
  subscriber that had not yet discovered this node (seen once in CI: the graph damped, the test's
  watcher never heard why);
- on `joint_commands`: damping commands (JointCommand.MODE_DAMPING on every joint) at
  `rate_hz` for the grace period, so the simulator or the hardware managers damp at once instead
  of waiting for their command watchdog (which damps anyway when commands stop). The commands
  carry a zero stamp: they answer no state, so a lockstep simulator's clock is left alone.

It runs in its own rclpy context with rclpy's signal handlers off (the supervisor owns SIGINT
and SIGTERM), and is created after the nodes are started (no threads while forking).
"""
from __future__ import annotations

import threading
import time

import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.signals import SignalHandlerOptions

from nabi_model.names import JOINT_NAMES
from nabi_msgs.msg import JointCommand
from nabi_ros.diagnostics import array_bytes, status as diagnostic_status
from nabi_ros.qos import ALARM_COMMAND_QOS, CLOCK_READER_QOS, DEFAULT_QOS

DIAGNOSTICS_REPEAT_S = 0.1


class GraphAlarm:
    def __init__(self, namespace: str = "", rate_hz: float = 50.0, sim_time: bool = False):
        """sim_time: the graph runs on the simulator's /clock (scripts/nabi sim): the ERROR is
        stamped with the newest simulated time, like every other message of the graph (it was
        stamped with the wall clock, so a report of the bag spanned 0 to 1.8e9 s); zero if this
        node has not heard /clock yet (its discovery of the simulator can take a few seconds),
        never the wall clock."""
        if not 1.0 <= rate_hz <= 1000.0:
            raise ValueError(f"rate_hz must be in [1, 1000], got {rate_hz}")
        self._period_s = 1.0 / rate_hz
        self._context = rclpy.Context()
        # args=[]: not the start script's command line (rclpy's default): its options are not
        # ROS arguments, and this node declares no parameter of its own
        rclpy.init(args=[], context=self._context, signal_handler_options=SignalHandlerOptions.NO)
        self._node = rclpy.create_node("nabi_supervisor", namespace=namespace or None,
                                       context=self._context)
        self._diag = self._node.create_publisher(DiagnosticArray, "diagnostics", DEFAULT_QOS)
        self._sim_time = sim_time
        self._last_clock = None
        self._executor = None
        if sim_time:
            from rclpy.executors import SingleThreadedExecutor
            from rosgraph_msgs.msg import Clock
            # the graph's own clock (start_sim.clock_topic; not imported: that pulls in the
            # start script)
            clock = f"{namespace.rstrip('/')}/clock" if namespace and namespace != "/" else "/clock"
            self._node.create_subscription(Clock, clock, self._on_clock, CLOCK_READER_QOS)
            self._executor = SingleThreadedExecutor(context=self._context)
            self._executor.add_node(self._node)
        self._cmd = self._node.create_publisher(JointCommand, "joint_commands", ALARM_COMMAND_QOS)
        n = len(JOINT_NAMES)
        self._damping = JointCommand(name=list(JOINT_NAMES), mode=[JointCommand.MODE_DAMPING] * n,
                                     position_rad=[0.0] * n, velocity_rad_s=[0.0] * n,
                                     effort_nm=[0.0] * n, kp_nm_per_rad=[0.0] * n,
                                     kd_nm_s_per_rad=[0.0] * n)

    def node_died(self, name: str, grace_s: float, exit_status: int | None = None) -> None:
        """Say so on diagnostics, then command damping for grace_s (blocks that long)."""
        status = diagnostic_status(
            DiagnosticStatus.ERROR, "nabi_supervisor: graph",
            f"node {name} died; commanding damping and stopping the graph", "",
            [("dead_node", name), ("exit_status", str(exit_status))])
        stamp = self._stamp()
        array = array_bytes((stamp.sec, stamp.nanosec), [status])
        pause = threading.Event()
        say_every = max(1, round(DIAGNOSTICS_REPEAT_S / self._period_s))
        for k in range(max(1, round(grace_s / self._period_s))):
            if k % say_every == 0:
                self._diag.publish(array)
            self._cmd.publish(self._damping)
            pause.wait(self._period_s)

    def _on_clock(self, msg) -> None:
        self._last_clock = msg.clock

    def _stamp(self):
        """Wall time, or in a sim-time graph the newest /clock (taken for up to 0.1 s now; the
        last one seen, or zero, if the simulator is the node that died)."""
        if not self._sim_time:
            return self._node.get_clock().now().to_msg()
        deadline = time.monotonic() + 0.1
        seen = self._last_clock
        while time.monotonic() < deadline:
            self._executor.spin_once(timeout_sec=0.01)
            if self._last_clock is not None and self._last_clock is not seen:
                break
        if self._last_clock is None:
            return Time()
        return self._last_clock

    def close(self) -> None:
        self._node.destroy_node()
        rclpy.try_shutdown(context=self._context)
