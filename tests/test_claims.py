"""The claims' verdicts carry their noise."""

import numpy as np
import pytest

from planning import claims

CLAIM = claims.ReductionClaim("x", "grid20", "average_iteration", "ga", "gam", 50.0)


def summaries(base, value):
    return {"grid20": {"ours": {"ga": {"values": {"average_iteration": list(base)}},
                                "gam": {"values": {"average_iteration": list(value)}}}}}


def test_a_small_difference_over_noisy_trials_is_within_noise():
    rng = np.random.default_rng(0)
    base = 30 + 5 * rng.standard_normal(10)
    result = claims.check(CLAIM, summaries(base, base * 0.986))
    assert result["supported"] == "within noise"
    assert result["noise"].startswith("95% [-")


def test_verdicts_follow_the_interval():
    base = np.array([30.0, 31, 29, 30, 30, 31, 29, 30, 30, 30])
    assert claims.check(CLAIM, summaries(base, base * 0.4))["supported"] == "yes"
    assert claims.check(CLAIM, summaries(base, base * 0.8))["supported"] == "smaller"
    assert claims.check(CLAIM, summaries(base, base * 1.3))["supported"] == "no"
    pct, (lo, hi) = claims.reduction_interval(base, base * 0.8)
    assert pct == pytest.approx(20.0) and lo < 20 < hi


def test_success_share_has_a_wilson_interval():
    lo, hi = claims.wilson(1, 10)
    assert lo == pytest.approx(0.0179, abs=1e-3) and hi == pytest.approx(0.4042, abs=1e-3)
    claim = claims.SuccessClaim("x", "piers4", "ga+ga", False)
    result = claims.check(claim, {"piers4": {"ours": {"ga+ga": {"success_rate": 0.1,
                                                                  "trials": 10}}}})
    assert result["ours"] == "success in 1 of 10 trials under the paper's rule"
    assert result["supported"] == "partly"


def test_table_5s_failure_claim_covers_both_baseline_tours():
    """The paper: "for the algorithms GA+GA and GA+improved GA [31], infeasible segments
    occur" (section 4.1.2): one success claim each."""
    failing = {c.planner for c in claims.CLAIMS
               if isinstance(c, claims.SuccessClaim) and c.scenario == "piers4"
               and not c.succeeds}
    assert failing == {"ga+ga", "ga+improved-ga"}
