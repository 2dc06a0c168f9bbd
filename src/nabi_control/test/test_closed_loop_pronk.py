"""Closed loop on the simulation core (no ROS): in-place pronking (section 3.4.2, Figs 3.8-3.9)
and directional pronking (section 5.4, eqs 5.52-5.60), measured from the ground truth.

Short runs here; the 60 s x 10 seeds and full-length evaluations are in
benchmarks/bench_control.py."""
import numpy as np
import pytest

from closed_loop import ClosedLoop, jump_heights

FOOT_RADIUS_M = 0.02


def pronking(seed, duration_s):
    cl = ClosedLoop("stand", seed=seed)
    cl.stand_up()
    ok, msg = cl.ctrl.request_gait("pronk")
    assert ok, msg
    n0 = len(cl.trace.t)
    contacts, events = [], []
    last = None

    def watch(c):
        contacts.append(c.sim.foot_contacts().in_contact.copy())
        st = c.ctrl.state()
        key = (st.last_event, st.last_event_stamp_s)
        nonlocal last
        if st.event_count and key != last:
            last = key
            events.append((st.last_event, st.last_event_stamp_s, len(contacts) - 1))
        return c.ctrl.gait == "passive"

    cl.run(duration_s, until=watch)
    return cl, n0, np.asarray(contacts), events


@pytest.fixture(scope="module")
def pronk_run():
    return pronking(seed=0, duration_s=10.0)


def heights_of(cl, n0):
    """Jump heights: base apex minus the base height in the nominal pronking stance (the foot
    centre is one foot radius above the floor)."""
    return jump_heights(cl.trace, n0, -cl.ctrl.stances.pronk[1] + FOOT_RADIUS_M)


def test_in_place_pronking_jumps_at_least_15_cm_without_falling(pronk_run):
    cl, n0, _, _ = pronk_run
    assert cl.ctrl.gait == "pronk", cl.ctrl.state().fault_reason
    heights = heights_of(cl, n0)
    assert len(heights) >= 10
    assert heights.min() >= 0.15, heights
    assert np.max(np.abs(cl.trace.pitch[n0:])) < 0.3
    assert np.max(np.abs(cl.trace.roll[n0:])) < 0.1


def test_in_place_pronking_does_not_roll_over():
    """The seed that rolled over first (after about 14 s, 20 hops) when the flight levelling
    was stiff on the IMU's wandering roll: 20 s of hops >= 0.15 m, the roll kept small.
    The full target (10 seeds x 60 s, every hop >= 0.15 m, no fall) is measured by
    benchmarks/bench_control.py; here one seed for a third of that keeps CI fast."""
    cl, n0, _, _ = pronking(seed=9, duration_s=20.0)
    assert cl.ctrl.gait == "pronk", cl.ctrl.state().fault_reason
    heights = heights_of(cl, n0)
    assert len(heights) >= 30
    assert heights.min() >= 0.15, heights
    assert np.max(np.abs(cl.trace.roll[n0:])) < 0.06


def pronk_with_latency(seconds, **delay):
    """Seed 0 stood up, then in-place pronking for seconds with ClosedLoop's latency_periods /
    control_every; asserts it is still pronking at the end. Returns the loop and the trace
    index where the pronking began."""
    cl = ClosedLoop("stand", seed=0, **delay)
    cl.stand_up()
    ok, msg = cl.ctrl.request_gait("pronk")
    assert ok, msg
    n0 = len(cl.trace.t)
    cl.run(seconds, until=lambda c: c.ctrl.gait == "passive")
    assert cl.ctrl.gait == "pronk", cl.ctrl.state().fault_reason
    return cl, n0


