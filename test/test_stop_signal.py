"""Ctrl-C under `ros2 run`: every node whose loop publishes exits 0 on SIGINT, with no traceback,
wherever in its loop the signal lands (issue 18: `ros2 run nabi_estimation estimator_node`
exited 1 with "RCLError: Failed to publish: publisher's context is invalid" in 4 of 9 tries, the
loop publishing after spin_once had returned from a shutdown). Each node is started as
`ros2 run` starts it -- its installed executable, its own process -- and signalled by its process
id STOPS_PER_NODE times, each time once a different number of its messages has been seen (from
the first to a few hundred), so that the signal lands at a different point of the loop and of
the publishing. The simulator under test runs alone in its domain; the estimator and the
controller are fed by a simulator of their own (realtime clock, not waiting for a controller)."""
import os
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

from nabi_testing.graph_processes import claim_domain, isolated_env, stop_nodes
from nabi_testing import require

rclpy = require("rclpy")
from ament_index_python.packages import get_package_prefix  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from nabi_msgs.msg import JointCommand  # noqa: E402

STOPS_PER_NODE = 10
# the signal goes once this many of the node's messages have arrived, one count per stop
MESSAGES_BEFORE_SIGNAL = [round(1.8 ** i) for i in range(STOPS_PER_NODE)]  # 1 ... 198
READER_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
NO_WAIT = ("-p", "start_timeout_s:=0.0")  # a simulator that steps without a controller

# node: (package, executable, ROS arguments, a topic it publishes from its loop, its type)
NODES = {
    "sim_node": ("nabi_sim", "sim_node", NO_WAIT, "joint_states", JointState),
    "estimator_node": ("nabi_estimation", "estimator_node", (), "odom", Odometry),
    "gait_controller": ("nabi_control", "gait_controller", (), "joint_commands", JointCommand),
}


def executable(package: str, name: str) -> str:
    """Where `ros2 run package name` finds the executable."""
    path = Path(get_package_prefix(package)) / "lib" / package / name
    assert path.exists(), f"{path}: not installed"
    return str(path)


class Reader:
    """Counts the messages on one topic of one domain (raw: nothing is deserialized)."""

    def __init__(self, domain_id: int, topic: str, msg_type):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("stop_signal_reader", context=self.context)
        self.count = 0
        self.node.create_subscription(msg_type, topic, self._on_message, READER_QOS, raw=True)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_message(self, _data) -> None:
        self.count += 1

    def wait_for(self, count: int, proc: subprocess.Popen, timeout_s: float = 120.0) -> bool:
        """Spin until `count` messages have arrived (True), or the process has ended or the
        time is up (False)."""
        deadline = time.monotonic() + timeout_s
        while self.count < count and proc.poll() is None and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
        return self.count >= count

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture(scope="module")
def fed_domain():
    """A domain with a simulator publishing joint_states and imu/data from the start."""
    domain_id = claim_domain("stop_signal_fed")
    source = subprocess.Popen([executable("nabi_sim", "sim_node"), "--ros-args", *NO_WAIT],
                              env=isolated_env(domain_id), start_new_session=True,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    reader = Reader(domain_id, "joint_states", JointState)
    try:
        assert reader.wait_for(1, source), "the feeding simulator published no joint_states"
    finally:
        reader.close()
    try:
        yield domain_id
    finally:
        stop_nodes([source])


@pytest.mark.parametrize("name", list(NODES))
def test_sigint_anywhere_in_the_loop_exits_0_without_a_traceback(name, request):
    package, exe, ros_args, topic, msg_type = NODES[name]
    domain_id = claim_domain("stop_signal_alone") if name == "sim_node" else request.getfixturevalue("fed_domain")
    env = isolated_env(domain_id)
    outcomes = []
    for messages in MESSAGES_BEFORE_SIGNAL:
        # a reader of its own for each start: one kept from the stop before could still hold
        # that node's last messages and count them for this one, signalling it before its
        # handlers are in place
        reader = Reader(domain_id, topic, msg_type)
        with tempfile.TemporaryFile("w+") as err:
            # (a file, not a pipe: a pipe nobody reads while the node runs could fill and hold
            # the node up)
            proc = subprocess.Popen([executable(package, exe), "--ros-args", *ros_args], env=env,
                                    start_new_session=True, stdout=subprocess.DEVNULL, stderr=err)
            try:
                assert reader.wait_for(messages, proc), \
                    f"{name} published {reader.count} of {messages} {topic} messages"
                proc.send_signal(signal.SIGINT)
                code = proc.wait(timeout=60)
            finally:
                reader.close()
                if proc.poll() is None:  # (a failure above: not left running)
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
            err.seek(0)
            outcomes.append((messages, code, err.read()))
    bad = [(messages, code, stderr[-2000:]) for messages, code, stderr in outcomes
           if code != 0 or "Traceback" in stderr or "Exception" in stderr]
    assert not bad, f"{len(bad)} of {len(outcomes)} stops of {name} went wrong: {bad}"
