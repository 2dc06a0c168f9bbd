#!/usr/bin/env python3
"""Issue 5's and 12's acceptance runs through the real node graph: each run is `scripts/nabi
sim` (simulator, estimator, gait controller, recorder) with this script as the operator
(cmd_vel, sim/ground_tilt, sim/push), measured afterwards from the recorded sim/ground_truth,
and the loops' deadline figures from the recorded diagnostics (nabi_model.realtime.LoopStats).

    scripts/nabi dev python src/nabi_control/benchmarks/bench_graph_gaits.py
        [--scenarios stand,pronk,jump,tilt,walk,push,turn,circle,walk_turn,walk_arc] [--seeds 10]
        [--pronk-seconds 60]
        [--clock lockstep|realtime] [--scheduling rt|normal] [--cpu-idle poll|deep] [--load N] [--max-rtf 0]
        [--json out.json] [--keep DIR] [--operator-executor events|single]

  stand  --stand-seconds of balancing (seed 0): falls, largest tilt.
  walk   VCOS walking at +0.25 m/s until --walk-steps steps (touchdown or timeout events)
         have been taken: falls, steps, mean speed.

  pronk  --seeds runs of --pronk-seconds of in-place pronking: falls; jump height per hop (base
         apex minus the base height in the nominal pronking stance, the control benchmark's
         definition); the first two hops build up and are left out.
  jump   directional pronking with cmd_vel +0.4, 0, -0.4, 0 m/s (--segment-seconds each, after
         4 s in place): mean base velocity over the last half of each segment (the controller
         acts on the estimator's velocity, so this also measures the EKF in flight).
  turn   (issue 15) in-place pronking with cmd_vel.angular.z +0.5, 0, -0.5, 0 rad/s
         (--turn-seconds each), --seeds runs from --first-seed: the true mean yaw rate over
         the last 10 s of each segment.
  circle (issue 15) directional pronking at 0.3 m/s and 0.5 rad/s, seeds 0 and 1: the true
         path's fitted circle over --laps whole turns (radius, distance off it), laps closed.
  walk_turn (issue 15) walking in place: cmd_vel.angular.z +WALK_TURN_RATE_RAD_S for a quarter
         turn's time, zero until the walk stands, then the same to the right, --seeds runs
         from --first-seed: the true yaw turned by each (target +-90 deg), whether it stood.
  walk_arc (issue 15) walking at cmd_vel (WALK_ARC_SPEED_M_S, WALK_TURN_RATE_RAD_S) for
         --arc-seconds, seeds 0 and 1: steps, the true yaw turned against the command's, the
         path's fitted circle (radius, distance off it).
  tilt   a sudden +0.5 and -0.5 rad ground tilt while balancing: largest body pitch, and when it
         is last outside 0.05 rad.
  push   a lateral 14 N x 0.1 s push while balancing, with and without the roll controller
         (gait_controller roll_controller), seeds 0-2: tipped over or not.

--clock lockstep (default): the simulator waits for every answer, unpaced (--max-rtf 0: as
fast as the graph allows), so the physics does not depend on the machine's speed. --clock
realtime: the simulated robot never waits, as the robot does not; --scheduling picks the
start script's real-time treatment of the nodes (rt, the default, or normal) and --load N runs N
CPU-bound processes at normal priority beside the graph (what a browser or a compile does to a
laptop). Each run's table row carries the clock, the simulator's state-to-command latency
p50/p99, the controller's overruns, its longest gap and its ticks per second of wall time, and
what the machine did meanwhile: the CPU of the graph, of this script and of everything else,
and the hypervisor's steal of the vCPUs (nabi_model.realtime.StealWatch, read every 20 ms):
stalls of a vCPU of at least 50 ms, and how much of the controller's longest gap was stolen --
on the 2-vCPU dev machines the host takes a vCPU for 100 ms at a time, and no loop inside the
machine can answer meanwhile. Prints a Markdown report; --json writes every number.

Why one file of ~800 lines (issue 16's 600-line rule): it is the acceptance definition of the
gaits through the graph, read as one thing -- each scenario (a function of 20-30 lines: what
the operator sends, what is measured from the bag), the graph runner they share, and the tables
whose columns are those measurements. The runner's settings (clock, scheduling, domain) are
chosen once in main() for every run. nabi_bringup's graph_cpu.py reads RECORDED from this file.
"""
from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import re
import resource
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
import rclpy.executors
from rclpy.experimental import EventsExecutor
from geometry_msgs.msg import Twist, Vector3
from rosgraph_msgs.msg import Clock

from nabi_bringup.analysis import metrics
from nabi_bringup.analysis.bag import Bag, gait_series, odom_series
from nabi_bringup.analysis.report import ReportOptions, build_report
from nabi_bringup.start_sim import default_config_dir
from nabi_control.core.gait_controller import GaitController
from nabi_model import realtime, rotation
from nabi_model.stamps import stamp_pair_s
from nabi_msgs.msg import GaitState
from nabi_msgs.srv import ApplyPush, SetGroundTilt
from nabi_testing.graph_processes import claim_domain, cpu_hogs, stop_nodes

DOMAIN_ID = None  # claimed in main()
_PRCTL = ctypes.CDLL(None, use_errno=True).prctl


