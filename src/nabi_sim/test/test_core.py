"""The simulation core: BEAR modes, limits, sensors, determinism, experiments. No ROS."""
import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from nabi_model import model as nabi_model
from nabi_model.errors import ConfigError
from nabi_model.names import JOINT_NAMES
from nabi_model.robot_interface import (MODE_DAMPING, MODE_IMPEDANCE, MODE_POSITION, MODE_TORQUE,
                                        MODE_VELOCITY, JointCommandArrays)
from nabi_sim.core.actuator import ActuatorConfig, BearActuatorBank
from nabi_sim.core.imu import ImuConfig
from nabi_sim.core.simulation import SimConfig, Simulation, SimulationError

# Legs lifted clear of the ground (feet well above the floor with the base welded at 0.75 m).
LIFTED_Q = np.array([0.0, 0.3, -1.4, 0.0, -0.3, 1.4])


@pytest.fixture(scope="module")
def welded_model_path(tmp_path_factory):
    """The scene with the robot's base welded where the keyframe 'stand' puts it: a fixed-base
    rig. The welded robot is written as nabi2.xml beside a copy of scene.xml, which includes it."""
    xml = nabi_model.model_path().read_text()
    weld = ('<equality><weld body1="base_link" '
            'solref="0.002 1"/></equality>\n</mujoco>')
    assert xml.rstrip().endswith("</mujoco>")
    folder = tmp_path_factory.mktemp("model")
    (folder / nabi_model.model_path().name).write_text(xml.rstrip()[: -len("</mujoco>")] + weld)
    path = folder / "scene_welded.xml"
    path.write_text(nabi_model.scene_path().read_text())
    return path


def command(mode, **fields):
    cmd = JointCommandArrays.damping()
    cmd.mode[:] = mode
    for key, value in fields.items():
        getattr(cmd, key)[:] = value
    return cmd


def lifted_sim(path, **config):
    sim = Simulation(SimConfig(**config), model_path=path)
    sim.data.qpos[7:13] = LIFTED_Q
    mujoco.mj_forward(sim.model, sim.data)
    sim.actuators.reset(LIFTED_Q)
    return sim


def run(sim, cmd, seconds):
    sim.set_command(cmd)
    for _ in range(int(round(seconds / sim.config.control_period_s))):
        sim.step()


def test_impedance_mode_steady_state_error_is_gravity_torque_over_kp(welded_model_path):
    kp = 20.0
    sim = lifted_sim(welded_model_path)
    run(sim, command(MODE_IMPEDANCE, position_rad=LIFTED_Q, kp_nm_per_rad=kp, kd_nm_s_per_rad=2.0), 2.0)
    q = sim.data.qpos[7:13].copy()
    # pinocchio's gravity torque for this configuration, base at the weld pose
    pin_model = nabi_model.load_pinocchio()
    q_pin = nabi_model.mj_qpos_to_pin_q(sim.data.qpos.copy())
    g = pin.computeGeneralizedGravity(pin_model, pin_model.createData(), q_pin)[6:]
    assert np.max(np.abs(g)) > 0.3, "the rig must load the joints"
    error = LIFTED_Q - q
    np.testing.assert_allclose(error, g / kp, atol=5e-4)
    np.testing.assert_allclose(sim.actuators.torque_nm, g, atol=0.05)
    assert np.max(np.abs(sim.data.qvel[6:12])) < 1e-3


def test_position_mode_reaches_its_goal_and_velocity_mode_tracks(welded_model_path):
    sim = lifted_sim(welded_model_path)
    goal = LIFTED_Q + np.array([0.2, -0.2, 0.3, -0.2, 0.2, -0.3])
    run(sim, command(MODE_POSITION, position_rad=goal), 1.5)
    cfg = sim.config.actuator
    # the cascade behaves like a stiff PD: residual = gravity torque / kp_pos (< 0.05 rad here)
    assert np.max(np.abs(sim.data.qpos[7:13] - goal)) < 10.0 / cfg.position_kp_nm_per_rad
    sim = lifted_sim(welded_model_path)
    cmd = command(MODE_DAMPING)
    cmd.mode[2] = MODE_VELOCITY
    cmd.velocity_rad_s[2] = -5.0  # turn the front knee (continuous joint) for a quarter turn
    run(sim, cmd, 0.3)
    assert sim.data.ncon == 0
    knee_speed = sim.actuators.velocity_rad_s[2]
    assert -5.5 < knee_speed < -4.0  # short of 5: the velocity loop is proportional only


