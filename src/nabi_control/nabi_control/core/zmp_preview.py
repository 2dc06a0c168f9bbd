"""ZMP preview control on the cart-table model: the NABi-1 walking planner (dissertation 2.3.2).

The method is Kajita et al. 2003 [65] as chapter 2 uses it:

* Cart-table model (eq 2.1): ``p = x - (z_c / g) x_ddot``, CoM height ``z_c`` constant. In state
  space with the CoM jerk as input (eqs 2.2-2.3) and discretised exactly with a zero-order hold on
  the jerk at sample time ``T`` (eqs 2.4-2.10)::

      x_{k+1} = A x_k + b u_k,     p_k = c x_k,     x_k = [x, x_dot, x_ddot]
      A = [[1, T, T^2/2], [0, 1, T], [0, 0, 1]],  b = [T^3/6, T^2/2, T],  c = [1, 0, -z_c/g]

  Eq 2.9 as printed has ``T^2`` in ``A[0, 2]``; the exact discretisation (and Kajita's paper)
  has ``T^2/2``, which is what is used here.
* Two forms of the preview law, chosen by ``ZmpPreviewConfig.integral_action``:

  - ``False``: eqs 2.12-2.16 exactly as the chapter writes them. Cost (2.12)
    ``J = sum Q_e (p_ref - p)^2 + R u^2`` (plus ``x' Q_x x`` if ``Q_x`` is set), the discrete
    Riccati equation (2.16) with state weight ``c' Q_e c + Q_x``, state feedback
    ``K = (R + b'Pb)^-1 b'PA`` (2.14) and preview gains
    ``f_i = (R + b'Pb)^-1 b' [(A - bK)']^(i-1) c' Q_e`` (2.15; the printed equation drops the
    ``b'``, without which f_i is not a scalar).
    Law (2.13): ``u_k = -K x_k + sum_i f_i p_ref_{k+i}``.
  - ``True`` (default): the servo form of Kajita 2003 (after Katayama 1985) that the chapter's
    law is a special case of, with an integral of the ZMP error so the ZMP tracks without offset
    whatever the horizon. Augmented incremental system on ``X_k = [e_k, dx_k]`` with
    ``e_k = p_k - p_ref_k``, ``dx_k = x_k - x_{k-1}`` and input ``du_k``::

        A~ = [[1, cA], [0, A]],  b~ = [cb, b],  Q~ = diag(Q_e, Q_x)

    The Riccati equation (2.16) is solved for ``(A~, b~, Q~, R)``, giving
    ``[G_i, G_x] = (R + b~'P b~)^-1 b~'P A~`` (the 2.14 analogue), and the preview gains (the 2.15
    analogue) ``G_p(1) = -G_i``, ``G_p(j) = (R + b~'P b~)^-1 b~' X(j-1)``,
    ``X(1) = -A_c' P I~``, ``X(j) = A_c' X(j-1)``, ``A_c = A~ - b~ [G_i, G_x]``, ``I~ = [1,0,0,0]``.
    Law: ``u_k = -G_i sum_{i<=k} e_i - G_x x_k - sum_{j=1..N} G_p(j) p_ref_{k+j}``.

  Both are held as the same three gains ``(g_i, g_x, g_p)`` (for eq 2.13, ``g_i = 0``,
  ``g_x = K``, ``g_p = -f``), so one code path steps either.
* The Riccati equation is solved by iterating its recursion (the difference Riccati equation run
  backwards) from ``P = Q`` until it stops changing: numpy only, no scipy here.
* The planner (section 2.3.2 steps 1-3, Fig 2.7): the ZMP reference sits at the centre of each
  support foot in single support and is interpolated linearly between foot centres in double
  support; the preview controller tracks it, and the CoM trajectory is its output. x and y are
  the columns of the same arrays and go through the same code (STYLE.md 8).

No ROS here (STYLE.md 1); all values SI.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from nabi_model.errors import ConfigError

_PREFIX = "zmp_preview"


def _check_number(key: str, value: Any, lo: float = -math.inf, hi: float = math.inf,
                  lo_open: bool = False) -> None:
    name = f"{_PREFIX}.{key}"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(name, f"must be a finite number, got {value!r}")
    if value < lo or value > hi or (lo_open and value == lo):
        bracket = "(" if lo_open else "["
        raise ConfigError(name, f"must be in {bracket}{lo}, {hi}], got {value!r}")


@dataclass(frozen=True)
class ZmpPreviewConfig:
    """Cart-table model and preview-controller weights; validated on construction.

    dt_s: sample time T of eqs 2.4-2.9 (the planner's tick). com_height_m: z_c (the chapter's
    h) of eq 2.1; the default is NABi-2's hip height at the "stand" keyframe, roughly.
    gravity_m_per_s2: g. preview_horizon_s: how far ahead the reference is seen; N = round(horizon
    / T) preview samples (Kajita uses ~1.6 s; the gains have decayed to nothing well before).
    q_e: weight on the ZMP error (the chapter's Q in 2.12). r_jerk: weight on the input (R in
    2.12; on the jerk for eq 2.13, on the jerk increment with integral action). q_x: diagonal of
    the state weight Q_x, (position, velocity, acceleration) terms; Kajita uses zero.
    integral_action: True for Kajita 2003's servo form with the ZMP-error integral, False for eqs
    2.13-2.16 as printed. riccati_rel_tol / riccati_max_iterations: stopping rule of the Riccati
    iteration (relative change of P, max-norm).
    """
    dt_s: float = 0.005
    com_height_m: float = 0.55
    gravity_m_per_s2: float = 9.81
    preview_horizon_s: float = 1.6
    q_e: float = 1.0
    r_jerk: float = 1e-6
    q_x: tuple = (0.0, 0.0, 0.0)
    integral_action: bool = True
    riccati_rel_tol: float = 1e-13
    riccati_max_iterations: int = 200_000

    def __post_init__(self):
        _check_number("dt_s", self.dt_s, 0.0, 0.1, lo_open=True)
        _check_number("com_height_m", self.com_height_m, 0.0, 10.0, lo_open=True)
        _check_number("gravity_m_per_s2", self.gravity_m_per_s2, 0.0, 100.0, lo_open=True)
        _check_number("preview_horizon_s", self.preview_horizon_s, 0.0, 60.0, lo_open=True)
        if round(self.preview_horizon_s / self.dt_s) < 1:
            raise ConfigError(f"{_PREFIX}.preview_horizon_s",
                              f"must be at least one sample (dt_s = {self.dt_s}), "
                              f"got {self.preview_horizon_s!r}")
        _check_number("q_e", self.q_e, 0.0, lo_open=True)
        _check_number("r_jerk", self.r_jerk, 0.0, lo_open=True)
        if not (isinstance(self.q_x, (tuple, list)) and len(self.q_x) == 3):
            raise ConfigError(f"{_PREFIX}.q_x",
                              f"must be three weights (position, velocity, acceleration), "
                              f"got {self.q_x!r}")
        for i, w in enumerate(self.q_x):
            _check_number(f"q_x[{i}]", w, 0.0)
        if not isinstance(self.integral_action, bool):
            raise ConfigError(f"{_PREFIX}.integral_action",
                              f"must be true or false, got {self.integral_action!r}")
        _check_number("riccati_rel_tol", self.riccati_rel_tol, 0.0, 1e-3, lo_open=True)
        if (isinstance(self.riccati_max_iterations, bool)
                or not isinstance(self.riccati_max_iterations, int)
                or self.riccati_max_iterations < 1):
            raise ConfigError(f"{_PREFIX}.riccati_max_iterations",
                              f"must be a positive integer, got {self.riccati_max_iterations!r}")

    @property
    def preview_steps(self) -> int:
        """N, the number of future reference samples the law uses."""
        return int(round(self.preview_horizon_s / self.dt_s))


def cart_table_model(dt_s: float, com_height_m: float, gravity_m_per_s2: float):
    """Discrete cart-table model with jerk input, eqs 2.4-2.10 (exact zero-order hold).

    Returns (A (3, 3), b (3,), c (3,)): ``x_{k+1} = A x_k + b u_k``, ``p_k = c x_k`` with
    ``x = [x_m, xd_m_s, xdd_m_s2]``, ``u`` the jerk in m/s^3 and ``p`` the ZMP in m.
    """
    t = dt_s
    a = np.array([[1.0, t, t * t / 2.0],
                  [0.0, 1.0, t],
                  [0.0, 0.0, 1.0]])
    b = np.array([t ** 3 / 6.0, t * t / 2.0, t])
    c = np.array([1.0, 0.0, -com_height_m / gravity_m_per_s2])   # eq 2.1 / 2.10
    return a, b, c


def solve_riccati_by_iteration(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: float,
                               rel_tol: float = 1e-13, max_iterations: int = 200_000):
    """P of the discrete algebraic Riccati equation (2.16), single input.

    ``P = A'PA + Q - A'Pb (R + b'Pb)^-1 b'PA``, found by running the recursion from ``P = Q``
    until ``max|P_{k+1} - P_k| <= rel_tol * max|P_{k+1}|``. a: (n, n); b: (n,); q: (n, n)
    symmetric positive semidefinite; r > 0. Returns (P (n, n), iterations).
    Raises ArithmeticError if it does not converge (an unstabilisable or undetectable pair).
    """
    p = np.array(q, dtype=float)
    at = a.T
    for k in range(1, max_iterations + 1):
        pa = p @ a
        pb = p @ b
        bpa = b @ pa                      # b'PA, (n,)
        p_next = at @ pa + q - np.outer(bpa, bpa) / (r + b @ pb)
        p_next = 0.5 * (p_next + p_next.T)
        change = np.max(np.abs(p_next - p))
        p = p_next
        if not np.all(np.isfinite(p)):
            break
        if change <= rel_tol * np.max(np.abs(p)):
            return p, k
    raise ArithmeticError(f"Riccati iteration did not converge in {max_iterations} iterations")


@dataclass(frozen=True)
class PreviewGains:
    """Gains of the preview law, in the one form both laws share.

    ``u_k = -g_i * sum_{i<=k} (p_i - p_ref_i) - g_x @ x_k - g_p @ p_ref[k+1 : k+N+1]``.
    g_i: integral gain G_i (0 for eq 2.13). g_x: (3,) state feedback (G_x, or K of 2.14).
    g_p: (N,) preview gains G_p(1..N) (or -f_1..-f_N of 2.15). p: the Riccati solution (4x4
    augmented, or 3x3). a, b, c: the model of eqs 2.9-2.10. iterations: Riccati iterations used.
    """
    g_i: float
    g_x: np.ndarray
    g_p: np.ndarray
    p: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    iterations: int


def preview_gains(config: ZmpPreviewConfig) -> PreviewGains:
    """Solve (2.16), then build the state-feedback and preview gains (2.14-2.15 or servo form)."""
    a, b, c = cart_table_model(config.dt_s, config.com_height_m, config.gravity_m_per_s2)
    n_preview = config.preview_steps
    q_x = np.diag(np.asarray(config.q_x, dtype=float))
    r = float(config.r_jerk)
    if config.integral_action:
        a_aug = np.zeros((4, 4))
        a_aug[0, 0] = 1.0
        a_aug[0, 1:] = c @ a
        a_aug[1:, 1:] = a
        b_aug = np.concatenate(([c @ b], b))
        q_aug = np.zeros((4, 4))
        q_aug[0, 0] = config.q_e
        q_aug[1:, 1:] = q_x
        p, iterations = solve_riccati_by_iteration(a_aug, b_aug, q_aug, r,
                                                   config.riccati_rel_tol,
                                                   config.riccati_max_iterations)
        s = r + b_aug @ p @ b_aug
        k_aug = (b_aug @ p @ a_aug) / s                       # [G_i, G_x]
        a_cl_t = (a_aug - np.outer(b_aug, k_aug)).T
        g_p = np.empty(n_preview)
        g_p[0] = -k_aug[0]                                    # G_p(1) = -G_i
        x_j = -a_cl_t @ p[:, 0]                               # X(1) = -A_c' P I~
        for j in range(1, n_preview):
            g_p[j] = (b_aug @ x_j) / s                        # G_p(j+1) = s^-1 b~' X(j)
            x_j = a_cl_t @ x_j
        return PreviewGains(float(k_aug[0]), k_aug[1:].copy(), g_p, p, a, b, c, iterations)
    q = config.q_e * np.outer(c, c) + q_x                     # c' Q c (+ Q_x) in eq 2.16
    p, iterations = solve_riccati_by_iteration(a, b, q, r, config.riccati_rel_tol,
                                               config.riccati_max_iterations)
    s = r + b @ p @ b
    k = (b @ p @ a) / s                                       # eq 2.14
    a_cl_t = (a - np.outer(b, k)).T
    f = np.empty(n_preview)
    v = c * config.q_e                                        # [(A - bK)']^0 c' Q
    for i in range(n_preview):
        f[i] = (b @ v) / s                                    # eq 2.15, f_{i+1}
        v = a_cl_t @ v
    return PreviewGains(0.0, k, -f, p, a, b, c, iterations)


class ZmpPreviewController:
    """The preview controller stepped one sample at a time over one or several axes.

    Axes (x, y, ...) are columns: a state of shape (3,) is one axis, (3, m) is m axes stepped
    together with the same gains. ``com_state0``: initial ``[x_m, xd_m_s, xdd_m_s2]`` per axis
    (default one axis at rest at 0).
    """

    def __init__(self, config: ZmpPreviewConfig, com_state0: np.ndarray | None = None):
        if not isinstance(config, ZmpPreviewConfig):
            raise ConfigError(_PREFIX, f"must be a ZmpPreviewConfig, got {type(config).__name__}")
        self.config = config
        self.gains = preview_gains(config)
        self.reset(np.zeros(3) if com_state0 is None else com_state0)

    @property
    def preview_steps(self) -> int:
        return self.gains.g_p.shape[0]

    def reset(self, com_state0: np.ndarray) -> None:
        """Restart at ``com_state0`` ((3,) or (3, m)), with the ZMP-error integral cleared."""
        x = np.array(com_state0, dtype=float)
        if x.ndim not in (1, 2) or x.shape[0] != 3:
            raise ValueError(f"com_state0 must have shape (3,) or (3, m), got {x.shape}")
        self._x = x
        self._error_sum_m = np.zeros(x.shape[1:])

    @property
    def com_state(self) -> np.ndarray:
        """Current ``[x_m, xd_m_s, xdd_m_s2]``, shape (3,) or (3, m)."""
        return self._x.copy()

    @property
    def zmp_m(self):
        """ZMP of the current state, eq 2.5."""
        return self.gains.c @ self._x

    def step(self, zmp_ref_future_m: np.ndarray):
        """Advance one sample T.

        zmp_ref_future_m: (N+1,) or (N+1, m) ZMP reference in m, row 0 at the current sample k
        (used by the integral action), rows 1..N at k+1..k+N (the preview).
        Returns (com_state (3,) or (3, m) at k+1, zmp_m (scalar or (m,)) at k+1).
        """
        g = self.gains
        ref = np.asarray(zmp_ref_future_m, dtype=float)
        n = self.preview_steps
        if ref.shape != (n + 1,) + self._x.shape[1:]:
            raise ValueError(f"zmp_ref_future_m must have shape {(n + 1,) + self._x.shape[1:]}, "
                             f"got {ref.shape}")
        self._error_sum_m = self._error_sum_m + (g.c @ self._x - ref[0])
        u_jerk = (-g.g_i * self._error_sum_m - g.g_x @ self._x
                  - np.tensordot(g.g_p, ref[1:], axes=(0, 0)))
        self._x = g.a @ self._x + np.multiply.outer(g.b, u_jerk)
        return self._x.copy(), g.c @ self._x


@dataclass(frozen=True)
class ZmpReference:
    """A ZMP reference built from footsteps (section 2.3.2 step 2, the red line of Fig 2.7).

    t_s: (K,) sample times from 0. zmp_ref_m: (K, 2). support_index: (K,) index into the
    footsteps of the single-support foot, -1 in double support.
    """
    t_s: np.ndarray
    zmp_ref_m: np.ndarray
    support_index: np.ndarray


def zmp_reference_from_footsteps(footsteps_m: np.ndarray, single_support_s: float,
                                 double_support_s: float, dt_s: float, hold_s: float = 1.0,
                                 zmp_start_m: np.ndarray | None = None,
                                 zmp_end_m: np.ndarray | None = None) -> ZmpReference:
    """Piecewise-linear ZMP reference through the support-foot centres.

    footsteps_m: (n, 2) centres P_0..P_{n-1} of the successive single-support feet (the swing foot
    of single support i lands at P_{i+1}). The robot stands for hold_s with the ZMP at
    zmp_start_m (default the midpoint of P_0 and P_1, its initial double stance), shifts it
    linearly to P_0 over double_support_s, then for each footstep holds it at P_i for
    single_support_s and shifts it linearly to P_{i+1} over double_support_s; after the last it
    shifts to zmp_end_m (default the midpoint of the last two) and holds for hold_s.
    """
    steps = np.asarray(footsteps_m, dtype=float)
    if steps.ndim != 2 or steps.shape[1] != 2 or steps.shape[0] < 2:
        raise ValueError(f"footsteps_m must have shape (n >= 2, 2), got {steps.shape}")
    for name, value in (("single_support_s", single_support_s),
                        ("double_support_s", double_support_s), ("dt_s", dt_s),
                        ("hold_s", hold_s)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
    start = 0.5 * (steps[0] + steps[1]) if zmp_start_m is None else np.asarray(zmp_start_m, float)
    end = 0.5 * (steps[-1] + steps[-2]) if zmp_end_m is None else np.asarray(zmp_end_m, float)

    def samples(duration_s: float) -> int:
        return max(1, int(round(duration_s / dt_s)))

    segments, support = [], []

    def hold(point, duration_s, index):
        k = samples(duration_s)
        segments.append(np.tile(point, (k, 1)))
        support.append(np.full(k, index))

    def shift(p_from, p_to, duration_s):
        k = samples(duration_s)
        s = (np.arange(k) + 1.0) / k                       # reaches p_to at the end
        segments.append(p_from + np.outer(s, p_to - p_from))
        support.append(np.full(k, -1))

    hold(start, hold_s, -1)
    shift(start, steps[0], double_support_s)
    for i in range(steps.shape[0]):
        hold(steps[i], single_support_s, i)
        nxt = steps[i + 1] if i + 1 < steps.shape[0] else end
        shift(steps[i], nxt, double_support_s)
    hold(end, hold_s, -1)
    zmp = np.concatenate(segments)
    return ZmpReference(np.arange(zmp.shape[0]) * dt_s, zmp, np.concatenate(support))


@dataclass(frozen=True)
class ZmpPlan:
    """CoM and ZMP trajectories of a footstep plan (Fig 2.7), all (K, 2) in m, m/s, m/s^2.

    reference: the ZMP reference tracked. com_m / com_vel_m_s / com_acc_m_s2: the planned CoM at
    the reference's sample times. zmp_m: the cart-table ZMP of that CoM (eq 2.1).
    """
    reference: ZmpReference
    com_m: np.ndarray
    com_vel_m_s: np.ndarray
    com_acc_m_s2: np.ndarray
    zmp_m: np.ndarray

    @property
    def t_s(self) -> np.ndarray:
        return self.reference.t_s


def plan_com_trajectory(config: ZmpPreviewConfig, footsteps_m: np.ndarray,
                        single_support_s: float, double_support_s: float, hold_s: float = 1.0,
                        zmp_start_m: np.ndarray | None = None,
                        zmp_end_m: np.ndarray | None = None,
                        controller: ZmpPreviewController | None = None) -> ZmpPlan:
    """Section 2.3.2 steps 1-3: footsteps -> ZMP reference -> preview control -> CoM trajectory.

    The CoM starts at rest over the first reference point; the reference is padded with its last
    value for the final preview. Arguments as `zmp_reference_from_footsteps`; ``controller``
    reuses already computed gains (it is reset here).
    """
    reference = zmp_reference_from_footsteps(footsteps_m, single_support_s, double_support_s,
                                             config.dt_s, hold_s, zmp_start_m, zmp_end_m)
    if controller is None:
        controller = ZmpPreviewController(config)
    n = controller.preview_steps
    zmp_ref = reference.zmp_ref_m
    k_total = zmp_ref.shape[0]
    padded = np.concatenate([zmp_ref, np.tile(zmp_ref[-1], (n, 1))])
    x0 = np.zeros((3, 2))
    x0[0] = zmp_ref[0]
    controller.reset(x0)
    states = np.empty((k_total, 3, 2))
    states[0] = x0
    for k in range(k_total - 1):
        states[k + 1], _ = controller.step(padded[k:k + n + 1])
    zmp = np.einsum("i,kij->kj", controller.gains.c, states)
    return ZmpPlan(reference, states[:, 0].copy(), states[:, 1].copy(), states[:, 2].copy(), zmp)
