"""Tables and statistics from run records."""

import numpy as np
import pytest

from pierpath.app import stages
from pierpath.ground.gridmap import GridMap
from planning import registry, report
from planning.algorithms import GAParams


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


FLOW_SETTINGS = {"name": "pier2_upstream", "title": "t", "table": 4, "vmax": 1.2,
                 "algorithms": ["ga", "gam"], "weights": {"length": 1.0, "smoothness": 0.05}}


def flow_runs():
    """GA: shorter paths that cross strong current (no travel time but for one); GAM: longer,
    feasible, flyable."""
    runs = []
    for trial in range(4):
        runs.append({"algorithm": "ga", "trial": trial, "paper_rule_feasible": trial == 3,
                     "path": [[1, 1], [2, 2]], "length_m": 28.0 + trial, "smoothness": 4.0,
                     "inflections": 2, "converged_iteration": 10 + trial,
                     "paper_rule_infeasible_segments": [] if trial == 3 else [0],
                     "travel_time_s": 50.0 if trial == 3 else None,
                     "fitness_history": [40.0, 32.0, 30.0 + trial]})
        runs.append({"algorithm": "gam", "trial": trial, "paper_rule_feasible": True,
                     "path": [[1, 1], [2, 2]], "length_m": 31.0, "smoothness": 6.0,
                     "inflections": 3, "converged_iteration": 20,
                     "paper_rule_infeasible_segments": [],
                     "travel_time_s": 100.0 + trial, "fitness_history": [40.0, 31.3, 31.3]})
    return runs


FLOW_EXACT = [{"algorithm": "exact", "length_m": 30.5, "smoothness": 6.0, "inflections": 3,
               "path": [[1, 1], [2, 2]], "travel_time_s": 900.0},
              {"algorithm": "exact-fitness", "length_m": 30.5, "smoothness": 6.0,
               "inflections": 3, "path": [[1, 1], [2, 2]], "travel_time_s": 900.0},
              {"algorithm": "exact-time", "length_m": 38.0, "smoothness": 9.0, "inflections": 9,
               "path": [[1, 1], [2, 2]], "travel_time_s": 80.0}]
BLIND = [{"algorithm": "exact", "length_m": 28.0, "smoothness": 4.0, "inflections": 2,
          "path": [[1, 1], [2, 2]]},
         {"algorithm": "exact-fitness", "length_m": 28.0, "smoothness": 4.0, "inflections": 2,
          "path": [[1, 1], [2, 2]]}]


def test_gaps_are_to_the_optimum_under_the_rule_each_planner_obeys():
    table = report.scenario_table(FLOW_SETTINGS, flow_runs(), FLOW_EXACT,
                                  report.load_paper_tables(), BLIND)
    ga, gam = table.ours["ga"], table.ours["gam"]
    # the GA's paths cross strong current: compared with the flow-blind optimum, not negative
    assert ga["length_gap_pct"] == pytest.approx(np.mean([0, 1, 2, 3]) / 28 * 100)
    assert min(ga["values"]["length_gap_pct"]) >= 0
    assert gam["length_gap_pct"] == pytest.approx((31 - 30.5) / 30.5 * 100)
    # without the blind references the GA's gap would be negative: that is what we avoid
    plain = report.scenario_table(FLOW_SETTINGS, flow_runs(), FLOW_EXACT,
                                  report.load_paper_tables())
    assert plain.ours["ga"]["length_gap_pct"] < 0
    md = table.to_markdown()
    assert "exact shortest, no flow rule | 28.00" in md
    assert "Gaps of the flow-blind planners (Conventional GA)" in md
    # the shortest GA path breaks the rule, and the cell says so
    assert ga["text"]["optimal_path_length_m"] == \
        "28.00 (breaks the paper's rule; shortest feasible 31.00)"


def test_every_mean_has_its_spread_and_its_count():
    table = report.scenario_table(FLOW_SETTINGS, flow_runs(), FLOW_EXACT,
                                  report.load_paper_tables(), BLIND)
    ga, gam = table.ours["ga"], table.ours["gam"]
    # the GA's travel time is its one flyable trial of 4, and the cell says so
    assert report.cell_text("travel_time_s", ga) == "50.00 ± 0.00 (n=1 of 4)"
    sd = np.std([100, 101, 102, 103], ddof=1)
    assert report.cell_text("travel_time_s", gam) == f"101.50 ± {sd:.2f}"
    assert gam["travel_time_ratio"] == pytest.approx(101.5 / 80)
    assert report.cell_text("success_rate", ga) == "25% (1/4)"
    assert report.cell_text("average_path_length_m", ga).startswith("29.50 ± 1.29")
    # the GA's best E ends at 30..33 > 1.02 · 28.2 (its E* without the rule): never within 2%
    assert table.ours["ga"]["never_near_share"] == 1.0
    assert table.ours["gam"]["values"]["iterations_to_2pct"] == [2.0] * 4
    assert "never: 0/4" in report.cell_text("iterations_to_2pct", gam)
    rows = list(csv_rows(table))
    assert ["pier2_upstream", "travel_time_s", "ga", "", "50.00", "0.00", "1", "50.00",
            "50.00"] in rows


