"""The mechanical cost of transport (eq 6.1) of a sampled step.

    J_CoT = integral_0^t_step |tau . theta_dot| dt / (M g x_step)                    (eq 6.1)

The controllers integrate it themselves (the SLIP-Raibert simulation as a state of the ODE, the
collocation with its Radau quadrature); this is the check from a recorded trajectory, by the
trapezoidal rule on the samples.

Eq 6.1 as printed takes the absolute value of the total power tau . theta_dot ("total"): one
joint's negative work then pays for another's positive work at the same instant, as if the
actuators shared a lossless bus. "per_joint", sum_i |tau_i theta_dot_i|, charges each
actuator's work in either direction, which is what the text around eq 6.1 says ("the energy
consumed by the actuators ... the integral of the absolute mechanical power of the actuators")
and what a motor without energy recovery costs. The trajectory optimiser finds the loophole of
"total": on the first designs its optima fought hip against knee at the torque limit for a CoT
of 0.01-0.04, which per joint is 1.2-2.0 (BENCHMARKS.md). "per_joint" is the default;
StudyConfig.power (--power total) runs the equation as printed.
"""
from __future__ import annotations

import numpy as np


POWER_MODES = ("total", "per_joint")


def absolute_power(tau_nm, theta_dot_rad_s, power: str = "per_joint"):
    """|tau . theta_dot| ("total", eq 6.1) or sum_i |tau_i theta_dot_i| ("per_joint"), W;
    over the first axis of (2,) or (2, n) arrays."""
    joint = np.asarray(tau_nm, dtype=float) * np.asarray(theta_dot_rad_s, dtype=float)
    if power == "total":
        return np.abs(np.sum(joint, axis=0))
    if power == "per_joint":
        return np.sum(np.abs(joint), axis=0)
    raise ValueError(f"power must be one of {POWER_MODES}, got {power!r}")


def cost_of_transport(t_s, tau_nm, theta_dot_rad_s, mass_kg: float, g_m_s2: float,
                      x_step_m: float, power: str = "per_joint") -> float:
    """Eq 6.1 from samples: t_s (n,), tau_nm and theta_dot_rad_s (2, n) the joint torques and
    joint rates at those times (samples with a NaN torque are left out)."""
    t = np.asarray(t_s, dtype=float)
    tau = np.asarray(tau_nm, dtype=float)
    rates = np.asarray(theta_dot_rad_s, dtype=float)
    if tau.shape != rates.shape or tau.shape[-1] != t.shape[0]:
        raise ValueError(f"cost_of_transport: shapes t {t.shape}, tau {tau.shape}, "
                         f"theta_dot {rates.shape} do not match")
    if not (mass_kg > 0 and g_m_s2 > 0 and x_step_m > 0):
        raise ValueError("cost_of_transport: mass, g and x_step must be > 0")
    keep = np.all(np.isfinite(tau), axis=0)
    absolute = absolute_power(tau[:, keep], rates[:, keep], power)
    return float(np.trapezoid(absolute, t[keep]) / (mass_kg * g_m_s2 * x_step_m))
