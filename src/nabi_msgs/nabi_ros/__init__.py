"""ROS glue shared by every NABi-2 node: time stamps and the node main loop.

The QoS profiles are in nabi_ros.qos, the diagnostics builder in nabi_ros.diagnostics, the
parameter tables in nabi_ros.parameters.

Not an algorithm core (it imports rclpy); nodes stay thin by calling these instead of repeating
them. Installed by the nabi_msgs package next to the interfaces.
"""
from __future__ import annotations

import hashlib
import math
import os
import signal
import sys
import tempfile
import threading

import rclpy
import rclpy.executors
from builtin_interfaces.msg import Time as TimeMsg
from rclpy.signals import SignalHandlerOptions

from nabi_model.errors import ConfigError, NabiError
from nabi_model.stamps import stamp_pair_s, stamp_s  # noqa: F401  (the nodes' stamp helpers)
from nabi_ros.cdr import encode_actuator_status
from nabi_ros.cdr_decode import (EstimatorHealthRecord, ImuRecord, JointCommandRecord, JointStateRecord,
                                OdometryRecord)


def stamp_msg(t_s: float) -> TimeMsg:
    """Seconds -> builtin_interfaces/Time (zero for a non-finite time)."""
    if not math.isfinite(t_s):
        return TimeMsg()
    sec = int(math.floor(t_s))
    return TimeMsg(sec=sec, nanosec=min(int(round((t_s - sec) * 1e9)), 999_999_999))


def actuator_status_msg(names, m, stamp=None):
    """nabi_msgs/ActuatorStatus from a nabi_model JointMeasurements (same joint order as names)."""
    from nabi_msgs.msg import ActuatorStatus
    msg = ActuatorStatus(name=list(names))
    if stamp is not None:
        msg.header.stamp = stamp
    msg.torque_enable = m.torque_enable.astype("uint8").tolist()
    msg.mode = m.mode.astype("uint8").tolist()
    msg.current_a = m.current_a.tolist()
    msg.torque_nm = m.torque_nm.tolist()
    msg.bus_voltage_v = m.bus_voltage_v.tolist()
    msg.winding_temperature_c = m.winding_temperature_c.tolist()
    msg.powerstage_temperature_c = m.powerstage_temperature_c.tolist()
    msg.ic_temperature_c = m.ic_temperature_c.tolist()
    msg.error_bits = m.error_bits.astype("uint32").tolist()
    msg.warning_bits = m.warning_bits.astype("uint32").tolist()
    return msg


def actuator_status_bytes(names, m, stamp: tuple[int, int]) -> bytes:
    """actuator_status_msg's message as CDR bytes (nabi_ros.cdr.encode_actuator_status), for a
    loop that publishes it and keeps nothing of it."""
    return encode_actuator_status(
        stamp, list(names), m.torque_enable.astype("uint8").tolist(), m.mode.astype("uint8").tolist(),
        m.current_a.tolist(), m.torque_nm.tolist(), m.bus_voltage_v.tolist(),
        m.winding_temperature_c.tolist(), m.powerstage_temperature_c.tolist(), m.ic_temperature_c.tolist(),
        m.error_bits.astype("uint32").tolist(), m.warning_bits.astype("uint32").tolist())


def decode_or_deserialize(data: bytes, decode, msg_type, fields):
    """A raw subscription's bytes through `decode` (a nabi_ros.cdr_decode decoder), or, for
    bytes it does not read (another encapsulation), rclpy's deserializer and then fields(msg),
    which returns what decode would (the same record). None when neither can read them."""
    from nabi_ros.cdr import CdrError
    from rclpy.serialization import deserialize_message
    try:
        return decode(data)
    except CdrError:
        try:
            return fields(deserialize_message(data, msg_type))
        except Exception:  # rclpy raises several types for bytes it cannot read
            return None


def take_messages(subscription, most: int):
    """Up to `most` messages a subscription holds, oldest first, taken straight from it (what
    an executor's take would give the callback: bytes for a raw subscription, else the
    message), without waiting; nothing from a destroyed subscription."""
    from rclpy.exceptions import InvalidHandle
    for _ in range(most):
        try:
            with subscription.handle:
                got = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        except InvalidHandle:
            return
        if got is None:
            return
        yield got[0]


def _stamp_pair(msg) -> tuple[int, int]:
    return msg.header.stamp.sec, msg.header.stamp.nanosec


def joint_state_fields(m) -> JointStateRecord:
    """sensor_msgs/JointState -> what nabi_ros.cdr_decode.decode_joint_state gives."""
    return JointStateRecord(_stamp_pair(m), tuple(m.name), tuple(m.position), tuple(m.velocity),
                            tuple(m.effort))


def imu_fields(m) -> ImuRecord:
    """sensor_msgs/Imu -> what nabi_ros.cdr_decode.decode_imu gives."""
    o, w, a = m.orientation, m.angular_velocity, m.linear_acceleration
    return ImuRecord(_stamp_pair(m), (o.x, o.y, o.z, o.w), (w.x, w.y, w.z), (a.x, a.y, a.z))


