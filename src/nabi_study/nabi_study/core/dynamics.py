"""Hybrid dynamics of the planar three-link monoped (section 6.3, eq 6.4), derived once with CasADi.

Frames and coordinates. The world frame W has x forward (the direction of running) and z up; the
motion is in the x-z plane. Angles are positive counter-clockwise seen with x to the right and z
up, i.e. about -y. A leg link at absolute angle theta points along d(theta) = (sin theta,
-cos theta) from its proximal joint (theta = 0: straight down, theta > 0: the foot forward); the
body axis is e(theta0) = (cos theta0, sin theta0).

Flight (5 DoF): q = (x_hip_m, z_hip_m, theta0_rad, q_hip_rad, q_knee_rad), the hip's position in
W, the body pitch, and the two joint angles, so that the links' absolute angles are
theta1 = theta0 + q_hip and theta2 = theta1 + q_knee and the actuator selection is
S_a = [0_{2x3} I_2] exactly as in eq 6.4. Stance (3 DoF): the foot is pinned at p_foot_W = (x_f,
0); q_r = (theta0, q_hip, q_knee) and the hip follows from the foot.

Equations of motion (eq 6.4), from the Lagrangian L = T - V with T = sum_i 1/2 m_i |v_ci|^2 +
1/2 I_i theta_i_dot^2 and V = sum_i m_i g z_ci:

    H(q) q_ddot + C(q, q_dot) + G(q) = J_s^T F_s + S_a^T tau,
    H = d^2 T / d q_dot^2,   C = (d(H q_dot)/dq) q_dot - dT/dq,   G = dV/dq.

In stance the same Lagrangian in q_r gives the support-constrained dynamics; they are the
reduced-coordinate form of eq 6.10 (the null-space projected dynamics), the GRF follows from the
CoM's acceleration, F_s = M (p_com_ddot - g_W). Touchdown is a perfectly inelastic impact:
H (q_dot+ - q_dot-) = J_s^T Pi with J_s q_dot+ = 0 (positions unchanged, section 6.3).

The design enters every function as a parameter vector (DESIGN_FIELDS), so the derivation runs
once and serves every design and both controllers.
"""
from __future__ import annotations

import dataclasses
import functools

import casadi as ca
import numpy as np

DESIGN_FIELDS = ("m0_kg", "m1_kg", "m2_kg", "L0_m", "L1_m", "L2_m", "c0_m", "c1_m", "c2_m",
                 "I0_kg_m2", "I1_kg_m2", "I2_kg_m2", "g_m_s2")
N_Q_FLIGHT = 5
N_Q_STANCE = 3
# S_a (eq 6.4): the actuated coordinates are the last two of either q.
SELECT_ACTUATED_FLIGHT = np.hstack([np.zeros((2, 3)), np.eye(2)])
SELECT_ACTUATED_STANCE = np.hstack([np.zeros((2, 1)), np.eye(2)])


def _leg_axis(theta):
    return ca.vertcat(ca.sin(theta), -ca.cos(theta))


def _body_axis(theta):
    return ca.vertcat(ca.cos(theta), ca.sin(theta))


def _unpack(p):
    return {name: p[i] for i, name in enumerate(DESIGN_FIELDS)}


def _points(q, p):
    """Link CoMs, knee and foot in W (2-vectors) from the flight coordinates q."""
    d = _unpack(p)
    hip = q[0:2]
    theta0 = q[2]
    theta1 = theta0 + q[3]
    theta2 = theta1 + q[4]
    knee = hip + d["L1_m"] * _leg_axis(theta1)
    return {
        "com0": hip + d["c0_m"] * _body_axis(theta0),
        "com1": hip + d["c1_m"] * _leg_axis(theta1),
        "com2": knee + d["c2_m"] * _leg_axis(theta2),
        "knee": knee,
        "foot": knee + d["L2_m"] * _leg_axis(theta2),
        "thetas": ca.vertcat(theta0, theta1, theta2),
    }


