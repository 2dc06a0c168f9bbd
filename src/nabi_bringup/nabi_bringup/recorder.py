"""recorder: writes the graph's topics into a rosbag2 bag directory (MCAP storage, zstd chunks).

Every message of the chosen topics, at full rate, none dropped:
- subscriptions are raw (`raw=True`: the serialized CDR bytes, never deserialized), reliable
  where every publisher offers reliable (rosbag2's QoS adaptation: a reliable subscription
  would not match a best-effort publisher), with a deep queue (`queue_depth`);
- the callbacks only stamp the receive time and put the bytes on a queue; one writer thread
  takes them off every 20 ms and writes the MCAP file (`core.bag.BagWriter`), so compression and
  disk never hold up a subscription, and no message wakes a second thread;
- rclpy's C++ events executor serves the callbacks (about a quarter of the per-message cost of
  the SingleThreadedExecutor, measured here). Measured: 2800 messages/s (1 kHz joint_states
  and joint_commands, 800 Hz IMU) for 60 s, every one recorded, at 13-17 % of one slow core.
Scheduling (NABI_RT, set by the start scripts): the process at a low SCHED_FIFO priority, its
consumer -- the executor's thread, which only takes the bytes and queues them -- included, the bag
writer thread at normal scheduling (`run_this_thread_normal`). A consumer below its own
middleware threads falls behind them; the reader histories (`queue_depth`) then fill, and Fast DDS
scans a reader's whole history for every sample missing at each writer heartbeat: 60 % of a core
in the recorder's event thread, which dropped the robot on the wall clock (docs/BENCHMARKS.md).
Messages a publisher can no longer resend are lost before they reach any subscriber: with a
depth-10 publisher history (the graph's, once), a recorder the machine left without CPU for more
than some tens of milliseconds lost some on an overloaded 2-core machine; the graph's state
publishers now keep 300 (nabi_ros.qos.STATE_QOS), and 120 s of pronking recorded beside two CPU hogs
lost none (benchmarks/bench_record.py).

Topics: parameter `topics` (names, relative ones resolve in the node's namespace); unset or
empty means every topic of the graph (in a namespace: every topic under it, and /rosout, /tf and
/tf_static, which are global by ROS convention, so that two graphs on one domain are not recorded
into each other's bags), discovered every
`discovery_period_s` at first, so topics that appear late are recorded from when they are found.
Each search that finds nothing new
doubles the period up to `discovery_max_period_s` (a graph that stopped changing is not searched
twice a second for the whole run); named topics are no longer searched for once all are recorded.
Hidden topics (a name part starting with `_`) are skipped unless named.

Stopping: SIGINT or SIGTERM (or `duration_s` of wall time) ends the recording cleanly. The
signal handlers only set a flag; the main loop then stops discovering, serves what DDS already
holds, lets the writer thread empty the queue, and finishes the MCAP file and metadata.yaml. A
second signal skips the draining, never the finishing. How long it drains (`Tails`): with
`await_simulator_end` (the start scripts stop the recorder after the simulator), the
simulator's last diagnostics, published as it stops, say the stamp of the last message it
published on each topic, and the recorder drains until it holds every one of them (for at most
`drain_s`), saying which ends it lacks if it gives up. Otherwise (no simulator seen, or `nabi
record` stopped while the graph runs on) it drains until nothing has arrived for a tenth of
`drain_s`. (A gap
of 50 ms once ended the draining under load with the last 86 ms of joint_states still on their
way: the end of a run, a fall, is what people look at.)
"""
from __future__ import annotations

import importlib
import json
import math
import re
import signal
import sys
import struct
import threading
import time
from collections import deque
from datetime import datetime
from pathlib import Path

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from nabi_bringup.core.bag import BagError, BagWriter, qos_profile_dict
from nabi_bringup.core.msgdefs import MessageDefinitionError, MessageDefinitions
from nabi_model.errors import ConfigError, NabiError
from nabi_ros import stamp_pair_s
from nabi_ros.parameters import check_parameters, declare_parameters

_STOP = object()  # end-of-stream marker on the writer's queue


def message_class(type_name: str):
    """'sensor_msgs/msg/JointState' -> the generated Python class (needed for its type support)."""
    package, kind, name = type_name.split("/")
    try:
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ImportError, AttributeError) as exc:
        raise MessageDefinitionError(f"no Python type support for {type_name}: {exc}") from exc