def DIE_WITH_PARENT():  # noqa: N802 - run in the child before exec: SIGTERM when we die
    _PRCTL(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
FOOT_RADIUS_M = 0.02
RECORDED = ["sim/ground_truth", "sim/contacts", "gait/state", "cmd_vel", "odom", "diagnostics"]
WALK_SPEED_M_S = 0.25
TURN_RATE_RAD_S = 0.5     # issue 15: turning in place and on the circle
CIRCLE_SPEED_M_S = 0.3    # issue 15: the circle of radius 0.6 m
# the pronking gaits' turning is off by default (it falls, issue 15); the walk's is on
TURNING_ON = {"max_yaw_rate_rad_s": 0.6, "turning_gaits": "walk,pronk,jump"}
WALK_TURN_RATE_RAD_S = 0.1   # issue 15: walking turns (what the steps follow, vcos "Turning")
WALK_ARC_SPEED_M_S = 0.1
SETTINGS = {"clock": "lockstep", "scheduling": "rt", "cpu_idle": "poll", "operator_executor": "events"}  # set in main()
PUSH_N, PUSH_S = 14.0, 0.1


class Operator:
    """This script's node in the graph: the sim time (from /clock, read as bytes), the gait
    state, cmd_vel, and the experiment services. Actions are scheduled in sim time."""

    def __init__(self, node):
        self.node = node
        self.t_s = 0.0
        self.gait, self.phase = "", ""
        self.first_seen: dict[str, float] = {}
        node.create_subscription(Clock, "/clock", self._on_clock, 10, raw=True)
        node.create_subscription(GaitState, "gait/state", self._on_gait, 50)
        self.cmd_pub = node.create_publisher(Twist, "cmd_vel", 10)
        self._cmd_vx = None
        self._cmd_sent_s = -math.inf
        self.events: list[dict] = []

    def _on_clock(self, data: bytes) -> None:
        if len(data) >= 12:
            self.t_s = stamp_pair_s(struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4))

    def _on_gait(self, msg: GaitState) -> None:
        self.gait, self.phase = msg.gait, msg.phase
        self.first_seen.setdefault(f"{msg.gait}/{msg.phase}", self.t_s)
        self.first_seen.setdefault(msg.gait, self.t_s)

    def command(self, vx_m_s: float, wz_rad_s: float = 0.0) -> None:
        """cmd_vel, sent again every 0.05 s of sim time (the controller zeroes a stale one)."""
        if (vx_m_s, wz_rad_s) != self._cmd_vx or self.t_s - self._cmd_sent_s >= 0.05:
            msg = Twist()
            msg.linear.x = float(vx_m_s)
            msg.angular.z = float(wz_rad_s)
            self.cmd_pub.publish(msg)
            self._cmd_vx, self._cmd_sent_s = (vx_m_s, wz_rad_s), self.t_s

    def call(self, srv_type, name: str, request, executor, what: str) -> None:
        client = self.node.create_client(srv_type, name)
        if not client.wait_for_service(timeout_sec=30):
            raise RuntimeError(f"{name}: no service")
        t_called = self.t_s
        future = client.call_async(request)
        executor.spin_until_future_complete(future, timeout_sec=30)
        result = future.result()
        if result is None or not result.success:
            raise RuntimeError(f"{name}: {what} refused: {getattr(result, 'message', 'no answer')}")
        self.events.append({"what": what, "t_called_s": t_called, "t_done_s": self.t_s})


def config_dir(workdir: Path, max_rtf: float, controller: dict) -> Path:
    """nabi_bringup's config/ with the simulator's pacing, the recorded topics and controller
    parameters replaced (what a user does with `nabi sim --config-dir`)."""
    out = workdir / "config"
    shutil.copytree(default_config_dir(), out)
    sim = out / "sim.yaml"
    text, n = re.subn(r"(?m)^(\s*max_real_time_factor:\s*)[0-9.]+", rf"\g<1>{float(max_rtf)}",
                      sim.read_text())
    if n != 1:
        raise RuntimeError(f"{sim}: no max_real_time_factor line to set")
    sim.write_text(text)
    rec = out / "recorder.yaml"
    text, n = re.subn(r"(?m)^(\s*topics:\s*)\[\]", r"\g<1>" + json.dumps(RECORDED), rec.read_text())
    if n != 1:
        raise RuntimeError(f"{rec}: no 'topics: []' line to set")
    rec.write_text(text)
    ctrl = out / "gait_controller.yaml"
    ctrl.write_text(ctrl.read_text().rstrip("\n") + "\n" + "".join(
        f"    {k}: {json.dumps(v)}\n" for k, v in controller.items()))
    return out


MACHINE: dict = {}  # the machine's state during the last run_graph (see machine_state)
STEAL: list = [None]  # the last run_graph's realtime.StealWatch
STALL_MIN_S = 0.05  # a step of a vCPU's steal counter at least this long is a stall of that CPU


def cpu_seconds() -> dict:
    """The machine's CPU time so far from /proc/stat's first line: busy (user, nice, system, irq,
    softirq), iowait and steal (time the hypervisor gave this VM's vCPUs to others), in seconds."""
    f = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    hz = os.sysconf("SC_CLK_TCK")
    user, nice, system, _idle, iowait, irq, softirq, steal = f
    return {"busy": (user + nice + system + irq + softirq) / hz, "iowait": iowait / hz, "steal": steal / hz}


