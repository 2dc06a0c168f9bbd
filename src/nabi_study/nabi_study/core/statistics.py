"""The analysis of section 6.2: the best controller of each design and questions 1 and 2.

Per design and approach the best (lowest) CoT of the converged trials is J*_CoT (Algorithm 1).
Question 1 (eq 6.2): the share of designs with kappa_SR >= K% kappa_TO, K% = 1.5, a binomial
proportion with its exact (Clopper-Pearson) 95 % interval. Question 2: the mean increase; eq 6.3
prints the mean difference kappa_SR - kappa_TO, section 6.6 reports it as a percentage, so both
are given: the mean of kappa_SR / kappa_TO - 1 and the mean difference, each with a percentile
bootstrap 95 % interval (10000 resamples of the designs, section 6.2). Designs where either
approach has no converged trial cannot be compared and are counted apart.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import stats

K_PERCENT = 1.5  # eq 6.2


def best_cot_per_design(records: list[dict]) -> dict[int, dict[str, float]]:
    """{design index: {approach: J*_CoT}} over converged trials (Algorithm 1, lines 4-11)."""
    best: dict[int, dict[str, float]] = {}
    for r in records:
        if not r.get("converged") or r.get("cot") is None or not math.isfinite(r["cot"]):
            continue
        slot = best.setdefault(int(r["design_index"]), {})
        if r["cot"] < slot.get(r["approach"], math.inf):
            slot[r["approach"]] = float(r["cot"])
    return best


def clopper_pearson(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """The exact binomial interval for a proportion (from the beta distribution's quantiles)."""
    if trials <= 0 or not 0 <= successes <= trials:
        raise ValueError(f"clopper_pearson: need 0 <= successes <= trials, trials > 0; got "
                         f"{successes}/{trials}")
    alpha = 1.0 - confidence
    low = 0.0 if successes == 0 else stats.beta.ppf(alpha / 2, successes, trials - successes + 1)
    high = 1.0 if successes == trials else stats.beta.ppf(1 - alpha / 2, successes + 1,
                                                          trials - successes)
    return float(low), float(high)


def bootstrap_mean_ci(samples, rng: np.random.Generator, resamples: int = 10000,
                      confidence: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean: resample with replacement as many values as
    there are, take the mean, `resamples` times (section 6.2)."""
    samples = np.asarray(samples, dtype=float)
    if samples.size == 0:
        raise ValueError("bootstrap_mean_ci: no samples")
    means = rng.choice(samples, size=(resamples, samples.size), replace=True).mean(axis=1)
    alpha = 1.0 - confidence
    return (float(np.quantile(means, alpha / 2)), float(np.quantile(means, 1 - alpha / 2)))


@dataclasses.dataclass
class StudySummary:
    designs_compared: int
    designs_without_both: int
    trials: dict  # {approach: {"converged": n, "total": n}}
    share_at_least_50_percent: float | None  # eq 6.2
    share_ci: tuple | None
    mean_increase: float | None  # mean of kappa_SR / kappa_TO - 1
    mean_increase_ci: tuple | None
    mean_difference: float | None  # eq 6.3
    mean_difference_ci: tuple | None
    best: dict

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def summarise(records: list[dict], seed: int = 0) -> StudySummary:
    counts = {}
    for approach in ("TO", "SR"):
        mine = [r for r in records if r["approach"] == approach]
        counts[approach] = {"converged": sum(bool(r.get("converged")) for r in mine),
                            "total": len(mine)}
    best = best_cot_per_design(records)
    designs = sorted({int(r["design_index"]) for r in records})
    both = [i for i in designs if "TO" in best.get(i, {}) and "SR" in best.get(i, {})]
    summary = StudySummary(designs_compared=len(both), designs_without_both=len(designs) - len(both),
                           trials=counts, share_at_least_50_percent=None, share_ci=None,
                           mean_increase=None, mean_increase_ci=None, mean_difference=None,
                           mean_difference_ci=None, best={str(i): best.get(i, {}) for i in designs})
    if not both:
        return summary
    sr = np.array([best[i]["SR"] for i in both])
    to = np.array([best[i]["TO"] for i in both])
    hits = int(np.sum(sr - K_PERCENT * to >= 0.0))  # eq 6.2, H(0) counted as 1
    rng = np.random.default_rng(seed)
    increase = sr / to - 1.0
    difference = sr - to  # eq 6.3
    summary.share_at_least_50_percent = hits / len(both)
    summary.share_ci = clopper_pearson(hits, len(both))
    summary.mean_increase = float(increase.mean())
    summary.mean_increase_ci = bootstrap_mean_ci(increase, rng)
    summary.mean_difference = float(difference.mean())
    summary.mean_difference_ci = bootstrap_mean_ci(difference, rng)
    return summary
