"""Config validation: each mistake is one line naming the scenario, key and what is allowed."""

import copy
import dataclasses
import re

import jsonschema
import pytest
import yaml

from cfd import geometry
from cfd.exports import FORMATS
from pierpath.app import settings as owner
from pierpath.app.cli import build_parser
from pierpath.app.config import SCHEMA_PATH, load_config, validate_config
from pierpath.app.settings import scenario_settings
from pierpath.ground.errors import UserError
from planning.algorithms import GAParams

SCHEMA = yaml.safe_load(SCHEMA_PATH.read_text(encoding="utf-8"))

CONFIG = load_config("config/config.yaml")


def test_shipped_config_is_valid():
    validate_config(copy.deepcopy(CONFIG))


def test_defaults_are_inherited():
    s = scenario_settings(CONFIG, "grid20")
    assert s["ga"] == dataclasses.asdict(GAParams())
    assert (s["ga"]["population"], s["ga"]["iterations"], s["ga"]["pc"], s["ga"]["pm"]) == \
        (50, 50, 0.8, 0.2)                          # the paper's section 4.1.1
    assert s["trials"] == 10 and s["threshold_deg"] == 90
    assert s["title"] == "Static 20 × 20 grid map"


def test_layers_override_in_order():
    config = copy.deepcopy(CONFIG)
    config["defaults"] = {"trials": 3, "ga": {"pc": 0.5}}
    config["scenarios"]["grid20"]["ga"] = {"pm": 0.1}
    s = scenario_settings(config, "grid20")
    assert s["trials"] == 3 and (s["ga"]["pc"], s["ga"]["pm"], s["ga"]["population"]) == \
        (0.5, 0.1, 50)
    assert scenario_settings(config, "grid30")["ga"]["pm"] == 0.2


def test_flow_defaults_filled_once():
    s = scenario_settings(CONFIG, "pier2_upstream")
    assert set(owner.FLOW_DEFAULTS) <= set(s["flow"])
    assert set(owner.GRIDMAP_DEFAULTS) <= set(s["gridmap"])
    assert s["flow"]["layout"] == "tandem" and s["flow"]["mesh_size"] == 1.0
    assert s["gridmap"]["m"] == 5                     # the config's value wins
    export = copy.deepcopy(CONFIG)
    export["scenarios"]["pier2_upstream"]["flow"] = {"source": "export", "path": "f.csv"}
    s = scenario_settings(export, "pier2_upstream")
    assert s["flow"]["layout"] is None and owner.export_piers(s) is None


def test_library_defaults_agree_with_the_owner():
    assert owner.FLOW_DEFAULTS["diameter"] == geometry.PAPER_D
    assert owner.FLOW_DEFAULTS["inlet_speed"] == geometry.tandem_piers().inlet_speed
    assert dataclasses.asdict(GAParams()) == owner.GA_DEFAULTS


def _ga_schema():
    return SCHEMA["$defs"]["ga"]["properties"]


def test_ga_schema_names_every_parameter_with_its_type():
    fields = {f.name: f.default for f in dataclasses.fields(GAParams)}
    assert set(_ga_schema()) == set(fields)
    for name, default in fields.items():
        if isinstance(default, str):
            assert default in _ga_schema()[name]["enum"]
        else:
            kind = ("boolean" if isinstance(default, bool) else
                    "integer" if isinstance(default, int) else "number")
            assert _ga_schema()[name]["type"] == kind
        jsonschema.validate(default, _ga_schema()[name])     # the default is in range


@pytest.mark.parametrize("name", [f.name for f in dataclasses.fields(GAParams)])
def test_ga_schema_bounds_are_the_library_bounds(name):
    """At each schema bound GAParams accepts the value; one step beyond both reject it."""
    spec = _ga_schema()[name]
    if "type" not in spec:      # an enum (convergence_measure)
        with pytest.raises(UserError, match=name):
            GAParams(**{name: "other"})
        return
    step = 1 if spec["type"] == "integer" else 1e-9
    for key, sign in (("minimum", -1), ("maximum", +1)):
        if key not in spec:
            continue
        GAParams(**{name: spec[key]})
        beyond = spec[key] + sign * step
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(beyond, spec)
        with pytest.raises(UserError, match=name):
            GAParams(**{name: beyond})


