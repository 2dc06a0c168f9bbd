#!/usr/bin/env python3
"""What the machine itself does to a real-time loop: a SCHED_FIFO 99 thread per CPU, pinned,
waking every --period-ms, records every wake-up later than --late-ms; beside them
nabi_model.realtime.StealWatch reads each vCPU's steal counter (/proc/stat). Run it alone, or
beside the graph (e.g. while bench_graph_gaits.py runs) to tell a loop's own overruns from the
machine's.

    scripts/nabi dev python src/nabi_bringup/benchmarks/vcpu_witness.py [--seconds 60]
        [--period-ms 1] [--late-ms 3] [--cpu-latency-us N] [--json out.json]

Each CPU's wake-up lateness is also summed up whole (p50, p99, p99.9). --cpu-latency-us holds
that PM QoS CPU-latency request during the run (nabi_model.realtime.CpuLatencyHold; 0: idle CPUs
poll, as the start scripts' loops ask), to see what it does to a wake-up; without it the
machine's idle states are whatever else asks for (a running graph holds 0).

Nothing inside the machine delays a FIFO 99 thread that sleeps until its deadline by more than
a few microseconds (../shared/reference/realtime.md) except (a) the hypervisor taking the vCPU
(steal: the host ran something else), (b) the kernel's reserve for starved normal tasks (the
fair server, a deadline-class entity of Linux >= 6.12 that runs normal tasks for up to 50 ms of
each second when real-time ones kept them from the CPU), and interrupts. Each late wake-up is
reported with the steal of its CPU in that window: a late wake-up with at least half its
lateness stolen is the host's; one without steal is (b) or an interrupt.

Each CPU's probe is a process of its own (one Python interpreter can run one thread at a time).
Needs the privilege to use SCHED_FIFO (root or CAP_SYS_NICE); says so and exits 2 without it.
A FIFO 99 thread at 1 kHz costs about 1-2 % of each CPU: beside the graph it adds real-time load
of its own.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from nabi_model.realtime import StealWatch


def probe(cpu: int, seconds: float, period_s: float, late_s: float, out: Path) -> int:
    """One CPU's witness: JSON lines {"t_due", "late_ms"} for each late wake-up, then {"wakes"}."""
    try:
        os.sched_setaffinity(0, {cpu})
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(99))
    except OSError as exc:
        print(f"vcpu_witness: cpu {cpu}: SCHED_FIFO 99 refused: {exc}", file=sys.stderr)
        return 2
    clock = time.monotonic
    end = clock() + seconds
    due = clock() + period_s
    wakes = 0
    lates = []
    with open(out, "w") as f:
        while due < end:
            wait = due - clock()
            if wait > 0:
                time.sleep(wait)
            late = clock() - due
            wakes += 1
            lates.append(late)
            if late >= late_s:
                f.write(json.dumps({"t_due": due, "late_ms": late * 1e3}) + "\n")
                due = clock()  # the next deadline counts from now: one stall is one record
            due += period_s
        lates.sort()
        n = len(lates)
        f.write(json.dumps({"wakes": wakes, **{f"late_{name}_us": 1e6 * lates[min(n - 1, int(n * q))]
                                              for name, q in (("p50", 0.5), ("p99", 0.99), ("p999", 0.999))}})
                + "\n")
    return 0


def classify(events: list[dict], watch: StealWatch, cpu: int) -> list[dict]:
    """Each late wake-up with its CPU's steal in [due - 5 ms, woken + 5 ms] (the counter's
    readings bracket it: up to a reading period more)."""
    out = []
    for e in events:
        t0, t1 = e["t_due"] - 0.005, e["t_due"] + e["late_ms"] * 1e-3 + 0.005
        stolen_ms = watch.stolen_s(t0, t1)[cpu] * 1e3
        out.append({"cpu": cpu, "t_due": e["t_due"], "late_ms": e["late_ms"], "stolen_ms": stolen_ms,
                    "host": stolen_ms >= 0.5 * e["late_ms"]})
    return out


