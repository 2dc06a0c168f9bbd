"""Graph test: the real sim_node process exchanges real messages with a test node over DDS.

The simulator runs in lockstep; the test node answers every joint_states message with a command
stamped with the state's stamp (as a controller does), or withholds or corrupts answers.
DDS traffic is isolated per module (own ROS_DOMAIN_ID, localhost discovery).
"""
import math
import os
import subprocess
import sys
import time

import pytest
from nabi_testing.graph_processes import claim_domain, stop_nodes
from nabi_testing import require

rclpy = require("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Vector3  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402

from nabi_model import model as nabi_model  # noqa: E402
from nabi_model.names import JOINT_NAMES  # noqa: E402
from nabi_model.stamps import stamp_s  # noqa: E402
from nabi_msgs.msg import ActuatorStatus, FootContact, JointCommand  # noqa: E402
from nabi_msgs.srv import ApplyPush, ResetSim, SetGroundTilt  # noqa: E402
from nabi_ros.qos import STATE_QOS  # noqa: E402

DOMAIN_ID = claim_domain("sim_node_test")


class Peer:
    """The test's side of the graph: a node that records everything and can answer."""

    def __init__(self, context):
        self.node = rclpy.create_node("sim_test_peer", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.received = {name: [] for name in ("joint_states", "imu", "truth", "contacts", "status",
                                               "diagnostics", "clock")}
        self.answer = True
        self.corrupt = None  # a function that spoils the command
        q_stand = nabi_model.keyframe_qpos(nabi_model.load_mujoco(), "stand")[7:13].tolist()
        n = len(JOINT_NAMES)
        self.cmd = JointCommand(name=list(JOINT_NAMES), mode=[JointCommand.MODE_IMPEDANCE] * n,
                                position_rad=q_stand, velocity_rad_s=[0.0] * n, effort_nm=[0.0] * n,
                                kp_nm_per_rad=[200.0] * n, kd_nm_s_per_rad=[3.0] * n)
        self.pub = self.node.create_publisher(JointCommand, "joint_commands", STATE_QOS)
        subs = (("joint_states", JointState, self._on_joint), ("imu/data", Imu, None),
                ("sim/ground_truth", Odometry, None), ("sim/contacts", FootContact, None),
                ("actuator_status", ActuatorStatus, None), ("diagnostics", DiagnosticArray, None),
                ("/clock", Clock, None))
        keys = ("joint_states", "imu", "truth", "contacts", "status", "diagnostics", "clock")
        for (topic, kind, cb), key in zip(subs, keys):
            self.node.create_subscription(kind, topic, cb or (lambda m, k=key: self.received[k].append(m)),
                                          STATE_QOS if key != "diagnostics" else 10)

    def _on_joint(self, msg):
        self.received["joint_states"].append(msg)
        if self.answer:
            cmd = self.cmd
            if self.corrupt is not None:
                cmd = self.corrupt(cmd)
            if not isinstance(cmd, bytes):  # bytes: published as they are (malformed on purpose)
                cmd.header.stamp = msg.header.stamp
            self.pub.publish(cmd)

    def spin_until(self, condition, timeout_s=30.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return condition()

    def call(self, kind, name, request, timeout_s=20.0):
        client = self.node.create_client(kind, name)
        assert client.wait_for_service(timeout_sec=timeout_s), f"{name} not offered"
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout_s)
        return future.result()

    def diagnostics_value(self, key):
        for array in reversed(self.received["diagnostics"]):
            for status in array.status:
                for kv in status.values:
                    if kv.key == key:
                        return kv.value
        return None


@pytest.fixture(scope="module")
def graph():
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.Popen(
        [sys.executable, "-m", "nabi_sim.sim_node", "--ros-args", "-p", "clock_mode:=lockstep",
         "-p", "lockstep_timeout_s:=0.02", "-p", "seed:=5", "-p", "diagnostics_rate_hz:=20.0"],
        env=env, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    peer = Peer(context)
    try:
        yield peer, proc
    finally:
        peer.node.destroy_node()
        rclpy.shutdown(context=context)
        stop_nodes([proc])


def test_state_flows_and_the_robot_stands_on_answered_commands(graph):
    peer, proc = graph
    assert peer.spin_until(lambda: len(peer.received["joint_states"]) >= 1500, 90), \
        f"too few joint_states; sim output:\n{proc.stdout.read() if proc.poll() is not None else ''}"
    js = peer.received["joint_states"]
    assert list(js[-1].name) == list(JOINT_NAMES)
    stamps = [stamp_s(m.header.stamp) for m in js[-500:]]
    steps = [b - a for a, b in zip(stamps, stamps[1:])]
    assert all(abs(s - 0.001) < 1e-6 for s in steps), "lockstep must publish every 1 ms of sim time"
    # IMU at 400 Hz of simulated time: 0.4 samples per state
    assert peer.spin_until(lambda: len(peer.received["imu"]) >= 0.35 * len(peer.received["joint_states"]))
    imu = peer.received["imu"][-1]
    assert imu.header.frame_id == "base_link" and abs(imu.linear_acceleration.z - 9.81) < 0.5
    truth = peer.received["truth"][-1]
    assert truth.header.frame_id == "world" and truth.child_frame_id == "base_link"
    assert abs(truth.pose.pose.position.z - 0.75) < 0.02, "held in impedance mode, the robot stands"
    assert all(peer.received["contacts"][-1].in_contact)
    assert peer.received["status"] and list(peer.received["status"][-1].torque_enable) == [1] * 6
    clock = peer.received["clock"][-1].clock
    assert stamp_s(clock) >= stamps[-1] - 0.01


def test_bad_commands_are_rejected_counted_and_the_sim_keeps_running(graph):
    peer, _ = graph
    before = len(peer.received["joint_states"])

    def nan_effort(cmd):
        bad = JointCommand(name=cmd.name, mode=cmd.mode, position_rad=cmd.position_rad,
                           velocity_rad_s=cmd.velocity_rad_s, effort_nm=[math.nan] * 6,
                           kp_nm_per_rad=cmd.kp_nm_per_rad, kd_nm_s_per_rad=cmd.kd_nm_s_per_rad)
        return bad

    peer.corrupt = nan_effort
    assert peer.spin_until(lambda: int(peer.diagnostics_value("rejected_commands") or 0) >= 50, 60)
    assert "nan" in peer.diagnostics_value("last_rejection")
    peer.corrupt = lambda cmd: JointCommand(name=["ankle"], mode=[0], position_rad=[0.0],
                                            velocity_rad_s=[0.0], effort_nm=[0.0], kp_nm_per_rad=[0.0],
                                            kd_nm_s_per_rad=[0.0])
    assert peer.spin_until(lambda: "unknown joint" in (peer.diagnostics_value("last_rejection") or ""), 60)
    # bytes that are no JointCommand at all (a truncated CDR message): counted, never applied
    rejected = int(peer.diagnostics_value("rejected_commands"))
    peer.corrupt = lambda cmd: b"\x00\x01\x00\x00\x07\x00\x00\x00"
    assert peer.spin_until(lambda: "undecodable" in (peer.diagnostics_value("last_rejection") or ""), 60)
    assert int(peer.diagnostics_value("rejected_commands")) > rejected
    # unanswered, the lockstep clock steps on its timeout: slower, but it keeps stepping
    assert len(peer.received["joint_states"]) > before + 20, "the simulation must keep stepping"
    peer.corrupt = None


def test_withheld_commands_go_stale_and_the_actuators_damp(graph):
    peer, _ = graph
    peer.answer = False
    assert peer.spin_until(lambda: (peer.received["status"]
                                    and list(peer.received["status"][-1].torque_enable) == [3] * 6), 60)
    assert peer.spin_until(lambda: "stale" in (peer.diagnostics_value("fault") or ""), 30)
    peer.answer = True
    assert peer.spin_until(lambda: list(peer.received["status"][-1].torque_enable) == [1] * 6, 60)


def test_joint_position_limits_are_the_robots(graph):
    """Issue 19 item 8: the simulator applies the hardware managers' limits, joint positions
    included (hip yaw +-0.5 rad in the shipped hardware.yaml): a command that drives the front
    hip yaw out past its limit damps, as on the robot, and says why; one that brings it back in
    is applied again."""
    peer, _ = graph
    q_stand = list(peer.cmd.position_rad)
    out = JointCommand(name=peer.cmd.name, mode=peer.cmd.mode, position_rad=[0.9] + q_stand[1:],
                       velocity_rad_s=peer.cmd.velocity_rad_s, effort_nm=peer.cmd.effort_nm,
                       kp_nm_per_rad=peer.cmd.kp_nm_per_rad, kd_nm_s_per_rad=peer.cmd.kd_nm_s_per_rad)
    peer.corrupt = lambda cmd: out
    assert peer.spin_until(lambda: "limit" in (peer.diagnostics_value("fault") or ""), 60), \
        peer.diagnostics_value("fault")
    assert peer.spin_until(lambda: list(peer.received["status"][-1].torque_enable)[0] == 3, 30)
    i = peer.received["joint_states"][-1].name.index(JOINT_NAMES[0])
    assert max(m.position[i] for m in peer.received["joint_states"][-200:]) > 0.5
    peer.corrupt = None
    assert peer.spin_until(lambda: list(peer.received["status"][-1].torque_enable) == [1] * 6, 60)


def test_experiment_services(graph):
    peer, _ = graph
    # a bad push is refused with a reason
    bad = peer.call(ApplyPush, "sim/push", ApplyPush.Request(force_world_n=Vector3(x=math.nan), duration_s=0.1))
    assert not bad.success and "finite" in bad.message
    ok = peer.call(ApplyPush, "sim/push", ApplyPush.Request(force_world_n=Vector3(y=60.0), duration_s=0.1))
    assert ok.success
    assert peer.spin_until(lambda: peer.received["truth"][-1].twist.twist.linear.y > 0.05, 30)
    tilt = peer.call(SetGroundTilt, "sim/ground_tilt", SetGroundTilt.Request(pitch_rad=3.0))
    assert not tilt.success
    unknown = peer.call(ResetSim, "sim/reset", ResetSim.Request(keyframe="handstand", seed=1))
    assert not unknown.success and "handstand" in unknown.message
    # withhold answers: the lockstep clock then steps only on its timeout, slowly enough that
    # this test process (which also is the sim's controller) never falls behind its queues
    peer.answer = False
    before = len(peer.received["truth"])
    reset = peer.call(ResetSim, "sim/reset", ResetSim.Request(keyframe="pronk", seed=9))
    assert reset.success

    def restarted_in_the_pronk_stance():
        # the clock restarts at 0 with the base at the keyframe's 0.54 m (the peer's commands
        # then move it on, so look at the first states after the reset, not the latest)
        return any(m.header.stamp.sec == 0 and m.header.stamp.nanosec < 20_000_000
                   and abs(m.pose.pose.position.z - 0.5406) < 0.005
                   for m in peer.received["truth"][before:])

    assert peer.spin_until(restarted_in_the_pronk_stance, 30), [
        (m.header.stamp.sec, m.header.stamp.nanosec, round(m.pose.pose.position.z, 4))
        for m in peer.received["truth"][before:before + 5]]
    peer.answer = True


def states_within(peer, seconds):
    """joint_states received during `seconds` of wall time from now."""
    before = len(peer.received["joint_states"])
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        peer.executor.spin_once(timeout_sec=0.01)
    return len(peer.received["joint_states"]) - before


def test_a_future_stamped_command_answers_nothing(graph):
    """One command stamped in the future (a node stamping with the wall clock) used to count as
    the answer to every later state: the lockstep clock then ran free and the robot dropped.
    A command answers the state it names; with answers withheld the clock steps only on its
    0.02 s timeout (at most 50 steps a second; a loaded machine only makes it fewer)."""
    peer, _ = graph
    peer.answer = True
    assert peer.spin_until(lambda: len(peer.received["joint_states"]) > 10, 30)
    future = JointCommand(name=list(JOINT_NAMES), mode=[JointCommand.MODE_DAMPING] * 6,
                          position_rad=[0.0] * 6, velocity_rad_s=[0.0] * 6, effort_nm=[0.0] * 6,
                          kp_nm_per_rad=[0.0] * 6, kd_nm_s_per_rad=[0.0] * 6)
    future.header.stamp.sec = 100_000
    peer.answer = False
    peer.pub.publish(future)
    states_within(peer, 0.3)  # the future command has arrived
    assert states_within(peer, 1.0) < 100
    peer.answer = True


def test_answers_in_flight_across_a_reset_answer_nothing(graph):
    """Answers stamped before a reset used to answer the states after it until the clock caught
    up with them (3-5 s of sim time ignoring the controller). After the reset, with answers
    withheld, the clock steps only on its timeout."""
    peer, _ = graph
    peer.answer = True
    assert peer.spin_until(lambda: (peer.received["joint_states"][-1].header.stamp.sec >= 1), 120)
    peer.answer = False  # the answers already sent are still in flight or queued
    reset = peer.call(ResetSim, "sim/reset", ResetSim.Request(keyframe="stand", seed=3))
    assert reset.success
    assert states_within(peer, 1.0) < 100
    peer.answer = True
    # and the clock runs on with answers again (no sprint, no stall)
    assert peer.spin_until(lambda: peer.received["joint_states"][-1].header.stamp.nanosec > 200_000_000
                           or peer.received["joint_states"][-1].header.stamp.sec >= 1, 60)
