"""Tables and statistics from run records."""

import numpy as np
import pytest

from planning import report


def fake_runs(algorithm, n, rng, iteration_mean):
    runs = []
    for trial in range(n):
        length = 30 + rng.random()
        runs.append({"algorithm": algorithm, "trial": trial, "paper_rule_feasible": True,
                     "path": [[1, 1], [2, 2]], "length_m": length, "smoothness": 6.0,
                     "inflections": int(rng.integers(2, 9)),
                     "converged_iteration": float(rng.normal(iteration_mean, 3)),
                     "paper_rule_infeasible_segments": [], "travel_time_s": None})
    return runs


SETTINGS = {"name": "grid20", "title": "t", "table": 1, "algorithms": ["ga", "gam"],
            "weights": {"length": 1.0, "smoothness": 0.05}}
EXACT = [{"algorithm": "exact", "length_m": 29.8, "smoothness": 15.0, "inflections": 5,
          "path": [[1, 1], [20, 20]]},
         {"algorithm": "exact-fitness", "length_m": 29.8, "smoothness": 15.0, "inflections": 5,
          "path": [[1, 1], [20, 20]]}]


def test_paper_values_sit_beside_ours():
    rng = np.random.default_rng(0)
    runs = fake_runs("ga", 10, rng, 28) + fake_runs("gam", 10, rng, 12)
    table = report.scenario_table(SETTINGS, runs, EXACT, report.load_paper_tables())
    md = table.to_markdown()
    assert "| Optimal path length (m) | 29.80 |" in md
    assert table.ours["gam"]["average_iteration"] < table.ours["ga"]["average_iteration"]
    assert table.ours["gam"]["length_gap_pct"] == pytest.approx(
        np.mean([(r["length_m"] - 29.8) / 29.8 * 100 for r in runs[10:]]))
    assert table.stats == []            # 10 trials: no statistics section
    assert "Mann-Whitney" not in md


def test_statistics_with_30_trials():
    rng = np.random.default_rng(1)
    runs = fake_runs("ga", 30, rng, 28) + fake_runs("gam", 30, rng, 12)
    table = report.scenario_table(SETTINGS, runs, EXACT, report.load_paper_tables())
    rows = {(r["metric"], r["algorithm"]): r for r in table.stats}
    iterations = rows[("converged_iteration", "ga")]
    assert iterations["p_vs_proposed"] < 1e-6        # 28 vs 12 iterations: clearly different
    assert rows[("length_m", "ga")]["p_vs_proposed"] > 0.01   # same length distribution
    mean_ga = np.mean([r["converged_iteration"] for r in runs[:30]])
    assert iterations["mean"] == pytest.approx(mean_ga)
    assert "Mann-Whitney" in table.to_markdown()
    assert "converged_iteration_mannwhitney_p" in table.to_csv()


def test_an_exact_reference_without_a_feasible_path_is_shown_not_dropped():
    rng = np.random.default_rng(2)
    runs = fake_runs("ga", 3, rng, 20) + fake_runs("gam", 3, rng, 20)
    blocked = [{"algorithm": "exact", "path": None, "paper_rule_feasible": False,
                "reason": "no path under the flow rule"}]
    table = report.scenario_table(SETTINGS, runs, blocked, report.load_paper_tables())
    assert "| exact shortest | no feasible path exists |" in table.to_markdown()
    assert "length_gap_pct" not in table.ours["gam"]