def _lagrangian_terms(points, q, dq, p):
    """(H, C, G, T, V) of eq 6.4 for the coordinates q in which `points` are written."""
    d = _unpack(p)
    masses = (d["m0_kg"], d["m1_kg"], d["m2_kg"])
    inertias = (d["I0_kg_m2"], d["I1_kg_m2"], d["I2_kg_m2"])
    thetas_dot = ca.jtimes(points["thetas"], q, dq)
    kinetic = 0
    potential = 0
    for i, name in enumerate(("com0", "com1", "com2")):
        v = ca.jtimes(points[name], q, dq)
        kinetic += 0.5 * masses[i] * ca.dot(v, v) + 0.5 * inertias[i] * thetas_dot[i] ** 2
        potential += masses[i] * d["g_m_s2"] * points[name][1]
    H = ca.hessian(kinetic, dq)[0]
    C = ca.jtimes(ca.mtimes(H, dq), q, dq) - ca.gradient(kinetic, q)
    G = ca.gradient(potential, q)
    return H, C, G, kinetic, potential


def _com(points, p):
    d = _unpack(p)
    total = d["m0_kg"] + d["m1_kg"] + d["m2_kg"]
    return (d["m0_kg"] * points["com0"] + d["m1_kg"] * points["com1"]
            + d["m2_kg"] * points["com2"]) / total


@dataclasses.dataclass(frozen=True)
class MonopedDynamics:
    """CasADi functions of the monoped (all SX, callable on numbers, SX or MX).

    Flight, q (5), dq (5), p (len(DESIGN_FIELDS)):
      H(q,p) 5x5, h(q,dq,p) = C + G (5), foot(q,p), J_foot(q,p) 2x5, dJdq_foot(q,dq,p),
      com(q,p), dcom(q,dq,p), ddcom_bias(q,dq,p) (p_com_ddot = J_com q_ddot + this),
      J_com(q,p) 2x5, energy(q,dq,p) = T + V, knee(q,p).
    Stance, qr (3), dqr (3), foot_x (1), p:
      Hr(qr,p) 3x3, hr(qr,dqr,p) = C + G (3), q_full(qr,foot_x,p), dq_full(qr,dqr,p),
      com_r(qr,p) (CoM relative to the foot), J_com_r(qr,p) 2x3, dJdq_com_r(qr,dqr,p),
      energy_r(qr,dqr,p).
    """

    H: ca.Function
    h: ca.Function
    foot: ca.Function
    J_foot: ca.Function
    dJdq_foot: ca.Function
    com: ca.Function
    dcom: ca.Function
    J_com: ca.Function
    ddcom_bias: ca.Function
    energy: ca.Function
    knee: ca.Function
    Hr: ca.Function
    hr: ca.Function
    q_full: ca.Function
    dq_full: ca.Function
    com_r: ca.Function
    J_com_r: ca.Function
    dJdq_com_r: ca.Function
    energy_r: ca.Function


