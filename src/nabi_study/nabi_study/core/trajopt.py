"""The trajectory-optimised controller (section 6.5): one apex-to-apex step by direct collocation.

The step has N_p = 3 hybrid phases, flight (apex to touchdown), stance (foot pinned) and flight
(liftoff to apex), each of free duration Delta t in [0.025, 0.25] s (Table 6.3) and each
discretised with the integral collocation of `collocation` (eqs 6.17-6.24). The NLP (eq 6.25)

    min sum_phases J_CoT,   J_CoT = integral |tau . theta_dot| dt / (M g x_step)      (eq 6.1)

subject to the dynamics (eq 6.4, implicit: H a + C + G = S_a^T tau at every collocation point),
the touchdown impact map, and (section 6.5):
  * periodicity of every state but the hip's x, which advances by x_step;
  * the feet never below the ground (flight nodes) and the vertical GRF never negative (stance,
    and the touchdown impulse); liftoff where the vertical GRF is zero (section 6.3);
  * the average horizontal velocity x_step / t_step = v_avg (the Froude number, as in 6.4);
  * the step starts at an apex (vertical CoM velocity zero), the hip at x = 0;
  * the bounds of Table 6.3 (on the absolute angles theta_i = theta0 + ..., their rates, the hip
    in flight, the torques |tau_i| <= Gamma).
|P| with P = tau . theta_dot is written with two non-negative slacks, P = P+ - P-, integrating
P+ + P- (exact at the optimum); with power="per_joint" (the default, cot.py says why) each
joint's |tau_i theta_dot_i| is, with a pair of slacks per joint. The initial guess is random
from the intervals of Table 6.3: a value per variable at each of the four phase boundaries,
linear in between (the dissertation does not say how GPOPS was seeded between the bounds;
independent noise at every node would be a guess no solver starts from usefully). The NLP is
built once per mesh (the design is a parameter) and solved with IPOPT.
"""
from __future__ import annotations

import dataclasses
import functools
import math
import time

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from nabi_study.core.collocation import integration_matrix, radau_points
from nabi_study.core.cot import POWER_MODES, absolute_power
from nabi_study.core.design import MonopedDesign
from nabi_study.core.dynamics import DESIGN_FIELDS, monoped_dynamics, stance_grf

DT_MIN_S, DT_MAX_S = 0.025, 0.25  # Table 6.3
PHASES = ("flight_descent", "stance", "flight_ascent")


@dataclasses.dataclass(frozen=True)
class MeshConfig:
    """Collocation mesh (`intervals` per phase, `degree` Radau points per interval), IPOPT's
    limits, and the power in the CoT (cot.POWER_MODES; "total" is eq 6.1 as printed)."""

    intervals: int = 6
    degree: int = 3
    max_iter: int = 1500
    tol: float = 1e-6
    power: str = "per_joint"

    def __post_init__(self) -> None:
        if self.intervals < 1 or self.degree < 1 or self.max_iter < 1 or not self.tol > 0:
            raise ValueError(f"MeshConfig: invalid {self}")
        if self.power not in POWER_MODES:
            raise ValueError(f"MeshConfig.power must be one of {POWER_MODES}, got {self.power!r}")


class _Vars:
    """Decision variables in named blocks; bounds and guesses are filled per design."""

    def __init__(self) -> None:
        self.blocks: list[tuple[str, ca.SX]] = []

    def add(self, name: str, rows: int, cols: int = 1) -> ca.SX:
        sym = ca.SX.sym(name, rows, cols)
        self.blocks.append((name, sym))
        return sym

    def vector(self) -> ca.SX:
        return ca.vertcat(*[ca.vec(s) for _, s in self.blocks])

    def layout(self) -> dict[str, tuple[int, tuple[int, int]]]:
        out, offset = {}, 0
        for name, s in self.blocks:
            out[name] = (offset, s.shape)
            offset += s.numel()
        return out


@dataclasses.dataclass
class _Problem:
    solver: ca.Function
    layout: dict
    n_x: int
    lbg: np.ndarray
    ubg: np.ndarray
    g_names: list
    mesh: MeshConfig
    nodes: int  # collocation points per phase


