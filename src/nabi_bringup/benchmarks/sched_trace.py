#!/usr/bin/env python3
"""Who held the loops up: the kernel's scheduler trace of a running graph, per thread.

Records every CPU's context switches for --seconds (`perf sched record -a`, then `perf sched
timehist`) while a graph runs -- start it first, e.g. `scripts/nabi sim --headless --gait pronk
--clock realtime --duration 40` -- and prints, for the threads that used the most CPU:

- runs: how many times it ran, its CPU time, the p99 and longest single run, and how many runs
  were longer than --long-ms. A long run of a thread that shares a loop's priority and core
  (the loop's own middleware threads) holds that loop up: SCHED_FIFO does not preempt within
  a priority, and the kernel here is built with PREEMPT_NONE, so a normal thread inside the
  kernel is not preempted either until it gets to a preemption point.
- wakes: its scheduling delay (woken to running): p99, longest, how many above --long-ms.
- behind: for each wake of it delayed more than --long-ms, the thread that ran most of that
  delay on its CPU (counted per thread name).

    scripts/nabi dev python src/nabi_bringup/benchmarks/sched_trace.py [--seconds 8]
        [--long-ms 0.3] [--top 14] [--keep DIR]

Needs `perf` and the privilege to trace the scheduler (root here). Nothing is stopped or
changed: the trace only watches.
"""
from __future__ import annotations

import argparse
import bisect
import collections
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Run:
    """One stretch a thread ran on a CPU (seconds of the trace's clock)."""
    cpu: str
    thread: str
    start_s: float
    end_s: float
    delay_s: float    # woken to this run's start (0 when it was not woken: preempted, back)


def parse_timehist(text: str) -> list[Run]:
    """`perf sched timehist` lines -> runs. Each line is a switch-out: time, [cpu], task,
    wait, sch delay, run time (ms); the header and anything unreadable are skipped."""
    runs = []
    for line in text.splitlines():
        parts = line.split()
        if len(parts) < 6 or not parts[1].startswith("["):
            continue
        try:
            end_s = float(parts[0])
            _wait_ms, delay_ms, run_ms = (float(x) for x in parts[-3:])
        except ValueError:
            continue
        runs.append(Run(parts[1], " ".join(parts[2:-3]), end_s - run_ms * 1e-3, end_s,
                        delay_ms * 1e-3))
    return runs


def _percentile(sorted_values: list[float], q: float) -> float:
    return sorted_values[min(len(sorted_values) - 1, int(len(sorted_values) * q))] if sorted_values else 0.0


def thread_table(runs: list[Run], long_s: float, top: int) -> list[dict]:
    """The `top` threads by CPU time: runs, CPU, run p99/max, long runs, wake delay p99/max,
    delayed wakes, and who ran while they waited (see the module docstring)."""
    by_thread = collections.defaultdict(list)
    by_cpu = collections.defaultdict(list)
    for r in runs:
        by_thread[r.thread].append(r)
        by_cpu[r.cpu].append(r)
    for v in by_cpu.values():
        v.sort(key=lambda r: r.start_s)
    starts = {cpu: [r.start_s for r in v] for cpu, v in by_cpu.items()}
    rows = []
    for thread, mine in sorted(by_thread.items(), key=lambda kv: -sum(r.end_s - r.start_s for r in kv[1]))[:top]:
        lengths = sorted(r.end_s - r.start_s for r in mine)
        delays = sorted(r.delay_s for r in mine)
        behind = collections.Counter()
        for r in mine:
            if r.delay_s <= long_s:
                continue
            lo, hi = r.start_s - r.delay_s, r.start_s
            others = by_cpu[r.cpu]
            i = max(0, bisect.bisect_left(starts[r.cpu], lo) - 1)
            share = collections.Counter()
            while i < len(others) and others[i].start_s < hi:
                o = others[i]
                overlap = min(o.end_s, hi) - max(o.start_s, lo)
                if overlap > 0 and o is not r:
                    share[o.thread] += overlap
                i += 1
            if share:
                behind[share.most_common(1)[0][0]] += 1
        rows.append({"thread": thread, "runs": len(mine), "cpu_ms": round(sum(lengths) * 1e3, 1),
                     "run_p99_ms": round(_percentile(lengths, 0.99) * 1e3, 3),
                     "run_max_ms": round(lengths[-1] * 1e3, 3),
                     "long_runs": sum(x > long_s for x in lengths),
                     "delay_p99_ms": round(_percentile(delays, 0.99) * 1e3, 3),
                     "delay_max_ms": round(delays[-1] * 1e3, 3),
                     "delayed_wakes": sum(x > long_s for x in delays),
                     "behind": dict(behind.most_common(4))})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--long-ms", type=float, default=0.3)
    ap.add_argument("--top", type=int, default=14)
    ap.add_argument("--keep", default=None, metavar="DIR", help="keep perf.data and the timehist here")
    args = ap.parse_args(argv)
    if args.seconds <= 0 or args.long_ms <= 0 or args.top < 1:
        print("sched_trace: --seconds and --long-ms must be > 0, --top >= 1", file=sys.stderr)
        return 2
    if shutil.which("perf") is None:
        print("sched_trace: perf is not installed", file=sys.stderr)
        return 2
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="sched_trace_"))
    work.mkdir(parents=True, exist_ok=True)
    data = work / "perf.data"
    record = subprocess.run(["perf", "sched", "record", "-a", "-o", str(data), "sleep", str(args.seconds)],
                            capture_output=True, text=True)
    if record.returncode != 0 or not data.exists():
        print(f"sched_trace: perf sched record failed: {record.stderr.strip()[-300:]}", file=sys.stderr)
        return 1
    hist = subprocess.run(["perf", "sched", "timehist", "-i", str(data)], capture_output=True, text=True)
    (work / "timehist.txt").write_text(hist.stdout)
    runs = parse_timehist(hist.stdout)
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    if not runs:
        print("sched_trace: no context switches in the trace", file=sys.stderr)
        return 1
    long_ms = args.long_ms
    print(f"{args.seconds:g} s of every CPU's context switches; long = over {long_ms:g} ms")
    print(f"| thread | runs | CPU [ms] | run p99 / max [ms] | runs > {long_ms:g} ms | wake delay p99 / max [ms] "
          f"| wakes delayed > {long_ms:g} ms | mostly behind |")
    print("|---|---|---|---|---|---|---|---|")
    for r in thread_table(runs, long_ms * 1e-3, args.top):
        behind = ", ".join(f"{k} {v}" for k, v in r["behind"].items())
        print(f"| {r['thread']} | {r['runs']} | {r['cpu_ms']} | {r['run_p99_ms']} / {r['run_max_ms']} | "
              f"{r['long_runs']} | {r['delay_p99_ms']} / {r['delay_max_ms']} | {r['delayed_wakes']} | {behind} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
