#!/usr/bin/env python3
"""Fault injection through the real sim graph (issue 19's benchmark): kills, resets, bad stamps,
bad configurations -- what the graph did about each, measured.

Each run is `python -m nabi_bringup.start_sim --headless --gait pronk --clock realtime` (what
`scripts/nabi sim` runs) in a DDS domain and namespace of its own, with a watcher node in this
process (actuator_status, diagnostics, sim/ground_truth, gait/state, /clock). The fault is
injected 6 s of simulated time in, once the robot pronks. Measured:

- kill:<node> (SIGKILL of the estimator or the gait controller): time from the kill to the
  simulated actuators all in damping (actuator_status stamps, 100 Hz, against the newest
  simulated instant heard of at the kill) and to the ERROR on diagnostics naming the node (its
  stamp: the supervisor's newest /clock), both in simulated time, which runs with the wall
  clock here; the script's exit status; nodes left running after it;
- reset (sim/reset during pronking): the service's answer time; whether the simulator kept
  stepping (/clock after the reset); the robot standing again (base height >= 0.7 m) afterwards
  and the controller's gait and fault 10 s later;
- future_stamp (one joint command stamped 1e6 s in the future, as a node stamping with the
  wall clock would): whether the robot went on pronking (no fall in the next 10 s) and the
  simulator kept its clock;
- config:<what> (a misspelt key, a missing node file, a --config-dir that is no directory): exit
  status, wall time to it, and whether any node was started.

    scripts/nabi dev python src/nabi_bringup/benchmarks/bench_faults.py [--only kill:estimator,reset,...]

Prints a markdown table; --json writes every number.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from nabi_model.stamps import stamp_pair_s, stamp_s

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]

from nabi_testing.bringup_graph import Output, alive, started_pids, stop_process

INJECT_AT_S = 6.0  # simulated time
AFTER_S = 10.0  # wall time watched after the fault
SCENARIOS = ("kill:estimator", "kill:gait_controller", "reset", "future_stamp",
             "config:misspelt_key", "config:missing_file", "config:no_directory")
CONFIG_DIR = ROOT / "src" / "nabi_bringup" / "config"


class Watcher:
    """The graph as an operator sees it."""

    def __init__(self, domain: int, ns: str):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        from nabi_msgs.msg import ActuatorStatus, GaitState, JointCommand
        from nav_msgs.msg import Odometry
        from rclpy.experimental import EventsExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("fault_watcher", namespace=ns, context=self.context)
        self.executor = EventsExecutor(context=self.context)  # a quarter of the per-message cost
        self.executor.add_node(self.node)
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        self.damping_code = ActuatorStatus.TORQUE_DAMPING
        self.status: list[tuple[float, list[int]]] = []  # (stamp [s] of simulated time, torque_enable)
        self.errors: list[tuple[float, str]] = []
        self.sim_time_s = -1.0
        self.clock_wall = time.monotonic()
        self.height_m: list[tuple[float, float, float]] = []  # (wall, sim t, z)
        self.gait = None
        self.node.create_subscription(ActuatorStatus, "actuator_status", lambda m: self.status.append(
            (stamp_s(m.header.stamp), list(m.torque_enable))), qos)
        # (stamp [s]: the supervisor stamps its ERROR with the newest /clock, message)
        self.node.create_subscription(DiagnosticArray, "diagnostics", lambda m: self.errors.extend(
            (stamp_s(m.header.stamp), s.message)
            for s in m.status if s.level == DiagnosticStatus.ERROR), 50)
        self.truth_s = -1.0  # the newest simulated instant heard of
        self.node.create_subscription(Odometry, "sim/ground_truth", self._on_truth, qos, raw=True)
        self.node.create_subscription(GaitState, "gait/state", lambda m: setattr(self, "gait", m), qos)
        self.node.create_subscription(Clock, "clock", self._on_clock, qos)
        self.pub_cmd = self.node.create_publisher(JointCommand, "joint_commands", qos)

    def _on_clock(self, msg):
        self.sim_time_s = stamp_s(msg.clock)
        self.clock_wall = time.monotonic()

    def _on_truth(self, data: bytes):
        from nabi_ros.cdr_decode import decode_odometry
        odom = decode_odometry(data)
        position = odom.position_m
        t = self.truth_s = stamp_pair_s(odom.stamp)
        if not self.height_m or t - self.height_m[-1][1] >= 0.01:
            self.height_m.append((time.monotonic(), t, position[2]))

    def spin_until(self, condition, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not condition():
            self.executor.spin_once(timeout_sec=0.01)
        return bool(condition())

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def catch_up(self) -> float:
        """Serve what has arrived (the watcher is a normal-priority process beside real-time
        ones); returns the newest simulated instant heard of."""
        for _ in range(100000):
            before = (len(self.status), self.truth_s)
            self.executor.spin_once(timeout_sec=0.0)
            if (len(self.status), self.truth_s) == before:
                break
        return self.truth_s

    def damped_after(self, t0_sim_s: float) -> float | None:
        """Simulated time from t0 to the first actuator_status with every actuator in damping."""
        for t, te in self.status:
            if t > t0_sim_s and te and all(v == self.damping_code for v in te):
                return t - t0_sim_s
        return None

    def error_after(self, t0: float, word: str) -> float | None:
        return next((t - t0 for t, m in self.errors if t > t0 and word in m), None)

    def lowest_after(self, t0: float) -> float:
        return min((z for w, _, z in self.height_m if w > t0), default=math.nan)

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)


def start_graph(salt: int, ns: str, extra: list[str]) -> tuple[subprocess.Popen, Output, int]:
    from nabi_testing.graph_processes import claim_domain, isolated_env
    domain = claim_domain(("bench_faults", salt))
    env = isolated_env(domain)
    proc = subprocess.Popen([sys.executable, "-m", "nabi_bringup.start_sim", "--headless", "--gait", "pronk",
                             "--clock", "realtime", "--namespace", ns, *extra],
                            env=env, start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    return proc, Output(proc), domain


def finish(proc, output) -> dict:
    code = proc.poll()
    if code is None:
        code = stop_process(proc, 60)
    output.join()
    orphans = [name for name, pid in started_pids(output.text()).items() if alive(pid)]
    return {"exit": code, "orphans": orphans}


def run_graph_fault(kind: str, salt: int) -> dict:
    ns = f"/bf{os.getpid()}_{salt}"
    proc, output, domain = start_graph(salt, ns, [])
    watcher = Watcher(domain, ns)
    row: dict = {"fault": kind}
    try:
        if not watcher.spin_until(lambda: watcher.sim_time_s >= INJECT_AT_S
                                  and watcher.gait is not None and watcher.gait.gait == "pronk", 120):
            row["error"] = f"never pronking at {INJECT_AT_S} s: {output.text()[-1500:]}"
            return row
        t0_sim = watcher.catch_up()
        t0 = time.monotonic()
        if kind.startswith("kill:"):
            node = kind.split(":", 1)[1]
            os.kill(started_pids(output.text())[node], signal.SIGKILL)
            watcher.spin_until(lambda: watcher.damped_after(t0_sim) is not None
                               and watcher.error_after(t0_sim, node) is not None, AFTER_S)
            row.update(damped_s=watcher.damped_after(t0_sim), named_s=watcher.error_after(t0_sim, node))
            proc.wait(timeout=60)
        elif kind == "reset":
            from nabi_msgs.srv import ResetSim
            client = watcher.node.create_client(ResetSim, "sim/reset")
            client.wait_for_service(timeout_sec=10)
            future = client.call_async(ResetSim.Request(keyframe="", seed=-1))
            watcher.spin_until(future.done, 30)
            row["answered_s"] = time.monotonic() - t0 if future.done() else None
            row["success"] = bool(future.result().success) if future.done() else None
            t_reset = time.monotonic()
            watcher.spin_for(AFTER_S)
            after = [(w, t, z) for w, t, z in watcher.height_m if w > t_reset]
            row["clock_ran_s"] = watcher.sim_time_s
            row["stood_again"] = any(z >= 0.7 for _, t, z in after if t > 1.0)
            row["height_end_m"] = after[-1][2] if after else None
        elif kind == "future_stamp":
            from nabi_msgs.msg import JointCommand
            msg = JointCommand()
            msg.header.stamp.sec = int(watcher.sim_time_s) + 1_000_000
            msg.name = ["front_hip_yaw"]
            msg.mode, msg.position_rad, msg.velocity_rad_s = [4], [0.0], [0.0]
            msg.effort_nm, msg.kp_nm_per_rad, msg.kd_nm_s_per_rad = [0.0], [0.0], [0.0]
            watcher.pub_cmd.publish(msg)
            start_sim_s = watcher.sim_time_s
            watcher.spin_for(AFTER_S)
            row["sim_s_advanced"] = watcher.sim_time_s - start_sim_s
            row["lowest_m"] = watcher.lowest_after(t0)
        row["gait_after"] = watcher.gait.gait if watcher.gait is not None else None
        row["fault_after"] = watcher.gait.fault_reason if watcher.gait is not None and watcher.gait.fault else ""
    finally:
        watcher.close()
        row.update(finish(proc, output))
    return row


def run_config_fault(kind: str, salt: int, workdir: Path) -> dict:
    what = kind.split(":", 1)[1]
    cfg = workdir / what
    if what == "no_directory":
        config_dir = workdir / "does_not_exist"
    else:
        shutil.copytree(CONFIG_DIR, cfg)
        config_dir = cfg
        if what == "misspelt_key":
            text = (cfg / "sim.yaml").read_text().replace("clock_mode:", "clock_mdoe:")
            (cfg / "sim.yaml").write_text(text)
        elif what == "missing_file":
            (cfg / "gait_controller.yaml").unlink()
    ns = f"/bf{os.getpid()}_{salt}"
    t0 = time.monotonic()
    proc, output, _ = start_graph(salt, ns, ["--duration", "5", "--config-dir", str(config_dir)])
    try:
        proc.wait(timeout=120)
    except subprocess.TimeoutExpired:
        pass
    row = {"fault": kind, "exit_s": time.monotonic() - t0}
    row.update(finish(proc, output))
    text = output.text()
    row["nodes_started"] = sorted(started_pids(text))
    lines = [ln for ln in text.splitlines() if "clock_mdoe" in ln or "missing" in ln or "not a directory" in ln
             or "refused" in ln]
    row["said"] = lines[0][:160] if lines else text.strip().splitlines()[-1][:160] if text.strip() else ""
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", default=",".join(SCENARIOS))
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    workdir = Path(tempfile.mkdtemp(prefix="bench_faults_"))
    rows = []
    try:
        for salt, kind in enumerate(k for k in args.only.split(",") if k):
            if kind not in SCENARIOS:
                raise SystemExit(f"unknown scenario {kind!r}; known: {', '.join(SCENARIOS)}")
            started = time.monotonic()
            row = (run_config_fault(kind, salt, workdir) if kind.startswith("config:")
                   else run_graph_fault(kind, salt))
            row["wall_s"] = time.monotonic() - started
            print(json.dumps(row), flush=True)
            rows.append(row)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)

    def f(x, digits=3):
        return "" if x is None else (f"{x:.{digits}f}" if isinstance(x, float) else str(x))
    print(f"\n## bench_faults: {platform.node()}, {os.cpu_count()} CPUs, wall clock\n")
    print("| fault | what the graph did | exit status | nodes left running |")
    print("|---|---|---|---|")
    for r in rows:
        k = r["fault"]
        if "error" in r:
            did = r["error"][:200]
        elif k.startswith("kill:"):
            did = (f"actuators all damping {f(r.get('damped_s'))} s after the kill, the dead node named "
                   f"on diagnostics {f(r.get('named_s'))} s after it (simulated time)")
        elif k == "reset":
            did = (f"answered {f(r.get('answered_s'))} s (success {r.get('success')}), "
                   f"sim time {f(r.get('clock_ran_s'), 1)} s "
                   f"10 s later, stood again: {r.get('stood_again')} (base {f(r.get('height_end_m'))} m), "
                   f"gait {r.get('gait_after')} {r.get('fault_after')}")
        elif k == "future_stamp":
            did = (f"sim time advanced {f(r.get('sim_s_advanced'), 2)} s in 10 s, lowest base "
                   f"{f(r.get('lowest_m'))} m, gait {r.get('gait_after')} {r.get('fault_after')}")
        else:
            did = (f"exit after {f(r.get('exit_s'), 1)} s, nodes started: {r.get('nodes_started') or 'none'}; "
                   f"said: {r.get('said')}")
        print(f"| {k} | {did} | {r.get('exit')} | {r.get('orphans') or 'none'} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
