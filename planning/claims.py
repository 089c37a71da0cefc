"""The paper's quantitative claims, each checked against our tables (results/report.md).

A claim is a relative change of one metric between two planners in one scenario, e.g. the
abstract's "average iterations decrease by 45.3% … for 2D multi-target path planning"
(Table 5: GA+GA 21.4 → TSP-GAM+GAM 11.7), or a statement about success (GAM reaches the goal
upstream where the flow-blind GAs fail). Our run supports a reduction claim when the change has
the paper's direction; it is marked "partly" when it does, but by less than half the paper's
figure.
"""

from __future__ import annotations

from dataclasses import dataclass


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
    SuccessClaim("Section 4.1.2 / Table 5", "piers4", "tsp-gam+gam", True),
    SuccessClaim("Section 4.2 / Table 6(b)", "pier3d_upstream", "ga", False),
    SuccessClaim("Section 4.2 / Table 6(b)", "pier3d_upstream", "improved-ga", False),
    SuccessClaim("Section 4.2 / Table 6(b)", "pier3d_upstream", "gam", True),
)


def check(claim, summaries: dict) -> dict | None:
    """Our figure for `claim` from the scenarios' summaries, or None if not run."""
    ours = summaries.get(claim.scenario, {}).get("ours", {})
    if claim.planner not in ours:
        return None
    if isinstance(claim, ReductionClaim):
        base = ours.get(claim.baseline, {}).get(claim.metric)
        value = ours[claim.planner].get(claim.metric)
        if base is None or value is None or base == 0:
            return None
        pct = (base - value) / base * 100
        if pct <= 0:
            verdict = "no"
        elif pct < claim.paper_pct / 2:
            verdict = "partly"
        else:
            verdict = "yes"
        return {"paper": f"{claim.paper_pct:g}%", "ours": f"{pct:.1f}%", "supported": verdict}
    rate = ours[claim.planner].get("success_rate")
    if rate is None:
        return None
    expected = 1.0 if claim.succeeds else 0.0
    verdict = "yes" if rate == expected else ("partly" if 0 < rate < 1 else "no")
    fly = ours[claim.planner].get("flyable_rate")
    fly_text = "" if fly is None else f"; flyable in {100 * fly:.0f}%"
    return {"paper": "all trials" if claim.succeeds else "fails",
            "ours": f"success in {100 * rate:.0f}% of trials under the paper's rule{fly_text}",
            "supported": verdict}
