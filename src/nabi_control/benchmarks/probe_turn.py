"""Turning while pronking, probed on the simulation core (issue 15; no ROS, the ground truth as
the estimate, lockstep by construction).

    scripts/nabi dev python src/nabi_control/benchmarks/probe_turn.py [--rate 0.5] [--seconds 10]
        [--seed 0] [--hop '{"turn_ramp_s": 0.05}'] [--forces T0 T1] [--jump VX] [--sequence]
        [--latency N]

Stands up, pronks 3 s in place with the turning switched on (max_yaw_rate_rad_s 0.6, the
pronking gaits in turning_gaits), then
commands cmd_vel.angular.z = --rate. At every touchdown it prints the true yaw, roll, pitch, the
base velocity in the heading frame and the whole robot's centre of mass against the feet's
midpoint; at the end the true mean yaw rate over the last 6 s (or less), the largest roll and
whether the robot fell. --forces T0 T1 prints, every 10 ms of sim time between T0 and T1, the
phase, yaw rate, roll, sideways velocity and each foot's ground force (heading frame), which is
how docs/BENCHMARKS.md's "Turning" figures were taken. --hop overrides HopConfig fields of both
pronking gaits (JSON). --jump VX: directional pronking (`jump`, entered after the 3 s in
place and given 3 s more to spread its stance) at cmd_vel.linear.x = VX while turning; the
true path's fitted circle (radius, RMS off it) and the turns from 5 s into the turn on.
--sequence: instead, +rate for 15 s, 0 for 15 s, -rate for 15 s, 0 for 10 s (the graph's `turn`
scenario on the core), the true mean yaw rate over each segment's last 10 s. --latency N: the
commands reach the simulator N control periods late.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
from closed_loop import ClosedLoop  # noqa: E402
from nabi_bringup.analysis.metrics import fit_circle  # noqa: E402
from nabi_control.core.config import GaitControllerConfig  # noqa: E402

FEET = ("front_foot", "back_foot")


def heading(v, yaw: float) -> tuple[float, float, float]:
    """A world vector in the heading frame (yawed with the body)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]


def feet_ground_forces_world(model, data, foot_bodies) -> list[np.ndarray]:
    """The ground's force on each foot, world frame, N."""
    out = [np.zeros(3) for _ in foot_bodies]
    f6 = np.zeros(6)
    for k in range(data.ncon):
        c = data.contact[k]
        for j, b in enumerate(foot_bodies):
            on1, on2 = model.geom_bodyid[c.geom1] == b, model.geom_bodyid[c.geom2] == b
            if on1 or on2:
                mujoco.mj_contactForce(model, data, k, f6)
                f = c.frame.reshape(3, 3).T @ f6[:3]   # the force on geom2
                out[j] += -f if on1 else f
    return out


