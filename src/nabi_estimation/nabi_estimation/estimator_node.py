"""estimator_node: the EKF (or the kinematic baseline) over imu/data and joint_states. Thin.

Every kind is run through one interface (`nabi_estimation.core.estimator.Estimator`, built by
`kinds.make_estimator`): the node does not ask which kind it runs.

Callbacks store: IMU samples go into a queue, joint states into a history (1 s). The
loop runs one filter step per IMU sample, in order, with the joint state of that sample's time
(the newest stamped at or before it: a process that falls behind still fuses each IMU sample
with the legs as they were then, not as they are now) and the contact decision
(proprioceptive ContactDetector, or sim/contacts for tests). A node further behind than
`max_lag_s` catches up instead of working through its backlog one step per sample: the pending
samples are fused in batches (`merge_imu_samples`: one prediction over the batch's interval with
its mean rate and specific force, then one update), so that an estimate of the newest instant
comes out after a few steps, not seconds later (starved in a HIL run, a node that stepped every
sample fell 2.9 s behind; a controller acting on that is acting on the past). It publishes
`odom` (nav_msgs/Odometry, odom -> base_link, twist in base_link, with covariances), `contacts`
(nabi_msgs/FootContact) and `estimator/status`, plus diagnostics. A divergence (NaN, covariance
blow-up, gated innovations) is reset inside the filter; the node says so on diagnostics and
publishes nothing for that sample. The per-sample traffic (imu/data and joint_states in, odom and
contacts out) is decoded and encoded by nabi_ros.cdr instead of rclpy's message conversion.

It is also the graph's robot state publisher (what robot_state_publisher is on other ROS robots):
`robot_description` (std_msgs/String, the URDF generated from the MJCF, latched), `/tf_static`
(the sites: base_link -> imu, the tibias -> front_foot / back_foot) and, at `tf_rate_hz`, `/tf`
with odom -> base_link from the estimate (its stamp) and each joint's frame from the joint state
that estimate fused (nabi_model.frames: pinocchio's forward kinematics; that joint state's
stamp, at most a joint-state period before the estimate's): from the node that already holds
both, so that no other process has to read the 1 kHz joint states.
"""
from __future__ import annotations

import math
import sys
import time
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from nabi_model.frames import LinkFrames
from nabi_model.kinematics import LegKinematics
from nabi_model.model import load_pinocchio
from nabi_model.names import JOINT_NAMES, LEG_NAMES
from nabi_model.realtime import IdleCollector, LogHistogram, LoopStats
from nabi_model.robot_interface import ImuSample
from nabi_msgs.msg import EstimatorStatus, FootContact
from nabi_ros import (decode_or_deserialize, imu_fields, joint_state_fields, publish_final,
                      run_node, running, stamp_pair_s, take_messages)
from nabi_ros.qos import (DEFAULT_QOS, DESCRIPTION_QOS, ESTIMATE_QOS, ESTIMATOR_IMU_QOS,
                          ESTIMATOR_JOINT_QOS, TF_QOS, TF_STATIC_QOS)
from nabi_ros.parameters import ConfigTuning, config_from_parameters, config_parameters, declare_parameters
from nabi_ros.cdr import (FootContactEncoder, OdometryEncoder, TransformsEncoder, encode_estimator_status,
                          split_stamp)
from nabi_ros.cdr_decode import JointStateDecoder, decode_imu
from nabi_ros.diagnostics import array_bytes, status as diagnostic_status

from nabi_estimation.core.contact import ContactDetector
from nabi_estimation.core.ekf import NOISE_MODELS, EkfConfig, noise_model
from nabi_estimation.core.foot_kinematics import FootKinematics
from nabi_estimation.core.kinds import ESTIMATORS, make_estimator
from nabi_estimation.core.so3 import quat_xyzw_to_matrix



