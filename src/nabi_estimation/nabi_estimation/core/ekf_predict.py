"""The EKF's prediction, its hot path: eqs 4.48-4.53, F and Q_d per IMU sample (`ekf_model`
has the equations and the reference `propagate_nominal`). No ROS.

`EkfPrediction` is a part of `ekf.LegImuEkf` (a mixin): its methods work on the filter's state,
set up in `LegImuEkf.__init__` (``_x`` (21,) r, v, feet, biases; ``_R`` R_WB; ``_P``; the
preallocated ``_F``, ``_Q`` and their flat indices ``_F_idx``, ``_Q_idx``). Python floats where
the vectors are 3 long: a chain of tiny numpy calls costs more than the arithmetic.
"""
from __future__ import annotations

import numpy as np

from nabi_estimation.core.ekf_model import ERR_BF, ERR_BW, N_LEGS
from nabi_estimation.core.so3 import exp_jr_flat

_NOISE_DIFFERENCE_99 = 2.0 * 11.345
"""|f_k - f_k-1|^2 of white noise alone stays below this many sigma_f^2 / dt 99 % of the time."""


class EkfPrediction:
    """The prediction step of `ekf.LegImuEkf` (module docstring)."""

    def predict(self, dt_s: float, gyro_rad_s, accel_m_s2) -> None:
        """Prediction only (4.48-4.53) over dt_s [s] with the raw IMU sample (3,), (3,)."""
        w = np.asarray(gyro_rad_s, dtype=float).tolist()
        f = np.asarray(accel_m_s2, dtype=float).tolist()
        self._stamp += dt_s
        self._predict(float(dt_s), w, f)

    def _transition(self, dt, wx, wy, wz, fx, fy, fz, Rl):
        """Fill self._F for the current state (R_WB as the flat list Rl); return exp(dt w)."""
        ex, jr = exp_jr_flat(wx * dt, wy * dt, wz * dt)
        # R f^x, row i: [R_i1 fz - R_i2 fy, R_i2 fx - R_i0 fz, R_i0 fy - R_i1 fx]
        rk = []
        for i in (0, 3, 6):
            r0, r1, r2 = Rl[i], Rl[i + 1], Rl[i + 2]
            rk += (r1 * fz - r2 * fy, r2 * fx - r0 * fz, r0 * fy - r1 * fx)
        h = -0.5 * dt * dt
        m = -dt
        # F[r, phi] = -dt^2/2 R f^x, F[v, phi] = -dt R f^x, F[phi, phi] = exp(dt w)^T,
        # F[r, b_f] = -dt^2/2 R, F[v, b_f] = -dt R, F[phi, b_w] = -dt J_r(dt w)
        self._F.flat[self._F_idx] = (
            [h * e for e in rk] + [m * e for e in rk]
            + [ex[0], ex[3], ex[6], ex[1], ex[4], ex[7], ex[2], ex[5], ex[8]]
            + [h * e for e in Rl] + [m * e for e in Rl] + [m * e for e in jr] + [dt, dt, dt])
        return ex

    def _predict(self, dt: float, w: list, f: list) -> None:
        x, R, P = self._x, self._R, self._P
        xl = x.tolist()
        r0, r1, r2, v0, v1, v2 = xl[0:6]
        bf0, bf1, bf2, bw0, bw1, bw2 = xl[ERR_BF.start:ERR_BW.stop]
        wx, wy, wz = w[0] - bw0, w[1] - bw1, w[2] - bw2
        fx, fy, fz = f[0] - bf0, f[1] - bf1, f[2] - bf2
        self._omega_B = [wx, wy, wz]
        self._dt = dt
        # (every step: on the robot the IMU's stamps jitter, so dt changes from sample to sample,
        # and while hopping the adaptive accelerometer noise does too)
        Rl = R.ravel().tolist()
        # a_W = R f - g (R before this step, as in F): the nominal state's and the load terms'
        ax = Rl[0] * fx + Rl[1] * fy + Rl[2] * fz
        ay = Rl[3] * fx + Rl[4] * fy + Rl[5] * fz
        az = Rl[6] * fx + Rl[7] * fy + Rl[8] * fz - self._g
        self._a_W2 = ax * ax + ay * ay + az * az
        self._set_process_noise(dt, self._accel_variance_density(dt, f))
        ex = self._transition(dt, wx, wy, wz, fx, fy, fz, Rl)
        # nominal state (4.48-4.50)
        h = 0.5 * dt * dt
        x[0:6] = [r0 + dt * v0 + h * ax, r1 + dt * v1 + h * ay, r2 + dt * v2 + h * az,
                  v0 + dt * ax, v1 + dt * ay, v2 + dt * az]
        np.matmul(R, np.array(ex).reshape(3, 3), out=self._R_tmp)
        self._R, self._R_tmp = self._R_tmp, R
        # covariance: P = F P F^T + Q_d
        np.matmul(self._F, P, out=self._P_tmp)
        np.matmul(self._P_tmp, self._F.T, out=P)
        P += self._Q

    def _set_process_noise(self, dt: float, q_a: float | None = None) -> None:
        """Q_d for an interval dt with the accelerometer's variance density q_a (default the
        sensor's) and the present contact flags, in one write of its non-zero entries (the
        diagonals of its 3x3 blocks: 21, and 3 per leg).

        White acceleration through the double integrator: the same blocks as filterpy's
        Q_continuous_white_noise(2, dt, sigma^2, block_size=3, order_by_dim=False), which the
        tests compare with (filterpy is not imported here: it pulls in scipy, seconds); the
        rest first order in dt, diagonal."""
        c = self.config
        if q_a is None:
            q_a = c.accel_noise_density_m_s2_rthz ** 2
        rr, rv, vv = dt ** 3 / 3.0 * q_a, dt ** 2 / 2.0 * q_a, dt * q_a
        g = dt * c.gyro_noise_density_rad_s_rthz ** 2
        feet = [v for i in range(N_LEGS) for v in (dt * self._foot_variance_density(i),) * 3]
        bf = dt * c.accel_bias_random_walk_m_s3_rthz ** 2
        bw = dt * c.gyro_bias_random_walk_rad_s2_rthz ** 2
        self._Q.flat[self._Q_idx] = ([rr, rr, rr, rv, rv, rv, rv, rv, rv, vv, vv, vv, g, g, g]
                                     + feet + [bf, bf, bf, bw, bw, bw])

    def _accel_variance_density(self, dt: float, f: list) -> float:
        """The accelerometer's white-noise variance density for this sample [m^2/s^3]: the
        sensor's, plus the change since the previous sample beyond what the sensor's white
        noise explains, q = sigma_f^2 + kappa^2 max(0, |f_k - f_k-1|^2 - c_99 sigma_f^2 / dt) dt,
        c_99 = 2 x 11.34 (a difference of two samples; 11.34 the 99 % point of chi-square(3)):
        noise alone leaves the sensor's figure 99 times in 100.

        The prediction holds each sample over its interval (4.48-4.49); what the specific force
        did in between is not seen. A smooth motion changes little from one sample to the next
        and the hold is exact to first order; the legs ringing at hundreds of hertz, or an
        impact, change it by a lot, and the velocity is then off by about |f_k - f_k-1| dt per
        step, white from step to step. Measured in the simulator (a sampled accelerometer):
        while pronking the filter with the sensor's noise alone claimed a velocity 10 times
        better than it had (NEES 120 for 3 dof) where standing it was honest, and a constant
        density large enough for pronking made standing far too timid. kappa
        (``accel_vibration_gain``) 0 turns it off. Only for an interval of one sample
        (dt <= ``max_sample_interval_s``): a catch-up step's merged sample is already the
        mean over its interval, and two such means differ by the motion, not by what a hold
        misses (with it, batches of 5-7 samples biased the velocity by 0.1-0.5 m/s)."""
        c = self.config
        q0 = c.accel_noise_density_m_s2_rthz ** 2
        prev = self._f_prev
        self._f_prev = f
        if prev is None or c.accel_vibration_gain == 0.0 or dt > c.max_sample_interval_s:
            return q0
        d0, d1, d2 = f[0] - prev[0], f[1] - prev[1], f[2] - prev[2]
        excess = d0 * d0 + d1 * d1 + d2 * d2 - _NOISE_DIFFERENCE_99 * q0 / dt
        k = c.accel_vibration_gain
        return q0 + k * k * excess * dt if excess > 0.0 else q0

    def _note_world_accel(self, fx: float, fy: float, fz: float) -> None:
        """|a_W|^2 = |R f - g e_z|^2 of this sample (f bias-corrected), for the load-driven
        terms (`_foot_variance_density`, `_kinematic_variance`); the EKF's prediction has a_W
        already and sets it itself."""
        r = self._R.ravel().tolist()
        ax = r[0] * fx + r[1] * fy + r[2] * fz
        ay = r[3] * fx + r[4] * fy + r[5] * fz
        az = r[6] * fx + r[7] * fy + r[8] * fz - self._g
        self._a_W2 = ax * ax + ay * ay + az * az

    def _foot_variance_density(self, i: int) -> float:
        """Q_p's variance density q^2 of foot i (4.51) [m^2/s]: inflated while it is in the air;
        on the ground q^2 = q_s^2 + k_a^2 |a_W|^2 (EkfConfig's foot_stance_noise_density_m_rts
        and foot_accel_noise_gain; k_a 0: q_s^2).

        Measured in the simulator (docs/BENCHMARKS.md, State estimation, sessions 20 and 21): a
        standing foot does not move, and a fixed stance noise small enough for the position
        covariance of standing and walking to be honest let the hopping gaits move the feet
        unseen (directional pronking drifted 13 times further); one large enough for hopping
        made standing claim ten times less than it knew. A foot creeps while the ground pushes
        the robot hard: the noise follows the base's acceleration. (A noise decaying with the
        time since touchdown was tried too and fitted no better: session 21.)"""
        if not self._contact[i]:
            return self._q_swing2
        return self._q_stance2 + self._k_a2 * self._a_W2
