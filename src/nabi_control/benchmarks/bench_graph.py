#!/usr/bin/env python3
"""The gait controller in the running graph: the tick rate it sustains and the
sensor-to-command latency, with the simulator on the wall clock (realtime) so the numbers are
what a 1 kHz robot would see.

    scripts/nabi dev python src/nabi_control/benchmarks/bench_graph.py [--seconds 20] [--gait pronk]
        [--clock lockstep] [--max-rtf 0] [--sim-param lockstep_poll_s:=0.0] [--cmd-vx 0.25]

Starts sim_node (realtime, or lockstep paced at --max-rtf, 1x by default), estimator_node and
gait_controller (auto stand, then --gait), lets the robot stand up and run, and reads the nodes'
own diagnostics: the controller's tick rate and its in-process tick time and receive-to-publish
time; the simulator's state-to-command latency (wall time from publishing joint_states stamped t
to receiving the command stamped t, both DDS hops included). Prints a markdown table and one
JSON line.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time

import rclpy
import rclpy.executors
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist

DOMAIN_ID = 160


def start(module, *ros_args, env):
    return subprocess.Popen([sys.executable, "-m", module, "--ros-args", *ros_args], env=env,
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="wall seconds to measure")
    parser.add_argument("--gait", default="stand", help="gait to run while measuring")
    parser.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime",
                        help="sim clock; lockstep is paced at 1x real time")
    parser.add_argument("--max-rtf", type=float, default=1.0,
                        help="lockstep: sim_node max_real_time_factor (0 = as fast as the graph allows)")
    parser.add_argument("--sim-param", action="append", default=[], metavar="NAME:=VALUE",
                        help="another sim_node parameter (repeatable)")
    parser.add_argument("--cmd-vx", type=float, default=0.0,
                        help="cmd_vel linear.x published at 20 Hz throughout, m/s (walk, jump)")
    args = parser.parse_args()
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    gait = [] if args.gait == "stand" else ["-p", f"initial_gait:={args.gait}"]
    procs = [start("nabi_estimation.estimator_node", "-p", "use_sim_time:=true", env=env),
             start("nabi_control.gait_controller_node", "-p", "use_sim_time:=true", "-p", "auto_stand:=true",
                   *gait, env=env)]
    time.sleep(3.0)
    procs.append(start("nabi_sim.sim_node", "-p", f"clock_mode:={args.clock}",
                       "-p", f"max_real_time_factor:={float(args.max_rtf)}", "-p", "diagnostics_rate_hz:=1.0",
                       *(arg for p in args.sim_param for arg in ("-p", p)), env=env))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    node = rclpy.create_node("bench_graph", context=context)
    latest: dict[str, dict] = {}

    def on_diag(msg):
        for status in msg.status:
            latest[status.name.split(":")[0]] = {kv.key: kv.value for kv in status.values}

    node.create_subscription(DiagnosticArray, "diagnostics", on_diag, 10)
    cmd_pub = node.create_publisher(Twist, "cmd_vel", 10)

    def publish_cmd():
        msg = Twist()
        msg.linear.x = args.cmd_vx
        cmd_pub.publish(msg)

    if args.cmd_vx:
        node.create_timer(0.05, publish_cmd)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 15.0 + args.seconds  # stand-up, then the measured window
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        for proc in procs:
            os.killpg(proc.pid, signal.SIGINT)
        for proc in procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
    ctrl, sim, est = latest.get("gait_controller", {}), latest.get("sim", {}), latest.get("estimator", {})
    result = {"gait": ctrl.get("gait"), "phase": ctrl.get("phase"), "fault": ctrl.get("fault"),
              "ticks_per_wall_s": ctrl.get("loop_ticks_per_wall_s"), "tick_us_p50": ctrl.get("tick_us_p50"),
              "tick_us_p99": ctrl.get("tick_us_p99"), "node_latency_ms_p50": ctrl.get("loop_latency_ms_p50"),
              "node_latency_ms_p99": ctrl.get("loop_latency_ms_p99"),
              "controller_overrun_pct": ctrl.get("loop_overrun_pct"),
              "state_to_command_ms_p50": sim.get("loop_latency_ms_p50"),
              "state_to_command_ms_p99": sim.get("loop_latency_ms_p99"),
              "unanswered_steps": sim.get("unanswered_steps"),
              "sim_busy_ms_p50": sim.get("loop_busy_ms_p50"), "sim_busy_ms_p99": sim.get("loop_busy_ms_p99"),
              "sim_overrun_pct": sim.get("loop_overrun_pct"),
              "estimator_samples_per_wall_s": est.get("loop_ticks_per_wall_s"),
              "estimator_busy_ms_p50": est.get("loop_busy_ms_p50"),
              "estimator_busy_ms_p99": est.get("loop_busy_ms_p99"),
              "estimator_catch_up_steps": est.get("catch_up_steps"),
              "sim_time_s": sim.get("sim_time_s"), "wall_s": 15.0 + args.seconds}
    print("| measurement | value |")
    print("|---|---|")
    for key, value in result.items():
        print(f"| {key} | {value} |")
    print(json.dumps(result))
    return 0 if ctrl and sim else 1


if __name__ == "__main__":
    sys.exit(main())