def machine_state(before: dict, after: dict, graph_cpu_s: float, wall_s: float) -> dict:
    """What else the machine did while the graph ran, per second of wall time: CPU seconds outside
    the graph and this script (other processes, the CPU hogs, kernel threads such as kdamond),
    iowait and steal. A run's overruns that move from one day to the next with the same code are
    read against these."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    return {"graph_cpu_per_wall_s": graph_cpu_s / wall_s,
            "operator_cpu_per_wall_s": (own.ru_utime + own.ru_stime - before["self"]) / wall_s,
            "other_cpu_per_wall_s": (after["busy"] - before["busy"] - graph_cpu_s
                                     - (own.ru_utime + own.ru_stime - before["self"])) / wall_s,
            "iowait_per_wall_s": (after["iowait"] - before["iowait"]) / wall_s,
            "steal_per_wall_s": (after["steal"] - before["steal"]) / wall_s}


def run_graph(workdir: Path, seed: int, duration_s: float, gait: str | None, max_rtf: float,
              controller: dict, script) -> tuple[Path, Operator, float]:
    """One `nabi sim --headless --duration ... --record` run with `script(op, executor)` called
    while it runs; returns the bag, the operator and the wall time."""
    workdir.mkdir(parents=True)
    bag = workdir / "bag"
    cmd = [sys.executable, "-m", "nabi_bringup.start_sim", "--headless", "--duration", str(duration_s),
           "--seed", str(seed), "--record", str(bag), "--clock", SETTINGS["clock"],
           "--scheduling", SETTINGS["scheduling"], "--cpu-idle", SETTINGS["cpu_idle"],
           "--config-dir", str(config_dir(workdir, max_rtf, controller))]
    if gait:
        cmd += ["--gait", gait]
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    context = rclpy.Context()
    # the operator's own work may wait, but its middleware threads drain /clock at once (a
    # normal-priority reader starved by CPU hogs is one more subscriber the simulator re-sends to)
    with realtime.threads_started_at(realtime.RealtimeRequest("fifo", 10)):
        rclpy.init(context=context, domain_id=DOMAIN_ID)
        node = rclpy.create_node("bench_operator", context=context)
    # the events executor: the operator takes /clock (250 Hz) and gait/state (200 Hz); with the
    # single-threaded executor it used 0.16 of a core during a run, which the estimator and the
    # kernel's reserve for normal tasks then lacked (docs/BENCHMARKS.md, session 19)
    executor = (EventsExecutor(context=context) if SETTINGS["operator_executor"] == "events"
                else rclpy.executors.SingleThreadedExecutor(context=context))
    executor.add_node(node)
    op = Operator(node)
    log = open(workdir / "graph.log", "w")
    proc = steal = None
    MACHINE.clear()   # (a run that fails leaves no figures of the one before it)
    STEAL[0] = None
    try:
        own = resource.getrusage(resource.RUSAGE_SELF)
        children = resource.getrusage(resource.RUSAGE_CHILDREN)  # the graph's, once it is waited for
        cpu0 = dict(cpu_seconds(), self=own.ru_utime + own.ru_stime)
        steal = realtime.StealWatch().start()
        t0 = time.perf_counter()
        # the graph dies with this script, however it ends (a graph left behind at real-time
        # priority, its operator gone, once kept a core busy until killed)
        proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True, preexec_fn=DIE_WITH_PARENT)
        while proc.poll() is None:
            executor.spin_once(timeout_sec=0.01)
            script(op, executor)
        wall = time.perf_counter() - t0
        steal.stop()  # (idempotent: the finally below stops it on any other way out)
        done = resource.getrusage(resource.RUSAGE_CHILDREN)  # every node the start script waited for
        MACHINE.update(machine_state(cpu0, cpu_seconds(), done.ru_utime + done.ru_stime
                                     - children.ru_utime - children.ru_stime, wall))
        STEAL[0] = steal
        if proc.returncode != 0:
            raise RuntimeError(f"graph exited {proc.returncode}: see {workdir / 'graph.log'}")
    finally:
        if steal is not None:
            steal.stop()
        if proc is not None:
            stop_nodes([proc])  # SIGINT to the process group if still running (an error above)
        node.destroy_node()
        rclpy.shutdown(context=context)
        log.close()
    return bag, op, wall


def steal_figures(sim: dict, ctrl: dict) -> dict:
    """What the hypervisor took during the last run (realtime.StealWatch): each vCPU's steal,
    its stalls (steps of the steal counter of at least STALL_MIN_S: no loop inside the machine
    can be held that long by anything else at SCHED_FIFO), and how much of the simulator's and
    the controller's longest gap was stolen from a vCPU (the most of any CPU in that window)."""
    watch = STEAL[0]
    if watch is None:
        return {}
    stalls = watch.stalls(STALL_MIN_S)
    out = {"steal_s_per_cpu": [round(s, 3) for s in watch.total_s()],
           "stolen_stalls": len(stalls),
           "stolen_stall_longest_ms": round(max((s[3] for s in stalls), default=0.0) * 1e3, 1)}
    for name, d in (("sim", sim), ("ctrl", ctrl)):
        try:
            gap_s = float(d["loop_longest_gap_ms"]) * 1e-3
            end_s = float(d["loop_longest_gap_end_s"])
        except (KeyError, TypeError, ValueError):
            continue
        out[f"{name}_longest_gap_stolen_ms"] = round(max(watch.stolen_s(end_s - gap_s, end_s), default=0.0) * 1e3, 1)
    return out


def deadlines(report: dict) -> dict:
    """The run's deadline figures: the simulator's state-to-command latency and unanswered
    steps, the controller's overruns and ticks per wall second (from the recorded diagnostics)."""
    d = report.get("deadlines", {})
    sim = next((v for k, v in d.items() if k.startswith("sim")), {})
    ctrl = next((v for k, v in d.items() if k.startswith("gait_controller")), {})
    est = next((v for k, v in d.items() if k.startswith("estimator")), {})
    return {"clock": SETTINGS["clock"], "scheduling": SETTINGS["scheduling"], "cpu_idle": SETTINGS["cpu_idle"],
            "s2c_p50_ms": sim.get("loop_latency_ms_p50"), "s2c_p99_ms": sim.get("loop_latency_ms_p99"),
            "s2c_max_ms": sim.get("loop_latency_ms_max"), "sim_overrun_pct": sim.get("loop_overrun_pct"),
            "unanswered_steps": sim.get("unanswered_steps"), "sim_steps": sim.get("loop_ticks"),
            "ctrl_overrun_pct": ctrl.get("loop_overrun_pct"), "ctrl_longest_gap_ms": ctrl.get("loop_longest_gap_ms"),
            "ctrl_ticks_per_wall_s": ctrl.get("loop_ticks_per_wall_s"),
            "est_latency_p99_ms": est.get("loop_latency_ms_p99"),
            # the age of the IMU sample the controller's ticks acted on (against their state)
            "imu_age_p50_ms": ctrl.get("imu_age_ms_p50"), "imu_age_p99_ms": ctrl.get("imu_age_ms_p99"),
            "imu_age_max_ms": ctrl.get("imu_age_ms_max"),
            # the same work's compute time per tick: how fast the machine ran this run
            "ctrl_busy_p50_ms": ctrl.get("loop_busy_ms_p50"), "sim_busy_p50_ms": sim.get("loop_busy_ms_p50"),
            "est_busy_p50_ms": est.get("loop_busy_ms_p50"), **MACHINE, **steal_figures(sim, ctrl),
            # odom against the truth, every axis (analysis.metrics.estimate_errors)
            "estimate": report.get("estimate", {}).get("errors")}


def read_run(bag_dir: Path):
    bag = Bag.open(bag_dir)
    data = bag.read(["sim/ground_truth", "gait/state"])
    return bag, odom_series(data["sim/ground_truth"]), gait_series(data["gait/state"])


def nominal_pronk_base_z_m() -> float:
    """Base height in the nominal pronking stance: the stance's foot depth below the base plus
    the foot radius (as bench_control.py measures it)."""
    return float(-GaitController().stances.pronk[1] + FOOT_RADIUS_M)


def first_time_phase(gait_s, gait: str, phase: str) -> float:
    """When gait/state first said this gait in this phase (an error if never)."""
    k = next((i for i, (g, p) in enumerate(zip(gait_s.gait, gait_s.phase)) if g == gait and p == phase), None)
    if k is None:
        raise RuntimeError(f"the controller never reached {gait}/{phase}")
    return float(gait_s.t_s[k])


