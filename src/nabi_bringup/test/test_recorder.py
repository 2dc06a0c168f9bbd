"""The recorder against real publishers: every message at full rate, in order; a valid bag after
SIGINT or SIGTERM. Bags are read back with rosbags, a reader independent of the writer.

NABI_RECORDER_TEST_S sets how long the full-rate test publishes (default 60 s, the issue's
figure; 1 kHz joint_states and joint_commands plus 800 Hz IMU, 2800 messages per second).
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from nabi_testing import require

require("rclpy")
from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

from nabi_testing.bringup_graph import Output, namespace, ros_env, stop_process

HERE = Path(__file__).resolve().parent
FULL_RATE_S = float(os.environ.get("NABI_RECORDER_TEST_S", "60"))
NUMBER = {"sensor_msgs/msg/JointState": lambda m: m.position[0],
          "nabi_msgs/msg/JointCommand": lambda m: m.position_rad[0],
          "sensor_msgs/msg/Imu": lambda m: m.orientation_covariance[0]}


def read_bag(path: Path) -> dict:
    """topic -> (numbers in bag order, receive times, metadata count), with rosbags."""
    store = get_typestore(Stores.EMPTY)
    out = {}
    with Reader(path) as reader:
        for connection in reader.connections:
            store.register(get_types_from_msg(connection.msgdef.data, connection.msgtype))
        for connection, log_ns, raw in reader.messages():
            if connection.msgtype not in NUMBER:
                continue  # /rosout, /parameter_events when recording everything
            numbers, times, _ = out.setdefault(connection.topic, ([], [], connection.msgcount))
            numbers.append(int(NUMBER[connection.msgtype](store.deserialize_cdr(raw, connection.msgtype))))
            times.append(log_ns)
    return out


def start_recorder(processes, salt, bag: Path, everything=False):
    ns = namespace(salt)
    topics = [] if everything else ["-p", "topics:=[joint_states, joint_commands, imu/data]"]
    proc = subprocess.Popen([sys.executable, "-m", "nabi_bringup.recorder", "--ros-args", "-r", f"__ns:={ns}",
                             "-p", f"output_dir:={bag}", *topics], env=ros_env(salt), start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    processes.append(proc)
    return proc, ns


def start_publisher(processes, salt, ns, duration_s):
    proc = subprocess.Popen([sys.executable, str(HERE / "sequence_publisher.py"), str(duration_s),
                             "--ros-args", "-r", f"__ns:={ns}"], env=ros_env(salt), start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    processes.append(proc)
    return proc


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_every_message_at_full_rate_is_in_the_bag_in_order(processes, tmp_path):
    bag = tmp_path / "full_rate"
    recorder, ns = start_recorder(processes, 11, bag)
    publisher = start_publisher(processes, 11, ns, FULL_RATE_S)
    started = time.monotonic()
    out, _ = publisher.communicate(timeout=FULL_RATE_S + 120)
    assert publisher.returncode == 0, out
    published = json.loads(out.strip().splitlines()[-1])
    cpu = cpu_seconds(recorder.pid)
    wall = time.monotonic() - started
    assert stop_process(recorder, 60) == 0, recorder.stdout.read()
    log = recorder.stdout.read()
    recorded = read_bag(bag)
    total = sum(published.values())
    print(f"\nrecorder: {total} messages in {FULL_RATE_S:.0f} s ({total / FULL_RATE_S:.0f}/s), "
          f"recorder CPU {cpu:.1f} s over {wall:.1f} s wall ({100 * cpu / wall:.0f} % of a core); "
          f"bag {sum(f.stat().st_size for f in bag.iterdir()) / 1e6:.1f} MB")
    for topic, count in published.items():
        numbers, times, meta_count = recorded[f"{ns}/{topic}"]
        missing = sorted(set(range(count)) - set(numbers))
        assert not missing, f"{topic}: {len(missing)} of {count} missing, first {missing[:10]}"
        assert numbers == list(range(count)), f"{topic}: out of order or duplicated"
        assert meta_count == count and times == sorted(times)
    assert "wrote" in log


@pytest.mark.parametrize("sig, everything", [(signal.SIGINT, True), (signal.SIGTERM, False)],
                         ids=["SIGINT-all-topics", "SIGTERM-chosen-topics"])
def test_a_recording_stopped_by_a_signal_is_a_valid_bag(processes, tmp_path, sig, everything):
    """Recording everything, the topics appear after the recorder started (the publisher waits
    for a subscription on each, which only comes once the recorder has discovered them)."""
    salt = 12 if sig == signal.SIGINT else 13
    bag = tmp_path / "stopped"
    recorder, ns = start_recorder(processes, salt, bag, everything)
    log = Output(recorder)
    start_publisher(processes, salt, ns, 600)  # still publishing when the recorder stops
    # a second graph on the same domain, in a namespace of its own: not this recorder's
    # (issue 19 item 5: a namespaced recording took in both graphs)
    start_publisher(processes, salt, f"{ns}_neighbour", 600)
    subscribed = [f"recording {ns}/{t} " for t in ("joint_states", "joint_commands", "imu/data")]
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not all(s in log.text() for s in subscribed):
        time.sleep(0.1)
    assert all(s in log.text() for s in subscribed), log.text()
    time.sleep(3.0)  # a few seconds of traffic
    os.killpg(recorder.pid, sig)
    assert recorder.wait(timeout=30) == 0, log.join()
    assert (bag / "metadata.yaml").exists()
    recorded = read_bag(bag)
    assert set(recorded) == {f"{ns}/joint_states", f"{ns}/joint_commands", f"{ns}/imu/data"}
    assert f"recording {ns}_neighbour/" not in log.text()
    for topic, (numbers, _, meta_count) in recorded.items():
        assert len(numbers) == meta_count > 100, topic
        assert numbers == list(range(len(numbers))), f"{topic}: not every message from the first on"


def thread_classes(pid: int) -> dict:
    """comm name -> scheduling policies of a process's threads."""
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            name = (task / "comm").read_text().strip()
            out.setdefault(name, []).append(os.sched_getscheduler(int(task.name)))
        except OSError:
            continue  # a thread that just ended
    return out


