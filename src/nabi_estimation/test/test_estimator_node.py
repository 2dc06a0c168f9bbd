"""Graph test: the real estimator_node on the real sim_node (lockstep paced at 1x, held standing
by hold_peer).

Checks odom flows at the IMU rate with the contract's frames and covariances, tracks the
simulator's ground truth through a lateral push, and never publishes non-finite output when
corrupt IMU samples are injected.
"""
import math
import time

import numpy as np
import pytest
from nabi_testing.graph_processes import (claim_domain, isolated_env, start_node, stop_nodes,
                                          wait_until_spinning)
from nabi_testing import require

rclpy = require("rclpy")
from geometry_msgs.msg import Vector3  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from nabi_model.stamps import stamp_s  # noqa: E402
from nabi_msgs.msg import EstimatorStatus, FootContact  # noqa: E402
from nabi_msgs.srv import ApplyPush  # noqa: E402

DOMAIN_ID = claim_domain("estimator_node_test")
# 1 s of 1 kHz truth: a test process starved for a moment catches up instead of losing samples
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


class Received:
    """Messages of one topic as they arrive: the subscription keeps only the bytes (so a test
    process starved of CPU keeps up with 1 kHz truth), deserialized when the test reads them."""

    def __init__(self, msg_type):
        self.msg_type, self.raw, self._cache = msg_type, [], {}

    def append(self, data: bytes) -> None:
        self.raw.append(data)

    def __len__(self):
        return len(self.raw)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self.raw)))]
        k = k + len(self.raw) if k < 0 else k
        if k not in self._cache:
            self._cache[k] = deserialize_message(self.raw[k], self.msg_type)
        return self._cache[k]

    def __iter__(self):
        return (self[i] for i in range(len(self.raw)))


