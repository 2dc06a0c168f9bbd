"""The SLIP-embedded Raibert controller (section 6.4) and its CoT optimisation by shooting.

Stance embeds the 2D-SLIP (eq 6.5) in the CoM by operational space control (eqs 6.8-6.13). In
the stance coordinates q_r (foot pinned, `dynamics`) the support constraint is built in, so
eq 6.10 is H_r q_r_ddot + C_r + G_r = S^T tau and the task (the CoM, p_c = x_t, J_t q_r_dot =
p_c_dot) gives

    p_c_ddot = J_t H_r^-1 (S^T tau - C_r - G_r) + J_t_dot q_r_dot,
    tau = (J_t H_r^-1 S^T)^-1 (p_c_ddot,SLIP - J_t_dot q_r_dot + J_t H_r^-1 (C_r + G_r)),

which is eq 6.13 with Lambda_t cancelled (eq 6.12 left-multiplied by Lambda_t^-1); p_c_ddot,SLIP
= k (l0+ - |l|) l_hat / M + g_W (eq 6.5), l = p_c - p_foot. The Raibert modules:
  * thrust (eq 6.14): the rest length is l0+ = l0- + Delta l from touchdown on, l0- the CoM to
    foot length at touchdown;
  * pitch (eq 6.15): tau_phi = -Kp (phi - phi_d) - Kd (phi_dot - phi_dot_d), a torque on the
    body about the hip, phi = theta0, phi_d = phi_dot_d = 0, applied in stance by the hip
    actuator (which puts -tau_phi on the hip joint coordinate) on top of the embedding;
  * stepping (eq 6.16): theta_TD = theta* + K_theta (x_dot - x_dot_d), the CoM-to-foot angle
    from the downward vertical at touchdown, held in flight by joint PD (the leg's absolute
    angles fixed by inverse kinematics for length l0- and angle theta_TD).
Torques saturate at +-Gamma (Table 6.3). Switching (eqs 6.6, 6.7): touchdown when the foot
reaches the ground descending; liftoff when the vertical GRF falls to zero with the CoM rising.

Gains (the dissertation: "empirically tuned and then scaled by mass and inertia"; its values are
not given): PD gains Kp = I w^2, Kd = 2 zeta I w with I the inertia each joint moves (the leg
about the hip, the shank about the knee, the body in pitch), w and zeta in SlipRaibertGains.
The spring stiffness ("based on [116], scaled by mass") as a dimensionless k l0 / (M g).

Optimisation (section 6.4, "SLIP-Raibert Optimization"): Delta l, x_dot_d and theta* minimise
the CoT (eq 6.1) of one apex-to-apex step simulated by an adaptive Runge-Kutta integrator with
event location (scipy's RK45 in place of ode45), subject to the average velocity v_avg and
periodicity of the CoM at apex (height and horizontal speed), from an initial guess uniform on
the bounds of Table 6.2, solved by SLSQP (an SQP method like fmincon's) on finite-difference
gradients. The step starts at apex: the CoM at height z0 moving at x_dot_d, the leg at rest in
its touchdown pose, the body level. z0 and l0 come from a trajectory-optimised solution when
one is given, else uniform on Table 6.2.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import time

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import minimize

from nabi_study.core.cot import absolute_power
from nabi_study.core.design import MonopedDesign
from nabi_study.core.dynamics import (DESIGN_FIELDS, impact_velocity, monoped_dynamics,
                                      stance_grf)

PHASES = ("flight_descent", "stance", "flight_ascent")


@dataclasses.dataclass(frozen=True)
class SlipRaibertGains:
    """The controller's fixed parameters (module docstring: how they scale)."""

    stiffness_dimensionless: float = 10.0  # k l0 / (M g)
    leg_omega_rad_s: float = 2 * math.pi * 4.0  # flight leg PD bandwidth
    leg_zeta: float = 1.0
    pitch_omega_rad_s: float = 2 * math.pi * 2.0  # stance pitch PD bandwidth
    pitch_zeta: float = 1.0
    k_theta_rad_per_m_s: float = 0.1  # K_p^theta of eq 6.16
    knee_singular_rad: float = 0.02  # |q_knee| below this: the leg is straight (failure)
    max_phase_s: float = 1.0  # a phase longer than this is a failure

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"SlipRaibertGains.{field.name} must be > 0, got {value}")


