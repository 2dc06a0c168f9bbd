"""Graph test: sim_node (lockstep) + estimator_node + gait_controller, real processes over DDS.

The test node plays the operator: asks for gaits over gait/set, sends cmd_vel, and measures the
robot from sim/ground_truth.
"""
import time

import numpy as np
import pytest
from nabi_testing.graph_processes import (claim_domain, isolated_env, start_node, stop_nodes,
                                          wait_until_spinning)
from nabi_testing import require

rclpy = require("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402

from nabi_model.stamps import stamp_s  # noqa: E402
from nabi_msgs.msg import ActuatorStatus, GaitState  # noqa: E402
from nabi_msgs.srv import SetGait  # noqa: E402

DOMAIN_ID = claim_domain("gait_controller_node_test")
QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture(scope="module")
def graph():
    env = isolated_env(DOMAIN_ID)
    procs = {"estimator": start_node("nabi_estimation.estimator_node", "-p", "use_sim_time:=true", env=env),
             "controller": start_node("nabi_control.gait_controller_node", "-p", "use_sim_time:=true", env=env)}
    wait_until_spinning(DOMAIN_ID, ("estimator", "gait_controller"))
    procs["sim"] = start_node("nabi_sim.sim_node", "-p", "clock_mode:=lockstep", "-p", "seed:=2",
                         "-p", "lockstep_timeout_s:=0.05", env=env)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    node = rclpy.create_node("operator", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    got = {"truth": [], "gait": [], "status": []}
    node.create_subscription(Odometry, "sim/ground_truth", got["truth"].append, QOS)
    node.create_subscription(GaitState, "gait/state", got["gait"].append, QOS)
    node.create_subscription(ActuatorStatus, "actuator_status", got["status"].append, QOS)
    cmd_pub = node.create_publisher(Twist, "cmd_vel", 10)

    def spin_until(cond, timeout_s=60.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not cond():
            executor.spin_once(timeout_sec=0.01)
        return cond()

    def set_gait(name):
        client = node.create_client(SetGait, "gait/set")
        assert client.wait_for_service(timeout_sec=30)
        future = client.call_async(SetGait.Request(gait=name))
        assert spin_until(future.done, 30)
        return future.result()

    try:
        yield {"node": node, "got": got, "spin_until": spin_until, "set_gait": set_gait,
               "cmd_pub": cmd_pub, "procs": procs}
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        stop_nodes(procs.values())


def sim_time(got):
    m = got["truth"][-1]
    return stamp_s(m.header.stamp)


def test_starts_passive_and_refuses_unsafe_transitions(graph):
    g = graph
    assert g["spin_until"](lambda: g["got"]["gait"], 60)
    assert g["got"]["gait"][-1].gait == "passive"
    refused = g["set_gait"]("pronk")
    assert not refused.success and "stand" in refused.message
    unknown = g["set_gait"]("moonwalk")
    assert not unknown.success and "unknown" in unknown.message
    assert g["spin_until"](lambda: g["got"]["status"], 30)
    assert list(g["got"]["status"][-1].torque_enable) == [3] * 6, "a passive controller commands damping"


def test_stands_up_and_balances(graph):
    g = graph
    ok = g["set_gait"]("stand")
    assert ok.success, ok.message
    got = g["got"]
    assert g["spin_until"](lambda: got["gait"][-1].gait == "stand" and got["gait"][-1].phase == "balance", 120)
    t0 = sim_time(got)
    assert g["spin_until"](lambda: sim_time(got) > t0 + 1.0, 60)
    z = got["truth"][-1].pose.pose.position.z
    assert z > 0.6, f"standing base height {z:.3f} m"
    assert not got["gait"][-1].fault


def test_pronks_in_place_with_events_and_clears_the_ground(graph):
    g = graph
    got = g["got"]
    ok = g["set_gait"]("pronk")
    assert ok.success, ok.message
    assert g["spin_until"](lambda: got["gait"][-1].gait == "pronk", 60)
    t0 = sim_time(got)
    first = len(got["truth"])
    assert g["spin_until"](lambda: sim_time(got) > t0 + 4.0, 240)
    events = {m.last_event for m in got["gait"] if m.gait == "pronk"}
    assert {"liftoff", "touchdown", "nadir"} <= events, f"events seen: {events}"
    z = np.array([m.pose.pose.position.z for m in got["truth"][first:]])
    assert z.max() - np.median(z) > 0.08, "the base must rise well above its stance height"
    assert not got["gait"][-1].fault, got["gait"][-1].fault_reason
    back = g["set_gait"]("stand")
    assert back.success


def test_walks_on_cmd_vel_and_stands_in_place_on_zero(graph):
    """VCOS walking through the graph: the estimator's odometry, the controller's OSC and the
    simulator over DDS in lockstep; progress measured from sim/ground_truth."""
    g = graph
    got = g["got"]
    assert g["spin_until"](lambda: got["gait"][-1].gait == "stand" and got["gait"][-1].phase == "balance", 120)
    ok = g["set_gait"]("walk")
    assert ok.success, ok.message
    forward = Twist()
    forward.linear.x = 0.25

    def walking_for(seconds):
        t0 = sim_time(got)

        def cond():
            g["cmd_pub"].publish(forward)
            return sim_time(got) > t0 + seconds or got["gait"][-1].fault
        return cond

    x0 = got["truth"][-1].pose.pose.position.x
    assert g["spin_until"](walking_for(10.0), 240)
    assert not got["gait"][-1].fault, got["gait"][-1].fault_reason
    steps = {(m.last_event, m.last_event_stamp.sec, m.last_event_stamp.nanosec)
             for m in got["gait"] if m.gait == "walk" and m.last_event in ("touchdown", "timeout")}
    dx = got["truth"][-1].pose.pose.position.x - x0
    assert len(steps) >= 8 and dx > 0.6, f"{len(steps)} steps, {dx:.2f} m in 10 s"
    forward.linear.x = 0.0
    assert g["spin_until"](lambda: (g["cmd_pub"].publish(forward) or
                                    got["gait"][-1].phase in ("standing", "damping")), 240)
    assert (got["gait"][-1].gait, got["gait"][-1].phase) == ("walk", "standing"), got["gait"][-1]


def test_undecodable_joint_states_are_counted_and_the_controller_runs_on(graph):
    """Bytes on joint_states that no reader can decode (a truncated message, rclpy's
    deserializer refuses it too) are counted on diagnostics; the controller keeps answering."""
    g = graph
    got, node = g["got"], g["node"]
    diagnostics = []
    node.create_subscription(DiagnosticArray, "diagnostics", diagnostics.append, 10)
    bad = node.create_publisher(JointState, "joint_states", QOS)
    assert g["spin_until"](lambda: bad.get_subscription_count() > 0, 30)

    def rejected():
        values = [kv.value for array in diagnostics for s in array.status if "gait controller" in s.name
                  for kv in s.values if kv.key == "rejected_joint_states"]
        return int(values[-1]) if values else None

    # the controller keeps only the latest joint state (a tick acts on the newest), so bad
    # messages sent in a burst may replace one another before it reads them: send them apart
    deadline = time.monotonic() + 30
    while (rejected() or 0) < 5 and time.monotonic() < deadline:
        bad.publish(b"\x00\x01\x00\x00\x07\x00\x00\x00")
        g["spin_until"](lambda: False, 0.05)
    assert (rejected() or 0) >= 5, rejected()
    t0 = sim_time(got)
    assert g["spin_until"](lambda: sim_time(got) > t0 + 0.5, 60), "lockstep must go on: answers continue"
    assert not got["gait"][-1].fault, got["gait"][-1].fault_reason
    # the estimator reads joint_states through rclpy: it must survive the same bytes
    assert all(proc.poll() is None for proc in g["procs"].values()), \
        {name: proc.poll() for name, proc in g["procs"].items()}


def test_gait_state_goes_on_after_a_sim_reset(graph):
    """After sim/reset simulated time starts again at 0; gait/state used to stay silent until
    the new time had caught up with the old (it waited for its rate limit in the old time)."""
    from nabi_msgs.srv import ResetSim
    g = graph
    got = g["got"]
    assert g["spin_until"](lambda: got["gait"] and got["truth"], 60)
    before_s = stamp_s(got["gait"][-1].header.stamp)
    assert before_s > 2.0, "the module's earlier runs give a clock well past 2 s"
    client = g["node"].create_client(ResetSim, "sim/reset")
    assert client.wait_for_service(timeout_sec=30)
    future = client.call_async(ResetSim.Request(keyframe="stand", seed=4))
    assert g["spin_until"](future.done, 30) and future.result().success
    n = len(got["gait"])

    def after_reset():
        return any(stamp_s(m.header.stamp) < 1.0 for m in got["gait"][n:])

    assert g["spin_until"](after_reset, 30), "no gait/state after the reset"
