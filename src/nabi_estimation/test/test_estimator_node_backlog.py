"""The estimator node's estimate does not depend on how far behind it runs: each IMU sample is
fused with the joint state of its own time, whether the node processes every message as it
arrives or a 0.1 s backlog at once (a process starved under load: CI once saw the push-tracking
error of the graph test triple that way). The node is built in this process and fed the bytes
its subscriptions would get."""
import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from synthetic import make_run, sway  # noqa: E402

from nabi_estimation.estimator_node import EstimatorNode  # noqa: E402
from nabi_model.names import JOINT_NAMES  # noqa: E402
from nabi_ros.cdr import ImuEncoder, JointStateEncoder, split_stamp  # noqa: E402

IMU_EVERY = 2  # joint states at 1 kHz, IMU at 500 Hz


@pytest.fixture(scope="module")
def run(kinematics, q_stand):
    # a 2 cm, 1.5 Hz sway along x and z: the legs' angles change quickly enough that joints
    # from another instant give another estimate
    return make_run(kinematics, q_stand, duration_s=0.6, dt_s=0.001, seed=4,
                    trajectory=sway((0.02, 0.0, 0.01), 1.5), gyro_noise_std=1e-3,
                    accel_noise_std=0.02)


@pytest.fixture(scope="module")
def ros():
    context = rclpy.Context()
    rclpy.init(args=["--ros-args", "-p", "contact_source:=ground_truth"], context=context)
    yield context
    rclpy.shutdown(context=context)


def estimates(run, ros, chunk: int) -> list[tuple[float, np.ndarray]]:
    """Feed the run's messages in stamp order, calling process() after every `chunk` joint
    states (1: as they arrive); the velocity of every estimate the node would publish."""
    node = EstimatorNode(context=ros)
    try:
        node._true_contact = np.array([True, True])
        out = []
        node._publish = lambda imu, est, contact, force: out.append(
            (imu.stamp_s, est.linear_velocity_odom_m_s.copy()))
        joints, imu = JointStateEncoder(JOINT_NAMES), ImuEncoder("base_link")
        cov = [0.0] * 9
        for k, t in enumerate(run.t_s):
            stamp = split_stamp(float(t))
            node._on_joints_bytes(joints.encode(stamp, run.q_rad[k].tolist(), run.dq_rad_s[k].tolist(),
                                                [0.0] * 6))
            if k % IMU_EVERY == 0:
                node._on_imu_bytes(imu.encode(stamp, run.orientation_xyzw[k].tolist(), cov,
                                              run.gyro_rad_s[k].tolist(), cov,
                                              run.accel_m_s2[k].tolist(), cov))
            if (k + 1) % chunk == 0:
                node.process()
        node.process()
        return out
    finally:
        node.destroy_node()


def test_a_backlog_gives_the_same_estimates_as_keeping_up(run, ros):
    on_time = estimates(run, ros, chunk=1)
    behind = estimates(run, ros, chunk=100)
    assert len(on_time) == len(behind) > 250
    assert [t for t, _ in on_time] == [t for t, _ in behind]
    for (_, a), (_, b) in zip(on_time, behind):
        np.testing.assert_array_equal(a, b)
    # and the estimate is one: it follows the sway (peak speed 0.19 m/s along x)
    v = np.array([v for _, v in on_time])
    v_true = run.v_m_s[[int(round(t / 0.001)) for t, _ in on_time]]
    assert np.sqrt(np.mean((v[:, 0] - v_true[:, 0]) ** 2)) < 0.05
