#!/usr/bin/env python3
r"""Does `--record` keep every message? Issue 19 item 6's acceptance, through the real graph.

Runs `scripts/nabi sim --headless --gait pronk --clock CLOCK --duration SECONDS --seed SEED
--record DIR` (the full recorder: every topic of the graph), optionally beside N CPU-bound
processes at normal priority (--load), then reads the bag back (the mcap reader; only the header
stamps of the high-rate topics are read, straight from their CDR bytes) and counts, per topic,
what is missing against what was published:

- the simulator's streams, published on a fixed grid of simulated time from its first state
  (t = 0) to the last (t = duration): joint_states and sim/ground_truth every control period,
  sim/contacts every 4 ms, imu/data every IMU period, the clock, actuator_status and
  hw/<chain>/applied_command at their rates. Missing = the grid points between the first and
  last stamp without a message, plus a first sample later than t = 0 or a last one earlier than
  the duration (the run's start or end not in the bag);
- joint_commands against the gait controller's own count (`loop_ticks` of its final
  diagnostics: one command per tick), odom and contacts against the estimator's (its
  `loop_latency_count`: one of each per published estimate).

The other topics (diagnostics, gait/state, estimator/status, /rosout) are counted, not checked:
nothing here says how many were sent.

    scripts/nabi dev python src/nabi_bringup/benchmarks/bench_record.py [--seconds 120] \
        [--load 2] [--seed 1] [--clock realtime] [--json out.json] [--keep DIR]

Prints a table (markdown) and exits 1 if anything was lost.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from nabi_model.stamps import stamp_pair_s

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]

from nabi_testing.graph_processes import claim_domain, cpu_hogs, isolated_env, stop_nodes

# topic -> period of its stamps in simulated time [s], as the shipped sim.yaml publishes them
SIM_GRID_S = {"/joint_states": 0.001, "/sim/ground_truth": 0.001, "/sim/contacts": 0.004,
              "/imu/data": 0.0025, "/clock": 0.004, "/actuator_status": 0.01,
              "/hw/front/applied_command": 0.01, "/hw/back/applied_command": 0.01}
# topic -> (node whose final diagnostics count what it published, the key)
COUNTED = {"/joint_commands": ("gait controller", "loop_ticks"),
           "/odom": ("estimator", "loop_latency_count"),
           "/contacts": ("estimator", "loop_latency_count")}
_STAMP = struct.Struct("<iI")


def read_bag(bag: Path):
    """topic -> stamps [s] (header or clock stamp, from the CDR bytes), and the last values of
    each diagnostics status by name."""
    from mcap.reader import make_reader
    stamps: dict[str, list[float]] = {}
    diagnostics: dict[str, dict] = {}
    (mcap_path,) = bag.glob("*.mcap")
    with open(mcap_path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message, decoded in _messages(reader):
            if channel.topic == "/diagnostics":
                for status in decoded.status:
                    diagnostics[status.name] = {kv.key: kv.value for kv in status.values}
            stamp = _STAMP.unpack_from(message.data, 4)  # first field after the header
            stamps.setdefault(channel.topic, []).append(stamp_pair_s(stamp))
    return stamps, diagnostics


def _messages(reader):
    """(schema, channel, message, decoded-or-None): only diagnostics are deserialized."""
    from mcap_ros2.decoder import DecoderFactory
    decode = {}
    factory = DecoderFactory()
    for schema, channel, message in reader.iter_messages():
        decoded = None
        if channel.topic == "/diagnostics":
            if schema.id not in decode:
                decode[schema.id] = factory.decoder_for(channel.message_encoding, schema)
            decoded = decode[schema.id](message.data)
        yield schema, channel, message, decoded


def grid_losses(t: list[float], period_s: float, duration_s: float) -> dict:
    """Missing grid points of a fixed-rate stream stamped from 0 to duration_s."""
    import numpy as np
    s = np.sort(np.asarray(t))
    steps = np.round(np.diff(s) / period_s)
    inside = int(np.sum(np.maximum(steps - 1, 0)))
    before = int(round(s[0] / period_s))  # grid points before the first sample
    after = max(0, int(round((duration_s - s[-1]) / period_s)))
    expected = int(round(duration_s / period_s)) + 1
    return {"recorded": len(s), "expected": expected, "lost": inside + before + after,
            "first_s": float(s[0]), "last_s": float(s[-1]),
            "largest_gap_ms": float(np.max(np.diff(s)) * 1e3) if len(s) > 1 else 0.0}


def node_values(diagnostics: dict, suffix: str) -> dict:
    for name, values in diagnostics.items():
        if name.endswith(suffix):
            return values
    return {}


def run(seconds: float, load: int, seed: int, clock: str, bag: Path) -> tuple[int, float, str]:
    env = isolated_env(claim_domain(("bench_record", time.monotonic())))
    hogs = cpu_hogs(load)
    cmd = [str(ROOT / "scripts" / "nabi"), "sim", "--headless", "--gait", "pronk", "--clock", clock,
           "--duration", str(seconds), "--seed", str(seed), "--record", str(bag)]
    started = time.monotonic()
    try:
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=seconds * 4 + 300)
    finally:
        stop_nodes(hogs)
    return proc.returncode, time.monotonic() - started, proc.stdout + proc.stderr


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=120.0, help="simulated time of the run [s]")
    ap.add_argument("--load", type=int, default=0, help="CPU-bound processes beside the graph")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime")
    ap.add_argument("--json", type=Path, help="write every number here")
    ap.add_argument("--keep", type=Path, help="keep the bag at this path (must not exist)")
    args = ap.parse_args()
    workdir = Path(tempfile.mkdtemp(prefix="bench_record_"))
    bag = args.keep or workdir / "bag"
    try:
        code, wall_s, log = run(args.seconds, args.load, args.seed, args.clock, bag)
        if code != 0 or not bag.exists():
            print(log[-4000:], file=sys.stderr)
            print(f"bench_record: the graph exited {code}", file=sys.stderr)
            return 2
        stamps, diagnostics = read_bag(bag)
    finally:
        if args.keep is None:
            shutil.rmtree(workdir, ignore_errors=True)
    rows = {}
    for topic, period in SIM_GRID_S.items():
        rows[topic] = (grid_losses(stamps[topic], period, args.seconds) if topic in stamps
                       else {"recorded": 0, "expected": None, "lost": None})
    for topic, (node, key) in COUNTED.items():
        published = node_values(diagnostics, f": {node}").get(key)
        recorded = len(stamps.get(topic, []))
        rows[topic] = {"recorded": recorded, "expected": int(published) if published else None,
                       "lost": int(published) - recorded if published else None}
    others = {t: len(s) for t, s in stamps.items() if t not in rows}
    sim = node_values(diagnostics, ": simulation")
    ctrl = node_values(diagnostics, ": gait controller")
    est = node_values(diagnostics, ": estimator")
    load_avg = os.getloadavg()[0]
    print(f"## bench_record: {args.seconds:.0f} s of pronking, --clock {args.clock}, seed {args.seed}, "
          f"{args.load} CPU hogs; {platform.node()}, {os.cpu_count()} CPUs; {wall_s:.0f} s wall, "
          f"load {load_avg:.1f} after\n")
    print("| topic | published | in the bag | lost | first / last stamp [s] | largest gap [ms] |")
    print("|---|---|---|---|---|---|")
    for topic, r in rows.items():
        span = (f"{r['first_s']:.3f} / {r['last_s']:.3f}" if "first_s" in r else "")
        gap = f"{r['largest_gap_ms']:.1f}" if "largest_gap_ms" in r else ""
        print(f"| {topic} | {r['expected']} | {r['recorded']} | {r['lost']} | {span} | {gap} |")
    print(f"\nnot checked (counted): {', '.join(f'{t} {n}' for t, n in sorted(others.items()))}")
    print(f"simulator: steps {sim.get('steps')}, overruns {sim.get('loop_overrun_pct')} %, clock slips "
          f"{sim.get('clock_slips')}; controller: {ctrl.get('loop_ticks_per_wall_s')} ticks per wall s, "
          f"overruns {ctrl.get('loop_overrun_pct')} %; estimator: {est.get('loop_latency_count')} "
          f"estimates ({est.get('loop_ticks_per_wall_s')} per wall s)")
    lost = {t: r["lost"] for t, r in rows.items() if r["lost"] != 0}
    print("\nlost: none" if not lost else f"\nlost: {lost}")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "others": others, "sim": sim, "controller": ctrl,
                                         "estimator": est, "wall_s": wall_s, "load": args.load}, indent=1))
    return 0 if not lost else 1


if __name__ == "__main__":
    sys.exit(main())
