"""Entry into the walking gaits from double-support balance. No ROS.

Each walking gait lives in its own module and enters through one state class, constructed as
``cls(robot, ctx)`` from balance at the standing stance; it returns `BalanceState` when the
request changes away from it (after ending its step safely). The modules are imported when a
walk is first requested, so the other gaits do not pay for them; `prepare` lets a module build
its expensive parts then (outside the control loop) instead of in the tick that enters it.
"""
from __future__ import annotations

import importlib

WALK_GAITS = ("walk", "walk_dual_impedance", "walk_zmp")

_ENTRY_STATES = {
    "walk": ("nabi_control.core.vcos", "VcosWalkState"),
    "walk_dual_impedance": ("nabi_control.core.dual_impedance", "DualImpedanceWalkState"),
    "walk_zmp": ("nabi_control.core.zmp_walk", "ZmpWalkState"),
}


def enter_walk(gait: str, robot, ctx):
    """The first state of walking gait ``gait`` (one of WALK_GAITS), built from balance."""
    module, name = _ENTRY_STATES[gait]
    return getattr(importlib.import_module(module), name)(robot, ctx)


def prepare(gait: str, ctx) -> None:
    """Import gait's module and let it build what it needs (its ``prepare(ctx)``, if any)."""
    module = importlib.import_module(_ENTRY_STATES[gait][0])
    hook = getattr(module, "prepare", None)
    if hook is not None:
        hook(ctx)
