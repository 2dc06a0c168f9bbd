"""Closed loop on the simulation core (no ROS): turning with the hip yaw joints while pronking
(issue 15; nabi_control's README, "Turning while pronking") and while walking (`vcos`,
"Turning"), measured from the ground truth.

The pronking gaits' turning is off by default (GaitControllerConfig.turning_gaits holds only the
walk; docs/BENCHMARKS.md, "Turning"). These tests hold what works: the default does not turn,
the first hops turn the commanded way, seed 0 follows 0.3 and 0.5 rad/s in place and stops on a
zero command, and directional pronking turns while it goes. The acceptance runs (5 seeds through
the graph, the circle) are benchmarks/bench_graph_gaits.py's `turn` and `circle` scenarios."""
import dataclasses
import math

import numpy as np
import pytest

from closed_loop import ClosedLoop
from walking_runs import walk_and_turn
from nabi_control.core.config import GaitControllerConfig

RATE_RAD_S = 0.5


def yaw_turned_rad(cl, n0) -> float:
    """The true yaw turned from trace index n0 to the end."""
    yaw = np.unwrap(np.asarray(cl.trace.yaw[n0:]))
    return float(yaw[-1] - yaw[0])


ALL_TURNING = ("walk", "pronk", "jump")


def pronk_then_turn(wz_rad_s: float, seconds: float, turning_gaits=ALL_TURNING,
                    vx_m_s: float | None = None):
    """stand -> pronk, 3 s in place (and with vx_m_s, 3 s more into directional pronking,
    `jump`), then cmd_vel = (vx_m_s or 0, wz_rad_s) for `seconds`."""
    config = dataclasses.replace(GaitControllerConfig(), max_yaw_rate_rad_s=0.6,
                                 turning_gaits=turning_gaits)
    cl = ClosedLoop("stand", seed=0, config=config)
    cl.stand_up()
    assert cl.ctrl.request_gait("pronk")[0]
    cl.run(3.0)
    if vx_m_s is not None:
        assert cl.ctrl.request_gait("jump")[0]
        cl.run(3.0)
    cl.cmd_vel = (vx_m_s or 0.0, wz_rad_s)
    n0 = len(cl.trace.t)
    cl.run(seconds, until=lambda c: c.ctrl.gait == "passive")
    return cl, n0


def test_turning_is_off_by_default():
    cl, n0 = pronk_then_turn(RATE_RAD_S, 3.0, GaitControllerConfig().turning_gaits)
    assert cl.ctrl.gait == "pronk", cl.ctrl.state().fault_reason
    assert cl.ctrl.state().cmd_vel == (0.0, 0.0)
    assert abs(yaw_turned_rad(cl, n0)) < 0.05
    assert np.max(np.abs(cl.trace.roll[n0:])) < 0.1


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_switched_on_the_first_hops_turn_the_commanded_way(sign):
    """Over the first 1.5 s (about three hops) the body turns by at least 0.2 rad the way it
    was told, and gait/state says the command in use and the hops' yaw rate."""
    cl, n0 = pronk_then_turn(sign * RATE_RAD_S, 1.5)
    assert cl.ctrl.gait == "pronk", cl.ctrl.state().fault_reason
    assert sign * yaw_turned_rad(cl, n0) >= 0.2, yaw_turned_rad(cl, n0)
    st = cl.ctrl.state()
    assert st.cmd_vel == (0.0, sign * RATE_RAD_S)
    assert sign * st.hop_yaw_rate_rad_s > 0.0, st.hop_yaw_rate_rad_s
    assert math.isfinite(st.yaw_rate_rad_s)


def mean_yaw_rate_rad_s(cl, n0, n1, last_s) -> float:
    """The true mean yaw rate over the last last_s of trace rows n0..n1."""
    t = np.asarray(cl.trace.t[n0:n1])
    yaw = np.unwrap(np.asarray(cl.trace.yaw[n0:n1]))
    k = int(np.searchsorted(t, t[-1] - last_s))
    return float((yaw[-1] - yaw[k]) / (t[-1] - t[k]))


def test_switched_on_it_follows_a_steady_yaw_rate_and_stops_on_zero():
    """Seed 0: 8 s at 0.3 rad/s (the mean over the last 5 s within 0.05 rad/s), the roll held,
    then 4 s of a zero command: back to no rotation."""
    cl, n0 = pronk_then_turn(0.3, 8.0)
    assert cl.ctrl.gait == "pronk", cl.ctrl.state().fault_reason
    n1 = len(cl.trace.t)
    assert abs(mean_yaw_rate_rad_s(cl, n0, n1, 5.0) - 0.3) <= 0.05
    assert np.max(np.abs(cl.trace.roll[n0:])) < 0.1
    cl.cmd_vel = (0.0, 0.0)
    cl.run(4.0, until=lambda c: c.ctrl.gait == "passive")
    assert cl.ctrl.gait == "pronk", cl.ctrl.state().fault_reason
    assert abs(mean_yaw_rate_rad_s(cl, n1, len(cl.trace.t), 2.0)) <= 0.05


def test_switched_on_it_follows_half_a_radian_per_second_in_place():
    """Seed 0, 10 s at 0.5 rad/s (the issue's rate): the mean over the last 5 s within 0.1
    rad/s, the roll within 0.1 rad (before the yaw rate was carried through the flight, the
    turning saturated at ~0.34 rad/s)."""
    cl, n0 = pronk_then_turn(RATE_RAD_S, 10.0)
    assert cl.ctrl.gait == "pronk", cl.ctrl.state().fault_reason
    assert abs(mean_yaw_rate_rad_s(cl, n0, len(cl.trace.t), 5.0) - RATE_RAD_S) <= 0.1
    assert np.max(np.abs(cl.trace.roll[n0:])) < 0.1


