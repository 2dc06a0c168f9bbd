#!/usr/bin/env python3
r"""CPU cost and completeness of the estimator *node* (not just the filter): what one fused IMU
sample costs the process -- decoding its inputs, contact detection, the EKF step, publishing
odom and contacts, the executor and the middleware threads -- and whether it fuses every sample
it is sent.

The sensor streams of a simulator run (nabi_sim core; in-place pronking under nabi_control's
gait controller, as in bench_estimator.py) are published at their real rates from this process
(imu/data at 400 Hz, joint_states at --joint-rate-hz, the joint state held between the IMU
samples, both stamped on the system clock as on the robot) to the real estimator node, started
as its own process in a DDS domain of its own. Measured: the node's CPU time (utime + stime from
/proc, every thread) over the feed, the samples it fused (the odom messages it published, plus
the first sample, which initialises the filter, and one per reset) against those sent, and its
resets. With --hogs N, N CPU-bound processes at normal priority run beside
it (a starved estimator loses samples; how many is the figure).

    scripts/nabi dev python src/nabi_estimation/benchmarks/bench_estimator_node.py \
        [--seconds 20] [--repeats 3] [--joint-rate-hz 500] [--hogs 0] [--json out.json]

Prints one line per repeat and the medians; --json writes every number.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path


from nabi_testing.graph_processes import claim_domain, cpu_hogs, isolated_env

IMU_RATE_HZ = 400.0
CLK_TCK = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    """utime + stime of a process (all its threads), s."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def sensor_streams(seconds: float, seed: int):
    """(imu samples, joint measurements) at the IMU rate from a pronking run of the simulator."""
    from bench_estimator import ControllerDriver
    from scenarios import GaitScenario, record
    scenario = GaitScenario(lambda sim, kin: ControllerDriver(sim, kin, "pronk", 0.0),
                            duration_s=seconds, name="pronk")
    log = record(scenario, seed=seed)
    return log.imu, log.joints