def test_cli_defaults_come_from_the_owner():
    parser = build_parser()
    plan = parser.parse_args(["plan", "m.txt", "--start", "1,1"])
    assert (plan.population, plan.iterations, plan.pc, plan.pm) == tuple(
        owner.GA_DEFAULTS[k] for k in ("population", "iterations", "pc", "pm"))
    assert (plan.w_length, plan.w_smoothness) == tuple(owner.SCENARIO_DEFAULTS["weights"].values())
    assert plan.threshold == owner.SCENARIO_DEFAULTS["threshold_deg"]
    flow = parser.parse_args(["flow", "--layout", "tandem", "-o", "f.vtu"])
    for arg, key in (("inlet", "inlet_speed"), ("mesh_size", "mesh_size"), ("profile", "profile"),
                     ("turbulence", "turbulence"), ("iterations", "iterations"),
                     ("average_last", "average_last"), ("threads", "threads")):
        assert getattr(flow, arg) == owner.FLOW_DEFAULTS[key]
    grid = parser.parse_args(["gridmap", "f.vtu", "--window", "0,0,1,1", "--n", "2", "-o", "g.npz"])
    assert (grid.m, grid.inflate, grid.format) == (owner.GRIDMAP_DEFAULTS["m"],
                                                   owner.GRIDMAP_DEFAULTS["inflate"],
                                                   owner.FLOW_DEFAULTS["format"])


def test_schema_export_formats_are_the_readers():
    assert tuple(SCHEMA["$defs"]["flow"]["properties"]["format"]["enum"]) == FORMATS


def test_crosscheck_defaults():
    assert owner.crosscheck_settings({"scenarios": {}}) == owner.CROSSCHECK_DEFAULTS
    assert owner.crosscheck_settings(CONFIG)["average_last"] == 500


@pytest.mark.parametrize("edit, message", [
    (lambda c: c["scenarios"]["grid20"].update(colour="red"),
     "scenarios.grid20: unknown key 'colour'"),
    (lambda c: c["scenarios"]["grid20"].update(ga={"pc": 1.5}),
     "scenarios.grid20.ga.pc: 1.5 is greater than the maximum of 1"),
    (lambda c: c["scenarios"]["grid20"].update(trials=0),
     "scenarios.grid20.trials: 0 is less than the minimum of 1"),
    (lambda c: c["scenarios"]["grid20"].update(map="config/maps/none.txt"),
     "scenarios.grid20.map: 'config/maps/none.txt' no such map file"),
    (lambda c: c["scenarios"]["grid20"].pop("goal"), "needs 'start' and 'goal'"),
    (lambda c: c["scenarios"]["grid20"].update(algorithms=["gam", "dijkstra"]),
     "unknown planner 'dijkstra'"),
    (lambda c: c["scenarios"]["grid20"].update(flow={"source": "builtin"}), "exactly one of 'map'"),
    (lambda c: c["scenarios"]["pier2_upstream"]["flow"].update(wake={"cdd": 0.3}),
     "unknown key 'cdd'"),
    (lambda c: c["scenarios"]["grid20"].update(weights={"length": 0}),
     "less than or equal to the minimum of 0"),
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
                                    "values": [30, 40]}}
    validate_config(config)
    points = sweep_scenarios(config)["n_sweep"]
    assert [v for v, _ in points] == [30, 40]
    expanded = expand_sweeps(config)
    for value, name in points:
        derived = scenario_settings(expanded, name)
        assert derived["gridmap"]["n"] == value and derived["table"] is None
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


def test_no_literal_defaults_outside_the_owner():
    """`.get(key, <number or word>)` would be a second default; records may default to [] / {}."""
    import re
    from pathlib import Path

    root = owner.ROOT
    files = [*(root / "pierpath" / "app").glob("*.py"), root / "Snakefile",
             *(root / "workflow").rglob("*.smk"), *(root / "workflow").rglob("*.py")]
    literal = re.compile(r"""\.get\(\s*["'][^"']+["']\s*,\s*(-?\d|["'])""")
    found = [f"{Path(f).relative_to(root)}:{i}: {line.strip()}"
             for f in files if Path(f).name != "settings.py"
             for i, line in enumerate(Path(f).read_text(encoding="utf-8").splitlines(), 1)
             if literal.search(line)]
    assert not found, found


