#!/usr/bin/env python3
r"""Accuracy and step time of the EKF and the section 4.6 kinematic baseline on simulator runs.

For each scenario and seed the simulator core (no ROS) is run once and its sensor streams are
replayed through both estimators, initialised from the true pose: horizontal velocity RMSE
against the ground truth, the final horizontal position error and that error as a percentage of
the horizontal distance travelled, EKF resets, how often the detected contacts were wrong, and
the time of one estimator step (EKF: prediction, kinematics of both legs, the stacked update of
both feet and the checks), median and 99th percentile in microseconds on this machine: once for
the EKF alone over a recorded run, and per run inside the replay loop, where the contact
detector and the baseline run between the EKF's steps (and cool its caches).

Scenarios: ``stand_push`` (standing, pushed fore and aft and sideways), ``sway_squat`` (a
scripted joint-space motion), and -- when the nabi_control gait controller core can be imported
-- ``pronk`` (in-place pronking, 60 s), ``jump`` (directional pronking on cmd_vel = 0.4 m/s, 10 m
and more) and ``walk`` (VCOS walking at 0.25 m/s, 20 steps and more), driven by the controller
closing its loop on the simulator's truth so that the estimators are measured open loop. Any
other gait plugs in through `scenarios.GaitScenario`.

Estimators: the dissertation's EKF (``ekf``), the invariant EKF (``invariant_ekf``) and the
kinematic baseline (``baseline``), on the same samples and contacts. Every axis is measured:
the x, y (drift from the start) and z (absolute: the ground is at 0) position errors, roll, pitch
and yaw (yaw is unobservable from these sensors: its drift), the velocity; and for the filters
the NEES per block (position, velocity, attitude; 3 dof each) against the truth: its mean over
the run and the share of 1 s windows whose mean NEES lies inside the two-sided 95 % chi-square
interval of one 3-dof sample, [0.216, 9.35] (a window counts as one sample: within a second the
errors are strongly correlated, a position error a random walk). The filters' noise figures are
the simulator's own by default (``--noise-model simulator``: `ekf.SIMULATOR_NOISE`, with the
priors of a start from the true pose), as the covariance can only be honest against data its
model describes; ``--noise-model robot`` runs the robot's defaults.

    PYTHONPATH=src/nabi_msgs:src/nabi_sim:src/nabi_estimation:src/nabi_control \
        .venv/bin/python src/nabi_estimation/benchmarks/bench_estimator.py [--quick]

Prints a markdown table, then the same numbers as JSON (also written with --json PATH).
"""
from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np


from scenarios import (CONTROL_PERIOD_S, GaitScenario, StandScenario,  # noqa: E402
                       SwaySquatScenario, record, replay)


class ControllerDriver:
    """nabi_control's GaitController behind GaitScenario: stand up, then the gait on cmd_vel.

    The controller gets a StateEstimate built from the truth (nabi_control's stand-in for the
    estimator), so the estimators under test do not feed back into the motion.
    """

    def __init__(self, sim, kinematics, gait: str, cmd_vx_m_s: float):
        from nabi_control.core.estimate import estimate_from_ground_truth
        from nabi_control.core.gait_controller import GaitController

        self._estimate = estimate_from_ground_truth
        self.ctrl = GaitController()
        self.period_s = self.ctrl.config.control_period_s
        self.gait = gait
        self.cmd_vel = (cmd_vx_m_s, 0.0)
        self._next_s = 0.0
        self._requested = False
        ok, msg = self.ctrl.request_gait("stand")
        if not ok:
            raise RuntimeError(msg)
        self._cmd = None

    def command(self, sim, t_s, joints, imu):
        if t_s < self._next_s - 1e-9:
            return None
        self._next_s = t_s + self.period_s
        status = self.ctrl.state()
        if not self._requested and status.gait == "stand" and status.phase == "balance":
            ok, msg = self.ctrl.request_gait(self.gait)
            if not ok:
                raise RuntimeError(msg)
            self._requested = True
        est = self._estimate(sim.ground_truth(), imu)
        return self.ctrl.tick(joints, imu, est, self.cmd_vel if self._requested else None,
                              joints.stamp_s)

    def contacts(self):
        flight = self.ctrl.state().phase == "flight"
        return np.array([not flight, not flight])

    def fault(self):
        status = self.ctrl.state()
        return status.fault_reason if status.fault else ""


