"""The one builder of every node's diagnostics: a status, and the DiagnosticArray's bytes.

Each node says how it is on `diagnostics` (diagnostic_msgs/DiagnosticArray) once a period and once
more as it stops (nabi_ros.publish_final). A status is (level, name, message, hardware_id,
values), as nabi_ros.cdr.encode_diagnostic_array takes it: level a DiagnosticStatus constant
(OK, WARN, ERROR, STALE), values (key, value) pairs or a dict, each value written with str().
The array goes out as CDR bytes (Publisher.publish(bytes)), the same bytes rclpy would have
serialized (nabi_msgs/test/test_cdr.py), without rclpy's per-message conversion.
"""
from __future__ import annotations

from collections.abc import Iterable

from diagnostic_msgs.msg import DiagnosticStatus

from nabi_ros.cdr import encode_diagnostic_array, split_stamp

OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)


def status(level, name: str, message: str, hardware_id: str,
           values: Iterable[tuple[str, object]] | dict = ()) -> tuple:
    """One status of a DiagnosticArray (values: (key, value) pairs in order, or a dict)."""
    return level, name, message, hardware_id, list(values.items() if isinstance(values, dict) else values)


def array_bytes(stamp, statuses: list[tuple]) -> bytes:
    """The DiagnosticArray of `statuses` (each from `status`), serialized; stamp: seconds (a
    float, as split_stamp rounds it), or a (sec, nanosec) pair taken as it is."""
    pair = stamp if isinstance(stamp, tuple) else split_stamp(stamp)
    return encode_diagnostic_array(pair, statuses)


def clock_now_s(node) -> float:
    """The node's clock now (the simulated time under use_sim_time), seconds."""
    return node.get_clock().now().nanoseconds * 1e-9


def node_array_bytes(node, statuses: list[tuple]) -> bytes:
    """array_bytes of `statuses` stamped now by the node's clock."""
    return array_bytes(clock_now_s(node), statuses)
