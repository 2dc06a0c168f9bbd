"""Find and load the NABi-2 MJCF into MuJoCo and pinocchio. No ROS.

The MJCF is the single source of truth (STYLE.md 7), laid out as mujoco_menagerie lays out a
robot: ``model/nabi2.xml`` holds the robot alone (`model_path`, what pinocchio and the URDF
generator load) and ``model/scene.xml`` includes it and adds the world, the floor and the light
(`scene_path`, what MuJoCo loads by default). Everything is looked up by name
(`nabi_model.names`). This module also converts the generalised coordinates between the two
libraries, which differ in two ways for the free-flyer root:

=================  =================================  ==========================================
                   MuJoCo ``qpos`` (13) / ``qvel`` (12)  pinocchio ``q`` (13) / ``v`` (12)
=================  =================================  ==========================================
base position      ``qpos[0:3]``, world frame, m        ``q[0:3]``, world frame, m
base orientation   ``qpos[3:7]`` = (w, x, y, z)         ``q[3:7]`` = (x, y, z, w)
base linear vel.   ``qvel[0:3]``, WORLD frame, m/s      ``v[0:3]``, BASE (local) frame, m/s
base angular vel.  ``qvel[3:6]``, base frame, rad/s     ``v[3:6]``, base (local) frame, rad/s
joints             ``[7:]`` / ``[6:]``, JOINT_NAMES order, rad and rad/s, identical in both
=================  =================================  ==========================================

so ``v[0:3] = R_WB^T qvel[0:3]`` with R_WB the base orientation, and the rest is a reordering.
The quaternion rotates base-frame vectors into the world frame in both libraries.

Nothing here runs at import time; `mujoco` and `pinocchio` are imported by the functions that
need them, so that importing `nabi_model` stays cheap.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from nabi_model.errors import ModelError
from nabi_model.names import (BASE_BODY_NAME, IMU_SITE_NAME, JOINT_NAMES, KEYFRAME_NAMES,
                              LEG_NAMES, foot_site_name)
from nabi_model.rotation import quat_wxyz_to_matrix

if TYPE_CHECKING:  # pragma: no cover - typing only
    import mujoco
    import pinocchio

MODEL_PATH_ENV = "NABI_MODEL_PATH"
"""Environment variable that, when set, overrides where the robot MJCF is looked for."""

SCENE_PATH_ENV = "NABI_SCENE_PATH"
"""Environment variable that, when set, overrides where the scene MJCF is looked for."""

PACKAGE_NAME = "nabi_msgs"
MODEL_RELPATH = Path("model") / "nabi2.xml"
"""Path of the robot MJCF inside the package share directory and inside the source package."""

SCENE_RELPATH = Path("model") / "scene.xml"
"""Path of the scene MJCF (the robot file included, plus the floor) beside the robot's."""

IMU_SENSOR_NAMES = ("imu_quat", "imu_gyro", "imu_accel")
"""MuJoCo sensors at the imu site: framequat (w, x, y, z; imu to world), gyro (rad/s, imu frame),
accelerometer (specific force, m/s^2, imu frame)."""

JOINT_SENSOR_SUFFIXES = ("pos", "vel", "torque")
"""Per-joint MuJoCo sensors are named ``<joint>_<suffix>``: jointpos (rad), jointvel (rad/s),
jointactuatorfrc (N m)."""

NQ_FREE = 7
NV_FREE = 6


def model_path() -> Path:
    """Path of ``nabi2.xml``, the robot alone (what pinocchio loads).

    Looked up in this order: the ``NABI_MODEL_PATH`` environment variable (used as is, must
    exist); the installed package (``share/nabi_msgs/model/nabi2.xml`` from the ament index);
    the source tree beside this module (``nabi_msgs/model/nabi2.xml``).

    Raises:
        ModelError: the file named by ``NABI_MODEL_PATH`` does not exist, or neither the
            installed nor the source-tree file exists.
    """
    return _find(MODEL_RELPATH, MODEL_PATH_ENV)