def isolated_step_timing(log, kinematics, repeats: int = 3, cls=None,
                         stamp_jitter_s: float = 0.0) -> dict:
    """The EKF alone over a recorded run with both feet down: prediction, the kinematics of
    both legs and the stacked update (both feet's kinematic rows and ground heights), per IMU
    sample (wall clock and thread CPU time). The best of ``repeats`` passes by median (the
    machine is shared with other jobs). ``stamp_jitter_s``: the IMU stamps moved by a uniform
    +-jitter (seeded), as a driver's system-clock stamps are on the robot, so that the interval
    changes from sample to sample (the simulator's are exact)."""
    import dataclasses

    from nabi_estimation.core.ekf import LegImuEkf

    both = np.ones(2, dtype=bool)
    imus = log.imu
    if stamp_jitter_s > 0.0:
        rng = np.random.default_rng(1)
        imus = [dataclasses.replace(s, stamp_s=s.stamp_s + rng.uniform(-stamp_jitter_s, stamp_jitter_s))
                for s in imus]
    best = None
    for _ in range(repeats):
        f = (cls or LegImuEkf)(kinematics)
        t0 = log.truth[0]
        f.initialize(imus[0].stamp_s, log.joints[0].position_rad, both,
                     t0.orientation_world_xyzw, t0.position_world_m)
        wall, cpu = [], []
        for imu, joints in zip(imus[1:], log.joints[1:]):
            c0 = time.thread_time_ns()
            w0 = time.perf_counter_ns()
            f.step_sample(imu, joints.position_rad, both)
            w1 = time.perf_counter_ns()
            cpu.append(time.thread_time_ns() - c0)
            wall.append(w1 - w0)
        run = {"samples": len(wall), "median_us": float(np.median(wall)) / 1e3,
               "p99_us": float(np.percentile(wall, 99)) / 1e3,
               "cpu_median_us": float(np.median(cpu)) / 1e3}
        if best is None or run["median_us"] < best["median_us"]:
            best = run
    return best


def controller_available() -> str:
    """Empty when the gait controller core imports, else why not."""
    try:
        import nabi_control.core.gait_controller  # noqa: F401
    except Exception as exc:   # an optional plug-in: any failure just skips its scenarios
        return f"{type(exc).__name__}: {exc}"
    return ""


def scenarios(quick: bool) -> dict:
    d = 4.0 if quick else 10.0
    pushes = ((1.0, (40.0, 0.0, 0.0), 0.1), (2.0, (-40.0, 0.0, 0.0), 0.1),
              (3.0, (0.0, 8.0, 0.0), 0.1))
    if not quick:
        pushes += ((5.0, (60.0, 0.0, 0.0), 0.1), (6.5, (-60.0, 0.0, 0.0), 0.1),
                   (8.0, (0.0, -8.0, 0.0), 0.1))
    out = {"stand_push": lambda: StandScenario(duration_s=d, pushes=pushes, name="stand_push"),
           "sway_squat": lambda: SwaySquatScenario(duration_s=d)}
    for gait, vx, dur in (("pronk", 0.0, 6.0 if quick else 60.0),
                          ("jump", 0.4, 8.0 if quick else 30.0),
                          ("walk", 0.25, 8.0 if quick else 20.0)):
        out[gait] = (lambda g=gait, v=vx, t=dur: GaitScenario(
            lambda sim, kin, g=g, v=v: ControllerDriver(sim, kin, g, v), duration_s=t, name=g))
    return out


def _stance_median(rec, times) -> float:
    """Median step time over the samples with both feet down (both foot updates run)."""
    both = rec.used_contact.all(axis=1)
    return float(np.median(times[both]) * 1e6) if both.any() else math.nan


NEES_LO, NEES_HI = 0.2158, 9.3484   # chi2.ppf(0.025, 3), chi2.ppf(0.975, 3)
TRUTH_PRIORS = {"initial_position_std_m": 1e-5, "initial_attitude_std_rad": (1e-4, 1e-4, 1e-4)}
"""The filters here start from the simulator's true pose (`replay`): its prior is that exact.
(The estimator node starts from the IMU's attitude, whose error the robot's priors describe.)"""


def nees_windows(t_s, err, P, window_s: float = 1.0) -> dict:
    """Per-sample NEES e^T P^-1 e (3 dof) and the share of `window_s` windows whose mean lies in
    [NEES_LO, NEES_HI] (module docstring)."""
    nees = np.einsum("ni,ni->n", err, np.linalg.solve(P, err[..., None])[..., 0])
    k = np.floor((t_s - t_s[0]) / window_s).astype(int)
    means = np.array([nees[k == j].mean() for j in range(k.max() + 1) if np.any(k == j)])
    return {"mean": float(np.mean(nees)), "median": float(np.median(nees)),
            "windows_inside": float(np.mean((means > NEES_LO) & (means < NEES_HI))),
            "windows_above": float(np.mean(means >= NEES_HI)), "windows": int(len(means))}


