"""One emulated BEAR actuator: register banks, error flags, the watchdog and a simple motor
model (:class:`EmulatedActuator`), or registers only with the motor simulated elsewhere
(:class:`PlantActuator`, for hardware in the loop). The chain and the pty are in
:mod:`nabi_hw.emulators.bear`.

Motor model, per actuator (output side of the 10:1 gearbox)::

    di_q/dt   = (i_cmd - i_q) / tau_i                 first-order current loop
    J dw/dt   = K_T i_q - b w                         rotor + load inertia, viscous friction
    dtheta/dt = w

integrated semi-implicitly in steps of at most ``max_step_s``, lazily up to the time of each
packet. ``i_cmd`` by mode and ``torque_enable`` (protocols.md, "Modes"): mode 0 ``goal_iq``;
mode 1 ``k_v (goal_velocity - w)``; mode 2 ``k_p (goal_position - theta) - k_d w``; mode 3
``goal_iq + P_force (goal_position - theta) - D_force w`` (gains in A/rad; with
``force_gain_unit="nm_per_rad"`` they are N m/rad and the spring's current is divided by K_T);
damping (torque_enable 3)
``-k_damp w``; off 0; all clamped to ``limit_i_max``. The emulator's own k_v, k_p, k_d stand in
for the BEAR's cascaded PIDs, whose gains are in firmware units we do not model.

Watchdog: in mode 0 with torque enabled, no write within ``watchdog_timeout`` us sets error bit
3 and switches to damping (torque_enable reads 3). E-stop: torque_enable := 3 does the same;
torque_enable := 0 clears it; torque_enable := 1 is refused while it is latched. A corrupt packet
sets the communication warning (bit 0), reported once.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from ..core.bear_packets import ERROR_BYTE_MARKER, ErrorFlags
from ..core.bear_registers import Mode, RegisterTable, TorqueEnable, force_gain_scale

CONFIG_DEFAULTS = {
    "id": 1, "mode": 0, "baudrate": 8, "homing_offset": 0.0,
    "p_gain_id": 0.001, "i_gain_id": 0.0001, "d_gain_id": 0.0,
    "p_gain_iq": 0.001, "i_gain_iq": 0.0001, "d_gain_iq": 0.0,
    "p_gain_velocity": 0.2, "i_gain_velocity": 0.001, "d_gain_velocity": 0.0,
    "p_gain_position": 0.01, "i_gain_position": 2e-5, "d_gain_position": 0.0,
    "p_gain_force": 0.0, "i_gain_force": 0.0, "d_gain_force": 0.0,
    "limit_acc_max": 5.0, "limit_i_max": 5.0, "limit_velocity_max": 100.0,
    "limit_position_min": -8 * math.pi, "limit_position_max": 8 * math.pi,
    "min_voltage": 6.0, "max_voltage": 40.0, "watchdog_timeout": 0,
    "temp_limit_low": 80.0, "temp_limit_high": 100.0,
}
"""Factory configuration (protocols.md defaults)."""


@dataclass(frozen=True)
class MotorParameters:
    """Emulated actuator physics (output side)."""

    torque_constant_nm_per_a: float = 0.53
    """32 N m peak at 60 A (Table 3.2)."""
    inertia_kg_m2: float = 0.01
    viscous_damping_nm_s_per_rad: float = 0.02
    current_time_constant_s: float = 0.0003
    velocity_gain_a_s_per_rad: float = 1.0
    position_gain_a_per_rad: float = 20.0
    position_damping_a_s_per_rad: float = 1.0
    estop_damping_a_s_per_rad: float = 2.0
    max_step_s: float = 0.0005
    max_integration_s: float = 0.1
    """Longest stretch integrated at once; beyond it the state just waits (bounded CPU)."""
    supply_voltage_v: float = 30.0
    ambient_temperature_c: float = 25.0
    heating_c_per_a2: float = 0.01


_TE_OFF, _TE_ON, _TE_CRITICAL, _TE_DAMPING = (int(TorqueEnable.OFF), int(TorqueEnable.ON),
                                              int(TorqueEnable.CRITICAL_ERROR),
                                              int(TorqueEnable.DAMPING))
_F_WATCHDOG, _F_COMMUNICATION, _F_OVERHEAT, _F_JOINT_LIMIT = (
    int(ErrorFlags.WATCHDOG), int(ErrorFlags.COMMUNICATION), int(ErrorFlags.OVERHEAT),
    int(ErrorFlags.JOINT_LIMIT))
_M_TORQUE, _M_VELOCITY, _M_POSITION = int(Mode.TORQUE), int(Mode.VELOCITY), int(Mode.POSITION)
_U32, _F32 = struct.Struct("<I"), struct.Struct("<f")
"""Plain ints: IntEnum/IntFlag operators cost microseconds each in the emulators' hot path."""


