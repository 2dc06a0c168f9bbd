"""VCOS walking runs on the closed-loop harness, shared by the walking tests and
``benchmarks/bench_walk.py``."""
from __future__ import annotations

import numpy as np

from closed_loop import ClosedLoop


def walk_run(seed: int, speed_m_s: float, steps: int, config=None, time_limit_s: float = 60.0,
             ground_pitch_rad: float = 0.0):
    """One run: stand, walk ``steps`` steps at ``speed_m_s`` (on ground pitched by
    ground_pitch_rad), stop. Returns a dict of numbers (see bench_walk.py)."""
    cl = ClosedLoop("stand", seed=seed, config=config)
    cl.stand_up()
    if ground_pitch_rad:
        cl.sim.set_ground_tilt(0.0, ground_pitch_rad)
        cl.run(1.0)
    ok, msg = cl.ctrl.request_gait("walk")
    assert ok, msg
    cl.cmd_vel = (speed_m_s, 0.0)
    step_times, step_x = [], []
    events = {}
    seen = [None]

    def watch(c):
        st = c.ctrl.state()
        if st.event_count and st.last_event_stamp_s != seen[0]:
            seen[0] = st.last_event_stamp_s
            events[st.last_event] = events.get(st.last_event, 0) + 1
            if st.last_event in ("touchdown", "timeout"):  # eqs 5.50-5.51: a step ends
                step_times.append(c.trace.t[-1])
                step_x.append(c.trace.x[-1])
        return c.ctrl.gait == "passive" or len(step_times) >= steps

    n0 = len(cl.trace.t)
    cl.run(time_limit_s, until=watch)
    fell = cl.ctrl.gait == "passive"
    out = {"seed": seed, "speed_cmd_m_s": speed_m_s, "steps": len(step_times), "fell": fell,
           "fault": cl.ctrl.state().fault_reason, "events": events}
    if len(step_times) >= 4:
        # mean speed from the second step's end on (the first starts from rest)
        out["mean_speed_m_s"] = (step_x[-1] - step_x[1]) / (step_times[-1] - step_times[1])
    t = np.asarray(cl.trace.t[n0:])
    x = np.asarray(cl.trace.x[n0:])
    out["distance_m"] = float(x[-1] - x[0])
    out["max_abs_pitch_rad"] = float(np.max(np.abs(cl.trace.pitch[n0:])))
    out["max_abs_roll_rad"] = float(np.max(np.abs(cl.trace.roll[n0:])))
    out["walk_time_s"] = float(t[-1] - t[0])
    if not fell:
        cl.cmd_vel = (0.0, 0.0)
        t_stop = cl.trace.t[-1]
        cl.run(10.0, until=lambda c: c.ctrl.state().phase in ("standing", "damping"))
        cl.run(1.0, until=lambda c: c.ctrl.gait == "passive")
        st = cl.ctrl.state()
        out["stood"] = (st.gait, st.phase) == ("walk", "standing") and not st.fault
        out["stop_time_s"] = float(cl.trace.t[-1] - t_stop)
        out["fault"] = st.fault_reason
    ticks = {}
    for g, p, dt in zip(cl.trace.gait[n0:], cl.trace.phase[n0:], cl.trace.tick_s[n0:]):
        if g == "walk":
            ticks.setdefault(p, []).append(dt)
    out["tick_us"] = {p: {"p50": float(np.median(v) * 1e6), "p99": float(np.percentile(v, 99) * 1e6)}
                      for p, v in ticks.items()}
    return out


def gait_run(gait: str, seed: int, duration_s: float, vx_m_s: float = 0.2):
    """Stand up, request ``gait`` at cmd_vel ``vx_m_s`` and run for duration_s (or until the
    controller goes passive). Returns (closed loop, index of the first tick in the gait,
    events): events are (name, tick index from that first tick, the state's ``leg`` if it has
    one) in order; the simulator's true foot contacts of every tick are in ``cl.contacts``."""
    cl = ClosedLoop("stand", seed=seed)
    cl.stand_up()
    cl.cmd_vel = (vx_m_s, 0.0)
    ok, msg = cl.ctrl.request_gait(gait)
    assert ok, msg
    n0 = len(cl.trace.t)
    events, last, contacts = [], [None], []

    def watch(c):
        contacts.append(c.sim.foot_contacts().in_contact.copy())
        st = c.ctrl.state()
        key = (st.last_event, st.last_event_stamp_s)
        if st.event_count and key != last[0]:
            last[0] = key
            events.append((st.last_event, len(contacts) - 1, getattr(c.ctrl._state, "leg", None)))
        return c.ctrl.gait == "passive"

    cl.run(duration_s, until=watch)
    cl.contacts = np.asarray(contacts)
    return cl, n0, events


def walk_and_turn(vx_m_s: float, wz_rad_s: float, seconds: float, config=None, seed: int = 0,
                  settle_s: float = 20.0):
    """stand -> walk with cmd_vel (vx_m_s, wz_rad_s) for `seconds`, then a zero command until
    the walk stands again (or falls, or settle_s passes). Returns the loop, the first trace row
    of the command and the number of steps taken (touchdowns and timeouts, eqs 5.50-5.51).
    Shared by the walking-turn tests and ``benchmarks/probe_walk_turn.py``."""
    cl = ClosedLoop("stand", seed=seed, config=config)
    cl.stand_up()
    ok, msg = cl.ctrl.request_gait("walk")
    assert ok, msg
    cl.cmd_vel = (vx_m_s, wz_rad_s)
    n0 = len(cl.trace.t)
    steps, seen = [0], [None]

    def watch(c):
        st = c.ctrl.state()
        if st.event_count and st.last_event_stamp_s != seen[0]:
            seen[0] = st.last_event_stamp_s
            steps[0] += st.last_event in ("touchdown", "timeout")
        return c.ctrl.gait == "passive"

    cl.run(seconds, until=watch)
    cl.cmd_vel = (0.0, 0.0)
    cl.run(settle_s, until=lambda c: watch(c) or c.ctrl.state().phase == "standing")
    return cl, n0, steps[0]