def csv_rows(table):
    import csv
    import io
    return csv.reader(io.StringIO(table.to_csv()))


def test_a_tours_fitness_is_the_sum_of_its_legs():
    legs = [{"length_m": 10.0, "smoothness": 2.0}, {"length_m": 5.0, "smoothness": 4.0}]
    record = {"length_m": 15.0, "smoothness": 9.0, "legs": legs}
    assert report.cost_of(record, (1.0, 0.5)) == pytest.approx(10 + 1 + 5 + 2)
    assert report.iterations_to_near([30, 20.35, 20.3], 20.0) == 2
    assert report.iterations_to_near([30, None, 25], 20.0) is None
    assert report.iterations_to_near([30, 25], 20.0, initial=20.1) == 0


def test_every_convergence_measure_has_its_row():
    runs = flow_runs()
    for r in runs:
        r["convergence"] = {"best_length": 5 + r["trial"], "best_cost": 9, "measure": "length",
                            "initial_fitness": 45.0}
    table = report.scenario_table(FLOW_SETTINGS, runs, FLOW_EXACT, report.load_paper_tables(),
                                  BLIND)
    gam = table.ours["gam"]
    assert gam["first_at_best_length"] == pytest.approx(6.5)
    assert report.cell_text("first_at_best_cost", gam) == "9.0 ± 0.0"
    assert table.ours["ga"]["success_rate"] == 0.25
    assert table.ours["ga"]["infeasible_segments"] == 0.75
    md = table.to_markdown()
    assert "| Iteration from which the best length holds |" in md
    assert "convergence measure (`length`; config/README.md)" in md


def test_report_md_has_table_parts_and_says_the_travel_time_plainly(tmp_path):
    import json

    from pierpath.app import reports

    paths = []
    for name in ("pier3d_upstream", "pier3d_downstream"):
        settings = {**FLOW_SETTINGS, "name": name, "table": 6}
        table = report.scenario_table(settings, flow_runs(), FLOW_EXACT,
                                      report.load_paper_tables(), BLIND)
        paths.append(tmp_path / f"{name}.json")
        paths[-1].write_text(json.dumps(table.summary()), encoding="utf-8")
    reports.tables_stage(paths, tmp_path / "tables", tmp_path / "report.md")
    md = (tmp_path / "tables" / "table6.md").read_text(encoding="utf-8")
    assert md.index("# Table 6(a): t") < md.index("# Table 6(b): t")
    text = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "`pier3d_downstream` (a), `pier3d_upstream` (b)" in text
    # GAM's mean 101.5 s over the exact fastest's 80 s; the min-E path's 900 s
    assert ("Table 6(b), `pier3d_upstream`: GAM takes 102 s (mean of 4 flyable trials of 4, "
            "range 100–103 s), 1.3× the exact fastest; the exact min E path takes 900 s "
            "(11.2×)") in text
    assert "| noise |" in text
    assert text.splitlines()[0].endswith("checked against our run")
    assert "*partly* when some do" in text      # every verdict word the table uses is defined


def _band_exact_and_gam_runs():
    """A 2 m/s current across x = 9..10 of a 20 × 40 map (but its top row), vmax 1 m/s: the
    exact shortest and min-E records and three short GAM runs, some ending straight across
    against the paper's rule."""
    u = np.zeros((20, 40))
    u[8:10, :39] = 2.0
    g = GridMap(obstacle=np.zeros((20, 40), bool), u=u, v=np.zeros((20, 40)))
    task = registry.Task(start=(20, 1), goal=(1, 1), vmax=1.0)
    exact = [{**registry.plan(name, g, task), "trial": 0} for name in ("exact", "exact-fitness")]
    runs = [{**registry.plan("gam", g, task, GAParams(population=20, iterations=10),
                             lambda *tag, s=seed: np.random.default_rng(s)), "trial": seed}
            for seed in range(3)]
    return exact, runs


