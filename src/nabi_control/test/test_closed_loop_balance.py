"""Closed loop on the simulation core (no ROS): stand up, double-support balance (eqs 3.2-3.9),
ground tilt, lateral push and the roll controller, fall detection, sitting down.

Measured from the simulator's ground truth; the controller itself only sees the joint
measurements, the IMU and the StateEstimate stand-in (closed_loop.py)."""
import dataclasses

import numpy as np
import pytest

from nabi_control.core.config import GaitControllerConfig

from closed_loop import ClosedLoop

STAND_BASE_Z_M = 0.75   # "stand" keyframe


def standing(seed=0, config=None, settle_s=0.3):
    cl = ClosedLoop("stand", seed=seed, config=config)
    cl.stand_up()
    assert cl.ctrl.state().phase == "balance"
    cl.run(settle_s)
    return cl


def test_stand_up_from_rest_then_balance():
    cl = ClosedLoop("rest", seed=3)
    assert cl.trace.z == [] and cl.sim.ground_truth().position_world_m[2] < 0.12
    ok, _ = cl.ctrl.request_gait("stand")
    assert ok
    cl.run(6.0, until=lambda c: c.ctrl.state().phase == "balance")
    st = cl.ctrl.state()
    assert st.gait == "stand" and st.phase == "balance" and st.last_event == "stood_up"
    phases = set(cl.trace.phase)
    assert {"fold", "rise"} <= phases or "rise" in phases
    n0 = len(cl.trace.t)
    cl.run(1.0)
    z, pitch, roll = (np.asarray(v[n0:]) for v in (cl.trace.z, cl.trace.pitch, cl.trace.roll))
    assert abs(z.mean() - STAND_BASE_Z_M) < 0.03
    assert np.max(np.abs(pitch)) < 0.05 and np.max(np.abs(roll)) < 0.03


def test_stand_up_from_a_collapsed_pose():
    cl = ClosedLoop("stand", seed=4)
    cl.run(1.5)  # passive from the start: the robot sinks down onto its body
    assert cl.ctrl.gait == "passive" and cl.trace.z[-1] < 0.2
    ok, _ = cl.ctrl.request_gait("stand")
    assert ok
    cl.run(6.0, until=lambda c: c.ctrl.state().phase == "balance")
    assert cl.ctrl.state().phase == "balance"
    cl.run(0.5)
    assert abs(cl.trace.z[-1] - STAND_BASE_Z_M) < 0.03


@pytest.mark.parametrize("tilt_rad", [0.5, -0.5])
def test_sudden_ground_tilt_is_rejected_by_the_pitch_controller(tilt_rad):
    """Fig 3.7a: a sudden 0.5 rad change of ground angle; body pitch back within 0.05 rad in
    under 2 s, no fall (the z_avg pivot lets the legs take different lengths)."""
    cl = standing(seed=1)
    n0, t0 = len(cl.trace.t), cl.trace.t[-1]
    cl.sim.set_ground_tilt(0.0, tilt_rad)
    cl.run(3.0)
    t = np.asarray(cl.trace.t[n0:]) - t0
    pitch = np.asarray(cl.trace.pitch[n0:])
    assert cl.ctrl.gait == "stand", cl.ctrl.state().fault_reason
    outside = np.flatnonzero(np.abs(pitch) > 0.05)
    settle_s = t[outside[-1]] if len(outside) else 0.0
    assert settle_s < 2.0, f"pitch outside 0.05 rad until {settle_s:.2f} s"
    assert np.max(np.abs(cl.trace.roll[n0:])) < 0.05


def _lateral_push(force_n, roll_controller, duration_s=0.1, seed=2):
    base = GaitControllerConfig()
    cfg = dataclasses.replace(base, balance=dataclasses.replace(
        base.balance, roll_controller=roll_controller))
    cl = standing(seed=seed, config=cfg)
    cl.sim.push(np.array([0.0, force_n, 0.0]), duration_s)
    n0 = len(cl.trace.t)
    cl.run(duration_s + 3.0, until=lambda c: c.ctrl.gait == "passive")
    return cl.ctrl.gait != "passive", float(np.max(np.abs(cl.trace.roll[n0:]))), cl


def test_roll_controller_engages_past_2_degrees_and_keeps_a_small_push_standing():
    survived, max_roll, cl = _lateral_push(8.0, roll_controller=True)
    assert survived and max_roll < 0.035  # passively stable region: controller stays off
    survived, max_roll, cl = _lateral_push(13.5, roll_controller=True)
    assert survived, cl.ctrl.state().fault_reason
    assert max_roll > np.radians(2.0)  # past the threshold: the sideways push was engaged
    assert max_roll < 0.1