def test_flow_cases_are_named_by_content_not_order():
    """Issue 15: reordering the scenarios or overriding one (as --configfile does) keeps the
    shared flow case's name, so its mesh and flow are not recomputed."""
    from pierpath.app.config import flow_case_name
    from pierpath.app.settings import scenario_settings

    flow = {"source": "builtin", "layout": "tandem"}
    base = {"scenarios": {
        "a": {"flow": flow, "gridmap": {"window": [0, 0, 10, 10], "n": 10},
              "start": [1, 1], "goal": [2, 2]},
        "b": {"flow": flow, "gridmap": {"window": [0, 0, 10, 10], "n": 10},
              "start": [1, 1], "goal": [3, 3], "vmax": 1.0}}}
    names = {n: flow_case_name(scenario_settings(base, n)["flow"]) for n in ("a", "b")}
    assert names["a"] == names["b"] and names["a"].startswith("tandem-builtin-")
    swapped = {"scenarios": {"b": {**base["scenarios"]["b"], "vmax": 2.0},
                             "a": base["scenarios"]["a"]}}
    assert flow_case_name(scenario_settings(swapped, "a")["flow"]) == names["a"]
    other = {"scenarios": {"a": {**base["scenarios"]["a"],
                                 "flow": {**flow, "inlet_speed": 2.0}}}}
    assert flow_case_name(scenario_settings(other, "a")["flow"]) != names["a"]


def test_config_overrides_are_typed_by_the_schema():
    from pierpath.app.config import validate_config

    config = {"defaults": {"trials": "5", "ga": {"population": "12", "pc": "0.8"}},
              "scenarios": {"s": {"map": "config/maps/grid20.txt", "start": ["1", 1],
                                  "goal": [20, 20], "title": "10"}}}
    validate_config(config)
    assert config["defaults"] == {"trials": 5, "ga": {"population": 12, "pc": 0.8}}
    assert config["scenarios"]["s"]["start"] == [1, 1] and config["scenarios"]["s"]["title"] == "10"


@pytest.mark.parametrize("edit, fragment", [
    ({"gridmap": {"window": [0, 0, 10, 10], "n": 100000}}, "gridmap.n: 100000 is greater"),
    ({"flow": {"source": "builtin", "inlet_speed": float("inf")}}, "inlet_speed: inf is greater"),
])
def test_config_upper_bounds(edit, fragment):
    from pierpath.app.config import validate_config

    scenario = {"flow": {"source": "builtin"}, "gridmap": {"window": [0, 0, 10, 10], "n": 10},
                "start": [1, 1], "goal": [2, 2], **edit}
    with pytest.raises(UserError, match=fragment):
        validate_config({"scenarios": {"s": scenario}})


def test_every_wake_constant_is_a_config_key():
    """`flow.wake` accepts each field of `cfd.builtin.WakeParams` (and only those), so the
    schema cannot fall behind the model: every fitted constant can be set from a config."""
    from cfd.builtin import CALIBRATED_WAKE, WakeParams

    keys = set(SCHEMA["$defs"]["wake"]["properties"])
    assert keys == {f.name for f in dataclasses.fields(WakeParams)}
    config = copy.deepcopy(CONFIG)
    config["scenarios"]["pier2_upstream"]["flow"]["wake"] = dataclasses.asdict(CALIBRATED_WAKE)
    validate_config(config)



@pytest.mark.parametrize("edit, message", [
    (lambda c: c["scenarios"]["pier2_upstream"].update(vmax=float("nan")),
     "scenarios.pier2_upstream.vmax: nan is not a finite number"),
    (lambda c: c["scenarios"]["grid20"].update(threshold_deg=float("nan")),
     "scenarios.grid20.threshold_deg: nan is not a finite number"),
    (lambda c: c["scenarios"]["grid20"].update(weights={"smoothness": float("inf")}),
     "scenarios.grid20.weights.smoothness: inf is not a finite number"),
    (lambda c: c["scenarios"]["piers4"]["gridmap"].update(window=[18, 13, float("nan"), 43]),
     "scenarios.piers4.gridmap.window.2: nan is not a finite number"),
    (lambda c: c["sweeps"].update(s={"scenario": "grid20", "parameter": "trials",
                                     "values": [float("nan")]}),
     "sweeps.s.values.0: nan is not a finite number"),
])
def test_non_finite_numbers_are_refused(edit, message):
    """YAML's .nan passes every bound of the schema (NaN compares false): refused by key, on
    start, rather than mid-run (a sweep's NaN trials crashed the Snakefile with a traceback)."""
    config = copy.deepcopy(CONFIG)
    edit(config)
    with pytest.raises(UserError, match=re.escape(message)) as info:
        validate_config(config, source="config/config.yaml")
    assert str(info.value).startswith("config/config.yaml: ")


