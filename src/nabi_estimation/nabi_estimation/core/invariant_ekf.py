"""The contact-aided invariant EKF (Hartley et al. 2020) on the same inputs as `ekf.LegImuEkf`.

Method: R. Hartley, M. Ghaffari, R. M. Eustice, J. W. Grizzle, "Contact-aided invariant extended
Kalman filtering for robot state estimation", IJRR 39(4), 2020 -- the right-invariant filter with
the IMU biases appended ("imperfect IEKF", their section 6). No ROS.

State: X in SE_{2+N}(3), N = 2 feet, and the biases theta = (b_f, b_w):
    X = [[R_WB, v, r, d_front, d_back], [0, I_5]]
v, r the base velocity and position, d_i the contact point of foot i, all in the odom frame W
(the same quantities as the dissertation's filter, eqs 4.42-4.43; d_i = p_i there).

Error: X = exp(xi) X_hat (a left perturbation: the inverse of the right-invariant error
eta = X_hat X^-1), b = b_hat + zeta. xi = (xi_R, xi_v, xi_r, xi_d1, xi_d2) is in W; the 21-vector
is stored in `ekf.ERROR_STATE_SLICES` order (r, v, R, feet, b_f, b_w) so that the divergence
checks, the diagnostics and the node read both filters alike. With X = exp(xi) X_hat, to first
order x = x_hat + xi_R x x_hat + xi_x for each of v, r, d_i, and R = exp(xi_R) R_hat.

Error dynamics (derived for this convention; Hartley eq 60 with the bias columns): with
w_hat = w~ - b_w_hat, f_hat = f~ - b_f_hat,
    d/dt xi_R  = -R zeta_w                                - R n_w
    d/dt xi_v  = g^ xi_R - v^ R zeta_w - R zeta_f          - v^ R n_w - R n_f
    d/dt xi_r  = xi_v    - r^ R zeta_w                     - r^ R n_w
    d/dt xi_di =         - d_i^ R zeta_w                   - d_i^ R n_w + R n_di
    d/dt zeta  = n_b
(x^ the cross-product matrix, R = R_hat.) Without the biases A does not depend on the state: the
error of the group part evolves independently of the estimate (log-linear, Theorem 2 of Barrau &
Bonnabel 2017), which is what makes the filter consistent where the linearised EKF is not (the
EKF's F depends on the estimated R and f). The transition over dt is
Phi = I + A dt + (A dt)^2 / 2, the discrete noise Phi G Q_c G^T Phi^T dt (Hartley eq 63's
approximation), G the noise matrix above.

The mean propagates exactly as in `ekf.propagate_nominal` (eqs 4.48-4.53): the two filters differ
in the error they linearise, not in the model.

Measurement, the leg kinematics (4.55-4.62) in its invariant form: s~_i = R^T (d_i + rho_i - r) + n_i
(rho_i the rolling displacement of `LegImuEkf._roll`, a known input), written in W:
    y_i = R_hat s~_i - (d_i_hat + rho_i - r_hat) = xi_di - xi_r + R_hat n_i
so H_i = [-I (r), 0, 0, I (d_i), 0, 0] is constant and the noise R_hat R_i R_hat^T (4.61 rotated).
The correction is X_hat+ = exp(K y) X_hat, b_hat+ = b_hat + K y, with exp of SE_K(3):
    exp(xi) = [[exp(xi_R), J_l(xi_R) xi_v, J_l(xi_R) xi_r, J_l(xi_R) xi_d1, ...], [0, I]].
Touchdown: d_i = r + R s~_i gives xi_di = xi_r + R_hat n_i exactly -- independent of the
attitude error (the EKF's anchor has -R s^x dphi in it).
Flat ground: g = e_z^T d_i + n_g linearises to y = g - d_i,z = e_z^T (xi_di - d_i^ xi_R).

Covariance out: `covariance` and `pose_velocity_covariance` give the covariance in the EKF's
convention (additive r, v; the attitude error in B, R = R_hat exp(dphi)), what nav_msgs and the
benchmarks' NEES expect: dr = xi_r - r^ xi_R, dv = xi_v - v^ xi_R, dphi = R^T xi_R, the feet alike.
`invariant_covariance` is the filter's own.
"""
from __future__ import annotations