class EstimatorNode(Node):
    NODE_PARAMS = {
        # name: (default, description, range or choices) -- nabi_ros.parameters
        "estimator": ("ekf", "ekf (Bloesch 2012, chapter 4.5), invariant_ekf (Hartley et al. 2020, "
                             "on the same inputs) or kinematic (4.6)", tuple(ESTIMATORS)),
        "contact_source": ("proprioception", "proprioception (ContactDetector) or ground_truth "
                                             "(sim/contacts)", ("proprioception", "ground_truth")),
        "status_rate_hz": (50.0, "estimator/status rate [Hz]", (1.0, 1000.0)),
        "joint_timeout_s": (0.05, "older joint states: no foot update [s]", (0.001, 1.0)),
        "imu_rate_hz": (400.0, "the IMU's sample rate, the period of this node's deadline "
                               "accounting [Hz]", (10.0, 2000.0)),
        "max_lag_s": (0.01, "a backlog of IMU samples longer than this is fused in batches until "
                            "the node has caught up [s]", (0.0, 1.0)),
        "max_batch_s": (0.02, "the longest interval one catch-up step fuses [s] (below the "
                              "filter's IMU gap limit, 0.05 s)", (0.0, 0.045)),
        "noise_model": ("robot", "the defaults of the ekf.* parameters: robot (EkfConfig's, with "
                                 "margins for the real machine) or simulator (the simulator's own: "
                                 "its IMU, its exact kinematics; nabi_estimation.core.ekf."
                                 "SIMULATOR_NOISE)", NOISE_MODELS),
        "tf_rate_hz": (50.0, "rate of /tf (odom -> base_link and the joint frames, from the estimate "
                             "and the joint state it fused) [Hz]; 0: no /tf", (0.0, 1000.0)),
    }

    # the filters' configuration (nabi_estimation.core.ekf.EkfConfig: noises, gates, limits),
    # its defaults those of noise_model (shown here: robot's); the tunable ones settable while it runs
    PARAMS = {**NODE_PARAMS, **config_parameters(EkfConfig(), "ekf.")}

    def __init__(self, **node_kwargs):
        super().__init__("estimator", **node_kwargs)
        p = declare_parameters(self, self.NODE_PARAMS)
        base = noise_model(p["noise_model"])  # ConfigError: a NabiError
        p.update(declare_parameters(self, config_parameters(base, "ekf.")))
        config = config_from_parameters(base, p, "ekf.")
        self.kind = p["estimator"]
        self.contact_source = p["contact_source"]
        self.status_rate_hz = p["status_rate_hz"]
        self.joint_timeout_s = p["joint_timeout_s"]
        imu_rate_hz = p["imu_rate_hz"]
        self.max_lag_s = p["max_lag_s"]
        self.max_batch_s = p["max_batch_s"]
        self.noise_model = p["noise_model"]
        self._tf_period_s = 1.0 / p["tf_rate_hz"] if p["tf_rate_hz"] > 0.0 else math.inf
        kinematics = LegKinematics(load_pinocchio())
        # one pinocchio pass per sample, shared by the contact detector and the filter (both
        # evaluate the feet at the same joint angles)
        feet = FootKinematics(kinematics)
        self.filter = make_estimator(self.kind, kinematics, config, foot_kinematics=feet)
        self.detector = ContactDetector(kinematics, foot_kinematics=feet)
        self._frames = LinkFrames(load_pinocchio())
        self.tuning = ConfigTuning(self, config, "ekf.")  # ros2 param set: taken between steps

        self.pub_odom = self.create_publisher(Odometry, "odom", ESTIMATE_QOS)
        self.pub_contacts = self.create_publisher(FootContact, "contacts", ESTIMATE_QOS)
        self.pub_status = self.create_publisher(EstimatorStatus, "estimator/status", DEFAULT_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", DEFAULT_QOS)
        self.pub_tf = self.create_publisher(TFMessage, "/tf", TF_QOS)
        self._publish_robot_description()
        # raw: the per-sample traffic is decoded and encoded by nabi_ros.cdr, not by rclpy
        self._imu_sub = self.create_subscription(Imu, "imu/data", self._on_imu_bytes,
                                                 ESTIMATOR_IMU_QOS, raw=True)
        self._joint_sub = self.create_subscription(JointState, "joint_states", self._on_joints_bytes,
                                                   ESTIMATOR_JOINT_QOS, raw=True)
        if self.contact_source == "ground_truth":
            self.create_subscription(FootContact, "sim/contacts", self._on_true_contacts, ESTIMATE_QOS)

        self._imu_queue: deque = deque(maxlen=800)
        # (stamp_s, q, qd, tau) in JOINT_NAMES order, stamps increasing
        self._joint_history: deque = deque(maxlen=2000)
        self._q = None
        self._qd = None
        self._tau = None
        self._joint_stamp_s = -math.inf
        self._index = None
        self._names = None
        self._joints_used = None
        self._true_contact = None
        self._initialized = False
        self._resets_reported = 0
        self._step_times = LogHistogram()
        self._last_step_s = 0.0
        self._last_status_s = -math.inf
        self._last_fused_s = 0.0  # stamp of the newest sample fused (the final diagnostics')
        self._dropped_imu = 0
        self._batch_steps = 0     # catch-up steps, each of more than one sample
        self._batched_imu = 0     # the samples they fused
        self._largest_batch = 0
        self._imu_period_s = 1.0 / imu_rate_hz
        # deadline accounting (wall clock): a tick per fused IMU sample, latency receive-to-odom
        self.loop_stats = LoopStats(1.0 / imu_rate_hz)
        self.idle_collector = IdleCollector()
        self.realtime_line = ""
        self._imu_rx_wall = deque(maxlen=800)
        self._odom_cdr = OdometryEncoder("odom", "base_link")
        self._decode_joints = JointStateDecoder()
        self._twist_cov = np.zeros((6, 6))
        self._twist_cov[3:, 3:] = np.diag([1e-4] * 3)  # the gyro's rate (not estimated)
        self._contacts_cdr = FootContactEncoder(LEG_NAMES, self.contact_source)
        self._tf_cdr = TransformsEncoder([("odom", "base_link"), *self._frames.joint_frames])
        self._last_tf_s = -math.inf
        self._health_reason = ""
        self.get_logger().info(f"{self.kind} estimator, contacts from {self.contact_source}"
                               + (", flat ground" if self.filter.flat_ground else ""))

    # --- callbacks store ---------------------------------------------------------------------
    def _on_imu_bytes(self, data: bytes) -> None:
        sample = decode_or_deserialize(data, decode_imu, Imu, imu_fields)
        if sample is None:
            return
        if len(self._imu_queue) == self._imu_queue.maxlen:
            self._dropped_imu += 1
        self._imu_queue.append(ImuSample(stamp_pair_s(sample.stamp), np.array(sample.orientation_xyzw),
                                         np.array(sample.angular_velocity_rad_s),
                                         np.array(sample.linear_acceleration_m_s2)))
        self._imu_rx_wall.append(time.perf_counter())

    def _on_joints_bytes(self, data: bytes) -> None:
        sample = decode_or_deserialize(data, self._decode_joints, JointState, joint_state_fields)
        if sample is None:
            return
        names, position, velocity, effort = sample.name, sample.position, sample.velocity, sample.effort
        if names != self._names:  # (the same names in every message: looked up once)
            try:
                self._index = [names.index(j) for j in JOINT_NAMES]
            except ValueError:
                return
            self._names = names
        if len(position) != len(names) or len(velocity) != len(names):
            return
        stamp_s = stamp_pair_s(sample.stamp)
        history = self._joint_history
        if history and stamp_s < history[-1][0]:
            history.clear()  # time went back: a simulator reset
        elif history and stamp_s == history[-1][0]:
            history.pop()  # the same instant again: the newer message wins
        # kept as received; only the state an IMU sample uses becomes arrays (_use_joints_at)
        history.append((stamp_s, self._index, position, velocity,
                        effort if len(effort) == len(names) else None))

    def _use_joints_at(self, t_s: float) -> None:
        """The joint state for an IMU sample stamped t_s: the newest at or before it, else
        (the sample is older than the whole history) the oldest held."""
        history = self._joint_history
        chosen = history[0]
        for sample in reversed(history):
            if sample[0] <= t_s + 1e-9:
                chosen = sample
                break
        if chosen is self._joints_used:
            return
        self._joints_used = chosen
        stamp_s, idx, position, velocity, effort = chosen
        self._joint_stamp_s = stamp_s
        self._q = np.array(position)[idx]
        self._qd = np.array(velocity)[idx]
        self._tau = np.array(effort)[idx] if effort is not None else np.zeros(len(idx))

    def _on_true_contacts(self, msg: FootContact) -> None:
        self._true_contact = np.array(msg.in_contact, dtype=bool)

    # --- the loop ------------------------------------------------------------------------------
    def process(self) -> None:
        while self._imu_queue and self._joint_history:
            n = self.batch_size(len(self._imu_queue))
            if n == 1:
                imu = self._imu_queue.popleft()
                rx_wall = self._imu_rx_wall.popleft()
            else:
                batch = [self._imu_queue.popleft() for _ in range(n)]
                rx_wall = self._imu_rx_wall.popleft()  # the oldest: the lag is its wait
                for _ in range(n - 1):
                    self._imu_rx_wall.popleft()
                imu = merge_imu_samples(batch)
                self._batch_steps += 1
                self._batched_imu += n
                self._largest_batch = max(self._largest_batch, n)
            self._use_joints_at(imu.stamp_s)
            self._last_fused_s = imu.stamp_s
            started = time.perf_counter()
            self.loop_stats.tick(started)
            published = self._step(imu)
            done = time.perf_counter()
            self.loop_stats.busy(done - started)
            if published:
                self.loop_stats.latency(done - rx_wall)

    def batch_size(self, pending: int) -> int:
        """How many of `pending` queued IMU samples the next step fuses: 1 while the backlog
        is within max_lag_s; beyond it, enough per step that the backlog is worked off in about
        max_lag_s worth of steps, at most max_batch_s of samples per step."""
        period = self._imu_period_s
        lag_samples = max(1, int(self.max_lag_s / period + 1e-9))
        if pending <= lag_samples:
            return 1
        most = max(1, int(self.max_batch_s / period + 1e-9))
        return min(pending, most, -(-pending // lag_samples))

    def _contact(self, imu: ImuSample) -> tuple[np.ndarray, np.ndarray]:
        """The feet's contacts for this sample. With a filter running, the detector's foot-speed
        test gets the filter's velocity and attitude (the estimate before this sample), as in
        bench_estimator's replay: a foot moving through the air is not standing however the
        leg's torques read. Without it, the legs' flight torques (the actuators' PD pulling
        them in) read as 20-30 N of normal force for a few milliseconds: in a wall-clock
        pronking run the detector saw contact during 19 % of the flight time, and each false
        touchdown anchored the feet in the air and put odom's height up to 0.2 m below the
        truth by the landing."""
        if self.contact_source == "ground_truth" and self._true_contact is not None:
            return self._true_contact, np.full(len(LEG_NAMES), math.nan)
        motion = self.filter.contact_motion() if self._initialized else None
        if motion is not None:
            R_WB, v_W = motion
            est = self.detector.update(imu.stamp_s, self._q, self._qd, self._tau,
                                       R_WB=R_WB, v_base_world_m_s=v_W,
                                       omega_base_rad_s=imu.angular_velocity_rad_s)
        else:
            est = self.detector.update(imu.stamp_s, self._q, self._qd, self._tau,
                                       R_WB=quat_xyzw_to_matrix(imu.orientation_xyzw))
        return est.in_contact, est.normal_force_n

    def _step(self, imu: ImuSample) -> bool:
        """One filter step; True if an estimate was published."""
        t0 = time.perf_counter()
        contact, force = self._contact(imu)
        fresh = imu.stamp_s - self._joint_stamp_s <= self.joint_timeout_s
        if not self._initialized:
            self.filter.initialize_from_imu(imu, self._q, contact, foot_height_m=0.02)
            self._initialized = True
            return False
        healthy = self.filter.step_imu(imu, self._q, self._qd, contact, joints_fresh=fresh)
        self._last_step_s = time.perf_counter() - t0
        self._step_times.add(self._last_step_s)
        if self.filter.reset_count != self._resets_reported:
            self._resets_reported = self.filter.reset_count
            self.get_logger().warning(f"estimator reset: {self.filter.last_reset_reason}")
            self._publish_diagnostics(imu.stamp_s)
        if not healthy:
            return False
        estimate = self.filter.estimate()
        if not (np.all(np.isfinite(estimate.position_odom_m))
                and np.all(np.isfinite(estimate.linear_velocity_odom_m_s))):
            return False
        self._publish(imu, estimate, contact, force)
        return True

    def _publish(self, imu: ImuSample, estimate, contact, force) -> None:
        stamp = split_stamp(imu.stamp_s)
        R = quat_xyzw_to_matrix(estimate.orientation_odom_xyzw)
        v_B = R.T @ estimate.linear_velocity_odom_m_s  # nav_msgs/Odometry: twist in the child frame
        pose_cov = twist_cov = None
        covariance = self.filter.pose_velocity_covariance()
        if covariance is not None:
            pose, P_vv = covariance
            twist = self._twist_cov
            twist[:3, :3] = R.T @ P_vv @ R  # the twist is in the child frame, as v_B
            pose_cov, twist_cov = pose.ravel().tolist(), twist.ravel().tolist()
        self.pub_odom.publish(self._odom_cdr.encode(
            stamp, estimate.position_odom_m.tolist(), estimate.orientation_odom_xyzw.tolist(),
            v_B.tolist(), estimate.angular_velocity_base_rad_s.tolist(), pose_cov, twist_cov))
        if imu.stamp_s - self._last_tf_s >= self._tf_period_s and np.all(np.isfinite(self._q)):
            self._last_tf_s = imu.stamp_s
            # the base at the estimate's instant, each joint frame at its joint state's
            translations, rotations = self._frames.joint_transforms(self._q)
            joints_stamp = split_stamp(self._joint_stamp_s)
            self.pub_tf.publish(self._tf_cdr.encode(
                [stamp] + [joints_stamp] * len(translations),
                [estimate.position_odom_m.tolist(), *translations],
                [estimate.orientation_odom_xyzw.tolist(), *rotations]))
        in_contact = [bool(v) for v in contact]
        self.pub_contacts.publish(self._contacts_cdr.encode(
            stamp, in_contact, [1.0 if v else 0.0 for v in in_contact], [float(f) for f in force]))
        if imu.stamp_s - self._last_status_s >= 1.0 / self.status_rate_hz:
            self._last_status_s = imu.stamp_s
            self._publish_status(imu.stamp_s, contact)

    def _publish_robot_description(self) -> None:
        """robot_description and /tf_static, once: both latched (transient local), so that a
        viewer or recorder that comes later gets them."""
        from nabi_model.urdf import urdf_path
        self.pub_description = self.create_publisher(String, "robot_description", DESCRIPTION_QOS)
        self.pub_description.publish(String(data=urdf_path().read_text()))
        self.pub_tf_static = self.create_publisher(TFMessage, "/tf_static", TF_STATIC_QOS)
        fixed = self._frames.fixed_frames
        self.pub_tf_static.publish(TransformsEncoder(fixed).encode(
            [(0, 0)] * len(fixed), *self._frames.fixed_transforms()))

    def _publish_status(self, t_s: float, contact) -> None:
        report = self.filter.report()
        if bool(report.health_reason) != bool(self._health_reason):  # said when it turns, not 50 times a second
            if report.health_reason:
                self.get_logger().warning(f"estimate unhealthy: {report.health_reason}")
            else:
                self.get_logger().info("estimate healthy again")
            self._health_reason = report.health_reason
            self._publish_diagnostics(t_s)
        self._health_reason = report.health_reason  # (the reason's figures move while it holds)
        self.pub_status.publish(encode_estimator_status(  # (rclpy's message: 0.4 ms at 50 Hz)
            split_stamp(t_s), self.kind, foot_name=list(LEG_NAMES),
            foot_in_contact=[bool(v) for v in contact], step_time_us=self._last_step_s * 1e6,
            **report._asdict()))
        if int(t_s) != int(self._last_status_s - 1.0 / self.status_rate_hz):
            self._publish_diagnostics(t_s)

    def _publish_diagnostics(self, t_s: float) -> None:
        steps = self._step_times  # the whole run's
        values = {"estimator": self.kind, "step_us_p50": f"{steps.percentile_s(50) * 1e6:.0f}",
                  "step_us_p99": f"{steps.percentile_s(99) * 1e6:.0f}", "dropped_imu": str(self._dropped_imu),
                  "catch_up_steps": str(self._batch_steps), "catch_up_samples": str(self._batched_imu),
                  "largest_catch_up": str(self._largest_batch),
                  "realtime": self.realtime_line, "gc_collections": str(self.idle_collector.collections),
                  "gc_longest_ms": f"{self.idle_collector.longest_s * 1e3:.3f}",
                  "parameter_changes": str(self.tuning.changes),
                  "last_parameter_change": self.tuning.last_change, **self.loop_stats.values()}
        level = DiagnosticStatus.OK
        message = "running"
        values.update(self.filter.diagnostic_values())
        if self.filter.reset_count:
            level, message = DiagnosticStatus.WARN, f"reset: {self.filter.last_reset_reason}"
        if self.filter.health_reason:
            level, message = DiagnosticStatus.WARN, f"unhealthy: {self.filter.health_reason}"
        status = diagnostic_status(level, f"{self.get_name()}: estimator", message, "nabi2", values)
        self.pub_diag.publish(array_bytes(t_s, [status]))

    def drain(self, most: int = 2000) -> int:
        """Take every IMU and joint message the middleware holds (at most `most`) straight
        from the subscriptions, so that a backlog shows in the node's own queue, where
        process() catches it up in batches. Through the executor alone (one take per event) the
        node read the oldest of a full subscription history for whole wall-clock runs: its odom
        came out 2 s (the history's 800 IMU samples) behind the truth, every sample in order, and
        nothing said so. Returns how many it took."""
        taken = 0
        for sub, callback in ((self._imu_sub, self._on_imu_bytes),
                              (self._joint_sub, self._on_joints_bytes)):
            for data in take_messages(sub, most - taken):
                callback(data)
                taken += 1
        return taken

    def apply_tuning(self) -> None:
        """The filter's configuration the parameters set since the last step make, in effect
        from the next step on; said in the log and on diagnostics. (The kinematic baseline has
        no filter: the values are kept for nothing.)"""
        if self.tuning.apply(self.filter.reconfigure, self.get_logger(), "step"):
            self._publish_diagnostics(self._last_fused_s)

    def close(self) -> None:
        """The whole run's diagnostics once more, as the node stops."""
        publish_final(lambda: self._publish_diagnostics(self._last_fused_s))

    def run(self, executor) -> int:
        while running():
            executor.spin_once(timeout_sec=0.05)
            if self.tuning.waiting():
                self.apply_tuning()  # (between two filter steps)
            self.drain()
            self.process()
            # the queue is empty: the next sample is most of a period away
            self.idle_collector.maybe_collect(0.5 * self.loop_stats.period_s)
        return 0


def merge_imu_samples(samples: list[ImuSample]) -> ImuSample:
    """One sample standing for consecutive samples: the last one's stamp and attitude, the mean
    rate and specific force. The filter's prediction over the batch's interval with the means is
    the integral of the samples to first order (the velocity gains the mean specific force times
    the interval, eq 4.49), at the cost of one step."""
    n = len(samples)
    last = samples[-1]
    gyro = sum(s.angular_velocity_rad_s for s in samples) / n
    accel = sum(s.linear_acceleration_m_s2 for s in samples) / n
    return ImuSample(last.stamp_s, last.orientation_xyzw, gyro, accel)


def main(args=None) -> int:
    return run_node(EstimatorNode, "estimator_node", args)


if __name__ == "__main__":
    sys.exit(main())