def test_a_whole_float_count_is_an_integer():
    """`trials: 2.0` passed jsonschema's 'integer' and crashed the plan job (range(2.0))."""
    config = copy.deepcopy(CONFIG)
    config["scenarios"]["grid20"].update(trials=3.0, ga={"population": 12.0})
    config["defaults"] = {"trials": "2.0"}                 # as `--config` hands it over
    validate_config(config)
    assert type(config["scenarios"]["grid20"]["trials"]) is int
    assert type(config["scenarios"]["grid20"]["ga"]["population"]) is int
    assert config["defaults"]["trials"] == 2 and type(config["defaults"]["trials"]) is int
    config["scenarios"]["grid20"]["trials"] = 2.5
    with pytest.raises(UserError, match=r"scenarios\.grid20\.trials: 2\.5 is not of type"):
        validate_config(config)


@pytest.mark.parametrize("ablation, message", [
    ({"nope": 3}, "config/config.yaml: ablation.scenarios: unknown scenario 'nope'"),
    ({"grid20": 10 ** 9}, "ablation.scenarios.grid20: 1000000000 is greater than the maximum"),
    ({}, "ablation.scenarios: {} should be non-empty"),       # a traceback in the figure before
])
def test_bad_ablation(ablation, message):
    config = copy.deepcopy(CONFIG)
    config["ablation"] = {"scenarios": ablation}
    with pytest.raises(UserError, match=re.escape(message)):
        validate_config(config, source="config/config.yaml")


def test_a_static_scenarios_task_points_are_checked_on_its_map_on_start():
    """Start, goal and targets of a static map are checked when the config is read, as the
    planning jobs would check them, so the mistake is one line before any job runs."""
    import numpy as np

    from pierpath.app.settings import resolve
    from pierpath.ground.gridmap import load_gridmap

    grid = load_gridmap(resolve(CONFIG["scenarios"]["grid20"]["map"]))
    blocked = tuple(int(c) + 1 for c in np.argwhere(grid.obstacle)[0])
    cases = [({"start": list(blocked)}, rf"grid20: start \({blocked[0]}, {blocked[1]}\) is on "
                                        r"an obstacle of config/maps/grid20\.txt"),
             ({"goal": [21, 1]}, r"grid20: goal \(21, 1\) is outside the 20×20 grid"),
             ({"goal": [1, 1]}, r"grid20: start and goal are the same cell \(1, 1\)")]
    for edit, message in cases:
        config = copy.deepcopy(CONFIG)
        config["scenarios"]["grid20"].update(edit)
        with pytest.raises(UserError, match=message) as info:
            validate_config(config, source="config/config.yaml")
        assert "\n" not in str(info.value)
    config = copy.deepcopy(CONFIG)
    scenario = config["scenarios"]["grid20"]
    del scenario["start"], scenario["goal"]
    scenario.update(targets=[[1, 1], [20, 20], [1, 1]], algorithms=["ga+ga"])
    with pytest.raises(UserError, match=r"targets\[0\] and targets\[2\] are the same cell"):
        validate_config(config, source="config/config.yaml")


def test_a_flow_scenarios_task_points_are_checked_on_its_pier_cells_on_start():
    """A flow scenario's point on a pier, outside the window's grid or twice the same cell is
    one line when the config is read, before the flow is computed (pier cells of the shipped
    scenarios: tests/test_resample.py checks `pier_cells` against the stage)."""
    cases = [("piers4", {"targets": [[8, 5], [12, 13], [29, 19], [1, 26]]},
              r"piers4: targets\[1\] \(12, 13\) is on an obstacle \(the grid of "
              r"gridmap\.window, whose obstacles are the piers of layout 'four' inflated by 0 m\)"),
             ("pier3d_upstream", {"start": [12, 15, 3]},
              r"pier3d_upstream: start \(12, 15, 3\) is on an obstacle"),
             ("pier2_upstream", {"goal": [2, 31]},
              r"pier2_upstream: goal \(2, 31\) is outside the 30×30 grid"),
             ("pier2_upstream", {"goal": [29, 16]},
              r"pier2_upstream: start and goal are the same cell \(29, 16\)")]
    for name, edit, message in cases:
        config = copy.deepcopy(CONFIG)
        config["scenarios"][name].update(edit)
        if "targets" in edit:
            config["scenarios"][name].pop("start", None)
        with pytest.raises(UserError, match=message) as info:
            validate_config(config, source="config/config.yaml")
        assert "\n" not in str(info.value)
    config = copy.deepcopy(CONFIG)
    inflated = config["scenarios"]["piers4"]
    inflated["gridmap"] = {**inflated["gridmap"], "inflate": 1.0}
    inflated["targets"] = [[8, 5], [11, 13], [29, 19], [1, 26]]    # beside a pier: inflated over
    with pytest.raises(UserError, match=r"targets\[1\] \(11, 13\) is on an obstacle .*"
                                        r"inflated by 1 m"):
        validate_config(config, source="config/config.yaml")