def run_once(imu, joints, seconds: float, joint_rate_hz: float, hogs: int) -> dict:
    import rclpy
    import rclpy.executors
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu, JointState

    from nabi_model.names import JOINT_NAMES
    from nabi_ros.qos import STATE_QOS
    from nabi_ros.cdr import ImuEncoder, JointStateEncoder, split_stamp

    domain = claim_domain(("bench_estimator_node", time.monotonic()))
    env = isolated_env(domain)
    os.environ.update(ROS_DOMAIN_ID=env["ROS_DOMAIN_ID"],
                      ROS_AUTOMATIC_DISCOVERY_RANGE=env["ROS_AUTOMATIC_DISCOVERY_RANGE"])
    hog_procs = cpu_hogs(hogs)
    log = tempfile.TemporaryFile(mode="w+")
    node_proc = subprocess.Popen([sys.executable, "-m", "nabi_estimation.estimator_node"], env=env,
                                 start_new_session=True, stdout=log, stderr=subprocess.STDOUT)
    rclpy.init()
    feeder = rclpy.create_node("bench_estimator_feeder")
    last_diag: dict = {}
    odom = [0]  # estimates published: one per fused sample but the first and any reset

    def on_diag(msg):
        for s in msg.status:
            if s.name.endswith(": estimator"):
                last_diag.update({kv.key: kv.value for kv in s.values})

    try:
        pub_imu = feeder.create_publisher(Imu, "imu/data", STATE_QOS)
        pub_joints = feeder.create_publisher(JointState, "joint_states", STATE_QOS)
        feeder.create_subscription(DiagnosticArray, "diagnostics", on_diag,
                                   QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
        feeder.create_subscription(Odometry, "odom", lambda _: odom.__setitem__(0, odom[0] + 1),
                                   QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE),
                                   raw=True)
        imu_cdr, joint_cdr = ImuEncoder("base_link"), JointStateEncoder(JOINT_NAMES)
        deadline = time.monotonic() + 60.0
        # the node is up once it subscribes (it fuses nothing before the first sample we send)
        while pub_imu.get_subscription_count() == 0 or pub_joints.get_subscription_count() == 0:
            if node_proc.poll() is not None or time.monotonic() > deadline:
                log.seek(0)
                raise RuntimeError(f"estimator node did not come up: {log.read()[-2000:]}")
            rclpy.spin_once(feeder, timeout_sec=0.1)
        end = time.monotonic() + 1.0  # matching completes on both sides
        while time.monotonic() < end:
            rclpy.spin_once(feeder, timeout_sec=0.1)
        # from now on a thread of its own takes odom and diagnostics as they come
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(feeder)
        def spin():
            try:
                executor.spin()
            except rclpy.executors.ExternalShutdownException:
                pass  # the run is over
        spinner = threading.Thread(target=spin, daemon=True)
        spinner.start()
        n = min(len(imu), int(seconds * IMU_RATE_HZ))
        joints_per_imu = joint_rate_hz / IMU_RATE_HZ
        cov = [0.0] * 9
        c0 = cpu_s(node_proc.pid)
        t0 = time.time()
        w0 = time.monotonic()
        joint_credit = 0.0
        for k in range(n):
            due = w0 + k / IMU_RATE_HZ
            while True:
                now = time.monotonic()
                if now >= due:
                    break
                time.sleep(min(due - now, 0.002))
            stamp_s = t0 + k / IMU_RATE_HZ
            j, s = joints[k], imu[k]
            joint_credit += joints_per_imu
            while joint_credit >= 1.0:  # the joint state of this instant (held between samples)
                joint_credit -= 1.0
                pub_joints.publish(joint_cdr.encode(split_stamp(stamp_s), j.position_rad.tolist(),
                                                    j.velocity_rad_s.tolist(), j.torque_nm.tolist()))
            pub_imu.publish(imu_cdr.encode(split_stamp(stamp_s), s.orientation_xyzw.tolist(), cov,
                                           s.angular_velocity_rad_s.tolist(), cov,
                                           s.linear_acceleration_m_s2.tolist(), cov))
        feed_s = time.monotonic() - w0
        # let it finish what it holds: until no estimate has come for a second
        settle_deadline = time.monotonic() + 15.0
        previous = -1
        while time.monotonic() < settle_deadline and odom[0] != previous:
            previous = odom[0]
            time.sleep(1.0)
        c1 = cpu_s(node_proc.pid)
        resets = int(last_diag.get("resets", 0))  # (diagnostics: at most a second old)
        fused = odom[0] + 1 + resets  # the first sample initialises, a resetting one publishes nothing
        return {"sent": n, "fused": fused, "lost": n - fused, "feed_s": feed_s,
                "resets": resets, "published": odom[0],
                "cpu_s": c1 - c0, "cpu_ms_per_sample": 1e3 * (c1 - c0) / max(fused, 1),
                "cpu_share_pct": 100.0 * (c1 - c0) / feed_s,
                "step_us_p50": last_diag.get("step_us_p50", ""), "hogs": hogs}
    finally:
        rclpy.try_shutdown()  # ends the spinner's executor
        feeder.destroy_node()
        for p in [node_proc, *hog_procs]:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT if p is node_proc else signal.SIGKILL)
        for p in [node_proc, *hog_procs]:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--joint-rate-hz", type=float, default=500.0)
    parser.add_argument("--hogs", type=int, default=0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    if not (1.0 <= args.seconds <= 600.0 and args.repeats >= 1 and 0 <= args.hogs <= 16
            and IMU_RATE_HZ / 4 <= args.joint_rate_hz <= 4000.0):
        parser.error("--seconds in [1, 600], --repeats >= 1, --hogs in [0, 16], "
                     "--joint-rate-hz in [100, 4000]")
    imu, joints = sensor_streams(args.seconds + 1.0, args.seed)
    runs = []
    for r in range(args.repeats):
        res = run_once(imu, joints, args.seconds, args.joint_rate_hz, args.hogs)
        runs.append(res)
        print(f"run {r}: sent {res['sent']}, fused {res['fused']} (lost {res['lost']}), resets "
              f"{res['resets']}, CPU {res['cpu_ms_per_sample']:.3f} ms per fused sample, "
              f"{res['cpu_share_pct']:.1f} % of a core, step p50 {res['step_us_p50']} us", flush=True)
    med = {k: statistics.median(r[k] for r in runs)
           for k in ("cpu_ms_per_sample", "cpu_share_pct", "lost", "resets")}
    print(f"median over {len(runs)}: {med['cpu_ms_per_sample']:.3f} ms CPU per fused sample, "
          f"{med['cpu_share_pct']:.1f} % of a core, lost {med['lost']:.0f}, resets {med['resets']:.0f} "
          f"(imu 400 Hz, joint_states {args.joint_rate_hz:.0f} Hz, {args.hogs} hogs; "
          f"{platform.node()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f})")
    if args.json:
        Path(args.json).write_text(json.dumps({"args": vars(args), "runs": runs, "median": med},
                                              indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