def table_6_2(design: MonopedDesign) -> dict[str, tuple[float, float]]:
    """Bounds of the SLIP-Raibert variables (Table 6.2)."""
    L, v = design.leg_length_m, design.v_avg_m_s
    return {"delta_l_m": (0.01 * L, 0.5 * L), "x_dot_d_m_s": (0.5 * v, 2.0 * v),
            "theta_star_rad": (-math.pi / 3, math.pi / 3), "z0_m": (L, 1.2 * L),
            "l0_m": (0.6 * L, 0.8 * L)}


class _Packed:
    """A CasADi function of one vector, evaluated through CasADi's buffer interface (a sixth
    of the cost of an ordinary call, which converts every argument); one per process."""

    def __init__(self, fn: ca.Function) -> None:
        self._fn = fn
        self._in = np.zeros(fn.size1_in(0))
        self._out = np.zeros(fn.size1_out(0))
        self._buffer, self._evaluate = fn.buffer()
        self._buffer.set_arg(0, memoryview(self._in))
        self._buffer.set_res(0, memoryview(self._out))
        self.size_in = self._in.size

    def __call__(self, z: np.ndarray) -> np.ndarray:
        self._in[:] = z
        self._evaluate()
        return self._out.copy()


def _packed(fn: ca.Function) -> _Packed:
    """fn's inputs stacked into one vector, its outputs into one."""
    args = [ca.SX.sym(f"a{i}", fn.size1_in(i)) for i in range(fn.n_in())]
    return _Packed(ca.Function(f"{fn.name()}_packed", [ca.vertcat(*args)],
                               [ca.vertcat(*fn(*args))]))


@dataclasses.dataclass(frozen=True)
class _ClosedLoop:
    flight: ca.Function  # (x10, ref6, p, gamma) -> (dx10, tau2)
    stance: ca.Function  # (x6, ref4, p, gamma) -> (dx6, tau2, grf2, tau_slip2)
    leg_vector: ca.Function  # (theta1, theta2, p) -> foot - com in W, body level
    flight_packed: _Packed  # [x10 ref6 p gamma] -> [dx10 tau2 foot2 com2 dcom2]
    stance_packed: _Packed  # [x6 ref4 p gamma] -> [dx6 tau2 grf2 com_r2]