class EmulatedActuator:
    """One BEAR: register banks, error flags, and the motor model."""

    def __init__(self, actuator_id: int, table: RegisterTable, params: MotorParameters,
                 now_s: float, position_rad: float = 0.0, force_gain_unit: str = "a_per_rad"):
        self.id = actuator_id
        # amperes of the direct-force spring per unit of p_gain_force (per rad) and d_gain_force
        self.force_gain_a_per_unit = 1.0 / (force_gain_scale(
            force_gain_unit, params.torque_constant_nm_per_a) * params.torque_constant_nm_per_a)
        self.force_gain_unit = force_gain_unit
        self.table = table
        self.params = params
        self.config: dict[int, float | int] = {}
        for reg in table.bank("config"):
            self.config[reg.address] = CONFIG_DEFAULTS.get(reg.name, 0)
        self.config[table.config("id").address] = actuator_id
        self.flash = dict(self.config)
        self.status: dict[int, float | int] = {r.address: (0 if r.type == "u32" else 0.0)
                                               for r in table.bank("status")}
        self.theta = position_rad
        self.omega = 0.0
        self.iq = 0.0
        self.flags = 0
        self.comm_warning = False
        self.saves = 0
        self.last_update_s = now_s
        self.last_command_s = now_s
        self.writes_received = 0
        a = table.config
        s = table.status
        self._a_mode = a("mode").address
        self._a_wd = a("watchdog_timeout").address
        self._a_imax = a("limit_i_max").address
        self._a_pmin = a("limit_position_min").address
        self._a_pmax = a("limit_position_max").address
        self._a_pf = a("p_gain_force").address
        self._a_df = a("d_gain_force").address
        self._a_tlow = a("temp_limit_low").address
        self._a_te = s("torque_enable").address
        self._a_giq = s("goal_iq").address
        self._a_gvel = s("goal_velocity").address
        self._a_gpos = s("goal_position").address
        self._present = (s("present_id").address, s("present_iq").address,
                         s("present_velocity").address, s("present_position").address)
        self._a_volt = s("input_voltage").address
        self._a_temps = (s("winding_temperature").address, s("powerstage_temperature").address,
                         s("ic_temperature").address)
        self._a_err = s("error_status").address
        self._a_warn = s("warning_status").address
        self._packers: dict[tuple[str, int], struct.Struct] = {}
        self._writable: dict = {}
        self._publish()

    # -------------------------------------------------------------- registers

    def _packer(self, bank: str, address: int) -> struct.Struct:
        key = (bank, address)
        packer = self._packers.get(key)
        if packer is None:
            reg = self.table.at(bank, address)  # type: ignore[arg-type]
            packer = _U32 if reg is None or reg.type == "u32" else _F32
            self._packers[key] = packer
        return packer

    def read_raw(self, bank: str, address: int) -> bytes:
        regs = self.status if bank == "status" else self.config
        value = regs.get(address, 0)
        try:
            return self._packer(bank, address).pack(value)
        except struct.error:
            return b"\x00\x00\x00\x00"

    def write_raw(self, bank: str, address: int, raw: bytes, now_s: float) -> None:
        key = (bank, address)
        reg = self._writable.get(key, False)
        if reg is False:
            reg = self.table.at(bank, address)  # type: ignore[arg-type]
            reg = None if reg is None or reg.read_only else reg
            self._writable[key] = reg
        if reg is None:
            return
        (value,) = (_F32 if reg.type == "f32" else _U32).unpack(raw)
        if reg.type == "f32" and not math.isfinite(value):
            self.comm_warning = True
            return
        if bank == "config":
            if reg.address == self._a_wd:
                value = min(int(value), 10_000_000)
            self.config[address] = value
            return
        self.writes_received += 1
        self.last_command_s = now_s
        if address == self._a_te:
            self._set_torque_enable(int(value))
        else:
            self.status[address] = value

    def _set_torque_enable(self, value: int) -> None:
        current = self.status[self._a_te]
        if value == _TE_DAMPING:
            self.status[self._a_te] = _TE_DAMPING
            self.flags |= _F_WATCHDOG
        elif value == _TE_OFF:
            self.status[self._a_te] = _TE_OFF
            self.flags &= ~_F_WATCHDOG
        elif value == _TE_ON:
            if current != _TE_DAMPING and current != _TE_CRITICAL:
                self.status[self._a_te] = _TE_ON

    def save(self) -> bool:
        if self.status[self._a_te] != _TE_OFF:
            return False
        self.flash = dict(self.config)
        self.saves += 1
        return True

    def error_byte(self) -> int:
        b = ERROR_BYTE_MARKER | (self.flags & 0x7E)
        if self.comm_warning:
            b |= _F_COMMUNICATION
            self.comm_warning = False
        return b

    # -------------------------------------------------------------- dynamics

    def advance(self, now_s: float) -> None:
        """Integrate the motor up to ``now_s`` and apply the watchdog."""
        cfg, st = self.config, self.status
        te = st[self._a_te]
        wd_us = cfg[self._a_wd]
        if (wd_us and te == _TE_ON and cfg[self._a_mode] == _M_TORQUE
                and now_s - self.last_command_s > wd_us * 1e-6):
            trip_s = self.last_command_s + wd_us * 1e-6
            self._integrate(max(self.last_update_s, trip_s))
            st[self._a_te] = _TE_DAMPING
            self.flags |= _F_WATCHDOG
        self._integrate(now_s)
        self._publish()

    def tick(self, now_s: float) -> None:
        """The periodic tick between requests (the motor model and the watchdog)."""
        self.advance(now_s)

    def _current_command(self) -> float:
        p = self.params
        cfg, st = self.config, self.status
        te = st[self._a_te]
        if te == _TE_ON:
            mode = cfg[self._a_mode]
            if mode == _M_TORQUE:
                i = st[self._a_giq]
            elif mode == _M_VELOCITY:
                i = p.velocity_gain_a_s_per_rad * (st[self._a_gvel] - self.omega)
            elif mode == _M_POSITION:
                i = (p.position_gain_a_per_rad * (st[self._a_gpos] - self.theta)
                     - p.position_damping_a_s_per_rad * self.omega)
            else:
                i = st[self._a_giq] + self.force_gain_a_per_unit * (
                    cfg[self._a_pf] * (st[self._a_gpos] - self.theta) - cfg[self._a_df] * self.omega)
        elif te == _TE_DAMPING:
            i = -p.estop_damping_a_s_per_rad * self.omega
        else:
            i = 0.0
        imax = cfg[self._a_imax]
        return max(-imax, min(imax, i))

    def _integrate(self, until_s: float) -> None:
        p = self.params
        dt_total = until_s - self.last_update_s
        if dt_total <= 0:
            return
        self.last_update_s = until_s
        dt_total = min(dt_total, p.max_integration_s)
        steps = max(1, math.ceil(dt_total / p.max_step_s))
        dt = dt_total / steps
        a_i = min(1.0, dt / p.current_time_constant_s)
        inv_j = 1.0 / p.inertia_kg_m2
        for _ in range(steps):
            self.iq += (self._current_command() - self.iq) * a_i
            torque = p.torque_constant_nm_per_a * self.iq - p.viscous_damping_nm_s_per_rad \
                * self.omega
            self.omega += torque * inv_j * dt
            self.theta += self.omega * dt

    def _publish(self) -> None:
        st, cfg, p = self.status, self.config, self.params
        a_id, a_iq, a_vel, a_pos = self._present
        st[a_id] = 0.0
        st[a_iq] = self.iq
        st[a_vel] = self.omega
        st[a_pos] = self.theta
        st[self._a_volt] = p.supply_voltage_v
        heat = p.heating_c_per_a2 * self.iq * self.iq
        t_w = p.ambient_temperature_c + heat
        st[self._a_temps[0]] = t_w
        st[self._a_temps[1]] = p.ambient_temperature_c + 0.5 * heat
        st[self._a_temps[2]] = p.ambient_temperature_c + 5.0
        if t_w > cfg[self._a_tlow]:
            self.flags |= _F_OVERHEAT
        else:
            self.flags &= ~_F_OVERHEAT
        if cfg[self._a_mode] in (_M_VELOCITY, _M_POSITION) and \
                not cfg[self._a_pmin] <= self.theta <= cfg[self._a_pmax]:
            self.flags |= _F_JOINT_LIMIT
        else:
            self.flags &= ~_F_JOINT_LIMIT
        st[self._a_err] = self.flags & 0x7C
        st[self._a_warn] = self.flags & 0x03

    def snapshot(self) -> dict:
        t = self.table
        return {"id": self.id,
                "status": {r.name: self.status.get(r.address) for r in t.bank("status")},
                "config": {r.name: self.config.get(r.address) for r in t.bank("config")},
                "error_flags": self.flags, "saves": self.saves,
                "writes_received": self.writes_received}