@pytest.mark.parametrize("edit, message", [
    ({"flow": {"source": "builtin", "layout": "custom", "piers": [[30, 30, 2]]}},
     r"piers4\.flow: layout 'custom' needs 'domain'"),
    ({"flow": {"source": "builtin", "layout": "custom", "domain": [60, 60]}},
     r"piers4\.flow: layout 'custom' needs 'domain'"),
    ({"flow": {"source": "builtin", "layout": "custom", "domain": [20, 20],
               "piers": [[30, 30, 2]]}},
     r"^config/config\.yaml: scenarios\.piers4\.flow: pier 1 at \(30, 30\).*boundary"),
    ({"gridmap": {"window": [18, 13, 48, 43], "n": 1000, "k": 5}},
     r"piers4\.gridmap: k \(layers\) = 5 applies to a 3D window only$"),
    ({"gridmap": {"window": [18, 13, 18.0003, 43], "n": 1000}},
     r"piers4\.gridmap: a 1000 × 100000000 grid is 1e\+11 cells \(limit 2e\+06, .*\): use a "
     r"smaller n \(or k\), or a smaller window$"),
    ({"flow": {"source": "builtin", "layout": "four"},
      "targets": [[8, 5], [12, 13], [29, 19], [1, 26]]},
     r"targets\[1\] \(12, 13\) is on an obstacle .* the piers of layout 'four' inflated"),
    ({"gridmap": {"window": [130, 13, 160, 43], "n": 30}},
     r"piers4\.gridmap\.window: x 130\.\.160 m lies outside the flow's domain 0\.\.128 m$"),
    ({"gridmap": {"window": [18, 13, 0, 48, 43, 5], "n": 30}},
     r"piers4\.gridmap\.window: the flow is 2D; give a 2D window \(x0, y0, x1, y1\)$"),
    ({"flow": {"source": "builtin", "layout": "four", "piers": [[0, 0, 1]]}},
     r"piers4\.flow\.piers: layout 'four' has its own; drop 'piers', or give layout 'custom'$"),
    ({"flow": {"source": "builtin", "layout": "tandem", "domain": [60, 60]}},
     r"piers4\.flow\.domain: layout 'tandem' has its own"),
    ({"flow": {"source": "builtin", "layout": "custom", "domain": [60, 60, 6],
               "piers": [[30, 30, 2]], "height": 10}},
     r"piers4\.flow: domain gives the height 6 m and height 10 m: give it once$"),
    ({"flow": {"source": "builtin", "layout": "custom", "domain": [60, 60],
               "piers": [[30, 30, 2]], "diameter": 3}},
     r"piers4\.flow\.diameter: a custom layout's piers carry their own diameters"),
])
def test_a_flow_scenario_s_layout_and_grid_mistakes_stay_one_line(edit, message):
    """The on-start point check comes after the layout's own checks, refuses a grid above the
    stage's limit before making it, and names the piers the grid map will have; keys the
    layout would ignore (its own piers and domain, two heights, a custom diameter) are
    refused."""
    config = copy.deepcopy(CONFIG)
    scenario = config["scenarios"]["piers4"]
    for key, value in edit.items():
        scenario[key] = {**scenario[key], **value} if key == "gridmap" else value
    with pytest.raises(UserError, match=message) as info:
        validate_config(config, source="config/config.yaml")
    assert "\n" not in str(info.value)