@pytest.fixture(scope="module")
def graph():
    env = isolated_env(DOMAIN_ID)
    procs = [start_node("nabi_sim.tools.hold_peer", env=env),
             start_node("nabi_estimation.estimator_node", env=env)]
    wait_until_spinning(DOMAIN_ID, ("hold_peer", "estimator"))
    # lockstep paced at a quarter of real time: hold_peer answers so fast that the unpaced
    # simulator outruns this test's subscriber, and at 1x (the graph's default) and 0.5x CI,
    # testing another package's closed loops on the other core, starved this process until it
    # lost a third of the estimates or 85 ms of them in a row (the estimator's own real-time
    # rate is a benchmark's question, docs/BENCHMARKS.md)
    procs.append(start_node("nabi_sim.sim_node", "-p", "clock_mode:=lockstep", "-p", "seed:=3",
                            "-p", "max_real_time_factor:=0.25",
                            "-p", "ground_truth_rate_hz:=1000.0",  # truth beside every estimate
                            env=env))
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    node = rclpy.create_node("estimator_test", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    got = {"odom": Received(Odometry), "truth": Received(Odometry), "status": [],
           "contacts": Received(FootContact)}
    node.create_subscription(Odometry, "odom", got["odom"].append, QOS, raw=True)
    node.create_subscription(Odometry, "sim/ground_truth", got["truth"].append, QOS, raw=True)
    node.create_subscription(EstimatorStatus, "estimator/status", got["status"].append, 10)
    node.create_subscription(FootContact, "contacts", got["contacts"].append, QOS, raw=True)

    def spin_until(cond, timeout_s=60.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not cond():
            executor.spin_once(timeout_sec=0.01)
        return cond()

    try:
        yield node, got, spin_until
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        stop_nodes(procs)


def t(msg):
    return stamp_s(msg.header.stamp)


def test_odom_flows_at_the_imu_rate_with_the_contract_frames(graph):
    node, got, spin_until = graph
    assert spin_until(lambda: len(got["odom"]) >= 400 and len(got["truth"]) >= 1000, 90)
    odom = got["odom"][-1]
    assert odom.header.frame_id == "odom" and odom.child_frame_id == "base_link"
    # one estimate per 400 Hz IMU sample (the median ignores samples a busy test process drops)
    spacing = np.diff([t(m) for m in got["odom"][-200:]])
    assert np.median(spacing) == pytest.approx(1 / 400.0, abs=1e-6)
    cov = np.array(odom.pose.covariance).reshape(6, 6)
    assert np.all(np.diag(cov) > 0) and np.allclose(cov, cov.T)
    assert spin_until(lambda: got["status"] and len(got["contacts"]), 30)
    status = got["status"][-1]
    assert status.healthy and status.estimator == "ekf" and status.health_reason == ""
    # standing on the flat ground: both feet measured against the plane, none beyond its gate
    assert len(status.ground_innovation_m) == 2 and max(abs(v) for v in status.ground_innovation_m) < 0.01
    assert status.ground_rejected_count == 0 and 0.0 <= status.mean_nis_per_dof < 4.0
    assert list(got["contacts"][-1].in_contact) == [True, True]


def test_estimate_tracks_ground_truth_through_a_push(graph):
    # a push along the plane of travel, where the wide stance keeps the held robot upright
    node, got, spin_until = graph
    client = node.create_client(ApplyPush, "sim/push")
    assert client.wait_for_service(timeout_sec=20)
    seen_truth = len(got["truth"])
    future = client.call_async(ApplyPush.Request(force_world_n=Vector3(x=60.0), duration_s=0.1))
    assert spin_until(future.done, 20) and future.result().success

    def speed(m):
        return math.hypot(m.twist.twist.linear.x, m.twist.twist.linear.y)

    # the window starts where the push shows in the truth, by stamp: under load this test's
    # subscriptions may still be working through messages from before the call
    def push_start():
        return next((t(m) for m in got["truth"][seen_truth:] if speed(m) > 0.01), None)
    assert spin_until(lambda: push_start() is not None, 60), "the push must move the base"
    t_push = push_start()
    assert spin_until(lambda: len(got["odom"]) and t(got["odom"][-1]) > t_push + 1.5, 90)
    window = [m for m in got["odom"] if t_push - 0.05 <= t(m) <= t_push + 1.5]  # ~620 estimates
    # the nearest truth sample within a millisecond (truth is 1 kHz; a test process busy under
    # CI load may drop some of it, so exact stamp matches alone can be too few)
    truth = sorted(got["truth"], key=t)
    truth_t = np.array([t(m) for m in truth])
    errors, peak = [], 0.0
    for m in window:
        k = int(np.clip(np.searchsorted(truth_t, t(m)), 1, len(truth_t) - 1))
        k = k if abs(truth_t[k] - t(m)) < abs(truth_t[k - 1] - t(m)) else k - 1
        if abs(truth_t[k] - t(m)) > 1.0e-3 + 1e-6:
            continue
        g = truth[k]
        v_est = np.array([m.twist.twist.linear.x, m.twist.twist.linear.y])
        v_true = np.array([g.twist.twist.linear.x, g.twist.twist.linear.y])
        errors.append(np.linalg.norm(v_est - v_true))
        peak = max(peak, float(np.linalg.norm(v_true)))
    # The window must be covered, not complete: CI under load once saw 489 of the ~620 (at 1x
    # pacing), the estimator's or this test's reader dropping some, which the EKF bridges by the
    # stamps. Half the estimates, no gap over 50 ms, and a quarter with a truth sample within
    # 1 ms (the simulator's writer may overwrite truth this test has not acknowledged).
    n_truth = sum(1 for x in truth_t if t_push - 0.05 <= x <= t_push + 1.5)
    window_t = sorted(t(m) for m in window)
    gaps_s = np.diff([t_push - 0.05] + window_t + [t_push + 1.5])
    counts = (len(window), len(errors), n_truth, float(gaps_s.max()))
    assert len(window) > 310 and gaps_s.max() < 0.05 and len(errors) > 150, counts
    assert peak > 0.03, "the push must move the base"
    assert math.sqrt(np.mean(np.square(errors))) < 0.05, "horizontal velocity RMSE (base frame)"


def test_corrupt_imu_samples_never_reach_odom(graph):
    node, got, spin_until = graph
    pub = node.create_publisher(Imu, "imu/data", QOS)
    assert spin_until(lambda: pub.get_subscription_count() > 0, 20)
    latest = got["odom"][-1].header.stamp
    for _ in range(20):
        bad = Imu()
        bad.header.stamp = latest
        bad.angular_velocity.x = math.nan
        bad.linear_acceleration.z = math.inf
        pub.publish(bad)
    start = len(got["odom"])
    assert spin_until(lambda: len(got["odom"]) >= start + 200, 60)
    for m in got["odom"][start:]:
        values = [m.pose.pose.position.x, m.pose.pose.position.z, m.twist.twist.linear.x]
        assert all(math.isfinite(v) for v in values)
    assert got["status"][-1].healthy
