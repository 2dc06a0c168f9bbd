"""hil_world: the simulated NABi-2 served to the robot's own graph through emulated buses.

The world (nabi_sim.core.hil_world) makes the robot's serial ports appear -- both BEAR limb
chains and the VN-100, at the byte level on pseudo-terminals, at the paths of the hardware
configuration given by ``hardware_config`` -- and steps the MuJoCo model on the wall clock
with the simulator's actuator and IMU models behind them. `scripts/nabi hil` starts it and then
exactly the processes `scripts/nabi robot` starts.

It publishes what only the world knows, on the system clock (the robot's graph does not use
sim time): ``sim/ground_truth`` (nav_msgs/Odometry, world -> base_link) and ``sim/contacts``
(nabi_msgs/FootContact), and the truth for a 3D viewer (on /tf world -> base_link_truth at
``tf_rate_hz``, on /tf_static world -> odom: nabi_sim.truth_tf), as `sim_node` does, and
``diagnostics`` (physics steps, clock slips, requests served per chain, IMU packets, scripted
faults and what the actuators' registers said about each). It subscribes to nothing: the robot's
graph reaches it only through the ports.

Parameters: ``hardware_config`` (the YAML the managers read; its ports are where the world
puts its ptys), ``seed``, ``keyframe``, ``duration_s`` (wall time, then exit 0; 0 = never),
``faults`` (nabi_sim.core.hil_world.FaultEvent texts), ``force_gain_unit`` (how the emulated
BEARs read the direct-force gains: the robot's truth, which the configuration may get wrong),
``turnaround_us``, ``ground_truth_rate_hz``, ``tf_rate_hz``, ``report_file`` (JSON written at
the end: the fault records and the world's counters), ``truth_file``.
"""
from __future__ import annotations

import json
import os
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.node import Node

from nabi_model.errors import ConfigError
from nabi_model.names import KEYFRAME_NAMES, LEG_NAMES
from nabi_model.realtime import IdleCollector, LoopStats
from nabi_msgs.msg import FootContact
from nabi_ros import run_node, running
from nabi_ros.diagnostics import node_array_bytes, status as diagnostic_status
from nabi_ros.parameters import declare_parameters
from nabi_ros.cdr import FootContactEncoder, OdometryEncoder, split_stamp
from nabi_ros.qos import DEFAULT_QOS, STATE_QOS

from nabi_hw.core.bear_registers import FORCE_GAIN_UNITS
from nabi_sim.core.hil_world import HilWorld, TruthLog, statistics, world_from_hardware
from nabi_sim.truth_tf import TF_RATE_HZ, WORLD_FRAME, TruthTf


