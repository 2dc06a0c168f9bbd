"""gait_controller: the node around nabi_control.core.GaitController (thin; no control law here).

Callbacks store the latest joint_states, imu/data, actuator currents, state estimate and velocity
command; the loop runs one controller tick for each new joint state (at most control_rate_hz),
publishes joint_commands stamped with the stamp of the state it answers (the simulator's lockstep
clock waits for that), gait/state, and diagnostics. Starts passive (damping). cmd_vel older than
cmd_vel_timeout_s counts as zero; a missing or stale estimate is passed on as None (gaits that
need it fall back or refuse); one the estimator calls unhealthy (estimator/status) is passed on
marked so, and the core then holds cmd_vel at zero (diagnostics say so); a fall or any fault puts
the controller in damping and says why.

The per-tick traffic (joint_states, imu/data, the estimate in, joint_commands out) is decoded
from and encoded to bytes by nabi_ros.cdr: rclpy's per-message conversion was a large part of
each tick. Bytes in another encapsulation go through rclpy's deserializer.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState

from nabi_model.errors import NabiError
from nabi_model.names import GAIT_NAMES, JOINT_NAMES
from nabi_model.realtime import IdleCollector, LogHistogram, LoopStats
from nabi_model.robot_interface import ImuSample, JointMeasurements, StateEstimate
from nabi_model.rotation import unit_quat_xyzw_to_matrix
from nabi_msgs.msg import ActuatorStatus, EstimatorStatus, GaitState, JointCommand
from nabi_msgs.srv import SetGait
from nabi_ros import (decode_or_deserialize, estimator_health_fields, imu_fields,
                      joint_state_fields, odometry_fields, publish_final, run_node, running,
                      stamp_pair_s)
from nabi_ros.qos import DEFAULT_QOS, LATEST_QOS, STATE_QOS
from nabi_ros.parameters import ConfigTuning, config_from_parameters, config_parameters, declare_parameters
from nabi_ros.cdr import JointCommandEncoder, encode_gait_state, split_stamp
from nabi_ros.cdr_decode import (JointStateDecoder, JointStateRecord, OdometryRecord, decode_estimator_health,
                                 decode_imu, decode_odometry)
from nabi_ros.diagnostics import node_array_bytes, status as diagnostic_status

from nabi_control.core.config import GaitControllerConfig
from nabi_control.core.gait_controller import GaitController, shown

N = len(JOINT_NAMES)
HEALTH_LOG_PERIOD_S = 2.0  # the shortest interval between log lines on the estimator's verdict
CMD_VEL_WARN_PERIOD_S = 1.0  # the shortest interval between warnings of cmd_vel not used as given


class GaitControllerNode(Node):
    PARAMS = {
        # name: (default, description, range or choices) -- nabi_ros.parameters
        "control_rate_hz": (1000.0, "most ticks per second [Hz]", (50.0, 2000.0)),
        "joint_state_rate_hz": (0.0, "joint states per second the robot delivers (its bus rate; "
                                     "the loop ticks at the lower of this and control_rate_hz, the "
                                     "period of its deadline accounting) [Hz]; 0: control_rate_hz",
                                (0.0, 10000.0)),
        "cmd_vel_timeout_s": (0.5, "older cmd_vel counts as zero [s]", (0.01, 10.0)),
        "estimate_timeout_s": (0.1, "estimates received longer ago, or stamped longer before the "
                                    "joint state a tick answers, are ignored [s]", (0.001, 5.0)),
        "state_rate_hz": (200.0, "gait/state rate between events [Hz]", (1.0, 2000.0)),
        "estimate_source": ("odom", "odom (the estimator) or ground_truth (sim/ground_truth, for "
                                    "tests)", ("odom", "ground_truth")),
        "initial_gait": ("", "gait to enter once standing ('' = stay passive unless auto_stand)",
                         ("", *GAIT_NAMES)),
        "auto_stand": (False, "request stand at start", None),
        # the gait configuration (nabi_control.core.config, every gait's gains and thresholds):
        # nested names (pronk.thrust_extension_m), the tunable ones settable while it runs
        **config_parameters(GaitControllerConfig(), exclude=("control_period_s",)),
    }

    def __init__(self, **node_kwargs):
        super().__init__("gait_controller", **node_kwargs)
        p = declare_parameters(self, self.PARAMS)
        self.rate_hz = p["control_rate_hz"]
        state_rate_hz = p["joint_state_rate_hz"]
        self.cmd_timeout_s = p["cmd_vel_timeout_s"]
        self.estimate_timeout_s = p["estimate_timeout_s"]
        self.state_rate_hz = p["state_rate_hz"]
        self.estimate_source = p["estimate_source"]
        self.initial_gait = p["initial_gait"]
        self.auto_stand = p["auto_stand"]
        config = config_from_parameters(GaitControllerConfig(control_period_s=1.0 / self.rate_hz), p)
        self.controller = GaitController(config)
        self.tuning = ConfigTuning(self, config)  # ros2 param set: taken by the loop between ticks

        self.pub_cmd = self.create_publisher(JointCommand, "joint_commands", STATE_QOS)
        self.pub_state = self.create_publisher(GaitState, "gait/state", STATE_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", DEFAULT_QOS)
        # inputs: the latest value only; a tick acts on the newest state, never on a backlog
        self.create_subscription(JointState, "joint_states", self._on_joints_bytes, LATEST_QOS, raw=True)
        self.create_subscription(Imu, "imu/data", self._on_imu_bytes, LATEST_QOS, raw=True)
        self.create_subscription(ActuatorStatus, "actuator_status", self._on_status, LATEST_QOS)
        estimate_topic = "odom" if self.estimate_source == "odom" else "sim/ground_truth"
        self.create_subscription(Odometry, estimate_topic, self._on_odom_bytes, LATEST_QOS, raw=True)
        if self.estimate_source == "odom":  # the estimator's own verdict on its estimate (50 Hz)
            self.create_subscription(EstimatorStatus, "estimator/status", self._on_estimator_status_bytes,
                                     DEFAULT_QOS, raw=True)
        self.create_subscription(Twist, "cmd_vel", self._on_twist, DEFAULT_QOS)
        self.create_subscription(TwistStamped, "cmd_vel_stamped", self._on_twist_stamped, DEFAULT_QOS)
        self.create_service(SetGait, "gait/set", self._on_set_gait)

        self._joints: JointStateRecord | None = None
        self._joints_new = False
        self._imu: ImuSample | None = None
        self._current_a = np.zeros(N)
        self._odom: OdometryRecord | None = None
        self._odom_rx_s = -math.inf
        self._cmd_vel = (0.0, 0.0)
        self._cmd_rx_s = -math.inf
        self._rejected_joint_states = 0
        self._stale_estimates = 0        # ticks whose latest estimate was stamped too long before
        self._estimate_healthy = True    # estimator/status's last word (healthy, reason)
        self._estimate_health_reason = ""
        self._health_report_due = False  # that word changed and has not been said yet
        self._health_changes = 0         # changes since the last log line about them
        self._health_log_pending = False  # a change not in the log yet
        self._health_logged_wall = -math.inf
        self._last_tick_wall = -math.inf
        self._cmd_vel_warned = (0, 0, 0, 0)  # cmd_vel_counts at the last warning about them
        self._cmd_vel_warned_wall = -math.inf
        self._oldest_estimate_s = 0.0    # the largest such age
        self._index = None
        self._cmd_cdr = JointCommandEncoder(JOINT_NAMES)
        self._decode_joints = JointStateDecoder()
        self._last_state_pub_s = -math.inf
        self._last_reported = None
        # deadline accounting (wall clock): ticks, overruns, receive-to-publish latency
        self.tick_period_s = 1.0 / min(self.rate_hz, state_rate_hz or self.rate_hz)
        self.loop_stats = LoopStats(self.tick_period_s)
        # how old the IMU sample each tick acts on is, against the joint state it answers (the
        # attitude loops' own latency: the core's turning fell with 2.5 ms more of it)
        self.imu_ages = LogHistogram()
        self.idle_collector = IdleCollector()
        self.realtime_line = ""
        self._last_diag_wall = time.monotonic()
        self._initial_requested = False
        if self.initial_gait:
            self.controller.prepare(self.initial_gait)  # requested later from the control loop
        if self.auto_stand or self.initial_gait:
            ok, message = self.controller.request_gait("stand")
            self.get_logger().info(f"start: request stand: {message}")
        self.get_logger().info(f"gait controller up, passive; estimate from {estimate_topic}, "
                               f"at most {self.rate_hz:.0f} ticks/s")
        if not config.balance.roll_controller:
            self.get_logger().warning("roll controller OFF (parameter balance.roll_controller): a "
                                      "sideways push or a roll beyond 2 deg is not corrected")

    # --- callbacks store ---------------------------------------------------------------------
    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_joints_bytes(self, data: bytes) -> None:
        sample = decode_or_deserialize(data, self._decode_joints, JointState, joint_state_fields)
        if sample is None:
            self._rejected_joint_states += 1
            return
        self._on_joints(sample)

    def _on_joints(self, msg: JointStateRecord) -> None:
        if self._index is None or msg.name != self._names:
            try:
                self._index = np.array([list(msg.name).index(j) for j in JOINT_NAMES])
                self._names = msg.name
            except ValueError:
                self._rejected_joint_states += 1
                self._index = None
                return
        if not (len(msg.position) == len(msg.name) == len(msg.velocity)):
            self._rejected_joint_states += 1
            return
        self._joints = msg
        self._joints_new = True
        self._joints_rx_wall = time.perf_counter()

    def _on_imu_bytes(self, data: bytes) -> None:
        sample = decode_or_deserialize(data, decode_imu, Imu, imu_fields)
        if sample is None:
            return
        self._imu = ImuSample(stamp_pair_s(sample.stamp), np.array(sample.orientation_xyzw),
                              np.array(sample.angular_velocity_rad_s),
                              np.array(sample.linear_acceleration_m_s2))

    def _on_status(self, msg: ActuatorStatus) -> None:
        try:
            self._current_a = np.array([msg.current_a[list(msg.name).index(j)] for j in JOINT_NAMES])
        except (ValueError, IndexError):
            pass

    def _on_odom_bytes(self, data: bytes) -> None:
        sample = decode_or_deserialize(data, decode_odometry, Odometry, odometry_fields)
        if sample is None:
            return
        self._odom = sample
        self._odom_rx_s = self._now_s()

    def _on_estimator_status_bytes(self, data: bytes) -> None:
        fields = decode_or_deserialize(data, decode_estimator_health, EstimatorStatus,
                                       estimator_health_fields)
        if fields is None:
            return
        healthy, reason = fields.healthy, fields.health_reason
        if healthy != self._estimate_healthy:
            self._health_report_due = True  # said by the loop after its next tick (report_health)
            self._health_changes += 1       # (counted here: two between ticks are two)
        self._estimate_healthy, self._estimate_health_reason = healthy, reason

    def report_health(self) -> None:
        """Say that the estimator's verdict changed: diagnostics at each change, a log line of
        the verdict at most every HEALTH_LOG_PERIOD_S (the last verdict is always logged, with the
        changes since the line before). From the loop's idle time after a tick, never from the
        callback: the log line and the diagnostics there took 1.0-1.5 ms, and a state arriving
        meanwhile waited for them (docs/BENCHMARKS.md, session 18); a starved estimator's verdict
        can change several times a second. The verdict itself is in effect from the callback on."""
        if self._health_report_due:
            self._health_report_due = False
            self._health_log_pending = True
            self._publish_diagnostics()
            return  # (the log line in another idle slot: each fits in one, the two did not)
        now = time.monotonic()
        if self._health_log_pending and now - self._health_logged_wall >= HEALTH_LOG_PERIOD_S:
            self._log_health(now)

    def _log_health(self, now: float) -> None:
        """The log line of report_health: the verdict now, and the changes since the last line."""
        self._health_logged_wall = now
        self._health_log_pending = False
        changes = (f" ({self._health_changes} changes since the last line)"
                   if self._health_changes > 1 else "")
        self._health_changes = 0
        if self._estimate_healthy:
            self.get_logger().info(f"estimate healthy again: cmd_vel followed{changes}")
        else:
            self.get_logger().warning(f"estimate unhealthy ({self._estimate_health_reason}): "
                                      f"cmd_vel held at zero{changes}")

    def health_report_waiting(self) -> bool:
        """Whether report_health has something to say now."""
        return self._health_report_due or (
            self._health_log_pending
            and time.monotonic() - self._health_logged_wall >= HEALTH_LOG_PERIOD_S)

    def _cmd_vel_count_values(self) -> tuple[int, int, int, int]:
        c = self.controller.cmd_vel_counts
        return c.nonfinite_linear_x, c.nonfinite_angular_z, c.clamped_linear_x, c.clamped_angular_z

    def cmd_vel_warning_due(self) -> bool:
        """Whether the core has not used cmd_vel as given (not finite, or clamped) since the last
        warning, and that was at least CMD_VEL_WARN_PERIOD_S ago."""
        return (self._cmd_vel_count_values() != self._cmd_vel_warned
                and time.monotonic() - self._cmd_vel_warned_wall >= CMD_VEL_WARN_PERIOD_S)

    def warn_cmd_vel(self) -> None:
        """One warning: the ticks since the last one whose cmd_vel was not finite (used as 0) or
        clamped, per axis, and the last command so changed as given. From the loop's idle time
        after a tick, at most every CMD_VEL_WARN_PERIOD_S (a command repeated at 1 kHz would
        otherwise write a line per tick); the counts of the whole run are on diagnostics."""
        values = self._cmd_vel_count_values()
        new = [now - before for now, before in zip(values, self._cmd_vel_warned)]
        self._cmd_vel_warned, self._cmd_vel_warned_wall = values, time.monotonic()
        cfg = self.controller.config
        what = ("linear.x not finite (used as 0)", "angular.z not finite (used as 0)",
                f"linear.x clamped to [{-cfg.max_backward_speed_m_s:g}, {cfg.max_forward_speed_m_s:g}] m/s",
                f"angular.z clamped to [{-cfg.max_yaw_rate_rad_s:g}, {cfg.max_yaw_rate_rad_s:g}] rad/s")
        said = "; ".join(f"{label} in {n} ticks" for label, n in zip(what, new) if n)
        given = self.controller.cmd_vel_counts.last_given
        self.get_logger().warning(f"cmd_vel (linear.x {given[0]:g}, angular.z {given[1]:g}) not used "
                                  f"as given: {said} (cmd_vel_* counts on diagnostics)")

    def _on_twist(self, msg: Twist) -> None:
        self._cmd_vel = (msg.linear.x, msg.angular.z)
        self._cmd_rx_s = self._now_s()

    def _on_twist_stamped(self, msg: TwistStamped) -> None:
        self._on_twist(msg.twist)

    def _on_set_gait(self, request, response):
        response.success, response.message = self.controller.request_gait(request.gait)
        self.get_logger().info(f"gait/set {shown(request.gait)}: {response.message}")
        return response

    # --- conversions ---------------------------------------------------------------------------
    def _measurements(self, msg: JointStateRecord) -> JointMeasurements:
        idx = self._index
        effort = np.array(msg.effort)[idx] if len(msg.effort) == len(msg.name) else np.zeros(N)
        zeros = np.zeros(N)
        return JointMeasurements(stamp_pair_s(msg.stamp), np.array(msg.position)[idx],
                                 np.array(msg.velocity)[idx], effort, self._current_a.copy(),
                                 np.ones(N, dtype=np.uint8), np.zeros(N, dtype=np.uint8),
                                 zeros, zeros, zeros, zeros, np.zeros(N, np.uint32), np.zeros(N, np.uint32))

    def _estimate(self, now_s: float, state_s: float) -> StateEstimate | None:
        """The latest estimate, or None when it was received more than estimate_timeout_s ago
        or is stamped more than that before (or after) the joint state of this tick (an
        estimator running behind delivers on time what it estimated of the past; both stamps are
        on the clock of the robot's sensors)."""
        msg = self._odom
        if msg is None or now_s - self._odom_rx_s > self.estimate_timeout_s:
            return None
        stamp_s = stamp_pair_s(msg.stamp)
        age_s = state_s - stamp_s
        if abs(age_s) > self.estimate_timeout_s:  # (far ahead: from before a clock reset)
            self._stale_estimates += 1
            self._oldest_estimate_s = max(self._oldest_estimate_s, age_s)
            return None
        quat = np.array(msg.orientation_xyzw)
        rot = unit_quat_xyzw_to_matrix(msg.orientation_xyzw)
        # nav_msgs/Odometry: twist in the child (base) frame; StateEstimate wants odom-frame velocity
        v_odom = rot @ np.array(msg.linear_m_s)
        return StateEstimate(stamp_s, np.array(msg.position_m), quat, v_odom,
                             np.array(msg.angular_rad_s), np.full((2, 3), np.nan), np.zeros(2, bool),
                             healthy=self._estimate_healthy)

    # --- the loop --------------------------------------------------------------------------------
    def tick(self) -> None:
        msg = self._joints
        self._joints_new = False
        t0 = time.perf_counter()
        now = self._now_s()
        cmd_vel = self._cmd_vel if now - self._cmd_rx_s <= self.cmd_timeout_s else None
        state_s = stamp_pair_s(msg.stamp)
        if self._imu is not None:
            self.imu_ages.add(max(0.0, state_s - self._imu.stamp_s))
        try:
            command = self.controller.tick(self._measurements(msg), self._imu, self._estimate(now, state_s),
                                           cmd_vel, now_s=state_s)
        except (NabiError, ValueError, np.linalg.LinAlgError) as exc:
            self.get_logger().error(f"controller tick failed: {exc}; requesting passive")
            self.controller.request_gait("passive")
            return
        self.pub_cmd.publish(self._cmd_cdr.encode(  # stamped with the state this command answers
            msg.stamp, command.mode.tolist(), command.position_rad.tolist(),
            command.velocity_rad_s.tolist(), command.effort_nm.tolist(),
            command.kp_nm_per_rad.tolist(), command.kd_nm_s_per_rad.tolist()))
        t1 = time.perf_counter()
        self.loop_stats.tick(t0)
        self.loop_stats.busy(t1 - t0)
        self.loop_stats.latency(t1 - self._joints_rx_wall)
        self._publish_state(state_s)
        if self.initial_gait and not self._initial_requested:
            status = self.controller.state()
            if status.gait == "stand" and status.target_gait == "stand" and status.phase == "balance":
                ok, message = self.controller.request_gait(self.initial_gait)
                self._initial_requested = True
                self.get_logger().info(f"standing: entering {self.initial_gait}: {message}")

    def _publish_state(self, t_s: float) -> None:
        s = self.controller.state()
        key = (s.gait, s.phase, s.last_event, s.event_count, s.fault)
        # (a clock that went back, as after sim/reset, publishes at once rather than waiting
        # for the old time to come round again)
        if key == self._last_reported and 0.0 <= t_s - self._last_state_pub_s < 1.0 / self.state_rate_hz:
            return
        if s.fault and (self._last_reported is None or not self._last_reported[4]):
            self.get_logger().warning(f"damping: {s.fault_reason}")
            self._publish_diagnostics()
        self._last_reported = key
        self._last_state_pub_s = t_s
        self.pub_state.publish(encode_gait_state(  # (from the tick: rclpy's message took 0.2 ms)
            split_stamp(t_s), s.gait, s.phase, s.last_event, split_stamp(s.last_event_stamp_s),
            s.event_count, (float(s.cmd_vel[0]), 0.0, 0.0), (0.0, 0.0, float(s.cmd_vel[1])),
            s.fault, s.fault_reason, yaw_rate_rad_s=float(s.yaw_rate_rad_s),
            hop_yaw_rate_rad_s=float(s.hop_yaw_rate_rad_s)))

    def _publish_diagnostics(self) -> None:
        s = self.controller.state()
        busy = self.loop_stats.busy_times  # the ticks' compute time, the whole run
        values = (("gait", s.gait), ("phase", s.phase), ("fault", s.fault_reason),
                  ("tick_us_p50", f"{busy.percentile_s(50) * 1e6:.0f}"),
                  ("tick_us_p99", f"{busy.percentile_s(99) * 1e6:.0f}"),
                  ("rejected_joint_states", self._rejected_joint_states),
                  ("stale_estimates", self._stale_estimates),
                  ("oldest_estimate_ms", f"{self._oldest_estimate_s * 1e3:.1f}"),
                  ("imu_age_ms_p50", f"{self.imu_ages.percentile_s(50) * 1e3:.3f}"),
                  ("imu_age_ms_p99", f"{self.imu_ages.percentile_s(99) * 1e3:.3f}"),
                  ("imu_age_ms_max", f"{self.imu_ages.max_s * 1e3:.3f}"),
                  ("estimate_healthy", str(self._estimate_healthy)),
                  ("estimate_health_reason", self._estimate_health_reason),
                  ("unhealthy_estimate_ticks", self.controller.unhealthy_estimate_ticks),
                  *zip(("cmd_vel_nonfinite_linear_x_ticks", "cmd_vel_nonfinite_angular_z_ticks",
                        "cmd_vel_clamped_linear_x_ticks", "cmd_vel_clamped_angular_z_ticks"),
                       self._cmd_vel_count_values()),
                  ("roll_controller", "on" if self.controller.config.balance.roll_controller else "OFF"),
                  ("parameter_changes", self.tuning.changes),
                  ("last_parameter_change", self.tuning.last_change),
                  ("realtime", self.realtime_line), ("gc_collections", self.idle_collector.collections),
                  ("gc_longest_ms", f"{self.idle_collector.longest_s * 1e3:.3f}"),
                  *self.loop_stats.values().items())
        message = f"damping: {s.fault_reason}" if s.fault else f"{s.gait}/{s.phase}"
        if not self._estimate_healthy:
            message += f"; estimate unhealthy ({self._estimate_health_reason}): cmd_vel held at zero"
        status = diagnostic_status(
            DiagnosticStatus.WARN if s.fault or not self._estimate_healthy else DiagnosticStatus.OK,
            f"{self.get_name()}: gait controller", message, "nabi2", values)
        self.pub_diag.publish(node_array_bytes(self, [status]))

    def apply_tuning(self) -> None:
        """The configuration the parameters set since the last tick make, in effect from the
        next tick on; said in the log and on diagnostics."""
        if self.tuning.apply(self.controller.reconfigure, self.get_logger(), "tick"):
            self._publish_diagnostics()

    def close(self) -> None:
        """The estimator's last verdict and the last cmd_vel not used as given into the log if
        they are not there yet, and the whole run's diagnostics once more, as the node stops."""
        if self._health_log_pending:
            self._log_health(time.monotonic())
        if self._cmd_vel_count_values() != self._cmd_vel_warned:
            self.warn_cmd_vel()
        publish_final(self._publish_diagnostics)

    def run(self, executor) -> int:
        """Tick on each new joint state at most control_rate_hz apart in the states' own time
        (so a lockstep simulator gets every state answered, and a 2 kHz bus a 1 kHz controller)."""
        min_period = 1.0 / self.rate_hz
        last_tick_stamp = -math.inf
        while running():
            executor.spin_once(timeout_sec=0.05)
            if self.tuning.waiting():
                self.apply_tuning()  # (between two ticks)
            if self._joints_new:
                t = stamp_pair_s(self._joints.stamp)
                if t - last_tick_stamp >= 0.9 * min_period or t < last_tick_stamp:  # reset: time went back
                    last_tick_stamp = t
                    self.tick()
                    self._last_tick_wall = time.monotonic()
                    # the idle time until the next state is due: the diagnostics' turn (once a
                    # second, or the estimator's verdict changed), then the garbage collector's
                    if self.health_report_waiting():
                        self._last_diag_wall = time.monotonic()
                        self.report_health()
                    elif self.cmd_vel_warning_due():
                        self.warn_cmd_vel()
                    elif time.monotonic() - self._last_diag_wall > 1.0:
                        self._last_diag_wall = time.monotonic()
                        self._publish_diagnostics()
                    self.idle_collector.maybe_collect(
                        self.tick_period_s - (time.perf_counter() - self._joints_rx_wall) - 0.0002)
                else:
                    self._joints_new = False
            elif self.health_report_waiting() and time.monotonic() - self._last_tick_wall > 0.1:
                # (no states flowing: said without waiting for a tick)
                self._last_diag_wall = time.monotonic()
                self.report_health()
            elif time.monotonic() - self._last_diag_wall > 1.5:  # no states: diagnostics anyway
                self._last_diag_wall = time.monotonic()
                self._publish_diagnostics()
        return 0


def main(args=None) -> int:
    return run_node(GaitControllerNode, "gait_controller", args)


if __name__ == "__main__":
    sys.exit(main())