class PlantActuator(EmulatedActuator):
    """A BEAR whose registers and protocol are emulated here but whose motor and load are
    simulated elsewhere: the hardware-in-the-loop world (nabi_sim.core.hil_world) steps the
    MuJoCo model with the simulator's actuator law (nabi_sim.core.actuator, one BEAR model for
    ``sim`` and ``hil``), reads :meth:`registers` to know what to evaluate, and hands the
    measured state back through ``measure() -> (position_rad, velocity_rad_s, iq_a)`` (actuator
    frame), which is called whenever the actuator answers."""

    def __init__(self, actuator_id: int, table: RegisterTable, params: MotorParameters,
                 now_s: float, measure, force_gain_unit: str = "a_per_rad"):
        self._measure = measure
        super().__init__(actuator_id, table, params, now_s, 0.0, force_gain_unit)
        self._a_vgoal = table.status("goal_velocity").address

    def _integrate(self, until_s: float) -> None:
        self.last_update_s = max(self.last_update_s, until_s)
        self.theta, self.omega, self.iq = self._measure()

    def tick(self, now_s: float) -> None:
        """The periodic tick between requests: only the watchdog (the registers a request
        reads are brought up to date when it arrives)."""
        cfg, st = self.config, self.status
        wd_us = cfg[self._a_wd]
        if (wd_us and st[self._a_te] == _TE_ON and cfg[self._a_mode] == _M_TORQUE
                and now_s - self.last_command_s > wd_us * 1e-6):
            st[self._a_te] = _TE_DAMPING
            self.flags |= _F_WATCHDOG

    def registers(self) -> tuple[int, int, float, float, float, float, float, float]:
        """What the actuator evaluates: (torque_enable, mode, goal_iq [A], goal_velocity
        [rad/s], goal_position [rad], p_gain_force, d_gain_force (register units), limit_i_max
        [A]), actuator frame."""
        st, cfg = self.status, self.config
        return (int(st[self._a_te]), int(cfg[self._a_mode]), float(st[self._a_giq]),
                float(st[self._a_vgoal]), float(st[self._a_gpos]), float(cfg[self._a_pf]),
                float(cfg[self._a_df]), float(cfg[self._a_imax]))
