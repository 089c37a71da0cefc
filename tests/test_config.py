"""Config validation: each mistake is one line naming the scenario, key and what is allowed."""

import copy

import pytest

from pierpath.app.config import load_config, scenario_settings, validate_config
from pierpath.ground.errors import UserError

CONFIG = load_config("config/config.yaml")


def test_shipped_config_is_valid():
    validate_config(copy.deepcopy(CONFIG))


def test_defaults_are_inherited():
    s = scenario_settings(CONFIG, "grid20")
    assert s["ga"] == {"population": 50, "iterations": 50, "pc": 0.8, "pm": 0.2}
    assert s["trials"] == 10


@pytest.mark.parametrize("edit, message", [
    (lambda c: c["scenarios"]["grid20"].update(colour="red"), "scenarios.grid20: unknown key 'colour'"),
    (lambda c: c["scenarios"]["grid20"].update(ga={"pc": 1.5}), "scenarios.grid20.ga.pc: 1.5 is greater than the maximum of 1"),
    (lambda c: c["scenarios"]["grid20"].update(trials=0), "scenarios.grid20.trials: 0 is less than the minimum of 1"),
    (lambda c: c["scenarios"]["grid20"].update(map="config/maps/none.txt"), "scenarios.grid20.map: no such file"),
    (lambda c: c["scenarios"]["grid20"].pop("goal"), "needs 'start' and 'goal'"),
    (lambda c: c["scenarios"]["grid20"].update(algorithms=["gam", "dijkstra"]), "unknown planner 'dijkstra'"),
    (lambda c: c["scenarios"]["grid20"].update(flow={"source": "builtin"}), "exactly one of 'map'"),
    (lambda c: c["scenarios"]["pier2_upstream"]["flow"].update(wake={"cdd": 0.3}), "unknown key 'cdd'"),
    (lambda c: c["scenarios"]["grid20"].update(weights={"length": 0}), "less than or equal to the minimum of 0"),
])
def test_config_mistakes(edit, message):
    config = copy.deepcopy(CONFIG)
    edit(config)
    with pytest.raises(UserError, match=message.replace(".", r"\.").replace("(", r"\(")) as info:
        validate_config(config, source="config/config.yaml")
    assert "\n" not in str(info.value)


def test_unknown_scenario():
    with pytest.raises(UserError, match="unknown scenario 'nope'"):
        scenario_settings(CONFIG, "nope")


def test_bad_yaml(tmp_path):
    bad = tmp_path / "c.yaml"
    bad.write_text("scenarios: [unclosed\n")
    with pytest.raises(UserError, match="not valid YAML"):
        load_config(bad)


def test_sweeps_expand_into_scenarios():
    from pierpath.app.config import expand_sweeps, sweep_scenarios

    config = copy.deepcopy(CONFIG)
    config["sweeps"] = {"n_sweep": {"scenario": "pier2_upstream", "parameter": "gridmap.n",
                                    "values": [20, 30]}}
    validate_config(config)
    points = sweep_scenarios(config)["n_sweep"]
    assert [v for v, _ in points] == [20, 30]
    expanded = expand_sweeps(config)
    for value, name in points:
        derived = scenario_settings(expanded, name)
        assert derived["gridmap"]["n"] == value and "table" not in derived
    assert scenario_settings(expanded, "pier2_upstream")["gridmap"]["n"] == 30


@pytest.mark.parametrize("sweep, message", [
    ({"scenario": "nope", "parameter": "vmax", "values": [1]}, "unknown scenario 'nope'"),
    ({"scenario": "grid20", "parameter": "gridmap.n", "values": [20]}, "has no 'gridmap' block"),
    ({"scenario": "pier2_upstream", "parameter": "gridmap.n", "values": [2.5]}, "whole numbers"),
    ({"scenario": "pier2_upstream", "parameter": "vmax", "values": [-1]}, "vmax: -1 is less than"),
])
def test_bad_sweeps(sweep, message):
    config = copy.deepcopy(CONFIG)
    config["sweeps"] = {"s": sweep}
    with pytest.raises(UserError, match=message):
        validate_config(config)
