"""`scripts/nabi plot BAG`: PNG figures of a recorded run (matplotlib, no display needed).

- `estimate_vs_truth.png`: position and velocity of the estimate (`odom`) against ground truth
  (`sim/ground_truth`); positions in their own frames (odom, world), velocities of base_link in
  base_link for both.
- `knee.png`: like the dissertation's Fig 3.9, for each leg's knee: motor current
  (`actuator_status`), angle and rate (`joint_states`), with the gait controller's discrete
  events (`gait/state` last_event: LO liftoff, TD touchdown, NA nadir; the walk's TO timeout)
  as vertical lines and its continuous phases (FL flight, ST stance, TH thrust; the walk's SS
  single and DS double support) as shaded bands, the title naming those the window shows.
- `contacts.png`: foot contacts per leg, true (`sim/contacts`) and estimated (`contacts`), and
  the gait and its phase over time.
- `overview.png`: the whole run at a glance, without event lines: the gait, the base's height,
  roll and pitch, its forward speed and yaw rate against the command, both knees' angles.
- `path_xy.png`: the base's path seen from above (x, y; true and estimated), equal axes.

The two event figures (knee, contacts) show a window of a few gait cycles by default
(`default_window`: CYCLES cycles, liftoff to liftoff, from the middle of the run's cycles),
where liftoff, touchdown and nadir can be read off the traces; a run of 80 hops drawn whole
merges the event lines into a band. The others show the whole run. A window given to
`write_figures` (`nabi plot --from/--to`) applies to every figure.
A panel whose data is not in the bag says so in the figure instead of failing.
No ROS import.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")  # files only; must precede pyplot
import matplotlib.pyplot as plt  # noqa: E402

from nabi_bringup.analysis import metrics  # noqa: E402
from nabi_bringup.analysis.bag import (Bag, GaitSeries, contact_series, gait_series, joint_series,  # noqa: E402
                                       odom_series, status_series)
from nabi_model import rotation  # noqa: E402
from nabi_model.errors import NabiError  # noqa: E402
from nabi_model.names import LEG_NAMES  # noqa: E402
from nabi_model.stamps import stamp_s  # noqa: E402

ABBREVIATIONS = {"liftoff": "LO", "touchdown": "TD", "nadir": "NA", "timeout": "TO",
                 "flight": "FL", "stance": "ST", "thrust": "TH",
                 "single_support": "SS", "double_support": "DS", "standing": "SD"}
CYCLES = 3
"""Gait cycles (liftoff to liftoff: a hop, or a step of the walk) in the event figures' default window."""
PHASE_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink",
                 "tab:olive", "tab:cyan")


FIXED_PHASE_COLOURS = {"flight": "tab:blue", "stance": "tab:orange", "thrust": "tab:green",
                       "single_support": "tab:purple", "double_support": "tab:brown"}


def legend(gait: GaitSeries | None) -> str:
    """'LO liftoff, TD touchdown, ...; FL flight, ...': the abbreviations of the events, then of
    the phases, that gait (one window of it) shows."""
    if gait is None:
        return ""
    events = list(dict.fromkeys(name for t, name in gait_events(gait)
                                if gait.t_s[0] <= t <= gait.t_s[-1]))
    phases = list(dict.fromkeys(p for _, _, p in phase_intervals(gait)))
    return "; ".join(", ".join(f"{abbreviation(n)} {n.replace('_', ' ')}" for n in names)
                     for names in (events, phases) if names)


def abbreviation(name: str) -> str:
    return ABBREVIATIONS.get(name, name[:2].upper())


def no_data(ax, what: str) -> None:
    ax.text(0.5, 0.5, f"no data: {what}", ha="center", va="center", transform=ax.transAxes,
            fontsize=10, color="tab:red")
    ax.set_yticks([])   # (the x ticks stay: the figures' panels share their time axis)


def gait_events(gait: GaitSeries) -> list[tuple[float, str]]:
    """Each distinct (last_event, last_event_stamp) once, as (time, name)."""
    seen, out = set(), []
    for name, t in zip(gait.last_event, gait.last_event_t_s):
        if name and (name, t) not in seen:
            seen.add((name, t))
            out.append((float(t), name))
    return out