def test_torque_is_saturated_at_peak_and_by_the_speed_line(welded_model_path):
    sim = lifted_sim(welded_model_path)
    cmd = command(MODE_DAMPING)
    cmd.mode[2] = MODE_TORQUE
    cmd.effort_nm[2] = 100.0  # far above the 32 N m peak
    bank = BearActuatorBank(ActuatorConfig(), 6, 0.0005)
    bank.reset(np.zeros(6))
    bank.set_command(cmd)
    assert bank.step(np.zeros(6))[2] == pytest.approx(32.0)  # at rest: the peak, not the request
    sim.set_command(cmd)
    peak_speed = 0.0
    for _ in range(1500):
        sim.step()
        peak_speed = max(peak_speed, abs(sim.data.qvel[6 + 2]))
        assert abs(sim.actuators.torque_nm[2]) <= 32.0 + 1e-9
    cfg = sim.config.actuator
    assert 0.8 * cfg.max_speed_rad_s < peak_speed <= cfg.max_speed_rad_s * 1.02
    # at speed the motoring torque left is what the torque-speed line allows
    qd = sim.actuators.velocity_rad_s[2]
    assert sim.actuators.torque_nm[2] <= cfg.peak_torque_nm * (1 - abs(qd) / cfg.max_speed_rad_s) + 1e-6


def test_speed_line_limits_motoring_only():
    bank = BearActuatorBank(ActuatorConfig(), 4, 0.0005)
    tau = np.array([30.0, -30.0, 30.0, -30.0])
    qd = np.array([15.7, 15.7, -15.7, 40.0])
    out = bank.limit(tau, qd)
    # motoring at half speed: half the peak; braking: the full request; beyond no-load: zero
    np.testing.assert_allclose(out, [16.0, -30.0, 30.0, -30.0])
    assert bank.limit(np.array([5.0]), np.array([40.0]))[0] == 0.0


def test_current_is_torque_over_the_torque_constant_and_encoder_is_quantised(welded_model_path):
    sim = lifted_sim(welded_model_path)
    run(sim, command(MODE_IMPEDANCE, position_rad=LIFTED_Q, kp_nm_per_rad=50.0, kd_nm_s_per_rad=1.0), 0.2)
    meas = sim.joint_measurements()
    np.testing.assert_allclose(meas.current_a * sim.config.actuator.torque_constant_nm_per_a, meas.torque_nm)
    ticks = meas.position_rad / sim.config.actuator.encoder_resolution_rad
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-6)
    true_q = sim.data.qpos[7:13]
    assert np.max(np.abs(meas.position_rad - true_q)) <= sim.config.actuator.encoder_resolution_rad


def scripted_run(seed, steps=600):
    sim = Simulation(SimConfig(seed=seed))
    q0 = nabi_model.keyframe_qpos(sim.model, "stand")[7:13]
    out = []
    for k in range(steps):
        goal = q0 + 0.1 * math.sin(2 * math.pi * 2.0 * k * 1e-3)
        sim.set_command(command(MODE_IMPEDANCE, position_rad=goal, kp_nm_per_rad=200.0, kd_nm_s_per_rad=3.0))
        sim.step()
        if k == 300:
            sim.push(np.array([0.0, 30.0, 0.0]), 0.05)
        imu = sim.take_imu_samples()
        out.append(np.concatenate([sim.data.qpos, sim.data.qvel] +
                                  [np.concatenate([s.orientation_xyzw, s.angular_velocity_rad_s,
                                                   s.linear_acceleration_m_s2]) for s in imu]))
    return out


def test_same_seed_same_trajectory_bit_for_bit():
    a, b = scripted_run(7), scripted_run(7)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    c = scripted_run(8)
    assert not all(np.array_equal(x, y) for x, y in zip(a, c)), "the seed must change the IMU noise"


def test_reset_repeats_the_run():
    sim = Simulation(SimConfig(seed=3))
    cmd = command(MODE_IMPEDANCE, position_rad=nabi_model.keyframe_qpos(sim.model, "stand")[7:13],
                  kp_nm_per_rad=150.0, kd_nm_s_per_rad=3.0)
    run(sim, cmd, 0.3)
    first = sim.data.qpos.copy(), sim.take_imu_samples()[-1].linear_acceleration_m_s2
    sim.reset("stand", 3)
    run(sim, cmd, 0.3)
    assert np.array_equal(first[0], sim.data.qpos)
    assert np.array_equal(first[1], sim.take_imu_samples()[-1].linear_acceleration_m_s2)


