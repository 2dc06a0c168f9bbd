"""bear_manager's command_wait_s: the bus cycles on the joint commands, not on a schedule of its
own. The real manager process against a BEAR emulator process on a pty, an rclpy probe in the
test process publishing commands. With a long command_wait_s (50 ms) and the rate cap far above
(1 kHz): no commands, about 20 cycles a second (the fallback); commands at 50 Hz, a cycle for
each of them. On the 1 kHz schedule of command_wait_s = 0 the manager cycles whatever the
commands do. Every wait is a condition on the manager's own diagnostics (cycle_rate_hz), and
the bound without commands is one a loaded machine can only undercut.
"""
from __future__ import annotations

import threading

import pytest

from nabi_model.names import JOINT_NAMES

from hw_graph import Processes, RosProbe, domain_id, graph_namespace, wait_for, write_config

pytestmark = pytest.mark.timeout(300)
T = 60.0
WAIT_S = 0.05  # command_wait_s: without commands, a cycle every 50 ms
COMMAND_PERIOD_S = 0.02


@pytest.fixture(autouse=True)
def no_leaked_threads_or_fds():
    """As in test_bear_manager_graph: the probe lives for the module (DDS file descriptors are
    no measure), the fixture stops every process it started."""
    before = set(threading.enumerate())
    yield
    extra = [t for t in threading.enumerate() if t not in before and t.is_alive()]
    assert not extra, f"threads left running: {extra}"


def damping_command():
    from nabi_msgs.msg import JointCommand
    m = JointCommand()
    m.name = list(JOINT_NAMES)
    m.mode = [3] * 6
    m.position_rad = m.velocity_rad_s = m.effort_nm = m.kp_nm_per_rad = [0.0] * 6
    m.kd_nm_s_per_rad = [0.1] * 6
    return m


@pytest.fixture(scope="module")
def manager(tmp_path_factory):
    from nabi_msgs.msg import JointCommand
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    tmp = tmp_path_factory.mktemp("bear_cycle")
    domain = domain_id(7)
    ns = graph_namespace(7)
    procs = Processes(tmp, domain)
    port = str(tmp / "front_port")
    config = write_config(tmp, {"front": port}, reply_timeout_s=0.02, retries=1,
                          command_timeout_s=0.5, measurement_timeout_s=0.5,
                          max_cycle_rate_hz=1000.0, command_wait_s=WAIT_S, publish_rate_hz=1000.0,
                          diagnostics_rate_hz=2.0)
    probe = None
    sending = threading.Event()
    stop = threading.Event()
    thread = None
    try:
        procs.start_emulator("emu_front", "nabi_hw.emulators.bear", port, "--ids", "1", "2", "3")
        procs.start("bear_front", "-m", "nabi_hw.nodes.bear_manager", "--ros-args",
                    "-r", f"__ns:={ns}", "-r", "__node:=bear_front", "-p", "chain:=front",
                    "-p", f"config_file:={config}")
        probe = RosProbe(domain, namespace=ns)
        probe.subscribe_diagnostics()
        pub = probe.node.create_publisher(JointCommand, "joint_commands",
                                          QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        msg = damping_command()

        def command():
            while not stop.wait(COMMAND_PERIOD_S):
                if sending.is_set():
                    pub.publish(msg)
        thread = threading.Thread(target=command, name="commander", daemon=True)
        thread.start()
        wait_for(lambda: probe.diagnostics("BEAR front chain"), T, "the manager's diagnostics",
                 detail=procs.logs)
        yield probe, sending, procs
    finally:
        stop.set()
        if thread is not None:
            thread.join(timeout=5)
        if probe is not None:
            probe.close()
        codes = procs.stop_all()
    assert codes["bear_front"] == 0, procs.logs()


def cycle_rate(probe) -> float | None:
    d = probe.diagnostics("BEAR front chain")
    return None if d is None else float(d[2]["cycle_rate_hz"])


def test_without_commands_the_bus_cycles_at_the_fallback_not_the_cap(manager):
    probe, sending, procs = manager
    sending.clear()
    # three diagnostics (each a new rate window) since: the rate of the fallback alone
    first = wait_for(lambda: probe.diagnostics("BEAR front chain"), T, "diagnostics")[3]
    wait_for(lambda: probe.diagnostics("BEAR front chain")[3] >= first + 3, T, "three rate windows",
             detail=procs.logs)
    rate = cycle_rate(probe)
    assert 0 < rate <= 1.5 / WAIT_S, f"{rate} cycles per second without commands"


def test_each_command_starts_a_cycle(manager):
    probe, sending, procs = manager
    sending.set()
    try:
        # commands every 20 ms, the fallback every 50 ms: cycling on the commands, well above it
        wait_for(lambda: (r := cycle_rate(probe)) is not None and r > 1.5 / WAIT_S, T,
                 "cycles on the commands", detail=lambda: f"rate {cycle_rate(probe)}\n{procs.logs()}")
    finally:
        sending.clear()
