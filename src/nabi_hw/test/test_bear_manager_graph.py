"""The real bear_manager processes (front and back) against BEAR emulator processes on ptys,
with an rclpy probe in the test process: joint states flow and merge; commands reach the
actuators' registers (the emulators' state files); bad commands are rejected and counted; the
command watchdog damps; e-stop; the BEAR watchdog as second line; unplug/replug recovers
without a restart; corrupted traffic (on the back chain, all along) is counted and survived.

One graph serves the whole module (process start-up is the expensive part on two cores); each
test first puts the graph in the state it needs. Timeouts are generous and every wait is a
condition, so a loaded machine makes the tests slower, not flaky.
"""
from __future__ import annotations

import math
import signal
import threading

import pytest

from nabi_model.names import JOINT_NAMES, LEG_NAMES, leg_joint_names

from hw_graph import (Processes, RosProbe, domain_id, graph_namespace, read_state, wait_for,
                      write_config)

pytestmark = pytest.mark.timeout(300)
T = 45.0  # generous wait for anything that crosses processes
IDS = {"front": (1, 2, 3), "back": (4, 5, 6)}
K_T = 0.53


@pytest.fixture(autouse=True)
def no_leaked_threads_or_fds():
    """Overrides the package's check: this module's rclpy probe lives for the module, and DDS
    opens sockets and shared memory as peers appear, so file descriptors are not a measure here;
    the graph fixture stops every process it started (asserted at its teardown)."""
    before = set(threading.enumerate())
    yield
    extra = [t for t in threading.enumerate() if t not in before and t.is_alive()]
    assert not extra, f"threads left running: {extra}"


def good_command():
    """Front: impedance on hip yaw (kp 5.3 N m/rad, kd 0.53, 0.53 N m feed-forward), the others
    impedance at zero gains; back: position on yaw and pitch, a small torque on the knee."""
    from nabi_msgs.msg import JointCommand

    m = JointCommand()
    m.name = list(JOINT_NAMES)
    m.mode = [3, 3, 3, 2, 2, 0]
    m.position_rad = [0.3, 0.0, 0.0, 0.0, 0.1, 0.0]
    m.velocity_rad_s = [0.0] * 6
    m.effort_nm = [0.53, 0.0, 0.0, 0.0, 0.0, 0.0106]
    m.kp_nm_per_rad = [5.3, 0.0, 0.0, 0.0, 0.0, 0.0]
    m.kd_nm_s_per_rad = [0.53, 0.0, 0.0, 0.0, 0.0, 0.0]
    return m


class Commander:
    """Publishes the current joint command at 50 Hz from its own thread (None: silent)."""

    def __init__(self, probe: RosProbe):
        from nabi_msgs.msg import JointCommand
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self.pub = probe.node.create_publisher(
            JointCommand, "joint_commands", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.msg = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="commander", daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.wait(0.02):
            msg = self.msg
            if msg is not None:
                self.pub.publish(msg)

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=5)