def test_a_path_that_breaks_its_planners_rule_has_no_gap_to_the_rule_abiding_optimum():
    """A current of 2 m/s across x = 9..10 everywhere but the top row: against it the
    1 m/s vehicle must go round by the top (86.46 m). A short GAM run can end with a path
    straight across (51.63 m, breaking the paper's rule its planner obeys): its gap to
    the rule-abiding optimum would be −40 %; the gaps are over the rule-abiding trials."""
    exact, runs = _band_exact_and_gam_runs()
    broken = [r for r in runs if not r["paper_rule_feasible"]]
    assert broken and min(r["length_m"] for r in broken) < exact[0]["length_m"]
    settings = {"name": "across", "algorithms": ["gam"], "vmax": 1.0,
                "weights": {"length": 1.0, "smoothness": 0.05}}
    gam = report.scenario_table(settings, runs, exact, {}).ours["gam"]
    kept = [r for r in runs if r["paper_rule_feasible"]]
    assert gam["spread"]["length_gap_pct"]["n"] == len(kept)
    assert gam["length_gap_pct"] == pytest.approx(np.mean(
        [(r["length_m"] - exact[0]["length_m"]) / exact[0]["length_m"] * 100 for r in kept]))
    assert min(gam["values"]["length_gap_pct"] + gam["values"]["fitness_gap_pct"]) >= 0


def test_a_physics_rule_planner_is_measured_against_the_physics_rule_optimum():
    """A 2 m/s current up x = 4 (all but the top row), vmax 1 m/s, the paper's rule: its
    shortest path (7.66 m) crosses the current diagonally at 45°, which the vehicle cannot fly;
    under the physics rule the optimum goes round by the top (10.49 m). GAM with the physics
    rule is measured against that one (the workflow's report stage adds it), not against
    a path it must not take (a gap of 37 % or more)."""
    v = np.zeros((7, 5))
    v[3, :4] = 2.0
    g = GridMap(obstacle=np.zeros((7, 5), bool), u=np.zeros((7, 5)), v=v)
    settings = {"name": "across", "algorithms": ["gam-physics"], "vmax": 1.0, "rule": "paper",
                "threshold_deg": 90.0, "clearance": "no-squeeze", "start": [1, 1],
                "goal": [7, 1], "weights": {"length": 1.0, "smoothness": 0.05},
                "ga": {"population": 10, "iterations": 10}}
    task = stages._task(settings)
    exact = [registry.plan(name, g, task) for name in ("exact", "exact-fitness")]
    physics = stages.physics_references(settings, g)
    assert exact[0]["length_m"] == pytest.approx(2 + 4 * 2 ** 0.5) and not exact[0]["flyable"]
    assert physics[0]["length_m"] == pytest.approx(2 + 6 * 2 ** 0.5) and physics[0]["flyable"]
    runs = [{**registry.plan("gam-physics", g, task, stages.ga_params(settings),
                             lambda *tag, s=seed: np.random.default_rng(s)), "trial": seed}
            for seed in range(3)]
    assert all(r["flyable"] for r in runs)
    table = report.scenario_table(settings, runs, exact, {}, None, physics)
    gaps = table.ours["gam-physics"]["values"]
    assert gaps["length_gap_pct"] == pytest.approx(
        [(r["length_m"] - physics[0]["length_m"]) / physics[0]["length_m"] * 100 for r in runs])
    assert min(gaps["length_gap_pct"] + gaps["fitness_gap_pct"]) >= 0
    md = table.to_markdown()
    assert "| exact shortest, physics rule | 10.49 |" in md
    assert "Gaps of the planners with the physics rule (GAM (physics rule))" in md
    assert table.summary()["exact_physics_rule"]["exact"]["length_m"] == physics[0]["length_m"]
    # where the optima agree (the reproduction's flows) the table shows one set, as before
    same = report.scenario_table(settings, runs, exact, {}, None, exact)
    assert same.to_markdown() == report.scenario_table(settings, runs, exact, {}).to_markdown()
    assert "exact_physics_rule" not in same.summary()


def test_the_within_2pct_measure_counts_against_the_optimum_of_the_planners_rule(tmp_path):
    """The map of the test above: the paper's rule lets the 45° crossing through, the physics
    rule does not, and without the current the straight line is best. Each planner's
    within-2% reference is the min E under the rule it obeys, as its gaps are."""
    import json

    v = np.zeros((7, 5))
    v[3, :4] = 2.0
    g = GridMap(obstacle=np.zeros((7, 5), bool), u=np.zeros((7, 5)), v=v)
    settings = {"name": "across", "algorithms": ["gam", "gam-physics", "ga"], "vmax": 1.0,
                "rule": "paper", "threshold_deg": 90.0, "clearance": "no-squeeze",
                "start": [1, 1], "goal": [7, 1], "weights": {"length": 1.0, "smoothness": 0.05},
                "ga": {"population": 10, "iterations": 10}}
    task = stages._task(settings)
    paper = registry.plan("exact-fitness", g, task)
    (tmp_path / "exact-fitness.json").write_text(json.dumps(paper))
    physics = stages.physics_references(settings, g)[1]
    blind = stages.blind_references(settings, g)[1]
    assert blind["fitness"] < paper["fitness"] < physics["fitness"]
    got = {alg: stages.convergence_reference(settings, g, alg, tmp_path / "exact-fitness.json")
           for alg in settings["algorithms"]}
    assert got == {"gam": paper["fitness"], "gam-physics": physics["fitness"],
                   "ga": blind["fitness"]}
    assert stages.convergence_reference(settings, g, "ga", None) is None


