"""The estimator node behind its inputs: within max_lag_s the estimate does not depend on how
far behind it runs (each IMU sample is fused with the joint state of its own time, whether the
node processes every message as it arrives or a few at once; CI once saw the push-tracking
error of the graph test triple when joints of another instant were used); further behind, it
catches up in batches, so the newest instant's estimate comes out after a few steps, and that
estimate still follows the truth. The node is built in this process and fed the bytes its
subscriptions would get."""
import numpy as np
import pytest
from nabi_testing import require

rclpy = require("rclpy")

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


def estimates(run, ros, chunk: int, counters: dict | None = None) -> list[tuple[float, np.ndarray]]:
    """Feed the run's messages in stamp order, calling process() after every `chunk` joint
    states (1: as they arrive); the velocity of every estimate the node would publish. The
    node's catch-up counters go into `counters`."""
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
        if counters is not None:
            counters.update(steps=node._batch_steps, samples=node._batched_imu,
                            largest=node._largest_batch)
        return out
    finally:
        node.destroy_node()


def test_a_backlog_within_the_lag_bound_gives_the_same_estimates_as_keeping_up(run, ros):
    on_time = estimates(run, ros, chunk=1)
    counters = {}
    behind = estimates(run, ros, chunk=8, counters=counters)  # 8 ms: 4 IMU samples (max_lag_s 10 ms)
    assert counters["steps"] == 0
    assert len(on_time) == len(behind) > 250
    assert [t for t, _ in on_time] == [t for t, _ in behind]
    for (_, a), (_, b) in zip(on_time, behind):
        np.testing.assert_array_equal(a, b)
    # and the estimate is one: it follows the sway (peak speed 0.19 m/s along x)
    v = np.array([v for _, v in on_time])
    v_true = run.v_m_s[[int(round(t / 0.001)) for t, _ in on_time]]
    assert np.sqrt(np.mean((v[:, 0] - v_true[:, 0]) ** 2)) < 0.05


def test_a_long_backlog_is_caught_up_in_batches_that_still_follow_the_truth(run, ros):
    on_time = estimates(run, ros, chunk=1)
    counters = {}
    behind = estimates(run, ros, chunk=100, counters=counters)  # 0.1 s: 50 IMU samples at once
    # max_batch_s 20 ms at the node's 400 Hz period: at most 8 samples a step
    assert counters["steps"] > 0 and counters["largest"] == 8
    assert len(behind) < 0.3 * len(on_time)
    # the newest instant is estimated at the end of every backlog, as when keeping up
    assert behind[-1][0] == on_time[-1][0]
    v = np.array([v for _, v in behind])
    v_true = run.v_m_s[[int(round(t / 0.001)) for t, _ in behind]]
    assert np.sqrt(np.mean((v[:, 0] - v_true[:, 0]) ** 2)) < 0.05
    # and, once the filter has converged (the first 0.1 s after it started from rest), within
    # a few mm/s of the estimate that fused every sample in its own step
    on_time_v = dict((t, v) for t, v in on_time)
    assert max(np.linalg.norm(v - on_time_v[t]) for t, v in behind if t >= 0.1) < 0.01


def test_batch_size_keeps_single_steps_within_the_lag_and_bounds_the_batch(ros):
    node = EstimatorNode(context=ros)  # 400 Hz, max_lag_s 0.01 (4 samples), max_batch_s 0.02 (8)
    try:
        assert [node.batch_size(n) for n in (1, 2, 3, 4)] == [1, 1, 1, 1]
        assert [node.batch_size(n) for n in (5, 8, 9, 12, 13, 40, 800)] == [2, 2, 3, 3, 4, 8, 8]
    finally:
        node.destroy_node()


def test_merged_sample_is_the_mean_rate_and_force_at_the_last_stamp():
    from nabi_estimation.estimator_node import merge_imu_samples
    from nabi_model.robot_interface import ImuSample
    a = ImuSample(1.0, np.array([0, 0, 0, 1.0]), np.array([0.1, 0, 0]), np.array([0, 0, 9.0]))
    b = ImuSample(1.0025, np.array([0, 0, 0.1, 0.995]), np.array([0.3, 0, 0]), np.array([0, 1.0, 11.0]))
    m = merge_imu_samples([a, b])
    assert m.stamp_s == 1.0025
    np.testing.assert_array_equal(m.orientation_xyzw, b.orientation_xyzw)
    np.testing.assert_allclose(m.angular_velocity_rad_s, [0.2, 0, 0])
    np.testing.assert_allclose(m.linear_acceleration_m_s2, [0, 0.5, 10.0])


def test_the_loop_takes_what_the_subscriptions_hold_so_a_backlog_is_caught_up(run, ros):
    """A backlog waiting in the subscriptions' histories (the middleware's, not the node's) is
    taken in one turn and caught up in batches: read one message per executor event, the node
    read the oldest of a full history and stayed 2 s behind for whole runs. Real subscriptions,
    fed by a publisher in this process; nothing spins the node meanwhile."""
    import time
    from sensor_msgs.msg import Imu, JointState
    node = EstimatorNode(context=ros)
    feeder = rclpy.create_node("backlog_feeder", context=ros)
    try:
        node._true_contact = np.array([True, True])
        published = []
        node._publish = lambda imu, est, contact, force: published.append(imu.stamp_s)
        pub_j = feeder.create_publisher(JointState, "joint_states", 10)
        pub_i = feeder.create_publisher(Imu, "imu/data", 10)
        deadline = time.monotonic() + 20.0
        while (pub_j.get_subscription_count() < 1 or pub_i.get_subscription_count() < 1) \
                and time.monotonic() < deadline:
            time.sleep(0.01)
        joints, imu = JointStateEncoder(JOINT_NAMES), ImuEncoder("base_link")
        cov = [0.0] * 9
        sent = 0
        for k, t in enumerate(run.t_s[:201]):  # 0.2 s: 201 joint states, 101 IMU samples
            stamp = split_stamp(float(t))
            pub_j.publish(joints.encode(stamp, run.q_rad[k].tolist(), run.dq_rad_s[k].tolist(),
                                        [0.0] * 6))
            sent += 1
            if k % IMU_EVERY == 0:
                pub_i.publish(imu.encode(stamp, run.orientation_xyzw[k].tolist(), cov,
                                         run.gyro_rad_s[k].tolist(), cov,
                                         run.accel_m_s2[k].tolist(), cov))
                sent += 1
        taken = 0
        while taken < sent and time.monotonic() < deadline:  # until the middleware has them all
            taken += node.drain()
            time.sleep(0.001)
        assert taken == sent and len(node._imu_queue) == 101
        node.process()
        assert node._batch_steps > 0 and node._largest_batch == 8
        assert published and published[-1] == pytest.approx(float(run.t_s[200]))
        assert len(published) < 40    # 101 samples in batches, not 101 steps
    finally:
        feeder.destroy_node()
        node.destroy_node()
