"""The pronking turn's offset plans (issue 15; nabi_control's README, "Turning while pronking"):
the ground phase's sweep is continuous, the hip yaw's room cuts the plan without stepping the
feet, and a stop asked for mid-turn lands square and still, or stands from where the sweep left
the feet.

The pure functions are checked on their own, the stops through the simulation core's closed loop
(no ROS), seed 0."""
import dataclasses

import numpy as np
import pytest

from closed_loop import ClosedLoop
from nabi_control.core.config import GaitControllerConfig
from nabi_control.core.states import TURN_ROOM_RATE_M_S, ground_sweep, limit_turn
from nabi_model.names import LEG_NAMES

DT_S = 0.001
RAMP_S = 0.08


def sweep(d0, r0, r1, seconds):
    return [ground_sweep(k * DT_S, d0, r0, r1, RAMP_S) for k in range(int(seconds / DT_S))]


def test_the_sweep_ramps_to_its_rate_and_is_continuous():
    path = sweep(0.01, -0.05, -0.2, 0.3)
    deltas = np.array([p[0] for p in path])
    rates = np.array([p[1] for p in path])
    assert rates[0] == pytest.approx(-0.05)
    assert rates[int(RAMP_S / DT_S) + 1] == pytest.approx(-0.2)
    # no step: each tick moves by the rate's integral, within the largest rate
    assert np.max(np.abs(np.diff(deltas))) <= 0.2 * DT_S + 1e-12
    assert deltas[-1] == pytest.approx(0.01 + 0.5 * (-0.05 - 0.2) * RAMP_S - 0.2 * (0.299 - RAMP_S))


def test_a_zero_rate_sweep_only_ramps_the_landing_rate_down():
    path = sweep(0.02, 0.1, 0.0, 0.3)
    assert path[-1][1] == 0.0
    assert path[-1][0] == pytest.approx(0.02 + 0.5 * 0.1 * RAMP_S)


def test_within_the_room_the_plan_passes_unchanged():
    assert limit_turn(0.030, 0.0302, 0.2, 0.05, DT_S) == (0.0302, 0.2, False)


def test_the_room_cuts_the_plan_and_the_feet_approach_its_edge():
    # the room shrank from 5 to 2 cm under feet at 4 cm: no step to the edge, an approach
    current, path = 0.04, []
    for _ in range(200):
        current, rate, cut = limit_turn(current, 0.04, 0.0, 0.02, DT_S)
        path.append(current)
        assert cut or current == pytest.approx(0.02)
    assert np.max(np.abs(np.diff([0.04] + path))) <= TURN_ROOM_RATE_M_S * DT_S + 1e-12
    assert path[-1] == pytest.approx(0.02)


def test_once_the_room_lets_the_plan_back_the_plan_passes_again():
    assert limit_turn(0.01, 0.05, 0.2, 0.10, DT_S) == (0.05, 0.2, False)


def pronking_turn(hop_changes: dict, seconds: float) -> ClosedLoop:
    config = GaitControllerConfig()
    config = dataclasses.replace(config, max_yaw_rate_rad_s=0.6, turning_gaits=("pronk",),
                                 pronk=dataclasses.replace(config.pronk, **hop_changes))
    cl = ClosedLoop("stand", seed=0, config=config)
    cl.stand_up()
    assert cl.ctrl.request_gait("pronk")[0]
    cl.run(2.0)
    cl.cmd_vel = (0.0, 0.5)
    cl.run(seconds, until=lambda c: c.ctrl.gait == "passive")
    return cl


def feet_offsets_m(cl) -> list[float]:
    """Each foot's sideways offset from its leg plane (the y setpoints' frame, B)."""
    robot = cl.ctrl.robot
    return [robot.p_B_list[i][1] - robot.hip_B[i][1] for i in range(len(LEG_NAMES))]


def stop_mid_turn(phase: str) -> tuple[ClosedLoop, list[float]]:
    """Turn at 0.5 rad/s, ask for stand as the next `phase` of a hop begins; run until the balance
    takes over. Returns the loop and the feet's offsets at that tick. (The feet land half the
    stroke out, not 0.15 of it, so that a stance starts with them well apart.)"""
    cl = pronking_turn({"turn_landing_share": 0.5}, 4.0)
    assert cl.ctrl.gait == "pronk", cl.ctrl.state().fault_reason
    before = {"stance": "flight", "flight": "thrust"}[phase]   # (just after it begins)
    cl.run(1.0, until=lambda c: c.ctrl._state.phase == before)
    cl.run(1.0, until=lambda c: c.ctrl._state.phase == phase)
    cl.cmd_vel = (0.0, 0.0)
    assert cl.ctrl.request_gait("stand")[0]
    cl.run(2.0, until=lambda c: c.ctrl.gait != "pronk")
    assert cl.ctrl.gait == "stand", cl.ctrl.state().fault_reason
    return cl, feet_offsets_m(cl)


def test_a_stop_asked_for_in_a_turning_stance_stands_from_where_the_feet_are():
    cl, feet = stop_mid_turn("stance")
    assert abs(feet[0] - feet[1]) > 0.01, feet  # the sweep had them apart
    # the balance starts from the feet's offsets (it used to snap them to the leg planes)
    assert np.allclose(cl.ctrl._state.y0_m, feet, atol=0.005), (cl.ctrl._state.y0_m, feet)
    n0 = len(cl.trace.t)
    cl.run(2.0, until=lambda c: c.ctrl.gait == "passive")
    assert cl.ctrl.gait == "stand", cl.ctrl.state().fault_reason
    assert np.max(np.abs(cl.trace.roll[n0:])) < 0.1


def test_a_stop_asked_for_in_a_turning_flight_lands_square():
    cl, feet = stop_mid_turn("flight")
    assert np.max(np.abs(feet)) < 0.01, feet
    n0 = len(cl.trace.t)
    cl.run(2.0, until=lambda c: c.ctrl.gait == "passive")
    assert cl.ctrl.gait == "stand", cl.ctrl.state().fault_reason
    assert np.max(np.abs(cl.trace.roll[n0:])) < 0.1


def test_the_closed_loop_can_deliver_the_imu_late():
    # (probe_turn.py --imu-delay-ms: the graph's controller acts on samples ~1 ms older)
    cl = ClosedLoop("stand", seed=0, imu_delay_s=0.001)
    ages = []
    for _ in range(40):
        cl.step()
        if cl.imu is not None:
            ages.append(cl.sim.time_s - cl.imu.stamp_s)
    assert ages and min(ages) >= 0.001 - 1e-9
    # a 400 Hz sample is then 1-3.5 ms old, not 0-2.5 ms
    assert max(ages) <= 0.001 + 0.0025 + 0.001 + 1e-9
