"""Pieces the hardware manager nodes share: QoS, stamps, the system clock, diagnostics.

Same conventions as the simulator node (nabi_sim.sim_node): state topics nabi_ros.STATE_QOS
(reliable, depth 1000),
parameters from one PARAMS table per node (nabi_ros.parameters: typed, described, read-only), one
DiagnosticStatus per loop.
"""
from __future__ import annotations

import sys
from collections.abc import Callable, Iterable

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node

from nabi_model.errors import NabiError
from nabi_ros import run_node as _run_node
from nabi_ros import running
from nabi_ros.cdr import encode_diagnostic_array, split_stamp
from nabi_ros import STATE_QOS, stamp_msg, stamp_s  # noqa: F401  (re-exported for the nodes)

LEVEL_NAMES = {DiagnosticStatus.OK: "OK", DiagnosticStatus.WARN: "WARN",
               DiagnosticStatus.ERROR: "ERROR", DiagnosticStatus.STALE: "STALE"}


def require_system_clock(node: Node) -> None:
    """The hardware is the clock: stamps come from the system clock (and the VN-100's own
    clock mapped onto it), so use_sim_time is refused loudly rather than silently mixed."""
    if node.get_parameter("use_sim_time").value:
        raise NabiError("parameter use_sim_time: the hardware managers stamp with the system "
                        "clock; run them without use_sim_time")


def diagnostic_status(level: int, name: str, hardware_id: str, message: str,
                      values: Iterable[tuple[str, object]]) -> tuple:
    """One status of a DiagnosticArray as nabi_ros.cdr.encode_diagnostic_array takes it."""
    return level, name, message, hardware_id, list(values)


def diagnostics_bytes(node, statuses: list[tuple]) -> bytes:
    """The DiagnosticArray of `statuses`, stamped now by the node's clock, serialized."""
    return encode_diagnostic_array(split_stamp(node.get_clock().now().nanoseconds * 1e-9), statuses)


class HardwareNode(Node):
    """Base of the hardware manager nodes, run by `nabi_ros.run_node`.

    Subclasses provide ``start()`` (open the device; raises NabiError when it cannot),
    ``shutdown()`` (stop their loop, leave the device safe) and the ``running`` property; their
    device loop runs in its own thread while the main thread spins for callbacks.
    """

    def run(self, executor) -> int:
        self.start()
        # SIGINT / SIGTERM end the loop (nabi_ros.on_stop_signal); spin until then
        while running() and self.running:
            executor.spin_once(timeout_sec=0.1)
        return 0

    def close(self) -> None:
        self.shutdown()


def run_node(prog: str, make: Callable[[], Node]) -> int:
    """The shared node main (`nabi_ros.run_node`): configuration and device errors print one
    line naming the key or port and give exit status 2."""
    return _run_node(make, prog, args=sys.argv)
