"""The hardware configuration (``config/hardware.yaml``), loaded and validated into dataclasses.

Plain Python (no rclpy): the nodes, ``scripts/nabi robot`` (which checks the ports before
starting anything) and the tests read the same file through :func:`load_hardware_config`.
Every problem raises :class:`~nabi_model.errors.ConfigError` naming the dotted key
(``chains.front.ids``, ``bear.max_current_a``, ``imu.rate_hz``); unknown keys are errors too, so
a typo never silently falls back to a default.

The ``bear`` section holds what both limb chains share; a chain section may override any of
its keys (the error then names ``chains.<chain>.<key>``). Joint mapping, per actuator::

    q_joint = polarity * (q_actuator - offset_rad)         (rad)
    qd_joint = polarity * qd_actuator                      (rad/s)
    tau_joint = polarity * K_T * iq                        (N m, K_T = torque_constant_nm_per_a)
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from nabi_model.errors import ConfigError
from nabi_model.names import JOINTS_PER_LEG, LEG_NAMES, leg_joint_names

DEFAULT_STATUS_REGISTERS = ("torque_enable", "input_voltage", "winding_temperature",
                            "powerstage_temperature", "ic_temperature")


@dataclass(frozen=True)
class JointMap:
    """One joint of a chain and the actuator that drives it."""

    name: str
    actuator_id: int
    polarity: int
    """+1 or -1: the sign between joint and actuator angle."""
    offset_rad: float
    """Actuator angle at joint angle zero."""
    position_min_rad: float
    position_max_rad: float
    """Joint-frame limits (-inf/inf for a continuous joint)."""


@dataclass(frozen=True)
class ChainConfig:
    """One limb chain: a BEAR bus with one leg's three actuators (hip yaw, hip pitch, knee)."""

    name: str
    port: str
    baudrate: int
    joints: tuple[JointMap, ...]
    reply_timeout_s: float
    retries: int
    lost_after_cycles: int
    watchdog_timeout_s: float
    torque_constant_nm_per_a: float
    force_gain_unit: str
    """How the actuators read the direct-force gains (core.bear_registers.FORCE_GAIN_UNITS)."""
    max_current_a: float
    max_torque_nm: float
    max_kp_nm_per_rad: float
    max_kd_nm_s_per_rad: float
    max_velocity_rad_s: float
    command_timeout_s: float
    measurement_timeout_s: float
    max_cycle_rate_hz: float
    command_wait_s: float
    """0: cycle on the max_cycle_rate_hz schedule. > 0: after a cycle, wait for the next joint
    command (at most this long from the cycle's start) and cycle as soon as it is there, never
    sooner than 1/max_cycle_rate_hz after the last start: each command goes out as it arrives
    and both chains cycle on the same command, instead of waiting for free-running schedules."""
    publish_rate_hz: float
    status_rate_hz: float
    diagnostics_rate_hz: float
    status_registers: tuple[str, ...]

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def actuator_ids(self) -> tuple[int, ...]:
        return tuple(j.actuator_id for j in self.joints)


@dataclass(frozen=True)
class MergeConfig:
    """How the two chains' halves become one ``joint_states`` view."""

    merged_by: str
    """The chain whose manager publishes the combined joint_states and actuator_status."""
    max_skew_s: float
    """Largest stamp difference between the halves of one combined joint_states."""
    status_max_skew_s: float
    """The same for actuator_status (published at the slower status rate)."""


@dataclass(frozen=True)
class ImuConfig:
    port: str
    baudrate: int
    rate_hz: float
    frame_id: str
    read_timeout_s: float
    stale_after_s: float
    orientation_stddev_rad: tuple[float, float, float]
    angular_velocity_stddev_rad_s: float
    linear_acceleration_stddev_m_s2: float
    diagnostics_rate_hz: float


@dataclass(frozen=True)
class HardwareConfig:
    chains: dict[str, ChainConfig]
    """By leg name, in LEG_NAMES order."""
    joint_states: MergeConfig
    imu: ImuConfig
    source: str = ""

    def ports(self) -> dict[str, str]:
        """Every serial port the robot needs, by what uses it (``bear front``, ``imu``)."""
        out = {f"BEAR {name} chain": c.port for name, c in self.chains.items()}
        out["VN-100 IMU"] = self.imu.port
        return out


# ------------------------------------------------------------------------ loading