def test_in_place_pronking_survives_the_robots_command_latency():
    """Every command reaching the actuators 6 ms after the state it answers (the robot's bus,
    middleware and controller: HIL measured 2-3 ms median and 4-7 ms p99 on two cores). With the
    lateral spring in the host (robot.lateral_spring_at_actuator false) seeds 0-2 rolled over
    within 3-5 s (roll 0.6 rad); with it on the hip yaw actuators, 10 s of hops with the roll
    within 0.011 rad. The hops were lower than without latency then (median 0.145 m here, 0.23 m
    at 4 ms; with the flight's PD on the actuators since session 15, 0.21 m at 3 ms / 6 ms in the
    benchmark): the jump height is not what this test is about."""
    cl, n0 = pronk_with_latency(10.0, latency_periods=6)
    heights = heights_of(cl, n0)
    assert len(heights) >= 10 and heights.min() >= 0.10, heights
    assert np.max(np.abs(cl.trace.roll[n0:])) < 0.05


def test_touchdown_is_the_ground_not_a_ringing_leg_at_333_hz_and_5_ms():
    """The controller at 333 Hz with every command 5 ms late (HIL on two cores: a 3 ms bus cycle
    plus 1-2 ms at the managers, p99 5 ms). With the flight's end-effector PD in the host
    (robot.flight_pd_at_actuator false, before session 15) the legs rang in flight on the old
    state, the knee torque they measured crossed td_torque_nm in the air, and 18 of 31
    touchdowns in 14 s (seed 1) fired with neither foot on the ground, 15-115 ms before it: a
    thrust into the air, flights of 0.1-0.25 s. With the PD on the actuators: 1 of 24, 28 ms
    early (the 40 ms rule after one leg's detection)."""
    cl = ClosedLoop("stand", seed=1, latency_periods=5, control_every=3)
    cl.stand_up()
    ok, msg = cl.ctrl.request_gait("pronk")
    assert ok, msg
    n0 = len(cl.trace.t)
    early_s = []  # per touchdown event: how long before the first true contact it fired
    seen, pending = [0], [None]

    def watch(c):
        st = c.ctrl.state()
        grounded = bool(c.sim.foot_contacts().in_contact.any())
        now = c.sim.ground_truth().stamp_s
        if st.event_count != seen[0]:
            seen[0] = st.event_count
            if st.last_event == "touchdown":
                if grounded:
                    early_s.append(0.0)
                else:
                    pending[0] = now
        if pending[0] is not None and grounded:
            early_s.append(now - pending[0])
            pending[0] = None
        return c.ctrl.gait == "passive"

    cl.run(14.0, until=watch)
    assert cl.ctrl.gait == "pronk", cl.ctrl.state().fault_reason
    early = np.asarray(early_s)
    assert len(early) >= 20
    assert np.count_nonzero(early > 0.0) <= 0.1 * len(early), early
    assert early.max() <= 0.04, early
    heights = heights_of(cl, n0)
    assert heights.min() >= 0.15, heights


def test_a_thrust_beyond_the_legs_reach_lifts_off_at_full_reach():
    """A Delta L the legs cannot reach (pronk.thrust_extension_m 0.2 from the -0.60 m stance;
    the height setpoint is raised to max_leg_reach_m): lift-off is detected at the setpoint as
    commanded, within reach. Compared with the unreachable one (before session 15) every
    thrust ran to thrust_timeout_s, and the robot fell in pitch 1.3 s in."""
    from nabi_control.core.config import GaitControllerConfig
    cfg = GaitControllerConfig.from_dict({"pronk": {"thrust_extension_m": 0.2}})
    cl = ClosedLoop("stand", seed=0, config=cfg)
    cl.stand_up()
    ok, msg = cl.ctrl.request_gait("pronk")
    assert ok, msg
    n0 = len(cl.trace.t)
    cl.run(6.0, until=lambda c: c.ctrl.gait == "passive")
    assert cl.ctrl.gait == "pronk", cl.ctrl.state().fault_reason
    phase, t = np.asarray(cl.trace.phase[n0:]), np.asarray(cl.trace.t[n0:])
    starts = np.flatnonzero((phase[1:] == "thrust") & (phase[:-1] != "thrust")) + 1
    ends = np.flatnonzero((phase[1:] != "thrust") & (phase[:-1] == "thrust")) + 1
    durations = t[ends[ends > starts[0]][:len(starts) - 1]] - t[starts[:len(starts) - 1]]
    assert len(durations) >= 5
    assert durations.max() < cfg.pronk.thrust_timeout_s - 0.05, durations