def sequence(cl, rate: float) -> int:
    """+rate, 0, -rate, 0 (15, 15, 15, 10 s): each segment's true mean yaw rate over its last
    10 s, until a fall."""
    out = []
    for name, wz, seconds in (("left", rate, 15.0), ("stop", 0.0, 15.0), ("right", -rate, 15.0),
                              ("stop again", 0.0, 10.0)):
        cl.cmd_vel = (0.0, wz)
        n0 = len(cl.trace.t)
        cl.run(seconds, until=lambda c: c.ctrl.gait == "passive")
        t = np.asarray(cl.trace.t[n0:])
        yaw = np.unwrap(np.asarray(cl.trace.yaw[n0:]))
        k = int(np.searchsorted(t, t[-1] - 10.0))
        out.append(f"{name} {(yaw[-1] - yaw[k]) / max(t[-1] - t[k], 1e-9):+.3f}")
        if cl.ctrl.gait == "passive":
            out.append(f"(fell {t[-1] - t[0]:.1f} s into {name})")
            break
    print("true mean yaw rate [rad/s]: " + ", ".join(out))
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rate", type=float, default=0.5, help="cmd_vel.angular.z [rad/s]")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--hop", default="{}", help="HopConfig overrides (JSON)")
    ap.add_argument("--forces", type=float, nargs=2, metavar=("T0", "T1"), default=None)
    ap.add_argument("--jump", type=float, default=None, metavar="VX", help="directional pronking at VX m/s")
    ap.add_argument("--sequence", action="store_true", help="left, stop, right, stop")
    ap.add_argument("--latency", type=int, default=0, metavar="N",
                    help="each command reaches the simulator N periods late (ClosedLoop.latency_periods)")
    ap.add_argument("--imu-delay-ms", type=float, default=0.0, metavar="MS",
                    help="each IMU sample reaches the controller MS after its stamp "
                         "(ClosedLoop.imu_delay_s; the graph's is about 1 ms, imu_age_ms_*)")
    a = ap.parse_args()
    over = json.loads(a.hop)
    cfg = GaitControllerConfig(max_yaw_rate_rad_s=0.6, turning_gaits=("walk", "pronk", "jump"))
    cfg = dataclasses.replace(cfg, pronk=dataclasses.replace(cfg.pronk, **over),
                              jump=dataclasses.replace(cfg.jump, **over))
    cl = ClosedLoop("stand", seed=a.seed, config=cfg, latency_periods=a.latency,
                    imu_delay_s=a.imu_delay_ms * 1e-3)
    cl.stand_up()
    assert cl.ctrl.request_gait("pronk")[0]
    cl.run(3.0)
    if a.jump is not None:
        assert cl.ctrl.request_gait("jump")[0]
        cl.run(3.0)
    if a.sequence:
        return sequence(cl, a.rate)
    m, d = cl.sim.model, cl.sim.data
    sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n) for n in FEET]
    foot_bodies = [m.site_bodyid[s] for s in sites]
    cl.cmd_vel = (a.jump or 0.0, a.rate)
    n0, t_end = len(cl.trace.t), d.time + a.seconds
    prev, fell, n = None, None, 0
    while d.time < t_end:
        cl.step()
        n += 1
        phase, yaw = cl.trace.phase[-1], cl.trace.yaw[-1]
        if cl.ctrl.gait == "passive":
            fell = f"fell at {d.time:.2f} s ({d.time - (t_end - a.seconds):.2f} s into the turn): " \
                   f"{cl.ctrl.state().fault_reason}"
            break
        if a.forces and a.forces[0] <= d.time <= a.forces[1] and n % 10 == 0:
            f = [heading(x, yaw) for x in feet_ground_forces_world(m, d, foot_bodies)]
            v = heading(d.qvel[0:3], yaw)
            print(f"{d.time:6.3f} {phase:7s} wz {d.qvel[5]:+5.2f} roll {cl.trace.roll[-1]:+.3f} "
                  f"vy {v[1]:+.3f}  fy {f[0][1]:+6.1f} {f[1][1]:+6.1f}  fx {f[0][0]:+5.1f} {f[1][0]:+5.1f}"
                  f"  fz {f[0][2]:5.0f} {f[1][2]:5.0f}")
        if phase == "stance" and prev != "stance" and not a.forces:
            feet = [d.site_xpos[s] for s in sites]
            com = heading(d.subtree_com[1] - 0.5 * (feet[0] + feet[1]), yaw)
            v = heading(d.qvel[0:3], yaw)
            print(f"touchdown {d.time:6.2f} s: yaw {yaw:+.3f} roll {cl.trace.roll[-1]:+.3f} "
                  f"pitch {cl.trace.pitch[-1]:+.3f} rad, v_H ({v[0]:+.3f}, {v[1]:+.3f}) m/s, "
                  f"CoM - feet midpoint ({com[0]:+.3f}, {com[1]:+.3f}) m")
        prev = phase
    t = np.asarray(cl.trace.t[n0:])
    yaw = np.unwrap(np.asarray(cl.trace.yaw[n0:]))
    k = int(np.searchsorted(t, t[-1] - min(a.seconds, 6.0)))
    rate = (yaw[-1] - yaw[k]) / max(t[-1] - t[k], 1e-9)
    print(f"commanded {a.rate:+.2f} rad/s: true mean yaw rate {rate:+.3f} rad/s over the last "
          f"{t[-1] - t[k]:.1f} s, largest |roll| {np.max(np.abs(cl.trace.roll[n0:])):.3f} rad; "
          f"{fell or 'no fall'}")
    if a.jump is not None and t[-1] - t[0] > 10.0:
        # the path of directional pronking while turning: a circle of radius v / omega
        k = int(np.searchsorted(t, t[0] + 5.0))
        xy = np.column_stack((cl.trace.x[n0:], cl.trace.y[n0:]))[k:]
        _, _, radius, stray = fit_circle(xy)
        print(f"path from 5 s into the turn: fitted radius {radius:.3f} m (RMS off it {stray:.3f} m), "
              f"{(yaw[-1] - yaw[k]) / (2.0 * math.pi):.2f} turns in {t[-1] - t[k]:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
