"""bear_manager: the hardware manager of one limb chain (dissertation section 3.3.3).

One process per chain (parameter ``chain``: front or back), as on the robot: each owns its
RS-485 bus and runs it at the bus's own rate in a dedicated loop thread -- not a ROS timer --
while the main thread spins rclpy for callbacks, which only store (the latest joint command,
service requests, the other chain's half of the state). Every loop iteration:

1. take the latest joint command (validated in the callback by ``command_from_fields``;
   rejected ones are counted and named in diagnostics);
2. ``make_safe`` -- the pure last step: no fresh command within ``command_timeout_s``, a
   non-finite value, a joint outside its limits, overspeed or a backend fault give damping;
   torques and gains are clamped;
3. ``BearChainBackend.apply``: one bulk exchange (goals out, position/velocity/current in);
   the slow status poll at ``status_rate_hz``; torque_enable reconciled; any hardware fault
   damps and disables the chain at once;
4. publish at ``publish_rate_hz`` -- only data fresh from every actuator of this cycle.

Topics and services (names relative; ``<chain>`` is front or back):

* ``joint_commands`` (nabi_msgs/JointCommand, in): the controller's command for any subset of
  the six joints; each manager takes the joints of its chain.
* ``hw/<chain>/joint_states`` (sensor_msgs/JointState): this chain's three joints
  (rad, rad/s, N m = polarity K_T iq).
* ``hw/<chain>/actuator_status`` (nabi_msgs/ActuatorStatus) at the status rate.
* ``hw/<chain>/applied_command`` (nabi_msgs/JointCommand) at the status rate: what went to the
  actuators after make_safe and the current clamp (damped joints as MODE_DAMPING).
* ``joint_states`` and ``actuator_status``: the combined view, published by the chain named in
  ``joint_states.merged_by`` (front by default) -- see *One joint_states view* below.
* ``diagnostics``: one status per chain naming every fault, the safety state and the bus
  counters (cycles, rate, timeouts, checksum errors, retries, reconnects, rejected commands).
* ``<chain>/enable`` (std_srvs/SetBool): true arms the chain (refused while a fault is
  present; also clears an e-stop), false disarms it (damping). The chain starts disarmed.
* ``<chain>/estop`` (std_srvs/Trigger): BEAR e-stop, torque_enable := 3 on every actuator.
* ``estop`` (std_srvs/Trigger), on the merging chain's manager: e-stops its own chain and
  forwards the request to every other chain's ``<chain>/estop``.

One joint_states view. The two chains are measured by two processes. Each publishes its half;
the merging manager combines a new half of every chain -- only when their stamps lie within
``joint_states.max_skew_s`` -- into ``joint_states`` with all six joints in JOINT_NAMES order,
stamped with the older of the two stamps (nabi_hw.merge), as soon as the last half of the set is
there: in its loop right after publishing its own half, or in the callback that receives the
other chain's. Each half goes into one combined message at most, so every message is new. If a
chain stops (bus fault, process gone) the combined topic stops rather than mixing fresh and
stale joints. Why not one process
for both buses: the dissertation's per-chain processes each keep a core's worth of bus rate;
why not a separate merger process: a third interpreter on a two-core computer costs more than
the merge, and the merging manager already holds one half without a network hop.

Safety states: *disabled* (start; after ``enable false``; after any fault, latched until the
next successful enable -- never re-armed on its own, not after a replug either), *e-stopped*
(until ``enable true``), *enabled* (commands applied through make_safe; a stale command damps
and a fresh one resumes, as in the simulator). Damping is the BEAR's torque_enable = 3
everywhere. The BEAR's own watchdog is programmed as the second line of defence.

Parameters: ``chain`` (front|back), ``config_file`` (hardware YAML; default
nabi_hw/config/hardware.yaml). Everything else -- ports, IDs, polarity, offsets, limits,
rates -- is in that file, validated at start (an error names the key and exits with status 2).
"""
from __future__ import annotations

