"""`pierpath fly` and planning.flight: a planned path flown over another grid map, checked
against ground speeds worked out by hand for uniform currents."""

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from planning.flight import fly

SHAPE = (6, 4)


def uniform(u, v, obstacle=None):
    obstacle = np.zeros(SHAPE, bool) if obstacle is None else obstacle
    return GridMap(obstacle, u=np.full(SHAPE, float(u)), v=np.full(SHAPE, float(v)))


def test_with_and_against_a_uniform_current():
    path = [(1, 2), (2, 2), (3, 2), (4, 2)]
    down = fly(uniform(0.5, 0.0), path, vmax=1.0)
    assert down.flyable and down.unflyable_segments == [] and down.obstacle_nodes == []
    assert np.allclose(down.ground_speed_m_s, 1.5)
    assert math.isclose(down.travel_time_s, 3 / 1.5)
    up = fly(uniform(0.5, 0.0), path[::-1], vmax=1.0)
    assert np.allclose(up.ground_speed_m_s, 0.5)
    assert math.isclose(up.travel_time_s, 3 / 0.5)
    assert up.paper_rule_infeasible_segments == []  # current slower than the vehicle


def test_a_diagonal_across_a_current_faster_than_the_vehicle_cannot_be_flown():
    """The issue's cross-current case: (0, 1.5) m/s, vmax 1: the paper's rule sees 45°, lets it
    through; |c|² − (c·e)² = 2.25 − 1.125 > 1, so no heading makes headway along the move."""
    flight = fly(uniform(0.0, 1.5), [(1, 1), (2, 2), (3, 3)], vmax=1.0)
    assert flight.paper_rule_infeasible_segments == []
    assert flight.unflyable_segments == [0, 1] and not flight.flyable
    assert math.isinf(flight.travel_time_s)
    assert np.isnan(flight.ground_speed_m_s).all()
    record = flight.to_dict()
    assert record["flyable"] is False and record["travel_time_s"] is None
    assert record["ground_speed_m_s"] == [[None, None], [None, None]]


def test_a_cross_current_slower_than_the_vehicle():
    """Crossing a 0.6 m/s current at vmax 1: the vehicle crabs, ground speed sqrt(1 − 0.36)."""
    flight = fly(uniform(0.6, 0.0), [(2, 1), (2, 2), (2, 3)], vmax=1.0)
    assert np.allclose(flight.ground_speed_m_s, 0.8)
    assert math.isclose(flight.travel_time_s, 2 / 0.8)


def test_obstacles_on_the_other_map_make_the_path_unflyable():
    obstacle = np.zeros(SHAPE, bool)
    obstacle[2, 1] = True  # cell (3, 2)
    flight = fly(uniform(0.5, 0.0, obstacle), [(1, 2), (2, 2), (3, 2), (4, 2)], vmax=1.0)
    assert flight.obstacle_nodes == [2] and not flight.flyable


def test_a_diagonal_between_two_corner_touching_obstacles_is_not_flyable():
    """(1,1) → (2,2) passes between obstacles at (1,2) and (2,1): no free staircase, so the
    default no-squeeze rule refuses it, as the planners do; corner-cut lets it through and
    no-corner-cut refuses it too."""
    obstacle = np.zeros(SHAPE, bool)
    obstacle[0, 1] = obstacle[1, 0] = True                  # cells (1, 2) and (2, 1)
    gridmap = uniform(0.0, 0.0, obstacle)
    path = [(1, 1), (2, 2), (3, 3)]
    squeezed = fly(gridmap, path, vmax=1.0)
    assert squeezed.squeezed_segments == [0] and squeezed.obstacle_nodes == []
    assert squeezed.unflyable_segments == [] and not squeezed.flyable
    assert squeezed.to_dict()["squeezed_segments"] == [0]
    assert math.isinf(squeezed.travel_time_s)
    assert fly(gridmap, path, vmax=1.0, clearance="corner-cut").flyable
    assert fly(gridmap, path, vmax=1.0, clearance="no-corner-cut").squeezed_segments == [0]
    obstacle[1, 0] = False                                  # one staircase is free again
    assert fly(uniform(0.0, 0.0, obstacle), path, vmax=1.0).flyable
    assert fly(uniform(0.0, 0.0, obstacle), path, vmax=1.0,
               clearance="no-corner-cut").squeezed_segments == [0]


def test_a_cross_current_of_exactly_vmax_is_flown_at_the_along_current_speed():
    """|c⊥| = vmax: the vehicle heads straight across to cancel the drift and rides the
    along-move part of the current, c·e. vmax² − |c|² + (c·e)² is 0 only up to rounding here
    (c at 60° to a diagonal), which must not make the move unflyable."""
    angle = math.radians(45 + 60)
    c = 1.0 / math.sin(math.radians(60))                    # |c| sin 60° = vmax = 1
    gridmap = uniform(c * math.cos(angle), c * math.sin(angle))
    flight = fly(gridmap, [(1, 1), (2, 2)], vmax=1.0)
    along = c * math.cos(math.radians(60))
    assert flight.flyable and np.allclose(flight.ground_speed_m_s, along)


