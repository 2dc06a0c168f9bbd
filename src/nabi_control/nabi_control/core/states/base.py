"""Pieces every state of the trampoline state machine shares (see `nabi_control.core.states`).
No ROS.

`State`, the base of every state; `Context`, what the controller passes to the states besides
the robot; `Stances`, the foot stances resolved from the model's keyframes; the fall-check levels
a state declares (FALLS_*); the minimum-jerk profile of the stand-up and sit-down moves.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from nabi_control.core.config import GaitControllerConfig
from nabi_control.core.virtual_robot import VirtualRobot

FALLS_NONE, FALLS_TILT, FALLS_ALL = 0, 1, 2


@dataclass
class Stances:
    """Foot stances resolved from the model's keyframes and the configuration.

    Each is (x_m, z_m) of the front foot in H at a level body; rest_q_rad the six joint angles
    of the "rest" keyframe (JOINT_NAMES order).
    """
    stand: tuple
    pronk: tuple
    jump: tuple
    rest: tuple
    rest_q_rad: tuple


@dataclass
class Context:
    """What the controller passes to the states besides the robot, refreshed every tick."""
    config: GaitControllerConfig
    stances: Stances
    now_s: float = 0.0
    dt_s: float = 0.001
    cmd_vx_m_s: float = 0.0
    cmd_wz_rad_s: float = 0.0   # the commanded yaw rate (followed by the hopping gaits)
    target: str | None = None
    events: list = field(default_factory=list)  # (name, stamp_s) detected this tick
    cache: dict = field(default_factory=dict)  # per-controller objects states build once

    def event(self, name: str) -> None:
        self.events.append((name, self.now_s))


def min_jerk(s: float) -> tuple[float, float]:
    """Minimum-jerk profile and its derivative (per unit of s) for s in [0, 1]."""
    if s <= 0.0:
        return 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0
    s2 = s * s
    return s2 * s * (10.0 - 15.0 * s + 6.0 * s2), 30.0 * s2 * (1.0 - 2.0 * s + s2)


def _clamp(x: float, bound: float) -> float:
    return bound if x > bound else (-bound if x < -bound else x)



class State:
    """Base of every state. ``gait`` and ``phase`` are reported in the GaitState message."""
    gait = "passive"
    phase = ""
    falls = FALLS_ALL
    fault: str | None = None

    def step(self, robot: VirtualRobot, ctx: Context) -> "State":  # pragma: no cover
        raise NotImplementedError