def scene_path() -> Path:
    """Path of ``scene.xml``, the robot on its floor (what MuJoCo loads).

    Looked up as `model_path` looks up the robot, with ``NABI_SCENE_PATH`` as the override
    and ``model/scene.xml`` in place of ``model/nabi2.xml``.

    A robot named by ``NABI_MODEL_PATH`` needs a scene of its own: the shipped scene includes
    the shipped robot, and MuJoCo would then simulate another robot than the one pinocchio
    (the estimator, the controller, the URDF) loads.

    Raises:
        ModelError: the file named by ``NABI_SCENE_PATH`` does not exist; ``NABI_MODEL_PATH``
            is set and ``NABI_SCENE_PATH`` is not; or neither the installed nor the
            source-tree file exists.
    """
    if os.environ.get(MODEL_PATH_ENV) and not os.environ.get(SCENE_PATH_ENV):
        raise ModelError(f"{MODEL_PATH_ENV} names a robot file but {SCENE_PATH_ENV} is not set: "
                         f"MuJoCo loads a scene that includes the robot; set {SCENE_PATH_ENV} to "
                         "one that includes it (a copy of model/scene.xml beside it includes "
                         f"{MODEL_RELPATH.name}), so that MuJoCo and pinocchio load the same robot")
    return _find(SCENE_RELPATH, SCENE_PATH_ENV)


def _find(relpath: Path, env: str) -> Path:
    override = os.environ.get(env)
    if override:
        path = Path(override).expanduser()
        if not path.is_file():
            raise ModelError(f"{env}={override!r} is not a file")
        return path

    tried = []
    try:
        from ament_index_python.packages import (PackageNotFoundError,
                                                 get_package_share_directory)
    except ImportError:  # no ROS environment: the source tree is the only place
        pass
    else:
        try:
            installed = Path(get_package_share_directory(PACKAGE_NAME)) / relpath
        except (PackageNotFoundError, LookupError, ValueError, OSError):
            # not in the index, or no AMENT_PREFIX_PATH at all (OSError)
            pass
        else:
            if installed.is_file():
                return installed
            tried.append(installed)

    source = Path(__file__).resolve().parents[1] / relpath
    if source.is_file():
        return source
    tried.append(source)
    raise ModelError("robot model not found; tried " + ", ".join(str(p) for p in tried)
                     + f" (set {env} to override)")


def _resolve(path: str | os.PathLike | None, default=model_path) -> Path:
    resolved = default() if path is None else Path(path)
    if not resolved.is_file():
        raise ModelError(f"robot model {str(resolved)!r} does not exist")
    return resolved


def load_mujoco(path: str | os.PathLike | None = None, *, check: bool = True) -> mujoco.MjModel:
    """Compile the MJCF into a MuJoCo model.

    Args:
        path: MJCF file; default `scene_path()` (the robot on its floor); `model_path()` gives
            the robot alone.
        check: run `check_mujoco_model` (every name the stack relies on is present).

    Raises:
        ModelError: the file is missing, does not compile, or lacks a required name.
    """
    import mujoco

    resolved = _resolve(path, scene_path)
    try:
        mj_model = mujoco.MjModel.from_xml_path(str(resolved))
    except ValueError as err:  # mujoco raises ValueError on XML / compile errors
        raise ModelError(f"{resolved}: {err}") from err
    if check:
        check_mujoco_model(mj_model)
    return mj_model