import math
import re
import sys
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from nabi_model.errors import ConfigError
from nabi_model.names import JOINT_NAMES, LEG_NAMES, leg_joint_names
from nabi_model.robot_interface import (CommandError, JointCommandArrays, JointMeasurements,
                                        command_from_fields)
from nabi_model.realtime import IdleCollector, LogHistogram, LoopStats
from nabi_model.safety import fault_kind, make_safe
from nabi_msgs.msg import ActuatorStatus, JointCommand
from nabi_ros import (actuator_status_msg, decode_or_deserialize, joint_command_fields,
                      joint_state_fields, publish_final, run_node, stamp_msg, stamp_pair_s, stamp_s)
from nabi_ros.diagnostics import node_array_bytes, status as diagnostic_status
from nabi_ros.qos import COMMAND_QOS, DEFAULT_QOS, STATE_QOS
from nabi_ros.parameters import declare_parameters
from nabi_ros.cdr import JointCommandEncoder, JointStateEncoder, split_stamp
from nabi_ros.cdr_decode import JointCommandDecoder, JointStateDecoder

from nabi_hw.bear_backend import BearChainBackend, safety_limits
from nabi_hw.config import load_hardware_config
from nabi_hw.merge import HalfMerger
from nabi_hw.nodes.common import HardwareNode, require_system_clock