@functools.lru_cache(maxsize=1)
def monoped_dynamics() -> MonopedDynamics:
    """Derive the flight and stance dynamics once per process (a pure, deterministic build:
    memoised so that the Monte Carlo's trials in one worker share it)."""
    q = ca.SX.sym("q", N_Q_FLIGHT)
    dq = ca.SX.sym("dq", N_Q_FLIGHT)
    p = ca.SX.sym("p", len(DESIGN_FIELDS))
    pts = _points(q, p)
    H, C, G, T, V = _lagrangian_terms(pts, q, dq, p)
    foot = pts["foot"]
    J_foot = ca.jacobian(foot, q)
    com = _com(pts, p)
    J_com = ca.jacobian(com, q)

    # Stance: the foot pinned at (foot_x, 0); the hip from the foot back up the leg.
    qr = ca.SX.sym("qr", N_Q_STANCE)
    dqr = ca.SX.sym("dqr", N_Q_STANCE)
    foot_x = ca.SX.sym("foot_x")
    d = _unpack(p)
    theta1 = qr[0] + qr[1]
    theta2 = theta1 + qr[2]
    hip_rel = -d["L1_m"] * _leg_axis(theta1) - d["L2_m"] * _leg_axis(theta2)  # hip - foot
    q_rel = ca.vertcat(hip_rel, qr)  # flight coordinates with the foot at the origin
    pts_r = _points(q_rel, p)
    Hr, Cr, Gr, Tr, Vr = _lagrangian_terms(pts_r, qr, dqr, p)
    com_r = _com(pts_r, p)
    J_com_r = ca.jacobian(com_r, qr)
    q_full = q_rel + ca.vertcat(foot_x, 0, 0, 0, 0)
    dq_full = ca.jtimes(q_rel, qr, dqr)

    def fn(name, inputs, output, in_names):
        return ca.Function(name, inputs, [output], in_names, [name])

    return MonopedDynamics(
        H=fn("H", [q, p], H, ["q", "p"]),
        h=fn("h", [q, dq, p], C + G, ["q", "dq", "p"]),
        foot=fn("foot", [q, p], foot, ["q", "p"]),
        J_foot=fn("J_foot", [q, p], J_foot, ["q", "p"]),
        dJdq_foot=fn("dJdq_foot", [q, dq, p], ca.jtimes(ca.mtimes(J_foot, dq), q, dq),
                     ["q", "dq", "p"]),
        com=fn("com", [q, p], com, ["q", "p"]),
        dcom=fn("dcom", [q, dq, p], ca.mtimes(J_com, dq), ["q", "dq", "p"]),
        J_com=fn("J_com", [q, p], J_com, ["q", "p"]),
        ddcom_bias=fn("ddcom_bias", [q, dq, p], ca.jtimes(ca.mtimes(J_com, dq), q, dq),
                      ["q", "dq", "p"]),
        energy=fn("energy", [q, dq, p], T + V, ["q", "dq", "p"]),
        knee=fn("knee", [q, p], pts["knee"], ["q", "p"]),
        Hr=fn("Hr", [qr, p], Hr, ["qr", "p"]),
        hr=fn("hr", [qr, dqr, p], Cr + Gr, ["qr", "dqr", "p"]),
        q_full=fn("q_full", [qr, foot_x, p], q_full, ["qr", "foot_x", "p"]),
        dq_full=fn("dq_full", [qr, dqr, p], dq_full, ["qr", "dqr", "p"]),
        com_r=fn("com_r", [qr, p], com_r, ["qr", "p"]),
        J_com_r=fn("J_com_r", [qr, p], J_com_r, ["qr", "p"]),
        dJdq_com_r=fn("dJdq_com_r", [qr, dqr, p], ca.jtimes(ca.mtimes(J_com_r, dqr), qr, dqr),
                      ["qr", "dqr", "p"]),
        energy_r=fn("energy_r", [qr, dqr, p], Tr + Vr, ["qr", "dqr", "p"]),
    )


def impact_velocity(dyn: MonopedDynamics, q: np.ndarray, dq_minus: np.ndarray,
                    p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Touchdown (section 6.3): the perfectly inelastic impact of the foot.

    H (dq+ - dq-) = J^T Pi and J dq+ = 0 give Pi = -(J H^-1 J^T)^-1 J dq-. Returns (dq+ (5),
    Pi (2), the impulse on the foot in W, N s)."""
    H = np.array(dyn.H(q, p))
    J = np.array(dyn.J_foot(q, p))
    Hinv_Jt = np.linalg.solve(H, J.T)
    impulse = -np.linalg.solve(J @ Hinv_Jt, J @ dq_minus)
    return dq_minus + Hinv_Jt @ impulse, impulse


def stance_grf(dyn: MonopedDynamics, qr, dqr, ddqr, p):
    """F_s = M (p_com_ddot - g_W), the ground reaction force on the foot in W (N); works on
    numbers and on CasADi symbols."""
    d = {name: p[i] for i, name in enumerate(DESIGN_FIELDS)}
    mass = d["m0_kg"] + d["m1_kg"] + d["m2_kg"]
    acc = ca.mtimes(dyn.J_com_r(qr, p), ddqr) + dyn.dJdq_com_r(qr, dqr, p)
    return mass * (acc + ca.vertcat(0, d["g_m_s2"]))
