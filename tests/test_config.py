"""Config validation: each mistake is one line naming the scenario, key and what is allowed."""

import copy

import pytest

from pierpath.config import load_config, scenario_settings, validate_config
from pierpath.errors import UserError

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
