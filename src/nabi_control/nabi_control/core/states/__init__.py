"""States of the trampoline finite state machine (dissertation section 3.3.3). No ROS.

Each state is an object whose `step(robot, ctx)` commands the `VirtualRobot` through its standard
methods and returns the state for the next tick: itself, or a new state (the trampoline bounces
to it within the same tick). Which gait to go to next is in ``ctx.target``; every state decides
for itself when it is safe to leave. All forces are the foot forces of eq 3.1 in the heading
frame H (see `virtual_robot`); leg i's stance x is ``robot.mirror[i] * x`` (eqs 5.52-5.53).

States and their phases:

  PassiveState   "passive"  damping            start, after a fault, on request
  StandUpState   "stand"    fold, rise         from rest or a collapsed pose to the stance
  BalanceState   "stand"    balance            double support, eqs 3.2-3.9
  RollRecoveryState "stand" roll_recovery      a sideways recovery step (section 3.4.1)
  HopState       "pronk"    thrust, flight,    in-place pronking (section 3.4.2, Fig 3.8), and
                 "jump"     stance             directional pronking (section 5.4, eqs 5.52-5.60)
  SitState       "sit"      lower, fold,       down to rest, then damping
                            seated

Discrete events (Fig 3.9): liftoff, touchdown, nadir are detected from joint angle, rate and
torque only (through the leg kinematics), never from contact sensing or the simulator's truth.

One state per module: `passive`, `stand_up`, `balance`, `roll_recovery`, `sit`, `hop` (both
pronking gaits; its turning in `hop_turning`); the pieces they share in `base` (State, Context,
Stances, the fall-check levels, min_jerk) and `double_support` (eqs 3.2-3.9). The states hand
over to each other in cycles (balance -> hop -> balance), so each module imports the modules of
the states it hands over to, not their classes. The walking gaits' states live in their own
modules (`nabi_control.core.walking`). Every name other packages and the walking gaits import is
re-exported here.
"""
from __future__ import annotations

from nabi_control.core.states.base import (FALLS_ALL, FALLS_NONE, FALLS_TILT, Context, Stances,
                                           State, min_jerk)
from nabi_control.core.states.double_support import DoubleSupport
from nabi_control.core.states.passive import PassiveState
from nabi_control.core.states.stand_up import StandUpState
from nabi_control.core.states.balance import BalanceState, tipping_over
from nabi_control.core.states.roll_recovery import RollRecoveryState
from nabi_control.core.states.sit import SitState
from nabi_control.core.states.hop_turning import (HOP_FLIGHT_GUESS_S, HOP_PERIOD_GUESS_S,
                                                  TURN_HIP_YAW_LIMIT_RAD, TURN_ROOM_RATE_M_S,
                                                  ground_sweep, limit_turn)
from nabi_control.core.states.hop import HopState, blend_hop

__all__ = [
    "FALLS_ALL", "FALLS_NONE", "FALLS_TILT", "Context", "Stances", "State", "min_jerk",
    "DoubleSupport", "PassiveState", "StandUpState", "BalanceState", "tipping_over",
    "RollRecoveryState", "SitState", "HopState", "blend_hop", "ground_sweep", "limit_turn",
    "HOP_FLIGHT_GUESS_S", "HOP_PERIOD_GUESS_S", "TURN_HIP_YAW_LIMIT_RAD", "TURN_ROOM_RATE_M_S",
]