class _Constraints:
    """The NLP's constraints g in the order they are added, with their bounds and the kind of
    each row (the names TrajOptResult.worst_constraint reports)."""

    def __init__(self) -> None:
        self.g_list: list = []
        self.lbg: list[float] = []
        self.ubg: list[float] = []
        self.names: list[str] = []

    def __call__(self, expr, low, high, name) -> None:
        expr = ca.vec(expr)
        self.g_list.append(expr)
        self.lbg.extend([low] * expr.numel())
        self.ubg.extend([high] * expr.numel())
        self.names.extend([name] * expr.numel())


@dataclasses.dataclass
class _Symbols:
    """The symbols every part of the NLP uses: the parameters (design p, v_avg, Gamma), the
    collocation matrix and the mesh."""

    dyn: object
    mesh: MeshConfig
    A: np.ndarray
    weights: np.ndarray
    n_coll: int
    p: ca.SX
    v_avg: ca.SX
    gamma: ca.SX
    params: ca.SX
    mass: ca.SX
    g: ca.SX


def _symbols(mesh: MeshConfig) -> _Symbols:
    dyn = monoped_dynamics()
    taus = radau_points(mesh.degree)
    A = integration_matrix(taus)
    p = ca.SX.sym("p", len(DESIGN_FIELDS))
    v_avg = ca.SX.sym("v_avg")
    gamma = ca.SX.sym("gamma")  # torque limit, Nm
    return _Symbols(dyn=dyn, mesh=mesh, A=A, weights=A[-1], n_coll=mesh.intervals * mesh.degree,
                    p=p, v_avg=v_avg, gamma=gamma, params=ca.vertcat(p, v_avg, gamma),
                    mass=p[0] + p[1] + p[2], g=p[DESIGN_FIELDS.index("g_m_s2")])


@functools.lru_cache(maxsize=4)
def _build(mesh: MeshConfig) -> _Problem:
    """The NLP of eq 6.25 on this mesh, the design a parameter, and its IPOPT solver."""
    S = _symbols(mesh)
    V = _Vars()
    constrain = _Constraints()
    energy = 0
    dts = []
    phase_data = []
    for ph, phase in enumerate(PHASES):
        energy = _collocate_phase(S, V, constrain, ph, phase, energy, dts, phase_data)
    x_step = _transitions(S, V, constrain, dts, phase_data)
    _table_6_3(constrain, phase_data)

    cost = energy / (S.mass * S.g * x_step)  # eq 6.25 = eq 6.1 over the three phases
    x_all = V.vector()
    nlp = {"x": x_all, "p": S.params, "f": cost, "g": ca.vertcat(*constrain.g_list)}
    # the adaptive barrier update: from Table 6.3's wide random guesses it needed 1.0-12 times
    # (median 3.3) fewer iterations than the monotone default on 11 solves of the first designs
    options = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
               "ipopt.max_iter": mesh.max_iter, "ipopt.tol": mesh.tol,
               "ipopt.mu_strategy": "adaptive"}
    solver = ca.nlpsol("trajopt", "ipopt", nlp, options)
    return _Problem(solver=solver, layout=V.layout(), n_x=x_all.numel(),
                    lbg=np.array(constrain.lbg), ubg=np.array(constrain.ubg),
                    g_names=constrain.names, mesh=mesh, nodes=S.n_coll)