def test_in_place_pronking_damps_the_rocking_of_a_rolled_landing_at_500_hz():
    """The controller at 500 Hz with every command 2 ms late (HIL on two cores: a 500 Hz bus,
    2-3 ms median latency). A rolled landing rocks the capsule feet at 0.1-0.25 rad/s; without
    the stance's roll damping (pronk.kd_roll_n_s_per_rad 0, as before session 8) that rocking
    carried seed 0 over the capsule ends 16 s in (roll 0.6 rad); damped, 17 s of hops with the
    roll within 0.02 rad."""
    cl, n0 = pronk_with_latency(17.0, latency_periods=2, control_every=2)
    assert len(heights_of(cl, n0)) >= 20
    assert np.max(np.abs(cl.trace.roll[n0:])) < 0.05


def test_events_cycle_and_match_the_true_contacts(pronk_run):
    """Fig 3.9: liftoff -> touchdown -> nadir -> liftoff, detected from joint angle, rate and
    torque only; cross-checked against the simulator's contacts, which the controller never
    sees."""
    cl, _, contacts, events = pronk_run
    names = [e[0] for e in events if e[0] in ("liftoff", "touchdown", "nadir")]
    cycle = ("liftoff", "touchdown", "nadir")
    start = names.index("liftoff")
    for k, name in enumerate(names[start:]):
        assert name == cycle[k % 3], names
    both_down = contacts.all(axis=1)
    none_down = ~contacts.any(axis=1)
    for name, _, idx in events:
        if name == "touchdown":
            # both feet truly down within 25 ms of the detection, not long before it
            window = both_down[max(0, idx - 40):idx + 25]
            assert window[-25:].any(), f"touchdown at tick {idx} without contact"
            assert not both_down[max(0, idx - 40):max(0, idx - 30)].all()
        elif name == "nadir":
            assert both_down[idx], f"nadir at tick {idx} with a foot in the air"
        elif name == "liftoff" and idx > 0:
            assert none_down[idx:idx + 60].any(), f"liftoff at tick {idx} but no flight follows"


def test_pronk_lands_back_to_standing():
    cl, _, _, _ = pronking(seed=6, duration_s=3.0)
    assert cl.ctrl.gait == "pronk"
    ok, msg = cl.ctrl.request_gait("stand")
    assert ok, msg
    cl.run(4.0, until=lambda c: c.ctrl.state().phase == "balance" and
           abs(c.trace.z[-1] - 0.75) < 0.02)
    st = cl.ctrl.state()
    assert st.gait == "stand" and st.phase == "balance", st
    cl.run(0.3)
    assert abs(cl.trace.z[-1] - 0.75) < 0.03


@pytest.fixture(scope="module")
def jump_run():
    """stand -> jump (through pronk, the feet spread over a few hops), then cmd_vel +0.4,
    0, -0.4, 0 m/s."""
    cl = ClosedLoop("stand", seed=1)
    cl.stand_up()
    ok, msg = cl.ctrl.request_gait("jump")
    assert ok and "via pronk" in msg
    segments = {}
    for name, vx, duration in (("spread", 0.0, 3.5), ("forward", 0.4, 7.0),
                               ("stop", 0.0, 5.0), ("backward", -0.4, 7.0)):
        cl.cmd_vel = (vx, 0.0)
        n0 = len(cl.trace.t)
        cl.run(duration, until=lambda c: c.ctrl.gait == "passive")
        segments[name] = (n0, len(cl.trace.t))
        if cl.ctrl.gait == "passive":
            break
    return cl, segments