def test_push_that_tips_the_robot_without_roll_control_is_survived_with_it():
    """Section 3.4.1, Fig 3.7b: the roll controller "can also prevent the system from tipping
    over". 14 N x 0.1 s sideways, either way, tips the robot over without it (on the capsule
    ends the sideways push of eq 3.7 is an internal force); with it the recovery step
    (states.RollRecoveryState: feet unloaded, swung with the hip yaw to roll the body back level
    in the air) catches it and the robot ends balancing. Measured over seeds 0-5 and both
    directions: tipped 12 of 12 without, survived 11 of 12 with (seed 5, -y, tips); 16 N x 0.1 s
    tips it either way (benchmarks/bench_control.py bisects the limits)."""
    for force_n in (14.0, -14.0):
        without, _, _ = _lateral_push(force_n, roll_controller=False)
        with_, _, cl = _lateral_push(force_n, roll_controller=True)
        assert not without and with_, (force_n, cl.ctrl.state().fault_reason)
        st = cl.ctrl.state()
        assert st.gait == "stand" and st.phase == "balance", st
        assert "roll_recovery" in cl.trace.phase


@pytest.mark.xfail(strict=True, reason=(
    "not met in this simulator for a sustained push: the recovery step levels the body in the "
    "air with the reaction of a hip-yaw swing of at most ~4 cm (+/-0.5 rad), which is spent by "
    "the first step, while the push keeps tipping it; 3.9 N for 1 s is survived and 4 N for "
    "1 s tips it over with and without the roll controller (the 0.06 m contact line under the "
    "0.68 m high centre of mass)"))
def test_sustained_push_that_tips_the_robot_without_roll_control_is_survived_with_it():
    without, _, _ = _lateral_push(4.0, roll_controller=False, duration_s=1.0)
    with_, _, _ = _lateral_push(4.0, roll_controller=True, duration_s=1.0)
    assert not without and with_


def test_fall_is_detected_and_ends_in_damping():
    survived, _, cl = _lateral_push(60.0, roll_controller=True, duration_s=0.2)
    st = cl.ctrl.state()
    assert not survived and st.gait == "passive" and st.fault
    assert st.fault_reason.startswith("fall:")
    ok, msg = cl.ctrl.request_gait("pronk")
    assert not ok


def test_sit_down_then_stand_again():
    cl = standing(seed=5)
    ok, _ = cl.ctrl.request_gait("sit")
    assert ok
    cl.run(4.0, until=lambda c: c.ctrl.state().phase == "seated")
    st = cl.ctrl.state()
    assert st.gait == "sit" and st.phase == "seated" and not st.fault
    cl.run(0.3)
    assert cl.trace.z[-1] < 0.15
    ok, _ = cl.ctrl.request_gait("stand")
    assert ok
    cl.run(6.0, until=lambda c: c.ctrl.state().phase == "balance")
    assert cl.ctrl.state().phase == "balance"


def test_a_silent_imu_puts_the_controller_in_damping_naming_it():
    """The attitude every gait balances on is the IMU's: once its newest sample is older than
    fall.max_imu_age_s (0.1 s) against the joint states, the controller damps and says why,
    instead of balancing on an attitude of the past (the HIL fault table: an unplugged IMU
    dropped the robot 1.2 s later while the controller went on balancing)."""
    cl = standing()
    take = cl.sim.take_imu_samples
    cl.sim.take_imu_samples = lambda: (take(), [])[1]  # unplugged: the samples never arrive
    silent_from = cl.sim.ground_truth().stamp_s
    cl.run(0.3, until=lambda c: c.ctrl.state().fault)
    st = cl.ctrl.state()
    assert st.fault and st.gait == "passive" and "IMU silent" in st.fault_reason, st
    after = cl.sim.ground_truth().stamp_s - silent_from
    assert 0.1 < after < 0.11, after   # the age limit plus IMU_SILENT_TICKS ticks


def test_an_imu_gap_shorter_than_the_limit_is_ridden_through():
    cl = standing()
    take = cl.sim.take_imu_samples
    cl.sim.take_imu_samples = lambda: (take(), [])[1]
    cl.run(0.08)
    cl.sim.take_imu_samples = take
    cl.run(0.5)
    st = cl.ctrl.state()
    assert not st.fault and st.phase == "balance", st