def test_imu_and_ground_truth_agree_with_mujoco_within_the_configured_noise():
    cfg = ImuConfig()
    sim = Simulation(SimConfig(seed=11, imu=cfg))
    q0 = nabi_model.keyframe_qpos(sim.model, "stand")[7:13]
    run(sim, command(MODE_IMPEDANCE, position_rad=q0, kp_nm_per_rad=200.0, kd_nm_s_per_rad=3.0), 0.5)
    sim.take_imu_samples()
    run(sim, command(MODE_IMPEDANCE, position_rad=q0, kp_nm_per_rad=200.0, kd_nm_s_per_rad=3.0), 1.0)
    samples = sim.take_imu_samples()
    assert len(samples) == 400  # 400 Hz over 1 s
    gt = sim.ground_truth()
    rot = sim.data.xmat[sim._base_body].reshape(3, 3)
    # standing still: specific force = R^T (0, 0, g); gyro = 0, up to bias + white noise
    accel = np.mean([s.linear_acceleration_m_s2 for s in samples], axis=0)
    gyro = np.mean([s.angular_velocity_rad_s for s in samples], axis=0)
    accel_tol = (5 * cfg.accel_bias_initial_std_m_s2
                 + 5 * cfg.accel_noise_density_m_s2_rthz * math.sqrt(cfg.rate_hz / len(samples)))
    gyro_tol = (5 * cfg.gyro_bias_initial_std_rad_s
                + 5 * cfg.gyro_noise_density_rad_s_rthz * math.sqrt(cfg.rate_hz / len(samples)))
    np.testing.assert_allclose(accel, rot.T @ np.array([0.0, 0.0, 9.81]), atol=accel_tol + 0.02)
    np.testing.assert_allclose(gyro, 0.0, atol=gyro_tol + 1e-3)
    # white noise: the sample spread matches the configured density
    spread = np.std([s.angular_velocity_rad_s for s in samples], axis=0)
    sigma = cfg.gyro_noise_density_rad_s_rthz * math.sqrt(cfg.rate_hz)
    assert np.all((0.7 * sigma < spread) & (spread < 1.5 * sigma))
    # attitude within the configured onboard-filter error (5 sigma of the heading term)
    q_true = gt.orientation_world_xyzw
    q_meas = samples[-1].orientation_xyzw
    angle = 2 * math.acos(min(1.0, abs(float(np.dot(q_true, q_meas)))))
    assert angle < 5 * max(cfg.attitude_error_std_rad)
    # ground truth is MuJoCo's state, its twist in the base frame
    np.testing.assert_array_equal(gt.position_world_m, sim.data.qpos[0:3])
    np.testing.assert_allclose(rot @ gt.linear_velocity_base_m_s, sim.data.qvel[0:3], atol=1e-12)
    np.testing.assert_array_equal(gt.angular_velocity_base_rad_s, sim.data.qvel[3:6])


def test_push_moves_the_base_and_ends():
    sim = Simulation(SimConfig())
    q0 = nabi_model.keyframe_qpos(sim.model, "stand")[7:13]
    cmd = command(MODE_IMPEDANCE, position_rad=q0, kp_nm_per_rad=200.0, kd_nm_s_per_rad=3.0)
    run(sim, cmd, 0.2)
    sim.push(np.array([0.0, 40.0, 0.0]), 0.1)
    run(sim, cmd, 0.1)
    assert sim.ground_truth().linear_velocity_world_m_s[1] > 0.05
    assert np.array_equal(sim.data.xfrc_applied[sim._base_body], np.zeros(6)) or sim.time_s < 0.3 + 1e-9
    run(sim, cmd, 0.01)
    assert not np.any(sim.data.xfrc_applied)
    with pytest.raises(ValueError):
        sim.push(np.array([np.nan, 0.0, 0.0]), 0.1)
    with pytest.raises(ValueError):
        sim.push(np.array([1.0, 0.0, 0.0]), -1.0)
    with pytest.raises(ValueError, match="at most 500 N"):  # 1e6 N was accepted (issue 19)
        sim.push(np.array([0.0, 1e6, 0.0]), 0.1)


