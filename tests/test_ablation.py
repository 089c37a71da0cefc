"""The ablation table's rows: gaps and shares computed as the scenario tables compute them."""

import numpy as np
import pytest

from pierpath.app.reports import ablation_rows
from pierpath.ground.gridmap import GridMap
from planning import registry
from planning.algorithms import GAParams

VARIANTS = {"abl-t-paper": {"base": "t", "variant": "paper", "algorithms": ["tsp-gam+gam"]},
            "abl-p-paper": {"base": "p", "variant": "paper", "algorithms": ["gam"]}}


def leg(fitness, length):
    return {"fitness": fitness, "length_m": length}


def test_a_tour_gap_is_on_the_sum_of_its_legs_and_a_path_gap_on_its_own_e():
    tour = {"scenario": "abl-t-paper", "algorithm": "tsp-gam+gam", "path": [[1, 1]],
            "fitness": 80.0, "length_m": 21.0, "inflections": 3, "paper_rule_feasible": True,
            "flyable": True, "converged_iteration": 5, "legs": [leg(11.0, 10.0), leg(11.0, 11.0)]}
    path = {"scenario": "abl-p-paper", "algorithm": "gam", "path": [[1, 1]], "fitness": 10.5,
            "length_m": 10.0, "inflections": 1, "paper_rule_feasible": True, "flyable": None,
            "converged_iteration": 4, "convergence": {"best_length": 4, "within_2pct_e": None}}
    exact = {"t": {"exact": {"length_m": 20.0},
                   "exact-fitness": {"fitness": 70.0, "legs": [leg(10.0, 10.0), leg(10.0, 10.0)]}},
             "p": {"exact": {"length_m": 10.0}, "exact-fitness": {"fitness": 10.0}}}
    rows = {r["planner"]: r for r in ablation_rows(VARIANTS, [tour, path], exact)}
    assert rows["tsp-gam+gam"]["e_gap_pct"][0] == pytest.approx(10.0)   # 22 against 20, not 80/70
    assert rows["tsp-gam+gam"]["length_gap_pct"][0] == pytest.approx(5.0)
    assert rows["tsp-gam+gam"]["never_within_2pct"] is None             # tours record no measure
    assert rows["gam"]["e_gap_pct"][0] == pytest.approx(5.0)
    assert rows["gam"]["never_within_2pct"] == 1.0


def test_a_flow_blind_planner_is_measured_against_the_optimum_it_obeys():
    """On a flow task, GA (flow-blind) gets its gaps against the no-rule optimum and GAM against
    the rule-abiding one, as the scenario tables do, so neither gap is negative."""
    variants = {"abl-f-paper": {"base": "f", "variant": "paper", "algorithms": ["ga", "gam"]}}
    ga = {"scenario": "abl-f-paper", "algorithm": "ga", "path": [[1, 1]], "fitness": 9.9,
          "length_m": 9.0, "inflections": 2, "paper_rule_feasible": False, "flyable": False}
    gam = {"scenario": "abl-f-paper", "algorithm": "gam", "path": [[1, 1]], "fitness": 12.6,
           "length_m": 12.0, "inflections": 2, "paper_rule_feasible": True, "flyable": True}
    exact = {"f": {"exact": {"length_m": 12.0}, "exact-fitness": {"fitness": 12.0}}}
    blind = {"f": {"exact": {"length_m": 9.0}, "exact-fitness": {"fitness": 9.0}}}
    rows = {r["planner"]: r for r in ablation_rows(variants, [ga, gam], exact, blind)}
    assert rows["ga"]["length_gap_pct"][0] == pytest.approx(0.0)
    assert rows["ga"]["e_gap_pct"][0] == pytest.approx(10.0)
    assert rows["gam"]["e_gap_pct"][0] == pytest.approx(5.0)
    without = {r["planner"]: r for r in ablation_rows(variants, [ga, gam], exact)}
    assert without["ga"]["length_gap_pct"][0] == pytest.approx(-25.0)


def test_a_path_that_breaks_its_planners_rule_has_no_gap():
    """GAM runs on a map whose rule-abiding path goes round a 2 m/s current (86.46 m, vmax
    1 m/s): a short run's path straight across breaks the rule GAM obeys and is shorter than
    that optimum; the gaps are over the runs that keep the rule (no negative gap)."""
    u = np.zeros((20, 40))
    u[8:10, :39] = 2.0
    g = GridMap(obstacle=np.zeros((20, 40), bool), u=u, v=np.zeros((20, 40)))
    task = registry.Task(start=(20, 1), goal=(1, 1), vmax=1.0)
    exact = {"f": {name: registry.plan(name, g, task) for name in ("exact", "exact-fitness")}}
    runs = [{**registry.plan("gam", g, task, GAParams(population=20, iterations=10),
                             lambda *tag, s=seed: np.random.default_rng(s)),
             "scenario": "abl-f-paper"} for seed in range(3)]
    assert any(not r["paper_rule_feasible"] and r["length_m"] < exact["f"]["exact"]["length_m"]
               for r in runs)
    variants = {"abl-f-paper": {"base": "f", "variant": "paper", "algorithms": ["gam"]}}
    row = ablation_rows(variants, runs, exact)[0]
    kept = [r["length_m"] for r in runs if r["paper_rule_feasible"]]
    assert row["length_gap_pct"][0] == pytest.approx(
        100 * (np.mean(kept) / exact["f"]["exact"]["length_m"] - 1))
    assert row["e_gap_pct"][0] >= 0
