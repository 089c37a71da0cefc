"""The CFD half of the command line, end to end: flow -> gridmap -> flow-aware plan, 2D and 3D,
and the mistakes a user can make on the way (one line on stderr, exit 1, nothing written)."""

import csv
import json

import pytest

from pierpath.app.cli import main


@pytest.fixture(scope="module")
def field2d(tmp_path_factory):
    out = tmp_path_factory.mktemp("flow") / "f.vtu"
    assert main(["flow", "--domain", "40,20", "--pier", "12,10,2", "--inlet", "1.2",
                 "--mesh-size", "1.0", "-o", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def field3d(tmp_path_factory):
    out = tmp_path_factory.mktemp("flow3d") / "f3.vtu"
    assert main(["flow", "--domain", "40,20,6", "--pier", "12,10,2", "--inlet", "1.2",
                 "--profile", "inverse-c", "--mesh-size", "1.5", "-o", str(out)]) == 0
    return out


def test_flow_gridmap_plan_2d(field2d, tmp_path, capsys):
    npz, table = tmp_path / "m.npz", tmp_path / "m.csv"
    args = [str(field2d), "--window", "4,2,24,18", "--n", "20", "--m", "3", "--near", "1.5"]
    assert main(["gridmap", *args, "-o", str(npz)]) == 0
    assert main(["gridmap", *args, "-o", str(table)]) == 0
    with open(table, newline="") as fh:
        header = next(csv.reader(fh))
    assert header == ["ix", "iy", "x", "y", "u", "v", "speed", "obstacle"]
    capsys.readouterr()
    assert main(["plan", str(npz), "--start", "19,8", "--goal", "1,8", "--vmax", "1.3",
                 "--iterations", "15", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["paper_rule_feasible"] and record["paper_rule_infeasible_segments"] == []
    assert record["travel_time_s"] > 0
    assert main(["plan", str(npz), "--start", "19,8", "--goal", "1,8", "--vmax", "1.3",
                 "--algorithm", "exact-time", "--json"]) == 0
    fastest = json.loads(capsys.readouterr().out)
    assert fastest["travel_time_s"] <= record["travel_time_s"] + 1e-9


def test_flow_gridmap_plan_3d(field3d, tmp_path, capsys):
    npz = tmp_path / "m3.npz"
    assert main(["gridmap", str(field3d), "--window", "4,2,0,24,18,6", "--n", "20",
                 "-o", str(npz)]) == 0
    capsys.readouterr()
    assert main(["plan", str(npz), "--start", "19,8,3", "--goal", "1,8,3", "--vmax", "1.4",
                 "--iterations", "10", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert len(record["path"][0]) == 3 and record["flyable"]


@pytest.mark.parametrize("args, message", [
    (["--window", "4,2,240,18", "--n", "20"], "beyond the field's extent"),
    (["--window", "4,2,24,18", "--n", "0"], "--n and --m must be at least 1"),
    (["--window", "4,2,24,18", "--n", "20", "--m", "0"], "--n and --m must be at least 1"),
    (["--window", "4,2,24,18", "--n", "20", "--format", "fluent"], None),
    # m × m sub-points were not counted against the limit: a MemoryError traceback
    (["--window", "4,2,24,18", "--n", "20", "--m", "100000"], "100000×100000 sub-points"),
    # the figure was written over the grid map
    (["--window", "4,2,24,18", "--n", "20", "--png", "{out}"], "--png and -o name the same"),
])
def test_gridmap_mistakes(field2d, tmp_path, capsys, args, message):
    out = tmp_path / "bad.npz"
    args = [a.replace("{out}", str(out)) for a in args]
    assert main(["gridmap", str(field2d), *args, "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("pierpath: error:")
    if message:
        assert message in err
    assert not out.exists()


def test_gridmap_3d_mistakes(field3d, tmp_path, capsys):
    out = tmp_path / "bad.npz"
    assert main(["gridmap", str(field3d), "--window", "4,2,0,24,18,6", "--n", "20",
                 "--k", "0", "-o", str(out)]) == 1
    assert "k" in capsys.readouterr().err and not out.exists()


@pytest.fixture(scope="module")
def map3d(field3d, tmp_path_factory):
    npz = tmp_path_factory.mktemp("m3") / "m3.npz"
    assert main(["gridmap", str(field3d), "--window", "4,2,0,24,18,6", "--n", "20",
                 "-o", str(npz)]) == 0
    return npz


@pytest.mark.parametrize("start, message", [
    ("19,8", "has 2 coordinates; the map is 3D"),
    ("8,9,3", "on an obstacle"),                 # in the pier's column (x 12 m, y 10 m)
    ("19,8,7", "outside the 20×16×6 grid"),       # above the top layer
])
def test_plan_3d_mistakes(map3d, capsys, start, message):
    assert main(["plan", str(map3d), "--start", start, "--goal", "1,8,3"]) == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_3d_map_refused_by_a_2d_only_format(map3d, tmp_path):
    from pierpath.ground.errors import UserError
    from pierpath.ground.gridmap import load_gridmap

    with pytest.raises(UserError, match="a text map holds a 2D grid only"):
        load_gridmap(map3d).save(tmp_path / "m.txt")
    assert not (tmp_path / "m.txt").exists()


@pytest.mark.parametrize("args, message", [
    (["--domain", "40,20", "--pier", "12,10,2", "--pier", "13,10,2"], "overlap"),
    (["--domain", "40,20", "--pier", "12,19.5,2"], "crosses the domain boundary"),
    (["--domain", "40,20", "--pier", "12,10,-1"], "diameter must be positive"),
    (["--domain", "40,20", "--pier", "12,10,2", "--inlet", "0"],
     "--inlet: expected a finite positive number"),
    (["--domain", "40,20"], "at least one --pier"),
    # a field of inf was written (the schema's inlet_speed maximum)
    (["--domain", "40,20", "--pier", "12,10,2", "--inlet", "1e300"], "at most 100 m/s"),
    (["--domain", "40,20", "--pier", "12,10,2", "--png", "{out}"], "--png and -o name the same"),
    # the third --domain value silently won over --height
    (["--domain", "40,20,6", "--height", "8", "--pier", "12,10,2"], "give it once"),
])
def test_flow_mistakes(tmp_path, capsys, args, message):
    out = tmp_path / "f.vtu"
    args = [a.replace("{out}", str(out)) for a in args]
    assert main(["flow", *args, "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_the_inlet_limit_is_the_schema_s():
    import yaml

    from pierpath.app.cli import MAX_INLET_SPEED
    from pierpath.app.config import SCHEMA_PATH

    schema = yaml.safe_load(SCHEMA_PATH.read_text(encoding="utf-8"))
    assert schema["$defs"]["flow"]["properties"]["inlet_speed"]["maximum"] == MAX_INLET_SPEED
