#!/usr/bin/env python3
"""Benchmark of VCOS walking (gait ``walk``, dissertation 5.3.2) in closed loop on the simulation
core (no ROS), measured from the simulator's ground truth.

For each seed and direction: stand up, walk at the commanded speed until ``--steps`` steps have
been taken (or a fall, or a time limit), then command zero and check that the robot finishes
its step and stands (gait "stand", phase "balance"). Reported: steps before a fall, mean base
speed over the steps after the first two (the first starts from rest), time to stand after the
zero command, and the control tick time per phase (median and p99).

Run from the repository root:

    scripts/nabi dev python src/nabi_control/benchmarks/bench_walk.py [--seeds 5] [--speed 0.25]

Prints a Markdown report; --json writes every number.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parents[1] / "test"))

from walking_runs import walk_run  # noqa: E402

from nabi_control.core.config import GaitControllerConfig  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--speed", type=float, default=0.25, help="commanded |cmd_vel.linear.x|, m/s")
    ap.add_argument("--steps", type=int, default=22, help="steps per run (the first two start up)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    results = []
    t0 = time.perf_counter()
    for direction in (1.0, -1.0):
        for seed in range(args.seeds):
            r = walk_run(seed, direction * args.speed, args.steps, GaitControllerConfig())
            results.append(r)
            print(json.dumps(r), file=sys.stderr, flush=True)
    wall = time.perf_counter() - t0
    print("| direction | seed | steps | fell | mean speed (m/s) | max pitch (rad) | max roll (rad) | "
          "stood after zero | stop time (s) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in results:
        print(f"| {'forward' if r['speed_cmd_m_s'] > 0 else 'backward'} | {r['seed']} | {r['steps']} | "
              f"{r['fell']} | {r.get('mean_speed_m_s', float('nan')):+.3f} | {r['max_abs_pitch_rad']:.3f} | "
              f"{r['max_abs_roll_rad']:.3f} | {r.get('stood', False)} | {r.get('stop_time_s', float('nan')):.2f} |")
    ss = [v["p50"] for r in results for p, v in r["tick_us"].items() if p == "single_support"]
    ds = [v["p50"] for r in results for p, v in r["tick_us"].items() if p == "double_support"]
    print(f"\ntick time median over runs: single support {np.median(ss):.0f} us, "
          f"double support {np.median(ds):.0f} us; wall {wall:.0f} s")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
