#!/usr/bin/env python3
"""Issue 13's acceptance runs: `scripts/nabi hil` -- the robot's own graph (two bear_manager,
imu_manager, estimator, gait controller) on the simulated robot through byte-level buses, on
the wall clock -- with this script as the operator's second hand (cmd_vel), measured from the
world's own ground truth (`--truth`, logged in the world's process at 500 Hz, no middleware) and
the nodes' diagnostics (bus cycles per second per chain, IMU rate, state-to-command latency at
the managers, the loops' deadline figures), plus byte-level fault runs.

    scripts/nabi dev python src/nabi_bringup/benchmarks/bench_hil.py
        [--scenarios stand,pronk,jump,faults] [--seeds 3] [--seconds 60] [--config YAML]
        [--json out.json]

  stand   --seconds of balancing: falls, base height.
  pronk   --seeds runs of --seconds of in-place pronking: falls; jump height per hop (apex minus
          the nominal pronking stance height; the first two hops build up and are left out).
  jump    directional pronking, cmd_vel +0.4, 0, -0.4, 0 m/s, --segment-seconds each after 4 s
          in place: mean base velocity over the last half of each segment.
  faults  one run per byte-level fault, each started 6 s after the robot balances (stand): time
          from the fault to damping on every actuator of the chain (from the registers), whether
          anything was driven before re-arming, what the managers said; then the operator re-arms.

Prints a Markdown report; --json writes every number.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import SetBool

from nabi_bringup.analysis import metrics
from nabi_control.core.gait_controller import GaitController
from nabi_model import rotation
from nabi_msgs.msg import GaitState
from nabi_testing.graph_processes import claim_domain

FOOT_RADIUS_M = 0.02
BUS_RATE = {"hz": None}  # --bus-rate-hz, set in main()
KEYS = ("cycle_rate_hz", "timeouts", "retries", "latency_p50_us", "latency_p99_us",
        "state_to_command_ms_p50", "state_to_command_ms_p99", "loop_ticks_per_wall_s",
        "loop_overrun_pct", "loop_longest_gap_ms", "loop_latency_ms_p50", "loop_latency_ms_p99",
        "fault_events", "latched_fault", "packets", "clock_slips", "late_wakes",
        "longest_late_wake_ms", "resets", "catch_up_steps", "catch_up_samples", "largest_catch_up",
        "stale_estimates", "oldest_estimate_ms")


class Hand:
    """The bench's rclpy node: watches gait/state and diagnostics, publishes cmd_vel, re-arms."""

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("nabi_bench_hil", context=self.context)
        self.first_seen: dict[str, float] = {}
        self.gait = ""
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.node.create_subscription(GaitState, "gait/state", self._on_state, 10)
        self.node.create_subscription(DiagnosticArray, "diagnostics", self._on_diag, 50)
        self.cmd = self.node.create_publisher(Twist, "cmd_vel", 10)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_state(self, msg: GaitState) -> None:
        self.gait = msg.gait
        self.first_seen.setdefault(msg.gait, time.time())

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            self.diagnostics[s.name] = {kv.key: kv.value for kv in s.values}

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def command(self, vx: float) -> None:
        msg = Twist()
        msg.linear.x = float(vx)
        self.cmd.publish(msg)

    def enable(self, chain: str) -> str:
        client = self.node.create_client(SetBool, f"{chain}/enable")
        if not client.wait_for_service(timeout_sec=5.0):
            return "no service"
        future = client.call_async(SetBool.Request(data=True))
        end = time.monotonic() + 5.0
        while not future.done() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
        return future.result().message if future.done() else "no answer"

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def run_hil(workdir: Path, name: str, seconds: float, gait: str, seed: int, config: str | None,
            faults=(), script=None) -> dict:
    """One `scripts/nabi hil` run of `seconds` wall seconds; script(hand, t_since_start) is
    called every 50 ms. Returns the truth, the world's report and the nodes' diagnostics."""
    truth, report = workdir / f"{name}.npz", workdir / f"{name}.json"
    cmd = [sys.executable, "-m", "nabi_bringup.start_hil", "--duration", str(seconds),
           "--gait", gait, "--seed", str(seed), "--truth", str(truth), "--report", str(report)]
    cmd += ["--config", config] if config else []
    cmd += ["--bus-rate-hz", str(BUS_RATE["hz"])] if BUS_RATE["hz"] else []
    for f in faults:
        cmd += ["--fault", f]
    log = open(workdir / f"{name}.log", "w")
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    hand = Hand()
    t0 = time.time()
    try:
        while proc.poll() is None:
            hand.spin(0.05)
            if script is not None:
                script(hand, time.time() - t0)
        proc.wait()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(timeout=30)
        hand.close()
        log.close()
    out = {"returncode": proc.returncode, "diagnostics": hand.diagnostics,
           "first_seen": hand.first_seen, "start_wall_s": t0}
    if not truth.exists():
        raise RuntimeError(f"{name}: no truth written; see {workdir / (name + '.log')}")
    data = np.load(truth)
    # up to the stop: then the graph stops in stages and the robot, its controller gone, is
    # let down into damping (not a fall of the gait)
    wall = data["wall_time_s"]
    during = wall <= (wall[0] if len(wall) else 0.0) + seconds - 1.0  # --duration counts from
    # the world's start (the world's own time lags the wall clock by its slips)
    out["truth"] = {k: data[k][during] for k in data.files}
    out["world"] = json.loads(report.read_text())
    out["log"] = (workdir / f"{name}.log").read_text()
    return out