class BearManager(HardwareNode):
    PARAMS = {
        # name: (default, description, range or choices) -- nabi_ros.parameters
        "chain": ("", f"limb chain this process owns (required): {' or '.join(LEG_NAMES)}", None),
        "config_file": ("", "hardware YAML (ports, IDs, polarity, offsets, limits, rates); "
                            "empty: nabi_hw/config/hardware.yaml", None),
    }

    def __init__(self):
        super().__init__("bear_manager")
        require_system_clock(self)
        p = declare_parameters(self, self.PARAMS)
        chain = p["chain"]
        if chain not in LEG_NAMES:
            raise ConfigError("chain", f"parameter chain must be one of {LEG_NAMES}, "
                                       f"got {chain!r}")
        hw = load_hardware_config(p["config_file"] or None)
        self.chain = chain
        self.hw = hw
        self.cfg = hw.chains[chain]
        self.backend = BearChainBackend(self.cfg)
        self.limits = safety_limits(self.cfg)
        self._chain_index = np.array([JOINT_NAMES.index(j) for j in self.cfg.joint_names])
        self._chain_joints = frozenset(self.cfg.joint_names)

        prefix = f"hw/{chain}"
        self.pub_half = self.create_publisher(JointState, f"{prefix}/joint_states", STATE_QOS)
        self.pub_half_status = self.create_publisher(ActuatorStatus, f"{prefix}/actuator_status",
                                                     STATE_QOS)
        self.pub_applied = self.create_publisher(JointCommand, f"{prefix}/applied_command",
                                                 STATE_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", DEFAULT_QOS)
        # the per-cycle traffic goes as bytes through nabi_ros.cdr (rclpy's message conversion
        # was most of a publication's cost in the simulator, which publishes the same messages)
        # best effort with a short queue (nabi_ros.qos.COMMAND_QOS): every command is validated, the
        # bus latches the newest
        self.create_subscription(JointCommand, "joint_commands", self._on_command_bytes, COMMAND_QOS,
                                 raw=True)
        self.create_service(SetBool, f"{chain}/enable", self._on_enable)
        self.create_service(Trigger, f"{chain}/estop", self._on_estop)

        self.merging = hw.joint_states.merged_by == chain
        self.others = tuple(leg for leg in LEG_NAMES if leg != chain)
        if self.merging:
            self.joint_merger = HalfMerger(LEG_NAMES, hw.joint_states.max_skew_s)
            self.status_merger = HalfMerger(LEG_NAMES, hw.joint_states.status_max_skew_s)
            self.pub_joint = self.create_publisher(JointState, "joint_states", STATE_QOS)
            self.pub_status = self.create_publisher(ActuatorStatus, "actuator_status", STATE_QOS)
            # the other chain's halves best effort with a short queue (as the commands): a
            # reliable reader's acknowledgements of a 1 kHz stream cost the publishing manager's
            # middleware thread a history search each, at its bus loop's priority (the same
            # hold-up the simulator's loop had, docs/BENCHMARKS.md "Best-effort loop inputs")
            for leg in self.others:
                self.create_subscription(JointState, f"hw/{leg}/joint_states",
                                         lambda data, leg=leg: self._on_half_bytes(leg, data),
                                         COMMAND_QOS, raw=True)
                self.create_subscription(ActuatorStatus, f"hw/{leg}/actuator_status",
                                         lambda msg, leg=leg: self._on_half_status(leg, msg),
                                         COMMAND_QOS)
            self.estop_clients = {leg: self.create_client(Trigger, f"{leg}/estop")
                                  for leg in self.others}
            self.create_service(Trigger, "estop", self._on_global_estop)

        # written by callbacks, read by the loop: whole-object swaps under a lock
        self._lock = threading.Lock()
        self._command_6: JointCommandArrays | None = None
        self._command: JointCommandArrays | None = None
        self._command_rx_s = -math.inf
        self._requests: list[str] = []
        self.rejected = 0
        self.last_rejection = ""
        self.foreign_halves = 0

        self._stop = threading.Event()
        self._new_command = threading.Event()  # set by each command of this chain (command_wait_s)
        self._thread: threading.Thread | None = None
        self._command_fault: str | None = None
        self._command_fault_kind: str | None = None
        self._fault_events_seen = 0
        self._had_faults = False
        self._clamped = 0
        # deadline accounting (wall clock): a tick per published half (the rate the graph relies
        # on), busy = one bus cycle, latency = age of the command when it went onto the bus
        self.loop_stats = LoopStats(1.0 / self.cfg.publish_rate_hz)
        # state-to-command latency: a command's arrival less the stamp of the state it answers
        # (the older half of joint_states; the system clock, which every process here shares)
        self.state_to_command = LogHistogram()
        self.idle_collector = IdleCollector()
        self.realtime_line = ""
        self._last_diag_key: tuple | None = None
        self._last_diag_s = -math.inf
        self._rate_t0 = time.monotonic()
        self._rate_cycles0 = 0
        self.cycle_rate_hz = 0.0
        self._half_cdr = JointStateEncoder(self.cfg.joint_names)
        self._applied_cdr = JointCommandEncoder(self.cfg.joint_names)
        self._idle_command = JointCommandArrays.damping(len(self.cfg.joints))
        self._joint_cdr = JointStateEncoder(JOINT_NAMES)
        self._decode_command = JointCommandDecoder()
        self._decode_half = {leg: JointStateDecoder() for leg in LEG_NAMES}
        self._merged_lock = threading.Lock()

    # ------------------------------------------------------------------ start / stop

    def start(self) -> None:
        """Open the bus and program the chain (damping); then start the loop thread."""
        self.backend.start()
        self.get_logger().info(
            f"BEAR {self.chain} chain on {self.cfg.port}: actuators "
            f"{', '.join(f'{j.actuator_id}={j.name}' for j in self.cfg.joints)}; damping until "
            f"{self.chain}/enable" + ("; merging joint_states" if self.merging else ""))
        self._thread = threading.Thread(target=self._loop, name=f"bear_{self.chain}_loop",
                                        daemon=True)
        self._thread.start()

    def shutdown(self) -> None:
        self._stop.set()
        self._new_command.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        publish_final(lambda: self._publish_diagnostics(force=True))  # the whole run's figures
        self.backend.stop()  # damping, then close

    # ------------------------------------------------------------------ callbacks: store

    def _on_command_bytes(self, data: bytes) -> None:
        fields = decode_or_deserialize(data, self._decode_command, JointCommand, joint_command_fields)
        if fields is None:
            self._reject(CommandError(f"undecodable joint command ({len(data)} bytes)"))
            return
        sec, nanosec = fields.stamp
        if sec or nanosec:  # the controller stamps a command with the state it answers
            self.state_to_command.add(max(1e-6, time.time() - stamp_pair_s(fields.stamp)))
        self._on_command(fields.name, fields.mode, fields.position_rad, fields.velocity_rad_s,
                         fields.effort_nm, fields.kp_nm_per_rad, fields.kd_nm_s_per_rad)

    def _on_command(self, name, mode, position_rad, velocity_rad_s, effort_nm, kp_nm_per_rad,
                    kd_nm_s_per_rad) -> None:
        """A JointCommand's fields (as in the message, without the header)."""
        # every message is validated whole (a malformed one is counted by every manager);
        # only one that names a joint of this chain refreshes this chain's command
        base = self._command_6 if self._command_6 is not None else JointCommandArrays.damping()
        try:
            command = command_from_fields(name, mode, position_rad, velocity_rad_s, effort_nm,
                                          kp_nm_per_rad, kd_nm_s_per_rad, base)
        except CommandError as exc:
            self._reject(exc)
            return
        if not self._chain_joints.intersection(name):
            return
        idx = self._chain_index
        mine = JointCommandArrays(command.mode[idx], command.position_rad[idx],
                                  command.velocity_rad_s[idx], command.effort_nm[idx],
                                  command.kp_nm_per_rad[idx], command.kd_nm_s_per_rad[idx])
        with self._lock:
            self._command_6 = command
            self._command = mine
            self._command_rx_s = time.monotonic()
        self._new_command.set()

    def _reject(self, exc: Exception) -> None:
        self.rejected += 1
        if str(exc) != self.last_rejection:
            self.get_logger().error(f"joint command rejected: {exc}")
            self.last_rejection = str(exc)

    def _request(self, what: str) -> None:
        with self._lock:
            self._requests.append(what)

    def _on_enable(self, request, response):
        if request.data:
            faults = self.backend.faults()
            if faults:
                response.success = False
                response.message = f"{self.chain}: cannot enable: {'; '.join(faults)}"
                return response
            self._request("enable")
            response.message = f"{self.chain}: enabling; commands are applied from now on"
        else:
            self._request("disable")
            response.message = f"{self.chain}: disabling; damping"
        response.success = True
        return response

    def _on_estop(self, request, response):
        self._request("estop")
        response.success = True
        response.message = f"{self.chain}: e-stop (BEAR damping) within one bus cycle"
        return response

    def _on_global_estop(self, request, response):
        self._request("estop")
        parts = [f"{self.chain}: e-stop within one bus cycle"]
        success = True
        for leg, client in self.estop_clients.items():
            if client.service_is_ready():
                client.call_async(Trigger.Request())
                parts.append(f"{leg}: forwarded to {leg}/estop")
            else:
                success = False
                parts.append(f"{leg}: {leg}/estop NOT AVAILABLE")
        response.success = success
        response.message = "; ".join(parts)
        return response

    def _on_half_bytes(self, leg: str, data: bytes) -> None:
        """The other chain's half of joint_states; one that is undecodable, names other joints
        or whose vectors do not match its names is counted and never merged."""
        sample = decode_or_deserialize(data, self._decode_half[leg], JointState, joint_state_fields)
        if sample is None:
            self.foreign_halves += 1
            return
        name, position, velocity, effort = sample.name, sample.position, sample.velocity, sample.effort
        if name != leg_joint_names(leg) or not (
                len(position) == len(velocity) == len(effort) == len(name)):
            self.foreign_halves += 1
            return
        self.joint_merger.offer(leg, stamp_pair_s(sample.stamp), (position, velocity, effort))
        self._publish_merged()

    def _on_half_status(self, leg: str, msg: ActuatorStatus) -> None:
        if tuple(msg.name) != leg_joint_names(leg):
            self.foreign_halves += 1
            return
        self.status_merger.offer(leg, stamp_s(msg.header.stamp), msg)

    # ------------------------------------------------------------------ the loop

    def _take_requests(self) -> None:
        with self._lock:
            requests, self._requests = self._requests, []
        backend = self.backend
        for what in requests:
            if what == "estop":
                backend.estop()
                self.get_logger().warning(f"{self.chain}: E-STOP: BEAR damping on every "
                                          f"actuator until {self.chain}/enable")
            elif what == "enable":
                ok, message = backend.enable()
                (self.get_logger().info if ok else self.get_logger().error)(message)
            elif what == "disable":
                backend.disable()
                self.get_logger().info(f"{self.chain}: disabled; damping")
            self._publish_diagnostics(force=True)

    def _loop(self) -> None:
        cfg = self.cfg
        backend = self.backend
        period = 1.0 / cfg.max_cycle_rate_hz if cfg.max_cycle_rate_hz > 0 else 0.0
        wait_s = cfg.command_wait_s
        publish_period = 1.0 / cfg.publish_rate_hz
        status_period = 1.0 / cfg.status_rate_hz
        diag_period = 1.0 / cfg.diagnostics_rate_hz
        now = time.monotonic()
        next_cycle = next_publish = next_status = now
        next_diag = now + diag_period
        next_change_check = now
        cycle_start = now
        logger = self.get_logger()
        while not self._stop.is_set() and self.context.ok():
            try:
                if self._requests:
                    self._take_requests()
                self._new_command.clear()  # a command from here on is one this cycle did not send
                with self._lock:
                    command, rx_s = self._command, self._command_rx_s
                now = cycle_start = time.monotonic()
                if backend.enabled:
                    q, qd = backend.joint_position_velocity()
                    safe = make_safe(command, now - rx_s, q, qd, self.limits, backend.error())
                    self._clamped += safe.clamped
                    applied = backend.apply(safe.command)
                    fault = safe.fault
                    if command is not None and fault is None:
                        self.loop_stats.latency(time.monotonic() - rx_s)
                else:  # disarmed: the backend damps whatever it is given
                    applied = backend.apply(self._idle_command)
                    fault = None
                kind = fault_kind(fault)
                if kind != self._command_fault_kind:  # log once per kind, not every cycle
                    if fault:
                        logger.warning(f"{self.chain}: damping: {fault}")
                    elif self._command_fault_kind:
                        logger.info(f"{self.chain}: applying joint commands again")
                    self._command_fault_kind = kind
                self._command_fault = fault
                if backend.fault_events != self._fault_events_seen:
                    self._fault_events_seen = backend.fault_events
                    logger.error(f"{self.chain}: FAULT: {backend.latched_fault}; damping, "
                                 f"disabled until {self.chain}/enable")
                    self._publish_diagnostics(force=True)
                has_faults = bool(backend.faults())
                if has_faults != self._had_faults:
                    if not has_faults:
                        logger.info(f"{self.chain}: fault cleared"
                                    + (f"; {self.chain}/enable to re-arm"
                                       if not backend.enabled else ""))
                    self._had_faults = has_faults
                now = time.monotonic()
                self.loop_stats.busy(now - cycle_start)
                if now >= next_publish and backend.all_fresh:
                    next_publish = max(next_publish + publish_period, now - publish_period)
                    self.loop_stats.tick(now)
                    self._publish_half()
                if now >= next_status:
                    next_status = max(next_status + status_period, now - status_period)
                    self._publish_status(backend.read(), applied)
                if now >= next_diag:
                    next_diag = now + diag_period
                    self._publish_diagnostics(force=True)
                elif now >= next_change_check:  # a changed state goes out within 20 ms
                    next_change_check = now + 0.02
                    self._publish_diagnostics(force=False)
            except Exception as exc:  # a bug must not leave the actuators driven: damp, say so
                if not self.context.ok():
                    break  # shutting down: rclpy's context went first
                logger.error(f"{self.chain}: loop error {type(exc).__name__}: {exc}; damping")
                try:
                    backend.disable()
                    backend.latched_fault = f"internal error: {type(exc).__name__}: {exc}"
                except Exception:
                    pass
                self._stop.wait(0.1)
            # pacing: the bus round trip paces the loop; a cap, if configured, is a deadline
            # schedule (no drift); a bus that is away must not turn the loop into a busy spin.
            # command_wait_s: the next cycle starts when the next command is there (at most
            # command_wait_s after this one started), but not sooner than the cap allows
            if wait_s > period:
                self._new_command.wait(max(0.0, cycle_start + wait_s - time.monotonic()))
                delay = cycle_start + period - time.monotonic()
                if delay > 0:
                    self._stop.wait(delay)
                if not backend.connected:
                    self._stop.wait(0.001)
            elif period:
                next_cycle += period
                delay = next_cycle - time.monotonic()
                if delay < -period:
                    next_cycle = time.monotonic()
                elif delay > 0:
                    self._stop.wait(delay)
            elif not backend.connected:
                self._stop.wait(0.001)
            self.idle_collector.maybe_collect(0.0)  # the bus paces the loop: only when overdue

    # ------------------------------------------------------------------ publishing

    def _publish_half(self) -> None:
        backend = self.backend
        q, qd = backend.joint_position_velocity()
        t = time.time()  # hardware runs on the system clock (ROS time without use_sim_time)
        half = (q.tolist(), qd.tolist(), backend.joint_torque().tolist())
        self.pub_half.publish(self._half_cdr.encode(split_stamp(t), *half))
        if self.merging:
            self.joint_merger.offer(self.chain, t, half)
            self._publish_merged()

    def _publish_merged(self) -> None:
        """joint_states, when every chain has a new half (the loop thread after our half, the
        executor's after the other chain's: the merger hands a set to one of them only)."""
        # taken and published under one lock: one encoder buffer for two threads, and a set is
        # never overtaken by the next one (a stamp going back reads as a reset downstream)
        with self._merged_lock:
            merged = self.joint_merger.take_new()
            if merged is None:
                return
            stamp, halves = merged
            self.pub_joint.publish(self._joint_cdr.encode(
                split_stamp(stamp), [x for h in halves for x in h[0]],
                [x for h in halves for x in h[1]], [x for h in halves for x in h[2]]))

    def _publish_status(self, m: JointMeasurements, applied: JointCommandArrays) -> None:
        t = time.time()
        stamp = stamp_msg(t)
        names = list(self.cfg.joint_names)
        msg = actuator_status_msg(names, m)
        msg.header.stamp = stamp
        self.pub_half_status.publish(msg)
        self.pub_applied.publish(self._applied_cdr.encode(
            (stamp.sec, stamp.nanosec), applied.mode.astype(np.uint8).tolist(),
            applied.position_rad.tolist(), applied.velocity_rad_s.tolist(),
            applied.effort_nm.tolist(), applied.kp_nm_per_rad.tolist(),
            applied.kd_nm_s_per_rad.tolist()))
        if self.merging:
            self.status_merger.offer(self.chain, t, msg)
            merged = self.status_merger.combine()
            if merged is not None:
                self.pub_status.publish(combine_status(merged[0], merged[1]))

    def _state(self) -> tuple[int, str]:
        b = self.backend
        faults = b.faults()
        if faults:
            return DiagnosticStatus.ERROR, f"fault: {'; '.join(faults)}; damping, disabled"
        if b.latched_fault:
            return DiagnosticStatus.ERROR, (f"damping, disabled after fault: {b.latched_fault}; "
                                            f"fault cleared, {self.chain}/enable to re-arm")
        if b.estopped:
            return DiagnosticStatus.WARN, f"e-stop: damping until {self.chain}/enable"
        if not b.enabled:
            return DiagnosticStatus.OK, f"passive: damping until {self.chain}/enable"
        if self._command_fault:
            return DiagnosticStatus.WARN, f"enabled, damping: {self._command_fault}"
        return DiagnosticStatus.OK, "enabled: applying joint commands"

    def _publish_diagnostics(self, force: bool) -> None:
        level, message = self._state()
        key = (level, _DIGITS.sub("#", message), self.rejected)  # not on every changing number
        now = time.monotonic()
        if not force and key == self._last_diag_key:
            return
        self._last_diag_key = key
        self._last_diag_s = now
        b = self.backend
        if force and now - self._rate_t0 > 0.2:  # bus cycles per second since the last one
            self.cycle_rate_hz = (b.cycles - self._rate_cycles0) / (now - self._rate_t0)
            self._rate_t0, self._rate_cycles0 = now, b.cycles
        values = [("chain", self.chain), ("port", self.cfg.port),
                  ("enabled", b.enabled), ("estopped", b.estopped),
                  ("faults", "; ".join(b.faults())), ("latched_fault", b.latched_fault or ""),
                  ("command_fault", self._command_fault or ""),
                  ("warnings", "; ".join(b.warnings())),
                  ("cycle_rate_hz", f"{self.cycle_rate_hz:.0f}"),
                  ("rejected_commands", self.rejected), ("last_rejection", self.last_rejection),
                  ("clamped_commands", self._clamped), ("realtime", self.realtime_line),
                  ("gc_collections", self.idle_collector.collections),
                  ("gc_longest_ms", f"{self.idle_collector.longest_s * 1e3:.3f}"),
                  *self.loop_stats.values().items(),
                  ("state_to_command_count", self.state_to_command.count),
                  ("state_to_command_ms_p50", f"{self.state_to_command.percentile_s(50) * 1e3:.3f}"),
                  ("state_to_command_ms_p99", f"{self.state_to_command.percentile_s(99) * 1e3:.3f}"),
                  ("state_to_command_ms_max", f"{self.state_to_command.max_s * 1e3:.3f}")]
        values += list(b.statistics().items())
        statuses = [diagnostic_status(level, f"{self.get_name()}: BEAR {self.chain} chain",
                                      message, self.cfg.port, values)]
        if self.merging:
            jm, sm = self.joint_merger, self.status_merger
            skew = None if jm.last_skew_s is None else f"{jm.last_skew_s * 1e3:.2f}"
            statuses.append(diagnostic_status(
                DiagnosticStatus.OK if jm.combined else DiagnosticStatus.WARN,
                f"{self.get_name()}: joint_states merger", "combining " + " + ".join(LEG_NAMES),
                "joint_states",
                [("combined", jm.combined), ("skipped_missing_half", jm.skipped_missing),
                 ("skipped_skew", jm.skipped_skew), ("last_skew_ms", skew),
                 ("max_skew_ms", f"{jm.max_skew_s * 1e3:.2f}"),
                 ("status_combined", sm.combined), ("foreign_halves", self.foreign_halves)]))
        self.pub_diag.publish(node_array_bytes(self, statuses))


_DIGITS = re.compile(r"\d+(\.\d+)?")






_STATUS_FIELDS = ("name", "torque_enable", "mode", "current_a", "torque_nm", "bus_voltage_v",
                  "winding_temperature_c", "powerstage_temperature_c", "ic_temperature_c",
                  "error_bits", "warning_bits")


def combine_status(stamp: float, halves: tuple[ActuatorStatus, ...]) -> ActuatorStatus:
    out = ActuatorStatus()
    out.header.stamp = stamp_msg(stamp)
    for field in _STATUS_FIELDS:
        setattr(out, field, [x for h in halves for x in getattr(h, field)])
    return out


def main(args=None) -> int:
    return run_node(BearManager, "bear_manager", args)


if __name__ == "__main__":
    sys.exit(main())
