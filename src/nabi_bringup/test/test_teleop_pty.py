"""Teleop through a real pseudo-terminal: typed keys become Twist messages on cmd_vel.

The teleop process gets the slave side of a pty as its terminal; the test types on the master
side, reads the screen from it, receives cmd_vel with its own node, and answers gait/set.
"""
import os
import select
import subprocess
import sys
import termios
import time

import pytest
from nabi_testing import require

rclpy = require("rclpy")
from geometry_msgs.msg import Twist  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from nabi_testing.bringup_graph import domain_id, namespace, ros_env
from nabi_msgs.srv import SetGait  # noqa: E402

SALT = 3


class Peer:
    def __init__(self, ns):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id(SALT))
        self.node = rclpy.create_node("teleop_test_peer", namespace=ns, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.twists = []
        self.gait_requests = []
        self.node.create_subscription(Twist, "cmd_vel", self.twists.append, 10)
        self.node.create_service(SetGait, "gait/set", self._on_set_gait)

    def _on_set_gait(self, request, response):
        self.gait_requests.append(request.gait)
        response.success, response.message = True, f"entering {request.gait}"
        return response

    def close(self):
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def terminal(processes):
    ns = namespace(SALT)
    master, slave = os.openpty()
    saved = termios.tcgetattr(slave)
    proc = subprocess.Popen([sys.executable, "-m", "nabi_bringup.teleop", "--namespace", ns, "--rate-hz", "50",
                             "--max-linear", "0.2"], stdin=slave, stdout=slave, stderr=slave,
                            env=ros_env(SALT), start_new_session=True)
    processes.append(proc)
    peer = Peer(ns)
    screen = bytearray()
    try:
        yield proc, master, slave, saved, peer, screen
    finally:
        peer.close()
        os.close(master)
        os.close(slave)


def spin_until(peer, master, screen, condition, timeout_s=30.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        peer.executor.spin_once(timeout_sec=0.02)
        while select.select([master], [], [], 0)[0]:  # drain the screen so the child never blocks
            try:
                screen.extend(os.read(master, 4096))
            except OSError:
                break
    return condition()


def last(peer):
    t = peer.twists[-1]
    return round(t.linear.x, 6), round(t.angular.z, 6)


def test_key_presses_in_a_terminal_publish_the_expected_twists(terminal):
    proc, master, slave, saved, peer, screen = terminal
    assert spin_until(peer, master, screen, lambda: len(peer.twists) >= 3, 60), \
        f"no cmd_vel from teleop; screen: {bytes(screen)!r}"
    assert last(peer) == (0.0, 0.0)
    assert b"faster" in screen and b"pronk" in screen, "the bindings are listed on screen"

    def after(keys, expected):
        os.write(master, keys)
        assert spin_until(peer, master, screen, lambda: last(peer) == expected), \
            f"after {keys!r}: last twist {last(peer)}, expected {expected}"

    after(b"w", (0.05, 0.0))
    after(b"w\x1b[A", (0.15, 0.0))           # letter and arrow key both speed up
    after(b"ww", (0.2, 0.0))                 # clamped at --max-linear 0.2
    after(b"a", (0.2, 0.1))                  # turn left: +angular.z
    after(b"\x1b[C\x1b[C", (0.2, -0.1))      # right arrow twice
    after(b"s", (0.15, -0.1))
    after(b" ", (0.0, 0.0))                  # stop
    os.write(master, b"3")
    assert spin_until(peer, master, screen, lambda: peer.gait_requests == ["pronk"]), "gait/set not called"
    assert spin_until(peer, master, screen, lambda: b"entering pronk" in screen), "the answer is shown"
    # the command keeps flowing at the fixed rate
    count, t0 = len(peer.twists), time.monotonic()
    spin_until(peer, master, screen, lambda: time.monotonic() - t0 > 1.0)
    assert len(peer.twists) - count >= 20, "50 Hz requested: at least 20 messages in a second"
    after(b"w", (0.05, 0.0))
    os.write(master, b"q")
    assert spin_until(peer, master, screen, lambda: proc.poll() is not None, 30), "q must quit"
    assert proc.returncode == 0, bytes(screen)[-2000:]
    spin_until(peer, master, screen, lambda: False, 0.5)
    assert last(peer) == (0.0, 0.0), "quitting sends a zero command last"
    assert termios.tcgetattr(slave) == saved, "the terminal settings are restored"


def test_teleop_refuses_to_run_without_a_terminal():
    out = subprocess.run([sys.executable, "-m", "nabi_bringup.teleop"], stdin=subprocess.DEVNULL,
                         capture_output=True, text=True, env=ros_env(SALT + 1), timeout=60)
    assert out.returncode == 2 and "not a terminal" in out.stderr