class Graph:
    def __init__(self, procs: Processes, probe: RosProbe, state_files: dict, emulators: dict):
        self.procs, self.probe, self.state_files, self.emulators = procs, probe, state_files, emulators
        self.commander = Commander(probe)

    def actuators(self, chain: str) -> dict | None:
        snap = read_state(self.state_files[chain])
        return None if snap is None else {int(k): v for k, v in snap["actuators"].items()}

    def status(self, chain: str, actuator: int, name: str):
        acts = self.actuators(chain)
        return None if acts is None else acts[actuator]["status"][name]

    def config(self, chain: str, actuator: int, name: str):
        acts = self.actuators(chain)
        return None if acts is None else acts[actuator]["config"][name]

    def torque_enable(self, chain: str) -> list | None:
        acts = self.actuators(chain)
        return None if acts is None else [acts[i]["status"]["torque_enable"] for i in IDS[chain]]

    def diag(self, chain: str):
        return self.probe.diagnostics(f"BEAR {chain} chain")

    def detail(self) -> str:
        lines = [f"{c}: te={self.torque_enable(c)} diag={self.diag(c)}" for c in LEG_NAMES]
        return "\n".join(lines) + "\n" + self.procs.logs()

    def wait(self, cond, what: str, timeout_s: float = T):
        return wait_for(cond, timeout_s, what, detail=self.detail)

    def enable(self, chain: str, on: bool = True):
        from std_srvs.srv import SetBool

        return self.probe.call(SetBool, f"{chain}/enable", SetBool.Request(data=on))

    def arm(self):
        """Commands flowing, both chains enabled, every actuator torque on."""
        self.commander.msg = good_command()
        for chain in LEG_NAMES:
            self.wait(lambda chain=chain: not self.diag(chain) or
                      not self.diag(chain)[2].get("faults"), f"{chain} free of faults")
            r = self.enable(chain)
            assert r.success, r.message
        for chain in LEG_NAMES:
            self.wait(lambda chain=chain: self.torque_enable(chain) == [1, 1, 1],
                      f"{chain} actuators torque on")


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    from diagnostic_msgs.msg import DiagnosticArray  # noqa: F401  (fail early without ROS)
    from nabi_msgs.msg import ActuatorStatus, JointCommand
    from sensor_msgs.msg import JointState

    tmp = tmp_path_factory.mktemp("bear_graph")
    domain = domain_id(1)
    ns = graph_namespace(1)
    procs = Processes(tmp, domain)
    ports = {c: str(tmp / f"{c}_port") for c in LEG_NAMES}
    state = {c: str(tmp / f"{c}.json") for c in LEG_NAMES}
    config = write_config(
        tmp, ports, reply_timeout_s=0.02, retries=1, watchdog_timeout_s=0.3,
        command_timeout_s=0.5, measurement_timeout_s=0.5, max_cycle_rate_hz=300.0,
        publish_rate_hz=100.0, status_rate_hz=20.0, diagnostics_rate_hz=5.0,
        joint_states={"max_skew_s": 0.1, "status_max_skew_s": 0.5},
        chains={"back": {"polarity": [1, 1, -1], "offsets_rad": [0.0, 0.2, 0.0]}})
    probe = None
    g = None
    try:
        common = ("--state-period-s", "0.05")
        procs.start_emulator("emu_front", "nabi_hw.emulators.bear", ports["front"],
                             "--ids", "1", "2", "3", "--state-file", state["front"], *common)
        procs.start_emulator("emu_back", "nabi_hw.emulators.bear", ports["back"],
                             "--ids", "4", "5", "6", "--initial-positions-rad", "0", "0.7", "-0.2",
                             "--corrupt-probability", "0.03", "--drop-probability", "0.01",
                             "--seed", "3", "--state-file", state["back"], *common)
        for chain in LEG_NAMES:
            procs.start(f"bear_{chain}", "-m", "nabi_hw.nodes.bear_manager", "--ros-args",
                        "-r", f"__ns:={ns}", "-r", f"__node:=bear_{chain}", "-p", f"chain:={chain}",
                        "-p", f"config_file:={config}")
        probe = RosProbe(domain, namespace=ns)
        for topic in ("joint_states", "hw/front/joint_states", "hw/back/joint_states"):
            probe.subscribe(JointState, topic)
        probe.subscribe(ActuatorStatus, "actuator_status")
        probe.subscribe(JointCommand, "hw/front/applied_command")
        probe.subscribe_diagnostics()
        g = Graph(procs, probe, state, {"front": procs.procs["emu_front"],
                                        "back": procs.procs["emu_back"]})
        g.wait(lambda: probe.count("joint_states") > 5 and g.diag("front") and g.diag("back"),
               "both managers up and merged joint_states flowing", timeout_s=90)
        yield g
    finally:
        if g is not None:
            g.commander.stop()
        if probe is not None:
            probe.close()
        codes = procs.stop_all()
    # a manager stopped by SIGINT exits 0, after damping its actuators
    assert codes["bear_front"] == 0 and codes["bear_back"] == 0, procs.logs()


