#!/usr/bin/env python3
r"""What held the 1 kHz loops up, tick by tick: the simulator and the gait controller traced from
inside (loop_trace_hook/sitecustomize.py) while `scripts/nabi sim` runs on the wall clock.

    scripts/nabi dev python src/nabi_bringup/benchmarks/loop_trace.py run --out DIR \
        [--gait pronk] [--seconds 30] [--seed 1] [--record none|bench|all] [--sched]
    scripts/nabi dev python src/nabi_bringup/benchmarks/loop_trace.py report DIR [--examples 10]

`run` starts the graph with the hook first on PYTHONPATH (`--record bench`: with the recorder of
the acceptance benchmark's topics, `all`: of every topic, as graph_cpu.py runs them; the bag in
DIR/bag); each traced node writes its events
(ticks, `spin_once` calls, subscription callbacks, publishes over 0.2 ms, garbage collections,
diagnostics; on time.perf_counter, which is CLOCK_MONOTONIC) to DIR at exit, then `report` runs.
`report` prints, per node: what each kind of event cost (per second of wall time, p50/p99/max);
the overruns (a tick more than 1.5 periods after the previous, the first 10 % of the run left
out as start-up) and what each overrun's gap held: a tick longer than 1 ms, a garbage collection
or diagnostics in the gap, a `spin_once` that returned more than 0.3 ms after its timeout (woke
late), or the loop waiting for its input. For the controller, each overrun is then split into
the simulator's part and the delivery's: when the simulator stepped, when it published the
state, and when the controller's callback got it (both processes stamp the same clock).

`run --sched` adds the scheduler's view of the same seconds: `perf sched record -k
CLOCK_MONOTONIC -a` from --sched-after seconds after the start to the end (perf's stamps are
this trace's), its `perf sched timehist` in DIR/timehist.txt and the graph's process ids in
DIR/graph_pids.txt. `report` then lays each overrun that falls inside the trace on the machine
where it can: a thread of no process of the graph (a kernel thread, another program) that ran
on the late loop's CPU -- for the controller, its own CPU or the simulator's -- for at least
0.3 ms of the time the tick was late (from one period after the previous tick to the tick).
On a kernel without preemption (`preempt=none`) a kernel thread keeps the CPU until it
reaches a preemption point, a SCHED_FIFO loop woken meanwhile included.

The hook costs a few microseconds per call: the figures are the traced graph's.
"""
from __future__ import annotations

import argparse
import bisect
import collections
import glob
import os
import pickle
import re
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

HOOK_DIR = Path(__file__).resolve().parent / "loop_trace_hook"
WORKSPACE = Path(__file__).resolve().parents[3]
PERIOD_S = 0.001
START_FRACTION = 0.1          # of each node's ticks, left out as start-up
LONG_TICK_S = 0.001
LATE_WAKE_S = 0.0003
HELD_OFF_S = 0.0003           # an outsider's part of a late tick's lateness that names it
SCHED_FILE = "timehist.txt"
PIDS_FILE = "graph_pids.txt"


def load(path: str) -> list[tuple]:
    with open(path, "rb") as f:
        return pickle.load(f)


def _percentile(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(len(s) * q / 100))] if s else float("nan")


def cost_table(events: list[tuple]) -> list[dict]:
    """Per kind of event: count and time per wall second, p50/p99/max duration, by total time."""
    if not events:
        return []
    span = max(e[2] for e in events) - min(e[1] for e in events)
    by_kind = collections.defaultdict(list)
    for kind, t0, t1, _ in events:
        by_kind[kind].append(t1 - t0)
    rows = [{"kind": k, "per_s": len(v) / span, "ms_per_s": 1e3 * sum(v) / span,
             "p50_ms": 1e3 * statistics.median(v), "p99_ms": 1e3 * _percentile(v, 99),
             "max_ms": 1e3 * max(v)} for k, v in by_kind.items()]
    return sorted(rows, key=lambda r: -r["ms_per_s"])


def ticks_of(events: list[tuple]) -> list[tuple[float, float]]:
    """(start, end) of the loop's ticks after the start-up fraction."""
    ticks = sorted((t0, t1) for kind, t0, t1, _ in events if kind == "tick")
    return ticks[int(len(ticks) * START_FRACTION):]


def overruns(ticks: list[tuple[float, float]], period_s: float = PERIOD_S) -> list[int]:
    """Indexes i whose next tick started more than 1.5 periods after tick i started."""
    return [i for i in range(len(ticks) - 1) if ticks[i + 1][0] - ticks[i][0] > 1.5 * period_s]