GLOBAL_TOPICS = ("/rosout", "/tf", "/tf_static")
"""Topics outside a namespace that a namespaced graph's recording takes too: every node's log
(each entry names its node) and tf, which ROS keeps global (the estimator's and the simulator's
frames go there whatever the graph's namespace)."""


def is_hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/") if part)


STAMPED_FIRST_FIELDS = ("std_msgs/Header", "Header", "builtin_interfaces/Time")
"""A message whose first field is one of these starts (after the 4-byte CDR encapsulation) with
its stamp's int32 sec and uint32 nanosec."""
SIMULATION_STATUS_SUFFIX = ": simulation"   # sim_node's diagnostics status name ends so
PROMISE_KEY = "published_last_stamps"       # ... and its last one carries this key


def first_field_is_stamp(schema_text: str) -> bool:
    """Whether a ros2msg schema's top-level message begins with a header or a time stamp (its
    first field: constants, `type NAME=value`, take no place in the serialized bytes)."""
    for line in schema_text.splitlines():
        line = line.split("#", 1)[0].strip()
        if line.startswith("=") or line.startswith("MSG:"):
            return False   # the top-level message ended without a field
        parts = line.split()
        if len(parts) >= 2 and "=" not in line:
            return parts[0] in STAMPED_FIRST_FIELDS
    return False


def cdr_stamp_s(data: bytes) -> float | None:
    """The leading stamp of a serialized message that starts with one (see STAMPED_FIRST_FIELDS),
    s; None for bytes too short or not little-endian CDR."""
    if len(data) < 12 or data[1] not in (0x01, 0x03):   # CDR_LE, PL_CDR_LE
        return None
    return stamp_pair_s(struct.unpack_from("<iI", data, 4))


class Tails:
    """What the recorder holds of each topic's end, against what the simulator says it published.

    `newest[topic]`: the newest stamp received on a stamped topic; `promised[topic]`: the stamp
    of the simulator's last message on it (its final diagnostics' published_last_stamps);
    `expect_promise`: a simulator's diagnostics were seen and the recorder is stopped only after
    the simulator (await_simulator_end), so a promise is coming. (A recording stopped while the
    simulator runs on, `nabi record` and Ctrl-C, ends where it was stopped.)"""

    def __init__(self, await_simulator_end: bool = True):
        self.newest: dict[str, float] = {}
        self.promised: dict[str, float] = {}
        self.await_simulator_end = await_simulator_end
        self.expect_promise = False

    def stamp(self, topic: str, data: bytes) -> None:
        t = cdr_stamp_s(data)
        if t is not None and t > self.newest.get(topic, -math.inf):
            self.newest[topic] = t

    def diagnostics(self, statuses) -> None:
        """Take a DiagnosticArray's statuses: a simulator's, and its promise when it carries one."""
        for status in statuses:
            if not status.name.endswith(SIMULATION_STATUS_SUFFIX):
                continue
            self.expect_promise = self.await_simulator_end
            for kv in status.values:
                if kv.key == PROMISE_KEY:
                    try:
                        promise = json.loads(kv.value)
                    except ValueError:
                        continue
                    # (a new dict, not an update: the main thread reads it while draining)
                    self.promised = {**self.promised, **{str(k): float(v) for k, v in promise.items()}}

    def missing(self, recorded) -> dict[str, tuple[float | None, float]]:
        """Topics of the promise that are recorded and whose end has not arrived: topic ->
        (newest stamp held or None, the promised one)."""
        return {topic: (self.newest.get(topic), t) for topic, t in self.promised.items()
                if topic in recorded and self.newest.get(topic, -math.inf) < t - 1e-6}

    def settled(self, recorded) -> bool:
        return bool(self.promised) and not self.missing(recorded)


def default_bag_name() -> str:
    return datetime.now().strftime("nabi_%Y_%m_%d-%H_%M_%S")