def mean_velocity(cl, segment, last_s):
    n0, n1 = segment
    t = np.asarray(cl.trace.t[n0:n1])
    x = np.asarray(cl.trace.x[n0:n1])
    k = np.searchsorted(t, t[-1] - last_s)
    return (x[-1] - x[k]) / (t[-1] - t[k])


def test_directional_pronking_tracks_0_4_m_s_forward_and_backward(jump_run):
    cl, seg = jump_run
    assert cl.ctrl.gait == "jump", cl.ctrl.state().fault_reason
    assert abs(mean_velocity(cl, seg["forward"], 4.0) - 0.4) <= 0.05
    assert abs(mean_velocity(cl, seg["backward"], 4.0) + 0.4) <= 0.05


def test_directional_pronking_returns_to_in_place_when_the_command_is_zero(jump_run):
    cl, seg = jump_run
    assert abs(mean_velocity(cl, seg["stop"], 2.0)) <= 0.05
    n0, n1 = seg["stop"]
    phases = set(cl.trace.phase[n1 - 1500:n1])
    assert {"flight", "stance", "thrust"} <= phases  # still hopping
    assert set(cl.trace.gait[n0:n1]) == {"jump"}


def test_an_unhealthy_estimate_holds_the_speed_at_zero():
    """Directional pronking at 0.4 m/s; then the estimator says its estimate is unhealthy: the
    command is not followed (the robot pronks in place, counted), and it is again once healthy."""
    cl = ClosedLoop("stand", seed=2)
    cl.stand_up()
    assert cl.ctrl.request_gait("jump")[0]
    cl.cmd_vel = (0.0, 0.0)
    cl.run(3.5)
    cl.cmd_vel = (0.4, 0.0)
    n0 = len(cl.trace.t)
    cl.run(4.0)
    moving = mean_velocity(cl, (n0, len(cl.trace.t)), 2.0)
    cl.estimate_healthy = False
    n0 = len(cl.trace.t)
    cl.run(4.0)
    held = mean_velocity(cl, (n0, len(cl.trace.t)), 2.0)
    assert cl.ctrl.gait == "jump", cl.ctrl.state().fault_reason
    assert abs(moving - 0.4) < 0.08 and abs(held) < 0.08, (moving, held)
    assert (cl.ctrl.unhealthy_estimate_ticks == round(4.0 / cl.sim.config.control_period_s)
            and cl.ctrl.state().cmd_vel == (0.0, 0.0))
    cl.estimate_healthy = True
    cl.run(0.01)
    assert cl.ctrl.state().cmd_vel[0] == 0.4


def test_the_flight_levelling_does_not_oscillate_at_333_hz():
    """The controller at 333 Hz with every command 3 ms late (HIL on two cores: the bus cycles
    on the commands, 380-400 a second, 1-1.5 ms state-to-command at the managers plus the
    exchange). The flight levels roll through the legs' reaction to the hip yaw swing, a loop
    as fast as the legs; its roll-rate term at 0.1 m per rad/s (before session 12) oscillated
    at ~45 Hz with the state 3-6 ms old: the body's roll rate in flight swung by +-0.5 rad/s
    (std 0.49 rad/s here; the world's truth in HIL showed the same, 35-58 Hz, std 0.4-0.6), and
    each landing came down with whatever rate the swing had then. At 0.03 with more joint
    damping on the actuators: std 0.005 rad/s."""
    cl = ClosedLoop("stand", seed=0, latency_periods=3, control_every=3)
    cl.stand_up()
    ok, msg = cl.ctrl.request_gait("pronk")
    assert ok, msg
    roll_rate, in_flight = [], []

    def watch(c):
        roll_rate.append(float(c.sim.ground_truth().angular_velocity_base_rad_s[0]))
        in_flight.append(c.ctrl.state().phase == "flight")
        return c.ctrl.gait == "passive"

    cl.run(12.0, until=watch)
    assert cl.ctrl.gait == "pronk", cl.ctrl.state().fault_reason
    flight = np.asarray(in_flight)
    assert flight.sum() > 3000
    assert np.asarray(roll_rate)[flight].std() < 0.1