def test_a_huge_3d_grid_is_refused_on_start_before_it_is_made():
    config = copy.deepcopy(CONFIG)
    config["scenarios"]["pier3d_upstream"]["gridmap"] = {
        **config["scenarios"]["pier3d_upstream"]["gridmap"], "k": 10**8}
    with pytest.raises(UserError, match=r"pier3d_upstream\.gridmap: a 30 × 30 × 100000000 grid "
                                        r"is 9e\+10 cells"):
        validate_config(config, source="config/config.yaml")


def test_an_export_s_points_wait_for_its_piers_unless_the_config_gives_them(tmp_path):
    config = copy.deepcopy(CONFIG)
    scenario = config["scenarios"]["pier2_upstream"]
    (tmp_path / "flow.csv").write_text("x,y,u,v\n")       # read by the stage, not on start
    scenario["flow"] = {"source": "export", "path": str(tmp_path / "flow.csv")}
    scenario["goal"] = [12, 15]                                    # on a pier of the tandem
    validate_config(config, source="config/config.yaml")           # only the file knows them
    scenario["goal"] = [12, 31]
    with pytest.raises(UserError, match=r"goal \(12, 31\) is outside the 30×30 grid .*\(the "
                                        r"grid of gridmap\.window; the export's piers are known "
                                        r"once it is read\)$"):
        validate_config(config, source="config/config.yaml")
    scenario["goal"] = [12, 15]
    scenario["flow"]["layout"] = "tandem"                          # the stage inflates its piers
    with pytest.raises(UserError, match=r"goal \(12, 15\) is on an obstacle \(.* the piers of "
                                        r"layout 'tandem'"):
        validate_config(config, source="config/config.yaml")
    del scenario["flow"]["layout"]
    scenario["flow"]["piers"] = [[30.0, 30.0, 2.0]]                # the first pier alone
    with pytest.raises(UserError, match=r"goal \(12, 15\) is on an obstacle \(the grid of "
                                        r"gridmap\.window, whose obstacles are the piers of "
                                        r"flow\.piers"):
        validate_config(config, source="config/config.yaml")


def test_a_scenario_may_not_take_a_folder_of_the_workflow_s_own():
    """A scenario named `tables` shared results/tables with the six tables (and `flows` its
    work folder with the flow cases); every results/ or results/_work/ folder the rules write
    is reserved."""
    from pathlib import Path

    from pierpath.app.config import RESERVED_NAMES

    rules = "".join(p.read_text() for p in [Path("Snakefile"), *Path("workflow/rules").glob(
        "*.smk")])
    written = set(re.findall(r'"results/([A-Za-z][A-Za-z0-9_-]*)["/]', rules))
    written |= set(re.findall(r'\{WORK\}/([A-Za-z][A-Za-z0-9_-]*)', rules))
    assert written == set(RESERVED_NAMES)
    for name in ("tables", "flows"):
        config = copy.deepcopy(CONFIG)
        config["scenarios"][name] = config["scenarios"]["grid20"]
        with pytest.raises(UserError, match=rf"scenarios\.{name}: the name of one of the "
                                            r"workflow's own result folders"):
            validate_config(config)
    config = copy.deepcopy(CONFIG)                      # silently replaced by the variant
    config["scenarios"]["abl-grid20-paper"] = config["scenarios"]["grid20"]
    with pytest.raises(UserError, match=r"scenarios\.abl-grid20-paper: the name of one of the "
                                        r"ablation's scenarios"):
        validate_config(config)


