"""`scripts/nabi report BAG`: summary metrics of a recorded run, as a dict (JSON) and as text.

Sections: the bag; loop rates of every topic; deadline accounting of every node loop that owns a
period (the last `loop_*` figures each node put on `diagnostics`: nabi_model.realtime.LoopStats);
jump apex heights (ground truth, flight phases
from the true contacts); velocity tracking against the command in use (GaitState.cmd_vel, else
cmd_vel / cmd_vel_stamped); falls; the mechanical cost of transport (eq 6.1); the estimator's
velocity error against ground truth. A section whose data is not in the bag says why instead.
The formulas are in `metrics`. No ROS import.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nabi_bringup.analysis import metrics
from nabi_bringup.analysis.bag import (Bag, CommandSeries, GaitSeries, command_series, contact_series,
                                       gait_series, joint_series, odom_series)

ROBOT_MASS_FALLBACK_KG = 11.0  # dissertation Table 3.1
# stamped by every node's wall clock whatever the graph's clock: not part of the run's time span
WALL_CLOCK_TYPES = ("rcl_interfaces/msg/Log", "rcl_interfaces/msg/ParameterEvent")


@dataclass(frozen=True)
class ReportOptions:
    min_height_m: float = 0.25    # a base lower than this has fallen (stand 0.75 m, pronk stance 0.54 m)
    max_tilt_rad: float = 0.8     # roll or pitch past this has fallen
    min_flight_s: float = 0.02    # shorter airborne spells are bounces, not flights
    min_rise_m: float = 0.02      # without contacts: smallest rise that counts as a jump
    settle_s: float = 1.0         # tracking: time left out after each change of command
    mass_kg: float | None = None  # None: the total mass of the robot model

    def __post_init__(self):
        for key in ("min_height_m", "max_tilt_rad", "min_flight_s", "min_rise_m", "settle_s"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{key} must be a finite number >= 0, got {value}")
        if self.mass_kg is not None and not (math.isfinite(self.mass_kg) and self.mass_kg > 0):
            raise ValueError(f"mass_kg must be positive, got {self.mass_kg}")


def robot_mass_kg() -> tuple[float, str]:
    """Total mass of the robot model (nabi2.xml through MuJoCo), else the dissertation's 11 kg."""
    try:
        from nabi_model import model
        return float(model.load_mujoco().body_mass.sum()), "robot model nabi2.xml"
    except Exception:  # noqa: BLE001 - no model here: the documented figure, said in the report
        return ROBOT_MASS_FALLBACK_KG, "dissertation Table 3.1 (robot model not found)"