def default_window(gait: GaitSeries | None, cycles: int = CYCLES) -> tuple[float, float] | None:
    """`cycles` gait cycles from the middle of the run: from a little before a liftoff to a
    little after the liftoff `cycles` later (a tenth of the window's mean cycle either side).
    None (the whole run) when the run has fewer than cycles + 1 liftoffs."""
    if gait is None:
        return None
    lifts = sorted(t for t, name in gait_events(gait) if name == "liftoff")
    if len(lifts) < cycles + 1:
        return None
    k = max(0, (len(lifts) - cycles) // 2)
    t0, t1 = lifts[k], lifts[k + cycles]
    pad = 0.1 * (t1 - t0) / cycles
    return t0 - pad, t1 + pad


def within(series, window):
    """series (a dataclass of arrays over t_s, or None) cut to window (t0, t1); None stays None,
    and so does a window with nothing in it."""
    if series is None or window is None:
        return series
    keep = (series.t_s >= window[0]) & (series.t_s <= window[1])
    if not keep.any():
        return None
    fields = {}
    for name, value in vars(series).items():
        if isinstance(value, np.ndarray) and len(value) == len(keep):
            fields[name] = value[keep]
        elif isinstance(value, list) and len(value) == len(keep):
            fields[name] = [v for v, k in zip(value, keep) if k]
        else:
            fields[name] = value
    return type(series)(**fields)


def resolve_window(data: dict, window: tuple[float, float]) -> tuple[float, float]:
    """window with an open end (-inf, inf) closed at the data's first or last stamp; NabiError
    when no recorded stamp falls inside it."""
    stamps = [np.asarray([stamp_s(m.header.stamp) for _, m in msgs])
              for msgs in data.values() if msgs and hasattr(msgs[0][1], "header")]
    if not stamps:
        raise NabiError("the bag holds no stamped messages to window")
    t_min, t_max = min(float(t.min()) for t in stamps), max(float(t.max()) for t in stamps)
    t0, t1 = max(window[0], t_min), min(window[1], t_max)
    if not t0 < t1:
        raise NabiError(f"the window {window[0]:g} to {window[1]:g} s holds no data: the bag's "
                        f"stamps run from {t_min:.2f} to {t_max:.2f} s")
    return t0, t1


def window_note(window, default: bool) -> str:
    if window is None:
        return ""
    how = "a few cycles from the middle of the run; --from/--to for another" if default else "--from/--to"
    return f"\nt = {window[0]:.2f} to {window[1]:.2f} s ({how}; overview.png for the whole run)"


def phase_intervals(gait: GaitSeries) -> list[tuple[float, float, str]]:
    """Spans of constant phase, (start, end, phase)."""
    out = []
    start = 0
    for k in range(1, len(gait.phase) + 1):
        if k == len(gait.phase) or gait.phase[k] != gait.phase[start]:
            end = gait.t_s[k] if k < len(gait.phase) else gait.t_s[-1]
            if gait.phase[start]:
                out.append((float(gait.t_s[start]), float(end), gait.phase[start]))
            start = k
    return out


def mark_gait(ax, gait: GaitSeries | None, label: bool) -> None:
    if gait is None:
        return
    colours = dict(FIXED_PHASE_COLOURS)  # the same colour for a phase in every window
    for t0, t1, phase in phase_intervals(gait):
        colour = colours.setdefault(phase, PHASE_COLOURS[len(colours) % len(PHASE_COLOURS)])
        ax.axvspan(t0, t1, color=colour, alpha=0.12, lw=0)
        if label:
            ax.text(0.5 * (t0 + t1), 0.98, abbreviation(phase), transform=ax.get_xaxis_transform(),
                    ha="center", va="top", fontsize=7, clip_on=True)
    for t, name in gait_events(gait):
        if not gait.t_s[0] <= t <= gait.t_s[-1]:
            continue   # an event from before the window, still the newest in its first rows
        ax.axvline(t, color="k", lw=0.6, ls="--")
        if label:
            ax.text(t, 0.02, abbreviation(name), transform=ax.get_xaxis_transform(), rotation=90,
                    fontsize=7, ha="right", va="bottom")


def estimate_figure(bag: Bag, data: dict, window=None) -> plt.Figure:
    truth = within(odom_series(data["sim/ground_truth"]), window)
    odom = within(odom_series(data["odom"]), window)
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    fig.suptitle("estimate (odom) vs ground truth (sim/ground_truth)" + window_note(window, False))
    for col, (attr, unit, title) in enumerate((("p_m", "m", "position"), ("v_B_m_s", "m/s", "velocity (base_link)"))):
        for row, axis in enumerate("xyz"):
            ax = axes[row, col]
            if truth is None and odom is None:
                no_data(ax, "neither odom nor sim/ground_truth in the bag")
                continue
            if truth is not None:
                ax.plot(truth.t_s, getattr(truth, attr)[:, row],
                        label="ground truth (world)" if col == 0 else "ground truth")
            if odom is not None:
                ax.plot(odom.t_s, getattr(odom, attr)[:, row], label="estimate (odom)" if col == 0 else "estimate")
            else:
                ax.text(0.5, 0.9, "no odom in the bag (estimator not running)", transform=ax.transAxes,
                        ha="center", fontsize=8, color="tab:red")
            ax.set_ylabel(f"{title} {axis} [{unit}]")
            ax.grid(alpha=0.3)
            if row == 0:
                ax.legend(fontsize=7, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def event_window(data: dict, window):
    """The window of an event figure: the one given, else `default_window` of the run's gait."""
    if window is not None:
        return window, False
    return default_window(gait_series(data["gait/state"])), True


def knee_figure(bag: Bag, data: dict, window=None) -> plt.Figure:
    window, default = event_window(data, window)
    joints = within(joint_series(data["joint_states"]), window)
    status = within(status_series(data["actuator_status"]), window)
    gait = within(gait_series(data["gait/state"]), window)
    fig, axes = plt.subplots(3, len(LEG_NAMES), figsize=(12, 8), sharex=True, squeeze=False)
    note = "" if gait is not None else " (no gait/state in the bag: events and phases not marked)"
    marks = legend(gait)
    fig.suptitle("knee actuators: current, angle, rate" + (f"; {marks}" if marks else "") + note
                 + window_note(window, default), fontsize=10)
    for col, leg in enumerate(LEG_NAMES):  # both legs, one code path
        joint = f"{leg}_knee"
        rows = (("current [A]", status, "current_a", "actuator_status"),
                ("angle [rad]", joints, "position_rad", "joint_states"),
                ("rate [rad/s]", joints, "velocity_rad_s", "joint_states"))
        for row, (label, series, attr, topic) in enumerate(rows):
            ax = axes[row, col]
            if series is None or joint not in series.names:
                no_data(ax, f"{topic} ({joint}) not in the bag")
                continue
            ax.plot(series.t_s, getattr(series, attr)[:, series.names.index(joint)], lw=0.8)
            mark_gait(ax, gait, label=row == 0)
            if window is not None:
                ax.set_xlim(*window)
            ax.set_ylabel(f"{joint} {label}")
            ax.grid(alpha=0.3)
        axes[-1, col].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def contacts_figure(bag: Bag, data: dict, window=None) -> plt.Figure:
    window, default = event_window(data, window)
    true_c = within(contact_series(data["sim/contacts"]), window)
    est_c = within(contact_series(data["contacts"]), window)
    gait = within(gait_series(data["gait/state"]), window)
    fig, axes = plt.subplots(len(LEG_NAMES) + 1, 1, figsize=(11, 7), sharex=True)
    fig.suptitle("foot contacts and gait phases" + window_note(window, default))
    for row, leg in enumerate(LEG_NAMES):
        ax = axes[row]
        drawn = False
        for series, label, offset in ((true_c, "true (sim/contacts)", 0.0), (est_c, "estimated (contacts)", 0.05)):
            if series is not None and leg in series.names:
                ax.step(series.t_s, series.in_contact[:, series.names.index(leg)] + offset, where="post", label=label)
                drawn = True
        if not drawn:
            no_data(ax, f"no contact topic (sim/contacts, contacts) with foot {leg}")
            continue
        mark_gait(ax, gait, label=False)
        ax.set_yticks([0, 1], ["air", "ground"])
        ax.set_ylabel(f"{leg} foot")
        ax.legend(fontsize=7, loc="upper right")
    ax = axes[-1]
    if gait is None:
        no_data(ax, "gait/state not in the bag (gait controller not running)")
    else:
        labels = sorted({f"{g}: {p}" if p else g for g, p in zip(gait.gait, gait.phase)})
        index = {label: i for i, label in enumerate(labels)}
        ax.step(gait.t_s, [index[f"{g}: {p}" if p else g] for g, p in zip(gait.gait, gait.phase)], where="post")
        ax.set_yticks(range(len(labels)), labels, fontsize=7)
        ax.set_ylabel("gait: phase")
        for t, name in gait_events(gait):
            ax.axvline(t, color="k", lw=0.5, ls="--")
    if window is not None:
        ax.set_xlim(*window)
    ax.set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def overview_figure(bag: Bag, data: dict, window=None) -> plt.Figure:
    """The whole run (or the window) without event lines: what happened when."""
    truth = within(odom_series(data["sim/ground_truth"]), window)
    odom = within(odom_series(data["odom"]), window)
    gait = within(gait_series(data["gait/state"]), window)
    joints = within(joint_series(data["joint_states"]), window)
    fig, axes = plt.subplots(6, 1, figsize=(12, 11), sharex=True)
    fig.suptitle("overview: gait, base height, attitude, speed and yaw rate against the command, "
                 "knee angles" + window_note(window, False), fontsize=10)
    ax = axes[0]
    if gait is None:
        no_data(ax, "gait/state not in the bag")
    else:
        names = list(dict.fromkeys(gait.gait))
        ax.step(gait.t_s, [names.index(g) for g in gait.gait], where="post", lw=1.0)
        ax.set_yticks(range(len(names)), names, fontsize=8)
        ax.set_ylabel("gait")
    ax = axes[1]
    if truth is None and odom is None:
        no_data(ax, "neither odom nor sim/ground_truth in the bag")
    for series, label in ((truth, "ground truth"), (odom, "estimate (odom)")):
        if series is not None:
            ax.plot(series.t_s, series.p_m[:, 2], lw=0.7, label=label)
    ax.set_ylabel("base z [m]")
    ax = axes[2]
    if truth is None:
        no_data(ax, "sim/ground_truth not in the bag")
    else:
        rpy = rotation.quats_xyzw_to_roll_pitch_yaw(truth.q_xyzw)
        ax.plot(truth.t_s, rpy[:, 0], lw=0.7, label="roll")
        ax.plot(truth.t_s, rpy[:, 1], lw=0.7, label="pitch")
        ax.set_ylabel("attitude [rad]")
    for ax, column, label, unit in ((axes[3], 0, "forward speed", "m/s"), (axes[4], 1, "yaw rate", "rad/s")):
        source = truth if truth is not None else odom
        if source is None and gait is None:
            no_data(ax, "no velocity or command in the bag")
            continue
        if source is not None:
            speed = metrics.heading_frame_velocity(source.q_xyzw, source.v_B_m_s, source.w_B_rad_s)[column]
            ax.plot(source.t_s, speed, lw=0.5, label="ground truth" if source is truth else "estimate")
        if gait is not None:
            ax.step(gait.t_s, gait.cmd[:, column], where="post", lw=1.2, color="k", label="command in use")
        ax.set_ylabel(f"{label} [{unit}]")
    ax = axes[5]
    if joints is None:
        no_data(ax, "joint_states not in the bag")
    else:
        for leg in LEG_NAMES:
            name = f"{leg}_knee"
            if name in joints.names:
                ax.plot(joints.t_s, joints.position_rad[:, joints.names.index(name)], lw=0.5, label=name)
        ax.set_ylabel("knee angle [rad]")
    for ax in axes:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def path_figure(bag: Bag, data: dict, window=None) -> plt.Figure:
    """The path seen from above: the base's x, y (true and estimated), equal axes, start and end
    marked (the turning of issue 15 draws arcs and circles here)."""
    truth = within(odom_series(data["sim/ground_truth"]), window)
    odom = within(odom_series(data["odom"]), window)
    fig, ax = plt.subplots(figsize=(7, 7))
    fig.suptitle("path of the base, seen from above" + window_note(window, False).replace("\n", " "),
                 fontsize=10)
    if truth is None and odom is None:
        no_data(ax, "neither odom nor sim/ground_truth in the bag")
        return fig
    for series, label in ((truth, "ground truth (world)"), (odom, "estimate (odom)")):
        if series is None:
            continue
        xy = series.p_m[:, :2]
        line, = ax.plot(xy[:, 0], xy[:, 1], label=label)
        ax.plot(xy[0, 0], xy[0, 1], "o", color=line.get_color())
        ax.plot(xy[-1, 0], xy[-1, 1], "s", color=line.get_color())
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, title="o start, ■ end", title_fontsize=8)
    fig.tight_layout()
    return fig


FIGURES = {"estimate_vs_truth.png": estimate_figure, "knee.png": knee_figure, "contacts.png": contacts_figure,
           "overview.png": overview_figure, "path_xy.png": path_figure}


def write_figures(bag: Bag, out_dir: str | Path, dpi: int = 110,
                  window: tuple[float, float] | None = None) -> list[Path]:
    """Write every figure of FIGURES into out_dir; returns their paths. window: (t0, t1) [s] of
    the bag's stamps for every figure; None: the event figures' default window, the others the
    whole run."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = bag.read(["sim/ground_truth", "odom", "joint_states", "actuator_status", "gait/state",
                     "sim/contacts", "contacts"])
    written = []
    if window is not None:
        window = resolve_window(data, window)
    for name, make in FIGURES.items():
        fig = make(bag, data, window)
        try:
            fig.savefig(out_dir / name, dpi=dpi)
        finally:
            plt.close(fig)
        written.append(out_dir / name)
    return written
