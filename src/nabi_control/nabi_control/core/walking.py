"""Entry into the walking gaits from double-support balance. No ROS.

Each walking gait lives in its own module and enters through one state class, constructed as
``cls(robot, ctx)`` from balance at the standing stance; it returns `BalanceState` when the
request changes away from it (after ending its step safely). The modules are imported when a
walk is first requested, so the other gaits do not pay for them; `prepare` lets a module build
its expensive parts then (outside the control loop) instead of in the tick that enters it.
`cycloid` is the swing-foot shape every walking gait uses (eqs 5.47-5.48).
"""
from __future__ import annotations

import importlib
import math

TWO_PI = 2.0 * math.pi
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


def cycloid(tau: float) -> tuple[float, float, float, float, float, float]:
    """Unit cycloid of eqs 5.47-5.48 in the scaled time tau in [0, 2 pi] (eq 5.49).

    Returns (sx, dsx, ddsx, sz, dszd, ddsz): sx = (tau - sin tau) / (2 pi) from 0 to 1 (the
    horizontal progress), sz = (1 - cos tau) / 2 from 0 up to 1 and back (the lift), and their
    first and second derivatives with respect to tau.
    """
    tau = min(max(tau, 0.0), TWO_PI)
    s, c = math.sin(tau), math.cos(tau)
    return ((tau - s) / TWO_PI, (1.0 - c) / TWO_PI, s / TWO_PI,
            0.5 * (1.0 - c), 0.5 * s, 0.5 * c)
