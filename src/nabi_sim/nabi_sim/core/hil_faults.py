"""The HIL world's scripted faults: the ``KIND[:TARGET]@START[+DURATION]`` grammar
(:class:`FaultEvent`, FAULT_KINDS) and what the actuators' registers said about each
(:class:`FaultRecord`). No ROS. The world that injects and measures them is
nabi_sim.core.hil_world (which still exports these names).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from nabi_model.errors import ConfigError

FAULT_KINDS = ("silent", "stray", "corrupt", "unplug", "imu_unplug", "imu_crc")
"""silent:CHAIN/ID an actuator neither hears nor answers; stray:CHAIN one stray byte before the
replies of every request; corrupt:CHAIN every reply fails its checksum; unplug:CHAIN the chain's
USB adapter is pulled (the port vanishes; the actuators stay powered and keep their registers)
and plugged back after the duration; imu_unplug the VN-100's port vanishes; imu_crc every
VN-100 message fails its CRC."""


@dataclass(frozen=True)
class FaultEvent:
    """One scripted fault: ``kind`` (FAULT_KINDS), ``chain`` (and ``actuator_id`` for silent),
    from ``start_s`` (world time, s after the world started) for ``duration_s`` (0 = for good)."""

    kind: str
    start_s: float
    duration_s: float = 0.0
    chain: str = ""
    actuator_id: int = 0

    @classmethod
    def parse(cls, text: str, chains: Sequence[str]) -> "FaultEvent":
        """``KIND[:TARGET]@START[+DURATION]``, e.g. ``silent:front/2@12+1``, ``unplug:back@20+2``,
        ``imu_crc@15+0.5``. Raises ConfigError naming the text."""
        key = "fault"
        try:
            what, when = text.split("@", 1)
            start, _, duration = when.partition("+")
            start_s, duration_s = float(start), float(duration) if duration else 0.0
        except ValueError:
            raise ConfigError(key, f"{text!r} is not KIND[:TARGET]@START[+DURATION]") from None
        kind, _, target = what.partition(":")
        if kind not in FAULT_KINDS:
            raise ConfigError(key, f"{text!r}: kind {kind!r} is not one of {FAULT_KINDS}")
        if not (math.isfinite(start_s) and start_s >= 0 and math.isfinite(duration_s)
                and duration_s >= 0):
            raise ConfigError(key, f"{text!r}: start and duration must be >= 0 s")
        chain, actuator_id = "", 0
        if kind.startswith("imu"):
            if target:
                raise ConfigError(key, f"{text!r}: {kind} takes no target")
        else:
            chain, _, aid = target.partition("/")
            if chain not in chains:
                raise ConfigError(key, f"{text!r}: chain {chain!r} is not one of {tuple(chains)}")
            if kind == "silent":
                try:
                    actuator_id = int(aid)
                except ValueError:
                    raise ConfigError(key, f"{text!r}: silent needs CHAIN/ID") from None
            elif aid:
                raise ConfigError(key, f"{text!r}: {kind} takes a chain, not an actuator")
        return cls(kind, start_s, duration_s, chain, actuator_id)

    def text(self) -> str:
        target = (f":{self.chain}" + (f"/{self.actuator_id}" if self.kind == "silent" else "")
                  if self.chain else "")
        return f"{self.kind}{target}@{self.start_s:g}" + (f"+{self.duration_s:g}" if self.duration_s else "")


@dataclass
class FaultRecord:
    """What the actuators' registers said about one fault (world time, s)."""

    event: FaultEvent
    began_s: float | None = None
    armed: bool = False
    """Whether an actuator of the chain had torque on when the fault began (if none had, there
    is nothing to damp and the record judges nothing)."""
    ended_s: float | None = None
    reachable_damped_s: float | None = None
    """First instant after the fault began at which every actuator the host could still reach
    read torque_enable other than ON (DAMPING or OFF)."""
    all_damped_s: float | None = None
    """First instant at which every actuator of the chain did -- for a fault that cuts some
    off (silent, unplug), possibly only after they were reachable again."""
    driven_after_damping: bool = False
    """An actuator was ON again after it had been damped while the fault was still present:
    an unsafe re-arm (only an operator may re-arm, and only once the fault is gone)."""
    rearmed_s: float | None = None
    """First instant after the fault ended and the chain was damped at which it was driven
    again (the operator's re-enable)."""
    unreachable_driven_s: float = 0.0
    """For faults that cut actuators off (silent, unplug): how long an unreachable actuator
    went on executing its last command with torque on."""

    def as_dict(self) -> dict:
        e = self.event
        def since(t):
            return None if t is None or self.began_s is None else round(t - self.began_s, 6)
        return {"fault": e.text(), "armed": self.armed, "began_s": self.began_s,
                "ended_s": self.ended_s,
                "reachable_damped_after_s": since(self.reachable_damped_s),
                "damped_after_s": since(self.all_damped_s),
                "driven_after_damping": self.driven_after_damping,
                "rearmed_s": self.rearmed_s, "unreachable_driven_s": self.unreachable_driven_s}