def truth_arrays(run: dict):
    t = run["truth"]
    wall = t["wall_time_s"]
    p = np.stack([t["x_m"], t["y_m"], t["z_m"]], axis=1)
    q_xyzw = np.stack([t["qx"], t["qy"], t["qz"], t["qw"]], axis=1)
    contacts = np.stack([t["front_contact"], t["back_contact"]], axis=1) > 0.5
    return wall, p, q_xyzw, contacts


def node_figures(run: dict) -> dict:
    out = {}
    for name, values in run["diagnostics"].items():
        short = name.split(":")[0]
        figures = {k: values[k] for k in KEYS if k in values and values[k] != ""}
        if figures:
            out[short] = figures
    return out


def falls_after(run: dict, t_wall: float) -> tuple[list, bool]:
    wall, p, q, _ = truth_arrays(run)
    keep = wall >= t_wall
    found, ends_fallen = metrics.falls(wall[keep], p[keep], q[keep])
    return [{"t_s": f.t_s - t_wall, "why": f.reason} for f in found], ends_fallen


def stand_scenario(workdir, seconds, config):
    run = run_hil(workdir, "stand", seconds + 25.0, "stand", 0, config)
    t_stand = run["first_seen"].get("stand")
    if t_stand is None:
        return {"error": "never stood", "nodes": node_figures(run)}
    t_balance = t_stand + 3.0
    wall, p, q, _ = truth_arrays(run)
    keep = wall >= t_balance
    falls, fallen = falls_after(run, t_balance)
    return {"balanced_s": float(wall[-1] - t_balance), "falls": falls, "ends_fallen": fallen,
            "z_min_m": float(p[keep, 2].min()), "z_mean_m": float(p[keep, 2].mean()),
            "max_tilt_rad": float(np.abs(rotation.quats_xyzw_to_roll_pitch_yaw(q[keep])[:, :2]).max()),
            "nodes": node_figures(run), "world": run["world"]["statistics"]}


