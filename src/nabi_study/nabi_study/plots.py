"""Figures of the energetics study as PNG: Fig 6.4 (CoT per design, both approaches) and a
Fig 6.5/6.6-style example step of each controller as stick figures."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from nabi_study.core.statistics import best_cot_per_design


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_cot_per_design(records: list[dict], path: Path, power: str = "per_joint") -> Path:
    """Fig 6.4: every converged trial's CoT per design (TO blue circles, SR red crosses), the
    designs ordered by their best trajectory-optimised CoT; the best of each filled/bold."""
    plt = _pyplot()
    best = best_cot_per_design(records)
    designs = sorted(best, key=lambda i: best[i].get("TO", math.inf))
    position = {d: k for k, d in enumerate(designs)}
    fig, ax = plt.subplots(figsize=(9, 5.2), dpi=120)
    for approach, marker, colour, label in (("TO", "o", "tab:blue", "trajectory-optimised"),
                                            ("SR", "x", "tab:red", "SLIP-Raibert")):
        pts = [(position[r["design_index"]], r["cot"]) for r in records
               if r["approach"] == approach and r.get("converged") and r["design_index"] in position]
        if pts:
            xs, ys = zip(*pts)
            style = {"facecolors": "none", "edgecolors": colour} if marker == "o" else {"color": colour}
            ax.scatter(xs, ys, marker=marker, s=18, alpha=0.5, linewidths=0.8,
                       label=f"{label} (converged trials)", **style)
        bx = [position[d] for d in designs if approach in best[d]]
        by = [best[d][approach] for d in designs if approach in best[d]]
        if bx:
            ax.scatter(bx, by, marker=marker, color=colour, s=60, linewidths=2.0,
                       label=f"{label}, best")
    ax.set_yscale("log")
    ax.set_xlabel("robot design (ordered by best trajectory-optimised CoT)")
    what = "power per joint" if power == "per_joint" else "as printed"
    ax.set_ylabel(f"mechanical CoT (eq 6.1, {what})")
    ax.set_xticks(range(len(designs)))
    ax.set_xticklabels([str(d) for d in designs], fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)  # off the data
    ax.set_title("CoT per design: SLIP-Raibert (x) against trajectory-optimised (o)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _stick(ax, q, design, colour, alpha):
    x, z, th0, qh, qk = q
    th1, th2 = th0 + qh, th0 + qh + qk
    hip = np.array([x, z])
    body = 0.5 * design.L0_m * np.array([math.cos(th0), math.sin(th0)])
    knee = hip + design.L1_m * np.array([math.sin(th1), -math.cos(th1)])
    foot = knee + design.L2_m * np.array([math.sin(th2), -math.cos(th2)])
    ax.plot([hip[0] - body[0], hip[0] + body[0]], [hip[1] - body[1], hip[1] + body[1]],
            color=colour, lw=2.5, alpha=alpha)
    ax.plot([hip[0], knee[0], foot[0]], [hip[1], knee[1], foot[1]], color=colour, lw=1.5,
            alpha=alpha, marker="o", ms=2)


def plot_example_steps(design, trajopt_trajectory: dict | None, slip_trajectory: dict | None,
                       path: Path, title: str = "") -> Path:
    """Figs 6.5/6.6: one apex-to-apex step of each controller for one design, as stick figures
    (phases coloured: descent blue, stance black, ascent green), and their joint torques."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 5.2), dpi=120,
                             gridspec_kw={"height_ratios": [1.3, 1]})
    colours = ("tab:blue", "black", "tab:green")
    for column, (name, traj) in enumerate((("trajectory-optimised", trajopt_trajectory),
                                           ("SLIP-Raibert", slip_trajectory))):
        ax, ax_tau = axes[0, column], axes[1, column]
        if traj is None:
            ax.text(0.5, 0.5, f"no converged {name} trial", ha="center", transform=ax.transAxes)
            ax_tau.set_visible(False)
            continue
        t = np.asarray(traj["t_s"], dtype=float)
        q = np.asarray(traj["q"], dtype=float)
        phase = np.asarray(traj["phase"])
        tau = np.asarray([[np.nan if v is None else v for v in row] for row in traj["tau_nm"]],
                         dtype=float)
        frames = np.unique(np.searchsorted(t, np.linspace(t[0], t[-1], 12)).clip(0, len(t) - 1))
        for k in frames:
            _stick(ax, q[:, k], design, colours[phase[k]], 0.35 + 0.65 * k / max(frames[-1], 1))
        ax.plot(q[0], q[1], color="grey", lw=0.8, ls="--", label="hip path")
        ax.axhline(0.0, color="saddlebrown", lw=1.5)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)")
        ax.set_title(f"{name}: step of {q[0, -1] - q[0, 0]:.2f} m in {t[-1] - t[0]:.3f} s",
                     fontsize=10)
        for row, label in enumerate(("hip", "knee")):
            ax_tau.plot(t, tau[row], label=f"tau_{label}", lw=1.2)
        for k in range(1, 3):
            change = np.argmax(phase >= k) if np.any(phase >= k) else None
            if change:
                ax_tau.axvline(t[change], color="grey", ls=":", lw=1)
        ax_tau.set_xlabel("t (s)")
        ax_tau.set_ylabel("torque (N m)")
        ax_tau.legend(fontsize=8)
        ax_tau.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
