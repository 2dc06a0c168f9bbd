#!/usr/bin/env python3
"""Real-time factor of the NABi-2 simulation: the core alone, and the node in lockstep with a
controller-like peer at 1 kHz (hold_peer answering every state over DDS).

    scripts/nabi dev python src/nabi_sim/benchmarks/bench_sim.py [--quick] [--sim-param lockstep_poll_s:=0.0]

Prints a markdown table and one JSON line. Medians over repeated runs (shared, noisy machine).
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

import numpy as np

from nabi_model import model as nabi_model
from nabi_model.robot_interface import MODE_IMPEDANCE, JointCommandArrays
from nabi_sim.core.simulation import SimConfig, Simulation


def core_rtf(sim_seconds: float) -> dict:
    sim = Simulation(SimConfig())
    cmd = JointCommandArrays.damping()
    cmd.mode[:] = MODE_IMPEDANCE
    cmd.position_rad[:] = nabi_model.keyframe_qpos(sim.model, "stand")[7:13]
    cmd.kp_nm_per_rad[:] = 200.0
    cmd.kd_nm_s_per_rad[:] = 3.0
    sim.set_command(cmd)
    steps = int(sim_seconds / sim.config.control_period_s)
    period_us = []
    start = time.perf_counter()
    for _ in range(steps):
        t0 = time.perf_counter()
        sim.set_command(cmd)  # as the node does every period
        sim.step()
        sim.take_imu_samples()
        period_us.append((time.perf_counter() - t0) * 1e6)
    wall = time.perf_counter() - start
    return {"rtf": sim_seconds / wall, "period_us_p50": float(np.median(period_us)),
            "period_us_p99": float(np.percentile(period_us, 99))}


def node_rtf(sim_seconds: float, domain_id: int, sim_params: tuple[str, ...] = ()) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    peer = subprocess.Popen([sys.executable, "-m", "nabi_sim.tools.hold_peer"], env=env,
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(2.0)  # let the peer come up and be discovered
        sim = subprocess.Popen(
            [sys.executable, "-m", "nabi_sim.sim_node", "--ros-args", "-p", "clock_mode:=lockstep",
             "-p", f"duration_s:={sim_seconds}", "-p", "lockstep_timeout_s:=0.1",
             *(arg for p in sim_params for arg in ("-p", p))],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        t_start = t_end = None
        timeouts = 0
        for line in sim.stdout:
            if "simulating NABi-2" in line:
                t_start = time.perf_counter()
            elif "reached duration_s" in line:
                t_end = time.perf_counter()
            elif "stale" in line:
                timeouts += 1
        sim.wait(timeout=60)
    finally:
        peer.terminate()
        peer.wait(timeout=10)
    if t_start is None or t_end is None or sim.returncode != 0:
        raise RuntimeError(f"sim_node run failed (exit {sim.returncode})")
    # the first answered step waits for discovery; that is start-up, not throughput
    return {"rtf": sim_seconds / (t_end - t_start), "stale_events": timeouts}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="short runs, for a smoke check")
    parser.add_argument("--sim-param", action="append", default=[], metavar="NAME:=VALUE",
                        help="a sim_node parameter for the lockstep runs (repeatable), e.g. "
                             "lockstep_poll_s:=0")
    args = parser.parse_args()
    core_s, node_s, reps = (2.0, 2.0, 2) if args.quick else (10.0, 10.0, 3)
    core = [core_rtf(core_s) for _ in range(reps)]
    node = [node_rtf(node_s, 150 + k, tuple(args.sim_param)) for k in range(reps)]
    result = {
        "machine": f"{platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "core_rtf_median": statistics.median(r["rtf"] for r in core),
        "core_period_us_p50": statistics.median(r["period_us_p50"] for r in core),
        "core_period_us_p99": statistics.median(r["period_us_p99"] for r in core),
        "node_lockstep_rtf_median": statistics.median(r["rtf"] for r in node),
        "node_runs": node, "core_runs": [round(r["rtf"], 2) for r in core],
        "sim_seconds": {"core": core_s, "node": node_s}, "repetitions": reps,
        "sim_params": args.sim_param,
    }
    print("| measurement | median | runs |")
    print("|---|---|---|")
    print(f"| core real-time factor (2 kHz physics, 1 kHz control) | {result['core_rtf_median']:.1f}x | "
          f"{result['core_runs']} |")
    print(f"| core time per 1 ms control period, p50 / p99 | {result['core_period_us_p50']:.0f} / "
          f"{result['core_period_us_p99']:.0f} us | |")
    print(f"| sim_node lockstep with a 1 kHz peer over DDS | {result['node_lockstep_rtf_median']:.2f}x | "
          f"{[round(r['rtf'], 2) for r in node]} |")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
