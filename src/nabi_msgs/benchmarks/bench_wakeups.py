#!/usr/bin/env python3
"""What a message costs the node that reads it: woken for it (a subscription an executor
serves) against taken by the loop without a wake (polled).

    scripts/nabi dev python src/nabi_msgs/benchmarks/bench_wakeups.py [--seconds 10] [--repeats 3]

A feeder process publishes sensor_msgs/Imu bytes at 1 kHz on --topics topics: the first at the
start of each period, the others half a period later (the shape of the gait controller's
inputs: one trigger, side streams arriving between its messages). The reader, another process with
rclpy's events executor as the nodes run it, either

- `woken`: has a callback subscription on every topic and spins (`spin_once`) for each, or
- `polled`: wakes on the first topic only and takes the others with `nabi_ros.take_messages`
  from subscriptions on a second node of the process that no executor serves (what session
  17 tried for the gait controller's side inputs and the simulator's commands, and dropped:
  docs/BENCHMARKS.md, "Inputs taken at the tick instead of called back").

Measured in the reader: CPU time of the whole process (every thread: the middleware's listener
included) per wall second and per message received, and its context switches per second
(/proc, every thread). Both read every message; the difference is what the wakes cost. Each
repeat runs both modes in turn, in a DDS domain of its own; medians over the repeats.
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
from nabi_testing.graph_processes import claim_domain, context_switches, isolated_env

RATE_HZ = 1000.0


def feed(seconds: float, topics: int) -> int:
    import rclpy
    from sensor_msgs.msg import Imu

    from nabi_ros.qos import LATEST_QOS
    from nabi_ros.cdr import ImuEncoder, split_stamp
    rclpy.init()
    node = rclpy.create_node("wake_feeder")
    pubs = [node.create_publisher(Imu, f"wake_{i}", LATEST_QOS) for i in range(topics)]
    deadline = time.monotonic() + 30.0
    while any(p.get_subscription_count() == 0 for p in pubs) and time.monotonic() < deadline:
        time.sleep(0.01)
    encoder, zeros = ImuEncoder("base_link"), [0.0] * 9
    start = time.monotonic()
    k = 0
    try:
        while time.monotonic() - start < seconds:
            k += 1
            data = encoder.encode(split_stamp(k / RATE_HZ), [0.0, 0.0, 0.0, 1.0], zeros,
                                  [0.0] * 3, zeros, [0.0] * 3, zeros)
            # the trigger at the period's start, the side streams half a period later (as the
            # graph's IMU and estimate arrive between the joint states)
            for pub, offset in zip(pubs, [0.0] + [0.5] * (len(pubs) - 1)):
                due = start + (k + offset) / RATE_HZ
                while (now := time.monotonic()) < due:
                    time.sleep(due - now)
                pub.publish(data)
    except Exception:  # stopped (SIGTERM shuts the context down under a publish)
        return 0
    node.destroy_node()
    rclpy.shutdown()
    return 0


def read(mode: str, seconds: float, topics: int) -> dict:
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import Imu

    from nabi_ros import take_messages
    from nabi_ros.qos import LATEST_QOS

    rclpy.init()
    node = Node("wake_reader")
    unserved = Node("wake_reader_polled")  # never added to an executor: nothing wakes for it
    count = [0]

    def on_message(_data):
        count[0] += 1

    polled = []
    node.create_subscription(Imu, "wake_0", on_message, LATEST_QOS, raw=True)
    for i in range(1, topics):
        if mode == "woken":
            node.create_subscription(Imu, f"wake_{i}", on_message, LATEST_QOS, raw=True)
        else:
            polled.append(unserved.create_subscription(Imu, f"wake_{i}", on_message, LATEST_QOS,
                                                       raw=True))
    executor = EventsExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + 30.0
    while count[0] < 200 and time.monotonic() < deadline:  # matched and flowing
        executor.spin_once(timeout_sec=0.05)
        for sub in polled:
            count[0] += sum(1 for _ in take_messages(sub, 10))
    c0, w0, n0, x0 = time.process_time(), time.monotonic(), count[0], context_switches()
    end = w0 + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
        for sub in polled:
            count[0] += sum(1 for _ in take_messages(sub, 10))
    cpu, wall, n = time.process_time() - c0, time.monotonic() - w0, count[0] - n0
    out = {"mode": mode, "topics": topics, "messages_per_s": n / wall, "cpu_per_wall_s": cpu / wall,
           "cpu_us_per_message": cpu / max(1, n) * 1e6,
           "context_switches_per_s": (context_switches() - x0) / wall}
    node.destroy_node()
    unserved.destroy_node()
    rclpy.shutdown()
    return out


def run_pair(seconds: float, topics: int, repeat: int) -> list[dict]:
    results = []
    for mode in ("woken", "polled"):
        env = isolated_env(claim_domain(("bench_wakeups", mode, repeat, time.monotonic())))
        feeder = subprocess.Popen([sys.executable, __file__, "--feed", str(seconds + 5.0),
                                   "--topics", str(topics)], env=env, start_new_session=True)
        try:
            reader = subprocess.run([sys.executable, __file__, "--read", mode, "--seconds",
                                     str(seconds), "--topics", str(topics)], env=env,
                                    capture_output=True, text=True, timeout=seconds + 60.0)
            if reader.returncode != 0:
                raise RuntimeError(f"reader ({mode}) failed: {reader.stderr[-2000:]}")
            results.append(json.loads(reader.stdout.strip().splitlines()[-1]))
        finally:
            feeder.terminate()
            feeder.wait(timeout=20)
    return results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--topics", type=int, default=4)
    parser.add_argument("--feed", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--read", choices=("woken", "polled"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.feed:
        return feed(args.feed, args.topics)
    if args.read:
        print(json.dumps(read(args.read, args.seconds, args.topics)))
        return 0
    runs = []
    for r in range(args.repeats):
        pair = run_pair(args.seconds, args.topics, r)
        for p in pair:
            print(f"repeat {r} {p['mode']:>6}: {p['messages_per_s']:.0f} messages/s, "
                  f"CPU {p['cpu_per_wall_s'] * 100:.1f} % of a core, {p['cpu_us_per_message']:.1f} us "
                  f"per message, {p['context_switches_per_s']:.0f} context switches/s", flush=True)
        runs += pair
    print()
    print("| reader | messages/s | CPU [% of a core] | CPU per message [us] | context switches/s |")
    print("|---|---|---|---|---|")
    summary = {}
    for mode in ("woken", "polled"):
        mine = [r for r in runs if r["mode"] == mode]
        med = {k: statistics.median(r[k] for r in mine) for k in
               ("messages_per_s", "cpu_per_wall_s", "cpu_us_per_message", "context_switches_per_s")}
        summary[mode] = med
        print(f"| {mode} | {med['messages_per_s']:.0f} | {med['cpu_per_wall_s'] * 100:.1f} | "
              f"{med['cpu_us_per_message']:.1f} | {med['context_switches_per_s']:.0f} |")
    print(f"\nmedians of {args.repeats}; {args.topics} topics at {RATE_HZ:.0f} Hz; "
          f"{platform.machine()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")
    print(json.dumps({"topics": args.topics, "repeats": args.repeats, "summary": summary, "runs": runs}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