def estimator_health_fields(m) -> EstimatorHealthRecord:
    """nabi_msgs/EstimatorStatus -> what nabi_ros.cdr_decode.decode_estimator_health gives."""
    return EstimatorHealthRecord(_stamp_pair(m), m.estimator, m.healthy, m.health_reason)


def odometry_fields(m) -> OdometryRecord:
    """nav_msgs/Odometry -> what nabi_ros.cdr_decode.decode_odometry gives."""
    p, q = m.pose.pose.position, m.pose.pose.orientation
    v, w = m.twist.twist.linear, m.twist.twist.angular
    return OdometryRecord(_stamp_pair(m), (p.x, p.y, p.z), (q.x, q.y, q.z, q.w), (v.x, v.y, v.z),
                          (w.x, w.y, w.z))


def joint_command_fields(m) -> JointCommandRecord:
    """nabi_msgs/JointCommand -> what nabi_ros.cdr_decode.decode_joint_command gives."""
    return JointCommandRecord(_stamp_pair(m), tuple(m.name), list(m.mode), tuple(m.position_rad),
                              tuple(m.velocity_rad_s), tuple(m.effort_nm), tuple(m.kp_nm_per_rad),
                              tuple(m.kd_nm_s_per_rad))


def apply_realtime_from_environment(label: str):
    """The process's real-time request (NABI_RT, nabi_model.realtime) applied before rclpy
    starts the middleware's threads, which inherit it; one line on stderr says what was granted
    or refused. A real-time process also gets FASTDDS_THREAD_PROFILE (unless the user gave the
    middleware a profile of their own). Returns the RealtimeReport; a malformed NABI_RT raises
    ConfigError."""
    from nabi_model import realtime
    request = realtime.RealtimeRequest.from_environment()
    report = realtime.apply(request, middleware_below=MIDDLEWARE_BELOW_LOOP)
    if request.policy != "other":
        use_fastdds_thread_profile()
    return report


# Fast DDS 2.14's thread settings for a real-time process: the sender thread of the builtin flow
# controllers ("dds.asyn.<participant>.<n>": re-sends of reliable samples, late joiners,
# discovery; every user publish here is synchronous, in the publishing thread) at SCHED_OTHER
# from birth instead of inheriting the loop's SCHED_FIFO. It spun at the simulator's FIFO 80 on
# its core twice on 2026-12-23 (416 s of CPU in 7.5 min; 583 s in 10 min, a simulator that
# never stepped again and that only SIGKILL ended), a known Fast DDS busy loop
# (ros2/rmw_fastrtps#666); a thread of the loop's own priority never preempts it. The receive and event threads keep the
# inherited class: the answer the loop waits for comes through them.
FASTDDS_THREAD_PROFILE = """<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="nabi_realtime_participant" is_default_profile="true">
      <rtps>
        <builtin_controllers_sender_thread>
          <scheduling_policy>0</scheduling_policy>
          <priority>0</priority>
        </builtin_controllers_sender_thread>
      </rtps>
    </participant>
  </profiles>
</dds>
"""
FASTDDS_PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def use_fastdds_thread_profile(environ=None) -> str:
    """Point the middleware at FASTDDS_THREAD_PROFILE (written once to the temporary directory,
    named by its content) before rclpy.init; returns the path, or '' when `environ` (default
    os.environ) already names a profile file of the user's, which is then left alone."""
    environ = os.environ if environ is None else environ
    if any(environ.get(name) for name in FASTDDS_PROFILE_VARIABLES):
        return ""
    digest = hashlib.sha1(FASTDDS_THREAD_PROFILE.encode()).hexdigest()[:12]
    path = os.path.join(tempfile.gettempdir(), f"nabi_fastdds_threads_{digest}.xml")
    if not os.path.exists(path):
        tmp = f"{path}.{os.getpid()}.tmp"
        with open(tmp, "w") as f:
            f.write(FASTDDS_THREAD_PROFILE)
        os.replace(tmp, path)
    environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = path
    return path


# The middleware's threads run this many priority levels below the node's loop thread. 0: at the
# loop's own level. Tried at 1 (docs/BENCHMARKS.md, Real time): the loop then preempts its own
# receive threads too, and the state-to-command p99 did not improve (0.62 -> 0.79 ms, one run
# each): the answer the loop waits for arrives through those threads.
MIDDLEWARE_BELOW_LOOP = 0


# The middleware threads that must not run at the loop's real-time class: Fast DDS's sender
# thread (FASTDDS_THREAD_PROFILE starts it at SCHED_OTHER; this catches it where the user's own
# profile did not, and the realtime line on diagnostics says which threads are normal).
MIDDLEWARE_NORMAL_THREADS = ("dds.asyn",)


def raise_loop_thread(label: str, report):
    """After rclpy.init and the node: the calling (loop) thread to the full requested priority,
    the middleware's background writer back to normal scheduling; one line on stderr says what
    was granted or refused."""
    from nabi_model import realtime
    realtime.raise_loop_thread(report)
    if report.request.policy != "other":
        report.normal_threads = tuple(_demoter()())
    if report.request != realtime.RealtimeRequest() or report.refused:
        print(f"{label}: {report.line()}", file=sys.stderr, flush=True)
    return report


