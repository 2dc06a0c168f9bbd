"""Graph test: `scripts/nabi sim` and `scripts/nabi hil` offer the rest of the graph the same robot.

The same short scenario through both -- the graph up, the robot left unarmed, so it drops from
the stand keyframe into damping and comes to rest on the ground -- watched by one rclpy probe:
the same topics with the same types, the same publisher QoS (reliability and durability: a
publisher's history depth is not visible to other participants, so it is not compared),
frames, joint names, units and message shapes, the same truth for a 3D viewer (on /tf
world -> base_link_truth, the ground truth of the same stamp; on /tf_static world -> odom, the
identity); and the same resting pose of the true
base and joints within a stated tolerance (0.03 m base height, 0.1 rad roll and pitch, 0.25 rad
per joint: in `hil` the actuators are unpowered for the second or so before the managers have
programmed damping, in `sim` they damp from the first step, so the fall itself differs).
Each graph runs in a DDS domain of its own; every process started is stopped by process group.
"""
from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from nabi_testing import require

rclpy = require("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from nabi_model.names import JOINT_NAMES, leg_joint_names  # noqa: E402
from nabi_msgs.msg import ActuatorStatus, GaitState, JointCommand  # noqa: E402
from nabi_ros.qos import TF_QOS, TF_STATIC_QOS  # noqa: E402

from nabi_testing.graph_processes import claim_domain, isolated_env

pytestmark = pytest.mark.timeout(600)
ROOT = Path(__file__).resolve().parents[1]
TOPICS = {"joint_states": JointState, "imu/data": Imu, "actuator_status": ActuatorStatus,
          "hw/front/applied_command": JointCommand, "hw/back/applied_command": JointCommand,
          "odom": Odometry, "gait/state": GaitState, "sim/ground_truth": Odometry,
          "diagnostics": DiagnosticArray}
SHARED_QOS = ("joint_states", "imu/data", "actuator_status", "hw/front/applied_command",
              "hw/back/applied_command", "odom", "gait/state", "diagnostics")
"""Topics whose publishers must offer the same QoS (sim/ground_truth is the fixture's own)."""
STATIC_LISTENER_QOS = QoSProfile(depth=100, reliability=TF_STATIC_QOS.reliability,
                                 durability=TF_STATIC_QOS.durability)


def t_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Probe:
    def __init__(self, domain: int):
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("equivalence_probe", context=self.context)
        self.last: dict[str, object] = {}
        self.count: dict[str, int] = {t: 0 for t in TOPICS}
        self.subscriptions = {topic: self.node.create_subscription(kind, topic, lambda m, t=topic: self._on(t, m), 10)
                              for topic, kind in TOPICS.items()}
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.truth: list[tuple[float, float]] = []
        # the truth on /tf (global topics, as a viewer reads them) and the ground truth by stamp
        self.truth_tf: list = []  # (stamp in ns, geometry_msgs/Transform)
        self.truth_frame_ids: set[str] = set()
        self.static: dict[tuple[str, str], object] = {}
        self.truth_by_stamp: dict[int, object] = {}  # stamp in ns -> geometry_msgs/Pose
        self.node.create_subscription(TFMessage, "/tf", self._on_tf, TF_QOS)
        # /tf_static as tf2's static listener reads it: a publisher's latched message each, kept
        # (TF_STATIC_QOS is a publisher's, depth 1: a reader of that depth kept only the last of
        # the estimator's and the simulator's when both arrived before the probe took one)
        self.node.create_subscription(TFMessage, "/tf_static", self._on_tf_static, STATIC_LISTENER_QOS)

    def _on_tf(self, msg):
        for t in msg.transforms:
            if t.child_frame_id == "base_link_truth":
                self.truth_tf.append((t_ns(t.header.stamp), t.transform))
                self.truth_frame_ids.add(t.header.frame_id)

    def _on_tf_static(self, msg):
        self.static.update({(t.header.frame_id, t.child_frame_id): t for t in msg.transforms})

    def _on(self, topic, msg):
        self.last[topic] = msg
        self.count[topic] += 1
        if topic == "sim/ground_truth":
            self.truth.append((time.monotonic(), msg.twist.twist.linear.z))
            self.truth_by_stamp[t_ns(msg.header.stamp)] = msg.pose.pose

    def spin_until(self, condition, timeout_s: float, what: str, proc=None) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            assert proc is None or proc.poll() is None, f"the graph ended while waiting for {what}"
            assert time.monotonic() < deadline, (f"timed out waiting for {what}: {self.count}, "
                                                 f"{len(self.truth_tf)} truth frames on /tf, "
                                                 f"static {sorted(self.static)}")
            self.executor.spin_once(timeout_sec=0.05)

    def resting(self) -> bool:
        """Every topic heard, and the true base still (|vz| < 0.01 m/s) for the last 1.5 s."""
        if any(self.count[t] == 0 for t in TOPICS) or not self.truth_tf or ("world", "odom") not in self.static:
            return False
        now = time.monotonic()
        recent = [vz for t, vz in self.truth if now - t < 1.5]
        return (len(self.truth) > 10 and self.truth[0][0] < now - 1.5 and bool(recent)
                and max(abs(v) for v in recent) < 0.01)

    def watch_truth(self) -> None:
        """From now on only /tf and the ground truth, afresh: a probe that takes every topic
        falls behind its 1 kHz ones on a loaded machine and loses most of those two."""
        for topic, subscription in self.subscriptions.items():
            if topic != "sim/ground_truth":
                self.node.destroy_subscription(subscription)
        self.truth_tf, self.truth_by_stamp = [], {}

    def truth_pairs(self, max_gap_ns: int = 20_000_000) -> list[tuple]:
        """(gap in ns, the truth frame's Transform, the Pose of the ground truth nearest its
        stamp) for each truth frame with a ground truth at most max_gap_ns away."""
        stamps = np.array(sorted(self.truth_by_stamp), dtype=np.int64)
        pairs = []
        for stamp, transform in self.truth_tf if stamps.size else ():
            nearest = int(stamps[np.argmin(np.abs(stamps - stamp))])
            if abs(nearest - stamp) <= max_gap_ns:
                pairs.append((abs(nearest - stamp), transform, self.truth_by_stamp[nearest]))
        return pairs

    def qos(self) -> dict[str, tuple]:
        out = {}
        for topic in SHARED_QOS:
            infos = [i for i in self.node.get_publishers_info_by_topic(f"/{topic}")
                     if i.node_name != "nabi_supervisor"]
            out[topic] = sorted({(int(i.qos_profile.reliability), int(i.qos_profile.durability),
                                  int(i.qos_profile.history), i.qos_profile.depth) for i in infos})
        return out

    def types(self) -> dict[str, list[str]]:
        return {name.lstrip("/"): kinds for name, kinds in self.node.get_topic_names_and_types()
                if name.lstrip("/") in TOPICS}

    def close(self):
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def run_graph(command: list[str], domain: int, tmp_path: Path) -> dict:
    env = isolated_env(domain)
    log = open(tmp_path / f"graph_{domain}.log", "w")
    proc = subprocess.Popen([sys.executable, "-m", *command], env=env, cwd=ROOT,
                            start_new_session=True, stdout=log, stderr=subprocess.STDOUT)
    probe = Probe(domain)
    try:
        probe.spin_until(probe.resting, 240.0, "every topic and the robot at rest", proc)
        # a moment more, so that every slow topic has a fresh sample of the resting robot
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            probe.executor.spin_once(timeout_sec=0.05)
        out = {"last": dict(probe.last), "qos": probe.qos(), "types": probe.types(),
               "static": dict(probe.static)}
        # the resting robot's truth on /tf beside its ground truth
        probe.watch_truth()
        probe.spin_until(lambda: len(probe.truth_pairs()) >= 5, 120.0,
                         "truth frames on /tf beside a ground truth", proc)
        out["truth_pairs"] = probe.truth_pairs()
        out["truth_frame_ids"] = probe.truth_frame_ids
    finally:
        probe.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        log.close()
    out["log"] = (tmp_path / f"graph_{domain}.log").read_text()
    return out


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("equivalence")
    config = tmp / "config"
    shutil.copytree(ROOT / "src" / "nabi_bringup" / "config", config)
    controller = config / "gait_controller.yaml"  # the robot left unarmed, as in hil --no-arm
    controller.write_text(controller.read_text().replace("auto_stand: true", "auto_stand: false"))
    sim = run_graph(["nabi_bringup.start_sim", "--headless", "--clock", "realtime",
                     "--scheduling", "normal", "--config-dir", str(config)],
                    claim_domain("equivalence_sim"), tmp)
    hil = run_graph(["nabi_bringup.start_hil", "--no-arm", "--world", "ros", "--scheduling",
                     "normal", "--world-scheduling", "normal"], claim_domain("equivalence_hil"), tmp)
    return sim, hil


def test_the_same_topics_types_and_qos(both):
    sim, hil = both
    assert sim["types"] == hil["types"]
    assert set(sim["types"]) == set(TOPICS)
    assert sim["qos"] == hil["qos"], f"sim {sim['qos']}\nhil {hil['qos']}"
    assert all(sim["qos"][t] for t in SHARED_QOS)


def test_the_same_frames_names_units_and_shapes(both):
    sim, hil = both
    for run in (sim, hil):
        last = run["last"]
        assert list(last["joint_states"].name) == list(JOINT_NAMES)
        assert len(last["joint_states"].position) == len(last["joint_states"].effort) == 6
        assert list(last["actuator_status"].name) == list(JOINT_NAMES)
        for leg in ("front", "back"):
            assert list(last[f"hw/{leg}/applied_command"].name) == list(leg_joint_names(leg))
        assert last["imu/data"].header.frame_id == "base_link"
        assert last["odom"].header.frame_id == "odom" and last["odom"].child_frame_id == "base_link"
        assert last["sim/ground_truth"].header.frame_id == "world"
        a = last["imu/data"].linear_acceleration  # specific force at rest, m/s^2: +g up
        assert math.hypot(a.x, a.y, a.z) == pytest.approx(9.81, abs=0.5)
        # unarmed: every joint damped (JointCommand.MODE_DAMPING) on both
        for leg in ("front", "back"):
            assert set(last[f"hw/{leg}/applied_command"].mode) == {JointCommand.MODE_DAMPING}


def test_the_same_truth_on_tf(both):
    """world -> base_link_truth on /tf is the ground truth (sim_node and hil_world publish it
    through one code path, nabi_sim.truth_tf): exactly that of its stamp, and within 1 mm and
    1 mrad of one up to 20 ms away (the robot at rest: |vz| < 0.01 m/s); beside a static
    world -> odom, the identity."""
    for run in both:
        odom = run["static"][("world", "odom")].transform
        assert (odom.translation.x, odom.translation.y, odom.translation.z) == (0.0, 0.0, 0.0)
        assert (odom.rotation.x, odom.rotation.y, odom.rotation.z, odom.rotation.w) == (0.0, 0.0, 0.0, 1.0)
        assert run["truth_frame_ids"] == {"world"}
        for gap_ns, transform, pose in run["truth_pairs"]:
            p, q = transform.translation, transform.rotation
            p_true, q_true = pose.position, pose.orientation
            p, p_true = np.array([p.x, p.y, p.z]), np.array([p_true.x, p_true.y, p_true.z])
            q, q_true = np.array([q.x, q.y, q.z, q.w]), np.array([q_true.x, q_true.y, q_true.z, q_true.w])
            if gap_ns == 0:
                assert np.array_equal(p, p_true) and np.array_equal(q, q_true)
            assert np.linalg.norm(p - p_true) < 1e-3, (gap_ns, p, p_true)
            assert 2 * math.acos(min(1.0, abs(float(q @ q_true)))) < 1e-3, (gap_ns, q, q_true)


def test_the_robot_comes_to_rest_in_the_same_pose(both):
    sim, hil = both

    def pose(run):
        gt = run["last"]["sim/ground_truth"].pose.pose
        q = gt.orientation
        roll = math.atan2(2 * (q.w * q.x + q.y * q.z), 1 - 2 * (q.x * q.x + q.y * q.y))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (q.w * q.y - q.z * q.x))))
        return gt.position.z, roll, pitch, np.array(run["last"]["joint_states"].position)

    z_s, roll_s, pitch_s, q_s = pose(sim)
    z_h, roll_h, pitch_h, q_h = pose(hil)
    assert z_h == pytest.approx(z_s, abs=0.03)
    assert roll_h == pytest.approx(roll_s, abs=0.1) and pitch_h == pytest.approx(pitch_s, abs=0.1)
    np.testing.assert_allclose(q_h, q_s, atol=0.25)
