"""The BEAR backend of one limb chain: joint commands in, BEAR registers out, and back.

A :class:`BearChainBackend` implements the shared driver interface
(:class:`nabi_model.robot_interface.RobotDriver`: start, read, apply -> applied, damp, error,
stop) for the three joints of one leg (hip yaw, hip pitch, knee; arrays of shape (3,) in
``leg_joint_names(chain)`` order) over one :class:`~nabi_hw.drivers.bear_bus.BearBus`. No ROS
here: the node ``nabi_hw.nodes.bear_manager`` converts messages and runs the loop.

The conversion of joint commands to BEAR registers (the joint <-> actuator map, the mode table,
the force-gain unit) is in :mod:`nabi_hw.bear_commands`; the make_safe limits and the joint
limits in actuator coordinates in :mod:`nabi_hw.bear_limits` (both re-exported here).

Limits: torques and gains are clamped by :func:`nabi_model.safety.make_safe` (the node's last
step); here goal_iq is clamped to ``max_current_a``, which is also programmed as the actuators'
``limit_i_max`` (it bounds the current of every mode, the impedance spring's too), and the
joint position limits are programmed (in actuator coordinates) as ``limit_position_min/max``
(the actuator enforces them in modes 1 and 2; make_safe damps outside them in every mode).

Safety state. The chain is *disabled* at start: every actuator in damping (torque_enable 3),
commands are not applied. :meth:`enable` arms it (refused while a fault is present);
:meth:`estop` sends the BEAR e-stop and disables; any fault disables and damps at once and is
remembered as :attr:`latched_fault` until the next successful :meth:`enable` -- a chain never
re-arms on its own, not after a replug either. Faults (all named by :meth:`faults`): the port
gone; an actuator silent for ``measurement_timeout_s``; an error flag in a reply (absolute
position, joint limit, hardware, initialization; watchdog/e-stop while armed); torque_enable
reading back otherwise than commanded while armed (e-stop pin, the BEAR watchdog, a power
cycle). Torque_enable is reconciled against the slow :meth:`poll` of the status registers:
a damping write that did not take is resent.

The BEAR watchdog (``watchdog_timeout_s``) is programmed at start and after every reconnection
as the second line of defence behind the node's command watchdog: if this process stops
writing, the actuators damp by themselves -- in mode 0 only, which is all the firmware does.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from nabi_model.errors import NabiError
from nabi_model.robot_interface import MODE_DAMPING, JointCommandArrays, JointMeasurements

from .bear_commands import BEAR_MODE, ActuatorGoals, command_to_goals
from .bear_limits import actuator_position_limits, robot_safety_limits, safety_limits
from .config import ChainConfig
from .core.bear_errors import BearTimeoutError
from .core.bear_packets import FAULT_FLAGS, ErrorFlags
from .core.bear_registers import Mode, TorqueEnable, force_gain_scale
from .drivers.bear_bus import BearBus, ChainReading
from .drivers.transport import TransportError, TransportFactory

__all__ = ["BearChainBackend", "ActuatorGoals", "BEAR_MODE", "command_to_goals",
           "actuator_position_limits", "safety_limits", "robot_safety_limits", "flag_names",
           "READ_REGISTERS", "WRITE_REGISTERS", "CONFIG_REGISTERS", "CONFIG_REPEATS",
           "PROGRAMMING_PATIENCE_S"]

READ_REGISTERS = ("present_position", "present_velocity", "present_iq")
WRITE_REGISTERS = ("goal_position", "goal_velocity", "goal_iq")
"""Bulk exchange of every cycle: three reads, three writes per actuator."""
CONFIG_REGISTERS = ("mode", "p_gain_force", "d_gain_force")
"""Config registers a command may change; staged to ride along with the next cycles."""
CONFIG_REPEATS = 3
"""Writes get no reply: a changed mode or gain rides along with this many cycles."""
PROGRAMMING_PATIENCE_S = 2.0
"""How long a read-back while programming the actuators (start-up, after a replug) is retried
before the chain counts as not answering: when every process of the graph starts at once, the
replies of a healthy chain came tens of ms late in hardware-in-the-loop runs on 2 cores."""

_ARMED_FAULT_FLAGS = int(ErrorFlags.WATCHDOG)
_ALWAYS_FAULT_FLAGS = int(FAULT_FLAGS & ~ErrorFlags.WATCHDOG)
_WARNING_FLAGS = int(ErrorFlags.COMMUNICATION | ErrorFlags.OVERHEAT)
_ON = int(TorqueEnable.ON)
_OFF = int(TorqueEnable.OFF)
_DAMPING = int(TorqueEnable.DAMPING)


_TE_MEANING = {_OFF: "off (power cycled?)", int(TorqueEnable.CRITICAL_ERROR): "critical error",
               _DAMPING: "damping (e-stop pin or BEAR watchdog)"}


def flag_names(bits: int) -> str:
    """``"watchdog, hardware"`` for the set bits of an error byte."""
    return ", ".join(f.name.lower() for f in ErrorFlags if f and int(f) & bits)


class BearChainBackend:
    """One limb chain of BEAR actuators (see the module docstring).

    Args:
        config: the chain's validated configuration.
        transport_factory: passed to the :class:`BearBus` (default pyserial).
        clock: monotonic seconds.

    Not thread-safe: one loop thread calls everything except the read-only properties.
    """

    def __init__(self, config: ChainConfig, *, transport_factory: TransportFactory | None = None,
                 clock: Callable[[], float] = time.monotonic):
        self.config = config
        self.joint_names = config.joint_names
        self._clock = clock
        self.bus = BearBus(config.port, config.actuator_ids, baudrate=config.baudrate,
                           read_registers=READ_REGISTERS, write_registers=WRITE_REGISTERS,
                           reply_timeout_s=config.reply_timeout_s, retries=config.retries,
                           lost_after_cycles=config.lost_after_cycles,
                           watchdog_timeout_s=config.watchdog_timeout_s,
                           transport_factory=transport_factory, clock=clock)
        n = len(config.joints)
        self._n = n
        self._polarity = tuple(float(j.polarity) for j in config.joints)
        self._offset = tuple(j.offset_rad for j in config.joints)
        self._pol_np = np.array(self._polarity)
        self._off_np = np.array(self._offset)
        self._kt = config.torque_constant_nm_per_a
        self._gain_per_nm = force_gain_scale(config.force_gain_unit, self._kt)
        self._status_period_s = 1.0 / config.status_rate_hz
        # the torque_enable write and its read-back may cross; judge only after this long
        self._te_grace_s = max(0.02, 3.0 * self._status_period_s)
        self._status_index = {name: k for k, name in enumerate(config.status_registers)}

        self.enabled = False
        self.estopped = False
        self.latched_fault: str | None = None
        """The fault that last disabled the chain (kept until a successful enable)."""
        self.fault_events = 0
        self._faults: tuple[str, ...] = ()
        self._started = False
        self._needs_setup = False
        self._setup_error: str | None = None
        self._next_setup_s = 0.0
        self._was_connected = False
        self._last_reading: ChainReading | None = None
        self._last_fresh_s = [0.0] * n
        self._te_sent = [int(TorqueEnable.DAMPING)] * n
        self._te_sent_at = [0.0] * n
        self._te_observed: list[int | None] = [None] * n
        self._te_observed_at = [0.0] * n
        self._te_resends = 0
        self._status_values: list[tuple | None] = [None] * n
        self._next_poll_s = 0.0
        self._staged_config: tuple | None = None
        self._bear_mode = tuple([int(Mode.FORCE)] * n)
        self._applied = JointCommandArrays.damping(n)
        self._damping_command = JointCommandArrays.damping(n)  # read only, never mutated
        self._q_act: tuple[float, ...] = (0.0,) * n
        self._qd_act: tuple[float, ...] = (0.0,) * n
        self._iq: tuple[float, ...] = (0.0,) * n
        self._joint_cache: tuple | None = None
        self._errors = [0] * n
        self.cycles = 0
        self.polls = 0

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> None:
        """Open the port, program the actuators (damping, limits, watchdog), read them once.

        Raises:
            PortUnavailableError: the port does not exist (names it).
            BearError: an actuator does not answer or a setting did not stick (names it).
        """
        give_up = self._clock() + PROGRAMMING_PATIENCE_S
        while True:
            try:
                self.bus.open()  # also programs and verifies the BEAR watchdog
                break
            except BearTimeoutError:
                if self._clock() > give_up:
                    raise
        self._program_actuators()
        now = self._clock()
        self._last_fresh_s = [now] * self._n
        self._was_connected = True
        self._started = True
        self._exchange(self._damping_goals(), now)

    def stop(self) -> None:
        """Damp every actuator and close the port (never raises)."""
        if self._started:
            self.damp()
        self.bus.close()
        self._started = False

    def _program_actuators(self) -> None:
        """Damping first, then per actuator: current limit, position limits, a benign mode
        (direct force, zero gains); written and read back."""
        self.bus.write_all({"torque_enable": int(TorqueEnable.DAMPING)})
        for joint in self.config.joints:
            lo, hi = actuator_position_limits(joint.polarity, joint.offset_rad,
                                              joint.position_min_rad, joint.position_max_rad)
            values = {"limit_i_max": self.config.max_current_a, "limit_position_min": lo,
                      "limit_position_max": hi, "mode": int(Mode.FORCE),
                      "p_gain_force": 0.0, "d_gain_force": 0.0}
            self.bus.write(joint.actuator_id, values, "config")
            got = self._read_patiently(joint.actuator_id, list(values), "config")
            for (name, want), have in zip(values.items(), got):
                if not math.isclose(float(want), float(have), rel_tol=1e-6, abs_tol=1e-6):
                    raise NabiError(f"{self.config.port}: actuator {joint.actuator_id} "
                                    f"({joint.name}) config {name} reads {have!r} after "
                                    f"writing {want!r}")
        self.bus.write_all({"torque_enable": int(TorqueEnable.DAMPING)})
        now = self._clock()
        self._te_sent = [int(TorqueEnable.DAMPING)] * self._n
        self._te_sent_at = [now] * self._n
        self._bear_mode = tuple([int(Mode.FORCE)] * self._n)
        self._staged_config = (self._bear_mode, (0.0,) * self._n, (0.0,) * self._n)

    def _read_patiently(self, actuator_id: int, names: list[str], bank: str) -> tuple:
        """A register read outside the 1 kHz loop (start-up, re-programming after a replug),
        retried for PROGRAMMING_PATIENCE_S; a port that is gone still fails at once."""
        give_up = self._clock() + PROGRAMMING_PATIENCE_S
        while True:
            try:
                return self.bus.read(actuator_id, names, bank)
            except BearTimeoutError:
                if self._clock() > give_up:
                    raise

    # ------------------------------------------------------------------ safety state

    def faults(self) -> tuple[str, ...]:
        """Every fault present now (empty when healthy)."""
        return self._faults

    def error(self) -> str | None:
        """The present faults in one line, or None."""
        return "; ".join(self._faults) if self._faults else None

    def enable(self) -> tuple[bool, str]:
        """Arm the chain (also clears an e-stop). Refused while a fault is present."""
        if not self._started:
            return False, f"{self.config.name}: not started"
        if self._faults:
            return False, f"{self.config.name}: cannot enable: {self.error()}"
        self.enabled = True
        self.estopped = False
        self.latched_fault = None
        return True, f"{self.config.name}: enabled; commands are applied"

    def disable(self) -> None:
        """Disarm: every actuator to damping (not a fault)."""
        self.enabled = False
        self.damp()

    def estop(self) -> None:
        """The BEAR e-stop (torque_enable := 3, repeated and broadcast) and disarm."""
        self.enabled = False
        self.estopped = True
        self.bus.estop()
        now = self._clock()
        self._te_sent = [int(TorqueEnable.DAMPING)] * self._n
        self._te_sent_at = [now] * self._n

    def damp(self) -> None:
        """Every actuator to damping now (torque_enable := 3); never raises."""
        self._sync_torque_enable((int(TorqueEnable.DAMPING),) * self._n, self._clock(),
                                 force=True)

    # ------------------------------------------------------------------ the cycle

    def read(self) -> JointMeasurements:
        """What the last exchange brought, in joint units ((3,) arrays, chain order)."""
        p, n = self._pol_np, self._n
        status = self._status_values

        def status_column(name: str) -> np.ndarray:
            k = self._status_index.get(name)
            if k is None:
                return np.full(n, np.nan)
            return np.array([math.nan if s is None else float(s[k]) for s in status])

        te = np.array([self._te_sent[i] if self._te_observed[i] is None
                       else self._te_observed[i] for i in range(n)], dtype=np.uint8)
        mode = self._applied.mode.copy()
        mode[te == TorqueEnable.DAMPING] = MODE_DAMPING
        errors = np.array(self._errors, dtype=np.uint32) & 0x7F
        q, qd, tau = self._joint_state()
        return JointMeasurements(
            stamp_s=self._last_reading.stamp_s if self._last_reading is not None else 0.0,
            position_rad=q.copy(), velocity_rad_s=qd.copy(), torque_nm=tau.copy(),
            current_a=p * np.array(self._iq),
            torque_enable=te, mode=mode,
            bus_voltage_v=status_column("input_voltage"),
            winding_temperature_c=status_column("winding_temperature"),
            powerstage_temperature_c=status_column("powerstage_temperature"),
            ic_temperature_c=status_column("ic_temperature"),
            error_bits=errors & np.uint32(int(FAULT_FLAGS)),
            warning_bits=errors & np.uint32(_WARNING_FLAGS))

    def _joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(3,) joint position [rad], velocity [rad/s], torque [N m] of the last exchange."""
        cache = self._joint_cache
        if cache is None:
            p = self._pol_np
            cache = (p * (np.array(self._q_act) - self._off_np), p * np.array(self._qd_act),
                     (p * self._kt) * np.array(self._iq))
            self._joint_cache = cache
        return cache

    def joint_position_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """(3,) joint positions [rad] and velocities [rad/s] of the last exchange (cheap)."""
        q, qd, _ = self._joint_state()
        return q, qd

    def joint_torque(self) -> np.ndarray:
        """(3,) joint torque [N m] = polarity K_T iq of the last exchange."""
        return self._joint_state()[2]

    @property
    def connected(self) -> bool:
        return self.bus.connected

    @property
    def last_reading(self) -> ChainReading | None:
        return self._last_reading

    @property
    def all_fresh(self) -> bool:
        """Whether the last exchange brought a valid reply from every actuator."""
        r = self._last_reading
        return r is not None and r.connected and all(r.fresh)

    def apply(self, command: JointCommandArrays) -> JointCommandArrays:
        """One bus exchange with ``command`` ((3,) arrays, chain order, already through
        make_safe); returns what was applied. While disabled, or faulted, every joint damps."""
        now = self._clock()
        if self._needs_setup and now >= self._next_setup_s:
            self._redo_setup(now)
        if not self.enabled:
            command = self._damping_command
        goals, applied = command_to_goals(command, self._polarity, self._offset, self._kt,
                                          self.config.max_current_a, self._q_act,
                                          self._bear_mode, self._gain_per_nm)
        staged = (goals.bear_mode, goals.p_gain_force_a_per_rad, goals.d_gain_force_a_s_per_rad)
        if staged != self._staged_config:
            self.bus.set_gains({"mode": list(goals.bear_mode),
                                "p_gain_force": list(goals.p_gain_force_a_per_rad),
                                "d_gain_force": list(goals.d_gain_force_a_s_per_rad)},
                               repeats=CONFIG_REPEATS)
            self._staged_config = staged
            self._bear_mode = goals.bear_mode
        self._sync_torque_enable(goals.torque_enable, now)
        self._exchange(goals, now)
        self._applied = applied
        if now >= self._next_poll_s:
            self._next_poll_s = now + self._status_period_s
            self._poll(now)
        self._evaluate(now)
        if self._faults and self.enabled:
            self.enabled = False
            self.latched_fault = self.error()
            self.fault_events += 1
            self.damp()
            self._applied = JointCommandArrays.damping(self._n)
        return self._applied

    def _damping_goals(self) -> ActuatorGoals:
        goals, _ = command_to_goals(self._damping_command, self._polarity,
                                    self._offset, self._kt, self.config.max_current_a,
                                    self._q_act, self._bear_mode)
        return goals

    def _exchange(self, goals: ActuatorGoals, now: float) -> None:
        reading = self.bus.cycle(goals.goal_position_rad, goals.goal_velocity_rad_s,
                                 goals.goal_iq_a)
        self.cycles += 1
        self._last_reading = reading
        if reading.connected and not self._was_connected:
            # the port came back: the actuators may have been power-cycled meanwhile
            self._needs_setup = True
            self._next_setup_s = now
        self._was_connected = reading.connected
        if not reading.connected:
            return
        self._q_act, self._qd_act, self._iq = reading.values  # READ_REGISTERS order
        self._joint_cache = None
        fresh = reading.fresh
        for i in range(self._n):
            if fresh[i]:
                self._last_fresh_s[i] = now
                self._errors[i] = reading.error_bytes[i]

    def _redo_setup(self, now: float) -> None:
        try:
            self._program_actuators()
        except (NabiError, ValueError) as exc:
            self._setup_error = f"re-programming after reconnection failed: {exc}"
            self._next_setup_s = now + max(0.1, self._status_period_s)
            return
        self._needs_setup = False
        self._setup_error = None
        self._te_observed = [None] * self._n

    def _write_torque_enable(self, i: int, value: int, now: float) -> None:
        try:
            self.bus.write(self.config.joints[i].actuator_id, {"torque_enable": value})
        except TransportError:
            pass  # the port is gone: counted by the bus, a fault of the next evaluation
        self._te_sent[i] = value
        self._te_sent_at[i] = now

    def _sync_torque_enable(self, wanted: tuple[int, ...], now: float,
                            force: bool = False) -> None:
        """Bring torque_enable to ``wanted``. Leaving damping takes two steps a cycle apart --
        OFF (clears the latch), then ON -- so that the mode and gains staged with the command
        reach the actuator before its torque does."""
        damping, on, off = _DAMPING, _ON, _OFF
        for i, want in enumerate(wanted):
            sent = self._te_sent[i]
            if want == sent and not force:
                continue
            if want == damping:
                self._write_torque_enable(i, damping, now)
            elif sent == off:
                self._write_torque_enable(i, on, now)
            else:
                self._write_torque_enable(i, off, now)

    def _poll(self, now: float) -> None:
        """The slow status read; reconciles torque_enable with what was sent."""
        values = self.bus.poll(self.config.status_registers)
        self.polls += 1
        k_te = self._status_index["torque_enable"]
        damping = int(TorqueEnable.DAMPING)
        for i, joint in enumerate(self.config.joints):
            v = values.get(joint.actuator_id)
            if v is None:
                continue
            self._status_values[i] = v
            te = int(v[k_te])
            self._te_observed[i] = te
            self._te_observed_at[i] = now
            if self._te_sent[i] == damping and te != damping \
                    and now - self._te_sent_at[i] > self._te_grace_s:
                self._te_resends += 1  # a damping write that did not take: send it again
                self._write_torque_enable(i, damping, now)

    def _evaluate(self, now: float) -> None:
        """Every fault present now (runs every cycle: no allocation when all is well)."""
        faults: list[str] | None = None
        r = self._last_reading
        if r is None or not r.connected:
            why = f": {r.fault}" if r is not None and r.fault is not None else ""
            faults = [f"port {self.config.port} disconnected{why}"]
        if self._needs_setup:
            faults = (faults or []) + [self._setup_error
                                       or "re-programming the actuators after reconnection"]
        timeout = self.config.measurement_timeout_s
        armed = self.enabled
        grace = self._te_grace_s
        for i in range(self._n):
            silent = now - self._last_fresh_s[i]
            e = self._errors[i] & 0x7F
            bad = e & _ALWAYS_FAULT_FLAGS
            settled = armed and self._te_sent[i] == _ON and now - self._te_sent_at[i] > grace
            te = self._te_observed[i]
            # only a read-back taken after the last write says what the actuator did with it
            te_wrong = settled and te is not None and te != _ON \
                and self._te_observed_at[i] > self._te_sent_at[i]
            if settled:
                bad |= e & _ARMED_FAULT_FLAGS
            if silent <= timeout and not bad and not te_wrong:
                continue
            joint = self.config.joints[i]
            who = f"actuator {joint.actuator_id} ({joint.name})"
            faults = faults or []
            if silent > timeout:
                faults.append(f"{who} silent for {silent * 1e3:.0f} ms")
            if bad:
                faults.append(f"{who} error flags: {flag_names(bad)}")
            if te_wrong:
                faults.append(f"{who} torque_enable reads {te}, "
                              f"{_TE_MEANING.get(te, 'unknown')}, while armed")
        self._faults = tuple(faults) if faults else ()

    # ------------------------------------------------------------------ reporting

    def statistics(self) -> dict[str, object]:
        """Counters for diagnostics (the bus's and this backend's)."""
        s = self.bus.statistics()
        out: dict[str, object] = {
            "cycles": s.cycles, "complete_cycles": s.complete_cycles, "timeouts": s.timeouts,
            "checksum_errors": s.checksum_errors, "length_errors": s.length_errors,
            "id_errors": s.id_errors, "truncated": s.truncated,
            "garbage_bytes": s.garbage_bytes, "status_byte_errors": s.status_byte_errors,
            "retries": s.retries, "disconnects": s.disconnects, "reconnects": s.reconnects,
            "reconnect_failures": s.reconnect_failures, "late_writes": s.late_writes,
            "latency_p50_us": None if s.latency_p50_s is None else round(s.latency_p50_s * 1e6),
            "latency_p99_us": None if s.latency_p99_s is None else round(s.latency_p99_s * 1e6),
            "polls": self.polls, "torque_enable_resends": self._te_resends,
            "fault_events": self.fault_events,
        }
        for aid, misses in s.per_actuator_misses.items():
            out[f"actuator_{aid}_missed_cycles"] = misses
        return out

    def warnings(self) -> tuple[str, ...]:
        """Warning flags in the last replies (communication, overheat): counted, not faults."""
        out = []
        for i, joint in enumerate(self.config.joints):
            bits = self._errors[i] & _WARNING_FLAGS
            if bits:
                out.append(f"actuator {joint.actuator_id} ({joint.name}) warning: "
                           f"{flag_names(bits)}")
        return tuple(out)
