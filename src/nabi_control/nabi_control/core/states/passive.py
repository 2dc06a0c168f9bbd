"""The passive state: damping on start, after a fault, on request. No ROS."""
from __future__ import annotations

from nabi_control.core.states import stand_up
from nabi_control.core.states.base import FALLS_NONE, State


class PassiveState(State):
    """Passive damping (the BEAR damping state): on start, after a fault, when asked."""
    gait = "passive"
    phase = "damping"
    falls = FALLS_NONE

    def __init__(self, fault: str | None = None):
        self.fault = fault

    def step(self, robot, ctx):
        if ctx.target == "stand":
            return stand_up.StandUpState(robot, ctx)
        robot.damp()
        return self