@functools.lru_cache(maxsize=1)
def _closed_loop() -> _ClosedLoop:
    """The closed-loop vector fields as CasADi functions (built once per process)."""
    dyn = monoped_dynamics()
    p = ca.SX.sym("p", len(DESIGN_FIELDS))
    gamma = ca.SX.sym("gamma")
    mass = p[0] + p[1] + p[2]
    g = p[DESIGN_FIELDS.index("g_m_s2")]

    def saturate(tau):
        return ca.fmin(ca.fmax(tau, -gamma), gamma)

    # Flight: joint PD to the absolute leg angles (theta1_d, theta2_d): q_hip_d = theta1_d -
    # theta0, q_knee_d = theta2_d - theta1_d, joint rates to zero.
    x = ca.SX.sym("x", 10)
    ref = ca.SX.sym("ref", 6)  # theta1_d, theta2_d, kp_hip, kd_hip, kp_knee, kd_knee
    q, dq = x[:5], x[5:]
    q_hip_d = ref[0] - q[2]
    q_knee_d = ref[1] - ref[0]
    tau = saturate(ca.vertcat(-ref[2] * (q[3] - q_hip_d) - ref[3] * dq[3],
                              -ref[4] * (q[4] - q_knee_d) - ref[5] * dq[4]))
    ddq = ca.solve(dyn.H(q, p), ca.vertcat(0, 0, 0, tau) - dyn.h(q, dq, p))
    flight = ca.Function("flight", [x, ref, p, gamma], [ca.vertcat(dq, ddq), tau],
                         ["x", "ref", "p", "gamma"], ["dx", "tau"])

    # Stance: eqs 6.5, 6.13-6.15.
    xr = ca.SX.sym("xr", 6)
    sref = ca.SX.sym("sref", 4)  # l0_plus, k, kp_pitch, kd_pitch
    qr, dqr = xr[:3], xr[3:]
    Hr = dyn.Hr(qr, p)
    hr = dyn.hr(qr, dqr, p)
    S_T = ca.DM([[0, 0], [1, 0], [0, 1]])
    l_vec = dyn.com_r(qr, p)  # l = p_c - p_foot
    l_norm = ca.norm_2(l_vec)
    acc_slip = sref[1] * (sref[0] - l_norm) * l_vec / l_norm / mass + ca.vertcat(0, -g)  # 6.5
    J_t = dyn.J_com_r(qr, p)
    Jt_Hinv = ca.solve(Hr.T, J_t.T).T  # J_t H_r^-1
    tau_slip = ca.solve(ca.mtimes(Jt_Hinv, S_T),
                        acc_slip - dyn.dJdq_com_r(qr, dqr, p) + ca.mtimes(Jt_Hinv, hr))  # 6.13
    tau_phi = -sref[2] * qr[0] - sref[3] * dqr[0]  # eq 6.15, torque on the body
    tau_r = saturate(tau_slip + ca.vertcat(-tau_phi, 0))
    ddqr = ca.solve(Hr, ca.mtimes(S_T, tau_r) - hr)
    grf = stance_grf(dyn, qr, dqr, ddqr, p)
    stance = ca.Function("stance", [xr, sref, p, gamma], [ca.vertcat(dqr, ddqr), tau_r, grf,
                                                           tau_slip],
                         ["x", "ref", "p", "gamma"], ["dx", "tau", "grf", "tau_slip"])

    th = ca.SX.sym("th", 2)
    q_level = ca.vertcat(0, 0, 0, th[0], th[1] - th[0])
    leg_vector = ca.Function("leg_vector", [th, p],
                             [dyn.foot(q_level, p) - dyn.com(q_level, p)])
    flight_all = ca.Function("flight_all", [x, ref, p, gamma],
                             [ca.vertcat(dq, ddq), tau, dyn.foot(q, p), dyn.com(q, p),
                              dyn.dcom(q, dq, p)])
    stance_all = ca.Function("stance_all", [xr, sref, p, gamma],
                             [ca.vertcat(dqr, ddqr), tau_r, grf, l_vec])
    return _ClosedLoop(flight=flight, stance=stance, leg_vector=leg_vector,
                       flight_packed=_packed(flight_all), stance_packed=_packed(stance_all))


class _Memo:
    """The packed closed loop at the last state asked for: the integrator's events ask again
    at the states its steps have just evaluated."""

    def __init__(self, packed: _Packed, tail: np.ndarray) -> None:
        self._packed, self._tail = packed, tail
        self._key: bytes | None = None
        self._value: np.ndarray | None = None

    def __call__(self, y: np.ndarray) -> np.ndarray:
        key = y.tobytes()
        if key != self._key:
            self._value = self._packed(np.concatenate([y, self._tail]))
            self._key = key
        return self._value


def leg_angles_for(design: MonopedDesign, length_m: float, angle_rad: float) -> np.ndarray | None:
    """Absolute (theta1, theta2) putting the foot at `length_m` from the CoM at `angle_rad` from
    the downward vertical, knee forward (theta1 > theta2), body level; None if unreachable."""
    loop = _closed_loop()
    p = design.as_vector()
    target = length_m * np.array([math.sin(angle_rad), -math.cos(angle_rad)])
    th = np.array([angle_rad + 0.5, angle_rad - 0.5])
    for _ in range(50):
        r = np.array(loop.leg_vector(th, p)).ravel() - target
        if np.linalg.norm(r) < 1e-12:
            break
        J = np.zeros((2, 2))
        for i in range(2):
            e = np.zeros(2)
            e[i] = 1e-7
            J[:, i] = (np.array(loop.leg_vector(th + e, p)).ravel() - target - r) / 1e-7
        try:
            step = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            return None
        th = th + np.clip(step, -0.3, 0.3)
    if np.linalg.norm(np.array(loop.leg_vector(th, p)).ravel() - target) > 1e-9 or th[0] <= th[1]:
        return None
    return th


@dataclasses.dataclass
class StepSimulation:
    """One simulated apex-to-apex step. ok False: `failure` says why."""

    ok: bool
    failure: str
    cot: float | None = None
    x_step_m: float = float("nan")
    t_step_s: float = float("nan")
    apex_height_end_m: float = float("nan")
    x_dot_end_m_s: float = float("nan")
    phase_durations_s: tuple = ()
    trajectory: dict | None = None


