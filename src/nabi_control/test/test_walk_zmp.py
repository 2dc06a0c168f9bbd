"""ZMP preview walking played back in position mode (chapter 2, eqs 2.1-2.16, on NABi-2): the
pieces, cross-checked against the planner module and the model's kinematics, and a short closed
loop on the simulation core (no ROS).

The gait is experimental; what it does in closed loop is asserted as it is (a few seconds of
steps on the point feet, then the open-loop playback loses the balance sooner or later, see
benchmarks/bench_walk_experimental.py).
"""
import math

import numpy as np
import pytest

from nabi_model.errors import ConfigError
from nabi_model.kinematics import LegKinematics
from nabi_model.model import load_pinocchio
from nabi_model.names import LEG_NAMES

from nabi_control.core.walk_config import WalkZmpConfig
from nabi_control.core.zmp_preview import (ZmpPreviewConfig, ZmpPreviewController,
                                           plan_com_trajectory)
from nabi_control.core.zmp_walk import (FootstepSchedule, cycloid, footstep_length, leg_fk_B,
                                        leg_ik_B)

from walking_runs import gait_run

GAIT = "walk_zmp"


def test_cycloid_starts_and_ends_at_rest_with_its_apex_in_the_middle():
    x, z, dx, dz = cycloid(0.0, 0.1, 0.3, 0.05)
    assert (x, z, dx, dz) == pytest.approx((0.1, 0.0, 0.0, 0.0))
    x, z, dx, dz = cycloid(1.0, 0.1, 0.3, 0.05)
    assert (x, z) == pytest.approx((0.3, 0.0)) and abs(dx) < 1e-12 and abs(dz) < 1e-12
    assert cycloid(0.5, 0.1, 0.3, 0.05)[:2] == pytest.approx((0.2, 0.05))
    s = np.linspace(0.0, 1.0, 201)
    xs = np.array([cycloid(v, 0.1, 0.3, 0.05)[0] for v in s])
    assert np.all(np.diff(xs) >= 0.0)
    # the derivatives are those of the path (central differences)
    h = 1e-6
    for v in (0.2, 0.45, 0.8):
        _, _, dx, dz = cycloid(v, 0.1, 0.3, 0.05)
        num = [(a - b) / (2 * h) for a, b in zip(cycloid(v + h, 0.1, 0.3, 0.05)[:2],
                                                  cycloid(v - h, 0.1, 0.3, 0.05)[:2])]
        assert (dx, dz) == pytest.approx(num, rel=1e-6)


@pytest.fixture(scope="module")
def kinematics():
    return LegKinematics(load_pinocchio())


def test_analytic_ik_round_trip_against_the_model(kinematics):
    """leg_ik_B is the hot path; the model's pinocchio kinematics is the reference."""
    rng = np.random.default_rng(1)
    for leg in LEG_NAMES:
        hip = kinematics.p_hip_B(leg)
        femur, tibia = kinematics.link_lengths_m(leg)
        sign = 1.0 if hip[0] > 0.0 else -1.0   # the knee bends outward
        sl = kinematics.leg_slice(leg)
        for _ in range(40):
            target = np.array([hip[0] + rng.uniform(-0.3, 0.3), 0.0,
                               hip[2] - rng.uniform(0.45, 0.66)])
            q_hip, q_knee = leg_ik_B(target[0], target[2], hip[0], hip[2], femur, tibia, sign)
            assert sign * q_knee > 0.0
            q = np.zeros(6)
            q[sl] = (0.0, q_hip, q_knee)
            np.testing.assert_allclose(kinematics.p_foot_B(q, leg), target, atol=1e-9)
            assert leg_fk_B(q_hip, q_knee, hip[0], hip[2], femur, tibia) == \
                pytest.approx((target[0], target[2]), abs=1e-12)
        # the standing keyframe's angles come back from its foot position
        q_stand = np.asarray(load_pinocchio().referenceConfigurations["stand"])[7:]
        p = kinematics.p_foot_B(q_stand, leg)
        assert leg_ik_B(p[0], p[2], hip[0], hip[2], femur, tibia, sign) == \
            pytest.approx(tuple(q_stand[sl][1:]), abs=1e-9)
        # out of reach: pulled in along the hip-foot line, never NaN
        q_hip, q_knee = leg_ik_B(hip[0], hip[2] - 0.9, hip[0], hip[2], femur, tibia, sign)
        assert math.isfinite(q_hip) and abs(q_knee) > 0.0


def test_footstep_length_from_cmd_vel():
    assert footstep_length(0.05, 0.25, 0.5, 0.1, 0.02) == pytest.approx(0.075)
    assert footstep_length(0.5, 0.25, 0.5, 0.1, 0.02) == pytest.approx(0.1)
    assert footstep_length(-0.5, 0.25, 0.5, 0.1, 0.02) == pytest.approx(-0.1)
    assert footstep_length(0.01, 0.25, 0.5, 0.1, 0.02) == 0.0


