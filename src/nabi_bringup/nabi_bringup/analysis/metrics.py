"""Summary metrics of a run, from time series (numpy arrays). No ROS, no files.

- Jump apexes: the highest base height of each flight phase (every foot off the ground for at
  least `min_flight_s`) that rises at least `min_rise_m` above the height at liftoff; without
  contact data, local maxima of the base height that rise that much above the preceding minimum.
- Velocity tracking: the commanded forward speed and yaw rate (held between command messages)
  against the true ones in the heading frame (the world frame turned by the base's yaw, so pitch
  oscillation of the body does not count as speed), v_H = R_z(psi)^T R_WB v_B.
- Falls: entering a state where the base is lower than `min_height_m` or rolled or pitched past
  `max_tilt_rad` (a run that starts fallen has fallen once only if it got up first).
- Mechanical cost of transport, dissertation eq 6.1:
      J_CoT = integral over the run of |tau . theta_dot| / (M g x) dt
  with tau the joint torques (joint_states effort), theta_dot the joint rates (joint_states
  velocity), M the robot mass, g gravity and x the distance travelled. As in the dissertation,
  the absolute value is taken of the total mechanical power (the dot product over the joints),
  not joint by joint; a step runs from one flight apex to the next (section 6.2.1), which gives
  the per-step values.
- Estimate errors: odom against sim/ground_truth at the truth's instants (odom interpolated,
  its attitude as the nearest sample). The odom frame is the world's in the simulator (the
  estimator starts at x = y = 0 with the ground at z = 0, as the robot stands there), so the
  height error is absolute; x, y and yaw are unobservable from these sensors and reported as
  drift from their error at the first instant.
- Loop rates of each topic: messages per second of header-stamp time (and of receive time),
  period percentiles and the largest gap.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from nabi_model.rotation import quats_xyzw_to_matrices, quats_xyzw_to_roll_pitch_yaw

G_M_S2 = 9.80665


# --- orientation helpers -------------------------------------------------------------------

def heading_frame_velocity(q_xyzw: np.ndarray, v_B: np.ndarray, w_B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward speed [m/s] in the heading frame and yaw rate [rad/s] (world z), each (N,)."""
    R = quats_xyzw_to_matrices(q_xyzw)
    v_W = np.einsum("nij,nj->ni", R, v_B)
    w_W = np.einsum("nij,nj->ni", R, w_B)
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    forward = np.cos(yaw) * v_W[:, 0] + np.sin(yaw) * v_W[:, 1]
    return forward, w_W[:, 2]


# --- jumps ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Apex:
    t_s: float
    height_m: float          # base height at the apex (world z)
    rise_m: float            # above the base height at liftoff (or the preceding minimum)
    x_m: float
    y_m: float


def flight_intervals(t_s: np.ndarray, in_contact: np.ndarray, min_flight_s: float = 0.02) -> list[tuple[float, float]]:
    """Intervals where no foot touches the ground, lasting at least min_flight_s, that began and
    ended inside the record: a flight the record starts or stops in is left out (its apex may
    lie outside the record, and a hop cut on its way up would read as a low one)."""
    airborne = ~np.asarray(in_contact, dtype=bool).any(axis=1)
    out = []
    edges = np.flatnonzero(np.diff(np.concatenate(([0], airborne.astype(int), [0]))))
    for start, stop in zip(edges[::2], edges[1::2]):
        if start == 0 or stop >= len(t_s):
            continue
        t0, t1 = t_s[start], t_s[stop]
        if t1 - t0 >= min_flight_s:
            out.append((float(t0), float(t1)))
    return out


def jump_apexes(t_s: np.ndarray, p_m: np.ndarray, flights: list[tuple[float, float]] | None,
                min_rise_m: float = 0.02) -> list[Apex]:
    """Apexes of the base height p_m[:, 2] over t_s; one per flight phase when flights are known
    (a flight the height record does not cover whole is left out)."""
    z = p_m[:, 2]
    apexes = []
    if flights is not None:
        for t0, t1 in flights:
            inside = np.flatnonzero((t_s >= t0) & (t_s <= t1))
            if inside.size == 0 or t_s[0] > t0 or t_s[-1] < t1:
                continue  # the height record does not cover the whole flight
            k = inside[np.argmax(z[inside])]
            z_liftoff = z[max(inside[0] - 1, 0)]  # the last sample on the ground
            if z[k] - z_liftoff >= min_rise_m:  # a body lying on the ground has its feet up too
                apexes.append(Apex(float(t_s[k]), float(z[k]), float(z[k] - z_liftoff),
                                   float(p_m[k, 0]), float(p_m[k, 1])))
        return apexes
    # no contact information: local maxima that rise enough above the preceding minimum
    low = z[0] if len(z) else 0.0
    for k in range(1, len(z) - 1):
        low = min(low, z[k])
        if z[k] >= z[k - 1] and z[k] > z[k + 1] and z[k] - low >= min_rise_m:
            apexes.append(Apex(float(t_s[k]), float(z[k]), float(z[k] - low), float(p_m[k, 0]), float(p_m[k, 1])))
            low = z[k]
    return apexes


