"""Graph test: the real estimator_node holds the height through in-place pronking (issue 14).

A simulated pronking run (the simulator core under the gait controller on the truth, as
bench_estimator records it) is fed sample by sample to the estimator node in its own process,
over imu/data and joint_states, with the contacts the node detects itself; each sample goes out
once the node has answered the previous one, so a loaded machine slows the test down instead
of changing what the node sees. odom's height is then compared with the run's truth.

On the code before the node gave its contact detector the filter's velocity, odom's height
fell 0.16 m below the truth in every flight after a false touchdown (the legs' flight torques
read as 20-30 N of normal force); the offline benchmark, whose replay already passed the
velocity, did not see it.
"""
import time

import numpy as np
import pytest
from nabi_testing.graph_processes import claim_domain, isolated_env, start_node, stop_nodes
from nabi_testing import require

rclpy = require("rclpy")
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402

from nabi_model.names import JOINT_NAMES  # noqa: E402
from nabi_model.stamps import stamp_s  # noqa: E402
from nabi_ros.cdr import ImuEncoder, JointStateEncoder, split_stamp  # noqa: E402

DOMAIN_ID = claim_domain("estimator_node_pronking_test")
SECONDS = 8.0
BOUND_M = 0.05              # issue 14's height bound
ANSWER_TIMEOUT_S = 2.0      # a sample that gets no odom (the first: it initialises the filter)
QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture(scope="module")
def pronking():
    from bench_estimator import ControllerDriver
    from scenarios import GaitScenario, record
    scenario = GaitScenario(lambda sim, kin: ControllerDriver(sim, kin, "pronk", 0.0),
                            duration_s=SECONDS, name="pronk")
    log = record(scenario, seed=3)
    assert not log.fault
    flights = ~np.array(log.true_contact).any(axis=1)
    assert flights.mean() > 0.2   # it did pronk
    return log


def feed(log) -> dict[float, float]:
    """Every sample of `log` to a fresh estimator node, each after the node answered the one
    before; returns odom's height by stamp."""
    env = isolated_env(DOMAIN_ID)
    procs = [start_node("nabi_estimation.estimator_node", env=env)]
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    try:
        node = rclpy.create_node("estimator_pronking_test", context=context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        heights: dict[float, float] = {}

        def on_odom(msg):
            heights[stamp_s(msg.header.stamp)] = msg.pose.pose.position.z

        node.create_subscription(Odometry, "odom", on_odom, QOS)
        pub_imu = node.create_publisher(Imu, "imu/data", QOS)
        pub_joints = node.create_publisher(JointState, "joint_states", QOS)
        deadline = time.monotonic() + 60.0
        while (pub_imu.get_subscription_count() == 0 or pub_joints.get_subscription_count() == 0
               or node.count_publishers("odom") == 0):
            assert procs[0].poll() is None, "the estimator node exited"
            assert time.monotonic() < deadline, "the estimator node did not come up"
            executor.spin_once(timeout_sec=0.1)
        imu_cdr, joint_cdr = ImuEncoder("base_link"), JointStateEncoder(JOINT_NAMES)
        cov = [0.0] * 9
        for imu, joints in zip(log.imu, log.joints):
            pub_joints.publish(joint_cdr.encode(split_stamp(joints.stamp_s), joints.position_rad.tolist(),
                                                joints.velocity_rad_s.tolist(), joints.torque_nm.tolist()))
            pub_imu.publish(imu_cdr.encode(split_stamp(imu.stamp_s), imu.orientation_xyzw.tolist(), cov,
                                           imu.angular_velocity_rad_s.tolist(), cov,
                                           imu.linear_acceleration_m_s2.tolist(), cov))
            n = len(heights)
            answer_by = time.monotonic() + ANSWER_TIMEOUT_S
            while len(heights) == n and time.monotonic() < answer_by:
                assert procs[0].poll() is None, "the estimator node exited"
                executor.spin_once(timeout_sec=0.05)
        return heights
    finally:
        rclpy.try_shutdown(context=context)
        stop_nodes(procs)


def test_odom_holds_the_height_through_pronking(pronking):
    heights = feed(pronking)
    t_imu = np.array([imu.stamp_s for imu in pronking.imu])
    z_true = np.array([t.position_world_m[2] for t in pronking.truth])
    t_odom = np.array(sorted(heights))
    z_odom = np.array([heights[t] for t in t_odom])
    k = np.clip(np.searchsorted(t_imu, t_odom - 1e-6), 0, len(t_imu) - 1)   # the sample of each
    assert np.abs(t_imu[k] - t_odom).max() < 1e-6
    late = t_odom >= 1.0   # (the first second: standing up to pronk)
    assert late.sum() > 0.9 * (t_imu >= 1.0).sum(), "the node answered too few samples"
    errors = z_odom[late] - z_true[k[late]]
    assert np.abs(errors).max() <= BOUND_M, np.abs(errors).max()
    assert np.sqrt(np.mean(errors ** 2)) < 0.02, np.sqrt(np.mean(errors ** 2))