def default_config_path() -> Path:
    """``hardware.yaml`` beside the sources (development), else the installed share copy.

    Raises:
        ConfigError: neither exists.
    """
    here = Path(__file__).resolve().parents[1] / "config" / "hardware.yaml"
    if here.is_file():
        return here
    try:
        from ament_index_python.packages import (PackageNotFoundError,
                                                 get_package_share_directory)
        try:
            share = Path(get_package_share_directory("nabi_hw")) / "config" / "hardware.yaml"
        except PackageNotFoundError:
            share = None
    except ImportError:
        share = None
    if share is not None and share.is_file():
        return share
    raise ConfigError("config_file", "no hardware.yaml found beside the sources or in "
                                     "share/nabi_hw/config; pass one explicitly")


def load_hardware_config(path: str | os.PathLike | None = None) -> HardwareConfig:
    """Read and validate a hardware YAML file (default: :func:`default_config_path`).

    Raises:
        ConfigError: unreadable file, bad YAML, or a bad key (named).
    """
    import yaml

    path = Path(path) if path else default_config_path()
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError("config_file", f"cannot read {path}: {exc.strerror or exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError("config_file", f"{path} is not valid YAML: {exc}") from None
    return parse_hardware_config(data, str(path))


def parse_hardware_config(data: Any, source: str = "") -> HardwareConfig:
    """Validate the parsed YAML document (a mapping) into a :class:`HardwareConfig`."""
    root = _Section(data, "", source)
    root.only("bear", "chains", "joint_states", "imu")
    bear = root.section("bear")
    chains_section = root.section("chains")
    chains_section.only(*LEG_NAMES)
    chains = {leg: _chain(leg, bear, chains_section.section(leg)) for leg in LEG_NAMES}
    merge = root.section("joint_states")
    merge.only("merged_by", "max_skew_s", "status_max_skew_s")
    merged_by = merge.choice("merged_by", LEG_NAMES)
    joint_states = MergeConfig(merged_by, merge.positive("max_skew_s", maximum=1.0),
                               merge.positive("status_max_skew_s", maximum=10.0))
    imu = _imu(root.section("imu"))
    return HardwareConfig(chains, joint_states, imu, source)


_BEAR_KEYS = ("baudrate", "reply_timeout_s", "retries", "lost_after_cycles",
              "watchdog_timeout_s", "torque_constant_nm_per_a", "force_gain_unit", "max_current_a", "max_torque_nm",
              "max_kp_nm_per_rad", "max_kd_nm_s_per_rad", "max_velocity_rad_s",
              "position_limits_rad", "command_timeout_s", "measurement_timeout_s",
              "max_cycle_rate_hz", "command_wait_s", "publish_rate_hz", "status_rate_hz",
              "diagnostics_rate_hz", "status_registers")
_CHAIN_KEYS = ("port", "ids", "polarity", "offsets_rad")


def _chain(leg: str, bear: "_Section", own: "_Section") -> ChainConfig:
    bear.only(*_BEAR_KEYS)
    own.only(*_CHAIN_KEYS, *_BEAR_KEYS)
    # a chain's own value wins over the shared one; errors name where the value came from
    merged = _Merged(own, bear)
    n = len(JOINTS_PER_LEG)
    ids = own.int_list("ids", n, 0, 252)
    if len(set(ids)) != n:
        raise ConfigError(own.key("ids"), f"actuator IDs must differ, got {ids}")
    polarity = own.int_list("polarity", n, -1, 1)
    if any(p not in (-1, 1) for p in polarity):
        raise ConfigError(own.key("polarity"), f"each polarity must be 1 or -1, got {polarity}")
    offsets = own.float_list("offsets_rad", n, -8 * math.pi, 8 * math.pi)
    limits_section = merged.section("position_limits_rad")
    limits_section.only(*JOINTS_PER_LEG)
    joints = []
    for k, (joint, name) in enumerate(zip(JOINTS_PER_LEG, leg_joint_names(leg))):
        lo, hi = limits_section.limit_pair(joint)
        joints.append(JointMap(name, ids[k], polarity[k], offsets[k], lo, hi))
    registers = merged.str_list("status_registers")
    if "torque_enable" not in registers:
        raise ConfigError(merged.key("status_registers"),
                          "must include torque_enable (the damping/e-stop state is read back)")
    if len(registers) > 15:
        raise ConfigError(merged.key("status_registers"), "at most 15 registers (bulk read)")
    from .core.bear_registers import FORCE_GAIN_UNITS, default_register_table
    table = default_register_table()
    for r in registers:
        try:
            table.status(r)
        except KeyError:
            raise ConfigError(merged.key("status_registers"),
                              f"{r!r} is not a BEAR status register") from None
    current = merged.positive("max_current_a", maximum=100.0)
    return ChainConfig(
        name=leg, port=own.string("port"), baudrate=merged.integer("baudrate", 9600, 12_000_000),
        joints=tuple(joints),
        reply_timeout_s=merged.positive("reply_timeout_s", maximum=1.0),
        retries=merged.integer("retries", 0, 10),
        lost_after_cycles=merged.integer("lost_after_cycles", 1, 1000),
        watchdog_timeout_s=merged.number("watchdog_timeout_s", 0.0, 10.0),
        torque_constant_nm_per_a=merged.positive("torque_constant_nm_per_a", maximum=10.0),
        force_gain_unit=merged.choice("force_gain_unit", FORCE_GAIN_UNITS),
        max_current_a=current,
        max_torque_nm=merged.positive("max_torque_nm", maximum=32.0),
        max_kp_nm_per_rad=merged.positive("max_kp_nm_per_rad", maximum=1e4),
        max_kd_nm_s_per_rad=merged.positive("max_kd_nm_s_per_rad", maximum=1e3),
        max_velocity_rad_s=merged.positive("max_velocity_rad_s", maximum=1e3),
        command_timeout_s=merged.positive("command_timeout_s", maximum=10.0),
        measurement_timeout_s=merged.positive("measurement_timeout_s", maximum=10.0),
        max_cycle_rate_hz=merged.number("max_cycle_rate_hz", 0.0, 1e5),
        command_wait_s=merged.number("command_wait_s", 0.0, 1.0) if merged.has("command_wait_s") else 0.0,
        publish_rate_hz=merged.positive("publish_rate_hz", maximum=1e4),
        status_rate_hz=merged.positive("status_rate_hz", maximum=1e4),
        diagnostics_rate_hz=merged.positive("diagnostics_rate_hz", maximum=100.0),
        status_registers=tuple(registers))


def _imu(s: "_Section") -> ImuConfig:
    s.only("port", "baudrate", "rate_hz", "frame_id", "read_timeout_s", "stale_after_s",
           "orientation_stddev_rad", "angular_velocity_stddev_rad_s",
           "linear_acceleration_stddev_m_s2", "diagnostics_rate_hz")
    from .core.vn100_output import STANDARD_BAUDS
    baud = s.integer("baudrate", 9600, 921600)
    if baud not in STANDARD_BAUDS:
        raise ConfigError(s.key("baudrate"), f"{baud} is not a VN-100 rate {STANDARD_BAUDS}")
    rate = s.positive("rate_hz", maximum=800.0)
    if rate not in (400.0, 800.0):
        raise ConfigError(s.key("rate_hz"), f"{rate} is not 400 or 800 (800 Hz / divisor)")
    orientation = tuple(s.float_list("orientation_stddev_rad", 3, 0.0, math.pi))
    return ImuConfig(
        port=s.string("port"), baudrate=baud, rate_hz=rate, frame_id=s.string("frame_id"),
        read_timeout_s=s.positive("read_timeout_s", maximum=1.0),
        stale_after_s=s.positive("stale_after_s", maximum=60.0),
        orientation_stddev_rad=orientation,  # type: ignore[arg-type]
        angular_velocity_stddev_rad_s=s.number("angular_velocity_stddev_rad_s", 0.0, 10.0),
        linear_acceleration_stddev_m_s2=s.number("linear_acceleration_stddev_m_s2", 0.0, 100.0),
        diagnostics_rate_hz=s.positive("diagnostics_rate_hz", maximum=100.0))


# ------------------------------------------------------------------------ typed access


class _Section:
    """A mapping of the YAML document at a dotted key, with typed, range-checked getters."""

    def __init__(self, data: Any, prefix: str, source: str = ""):
        if not isinstance(data, Mapping):
            where = f" in {source}" if source and not prefix else ""
            raise ConfigError(prefix or "(document)",
                              f"must be a mapping of keys{where}, got {type(data).__name__}")
        self.data = data
        self.prefix = prefix
        self.source = source

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def has(self, name: str) -> bool:
        return name in self.data

    def only(self, *names: str) -> None:
        for k in self.data:
            if k not in names:
                raise ConfigError(self.key(str(k)), f"unknown key; expected one of {names}")

    def get(self, name: str) -> Any:
        if name not in self.data:
            raise ConfigError(self.key(name), "missing")
        return self.data[name]

    def section(self, name: str) -> "_Section":
        return _Section(self.get(name), self.key(name), self.source)

    def number(self, name: str, minimum: float, maximum: float) -> float:
        v = self.get(name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(self.key(name), f"must be a finite number, got {v!r}")
        if not minimum <= v <= maximum:
            raise ConfigError(self.key(name), f"{v} outside [{minimum}, {maximum}]")
        return float(v)

    def positive(self, name: str, maximum: float) -> float:
        v = self.number(name, 0.0, maximum)
        if v <= 0:
            raise ConfigError(self.key(name), f"must be > 0, got {v}")
        return v

    def integer(self, name: str, minimum: int, maximum: int) -> int:
        v = self.get(name)
        if isinstance(v, bool) or not isinstance(v, int):
            raise ConfigError(self.key(name), f"must be an integer, got {v!r}")
        if not minimum <= v <= maximum:
            raise ConfigError(self.key(name), f"{v} outside [{minimum}, {maximum}]")
        return v

    def string(self, name: str) -> str:
        v = self.get(name)
        if not isinstance(v, str) or not v.strip():
            raise ConfigError(self.key(name), f"must be a non-empty string, got {v!r}")
        return v

    def choice(self, name: str, choices: tuple[str, ...]) -> str:
        v = self.get(name)
        if v not in choices:
            raise ConfigError(self.key(name), f"{v!r} is not one of {choices}")
        return v

    def _list(self, name: str, n: int | None) -> list:
        v = self.get(name)
        if not isinstance(v, list):
            raise ConfigError(self.key(name), f"must be a list, got {v!r}")
        if n is not None and len(v) != n:
            what = "actuator IDs" if name == "ids" else "values"
            raise ConfigError(self.key(name), f"must list {n} {what} "
                                              f"({', '.join(JOINTS_PER_LEG) if n == 3 else ''}), "
                                              f"got {len(v)}: {v}")
        return v

    def int_list(self, name: str, n: int, minimum: int, maximum: int) -> list[int]:
        v = self._list(name, n)
        for x in v:
            if isinstance(x, bool) or not isinstance(x, int) or not minimum <= x <= maximum:
                raise ConfigError(self.key(name), f"entries must be integers in "
                                                  f"[{minimum}, {maximum}], got {v}")
        return list(v)

    def float_list(self, name: str, n: int, minimum: float, maximum: float) -> list[float]:
        v = self._list(name, n)
        for x in v:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) \
                    or not minimum <= x <= maximum:
                raise ConfigError(self.key(name), f"entries must be finite numbers in "
                                                  f"[{minimum:g}, {maximum:g}], got {v}")
        return [float(x) for x in v]

    def str_list(self, name: str) -> list[str]:
        v = self._list(name, None)
        if not v or not all(isinstance(x, str) for x in v):
            raise ConfigError(self.key(name), f"must be a non-empty list of names, got {v}")
        return list(v)

    def limit_pair(self, name: str) -> tuple[float, float]:
        v = self.get(name)
        if v is None:
            return -math.inf, math.inf
        lo, hi = self.float_list(name, 2, -8 * math.pi, 8 * math.pi)
        if not lo < hi:
            raise ConfigError(self.key(name), f"min must be below max, got [{lo}, {hi}]")
        return lo, hi


class _Merged(_Section):
    """A chain's own section over the shared ``bear`` section."""

    def __init__(self, own: _Section, shared: _Section):
        self._own, self._shared = own, shared
        super().__init__(own.data, own.prefix, own.source)

    def _where(self, name: str) -> _Section:
        return self._own if self._own.has(name) else self._shared

    def has(self, name: str) -> bool:
        return self._own.has(name) or self._shared.has(name)

    def key(self, name: str) -> str:
        return self._where(name).key(name)

    def get(self, name: str) -> Any:
        return self._where(name).get(name)

    def section(self, name: str) -> _Section:
        return self._where(name).section(name)