# --- tracking ---------------------------------------------------------------------------------

def hold(t_cmd: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Zero-order hold of a command at times t (NaN before the first command)."""
    idx = np.searchsorted(t_cmd, t, side="right") - 1
    out = np.where(idx >= 0, values[np.clip(idx, 0, len(values) - 1)], np.nan)
    return out


def tracking_error(t_cmd: np.ndarray, vx_cmd: np.ndarray, wz_cmd: np.ndarray, t_s: np.ndarray,
                   forward_m_s: np.ndarray, yaw_rate_rad_s: np.ndarray, settle_s: float = 1.0) -> dict:
    """Error statistics of speed and yaw rate against the held command over the commanded span;
    `settled`: the same, leaving out settle_s after each change of command; `segments`: per span
    of one held command, the settled mean speed and yaw rate and their error statistics."""
    inside = (t_s >= t_cmd[0]) & (t_s <= t_cmd[-1])
    if not inside.any():
        return {"samples": 0}
    t = t_s[inside]
    e_v = forward_m_s[inside] - hold(t_cmd, vx_cmd, t)
    e_w = yaw_rate_rad_s[inside] - hold(t_cmd, wz_cmd, t)
    changes = t_cmd[1:][(np.diff(vx_cmd) != 0) | (np.diff(wz_cmd) != 0)]
    changes = np.concatenate(([t_cmd[0]], changes))
    since = t - changes[np.clip(np.searchsorted(changes, t, side="right") - 1, 0, None)]
    settled = since >= settle_s

    def stats(e):
        e = e[np.isfinite(e)]
        if e.size == 0:
            return None
        return {"rms": float(np.sqrt(np.mean(e ** 2))), "mean": float(np.mean(e)), "max_abs": float(np.max(np.abs(e)))}

    # per segment of one held command: the settled means of speed and yaw rate and their errors
    segment_of = np.clip(np.searchsorted(changes, t, side="right") - 1, 0, None)
    segments = []
    for k, start in enumerate(changes):
        rows = (segment_of == k) & settled
        mine = segment_of == k
        if not mine.any():
            continue
        end = float(changes[k + 1]) if k + 1 < len(changes) else float(t[-1])
        vx_k, wz_k = float(hold(t_cmd, vx_cmd, np.array([start]))[0]), float(hold(t_cmd, wz_cmd, np.array([start]))[0])
        segments.append({"t_start_s": float(start), "t_end_s": end, "command_linear_x_m_s": vx_k,
                         "command_angular_z_rad_s": wz_k, "settled_samples": int(rows.sum()),
                         "mean_linear_x_m_s": float(np.mean(forward_m_s[inside][rows])) if rows.any() else None,
                         "mean_angular_z_rad_s": float(np.mean(yaw_rate_rad_s[inside][rows])) if rows.any() else None,
                         "linear_x_m_s": stats(e_v[rows]), "angular_z_rad_s": stats(e_w[rows])})
    return {"samples": int(t.size), "span_s": float(t[-1] - t[0]),
            "mean_command_linear_x_m_s": float(np.mean(hold(t_cmd, vx_cmd, t))),
            "linear_x_m_s": stats(e_v), "angular_z_rad_s": stats(e_w),
            "settled_linear_x_m_s": stats(e_v[settled]), "settled_angular_z_rad_s": stats(e_w[settled]),
            "settle_s": settle_s, "segments": segments}


# --- falls ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Fall:
    t_s: float
    reason: str


def falls(t_s: np.ndarray, p_m: np.ndarray, q_xyzw: np.ndarray, min_height_m: float = 0.25,
          max_tilt_rad: float = 0.8, sitting: np.ndarray | None = None) -> tuple[list[Fall], bool]:
    """Falls (entries into the fallen state) and whether the run ends fallen.

    sitting: (N,) bool, where the height criterion does not apply (a deliberate sit)."""
    rpy = quats_xyzw_to_roll_pitch_yaw(q_xyzw)
    low = p_m[:, 2] < min_height_m
    if sitting is not None:
        low &= ~sitting
    tilted = (np.abs(rpy[:, 0]) > max_tilt_rad) | (np.abs(rpy[:, 1]) > max_tilt_rad)
    fallen = low | tilted
    out = []
    for k in np.flatnonzero(fallen[1:] & ~fallen[:-1]) + 1:
        why = []
        if low[k]:
            why.append(f"base height {p_m[k, 2]:.3f} m < {min_height_m} m")
        if tilted[k]:
            why.append(f"roll {rpy[k, 0]:+.2f} rad, pitch {rpy[k, 1]:+.2f} rad (limit {max_tilt_rad} rad)")
        out.append(Fall(float(t_s[k]), "; ".join(why)))
    return out, bool(len(fallen) and fallen[-1])


# --- energetics -------------------------------------------------------------------------------

def absolute_mechanical_energy_j(t_s: np.ndarray, velocity_rad_s: np.ndarray, effort_nm: np.ndarray) -> np.ndarray:
    """Cumulative integral of |tau . theta_dot| (the numerator of eq 6.1 times M g x), (N,) [J]."""
    power = np.abs(np.nansum(velocity_rad_s * effort_nm, axis=1))
    steps = 0.5 * (power[1:] + power[:-1]) * np.diff(t_s)
    return np.concatenate(([0.0], np.cumsum(steps)))


def cost_of_transport(t_s: np.ndarray, velocity_rad_s: np.ndarray, effort_nm: np.ndarray,
                      truth_t_s: np.ndarray, truth_p_m: np.ndarray, mass_kg: float,
                      apexes: list[Apex] | None = None, min_distance_m: float = 0.05) -> dict:
    """Eq 6.1 over the run and per step (apex to apex). CoT is None where the distance is under
    min_distance_m (in-place pronking travels no distance: its cost of transport is unbounded)."""
    if not (math.isfinite(mass_kg) and mass_kg > 0):
        raise ValueError(f"mass_kg must be positive, got {mass_kg}")
    energy = absolute_mechanical_energy_j(t_s, velocity_rad_s, effort_nm)

    def energy_between(t0, t1):
        return float(np.interp(t1, t_s, energy) - np.interp(t0, t_s, energy))

    def position(t):
        return np.array([np.interp(t, truth_t_s, truth_p_m[:, i]) for i in range(2)])

    t0, t1 = max(t_s[0], truth_t_s[0]), min(t_s[-1], truth_t_s[-1])
    distance = float(np.linalg.norm(position(t1) - position(t0))) if t1 > t0 else 0.0
    total = energy_between(t0, t1) if t1 > t0 else 0.0
    weight = mass_kg * G_M_S2
    result = {"equation": "6.1: J = integral |tau . theta_dot| / (M g x) dt",
              "mass_kg": mass_kg, "span_s": float(max(0.0, t1 - t0)), "energy_j": total,
              "distance_m": distance,
              "cot": total / (weight * distance) if distance >= min_distance_m else None,
              "steps": []}
    for a, b in zip(apexes or [], (apexes or [])[1:]):
        if a.t_s < t0 or b.t_s > t1:
            continue
        x_step = float(math.hypot(b.x_m - a.x_m, b.y_m - a.y_m))
        e = energy_between(a.t_s, b.t_s)
        result["steps"].append({"t0_s": a.t_s, "t1_s": b.t_s, "energy_j": e, "distance_m": x_step,
                                "cot": e / (weight * x_step) if x_step >= min_distance_m else None})
    per_step = [s["cot"] for s in result["steps"] if s["cot"] is not None]
    result["mean_step_cot"] = float(np.mean(per_step)) if per_step else None
    return result


# --- loop rates ---------------------------------------------------------------------------------

def estimate_errors(t_odom: np.ndarray, p_odom_m: np.ndarray, q_odom_xyzw: np.ndarray, v_odom_B_m_s: np.ndarray,
                    t_true: np.ndarray, p_true_m: np.ndarray, q_true_xyzw: np.ndarray,
                    v_true_B_m_s: np.ndarray) -> dict | None:
    """Every axis of an estimate against the truth (module docstring), over the truth's samples
    inside the estimate's span: position error x, y (drift), z (absolute): final, max |.|,
    RMS [m]; roll, pitch (absolute) and yaw (drift): max |.| and RMS [rad]; base-frame velocity
    RMS per axis [m/s]; the horizontal drift as a percentage of the path length. None when the
    spans do not overlap."""
    inside = (t_true >= t_odom[0]) & (t_true <= t_odom[-1])
    if inside.sum() < 2:
        return None
    t = t_true[inside]
    p = np.stack([np.interp(t, t_odom, p_odom_m[:, i]) for i in range(3)], axis=1)
    v = np.stack([np.interp(t, t_odom, v_odom_B_m_s[:, i]) for i in range(3)], axis=1)
    nearest = np.clip(np.searchsorted(t_odom, t), 0, len(t_odom) - 1)
    R_err = np.einsum("nji,njk->nik", quats_xyzw_to_matrices(q_odom_xyzw[nearest]),
                      quats_xyzw_to_matrices(q_true_xyzw[inside]))   # R_odom^T R_true
    rpy_est = quats_xyzw_to_roll_pitch_yaw(q_odom_xyzw[nearest])
    rpy_true = quats_xyzw_to_roll_pitch_yaw(q_true_xyzw[inside])
    d_rpy = np.angle(np.exp(1j * (rpy_est - rpy_true)))
    d_rpy[:, 2] -= d_rpy[0, 2]
    dp = p - p_true_m[inside]
    dp[:, :2] -= dp[0, :2]
    path_m = float(np.sum(np.linalg.norm(np.diff(p_true_m[inside, :2], axis=0), axis=1)))
    final_xy = float(np.linalg.norm(dp[-1, :2]))
    angle = np.arccos(np.clip((np.trace(R_err, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0))
    dv = v - v_true_B_m_s[inside]
    out = {"samples": int(inside.sum()), "span_s": float(t[-1] - t[0]), "path_xy_m": path_m,
           "drift_xy_m": final_xy, "drift_pct_of_path": 100.0 * final_xy / path_m if path_m > 0.05 else None,
           "attitude_error_max_rad": float(angle.max()),
           "velocity_rms_B_m_s": [float(x) for x in np.sqrt(np.mean(dv ** 2, axis=0))]}
    for i, axis in enumerate("xyz"):
        out[f"{axis}_error_final_m"] = float(dp[-1, i])
        out[f"{axis}_error_max_abs_m"] = float(np.abs(dp[:, i]).max())
        out[f"{axis}_error_rms_m"] = float(np.sqrt(np.mean(dp[:, i] ** 2)))
    for i, axis in enumerate(("roll", "pitch", "yaw")):
        out[f"{axis}_error_max_abs_rad"] = float(np.abs(d_rpy[:, i]).max())
        out[f"{axis}_error_rms_rad"] = float(np.sqrt(np.mean(d_rpy[:, i] ** 2)))
    return out


def loop_rate(log_ns: np.ndarray, stamp_s: np.ndarray | None) -> dict:
    """Rate and regularity of one topic; stamp-based figures where the messages carry stamps."""
    out = {"count": int(len(log_ns))}
    log_s = np.asarray(log_ns, dtype=np.int64) * 1e-9

    def describe(t, prefix):
        if len(t) < 2:
            return
        span = float(t[-1] - t[0])
        periods = np.diff(t)
        out[f"{prefix}_span_s"] = span
        out[f"{prefix}_rate_hz"] = (len(t) - 1) / span if span > 0 else None
        out[f"{prefix}_period_median_s"] = float(np.median(periods))
        out[f"{prefix}_period_p99_s"] = float(np.percentile(periods, 99))
        out[f"{prefix}_max_gap_s"] = float(periods.max())

    describe(log_s - log_s[0] if len(log_s) else log_s, "receive")
    if stamp_s is not None:
        stamps = np.asarray(stamp_s, dtype=float)
        stamps = stamps[np.isfinite(stamps) & (stamps != 0.0)]  # a zero stamp is an unset one
        out["stamp_out_of_order"] = int(np.sum(np.diff(stamps) < 0))
        describe(np.sort(stamps), "stamp")
    return out


def as_dict(items) -> list[dict]:
    return [asdict(i) for i in items]


def fit_circle(xy: np.ndarray) -> tuple[float, float, float, float]:
    """Least-squares circle through the points (Kasa's fit): centre x, y, radius, and the RMS of
    the points' distance from it."""
    x, y = xy[:, 0], xy[:, 1]
    a = np.column_stack((x, y, np.ones_like(x)))
    c, *_ = np.linalg.lstsq(a, x * x + y * y, rcond=None)
    cx, cy = 0.5 * c[0], 0.5 * c[1]
    r = math.sqrt(max(c[2] + cx * cx + cy * cy, 0.0))
    return cx, cy, r, float(np.sqrt(np.mean((np.hypot(x - cx, y - cy) - r) ** 2)))