def summary(rows: list[dict], seconds: float, watch: StealWatch, wakes: dict) -> dict:
    def stats(sel):
        lates = sorted((r["late_ms"] for r in sel), reverse=True)
        return {"count": len(lates), "per_min": len(lates) / seconds * 60.0,
                "longest_ms": lates[0] if lates else 0.0, "top_ms": [round(x, 1) for x in lates[:5]]}
    per_cpu = {}
    for cpu in sorted(wakes):
        mine = [r for r in rows if r["cpu"] == cpu]
        per_cpu[cpu] = {**wakes[cpu], "steal_s": watch.total_s()[cpu],
                        "host": stats([r for r in mine if r["host"]]),
                        "guest": stats([r for r in mine if not r["host"]])}
    return per_cpu


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--period-ms", type=float, default=1.0)
    parser.add_argument("--late-ms", type=float, default=3.0)
    parser.add_argument("--cpu-latency-us", type=int, default=None,
                        help="hold this PM QoS CPU-latency request during the run (0: idle CPUs poll)")
    parser.add_argument("--json", default=None)
    parser.add_argument("--probe", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if not (args.seconds > 0 and args.period_ms > 0 and args.late_ms > 0):
        parser.error("--seconds, --period-ms and --late-ms must be > 0")
    if args.probe is not None:
        return probe(args.probe, args.seconds, args.period_ms * 1e-3, args.late_ms * 1e-3, Path(args.out))
    cpus = sorted(os.sched_getaffinity(0))
    tmp = Path(tempfile.mkdtemp(prefix="vcpu_witness_"))
    hold = None
    if args.cpu_latency_us is not None:
        from nabi_model.realtime import CpuLatencyHold
        try:
            hold = CpuLatencyHold(args.cpu_latency_us)
        except OSError as exc:
            print(f"vcpu_witness: --cpu-latency-us refused: {exc}", file=sys.stderr)
            return 2
    watch = StealWatch(period_s=0.01).start()
    procs = {}
    try:
        for cpu in cpus:
            procs[cpu] = subprocess.Popen([sys.executable, __file__, "--probe", str(cpu), "--seconds",
                                           str(args.seconds), "--period-ms", str(args.period_ms),
                                           "--late-ms", str(args.late_ms), "--out", str(tmp / f"cpu{cpu}.jsonl")])
        codes = {cpu: p.wait() for cpu, p in procs.items()}
        watch.stop()
        if any(codes.values()):
            print(f"vcpu_witness: a probe failed ({codes}); nothing measured", file=sys.stderr)
            return 2
        rows, wakes = [], {}
        for cpu in cpus:
            lines = [json.loads(line) for line in (tmp / f"cpu{cpu}.jsonl").read_text().splitlines()]
            wakes[cpu] = next(line for line in lines if "wakes" in line)
            rows += classify([line for line in lines if "late_ms" in line], watch, cpu)
    finally:  # the probes (FIFO 99) never outlive this script, however it ends
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
        watch.stop()
        shutil.rmtree(tmp, ignore_errors=True)
        if hold is not None:
            hold.close()
    per_cpu = summary(rows, args.seconds, watch, wakes)
    print(f"| CPU | wake-ups | late p50 / p99 / p99.9 [us] | steal [s] | late >= {args.late_ms:g} ms with "
          "the vCPU stolen: count, longest [ms] | late without steal: count, longest [ms] |")
    print("|---|---|---|---|---|---|")
    for cpu, s in per_cpu.items():
        print(f"| {cpu} | {s['wakes']} | {s['late_p50_us']:.0f} / {s['late_p99_us']:.0f} / {s['late_p999_us']:.0f} | "
              f"{s['steal_s']:.2f} | {s['host']['count']}, {s['host']['longest_ms']:.1f} | "
              f"{s['guest']['count']}, {s['guest']['longest_ms']:.1f} |")
    stalls = watch.stalls(0.05)
    print(f"\n{args.seconds:g} s, period {args.period_ms:g} ms; vCPU stalls >= 50 ms (steal counter): "
          f"{len(stalls)}, longest {max((s[3] for s in stalls), default=0.0) * 1e3:.0f} ms; "
          f"{platform.machine()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")
    result = {"seconds": args.seconds, "period_ms": args.period_ms, "late_ms": args.late_ms,
              "cpu_latency_us": args.cpu_latency_us,
              "per_cpu": per_cpu, "late": rows,
              "stalls": [{"cpu": c, "t0": a, "t1": b, "stolen_ms": s * 1e3} for c, a, b, s in stalls]}
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    print(json.dumps({"per_cpu": per_cpu}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