@pytest.mark.parametrize("path, message", [
    ([(1, 1), (3, 1)], "not neighbours"),
    ([(1, 1), (7, 1)], "outside"),
    ([(1, 1)], "at least two cells"),
    ([(1, 1, 1), (2, 1, 1)], "at least two cells"),
    # a hand-edited record: flown after truncation (1.5 → 1), as 1, or an OverflowError
    ([[1.5, 1], [2, 1]], "not a list of integer cells"),
    ([["1", "1"], ["2", "1"]], "not a list of integer cells"),
    ([[True, 1], [2, 1]], "not a list of integer cells"),
    ([[10 ** 30, 1], [2, 1]], "a cell lies outside the 6×4 grid map"),
])
def test_paths_that_do_not_fit_the_map_are_refused(path, message):
    with pytest.raises(UserError, match=message):
        fly(uniform(0.5, 0.0), path, vmax=1.0)


def run_cli(*args):
    """The CLI in a subprocess: for the mistakes, whose exit code and stderr are the check."""
    return subprocess.run([sys.executable, "-m", "pierpath", *map(str, args)],
                          capture_output=True, text=True, check=False)


def run_main(capsys, *args):
    """The CLI in this process (`pierpath.app.cli.main`), for the runs that succeed: their
    exit code and stdout, without a Python start-up each."""
    from pierpath.app.cli import main

    capsys.readouterr()
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return subprocess.CompletedProcess(args, code, captured.out, captured.err)


def test_cli_plans_on_one_map_and_flies_on_another(tmp_path, capsys):
    calm, strong = tmp_path / "calm.npz", tmp_path / "strong.npz"
    uniform(0.3, 0.0).save(calm)
    uniform(0.0, 1.5).save(strong)
    plan = run_main(capsys, "plan", calm, "--start", "1,1", "--goal", "4,4", "--vmax", "1.0",
                    "--algorithm", "exact-time", "--json")
    assert plan.returncode == 0, plan.stderr
    (tmp_path / "plan.json").write_text(plan.stdout)
    same = run_main(capsys, "fly", tmp_path / "plan.json", calm, "--vmax", "1.0", "--json")
    assert same.returncode == 0, same.stderr
    assert json.loads(same.stdout)["travel_time_s"] == json.loads(plan.stdout)["travel_time_s"]
    other = run_main(capsys, "fly", tmp_path / "plan.json", strong, "--vmax", "1.0")
    assert other.returncode == 0 and "NOT flyable" in other.stdout


def test_cli_mistakes_are_one_line(tmp_path):
    calm = tmp_path / "calm.npz"
    uniform(0.3, 0.0).save(calm)
    (tmp_path / "bad.json").write_text("{")
    (tmp_path / "none.json").write_text('{"path": null}')
    for plan in ("bad.json", "none.json", "missing.json"):
        proc = run_cli("fly", tmp_path / plan, calm, "--vmax", "1")
        assert proc.returncode == 1 and proc.stdout == ""
        assert proc.stderr.count("\n") == 1 and plan in proc.stderr, proc.stderr


def test_cli_names_the_squeeze_and_takes_the_clearance_rule(tmp_path, capsys):
    obstacle = np.zeros(SHAPE, bool)
    obstacle[0, 1] = obstacle[1, 0] = True
    walls = tmp_path / "walls.npz"
    uniform(0.0, 0.0, obstacle).save(walls)
    (tmp_path / "plan.json").write_text(json.dumps({"path": [[1, 1], [2, 2], [3, 3]]}))
    strict = run_main(capsys, "fly", tmp_path / "plan.json", walls, "--vmax", "1")
    assert strict.returncode == 0, strict.stderr
    assert "NOT flyable" in strict.stdout
    assert "clearance  1 segment against the no-squeeze rule" in strict.stdout
    paper = run_main(capsys, "fly", tmp_path / "plan.json", walls, "--vmax", "1",
                     "--clearance", "corner-cut", "--json")
    assert paper.returncode == 0, paper.stderr
    record = json.loads(paper.stdout)
    assert record["flyable"] and record["clearance"] == "corner-cut"
    assert record["squeezed_segments"] == []
    # without --clearance, the rule the plan was made with (its record says) is the default
    plan = run_main(capsys, "plan", walls, "--start", "1,1", "--goal", "3,3", "--clearance",
                    "corner-cut", "--algorithm", "exact", "--json")
    assert plan.returncode == 0, plan.stderr
    assert json.loads(plan.stdout)["clearance"] == "corner-cut"
    (tmp_path / "cut.json").write_text(plan.stdout)
    own = run_main(capsys, "fly", tmp_path / "cut.json", walls, "--vmax", "1", "--json")
    assert own.returncode == 0, own.stderr
    assert json.loads(own.stdout)["clearance"] == "corner-cut"
    (tmp_path / "odd.json").write_text(json.dumps({"path": [[1, 1], [2, 2]], "clearance": "x"}))
    odd = run_cli("fly", tmp_path / "odd.json", walls, "--vmax", "1")
    assert odd.returncode == 1 and odd.stderr.count("\n") == 1
    assert "odd.json: clearance 'x' is not one of" in odd.stderr