def test_ground_tilt_reaches_its_target_after_the_ramp():
    sim = Simulation(SimConfig(tilt_ramp_s=0.05))
    sim.set_ground_tilt(0.0, 0.5)
    run(sim, command(MODE_DAMPING), 0.1)
    floor_z = np.array(sim.data.geom_xmat[sim._floor_geom]).reshape(3, 3)[:, 2]
    assert math.acos(floor_z[2]) == pytest.approx(0.5, abs=1e-6)
    assert floor_z[0] > 0  # tilted about +y: the normal leans toward +x
    with pytest.raises(ValueError):
        sim.set_ground_tilt(0.0, 2.0)


def test_bad_configuration_names_the_key():
    with pytest.raises(ConfigError, match="imu.rate_hz"):
        ImuConfig(rate_hz=500.0)
    with pytest.raises(ConfigError, match="control_period_s"):
        Simulation(SimConfig(control_period_s=0.0012))
    with pytest.raises(ConfigError, match="actuator.peak_torque_nm"):
        ActuatorConfig(peak_torque_nm=-1.0)
    assert len(JOINT_NAMES) == 6


def test_true_contacts_carry_the_weight_when_standing():
    sim = Simulation(SimConfig())
    q0 = nabi_model.keyframe_qpos(sim.model, "stand")[7:13]
    run(sim, command(MODE_IMPEDANCE, position_rad=q0, kp_nm_per_rad=200.0, kd_nm_s_per_rad=3.0), 1.0)
    contacts = sim.foot_contacts()
    weight_n = mujoco.mj_getTotalmass(sim.model) * 9.81
    assert contacts.in_contact.tolist() == [True, True]
    assert contacts.normal_force_n.sum() == pytest.approx(weight_n, rel=0.02)
    sim.reset("stand")
    sim.data.qpos[2] += 0.2  # lift the robot: no contact
    mujoco.mj_forward(sim.model, sim.data)
    assert sim.foot_contacts().in_contact.tolist() == [False, False]


def test_headless_rendering_writes_png_frames_and_a_gif(tmp_path):
    from PIL import Image

    from nabi_sim.core.render import RenderError, RunRenderer
    sim = Simulation(SimConfig())
    try:
        frames = RunRenderer(sim.model, tmp_path / "frames", fps=50.0, width=160, height=120)
    except RenderError as exc:
        pytest.skip(f"no off-screen GL on this machine: {exc}")
    gif = RunRenderer(sim.model, tmp_path / "run.gif", fps=50.0, width=160, height=120)
    for _ in range(100):
        sim.step()
        frames.maybe_capture(sim.data)
        gif.maybe_capture(sim.data)
    assert frames.frame_count == 6  # t = 0.001, then every 20 ms up to 0.1 s
    frames.close()
    gif.close()
    pngs = sorted((tmp_path / "frames").glob("frame_*.png"))
    assert len(pngs) == 6
    image = np.asarray(Image.open(pngs[-1]))
    assert image.shape == (120, 160, 3) and image.std() > 5.0, "a real picture, not a blank frame"
    assert Image.open(tmp_path / "run.gif").n_frames == 6
    with pytest.raises(RenderError):
        RunRenderer(sim.model, tmp_path / "run.avi")


@pytest.mark.parametrize("field", ["qpos", "qvel"])
def test_a_diverged_state_raises_instead_of_running_on_silently(field, tmp_path, monkeypatch):
    """MuJoCo resets a NaN/inf state by itself (and only counts a warning); the core must say
    so rather than carry on from the reset state."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT in the cwd
    sim = Simulation(SimConfig())
    getattr(sim.data, field)[3] = np.nan
    with pytest.raises(SimulationError, match="diverged"):
        sim.step()
    sim.reset("stand")  # a reset clears it
    sim.step()


def test_a_refused_reset_leaves_the_simulation_untouched():
    from nabi_model.errors import NabiError
    sim = Simulation(SimConfig())
    for _ in range(50):
        sim.step()
    qpos, t = sim.data.qpos.copy(), sim.time_s
    with pytest.raises(NabiError, match="handstand"):
        sim.reset("handstand")
    assert sim.time_s == t and np.array_equal(sim.data.qpos, qpos)