def test_joint_states_flow_and_merge(graph):
    g = graph
    g.commander.msg = None
    for chain in LEG_NAMES:
        assert g.enable(chain, False).success
    js = g.wait(lambda: g.probe.latest("joint_states"), "merged joint_states")
    assert list(js.name) == list(JOINT_NAMES)
    for chain in LEG_NAMES:
        half = g.wait(lambda chain=chain: g.probe.latest(f"hw/{chain}/joint_states"), chain)
        assert tuple(half.name) == leg_joint_names(chain)
    # back chain: offset 0.2 on hip pitch (actuator at 0.7), polarity -1 on the knee (at -0.2)
    pos = dict(zip(js.name, js.position))
    assert pos["back_hip_pitch"] == pytest.approx(0.5, abs=1e-3)
    assert pos["back_knee"] == pytest.approx(0.2, abs=1e-3)
    assert pos["front_hip_yaw"] == pytest.approx(0.0, abs=1e-3)
    assert len(js.velocity) == len(js.effort) == 6
    st = g.wait(lambda: g.probe.latest("actuator_status"), "merged actuator_status")
    assert list(st.name) == list(JOINT_NAMES) and len(st.current_a) == 6
    g.wait(lambda: g.torque_enable("front") == [3, 3, 3] and g.torque_enable("back") == [3, 3, 3],
           "passive: BEAR damping everywhere")
    for chain in LEG_NAMES:
        level, message, values, _ = g.wait(lambda chain=chain: g.diag(chain), chain)
        assert "damping until" in message and values["enabled"] == "False"
        assert float(values["cycle_rate_hz"]) >= 0
    for chain in LEG_NAMES:  # the bus loop's deadline accounting: one tick per published half
        level, message, values, _ = g.wait(
            lambda chain=chain: (d := g.diag(chain)) and int(d[2]["loop_ticks"]) > 10 and d, chain)
        assert values["loop_period_ms"] == "10.000" and int(values["loop_overruns"]) >= 0
        assert float(values["loop_busy_ms_p50"]) > 0
    # limits and the BEAR watchdog (second line of defence) are programmed
    assert g.config("front", 1, "watchdog_timeout") == 300_000
    assert g.config("back", 5, "limit_position_min") == pytest.approx(-3.05 + 0.2, abs=1e-5)
    assert g.config("back", 6, "limit_position_max") == pytest.approx(8 * math.pi, abs=1e-4)
    assert g.config("front", 2, "limit_i_max") == pytest.approx(60.0)  # the shipped max_current_a (BEAR rating)
    merger = g.probe.diagnostics("joint_states merger")
    assert merger is not None and int(merger[2]["combined"]) > 0


def test_commands_reach_the_actuator_registers(graph):
    g = graph
    g.arm()
    # front hip yaw, direct force: P = kp/K_T = 10 A/rad, D = kd/K_T = 1 A s/rad, iq_ff = 1 A
    g.wait(lambda: g.config("front", 1, "mode") == 3
           and g.config("front", 1, "p_gain_force") == pytest.approx(10.0, rel=1e-5)
           and g.config("front", 1, "d_gain_force") == pytest.approx(1.0, rel=1e-5)
           and g.status("front", 1, "goal_iq") == pytest.approx(1.0, rel=1e-5)
           and g.status("front", 1, "goal_position") == pytest.approx(0.3, rel=1e-5),
           "front impedance registers")
    # back: position mode with the 0.2 rad offset; torque mode, polarity -1: -0.0106/0.53 A
    g.wait(lambda: g.config("back", 5, "mode") == 2
           and g.status("back", 5, "goal_position") == pytest.approx(0.3, rel=1e-5)
           and g.config("back", 6, "mode") == 0
           and g.status("back", 6, "goal_iq") == pytest.approx(-0.02, rel=1e-4),
           "back position and torque registers")
    # the position loop brings back_hip_pitch to 0.1 rad in the joint frame
    g.wait(lambda: abs(dict(zip(JOINT_NAMES, g.probe.latest("joint_states").position))
                       ["back_hip_pitch"] - 0.1) < 0.01, "back_hip_pitch at its goal")
    st = g.wait(lambda: (lambda s: s if s is not None and list(s.torque_enable) == [1] * 6
                         else None)(g.probe.latest("actuator_status")), "status: torque on")
    assert list(st.mode) == [3, 3, 3, 2, 2, 0]
    applied = g.wait(lambda: g.probe.latest("hw/front/applied_command"), "applied command")
    assert applied.effort_nm[0] == pytest.approx(0.53) and applied.mode[0] == 3


