"""`ros2 param set` on running nodes (issue 18 item 1): the gait controller and the estimator,
each its own process, are set through rclpy's own parameter client (the SetParameters service
on /NODE/set_parameters, what ros2 param set calls) from this test's process. A tunable gain is
taken (get_parameters reads it back, the node's diagnostics say what changed); a read-only
parameter, a wrong type, a number out of range and a value the configuration's own checks refuse
are refused with the reason, and change nothing."""
import time

import pytest

from nabi_testing.graph_processes import claim_domain, isolated_env, start_node, stop_nodes
from nabi_testing import require

rclpy = require("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402

DEADLINE_S = 120.0  # for the node to come up, on a loaded machine


@pytest.fixture()
def graph():
    """The gait controller and the estimator in a domain of their own, and a client node."""
    domain = claim_domain("parameter_tuning")
    env = isolated_env(domain)
    procs = [start_node("nabi_control.gait_controller_node", env=env),
             start_node("nabi_estimation.estimator_node", "-p", "noise_model:=simulator", env=env)]
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("parameter_tuner", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    diagnostics = {}

    def on_diag(msg):
        for status in msg.status:
            diagnostics[status.name.split(":")[0]] = {kv.key: kv.value for kv in status.values}

    node.create_subscription(DiagnosticArray, "diagnostics", on_diag, 10)
    try:
        yield node, executor, diagnostics, procs
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        stop_nodes(procs)


def spin_until(executor, condition, what: str, procs):
    deadline = time.monotonic() + DEADLINE_S
    while not condition():
        assert all(p.poll() is None for p in procs), f"a node exited while waiting for {what}"
        assert time.monotonic() < deadline, f"no {what} in {DEADLINE_S:.0f} s"
        executor.spin_once(timeout_sec=0.05)


def call(executor, future, procs):
    spin_until(executor, future.done, "answer", procs)
    return future.result()


def set_one(client, executor, procs, name, value):
    result = call(executor, client.set_parameters([Parameter(name, value=value)]), procs).results[0]
    return result.successful, result.reason


def get(client, executor, procs, name):
    from rclpy.parameter import parameter_value_to_python
    return parameter_value_to_python(call(executor, client.get_parameters([name]), procs).values[0])


def test_tunable_gains_are_set_on_running_nodes_and_the_rest_refused_with_the_reason(graph):
    node, executor, diagnostics, procs = graph
    controller = AsyncParameterClient(node, "gait_controller")
    estimator = AsyncParameterClient(node, "estimator")
    spin_until(executor, lambda: controller.services_are_ready() and estimator.services_are_ready(),
               "parameter services", procs)

    assert set_one(controller, executor, procs, "pronk.kp_pitch_n_per_rad", 700.0) == (True, "")
    for name, value, words in (
            ("pronk.nominal_stance", [0.3, -0.6], "read-only"),
            ("control_rate_hz", 500.0, "read-only"),
            ("pronk.thrust_extension_m", 0.5, "out of range"),
            ("pronk.thrust_extension_m", 1, "Wrong parameter type"),
            ("walk.kp_swing_s2", [400.0, -1.0, 400.0], "walk.kp_swing_s2[1]: must be in [0, inf]"),
            ("balance.recovery_swing_delay_s", 0.2, "balance.recovery_swing_delay_s: must be in")):
        ok, reason = set_one(controller, executor, procs, name, value)
        assert not ok and words in reason, (name, reason)
    assert get(controller, executor, procs, "pronk.kp_pitch_n_per_rad") == 700.0
    assert get(controller, executor, procs, "pronk.thrust_extension_m") == 0.13
    assert list(get(controller, executor, procs, "walk.kp_swing_s2")) == [400.0, 0.0, 400.0]

    assert set_one(estimator, executor, procs, "ekf.nis_gate", 50.0) == (True, "")
    ok, reason = set_one(estimator, executor, procs, "ekf.flat_ground", False)
    assert not ok and "read-only" in reason, reason
    ok, reason = set_one(estimator, executor, procs, "ekf.foot_swing_noise_density_m_rts", 1e-5)
    assert not ok and "must not be below foot_stance_noise_density_m_rts" in reason, reason

    # taken by the loops between their ticks, and said on diagnostics
    def said(name, change):
        values = diagnostics.get(name, {})
        return values.get("parameter_changes") == "1" and change in values.get("last_parameter_change", "")
    spin_until(executor, lambda: said("gait_controller", "pronk.kp_pitch_n_per_rad 600.0 -> 700.0"),
               "gait controller diagnostics with the change", procs)
    spin_until(executor, lambda: said("estimator", "ekf.nis_gate 100.0 -> 50.0"),
               "estimator diagnostics with the change", procs)
