"""Pieces the hardware manager nodes share: QoS, stamps, declared parameters, diagnostics.

Same conventions as the simulator node (nabi_sim.sim_node): state topics reliable depth 10,
parameters typed, described and read-only, one DiagnosticStatus per loop.
"""
from __future__ import annotations

import math
import sys
from collections.abc import Callable, Iterable

import rclpy
import rclpy.executors
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from nabi_model.errors import NabiError

STATE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
LEVEL_NAMES = {DiagnosticStatus.OK: "OK", DiagnosticStatus.WARN: "WARN",
               DiagnosticStatus.ERROR: "ERROR", DiagnosticStatus.STALE: "STALE"}


def stamp_msg(t_s: float) -> TimeMsg:
    sec = int(math.floor(t_s))
    return TimeMsg(sec=sec, nanosec=min(int(round((t_s - sec) * 1e9)), 999_999_999))


def stamp_from_ns(t_ns: int) -> TimeMsg:
    return TimeMsg(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def stamp_s(stamp: TimeMsg) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def declare_string(node: Node, name: str, default: str, description: str,
                   choices: tuple[str, ...] | None = None) -> str:
    """A read-only string parameter; ``choices`` are checked (NabiError naming it)."""
    descriptor = ParameterDescriptor(description=description, read_only=True)
    value = node.declare_parameter(name, default, descriptor).value
    if choices is not None and value not in choices:
        raise NabiError(f"parameter {name}: {value!r} is not one of {choices}")
    return value


def require_system_clock(node: Node) -> None:
    """The hardware is the clock: stamps come from the system clock (and the VN-100's own
    clock mapped onto it), so use_sim_time is refused loudly rather than silently mixed."""
    if node.get_parameter("use_sim_time").value:
        raise NabiError("parameter use_sim_time: the hardware managers stamp with the system "
                        "clock; run them without use_sim_time")


def diagnostic_status(level: int, name: str, hardware_id: str, message: str,
                      values: Iterable[tuple[str, object]]) -> DiagnosticStatus:
    return DiagnosticStatus(level=level, name=name, hardware_id=hardware_id, message=message,
                            values=[KeyValue(key=k, value="" if v is None else str(v))
                                    for k, v in values])


def run_node(prog: str, make: Callable[[], Node]) -> int:
    """rclpy.init, build the node, start its hardware and loop, spin until shutdown.

    The node class provides ``start()`` (open the device; raises NabiError when it cannot),
    ``shutdown()`` (stop its loop, leave the device safe). Configuration and device errors
    print one line naming the key or port and give exit status 2.
    """
    rclpy.init(args=sys.argv)
    node = None
    code = 0
    try:
        node = make()
        node.start()
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
        executor.add_node(node)
        # rclpy's signal handlers (SIGINT, SIGTERM) shut the context down; spin until then
        while rclpy.ok() and node.running:
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        code = 0
    except rclpy.executors.ExternalShutdownException:
        code = 0
    except (NabiError, ValueError) as exc:
        print(f"{prog}: {exc}", file=sys.stderr, flush=True)
        code = 2
    finally:
        if node is not None:
            try:
                node.shutdown()
            finally:
                node.destroy_node()
        if rclpy.ok():
            rclpy.try_shutdown()
    return code