def axis_errors(rec, e) -> dict:
    """Every axis (module docstring): position x, y drift and z absolute, roll / pitch / yaw,
    velocity in W; max |.|, final and RMS."""
    from nabi_estimation.core.so3 import log_so3

    dp = e["position_m"] - rec.truth_position_m
    dp[:, :2] -= dp[0, :2]
    R_true, R_est = rec.truth_R, e["R"]

    def rpy(R):
        return np.stack([np.arctan2(R[:, 2, 1], R[:, 2, 2]), -np.arcsin(np.clip(R[:, 2, 0], -1, 1)),
                         np.arctan2(R[:, 1, 0], R[:, 0, 0])], axis=1)
    d_rpy = np.angle(np.exp(1j * (rpy(R_est) - rpy(R_true))))
    d_rpy[:, 2] -= d_rpy[0, 2]
    dv = e["velocity_m_s"] - rec.truth_velocity_m_s
    out = {}
    for i, axis in enumerate("xyz"):
        out[f"{axis}_err_max_m"] = float(np.abs(dp[:, i]).max())
        out[f"{axis}_err_final_m"] = float(dp[-1, i])
        out[f"v{axis}_rmse_m_s"] = float(np.sqrt(np.mean(dv[:, i] ** 2)))
    for i, axis in enumerate(("roll", "pitch", "yaw")):
        out[f"{axis}_err_max_rad"] = float(np.abs(d_rpy[:, i]).max())
        out[f"{axis}_err_final_rad"] = float(d_rpy[-1, i])
    if e["covariance"] is not None:
        P = e["covariance"]
        att = np.array([log_so3(Re.T @ Rt) for Re, Rt in zip(R_est, R_true)])
        raw = {"position": e["position_m"] - rec.truth_position_m, "velocity": dv, "attitude": att}
        for k, (block, err) in enumerate(raw.items()):
            out[f"nees_{block}"] = nees_windows(rec.t_s, err, P[:, 3 * k:3 * k + 3, 3 * k:3 * k + 3])
    return out


