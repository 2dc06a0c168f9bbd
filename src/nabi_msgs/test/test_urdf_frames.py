"""robot_description and tf from the one MJCF (issue 18 item 2): the URDF generated at build time
is the MJCF's robot, and the tf frames computed from joint angles are MuJoCo's body poses.

Cross-checks (STYLE.md 10): the installed URDF is what the generator makes of the MJCF now (not a
stale copy); pinocchio's model of the URDF and MuJoCo's of the MJCF put every link and site at
the same world pose on seeded random configurations; nabi_model.frames' transforms, composed
down the tree from a base pose, give MuJoCo's body and site poses too.
"""
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from nabi_model import model as nm
from nabi_model.errors import ModelError
from nabi_model.frames import LinkFrames
from nabi_model.names import BASE_BODY_NAME, JOINT_NAMES
from nabi_model.rotation import quat_wxyz_to_rpy
from nabi_model.urdf import urdf_from_mjcf, urdf_from_mujoco, urdf_path

from test_model import random_state  # (this directory: pytest puts it on the path)

N_RANDOM = 50
TOL_M = 1e-9
TOL_ROT = 1e-9


@pytest.fixture(scope="module")
def mj_model():
    return nm.load_mujoco()


@pytest.fixture(scope="module")
def urdf_text():
    return urdf_from_mjcf(nm.model_path())


def random_qpos(rng, mj_model):
    """A random MuJoCo qpos: test_model's random state (base anywhere, any orientation, joints
    over a full turn) without its velocities."""
    return random_state(rng, mj_model)[0]


