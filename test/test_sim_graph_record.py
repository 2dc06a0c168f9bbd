"""Graph test: `scripts/nabi sim --headless --duration 10 --record DIR --namespace NS` beside another
clock on /clock, then the bag read back with rosbags, a reader independent of the writer:
every expected topic is there, at its expected rate of simulated (header-stamp) time.

The expectations follow the nodes the start script says it started: the simulator's topics
always (joint_states at 1 kHz, sim/ground_truth and sim/contacts at 250 Hz, imu/data at 400 Hz,
actuator_status at 100 Hz, diagnostics, /clock), and the topics of the estimator and the gait
controller when they are in the workspace. The graph runs in a namespace of its own and in a
DDS domain of its own.
"""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from nabi_testing import require

require("rclpy")
from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

from nabi_model.stamps import stamp_s  # noqa: E402
from nabi_testing.bringup_graph import (alive, namespace, ros_env, run_recorded_sim, started_pids,
                                   stop_process)

SALT = 21
DURATION_S = 10.0
ROGUE_TIME_S = 1_000_000
ROGUE_CLOCK = f"""
import rclpy
from rosgraph_msgs.msg import Clock
rclpy.init()
node = rclpy.create_node("rogue_clock")
pub = node.create_publisher(Clock, "/clock", 10)
msg = Clock()
msg.clock.sec = {ROGUE_TIME_S}
node.create_timer(0.01, lambda: pub.publish(msg))
rclpy.spin(node)
"""
# topic (relative) -> stamp rate [Hz] of simulated time (None: present, rate not fixed here)
SIM_TOPICS = {"joint_states": 1000.0, "sim/ground_truth": 250.0, "sim/contacts": 250.0,
              "imu/data": 400.0, "actuator_status": 100.0, "hw/front/applied_command": 100.0,
              "hw/back/applied_command": 100.0, "diagnostics": None,
              "clock": 250.0}  # the graph's own clock, <ns>/clock
NODE_TOPICS = {"gait_controller": {"joint_commands": None, "gait/state": None},
               "hold_peer": {"joint_commands": None},
               "estimator": {"odom": None, "contacts": None},
               "recorder": {"/rosout": None}}


