"""The ablation table's rows: gaps and shares computed as the scenario tables compute them."""

import pytest

from pierpath.app.reports import ablation_rows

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
