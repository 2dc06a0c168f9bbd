"""sim_node: the MuJoCo simulation standing in for the NABi-2 hardware managers.

Publishes what the hardware managers publish (joint_states, imu/data, actuator_status,
hw/<chain>/applied_command at the actuator status rate, diagnostics), takes the same
joint_commands, and adds sim/ground_truth, sim/contacts, /clock and
the experiment services sim/reset, sim/push, sim/ground_tilt, and the truth for a 3D viewer: on
/tf the true base pose as world -> base_link_truth (at tf_rate_hz; the estimator's
odom -> base_link beside it), on /tf_static world -> odom, the identity (nabi_sim.truth_tf, as
the HIL world publishes them). The physics core is
nabi_sim.core.simulation; this node only converts messages, paces the clock and keeps safe.

Clocks (parameter clock_mode):
- realtime: one control period is stepped each time the wall clock has advanced by it, on the
  newest command received by then (the command subscription keeps only the latest), as the
  actuators of the robot do; a state not answered before the next step counts as unanswered.
- lockstep: after publishing the state stamped t_k the node waits until a joint command whose
  header.stamp is t_k or later arrives (the controller echoes the stamp of the state it
  answered), then steps; if none comes within lockstep_timeout_s of wall time it steps anyway on
  the last command (which ages in simulated time, so the safety layer turns it into damping).
  Given a deterministic
  controller, a seed gives the same run bit for bit, as fast as the graph allows. While
  waiting it polls for lockstep_poll_s before it sleeps: the answer usually comes within a few
  hundred microseconds, and waking a sleeping executor costs tens.
  With max_real_time_factor > 0 lockstep is also paced: never faster than that multiple of the
  wall clock (1.0 for interactive use: deterministic, and as fast as a person watches).
Both hold the world at its first state until a controller is matched (a joint_commands publisher
and a joint_states subscriber), or for at most start_timeout_s: as someone holds the robot until
its controller runs. On the wall clock the robot otherwise dropped while the graph was still
starting (the base down to 0.10 m before the stand-up, counted as a fall in 1 of 5 pronking runs).
With start_recorded_topics (the start script's --record) the world also waits until the recorder
subscribes to each of those topics, so that a bag holds the run from its first state (the
recorder, discovering the graph as it starts, used to miss its first second or two).
Both publish /clock; the nodes whose own clock decides something (the gait controller's
timeouts) run with use_sim_time. Deadline accounting of the stepping
loop (nabi_model.realtime.LoopStats: overruns, longest gap, state-to-command latency) goes out
on diagnostics; real-time scheduling comes from NABI_RT (nabi_ros.run_node).

The per-period messages (joint_states, /clock, imu/data, sim/ground_truth, sim/contacts) are
encoded by nabi_ros.cdr and published as bytes, and joint_commands is decoded from its bytes:
rclpy's per-message conversion was most of this loop's cost. Subscribers see ordinary messages.
"""
from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from nabi_model.errors import NabiError
from nabi_model.names import JOINT_NAMES, KEYFRAME_NAMES, LEG_NAMES, leg_joint_names
from nabi_model.realtime import IdleCollector, LoopStats
from nabi_model.robot_interface import CommandError, JointCommandArrays, command_from_fields
from nabi_model.safety import SafetyLimits, fault_kind, make_safe
from nabi_msgs.msg import ActuatorStatus, FootContact, JointCommand
from nabi_msgs.srv import ApplyPush, ResetSim, SetGroundTilt
from nabi_ros import (actuator_status_bytes, decode_or_deserialize, joint_command_fields,
                      publish_final, run_node, running, stamp_pair_s)
from nabi_ros.qos import DEFAULT_QOS, LATEST_QOS, STATE_QOS
from nabi_ros.parameters import declare_parameters
from nabi_ros.cdr import (ClockEncoder, FootContactEncoder, ImuEncoder, JointCommandEncoder,
                          JointStateEncoder, OdometryEncoder, split_stamp)
from nabi_ros.cdr_decode import JointCommandDecoder
from nabi_ros.diagnostics import array_bytes, status as diagnostic_status

from nabi_sim.core.actuator import ActuatorConfig
from nabi_sim.core.imu import ImuConfig
from nabi_sim.core.driver import SimulatedRobot
from nabi_sim.core.simulation import SimConfig, Simulation, SimulationError
from nabi_sim.truth_tf import TF_RATE_HZ, WORLD_FRAME, TruthTf



