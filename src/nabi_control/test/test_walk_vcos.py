"""VCOS walking (gait "walk", dissertation 5.3.2) on the simulation core, no ROS, measured from
the simulator's ground truth. Seeds and lengths here are the CI subset; benchmarks/bench_walk.py
runs 5 seeds each way."""
import math

import numpy as np
import pytest

from closed_loop import ClosedLoop
from walking_runs import walk_run

from nabi_control.core.walking import TWO_PI, cycloid


def test_cycloid_lifts_and_sets_down_over_one_period():
    sx0, _, _, sz0, _, _ = cycloid(0.0)
    sx1, dsx1, _, sz1, dsz1, _ = cycloid(TWO_PI)
    assert (sx0, sz0) == (0.0, 0.0)
    assert sx1 == pytest.approx(1.0) and sz1 == pytest.approx(0.0, abs=1e-12)
    assert dsx1 == pytest.approx(0.0, abs=1e-12) and dsz1 == pytest.approx(0.0, abs=1e-12)
    assert cycloid(math.pi)[3] == pytest.approx(1.0)  # top of the lift half way
    for tau in np.linspace(0.1, TWO_PI - 0.1, 9):  # derivatives by central differences
        h = 1e-6
        lo, hi, mid = cycloid(tau - h), cycloid(tau + h), cycloid(tau)
        for k in (0, 1, 3, 4):
            assert mid[k + 1] == pytest.approx((hi[k] - lo[k]) / (2 * h), abs=1e-6)


@pytest.mark.parametrize("speed_m_s", [0.25, -0.25], ids=["forward", "backward"])
def test_walks_20_steps_at_least_0_1_m_s_then_stands_on_zero(speed_m_s):
    r = walk_run(seed=3, speed_m_s=speed_m_s, steps=22)
    assert not r["fell"], r["fault"]
    assert r["steps"] == 22
    assert math.copysign(1.0, r["mean_speed_m_s"]) == math.copysign(1.0, speed_m_s)
    assert abs(r["mean_speed_m_s"]) >= 0.1, r
    assert r["max_abs_pitch_rad"] < 0.1
    assert r["stood"], r["fault"]
    # every step ended by an event of eqs 5.50-5.51 and began with a liftoff (eq 5.12)
    assert r["events"].get("liftoff", 0) >= 22


def test_touchdown_by_trajectory_deviation_on_a_slope():
    """Eq 5.50: on ground pitched 0.05 rad the swing foot meets the ground before its
    cycloid ends and the deviation ends the step, not the timeout (eq 5.51)."""
    r = walk_run(seed=1, speed_m_s=0.25, steps=12, ground_pitch_rad=0.05)
    assert not r["fell"], r["fault"]
    assert r["events"].get("touchdown", 0) >= 4, r["events"]


def test_zero_command_stands_in_the_walk_and_a_stand_request_ends_it():
    cl = ClosedLoop("stand", seed=2)
    cl.stand_up()
    ok, msg = cl.ctrl.request_gait("walk")
    assert ok, msg
    cl.cmd_vel = None  # stale / no command: zero
    cl.run(1.0)
    st = cl.ctrl.state()
    assert (st.gait, st.phase, st.fault) == ("walk", "standing", False), st
    assert abs(cl.trace.x[-1] - cl.trace.x[0]) < 0.05  # no step without a command
    cl.cmd_vel = (0.25, 0.0)
    n0 = len(cl.trace.t)
    cl.run(3.0)
    assert cl.ctrl.gait == "walk" and "single_support" in cl.trace.phase[n0:]
    ok, msg = cl.ctrl.request_gait("stand")
    assert ok, msg
    cl.run(8.0, until=lambda c: c.ctrl.state().phase == "balance")
    st = cl.ctrl.state()
    assert (st.gait, st.phase, st.fault) == ("stand", "balance", False), st