def test_directional_pronking_turns_while_it_goes():
    """Seed 0: directional pronking at 0.3 m/s with 0.5 rad/s for 10 s drives an arc: the mean
    yaw rate over the last 5 s within 0.1 rad/s, no fall, and the body moved on (the path's
    length over those 5 s at least 1 m: 0.3 m/s for 5 s is 1.5 m)."""
    cl, n0 = pronk_then_turn(RATE_RAD_S, 10.0, vx_m_s=0.3)
    assert cl.ctrl.gait == "jump", cl.ctrl.state().fault_reason
    n1 = len(cl.trace.t)
    assert abs(mean_yaw_rate_rad_s(cl, n0, n1, 5.0) - RATE_RAD_S) <= 0.1
    t = np.asarray(cl.trace.t[n0:n1])
    k = n0 + int(np.searchsorted(t, t[-1] - 5.0))
    xy = np.column_stack((cl.trace.x[k:n1], cl.trace.y[k:n1]))[::100]
    assert float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1))) >= 1.0


def test_a_gait_that_does_not_turn_reports_no_yaw_rate_in_use():
    config = dataclasses.replace(GaitControllerConfig(), max_yaw_rate_rad_s=0.6,
                                 turning_gaits=ALL_TURNING)
    cl = ClosedLoop("stand", seed=0, config=config)
    cl.stand_up()
    cl.cmd_vel = (0.0, RATE_RAD_S)
    n0 = len(cl.trace.t)
    cl.run(0.5)
    st = cl.ctrl.state()
    assert st.gait == "stand" and st.cmd_vel == (0.0, 0.0)
    assert math.isnan(st.hop_yaw_rate_rad_s)
    assert abs(yaw_turned_rad(cl, n0)) < 0.01


WALK_TURN_RATE_RAD_S = 0.1


def walk_then_turn(vx_m_s: float, wz_rad_s: float, seconds: float, turning_gaits=("walk",),
                   seed: int = 0):
    """walking_runs.walk_and_turn with the walk's turning as given (on, by default)."""
    config = dataclasses.replace(GaitControllerConfig(), turning_gaits=turning_gaits)
    return walk_and_turn(vx_m_s, wz_rad_s, seconds, config=config, seed=seed)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_walking_turns_90_degrees_in_place_on_command(sign):
    """0.1 rad/s for the time of a quarter turn, then zero: the steps turn the body a quarter
    turn (within 5 deg; the issue asks 10) on the spot and stand, the hip yaws square."""
    cl, n0, steps = walk_then_turn(0.0, sign * WALK_TURN_RATE_RAD_S,
                                   0.5 * math.pi / WALK_TURN_RATE_RAD_S)
    st = cl.ctrl.state()
    assert (st.gait, st.phase) == ("walk", "standing"), st.fault_reason
    assert steps >= 10
    assert abs(math.degrees(sign * yaw_turned_rad(cl, n0)) - 90.0) <= 5.0, yaw_turned_rad(cl, n0)
    assert np.max(np.abs(cl.trace.roll[n0:])) < 0.05
    drift_m = math.hypot(cl.trace.x[-1] - cl.trace.x[n0], cl.trace.y[-1] - cl.trace.y[n0])
    assert drift_m < 0.25, drift_m
    q = cl.sim.joint_measurements().position_rad
    assert abs(q[0]) < 0.03 and abs(q[3]) < 0.03, q


def test_walking_follows_an_arc():
    """0.1 m/s and 0.1 rad/s for 12 s: at least 10 steps, the heading turns the commanded way
    by about what was asked (within 0.2 rad of 1.2 rad), the path bends left."""
    cl, n0, steps = walk_then_turn(0.1, WALK_TURN_RATE_RAD_S, 12.0)
    st = cl.ctrl.state()
    assert (st.gait, st.phase) == ("walk", "standing"), st.fault_reason
    assert steps >= 10
    turned = yaw_turned_rad(cl, n0)
    assert abs(turned - 1.2) <= 0.2, turned
    assert cl.trace.y[-1] - cl.trace.y[n0] > 0.3
    assert np.max(np.abs(cl.trace.roll[n0:])) < 0.05


def test_walking_turns_by_default_and_not_with_the_turning_off():
    assert GaitControllerConfig().turns("walk")
    assert not GaitControllerConfig().turns("pronk") and not GaitControllerConfig().turns("jump")
    cl, n0, steps = walk_then_turn(0.1, WALK_TURN_RATE_RAD_S, 6.0, turning_gaits=())
    assert cl.ctrl.gait == "walk", cl.ctrl.state().fault_reason
    assert steps >= 4
    assert abs(yaw_turned_rad(cl, n0)) < 0.05


def test_the_walk_reports_the_yaw_rate_it_follows():
    """A command beyond what the steps turn is followed at walk.max_yaw_rate_rad_s, and
    gait/state's cmd_vel in use says so."""
    config = GaitControllerConfig()
    cl = ClosedLoop("stand", seed=0, config=config)
    cl.stand_up()
    assert cl.ctrl.request_gait("walk")[0]
    cl.cmd_vel = (0.0, 0.4)
    cl.run(1.0)
    assert cl.ctrl.state().cmd_vel == (0.0, config.walk.max_yaw_rate_rad_s)