import numpy as np

from nabi_estimation.core.ekf import LegImuEkf
from nabi_estimation.core.ekf_model import (_POSE_IDX, ERR_BF, ERR_BW, ERR_FOOT, ERR_PHI, ERR_R, ERR_V,
                                            N_ERR, N_LEGS)
from nabi_estimation.core.so3 import exp_jr_flat, skew

_G_COLS = 3 * (4 + N_LEGS)   # noise inputs: n_w, n_f, n_d (per foot), n_bf, n_bw


def _left_jacobian(phi) -> tuple[np.ndarray, np.ndarray]:
    """exp(phi) and the left Jacobian J_l(phi) = J_r(phi)^T of SO(3), each (3, 3)."""
    ex, jr = exp_jr_flat(float(phi[0]), float(phi[1]), float(phi[2]))
    return np.array(ex).reshape(3, 3), np.array(jr).reshape(3, 3).T


class InvariantEkf(LegImuEkf):
    """The right-invariant EKF of Hartley et al. 2020 (module docstring), a drop-in for
    `LegImuEkf`: the same constructor, `initialize`, `step`, state access and diagnostics; the
    same `EkfConfig` (noise densities, gates, flat ground)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._A = np.zeros((N_ERR, N_ERR))
        self._A[ERR_R, ERR_V] = np.eye(3)
        self._G = np.zeros((N_ERR, _G_COLS))
        self._I = np.eye(N_ERR)
        # the rows of A and G with -x^ R in the gyro-bias / gyro-noise columns: v, r, d_1, d_2
        self._lever_rows = [ERR_V, ERR_R, *ERR_FOOT]
        # the group's vectors r, v, d_1, d_2 in the error-state vector, 3 by 3
        self._lever_idx = np.concatenate([np.arange(sl.start, sl.stop) for sl in self._lever_rows])
        self._skews = np.zeros((len(self._lever_rows), 3, 3))
        self._vector_idx = np.concatenate([np.arange(sl.start, sl.stop) for sl in (ERR_R, ERR_V, *ERR_FOOT)])

    def _take_noise(self, c) -> None:
        """LegImuEkf's, and the continuous noise densities q_c of the prediction (squared)."""
        super()._take_noise(c)
        foot = [c.foot_stance_noise_density_m_rts] * N_LEGS
        self._q_c = np.array([c.gyro_noise_density_rad_s_rthz] * 3 + [c.accel_noise_density_m_s2_rthz] * 3
                             + [v for d in foot for v in (d, d, d)]
                             + [c.accel_bias_random_walk_m_s3_rthz] * 3
                             + [c.gyro_bias_random_walk_rad_s2_rthz] * 3) ** 2

    # --- prediction ---------------------------------------------------------------------------
    def _predict(self, dt: float, w: list, f: list) -> None:
        x, R = self._x, self._R
        b = x[ERR_BF.start:ERR_BW.stop].tolist()
        wx, wy, wz = w[0] - b[3], w[1] - b[4], w[2] - b[5]
        fx, fy, fz = f[0] - b[0], f[1] - b[1], f[2] - b[2]
        self._omega_B = [wx, wy, wz]
        self._dt = dt
        self._q_c[3:6] = self._accel_variance_density(dt, f)
        if self._note_accel:
            self._note_world_accel(fx, fy, fz)
        self._transition_invariant(dt)
        # the mean, as the EKF's (4.48-4.50)
        a = R @ np.array((fx, fy, fz))
        a[2] -= self._g
        v = x[ERR_V].copy()
        x[ERR_R] += dt * v + 0.5 * dt * dt * a
        x[ERR_V] += dt * a
        ex, _ = exp_jr_flat(wx * dt, wy * dt, wz * dt)
        self._R = R @ np.array(ex).reshape(3, 3)
        P = self._P
        np.matmul(self._F, P, out=self._P_tmp)
        np.matmul(self._P_tmp, self._F.T, out=P)
        P += self._Q

    def _transition_invariant(self, dt: float) -> None:
        """Phi (self._F) and the discrete noise (self._Q) at the current estimate, before the
        mean moves (module docstring)."""
        A, G, x, R = self._A, self._G, self._x, self._R
        A[ERR_V, ERR_PHI] = ((0.0, self._g, 0.0), (-self._g, 0.0, 0.0), (0.0, 0.0, 0.0))   # g^, g = -g e_z
        A[ERR_PHI, ERR_BW] = -R
        A[ERR_V, ERR_BF] = -R
        # -x^ R for x = v, r, d_1, d_2 at once: column j of x^ R is x cross R[:, j]
        lx, ly, lz = x[self._lever_idx].reshape(-1, 3).T      # v, r, d_1, d_2
        K = self._skews
        K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -lz, ly, -lx
        K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = lz, -ly, lx
        xR = -(K @ R)
        for rows, block in zip(self._lever_rows, xR):
            A[rows, ERR_BW] = block
            G[rows, 0:3] = block
        G[ERR_PHI, 0:3] = -R
        G[ERR_V, 3:6] = -R
        for i in range(N_LEGS):
            G[ERR_FOOT[i], 6 + 3 * i:9 + 3 * i] = R
            self._q_c[6 + 3 * i:9 + 3 * i] = self._foot_variance_density(i)
        k = 6 + 3 * N_LEGS
        G[ERR_BF, k:k + 3] = np.eye(3)
        G[ERR_BW, k + 3:k + 6] = np.eye(3)
        Adt = A * dt
        Phi = self._F
        np.add(self._I, Adt, out=Phi)
        Phi += 0.5 * (Adt @ Adt)
        PhiG = Phi @ G
        self._Q = (PhiG * self._q_c) @ PhiG.T * dt

    def transition_jacobian(self, dt_s: float, gyro_rad_s, accel_m_s2) -> np.ndarray:
        """Phi (21, 21) at the current estimate (it does not depend on the IMU sample)."""
        self._transition_invariant(float(dt_s))
        return self._F.copy()

    def process_noise(self, dt_s: float) -> np.ndarray:
        self._transition_invariant(float(dt_s))
        return self._Q.copy()

    # --- the kinematic update ------------------------------------------------------------------
    def _make_buffers(self, legs, ground):
        """The kinematic rows of H are constant (module docstring): filled once per leg set."""
        b = super()._make_buffers(legs, ground)
        b.H[:b.n_k] = 0.0
        for k, i in enumerate(legs):
            b.H[3 * k:3 * k + 3, ERR_R] = -np.eye(3)
            b.H[3 * k:3 * k + 3, ERR_FOOT[i]] = np.eye(3)
        return b

    def _fill_H(self, b) -> tuple[list, list]:
        """The innovation y_i = R s~_i - (d_i + rho_i - r) in W (module docstring); H_i = [-I (r),
        0, 0, I (d_i), 0, 0] is constant, filled in the constructor."""
        R = self._R
        x = self._x
        legs = b.legs
        if not legs:
            return [], []
        e = np.stack([x[ERR_FOOT[i]] for i in legs]) + np.array([self._roll_W[i] for i in legs]) - x[ERR_R]
        y = self._s_meas[list(legs)] @ R.T - e
        return (e @ R).tolist(), y.ravel().tolist()

    def _measurement_noise(self, b) -> None:
        """R R_i R^T with R_i = R_s + J_i R_alpha J_i^T (4.61)."""
        Rm = b.Rm
        Rm[:] = 0.0
        R = self._R
        var_s = self._kinematic_variance()
        for k, i in enumerate(b.legs):
            J = self._J[i]
            Ri = self._var_alpha * J @ J.T
            Ri.flat[::4] += var_s
            Rm[3 * k:3 * k + 3, 3 * k:3 * k + 3] = R @ Ri @ R.T
        Rm.flat[b.ground_diag] = self._var_g

    def measurement_jacobian(self, legs=tuple(range(N_LEGS))) -> np.ndarray:
        b = self._buffers[tuple(legs)]
        self._fill_H(b)
        return b.H.copy()

    def _inject(self, dx: np.ndarray) -> None:
        """X_hat <- exp(dx) X_hat on SE_K(3), the biases additive (module docstring)."""
        x = self._x
        E, Jl = _left_jacobian(dx[ERR_PHI])
        cols = self._vector_idx
        x[cols] = (x[cols].reshape(-1, 3) @ E.T + dx[cols].reshape(-1, 3) @ Jl.T).ravel()
        x[ERR_BF.start:ERR_BW.stop] += dx[ERR_BF.start:ERR_BW.stop]
        self._R = E @ self._R
        x[ERR_PHI] = 0.0

    def _anchor_foot(self, i: int) -> None:
        """d_i = r + R s~_i with xi_di = xi_r + R n_i: foot i's rows and columns are the
        position's, its own block the position's plus the rotated kinematic noise."""
        P, R = self._P, self._R
        fs = ERR_FOOT[i]
        J = self._J[i]
        Ri = self._var_alpha * J @ J.T
        Ri.flat[::4] += self._kinematic_variance()
        row = P[ERR_R, :].copy()
        Ppp = row[:, ERR_R] + R @ Ri @ R.T
        P[fs, :] = row
        P[:, fs] = row.T
        P[fs, fs] = 0.5 * (Ppp + Ppp.T)
        self._x[fs] = self._x[ERR_R] + R @ self._s_meas[i]
        self._roll_W[i] = [0.0, 0.0, 0.0]

    # --- flat ground ---------------------------------------------------------------------------
    def _fill_ground_H(self, b) -> None:
        """The ground rows depend on the feet's positions here (`_ground_H`)."""
        b.H[b.n_k:] = self._ground_H(b.ground)

    def _ground_H(self, feet) -> np.ndarray:
        """H_g = [-e_z^T d_i^ (R columns), e_z^T (foot i's z)] per foot (module docstring)."""
        H = np.zeros((len(feet), N_ERR))
        x = self._x
        phi = ERR_PHI.start
        for k, i in enumerate(feet):
            j = ERR_FOOT[i].start
            H[k, j + 2] = 1.0
            H[k, phi] = x[j + 1]       # -e_z^T d^ = (d_y, -d_x, 0)
            H[k, phi + 1] = -x[j]
        return H

    # --- the covariance in the EKF's convention --------------------------------------------------
    def _to_ekf_convention(self) -> np.ndarray:
        """T with (dr, dv, dphi, dp_i, db) = T xi (module docstring)."""
        T = np.eye(N_ERR)
        x = self._x
        T[ERR_R, ERR_PHI] = -skew(x[ERR_R])
        T[ERR_V, ERR_PHI] = -skew(x[ERR_V])
        T[ERR_PHI, ERR_PHI] = self._R.T
        for fs in ERR_FOOT:
            T[fs, ERR_PHI] = -skew(x[fs])
        return T

    @property
    def invariant_covariance(self) -> np.ndarray:
        """The filter's own covariance of (xi, zeta) (21, 21), ERROR_STATE_SLICES order."""
        return self._P.copy()

    @property
    def covariance(self) -> np.ndarray:
        """The covariance (21, 21) in `LegImuEkf`'s convention (module docstring)."""
        T = self._to_ekf_convention()
        return T @ self._P @ T.T

    def pose_velocity_covariance(self) -> tuple[np.ndarray, np.ndarray]:
        P = self.covariance
        return P[_POSE_IDX], P[ERR_V, ERR_V]

    def diagnostics(self):
        d = super().diagnostics()
        std = np.sqrt(np.maximum(self.covariance.diagonal(), 0.0))
        d.position_std_m, d.velocity_std_m_s, d.attitude_std_rad = std[ERR_R], std[ERR_V], std[ERR_PHI]
        return d