def _pd_gains(design: MonopedDesign, gains: SlipRaibertGains) -> tuple[np.ndarray, float, float]:
    leg_inertia = (design.I1_kg_m2 + design.m1_kg * design.c1_m ** 2 + design.I2_kg_m2
                   + design.m2_kg * (design.L1_m + design.c2_m) ** 2)
    shank_inertia = design.I2_kg_m2 + design.m2_kg * design.c2_m ** 2
    w, z = gains.leg_omega_rad_s, gains.leg_zeta
    leg = np.array([leg_inertia * w ** 2, 2 * z * leg_inertia * w,
                    shank_inertia * w ** 2, 2 * z * shank_inertia * w])
    wp, zp = gains.pitch_omega_rad_s, gains.pitch_zeta
    return leg, design.I0_kg_m2 * wp ** 2, 2 * zp * design.I0_kg_m2 * wp


class _StepFailed(Exception):
    """The simulated step cannot go on; the message is StepSimulation.failure."""


@dataclasses.dataclass
class _Step:
    """What the three phases of one simulated step share: the closed loop, the design's
    parameters and gains, the integrator's tolerances and the trace recorded when asked."""

    dyn: object
    loop: _ClosedLoop
    gains: SlipRaibertGains
    p: np.ndarray
    gamma: float
    mass: float
    g: float
    L: float
    leg_pd: np.ndarray
    kp_pitch: float
    kd_pitch: float
    stiffness: float
    tol: dict
    record: bool
    power: str
    trace: dict

    @classmethod
    def of(cls, design: MonopedDesign, gains: SlipRaibertGains, l0_m: float, record: bool,
           rtol: float, power: str) -> _Step:
        leg_pd, kp_pitch, kd_pitch = _pd_gains(design, gains)
        mass, g = design.mass_kg, design.g_m_s2
        return cls(dyn=monoped_dynamics(), loop=_closed_loop(), gains=gains,
                   p=design.as_vector(), gamma=design.torque_limit_nm, mass=mass, g=g,
                   L=design.leg_length_m, leg_pd=leg_pd, kp_pitch=kp_pitch, kd_pitch=kd_pitch,
                   stiffness=gains.stiffness_dimensionless * mass * g / l0_m,
                   tol={"rtol": rtol, "atol": 1e-10}, record=record, power=power,
                   trace={"t_s": [], "q": [], "tau_nm": [], "theta_dot_rad_s": [], "phase": []})

    # packed outputs: flight [dx 0:10, tau 10:12, foot 12:14, com 14:16, dcom 16:18];
    # stance [dx 0:6, tau 6:8, grf 8:10, CoM - foot 10:12]
    def flight_memo(self, th_ref) -> _Memo:
        return _Memo(self.loop.flight_packed,
                     np.concatenate([th_ref, self.leg_pd, self.p, [self.gamma]]))

    def rhs_of(self, memo, n, joint_rates, tau_at):
        """The closed loop's vector field with the energy integral |tau . theta_dot| last."""
        def rhs(t, y):
            out = memo(y[:n])
            absolute = float(absolute_power(out[tau_at:tau_at + 2], y[joint_rates], self.power))
            return np.concatenate([out[:n], [absolute]])
        return rhs

    def keep(self, sol, phase, memo, n, tau_at, to_q) -> None:
        if self.record:
            for t, y in zip(sol.t, sol.y.T):
                self.trace["t_s"].append(float(t))
                self.trace["q"].append(to_q(y))
                self.trace["tau_nm"].append(memo(y[:n])[tau_at:tau_at + 2].tolist())
                self.trace["theta_dot_rad_s"].append(y[n - 2:n].tolist())
                self.trace["phase"].append(phase)


