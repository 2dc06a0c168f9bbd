"""`scripts/nabi plot BAG`: PNG figures of a recorded run (matplotlib, no display needed).

- `estimate_vs_truth.png`: position and velocity of the estimate (`odom`) against ground truth
  (`sim/ground_truth`); positions in their own frames (odom, world), velocities of base_link in
  base_link for both.
- `knee.png`: like the dissertation's Fig 3.9, for each leg's knee: motor current
  (`actuator_status`), angle and rate (`joint_states`), with the gait controller's discrete
  events (`gait/state` last_event: LO liftoff, TD touchdown, NA nadir) as vertical lines and its
  continuous phases (FL flight, ST stance, TH thrust) as shaded bands.
- `contacts.png`: foot contacts per leg, true (`sim/contacts`) and estimated (`contacts`), and
  the gait and its phase over time.
- `path_xy.png`: the base's path seen from above (x, y; true and estimated), equal axes.
A panel whose data is not in the bag says so in the figure instead of failing.
No ROS import.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; must precede pyplot
import matplotlib.pyplot as plt  # noqa: E402

from nabi_bringup.analysis.bag import (Bag, GaitSeries, contact_series, gait_series, joint_series,  # noqa: E402
                                       odom_series, status_series)
from nabi_model.names import LEG_NAMES  # noqa: E402

ABBREVIATIONS = {"liftoff": "LO", "touchdown": "TD", "nadir": "NA",
                 "flight": "FL", "stance": "ST", "thrust": "TH"}
PHASE_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink",
                 "tab:olive", "tab:cyan")


def abbreviation(name: str) -> str:
    return ABBREVIATIONS.get(name, name[:2].upper())


def no_data(ax, what: str) -> None:
    ax.text(0.5, 0.5, f"no data: {what}", ha="center", va="center", transform=ax.transAxes,
            fontsize=10, color="tab:red")
    ax.set_xticks([])
    ax.set_yticks([])


def gait_events(gait: GaitSeries) -> list[tuple[float, str]]:
    """Each distinct (last_event, last_event_stamp) once, as (time, name)."""
    seen, out = set(), []
    for name, t in zip(gait.last_event, gait.last_event_t_s):
        if name and (name, t) not in seen:
            seen.add((name, t))
            out.append((float(t), name))
    return out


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
    colours = {}
    for t0, t1, phase in phase_intervals(gait):
        colour = colours.setdefault(phase, PHASE_COLOURS[len(colours) % len(PHASE_COLOURS)])
        ax.axvspan(t0, t1, color=colour, alpha=0.12, lw=0)
        if label:
            ax.text(0.5 * (t0 + t1), 0.98, abbreviation(phase), transform=ax.get_xaxis_transform(),
                    ha="center", va="top", fontsize=7, clip_on=True)
    for t, name in gait_events(gait):
        ax.axvline(t, color="k", lw=0.6, ls="--")
        if label:
            ax.text(t, 0.02, abbreviation(name), transform=ax.get_xaxis_transform(), rotation=90,
                    fontsize=7, ha="right", va="bottom")


def estimate_figure(bag: Bag, data: dict) -> plt.Figure:
    truth, odom = odom_series(data["sim/ground_truth"]), odom_series(data["odom"])
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    fig.suptitle("estimate (odom) vs ground truth (sim/ground_truth)")
    for col, (attr, unit, title) in enumerate((("p_m", "m", "position"), ("v_B_m_s", "m/s", "velocity (base_link)"))):
        for row, axis in enumerate("xyz"):
            ax = axes[row, col]
            if truth is None and odom is None:
                no_data(ax, "neither odom nor sim/ground_truth in the bag")
                continue
            if truth is not None:
                ax.plot(truth.t_s, getattr(truth, attr)[:, row], label="ground truth (world)" if col == 0 else "ground truth")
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


def knee_figure(bag: Bag, data: dict) -> plt.Figure:
    joints, status, gait = joint_series(data["joint_states"]), status_series(data["actuator_status"]), gait_series(data["gait/state"])
    fig, axes = plt.subplots(3, len(LEG_NAMES), figsize=(12, 8), sharex=True, squeeze=False)
    note = "" if gait is not None else " (no gait/state in the bag: events and phases not marked)"
    fig.suptitle("knee actuators: current, angle, rate; LO liftoff, TD touchdown, NA nadir; "
                 "FL flight, ST stance, TH thrust" + note, fontsize=10)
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
            ax.set_ylabel(f"{joint} {label}")
            ax.grid(alpha=0.3)
        axes[-1, col].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def contacts_figure(bag: Bag, data: dict) -> plt.Figure:
    true_c, est_c, gait = contact_series(data["sim/contacts"]), contact_series(data["contacts"]), gait_series(data["gait/state"])
    fig, axes = plt.subplots(len(LEG_NAMES) + 1, 1, figsize=(11, 7), sharex=True)
    fig.suptitle("foot contacts and gait phases")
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
    ax.set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def path_figure(bag: Bag, data: dict) -> plt.Figure:
    """The path seen from above: the base's x, y (true and estimated), equal axes, start and end
    marked (the turning of issue 15 draws arcs and circles here)."""
    truth, odom = odom_series(data["sim/ground_truth"]), odom_series(data["odom"])
    fig, ax = plt.subplots(figsize=(7, 7))
    fig.suptitle("path of the base, seen from above")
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
           "path_xy.png": path_figure}


def write_figures(bag: Bag, out_dir: str | Path, dpi: int = 110) -> list[Path]:
    """Write every figure of FIGURES into out_dir; returns their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = bag.read(["sim/ground_truth", "odom", "joint_states", "actuator_status", "gait/state",
                     "sim/contacts", "contacts"])
    written = []
    for name, make in FIGURES.items():
        fig = make(bag, data)
        try:
            fig.savefig(out_dir / name, dpi=dpi)
        finally:
            plt.close(fig)
        written.append(out_dir / name)
    return written
