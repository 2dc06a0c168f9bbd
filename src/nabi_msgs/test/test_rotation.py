"""nabi_model.rotation: each function to the bit against the formula it replaced (copied below
as it stood in its old module), and against scipy's and pinocchio's conversions."""
import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from nabi_model import rotation as rot

N = 300


def random_quats_xyzw(seed: int = 7, n: int = N) -> np.ndarray:
    """Seeded unit quaternions (x, y, z, w), a few scaled off unit, both signs of w."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[::7] *= 1.0 + 1e-3 * rng.normal(size=(len(q[::7]), 1))
    return q


# --- the formulas as they stood before the move ----------------------------------------------

def old_so3_quat_xyzw_to_matrix(q):  # nabi_estimation/core/so3.py
    q = np.asarray(q, dtype=float)
    x, y, z, w = q.tolist()
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def old_node_rotation(orientation_xyzw):  # gait_controller_node._estimate, inline
    x, y, z, qw = orientation_xyzw
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - qw * z), 2 * (x * z + qw * y)],
                     [2 * (x * y + qw * z), 1 - 2 * (x * x + z * z), 2 * (y * z - qw * x)],
                     [2 * (x * z - qw * y), 2 * (y * z + qw * x), 1 - 2 * (x * x + y * y)]])


def old_model_rotation_wb(quat_wxyz):  # nabi_model/model.py _rotation_wb
    w, x, y, z = quat_wxyz / np.linalg.norm(quat_wxyz)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def old_metrics_rotation_matrices(q_xyzw):  # nabi_bringup/analysis/metrics.py rotation_matrices:
    """its normalisation, then per row the elementwise formula of old_node_rotation."""
    q = np.asarray(q_xyzw, dtype=float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    return np.array([old_node_rotation(row) for row in q])


def old_virtual_robot_rpy(q):  # nabi_control/core/virtual_robot.py roll_pitch_yaw_from_xyzw
    x, y, z, w = (float(c) for c in q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sinp = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    pitch = math.asin(sinp)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def old_urdf_rpy(quat_wxyz):  # nabi_model/urdf.py quat_wxyz_to_rpy
    w, x, y, z = np.asarray(quat_wxyz, dtype=float) / np.linalg.norm(quat_wxyz)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def wxyz(q_xyzw: np.ndarray) -> np.ndarray:
    return np.roll(q_xyzw, 1)


# --- bit for bit -------------------------------------------------------------------------------

def test_matrices_are_the_old_formulas_to_the_bit():
    qs = random_quats_xyzw()
    for q in qs:
        assert np.array_equal(rot.quat_xyzw_to_matrix(q), old_so3_quat_xyzw_to_matrix(q))
        t = tuple(q.tolist())
        assert np.array_equal(rot.unit_quat_xyzw_to_matrix(t), old_node_rotation(t))
        assert np.array_equal(rot.quat_wxyz_to_matrix(wxyz(q)), old_model_rotation_wb(wxyz(q)))
    assert np.array_equal(rot.quats_xyzw_to_matrices(qs), old_metrics_rotation_matrices(qs))


def test_roll_pitch_yaw_are_the_old_formulas_to_the_bit():
    for q in random_quats_xyzw(seed=8):
        assert rot.quat_xyzw_to_roll_pitch_yaw(q) == old_virtual_robot_rpy(q)
        assert np.array_equal(rot.quat_wxyz_to_rpy(wxyz(q)), old_urdf_rpy(wxyz(q)))


# --- against scipy and pinocchio ---------------------------------------------------------------

def test_matrices_agree_with_scipy_and_pinocchio():
    qs = random_quats_xyzw(seed=9)
    expected = Rotation.from_quat(qs).as_matrix()  # scipy: scalar last, normalised
    np.testing.assert_allclose(rot.quats_xyzw_to_matrices(qs), expected, atol=1e-14)
    for q, R in zip(qs, expected):
        np.testing.assert_allclose(rot.quat_xyzw_to_matrix(q), R, atol=1e-14)
        np.testing.assert_allclose(rot.quat_wxyz_to_matrix(wxyz(q)), R, atol=1e-14)
        unit = q / np.linalg.norm(q)
        np.testing.assert_allclose(rot.unit_quat_xyzw_to_matrix(unit), R, atol=1e-14)
        x, y, z, w = unit
        np.testing.assert_allclose(pin.Quaternion(w, x, y, z).toRotationMatrix(), R, atol=1e-14)


def test_matrix_to_quat_round_trip_and_scipy():
    for q in random_quats_xyzw(seed=10):
        unit = q / np.linalg.norm(q)
        unit = -unit if unit[3] < 0 else unit
        R = Rotation.from_quat(unit).as_matrix()
        np.testing.assert_allclose(rot.matrix_to_quat_xyzw(R), unit, atol=1e-12)


def test_roll_pitch_yaw_agree_with_scipy():
    qs = random_quats_xyzw(seed=11)
    expected = Rotation.from_quat(qs).as_euler("ZYX")[:, ::-1]  # intrinsic ZYX = extrinsic xyz
    np.testing.assert_allclose(rot.quats_xyzw_to_roll_pitch_yaw(qs), expected, atol=1e-9)
    for q, rpy in zip(qs, expected):
        np.testing.assert_allclose(rot.quat_xyzw_to_roll_pitch_yaw(q), rpy, atol=1e-9)
        np.testing.assert_allclose(rot.quat_wxyz_to_rpy(wxyz(q)), rpy, atol=1e-9)


def test_product_rotvec_roll_pitch_and_rotate_agree_with_scipy():
    rng = np.random.default_rng(12)
    for _ in range(100):
        a, b = Rotation.random(2, random_state=rng)
        got = rot.quat_mul_xyzw(a.as_quat(), b.as_quat())
        expected = (a * b).as_quat()
        assert np.allclose(got, expected, atol=1e-14) or np.allclose(got, -expected, atol=1e-14)
        phi = rng.normal(size=3)
        np.testing.assert_allclose(rot.quat_xyzw_from_rotvec(phi),
                                   Rotation.from_rotvec(phi).as_quat(canonical=False), atol=1e-14)
        roll, pitch = rng.uniform(-0.5, 0.5, 2)
        q = rot.quat_wxyz_from_roll_pitch(roll, pitch)
        R = Rotation.from_euler("YX", [pitch, roll]).as_matrix()  # intrinsic: Ry(pitch) Rx(roll)
        np.testing.assert_allclose(rot.quat_wxyz_to_matrix(q), R, atol=1e-14)
        np.testing.assert_allclose(rot.quat_wxyz_to_xyzw(q), np.roll(q, -1))
        v = rng.normal(size=3)
        np.testing.assert_allclose(rot.rotate_by_quat_wxyz(q, v), R @ v, atol=1e-14)
    assert rot.quat_xyzw_from_rotvec((0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0, 1.0)


def test_refusals():
    with pytest.raises(ValueError):
        rot.quat_xyzw_to_matrix([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        rot.quat_xyzw_to_matrix([0.0, 0.0, 1.0])
    with pytest.raises(ValueError):
        rot.quat_xyzw_to_matrix([math.nan, 0.0, 0.0, 1.0])
    with pytest.raises(ValueError):
        rot.quat_xyzw_to_roll_pitch_yaw([0.0, 0.0, 0.0, 0.0])
