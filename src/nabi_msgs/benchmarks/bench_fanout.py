#!/usr/bin/env python3
"""What a message costs the node that publishes it, by the readers it has: none, best-effort
ones (the graph's loop inputs, nabi_ros.qos.LATEST_QOS), reliable ones (the recorder, which reads
reliable wherever the publisher offers it, as rosbag2 does).

    scripts/nabi dev python src/nabi_msgs/benchmarks/bench_fanout.py [--seconds 10] [--repeats 3]
        [--cases none,best,reliable,best+best,reliable+best]

A writer process publishes nav_msgs/Odometry bytes (the estimate's size, covariances included)
at 400 Hz from a reliable publisher of depth 300 (nabi_ros.qos.STATE_QOS, as every state publisher
of the graph), paced by sleeping until each period; each reader is a process of its own with
rclpy's events executor and a raw subscription (the graph's nodes' way). Measured in the
writer: CPU time of the whole process (every thread: the middleware's included) per message,
and the wall time of `publish()` (p50). The pacing loop's own wake-ups are in every case's CPU
figure (the `none` case is that floor). Each repeat runs every case in turn, each in a DDS
domain of its own; medians over the repeats. Prints a Markdown table and one JSON line.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from nabi_testing.graph_processes import claim_domain, isolated_env

RATE_HZ = 400.0
CASES = ("none", "best", "reliable", "best+best", "reliable+best")


def qos(reliable: bool, depth: int):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT)


def read(reliability: str, seconds: float) -> int:
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.experimental import EventsExecutor
    rclpy.init()
    node = rclpy.create_node(f"fanout_reader_{os.getpid()}")
    node.create_subscription(Odometry, "fanout", lambda _data: None,
                             qos(reliability == "reliable", 300), raw=True)
    executor = EventsExecutor()
    executor.add_node(node)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.1)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def write(case: str, seconds: float) -> dict:
    import rclpy
    from nav_msgs.msg import Odometry

    from nabi_ros.cdr import OdometryEncoder, split_stamp
    readers = [] if case == "none" else case.split("+")
    env = isolated_env(claim_domain(("bench_fanout", case, time.monotonic())))
    procs = [subprocess.Popen([sys.executable, __file__, "--read", r, "--seconds", str(seconds + 20.0)],
                              env=env, start_new_session=True) for r in readers]
    os.environ.update(env)  # this process's middleware in the same domain, started after this
    rclpy.init()
    node = rclpy.create_node("fanout_writer")
    pub = node.create_publisher(Odometry, "fanout", qos(True, 300))
    try:
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() < len(readers):
            if time.monotonic() > deadline:
                raise RuntimeError(f"{case}: only {pub.get_subscription_count()} of {len(readers)} readers matched")
            time.sleep(0.05)
        time.sleep(1.0)  # the readers' matching done on their side too
        cov = [0.0] * 36
        data = OdometryEncoder("odom", "base_link").encode(
            split_stamp(1.0), [0.0] * 3, [0.0, 0.0, 0.0, 1.0], [0.0] * 3, [0.0] * 3, cov, cov)
        n = int(seconds * RATE_HZ)
        publish_s = []
        clock = time.perf_counter
        c0 = time.process_time()
        due = clock()
        for _ in range(n):
            due += 1.0 / RATE_HZ
            t0 = clock()
            pub.publish(data)
            publish_s.append(clock() - t0)
            wait = due - clock()
            if wait > 0:
                time.sleep(wait)
        cpu = time.process_time() - c0
    finally:
        node.destroy_node()
        rclpy.shutdown()
        for p in procs:
            p.terminate()
            p.wait(timeout=20)
    return {"case": case, "cpu_us_per_message": cpu / n * 1e6,
            "publish_us_p50": statistics.median(publish_s) * 1e6}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--read", choices=("best", "reliable"), help=argparse.SUPPRESS)
    parser.add_argument("--write", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.read:
        return read(args.read, args.seconds)
    if args.write:
        print(json.dumps(write(args.write, args.seconds)))
        return 0
    cases = [c for c in args.cases.split(",") if c]
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        parser.error(f"unknown cases {unknown}; known: {','.join(CASES)}")
    runs = []
    for r in range(args.repeats):
        for case in cases:  # each writer a fresh process, so that no case inherits another's matches
            out = subprocess.run([sys.executable, __file__, "--write", case, "--seconds", str(args.seconds)],
                                 capture_output=True, text=True, timeout=args.seconds + 120.0)
            if out.returncode != 0:
                raise RuntimeError(f"writer ({case}) failed: {out.stderr[-2000:]}")
            run = json.loads(out.stdout.strip().splitlines()[-1])
            print(f"repeat {r} {case:>14}: CPU {run['cpu_us_per_message']:.1f} us per message, "
                  f"publish p50 {run['publish_us_p50']:.1f} us", flush=True)
            runs.append(run)
    print()
    print("| readers | writer's CPU per message [us] | publish() p50 [us] |")
    print("|---|---|---|")
    summary = {}
    for case in cases:
        mine = [r for r in runs if r["case"] == case]
        med = {k: statistics.median(r[k] for r in mine) for k in ("cpu_us_per_message", "publish_us_p50")}
        summary[case] = med
        print(f"| {case} | {med['cpu_us_per_message']:.1f} | {med['publish_us_p50']:.1f} |")
    print(f"\nmedians of {args.repeats}; {RATE_HZ:.0f} Hz for {args.seconds:g} s; {platform.machine()}, "
          f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")
    print(json.dumps({"repeats": args.repeats, "summary": summary, "runs": runs}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