def load_pinocchio(path: str | os.PathLike | None = None) -> pinocchio.Model:
    """Build the pinocchio model from the robot MJCF, with a free-flyer root.

    The default file is `model_path()`, the robot alone: the floor, in the scene, stays out of
    pinocchio's model. The MJCF ``<freejoint>`` becomes pinocchio's JointModelFreeFlyer
    (joint 1); the sites become OP_FRAMEs of the same names (``imu``, ``front_foot``, ``back_foot``) and the keyframes
    become ``model.referenceConfigurations`` (in pinocchio's x, y, z, w quaternion order).

    Raises:
        ModelError: the file is missing or unreadable, the root is not a free flyer, the hinge
            joints are not exactly JOINT_NAMES in that order, or a site frame is missing.
    """
    import pinocchio as pin

    resolved = _resolve(path)
    try:
        pin_model = pin.buildModelFromMJCF(str(resolved))
    except (RuntimeError, ValueError) as err:
        raise ModelError(f"{resolved}: pinocchio could not parse it: {err}") from err

    if pin_model.njoints < 2 or pin_model.joints[1].shortname() != "JointModelFreeFlyer":
        raise ModelError(f"{resolved}: pinocchio root joint is not a free flyer")
    hinge_names = tuple(pin_model.names[2:])
    if hinge_names != JOINT_NAMES:
        raise ModelError(f"{resolved}: pinocchio joints {hinge_names} are not {JOINT_NAMES}")
    missing = [name for name in _site_names() if not pin_model.existFrame(name)]
    if missing:
        raise ModelError(f"{resolved}: pinocchio has no frame for site(s) {missing}")
    return pin_model


def _site_names() -> tuple[str, ...]:
    return (IMU_SITE_NAME,) + tuple(foot_site_name(leg) for leg in LEG_NAMES)


def _sensor_names() -> tuple[str, ...]:
    return IMU_SENSOR_NAMES + tuple(f"{joint}_{suffix}" for suffix in JOINT_SENSOR_SUFFIXES
                                    for joint in JOINT_NAMES)


def check_mujoco_model(mj_model: mujoco.MjModel) -> None:
    """Check that the model has everything the stack looks up by name.

    Required: a free joint on body ``base_link`` (first in qpos), the hinge joints JOINT_NAMES in
    that order right after it, one actuator per joint named like the joint, the ``imu`` and foot
    sites, the IMU and per-joint sensors, and the keyframes KEYFRAME_NAMES.

    Raises:
        ModelError: naming everything that is missing or out of order.
    """
    import mujoco

    def names(objtype, count):
        return [mujoco.mj_id2name(mj_model, objtype, i) for i in range(count)]

    problems = []
    obj = mujoco.mjtObj
    bodies = names(obj.mjOBJ_BODY, mj_model.nbody)
    if BASE_BODY_NAME not in bodies:
        problems.append(f"body {BASE_BODY_NAME!r}")
    else:
        base = bodies.index(BASE_BODY_NAME)
        free = [j for j in range(mj_model.njnt)
                if mj_model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        if (len(free) != 1 or mj_model.jnt_bodyid[free[0]] != base
                or mj_model.jnt_qposadr[free[0]] != 0):
            problems.append(f"one free joint on {BASE_BODY_NAME!r} at qpos[0:7]")

    joints = names(obj.mjOBJ_JOINT, mj_model.njnt)
    missing_joints = [j for j in JOINT_NAMES if j not in joints]
    if missing_joints:
        problems.append(f"joints {missing_joints}")
    else:
        adr = [int(mj_model.jnt_qposadr[joints.index(j)]) for j in JOINT_NAMES]
        if adr != list(range(NQ_FREE, NQ_FREE + len(JOINT_NAMES))):
            problems.append(f"joints in the order {JOINT_NAMES} at qpos[7:13] (found {adr})")

    for what, objtype, count, wanted in (
            ("actuators", obj.mjOBJ_ACTUATOR, mj_model.nu, JOINT_NAMES),
            ("sites", obj.mjOBJ_SITE, mj_model.nsite, _site_names()),
            ("sensors", obj.mjOBJ_SENSOR, mj_model.nsensor, _sensor_names()),
            ("keyframes", obj.mjOBJ_KEY, mj_model.nkey, KEYFRAME_NAMES)):
        present = set(names(objtype, count))
        missing = [name for name in wanted if name not in present]
        if missing:
            problems.append(f"{what} {missing}")

    if problems:
        raise ModelError("robot model lacks " + "; ".join(problems))


def joint_qpos_adr(mj_model: mujoco.MjModel) -> np.ndarray:
    """qpos addresses of JOINT_NAMES, in that order, looked up by name. Shape (6,), int."""
    return np.array([mj_model.joint(name).qposadr[0] for name in JOINT_NAMES], dtype=int)


def joint_dof_adr(mj_model: mujoco.MjModel) -> np.ndarray:
    """qvel / qfrc addresses of JOINT_NAMES, in that order, looked up by name. Shape (6,)."""
    return np.array([mj_model.joint(name).dofadr[0] for name in JOINT_NAMES], dtype=int)


def actuator_ids(mj_model: mujoco.MjModel) -> np.ndarray:
    """Indices into ``data.ctrl`` of the motors for JOINT_NAMES, in that order. Shape (6,)."""
    return np.array([mj_model.actuator(name).id for name in JOINT_NAMES], dtype=int)


def keyframe_qpos(mj_model: mujoco.MjModel, name: str) -> np.ndarray:
    """A copy of keyframe ``name``'s MuJoCo qpos, shape (nq,) = (13,).

    Layout: base position (m, world), base quaternion (w, x, y, z), joint angles (rad) in
    JOINT_NAMES order.

    Raises:
        ModelError: no keyframe of that name.
    """
    import mujoco

    key_id = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_KEY, name)
    if key_id < 0:
        raise ModelError(f"robot model has no keyframe {name!r}")
    return np.array(mj_model.key_qpos[key_id], dtype=float)


