"""run_node's stop: SIGINT or SIGTERM ends the node's loop and the node cleans up, exit 0, with
no exception raised inside whatever callback the signal interrupted (rclpy's own handlers let
KeyboardInterrupt surface there: "Exception in 'timers' callback" and a traceback on stop, seen
in about 1 of 12 graph stops). The node under test is always inside a callback, so the signal
always lands in one."""
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from nabi_testing.graph_processes import claim_domain, isolated_env
from nabi_testing import require

require("rclpy")

BUSY_NODE = textwrap.dedent("""
    import sys, time
    from rclpy.node import Node
    from nabi_ros import run_node, running

    class Busy(Node):
        def __init__(self):
            super().__init__("busy")
            self.create_timer(0.001, self._work)
            self.said = False

        def _work(self):
            if not self.said:
                print("in callback", flush=True)
                self.said = True
            time.sleep(0.3)

        def run(self, executor):
            while running():
                executor.spin_once(timeout_sec=0.05)
            return 0

        def close(self):
            print("closed", flush=True)

    sys.exit(run_node(Busy, "busy"))
""")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_stop_signal_inside_a_callback_ends_the_node_cleanly(sig):
    env = isolated_env(claim_domain(f"run_node_stop_{int(sig)}"))
    proc = subprocess.Popen([sys.executable, "-c", BUSY_NODE], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "in callback"
        time.sleep(0.05)  # well inside the 0.3 s callback
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "closed" in out
    assert "Traceback" not in err and "Exception in" not in err, err


def test_the_stop_handler_asks_once_and_a_second_signal_interrupts():
    import nabi_ros
    nabi_ros._STOP.clear()
    try:
        nabi_ros.on_stop_signal(signal.SIGINT, None)
        assert nabi_ros._STOP.is_set() and not nabi_ros.running()
        with pytest.raises(KeyboardInterrupt):
            nabi_ros.on_stop_signal(signal.SIGINT, None)
    finally:
        nabi_ros._STOP.clear()


def test_publish_final_publishes_while_the_middleware_lives_and_says_when_it_is_gone():
    """A node's last diagnostics go out as it stops; after an external shutdown there is
    nothing to publish with, which is said (False), not raised."""
    import rclpy
    from std_msgs.msg import String

    from nabi_ros import publish_final
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=claim_domain("publish_final"))
    node = rclpy.create_node("final", context=context)
    pub = node.create_publisher(String, "final_test", 1)
    assert publish_final(lambda: pub.publish(String(data="whole run"))) is True
    rclpy.shutdown(context=context)
    assert publish_final(lambda: pub.publish(String(data="too late"))) is False
    node.destroy_node()