def classify(events: list[tuple], ticks: list[tuple[float, float]], index: int) -> str:
    """What the gap after tick `index` held (the first that applies, in this order)."""
    t0, t1 = ticks[index]
    gap_end = ticks[index + 1][0]
    if t1 - t0 > LONG_TICK_S:
        return "tick longer than 1 ms"
    inside = [e for e in events if t1 <= e[1] < gap_end]
    if any(e[0].startswith("gc") and e[2] - e[1] > 0.0002 for e in inside):
        return "garbage collection"
    if any(e[0] == "diagnostics" for e in inside):
        return "diagnostics"
    if any(e[0] == "spin" and e[3] >= 0 and (e[2] - e[1]) - e[3] > LATE_WAKE_S for e in inside):
        return "woke late from spin_once"
    return "waited for its input"


def overrun_report(events: list[tuple], examples: int = 10) -> tuple[dict, list[str]]:
    """Overrun count, share and categories; a line per example overrun (events in its gap)."""
    ticks = ticks_of(events)
    bad = overruns(ticks)
    ordered = sorted(events, key=lambda e: e[1])
    starts = [e[1] for e in ordered]
    categories = collections.Counter(classify(ordered[bisect.bisect_left(starts, ticks[i][0]):
                                                      bisect.bisect_left(starts, ticks[i + 1][0] + 1e-9)],
                                              ticks, i) for i in bad)
    lines = []
    for i in bad[:examples]:
        t0 = ticks[i][0]
        lo, hi = bisect.bisect_left(starts, t0), bisect.bisect_left(starts, ticks[i + 1][0] + 1e-9)
        parts = [f"{e[0]}@{(e[1] - t0) * 1e3:.2f}+{(e[2] - e[1]) * 1e3:.2f}" for e in ordered[lo:hi]
                 if e[2] - e[1] > 0.0001 or e[0] == "tick"]
        lines.append(f"gap {(ticks[i + 1][0] - t0) * 1e3:.2f} ms: " + " ".join(parts[:14]))
    summary = {"ticks": len(ticks), "overruns": len(bad),
               "overrun_pct": 100.0 * len(bad) / max(len(ticks) - 1, 1), "categories": dict(categories)}
    return summary, lines


def delivery_split(sim_events: list[tuple], controller_events: list[tuple]) -> dict:
    """The controller's overruns split into the simulator's part and the delivery's. For the
    states that started ticks i and i+1: the simulator's step start, its publish, the
    controller's callback. Returns the deliveries' p50/p99/max (publish to callback) and, per
    overrun, which part grew most: 'simulator stepped late' (its steps more than 1.5 periods
    apart), 'simulator published late in its step', or 'delivered late'."""
    steps = sorted(t0 for kind, t0, _, _ in sim_events if kind == "tick")
    published = sorted(t0 for kind, t0, _, _ in sim_events if kind == "publish_state")
    received = sorted(t0 for kind, t0, _, _ in controller_events if kind == "cb:joint_states")
    ticks = ticks_of(controller_events)
    if not (steps and published and received and ticks):
        return {}

    def before(values, t):
        k = bisect.bisect_right(values, t) - 1
        return values[k] if k >= 0 else None

    delays = [r - p for r in received if (p := before(published, r)) is not None]
    shares = collections.Counter()
    for i in overruns(ticks):
        chain = []
        for tick_start in (ticks[i][0], ticks[i + 1][0]):
            r = before(received, tick_start)
            p = before(published, r) if r is not None else None
            s = before(steps, p) if p is not None else None
            chain.append((s, p, r))
        if any(v is None for link in chain for v in link):
            continue
        (s0, p0, r0), (s1, p1, r1) = chain
        parts = {"simulator stepped late": (s1 - s0) - 1.5 * PERIOD_S,
                 "simulator published late in its step": (p1 - s1) - (p0 - s0),
                 "delivered late": (r1 - p1) - (r0 - p0)}
        shares[max(parts, key=parts.get)] += 1
    return {"delivery_ms_p50": 1e3 * statistics.median(delays), "delivery_ms_p99": 1e3 * _percentile(delays, 99),
            "delivery_ms_max": 1e3 * max(delays), "overruns_by_cause": dict(shares)}


def thread_ids(thread: str) -> tuple[int, int]:
    """(thread id, process id) of a `perf sched timehist` task: 'comm[tid]' or 'comm[tid/pid]'
    (a thread of another process); (0, 0) for <idle> and anything unreadable."""
    m = re.search(r"\[(\d+)(?:/(\d+))?\]$", thread)
    if not m:
        return 0, 0
    tid = int(m.group(1))
    return tid, int(m.group(2)) if m.group(2) else tid


def thread_kind(thread: str) -> str:
    """A task's name without its ids; kernel workers as one name ('kworker/1:0-mm_' varies)."""
    name = re.sub(r"\[[\d/]+\]$", "", thread)
    return "kworker" if name.startswith("kworker/") else name