def test_within_2pct_counts_only_the_trials_that_keep_their_planners_rule():
    """The 2 m/s band of the gap test: a GAM trial that ends straight across (breaking the
    paper's rule, E far below the rule-abiding E*) is not a trial that "got within 2%"; the
    measure is over the rule-keeping trials, as the gaps are."""
    exact, runs = _band_exact_and_gam_runs()
    kept = [r for r in runs if r["paper_rule_feasible"]]
    assert 0 < len(kept) < len(runs)
    settings = {"name": "across", "algorithms": ["gam"], "vmax": 1.0,
                "weights": {"length": 1.0, "smoothness": 0.05}}
    gam = report.scenario_table(settings, runs, exact, {}).ours["gam"]
    reached = [report.iterations_to_near(r["fitness_history"], exact[1]["fitness"],
                                         initial=r["convergence"]["initial_fitness"])
               for r in kept]
    assert gam["text"]["iterations_to_2pct"].endswith(
        f"never: {sum(v is None for v in reached)}/{len(kept)}")
    assert gam["never_near_share"] == sum(v is None for v in reached) / len(kept)


def test_a_min_e_reference_over_a_walk_is_named_a_lower_bound():
    rng = np.random.default_rng(0)
    runs = fake_runs("ga", 10, rng, 28) + fake_runs("gam", 10, rng, 12)
    walk = [dict(EXACT[0]), {**EXACT[1], "revisited_cells": 2}]
    md = report.scenario_table(SETTINGS, runs, walk, report.load_paper_tables()).to_markdown()
    assert "exact min E: the minimum of E over walks revisits cells" in md
    md = report.scenario_table(SETTINGS, runs, EXACT, report.load_paper_tables()).to_markdown()
    assert "over walks" not in md


def test_a_tours_e_gap_counts_the_legs_on_both_sides():
    """The exact min-E tour minimizes the sum of its legs' E; its record's ``fitness`` is the
    joined path's E (turns at the targets included). A GA tour with the same legs has no gap
    (red team: summarize took the joined E as E* and gave −7.7%)."""
    gm = GridMap(np.zeros((9, 9), bool))
    w = (1.0, 0.05)
    task = registry.Task(targets=((1, 1), (9, 1), (2, 2)), weights=w)
    best = registry.plan("exact-fitness", gm, task)
    assert best["fitness"] > report.cost_of(best, w) + 0.5      # a sharp turn at a target
    runs = [{**registry.plan("tsp-gam+gam", gm, task, GAParams(population=10, iterations=10),
                             lambda *t, s=s: np.random.default_rng([s, len(t)])), "trial": s}
            for s in range(3)]
    summary = report.summarize(runs, {"exact-fitness": best, "exact": registry.plan(
        "exact", gm, task)}, w)
    assert summary["fitness_gap_pct"] >= 0


def test_the_tour_travel_time_says_its_mean_spans_every_order_flown():
    """A tour's mean travel time is over every trial, whichever order it flew: the sentence
    says how many flew the modal order instead of calling the mean that order's."""
    from pierpath.app import reports

    summary = {"exact": {"exact-time": {"travel_time_s": 72.0, "length_m": 63.53,
                                        "order": [0, 3, 1, 2]}},
               "ours": {"tsp-gam+gam": {
                   "spread": {"travel_time_s": {"mean": 250.0, "n": 10, "of": 10,
                                                "min": 83.4, "max": 340.0}},
                   "travel_time_ratio": 3.47, "traversal_order": "P1P2P3P4",
                   "text": {"traversal_order": "P1P2P3P4 (9 of 10)"}}}}
    text = "\n".join(reports.proxy_section({"piers4": summary}, report,
                                           {"piers4": "Table 5"}))
    assert ("TSP-GAM+GAM's tours (order P1P2P3P4, 9 of 10) take 250 s (mean of 10 flyable "
            "trials of 10, range 83.4–340 s), 3.5× the exact fastest") in text
    assert "order P1P4P2P3" in text