class WriterThread(threading.Thread):
    """Takes (channel, bytes, receive ns) items off its queue and writes them, in arrival order.

    `put` appends to a deque and wakes nobody: the thread looks at the queue every `period_s`
    and writes everything there. A queue that woke the writer for each message (queue.SimpleQueue)
    cost a thread wake-up and a hand-over of the interpreter lock per message: the recorder of
    the acceptance benchmark's topics took 0.25 core with it (and /clock), 0.19 after both went
    (docs/BENCHMARKS.md, Real time, session 18)."""

    def __init__(self, bag: BagWriter, period_s: float = 0.02):
        super().__init__(name="bag-writer", daemon=True)
        self.bag = bag
        # channel -> a function of each message's bytes once written (Tails: stamps, the
        # simulator's promise), here rather than in the subscription callbacks
        self.observers: dict = {}
        self._items: deque = deque()
        self.put = self._items.append  # (atomic: the consumer's only work besides the stamp)
        self.period_s = period_s
        self.error: BaseException | None = None

    def run(self) -> None:
        # compression and disk at normal priority, whatever the process runs at: the consumer
        # (the executor's thread) is the one that must keep up with the middleware
        from nabi_model.realtime import run_this_thread_normal
        run_this_thread_normal("bag-writer")
        take, write, sleep, period = self._items.popleft, self.bag.write, time.sleep, self.period_s
        observers = self.observers
        while True:
            try:
                item = take()
            except IndexError:  # written up: look again in a period
                sleep(period)
                continue
            if item is _STOP:
                return
            if self.error is not None:
                continue  # keep emptying the queue so memory does not grow; the error is reported
            try:
                write(*item)
            except Exception as exc:  # disk full, closed file: report once, from the main thread
                self.error = exc
                continue
            observe = observers.get(item[0])
            if observe is not None:
                observe(item[1])