def _as_vector(x, size: int, what: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.shape != (size,):
        raise ValueError(f"{what} must have shape ({size},), got {arr.shape}")
    return arr


def mj_qpos_to_pin_q(qpos: np.ndarray) -> np.ndarray:
    """MuJoCo qpos (13,) -> pinocchio q (13,): quaternion (w, x, y, z) -> (x, y, z, w)."""
    qpos = _as_vector(qpos, NQ_FREE + len(JOINT_NAMES), "qpos")
    q = qpos.copy()
    q[3:6] = qpos[4:7]
    q[6] = qpos[3]
    return q


def pin_q_to_mj_qpos(q: np.ndarray) -> np.ndarray:
    """pinocchio q (13,) -> MuJoCo qpos (13,): quaternion (x, y, z, w) -> (w, x, y, z)."""
    q = _as_vector(q, NQ_FREE + len(JOINT_NAMES), "q")
    qpos = q.copy()
    qpos[3] = q[6]
    qpos[4:7] = q[3:6]
    return qpos


def mj_qvel_to_pin_v(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """MuJoCo qvel (12,) -> pinocchio v (12,).

    The base linear velocity is rotated from the world frame into the base frame,
    ``v[0:3] = R_WB^T qvel[0:3]`` (R_WB from ``qpos[3:7]``); the base angular velocity (base
    frame in both) and the joint rates (rad/s) are copied.
    """
    qpos = _as_vector(qpos, NQ_FREE + len(JOINT_NAMES), "qpos")
    qvel = _as_vector(qvel, NV_FREE + len(JOINT_NAMES), "qvel")
    v = qvel.copy()
    v[0:3] = quat_wxyz_to_matrix(qpos[3:7]).T @ qvel[0:3]
    return v


def pin_v_to_mj_qvel(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """pinocchio v (12,) -> MuJoCo qvel (12,): ``qvel[0:3] = R_WB v[0:3]`` (R_WB from ``q[3:7]``,
    x, y, z, w); angular velocity and joint rates copied."""
    q = _as_vector(q, NQ_FREE + len(JOINT_NAMES), "q")
    v = _as_vector(v, NV_FREE + len(JOINT_NAMES), "v")
    qvel = v.copy()
    qvel[0:3] = quat_wxyz_to_matrix(np.roll(q[3:7], 1)) @ v[0:3]
    return qvel
