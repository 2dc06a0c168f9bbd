"""gait_controller parameters: a wrong one stops the node at start with one line naming it and
exit status 2; `balance.roll_controller:=false` (for experiments like Fig 3.7b) is shown on every
diagnostics message (and logged at start), so a robot running without it cannot go unnoticed."""
import subprocess
import sys
import time

import pytest
from nabi_testing.graph_processes import claim_domain, isolated_env, start_node, stop_nodes
from nabi_testing import require

rclpy = require("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402


@pytest.mark.parametrize("param, words", [
    ("balance.roll_controller:=maybe", "parameter balance.roll_controller"),
    ("control_rate_hz:=5000.0", "out of range"),
    ("initial_gait:=moonwalk", "is not one of"),
])
def test_bad_parameter_exits_2_naming_it(param, words):
    env = isolated_env(claim_domain("gait_controller_parameters"))
    out = subprocess.run([sys.executable, "-m", "nabi_control.gait_controller_node", "--ros-args",
                          "-p", param], env=env, capture_output=True, text=True, timeout=60)
    name = param.split(":=")[0]
    assert out.returncode == 2, out
    assert f"parameter {name}" in out.stderr and words in out.stderr, out.stderr
    assert "Traceback" not in out.stderr + out.stdout


def roll_controller_reported(extra_args: tuple, domain_id: int) -> str:
    env = isolated_env(domain_id)
    proc = start_node("nabi_control.gait_controller_node", *extra_args, env=env)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node("diagnostics_reader", context=context)
    seen = []

    def on_diag(msg):
        seen.extend(kv.value for s in msg.status if "gait controller" in s.name
                    for kv in s.values if kv.key == "roll_controller")

    node.create_subscription(DiagnosticArray, "diagnostics", on_diag, 10)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 60
        while not seen and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert seen, "no gait controller diagnostics in 60 s"
        return seen[-1]
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        stop_nodes([proc])


def test_the_roll_controller_is_on_by_default_and_a_disabled_one_is_reported():
    assert roll_controller_reported((), claim_domain("roll_controller_on")) == "on"
    assert roll_controller_reported(("-p", "balance.roll_controller:=false"),
                                    claim_domain("roll_controller_off")) == "OFF"