def mujoco_poses(mj_model, qpos):
    """{body or site name: (position (3,), rotation (3, 3))} in the world, by MuJoCo."""
    data = mujoco.MjData(mj_model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(mj_model, data)
    poses = {}
    for b in range(1, mj_model.nbody):
        poses[mj_model.body(b).name] = (data.xpos[b].copy(), data.xmat[b].reshape(3, 3).copy())
    for s in range(mj_model.nsite):
        poses[mj_model.site(s).name] = (data.site_xpos[s].copy(), data.site_xmat[s].reshape(3, 3).copy())
    return poses


def test_the_installed_urdf_is_the_mjcfs(urdf_text):
    assert urdf_path().read_text() == urdf_text, "install/ holds a stale URDF: rebuild"


def test_the_urdf_has_a_link_per_body_and_site_and_a_joint_per_hinge(urdf_text, mj_model):
    robot = ET.fromstring(urdf_text)
    links = [link.get("name") for link in robot.findall("link")]
    assert links[0] == BASE_BODY_NAME
    assert set(links) == {"base_link", "front_hip", "front_femur", "front_tibia", "back_hip",
                          "back_femur", "back_tibia", "imu", "front_foot", "back_foot"}
    joints = {j.get("name"): j for j in robot.findall("joint")}
    for name in JOINT_NAMES:
        kind = joints[name].get("type")
        mj_joint = mj_model.joint(name)
        assert kind == ("revolute" if mj_joint.limited[0] else "continuous"), name
        limit = joints[name].find("limit")
        assert float(limit.get("effort")) == 32.0
        if kind == "revolute":
            assert (float(limit.get("lower")), float(limit.get("upper"))) == tuple(mj_joint.range)
    # capsules drawn as a cylinder and two spheres: the tibia and the foot, 3 shapes each
    tibia = next(link for link in robot.findall("link") if link.get("name") == "front_tibia")
    shapes = [v.find("geometry")[0].tag for v in tibia.findall("visual")]
    assert sorted(shapes) == ["cylinder", "cylinder", "sphere", "sphere", "sphere", "sphere"]


def test_pinocchio_of_the_urdf_poses_every_link_as_mujoco_does(tmp_path, urdf_text, mj_model):
    path = tmp_path / "nabi2.urdf"
    path.write_text(urdf_text)
    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    data = model.createData()
    assert sum(i.mass for i in model.inertias) == pytest.approx(float(sum(mj_model.body_mass)), abs=1e-9)
    rng = np.random.default_rng(18)
    for _ in range(N_RANDOM):
        qpos = random_qpos(rng, mj_model)
        q = pin.neutral(model)
        q[0:3] = qpos[0:3]
        q[3:7] = [*qpos[4:7], qpos[3]]
        for i, name in enumerate(JOINT_NAMES):
            joint = model.joints[model.getJointId(name)]
            angle = qpos[7 + i]
            if joint.nq == 2:  # continuous: (cos, sin)
                q[joint.idx_q:joint.idx_q + 2] = [np.cos(angle), np.sin(angle)]
            else:
                q[joint.idx_q] = angle
        pin.framesForwardKinematics(model, data, q)
        for name, (p, R) in mujoco_poses(mj_model, qpos).items():
            if name == "ground" or not model.existFrame(name):
                assert name == "ground", f"no URDF frame for {name}"
                continue
            placement = data.oMf[model.getFrameId(name)]
            assert np.allclose(placement.translation, p, atol=TOL_M), name
            assert np.allclose(placement.rotation, R, atol=TOL_ROT), name


def compose(frames: LinkFrames, q_joints, base_p, base_R):
    """World poses {frame: (p, R)} from a base pose and the transforms of LinkFrames, composed
    as a tf listener composes /tf and /tf_static."""
    poses = {BASE_BODY_NAME: (base_p, base_R)}
    pairs = list(zip(frames.joint_frames, *frames.joint_transforms(q_joints)))
    pairs += list(zip(frames.fixed_frames, *frames.fixed_transforms()))
    while pairs:
        rest = []
        for (parent, child), t, r in pairs:
            if parent not in poses:
                rest.append(((parent, child), t, r))
                continue
            p, R = poses[parent]
            R_child = pin.Quaternion(r[3], r[0], r[1], r[2]).toRotationMatrix()  # (w, x, y, z)
            poses[child] = (p + R @ np.array(t), R @ R_child)
        assert len(rest) < len(pairs), f"frames not connected to base_link: {rest}"
        pairs = rest
    return poses


def test_link_frames_composed_are_mujocos_body_poses(mj_model):
    frames = LinkFrames(nm.load_pinocchio())
    assert frames.joint_frames[0] == ("base_link", "front_hip")
    assert ("front_tibia", "front_foot") in frames.fixed_frames
    rng = np.random.default_rng(2)
    for _ in range(N_RANDOM):
        qpos = random_qpos(rng, mj_model)
        truth = mujoco_poses(mj_model, qpos)
        base_p, base_R = truth[BASE_BODY_NAME]
        composed = compose(frames, qpos[7:], base_p, base_R)
        assert set(composed) == set(truth) - {"ground"}
        for name, (p, R) in composed.items():
            assert np.allclose(p, truth[name][0], atol=TOL_M), name
            assert np.allclose(R, truth[name][1], atol=TOL_ROT), name


def test_link_frames_refuse_bad_angles():
    frames = LinkFrames(nm.load_pinocchio())
    with pytest.raises(ValueError):
        frames.joint_transforms([0.0] * 5)
    with pytest.raises(ValueError):
        frames.joint_transforms([0.0, np.nan, 0.0, 0.0, 0.0, 0.0])


def test_rpy_is_urdfs_fixed_axis_convention():
    rng = np.random.default_rng(5)
    for _ in range(20):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        roll, pitch, yaw = quat_wxyz_to_rpy(quat)
        R = pin.rpy.rpyToMatrix(roll, pitch, yaw)  # Rz(yaw) Ry(pitch) Rx(roll)
        expected = pin.Quaternion(*quat).toRotationMatrix()  # (w, x, y, z)
        assert np.allclose(R, expected, atol=1e-12)


def test_what_a_urdf_cannot_say_is_refused(tmp_path):
    xml = nm.model_path().read_text().replace(
        '<geom name="body" type="box"', '<geom name="body" type="ellipsoid"')
    path = tmp_path / "ellipsoid.xml"
    path.write_text(xml)
    with pytest.raises(ModelError, match="ellipsoid"):
        urdf_from_mujoco(nm.load_mujoco(path, check=False))
    no_limit = tmp_path / "no_velocity.xml"
    no_limit.write_text(nm.model_path().read_text().replace('name="max_joint_velocity_rad_s"',
                                                           'name="something_else"'))
    with pytest.raises(ModelError, match="max_joint_velocity_rad_s"):
        urdf_from_mujoco(nm.load_mujoco(no_limit, check=False))