def test_bad_commands_are_rejected_and_counted(graph):
    from nabi_msgs.msg import JointCommand

    g = graph
    g.arm()
    before = {c: int(g.wait(lambda c=c: g.diag(c), c)[2]["rejected_commands"]) for c in LEG_NAMES}
    nan = good_command()
    nan.effort_nm = [float("nan")] + [0.0] * 5
    unknown = JointCommand(name=["front_ankle"], mode=[0], position_rad=[0.0],
                           velocity_rad_s=[0.0], effort_nm=[5.0], kp_nm_per_rad=[0.0],
                           kd_nm_s_per_rad=[0.0])
    # bytes no reader can decode (a truncated message): the managers read joint_commands raw
    truncated = b"\x00\x01\x00\x00\x07\x00\x00\x00"
    for bad, words in ((nan, "nan"), (unknown, "unknown joint 'front_ankle'"),
                       (truncated, "undecodable joint command (8 bytes)")):
        g.commander.pub.publish(bad)
        for c in LEG_NAMES:
            g.wait(lambda c=c: words in g.diag(c)[2]["last_rejection"].lower(),
                   f"{c} names the rejection {words!r}")
    for c in LEG_NAMES:
        g.wait(lambda c=c: int(g.diag(c)[2]["rejected_commands"]) >= before[c] + 3,
               f"{c} counts all three rejections")
    # nothing of them was applied: the good command still holds
    assert g.status("front", 1, "goal_iq") == pytest.approx(1.0, rel=1e-5)
    assert g.torque_enable("front") == [1, 1, 1]


def test_command_watchdog_damps_when_commands_stop(graph):
    g = graph
    g.arm()
    g.commander.msg = None  # the controller goes quiet
    for chain in LEG_NAMES:
        g.wait(lambda chain=chain: g.torque_enable(chain) == [3, 3, 3], f"{chain} damping")
        g.wait(lambda chain=chain: "stale command" in g.diag(chain)[2]["command_fault"],
               f"{chain} names the stale command")
        assert g.diag(chain)[0] == 1  # WARN
    g.commander.msg = good_command()  # fresh commands resume (as in the simulator)
    for chain in LEG_NAMES:
        g.wait(lambda chain=chain: g.torque_enable(chain) == [1, 1, 1], f"{chain} resumes")


def test_estop_damps_every_actuator_until_enabled(graph):
    from std_srvs.srv import Trigger

    g = graph
    g.arm()
    r = g.probe.call(Trigger, "estop", Trigger.Request())
    assert r.success and "back/estop" in r.message, r.message
    for chain in LEG_NAMES:
        g.wait(lambda chain=chain: g.torque_enable(chain) == [3, 3, 3], f"{chain} e-stopped")
        g.wait(lambda chain=chain: g.diag(chain)[2]["estopped"] == "True", f"{chain} says e-stop")
    # commands keep coming but the e-stop holds until a deliberate enable
    n = g.probe.count("hw/front/joint_states")
    g.wait(lambda: g.probe.count("hw/front/joint_states") > n + 20, "time passing")
    assert g.torque_enable("front") == [3, 3, 3] and g.torque_enable("back") == [3, 3, 3]
    assert g.enable("front").success
    g.wait(lambda: g.torque_enable("front") == [1, 1, 1], "front re-armed")
    assert g.torque_enable("back") == [3, 3, 3]
    r = g.probe.call(Trigger, "back/estop", Trigger.Request())  # the per-chain service
    assert r.success
    assert g.enable("back").success
    g.wait(lambda: g.torque_enable("back") == [1, 1, 1], "back re-armed")


