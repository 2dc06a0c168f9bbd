"""The controller ignores an estimate stamped long before the state it answers, not only one
received long ago: an estimator running seconds behind (starved of CPU) still publishes
regularly, and acting on its estimate of the past is acting blind. The node is built in this
process and given the bytes its subscription would get; its diagnostics count such ticks."""
import pytest
from nabi_testing import require

rclpy = require("rclpy")

from nabi_control.gait_controller_node import GaitControllerNode  # noqa: E402
from nabi_ros.cdr import OdometryEncoder, split_stamp  # noqa: E402


@pytest.fixture(scope="module")
def node():
    context = rclpy.Context()
    rclpy.init(args=["--ros-args", "-p", "estimate_timeout_s:=0.1"], context=context)
    n = GaitControllerNode(context=context)
    yield n
    n.destroy_node()
    rclpy.shutdown(context=context)


def give_estimate(node, stamp_s: float) -> None:
    node._on_odom_bytes(OdometryEncoder("odom", "base_link").encode(
        split_stamp(stamp_s), [0.0, 0.0, 0.5], [0.0, 0.0, 0.0, 1.0], [0.2, 0.0, 0.0], [0.0, 0.0, 0.0]))


def test_an_estimate_of_the_instant_is_used(node):
    give_estimate(node, 100.0)
    now = node._now_s()
    est = node._estimate(now, 100.02)
    assert est is not None and est.stamp_s == pytest.approx(100.0)
    assert est.linear_velocity_odom_m_s[0] == pytest.approx(0.2)


def test_an_estimate_stamped_long_before_the_state_is_ignored_and_counted(node):
    before = node._stale_estimates
    give_estimate(node, 100.0)  # received just now, but of an instant 2.9 s before the state
    assert node._estimate(node._now_s(), 102.9) is None
    assert node._stale_estimates == before + 1
    assert node._oldest_estimate_s == pytest.approx(2.9)
    # from before a clock reset (stamped far after the state): not this timeline's either
    assert node._estimate(node._now_s(), 10.0) is None


def test_an_estimate_received_long_ago_is_ignored(node):
    give_estimate(node, 100.0)
    assert node._estimate(node._now_s() + 0.2, 100.0) is None