def first_time(gait_s, name: str) -> float:
    """When gait/state first said this gait; a run that never got there is an error."""
    if gait_s is None:
        raise RuntimeError(f"the bag has no gait/state, so the controller's gait is unknown "
                           f"(looking for {name!r})")
    k = next((i for i, g in enumerate(gait_s.gait) if g == name), None)
    if k is None:
        raise RuntimeError(f"the controller never entered {name!r} (gaits seen: "
                           f"{sorted(set(gait_s.gait))})")
    return float(gait_s.t_s[k])


# --- scenarios --------------------------------------------------------------------------------

def pronk_run(workdir, seed, seconds, max_rtf):
    bag_dir, op, wall = run_graph(workdir, seed, seconds + 6.0, "pronk", max_rtf, {}, lambda op, ex: None)
    bag, truth, gait_s = read_run(bag_dir)
    report = build_report(bag, ReportOptions())
    t_pronk = first_time(gait_s, "pronk")
    z0 = nominal_pronk_base_z_m()
    # the report's apexes: one per flight phase of the true contacts
    apexes = [a for a in report["jumps"]["apexes"] if a["t_s"] > t_pronk]
    heights = np.array([a["height_m"] - z0 for a in apexes[2:]])
    rpy = rotation.quats_xyzw_to_roll_pitch_yaw(truth.q_xyzw[truth.t_s > t_pronk])
    pronk_span = float(truth.t_s[-1] - t_pronk)
    passive_after = any(g == "passive" and t > t_pronk for g, t in zip(gait_s.gait, gait_s.t_s))
    return {"seed": seed, "pronk_s": pronk_span, "falls": report["falls"]["count"],
            "controller_damped": passive_after, "hops": int(len(heights)),
            "height_min_m": float(heights.min()) if len(heights) else math.nan,
            "height_mean_m": float(heights.mean()) if len(heights) else math.nan,
            "height_max_m": float(heights.max()) if len(heights) else math.nan,
            "max_abs_roll_rad": float(np.abs(rpy[:, 0]).max()),
            "max_abs_pitch_rad": float(np.abs(rpy[:, 1]).max()),
            "wall_s": wall, "sim_per_wall": float(truth.t_s[-1] / wall), **deadlines(report)}


def plan_script(plan, started: str, command):
    """A run's operator script for a plan of (name, value, seconds) segments timed from when
    gait/state first said `started`: command(op, value) each call. Returns the segments' edges
    (s from `started`) and the script."""
    edges = np.cumsum([0.0] + [d for _, _, d in plan])

    def script(op, executor):
        t0 = op.first_seen.get(started)
        if t0 is None:
            return
        k = int(np.searchsorted(edges, op.t_s - t0, side="right")) - 1
        command(op, plan[min(max(k, 0), len(plan) - 1)][1])
    return edges, script


def jump_run(workdir, seed, segment_s, max_rtf):
    plan = [("in place", 0.0, 4.0), ("forward", 0.4, segment_s), ("stop", 0.0, segment_s),
            ("backward", -0.4, segment_s), ("stop again", 0.0, segment_s)]
    edges, script = plan_script(plan, "jump", lambda op, vx: op.command(vx))

    bag_dir, op, wall = run_graph(workdir, seed, 8.0 + edges[-1], "jump", max_rtf, {}, script)
    bag, truth, gait_s = read_run(bag_dir)
    t_jump = first_time(gait_s, "jump")
    out = []
    for (name, vx, _), t_a, t_b in zip(plan, t_jump + edges[:-1], t_jump + edges[1:]):
        half = (truth.t_s >= 0.5 * (t_a + t_b)) & (truth.t_s <= t_b)
        if half.sum() < 10:
            out.append({"segment": name, "cmd_m_s": vx, "mean_v_m_s": math.nan})
            continue
        t, x = truth.t_s[half], truth.p_m[half, 0]
        v = float((x[-1] - x[0]) / (t[-1] - t[0]))
        out.append({"segment": name, "cmd_m_s": vx, "mean_v_m_s": v, "error_m_s": v - vx})
    report = build_report(bag, ReportOptions())
    return {"seed": seed, "segments": out, "falls": report["falls"]["count"], "wall_s": wall,
            **deadlines(report)}


def true_yaw_rad(truth) -> np.ndarray:
    """The base's true yaw, unwrapped (continuous over whole turns)."""
    return np.unwrap(rotation.quats_xyzw_to_roll_pitch_yaw(truth.q_xyzw)[:, 2])


def turn_run(workdir, seed, segment_s, max_rtf):
    """Issue 15: pronking in place with cmd_vel.angular.z +0.5, 0, -0.5, 0 rad/s (segment_s
    each, after 4 s in place): the true mean yaw rate over the last 10 s (at most the segment's
    last two thirds) of each segment."""
    plan = [("in place", 0.0, 4.0), ("left", TURN_RATE_RAD_S, segment_s), ("stop", 0.0, segment_s),
            ("right", -TURN_RATE_RAD_S, segment_s), ("stop again", 0.0, segment_s)]
    edges, script = plan_script(plan, "pronk/flight", lambda op, wz: op.command(0.0, wz))

    bag_dir, op, wall = run_graph(workdir, seed, 10.0 + edges[-1], "pronk", max_rtf, TURNING_ON, script)
    bag, truth, gait_s = read_run(bag_dir)
    t_pronk = first_time_phase(gait_s, "pronk", "flight")
    yaw = true_yaw_rad(truth)
    out = []
    for (name, wz, _), t_a, t_b in zip(plan, t_pronk + edges[:-1], t_pronk + edges[1:]):
        inside = (truth.t_s >= max(t_b - 10.0, t_a + (t_b - t_a) / 3.0)) & (truth.t_s <= t_b)
        if inside.sum() < 10:
            out.append({"segment": name, "cmd_rad_s": wz, "mean_yaw_rate_rad_s": math.nan})
            continue
        t, y = truth.t_s[inside], yaw[inside]
        rate = float((y[-1] - y[0]) / (t[-1] - t[0]))
        out.append({"segment": name, "cmd_rad_s": wz, "mean_yaw_rate_rad_s": rate, "error_rad_s": rate - wz,
                    "over_s": float(t[-1] - t[0])})
    report = build_report(bag, ReportOptions())
    return {"seed": seed, "segments": out, "falls": report["falls"]["count"], "wall_s": wall,
            **deadlines(report)}


