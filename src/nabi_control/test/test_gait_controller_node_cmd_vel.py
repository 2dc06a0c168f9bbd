"""A cmd_vel the controller does not use as given -- not finite (used as 0), or beyond the
limits (clamped) -- is counted per axis on the node's diagnostics and warned about in its log at
most every CMD_VEL_WARN_PERIOD_S. It was silent: a NaN became zero and 1e9 the 0.5 m/s limit with
no line and no count. The node is built in this process, given the joint-state bytes and the
Twist its subscriptions would get, and ticked; its diagnostics are read back from the bytes it
publishes."""
import math

import pytest
from nabi_testing import require

rclpy = require("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Twist  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402

from nabi_control import gait_controller_node  # noqa: E402
from nabi_model.names import JOINT_NAMES  # noqa: E402
from nabi_ros.cdr import JointStateEncoder, split_stamp  # noqa: E402
from node_in_process import gait_controller_in_process  # noqa: E402

STAND_Q_RAD = [0.0, -0.49, 0.71, 0.0, 0.49, -0.71]
COUNT_KEYS = ("cmd_vel_nonfinite_linear_x_ticks", "cmd_vel_nonfinite_angular_z_ticks",
              "cmd_vel_clamped_linear_x_ticks", "cmd_vel_clamped_angular_z_ticks")


@pytest.fixture()
def node():
    with gait_controller_in_process() as n:
        n.diagnostics = []
        n.pub_diag.publish = n.diagnostics.append  # the serialized DiagnosticArray
        n.encoder = JointStateEncoder(JOINT_NAMES)
        n.ticks = 0
        yield n


def tick(node, linear_x: float, angular_z: float) -> None:
    """One joint state and the command in effect, then the tick that answers the state."""
    twist = Twist()
    twist.linear.x, twist.angular.z = linear_x, angular_z
    node._on_twist(twist)
    node.ticks += 1
    node._on_joints_bytes(node.encoder.encode(split_stamp(1.0 + 0.001 * node.ticks), STAND_Q_RAD,
                                              [0.0] * 6, [0.0] * 6))
    node.tick()


def counts_on_diagnostics(node) -> tuple[int, ...]:
    node._publish_diagnostics()
    array = deserialize_message(node.diagnostics[-1], DiagnosticArray)
    (status,) = [s for s in array.status if "gait controller" in s.name]
    values = {kv.key: kv.value for kv in status.values}
    return tuple(int(values[key]) for key in COUNT_KEYS)


def test_the_counts_start_at_zero_and_a_command_within_the_limits_counts_nothing(node):
    tick(node, 0.2, 0.0)
    assert counts_on_diagnostics(node) == (0, 0, 0, 0)
    assert not node.cmd_vel_warning_due()


def test_non_finite_and_clamped_commands_are_counted_per_axis_on_diagnostics(node):
    for _ in range(3):
        tick(node, math.nan, 0.0)
    tick(node, 0.0, math.inf)
    for _ in range(2):
        tick(node, 1e9, 0.0)
    limit = node.controller.config.max_yaw_rate_rad_s
    tick(node, 0.1, limit + 1.0)
    assert counts_on_diagnostics(node) == (3, 1, 2, 1)
    assert node.controller.state().cmd_vel[0] == 0.1


def test_a_warning_at_most_every_period_with_what_happened_since_the_last(node, monkeypatch):
    tick(node, math.nan, 0.0)
    assert node.cmd_vel_warning_due()
    node.warn_cmd_vel()
    assert node.lines == [("warning", "cmd_vel (linear.x nan, angular.z 0) not used as given: "
                                      "linear.x not finite (used as 0) in 1 ticks "
                                      "(cmd_vel_* counts on diagnostics)")]
    monkeypatch.setattr(gait_controller_node, "CMD_VEL_WARN_PERIOD_S", 1e9)  # (no wall-clock race)
    for _ in range(50):  # the same bad command, tick after tick: no line per tick
        tick(node, 1e9, 0.0)
        assert not node.cmd_vel_warning_due()
    node._cmd_vel_warned_wall = -1e12  # the period has passed
    assert node.cmd_vel_warning_due()
    node.warn_cmd_vel()
    assert len(node.lines) == 2
    assert node.lines[-1] == ("warning", "cmd_vel (linear.x 1e+09, angular.z 0) not used as given: "
                                         "linear.x clamped to [-0.5, 0.5] m/s in 50 ticks "
                                         "(cmd_vel_* counts on diagnostics)")
    assert not node.cmd_vel_warning_due()


def test_what_was_not_warned_about_yet_is_warned_as_the_node_stops(node, monkeypatch):
    monkeypatch.setattr(gait_controller_node, "CMD_VEL_WARN_PERIOD_S", 1e9)
    node._cmd_vel_warned_wall = 0.0  # a line was just written
    tick(node, 0.0, -math.inf)
    assert not node.cmd_vel_warning_due() and node.lines == []
    node.close()
    assert [text for level, text in node.lines if level == "warning"] == [
        "cmd_vel (linear.x 0, angular.z -inf) not used as given: angular.z not finite (used as 0) "
        "in 1 ticks (cmd_vel_* counts on diagnostics)"]
    assert counts_on_diagnostics(node) == (0, 1, 0, 0)