class Recorder(Node):
    PARAMS = {
        # name: (default, description, range) -- nabi_ros.parameters
        "output_dir": ("", "bag directory to create; '' = nabi_<date>-<time> in the working directory", None),
        "topics": ([], "topics to record; empty = every topic of the graph (discovered periodically)", None),
        "include_hidden": (False, "also record hidden topics (a name part starting with '_') when recording all", None),
        "discovery_period_s": (0.5, "how often the graph is searched for new topics at first [s]", (0.05, 60.0)),
        "discovery_max_period_s": (8.0, "the search period doubles after each search that finds nothing "
                                        "new, up to this [s]", (0.05, 600.0)),
        "queue_depth": (10000, "depth of each subscription's queue (10 s at 1 kHz) [messages]", (10, 1000000)),
        "chunk_size_bytes": (1 << 20, "uncompressed MCAP chunk size before zstd compression [bytes]", (1024, 1 << 30)),
        "duration_s": (0.0, "stop after this much wall time, 0 = until SIGINT/SIGTERM [s]", (0.0, 1e7)),
        "drain_s": (2.0, "on stop, serve what has arrived for at most this long: with await_simulator_end, "
                    "until the simulator's last message on each topic is held, else until quiet for a tenth of it [s]",
                    (0.0, 10.0)),
        "await_simulator_end": (False, "the recorder is stopped after the simulator (the start scripts set "
                                "this): on stop, drain until the simulator's last message on each topic is "
                                "held (its final diagnostics say which), at most drain_s", None),
    }

    def __init__(self):
        super().__init__("recorder")
        self.p = declare_parameters(self, self.PARAMS)
        # a key it does not declare stops it here, before the bag directory is made
        check_parameters(self, self.PARAMS)
        for topic in self.p["topics"]:
            if not re.fullmatch(r"~?/?[A-Za-z_][\w/]*", topic):
                raise ConfigError("recorder.topics", f"{topic!r} is not a valid topic name")
        path = Path(self.p["output_dir"] or default_bag_name()).expanduser()
        self.definitions = MessageDefinitions()
        self.bag = BagWriter(path, chunk_size_bytes=int(self.p["chunk_size_bytes"]))
        self.writer = WriterThread(self.bag)
        self.writer.start()
        self._put = self.writer.put
        self._recording: dict[str, object] = {}
        self._refused: set[str] = set()  # topics that cannot be recorded; said once
        self.received = 0
        self.tails = Tails(bool(self.p["await_simulator_end"]))
        self.wanted = [self.resolve_topic_name(t) for t in self.p["topics"]]
        self._discovery_period_s = float(self.p["discovery_period_s"])
        self._next_discovery_s = -math.inf
        self.discoveries = 0
        # Discovery runs on the steady clock: it must not stall when a simulated clock stops.
        self.create_timer(float(self.p["discovery_period_s"]), self.discover,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"recording {'every topic' if not self.wanted else ', '.join(self.wanted)} to {path}")
        self.discover()

    # --- discovery (a timer, on the executor's thread) ------------------------------------
    def discover(self) -> None:
        """Search the graph for topics to record; searches back off while they find nothing new
        and stop once every named topic is recorded."""
        if self.wanted and all(t in self._recording or t in self._refused for t in self.wanted):
            return
        now = time.monotonic()
        if now < self._next_discovery_s:
            return
        self.discoveries += 1
        before = len(self._recording) + len(self._refused)
        self._discover()
        if len(self._recording) + len(self._refused) == before:
            self._discovery_period_s = min(2.0 * self._discovery_period_s, float(self.p["discovery_max_period_s"]))
        else:
            self._discovery_period_s = float(self.p["discovery_period_s"])
        self._next_discovery_s = now + self._discovery_period_s

    def _discover(self) -> None:
        namespace = self.get_namespace().rstrip("/")
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recording or topic in self._refused:
                continue
            if self.wanted and topic not in self.wanted:
                continue
            if (not self.wanted and namespace and not topic.startswith(namespace + "/")
                    and topic not in GLOBAL_TOPICS):
                continue  # a namespaced graph's recorder records that graph, not its neighbours
            if not self.wanted and is_hidden(topic) and not self.p["include_hidden"]:
                continue
            self._subscribe(topic, types)

    def _subscribe(self, topic: str, types: list[str]) -> None:
        type_name = types[0]
        if len(types) > 1:
            self.get_logger().warning(f"{topic} carries several types {types}; recording {type_name}")
        publishers = self.get_publishers_info_by_topic(topic)
        if not publishers:
            return  # only subscribers so far: nothing to record yet, and no QoS to match
        try:
            cls = message_class(type_name)
            schema = self.definitions.schema_text(type_name)
            offered = [qos_profile_dict(
                reliability="reliable" if p.qos_profile.reliability == ReliabilityPolicy.RELIABLE else "best_effort",
                durability=("transient_local" if p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                            else "volatile"),
                depth=max(int(p.qos_profile.depth), 0)) for p in publishers]
            channel = self.bag.add_topic(topic, type_name, schema, offered, self.definitions.type_hash(type_name))
        except (MessageDefinitionError, BagError, ValueError) as exc:
            self._refused.add(topic)
            self.get_logger().error(f"not recording {topic}: {exc}")
            return
        # rosbag2's adaptation: reliable only if every publisher is, transient-local likewise
        reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
        latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(self.p["queue_depth"]),
                         reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
        put, now_ns = self._put, time.time_ns

        def on_message(data: bytes, channel=channel) -> None:
            # callbacks store: stamp the receive time and hand the bytes to the writer thread
            put((channel, data, now_ns()))
            self.received += 1

        self._observe_tails(channel, topic, type_name, cls, schema)

        self._recording[topic] = self.create_subscription(cls, topic, on_message, qos, raw=True)
        self.get_logger().info(f"recording {topic} ({type_name}, "
                               f"{'reliable' if reliable else 'best effort'})")

    def _observe_tails(self, channel, topic: str, type_name: str, cls, schema: str) -> None:
        """What the writer thread tells `Tails` of a channel's written messages: the newest stamp
        of a stamped topic, the simulator's promise from diagnostics."""
        tails = self.tails
        if type_name in ("diagnostic_msgs/msg/DiagnosticArray", "diagnostic_msgs/DiagnosticArray"):
            from rclpy.serialization import deserialize_message

            def observe(data: bytes) -> None:
                tails.stamp(topic, data)
                try:   # (a few messages a second: the simulator's, with its final stamps)
                    tails.diagnostics(deserialize_message(data, cls).status)
                except Exception:  # noqa: BLE001 - bytes it cannot read are recorded all the same
                    pass
            self.writer.observers[channel] = observe
        elif first_field_is_stamp(schema):
            self.writer.observers[channel] = lambda data: tails.stamp(topic, data)

    def recorded_topics(self) -> set[str]:
        return set(self._recording)

    # --- stopping ---------------------------------------------------------------------------
    def stop_subscriptions(self) -> None:
        for subscription in self._recording.values():
            self.destroy_subscription(subscription)
        self._recording.clear()

    def finish(self) -> str:
        """Empty the queue, finish the bag; returns the summary line."""
        self.writer.put(_STOP)
        self.writer.join()
        custom = {"nabi.recorder.received": str(self.received)}
        self.bag.close(custom)
        if self.writer.error is not None:
            raise BagError(f"writing {self.bag.mcap_path} failed: {self.writer.error}")
        topics = len(self.bag.topics)
        return (f"wrote {self.bag.message_count} messages on {topics} topics to {self.bag.path} "
                f"(received {self.received})")


