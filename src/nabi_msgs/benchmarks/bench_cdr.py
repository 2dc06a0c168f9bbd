#!/usr/bin/env python3
"""What a message costs a node per control period: rclpy's conversion against nabi_ros.cdr.

    scripts/nabi dev python src/nabi_msgs/benchmarks/bench_cdr.py

In: rclpy's `deserialize_message` (the C -> Python conversion a subscription's take does) against
the cdr decoder, for the messages a node reads every period. Out: filling a message and
`publish(msg)` against encoding and `publish(bytes)`, on a publisher with no subscriber (the
conversion only; the DDS write is the same bytes either way). Medians of 5 x 3000 calls, in
microseconds; prints a markdown table and one JSON line.
"""
from __future__ import annotations

import json
import statistics
import sys
import timeit

import rclpy
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, JointState

from nabi_model.names import JOINT_NAMES
from nabi_msgs.msg import JointCommand
from nabi_ros.cdr import JointCommandEncoder, JointStateEncoder
from nabi_ros.cdr_decode import (JointCommandDecoder, JointStateDecoder, decode_imu, decode_joint_command,
                                 decode_joint_state, decode_odometry)


def median_us(fn, number: int = 3000) -> float:
    return statistics.median(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def main() -> int:
    rclpy.init()
    node = rclpy.create_node("bench_cdr")
    values = [0.1] * len(JOINT_NAMES)
    joint_state = JointState(name=list(JOINT_NAMES), position=values, velocity=values, effort=values)
    command = JointCommand(name=list(JOINT_NAMES), mode=[3] * 6, position_rad=values,
                           velocity_rad_s=values, effort_nm=values, kp_nm_per_rad=values,
                           kd_nm_s_per_rad=values)
    rows = {}
    for name, msg, decode in (("JointState", joint_state, decode_joint_state), ("Imu", Imu(), decode_imu),
                              ("Odometry", Odometry(child_frame_id="base_link"), decode_odometry),
                              ("JointCommand", command, decode_joint_command),
                              ("JointState, layout remembered", joint_state, JointStateDecoder()),
                              ("JointCommand, layout remembered", command, JointCommandDecoder())):
        data = serialize_message(msg)
        rows[f"{name} in"] = (median_us(lambda: deserialize_message(data, type(msg))),
                              median_us(lambda: decode(data)))
    pub_cmd = node.create_publisher(JointCommand, "bench_cdr/joint_commands", 10)
    pub_js = node.create_publisher(JointState, "bench_cdr/joint_states", 10)
    enc_cmd, enc_js = JointCommandEncoder(JOINT_NAMES), JointStateEncoder(JOINT_NAMES)

    def command_msg():
        command.mode = [3] * 6
        command.position_rad = command.velocity_rad_s = command.effort_nm = values
        command.kp_nm_per_rad = command.kd_nm_s_per_rad = values
        pub_cmd.publish(command)

    def joint_state_msg():
        joint_state.position, joint_state.velocity, joint_state.effort = values, values, values
        pub_js.publish(joint_state)

    rows["JointCommand out"] = (median_us(command_msg), median_us(
        lambda: pub_cmd.publish(enc_cmd.encode((1, 2), [3] * 6, values, values, values, values, values))))
    rows["JointState out"] = (median_us(joint_state_msg), median_us(
        lambda: pub_js.publish(enc_js.encode((1, 2), values, values, values))))
    node.destroy_node()
    rclpy.shutdown()
    print("| message | rclpy [us] | nabi_ros.cdr [us] | ratio |")
    print("|---|---|---|---|")
    for key, (old, new) in rows.items():
        print(f"| {key} | {old:.1f} | {new:.1f} | {old / new:.1f}x |")
    print(json.dumps({k: {"rclpy_us": round(a, 2), "cdr_us": round(b, 2)} for k, (a, b) in rows.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