_DEMOTER = None


def _demoter():
    """The process's ThreadDemoter of MIDDLEWARE_NORMAL_THREADS."""
    global _DEMOTER
    if _DEMOTER is None:
        from nabi_model import realtime
        _DEMOTER = realtime.ThreadDemoter(MIDDLEWARE_NORMAL_THREADS)
    return _DEMOTER


def _keep_threads_normal(node, report) -> None:
    """The MIDDLEWARE_NORMAL_THREADS that appeared since the last look to SCHED_OTHER (a look
    is one listing of the process's threads: this runs once a second in the loop's thread); the
    node's realtime line (diagnostics) says which threads are."""
    names = tuple(_demoter()())
    if names != report.normal_threads:
        report.normal_threads = names
        node.realtime_line = report.line()


_STOP = threading.Event()


def running() -> bool:
    """The condition of a node's loop under run_node: no stop signal yet and rclpy up."""
    return not _STOP.is_set() and rclpy.ok()


def on_stop_signal(signum, frame) -> None:
    """SIGINT / SIGTERM under run_node: ask the node's loop to end (running() turns false); the
    loop finishes what it is doing and run_node cleans up. rclpy's own handlers shut the
    context down at once and let KeyboardInterrupt be raised wherever the main thread is, which
    is often inside a callback the events executor runs: it logged "Exception in 'subscriptions'
    callback" with a traceback on stop, and a publish in flight met an invalid context. A
    second signal is the impatient way out: KeyboardInterrupt, as before."""
    if _STOP.is_set():
        raise KeyboardInterrupt
    _STOP.set()


def init_with_stop_signals(args=None) -> None:
    """rclpy.init without rclpy's signal handlers, SIGINT and SIGTERM going to on_stop_signal:
    a node's loop then runs `while running()`."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, on_stop_signal)


def publish_final(publish) -> bool:
    """Call `publish` (a node's diagnostics) once more as the node stops, so that a recording
    holds the whole run's figures (the last periodic diagnostics leave out up to a period of
    the run, and all of it when the node stops early). The middleware may be gone already (an
    external shutdown): then nothing is published; returns whether it was."""
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.exceptions import InvalidHandle
    try:
        publish()
    except (RCLError, InvalidHandle):
        return False
    return True


def run_node(node_factory, label: str, args=None) -> int:
    """The main of a NABi-2 node: real-time treatment, init, build the node, run its loop on
    the events executor.

    The real-time request in NABI_RT (scheduling class, CPUs, locked memory) is applied first;
    node.realtime_line says what was granted (for diagnostics). A node with an
    `idle_collector` (nabi_model.realtime.IdleCollector) has it started once it is built: the
    garbage collector is then off except when the node's loop calls it in idle time.

    node_factory() builds the node (a node class: its PARAMS table, nabi_ros.parameters, is
    what it declares); node.run(executor) is its loop (callbacks store, the loop computes) and
    returns the exit status; node.close(), if present, runs before the node is destroyed.
    `-h`/`--help` among the arguments (outside --ros-args) prints the node's parameters from
    that table and exits 0 before anything starts. Ctrl-C or an external shutdown exit 0; a
    NabiError or ValueError from the node (bad parameters, bad configuration) is printed in one
    line and exits 2, and so is a parameter the node was given but does not declare
    (nabi_ros.parameters.check_parameters) or one it declares outside its table, before the node's loop
    runs. SIGINT and SIGTERM end the loop through `running()` (on_stop_signal), never by an
    exception raised inside a callback.
    """
    from nabi_ros.parameters import check_parameters, print_help_if_asked
    if print_help_if_asked(label, node_factory, sys.argv if args is None else args):
        return 0
    try:
        report = apply_realtime_from_environment(label)
    except ConfigError as exc:
        print(f"{label}: {exc}", file=sys.stderr)
        return 2
    init_with_stop_signals(args)
    node = None
    code = 1
    try:
        node = node_factory()
        check_parameters(node, getattr(node_factory, "PARAMS", {}))
        node.realtime_line = raise_loop_thread(label, report).line()
        if report.request.policy != "other":
            # the middleware may start its writer thread later (first re-send): look again
            node.create_timer(1.0, lambda: _keep_threads_normal(node, report))
        collector = getattr(node, "idle_collector", None)
        if collector is not None:
            collector.start()  # start-up is over: freeze it, collect in the loop's idle time
        # rclpy's C++ events executor: spin_once costs a quarter of SingleThreadedExecutor's
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
        executor.add_node(node)
        code = node.run(executor)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        code = 0
    except (NabiError, ValueError) as exc:
        print(f"{label}: {exc}", file=sys.stderr)
        code = 2
    finally:
        try:
            if node is not None:
                collector = getattr(node, "idle_collector", None)
                if collector is not None:
                    collector.stop()
                close = getattr(node, "close", None)
                if close is not None:
                    close()
        finally:  # (whatever close raised: the node and the context still go)
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    return code