def test_footstep_plan_narrows_alternates_and_widens_back():
    sch = FootstepSchedule((0.24, -0.24), 0.0, 0.25, 0.5, 0.3, zmp_inset_m=0.05)
    first = sch.append_step(0.1, swing=1, width_m=0.26)      # the back foot steps in
    assert first.x_to_m == pytest.approx(-0.02) and first.support_x_m == pytest.approx(0.24)
    a, b = sch.append_step(0.1), sch.append_step(0.1)
    assert (a.swing, b.swing) == (0, 1)                      # legs alternate
    assert a.x_to_m == pytest.approx(0.34) and b.x_to_m == pytest.approx(0.08)
    assert sch.feet_x[0] - sch.feet_x[1] == pytest.approx(0.26)
    # the single-support ZMP: inset from the support foot toward the swing foot's side
    t_mid = 0.5 * (a.t_ss0_s + a.t_ss1_s)
    assert sch.zmp_ref(np.array([t_mid]))[0] == pytest.approx(-0.02 + 0.05)
    assert sch.step_at(t_mid) is a and sch.step_at(0.0) is None
    # dropping the steps not begun, then stopping: a widening step, the ZMP to the middle
    sch.truncate_after(a.t_ds0_s + 0.1)
    assert sch.steps == [first, a] and sch.feet_x == pytest.approx([0.34, -0.02])
    sch.append_stop(0.3, width_m=0.48)
    last = sch.steps[-1]
    assert last.swing == 1 and last.x_to_m == pytest.approx(0.34 - 0.48)
    assert sch.stopped and sch.knot_x[-1] == pytest.approx(0.5 * (0.34 - 0.14))
    assert sch.zmp_ref(np.array([sch.end_s + 5.0]))[0] == pytest.approx(0.1)


def test_finished_steps_are_forgotten_without_moving_the_feet_or_the_reference():
    sch = FootstepSchedule((0.24, -0.24), 0.0, 0.25, 0.5, 0.3)
    steps = [sch.append_step(0.1, swing=1, width_m=0.26)] + [sch.append_step(0.1)
                                                            for _ in range(3)]
    t = steps[2].t_ss1_s + 0.01
    ts = np.linspace(0.0, sch.end_s, 50)
    before = sch.zmp_ref(ts)
    sch.forget_done(t)
    assert sch.steps == steps[3:] and sch.feet_x0 == pytest.approx([0.34, 0.08])
    np.testing.assert_array_equal(sch.zmp_ref(ts), before)
    sch.truncate_after(t)      # the step in progress stays
    assert sch.steps == steps[3:] and sch.feet_x == pytest.approx([0.44, 0.08])


def test_online_preview_matches_the_planner_module():
    """Stepping the preview controller online over the schedule's knots gives the CoM that
    zmp_preview.plan_com_trajectory plans for the same footsteps (section 2.3.2)."""
    ss, ds, hold, dt = 0.3, 0.4, 0.5, 0.005
    sch = FootstepSchedule((0.24, -0.24), 0.0, ss, ds, hold)
    sch.append_step(0.1, swing=1, width_m=0.26)
    for _ in range(4):
        sch.append_step(0.1)
    sch.append_stop(hold)
    cfg = ZmpPreviewConfig(dt_s=dt, com_height_m=0.65)
    ctrl = ZmpPreviewController(cfg)
    n = ctrl.preview_steps
    k_total = int(round(sch.end_s / dt))
    ctrl.reset(np.zeros(3))
    com = [0.0]
    for k in range(k_total - 1):
        x, _ = ctrl.step(sch.zmp_ref((k + np.arange(n + 1)) * dt))
        com.append(x[0])
    supports = np.array([[s.support_x_m, 0.0] for s in sch.steps])
    plan = plan_com_trajectory(cfg, supports, ss, ds, hold, zmp_start_m=np.zeros(2),
                               zmp_end_m=np.array([sch.knot_x[-1], 0.0]))
    m = min(len(com), plan.com_m.shape[0])
    np.testing.assert_allclose(np.asarray(com[:m]), plan.com_m[:m, 0], atol=5e-3)
    # the plan ends at rest over the middle of the final stance
    assert com[-1] == pytest.approx(sch.knot_x[-1], abs=0.01)


def test_config_is_validated():
    WalkZmpConfig()
    with pytest.raises(ConfigError, match="walk_zmp.stance_z_m"):
        WalkZmpConfig(stance_z_m=-0.9)
    with pytest.raises(ConfigError, match="kp_joint_nm_per_rad"):
        WalkZmpConfig(kp_joint_nm_per_rad=600.0)    # above the safety layer's 500


def walking(seed, duration_s, vx=0.2):
    cl, n0, events = gait_run(GAIT, seed, duration_s, vx)
    return cl, n0, [name for name, _, _ in events]


@pytest.fixture(scope="module")
def walk_run():
    return walking(seed=1, duration_s=5.0)


def test_it_lowers_then_steps_forward(walk_run):
    cl, n0, events = walk_run
    assert cl.ctrl.gait == GAIT, cl.ctrl.state().fault_reason
    phases = cl.trace.phase[n0:]
    assert phases[0] == "lower" and {"double_support", "single_support"} <= set(phases)
    assert events.count("liftoff") >= 3 and events.count("touchdown") >= 3
    assert cl.trace.x[-1] - cl.trace.x[n0] > 0.2            # forward, measured from the truth
    assert np.max(np.abs(cl.trace.pitch[n0:])) < 0.3


def test_a_stand_request_finishes_the_step_and_hands_over_to_balance(walk_run):
    cl, _, _ = walk_run
    ok, msg = cl.ctrl.request_gait("stand")
    assert ok, msg
    cl.run(4.0, until=lambda c: c.ctrl.gait != GAIT)
    st = cl.ctrl.state()
    assert st.gait == "stand" and st.phase in ("balance", "raising", "lowering"), st
    cl.run(1.0)
    st = cl.ctrl.state()
    assert st.gait == "stand" and st.phase == "balance", st
    assert abs(cl.trace.pitch[-1]) < 0.05