def circle_run(workdir, seed, laps, max_rtf):
    """Issue 15: directional pronking at cmd_vel (CIRCLE_SPEED_M_S, TURN_RATE_RAD_S), a circle
    of radius v / omega: from 4 s after the spread stance is reached (the speed ramps) until the
    body has turned `laps` whole turns more; the true path's fitted radius, how far it strays
    from the circle, and whether it closed (turned 2 pi per lap)."""
    lap_s = 2.0 * math.pi / TURN_RATE_RAD_S
    settle_s = 6.0
    duration = 8.0 + settle_s + laps * lap_s * 1.4

    def script(op, executor):
        if op.first_seen.get("jump") is not None:
            op.command(CIRCLE_SPEED_M_S, TURN_RATE_RAD_S)

    bag_dir, op, wall = run_graph(workdir, seed, duration, "jump", max_rtf, TURNING_ON, script)
    bag, truth, gait_s = read_run(bag_dir)
    t_jump = first_time(gait_s, "jump")
    yaw = true_yaw_rad(truth)
    after = truth.t_s >= t_jump + settle_s
    turned = yaw[after] - yaw[after][0]
    closed = int(np.floor(abs(turned[-1]) / (2.0 * math.pi))) if after.any() else 0
    within = after.copy()
    within[after] = np.abs(turned) <= laps * 2.0 * math.pi
    cx, cy, r, stray = metrics.fit_circle(truth.p_m[within, :2]) if within.sum() > 10 else (math.nan,) * 4
    t = truth.t_s[within]
    report = build_report(bag, ReportOptions())
    return {"seed": seed, "laps_closed": closed, "radius_m": r, "radius_target_m": CIRCLE_SPEED_M_S / TURN_RATE_RAD_S,
            "stray_rms_m": stray, "centre_m": [cx, cy], "over_s": float(t[-1] - t[0]) if len(t) else 0.0,
            "mean_yaw_rate_rad_s": float(turned[within[after]][-1] / (t[-1] - t[0])) if len(t) > 1 else math.nan,
            "falls": report["falls"]["count"], "wall_s": wall, **deadlines(report)}


def standing_after(gait_s, t_a: float, t_b: float) -> bool:
    """Whether gait/state said walk/standing between t_a and t_b (sim s)."""
    return any(g == "walk" and p == "standing" and t_a <= t <= t_b
               for g, p, t in zip(gait_s.gait, gait_s.phase, gait_s.t_s))


def walk_turn_run(workdir, seed, hold_s, max_rtf):
    """Issue 15: walking in place, a quarter turn left on cmd_vel.angular.z at
    WALK_TURN_RATE_RAD_S, zero for hold_s (the walk finishes its steps and stands), the same to
    the right: the true yaw each turned from its command's start to its hold's end."""
    quarter_s = 0.5 * math.pi / WALK_TURN_RATE_RAD_S
    plan = [("settle", 0.0, 2.0), ("left", WALK_TURN_RATE_RAD_S, quarter_s), ("hold", 0.0, hold_s),
            ("right", -WALK_TURN_RATE_RAD_S, quarter_s), ("hold again", 0.0, hold_s)]
    edges, script = plan_script(plan, "walk", lambda op, wz: op.command(0.0, wz))
    bag_dir, op, wall = run_graph(workdir, seed, 10.0 + edges[-1], "walk", max_rtf, TURNING_ON, script)
    bag, truth, gait_s = read_run(bag_dir)
    t_walk = first_time(gait_s, "walk")
    yaw = true_yaw_rad(truth)
    out = []
    for k in (1, 3):
        t_a, t_b = t_walk + edges[k], t_walk + edges[k + 2]
        a, b = np.searchsorted(truth.t_s, (t_a, t_b))
        b = min(b, len(yaw) - 1)
        turned = math.degrees(yaw[b] - yaw[a]) if b > a else math.nan
        out.append({"segment": plan[k][0], "cmd_deg": math.degrees(plan[k][1] * quarter_s),
                    "turned_deg": turned, "stood": standing_after(gait_s, t_walk + edges[k + 1], t_b),
                    "drift_m": float(np.hypot(*(truth.p_m[b, :2] - truth.p_m[a, :2]))) if b > a else math.nan})
    report = build_report(bag, ReportOptions())
    return {"seed": seed, "segments": out, "falls": report["falls"]["count"], "wall_s": wall,
            **deadlines(report)}


def walk_arc_run(workdir, seed, arc_s, max_rtf):
    """Issue 15: walking at cmd_vel (WALK_ARC_SPEED_M_S, WALK_TURN_RATE_RAD_S) for arc_s from 2 s
    after the walk began, then zero: the steps taken meanwhile, the true yaw turned by the
    walk's end against the command's, and the path's fitted circle over the command."""
    plan = [("settle", (0.0, 0.0), 2.0), ("arc", (WALK_ARC_SPEED_M_S, WALK_TURN_RATE_RAD_S), arc_s),
            ("stop", (0.0, 0.0), 15.0)]
    edges, script = plan_script(plan, "walk", lambda op, cmd: op.command(*cmd))
    bag_dir, op, wall = run_graph(workdir, seed, 10.0 + edges[-1], "walk", max_rtf, TURNING_ON, script)
    bag, truth, gait_s = read_run(bag_dir)
    t_walk = first_time(gait_s, "walk")
    t_a, t_b, t_end = t_walk + edges[1], t_walk + edges[2], t_walk + edges[3]
    ends = {(round(float(t), 4), e) for g, e, t in zip(gait_s.gait, gait_s.last_event, gait_s.last_event_t_s)
            if g == "walk" and e in ("touchdown", "timeout") and t_a < t <= t_b}
    yaw = true_yaw_rad(truth)
    a, b, c = (min(int(i), len(yaw) - 1) for i in np.searchsorted(truth.t_s, (t_a, t_b, t_end)))
    cx, cy, r, stray = metrics.fit_circle(truth.p_m[a:b, :2]) if b - a > 10 else (math.nan,) * 4
    report = build_report(bag, ReportOptions())
    return {"seed": seed, "steps": len(ends), "cmd_deg": math.degrees(WALK_TURN_RATE_RAD_S * arc_s),
            "turned_deg": math.degrees(yaw[c] - yaw[a]), "radius_m": r,
            "radius_cmd_m": WALK_ARC_SPEED_M_S / WALK_TURN_RATE_RAD_S, "stray_rms_m": stray,
            "stood": standing_after(gait_s, t_b, t_end), "falls": report["falls"]["count"], "wall_s": wall,
            **deadlines(report)}