def test_a_whole_float_path_is_flown_as_integers():
    assert fly(uniform(0.5, 0.0), [[1.0, 1.0], [2.0, 1.0]], vmax=1.0).flyable


def test_cli_refuses_to_fly_a_plan_over_another_grid(tmp_path, capsys):
    """A path's cells mean other places on a grid of other cells, size or origin (red team: a
    20×20 plan flown over a 30×30 map passed with a travel time). A record without its grid
    is flown on trust, with a note."""
    calm = tmp_path / "calm.npz"
    uniform(0.3, 0.0).save(calm)
    plan = run_main(capsys, "plan", calm, "--start", "1,1", "--goal", "4,4", "--json")
    assert plan.returncode == 0, plan.stderr
    (tmp_path / "plan.json").write_text(plan.stdout)
    assert json.loads(plan.stdout)["grid"] == {"shape": list(SHAPE), "cell_size_m": 1.0,
                                               "origin_m": [0.0, 0.0]}
    for other in (GridMap(np.zeros((7, 4), bool), u=np.full((7, 4), 0.3), v=np.zeros((7, 4))),
                  dataclasses.replace(uniform(0.3, 0.0), cell_size=0.5),
                  dataclasses.replace(uniform(0.3, 0.0), origin=(1.0, 0.0))):
        other.save(tmp_path / "other.npz")
        proc = run_cli("fly", tmp_path / "plan.json", tmp_path / "other.npz", "--vmax", "1")
        assert proc.returncode == 1 and proc.stdout == ""
        assert proc.stderr.count("\n") == 1 and "planned on 6×4 cells of 1 m" in proc.stderr
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps({"path": json.loads(plan.stdout)["path"]}))
    flown = run_main(capsys, "fly", bare, calm, "--vmax", "1")
    assert flown.returncode == 0 and "does not say which grid" in flown.stderr


def test_fly_judges_by_the_plans_threshold_unless_told(tmp_path, capsys):
    """A plan made with --threshold 135 was re-judged at 90° by a plain `fly` (red team):
    the record keeps the threshold, and --threshold still overrides it."""
    calm, strong = tmp_path / "calm.npz", tmp_path / "strong.npz"
    uniform(0.3, 0.0).save(calm)
    uniform(0.0, 1.5).save(strong)        # along +y, faster than the vehicle
    plan = run_main(capsys, "plan", calm, "--start", "1,1", "--goal", "4,4", "--json",
                    "--algorithm", "exact", "--threshold", "135")
    assert plan.returncode == 0, plan.stderr
    assert json.loads(plan.stdout)["threshold_deg"] == 135
    (tmp_path / "plan.json").write_text(plan.stdout)
    # the diagonal moves are at 45° to the current: allowed at 135°, forbidden at 40°
    own = run_main(capsys, "fly", tmp_path / "plan.json", strong, "--vmax", "1", "--json")
    told = run_main(capsys, "fly", tmp_path / "plan.json", strong, "--vmax", "1", "--json",
                    "--threshold", "40")
    assert json.loads(own.stdout)["paper_rule_infeasible_segments"] == []
    assert json.loads(told.stdout)["paper_rule_infeasible_segments"] == [0, 1, 2]


@pytest.mark.parametrize("value, message", [
    (None, "threshold_deg = None must be a number of degrees"),
    (500, "threshold_deg = 500 must be in (0, 180]"),
])
def test_a_plan_record_s_bad_threshold_is_one_line_naming_the_plan(tmp_path, capsys, value,
                                                                   message):
    calm = tmp_path / "calm.npz"
    uniform(0.3, 0.0).save(calm)
    plan = run_main(capsys, "plan", calm, "--start", "1,1", "--goal", "4,4", "--json",
                    "--algorithm", "exact")
    record = {**json.loads(plan.stdout), "threshold_deg": value}
    (tmp_path / "plan.json").write_text(json.dumps(record))
    proc = run_cli("fly", tmp_path / "plan.json", calm, "--vmax", "1")
    assert proc.returncode == 1 and proc.stderr.count("\n") == 1
    assert f"plan.json: the record's {message}" in proc.stderr
