"""Unit tests of the virtual robot: cached kinematics against nabi_model's LegKinematics, eq 3.1
against an explicit J^T R f, the torque-speed saturation, the end-effector PD. No simulator."""
import math

import numpy as np
import pytest

from nabi_model.kinematics import LegKinematics
from nabi_model.model import load_pinocchio
from nabi_model.names import JOINT_NAMES, LEG_NAMES
from nabi_model.robot_interface import (MODE_DAMPING, MODE_IMPEDANCE, MODE_TORQUE, ImuSample,
                                        JointMeasurements)
from nabi_model.rotation import quat_xyzw_to_roll_pitch_yaw

from nabi_control.core.config import RobotConfig
from nabi_control.core.virtual_robot import VirtualRobot

N = len(JOINT_NAMES)


@pytest.fixture(scope="module")
def kin():
    return LegKinematics(load_pinocchio())


def measurements(q, dq=None, tau=None, stamp=0.0):
    z = np.zeros(N)
    return JointMeasurements(stamp, np.asarray(q, float), z.copy() if dq is None else np.asarray(dq, float),
                             z.copy() if tau is None else np.asarray(tau, float), z.copy(),
                             np.ones(N, np.uint8), np.zeros(N, np.uint8), np.full(N, 30.0),
                             z.copy(), z.copy(), z.copy(), np.zeros(N, np.uint32),
                             np.zeros(N, np.uint32))


