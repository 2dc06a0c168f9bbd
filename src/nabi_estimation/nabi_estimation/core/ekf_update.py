"""The EKF's measurement update, its hot path: the stacked kinematic (4.55-4.62) and flat-ground
rows of the stance feet, touchdown, gating and re-anchoring (`ekf_model` has the equations and
the reference `predicted_foot_measurement`). No ROS.

`EkfUpdate` is a part of `ekf.LegImuEkf` (a mixin): its methods work on the filter's state, set
up in `LegImuEkf.__init__` (``_x``, ``_R``, ``_P``, the kinematics ``_s_meas`` and ``_J``, the
preallocated `_UpdateBuffers` per set of stance legs). Each update leaves an `UpdateRecord`
in ``_last`` for the diagnostics and the divergence checks.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from nabi_estimation.core.ekf_model import _F0, ERR_FOOT, ERR_PHI, ERR_R, N_ERR, N_LEGS
from nabi_estimation.core.so3 import exp_flat, skew


def _block_nis(S: list, y: list, m: int) -> list:
    """y_k^T S_kk^-1 y_k for each 3x3 diagonal block k of S (nested lists), closed form.

    The marginal NIS of foot k (3 dof): adj(A) / det(A) for the symmetric block
    A = [[a, b, c], [b, d, e], [c, e, f]]. NaN when the block is singular.
    """
    out = []
    for k in range(m):
        i = 3 * k
        r0, r1, r2 = S[i], S[i + 1], S[i + 2]
        a, b, c, d, e, f = r0[i], r0[i + 1], r0[i + 2], r1[i + 1], r1[i + 2], r2[i + 2]
        y0, y1, y2 = y[i], y[i + 1], y[i + 2]
        A00, A01, A02 = d * f - e * e, c * e - b * f, b * e - c * d
        A11, A12, A22 = a * f - c * c, b * c - a * e, a * d - b * b
        det = a * A00 + b * A01 + c * A02
        quad = (A00 * y0 * y0 + A11 * y1 * y1 + A22 * y2 * y2
                + 2.0 * (A01 * y0 * y1 + A02 * y0 * y2 + A12 * y1 * y2))
        out.append(quad / det if det > 0.0 else math.nan)
    return out


class _UpdateBuffers:
    """Preallocated matrices of the stacked update for one set of stance legs (contiguous) and
    one set of feet whose ground height is measured: 3 rows per leg, then 1 per ground foot."""

    def __init__(self, legs: tuple[int, ...], ground: tuple[int, ...] = ()):
        n_k = 3 * len(legs)
        n = n_k + len(ground)
        self.legs = legs
        self.ground = ground
        self.n_k = n_k
        self.H = np.zeros((n, N_ERR))
        # flat indices of H's non-zero blocks, leg by leg: -R^T (r), s^x (phi), R^T (foot)
        idx = np.arange(n * N_ERR).reshape(n, N_ERR)
        self.H_idx = np.concatenate([np.concatenate([
            idx[3 * k:3 * k + 3, ERR_R].ravel(), idx[3 * k:3 * k + 3, ERR_PHI].ravel(),
            idx[3 * k:3 * k + 3, ERR_FOOT[i]].ravel()]) for k, i in enumerate(legs)] or [[]]
                                    ).astype(int)
        self.Rm = np.zeros((n, n))
        self.ground_diag = [n_k * n + n_k + k * (n + 1) for k in range(len(ground))]
        self.S = np.zeros((n, n))
        self.I_n = np.eye(N_ERR)


class UpdateRecord(NamedTuple):
    """What the last stacked update did, for `LegImuEkf.diagnostics` and the divergence checks.

    buffers: its `_UpdateBuffers` (the legs, H, S); innovation: y (3 per leg, then 1 per ground
    foot); nis: each leg's NIS (3 dof); rejected: each leg gated by nis_gate; attempt: when a
    gated foot made the update run again without it, the record of the full attempt (its
    gated foot's NIS stays in the diagnostics), else None.
    """
    buffers: "_UpdateBuffers"
    innovation: np.ndarray
    nis: list
    rejected: list
    attempt: "UpdateRecord | None" = None


class EkfUpdate:
    """The measurement update of `ekf.LegImuEkf` (module docstring)."""

    def _kinematic_variance(self) -> float:
        """R_s's variance now [m^2]: R_s + k_k^2 |a_W|^2 (kinematics_accel_noise_gain)."""
        return self._var_s + self._k_k2 * self._a_W2

    def _kinematics(self, q: np.ndarray) -> None:
        self._s_meas, self._J = self._feet.compute(q)   # (4.56), (4.60)

    def _roll(self, stance: list) -> None:
        """Advance the rolling displacement d_i of the stance feet over the last interval.

        The foot is a capsule of radius rho across the tibia's y axis a. Rolling without slip on
        flat ground moves its centre by v_c = rho (w_T . a) a x e_z, w_T the tibia's angular
        rate; the filter's contact point is the virtual point p_i = c_i - d_i that stays put,
        d_i = integral of v_c since touchdown. The tibia's rotation about a over the interval is
        its rotation relative to B (from the kinematics) plus the base's (gyro, bias-corrected).
        """
        now = self._feet.R_B_foot.tolist()
        prev = self._R_B_foot_prev
        self._R_B_foot_prev = now
        R = self._R.ravel().tolist()
        wx, wy, wz = self._omega_B
        dt, rho = self._dt, self._rho
        for i in stance:
            (p00, _, p02), (p10, _, p12), (p20, _, p22) = prev[i]
            (n00, a0, n02), (n10, a1, n12), (n20, a2, n22) = now[i]   # column 1: the axis a
            # rotation of the tibia about its y axis relative to B: M = P^T N, the angle is
            # atan2(M02 - M20, M00 + M22)
            dtheta = (math.atan2(p00 * n02 + p10 * n12 + p20 * n22 - p02 * n00 - p12 * n10
                                 - p22 * n20,
                                 p00 * n00 + p10 * n10 + p20 * n20 + p02 * n02 + p12 * n12
                                 + p22 * n22)
                      + dt * (wx * a0 + wy * a1 + wz * a2))
            ax = R[0] * a0 + R[1] * a1 + R[2] * a2          # a in W
            ay = R[3] * a0 + R[4] * a1 + R[5] * a2
            d = self._roll_W[i]
            d[0] += rho * dtheta * ay                       # rho dtheta (a x e_z)
            d[1] -= rho * dtheta * ax

    def update(self, q_joints_rad, contact) -> None:
        """Kinematic update (4.55-4.62) of the stance feet from the joint angles (6,), rad.

        A foot that has just touched down is re-initialised from the kinematics instead; a foot
        in the air gets no update (its process noise is the inflated one).
        """
        c = [bool(contact[i]) for i in range(N_LEGS)]
        self._kinematics(q_joints_rad)
        stance = []
        for i in range(N_LEGS):
            if c[i] and not self._contact[i]:
                self._anchor_foot(i)   # touchdown
                if self._ground_z != self._ground_z:   # NaN: started in the air
                    self._ground_z = float(self._x[ERR_FOOT[i]][2])
            elif c[i]:
                stance.append(i)
        if self._rho > 0.0:
            if stance:
                self._roll(stance)
            else:
                self._R_B_foot_prev = self._feet.R_B_foot.tolist()
        ground, ground_y = self._ground_rows(c) if self._flat else ((), [])
        self._contact = c
        self._last = None
        if stance or ground:
            self._stacked_update(tuple(stance), ground, ground_y)

    def _ground_rows(self, contact: list) -> tuple[tuple[int, ...], list]:
        """The flat-ground measurement (module docstring) of the feet on the ground within the
        gate: g = p_i,z + n_g, H_g = e_z in foot i's columns, rows of this step's stacked update.
        Returns the feet and their innovations g - p_i,z; re-levels a lost estimate."""
        g = self._ground_z
        gate = self.config.ground_height_gate_m
        feet, ys, off = [], [], []
        for i in range(N_LEGS):
            if not contact[i]:
                self._ground_y[i] = math.nan
                continue
            y = g - float(self._x[_F0 + 3 * i + 2])
            self._ground_y[i] = y
            if not abs(y) <= gate:   # (NaN too: no plane yet)
                self.ground_rejected += 1
                if y == y:
                    off.append(y)
                continue
            feet.append(i)
            ys.append(y)
        if feet:
            self._ground_lost_s = 0.0
        elif off:
            self._relevel_if_lost(off)
        return tuple(feet), ys

    def _relevel_if_lost(self, off: list) -> None:
        """Every foot on the ground beyond the gate for ``ground_relevel_s`` of stance: the
        estimate, not the ground, has moved (a reset in the air, a starved estimator's lost
        samples: the gate would keep the plane out for good). The base and the feet are moved
        by the feet's mean height error, onto the plane; counted in `ground_relevels`."""
        self._ground_lost_s += self._dt
        if self._ground_lost_s < self.config.ground_relevel_s:
            return
        dz = sum(off) / len(off)
        x = self._x
        x[2] += dz
        for fs in ERR_FOOT:
            x[fs.start + 2] += dz
        self.ground_relevels += 1
        self._ground_lost_s = 0.0

    def _ground_H(self, feet) -> np.ndarray:
        """H_g of the feet's ground measurements: e_z in each foot's columns."""
        H = np.zeros((len(feet), N_ERR))
        for k, i in enumerate(feet):
            H[k, _F0 + 3 * i + 2] = 1.0
        return H

    def _make_buffers(self, legs: tuple[int, ...], ground: tuple[int, ...]) -> _UpdateBuffers:
        b = _UpdateBuffers(legs, ground)
        if ground:
            b.H[b.n_k:] = self._ground_H(ground)   # constant here; _fill_ground_H refills it
        return b

    def _fill_ground_H(self, b: _UpdateBuffers) -> None:
        """The ground rows of H at the current state: constant in this filter (e_z)."""

    def _track_nis(self, kind: int, nis_per_dof: float) -> None:
        """The running mean NIS per degree of freedom of one kind of update (0 kinematics,
        1 ground; module docstring), in the IMU's time; single-sample steps only."""
        if self._dt > self.config.max_sample_interval_s:
            return
        m = self._mean_nis[kind]
        if m != m:
            self._mean_nis[kind] = nis_per_dof
            return
        a = min(1.0, self._dt / self.config.nis_window_s)
        self._mean_nis[kind] = m + a * (nis_per_dof - m)

    def _fill_H(self, b: _UpdateBuffers) -> tuple[list, list]:
        """H for the legs of ``b`` at the current state (4.62):
        H_k = [-R^T, 0, s_hat_k^x, R^T in foot k's columns, 0, 0].

        Returns s_hat (m lists of 3, base frame) and the innovation y = s~ - s_hat (flat list).
        Python floats: two legs of 3-vectors are cheaper than a chain of tiny numpy calls.
        """
        R0, R1, R2, R3, R4, R5, R6, R7, R8 = self._R.ravel().tolist()
        RT = [R0, R3, R6, R1, R4, R7, R2, R5, R8]
        mRT = [-R0, -R3, -R6, -R1, -R4, -R7, -R2, -R5, -R8]
        x = self._x.tolist()
        r0, r1, r2 = x[0], x[1], x[2]
        meas = self._s_meas.tolist()
        s_hat, y, values = [], [], []
        for i in b.legs:
            d = self._roll_W[i]
            j = _F0 + 3 * i
            e0, e1, e2 = x[j] + d[0] - r0, x[j + 1] + d[1] - r1, x[j + 2] + d[2] - r2
            s0 = R0 * e0 + R3 * e1 + R6 * e2                 # s = R^T (p + d - r)
            s1 = R1 * e0 + R4 * e1 + R7 * e2
            s2 = R2 * e0 + R5 * e1 + R8 * e2
            s_hat.append([s0, s1, s2])
            m = meas[i]
            y += (m[0] - s0, m[1] - s1, m[2] - s2)
            values += mRT
            values += (0.0, -s2, s1, s2, 0.0, -s0, -s1, s0, 0.0)   # s_hat^x
            values += RT
        b.H.flat[b.H_idx] = values
        return s_hat, y

    def _measurement_noise(self, b: _UpdateBuffers) -> None:
        """R_i = R_s + J_i R_alpha J_i^T (4.61) into the block diagonal b.Rm, then the ground
        rows' variance on their diagonal."""
        var_s, var_a = self._kinematic_variance(), self._var_alpha
        Js = self._J.tolist()
        n = b.Rm.shape[0]
        flat = [0.0] * (n * n)
        for k, i in enumerate(b.legs):
            (a, b_, c), (d, e, f), (g, h, k_) = Js[i]
            xx = var_a * (a * a + b_ * b_ + c * c) + var_s
            xy = var_a * (a * d + b_ * e + c * f)
            xz = var_a * (a * g + b_ * h + c * k_)
            yy = var_a * (d * d + e * e + f * f) + var_s
            yz = var_a * (d * g + e * h + f * k_)
            zz = var_a * (g * g + h * h + k_ * k_) + var_s
            o = 3 * k * n + 3 * k
            flat[o:o + 3] = (xx, xy, xz)
            flat[o + n:o + n + 3] = (xy, yy, yz)
            flat[o + 2 * n:o + 2 * n + 3] = (xz, yz, zz)
        for o in b.ground_diag:
            flat[o] = self._var_g
        b.Rm.flat[:] = flat

    def _stacked_update(self, legs: tuple[int, ...], ground: tuple[int, ...] = (),
                        ground_y: list = ()) -> None:
        """One update with every measurement of this step: the kinematic rows of the stance
        ``legs`` (4.55-4.62) and the ground-height rows of the feet ``ground`` (innovations
        ``ground_y``). One update of stacked rows with independent noises is the sequential
        updates' result for the linear ground rows, at the cost of one."""
        b = self._joint_buffers.get((legs, ground))
        if b is None:
            b = self._joint_buffers[(legs, ground)] = self._make_buffers(legs, ground)
        P = self._P
        H = b.H
        _, y_list = self._fill_H(b)
        if ground:
            self._fill_ground_H(b)
            y_list = y_list + list(ground_y)
        y = np.array(y_list)
        self._measurement_noise(b)
        PHt = P @ H.T
        S = b.S
        np.matmul(H, PHt, out=S)
        S += b.Rm
        S_list = S.tolist()
        nis = _block_nis(S_list, y_list, len(legs))
        gate = self.config.nis_gate
        rejected = [not (n <= gate) for n in nis]  # NaN counts as rejected
        self._last = UpdateRecord(b, y, nis, rejected)
        if any(rejected):
            self._handle_rejection(legs, rejected, ground, ground_y)
            return
        if legs:
            for i in legs:
                self._rejected_steps[i] = 0
            self._all_rejected_steps = 0
            self._track_nis(0, sum(nis) / (3.0 * len(nis)))
        if ground:   # the marginal NIS per foot (1 dof), averaged
            n_k = b.n_k
            self._track_nis(1, sum(v * v / S_list[n_k + k][n_k + k]
                                   for k, v in enumerate(ground_y)) / len(ground))
        try:
            K = PHt @ np.linalg.inv(S)
        except np.linalg.LinAlgError:
            self._pending_reason = "singular innovation covariance"
            return
        dx = K @ y
        if self.config.joseph_form:   # P = (I - K H) P (I - K H)^T + K R K^T
            I_KH = b.I_n - K @ H
            np.matmul(I_KH, P, out=self._P_tmp)
            np.matmul(self._P_tmp, I_KH.T, out=P)
            P += K @ b.Rm @ K.T
        else:                          # P = P - K S K^T
            P -= PHt @ K.T
        self._inject(dx)

    def _handle_rejection(self, legs, rejected, ground=(), ground_y=()) -> None:
        kept = tuple(i for i, rej in zip(legs, rejected) if not rej)
        for i, rej in zip(legs, rejected):
            if rej:
                self._rejected_steps[i] += 1
        if kept:
            self._all_rejected_steps = 0
            for i in legs:
                if self._rejected_steps[i] > self.config.max_rejected_steps:
                    self._anchor_foot(i)   # the foot slipped: put it where the kinematics says
                    self._rejected_steps[i] = 0
                    # (its ground row, if any, measures the foot where it now is)
                    ground_y = [self._ground_z - float(self._x[_F0 + 3 * j + 2]) for j in ground]
        else:
            self._all_rejected_steps += 1
        if kept or ground:   # the rest of the step's measurements
            last = self._last
            self._stacked_update(kept, ground, ground_y)
            if self._last is not None:  # keep the gated foot's NIS in the diagnostics
                self._last = self._last._replace(attempt=last)

    def _inject(self, dx: np.ndarray) -> None:
        x = self._x
        x += dx
        ex = exp_flat(*x[ERR_PHI].tolist())
        np.matmul(self._R, np.array(ex).reshape(3, 3), out=self._R_tmp)
        self._R, self._R_tmp = self._R_tmp, self._R
        x[ERR_PHI] = 0.0

    def _anchor_foot(self, i: int) -> None:
        """(Re-)initialise foot i from the kinematics: p_i = r + R s~_i, with the covariance of
        that expression, dp_i = dr - R s~^x dphi + R n_i (n_i ~ N(0, R_i) of 4.61)."""
        P, R = self._P, self._R
        s = self._s_meas[i]
        fs = ERR_FOOT[i]
        A = np.zeros((3, N_ERR))
        A[:, ERR_R] = np.eye(3)
        A[:, ERR_PHI] = -R @ skew(s)
        J = self._J[i]
        Ri = self._var_alpha * J @ J.T
        Ri.flat[::4] += self._kinematic_variance()
        row = A @ P
        Ppp = row @ A.T + R @ Ri @ R.T
        P[fs, :] = row
        P[:, fs] = row.T
        P[fs, fs] = 0.5 * (Ppp + Ppp.T)
        self._x[fs] = self._x[ERR_R] + R @ s
        self._roll_W[i] = [0.0, 0.0, 0.0]