def _collocate_phase(S: _Symbols, V: _Vars, constrain: _Constraints, ph: int, phase: str,
                     energy, dts: list, phase_data: list):
    """One phase's variables and its collocation (eqs 6.17-6.24): the dynamics of eq 6.4 and
    the power split at every collocation point, the GRF >= 0 in stance. Appends the phase's
    duration to `dts` and (phase, X, U, Acc, foot_x) to `phase_data`; returns `energy` plus the
    phase's integral of |P|."""
    dyn, mesh, A, weights, p, gamma = S.dyn, S.mesh, S.A, S.weights, S.p, S.gamma
    mass, g = S.mass, S.g
    K, d = mesh.intervals, mesh.degree
    n_coll = S.n_coll
    stance = phase == "stance"
    nq = 3 if stance else 5
    X = V.add(f"X{ph}", 2 * nq, n_coll + 1)  # node 0: phase start; node k*d+j: coll points
    U = V.add(f"U{ph}", 2, n_coll)  # tau / Gamma
    Acc = V.add(f"A{ph}", nq, n_coll)
    n_power = 1 if mesh.power == "total" else 2
    Ppos = V.add(f"Ppos{ph}", n_power, n_coll)
    Pneg = V.add(f"Pneg{ph}", n_power, n_coll)
    dt = V.add(f"dt{ph}", 1)
    dts.append(dt)
    h = dt / K
    foot_x = V.add("foot_x", 1) if stance else None
    for k in range(K):
        x_start = X[:, k * d]
        F = []
        for j in range(d):
            col = k * d + j
            x = X[:, col + 1]
            q, dq = x[:nq], x[nq:]
            tau = gamma * U[:, col]
            a = Acc[:, col]
            if stance:
                residual = ca.mtimes(dyn.Hr(q, p), a) + dyn.hr(q, dq, p) \
                    - ca.vertcat(0, tau)
                grf = stance_grf(dyn, q, dq, a, p)
                constrain(grf[1] / (mass * g), 0.0, ca.inf, "grf_z >= 0")
            else:
                residual = ca.mtimes(dyn.H(q, p), a) + dyn.h(q, dq, p) \
                    - ca.vertcat(0, 0, 0, tau)
            constrain(residual / (mass * g), 0.0, 0.0, f"dynamics {phase}")  # eq 6.4
            joint_power = tau * dq[nq - 2:]  # tau_i theta_dot_i
            power = ca.sum1(joint_power) if mesh.power == "total" else joint_power
            constrain((power - Ppos[:, col] + Pneg[:, col]) / (mass * g), 0.0, 0.0,
                      "power split")
            energy += h * weights[j] * ca.sum1(Ppos[:, col] + Pneg[:, col])
            F.append(ca.vertcat(dq, a))
        for j in range(d):  # eq 6.23: X_j = X_0 + h sum_i A_ji f_i
            integral = sum(A[j, i] * F[i] for i in range(d))
            constrain(X[:, k * d + j + 1] - x_start - h * integral, 0.0, 0.0,
                      f"collocation {phase}")
    phase_data.append((phase, X, U, Acc, foot_x))
    return energy


def _transitions(S: _Symbols, V: _Vars, constrain: _Constraints, dts: list,
                 phase_data: list):
    """The apex start, touchdown and its impact map, liftoff, periodicity and the average
    velocity (section 6.5); returns x_step."""
    dyn, p, mass, g = S.dyn, S.p, S.mass, S.g
    (_, X0, _, _, _), (_, X1, _, A1, foot_x), (_, X2, _, _, _) = phase_data
    t_step = dts[0] + dts[1] + dts[2]
    x_step = X2[0, -1]
    # Start at apex, hip at x = 0.
    constrain(X0[0, 0], 0.0, 0.0, "x0 = 0")
    constrain(dyn.dcom(X0[:5, 0], X0[5:, 0], p)[1], 0.0, 0.0, "apex: z_com_dot = 0")
    # Feet above the ground in flight; touchdown at the end of the descent.
    for col in range(X0.shape[1] - 1):
        constrain(dyn.foot(X0[:5, col], p)[1], 0.0, ca.inf, "foot_z >= 0")
    for col in range(1, X2.shape[1]):
        constrain(dyn.foot(X2[:5, col], p)[1], 0.0, ca.inf, "foot_z >= 0")
    q_td, dq_td = X0[:5, -1], X0[5:, -1]
    foot_td = dyn.foot(q_td, p)
    constrain(foot_td[1], 0.0, 0.0, "touchdown: foot_z = 0")
    constrain(ca.mtimes(dyn.J_foot(q_td, p), dq_td)[1], -ca.inf, 0.0, "touchdown: foot descends")
    # Impact map: same positions; H (dq+ - dq-) = J^T Pi, dq+ consistent with the pinned foot.
    impulse = V.add("impulse", 2)
    constrain(foot_x - foot_td[0], 0.0, 0.0, "stance foot at touchdown point")
    constrain(X1[:3, 0] - q_td[2:], 0.0, 0.0, "impact keeps angles")
    dq_plus = dyn.dq_full(X1[:3, 0], X1[3:, 0], p)
    constrain((ca.mtimes(dyn.H(q_td, p), dq_plus - dq_td)
               - ca.mtimes(dyn.J_foot(q_td, p).T, impulse)) / mass, 0.0, 0.0, "impact map")
    constrain(impulse[1], 0.0, ca.inf, "impulse_z >= 0")
    # Liftoff: the vertical GRF is zero at the end of stance; the state carries over.
    qr_lo, dqr_lo = X1[:3, -1], X1[3:, -1]
    grf_lo = stance_grf(dyn, qr_lo, dqr_lo, A1[:, -1], p)
    constrain(grf_lo[1] / (mass * g), 0.0, 0.0, "liftoff: grf_z = 0")
    constrain(X2[:5, 0] - dyn.q_full(qr_lo, foot_x, p), 0.0, 0.0, "liftoff positions")
    constrain(X2[5:, 0] - dyn.dq_full(qr_lo, dqr_lo, p), 0.0, 0.0, "liftoff velocities")
    # Periodicity, x advancing by x_step; the average velocity.
    shift = ca.vertcat(x_step, ca.DM.zeros(9))
    constrain(X2[:, -1] - X0[:, 0] - shift, 0.0, 0.0, "periodicity")
    constrain(x_step - S.v_avg * t_step, 0.0, 0.0, "average velocity")
    return x_step


