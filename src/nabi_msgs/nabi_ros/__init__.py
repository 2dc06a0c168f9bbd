"""ROS glue shared by every NABi-2 node: time stamps and the node main loop.

Not an algorithm core (it imports rclpy); nodes stay thin by calling these instead of repeating
them. Installed by the nabi_msgs package next to the interfaces.
"""
from __future__ import annotations

import math
import sys

import rclpy
import rclpy.executors
from builtin_interfaces.msg import Time as TimeMsg

from nabi_model.errors import NabiError


def stamp_s(stamp) -> float:
    """builtin_interfaces/Time -> seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_msg(t_s: float) -> TimeMsg:
    """Seconds -> builtin_interfaces/Time (zero for a non-finite time)."""
    if not math.isfinite(t_s):
        return TimeMsg()
    sec = int(math.floor(t_s))
    return TimeMsg(sec=sec, nanosec=min(int(round((t_s - sec) * 1e9)), 999_999_999))


def run_node(node_factory, label: str, args=None) -> int:
    """The main of a NABi-2 node: init, build the node, run its loop on the events executor.

    node_factory() builds the node; node.run(executor) is its loop (callbacks store, the loop
    computes) and returns the exit status; node.close(), if present, runs before the node is
    destroyed. Ctrl-C or an external shutdown exit 0; a NabiError or ValueError from the node
    (bad parameters, bad configuration) is printed in one line and exits 2.
    """
    rclpy.init(args=args)
    node = None
    code = 1
    try:
        node = node_factory()
        # rclpy's C++ events executor: spin_once costs a quarter of SingleThreadedExecutor's
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
        executor.add_node(node)
        code = node.run(executor)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        code = 0
    except (NabiError, ValueError) as exc:
        print(f"{label}: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
