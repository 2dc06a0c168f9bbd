"""The virtual robot of the trampoline state machine (dissertation section 3.3.3). No ROS.

Each control tick the gait controller hands the latest measurements to `VirtualRobot.update`,
which computes every leg's kinematics once (one pinocchio pass for both legs) and caches them;
the active state then reads those through standard methods and commands the robot through
standard methods; `VirtualRobot.finish` turns what was commanded into the `JointCommandArrays`.

Frames. B is base_link. H, the *heading frame*, has its origin at the base, z up and x along the
body's heading: ``R_HB = Ry(pitch) Rx(roll)``, the attitude with the yaw removed. Section 3.4
writes the foot forces in the inertial frame N (eq 3.1, tau = J_c^T R_BN f); the robot moves in
its sagittal plane, so the heading frame is that frame with the (irrelevant) yaw taken out, and
every foot setpoint and force here is in H. Foot positions are relative to the base centre.

Force control, eq 3.1, one code path for both legs:

    tau_leg = J_B^T R_BH f_H = (R_HB J_B)^T f_H = J_H^T f_H

with J_B the 3x3 foot Jacobian in B (pinocchio, LOCAL_WORLD_ALIGNED of the base-fixed model) and
f_H the force the foot exerts on the ground, in H (massless legs, Fig 3.6). The torque vector of
each leg is then scaled down as a whole, if need be, to stay inside the BEAR torque-speed line,
which keeps the direction of the foot force.

End-effector PD, eqs 3.4-3.5 (and 5.8): ``f = Kp (p_d - p_H) + Kd (v_d - v_H)`` with
p_H = R_HB p_B and v_H = R_HB (v_B + omega x p_B) the foot position and velocity relative to the
base centre, resolved in H (omega from the gyro).

Cost: the package's target is <= 0.25 ms per tick on a slow 2-core machine, so `update` makes a
handful of pinocchio calls, works on tiny arrays as little as it can and keeps plain floats where
numpy's per-call overhead would dominate.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from nabi_model.names import JOINT_NAMES, LEG_NAMES, foot_site_name, leg_joint_names
from nabi_model.robot_interface import (MODE_IMPEDANCE, MODE_TORQUE, ImuSample,
                                        JointCommandArrays, JointMeasurements, StateEstimate)
from nabi_model.rotation import quat_xyzw_to_roll_pitch_yaw

from nabi_control.core.config import RobotConfig

if TYPE_CHECKING:  # pragma: no cover - typing only
    from nabi_model.kinematics import LegKinematics

N_LEGS = len(LEG_NAMES)
N_JOINTS = len(JOINT_NAMES)


LATERAL_GAIN_TOLERANCE = 0.25
"""The actuator-side lateral spring keeps its joint gains while the exact ones stay within this
fraction of them (see VirtualRobot._lateral_at_hip_yaw)."""


def _held_gain(held: float, exact: float) -> float:
    """The gain to send: the one held, unless ``exact`` departs from it by more than
    LATERAL_GAIN_TOLERANCE (or either is 0)."""
    if held > 0.0 and exact > 0.0 and abs(exact - held) <= LATERAL_GAIN_TOLERANCE * held:
        return held
    return exact


class VirtualRobot:
    """Latest measurements, per-leg kinematics cached per tick, and the command being built.

    Legs are addressed by their index in LEG_NAMES (0 front, 1 back) on the hot path;
    `leg_index(name)` converts. ``mirror[i]`` is +1 for the front leg and -1 for the back leg:
    a stance written for the front foot, ``(x, z)``, is ``(mirror[i] * x, z)`` for leg i.

    Args:
        kinematics: `nabi_model.kinematics.LegKinematics` of the model (its base-fixed pinocchio
            model is used; this object keeps its own pinocchio Data).
        config: torque limits and mass.
        mass_kg: total mass (eq 3.2's m); default config.mass_kg or the model's total mass.
    """

    def __init__(self, kinematics: "LegKinematics", config: RobotConfig = RobotConfig(),
                 mass_kg: float | None = None):
        import pinocchio as pin

        self._pin = pin
        self.config = config
        model = kinematics.model
        self._model = model
        self._data = model.createData()
        self._lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self._frame_ids = [model.getFrameId(foot_site_name(leg)) for leg in LEG_NAMES]
        self._oMf = [self._data.oMf[f] for f in self._frame_ids]  # references, updated in place
        self._v_idx = [np.array([model.joints[model.getJointId(j)].idx_v
                                 for j in leg_joint_names(leg)]) for leg in LEG_NAMES]
        self._leg_slices = [kinematics.leg_slice(leg) for leg in LEG_NAMES]
        # per leg, the model's joints (bodies) outside it (yaw_inertia_without_leg)
        self._joints_without_leg = [[jid for jid in range(1, model.njoints)
                                     if model.joints[jid].idx_v not in v_idx] for v_idx in self._v_idx]
        self.hip_B = [kinematics.p_hip_B(leg) for leg in LEG_NAMES]
        self.link_lengths_m = kinematics.link_lengths_m(LEG_NAMES[0])
        self.mirror = [1.0 if h[0] > 0.0 else -1.0 for h in self.hip_B]
        if mass_kg is None:
            mass_kg = config.mass_kg
        if mass_kg is None:
            # the base-fixed model merged the locked base's inertia into the universe (index 0)
            mass_kg = sum(inertia.mass for inertia in model.inertias)
        self.mass_kg = float(mass_kg)
        self.g_m_s2 = config.gravity_m_s2
        self._peak = config.peak_torque_nm * config.torque_margin
        self._inv_speed = 1.0 / config.max_speed_rad_s
        # per-tick caches (filled by update)
        self.stamp_s = 0.0
        self.q = np.zeros(N_JOINTS)
        self.dq = np.zeros(N_JOINTS)
        self.tau_meas = np.zeros(N_JOINTS)
        self.roll = self.pitch = self.yaw = 0.0
        self.roll_rate = self.pitch_rate = self.yaw_rate = 0.0
        self.omega_B = np.zeros(3)
        self.R_HB = np.eye(3)
        self.p_B = [np.zeros(3) for _ in LEG_NAMES]
        self.v_B = [np.zeros(3) for _ in LEG_NAMES]
        self.J_B = [np.zeros((3, 3)) for _ in LEG_NAMES]
        self.p_H = [np.zeros(3) for _ in LEG_NAMES]
        self.v_H = [np.zeros(3) for _ in LEG_NAMES]
        self.J_H = [np.zeros((3, 3)) for _ in LEG_NAMES]
        self.hip_H = [h.copy() for h in self.hip_B]
        # the hip yaw gains of the actuator-side lateral spring last sent, per leg
        self._lateral_kp = [0.0] * N_LEGS
        self._lateral_kd = [0.0] * N_LEGS
        # the hip pitch and knee gains of the actuator-side flight PD last sent, per joint
        self._sagittal_kp = [0.0] * N_JOINTS
        self._sagittal_kd = [0.0] * N_JOINTS
        self.p_H_list = [[0.0, 0.0, 0.0] for _ in LEG_NAMES]
        self.p_B_list = [[0.0, 0.0, 0.0] for _ in LEG_NAMES]
        self.v_B_list = [[0.0, 0.0, 0.0] for _ in LEG_NAMES]
        self.R_HB_y = (0.0, 1.0, 0.0)
        self.v_H_list = [[0.0, 0.0, 0.0] for _ in LEG_NAMES]
        self.base_velocity_H = np.zeros(3)
        self.base_position_odom = np.zeros(3)
        self.estimate: StateEstimate | None = None
        self.measurements: JointMeasurements | None = None
        self.imu: ImuSample | None = None
        self._reset_command()

    @staticmethod
    def leg_index(leg: str) -> int:
        """Index of a leg name in LEG_NAMES."""
        try:
            return LEG_NAMES.index(leg)
        except ValueError:
            raise ValueError(f"unknown leg {leg!r}; legs are {LEG_NAMES}") from None

    # --- reading -------------------------------------------------------------------------------
    def update(self, measurements: JointMeasurements, imu: ImuSample | None,
               estimate: StateEstimate | None) -> None:
        """Take the latest inputs and compute every cached quantity for this tick.

        The attitude comes from the IMU's onboard filter (section 3.3.1) when there is a sample,
        else from the estimate; the body rate from the gyro, else the estimate; the base velocity
        and position from the estimate, else the last ones held. Resets the command being built
        to "nothing commanded".
        """
        pin, model, data = self._pin, self._model, self._data
        self.measurements, self.imu, self.estimate = measurements, imu, estimate
        self.stamp_s = measurements.stamp_s
        q = self.q = measurements.position_rad
        dq = self.dq = measurements.velocity_rad_s
        self.tau_meas = measurements.torque_nm
        if imu is not None:
            quat, omega = imu.orientation_xyzw, imu.angular_velocity_rad_s
        elif estimate is not None:
            quat, omega = estimate.orientation_odom_xyzw, estimate.angular_velocity_base_rad_s
        else:
            quat, omega = (0.0, 0.0, 0.0, 1.0), np.zeros(3)
        roll, pitch, yaw = quat_xyzw_to_roll_pitch_yaw(quat)
        self.roll, self.pitch, self.yaw = roll, pitch, yaw
        self.omega_B = omega
        wx, wy, wz = omega.tolist() if isinstance(omega, np.ndarray) else omega
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        # ZYX Euler rates from the body rate
        tp = sp / cp if abs(cp) > 1e-6 else 0.0
        self.roll_rate = wx + (sr * wy + cr * wz) * tp
        self.pitch_rate = cr * wy - sr * wz
        self.yaw_rate = (sr * wy + cr * wz) / cp if abs(cp) > 1e-6 else 0.0
        # R_HB = Ry(pitch) Rx(roll)
        R = np.array(((cp, sp * sr, sp * cr), (0.0, cr, -sr), (-sp, cp * sr, cp * cr)))
        self.R_HB = R
        self.R_HB_y = (sp * sr, cr, cp * sr)
        if estimate is not None:
            cy, sy = math.cos(yaw), math.sin(yaw)
            vx, vy, vz = estimate.linear_velocity_odom_m_s.tolist()
            self.base_velocity_H = np.array((cy * vx + sy * vy, -sy * vx + cy * vy, vz))
            self.base_position_odom = estimate.position_odom_m

        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for i in range(N_LEGS):
            J = pin.getFrameJacobian(model, data, self._frame_ids[i], self._lwa)[:3, self._v_idx[i]]
            p = self._oMf[i].translation
            v = J @ dq[self._leg_slices[i]]
            px, py, pz = p.tolist()
            vx, vy, vz = v_rel = v.tolist()
            # relative velocity of the foot seen from the (rotating) base: v_B + omega x p_B
            v = np.array((vx + wy * pz - wz * py, vy + wz * px - wx * pz, vz + wx * py - wy * px))
            self.J_B[i], self.p_B[i], self.v_B[i] = J, p, v
            self.J_H[i] = R @ J
            pH = R @ p
            vH = R @ v
            self.p_H[i], self.v_H[i] = pH, vH
            self.p_H_list[i] = pH.tolist()
            self.v_H_list[i] = vH.tolist()
            self.p_B_list[i] = [px, py, pz]
            self.v_B_list[i] = v_rel
            self.hip_H[i] = R @ self.hip_B[i]
        self._reset_command()

    def yaw_inertia_without_leg(self, i: int) -> tuple[float, np.ndarray, float]:
        """What turns about z when leg i is planted and its hip yaw joint turns the rest: the
        body and the other leg, at this tick's joint angles (the model's masses and inertias).

        Returns (mass kg, centre of mass (x, y) in H m, yaw inertia about the vertical through
        that centre kg m^2).
        """
        model, data = self._model, self._data
        total = model.inertias[0].copy()   # the base, merged into the universe
        for jid in self._joints_without_leg[i]:
            total += data.oMi[jid].act(model.inertias[jid])
        R = self.R_HB
        c_H = R @ total.lever
        I_H = R @ total.inertia @ R.T
        return float(total.mass), c_H[:2].copy(), float(I_H[2, 2])

    def q_leg(self, i: int) -> np.ndarray:
        """Joint angles of leg i (hip yaw, hip pitch, knee), rad, (3,)."""
        return self.q[self._leg_slices[i]]

    def dq_leg(self, i: int) -> np.ndarray:
        """Joint rates of leg i, rad/s, (3,)."""
        return self.dq[self._leg_slices[i]]

    def tau_leg(self, i: int) -> np.ndarray:
        """Measured joint torques of leg i (from the actuator current), N m, (3,)."""
        return self.tau_meas[self._leg_slices[i]]

    def foot_force_H(self, i: int) -> np.ndarray:
        """Force the foot of leg i exerts on the ground, in H, from the measured joint torques
        (eq 3.1 inverted, massless leg): ``f_H = J_H^-T tau``. N, (3,)."""
        return np.linalg.solve(self.J_H[i].T, self.tau_leg(i))

    def base_height_above_feet_m(self) -> float:
        """Height of the base centre above the mean foot centre, along H's z, m (kinematics)."""
        return -0.5 * (self.p_H_list[0][2] + self.p_H_list[1][2])

    # --- commanding ----------------------------------------------------------------------------
    def clear_command(self) -> None:
        """Forget everything commanded since `update` (the trampoline does this before it
        bounces to another state within one tick)."""
        self._reset_command()

    def _reset_command(self) -> None:
        self._force = [[0.0, 0.0, 0.0] for _ in LEG_NAMES]
        self._tau_ff = [0.0] * N_JOINTS
        self._kp = [0.0] * N_JOINTS
        self._kd = [0.0] * N_JOINTS
        self._q_goal = [0.0] * N_JOINTS
        self._qd_goal = [0.0] * N_JOINTS
        self._damping = False
        self.commanded_force_H = [np.zeros(3) for _ in LEG_NAMES]
        self.torque_scale = [1.0] * N_LEGS

    def foot_force(self, i: int) -> tuple[float, float, float]:
        """The foot force commanded so far this tick for foot i (what it exerts on the
        ground), in H, N."""
        fx, fy, fz = self._force[i]
        return fx, fy, fz

    def add_foot_force(self, i: int, fx: float, fy: float, fz: float) -> None:
        """Add a foot force (what foot i exerts on the ground), in H, N (eq 3.1's f)."""
        f = self._force[i]
        f[0] += fx
        f[1] += fy
        f[2] += fz

    def ee_pd(self, i: int, p_d, kp, kd, v_d=(0.0, 0.0, 0.0), p_override=None,
              v_override=None) -> None:
        """End-effector PD of eqs 3.4-3.5 on foot i: adds ``Kp (p_d - p) + Kd (v_d - v)`` to the
        foot force.

        x and z are in H (the sagittal plane, where the gaits act). The lateral axis is held in
        B instead: the y error is the foot's offset from the leg plane, ``p_d[1] - p_B_y``, and
        its force acts along B's y axis. That keeps the hip yaw joints at their posture whatever
        the (noisy) roll estimate says; roll is the roll controller's job (eq 3.7, section
        3.4.1), which pushes along H's y beyond its threshold.

        p_d, v_d: setpoint (m, m/s), 3 floats; kp, kd: diagonal gains (N/m, N s/m), 3 floats;
        p_override, v_override: the measured position and velocity to use instead of the foot's
        own in x and z (the z_avg pivot of section 3.4.1 replaces their z), 3 floats each.
        """
        p = self.p_H_list[i] if p_override is None else p_override
        v = self.v_H_list[i] if v_override is None else v_override
        f = self._force[i]
        f[0] += kp[0] * (p_d[0] - p[0]) + kd[0] * (v_d[0] - v[0])
        f[2] += kp[2] * (p_d[2] - p[2]) + kd[2] * (v_d[2] - v[2])
        if kp[1] != 0.0 or kd[1] != 0.0:
            if self.config.lateral_spring_at_actuator and self._lateral_at_hip_yaw(i, p_d[1], v_d[1],
                                                                               kp[1], kd[1]):
                return
            fy = kp[1] * (p_d[1] - self.p_B_list[i][1]) + kd[1] * (v_d[1] - self.v_B_list[i][1])
            ry = self.R_HB_y  # B's y axis in H
            f[0] += ry[0] * fy
            f[1] += ry[1] * fy
            f[2] += ry[2] * fy

    def ee_pd_at_actuator(self, i: int, p_d, kp, kd, v_d=(0.0, 0.0, 0.0)) -> None:
        """`ee_pd` on a free leg (flight), with its sagittal axes run by the hip pitch and knee
        actuators (robot.flight_pd_at_actuator; else exactly `ee_pd`).

        The PD's x and z forces ``f = Kp (p_d - p) + Kd (v_d - v)`` (in H) are, at leg joint j,
        ``tau_j = J_H[x, j] f_x + J_H[z, j] f_z`` (eq 3.1). Each joint runs the diagonal of the
        stiffness it maps to, ``k_j = Kp_x J_H[x, j]^2 + Kp_z J_H[z, j]^2`` (the damper alike),
        about a goal that makes this tick's torque exact: ``q_goal = q + tau_spring / k_j``,
        ``qd_goal = qd + tau_damper / d_j``. The actuator then answers the leg's motion since the
        state from its own measurement, at its own rate: the stiff flight PD (1500 N/m) no
        longer waits for the host. With the state 5-6 ms old (a 333 Hz controller, HIL's bus on
        two cores, 2-3 ms more in the middleware) the host-side PD rang through every flight,
        the knee torque it measured crossed the touchdown threshold in the air, and the false
        touchdown thrust the legs down before the ground (docs/BENCHMARKS.md, session 15). The
        coupling terms (off the diagonal) act only at the ticks; the joint gains are held within
        LATERAL_GAIN_TOLERANCE as for the lateral spring, so the gain registers are written when
        the phase changes, not every tick, and capped at robot.max_joint_kp/kd (the hip pitch's
        exact stiffness in the nominal flight posture is about 670 N m/rad, above the 500 a
        command may carry). The hip yaw's share of the sagittal force stays a
        feed-forward; the lateral axis is `ee_pd`'s. At the tick the sagittal torques are scaled
        into the torque-speed line as a foot force is (`finish`): the retraction after lift-off
        asks for more than the joints have.
        """
        if not self.config.flight_pd_at_actuator:
            self.ee_pd(i, p_d, kp, kd, v_d)
            return
        p, v = self.p_H_list[i], self.v_H_list[i]
        fsx, fsz = kp[0] * (p_d[0] - p[0]), kp[2] * (p_d[2] - p[2])
        fdx, fdz = kd[0] * (v_d[0] - v[0]), kd[2] * (v_d[2] - v[2])
        J = self.J_H[i]
        yaw = self._leg_slices[i].start
        q, dq = self.q, self.dq
        # scaled into the torque-speed line at the tick as the host's foot force would be (the
        # retraction at lift-off asks for more than the joints have)
        scale = self._torque_speed_scale(i, [float(J[0, k]) * (fsx + fdx) + float(J[2, k]) * (fsz + fdz)
                                             for k in range(3)])
        for k in (1, 2):
            j = yaw + k
            jx, jz = float(J[0, k]), float(J[2, k])
            # within the gains a command may carry (make_safe would clip them, and the tick's
            # torque with them): the goal makes up the difference
            k_q = self._sagittal_kp[j] = _held_gain(self._sagittal_kp[j], min(
                kp[0] * jx * jx + kp[2] * jz * jz, self.config.max_joint_kp_nm_per_rad))
            d_q = self._sagittal_kd[j] = _held_gain(self._sagittal_kd[j], min(
                kd[0] * jx * jx + kd[2] * jz * jz, self.config.max_joint_kd_nm_s_per_rad))
            q_goal = float(q[j]) + (scale * (jx * fsx + jz * fsz) / k_q if k_q > 0.0 else 0.0)
            qd_goal = float(dq[j]) + (scale * (jx * fdx + jz * fdz) / d_q if d_q > 0.0 else 0.0)
            self._add_joint_impedance(j, q_goal, qd_goal, k_q, d_q)
        self._tau_ff[yaw] += scale * (float(J[0, 0]) * (fsx + fdx) + float(J[2, 0]) * (fsz + fdz))
        self.ee_pd(i, (p[0], p_d[1], p[2]), (0.0, kp[1], 0.0), (0.0, kd[1], 0.0),
                   (v[0], v_d[1], v[2]))

    def _lateral_at_hip_yaw(self, i: int, y_d: float, vy_d: float, kp_y: float, kd_y: float
                            ) -> bool:
        """The lateral (B y) axis of `ee_pd` as a hip yaw joint impedance the actuator runs.

        The foot's offset from its leg plane is set by the hip yaw joint alone (the leg's other
        joints turn in that plane): ``y_B ~ j q_yaw + ...`` with ``j = dy_B/dq_yaw``, the foot's
        lever about the hip yaw axis. The lateral spring ``f_y = kp_y (y_d - y) + kd_y (vy_d - vy)``
        is then, at the hip yaw joint, ``tau = j f_y``: a joint spring of ``kp_y j^2`` and damper
        of ``kd_y j^2`` about the goal ``q + (y_d - y) / j``. Run by the BEAR (impedance mode) it
        acts on the actuator's own, current measurement: the stiffest loop of the hopping gaits
        (3000 N/m) does not wait for the host, whose state-to-command latency on the robot is
        milliseconds (bus cycle, middleware, controller) -- with the spring in the host the
        pronking rocked over in roll from 2 ms of latency on, every seed at 6 ms
        (benchmarks/bench_control.py --latency; docs/BENCHMARKS.md, Real time).

        The leg's other joints carry the share ``J_B[1, 1:] f_y`` of the lateral force (zero with
        the hip yaw at zero), which stays a feed-forward from the host: at the tick the command is
        made, every joint's torque is the foot force's. The joint gains are held while the exact
        ones stay within ``LATERAL_GAIN_TOLERANCE`` of them (the goal then makes this tick's
        torque exact with the gain sent), so that a gain write to the actuator (a configuration
        register, see nabi_hw) comes with a change of phase, not with every tick's change of
        lever. The foot velocity the other joints cause goes into the goal velocity. Returns
        False (the caller falls back to the foot force) when the lever is too short to steer the
        foot sideways (|j| < 5 cm).
        """
        j_yaw = float(self.J_B[i][1, 0])
        if abs(j_yaw) < 0.05:
            return False
        jj = j_yaw * j_yaw
        yaw = self._leg_slices[i].start
        k_q = self._lateral_kp[i] = _held_gain(self._lateral_kp[i], kp_y * jj)
        d_q = self._lateral_kd[i] = _held_gain(self._lateral_kd[i], kd_y * jj)
        y = self.p_B_list[i][1]
        f_spring = kp_y * (y_d - y)
        q_goal = self.q[yaw] + (j_yaw * f_spring / k_q if k_q > 0.0 else 0.0)
        vy = self.v_B_list[i][1]
        vy_other = vy - j_yaw * float(self.dq[yaw])
        qd_goal = (vy_d - vy_other) / j_yaw
        self._add_joint_impedance(yaw, q_goal, qd_goal, k_q, d_q)
        # the share of the lateral force the leg's other joints carry (J_B[1, 1:] f_y, zero with
        # the hip yaw at 0) stays a feed-forward from the host
        f_y = f_spring + kd_y * (vy_d - vy)
        row = self.J_B[i][1]
        self._tau_ff[yaw + 1] += float(row[1]) * f_y
        self._tau_ff[yaw + 2] += float(row[2]) * f_y
        return True

    def _add_joint_impedance(self, j: int, q_goal: float, qd_goal: float, kp: float,
                             kd: float) -> None:
        """Add a joint spring-damper to joint j: two springs on one joint are one spring of the
        summed stiffness about the stiffness-weighted goal (the same for the dampers)."""
        kp0, kd0 = self._kp[j], self._kd[j]
        kp1, kd1 = kp0 + kp, kd0 + kd
        if kp1 > 0.0:
            self._q_goal[j] = (kp0 * self._q_goal[j] + kp * q_goal) / kp1
        if kd1 > 0.0:
            self._qd_goal[j] = (kd0 * self._qd_goal[j] + kd * qd_goal) / kd1
        self._kp[j], self._kd[j] = kp1, kd1

    def add_joint_impedance(self, j: int, q_goal_rad: float, kp: float, kd: float,
                            qd_goal_rad_s: float = 0.0) -> None:
        """Add a joint spring-damper to the single joint j (JOINT_NAMES index), run by the
        actuator, on top of any other commanded on it (see `_add_joint_impedance`)."""
        self._add_joint_impedance(j, float(q_goal_rad), float(qd_goal_rad_s), kp, kd)

    def joint_impedance(self, i: int, q_goal, kp: float, kd: float, qd_goal=(0.0, 0.0, 0.0),
                        tau_ff=(0.0, 0.0, 0.0)) -> None:
        """Joint impedance on leg i, run by the actuator at its own rate (BEAR impedance mode):
        ``tau = kp (q_goal - q) + kd (qd_goal - qd) + tau_ff``; added to any foot force."""
        sl = self._leg_slices[i]
        for k, j in enumerate(range(sl.start, sl.stop)):
            self._q_goal[j] = float(q_goal[k])
            self._qd_goal[j] = float(qd_goal[k])
            self._kp[j] = kp
            self._kd[j] = kd
            self._tau_ff[j] += float(tau_ff[k])

    def add_joint_torque(self, i: int, tau_nm) -> None:
        """Add joint torques on leg i (hip yaw, hip pitch, knee), N m, sent as feed-forward:
        torque mode unless the joint also has stiffness or damping commanded. Unlike foot
        forces these are not scaled into the torque-speed line here (the actuator saturates)."""
        sl = self._leg_slices[i]
        for k, j in enumerate(range(sl.start, sl.stop)):
            self._tau_ff[j] += float(tau_nm[k])

    def hold_joint(self, j: int, q_goal_rad: float, kp: float, kd: float,
                   qd_goal_rad_s: float = 0.0) -> None:
        """Joint impedance on the single joint j (JOINT_NAMES index), run by the actuator:
        ``tau = kp (q_goal - q) + kd (qd_goal - qd)`` added to any feed-forward."""
        self._q_goal[j] = float(q_goal_rad)
        self._qd_goal[j] = float(qd_goal_rad_s)
        self._kp[j] = kp
        self._kd[j] = kd

    def joint_damping(self, kd: float) -> None:
        """Viscous damping on every joint, run by the actuator (impedance mode, zero stiffness).
        Only where no joint impedance was commanded."""
        for j in range(N_JOINTS):
            if self._kp[j] == 0.0 and self._kd[j] == 0.0:
                self._kd[j] = kd

    def damp(self) -> None:
        """Passive damping on every joint (the BEAR damping state); overrides everything else."""
        self._damping = True

    def _torque_speed_scale(self, i: int, leg_tau) -> float:
        """The factor (<= 1) that brings leg i's joint torques leg_tau (3,) inside the
        torque-speed line ``|tau| <= peak (1 - |qd| / max_speed)`` when motoring, ``peak`` when
        braking, all scaled alike (the foot force keeps its direction)."""
        peak, inv_speed = self._peak, self._inv_speed
        scale = 1.0
        for k, j in enumerate(range(self._leg_slices[i].start, self._leg_slices[i].stop)):
            t = leg_tau[k]
            w = float(self.dq[j])
            # motoring (torque and speed of one sign) follows the torque-speed line
            limit = peak * max(0.0, 1.0 - abs(w) * inv_speed) if t * w > 0.0 else peak
            if abs(t) > limit:
                scale = min(scale, limit / abs(t))
        return scale

    def finish(self) -> JointCommandArrays:
        """Build this tick's command ("the robot spins once", section 3.3.3).

        Per leg: ``tau = J_H^T f_H`` (eq 3.1), scaled as a whole into the torque-speed limits,
        plus any joint feed-forward; joints with stiffness or damping run in impedance mode, the
        others in torque mode.
        """
        if self._damping:
            return JointCommandArrays.damping(N_JOINTS)
        tau = list(self._tau_ff)
        for i in range(N_LEGS):
            fx, fy, fz = self._force[i]
            if fx == 0.0 and fy == 0.0 and fz == 0.0:
                continue
            self.commanded_force_H[i] = np.array((fx, fy, fz))
            Jt = self.J_H[i].T.tolist()  # rows: joints
            sl = self._leg_slices[i]
            leg_tau = [r[0] * fx + r[1] * fy + r[2] * fz for r in Jt]
            scale = self._torque_speed_scale(i, leg_tau)
            self.torque_scale[i] = scale
            for k, j in enumerate(range(sl.start, sl.stop)):
                tau[j] += scale * leg_tau[k]
        kp, kd = self._kp, self._kd
        mode = np.array([MODE_IMPEDANCE if (kp[j] != 0.0 or kd[j] != 0.0) else MODE_TORQUE
                         for j in range(N_JOINTS)], dtype=np.uint8)
        return JointCommandArrays(mode, np.array(self._q_goal), np.array(self._qd_goal),
                                  np.array(tau), np.array(kp), np.array(kd))