def test_the_ablation_s_paper_row_is_the_paper_s_whatever_the_config_sets():
    """With our variant in `defaults.ga` (config/README.md shows how), the ablation's `paper`
    variant still runs every switch at the paper's value and each row flips one switch from
    there (the rows were all 'ours' before, and no flip changed anything; red team)."""
    from pierpath.app.config import ablation_variants
    from pierpath.app.settings import ga_params, scenario_settings
    from planning.algorithms import FLIPS, OURS, GAParams

    config = copy.deepcopy(CONFIG)
    config["defaults"] = {**config.get("defaults", {}), "ga": dict(OURS)}
    config["ablation"] = {"scenarios": {"grid20": 2}}
    variants = ablation_variants(config)
    config["scenarios"].update(variants)
    paper = ga_params(scenario_settings(config, "abl-grid20-paper"))
    for switch in FLIPS:
        assert getattr(paper, switch) == getattr(GAParams(), switch), switch
    flipped = ga_params(scenario_settings(config, "abl-grid20-adaptive-mutation"))
    assert flipped.adaptive_mutation and not flipped.baseline_loop_removal
    ours = ga_params(scenario_settings(config, "abl-grid20-ours"))
    assert all(getattr(ours, k) == v for k, v in OURS.items())


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.update(algorithms=["gam", "gam-physics"]),
     "scenarios.grid20.algorithms: gam-physics obeys the physics rule, which needs the "
     "vehicle's speed: give vmax"),
    (lambda s: s.update(algorithms=["ga", "ga"]), "scenarios.grid20.algorithms: ga listed "
     "more than once"),
    (lambda s: s.update(vmax=1.3), "scenarios.grid20.vmax: the map config/maps/grid20.txt has "
     "no current (u, v)"),
])
def test_planner_mistakes_are_refused_on_start(edit, message):
    """Accepted before and run anyway (red team): gam-physics without vmax ran as plain GAM
    under a 'flyable' heading, a planner twice gave two identical columns, a vmax on a map
    without current failed later, in the exact job, without naming the config's field."""
    config = copy.deepcopy(CONFIG)
    edit(config["scenarios"]["grid20"])
    with pytest.raises(UserError, match=re.escape(message)):
        validate_config(config, source="config/config.yaml")


def test_a_physics_planner_without_vmax_is_refused_by_every_caller():
    from pierpath.ground.gridmap import load_gridmap
    from planning import registry

    grid = load_gridmap("config/maps/grid20.txt")
    for name, task in [("gam-physics", registry.Task(start=(1, 1), goal=(20, 20))),
                       ("tsp-gam+gam-physics",
                        registry.Task(targets=((1, 1), (20, 20), (1, 20))))]:
        with pytest.raises(UserError, match=f"{re.escape(name)} obeys the physics rule"):
            registry.plan(name, grid, task)


def test_a_sweep_of_a_flow_parameter_an_export_ignores_is_refused(tmp_path):
    """Sweeping flow.inlet_speed on an export ran every point on the same file and reported
    the GAs' seed noise as the parameter's effect (red team)."""
    export = tmp_path / "flow.csv"
    export.write_text("x,y,u,v\n0,0,1,0\n1,0,1,0\n0,1,1,0\n1,1,1,0\n")
    config = {"scenarios": {"ex": {
        "flow": {"source": "export", "path": str(export)},
        "gridmap": {"window": [0, 0, 1, 1], "n": 2}, "start": [1, 1], "goal": [2, 2]}},
        "sweeps": {"sx": {"scenario": "ex", "parameter": "flow.inlet_speed",
                          "values": [0.3, 3.0]}}}
    with pytest.raises(UserError, match=re.escape(
            "sweeps.sx.parameter: flow.inlet_speed does not change an export's flow")):
        validate_config(config, source="c.yaml")


def test_a_key_given_twice_in_a_config_file_is_refused(tmp_path):
    """YAML keeps the last of two equal keys silently (a second `goal:`, two sweeps of one
    name): the config files are read once more with a loader that refuses it (red team)."""
    from pierpath.app.config import check_config_files

    path = tmp_path / "c.yaml"
    path.write_text("scenarios:\n  a:\n    map: config/maps/grid20.txt\n    start: [1, 1]\n"
                    "    goal: [20, 20]\n    goal: [2, 2]\n")
    with pytest.raises(UserError, match=re.escape(
            f"{path}: key 'goal' appears twice in one mapping (lines 5 and 6)")):
        check_config_files([path])
    check_config_files(["config/config.yaml"])


def test_a_grid_map_block_on_a_static_map_is_refused():
    config = copy.deepcopy(CONFIG)
    config["scenarios"]["grid20"]["gridmap"] = {"window": [0, 0, 10, 10], "n": 10}
    with pytest.raises(UserError, match=r"scenarios\.grid20\.gridmap: a static map scenario "
                                        r"has no flow to resample"):
        validate_config(config, source="config/config.yaml")


def test_overrides_reach_the_wake_and_read_numbers_as_written():
    """`--config` strings are typed inside an anyOf too (`flow.wake`: a mapping or null; they
    were refused), and a number reads as written: YAML 1.1 made '010' eight and '1:30'
    ninety (red team)."""
    config = copy.deepcopy(CONFIG)
    flow = config["scenarios"]["pier2_upstream"]["flow"]
    flow["wake"] = {"cd": "0.7"}
    config["defaults"] = {"trials": "010"}
    validate_config(config)
    assert flow["wake"] == {"cd": 0.7} and config["defaults"]["trials"] == 10
    flow["wake"] = "null"
    validate_config(config)
    assert flow["wake"] is None
    config["defaults"] = {"trials": "1:30"}
    with pytest.raises(UserError, match=r"defaults\.trials: '1:30' is not of type 'integer'"):
        validate_config(config)