# realtime clock: at most this many periods behind before the clock slips (simulated time then
# runs behind the wall clock, counted on diagnostics), and the least idle time after each step
MAX_CATCH_UP_PERIODS = 5
MIN_IDLE_FRACTION = 0.1
# As it stops: how long the node waits for its subscribers' acknowledgments at most [s]; below
# the supervisor's 5 s between SIGINT and SIGTERM (nabi_bringup.supervisor), far above the
# milliseconds the middleware takes
ACK_TIMEOUT_S = 4.0


def robot_limits(hardware_config: str) -> SafetyLimits:
    """The command limits of the robot's hardware managers (nabi_hw.bear_backend.
    robot_safety_limits) from its hardware configuration ('' = the shipped one): the simulator
    clamps, and damps on, exactly what the robot would (issue 19: joint position limits were
    infinite here). A configuration that cannot be read is a NabiError naming it (exit 2)."""
    from nabi_hw.bear_backend import robot_safety_limits
    from nabi_hw.config import load_hardware_config
    try:
        return robot_safety_limits(load_hardware_config(hardware_config or None))
    except (OSError, ValueError) as exc:
        raise NabiError(f"parameter hardware_config: {exc}") from None


class SimNode(Node):
    PARAMS = {
        # name: (default, description, range or choices) -- nabi_ros.parameters
        "control_period_s": (0.001, "control period: state published, command latched [s]", (0.0005, 0.02)),
        "imu_rate_hz": (400.0, "IMU output rate (VN-100: 800 Hz / divisor) [Hz]", (400.0, 800.0)),
        "clock_mode": ("realtime", "realtime: stepped on the wall clock, never waiting for the controller "
                                   "(as the robot); lockstep: each step waits for the answer to the last "
                                   "state (deterministic for a seed: tests, benchmarks), at most "
                                   "max_real_time_factor x real time", ("realtime", "lockstep")),
        "lockstep_timeout_s": (0.1, "lockstep: wall time to wait for an answer [s]", (0.001, 10.0)),
        "start_timeout_s": (10.0, "both clocks: hold the world at its first state until a controller "
                                  "is matched (a joint_commands publisher and a joint_states "
                                  "subscriber), at most this long [s]", (0.0, 600.0)),
        "lockstep_poll_s": (0.0005, "lockstep: poll for the answer this long before sleeping, 0 = "
                                    "always sleep (waking a sleeping executor adds tens of us) [s]",
                            (0.0, 0.01)),
        "max_real_time_factor": (0.0, "lockstep: run at most this many times real time, 0 = as fast "
                                      "as the graph allows", (0.0, 1000.0)),
        "start_recorded_topics": ([], "both clocks: also hold the world until a node named recorder "
                                      "subscribes to each of these topics (at most start_timeout_s)",
                                  None),
        "seed": (0, "seed of every noise source", (0, 2**31 - 1)),
        "keyframe": ("stand", "initial keyframe of the model", KEYFRAME_NAMES),
        "duration_s": (0.0, "stop after this much simulated time, 0 = never [s]", (0.0, 1e7)),
        "hardware_config": ("", "the robot's hardware configuration whose command limits (torque, "
                                "gains, velocity, joint positions, command timeout in sim time) the "
                                "simulator applies as the hardware managers do; '' = nabi_hw's "
                                "shipped config/hardware.yaml", None),
        "ground_truth_rate_hz": (250.0, "sim/ground_truth (true base pose and twist) publish rate "
                                        "[Hz]; for analysis only (the recorder reads it, reliably): "
                                        "at 1 kHz it cost this loop and the recorder about 0.1 core",
                                 (1.0, 2000.0)),
        "tf_rate_hz": TF_RATE_HZ,
        "contacts_rate_hz": (250.0, "sim/contacts (true contacts) publish rate [Hz]; each message "
                                    "to a reliable reader (the recorder) costs this loop tens of "
                                    "microseconds", (1.0, 2000.0)),
        "clock_rate_hz": (250.0, "/clock publish rate; every node with use_sim_time takes each one "
                                 "in Python, so 1 kHz cost each of them 1000 wake-ups a second [Hz]",
                          (1.0, 2000.0)),
        "actuator_status_rate_hz": (100.0, "actuator_status publish rate [Hz]", (1.0, 1000.0)),
        "diagnostics_rate_hz": (2.0, "diagnostics publish rate [Hz]", (0.1, 100.0)),
        "headless": (True, "no viewer window", None),
        "viewer": (False, "open the MuJoCo viewer (needs a display)", None),
        "render_path": ("", "render the run headless: a directory (PNG frames), .gif or .mp4; '' = off", None),
        "render_fps": (30.0, "frames per second of simulated time for render_path [Hz]", (1.0, 120.0)),
    }

    def __init__(self):
        super().__init__("sim")
        self.p = declare_parameters(self, self.PARAMS)
        self.p["start_recorded_topics"] = [self.resolve_topic_name(t) for t in self.p["start_recorded_topics"]]
        if self.p["imu_rate_hz"] not in (400.0, 800.0):
            raise NabiError(f"parameter imu_rate_hz: {self.p['imu_rate_hz']} is not 400 or 800 (800 Hz / divisor)")
        if self.get_parameter("use_sim_time").value:
            # the simulator is the clock; it must not wait for /clock itself
            self.set_parameters([rclpy.parameter.Parameter("use_sim_time", value=False)])
        config = SimConfig(control_period_s=float(self.p["control_period_s"]),
                           keyframe=self.p["keyframe"], seed=int(self.p["seed"]),
                           actuator=ActuatorConfig(), imu=ImuConfig(rate_hz=float(self.p["imu_rate_hz"])))
        self.sim = Simulation(config)
        self.limits = robot_limits(self.p["hardware_config"])
        self.lockstep = self.p["clock_mode"] == "lockstep"

        self.pub_joint = self.create_publisher(JointState, "joint_states", STATE_QOS)
        self.pub_imu = self.create_publisher(Imu, "imu/data", STATE_QOS)
        self.pub_status = self.create_publisher(ActuatorStatus, "actuator_status", STATE_QOS)
        self.pub_truth = self.create_publisher(Odometry, "sim/ground_truth", STATE_QOS)
        self.pub_contacts = self.create_publisher(FootContact, "sim/contacts", STATE_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", DEFAULT_QOS)
        self.pub_clock = self.create_publisher(Clock, "/clock", STATE_QOS)
        self.truth_tf = TruthTf(self, self.p["tf_rate_hz"], config.control_period_s)
        self.pub_applied = {leg: self.create_publisher(JointCommand, f"hw/{leg}/applied_command",
                                                       STATE_QOS) for leg in LEG_NAMES}
        # raw: the command's bytes are decoded here (nabi_ros.cdr), not by rclpy's conversion.
        # realtime: the latest command only (an actuator latches the newest); lockstep keeps a
        # queue, so that no answer is lost to a command from another node arriving just after it
        self._command_sub = self.create_subscription(
            JointCommand, "joint_commands", self._on_command_bytes,
            STATE_QOS if self.lockstep else LATEST_QOS, raw=True)
        self.create_service(ResetSim, "sim/reset", self._on_reset)
        self.create_service(ApplyPush, "sim/push", self._on_push)
        self.create_service(SetGroundTilt, "sim/ground_tilt", self._on_tilt)

        # latest valid command and when (sim time) it arrived; callbacks only store
        self._command: JointCommandArrays | None = None
        self._command_rx_sim_s = -math.inf
        self._state_stamp_ns = -1  # stamp of the state last published [ns]
        self._answered = False  # whether a command named that stamp
        self._pacing_reset = False
        self._rejected = 0
        self._last_reject_reason = ""
        # the physics behind the shared driver interface (as bear_backend is for a chain)
        self.driver = SimulatedRobot(self.sim)
        self._applied_fault: str | None = None
        self._steps = 0
        self._status_every = max(1, round(1.0 / (self.p["actuator_status_rate_hz"] * config.control_period_s)))
        self._diag_every = max(1, round(1.0 / (self.p["diagnostics_rate_hz"] * config.control_period_s)))
        self._viewer = self._open_viewer() if self.p["viewer"] and not self.p["headless"] else None
        self.renderer = None
        if self.p["render_path"]:
            from nabi_sim.core.render import RunRenderer
            self.renderer = RunRenderer(self.sim.model, self.p["render_path"], fps=float(self.p["render_fps"]))
        # the per-period messages are encoded in place (nabi_ros.cdr) and published as bytes
        self._joint_cdr = JointStateEncoder(JOINT_NAMES)
        self._decode_command = JointCommandDecoder()
        self._clock_cdr = ClockEncoder()
        self._imu_cdr = ImuEncoder("base_link")
        self._truth_cdr = OdometryEncoder(WORLD_FRAME, "base_link")
        self._contacts_cdr = FootContactEncoder(LEG_NAMES, "ground_truth", "world")
        # what the actuators execute, per limb chain, as the hardware managers publish it
        self._applied_cdr = {leg: JointCommandEncoder(leg_joint_names(leg)) for leg in LEG_NAMES}
        self._applied_index = {leg: [JOINT_NAMES.index(j) for j in leg_joint_names(leg)]
                               for leg in LEG_NAMES}
        self._applied = JointCommandArrays.damping()
        # sensor-to-command latency: wall time each state went out, matched by the answer's stamp
        self._last_sent: dict = {}  # publisher -> (sec, nanosec) of its last message
        self._published_wall: dict[int, float] = {}
        # deadline accounting of the stepping loop (wall clock): ticks are steps, latency is
        # state-to-command; unanswered: steps taken before the state they follow was answered
        self.loop_stats = LoopStats(config.control_period_s)
        self._unanswered_steps = 0
        self._clock_slips = 0
        self._slipped_s = 0.0
        self.idle_collector = IdleCollector()
        self.realtime_line = ""
        self._truth_every = max(1, round(1.0 / (self.p["ground_truth_rate_hz"] * config.control_period_s)))
        self._contacts_every = max(1, round(1.0 / (self.p["contacts_rate_hz"] * config.control_period_s)))
        self._clock_every = max(1, round(1.0 / (self.p["clock_rate_hz"] * config.control_period_s)))
        self.get_logger().info(
            f"simulating NABi-2 from keyframe '{config.keyframe}', seed {config.seed}, "
            f"{self.p['clock_mode']} clock, control period {config.control_period_s * 1e3:.2f} ms, "
            f"physics {self.sim.physics_dt_s * 1e3:.2f} ms; actuators start in damping")

    def _open_viewer(self):
        try:
            import mujoco.viewer
            return mujoco.viewer.launch_passive(self.sim.model, self.sim.data)
        except Exception as exc:  # no display, no GL: say so and run headless
            self.get_logger().warning(f"viewer unavailable ({exc}); running headless")
            return None

    # --- callbacks: store only ------------------------------------------------------------
    def _on_command_bytes(self, data: bytes) -> None:
        fields = decode_or_deserialize(data, self._decode_command, JointCommand, joint_command_fields)
        if fields is None:
            self._reject(f"undecodable joint command ({len(data)} bytes)")
            return
        self._on_command(fields.stamp, fields.name, fields.mode, fields.position_rad,
                         fields.velocity_rad_s, fields.effort_nm, fields.kp_nm_per_rad,
                         fields.kd_nm_s_per_rad)

    def _on_command(self, stamp, name, mode, position_rad, velocity_rad_s, effort_nm,
                    kp_nm_per_rad, kd_nm_s_per_rad) -> None:
        """A JointCommand's fields ((sec, nanosec) stamp, then as in the message)."""
        base = self._command if self._command is not None else JointCommandArrays.damping()
        try:
            command = command_from_fields(name, mode, position_rad, velocity_rad_s, effort_nm,
                                          kp_nm_per_rad, kd_nm_s_per_rad, base)
        except CommandError as exc:
            self._reject(f"joint command rejected: {exc}")
            return
        self._command = command
        self._command_rx_sim_s = self.sim.time_s
        sec, nanosec = stamp
        sent = self._published_wall.get(sec * 1_000_000_000 + nanosec)
        if sent is not None:
            self.loop_stats.latency(time.perf_counter() - sent)
        # a command answers the state it names, nothing else: a stale one (in flight across a
        # reset) or one from the future (a node stamping with the wall clock) answers none
        if sec * 1_000_000_000 + nanosec == self._state_stamp_ns:
            self._answered = True

    def _reject(self, reason: str) -> None:
        self._rejected += 1
        if reason != self._last_reject_reason:
            self.get_logger().error(reason)
            self._last_reject_reason = reason

    def _on_reset(self, request, response):
        try:
            self.driver.reset(request.keyframe or None, None if request.seed < 0 else request.seed)
        except (NabiError, ValueError) as exc:
            response.success, response.message = False, str(exc)
            return response
        self._command, self._command_rx_sim_s = None, -math.inf
        self._published_wall.clear()
        self._last_sent.clear()   # (a reset starts the stamps again)
        self._pacing_reset = True  # the loop re-anchors its clock: no sprint to the old time
        self.publish_state()
        response.success = True
        response.message = f"reset to '{self.sim.keyframe}' with seed {self.sim.seed}; actuators in damping"
        return response

    def _on_push(self, request, response):
        force = np.array([request.force_world_n.x, request.force_world_n.y, request.force_world_n.z])
        try:
            self.sim.push(force, request.duration_s)
        except ValueError as exc:
            response.success, response.message = False, str(exc)
            return response
        response.success, response.message = True, f"pushing with {force.tolist()} N for {request.duration_s} s"
        return response

    def _on_tilt(self, request, response):
        try:
            self.sim.set_ground_tilt(request.roll_rad, request.pitch_rad)
        except ValueError as exc:
            response.success, response.message = False, str(exc)
            return response
        response.success = True
        response.message = f"ground tilting to roll {request.roll_rad} rad, pitch {request.pitch_rad} rad"
        return response

    # --- the loop ---------------------------------------------------------------------------
    def answered(self) -> bool:
        return self._answered

    def advance(self) -> None:
        """One control period: make the command safe, step the physics, publish."""
        started = time.perf_counter()
        self.loop_stats.tick(started)
        if not self.answered():
            self._unanswered_steps += 1
        meas = self.sim.actuators
        safe = make_safe(self._command, self.sim.time_s - self._command_rx_sim_s,
                         meas.position_rad, meas.velocity_rad_s, self.limits, self.driver.error())
        if fault_kind(safe.fault) != fault_kind(self._applied_fault):  # once per kind, not per step
            self._applied_fault = safe.fault
            if safe.fault:
                self.get_logger().warning(f"damping: {safe.fault}")
            self.publish_diagnostics()
        self._applied_fault = safe.fault
        self._applied = self.driver.apply(safe.command)
        try:
            self.driver.step()
        except SimulationError as exc:  # the driver reset the physics and holds the fault
            self.get_logger().error(f"{exc}; reset to '{self.sim.keyframe}' in damping")
        self._steps += 1
        self.publish_state()
        # (half a status period off the actuator_status steps: the two together overran the step)
        if (self._steps + self._status_every // 2) % self._diag_every == 0:
            self.publish_diagnostics()
        if self._viewer is not None and self._viewer.is_running():
            self._viewer.sync()
        if self.renderer is not None:
            self.renderer.maybe_capture(self.sim.data)
        self.loop_stats.busy(time.perf_counter() - started)

    def publish_state(self) -> None:
        """Publish the state of this instant. joint_states goes first: it is what a lockstep
        controller answers, and the other messages go out while it computes."""
        sim = self.sim
        stamp = split_stamp(sim.time_s)
        self._state_stamp_ns = stamp[0] * 1_000_000_000 + stamp[1]
        self._answered = False
        self.pub_joint.publish(self._joint_cdr.encode(stamp, *sim.joint_state()))
        sent = self._last_sent
        sent[self.pub_joint] = stamp
        published = self._published_wall
        published[stamp[0] * 1_000_000_000 + stamp[1]] = time.perf_counter()
        if len(published) > 256:
            del published[next(iter(published))]
        if self._steps % self._clock_every == 0:
            self.pub_clock.publish(self._clock_cdr.encode(stamp))
            sent[self.pub_clock] = stamp
        for sample in sim.take_imu_samples():
            sent[self.pub_imu] = imu_stamp = split_stamp(sample.stamp_s)
            self.pub_imu.publish(self._imu_cdr.encode(
                imu_stamp, sample.orientation_xyzw.tolist(),
                sample.orientation_covariance.tolist(), sample.angular_velocity_rad_s.tolist(),
                sample.angular_velocity_covariance.tolist(), sample.linear_acceleration_m_s2.tolist(),
                sample.linear_acceleration_covariance.tolist()))
        truth_now = self._steps % self._truth_every == 0
        tf_now = self.truth_tf.due(self._steps)
        if truth_now or tf_now:
            gt = sim.ground_truth()
        if truth_now:
            self.pub_truth.publish(self._truth_cdr.encode(
                stamp, gt.position_world_m.tolist(), gt.orientation_world_xyzw.tolist(),
                gt.linear_velocity_base_m_s.tolist(), gt.angular_velocity_base_rad_s.tolist()))
            sent[self.pub_truth] = stamp
        if tf_now:
            self.truth_tf.publish(stamp, gt)
        if self._steps % self._contacts_every == 0:
            contacts = sim.foot_contacts()
            in_contact = contacts.in_contact.tolist()
            self.pub_contacts.publish(self._contacts_cdr.encode(
                stamp, in_contact, [float(c) for c in in_contact], contacts.normal_force_n.tolist()))
            sent[self.pub_contacts] = stamp
        if self._steps % self._status_every == 0:
            self.pub_status.publish(actuator_status_bytes(JOINT_NAMES, sim.joint_measurements(), stamp))
            sent[self.pub_status] = stamp
            a = self._applied
            for leg, idx in self._applied_index.items():
                self.pub_applied[leg].publish(self._applied_cdr[leg].encode(
                    stamp, a.mode[idx].astype(np.uint8).tolist(), a.position_rad[idx].tolist(),
                    a.velocity_rad_s[idx].tolist(), a.effort_nm[idx].tolist(),
                    a.kp_nm_per_rad[idx].tolist(), a.kd_nm_s_per_rad[idx].tolist()))
                sent[self.pub_applied[leg]] = stamp

    def publish_diagnostics(self, final: bool = False) -> None:
        """The simulation's diagnostics; the final one (as the node stops) also says the stamp
        of the last message it published on each stamped topic (`published_last_stamps`, JSON
        {topic: seconds}), so that a recorder can drain until it holds each one."""
        fault = self._applied_fault
        last = ()
        if final:
            last = (("published_last_stamps", json.dumps(
                {pub.topic_name: stamp_pair_s(stamp) for pub, stamp in self._last_sent.items()})),)
        status = diagnostic_status(
            DiagnosticStatus.WARN if fault else DiagnosticStatus.OK,
            f"{self.get_name()}: simulation", f"damping: {fault}" if fault else "running", "mujoco",
            (("sim_time_s", f"{self.sim.time_s:.3f}"), ("steps", self._steps),
                ("clock_mode", self.p["clock_mode"]), ("rejected_commands", self._rejected),
                ("last_rejection", self._last_reject_reason), ("seed", self.sim.seed),
                ("fault", fault or ""), ("unanswered_steps", self._unanswered_steps),
                ("clock_slips", self._clock_slips), ("slipped_s", f"{self._slipped_s:.3f}"),
                ("realtime", self.realtime_line),
                ("gc_collections", self.idle_collector.collections),
                ("gc_longest_ms", f"{self.idle_collector.longest_s * 1e3:.3f}"),
                *self.loop_stats.values().items(), *last))
        self.pub_diag.publish(array_bytes(self.sim.time_s, [status]))

    def close(self) -> None:
        """The whole run's diagnostics once more; write the headless rendering, if one was asked
        for (the middleware delivers meanwhile); then hold the node until its subscribers have
        what it published."""
        publish_final(lambda: self.publish_diagnostics(final=True))
        if self.renderer is not None and self.renderer.frame_count:
            print(f"sim_node: wrote {self.renderer.close()}", file=sys.stderr)
        self.wait_until_delivered()

    def wait_until_delivered(self, timeout_s: float = ACK_TIMEOUT_S) -> None:
        """Wait until every reliable subscriber has acknowledged every message published (the
        last states and the final diagnostics with their promise): a publisher destroyed
        before that takes what it has not delivered with it, and a recorder the machine left
        without CPU at the end of the run lost the end of it. Bounded: a subscriber that
        stopped answering does not hold the node (said once, on the log)."""
        from rclpy._rclpy_pybind11 import RCLError
        from rclpy.duration import Duration
        from rclpy.exceptions import InvalidHandle
        deadline = time.monotonic() + timeout_s
        late = []
        for pub in self.publishers:
            try:
                if not pub.wait_for_all_acked(Duration(seconds=max(deadline - time.monotonic(), 0.0))):
                    late.append(pub.topic_name)
            except (RCLError, InvalidHandle):  # the middleware is gone already (external shutdown)
                return
        if late:
            self.get_logger().warning(f"not acknowledged within {timeout_s:.0f} s of the end: "
                                      + ", ".join(late))

    def _wait_for_controller(self, executor, timeout_s: float) -> None:
        """Hold the first state until a controller is matched both ways: in lockstep so that the
        first answer is not lost to discovery and a seed gives the same run every time; on the
        wall clock so that the robot does not fall while the graph starts."""
        deadline = time.monotonic() + timeout_s
        controller = False
        while running() and time.monotonic() < deadline:
            controller = (self._command_sub.get_publisher_count() > 0
                          and self.pub_joint.get_subscription_count() > 0)
            if controller and not self.unrecorded_topics():
                return
            executor.spin_once(timeout_sec=0.01)
        if not controller:
            self.get_logger().warning(f"no controller matched within {timeout_s:.1f} s; the world "
                                      f"starts without one")
        unrecorded = self.unrecorded_topics()
        if unrecorded:
            self.get_logger().warning(f"the recorder did not subscribe to {', '.join(unrecorded)} "
                                      f"within {timeout_s:.1f} s; the world starts without")

    def unrecorded_topics(self) -> list[str]:
        """The start_recorded_topics no node named recorder subscribes to yet."""
        return [topic for topic in self.p["start_recorded_topics"]
                if not any(info.node_name == "recorder"
                           for info in self.get_subscriptions_info_by_topic(topic))]

    def run(self, executor) -> int:
        """The loop: callbacks are served while waiting; the physics advances on our clock."""
        period = self.sim.config.control_period_s
        duration = float(self.p["duration_s"])
        timeout = float(self.p["lockstep_timeout_s"])
        poll_s = float(self.p["lockstep_poll_s"])
        max_rtf = float(self.p["max_real_time_factor"])
        self._wait_for_controller(executor, float(self.p["start_timeout_s"]))
        self.publish_state()  # the first state, once its readers are there
        wall_start = time.monotonic()  # after the wait: pacing must not sprint to make it up
        sim_start = self.sim.time_s
        waited_since = time.monotonic()
        while running():
            if self._pacing_reset:  # sim/reset: simulated time restarted
                self._pacing_reset = False
                wall_start = waited_since = time.monotonic()
                sim_start = self.sim.time_s
            if duration > 0 and self.sim.time_s >= duration - 1e-9:
                self.get_logger().info(f"reached duration_s = {duration} s of simulated time")
                return 0
            if self.lockstep:
                if self.answered() or time.monotonic() - waited_since > timeout:
                    if max_rtf > 0:  # paced lockstep: never faster than max_rtf x real time
                        due = wall_start + (self.sim.time_s - sim_start + period) / max_rtf
                        if time.monotonic() < due:
                            executor.spin_once(timeout_sec=due - time.monotonic())
                            continue
                    self.advance()
                    waited_since = time.monotonic()
                    self.idle_collector.maybe_collect(0.0)  # only when overdue: answers come first
                else:
                    waited = time.monotonic() - waited_since
                    executor.spin_once(timeout_sec=0.0 if waited < poll_s else max(0.0, timeout - waited))
            else:
                due = wall_start + (self.sim.time_s - sim_start + period)
                now = time.monotonic()
                if now >= due:
                    self.advance()
                    behind_s = time.monotonic() - (due + period)
                    if behind_s > MAX_CATCH_UP_PERIODS * period:
                        # fell behind (overload, a debugger): slip the clock instead of sprinting
                        # to catch up -- at real-time priority a sprint starves the core
                        wall_start += behind_s
                        self._clock_slips += 1
                        self._slipped_s += behind_s
                    # idle time before the next step: the answer is on its way meanwhile
                    self.idle_collector.maybe_collect(due + period - time.monotonic() - 0.0005)
                    if time.monotonic() >= due + period:
                        # never step back to back without sleeping: a loop that cannot keep up
                        # still leaves MIN_IDLE_FRACTION of each period to the rest of its core
                        time.sleep(MIN_IDLE_FRACTION * period)
                executor.spin_once(timeout_sec=max(0.0, due + period - time.monotonic())
                                   if now >= due else due - now)
        return 0


def main(args=None) -> int:
    return run_node(SimNode, "sim_node", args)


if __name__ == "__main__":
    sys.exit(main())