def quat_xyzw(roll, pitch, yaw):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def rot(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def imu(roll, pitch, yaw=0.0, omega=(0.0, 0.0, 0.0)):
    return ImuSample(0.0, quat_xyzw(roll, pitch, yaw), np.asarray(omega, float), np.zeros(3))


def test_euler_angles_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(20):
        r, p, y = rng.uniform(-1.2, 1.2, 3)
        assert np.allclose(quat_xyzw_to_roll_pitch_yaw(quat_xyzw(r, p, y)), (r, p, y), atol=1e-9)


def test_cached_kinematics_match_leg_kinematics(kin):
    robot = VirtualRobot(kin)
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(-1.0, 1.0, N)
        dq = rng.uniform(-3.0, 3.0, N)
        robot.update(measurements(q, dq), imu(0.0, 0.0), None)
        for i, leg in enumerate(LEG_NAMES):
            assert np.allclose(robot.p_B[i], kin.p_foot_B(q, leg), atol=1e-12)
            assert np.allclose(robot.J_B[i], kin.J_foot_B(q, leg), atol=1e-12)
            # level body, no rotation: the relative foot velocity is J dq in both frames
            assert np.allclose(robot.v_H[i], kin.v_foot_B(q, dq, leg), atol=1e-12)


def test_heading_frame_quantities(kin):
    robot = VirtualRobot(kin)
    q = np.array([0.1, -0.5, 0.7, -0.05, 0.5, -0.7])
    dq = np.array([0.2, 0.3, -0.1, 0.0, -0.4, 0.5])
    roll, pitch, yaw, omega = 0.1, -0.2, 0.7, np.array([0.3, -0.5, 0.2])
    robot.update(measurements(q, dq), imu(roll, pitch, yaw, omega), None)
    R_HB = rot(roll, pitch, 0.0)  # yaw removed
    for i, leg in enumerate(LEG_NAMES):
        p = kin.p_foot_B(q, leg)
        assert np.allclose(robot.p_H[i], R_HB @ p)
        v = kin.v_foot_B(q, dq, leg) + np.cross(omega, p)
        assert np.allclose(robot.v_H[i], R_HB @ v)
    assert robot.roll == pytest.approx(roll) and robot.pitch == pytest.approx(pitch)
    assert robot.yaw == pytest.approx(yaw)


def test_force_control_is_J_transpose_R_f_for_both_legs(kin):
    """eq 3.1: tau = J_c^T R_BN f, one code path for both legs."""
    robot = VirtualRobot(kin, RobotConfig(peak_torque_nm=100.0))  # no saturation here
    q = np.array([0.05, -0.6, 0.9, -0.05, 0.6, -0.9])
    roll, pitch = 0.05, 0.15
    robot.update(measurements(q), imu(roll, pitch, 0.3), None)
    f = {0: np.array([10.0, -5.0, -60.0]), 1: np.array([-8.0, 4.0, -50.0])}
    for i in f:
        robot.add_foot_force(i, *f[i])
    cmd = robot.finish()
    R_BH = rot(roll, pitch, 0.0).T
    for i, leg in enumerate(LEG_NAMES):
        expected = kin.J_foot_B(q, leg).T @ (R_BH @ f[i])
        assert np.allclose(cmd.effort_nm[kin.leg_slice(leg)], expected)
    assert np.all(cmd.mode == MODE_TORQUE)


def test_saturation_keeps_force_direction_and_torque_speed_line(kin):
    cfg = RobotConfig()
    robot = VirtualRobot(kin, cfg)
    q = np.array([0.0, -1.2, 1.3, 0.0, 1.2, -1.3])
    dq = np.array([0.0, -10.0, 5.0, 0.0, 0.0, 0.0])
    robot.update(measurements(q, dq), imu(0.0, 0.0), None)
    big = np.array([0.0, 0.0, -2000.0])
    robot.add_foot_force(0, *big)
    robot.add_foot_force(1, *big)
    cmd = robot.finish()
    peak = cfg.peak_torque_nm * cfg.torque_margin
    for i, leg in enumerate(LEG_NAMES):
        sl = kin.leg_slice(leg)
        tau = cmd.effort_nm[sl]
        unsat = robot.J_H[i].T @ big
        scale = robot.torque_scale[i]
        assert 0.0 < scale < 1.0
        assert np.allclose(tau, scale * unsat)  # same direction
        w = dq[sl]
        limit = np.where(tau * w > 0, peak * np.maximum(0.0, 1 - np.abs(w) / cfg.max_speed_rad_s),
                         peak)
        assert np.all(np.abs(tau) <= limit + 1e-9)
        assert np.any(np.isclose(np.abs(tau), limit))  # the binding joint sits on its limit


def test_end_effector_pd_eq_3_4(kin):
    robot = VirtualRobot(kin)
    q = np.array([0.0, -0.5, 0.7, 0.0, 0.5, -0.7])
    robot.update(measurements(q), imu(0.0, 0.0), None)
    p = robot.p_H[0]
    p_d = p + np.array([0.01, 0.0, -0.02])
    kp, kd = (100.0, 200.0, 300.0), (1.0, 2.0, 3.0)
    robot.ee_pd(0, tuple(p_d), kp, kd, (0.5, 0.0, -0.1))
    robot.finish()
    f = robot.commanded_force_H[0]
    assert np.allclose(f, [100 * 0.01 + 0.5, 0.0, 300 * -0.02 + 3 * -0.1])


def joint_torque_now(cmd, q, dq):
    """The torque each actuator puts out at the command's instant: feed-forward plus its own
    spring-damper (impedance joints) on the measurement."""
    imp = cmd.mode == MODE_IMPEDANCE
    spring = cmd.kp_nm_per_rad * (cmd.position_rad - q) + cmd.kd_nm_s_per_rad * (cmd.velocity_rad_s - dq)
    return cmd.effort_nm + np.where(imp, spring, 0.0)


def test_lateral_spring_at_the_actuator_gives_the_same_hip_yaw_torque_and_runs_on_the_actuator(kin):
    """robot.lateral_spring_at_actuator: the lateral axis of the end-effector PD becomes a hip
    yaw joint spring-damper run by the actuator. At the command's instant the hip yaw torque is
    the foot-force one (J^T f_y); afterwards the actuator's own measurement moves it: a hip yaw
    that swings further out gets a stiffer restoring torque without a new command."""
    q = np.array([0.03, -0.5, 0.7, -0.02, 0.5, -0.7])
    dq = np.array([0.2, 0.1, -0.3, -0.1, 0.0, 0.2])
    host = VirtualRobot(kin, RobotConfig(lateral_spring_at_actuator=False))
    act = VirtualRobot(kin, RobotConfig(lateral_spring_at_actuator=True))
    cmds = []
    for robot in (host, act):
        robot.update(measurements(q, dq), imu(0.02, -0.05, omega=(0.1, 0.0, 0.0)), None)
        for i in range(2):
            p_d = (robot.p_H[i][0], 0.004 * (1 - 2 * i), robot.p_H[i][2])
            robot.ee_pd(i, p_d, (800.0, 3000.0, 1500.0), (60.0, 150.0, 60.0))
        cmds.append(robot.finish())
    tau_host, tau_act = (joint_torque_now(c, q, dq) for c in cmds)
    yaw = [0, 3]
    assert np.all(cmds[1].mode[yaw] == MODE_IMPEDANCE)
    assert np.all(cmds[1].kp_nm_per_rad[yaw] > 0.0) and np.all(cmds[1].kd_nm_s_per_rad[yaw] > 0.0)
    assert np.all(cmds[0].kp_nm_per_rad[yaw] == 0.0)
    # the same hip yaw torque now; the other joints lose only the y force's small share
    assert np.allclose(tau_act[yaw], tau_host[yaw], rtol=1e-6, atol=1e-9)
    assert np.allclose(tau_act, tau_host, rtol=1e-6, atol=1e-9)
    # the spring is the lateral one seen through the lever: kp_y j^2
    j = [act.J_B[i][1, 0] for i in range(2)]
    assert np.allclose(cmds[1].kp_nm_per_rad[yaw], [3000.0 * x * x for x in j], rtol=1e-9)
    # the actuator restores on its own: 0.01 rad further out, 0.01 * kp_y j^2 more torque back
    q_later = q.copy()
    q_later[0] += 0.01
    extra = joint_torque_now(cmds[1], q_later, dq)[0] - tau_act[0]
    assert extra == pytest.approx(-0.01 * 3000.0 * j[0] ** 2, rel=1e-9)


def test_lateral_spring_gains_are_held_until_the_lever_changes_by_a_quarter(kin):
    """So that a gain write to the BEAR comes with a change of phase, not every tick."""
    act = VirtualRobot(kin, RobotConfig(lateral_spring_at_actuator=True))
    sent = []
    for knee in (0.700, 0.701, 0.702, 1.2):
        q = np.array([0.0, -0.5, knee, 0.0, 0.5, -knee])
        act.update(measurements(q), imu(0.0, 0.0), None)
        act.ee_pd(0, tuple(act.p_H[0]), (800.0, 3000.0, 1500.0), (60.0, 150.0, 60.0))
        sent.append((act.finish().kp_nm_per_rad[0], 3000.0 * act.J_B[0][1, 0] ** 2))
    assert sent[0][0] == sent[1][0] == sent[2][0]  # lever changed by a few per cent: held
    assert sent[1][1] != sent[0][1]
    assert sent[3][0] == pytest.approx(sent[3][1])  # changed by more: the new gain


def test_flight_pd_at_the_actuator_gives_the_same_torques_and_runs_on_the_actuator(kin):
    """robot.flight_pd_at_actuator: the flight's end-effector PD on the hip pitch and knee
    actuators too. At the command's instant every joint's torque is the host-side PD's
    (J_H^T f, the lateral axis on the hip yaw as before); afterwards each actuator's own
    measurement moves it: a knee that bends further gets more restoring torque without a new
    command, with the stiffness the foot's spring maps to on that joint."""
    q = np.array([0.03, -0.5, 0.7, -0.02, 0.5, -0.7])
    dq = np.array([0.2, 0.1, -0.3, -0.1, 0.4, 0.2])
    host = VirtualRobot(kin, RobotConfig(flight_pd_at_actuator=False))
    act = VirtualRobot(kin, RobotConfig(flight_pd_at_actuator=True))
    kp, kd = (1500.0, 1500.0, 1500.0), (40.0, 20.0, 40.0)
    cmds = []
    for robot in (host, act):
        robot.update(measurements(q, dq), imu(0.02, -0.05, omega=(0.1, 0.3, 0.0)), None)
        for i in range(2):
            p = robot.p_H[i]
            robot.ee_pd_at_actuator(i, (p[0] + 0.01, 0.004 * (1 - 2 * i), p[2] - 0.01), kp, kd,
                                    (0.1, 0.0, -0.2))
        cmds.append(robot.finish())
    tau_host, tau_act = (joint_torque_now(c, q, dq) for c in cmds)
    sagittal = [1, 2, 4, 5]
    assert np.all(cmds[1].mode == MODE_IMPEDANCE)
    assert np.all(cmds[0].kp_nm_per_rad[sagittal] == 0.0)
    assert np.all(cmds[1].kp_nm_per_rad[sagittal] > 0.0)
    assert np.all(cmds[1].kd_nm_s_per_rad[sagittal] > 0.0)
    assert host.torque_scale == [1.0, 1.0]  # within the torque-speed line (not scaled)
    assert np.allclose(tau_act, tau_host, rtol=1e-6, atol=1e-9)
    assert np.max(np.abs(tau_host)) > 1.0  # a PD that pushes, not a trivial zero
    # the knee's own spring: Kp_x J_H[x, knee]^2 + Kp_z J_H[z, knee]^2
    J = act.J_H[0]
    k_knee = 1500.0 * (J[0, 2] ** 2 + J[2, 2] ** 2)
    assert cmds[1].kp_nm_per_rad[2] == pytest.approx(k_knee, rel=1e-9)
    q_later = q.copy()
    q_later[2] += 0.01
    extra = joint_torque_now(cmds[1], q_later, dq)[2] - tau_act[2]
    assert extra == pytest.approx(-0.01 * k_knee, rel=1e-9)
    # gains beyond what a command may carry (make_safe would clip them) are capped, and the
    # goal keeps the tick's torque exact
    capped = VirtualRobot(kin, RobotConfig(max_joint_kp_nm_per_rad=50.0, max_joint_kd_nm_s_per_rad=1.0))
    capped.update(measurements(q, dq), imu(0.02, -0.05, omega=(0.1, 0.3, 0.0)), None)
    for i in range(2):
        p = capped.p_H[i]
        capped.ee_pd_at_actuator(i, (p[0] + 0.01, 0.004 * (1 - 2 * i), p[2] - 0.01), kp, kd,
                                 (0.1, 0.0, -0.2))
    cmd = capped.finish()
    assert np.allclose(cmd.kp_nm_per_rad[sagittal], 50.0) and np.allclose(cmd.kd_nm_s_per_rad[sagittal], 1.0)
    assert np.allclose(joint_torque_now(cmd, q, dq), tau_host, rtol=1e-6, atol=1e-9)


def test_impedance_damping_and_passive_commands(kin):
    robot = VirtualRobot(kin)
    q = np.array([0.0, -0.5, 0.7, 0.0, 0.5, -0.7])
    robot.update(measurements(q), imu(0.0, 0.0), None)
    robot.joint_impedance(1, (0.1, -0.4, 0.6), 20.0, 1.0)
    robot.joint_damping(0.3)
    cmd = robot.finish()
    assert np.all(cmd.mode[3:] == MODE_IMPEDANCE) and np.all(cmd.kp_nm_per_rad[3:] == 20.0)
    assert np.allclose(cmd.position_rad[3:], (0.1, -0.4, 0.6))
    assert np.all(cmd.mode[:3] == MODE_IMPEDANCE) and np.all(cmd.kd_nm_s_per_rad[:3] == 0.3)
    assert np.all(cmd.kp_nm_per_rad[:3] == 0.0)
    robot.update(measurements(q), imu(0.0, 0.0), None)
    robot.add_foot_force(0, 0.0, 0.0, -10.0)
    robot.damp()
    assert np.all(robot.finish().mode == MODE_DAMPING)


def test_foot_force_from_measured_torque_inverts_eq_3_1(kin):
    robot = VirtualRobot(kin)
    q = np.array([0.02, -0.5, 0.7, -0.02, 0.5, -0.7])
    robot.update(measurements(q), imu(0.05, -0.1), None)
    f = np.array([3.0, -2.0, -50.0])
    tau = np.concatenate([robot.J_H[i].T @ f for i in range(2)])
    robot.update(measurements(q, tau=tau), imu(0.05, -0.1), None)
    for i in range(2):
        assert np.allclose(robot.foot_force_H(i), f)


@pytest.mark.parametrize("leg", [0, 1])
def test_yaw_inertia_without_a_leg_agrees_with_mujoco(kin, leg):
    """What the turning walk turns about a planted leg (vcos, "Turning"): the mass, centre and
    yaw inertia of the robot less that leg's links, from pinocchio, against MuJoCo's bodies at
    the same joint angles (level base: H is the base frame)."""
    import mujoco
    from nabi_model.model import model_path

    m = mujoco.MjModel.from_xml_path(str(model_path()))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(leg)
    q = rng.uniform(-0.4, 0.4, N)
    for k, name in enumerate(JOINT_NAMES):
        d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]] = q[k]
    d.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
    d.qpos[:3] = 0.0
    mujoco.mj_kinematics(m, d)
    prefix = LEG_NAMES[leg] + "_"
    base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "base_link")
    bodies = [b for b in range(m.nbody) if b == base or (m.body_rootid[b] == base and b != base
              and not mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b).startswith(prefix))]
    mass = sum(m.body_mass[b] for b in bodies)
    com = sum(m.body_mass[b] * d.xipos[b] for b in bodies) / mass
    izz = 0.0
    for b in bodies:
        R = d.ximat[b].reshape(3, 3)
        I_world = R @ np.diag(m.body_inertia[b]) @ R.T
        r = d.xipos[b] - com
        izz += I_world[2, 2] + m.body_mass[b] * (r[0] ** 2 + r[1] ** 2)

    robot = VirtualRobot(kin, RobotConfig())
    robot.update(measurements(q), imu(0.0, 0.0), None)
    mass_p, com_p, izz_p = robot.yaw_inertia_without_leg(leg)
    assert mass_p == pytest.approx(mass, rel=1e-9)
    assert np.allclose(com_p, com[:2], atol=1e-9)
    assert izz_p == pytest.approx(izz, rel=1e-6)
    assert mass_p < robot.mass_kg - 1.0   # a leg is about a tenth of the robot