def balance_script(action):
    """Once the robot has balanced for 1 s of sim time: action(op, executor), once."""
    done = [False]

    def script(op, executor):
        t_bal = op.first_seen.get("stand/balance")
        if not done[0] and t_bal is not None and op.t_s > t_bal + 1.0:
            done[0] = True
            action(op, executor)
    return script


def action_time(op: Operator, workdir: Path) -> float:
    """Sim time of the run's one experiment action; a run that never balanced is an error."""
    if not op.events:
        raise RuntimeError(f"the robot never balanced for 1 s, nothing was done: see "
                           f"{workdir / 'graph.log'}")
    return op.events[0]["t_called_s"]


def tilt_run(workdir, seed, tilt_rad, max_rtf):
    def tilt(op, executor):
        op.call(SetGroundTilt, "sim/ground_tilt", SetGroundTilt.Request(pitch_rad=tilt_rad), executor,
                f"tilt {tilt_rad:+.2f} rad")

    bag_dir, op, wall = run_graph(workdir, seed, 8.0, None, max_rtf, {}, balance_script(tilt))
    bag, truth, _ = read_run(bag_dir)
    t_tilt = action_time(op, workdir)
    after = truth.t_s >= t_tilt
    pitch = rotation.quats_xyzw_to_roll_pitch_yaw(truth.q_xyzw[after])[:, 1]
    outside = np.flatnonzero(np.abs(pitch) > 0.05)
    report = build_report(bag, ReportOptions())
    return {"seed": seed, "tilt_rad": tilt_rad, "falls": report["falls"]["count"], **deadlines(report),
            "max_abs_pitch_rad": float(np.abs(pitch).max()),
            "settle_0_05_s": float(truth.t_s[after][outside[-1]] - t_tilt) if len(outside) else 0.0,
            "observed_s": float(truth.t_s[-1] - t_tilt), "final_pitch_rad": float(pitch[-1]),
            "wall_s": wall}


def push_run(workdir, seed, roll_controller, max_rtf):
    def push(op, executor):
        op.call(ApplyPush, "sim/push", ApplyPush.Request(force_world_n=Vector3(y=PUSH_N), duration_s=PUSH_S),
                executor, f"push {PUSH_N} N x {PUSH_S} s")

    bag_dir, op, wall = run_graph(workdir, seed, 7.0, None, max_rtf, {"roll_controller": roll_controller},
                                  balance_script(push))
    bag, truth, _ = read_run(bag_dir)
    t_push = action_time(op, workdir)
    after = truth.t_s >= t_push
    roll = rotation.quats_xyzw_to_roll_pitch_yaw(truth.q_xyzw[after])[:, 0]
    report = build_report(bag, ReportOptions())
    falls = report["falls"]["count"]
    return {"seed": seed, "roll_controller": roll_controller, "tipped": falls > 0, **deadlines(report),
            "max_abs_roll_rad": float(np.abs(roll).max()),
            "observed_s": float(truth.t_s[-1] - t_push), "wall_s": wall}


def stand_run(workdir, seed, seconds, max_rtf):
    bag_dir, op, wall = run_graph(workdir, seed, seconds + 4.0, None, max_rtf, {}, lambda op, ex: None)
    bag, truth, gait_s = read_run(bag_dir)
    report = build_report(bag, ReportOptions())
    t_bal = first_time(gait_s, "stand")
    rpy = rotation.quats_xyzw_to_roll_pitch_yaw(truth.q_xyzw[truth.t_s > t_bal + 2.0])
    return {"seed": seed, "stand_s": float(truth.t_s[-1] - t_bal), "falls": report["falls"]["count"],
            "max_abs_roll_rad": float(np.abs(rpy[:, 0]).max()), "max_abs_pitch_rad": float(np.abs(rpy[:, 1]).max()),
            "wall_s": wall, **deadlines(report)}


def walk_run(workdir, seed, steps, max_rtf):
    """Walk at WALK_SPEED_M_S; the run lasts long enough for `steps` steps at the slowest
    cadence seen (1.6 s per widen-narrow cycle of two steps, with margin)."""
    def script(op, executor):
        if op.first_seen.get("walk") is not None:
            op.command(WALK_SPEED_M_S)

    bag_dir, op, wall = run_graph(workdir, seed, 8.0 + 1.2 * steps, "walk", max_rtf, {}, script)
    bag, truth, gait_s = read_run(bag_dir)
    report = build_report(bag, ReportOptions())
    t_walk = first_time(gait_s, "walk")
    ends = {(round(float(t), 4), e) for g, e, t in zip(gait_s.gait, gait_s.last_event, gait_s.last_event_t_s)
            if g == "walk" and e in ("touchdown", "timeout") and t > t_walk}
    after = truth.t_s > t_walk + 2.0
    t, x = truth.t_s[after], truth.p_m[after, 0]
    return {"seed": seed, "steps": len(ends), "falls": report["falls"]["count"],
            "mean_v_m_s": float((x[-1] - x[0]) / (t[-1] - t[0])) if len(t) > 1 else math.nan,
            "wall_s": wall, **deadlines(report)}


# --- report -----------------------------------------------------------------------------------

def deadline_cells(r: dict) -> str:
    def f(key, digits=2):
        v = r.get(key)
        return "n/a" if v is None else f"{v:.{digits}f}"
    return (f"{r['clock']} | {f('s2c_p50_ms')} / {f('s2c_p99_ms')} / {f('s2c_max_ms', 1)} | "
            f"{f('ctrl_overrun_pct', 3)} | {f('ctrl_longest_gap_ms', 1)} ({f('ctrl_longest_gap_stolen_ms', 0)}) | "
            f"{f('ctrl_ticks_per_wall_s', 0)} | "
            f"{f('graph_cpu_per_wall_s')} / {f('operator_cpu_per_wall_s')} / {f('other_cpu_per_wall_s')} | "
            f"{f('steal_per_wall_s', 3)}, {r.get('stolen_stalls', 'n/a')} ({f('stolen_stall_longest_ms', 0)})")


def z_error_cell(r: dict) -> str:
    e = r.get("estimate")
    return "n/a" if not e else f"{e['z_error_max_abs_m']:.3f}"


def drift_cell(r: dict) -> str:
    e = r.get("estimate")
    return "n/a" if not e else f"{e['drift_xy_m']:.3f} / {e['path_xy_m']:.2f}"