def loop_cpu(runs, tid: int) -> str | None:
    """The CPU the thread tid ran on longest (a pinned loop: its only one)."""
    by_cpu = collections.Counter()
    for r in runs:
        if thread_ids(r.thread)[0] == tid:
            by_cpu[r.cpu] += r.end_s - r.start_s
    return by_cpu.most_common(1)[0][0] if by_cpu else None


def machine_causes(ticks: list[tuple[float, float]], bad: list[int], runs, graph_pids: set[int],
                   cpus: set[str], period_s: float = PERIOD_S) -> collections.Counter:
    """Each overrun (tick index i of `bad`) inside the scheduler trace's span, laid on the
    outsider (a thread of no process in graph_pids, <idle> aside) that ran longest on one of
    `cpus` between one period after tick i and tick i + 1 -- the time the tick was late -- if that
    was at least HELD_OFF_S, else on 'nothing outside the graph'. Overruns outside the span
    are counted as 'outside the scheduler trace'."""
    outsiders = collections.defaultdict(list)
    for r in runs:
        tid, pid = thread_ids(r.thread)
        if r.cpu in cpus and tid != 0 and pid not in graph_pids:
            outsiders[r.cpu].append(r)
    for v in outsiders.values():
        v.sort(key=lambda r: r.start_s)
    starts = {cpu: [r.start_s for r in v] for cpu, v in outsiders.items()}
    span = (min(r.start_s for r in runs), max(r.end_s for r in runs)) if runs else (0.0, -1.0)
    causes = collections.Counter()
    for i in bad:
        lo, hi = ticks[i][0] + period_s, ticks[i + 1][0]
        if not (span[0] <= ticks[i][0] and hi <= span[1]):
            causes["outside the scheduler trace"] += 1
            continue
        share = collections.Counter()
        for cpu, mine in outsiders.items():
            k = max(0, bisect.bisect_left(starts[cpu], lo) - 1)
            while k < len(mine) and mine[k].start_s < hi:
                overlap = min(mine[k].end_s, hi) - max(mine[k].start_s, lo)
                if overlap > 0:
                    share[thread_kind(mine[k].thread)] += overlap
                k += 1
        top = share.most_common(1)
        causes[top[0][0] if top and top[0][1] >= HELD_OFF_S else "nothing outside the graph"] += 1
    return causes


def sched_report(directory: str, found: dict, pids: dict) -> list[str]:
    """Lines: each loop's overruns laid on the machine (machine_causes), when DIR has a
    scheduler trace and the graph's process ids."""
    sched_file, pids_file = Path(directory) / SCHED_FILE, Path(directory) / PIDS_FILE
    if not (sched_file.exists() and pids_file.exists()):
        return []
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from sched_trace import parse_timehist
    runs = parse_timehist(sched_file.read_text())
    graph_pids = {int(x) for x in pids_file.read_text().split()}
    cpus = {who: loop_cpu(runs, pid) for who, pid in pids.items()}
    lines = []
    for who, events in found.items():
        if cpus.get(who) is None:
            continue
        watched = {cpus[who]} | ({cpus["sim_node"]} if who == "gait_controller" and cpus.get("sim_node") else set())
        ticks = ticks_of(events)
        bad = overruns(ticks)
        causes = machine_causes(ticks, bad, runs, graph_pids, watched)
        inside = sum(v for k, v in causes.items() if k != "outside the scheduler trace")
        first = bisect.bisect_left([t for t, _ in ticks], min(r.start_s for r in runs))
        last = bisect.bisect_right([t for t, _ in ticks], max(r.end_s for r in runs))
        held = sum(v for k, v in causes.items()
                   if k not in ("outside the scheduler trace", "nothing outside the graph"))
        lines.append(f"{who} (CPU {', '.join(sorted(watched))}): {inside} overruns in the {last - first} "
                     f"ticks the scheduler trace covers ({100.0 * inside / max(last - first, 1):.3f} %), "
                     f"{held} with a thread outside the graph on the CPU "
                     f"({100.0 * (inside - held) / max(last - first, 1):.3f} % "
                     f"of the ticks without): {dict(causes.most_common())}")
    return lines


