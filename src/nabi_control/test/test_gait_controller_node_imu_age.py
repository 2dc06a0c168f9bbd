"""The controller's diagnostics say how old the IMU sample each tick acted on was, against the
joint state the tick answers (imu_age_ms_p50/p99/max): the attitude loops' own latency, which
the state-to-command latency does not show (at 400 Hz a sample is up to 2.5 ms old when the
state arrives, more if it is read a tick late; the pronking turn fell on the simulation core
with 2.5 ms more of it, docs/BENCHMARKS.md). The node is built in this process, given the bytes
its subscriptions would get, and ticked; its diagnostics are read back from what it publishes."""
import pytest
from nabi_testing import require

rclpy = require("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402

from nabi_model.names import JOINT_NAMES  # noqa: E402
from nabi_ros.cdr import ImuEncoder, JointStateEncoder, split_stamp  # noqa: E402
from node_in_process import gait_controller_in_process  # noqa: E402

STAND_Q_RAD = [0.0, -0.49, 0.71, 0.0, 0.49, -0.71]
ZERO9 = [0.0] * 9


def imu_age_figures(node) -> dict[str, float]:
    node._publish_diagnostics()
    array = deserialize_message(node.diagnostics[-1], DiagnosticArray)
    (status,) = [s for s in array.status if "gait controller" in s.name]
    values = {kv.key: kv.value for kv in status.values}
    return {q: float(values[f"imu_age_ms_{q}"]) for q in ("p50", "p99", "max")}


def test_the_ticks_report_the_age_of_the_imu_sample_they_acted_on():
    with gait_controller_in_process() as node:
        node.diagnostics = []
        node.pub_diag.publish = node.diagnostics.append  # the serialized DiagnosticArray
        joints, imu = JointStateEncoder(JOINT_NAMES), ImuEncoder("imu_link")
        # an IMU sample at 10.000 s, then states 0.5, 1.5 and 2.5 ms after it; a new sample at
        # 10.0025 s and a state 0.5 ms after that one
        def state(t_s):
            node._on_joints_bytes(joints.encode(split_stamp(t_s), STAND_Q_RAD, [0.0] * 6, [0.0] * 6))
            node.tick()

        def sample(t_s):
            node._on_imu_bytes(imu.encode(split_stamp(t_s), [0.0, 0.0, 0.0, 1.0], ZERO9,
                                          [0.0, 0.0, 0.0], ZERO9, [0.0, 0.0, 9.81], ZERO9))
        sample(10.0)
        for t in (10.0005, 10.0015, 10.0025):
            state(t)
        sample(10.0025)
        state(10.003)
        ages = imu_age_figures(node)
        assert ages["max"] == pytest.approx(2.5, abs=0.01)
        assert 0.5 <= ages["p50"] <= 1.6   # (a histogram's bin edges: within 2 %)
        assert ages["p99"] == pytest.approx(2.5, rel=0.03)