def _table_6_3(constrain: _Constraints, phase_data: list) -> None:
    """Table 6.3 on the absolute angles and rates at every node."""
    for phase, X, _, _, _ in phase_data:
        off = 0 if phase == "stance" else 2
        nq = 3 if phase == "stance" else 5
        for col in range(X.shape[1]):
            th0 = X[off, col]
            th1 = th0 + X[off + 1, col]
            th2 = th1 + X[off + 2, col]
            w0 = X[nq + off, col]
            w1 = w0 + X[nq + off + 1, col]
            w2 = w1 + X[nq + off + 2, col]
            constrain(ca.vertcat(th0 / (math.pi / 12), (th1 - math.pi / 4) / (math.pi / 4),
                                 (th2 + math.pi / 4) / (math.pi / 4)), -1.0, 1.0,
                      "Table 6.3 angles")
            constrain(ca.vertcat(w0 / (math.pi / 6 / DT_MIN_S), w1 / (math.pi / 2 / DT_MIN_S),
                                 w2 / (math.pi / 2 / DT_MIN_S)), -1.0, 1.0, "Table 6.3 rates")


def _block(layout, vector, name):
    offset, shape = layout[name]
    size = shape[0] * shape[1]
    return np.asarray(vector[offset:offset + size]).reshape(shape, order="F")


def _set_block(layout, vector, name, value):
    offset, shape = layout[name]
    size = shape[0] * shape[1]
    vector[offset:offset + size] = np.broadcast_to(value, shape).reshape(-1, order="F")


def _parameters(design: MonopedDesign) -> np.ndarray:
    return np.concatenate([design.as_vector(), [design.v_avg_m_s, design.torque_limit_nm]])


def _bounds(problem: _Problem, design: MonopedDesign) -> tuple[np.ndarray, np.ndarray]:
    """Variable bounds: Table 6.3 on the flight hip states and Delta t, |tau| <= Gamma."""
    lbx = np.full(problem.n_x, -np.inf)
    ubx = np.full(problem.n_x, np.inf)
    v, L, g = design.v_avg_m_s, design.leg_length_m, design.g_m_s2
    hip_low = [0.0, 0.1 * L, 0.0, -g * DT_MAX_S]  # x, z, x_dot, z_dot
    hip_high = [v * 3 * DT_MAX_S, 2.0 * L, 2.0 * v, 2.0 * v]
    for ph, phase in enumerate(PHASES):
        _set_block(problem.layout, lbx, f"U{ph}", -1.0)
        _set_block(problem.layout, ubx, f"U{ph}", 1.0)
        for name in (f"Ppos{ph}", f"Pneg{ph}"):
            _set_block(problem.layout, lbx, name, 0.0)
        _set_block(problem.layout, lbx, f"dt{ph}", DT_MIN_S)
        _set_block(problem.layout, ubx, f"dt{ph}", DT_MAX_S)
        if phase != "stance":
            offset, shape = problem.layout[f"X{ph}"]
            for col in range(shape[1]):
                base = offset + col * shape[0]
                for row, (low, high) in zip((0, 1, 5, 6), zip(hip_low, hip_high)):
                    lbx[base + row], ubx[base + row] = low, high
    return lbx, ubx