class HilWorldNode(Node):
    PARAMS = {
        # name: (default, description, range or choices) -- nabi_ros.parameters
        "hardware_config": ("", "hardware YAML whose ports the world serves (required)", None),
        "seed": (0, "seed of every noise source", (0, 2**31 - 1)),
        "keyframe": ("stand", "initial keyframe of the model (as sim_node: the robot drops into "
                              "damping and the controller stands it up)", KEYFRAME_NAMES),
        "duration_s": (0.0, "stop after this much wall time, 0 = never [s]", (0.0, 1e7)),
        "faults": ([], "scripted faults, KIND[:TARGET]@START[+DURATION]", None),
        "force_gain_unit": ("", "how the emulated BEARs read p/d_gain_force (the robot's truth); "
                                "'' = as hardware_config says", ("", *FORCE_GAIN_UNITS)),
        "turnaround_us": (20.0, "BEAR reply turnaround [us]", (0.0, 9999.0)),
        "ground_truth_rate_hz": (100.0, "sim/ground_truth and sim/contacts rate [Hz]; the "
                                        "full-rate truth goes to truth_file", (0.001, 2000.0)),
        "tf_rate_hz": TF_RATE_HZ,
        "report_file": ("", "JSON report written at the end ('' = none)", None),
        "truth_file": ("", "ground truth at 500 Hz written at the end as .npz (no middleware in "
                           "the world's loop; '' = none)", None),
    }

    def __init__(self):
        super().__init__("hil_world")
        p = declare_parameters(self, self.PARAMS)
        config_file = p["hardware_config"]
        if not config_file:
            raise ConfigError("hardware_config", "must name the hardware YAML the managers read")
        self.seed = int(p["seed"])
        keyframe = p["keyframe"]
        self.duration_s = float(p["duration_s"])
        faults = p["faults"]
        unit = p["force_gain_unit"]
        turnaround_us = float(p["turnaround_us"])
        truth_rate_hz = float(p["ground_truth_rate_hz"])
        self.report_file = p["report_file"]
        self.truth_file = p["truth_file"]
        self.world, hw = world_from_hardware(config_file, seed=self.seed, keyframe=keyframe,
                                             force_gain_unit=unit, turnaround_us=turnaround_us,
                                             faults=faults)
        sim = self.world.sim
        events = self.world.fault_events
        unit = self.world.force_gain_unit
        self._truth_every = max(1, round(1.0 / (truth_rate_hz * sim.physics_dt_s)))
        self.truth_log = TruthLog(sim.physics_dt_s) if self.truth_file else None
        self._truth_cdr = OdometryEncoder(WORLD_FRAME, "base_link")
        self._contacts_cdr = FootContactEncoder(LEG_NAMES, "ground_truth", WORLD_FRAME)
        self.pub_truth = self.create_publisher(Odometry, "sim/ground_truth", STATE_QOS)
        self.pub_contacts = self.create_publisher(FootContact, "sim/contacts", STATE_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", DEFAULT_QOS)
        self.truth_tf = TruthTf(self, p["tf_rate_hz"], sim.physics_dt_s)
        # deadline accounting of the world's loop: a tick per ground-truth sample
        self.loop_stats = LoopStats(self._truth_every * sim.physics_dt_s)
        self.idle_collector = IdleCollector()
        self._stop = threading.Event()
        self._error: str | None = None
        self._next_diag = 0.0
        self.get_logger().info(
            f"world: BEAR chains {', '.join(f'{n} on {e.link_path}' for n, e in self.world.chains.items())}, "
            f"VN-100 on {hw.imu.port}; force gains read as {unit}; faults: "
            f"{', '.join(e.text() for e in events) or 'none'}")

    def _on_step(self, world: HilWorld) -> None:
        steps = world.stats.physics_steps
        if self.truth_log is not None:
            self.truth_log.on_step(world)
        truth_now = steps % self._truth_every == 0
        tf_now = self.truth_tf.due(steps)
        if not (truth_now or tf_now):
            return
        now = time.monotonic()
        sim = world.sim
        stamp = split_stamp(time.time())
        gt = sim.ground_truth()
        if tf_now:
            self.truth_tf.publish(stamp, gt)
        if not truth_now:
            return
        self.loop_stats.tick(now)
        self.pub_truth.publish(self._truth_cdr.encode(
            stamp, gt.position_world_m.tolist(), gt.orientation_world_xyzw.tolist(),
            gt.linear_velocity_base_m_s.tolist(), gt.angular_velocity_base_rad_s.tolist()))
        contacts = sim.foot_contacts()
        in_contact = contacts.in_contact.tolist()
        self.pub_contacts.publish(self._contacts_cdr.encode(
            stamp, in_contact, [float(c) for c in in_contact], contacts.normal_force_n.tolist()))
        if now >= self._next_diag:
            self._next_diag = now + 0.5
            self.publish_diagnostics()
        self.loop_stats.busy(time.monotonic() - now)

    def _loop(self) -> None:
        start = time.monotonic()
        try:
            self.world.run(lambda: self._stop.is_set() or (
                self.duration_s > 0 and time.monotonic() - start >= self.duration_s), self._on_step,
                self.idle_collector.maybe_collect)
        except Exception as exc:  # noqa: BLE001 - say why the world ended, then end the node
            self._error = f"{type(exc).__name__}: {exc}"
        self._stop.set()

    def run(self, executor) -> int:
        self.world.open()
        thread = threading.Thread(target=self._loop, name="hil_world_loop", daemon=True)
        thread.start()
        try:
            # the world serves no topic or service: nothing to spin, and an executor in this
            # thread would compete for the interpreter lock with the world's loop
            while running() and not self._stop.wait(0.1):
                pass
        finally:
            self._stop.set()
            thread.join(timeout=5.0)
            self.publish_diagnostics()
            self._write_report()
            self._write_truth()
            self.world.close()
        if self._error:
            self.get_logger().error(f"world loop failed: {self._error}")
            return 1
        return 0

    def statistics(self) -> dict:
        return {**statistics(self.world), "seed": self.seed, "realtime": self.realtime_line,
                "gc_collections": self.idle_collector.collections,
                "gc_longest_ms": f"{self.idle_collector.longest_s * 1e3:.3f}",
                **self.loop_stats.values()}

    def publish_diagnostics(self) -> None:
        values = list(self.statistics().items())
        for k, rec in enumerate(self.world.fault_report()):
            values.append((f"fault_{k}", json.dumps(rec)))
        status = diagnostic_status(DiagnosticStatus.OK, f"{self.get_name()}: world",
                                   "serving the robot's ports", "mujoco+pty", values)
        self.pub_diag.publish(node_array_bytes(self, [status]))

    def _write_truth(self) -> None:
        if self.truth_log is not None:
            self.truth_log.write(self.truth_file)

    def _write_report(self) -> None:
        if not self.report_file:
            return
        report = {"statistics": self.statistics(), "faults": self.world.fault_report()}
        tmp = f"{self.report_file}.tmp"
        with open(tmp, "w") as f:
            json.dump(report, f, indent=1)
        os.replace(tmp, self.report_file)


def main(args=None) -> int:
    return run_node(HilWorldNode, "hil_world", args)


if __name__ == "__main__":
    sys.exit(main())
