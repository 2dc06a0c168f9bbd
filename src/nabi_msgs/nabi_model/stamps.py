"""Message stamps to seconds: the one conversion every node, benchmark and bag reader uses.

builtin_interfaces/Time is (int32 sec, uint32 nanosec); a stamp reaches the code either as a
message (rclpy's, or the one mcap_ros2 decodes from a bag, which has the same two fields) or as
the (sec, nanosec) pair nabi_ros.cdr's decoders return. Plain Python, no ROS: the bag analysis
(nabi_bringup.analysis) runs without rclpy. Nodes take these through nabi_ros (re-exported
there). The inverse, seconds to a stamp, is nabi_ros.stamp_msg / nabi_ros.cdr.split_stamp.
"""
from __future__ import annotations


def stamp_s(stamp) -> float:
    """builtin_interfaces/Time (anything with .sec and .nanosec) -> seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_pair_s(stamp: tuple[int, int]) -> float:
    """(sec, nanosec), as nabi_ros.cdr's decoders give a stamp -> seconds."""
    sec, nanosec = stamp
    return sec + nanosec * 1e-9