def random_guess(problem: _Problem, design: MonopedDesign, rng: np.random.Generator) -> np.ndarray:
    """A random initial guess from the intervals of Table 6.3 (module docstring)."""
    v, L, g = design.v_avg_m_s, design.leg_length_m, design.g_m_s2
    x0 = np.zeros(problem.n_x)
    dts = rng.uniform(DT_MIN_S, DT_MAX_S, 3)
    boundaries = 4
    hip_x = np.sort(rng.uniform(0.0, v * 3 * DT_MAX_S, boundaries))
    hip_x[0] = 0.0
    hip = np.column_stack([hip_x, rng.uniform(0.1 * L, 2 * L, boundaries),
                           rng.uniform(0.0, 2 * v, boundaries),
                           rng.uniform(-g * DT_MAX_S, 2 * v, boundaries)])
    thetas = np.column_stack([rng.uniform(-math.pi / 12, math.pi / 12, boundaries),
                              rng.uniform(0.0, math.pi / 2, boundaries),
                              rng.uniform(-math.pi / 2, 0.0, boundaries)])
    rate_limits = np.array([math.pi / 6, math.pi / 2, math.pi / 2]) / DT_MIN_S
    rates = rng.uniform(-1.0, 1.0, (boundaries, 3)) * rate_limits
    to_joint = np.array([[1, 0, 0], [-1, 1, 0], [0, -1, 1]], dtype=float)  # absolute -> q
    q_ang = thetas @ to_joint.T
    dq_ang = rates @ to_joint.T
    torques = rng.uniform(-1.0, 1.0, (boundaries, 2))
    n = problem.nodes + 1
    s = np.linspace(0.0, 1.0, n)
    for ph, phase in enumerate(PHASES):
        def lerp(values):
            return np.outer(values[ph], 1 - s) + np.outer(values[ph + 1], s)
        if phase == "stance":
            X = np.vstack([lerp(q_ang), lerp(dq_ang)])
        else:
            X = np.vstack([lerp(hip[:, :2]), lerp(q_ang), lerp(hip[:, 2:]), lerp(dq_ang)])
        _set_block(problem.layout, x0, f"X{ph}", X)
        _set_block(problem.layout, x0, f"U{ph}", lerp(torques)[:, 1:])
        _set_block(problem.layout, x0, f"dt{ph}", dts[ph])
    _set_block(problem.layout, x0, "foot_x", hip_x[1])
    return x0


@dataclasses.dataclass
class TrajOptResult:
    """One trajectory-optimisation trial. cot is eq 6.1 of the solution (None if not converged).
    trajectory: the step at the nodes: t_s, q and dq (5 x n, flight coordinates), tau_nm (2 x n, at
    collocation points, NaN at phase starts), theta_dot_rad_s (2 x n, joint rates), phase (n)
    index into PHASES."""

    converged: bool
    status: str
    iterations: int
    solve_time_s: float
    cot: float | None
    x_step_m: float
    t_step_s: float
    phase_durations_s: list
    apex_com_height_m: float
    apex_leg_length_m: float
    max_constraint_violation: float
    worst_constraint: str  # the kind of constraint (_build's names) violated most
    trajectory: dict