class StopFlag:
    """Set by SIGINT/SIGTERM. The handler does nothing else: it is async-signal safe."""

    def __init__(self):
        self.count = 0

    def __call__(self, *_args) -> None:
        self.count += 1

    def __bool__(self) -> bool:
        return self.count > 0


def spin_until_stopped(node: Recorder, executor, stop: StopFlag) -> None:
    duration = float(node.p["duration_s"])
    deadline = time.monotonic() + duration if duration > 0 else math.inf
    while not stop and time.monotonic() < deadline and node.writer.error is None:
        executor.spin_once(timeout_sec=0.1)
    # drain: serve what DDS already holds (the last messages of a node that just ended), for at
    # most drain_s: until every end the simulator promised is held (Tails), or, with no
    # simulator in the graph, until nothing has arrived for a tenth of drain_s
    drain_s = float(node.p["drain_s"])
    quiet_s = drain_s / 10
    started = quiet_since = time.monotonic()
    last = node.received
    tails, recorded = node.tails, node.recorded_topics
    while stop.count < 2 and time.monotonic() - started < drain_s:
        if tails.settled(recorded()):
            break
        executor.spin_once(timeout_sec=min(quiet_s, 0.01) if tails.expect_promise else quiet_s)
        if node.received != last:
            quiet_since, last = time.monotonic(), node.received
        elif not tails.expect_promise and time.monotonic() - quiet_since >= quiet_s:
            break
    report_tails(node, time.monotonic() - started)


def report_tails(node: Recorder, drained_s: float) -> None:
    """Say, in one line, which ends of the run the bag lacks after draining."""
    tails = node.tails
    if tails.expect_promise and not tails.promised:
        node.get_logger().warning(f"no final stamps from the simulator within {drained_s:.2f} s of "
                                  "draining: the bag may lack the run's last messages")
        return
    missing = tails.missing(node.recorded_topics())
    if tails.promised and not missing:
        node.get_logger().info(f"drained {drained_s:.3f} s: the simulator's last message on each "
                               f"of {len(tails.promised)} topics is in the bag")
    elif missing:
        node.get_logger().warning(
            f"after {drained_s:.2f} s of draining the bag lacks the end of {len(missing)} topics: "
            + ", ".join(f"{topic} to {'nothing' if held is None else f'{held:.3f}'} of {want:.3f} s"
                        for topic, (held, want) in sorted(missing.items())))


def main(args=None) -> int:
    from nabi_ros.parameters import print_help_if_asked
    if print_help_if_asked("recorder", Recorder, sys.argv if args is None else args):
        return 0
    stop = StopFlag()
    # Our own handlers: rclpy's would shut the context down at once, before the bag is finished.
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    from nabi_ros import apply_realtime_from_environment, raise_loop_thread
    try:
        realtime = apply_realtime_from_environment("recorder")  # NABI_RT, before the middleware's threads
    except NabiError as exc:
        print(f"recorder: {exc}", file=sys.stderr, flush=True)
        return 2
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = Recorder()
        raise_loop_thread("recorder", realtime)
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
        executor.add_node(node)
        spin_until_stopped(node, executor, stop)
        node.stop_subscriptions()
        print(f"recorder: {node.finish()}", file=sys.stderr, flush=True)
    except (NabiError, ValueError, ParameterException, NameValidationException) as exc:
        print(f"recorder: {exc}", file=sys.stderr, flush=True)
        code = 2
    finally:
        if node is not None:
            if not node.bag.closed:  # an error above: still leave a readable bag behind
                try:
                    node.writer.put(_STOP)
                    node.writer.join(timeout=30)
                    node.bag.close()
                except Exception as exc:  # noqa: BLE001 - reporting, then exiting non-zero
                    print(f"recorder: could not finish the bag: {exc}", file=sys.stderr)
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
