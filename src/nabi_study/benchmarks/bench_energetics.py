r"""Benchmark of the chapter 6 energetics study: the cost of a trial and trials per minute.

For each worker count given, runs the same batch (--designs x --trials x 2 approaches, the
study's seeds, a fresh output folder) on a LocalCluster of that many workers and reports:
  * wall time and trials per minute of the batch (the cluster's start included);
  * per approach: trials, converged, the median and p90 of one trial's solve time (the
    optimiser's own time: IPOPT for TO, SLSQP with its simulations for SR);
  * the load average before and after (another user's work shows here).
So that a reader can size a cluster: trials per minute per worker, and 10,000 trials' worth.

Run from the repository root (one worker, then two, on an otherwise quiet machine):

    scripts/nabi dev python src/nabi_study/benchmarks/bench_energetics.py --designs 4 \
        --trials 4 --workers 1,2 [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from nabi_study.core.trial import StudyConfig
from nabi_study.montecarlo import run_study


def quantile(values, q):
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))] if values else None


def run_batch(designs: int, trials: int, workers: int, config: StudyConfig) -> dict:
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench_energetics_") as folder:
        started = time.perf_counter()
        records = run_study(Path(folder), designs, trials, config, workers=workers, progress=False)
        wall = time.perf_counter() - started
    out = {"workers": workers, "designs": designs, "trials": trials, "wall_s": wall,
           "trials_per_min": 60.0 * len(records) / wall, "load_before": load_before,
           "load_after": os.getloadavg()[0], "approaches": {}}
    for approach in ("TO", "SR"):
        mine = [r for r in records if r["approach"] == approach]
        times = [r["solve_time_s"] for r in mine if "solve_time_s" in r]
        out["approaches"][approach] = {
            "trials": len(mine), "converged": sum(bool(r["converged"]) for r in mine),
            "median_solve_s": statistics.median(times) if times else None,
            "p90_solve_s": quantile(times, 0.9)}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--designs", type=int, default=4)
    parser.add_argument("--trials", type=int, default=4)
    parser.add_argument("--workers", default="1", help="comma-separated worker counts, e.g. 1,2")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    config = StudyConfig(seed=args.seed)
    results = [run_batch(args.designs, args.trials, int(w), config)
               for w in args.workers.split(",")]
    print("| workers | trials | wall (s) | trials/min | TO conv. | TO median / p90 (s) | "
          "SR conv. | SR median / p90 (s) | load before / after |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in results:
        to, sr = r["approaches"]["TO"], r["approaches"]["SR"]
        print(f"| {r['workers']} | {to['trials'] + sr['trials']} | {r['wall_s']:.0f} | "
              f"{r['trials_per_min']:.1f} | {to['converged']}/{to['trials']} | "
              f"{to['median_solve_s']:.2f} / {to['p90_solve_s']:.2f} | "
              f"{sr['converged']}/{sr['trials']} | {sr['median_solve_s']:.2f} / "
              f"{sr['p90_solve_s']:.2f} | {r['load_before']:.1f} / {r['load_after']:.1f} |")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