def simulate_step(design: MonopedDesign, delta_l_m: float, x_dot_d_m_s: float,
                  theta_star_rad: float, z0_m: float, l0_m: float,
                  gains: SlipRaibertGains = SlipRaibertGains(), record: bool = False,
                  rtol: float = 1e-8, power: str = "per_joint") -> StepSimulation:
    """Simulate one step of the closed loop from apex to apex and its CoT (eq 6.1).

    The integrated state carries the energy integral of |tau . theta_dot| as its last entry.
    The phases: `_flight_to_touchdown` (eq 6.6), `_stance_to_liftoff` (eqs 6.7, 6.13-6.15),
    `_flight_to_apex` (eq 6.16)."""
    step = _Step.of(design, gains, l0_m, record, rtol, power)
    try:
        th_td = leg_angles_for(design, l0_m, theta_star_rad)
        if th_td is None:
            raise _StepFailed("touchdown pose unreachable")
        q0 = _apex_pose(step, th_td, z0_m)
        t_td, y_td = _flight_to_touchdown(step, th_td, q0, x_dot_d_m_s)
        t_lo, q_lo, dq_lo, energy, l0_minus, v_com_lo = _stance_to_liftoff(step, t_td, y_td,
                                                                           delta_l_m)
        theta_td = theta_star_rad + gains.k_theta_rad_per_m_s * (v_com_lo[0] - x_dot_d_m_s)
        return _flight_to_apex(step, design, t_td, t_lo, q_lo, dq_lo, energy, l0_minus,
                               theta_td)
    except _StepFailed as failure:
        return StepSimulation(False, str(failure))


def _apex_pose(step: _Step, th_td: np.ndarray, z0_m: float) -> np.ndarray:
    """The flight coordinates q (5,) at the starting apex: CoM at height z0_m, body level, the
    leg in its touchdown pose th_td."""
    dyn, p = step.dyn, step.p
    q_level = np.array([0.0, 0.0, 0.0, th_td[0], th_td[1] - th_td[0]])
    com_offset = np.array(dyn.com(q_level, p)).ravel()  # CoM - hip
    q0 = q_level + np.array([-com_offset[0], z0_m - com_offset[1], 0, 0, 0])
    if float(dyn.foot(q0, p)[1]) <= 0.0:
        raise _StepFailed("foot below ground at apex")
    return q0


def _flight_to_touchdown(step: _Step, th_td: np.ndarray, q0: np.ndarray,
                         x_dot_d_m_s: float) -> tuple[float, np.ndarray]:
    """1. flight, apex -> touchdown (eq 6.6: the foot reaches the ground): (t_td, y_td)."""
    memo = step.flight_memo(th_td)

    def touchdown(t, y):
        return memo(y[:10])[13]
    touchdown.terminal, touchdown.direction = True, -1
    y0 = np.concatenate([q0, [x_dot_d_m_s, 0, 0, 0, 0], [0.0]])
    sol = solve_ivp(step.rhs_of(memo, 10, slice(8, 10), 10), (0.0, step.gains.max_phase_s), y0,
                    events=touchdown, **step.tol)
    if sol.status != 1:
        raise _StepFailed("no touchdown")
    step.keep(sol, 0, memo, 10, 10, lambda y: y[:5].tolist())
    return float(sol.t_events[0][0]), sol.y_events[0][0]


def _stance_to_liftoff(step: _Step, t_td: float, y_td: np.ndarray, delta_l_m: float):
    """The touchdown impact, then 2. stance -> liftoff (eq 6.7: vertical GRF zero), the thrust
    of eq 6.14 in the rest length: (t_lo, q_lo, dq_lo, energy, l0_minus, v_com_lo)."""
    dyn, p, gains, L = step.dyn, step.p, step.gains, step.L
    energy = float(y_td[10])
    q_td = y_td[:5]
    dq_plus, impulse = impact_velocity(dyn, q_td, y_td[5:10], p)
    if impulse[1] < 0.0:
        raise _StepFailed("negative touchdown impulse")
    foot_x = float(dyn.foot(q_td, p)[0])
    l0_minus = float(np.linalg.norm(np.array(dyn.com(q_td, p)).ravel()
                                    - np.array(dyn.foot(q_td, p)).ravel()))
    sref = np.array([l0_minus + delta_l_m, step.stiffness, step.kp_pitch,
                     step.kd_pitch])  # eq 6.14

    smemo = _Memo(step.loop.stance_packed, np.concatenate([sref, p, [step.gamma]]))

    def liftoff(t, y):
        return smemo(y[:6])[9]
    liftoff.terminal, liftoff.direction = True, -1

    def knee_straight(t, y):
        return abs(y[2]) - gains.knee_singular_rad
    knee_straight.terminal, knee_straight.direction = True, -1

    def com_low(t, y):
        return smemo(y[:6])[11] - 0.1 * L
    com_low.terminal, com_low.direction = True, -1

    y_st = np.concatenate([q_td[2:], dq_plus[2:], [energy]])
    if smemo(y_st[:6])[9] <= 0.0:
        raise _StepFailed("no vertical GRF at touchdown")
    sol = solve_ivp(step.rhs_of(smemo, 6, slice(4, 6), 6), (t_td, t_td + gains.max_phase_s),
                    y_st, events=(liftoff, knee_straight, com_low), **step.tol)
    if sol.status != 1:
        raise _StepFailed("stance did not end")
    if len(sol.t_events[1]):
        raise _StepFailed("leg singular (knee straight) in stance")
    if len(sol.t_events[2]):
        raise _StepFailed("CoM fell to the ground in stance")
    step.keep(sol, 1, smemo, 6, 6,
              lambda y: np.array(dyn.q_full(y[:3], foot_x, p)).ravel().tolist())
    t_lo = float(sol.t_events[0][0])
    y_lo = sol.y_events[0][0]
    energy = float(y_lo[6])
    q_lo = np.array(dyn.q_full(y_lo[:3], foot_x, p)).ravel()
    dq_lo = np.array(dyn.dq_full(y_lo[:3], y_lo[3:6], p)).ravel()
    v_com_lo = np.array(dyn.dcom(q_lo, dq_lo, p)).ravel()
    if v_com_lo[1] < 0.0:
        raise _StepFailed("liftoff with the CoM falling")
    return t_lo, q_lo, dq_lo, energy, l0_minus, v_com_lo