def test_bear_watchdog_is_the_second_line_and_the_view_stays_consistent(graph):
    """Freeze the back manager (SIGSTOP): its knee, in torque mode (0), damps by itself once no
    write came for watchdog_timeout_s; meanwhile the front goes on publishing its half but the
    combined joint_states stops, never mixing fresh and stale joints."""
    g = graph
    g.arm()
    manager = g.procs.procs["bear_back"]
    manager.send_signal(signal.SIGSTOP)
    try:
        g.wait(lambda: g.status("back", 6, "torque_enable") == 3, "BEAR watchdog trips")
        assert g.actuators("back")[6]["error_flags"] & 0x08  # watchdog flag
        front = g.probe.count("hw/front/joint_states")
        g.wait(lambda: g.probe.count("hw/front/joint_states") > front + 20, "front half goes on")
        # what was in flight when the watchdog tripped has arrived by now (a loaded CI machine
        # delivered 7 more than a fixed allowance of 2): from here the combined view stays still
        merged = g.probe.count("joint_states")
        front = g.probe.count("hw/front/joint_states")
        g.wait(lambda: g.probe.count("hw/front/joint_states") > front + 20, "front half goes on")
        assert g.probe.count("joint_states") == merged, "fresh and stale joints were combined"
    finally:
        manager.send_signal(signal.SIGCONT)
    g.wait(lambda: g.probe.count("joint_states") > merged + 10, "combined view back")
    # the manager notices (a latched fault or a stale-command re-arm), and can be re-armed
    r = g.wait(lambda: (lambda r: r if r.success else None)(g.enable("back")), "back re-enabled")
    assert r.success
    g.wait(lambda: g.torque_enable("back") == [1, 1, 1], "back torque on again")


def test_corrupted_traffic_is_counted_and_survived(graph):
    g = graph
    g.arm()
    _, _, values, _ = g.wait(lambda: (lambda d: d if d and int(d[2]["cycles"]) > 1000 else None)(
        g.diag("back")), "enough back cycles")
    counted = sum(int(values[k]) for k in ("checksum_errors", "length_errors", "truncated",
                                           "status_byte_errors", "id_errors"))
    assert counted > 0 and int(values["timeouts"]) > 0 and int(values["retries"]) > 0, values
    assert int(values["complete_cycles"]) > 0.8 * int(values["cycles"])
    snap = read_state(g.state_files["back"])
    assert snap["faults"]["corrupted"] > 0 and snap["faults"]["dropped"] > 0
    assert values["faults"] == ""  # survived: no fault, still armed
    assert g.torque_enable("back") == [1, 1, 1]
    n = g.probe.count("hw/back/joint_states")
    g.wait(lambda: g.probe.count("hw/back/joint_states") > n + 20, "back half keeps flowing")


def test_unplug_replug_recovers_without_restart(graph):
    g = graph
    g.arm()
    manager = g.procs.procs["bear_front"]
    pid = manager.pid
    g.emulators["front"].send_signal(signal.SIGUSR1)  # the USB adapter is pulled
    g.wait(lambda: "disconnected" in g.diag("front")[2]["faults"], "front names the fault")
    level, message, values, _ = g.diag("front")
    assert level == 2 and values["enabled"] == "False"
    # no stale front halves: the front count comes to rest while the back half flows. What was
    # in flight when the port went away may still arrive (beside two CPU hogs 3 front halves
    # came after the fault was seen, against a fixed allowance of 2 once), so the count is taken
    # over windows of 20 back halves until one holds no front half; a manager that kept
    # publishing front halves would put some in every window
    for _ in range(5):
        half = g.probe.count("hw/front/joint_states")
        back = g.probe.count("hw/back/joint_states")
        g.wait(lambda: g.probe.count("hw/back/joint_states") > back + 20, "back goes on")
        if g.probe.count("hw/front/joint_states") == half:
            break
    else:
        raise AssertionError("front halves still published in every window of 20 back halves")
    assert not g.enable("front").success  # refused while the port is away
    g.emulators["front"].send_signal(signal.SIGUSR2)  # plugged back in
    g.wait(lambda: g.diag("front")[2]["faults"] == ""
           and int(g.diag("front")[2]["reconnects"]) >= 1, "front reconnects")
    assert "disabled after fault" in g.diag("front")[1]  # latched: never re-armed on its own
    g.wait(lambda: g.torque_enable("front") == [3, 3, 3], "front re-programmed to damping")
    assert g.enable("front").success
    g.wait(lambda: g.torque_enable("front") == [1, 1, 1]
           and g.status("front", 1, "goal_iq") == pytest.approx(1.0, rel=1e-5),
           "commands reach the front again")
    assert manager.poll() is None and manager.pid == pid  # the same process
    n = g.probe.count("joint_states")
    g.wait(lambda: g.probe.count("joint_states") > n + 10, "combined view flowing again")
