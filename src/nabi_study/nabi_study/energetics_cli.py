"""scripts/nabi study energetics: the chapter 6 Monte Carlo, its statistics and its figures.

    scripts/nabi study energetics [--designs N] [--trials K] [--workers W] [--scheduler ADDR]
                                  [--out DIR] [--seed S] [--power total|per_joint]
                                  [--analyse-only]

Runs (or resumes, from DIR/trials.jsonl) N designs x K trials x 2 approaches, then writes
DIR/summary.json, DIR/fig_6_4_cot_per_design.png and DIR/fig_6_6_example_step.png and prints
the section 6.6 figures beside the dissertation's.
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from pathlib import Path

DISSERTATION = {"TO converged": "3738/5000", "SR converged": "4329/5000",
                "share >= 50 %": "88.0 % (79.6-93.9)", "mean increase": "91.0 % (83.1-99.2)"}


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="nabi study energetics", description=__doc__.split("\n\n")[0])
    parser.add_argument("--designs", type=int, default=100, help="robot designs N (default 100)")
    parser.add_argument("--trials", type=int, default=50,
                        help="optimisation trials per design and approach (default 50)")
    parser.add_argument("--workers", type=int, default=1,
                        help="LocalCluster worker processes (default 1; ignored with --scheduler)")
    parser.add_argument("--scheduler", default=None, help="a Dask scheduler address (tcp://host:port)")
    parser.add_argument("--out", type=Path, default=Path("out/energetics"), help="output folder")
    parser.add_argument("--seed", type=int, default=0, help="study seed (designs and guesses)")
    parser.add_argument("--mesh-intervals", type=int, default=6,
                        help="collocation intervals per phase (default 6)")
    parser.add_argument("--sr-max-iter", type=int, default=40, help="SLSQP iterations (default 40)")
    parser.add_argument("--power", choices=("total", "per_joint"), default="per_joint",
                        help="the CoT's power: sum_i |tau_i theta_dot_i| (per_joint, default) or "
                             "|tau . theta_dot| as eq 6.1 prints it (total)")
    parser.add_argument("--analyse-only", action="store_true",
                        help="no new trials: statistics and figures from DIR/trials.jsonl")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser.parse_args(argv)


def _percent(value):
    return "n/a" if value is None else f"{100 * value:.1f} %"


def _interval(ci):
    return "n/a" if ci is None else f"{100 * ci[0]:.1f}-{100 * ci[1]:.1f} %"


def analyse(out_dir: Path, records: list[dict], config) -> dict:
    """Statistics (section 6.2) and the two figures; returns the summary dict."""
    from nabi_study.core.slip_raibert import SlipRaibertGains, simulate_step
    from nabi_study.core.statistics import summarise
    from nabi_study.core.trial import design_of
    from nabi_study.plots import plot_cot_per_design, plot_example_steps

    summary = summarise(records, seed=config.seed).to_dict()
    summary["dissertation"] = DISSERTATION
    solve = {a: [r["solve_time_s"] for r in records if r["approach"] == a and "solve_time_s" in r]
             for a in ("TO", "SR")}
    summary["median_solve_time_s"] = {a: (statistics.median(v) if v else None)
                                      for a, v in solve.items()}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    plot_cot_per_design(records, out_dir / "fig_6_4_cot_per_design.png", config.power)
    # the example: the first design with both approaches converged, each at its best trial
    best = {}
    for r in records:
        if r.get("converged"):
            slot = best.setdefault(r["design_index"], {})
            if r["cot"] < slot.get(r["approach"], {"cot": math.inf})["cot"]:
                slot[r["approach"]] = r
    both = sorted(i for i, s in best.items() if "TO" in s and "SR" in s)
    index = both[0] if both else (sorted(best)[0] if best else None)
    if index is not None:
        design = design_of(config, index)
        to = best[index].get("TO")
        sr = best[index].get("SR")
        sr_traj = None
        if sr is not None:
            v = sr["solution"]["variables"]
            sim = simulate_step(design, v["delta_l_m"], v["x_dot_d_m_s"], v["theta_star_rad"],
                                sr["solution"]["z0_m"], sr["solution"]["l0_m"],
                                SlipRaibertGains(), record=True, power=config.power)
            sr_traj = sim.trajectory if sim.ok else None
        cots = ", ".join(f"{a} CoT {best[index][a]['cot']:.3f}" for a in ("TO", "SR")
                         if a in best[index])
        plot_example_steps(design, to["solution"]["trajectory"] if to else None, sr_traj,
                           out_dir / "fig_6_6_example_step.png",
                           title=f"design {index} (M = {design.mass_kg:.2f} kg, L1+L2 = "
                                 f"{design.leg_length_m:.2f} m, v_avg = {design.v_avg_m_s:.2f} m/s): {cots}")
    return summary


def report(summary: dict) -> str:
    t = summary["trials"]
    lines = [
        f"trials converged: TO {t['TO']['converged']}/{t['TO']['total']}, "
        f"SR {t['SR']['converged']}/{t['SR']['total']}"
        f"   (dissertation: {DISSERTATION['TO converged']}, {DISSERTATION['SR converged']})",
        f"designs compared: {summary['designs_compared']} "
        f"(without a converged trial of both approaches: {summary['designs_without_both']})",
        f"SR CoT >= 1.5 x TO CoT (eq 6.2): {_percent(summary['share_at_least_50_percent'])} "
        f"(95 % CI {_interval(summary['share_ci'])})   (dissertation: {DISSERTATION['share >= 50 %']})",
        f"mean increase SR over TO: {_percent(summary['mean_increase'])} "
        f"(95 % CI {_interval(summary['mean_increase_ci'])})"
        f"   (dissertation: {DISSERTATION['mean increase']})",
    ]
    if summary["mean_difference"] is not None:
        low, high = summary["mean_difference_ci"]
        lines.append(f"mean difference kappa_SR - kappa_TO (eq 6.3): {summary['mean_difference']:.4f} "
                     f"(95 % CI {low:.4f}-{high:.4f})")
    return "\n".join(lines)


def main(argv=None) -> int:
    from nabi_study.core.trial import StudyConfig
    from nabi_study.montecarlo import StudyError, load_records, run_study, TRIALS_FILE

    args = parse_args(sys.argv[1:] if argv is None else argv)
    config = StudyConfig(seed=args.seed, mesh_intervals=args.mesh_intervals,
                         sr_max_iter=args.sr_max_iter, power=args.power)
    try:
        if args.analyse_only:
            records = load_records(args.out / TRIALS_FILE)
            if not records:
                raise StudyError(f"no trials in {args.out / TRIALS_FILE}")
        else:
            records = run_study(args.out, args.designs, args.trials, config, workers=args.workers,
                                scheduler=args.scheduler, progress=not args.no_progress)
    except StudyError as exc:
        print(f"nabi study energetics: {exc}", file=sys.stderr)
        return 2
    selected = [r for r in records if r["design_index"] < args.designs and r["trial"] < args.trials]
    print(report(analyse(args.out, selected, config)))
    print(f"wrote {args.out}/summary.json, fig_6_4_cot_per_design.png, fig_6_6_example_step.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