def test_a_sweep_points_mistake_is_told_in_the_sweeps_words():
    """A bad value was reported on the derived scenario 'x-1', a name the user never wrote
    (red team): now the sweep, the value's place and the scenario's key."""
    config = copy.deepcopy(CONFIG)
    config["sweeps"]["x"] = {"scenario": "grid20", "parameter": "trials", "values": [2, 0]}
    with pytest.raises(UserError, match=re.escape(
            "config/config.yaml: sweeps.x.values[1] (trials = 0): scenarios.grid20.trials: 0 is "
            "less than the minimum of 1")):
        validate_config(config, source="config/config.yaml")


def test_the_code_s_speed_limits_are_the_schema_s():
    """The CLI and the planners refuse a vmax or inlet speed above the config schema's own
    maxima, one limit for every way in."""
    from pierpath.app.cli import MAX_INLET_SPEED
    from planning.checks import MAX_VMAX

    scenario = SCHEMA["properties"]["scenarios"]["additionalProperties"]["properties"]
    assert scenario["vmax"]["maximum"] == MAX_VMAX
    assert SCHEMA["$defs"]["flow"]["properties"]["inlet_speed"]["maximum"] == MAX_INLET_SPEED


def test_config_checks_keep_what_is_valid(tmp_path):
    """The on-start refusals leave valid configs alone (review): an export's own piers beside
    a layout (its piers win), a window partly outside the domain (the stage judges its
    uncovered cells), a custom layout's diameter when it sets an inverse-C depth, YAML merge
    keys overriding what they bring; and they catch a domain beside the default layout and
    a missing export at once."""
    from pierpath.app.config import check_config_files

    export = tmp_path / "flow.csv"
    export.write_text("x,y,u,v\n")
    config = copy.deepcopy(CONFIG)
    up = config["scenarios"]["pier2_upstream"]
    up["flow"] = {"source": "export", "path": str(export), "layout": "tandem",
                  "piers": [[30.0, 30.0, 2.0]]}
    config["scenarios"]["piers4"]["gridmap"]["window"] = [-1, 13, 29, 43]
    validate_config(config)
    custom = {"source": "builtin", "layout": "custom", "domain": [60, 40],
              "piers": [[20, 20, 2]], "diameter": 2.5, "profile": "inverse-c"}
    config = copy.deepcopy(CONFIG)
    config["scenarios"]["piers4"] = {**config["scenarios"]["piers4"], "flow": custom,
                                     "gridmap": {"window": [5, 5, 0, 35, 35, 12.5], "n": 10},
                                     "targets": [[1, 1, 1], [10, 10, 1]]}
    validate_config(config)
    merge = tmp_path / "m.yaml"
    merge.write_text("a: &w {x: 1, n: 2}\nb: {<<: *w, n: 20}\n")
    check_config_files([merge])
    config = copy.deepcopy(CONFIG)
    config["scenarios"]["pier2_upstream"]["flow"] = {"source": "builtin", "domain": [60, 40]}
    with pytest.raises(UserError, match=r"flow\.domain: layout 'tandem' has its own"):
        validate_config(config)
    config = copy.deepcopy(CONFIG)
    config["scenarios"]["pier2_upstream"]["flow"] = {"source": "export",
                                                     "path": str(tmp_path / "nope.csv")}
    with pytest.raises(UserError, match=r"pier2_upstream\.flow\.path: '.*nope\.csv': no such"):
        validate_config(config)


def test_a_sweep_of_eleven_points_names_the_right_one():
    """'sweep-1' is a prefix of 'sweep-10': the point's name must match whole (review)."""
    config = copy.deepcopy(CONFIG)
    config["sweeps"]["nsweep"] = {"scenario": "pier2_upstream", "parameter": "gridmap.n",
                                  "values": [30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 10]}
    with pytest.raises(UserError, match=re.escape(
            "sweeps.nsweep.values[10] (gridmap.n = 10): scenarios.pier2_upstream: start")):
        validate_config(config, source="config/config.yaml")
