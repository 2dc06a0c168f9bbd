"""Supervision of a running simulated graph (`scripts/nabi sim`'s module, its real processes).

The graph is the simulator and nabi_sim's hold_peer standing in for the gait controller
(`--controller hold_peer`: a controller-like peer that holds the stand pose), in a DDS domain
and namespace of its own; a test node watches actuator_status and diagnostics.
- Killing the controller-like node: the start script names it and exits non-zero; before the
  simulator is stopped the graph is told (an ERROR on diagnostics naming the dead node) and the
  simulated robot goes to damping (actuator_status torque_enable == TORQUE_DAMPING, 3).
- Killing the simulator itself: named, non-zero exit.
- Ctrl-C (SIGINT to the start script): everything stops, status 0.
In every case no node outlives the start script.
"""
import os
import signal
import subprocess
import sys
import time

import pytest
from nabi_testing import require

rclpy = require("rclpy")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from nabi_msgs.msg import ActuatorStatus  # noqa: E402
from nabi_ros import stamp_s  # noqa: E402
from nabi_ros.qos import DEFAULT_QOS  # noqa: E402
from nabi_testing.bringup_graph import Output, alive, domain_id, namespace, ros_env, started_pids, stop_process

ON, DAMPING = ActuatorStatus.TORQUE_ON, ActuatorStatus.TORQUE_DAMPING


class Watcher:
    def __init__(self, salt, ns):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id(salt))
        self.node = rclpy.create_node("supervision_watcher", namespace=ns, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.status: list[tuple[float, list[int]]] = []
        self.errors: list[DiagnosticStatus] = []
        self.error_stamps: list[float] = []
        self.node.create_subscription(ActuatorStatus, "actuator_status",
                                      lambda m: self.status.append((time.monotonic(), list(m.torque_enable))),
                                      DEFAULT_QOS)  # (reliable, 10 deep)
        self.node.create_subscription(DiagnosticArray, "diagnostics", self._on_diagnostics, 10)

    def _on_diagnostics(self, msg):
        errors = [s for s in msg.status if s.level == DiagnosticStatus.ERROR]
        self.errors += errors
        self.error_stamps += [stamp_s(msg.header.stamp)] * len(errors)

    def spin_until(self, condition, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not condition():
            self.executor.spin_once(timeout_sec=0.02)
        return condition()

    def close(self):
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def graph(request):
    salt = request.param
    ns = namespace(salt)
    proc = subprocess.Popen([sys.executable, "-m", "nabi_bringup.start_sim", "--headless", "--controller",
                             "hold_peer", "--clock", "lockstep", "--scheduling", "normal", "--namespace", ns,
                             # with its controller dead the lockstep simulator steps only on its
                             # 0.1 s timeout, so actuator_status (every 10 steps) comes once a
                             # second: the grace must hold several of them
                             "--damping-grace", "5.0"],
                            env=ros_env(salt), start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    output = Output(proc)
    watcher = Watcher(salt, ns)
    try:
        assert watcher.spin_until(lambda: watcher.status and watcher.status[-1][1] == [ON] * 6, 120), \
            f"the held robot never reported torque on; output:\n{output.text()[-3000:]}"
        yield proc, output, watcher
    finally:
        watcher.close()
        stop_process(proc)
        output.join()
        orphans = [name for name, pid in started_pids(output.text()).items() if alive(pid)]
        assert not orphans, f"nodes outlived the start script: {orphans}"


@pytest.mark.parametrize("graph", [31], indirect=True)
def test_a_dead_controller_is_named_the_graph_told_and_the_robot_damps(graph):
    proc, output, watcher = graph
    pids = started_pids(output.text())
    killed_at = time.monotonic()
    os.kill(pids["hold_peer"], signal.SIGKILL)
    assert watcher.spin_until(lambda: any(t > killed_at and te == [DAMPING] * 6 for t, te in watcher.status), 60), \
        f"no damping after the controller died; last status {watcher.status[-1:]}; output:\n{output.text()[-3000:]}"
    assert watcher.spin_until(lambda: any("hold_peer" in e.message for e in watcher.errors), 30), \
        "the graph was not told on diagnostics"
    # stamped with the simulated time, like the rest of the graph (it was the wall clock: 1.8e9 s)
    stamp = next(t for e, t in zip(watcher.errors, watcher.error_stamps) if "hold_peer" in e.message)
    assert 0.0 <= stamp < 3600.0, stamp  # zero when the alarm had not yet heard /clock
    assert proc.wait(timeout=60) != 0
    text = output.join()
    assert "node hold_peer died" in text
    assert "graph stopped: node hold_peer died" in text


@pytest.mark.parametrize("graph", [32], indirect=True)
def test_a_dead_simulator_is_named_and_the_script_fails(graph):
    proc, output, watcher = graph
    os.kill(started_pids(output.text())["sim"], signal.SIGKILL)
    assert proc.wait(timeout=60) != 0
    assert "graph stopped: node sim died with exit status -9" in output.join()


@pytest.mark.parametrize("graph", [33], indirect=True)
def test_ctrl_c_stops_every_node_cleanly(graph):
    proc, output, watcher = graph
    os.killpg(proc.pid, signal.SIGINT)  # what the terminal does on Ctrl-C: the start script's group
    assert proc.wait(timeout=60) == 0, output.join()[-3000:]
    text = output.join()
    assert "graph stopped: stopped on request" in text
    # no node raised inside a callback on its way out (nabi_ros.on_stop_signal)
    assert "Traceback" not in text and "Exception in" not in text, text[-3000:]
