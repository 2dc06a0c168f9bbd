#!/usr/bin/env python3
r"""Stall witness: does a loop that does nothing, at the highest real-time priority, see the
hold-ups the graph's loops see?

A 1 kHz loop at SCHED_FIFO 99 (the top; the graph's loops run at 80-85) that only sleeps to its
next deadline and notes how late it woke. It holds no lock, touches no pty, no middleware and
no allocation after start-up, so a late wake of it is the machine's, not the project's: the
hypervisor not running this virtual CPU (``steal`` in /proc/stat), interrupts, or the kernel's
real-time throttling (sched_rt_runtime_us: real-time threads together get at most that share of
each CPU per second). Every late wake beyond --threshold-ms is logged with its wall time and the
change of the CPU counters of /proc/stat (steal, irq, softirq) around it, so that a graph run
beside it can be laid against it: a stall in the graph at the time the witness also stalled is
the machine's.

    scripts/nabi dev python src/nabi_bringup/benchmarks/stall_witness.py --seconds 60 \
        [--threshold-ms 2] [--cpus 0,1] [--json out.json]

One witness process per CPU listed (each pinned to its CPU, one thread each), so that a stall of one core is told
from a stall of the whole machine. Without the privilege for SCHED_FIFO it says so and measures
at normal priority (then its late wakes also count other work on the machine). Ctrl-C ends it
early with the report. The counters are sampled every 10 ms by the parent process (normal
priority), which the witnesses never wait for.
"""
from __future__ import annotations

import argparse
import gc
import json
import multiprocessing
import os
import queue
import signal
import sys
import time

PERIOD_S = 0.001
PRIORITY = 99
STAT_FIELDS = ("user", "nice", "system", "idle", "iowait", "irq", "softirq", "steal")


def cpu_counters() -> dict[str, list[int]]:
    """Per-CPU jiffies from /proc/stat: {"cpu0": [user, nice, system, idle, iowait, irq,
    softirq, steal], ...}."""
    out = {}
    with open("/proc/stat") as f:
        for line in f:
            if line.startswith("cpu") and line[3].isdigit():
                parts = line.split()
                out[parts[0]] = [int(x) for x in parts[1:1 + len(STAT_FIELDS)]]
    return out


def delta(a: dict, b: dict) -> dict[str, dict[str, int]]:
    """Counter changes from a to b per CPU, only the non-zero interrupt/steal ones."""
    out = {}
    for cpu, before in a.items():
        after = b.get(cpu, before)
        d = {name: after[k] - before[k] for k, name in enumerate(STAT_FIELDS)
             if name in ("irq", "softirq", "steal", "iowait") and after[k] != before[k]}
        if d:
            out[cpu] = d
    return out


def witness(cpu: int | None, seconds: float, threshold_s: float, results) -> None:
    """The witness loop, in a process of its own (one thread: no interpreter lock shared with
    anything that could be preempted while holding it). Puts its findings on ``results``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    policy = "normal"
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
        except OSError as exc:
            policy = f"affinity refused ({exc.strerror})"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(PRIORITY))
        policy = f"SCHED_FIFO {PRIORITY}"
    except (OSError, PermissionError) as exc:
        policy = f"normal priority (SCHED_FIFO refused: {exc.strerror})"
    n = int(seconds / PERIOD_S)
    lateness = [0.0] * n
    late_list = []
    gc.disable()
    deadline = time.monotonic() + PERIOD_S
    k = 0
    while k < n and not stop["now"]:
        delay = deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        now = time.monotonic()
        late = now - deadline
        lateness[k] = late
        k += 1
        if late > threshold_s:
            late_list.append((time.time(), late))
            deadline = now  # the deadlines that passed while held up: one stall, one entry
        deadline += PERIOD_S
    lat = sorted(lateness[:k]) or [0.0]
    results.put({"cpu": cpu, "policy": policy, "ticks": k,
                 "late_p50_us": round(lat[len(lat) // 2] * 1e6, 1),
                 "late_p99_us": round(lat[int(len(lat) * 0.99)] * 1e6, 1),
                 "late_max_ms": round(lat[-1] * 1e3, 3), "late": late_list})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--threshold-ms", type=float, default=2.0)
    ap.add_argument("--cpus", default=None, help="comma-separated CPUs (default: every CPU)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.seconds <= 0 or args.threshold_ms <= 0:
        print("stall_witness: --seconds and --threshold-ms must be > 0", file=sys.stderr)
        return 2
    cpus = ([int(c) for c in args.cpus.split(",")] if args.cpus
            else sorted(os.sched_getaffinity(0)))
    ctx = multiprocessing.get_context("fork")
    results = ctx.Queue()
    procs = [ctx.Process(target=witness, args=(c, args.seconds, args.threshold_ms * 1e-3, results),
                         name=f"witness-cpu{c}") for c in cpus]
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    before = cpu_counters()
    t0 = time.time()
    for proc in procs:
        proc.start()
    # sample the counters every 10 ms so that a stall's interrupt and steal time can be told
    samples = [(t0, before)]
    found = []
    while len(found) < len(procs):
        if stop["now"]:
            for proc in procs:
                if proc.is_alive():
                    os.kill(proc.pid, signal.SIGTERM)
            stop["now"] = False
        try:
            found.append(results.get(timeout=0.01))
        except queue.Empty:
            pass
        samples.append((time.time(), cpu_counters()))
        if not any(proc.is_alive() for proc in procs) and results.empty() and len(found) < len(procs):
            print("stall_witness: a witness process died without a report", file=sys.stderr)
            return 1
    for proc in procs:
        proc.join()
    report = {"seconds": time.time() - t0, "threshold_ms": args.threshold_ms,
              "total": delta(before, samples[-1][1]), "cpus": {}}
    for r in sorted(found, key=lambda r: -1 if r["cpu"] is None else r["cpu"]):
        stalls = []
        for wall, late in r.pop("late"):
            # the counters over the stall: last sample before it began, first after it ended
            start = wall - late
            a = max((s for s in samples if s[0] <= start), key=lambda s: s[0], default=samples[0])
            b = min((s for s in samples if s[0] >= wall), key=lambda s: s[0], default=samples[-1])
            stalls.append({"wall_time": wall, "late_ms": round(late * 1e3, 3),
                           "counters": delta(a[1], b[1])})
        r["stalls"] = stalls
        report["cpus"][str(r.pop("cpu"))] = r
    print(f"stall witness, {report['seconds']:.0f} s, threshold {args.threshold_ms} ms; "
          f"jiffies over the run: {report['total']}")
    for cpu, r in report["cpus"].items():
        big = sorted(s["late_ms"] for s in r["stalls"])
        print(f"  cpu {cpu} ({r['policy']}): {r['ticks']} ticks, late p50 {r['late_p50_us']} us, "
              f"p99 {r['late_p99_us']} us, max {r['late_max_ms']} ms; {len(big)} stalls "
              f"> {args.threshold_ms} ms{': ' + ', '.join(f'{x:.1f}' for x in big[-8:]) if big else ''}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