def build_report(bag: Bag, options: ReportOptions = ReportOptions()) -> dict:
    data = bag.read(["joint_states", "sim/ground_truth", "sim/contacts", "contacts", "gait/state",
                     "cmd_vel", "cmd_vel_stamped", "odom", "diagnostics"])
    joints = joint_series(data["joint_states"])
    truth = odom_series(data["sim/ground_truth"])
    true_contacts = contact_series(data["sim/contacts"])
    est_contacts = contact_series(data["contacts"])
    gait = gait_series(data["gait/state"])
    odom = odom_series(data["odom"])
    clock = bag.clock_map()
    report: dict = {"bag": {"path": str(bag.path), "files": [f.name for f in bag.files],
                            "namespace": bag.namespace or "/",
                            "messages": int(sum(bag.counts.values())), "topics": len(bag.types)}}
    stamped = [t.stamp_s[np.isfinite(t.stamp_s)] for t in bag.times.values()
               if t.stamp_s is not None and t.type_name not in WALL_CLOCK_TYPES]
    stamped = [s[s > 0] for s in stamped if len(s)]
    if stamped and any(len(s) for s in stamped):
        report["bag"]["stamp_span_s"] = [float(min(s.min() for s in stamped if len(s))),
                                         float(max(s.max() for s in stamped if len(s)))]
    report["loop_rates"] = {name: {"type": times.type_name, **metrics.loop_rate(times.log_ns, times.stamp_s)}
                            for name, times in sorted(bag.times.items())}
    report["deadlines"] = deadline_figures(data["diagnostics"])

    # jumps
    contacts = true_contacts or est_contacts
    if truth is None:
        report["jumps"] = {"missing": "no sim/ground_truth in the bag"}
        apexes = []
    else:
        flights = (metrics.flight_intervals(contacts.t_s, contacts.in_contact, options.min_flight_s)
                   if contacts is not None else None)
        apexes = metrics.jump_apexes(truth.t_s, truth.p_m, flights, options.min_rise_m)
        rises = [a.rise_m for a in apexes]
        report["jumps"] = {
            "method": ("flight phases from " + ("sim/contacts" if true_contacts else "contacts")
                       if contacts is not None else f"local maxima rising >= {options.min_rise_m} m (no contacts)"),
            "count": len(apexes),
            "mean_apex_height_m": float(np.mean([a.height_m for a in apexes])) if apexes else None,
            "mean_rise_m": float(np.mean(rises)) if rises else None,
            "max_rise_m": float(np.max(rises)) if rises else None,
            "apexes": metrics.as_dict(apexes)}

    # velocity tracking
    command = None
    source = ""
    if gait is not None:
        command, source = command_from_gait(gait), "gait/state cmd_vel (in use, after clamping)"
    else:
        for topic in ("cmd_vel_stamped", "cmd_vel"):
            command = command_series(data[topic], clock)
            if command is not None:
                source = topic
                break
    if truth is None or command is None:
        report["tracking"] = {"missing": "no sim/ground_truth in the bag" if truth is None
                              else "no velocity command (gait/state, cmd_vel, cmd_vel_stamped) in the bag"}
    else:
        forward, yaw_rate = metrics.heading_frame_velocity(truth.q_xyzw, truth.v_B_m_s, truth.w_B_rad_s)
        report["tracking"] = {"command_source": source, **metrics.tracking_error(
            command.t_s, command.linear_x_m_s, command.angular_z_rad_s, truth.t_s, forward, yaw_rate,
            options.settle_s)}

    # falls
    if truth is None:
        report["falls"] = {"missing": "no sim/ground_truth in the bag"}
    else:
        sitting = None
        if gait is not None:
            sitting = metrics.hold(gait.t_s, np.array([g == "sit" for g in gait.gait], dtype=float),
                                   truth.t_s) == 1.0
        found, fallen_at_end = metrics.falls(truth.t_s, truth.p_m, truth.q_xyzw, options.min_height_m,
                                             options.max_tilt_rad, sitting)
        report["falls"] = {"count": len(found), "fallen_at_end": fallen_at_end,
                           "min_height_m": options.min_height_m, "max_tilt_rad": options.max_tilt_rad,
                           "events": metrics.as_dict(found)}

    # cost of transport
    if joints is None or truth is None:
        report["cost_of_transport"] = {"missing": "needs joint_states and sim/ground_truth"}
    else:
        mass, mass_source = (options.mass_kg, "given") if options.mass_kg else robot_mass_kg()
        report["cost_of_transport"] = {"mass_source": mass_source, **metrics.cost_of_transport(
            joints.t_s, joints.velocity_rad_s, joints.effort_nm, truth.t_s, truth.p_m, mass, apexes)}

    # estimator
    if odom is None or truth is None:
        report["estimate"] = {"missing": "no odom in the bag (estimator not running)" if odom is None
                              else "no sim/ground_truth in the bag"}
    else:
        errors = metrics.estimate_errors(odom.t_s, odom.p_m, odom.q_xyzw, odom.v_B_m_s, truth.t_s, truth.p_m,
                                         truth.q_xyzw, truth.v_B_m_s)
        report["estimate"] = {"samples": errors["samples"] if errors else 0,
                              "velocity_rms_m_s": errors["velocity_rms_B_m_s"] if errors else None,
                              "errors": errors,
                              "contacts_topic": "contacts" if est_contacts is not None else None}
    return report


LOOP_KEYS = ("loop_period_ms", "loop_ticks", "loop_overruns", "loop_overrun_pct", "loop_longest_gap_ms",
             "loop_longest_gap_end_s",
             "loop_ticks_per_wall_s", "loop_busy_ms_p50", "loop_busy_ms_p99", "loop_busy_ms_max",
             "loop_latency_count", "loop_latency_ms_p50", "loop_latency_ms_p99",
             "loop_latency_ms_max")