def _flight_to_apex(step: _Step, design: MonopedDesign, t_td: float, t_lo: float,
                    q_lo: np.ndarray, dq_lo: np.ndarray, energy: float, l0_minus: float,
                    theta_td: float) -> StepSimulation:
    """3. flight, liftoff -> apex; the leg to the next touchdown pose theta_td (eq 6.16)."""
    L = step.L
    th_next = leg_angles_for(design, l0_minus, theta_td)
    if th_next is None:
        raise _StepFailed("next touchdown pose unreachable")
    memo = step.flight_memo(th_next)

    def apex(t, y):
        return memo(y[:10])[17]
    apex.terminal, apex.direction = True, -1

    def scuff(t, y):
        return memo(y[:10])[13] + 0.01 * L if t > t_lo + 1e-3 else 1.0
    scuff.terminal, scuff.direction = True, -1
    sol = solve_ivp(step.rhs_of(memo, 10, slice(8, 10), 10),
                    (t_lo, t_lo + step.gains.max_phase_s),
                    np.concatenate([q_lo, dq_lo, [energy]]), events=(apex, scuff), **step.tol)
    if sol.status != 1:
        raise _StepFailed("no apex after liftoff")
    if len(sol.t_events[1]):
        raise _StepFailed("foot struck the ground in flight")
    step.keep(sol, 2, memo, 10, 10, lambda y: y[:5].tolist())
    t_end = float(sol.t_events[0][0])
    y_end = sol.y_events[0][0]
    energy = float(y_end[10])
    out = memo(y_end[:10])
    com_end, vcom_end = out[14:16], out[16:18]
    x_step = float(com_end[0])  # the CoM started at x = 0
    if x_step <= 0.0:
        raise _StepFailed("no forward progress")
    return StepSimulation(
        ok=True, failure="", cot=energy / (step.mass * step.g * x_step), x_step_m=x_step,
        t_step_s=t_end, apex_height_end_m=float(com_end[1]), x_dot_end_m_s=float(vcom_end[0]),
        phase_durations_s=(t_td, t_lo - t_td, t_end - t_lo),
        trajectory=_columns(step.trace) if step.record else None)


def _columns(trace: dict) -> dict:
    """The recorded step as trajopt stores it: q (5 x n), tau_nm and theta_dot_rad_s (2 x n)."""
    return {"t_s": trace["t_s"], "q": np.array(trace["q"]).T.tolist(),
            "tau_nm": np.array(trace["tau_nm"]).T.tolist(),
            "theta_dot_rad_s": np.array(trace["theta_dot_rad_s"]).T.tolist(),
            "phase": trace["phase"]}


@dataclasses.dataclass
class SlipRaibertResult:
    """One SLIP-Raibert optimisation trial (cot: eq 6.1 of the optimum, None if failed)."""

    converged: bool
    status: str
    iterations: int
    simulations: int
    solve_time_s: float
    cot: float | None
    variables: dict
    z0_m: float
    l0_m: float
    z0_l0_from_trajopt: bool
    max_constraint_violation: float
    x_step_m: float
    t_step_s: float
    phase_durations_s: list
    trajectory: dict | None