def pronk_scenario(workdir, seed, seconds, config):
    run = run_hil(workdir, f"pronk{seed}", seconds + 25.0, "pronk", seed, config)
    t_pronk = run["first_seen"].get("pronk")
    if t_pronk is None:
        return {"seed": seed, "error": "never pronked", "nodes": node_figures(run),
                "world": run["world"]["statistics"]}
    wall, p, q, contacts = truth_arrays(run)
    keep = wall >= t_pronk
    flights = metrics.flight_intervals(wall[keep], contacts[keep])
    apexes = metrics.jump_apexes(wall[keep], p[keep], flights)
    z0 = float(-GaitController().stances.pronk[1] + FOOT_RADIUS_M)
    heights = np.array([a.height_m - z0 for a in apexes[2:]]) if len(apexes) > 2 else np.array([])
    falls, fallen = falls_after(run, t_pronk)
    return {"seed": seed, "pronk_s": float(wall[-1] - t_pronk), "falls": falls,
            "ends_fallen": fallen, "hops": int(len(heights)),
            "height_mean_m": float(heights.mean()) if len(heights) else math.nan,
            "height_min_m": float(heights.min()) if len(heights) else math.nan,
            "height_p05_m": float(np.percentile(heights, 5)) if len(heights) else math.nan,
            "hops_below_0_15_m": int(np.sum(heights < 0.15)),
            "nodes": node_figures(run), "world": run["world"]["statistics"]}


def jump_scenario(workdir, segment_s, config):
    plan = [("in place", 0.0, 4.0), ("forward", 0.4, segment_s), ("stop", 0.0, segment_s),
            ("backward", -0.4, segment_s), ("stop again", 0.0, segment_s)]
    edges = np.cumsum([0.0] + [d for _, _, d in plan])

    def script(hand, _t):
        t_jump = hand.first_seen.get("jump")
        if t_jump is None:
            return
        k = int(np.searchsorted(edges, time.time() - t_jump, side="right")) - 1
        hand.command(plan[min(max(k, 0), len(plan) - 1)][1])

    run = run_hil(workdir, "jump", edges[-1] + 25.0, "jump", 0, config, script=script)
    t_jump = run["first_seen"].get("jump")
    if t_jump is None:
        return {"error": "never jumped", "nodes": node_figures(run)}
    wall, p, _, _ = truth_arrays(run)
    segments = []
    for (name, vx, _), t_a, t_b in zip(plan, t_jump + edges[:-1], t_jump + edges[1:]):
        half = (wall >= 0.5 * (t_a + t_b)) & (wall <= t_b)
        if half.sum() < 10:
            segments.append({"segment": name, "cmd_m_s": vx, "mean_v_m_s": math.nan})
            continue
        t, x = wall[half], p[half, 0]
        v = float((x[-1] - x[0]) / (t[-1] - t[0]))
        segments.append({"segment": name, "cmd_m_s": vx, "mean_v_m_s": v, "error_m_s": v - vx})
    falls, fallen = falls_after(run, t_jump)
    return {"segments": segments, "falls": falls, "ends_fallen": fallen,
            "nodes": node_figures(run), "world": run["world"]["statistics"]}


FAULTS = ("silent:front/2", "stray:back", "corrupt:front", "unplug:back", "imu_unplug", "imu_crc")


def fault_scenario(workdir, fault, config, duration_s=1.0):
    """The fault starts at a fixed world time well after the robot balances (start-up takes
    10-15 s here); the operator (this script) re-arms both chains 3 s after it ended."""
    start_s = 30.0
    text = f"{fault}@{start_s}+{duration_s}"
    rearmed = {}

    def script(hand, t):
        # world time ~ wall time since the world started (a fraction of a second after us)
        if t > start_s + duration_s + 3.0 and not rearmed:
            for chain in ("front", "back"):
                rearmed[chain] = hand.enable(chain)

    name = fault.replace(":", "_").replace("/", "_")
    run = run_hil(workdir, f"fault_{name}", start_s + duration_s + 12.0, "stand", 0, config,
                  faults=[text], script=script)
    record = run["world"]["faults"][0] if run["world"]["faults"] else {}
    t = run["truth"]
    t_fault = float(np.interp(start_s, t["world_time_s"], t["wall_time_s"]))

    def stamp(line: str) -> float:  # rclpy's "[LEVEL] [seconds.nanoseconds] [node]: ..."
        try:
            return float(line.split("] [", 1)[1].split("]", 1)[0])
        except (IndexError, ValueError):
            return math.nan

    lines = [f"{stamp(line) - t_fault:+.3f} s {line.split(']: ', 1)[-1]}"
             for line in run["log"].splitlines()
             if ("FAULT" in line or "damping" in line or "fall" in line or "reset" in line
                 or "fault" in line or "disconnected" in line)
             and -0.5 <= stamp(line) - t_fault <= duration_s + 6.0]
    falls, fallen = falls_after(run, t_fault)
    return {"fault": text, "record": record, "rearm": rearmed, "falls": falls,
            "ends_fallen": fallen, "messages": lines[:12], "nodes": node_figures(run)}


