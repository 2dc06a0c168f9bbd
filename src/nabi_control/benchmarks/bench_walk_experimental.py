r"""Benchmark of the two experimental walking gaits in closed loop on the simulation core (no ROS).

  * ``walk_dual_impedance`` (section 5.3.1, eqs 5.1-5.5): the dissertation reports it never
    walked on NABi-2 (swing foot dragging, stance knee saturating);
  * ``walk_zmp`` (chapter 2, eqs 2.1-2.16: NABi-1's ZMP preview walking, 0.21 m/s on NABi-1),
    played back in position mode on NABi-2's point feet.

Seeded runs (default 5 seeds x 20 s) at a forward command, measured from the simulator's ground
truth (the controller never sees it):

  * steps before failure: true steps (a foot off the floor for >= 30 ms, then down again), and
    the controller's touchdown events; failure = the fall detection (passive) or the end of the
    run; "stalled" when still in the gait but less than 5 cm forward over the last 5 s;
  * mean forward speed: base x from the first liftoff to the end of the run (or, after a fall,
    to the last touchdown before it: the tumble is not progress), over that time;
  * swing foot clearance: the highest foot-bottom height of each true flight of a foot, mean;
    drag: the fraction of the controller's swing (single-support) time in which the foot it
    swings is truly on the floor;
  * knee at the torque limit: in true single support, the fraction of ticks in which the stance
    knee's applied torque is within 2 % of its limit (peak, or the torque-speed line when
    motoring), the dissertation's failure signature for dual impedance;
  * time per control tick (GaitController.tick) in the gait: median and p99, microseconds.

Run from the repository root (no build needed):

    scripts/nabi dev python src/nabi_control/benchmarks/bench_walk_experimental.py \
        [--seeds 5] [--duration 20] [--vx 0.2] [--out results/bench_walk_experimental.md]

Prints the Markdown report and writes it (default benchmarks/results/bench_walk_experimental.md).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parents[1] / "test"))

from closed_loop import ClosedLoop  # noqa: E402

GAITS = ("walk_dual_impedance", "walk_zmp")
FOOT_RADIUS_M = 0.02
MIN_FLIGHT_S = 0.03
SATURATION_FRACTION = 0.98
DISSERTATION = {
    "walk_dual_impedance": "never walked on NABi-2: swing foot dragging, stance knee "
                           "saturating, often tipping over (section 5.3.1)",
    "walk_zmp": "NABi-1 (not NABi-2) walked at 0.21 m/s with it (chapter 2)",
}


def foot_geoms(sim):
    import mujoco
    from nabi_model.names import LEG_NAMES
    return [mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot")
            for leg in LEG_NAMES]


def run_once(gait: str, seed: int, duration_s: float, vx: float) -> dict:
    cl = ClosedLoop("stand", seed=seed)
    cl.stand_up()
    if cl.ctrl.state().phase != "balance":
        return {"seed": seed, "error": "did not stand up"}
    cl.cmd_vel = (vx, 0.0)
    ok, msg = cl.ctrl.request_gait(gait)
    if not ok:
        return {"seed": seed, "error": msg}
    sim = cl.sim
    geoms = foot_geoms(sim)
    peak = sim.actuators.config.peak_torque_nm
    slope = peak / sim.actuators.config.max_speed_rad_s
    n0 = len(cl.trace.t)
    rows = {"contact": [], "foot_z": [], "knee_sat": [], "swing": [], "event": []}
    last = [None]

    def watch(c):
        contacts = sim.foot_contacts().in_contact
        rows["contact"].append(contacts.copy())
        rows["foot_z"].append([float(sim.data.geom_xpos[g][2]) - FOOT_RADIUS_M for g in geoms])
        _, qd, tau = sim.joint_state()
        sat = []
        for k in (2, 5):  # the knees (JOINT_NAMES order)
            w, t = qd[k], tau[k]
            limit = max(0.0, peak - slope * abs(w)) if t * w > 0.0 else peak
            sat.append(abs(t) >= SATURATION_FRACTION * limit)
        rows["knee_sat"].append(sat)
        st = c.ctrl._state
        rows["swing"].append(getattr(st, "swing_leg", None) if st.gait == gait else None)
        status = c.ctrl.state()
        key = (status.last_event, status.last_event_stamp_s)
        ev = ""
        if status.event_count and key != last[0]:
            last[0] = key
            ev = status.last_event
        rows["event"].append(ev)
        return c.ctrl.gait == "passive"

    cl.run(duration_s, until=watch)
    tr = cl.trace
    t = np.asarray(tr.t[n0:])
    x = np.asarray(tr.x[n0:])
    gaits = np.asarray(tr.gait[n0:])
    contact = np.asarray(rows["contact"])
    foot_z = np.asarray(rows["foot_z"])
    knee_sat = np.asarray(rows["knee_sat"])
    events = rows["event"]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.001
    status = cl.ctrl.state()
    fell = status.gait == "passive"

    # true steps and clearances: flights of each foot of at least MIN_FLIGHT_S
    steps, clearances = 0, []
    for leg in range(contact.shape[1]):
        airborne = ~contact[:, leg]
        i = 0
        while i < len(airborne):
            if airborne[i]:
                j = i
                while j < len(airborne) and airborne[j]:
                    j += 1
                if (j - i) * dt >= MIN_FLIGHT_S and j < len(airborne):
                    steps += 1
                    clearances.append(float(foot_z[i:j, leg].max()))
                i = j
            else:
                i += 1
    touchdowns = sum(e.startswith("touchdown") for e in events)
    timeouts = sum(e == "touchdown_timeout" for e in events)
    first = next((k for k, e in enumerate(events) if e == "liftoff"), None)
    # a fall's tumble is not progress: measure up to the last touchdown before it
    end = len(t) - 1
    if fell:
        end = max([k for k, e in enumerate(events) if e.startswith("touchdown")] or [0])
    speed = float((x[end] - x[first]) / (t[end] - t[first])) if first is not None and \
        t[end] > t[first] else 0.0
    stalled = (not fell) and len(t) > 5000 and x[-1] - x[-5000] < 0.05
    # drag: the swinging foot on the floor
    swing_ticks = [(k, s) for k, s in enumerate(rows["swing"]) if s is not None]
    drag = float(np.mean([contact[k, s] for k, s in swing_ticks])) if swing_ticks else float("nan")
    # stance knee at its limit in true single support
    single = contact.sum(axis=1) == 1
    sat = [knee_sat[k, int(np.argmax(contact[k]))] for k in np.flatnonzero(single)]
    ticks = np.asarray(tr.tick_s[n0:])[gaits == gait] * 1e6
    return {
        "seed": seed, "fell": fell, "fault": status.fault_reason,
        "time_in_gait_s": float(np.sum(gaits == gait) * dt),
        "true_steps": steps, "touchdown_events": touchdowns, "touchdown_timeouts": timeouts,
        "distance_m": float(x[-1] - x[0]), "speed_m_s": speed, "stalled": bool(stalled),
        "clearance_mean_m": float(np.mean(clearances)) if clearances else 0.0,
        "clearance_max_m": float(np.max(clearances)) if clearances else 0.0,
        "drag_fraction": drag,
        "single_support_s": float(np.sum(single) * dt),
        "knee_saturated_fraction": float(np.mean(sat)) if sat else float("nan"),
        "tick_median_us": float(np.median(ticks)) if len(ticks) else float("nan"),
        "tick_p99_us": float(np.percentile(ticks, 99)) if len(ticks) else float("nan"),
        "tick_max_us": float(np.max(ticks)) if len(ticks) else float("nan"),
    }


def fmt(v, spec=".3f"):
    return "n/a" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def report(results: dict, args, wall_s: float) -> str:
    out = ["## Experimental walking gaits: closed loop on the simulation core", "",
           f"{args.seeds} seeds x {args.duration:g} s per gait, cmd_vel {args.vx:+.2f} m/s, "
           f"wall {wall_s:.0f} s. Ground truth from the simulator; the controller sees only "
           "the joints, the IMU and the estimate.", "",
           "Reproduce: `scripts/nabi dev python "
           "src/nabi_control/benchmarks/bench_walk_experimental.py`", ""]
    for gait, runs in results.items():
        out += [f"### `{gait}`", "", f"Dissertation: {DISSERTATION[gait]}.", "",
                "| seed | outcome | time in gait [s] | true steps | touchdown events (timeouts) "
                "| distance [m] | speed [m/s] | clearance mean / max [m] | drag | "
                "single support [s] | stance knee at limit | tick median / p99 / max [us] |",
                "|---:|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---|"]
        for r in runs:
            if "error" in r:
                out.append(f"| {r['seed']} | ERROR {r['error']} |" + " |" * 10)
                continue
            outcome = f"FELL ({r['fault']})" if r["fell"] else (
                "stalled" if r["stalled"] else "walking at the end")
            out.append(
                f"| {r['seed']} | {outcome} | {r['time_in_gait_s']:.1f} | {r['true_steps']} | "
                f"{r['touchdown_events']} ({r['touchdown_timeouts']}) | "
                f"{r['distance_m']:+.3f} | {r['speed_m_s']:+.3f} | "
                f"{fmt(r['clearance_mean_m'])} / {fmt(r['clearance_max_m'])} | "
                f"{fmt(r['drag_fraction'], '.2f')} | {r['single_support_s']:.1f} | "
                f"{fmt(r['knee_saturated_fraction'], '.2f')} | "
                f"{fmt(r['tick_median_us'], '.0f')} / {fmt(r['tick_p99_us'], '.0f')} / "
                f"{fmt(r['tick_max_us'], '.0f')} |")
        ok = [r for r in runs if "error" not in r]
        if ok:
            falls = sum(r["fell"] for r in ok)
            out += ["", f"Summary: {falls}/{len(ok)} runs fell; true steps per run "
                        f"{np.mean([r['true_steps'] for r in ok]):.1f} (min "
                        f"{min(r['true_steps'] for r in ok)}, max "
                        f"{max(r['true_steps'] for r in ok)}); mean speed "
                        f"{np.mean([r['speed_m_s'] for r in ok]):+.3f} m/s; time in gait "
                        f"{np.mean([r['time_in_gait_s'] for r in ok]):.1f} s.", ""]
    out += ["Notes: the drag fraction counts every tick of planned swing with the swinging foot "
            "in true contact, including the first and last millimetres of a lift and landing; "
            "walk_zmp's largest tick is the one that solves the preview Riccati equation (at "
            "the end of its lowering, once per walk); p99 and max also carry the load of the "
            "shared 2-core machine.", ""]
    return "\n".join(out) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--vx", type=float, default=0.2)
    ap.add_argument("--gait", choices=GAITS, action="append")
    ap.add_argument("--out", type=Path,
                    default=HERE.parent / "results" / "bench_walk_experimental.md")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    results = {g: [run_once(g, seed, args.duration, args.vx) for seed in range(args.seeds)]
               for g in (args.gait or GAITS)}
    text = report(results, args, time.perf_counter() - t0)
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)


if __name__ == "__main__":
    main()
