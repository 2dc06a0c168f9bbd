"""The MJCF is the single source of truth: MuJoCo and pinocchio must agree on it (STYLE.md 7, 10).

Mass, joint order, world-frame forward kinematics and velocities are cross-checked between the
two libraries on seeded random configurations; every keyframe is stepped in MuJoCo and must not
raise a warning, and the stand and pronk stances must be holdable with the motors.
"""

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from nabi_model import model as nm
from nabi_model.errors import ModelError
from nabi_model.names import (IMU_SITE_NAME, JOINT_NAMES, KEYFRAME_NAMES, LEG_NAMES,
                              foot_site_name, leg_joint_names)

TOTAL_MASS_KG = 11.0
SITES = (IMU_SITE_NAME,) + tuple(foot_site_name(leg) for leg in LEG_NAMES)
N_RANDOM = 100


@pytest.fixture(scope="module")
def mj_model():
    return nm.load_mujoco()


@pytest.fixture(scope="module")
def pin_model():
    return nm.load_pinocchio()


def random_state(rng, mj_model):
    """A random MuJoCo (qpos, qvel): base anywhere, any orientation, joints over a full turn."""
    qpos = np.empty(mj_model.nq)
    qpos[0:3] = rng.uniform(-2.0, 2.0, 3)
    quat = rng.normal(size=4)
    qpos[3:7] = quat / np.linalg.norm(quat)
    qpos[7:] = rng.uniform(-np.pi, np.pi, len(JOINT_NAMES))
    qvel = rng.normal(scale=2.0, size=mj_model.nv)
    return qpos, qvel


def foot_radius_m(mj_model, leg):
    return float(mj_model.geom(foot_site_name(leg)).size[0])


# --- mass and names --------------------------------------------------------------------------
def test_total_mass_is_11_kg_in_both(mj_model, pin_model):
    assert abs(mj_model.body_subtreemass[0] - TOTAL_MASS_KG) < 1e-6
    assert abs(sum(inertia.mass for inertia in pin_model.inertias) - TOTAL_MASS_KG) < 1e-6


def test_legs_are_about_20_percent_of_mass(mj_model):
    for leg in LEG_NAMES:
        leg_root = mj_model.jnt_bodyid[mj_model.joint(leg_joint_names(leg)[0]).id]
        fraction = mj_model.body_subtreemass[leg_root] / TOTAL_MASS_KG
        assert 0.09 <= fraction <= 0.11, (leg, fraction)  # two legs together: ~20 %