def markdown(results: dict) -> str:
    lines = []
    if "stand" in results:
        r = results["stand"]
        lines += ["### HIL stand (wall clock)", "",
                  f"balanced {r.get('balanced_s', 0):.0f} s, falls {len(r.get('falls', []))}, "
                  f"base height min {r.get('z_min_m', math.nan):.3f} m, max tilt "
                  f"{r.get('max_tilt_rad', math.nan):.3f} rad", ""]
    if "pronk" in results:
        lines += ["### HIL pronking", "", "| seed | pronk s | falls | hops | height mean / p05 / min m "
                  "| hops below 0.15 m |", "|---|---|---|---|---|---|"]
        for r in results["pronk"]:
            lines.append(f"| {r['seed']} | {r.get('pronk_s', 0):.0f} | {len(r.get('falls', []))} | "
                         f"{r.get('hops', 0)} | {r.get('height_mean_m', math.nan):.3f} / "
                         f"{r.get('height_p05_m', math.nan):.3f} / "
                         f"{r.get('height_min_m', math.nan):.3f} | {r.get('hops_below_0_15_m', '')} |")
        lines.append("")
    if "jump" in results:
        r = results["jump"]
        lines += ["### HIL directional pronking", "", "| segment | cmd m/s | mean v m/s |", "|---|---|---|"]
        for s in r.get("segments", []):
            lines.append(f"| {s['segment']} | {s['cmd_m_s']:+.2f} | {s['mean_v_m_s']:+.3f} |")
        lines += ["", f"falls {len(r.get('falls', []))}", ""]
    if "faults" in results:
        lines += ["### HIL byte-level faults", "",
                  "| fault | reachable damped after s | all damped after s | driven before re-arm | "
                  "unreachable driven s | re-armed | falls |", "|---|---|---|---|---|---|---|"]
        for r in results["faults"]:
            rec = r["record"]
            lines.append(f"| {r['fault']} | {rec.get('reachable_damped_after_s')} | "
                         f"{rec.get('damped_after_s')} | {rec.get('driven_after_damping')} | "
                         f"{rec.get('unreachable_driven_s', 0):.3f} | {rec.get('rearmed_s')} | "
                         f"{len(r['falls'])} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", default="stand,pronk,jump,faults")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--segment-seconds", type=float, default=8.0)
    parser.add_argument("--faults", default=",".join(FAULTS))
    parser.add_argument("--config", default=None, help="hardware YAML (default: the shipped one)")
    parser.add_argument("--bus-rate-hz", default=None,
                        help="passed to scripts/nabi hil (default: its own, auto)")
    parser.add_argument("--json", default=None)
    parser.add_argument("--keep", default=None, help="keep logs, truth and reports in this directory")
    args = parser.parse_args(argv)
    BUS_RATE["hz"] = args.bus_rate_hz
    os.environ["ROS_DOMAIN_ID"] = str(claim_domain("bench_hil"))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    workdir = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_hil_"))
    workdir.mkdir(parents=True, exist_ok=True)
    results: dict = {"machine": os.uname().nodename, "cpus": os.cpu_count(), "config": args.config,
                     "bus_rate_hz": args.bus_rate_hz or "auto"}
    scenarios = args.scenarios.split(",")
    if "stand" in scenarios:
        results["stand"] = stand_scenario(workdir, args.seconds, args.config)
    if "pronk" in scenarios:
        results["pronk"] = [pronk_scenario(workdir, s, args.seconds, args.config)
                            for s in range(args.seeds)]
    if "jump" in scenarios:
        results["jump"] = jump_scenario(workdir, args.segment_seconds, args.config)
    if "faults" in scenarios:
        results["faults"] = [fault_scenario(workdir, f, args.config) for f in args.faults.split(",")]
    print(markdown(results))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