def report(directory: str, examples: int) -> int:
    found, pids = {}, {}
    for path in sorted(glob.glob(os.path.join(directory, "*.pkl"))):
        who, pid = Path(path).name.split(".")[:2]
        found[who], pids[who] = load(path), int(pid)
    if not found:
        print(f"loop_trace: no traces (*.pkl) in {directory}", file=sys.stderr)
        return 1
    for who, events in found.items():
        print(f"## {who}\n")
        print("| event | per s | ms per s | p50 / p99 / max [ms] |\n|---|---|---|---|")
        for r in cost_table(events):
            print(f"| {r['kind']} | {r['per_s']:.1f} | {r['ms_per_s']:.2f} | "
                  f"{r['p50_ms']:.3f} / {r['p99_ms']:.3f} / {r['max_ms']:.2f} |")
        summary, lines = overrun_report(events, examples)
        print(f"\n{summary['overruns']} overruns in {summary['ticks']} ticks "
              f"({summary['overrun_pct']:.3f} %): {summary['categories']}")
        for line in lines:
            print("   ", line)
        print()
    if "sim_node" in found and "gait_controller" in found:
        split = delivery_split(found["sim_node"], found["gait_controller"])
        if split:
            print("## joint_states, simulator to controller\n")
            print(f"publish to callback p50 {split['delivery_ms_p50']:.3f} ms, p99 "
                  f"{split['delivery_ms_p99']:.3f} ms, max {split['delivery_ms_max']:.2f} ms; "
                  f"the controller's overruns by the part that grew most: {split['overruns_by_cause']}")
    lines = sched_report(directory, found, pids)
    if lines:
        print("\n## The overruns against the scheduler trace\n")
        for line in lines:
            print(line)
    return 0


def descendants(root: int) -> set[int]:
    """root and every process below it now (from /proc's parent ids)."""
    parent = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    parent[int(entry)] = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                pass
    found, frontier = {root}, [root]
    while frontier:
        p = frontier.pop()
        for child, ppid in parent.items():
            if ppid == p and child not in found:
                found.add(child)
                frontier.append(child)
    return found


def run(args) -> int:
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("*.pkl"):
        old.unlink()
    env = dict(os.environ, NABI_LOOP_TRACE=str(out),
               PYTHONPATH=os.pathsep.join(filter(None, [str(HOOK_DIR), os.environ.get("PYTHONPATH", "")])))
    command = [str(WORKSPACE / "scripts" / "nabi"), "sim", "--headless", "--gait", args.gait,
               "--clock", "realtime", "--duration", str(args.seconds), "--seed", str(args.seed)]
    if args.record != "none":
        import shutil
        shutil.rmtree(out / "bag", ignore_errors=True)
        shutil.rmtree(out / "config", ignore_errors=True)
        command += ["--record", str(out / "bag")]
    if args.record == "bench":
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from graph_cpu import bench_config_dir
        command += ["--config-dir", str(bench_config_dir(WORKSPACE, out))]
    print("loop_trace:", " ".join(command), file=sys.stderr)
    start_s = time.monotonic()
    for name in (SCHED_FILE, PIDS_FILE, "perf.data"):
        (out / name).unlink(missing_ok=True)
    graph = subprocess.Popen(command, env=env, cwd=WORKSPACE)
    graph_pids, perf = set(), None
    while graph.poll() is None:  # the graph's processes, as they start (one look a second)
        graph_pids |= descendants(graph.pid)
        if args.sched and perf is None and time.monotonic() - start_s >= args.sched_after:
            perf = subprocess.Popen(["perf", "sched", "record", "-k", "CLOCK_MONOTONIC", "-a", "-o",
                                     str(out / "perf.data"), "--", "sleep", "3600"],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(1.0)
    code = graph.returncode
    if perf is not None:
        perf.send_signal(signal.SIGINT)  # perf writes its data and ends its sleep
        perf.wait(timeout=120)
        with open(out / SCHED_FILE, "w") as f:
            subprocess.run(["perf", "sched", "timehist", "-i", str(out / "perf.data")], stdout=f,
                           stderr=subprocess.DEVNULL, check=False)
        (out / "perf.data").unlink(missing_ok=True)
        (out / PIDS_FILE).write_text(" ".join(str(p) for p in sorted(graph_pids)) + "\n")
    if code != 0:
        print(f"loop_trace: the graph exited with {code}", file=sys.stderr)
    return report(str(out), args.examples) or code


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="trace a wall-clock `scripts/nabi sim` run, then report")
    r.add_argument("--out", required=True, help="directory for the traces")
    r.add_argument("--gait", default="pronk")
    r.add_argument("--seconds", type=float, default=30.0, help="simulated seconds (--duration)")
    r.add_argument("--seed", type=int, default=1)
    r.add_argument("--examples", type=int, default=10)
    r.add_argument("--record", choices=("none", "bench", "all"), default="none",
                   help="no recorder, the acceptance benchmark's topics, or every topic")
    r.add_argument("--sched", action="store_true",
                   help="record the scheduler beside it (perf sched, root) and lay the overruns on it")
    r.add_argument("--sched-after", type=float, default=8.0,
                   help="seconds after the start before the scheduler trace starts (start-up)")
    p = sub.add_parser("report", help="report the traces in a directory")
    p.add_argument("directory")
    p.add_argument("--examples", type=int, default=10)
    args = parser.parse_args(argv)
    return run(args) if args.command == "run" else report(args.directory, args.examples)


if __name__ == "__main__":
    sys.exit(main())