def test_joint_order_in_both(mj_model, pin_model):
    hinges = [mj_model.joint(i).name for i in range(mj_model.njnt)
              if mj_model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    assert tuple(hinges) == JOINT_NAMES
    assert list(nm.joint_qpos_adr(mj_model)) == list(range(7, 13))
    assert list(nm.joint_dof_adr(mj_model)) == list(range(6, 12))
    assert tuple(mj_model.actuator(i).name for i in range(mj_model.nu)) == JOINT_NAMES
    assert pin_model.joints[1].shortname() == "JointModelFreeFlyer"
    assert tuple(pin_model.names[2:]) == JOINT_NAMES
    for name in JOINT_NAMES:  # same q/v slots in both libraries
        joint = pin_model.joints[pin_model.getJointId(name)]
        assert joint.idx_q == mj_model.joint(name).qposadr[0]
        assert joint.idx_v == mj_model.joint(name).dofadr[0]


def test_sites_are_pinocchio_frames(pin_model):
    for site in SITES:
        assert pin_model.frames[pin_model.getFrameId(site)].type == pin.FrameType.OP_FRAME


def test_motor_torque_range(mj_model, pin_model):
    for name in JOINT_NAMES:
        assert tuple(mj_model.actuator(name).ctrlrange) == (-32.0, 32.0)
        assert mj_model.actuator(name).trnid[0] == mj_model.joint(name).id
    np.testing.assert_array_equal(pin_model.effortLimit[6:], 32.0)


# --- forward kinematics and velocities, MuJoCo vs pinocchio -----------------------------------
def test_world_kinematics_agree(mj_model, pin_model):
    rng = np.random.default_rng(1)
    mj_data, pin_data = mujoco.MjData(mj_model), pin_model.createData()
    for _ in range(N_RANDOM):
        qpos, _ = random_state(rng, mj_model)
        mj_data.qpos[:] = qpos
        mujoco.mj_kinematics(mj_model, mj_data)
        pin.framesForwardKinematics(pin_model, pin_data, nm.mj_qpos_to_pin_q(qpos))
        for site in SITES:
            oMf = pin_data.oMf[pin_model.getFrameId(site)]
            np.testing.assert_allclose(oMf.translation, mj_data.site(site).xpos, atol=1e-9)
            np.testing.assert_allclose(oMf.rotation, mj_data.site(site).xmat.reshape(3, 3),
                                       atol=1e-9)


def test_velocities_agree(mj_model, pin_model):
    """Foot and IMU velocities (world-aligned) from MuJoCo Jacobians and cvel vs pinocchio."""
    rng = np.random.default_rng(2)
    mj_data, pin_data = mujoco.MjData(mj_model), pin_model.createData()
    jacp, jacr = np.zeros((3, mj_model.nv)), np.zeros((3, mj_model.nv))
    vel6 = np.zeros(6)
    for _ in range(N_RANDOM):
        qpos, qvel = random_state(rng, mj_model)
        mj_data.qpos[:], mj_data.qvel[:] = qpos, qvel
        mujoco.mj_forward(mj_model, mj_data)
        q, v = nm.mj_qpos_to_pin_q(qpos), nm.mj_qvel_to_pin_v(qpos, qvel)
        pin.forwardKinematics(pin_model, pin_data, q, v)
        pin.updateFramePlacements(pin_model, pin_data)
        for site in SITES:
            site_id = mj_model.site(site).id
            mujoco.mj_jacSite(mj_model, mj_data, jacp, jacr, site_id)
            mujoco.mj_objectVelocity(mj_model, mj_data, mujoco.mjtObj.mjOBJ_SITE, site_id,
                                     vel6, 0)  # world-aligned (angular, linear)
            pin_vel = pin.getFrameVelocity(pin_model, pin_data, pin_model.getFrameId(site),
                                           pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(pin_vel.linear, jacp @ qvel, atol=1e-9)
            np.testing.assert_allclose(pin_vel.angular, jacr @ qvel, atol=1e-9)
            np.testing.assert_allclose(pin_vel.linear, vel6[3:], atol=1e-9)
            np.testing.assert_allclose(pin_vel.angular, vel6[:3], atol=1e-9)


def test_conversions_round_trip_and_frames():
    rng = np.random.default_rng(3)
    quat_wxyz = rng.normal(size=4)
    quat_wxyz /= np.linalg.norm(quat_wxyz)
    qpos = np.concatenate([[0.1, -0.2, 0.7], quat_wxyz, rng.uniform(-1, 1, 6)])
    qvel = rng.normal(size=12)
    q = nm.mj_qpos_to_pin_q(qpos)
    np.testing.assert_array_equal(q[3:7], np.roll(quat_wxyz, -1))  # x y z w
    np.testing.assert_array_equal(nm.pin_q_to_mj_qpos(q), qpos)
    v = nm.mj_qvel_to_pin_v(qpos, qvel)
    R_WB = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
    np.testing.assert_allclose(R_WB @ v[0:3], qvel[0:3], atol=1e-12)  # local -> world
    np.testing.assert_array_equal(v[3:], qvel[3:])  # angular (body frame) and joints copied
    np.testing.assert_allclose(nm.pin_v_to_mj_qvel(q, v), qvel, atol=1e-12)
    with pytest.raises(ValueError):
        nm.mj_qpos_to_pin_q(np.zeros(7))


# --- keyframes ---------------------------------------------------------------------------------
def test_keyframes_match_pinocchio_reference_configurations(mj_model, pin_model):
    for name in KEYFRAME_NAMES:
        np.testing.assert_allclose(pin_model.referenceConfigurations[name],
                                   nm.mj_qpos_to_pin_q(nm.keyframe_qpos(mj_model, name)),
                                   atol=1e-12)


@pytest.mark.parametrize("key", KEYFRAME_NAMES)
def test_keyframe_feet_on_ground_without_penetration(mj_model, key):
    data = mujoco.MjData(mj_model)
    data.qpos[:] = nm.keyframe_qpos(mj_model, key)
    mujoco.mj_forward(mj_model, data)
    for leg in LEG_NAMES:
        foot_z = data.site(foot_site_name(leg)).xpos[2]
        assert abs(foot_z - foot_radius_m(mj_model, leg)) < 1e-3, (key, leg, foot_z)
    assert all(data.contact.dist[: data.ncon] > -1e-3)  # nothing sinks into the floor
    np.testing.assert_allclose(data.qpos[3:7], [1, 0, 0, 0])  # body level
    lo, hi = mj_model.jnt_range[mj_model.jnt_limited.astype(bool)].T
    q_limited = data.qpos[mj_model.jnt_qposadr[mj_model.jnt_limited.astype(bool)]]
    assert np.all((lo <= q_limited) & (q_limited <= hi)), key


def test_standing_height(mj_model):
    """Table 3.1: 0.85 m tall standing (top of the body box)."""
    data = mujoco.MjData(mj_model)
    data.qpos[:] = nm.keyframe_qpos(mj_model, "stand")
    mujoco.mj_forward(mj_model, data)
    body = mj_model.geom("body")
    top = data.geom(body.id).xpos[2] + body.size[2]
    assert abs(top - 0.85) < 1e-6


def _static_joint_torques(pin_model, q):
    """Joint torques (N m) that hold q statically, feet carrying the weight (min-norm forces)."""
    data = pin_model.createData()
    g = pin.computeGeneralizedGravity(pin_model, data, q)
    pin.computeJointJacobians(pin_model, data, q)
    jacobians = [pin.getFrameJacobian(pin_model, data, pin_model.getFrameId(foot_site_name(leg)),
                                      pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
                 for leg in LEG_NAMES]
    base = np.hstack([J[:, :6].T for J in jacobians])
    forces = np.linalg.lstsq(base, g[:6], rcond=None)[0].reshape(len(LEG_NAMES), 3)
    return g[6:] - sum(J[:, 6:].T @ f for J, f in zip(jacobians, forces))


@pytest.mark.parametrize("key, max_torque_nm",
                         [("stand", 5.0), ("pronk", 20.0), ("rest", 10.0)])
def test_static_torques_within_bear_ratings(pin_model, key, max_torque_nm):
    """Stand well inside the 10 N m continuous rating; pronk and stand-up inside the 32 N m peak."""
    tau = _static_joint_torques(pin_model, pin_model.referenceConfigurations[key])
    assert np.max(np.abs(tau)) < max_torque_nm, (key, tau)


def _warnings(data):
    return {mujoco.mjtWarning(i).name: data.warning[i].number
            for i in range(len(data.warning)) if data.warning[i].number}


@pytest.mark.parametrize("key, hold", [("stand", True), ("pronk", True), ("rest", True),
                                       ("rest", False)])
def test_keyframe_steps_one_second(mj_model, key, hold):
    """1 s from each keyframe: no MuJoCo warnings; held by joint PD, the base does not sink."""
    data = mujoco.MjData(mj_model)
    mujoco.mj_resetDataKeyframe(mj_model, data, mj_model.key(key).id)
    qadr, dadr, act = nm.joint_qpos_adr(mj_model), nm.joint_dof_adr(mj_model), \
        nm.actuator_ids(mj_model)
    q_hold, z0 = data.qpos[qadr].copy(), data.qpos[2]
    kp_nm_per_rad, kd_nm_s_per_rad = 300.0, 5.0
    heights = []
    for _ in range(round(1.0 / mj_model.opt.timestep)):
        if hold:
            data.ctrl[act] = (kp_nm_per_rad * (q_hold - data.qpos[qadr])
                              - kd_nm_s_per_rad * data.qvel[dadr])
        mujoco.mj_step(mj_model, data)
        heights.append(data.qpos[2])
    assert not _warnings(data), _warnings(data)
    assert np.all(np.isfinite(data.qpos))
    if hold:
        assert max(abs(h - z0) for h in heights) < 0.03, key
        assert np.all(np.abs(data.ctrl) < 32.0)  # not saturated: the stance is feasible


# --- loader behaviour --------------------------------------------------------------------------
def test_model_path_env_override(monkeypatch, tmp_path):
    monkeypatch.delenv(nm.MODEL_PATH_ENV, raising=False)
    source = nm.model_path()  # from the ament index when installed, else the source tree
    assert source.is_file()
    copy = tmp_path / "robot.xml"
    copy.write_text(source.read_text())
    monkeypatch.setenv(nm.MODEL_PATH_ENV, str(copy))
    assert nm.model_path() == copy
    monkeypatch.setenv(nm.MODEL_PATH_ENV, str(tmp_path / "missing.xml"))
    with pytest.raises(ModelError, match="missing.xml"):
        nm.model_path()
    with pytest.raises(ModelError):
        nm.load_mujoco(tmp_path / "missing.xml")


def test_scene_path_env_override(monkeypatch, tmp_path):
    monkeypatch.delenv(nm.SCENE_PATH_ENV, raising=False)
    source = nm.scene_path()
    assert source.parent == nm.model_path().parent  # it includes the robot file beside it
    monkeypatch.setenv(nm.SCENE_PATH_ENV, str(tmp_path / "missing_scene.xml"))
    with pytest.raises(ModelError, match="missing_scene.xml"):
        nm.scene_path()
    with pytest.raises(ModelError, match="missing_scene.xml"):
        nm.load_mujoco()


def test_a_robot_override_needs_its_own_scene(monkeypatch, tmp_path):
    """MuJoCo never simulates the shipped robot while pinocchio loads another: NABI_MODEL_PATH
    alone is refused for the scene; with a scene beside the override, both load the override."""
    monkeypatch.delenv(nm.MODEL_PATH_ENV, raising=False)
    monkeypatch.delenv(nm.SCENE_PATH_ENV, raising=False)
    shipped_robot, shipped_scene = nm.model_path().read_text(), nm.scene_path().read_text()
    base_mass = '<inertial pos="0 0 0" mass="8.8"'
    assert shipped_robot.count(base_mass) == 1
    robot = tmp_path / "nabi2.xml"
    robot.write_text(shipped_robot.replace(base_mass, '<inertial pos="0 0 0" mass="9.8"'))
    monkeypatch.setenv(nm.MODEL_PATH_ENV, str(robot))
    with pytest.raises(ModelError, match="NABI_SCENE_PATH is not set"):
        nm.scene_path()
    with pytest.raises(ModelError, match="NABI_SCENE_PATH is not set"):
        nm.load_mujoco()
    scene = tmp_path / "scene.xml"
    scene.write_text(shipped_scene)
    monkeypatch.setenv(nm.SCENE_PATH_ENV, str(scene))
    mj = nm.load_mujoco()
    assert mj.body_mass[mj.body("base_link").id] == pytest.approx(9.8)
    assert nm.load_pinocchio().inertias[1].mass == pytest.approx(9.8)


def test_the_scene_is_the_robot_plus_the_floor(mj_model, pin_model):
    """The mujoco_menagerie layout: MuJoCo's scene holds the robot and then the ground; the robot
    file alone (what pinocchio loads) has no world in it."""
    robot = nm.load_mujoco(nm.model_path())
    assert mj_model.nbody == robot.nbody + 1 and mj_model.body(mj_model.nbody - 1).name == "ground"
    assert mj_model.ngeom == robot.ngeom + 1 and mj_model.geom(mj_model.ngeom - 1).name == "floor"
    for name in ("body_mass", "body_pos", "body_inertia", "geom_size", "dof_armature",
                 "dof_damping", "actuator_ctrlrange", "key_qpos"):
        n = len(getattr(robot, name))
        np.testing.assert_array_equal(getattr(mj_model, name)[:n], getattr(robot, name), name)
    assert (mj_model.opt.timestep, mj_model.opt.integrator) == (robot.opt.timestep,
                                                                robot.opt.integrator)
    assert robot.nlight == 0 and not any(f.name in ("ground", "floor") for f in pin_model.frames)


def test_check_names_what_is_missing(mj_model):
    xml = nm.model_path().read_text()
    broken = mujoco.MjModel.from_xml_string(
        xml.replace('<key name="rest"', '<key name="resting"')
           .replace('<site name="back_foot"', '<site name="back_toe"'))
    with pytest.raises(ModelError, match="rest") as err:
        nm.check_mujoco_model(broken)
    assert "back_foot" in str(err.value)
    nm.check_mujoco_model(mj_model)
    with pytest.raises(ModelError, match="jump"):
        nm.keyframe_qpos(mj_model, "jump")


def test_nothing_happens_at_import():
    """Importing the model package loads no model and pulls in neither ROS nor the engines."""
    code = ("import sys, nabi_model.model, nabi_model.kinematics; "
            "bad = {'rclpy', 'mujoco', 'pinocchio'} & set(sys.modules); "
            "print(*sorted(bad)); sys.exit(bool(bad))")
    env_path = str(Path(nm.__file__).resolve().parents[1])
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            env={"PYTHONPATH": env_path}, check=False)
    assert result.returncode == 0, result.stdout + result.stderr