def metrics(rec, name: str) -> dict:
    e = rec.estimates[name]
    err_v = e["velocity_m_s"][:, :2] - rec.truth_velocity_m_s[:, :2]
    p_true = rec.truth_position_m[:, :2]
    distance = float(np.sum(np.linalg.norm(np.diff(p_true, axis=0), axis=1)))
    final = float(np.linalg.norm(e["position_m"][-1, :2] - p_true[-1]))
    return {"vel_rmse_xy_m_s": float(np.sqrt(np.mean(np.sum(err_v ** 2, axis=1)))),
            "final_pos_err_xy_m": final, "distance_xy_m": distance,
            "drift_pct": 100.0 * final / distance if distance > 1e-3 else math.nan,
            "step_us_median": float(np.median(e["step_time_s"]) * 1e6),
            "step_us_p99": float(np.percentile(e["step_time_s"], 99) * 1e6),
            "step_cpu_us_median": float(np.median(e["step_cpu_time_s"]) * 1e6),
            "stance_step_us_median": _stance_median(rec, e["step_time_s"]),
            "resets": int(e["resets"]), "reset_reason": e["reset_reason"], **axis_errors(rec, e)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="short runs, one seed")
    parser.add_argument("--seeds", type=int, default=None, help="seeds per scenario")
    parser.add_argument("--scenarios", default=None,
                        help="comma-separated subset of stand_push,sway_squat,pronk,jump,walk")
    parser.add_argument("--estimators", default="ekf,invariant_ekf,baseline",
                        help="comma-separated subset of ekf,invariant_ekf,baseline")
    parser.add_argument("--contacts", default="detector", choices=("detector", "truth", "gait"),
                        help="contact source (gait: the controller's phase; falls back to the "
                             "detector for scripted scenarios)")
    parser.add_argument("--json", type=Path, default=None, help="also write the JSON here")
    parser.add_argument("--noise-model", choices=("simulator", "robot"), default="simulator",
                        help="the filters' noise figures (nabi_estimation.core.ekf.noise_model): "
                             "simulator (default: the simulator's own, and the priors of an "
                             "initialisation from the truth, TRUTH_PRIORS) or robot (EkfConfig's "
                             "defaults, as the robot runs)")
    parser.add_argument("--ekf-config", default=None,
                        help="EkfConfig fields as JSON on top of the noise model, e.g. "
                             "'{\"foot_stance_noise_density_m_rts\": 5e-4}' (both filters)")
    parser.add_argument("--stamp-jitter-us", type=float, default=50.0,
                        help="the step timing again with the IMU stamps jittered by +- this [us], "
                             "as a driver's system-clock stamps (default 50)")
    args = parser.parse_args(argv)

    from nabi_model.kinematics import LegKinematics
    from nabi_model.model import load_pinocchio

    kin = LegKinematics(load_pinocchio())
    from nabi_estimation.core.ekf import EkfConfig, noise_model
    overrides = json.loads(args.ekf_config) if args.ekf_config else {}
    unknown = sorted(set(overrides) - set(EkfConfig.__dataclass_fields__))
    if unknown:
        parser.error(f"--ekf-config: {unknown} are not EkfConfig fields")
    for key, value in overrides.items():   # (JSON has no tuples; EkfConfig checks the values)
        if isinstance(value, list):
            overrides[key] = tuple(value)
    base = TRUTH_PRIORS if args.noise_model == "simulator" else {}
    ekf_config = noise_model(args.noise_model, **{**base, **overrides})
    table = scenarios(args.quick)
    names = args.scenarios.split(",") if args.scenarios else list(table)
    unknown = [n for n in names if n not in table]
    if unknown:
        parser.error(f"unknown scenario(s) {unknown}; choose from {list(table)}")
    missing = controller_available()
    n_seeds = args.seeds or (1 if args.quick else 3)
    results, notes = [], []
    timing_log = None
    t_start = time.perf_counter()
    for name in names:
        if name in ("pronk", "jump", "walk") and missing:
            notes.append(f"{name}: skipped, gait controller not importable ({missing})")
            continue
        for seed in range(n_seeds):
            scenario = table[name]()
            t0 = time.perf_counter()
            try:
                log = record(scenario, seed=seed, kinematics=kin)
            except Exception as exc:   # a plug-in gait that breaks must not hide the rest
                notes.append(f"{name} seed {seed}: simulation failed ({type(exc).__name__}: "
                             f"{exc})")
                continue
            if name == "sway_squat" and timing_log is None:
                timing_log = log
            if log.fault:
                notes.append(f"{name} seed {seed}: the controller faulted ({log.fault}); "
                             "numbers cover the whole run, fall included")
            source = args.contacts
            if source == "gait" and log.gait_contact[0] is None:
                source = "detector"
            rec = replay(log, estimators=tuple(args.estimators.split(",")), contact_source=source,
                         kinematics=kin, ekf_config=ekf_config)
            used, true = rec.used_contact, rec.true_contact
            contact = {"contact_agreement": float(np.mean(used == true)),
                       # a foot taken as standing while in the air corrupts the update; a
                       # standing foot taken as in the air only loses its information
                       "false_contact_frac": float(np.mean(used & ~true)),
                       "missed_contact_frac": float(np.mean(~used & true))}
            for est in rec.estimates:
                m = metrics(rec, est)
                m.update(scenario=name, seed=seed, estimator=est, contacts=source,
                         duration_s=scenario.duration_s, fault=log.fault, **contact)
                results.append(m)
            print(f"# {name} seed {seed}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)

    if timing_log is None:
        timing_log = record(SwaySquatScenario(duration_s=2.0), seed=0, kinematics=kin)
    from nabi_estimation.core.invariant_ekf import InvariantEkf

    jitter_s = args.stamp_jitter_us * 1e-6
    timing = isolated_step_timing(timing_log, kin)
    timing_inv = isolated_step_timing(timing_log, kin, cls=InvariantEkf)
    timing_jit = isolated_step_timing(timing_log, kin, stamp_jitter_s=jitter_s)
    timing_inv_jit = isolated_step_timing(timing_log, kin, cls=InvariantEkf, stamp_jitter_s=jitter_s)
    for label, t in (("EKF", timing), ("invariant EKF", timing_inv),
                     (f"EKF, stamps +-{args.stamp_jitter_us:g} us", timing_jit),
                     (f"invariant EKF, stamps +-{args.stamp_jitter_us:g} us", timing_inv_jit)):
        print(f"{label} step alone (prediction + both foot updates + both ground heights, "
              f"{t['samples']} samples of sway_squat, best of 3): median {t['median_us']:.0f} us, p99 "
              f"{t['p99_us']:.0f} us, CPU median {t['cpu_median_us']:.0f} us")
    print()
    print("| scenario | seed | estimator | contacts | vel RMSE xy [m/s] | final err xy [m] | "
          "distance [m] | drift [% dist] | step median [us] | both-feet step median [us] | "
          "step p99 [us] | step CPU median [us] | resets | false / missed contacts |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for m in results:
        drift = "n/a" if math.isnan(m["drift_pct"]) else f"{m['drift_pct']:.1f}"
        print(f"| {m['scenario']} | {m['seed']} | {m['estimator']} | {m['contacts']} | "
              f"{m['vel_rmse_xy_m_s']:.4f} | {m['final_pos_err_xy_m']:.4f} | "
              f"{m['distance_xy_m']:.3f} | {drift} | {m['step_us_median']:.0f} | "
              f"{m['stance_step_us_median']:.0f} | {m['step_us_p99']:.0f} | "
              f"{m['step_cpu_us_median']:.0f} | {m['resets']} | "
              f"{m['false_contact_frac']:.3f} / {m['missed_contact_frac']:.3f} |")
    print("\nEvery axis (x, y, yaw: drift from the start; z, roll, pitch: absolute; NEES: share of 1 s "
          "windows inside the 95 % bounds, and the run's mean NEES):\n")
    print("| scenario | seed | estimator | z err max / final [m] | x / y drift final [m] | roll / pitch err "
          "max [rad] | yaw drift max [rad] | v rmse x / y / z [m/s] | NEES position | NEES velocity | "
          "NEES attitude |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")

    def nees_cell(m, block):
        n = m.get(f"nees_{block}")
        return "n/a" if n is None else f"{100 * n['windows_inside']:.0f} % ({n['mean']:.2f})"
    for m in results:
        print(f"| {m['scenario']} | {m['seed']} | {m['estimator']} | {m['z_err_max_m']:.3f} / "
              f"{m['z_err_final_m']:+.3f} | {m['x_err_final_m']:+.3f} / {m['y_err_final_m']:+.3f} | "
              f"{m['roll_err_max_rad']:.4f} / {m['pitch_err_max_rad']:.4f} | {m['yaw_err_max_rad']:.4f} | "
              f"{m['vx_rmse_m_s']:.4f} / {m['vy_rmse_m_s']:.4f} / {m['vz_rmse_m_s']:.4f} | "
              f"{nees_cell(m, 'position')} | {nees_cell(m, 'velocity')} | {nees_cell(m, 'attitude')} |")
    print("\n| scenario | estimator | runs | vel RMSE xy mean [m/s] | drift mean [% dist] | "
          "distance mean [m] | both-feet step median [us] | resets |")
    print("|---|---|---|---|---|---|---|---|")
    groups = {}
    for m in results:
        groups.setdefault((m["scenario"], m["estimator"]), []).append(m)
    summary_rows = []
    for (scen, est), ms in groups.items():
        row = {"scenario": scen, "estimator": est, "runs": len(ms),
               "vel_rmse_xy_m_s": float(np.mean([m["vel_rmse_xy_m_s"] for m in ms])),
               "drift_pct": float(np.mean([m["drift_pct"] for m in ms])),
               "distance_xy_m": float(np.mean([m["distance_xy_m"] for m in ms])),
               "stance_step_us_median": float(np.median([m["stance_step_us_median"]
                                                         for m in ms])),
               "resets": int(sum(m["resets"] for m in ms))}
        summary_rows.append(row)
        print(f"| {scen} | {est} | {row['runs']} | {row['vel_rmse_xy_m_s']:.4f} | "
              f"{row['drift_pct']:.2f} | {row['distance_xy_m']:.2f} | "
              f"{row['stance_step_us_median']:.0f} | {row['resets']} |")
    for note in notes:
        print(f"\n- {note}")
    ekf_steps = [m["step_us_median"] for m in results if m["estimator"] == "ekf"]
    summary = {"python": platform.python_version(), "machine": platform.machine(),
               "wall_s": time.perf_counter() - t_start, "quick": args.quick,
               "noise_model": args.noise_model, "ekf_config": overrides,
               "control_period_s": CONTROL_PERIOD_S,
               "ekf_step_alone": timing, "invariant_ekf_step_alone": timing_inv,
               "ekf_step_alone_jittered_stamps": timing_jit,
               "invariant_ekf_step_alone_jittered_stamps": timing_inv_jit,
               "stamp_jitter_us": args.stamp_jitter_us,
               "ekf_step_us_median_of_runs": float(np.median(ekf_steps)) if ekf_steps else None,
               "summary": summary_rows, "results": results, "notes": notes}
    text = json.dumps(summary, indent=2)
    print("\n" + text)
    if args.json:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
