r"""Benchmark of the gait controller core in closed loop on the simulation core (no ROS).

  * time per control tick (GaitController.tick: virtual robot update, state, command) in every
    gait and phase: median and p99, microseconds, on this machine;
  * in-place pronking, 60 s x 10 seeds: jump height (base apex minus the base height in the
    nominal pronking stance), foot clearance (how high the lower foot gets off the floor), falls;
  * directional pronking at cmd_vel +0.4 / 0 / -0.4 / 0 m/s: mean velocity over the steady
    state of each segment (last half), tracking error;
  * balance: sudden +/-0.5 rad ground tilt (pitch settling to 0.05 rad), and the largest lateral
    push (0.1 s, and sustained for 1 s) survived with and without the roll controller.
  * --latency (alone): in-place pronking with every command reaching the actuators a fixed time
    after the state it answers (the robot's bus, middleware and controller) and the controller
    seeing a state every 1 or 2 ms (a 1 kHz or 500 Hz bus), with the lateral spring in the host
    and on the hip yaw actuators (robot.lateral_spring_at_actuator): falls, hops, roll.

Run from the repository root:

    PYTHONPATH=src/nabi_msgs:src/nabi_sim:src/nabi_control \
        .venv/bin/python src/nabi_control/benchmarks/bench_control.py [--quick] [--json out.json]

Prints a Markdown report; --json writes every number. --quick: 2 seeds x 20 s of pronking,
shorter directional segments, coarser push search (about a minute here). --latency
[--latency-seeds 3 --latency-seconds 20]: only the latency table, runs spread over the CPUs;
--latency-cases 2:2,2:4,1:6 (controller period:latency in ms), --latency-override JSON (a
config mapping for every run, e.g. the stance roll damping off) and --latency-actuator-only
(the shipped column alone) for comparisons with more seeds.
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parents[1] / "test"))

from closed_loop import ClosedLoop, jump_heights  # noqa: E402

from nabi_control.core.config import GaitControllerConfig  # noqa: E402
from nabi_model.errors import ConfigError  # noqa: E402

FOOT_RADIUS_M = 0.02


class TickTimes:
    def __init__(self):
        self.by_state = defaultdict(list)

    def add(self, trace, start=0):
        for g, p, dt in zip(trace.gait[start:], trace.phase[start:], trace.tick_s[start:]):
            self.by_state[f"{g}/{p}"].append(dt)

    def table(self):
        rows = {}
        for key, values in sorted(self.by_state.items()):
            us = np.asarray(values) * 1e6
            rows[key] = {"n": int(len(us)), "median_us": float(np.median(us)),
                         "p99_us": float(np.percentile(us, 99))}
        return rows




def pronk_run(seed, duration_s, times):
    cl = ClosedLoop("stand", seed=seed)
    cl.stand_up()
    cl.ctrl.request_gait("pronk")
    n0 = len(cl.trace.t)
    clearance = []
    in_flight = [False]

    def watch(c):
        # foot clearance: the highest the lower foot's capsule bottom gets above the floor in
        # each flight (true positions; the controller never sees them)
        if c.ctrl.state().phase == "flight":
            d = c.sim.data
            h = min(d.site_xpos[c.sim.model.site(f"{leg}_foot").id][2] for leg in ("front", "back"))
            if not in_flight[0]:
                clearance.append(h - FOOT_RADIUS_M)
                in_flight[0] = True
            clearance[-1] = max(clearance[-1], h - FOOT_RADIUS_M)
        else:
            in_flight[0] = False
        return c.ctrl.gait == "passive"

    t0 = time.perf_counter()
    cl.run(duration_s, until=watch)
    wall = time.perf_counter() - t0
    times.add(cl.trace)
    nominal_z = -cl.ctrl.stances.pronk[1] + FOOT_RADIUS_M
    # the first two hops build up; a flight the run ends in is left out (apex maybe not reached)
    heights = jump_heights(cl.trace, n0, nominal_z)
    fell = cl.ctrl.gait == "passive"
    return {"seed": seed, "fell": fell, "fault": cl.ctrl.state().fault_reason,
            "time_s": float(cl.trace.t[-1] - cl.trace.t[n0]), "hops": int(len(heights)),
            "height_min_m": float(heights.min()) if len(heights) else float("nan"),
            "height_mean_m": float(heights.mean()) if len(heights) else float("nan"),
            "height_max_m": float(heights.max()) if len(heights) else float("nan"),
            "clearance_mean_m": float(np.mean(clearance[2:])) if len(clearance) > 2 else float("nan"),
            "max_abs_pitch_rad": float(np.max(np.abs(cl.trace.pitch[n0:]))),
            "max_abs_roll_rad": float(np.max(np.abs(cl.trace.roll[n0:]))),
            "drift_m": float(np.hypot(cl.trace.x[-1], cl.sim.data.qpos[1])),
            "wall_s": wall}


def jump_run(seed, segment_s, times):
    cl = ClosedLoop("stand", seed=seed)
    cl.stand_up()
    cl.ctrl.request_gait("jump")
    out = []
    for name, vx, dur in (("spread", 0.0, 4.0), ("forward", 0.4, segment_s), ("stop", 0.0, segment_s),
                          ("backward", -0.4, segment_s), ("stop2", 0.0, segment_s)):
        cl.cmd_vel = (vx, 0.0)
        n0 = len(cl.trace.t)
        cl.run(dur, until=lambda c: c.ctrl.gait == "passive")
        t = np.asarray(cl.trace.t[n0:])
        x = np.asarray(cl.trace.x[n0:])
        k = len(t) // 2
        v = float((x[-1] - x[k]) / (t[-1] - t[k])) if len(t) > 10 else float("nan")
        out.append({"segment": name, "cmd_m_s": vx, "mean_v_m_s": v, "error_m_s": v - vx,
                    "max_abs_pitch_rad": float(np.max(np.abs(cl.trace.pitch[n0:]))),
                    "fell": cl.ctrl.gait == "passive"})
        if cl.ctrl.gait == "passive":
            break
    times.add(cl.trace)
    return {"seed": seed, "segments": out, "fault": cl.ctrl.state().fault_reason}


def tilt_run(tilt_rad, seed, times):
    cl = ClosedLoop("stand", seed=seed)
    cl.stand_up()
    cl.run(0.3)
    n0, t0 = len(cl.trace.t), cl.trace.t[-1]
    cl.sim.set_ground_tilt(0.0, tilt_rad)
    cl.run(3.0, until=lambda c: c.ctrl.gait == "passive")
    times.add(cl.trace)
    t = np.asarray(cl.trace.t[n0:]) - t0
    p = np.asarray(cl.trace.pitch[n0:])
    bad = np.flatnonzero(np.abs(p) > 0.05)
    return {"tilt_rad": tilt_rad, "seed": seed, "fell": cl.ctrl.gait == "passive",
            "max_abs_pitch_rad": float(np.max(np.abs(p))),
            "settle_0_05_s": float(t[bad[-1]]) if len(bad) else 0.0,
            "final_pitch_rad": float(p[-1])}


def push_survives(force_n, roll_controller, seed=2, duration_s=0.1):
    base = GaitControllerConfig()
    cfg = dataclasses.replace(base, balance=dataclasses.replace(
        base.balance, roll_controller=roll_controller))
    cl = ClosedLoop("stand", seed=seed, config=cfg)
    cl.stand_up()
    cl.run(0.3)
    cl.sim.push(np.array([0.0, force_n, 0.0]), duration_s)
    n0 = len(cl.trace.t)
    cl.run(duration_s + 3.0, until=lambda c: c.ctrl.gait == "passive")
    return cl.ctrl.gait != "passive", float(np.max(np.abs(cl.trace.roll[n0:])))


def push_limit(roll_controller, lo=8.0, hi=30.0, tol=0.5, duration_s=0.1):
    """Largest force (N, for duration_s, sideways at the base) survived, by bisection."""
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        ok, _ = push_survives(mid, roll_controller, duration_s=duration_s)
        lo, hi = (mid, hi) if ok else (lo, mid)
    return lo


LATENCY_CASES = ((1, 0), (1, 2), (1, 4), (1, 6), (1, 8), (1, 12), (2, 0), (2, 2), (2, 4), (2, 6))
"""(controller period in ms, command latency in ms) of the latency table."""


def latency_run(case):
    """One in-place pronking run with latency; case = (lateral_at_actuator, every_ms, latency_ms,
    seed, seconds[, override]); override: a GaitControllerConfig.from_dict mapping on top."""
    at_actuator, every, latency, seed, seconds = case[:5]
    values = copy.deepcopy(case[5]) if len(case) > 5 and case[5] else {}
    values.setdefault("robot", {})["lateral_spring_at_actuator"] = at_actuator
    cfg = GaitControllerConfig.from_dict(values)
    cl = ClosedLoop("stand", seed=seed, config=cfg, latency_periods=latency, control_every=every)
    cl.stand_up()
    cl.ctrl.request_gait("pronk")
    n0 = len(cl.trace.t)
    cl.run(seconds, until=lambda c: c.ctrl.gait == "passive")
    fell = cl.ctrl.gait != "pronk"
    h = jump_heights(cl.trace, n0, -cl.ctrl.stances.pronk[1] + FOOT_RADIUS_M)
    return {"lateral_at_actuator": at_actuator, "period_ms": every, "latency_ms": latency,
            "seed": seed, "fell": fell, "t_fall_s": (cl.trace.t[-1] - cl.trace.t[n0]) if fell else None,
            "hops": int(len(h)), "height_median_m": float(np.median(h)) if len(h) else 0.0,
            "max_abs_roll_rad": float(np.max(np.abs(cl.trace.roll[n0:])))}


def latency_table(seeds, seconds, cases_ms=LATENCY_CASES, override=None, columns=(False, True)):
    """The latency table; cases_ms: (period, latency) pairs in ms; override: a config mapping
    applied to every run; columns: the lateral_spring_at_actuator values compared."""
    import multiprocessing
    cases = [(a, e, lat, s, seconds, override) for e, lat in cases_ms for a in columns
             for s in range(seeds)]
    with multiprocessing.get_context("fork").Pool() as pool:
        rows = pool.map(latency_run, cases)
    print(f"## In-place pronking with command latency ({seconds:.0f} s x {seeds} seeds, lockstep,"
          f" truth estimate{', override ' + json.dumps(override) if override else ''})\n")
    names = {False: "lateral spring in the host", True: "on the hip yaw actuators"}
    print("| controller period | latency | " + " | ".join(f"{names[a]}: falls, median hop, max roll"
                                                     for a in columns)
          + " |\n|---|---|" + "---|" * len(columns))
    for e, lat in cases_ms:
        cells = []
        for a in columns:
            rs = [r for r in rows if r["lateral_at_actuator"] == a and r["period_ms"] == e
                  and r["latency_ms"] == lat]
            falls = [r for r in rs if r["fell"]]
            after = ", ".join(f"{r['t_fall_s']:.0f}" for r in falls)
            when = f" (after {after} s)" if falls else ""
            cells.append(f"{len(falls)} of {len(rs)}{when}, "
                         f"{np.median([r['height_median_m'] for r in rs]):.3f} m, "
                         f"{max(r['max_abs_roll_rad'] for r in rs):.2f} rad")
        print(f"| {e} ms | {lat} ms | " + " | ".join(cells) + " |")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--latency", action="store_true")
    ap.add_argument("--latency-seeds", type=int, default=3)
    ap.add_argument("--latency-seconds", type=float, default=20.0)
    ap.add_argument("--latency-cases", default=None, metavar="P:L,...",
                    help="controller period:latency pairs in ms (default: the table's ten)")
    ap.add_argument("--latency-override", default=None, metavar="JSON",
                    help="a config mapping applied to every latency run, e.g. "
                         "'{\"pronk\": {\"kd_roll_n_s_per_rad\": 0.0}}'")
    ap.add_argument("--latency-actuator-only", action="store_true",
                    help="only the shipped column (lateral spring on the actuators)")
    args = ap.parse_args(argv)
    if args.latency:
        cases = LATENCY_CASES if not args.latency_cases else tuple(
            tuple(int(v) for v in pair.split(":")) for pair in args.latency_cases.split(","))
        try:
            override = json.loads(args.latency_override) if args.latency_override else None
            if override is not None:
                GaitControllerConfig.from_dict(override)  # a typo fails here, before any run
        except (ValueError, ConfigError) as err:
            ap.error(f"--latency-override: {err}")
        rows = latency_table(args.latency_seeds, args.latency_seconds, cases, override,
                             (True,) if args.latency_actuator_only else (False, True))
        if args.json:
            args.json.write_text(json.dumps(rows, indent=1))
        return
    seeds = [0, 1] if args.quick else list(range(10))
    pronk_s = 20.0 if args.quick else 60.0
    segment_s = 6.0 if args.quick else 10.0
    times = TickTimes()
    t_start = time.perf_counter()

    # passive and sit/stand-up phases for the tick table
    cl = ClosedLoop("stand", seed=0)
    cl.run(1.0)
    cl.ctrl.request_gait("stand")
    cl.run(6.0, until=lambda c: c.ctrl.state().phase == "balance")
    cl.run(1.0)
    cl.ctrl.request_gait("sit")
    cl.run(4.0, until=lambda c: c.ctrl.state().phase == "seated")
    cl.run(0.5)
    times.add(cl.trace)

    pronk = [pronk_run(s, pronk_s, times) for s in seeds]
    jumps = [jump_run(s, segment_s, times) for s in (seeds[:2] if not args.quick else seeds[:1])]
    tilts = [tilt_run(a, s, times) for a in (0.5, -0.5) for s in seeds[:2]]
    tol = 1.0 if args.quick else 0.25
    pushes = {"with_roll_controller_n": push_limit(True, tol=tol),
              "without_roll_controller_n": push_limit(False, tol=tol), "duration_s": 0.1,
              "sustained_duration_s": 1.0,
              "sustained_with_roll_controller_n": push_limit(True, 0.0, 10.0, tol / 2, 1.0),
              "sustained_without_roll_controller_n": push_limit(False, 0.0, 10.0, tol / 2, 1.0)}
    result = {"ticks": times.table(), "pronk": pronk, "jump": jumps, "tilt": tilts,
              "push": pushes, "quick": args.quick, "wall_s": time.perf_counter() - t_start}

    print("## Gait controller core: closed loop on the simulation core\n")
    print(f"quick={args.quick}, wall {result['wall_s']:.0f} s\n")
    print("### Time per control tick (GaitController.tick)\n")
    print("| gait/phase | ticks | median [us] | p99 [us] |\n|---|---:|---:|---:|")
    for key, row in result["ticks"].items():
        print(f"| {key} | {row['n']} | {row['median_us']:.0f} | {row['p99_us']:.0f} |")
    print(f"\n### In-place pronking, {pronk_s:.0f} s x {len(seeds)} seeds\n")
    print("| seed | fell | hops | height min / mean / max [m] | clearance [m] | max pitch, roll [rad] |"
          "\n|---:|---|---:|---|---:|---|")
    for r in pronk:
        print(f"| {r['seed']} | {'FELL ' + r['fault'] if r['fell'] else 'no'} | {r['hops']} | "
              f"{r['height_min_m']:.3f} / {r['height_mean_m']:.3f} / {r['height_max_m']:.3f} | "
              f"{r['clearance_mean_m']:.3f} | {r['max_abs_pitch_rad']:.2f}, "
              f"{r['max_abs_roll_rad']:.2f} |")
    falls = sum(r["fell"] for r in pronk)
    print(f"\nfalls: {falls} of {len(pronk)}; runs with every hop >= 0.15 m and no fall: "
          f"{sum((not r['fell']) and r['height_min_m'] >= 0.15 for r in pronk)} of {len(pronk)}")
    print("\n### Directional pronking (mean velocity over the last half of each segment)\n")
    print("| seed | segment | cmd [m/s] | mean v [m/s] | error [m/s] | max pitch [rad] |"
          "\n|---:|---|---:|---:|---:|---:|")
    for j in jumps:
        for s in j["segments"]:
            print(f"| {j['seed']} | {s['segment']} | {s['cmd_m_s']:+.2f} | {s['mean_v_m_s']:+.3f} | "
                  f"{s['error_m_s']:+.3f} | {s['max_abs_pitch_rad']:.2f} |")
    print("\n### Balance\n")
    print("| ground tilt [rad] | seed | fell | max pitch [rad] | settle to 0.05 rad [s] |"
          "\n|---:|---:|---|---:|---:|")
    for t in tilts:
        print(f"| {t['tilt_rad']:+.2f} | {t['seed']} | {t['fell']} | {t['max_abs_pitch_rad']:.3f} | "
              f"{t['settle_0_05_s']:.2f} |")
    print(f"\nlargest sideways push survived (0.1 s at the base): "
          f"{pushes['with_roll_controller_n']:.2f} N with the roll controller, "
          f"{pushes['without_roll_controller_n']:.2f} N without; sustained for 1 s: "
          f"{pushes['sustained_with_roll_controller_n']:.2f} N with, "
          f"{pushes['sustained_without_roll_controller_n']:.2f} N without")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
