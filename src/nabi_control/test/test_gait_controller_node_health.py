"""The estimator's verdict (estimator/status.healthy) takes effect in the callback, but is said
-- diagnostics, a log line -- from the loop's idle time after a tick: said in the callback, the
two took 1.0-1.5 ms while the next joint state waited. Diagnostics go out at every change, the log
line at most every HEALTH_LOG_PERIOD_S with the last verdict and how many changes it covers. The
node is built in this process and given the bytes its subscription would get."""
import pytest
from nabi_testing import require

rclpy = require("rclpy")

from nabi_control import gait_controller_node  # noqa: E402
from nabi_ros.cdr import encode_estimator_status, split_stamp  # noqa: E402
from node_in_process import gait_controller_in_process  # noqa: E402


@pytest.fixture()
def node():
    with gait_controller_in_process() as n:
        n.published = []
        n._publish_diagnostics = lambda: n.published.append(
            ("diagnostics", n._estimate_healthy, n._estimate_health_reason))
        yield n


def give_status(node, healthy: bool, reason: str = "", stamp_s: float = 1.0) -> None:
    node._on_estimator_status_bytes(encode_estimator_status(
        split_stamp(stamp_s), "ekf", healthy, 0, "", ["front", "back"], [True, True], [0.0, 0.0],
        [1.0, 1.0], 0.01, 0.01, 100.0, health_reason=reason))


def test_a_change_takes_effect_at_once_and_is_said_after_the_tick(node):
    give_status(node, False, "mean NIS 9.1 per dof")
    assert node._estimate_healthy is False  # the next tick holds cmd_vel at zero
    assert node.published == [] and node.lines == []  # nothing said inside the callback
    assert node.health_report_waiting()
    node.report_health()  # one idle slot: the diagnostics
    assert node.published == [("diagnostics", False, "mean NIS 9.1 per dof")] and node.lines == []
    assert node.health_report_waiting()
    node.report_health()  # the next: the log line
    assert node.lines == [("warning", "estimate unhealthy (mean NIS 9.1 per dof): cmd_vel held at zero")]
    assert not node.health_report_waiting()
    give_status(node, False, "mean NIS 9.3 per dof")  # the same verdict: nothing more to say
    assert not node.health_report_waiting()


def test_flips_within_the_log_period_are_each_in_the_diagnostics_and_logged_once(node, monkeypatch):
    give_status(node, False, "gated")
    node.report_health()
    node.report_health()
    assert len(node.lines) == 1
    monkeypatch.setattr(gait_controller_node, "HEALTH_LOG_PERIOD_S", 1e9)  # (no wall-clock race)
    for healthy in (True, False, True):  # a starved estimator's verdict going back and forth
        give_status(node, healthy, "" if healthy else "gated")
        node.report_health()
    give_status(node, False, "gated")  # two changes before the loop's next idle slot
    give_status(node, True)
    node.report_health()
    assert [p[1] for p in node.published] == [False, True, False, True, True]
    assert len(node.lines) == 1 and not node.health_report_waiting()  # within the period
    node._health_logged_wall = -1e12  # the period has passed
    assert node.health_report_waiting()
    node.report_health()
    assert node.lines[-1] == ("info", "estimate healthy again: cmd_vel followed (5 changes since "
                                      "the last line)")
    assert not node.health_report_waiting()


def test_a_verdict_not_logged_yet_is_logged_as_the_node_stops(node, monkeypatch):
    monkeypatch.setattr(gait_controller_node, "HEALTH_LOG_PERIOD_S", 1e9)
    node._health_logged_wall = 0.0  # a line was just written
    give_status(node, False, "gated")
    node.report_health()  # diagnostics; the line waits for the period
    assert node.lines == []
    node.close()
    assert node.lines == [("warning", "estimate unhealthy (gated): cmd_vel held at zero")]