@pytest.mark.skipif(os.geteuid() != 0, reason="real-time priority needs root or CAP_SYS_NICE here")
def test_a_realtime_recorder_consumes_at_its_middleware_priority_and_writes_at_normal(processes, tmp_path):
    """With the start scripts' NABI_RT the consumer (the main thread, the executor's) runs at the
    middleware's SCHED_FIFO and the bag writer at SCHED_OTHER. With the consumer at normal
    priority the middleware threads above it starved it on the wall clock, the reader histories
    filled and the recorder's event thread spent 60 % of a core scanning them."""
    from nabi_bringup import start_sim
    ns = namespace(14)
    env = {**ros_env(14), "NABI_RT": start_sim.REALTIME["recorder"]}
    proc = subprocess.Popen([sys.executable, "-m", "nabi_bringup.recorder", "--ros-args", "-r", f"__ns:={ns}",
                             "-p", f"output_dir:={tmp_path / 'rt'}", "-p", "topics:=[joint_states]"],
                            env=env, start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    processes.append(proc)
    deadline = time.monotonic() + 60
    classes = {}
    while time.monotonic() < deadline and proc.poll() is None:
        classes = thread_classes(proc.pid)
        if "bag-writer" in classes and any(n.startswith("dds.") for n in classes):
            break
        time.sleep(0.05)
    main = os.sched_getscheduler(proc.pid)
    assert stop_process(proc, 60) == 0, proc.stdout.read()
    assert classes.get("bag-writer") == [os.SCHED_OTHER], classes
    assert main == os.SCHED_FIFO
    middleware = [p for name, policies in classes.items() if name.startswith("dds.ev.") for p in policies]
    assert middleware == [os.SCHED_FIFO], classes


def test_tails_hold_the_drain_until_the_simulators_last_stamps_are_in():
    """The recorder's drain (issue 18 item 5): the newest stamp of each stamped topic from its
    serialized bytes, the simulator's promise from its final diagnostics, what is missing."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
    from nabi_bringup.core.msgdefs import MessageDefinitions
    from nabi_bringup.recorder import PROMISE_KEY, Tails, cdr_stamp_s, first_field_is_stamp
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    defs = MessageDefinitions()
    assert first_field_is_stamp(defs.schema_text("sensor_msgs/msg/JointState"))
    assert first_field_is_stamp(defs.schema_text("rosgraph_msgs/msg/Clock"))
    assert first_field_is_stamp(defs.schema_text("nabi_msgs/msg/ActuatorStatus"))  # constants first
    assert not first_field_is_stamp(defs.schema_text("geometry_msgs/msg/Twist"))
    msg = JointState()
    msg.header.stamp = Time(sec=9, nanosec=999_000_000)
    data = serialize_message(msg)
    assert cdr_stamp_s(data) == pytest.approx(9.999)
    assert cdr_stamp_s(b"\x00\x01") is None

    tails = Tails()
    recorded = {"/ns/joint_states", "/ns/imu/data"}
    other = DiagnosticStatus(name="estimator: filter")
    tails.diagnostics([other])
    assert not tails.expect_promise and not tails.settled(recorded)
    tails.diagnostics([DiagnosticStatus(name="sim: simulation", values=[KeyValue(key="steps", value="1")])])
    assert tails.expect_promise and not tails.settled(recorded)   # a promise is coming
    final = DiagnosticStatus(name="sim: simulation", values=[KeyValue(
        key=PROMISE_KEY, value='{"/ns/joint_states": 9.999, "/ns/imu/data": 9.99875, "/ns/not_recorded": 3.0}')])
    tails.diagnostics([final])
    msg.header.stamp = Time(sec=9, nanosec=914_000_000)
    tails.stamp("/ns/joint_states", serialize_message(msg))
    assert tails.missing(recorded) == {"/ns/joint_states": (pytest.approx(9.914), 9.999),
                                       "/ns/imu/data": (None, 9.99875)}
    tails.stamp("/ns/joint_states", data)
    tails.stamp("/ns/imu/data", data)
    assert tails.missing(recorded) == {} and tails.settled(recorded)
    standalone = Tails(await_simulator_end=False)   # nabi record: the simulator runs on
    standalone.diagnostics([DiagnosticStatus(name="sim: simulation")])
    assert not standalone.expect_promise