DEADLINE_HEAD = ("clock | state-to-command p50 / p99 / max [ms] | controller overruns [%] | controller's longest gap "
                 "(of it stolen from a vCPU) [ms] | controller ticks per wall s | CPU s per wall s: graph / "
                 "operator / outside both | steal [s per wall s], vCPU stalls >= 50 ms (longest [ms])")
DEADLINE_SEP = "---|" * (DEADLINE_HEAD.count("|") + 1)


def markdown(results: dict) -> str:
    lines = []
    if "pronk" in results:
        runs = results["pronk"]
        lines += ["| seed | pronking [s] | falls | hops | height min / mean / max [m] | max roll / pitch [rad] | "
                  "odom z error max abs [m] | sim s per wall s | " + DEADLINE_HEAD + " |",
                  "|" + "---|" * 8 + DEADLINE_SEP]
        for r in runs:
            lines.append(f"| {r['seed']} | {r['pronk_s']:.1f} | {r['falls']} | {r['hops']} | "
                         f"{r['height_min_m']:.3f} / {r['height_mean_m']:.3f} / {r['height_max_m']:.3f} | "
                         f"{r['max_abs_roll_rad']:.3f} / {r['max_abs_pitch_rad']:.3f} | {z_error_cell(r)} | "
                         f"{r['sim_per_wall']:.2f} | {deadline_cells(r)} |")
        ok = sum(r["falls"] == 0 and not r["controller_damped"] and r["height_min_m"] >= 0.15 for r in runs)
        lines += ["", f"in-place pronking: {ok} of {len(runs)} runs without a fall, every hop >= 0.15 m", ""]
    if "stand" in results:
        lines += ["| seed | standing [s] | falls | max roll / pitch [rad] | " + DEADLINE_HEAD + " |",
                  "|" + "---|" * 4 + DEADLINE_SEP]
        for r in results["stand"]:
            lines.append(f"| {r['seed']} | {r['stand_s']:.1f} | {r['falls']} | {r['max_abs_roll_rad']:.3f} / "
                         f"{r['max_abs_pitch_rad']:.3f} | {deadline_cells(r)} |")
        lines.append("")
    if "walk" in results:
        lines += [f"| seed | steps at {WALK_SPEED_M_S} m/s | falls | mean speed [m/s] | " + DEADLINE_HEAD + " |",
                  "|" + "---|" * 4 + DEADLINE_SEP]
        for r in results["walk"]:
            lines.append(f"| {r['seed']} | {r['steps']} | {r['falls']} | {r['mean_v_m_s']:+.3f} | "
                         f"{deadline_cells(r)} |")
        lines.append("")
    if "jump" in results:
        lines += ["| seed | " + " | ".join(s["segment"] for s in results["jump"][0]["segments"])
                  + " | falls | odom z error max abs [m] | odom drift xy [m] over path [m] |",
                  "|---|" + "---|" * (len(results["jump"][0]["segments"]) + 3)]
        lines[-2] = lines[-2] + " " + DEADLINE_HEAD + " |"
        lines[-1] = lines[-1] + DEADLINE_SEP
        for r in results["jump"]:
            lines.append(f"| {r['seed']} | " + " | ".join(
                f"{s['cmd_m_s']:+.1f} -> {s['mean_v_m_s']:+.3f}" for s in r["segments"]) + f" | {r['falls']} | "
                f"{z_error_cell(r)} | {drift_cell(r)} | {deadline_cells(r)} |")
        lines.append("")
    if "turn" in results:
        lines += ["| seed | " + " | ".join(f"{g['segment']} ({g['cmd_rad_s']:+.1f} rad/s)"
                                           for g in results["turn"][0]["segments"])
                  + " | falls | " + DEADLINE_HEAD + " |",
                  "|---|" + "---|" * (len(results["turn"][0]["segments"]) + 1) + DEADLINE_SEP]
        for r in results["turn"]:
            lines.append(f"| {r['seed']} | " + " | ".join(f"{g['mean_yaw_rate_rad_s']:+.3f}" for g in r["segments"])
                         + f" | {r['falls']} | {deadline_cells(r)} |")
        lines += ["", "turning in place: mean true yaw rate [rad/s] over the last 10 s of each segment", ""]
    if "circle" in results:
        lines += [f"| seed | laps closed | radius [m] (target {results['circle'][0]['radius_target_m']:.2f}) | "
                  "off the circle rms [m] | mean yaw rate [rad/s] | falls | " + DEADLINE_HEAD + " |",
                  "|" + "---|" * 6 + DEADLINE_SEP]
        for r in results["circle"]:
            lines.append(f"| {r['seed']} | {r['laps_closed']} | {r['radius_m']:.3f} | {r['stray_rms_m']:.3f} | "
                         f"{r['mean_yaw_rate_rad_s']:+.3f} | {r['falls']} | {deadline_cells(r)} |")
        lines.append("")
    if "walk_turn" in results:
        lines += ["| seed | " + " | ".join(f"{g['segment']} ({g['cmd_deg']:+.0f} deg): turned [deg], stood, "
                                           "drift [m]" for g in results["walk_turn"][0]["segments"])
                  + " | falls | " + DEADLINE_HEAD + " |",
                  "|---|" + "---|" * (len(results["walk_turn"][0]["segments"]) + 1) + DEADLINE_SEP]
        for r in results["walk_turn"]:
            lines.append(f"| {r['seed']} | " + " | ".join(
                f"{g['turned_deg']:+.1f}, {'yes' if g['stood'] else 'no'}, {g['drift_m']:.2f}" for g in r["segments"])
                + f" | {r['falls']} | {deadline_cells(r)} |")
        lines.append("")
    if "walk_arc" in results:
        r0 = results["walk_arc"][0]
        lines += [f"| seed | steps | turned [deg] (commanded {r0['cmd_deg']:.0f}) | radius [m] (v / omega "
                  f"{r0['radius_cmd_m']:.2f}) | off the circle rms [m] | stood | falls | " + DEADLINE_HEAD + " |",
                  "|" + "---|" * 7 + DEADLINE_SEP]
        for r in results["walk_arc"]:
            lines.append(f"| {r['seed']} | {r['steps']} | {r['turned_deg']:+.1f} | {r['radius_m']:.3f} | "
                         f"{r['stray_rms_m']:.3f} | {'yes' if r['stood'] else 'no'} | {r['falls']} | "
                         f"{deadline_cells(r)} |")
        lines.append("")
    if "tilt" in results:
        lines += ["| seed | tilt [rad] | max pitch [rad] | last outside 0.05 rad [s] | falls | " + DEADLINE_HEAD + " |",
                  "|" + "---|" * 5 + DEADLINE_SEP]
        for r in results["tilt"]:
            lines.append(f"| {r['seed']} | {r['tilt_rad']:+.2f} | {r['max_abs_pitch_rad']:.3f} | "
                         f"{r['settle_0_05_s']:.2f} (of {r['observed_s']:.1f} observed) | {r['falls']} | "
                         f"{deadline_cells(r)} |")
        lines.append("")
    if "push" in results:
        lines += [f"| seed | roll controller | {PUSH_N} N x {PUSH_S} s push | max roll [rad] |", "|---|---|---|---|"]
        for r in results["push"]:
            lines.append(f"| {r['seed']} | {'on' if r['roll_controller'] else 'off'} | "
                         f"{'tipped over' if r['tipped'] else 'survived'} | {r['max_abs_roll_rad']:.3f} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", default="pronk,jump,tilt,push")
    parser.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep")
    parser.add_argument("--scheduling", choices=("rt", "normal"), default="rt",
                        help="the start script's real-time treatment of the nodes")
    parser.add_argument("--cpu-idle", choices=realtime.CPU_IDLE_CHOICES, default="poll",
                        help="the start script's --cpu-idle (with --scheduling rt)")
    parser.add_argument("--load", type=int, default=0, metavar="N",
                        help="N CPU-bound processes at normal priority beside the graph")
    parser.add_argument("--stand-seconds", type=float, default=120.0)
    parser.add_argument("--walk-steps", type=int, default=20)
    parser.add_argument("--seeds", type=int, default=10, help="pronk: seeds F..F+N-1")
    parser.add_argument("--first-seed", type=int, default=0, metavar="F", help="pronk: the first seed")
    parser.add_argument("--pronk-seconds", type=float, default=60.0)
    parser.add_argument("--segment-seconds", type=float, default=8.0, help="jump: each cmd_vel segment")
    parser.add_argument("--turn-seconds", type=float, default=15.0, help="turn: each cmd_vel segment")
    parser.add_argument("--laps", type=int, default=2, help="circle: whole turns measured")
    parser.add_argument("--hold-seconds", type=float, default=20.0,
                        help="walk_turn: the zero command after each quarter turn")
    parser.add_argument("--arc-seconds", type=float, default=15.0, help="walk_arc: the command")
    parser.add_argument("--max-rtf", type=float, default=0.0, help="sim lockstep pacing (0 = unpaced)")
    parser.add_argument("--json", default=None)
    parser.add_argument("--keep", default=None, metavar="DIR", help="keep the bags and logs here")
    parser.add_argument("--operator-executor", choices=("events", "single"), default="events",
                        help="this script's own executor (single: rclpy's SingleThreadedExecutor, "
                             "the one before session 19, for comparisons)")
    args = parser.parse_args(argv)
    global DOMAIN_ID
    DOMAIN_ID = claim_domain("bench_graph_gaits")  # never shared with a test or another run
    scenarios = args.scenarios.split(",")
    unknown = set(scenarios) - {"stand", "pronk", "jump", "tilt", "walk", "push", "turn", "circle",
                                "walk_turn", "walk_arc"}
    if unknown:
        parser.error(f"unknown scenarios {sorted(unknown)}")
    root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_graph_gaits_"))
    SETTINGS.update(clock=args.clock, scheduling=args.scheduling, cpu_idle=args.cpu_idle,
                    operator_executor=args.operator_executor)
    results: dict = {"started": time.strftime("%Y-%m-%d %H:%M"), "load_1min": os.getloadavg()[0],
                     "max_rtf": args.max_rtf, "clock": args.clock, "scheduling": args.scheduling,
                     "cpu_hogs": args.load, "operator_executor": args.operator_executor}
    t0 = time.perf_counter()
    runs = {"stand": [("stand_0", stand_run, 0, args.stand_seconds)],
            "walk": [("walk_0", walk_run, 0, args.walk_steps)],
            "pronk": [(f"pronk_{s}", pronk_run, s, args.pronk_seconds)
                      for s in range(args.first_seed, args.first_seed + args.seeds)],
            "jump": [(f"jump_{s}", jump_run, s, args.segment_seconds) for s in (0, 1)],
            "turn": [(f"turn_{s}", turn_run, s, args.turn_seconds)
                     for s in range(args.first_seed, args.first_seed + args.seeds)],
            "circle": [(f"circle_{s}", circle_run, s, args.laps) for s in (0, 1)],
            "walk_turn": [(f"walk_turn_{s}", walk_turn_run, s, args.hold_seconds)
                          for s in range(args.first_seed, args.first_seed + args.seeds)],
            "walk_arc": [(f"walk_arc_{s}", walk_arc_run, s, args.arc_seconds) for s in (0, 1)],
            "tilt": [(f"tilt_{s}_{i}", tilt_run, s, tilt) for s in (0, 1) for i, tilt in enumerate((0.5, -0.5))],
            "push": [(f"push_{s}_{on}", push_run, s, on) for s in (0, 1, 2) for on in (False, True)]}
    # SIGTERM (timeout's default) ends the runs through the finally below: the hogs are stopped
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    hogs = cpu_hogs(args.load)
    failed = True
    try:
        for scenario in scenarios:
            results[scenario] = []
            for name, run, seed, arg in runs[scenario]:
                results[scenario].append(run(root / name, seed, arg, args.max_rtf))
                print(json.dumps({"run": name, **results[scenario][-1]}), flush=True)
        failed = False
    finally:
        stop_nodes(hogs)
        if failed:  # the evidence stays: the graph's log and bag of the run that failed
            print(f"a run failed; its graph.log and bag are kept under {root}", file=sys.stderr)
        elif not args.keep:
            shutil.rmtree(root, ignore_errors=True)
    results["wall_s"] = time.perf_counter() - t0
    print(markdown(results))
    print(f"wall {results['wall_s']:.0f} s, load at start {results['load_1min']:.1f}, clock {args.clock}, "
          f"scheduling {args.scheduling}, CPU idle {args.cpu_idle}, {args.load} CPU hogs beside the graph")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