def solve_trajopt(design: MonopedDesign, seed: int | list[int],
                  mesh: MeshConfig = MeshConfig()) -> TrajOptResult:
    """One trial: the NLP from a seeded random initial guess (Algorithm 1, line 6); `seed`
    is anything numpy's default_rng takes (the study passes [seed, design, approach, trial])."""
    problem = _build(mesh)
    dyn = monoped_dynamics()
    rng = np.random.default_rng(seed)
    x0 = random_guess(problem, design, rng)
    lbx, ubx = _bounds(problem, design)
    x0 = np.clip(x0, lbx, ubx)
    params = _parameters(design)
    started = time.perf_counter()
    sol = problem.solver(x0=x0, p=params, lbx=lbx, ubx=ubx, lbg=problem.lbg, ubg=problem.ubg)
    solve_time = time.perf_counter() - started
    stats = problem.solver.stats()
    x = np.array(sol["x"]).ravel()
    g = np.array(sol["g"]).ravel()
    g_excess = np.maximum(problem.lbg - g, 0.0) + np.maximum(g - problem.ubg, 0.0)
    violation = float(max(np.max(g_excess), np.max(np.maximum(lbx - x, 0.0)),
                          np.max(np.maximum(x - ubx, 0.0))))
    worst = problem.g_names[int(np.argmax(g_excess))]
    status = stats["return_status"]
    converged = bool(stats["success"]) and status == "Solve_Succeeded"
    p = design.as_vector()
    layout = problem.layout
    dts = [float(_block(layout, x, f"dt{ph}")[0, 0]) for ph in range(3)]
    foot_x = float(_block(layout, x, "foot_x")[0, 0])
    # the step in flight coordinates, and eq 6.1 from the nodes with |P| (not P+ + P-)
    K, d = mesh.intervals, mesh.degree
    taus = radau_points(d)
    weights = integration_matrix(taus)[-1]
    t_all, q_all, dq_all, tau_all, rates_all, phase_all = [], [], [], [], [], []
    energy_j = 0.0
    t0 = 0.0
    for ph, phase in enumerate(PHASES):
        X = _block(layout, x, f"X{ph}")
        U = _block(layout, x, f"U{ph}") * design.torque_limit_nm
        node_t = t0 + dts[ph] * np.concatenate(
            [[0.0], (np.arange(K)[:, None] + taus[None, :]).ravel() / K])
        for col in range(X.shape[1]):
            if phase == "stance":
                q = np.array(dyn.q_full(X[:3, col], foot_x, p)).ravel()
                dq = np.array(dyn.dq_full(X[:3, col], X[3:, col], p)).ravel()
                rates = X[4:6, col]
            else:
                q = X[:5, col]
                dq = X[5:, col]
                rates = X[8:10, col]
            tau = U[:, col - 1] if col > 0 else np.full(2, np.nan)
            if col > 0:
                j = (col - 1) % d
                energy_j += dts[ph] / K * weights[j] * absolute_power(tau, rates, mesh.power)
            t_all.append(node_t[col])
            q_all.append(q)
            dq_all.append(dq)
            tau_all.append(tau)
            rates_all.append(rates)
            phase_all.append(ph)
        t0 += dts[ph]
    X0 = _block(layout, x, "X0")
    x_step = float(_block(layout, x, "X2")[0, -1])
    com0 = np.array(dyn.com(X0[:5, 0], p)).ravel()
    foot0 = np.array(dyn.foot(X0[:5, 0], p)).ravel()
    cot = energy_j / (design.mass_kg * design.g_m_s2 * x_step) if converged and x_step > 0 else None
    return TrajOptResult(
        converged=converged and cot is not None, status=status,
        iterations=int(stats.get("iter_count", -1)), solve_time_s=solve_time, cot=cot,
        x_step_m=x_step, t_step_s=float(sum(dts)), phase_durations_s=dts,
        apex_com_height_m=float(com0[1]), apex_leg_length_m=float(np.linalg.norm(com0 - foot0)),
        max_constraint_violation=violation, worst_constraint=worst,
        trajectory={"t_s": np.array(t_all).tolist(), "q": np.array(q_all).T.tolist(),
                    "dq": np.array(dq_all).T.tolist(),
                    "tau_nm": np.array(tau_all).T.tolist(),
                    "theta_dot_rad_s": np.array(rates_all).T.tolist(), "phase": phase_all})


def replay_flight_phase(design: MonopedDesign, trajectory: dict,
                        phase: int) -> tuple[np.ndarray, int]:
    """Replay a solution's flight phase (0 or 2) open loop: eq 6.4 integrated (RK45, rtol
    1e-10) from the phase's first state with the torques interpolated linearly between the
    collocation points. Returns (the state (10,) at the phase's end, its node index)."""
    dyn = monoped_dynamics()
    p = design.as_vector()
    t = np.asarray(trajectory["t_s"])
    q = np.asarray(trajectory["q"])
    dq = np.asarray(trajectory["dq"])
    tau = np.asarray([[np.nan if v is None else v for v in row] for row in trajectory["tau_nm"]])
    idx = np.flatnonzero(np.asarray(trajectory["phase"]) == phase)
    times, torques = t[idx], tau[:, idx].copy()
    torques[:, 0] = torques[:, 1]  # no torque at the phase start: hold the first point's

    def rhs(time, y):
        u = np.array([np.interp(time, times, torques[0]), np.interp(time, times, torques[1])])
        a = np.linalg.solve(np.array(dyn.H(y[:5], p)),
                            np.concatenate([[0, 0, 0], u]) - np.array(dyn.h(y[:5], y[5:], p)).ravel())
        return np.concatenate([y[5:], a])

    sol = solve_ivp(rhs, (times[0], times[-1]), np.concatenate([q[:, idx[0]], dq[:, idx[0]]]),
                    rtol=1e-10, atol=1e-12, max_step=1e-3)
    return sol.y[:, -1], int(idx[-1])