def header_stamps(path: Path) -> dict[str, np.ndarray]:
    store = get_typestore(Stores.EMPTY)
    stamps: dict[str, list[float]] = {}
    with Reader(path) as reader:
        assert reader.message_count > 0
        for connection in reader.connections:
            store.register(get_types_from_msg(connection.msgdef.data, connection.msgtype))
        for connection, log_ns, raw in reader.messages():
            msg = store.deserialize_cdr(raw, connection.msgtype)
            stamp = msg.header.stamp if hasattr(msg, "header") else getattr(msg, "clock", None)
            if getattr(msg, "transforms", None):  # tf2_msgs/TFMessage: its first transform's
                stamp = msg.transforms[0].header.stamp
            t = stamp_s(stamp) if stamp is not None else log_ns * 1e-9
            stamps.setdefault(connection.topic, []).append(t)
    return {topic: np.asarray(t) for topic, t in stamps.items()}


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory):
    bag = tmp_path_factory.mktemp("graph") / "run"
    ns = namespace(SALT)
    # another graph's clock on the same domain, far from this graph's time: a namespaced graph
    # keeps its own (issue 19 item 5: two namespaced graphs flipped each other's sim time)
    rogue = subprocess.Popen([sys.executable, "-c", ROGUE_CLOCK], env=ros_env(SALT),
                             start_new_session=True, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    try:
        code, out = run_recorded_sim(SALT, bag, ns, DURATION_S)
    finally:
        stop_process(rogue)
    return code, out, bag, ns


def test_the_run_ends_cleanly_after_its_duration(recorded_run):
    code, out, bag, _ = recorded_run
    assert code == 0, out[-4000:]
    assert "graph stopped: sim finished" in out
    assert not [name for name, pid in started_pids(out).items() if alive(pid)], "orphan nodes"
    assert (bag / "metadata.yaml").exists()


def test_every_expected_topic_is_in_the_bag_at_its_rate(recorded_run):
    code, out, bag, ns = recorded_run
    assert code == 0, out[-4000:]
    started = set(started_pids(out))
    assert {"sim", "recorder"} <= started
    stamps = header_stamps(bag)
    expected = dict(SIM_TOPICS)
    for node, topics in NODE_TOPICS.items():
        if node in started:
            expected.update(topics)
    for relative, rate in expected.items():
        topic = relative if relative.startswith("/") else f"{ns}/{relative}"
        assert topic in stamps, f"{topic} missing from the bag; topics: {sorted(stamps)}"
        t = stamps[topic]
        if rate is None:
            assert len(t) >= 1
            continue
        # the simulator holds the world until the recorder subscribes (start_recorded_topics):
        # the bag holds the run from its first state to its last
        assert t[0] <= 1e-6, f"{topic}: the start of the run is missing (first stamp {t[0]:.3f} s)"
        assert t[-1] >= DURATION_S - 1.0 / rate, f"{topic}: the end of the run is missing"
        periods = np.diff(t)
        assert np.all(periods > 0), f"{topic}: stamps out of order"
        measured = 1.0 / np.median(periods)
        assert measured == pytest.approx(rate, rel=0.01), f"{topic}: {measured:.1f} Hz, expected {rate}"
        # Completeness: every message (issue 19 item 6; the publishers keep 300 samples to resend)
        lost = int(np.sum(np.round(periods * rate) - 1))
        assert lost == 0, (f"{topic}: {lost} of {len(t) + lost} messages missing (largest gap "
                           f"{periods.max() * 1e3:.0f} ms)")
    diagnostics = stamps[f"{ns}/diagnostics"]
    assert len(diagnostics) >= 0.5 * DURATION_S * 2.0, "the simulator alone says how it is at 2 Hz"


def last_diagnostics(path: Path) -> dict[str, dict[str, str]]:
    """status name -> the key/values of its last message in the bag."""
    store = get_typestore(Stores.EMPTY)
    last: dict[str, dict[str, str]] = {}
    with Reader(path) as reader:
        for connection in reader.connections:
            store.register(get_types_from_msg(connection.msgdef.data, connection.msgtype))
        for connection, _, raw in reader.messages([c for c in reader.connections
                                                   if c.topic.endswith("/diagnostics")]):
            for status in store.deserialize_cdr(raw, connection.msgtype).status:
                last[status.name] = {kv.key: kv.value for kv in status.values}
    return last


def test_the_nodes_last_diagnostics_cover_the_whole_run_and_every_command_is_in_the_bag(recorded_run):
    """Each looping node publishes its diagnostics once more as it stops, so the bag's last ones
    are the whole run's: the simulator's count every step of the duration, and the controller's
    tick count (one command per tick) equals the commands recorded."""
    code, out, bag, ns = recorded_run
    assert code == 0, out[-4000:]
    last = last_diagnostics(bag)
    sim = next(v for k, v in last.items() if k.endswith(": simulation"))
    assert int(sim["steps"]) == round(DURATION_S / 1e-3) and sim["sim_time_s"] == f"{DURATION_S:.3f}"
    if "gait_controller" in started_pids(out):
        ticks = int(next(v for k, v in last.items() if k.endswith(": gait controller"))["loop_ticks"])
        assert ticks == len(header_stamps(bag)[f"{ns}/joint_commands"]) > 0.9 * DURATION_S / 1e-3


def test_the_graph_keeps_its_own_clock_beside_another_on_the_domain(recorded_run):
    """Every stamp in the bag is this graph's simulated time -- the diagnostics, stamped with each
    node's clock, included -- though /clock carried another time all along; and the namespaced
    recording holds this graph's topics only (the other clock is not in it)."""
    code, out, bag, ns = recorded_run
    assert code == 0, out[-4000:]
    stamps = header_stamps(bag)
    assert "/clock" not in stamps and f"{ns}/clock" in stamps
    for topic, t in stamps.items():
        if topic in ("/rosout", f"{ns}/robot_description"):
            continue  # (stamped by each node's logger on the wall clock; no stamp: receive time)
        assert np.all(t < 0.5 * ROGUE_TIME_S), f"{topic}: a stamp from the other clock: {t.max()}"
