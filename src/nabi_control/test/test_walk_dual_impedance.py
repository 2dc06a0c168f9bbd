"""Dual-impedance walking (section 5.3.1, eqs 5.1-5.5, Fig 5.2): the pieces, and a short closed
loop on the simulation core (no ROS).

The gait is experimental: the dissertation reports that it never walked on NABi-2 (the swing
foot dragged, the stance knee saturated). The closed-loop tests assert what it does here: it
takes steps (liftoff and touchdown events detected from the joints), and the fall detection
takes it to passive damping when it tips over; a request for stand ends the step and hands
over to balance. benchmarks/bench_walk_experimental.py measures it.
"""
import math

import numpy as np
import pytest

from nabi_model.errors import ConfigError

from nabi_control.core.dual_impedance import (leg_polar, leg_vector, spring_force_B,
                                              touchdown_angle)
from nabi_control.core.walk_config import DualImpedanceConfig

from walking_runs import gait_run

GAIT = "walk_dual_impedance"


def test_leg_vector_and_polar_are_inverse():
    rng = np.random.default_rng(0)
    for _ in range(50):
        length, gamma = rng.uniform(0.3, 0.7), rng.uniform(-1.2, 1.2)
        x, z = leg_vector(length, gamma)
        assert z < 0.0  # the foot below the hip
        back = leg_polar(x, z)
        assert back == pytest.approx((length, gamma), abs=1e-12)
    # gamma from -z toward +x: a foot ahead of the hip has a positive angle
    assert leg_polar(0.1, -0.6)[1] > 0.0 and leg_polar(-0.1, -0.6)[1] < 0.0


def test_spring_law_eq_5_1():
    kp, kd = (2000.0, 3000.0, 4000.0), (50.0, 60.0, 100.0)
    lx, lz = leg_vector(0.66, 0.0)
    l0 = (lx, 0.0, lz)
    # compressed by 2 cm: the foot is pushed away from the hip (down, into the ground)
    f = spring_force_B((0.0, 0.0, -0.64), (0.0, 0.0, 0.0), l0, kp, kd)
    assert f == pytest.approx((0.0, 0.0, -4000.0 * 0.02))
    # stretched: pulled back up; a foot off the leg plane is pulled back into it
    f = spring_force_B((0.0, 0.01, -0.68), (0.0, 0.0, 0.0), l0, kp, kd)
    assert f[2] == pytest.approx(4000.0 * 0.02) and f[1] == pytest.approx(-30.0)
    # the damper opposes the foot's motion relative to the hip
    f = spring_force_B((0.0, 0.0, -0.66), (0.2, 0.0, -0.5), l0, kp, kd)
    assert f == pytest.approx((-10.0, 0.0, 50.0))


def test_touchdown_angle_eq_5_4():
    l0, t_st = 0.66, 0.4
    # at rest on command: the standing angle
    assert touchdown_angle(0.0, 0.0, 0.137, l0, t_st, 0.2, 0.3) == pytest.approx(0.137)
    # the neutral point: the foot v T_st / 2 ahead of where it stands
    g = touchdown_angle(0.3, 0.3, 0.0, l0, t_st, 0.2, 0.5)
    assert l0 * math.sin(g) == pytest.approx(0.3 * t_st / 2.0)
    # faster than commanded: farther ahead (brakes); slower: closer (accelerates)
    assert touchdown_angle(0.4, 0.3, 0.0, l0, t_st, 0.2, 0.5) > g
    assert touchdown_angle(0.2, 0.3, 0.0, l0, t_st, 0.2, 0.5) < g
    # mirrored legs get the same offset; the offset is clamped
    front = touchdown_angle(0.2, 0.0, 0.137, l0, t_st, 0.2, 0.5)
    back = touchdown_angle(0.2, 0.0, -0.137, l0, t_st, 0.2, 0.5)
    assert front - 0.137 == pytest.approx(back + 0.137)
    assert touchdown_angle(5.0, 0.0, 0.1, l0, t_st, 1.0, 0.3) == pytest.approx(0.4)


def test_config_is_validated():
    DualImpedanceConfig()
    with pytest.raises(ConfigError, match="delta_l_m"):
        DualImpedanceConfig(l0_minus_m=0.68, delta_l_m=0.05)
    with pytest.raises(ConfigError, match="swing_timeout_s"):
        DualImpedanceConfig(swing_duration_s=0.5, swing_timeout_s=0.4)
    with pytest.raises(ConfigError, match="kp_leg_n_per_m"):
        DualImpedanceConfig(kp_leg_n_per_m=(1.0, 2.0))


def walking(seed, duration_s, vx=0.2):
    return gait_run(GAIT, seed, duration_s, vx)


@pytest.fixture(scope="module")
def walk_run():
    return walking(seed=0, duration_s=6.0)


def test_it_steps_with_the_cycle_of_fig_5_2(walk_run):
    cl, n0, events = walk_run
    phases = set(cl.trace.phase[n0:])
    assert {"settle", "extend", "swing"} <= phases
    steps = [e[0] for e in events if e[0] in ("liftoff", "touchdown", "touchdown_timeout")]
    assert steps.count("liftoff") >= 2
    # liftoff and touchdown alternate (each impulse is followed by one swing)
    for a, b in zip(steps, steps[1:]):
        assert (a == "liftoff") != (b == "liftoff"), steps


def test_touchdown_detected_from_the_joints_matches_the_true_contact(walk_run):
    """Touchdown comes from the leg's length and rate only; the simulator's contacts, which
    the controller never sees, confirm it: the swinging foot is on the floor within 30 ms."""
    cl, _, events = walk_run
    swinging = None
    checked = 0
    for name, idx, leg in events:
        if name == "liftoff":
            swinging = leg        # the extending leg is the one that swings next
        elif name == "touchdown" and swinging is not None:
            assert cl.contacts[idx:idx + 30, swinging].any(), f"touchdown at tick {idx}"
            checked += 1
    assert checked >= 2


def test_what_happens_is_a_fall_into_passive_damping(walk_run):
    """The honest outcome (as on NABi-2): the gait does not keep walking; within a few seconds
    the fall detection catches it and the controller goes to passive damping."""
    cl, n0, _ = walk_run
    st = cl.ctrl.state()
    if st.gait == GAIT:  # pragma: no cover - would be news: report it
        pytest.fail("dual-impedance walked for 6 s; update the docs and this test")
    assert st.gait == "passive" and st.fault and st.fault_reason.startswith("fall:"), st
    assert cl.trace.t[-1] - cl.trace.t[n0] > 1.0


def test_a_stand_request_ends_the_step_and_hands_over_to_balance():
    cl, _, _ = walking(seed=1, duration_s=1.0)
    assert cl.ctrl.gait == GAIT
    ok, msg = cl.ctrl.request_gait("stand")
    assert ok, msg
    cl.run(1.5, until=lambda c: c.ctrl.gait != GAIT)
    st = cl.ctrl.state()
    # handed over to balance at a touchdown: a fall caught by the fall detection is no hand-over
    assert st.gait == "stand" and not st.fault, st
    assert st.last_event in ("touchdown", "touchdown_timeout")