EXTRA_KEYS = ("unanswered_steps", "clock_slips", "slipped_s", "clock_mode", "realtime", "gc_collections",
              "gc_longest_ms", "imu_age_ms_p50", "imu_age_ms_p99", "imu_age_ms_max")


def deadline_figures(diagnostics) -> dict:
    """Per diagnostics status name that carries loop_* keys: its last figures (whole-run
    counters and percentiles, so the last message sums up the run). Numbers as floats."""
    out: dict = {}
    for _, msg in diagnostics:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if "loop_ticks" not in values:
                continue
            figures = {}
            for key in LOOP_KEYS + EXTRA_KEYS:
                if key not in values:
                    continue
                try:
                    figures[key] = float(values[key]) if key not in ("clock_mode", "realtime") else values[key]
                except ValueError:
                    figures[key] = None
            out[status.name] = figures
    return out


def command_from_gait(gait: GaitSeries) -> CommandSeries:
    """The command the gait controller had in use (after clamping and staleness checks)."""
    return CommandSeries(gait.t_s, gait.cmd[:, 0], gait.cmd[:, 1])


def _fmt(value, unit: str = "", digits: int = 3) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.{digits}f}{(' ' + unit) if unit else ''}"
    return f"{value}{(' ' + unit) if unit else ''}"


