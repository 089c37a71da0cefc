"""The paper's quantitative claims, each checked against our tables (results/report.md).

A claim is a relative change of one metric between two planners in one scenario, e.g. the
abstract's "average iterations decrease by 45.3% … for 2D multi-target path planning"
(Table 5: GA+GA 21.4 → TSP-GAM+GAM 11.7), or a statement about success (GAM reaches the goal
upstream where the flow-blind GAs fail).

Every verdict carries its noise: our reduction (baseline mean − planner mean) / baseline mean
with a 95% interval from Welch's t on the two planners' trials (the baseline mean held fixed).
The verdict is "yes" when the interval lies above zero and reaches the paper's figure, "smaller"
when it lies above zero but below the paper's figure, "within noise" when it contains zero (no
difference shown by our trials), and "no" when it lies below zero (the change goes the other
way). A success claim gives the share of trials with its 95% Wilson interval.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ReductionClaim:
    """`metric` of `planner` is `paper_pct` % lower than that of `baseline` in `scenario`."""

    where: str
    scenario: str
    metric: str
    baseline: str
    planner: str
    paper_pct: float

    def text(self, labels: dict) -> str:
        what = {"average_iteration": "average iterations",
                "inflection_points": "inflection points"}[self.metric]
        return (f"{self.where}: {what} of {labels[self.planner]} are {self.paper_pct:g}% fewer "
                f"than {labels[self.baseline]}'s")


@dataclass(frozen=True)
class SuccessClaim:
    """`planner` succeeds (or fails) in every trial of `scenario`."""

    where: str
    scenario: str
    planner: str
    succeeds: bool

    def text(self, labels: dict) -> str:
        verb = "reaches the goal without crossing strong current" if self.succeeds else \
            "crosses strong current (a failed task)"
        return f"{self.where}: {labels[self.planner]} {verb}"


CLAIMS = (
    ReductionClaim("Abstract / Table 5", "piers4", "average_iteration",
                   "ga+ga", "tsp-gam+gam", 45.3),
    ReductionClaim("Abstract / Table 5", "piers4", "average_iteration",
                   "ga+improved-ga", "tsp-gam+gam", 29.9),
    ReductionClaim("Abstract / Table 5", "piers4", "inflection_points",
                   "ga+ga", "tsp-gam+gam", 50.3),
    ReductionClaim("Abstract / Table 5", "piers4", "inflection_points",
                   "ga+improved-ga", "tsp-gam+gam", 44.2),
    ReductionClaim("Section 3.1 / Table 1", "grid20", "average_iteration", "ga", "gam", 58.57),
    ReductionClaim("Section 3.1 / Table 1", "grid20", "average_iteration",
                   "improved-ga", "gam", 12.78),
    ReductionClaim("Section 3.1 / Table 1", "grid20", "inflection_points", "ga", "gam", 56.76),
    ReductionClaim("Section 3.1 / Table 1", "grid20", "inflection_points",
                   "improved-ga", "gam", 54.6),
    ReductionClaim("Section 3.1 / Table 2", "grid30", "average_iteration", "ga", "gam", 55.33),
    ReductionClaim("Section 3.1 / Table 2", "grid30", "average_iteration",
                   "improved-ga", "gam", 35.31),
    ReductionClaim("Section 3.1 / Table 2", "grid30", "inflection_points", "ga", "gam", 32.4),
    ReductionClaim("Section 3.1 / Table 2", "grid30", "inflection_points",
                   "improved-ga", "gam", 32.4),
    SuccessClaim("Section 4.1.1 / Table 3", "pier2_downstream", "ga", True),
    SuccessClaim("Section 4.1.1 / Table 3", "pier2_downstream", "gam", True),
    SuccessClaim("Section 4.1.1 / Table 4", "pier2_upstream", "ga", False),
    SuccessClaim("Section 4.1.1 / Table 4", "pier2_upstream", "improved-ga", False),
    SuccessClaim("Section 4.1.1 / Table 4", "pier2_upstream", "gam", True),
    SuccessClaim("Section 4.1.2 / Table 5", "piers4", "ga+ga", False),
    SuccessClaim("Section 4.1.2 / Table 5", "piers4", "ga+improved-ga", False),
    SuccessClaim("Section 4.1.2 / Table 5", "piers4", "tsp-gam+gam", True),
    SuccessClaim("Section 4.2 / Table 6(b)", "pier3d_upstream", "ga", False),
    SuccessClaim("Section 4.2 / Table 6(b)", "pier3d_upstream", "improved-ga", False),
    SuccessClaim("Section 4.2 / Table 6(b)", "pier3d_upstream", "gam", True),
)


def reduction_interval(base, value, confidence: float = 0.95):
    """Our reduction in % and its `confidence` interval (Welch's t on the trial values)."""
    from scipy import stats

    base, value = np.asarray(base, float), np.asarray(value, float)
    b, v = base.mean(), value.mean()
    pct = (b - v) / b * 100
    if len(base) < 2 or len(value) < 2:
        return pct, (pct, pct)
    va, vb = base.var(ddof=1) / len(base), value.var(ddof=1) / len(value)
    se = math.sqrt(va + vb)
    if se == 0:
        return pct, (pct, pct)
    dof = (va + vb) ** 2 / (va ** 2 / (len(base) - 1) + vb ** 2 / (len(value) - 1))
    half = stats.t.ppf(0.5 + confidence / 2, dof) * se / abs(b) * 100
    return pct, (pct - half, pct + half)


def wilson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a share k/n (scipy's `binomtest`); (0, 1) for no trials."""
    from scipy import stats

    if n == 0:
        return 0.0, 1.0
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def check(claim, summaries: dict) -> dict | None:
    """Our figure for `claim` from the scenarios' summaries, with its noise and verdict, or
    None if not run."""
    ours = summaries.get(claim.scenario, {}).get("ours", {})
    if claim.planner not in ours:
        return None
    if isinstance(claim, ReductionClaim):
        base = ours.get(claim.baseline, {}).get("values", {}).get(claim.metric)
        value = ours[claim.planner].get("values", {}).get(claim.metric)
        if not base or not value or np.mean(base) == 0:
            return None
        pct, (lo, hi) = reduction_interval(base, value)
        if hi < 0:
            verdict = "no"
        elif lo <= 0:
            verdict = "within noise"
        elif hi >= claim.paper_pct:
            verdict = "yes"
        else:
            verdict = "smaller"
        return {"paper": f"{claim.paper_pct:g}%", "ours": f"{pct:.1f}%",
                "noise": f"95% [{lo:.1f}, {hi:.1f}]% (n={len(value)}, {len(base)})",
                "supported": verdict}
    summary = ours[claim.planner]
    rate = summary.get("success_rate")
    if rate is None:
        return None
    n = summary["trials"]
    k = round(rate * n)
    lo, hi = wilson(k, n)
    expected = 1.0 if claim.succeeds else 0.0
    verdict = "yes" if rate == expected else ("partly" if 0 < rate < 1 else "no")
    fly = ours[claim.planner].get("flyable_rate")
    fly_text = "" if fly is None else f"; flyable in {100 * fly:.0f}%"
    return {"paper": "all trials" if claim.succeeds else "fails",
            "ours": f"success in {k} of {n} trials under the paper's rule{fly_text}",
            "noise": f"95% [{100 * lo:.0f}, {100 * hi:.0f}]%", "supported": verdict}
