"""imu_manager's imu/data bytes (nabi_ros.cdr) read back by rclpy's own deserializer: frames,
stamp, values and covariances as the node's docstring promises, including a sample without a
valid attitude (orientation covariance[0] = -1) and one with no rate or acceleration at all."""
from types import SimpleNamespace

import numpy as np
import pytest
from nabi_testing import require

require("rclpy")
from rclpy.serialization import deserialize_message  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from nabi_hw.core.vn100_protocol import Vn100Sample, to_enu_flu  # noqa: E402
from nabi_hw.nodes.imu_manager import ImuManager, diagonal  # noqa: E402
from nabi_ros.cdr import ImuEncoder  # noqa: E402

ORIENTATION_COV = diagonal(np.square([0.0087, 0.0087, 0.035]))
GYRO_COV = diagonal([1e-5] * 3)
ACCEL_COV = diagonal([4e-4] * 3)
ABSENT = [-1.0] + [0.0] * 8


def manager_state():
    """The attributes _imu_bytes reads, as ImuManager.__init__ sets them."""
    return SimpleNamespace(_imu_cdr=ImuEncoder("base_link"), _orientation_cov=ORIENTATION_COV,
                           _gyro_cov=GYRO_COV, _accel_cov=ACCEL_COV, _absent_cov=ABSENT,
                           published=0, without_orientation=0)


def publish(state, sample) -> Imu:
    return deserialize_message(ImuManager._imu_bytes(state, sample)[0], Imu)


def test_a_full_sample_reads_back_in_ros_frames_with_its_covariances():
    state = manager_state()
    sample = Vn100Sample(quaternion_xyzw=(0.1, -0.2, 0.3, 0.9274), angular_rate_rad_per_s=(0.1, 0.2, 0.3),
                         accel_m_per_s2=(0.5, -0.4, -9.81), host_time_ns=1_765_000_123_456_789_012)
    msg = publish(state, sample)
    ros = to_enu_flu(sample)
    assert msg.header.frame_id == "base_link"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1_765_000_123, 456_789_012)
    o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    assert [o.x, o.y, o.z, o.w] == ros.orientation_xyzw.tolist()
    assert [w.x, w.y, w.z] == ros.angular_velocity_rad_per_s.tolist()
    assert [a.x, a.y, a.z] == ros.linear_acceleration_m_per_s2.tolist()
    assert a.z == pytest.approx(9.81)  # FRD -> FLU: specific force up at rest
    assert list(msg.orientation_covariance) == ORIENTATION_COV
    assert list(msg.angular_velocity_covariance) == GYRO_COV
    assert list(msg.linear_acceleration_covariance) == ACCEL_COV
    assert state.published == 1 and state.without_orientation == 0


def test_missing_quantities_are_zero_with_covariance_minus_one():
    state = manager_state()
    # a quaternion far from unit norm is no attitude; no rate or acceleration fields at all
    msg = publish(state, Vn100Sample(quaternion_xyzw=(0.0, 0.0, 0.0, 3.0), host_time_ns=5_000_000_001))
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (5, 1)
    assert [msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w] == [0, 0, 0, 1]
    for cov in (msg.orientation_covariance, msg.angular_velocity_covariance,
                msg.linear_acceleration_covariance):
        assert list(cov) == ABSENT
    assert msg.angular_velocity.x == msg.linear_acceleration.z == 0.0
    assert state.published == 1 and state.without_orientation == 1