def format_text(report: dict) -> str:
    lines = []
    b = report["bag"]
    lines.append(f"bag {b['path']}: {b['messages']} messages on {b['topics']} topics, namespace {b['namespace']}")
    if "stamp_span_s" in b:
        lines.append(f"  header stamps from {b['stamp_span_s'][0]:.3f} s to {b['stamp_span_s'][1]:.3f} s")
    lines.append("loop rates (messages per second of stamp time / of receive time):")
    for name, r in report["loop_rates"].items():
        stamp = _fmt(r.get("stamp_rate_hz"), "Hz", 1)
        gap = _fmt(r.get("stamp_max_gap_s", r.get("receive_max_gap_s")), "s", 4)
        lines.append(f"  {name:32s} {r['count']:8d} msgs  {stamp:>11s} / {_fmt(r.get('receive_rate_hz'), 'Hz', 1):>11s}"
                     f"  max gap {gap}")

    if report.get("deadlines"):
        lines.append("loop deadlines (wall clock, whole run; overrun: a tick 1.5 periods after the last):")
        for name, d in report["deadlines"].items():
            lines.append(f"  {name}: period {_fmt(d.get('loop_period_ms'), 'ms')}, "
                         f"{_fmt(d.get('loop_ticks'), '', 0)} ticks, "
                         f"{_fmt(d.get('loop_ticks_per_wall_s'), '/s', 1)}, "
                         f"overruns {_fmt(d.get('loop_overruns'), '', 0)} "
                         f"({_fmt(d.get('loop_overrun_pct'), '%')}), "
                         f"longest gap {_fmt(d.get('loop_longest_gap_ms'), 'ms')}; "
                         f"busy p50 {_fmt(d.get('loop_busy_ms_p50'), 'ms')}, "
                         f"p99 {_fmt(d.get('loop_busy_ms_p99'), 'ms')}, "
                         f"max {_fmt(d.get('loop_busy_ms_max'), 'ms')}")
            lines.append(f"    latency p50 {_fmt(d.get('loop_latency_ms_p50'), 'ms')}, "
                         f"p99 {_fmt(d.get('loop_latency_ms_p99'), 'ms')}, "
                         f"max {_fmt(d.get('loop_latency_ms_max'), 'ms')} "
                         f"over {_fmt(d.get('loop_latency_count'), '', 0)}"
                         + (f"; unanswered steps {_fmt(d['unanswered_steps'], '', 0)}"
                            if "unanswered_steps" in d else "")
                         + (f"; clock slipped {_fmt(d['clock_slips'], '', 0)} times, {_fmt(d.get('slipped_s'), 's')}"
                            if d.get("clock_slips") else "")
                         + (f"; {d['realtime']}" if d.get("realtime") else ""))
    else:
        lines.append("loop deadlines: not available: no diagnostics with loop_* figures in the bag")

    def section(title, body):
        lines.append(f"{title}:")
        if "missing" in body:
            lines.append(f"  not available: {body['missing']}")
            return False
        return True

    j = report["jumps"]
    if section("jumps", j):
        lines.append(f"  {j['count']} apexes ({j['method']}); mean apex height {_fmt(j['mean_apex_height_m'], 'm')}, "
                     f"mean rise {_fmt(j['mean_rise_m'], 'm')}, highest rise {_fmt(j['max_rise_m'], 'm')}")
    t = report["tracking"]
    if section("velocity tracking", t):
        lines.append(f"  against {t['command_source']} over {_fmt(t.get('span_s'), 's', 2)} "
                     f"(mean command {_fmt(t.get('mean_command_linear_x_m_s'), 'm/s')})")
        for key, unit in (("linear_x_m_s", "m/s"), ("angular_z_rad_s", "rad/s")):
            for prefix in ("", "settled_"):
                s = t.get(prefix + key)
                label = ("settled " if prefix else "") + key.split("_")[0] + "." + key.split("_")[1]
                lines.append(f"  {label:20s} rms {_fmt(s and s['rms'], unit)}  mean {_fmt(s and s['mean'], unit)}"
                             f"  max |e| {_fmt(s and s['max_abs'], unit)}")
        if len(t.get("segments", [])) > 1:
            lines.append(f"  per command segment (settled: from {t['settle_s']:g} s after each change):")
            for g in t["segments"]:
                ev, ew = g["linear_x_m_s"], g["angular_z_rad_s"]
                lines.append(f"    {g['t_start_s']:8.2f}-{g['t_end_s']:8.2f} s  "
                             f"command {g['command_linear_x_m_s']:+.3f} m/s "
                             f"{g['command_angular_z_rad_s']:+.3f} rad/s: mean {_fmt(g['mean_linear_x_m_s'], 'm/s')} "
                             f"{_fmt(g['mean_angular_z_rad_s'], 'rad/s')}; error rms {_fmt(ev and ev['rms'], 'm/s')} "
                             f"{_fmt(ew and ew['rms'], 'rad/s')}")
    f = report["falls"]
    if section("falls", f):
        lines.append(f"  {f['count']} falls (base below {f['min_height_m']} m or roll/pitch past "
                     f"{f['max_tilt_rad']} rad); fallen at the end: {'yes' if f['fallen_at_end'] else 'no'}")
        for e in f["events"]:
            lines.append(f"    at {e['t_s']:.3f} s: {e['reason']}")
    c = report["cost_of_transport"]
    if section("mechanical cost of transport (eq 6.1)", c):
        lines.append(f"  M = {c['mass_kg']:.2f} kg ({c['mass_source']}); energy integral |tau.theta_dot| dt = "
                     f"{c['energy_j']:.2f} J over {c['span_s']:.2f} s, distance {c['distance_m']:.3f} m")
        lines.append(f"  CoT over the run {_fmt(c['cot'])}; per step (apex to apex): {len(c['steps'])} steps, "
                     f"mean {_fmt(c['mean_step_cot'])}"
                     + ("" if c["cot"] is not None else " (distance under 0.05 m: CoT undefined)"))
    e = report["estimate"]
    if section("estimator", e):
        v = e["velocity_rms_m_s"]
        lines.append(f"  velocity rms error (base frame) x {_fmt(v and v[0], 'm/s')}, y {_fmt(v and v[1], 'm/s')}, "
                     f"z {_fmt(v and v[2], 'm/s')} over {e['samples']} samples")
        x = e.get("errors")
        if x:
            lines.append(f"  height error (absolute) final {x['z_error_final_m']:+.3f} m, max |.| "
                         f"{x['z_error_max_abs_m']:.3f} m, rms {x['z_error_rms_m']:.3f} m; horizontal drift "
                         f"{x['drift_xy_m']:.3f} m over a {x['path_xy_m']:.2f} m path"
                         + (f" ({x['drift_pct_of_path']:.1f} %)" if x["drift_pct_of_path"] is not None else ""))
            lines.append(f"  roll / pitch error max |.| {x['roll_error_max_abs_rad']:.3f} / "
                         f"{x['pitch_error_max_abs_rad']:.3f} rad; yaw drift (unobservable) max |.| "
                         f"{x['yaw_error_max_abs_rad']:.3f} rad")
    return "\n".join(lines)