def optimise_slip_raibert(design: MonopedDesign, seed: int | list[int], z0_m: float | None = None,
                          l0_m: float | None = None,
                          gains: SlipRaibertGains = SlipRaibertGains(),
                          max_iter: int = 40, constraint_tol: float = 1e-5,
                          power: str = "per_joint") -> SlipRaibertResult:
    """One trial (Algorithm 1, line 6): SLSQP from a seeded guess uniform on Table 6.2."""
    rng = np.random.default_rng(seed)
    bounds = table_6_2(design)
    from_trajopt = z0_m is not None and l0_m is not None
    if not from_trajopt:
        z0_m = float(rng.uniform(*bounds["z0_m"]))
        l0_m = float(rng.uniform(*bounds["l0_m"]))
    names = ("delta_l_m", "x_dot_d_m_s", "theta_star_rad")
    low = np.array([bounds[n][0] for n in names])
    high = np.array([bounds[n][1] for n in names])
    guess = rng.uniform(0.0, 1.0, 3)  # scaled to [0, 1] on Table 6.2
    v, L = design.v_avg_m_s, design.leg_length_m
    fd_step = 1e-5
    cache: dict = {}
    count = [0]

    def evaluate(u):
        key = tuple(np.round(u, 14))
        if key not in cache:
            delta_l, x_dot_d, theta_star = low + (high - low) * np.asarray(u)
            count[0] += 1
            sim = simulate_step(design, delta_l, x_dot_d, theta_star, z0_m, l0_m, gains,
                                power=power)
            if sim.ok:
                cons = np.array([(sim.apex_height_end_m - z0_m) / L,
                                 (sim.x_dot_end_m_s - x_dot_d) / v,
                                 (sim.x_step_m / sim.t_step_s - v) / v])
                cache[key] = (sim.cot, cons, True)
            else:  # an unusable controller: a flat penalty. Inside a failing region SLSQP has
                # no gradient and stops (the trial fails, as fmincon does at an undefined
                # point); a step into one raises the merit and the line search backs off.
                cache[key] = (10.0, np.full(3, 1.0), False)
        return cache[key]

    def gradient(u, index):
        base = evaluate(u)
        columns = []
        for i in range(3):
            e = np.zeros(3)
            e[i] = fd_step if u[i] + fd_step <= 1.0 else -fd_step
            shifted = evaluate(np.asarray(u) + e)
            value = shifted[0] if index is None else shifted[1]
            origin = base[0] if index is None else base[1]
            columns.append((np.asarray(value) - np.asarray(origin)) / e[i])
        return np.array(columns).T

    started = time.perf_counter()
    res = minimize(lambda u: evaluate(u)[0], guess, jac=lambda u: gradient(u, None),
                   method="SLSQP", bounds=[(0.0, 1.0)] * 3,
                   constraints=[{"type": "eq", "fun": lambda u: evaluate(u)[1],
                                 "jac": lambda u: gradient(u, 0)}],
                   options={"maxiter": max_iter, "ftol": 1e-7})
    solve_time = time.perf_counter() - started
    values = low + (high - low) * np.clip(res.x, 0.0, 1.0)
    final = simulate_step(design, *values, z0_m, l0_m, gains, record=True, power=power)
    violation = float("inf")
    if final.ok:
        violation = float(np.max(np.abs([(final.apex_height_end_m - z0_m) / L,
                                          (final.x_dot_end_m_s - values[1]) / v,
                                          (final.x_step_m / final.t_step_s - v) / v])))
    converged = bool(res.success) and final.ok and violation < constraint_tol
    return SlipRaibertResult(
        converged=converged, status=str(res.message) if final.ok else final.failure,
        iterations=int(res.nit), simulations=count[0] + 1, solve_time_s=solve_time,
        cot=final.cot if converged else None, variables=dict(zip(names, values.tolist())),
        z0_m=z0_m, l0_m=l0_m, z0_l0_from_trajopt=from_trajopt,
        max_constraint_violation=violation, x_step_m=final.x_step_m, t_step_s=final.t_step_s,
        phase_durations_s=list(final.phase_durations_s), trajectory=final.trajectory)
