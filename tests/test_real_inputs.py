"""Issue 15: real users' files and real users' mistakes, each read or refused in one line.

Every case is run through the CLI in a subprocess where the exit code or stderr matters (one
line, exit 1, no traceback, nothing written); the fixtures in tests/data/real/ are small
exports made from a real OpenFOAM v1912 run of our backend (see tests/data/real/README.md).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from pierpath.app.cli import main

MAP20 = "config/maps/grid20.txt"
DATA = Path(__file__).parent / "data" / "real"


def run_cli(*args, timeout=120, **kwargs):
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1]), "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-m", "pierpath", *map(str, args)], check=False,
                          capture_output=True, text=True, timeout=timeout, env=env, **kwargs)


def one_line_error(proc, *fragments):
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for fragment in fragments:
        assert fragment in proc.stderr, proc.stderr


# --- argparse and planning mistakes -----------------------------------------------------------
@pytest.mark.parametrize("args, fragment", [
    (["--goal", "2,2", "--algorithm", "astar"], "invalid choice: 'astar'"),
    (["--goal", "2,2", "--seed", "1.5"], "--seed"),
    (["--goal", "2,2", "--seed=-3"], "a seed is a whole number >= 0"),
    (["--goal", "2,2", "--vmax", "fast"], "--vmax"),
    (["--goal", "1,1", "--algorithm", "exact"], "start and goal are the same cell"),
    (["--goal", "1,1", "--algorithm", "gam"], "start and goal are the same cell"),
])
def test_plan_argument_mistakes_are_one_line_exit_1(args, fragment):
    one_line_error(run_cli("plan", MAP20, "--start", "1,1", *args), fragment)


def test_a_five_value_window_is_one_line(tmp_path):
    one_line_error(run_cli("gridmap", "x.vtu", "--window", "1,2,3,4,5", "--n", "3",
                           "-o", tmp_path / "a.npz"), "takes 4 or 6 numbers")


def test_a_negative_start_is_a_value_not_an_option():
    one_line_error(run_cli("plan", MAP20, "--start", "-1,1", "--goal", "2,2"),
                   "start (-1, 1) is outside")


@pytest.mark.parametrize("algorithm", ["gam", "ga", "improved-ga", "exact"])
def test_every_planner_exits_1_on_an_unreachable_goal(tmp_path, algorithm):
    wall = tmp_path / "wall.txt"
    wall.write_text("..#..\n..#..\n..#..\n")
    one_line_error(run_cli("plan", wall, "--start", "1,1", "--goal", "5,1",
                           "--algorithm", algorithm), "no path from (1, 1) to (5, 1)")


def test_verbose_after_the_command_and_integer_counts(capsys):
    assert main(["plan", MAP20, "--start", "1,1", "--goal", "20,20", "--iterations", "4",
                 "-v"]) == 0
    out = capsys.readouterr().out
    assert "converged  at iteration " in out
    assert ".0 inflection" not in out and not out.split("iteration ")[1].strip().count(".")


def test_plan_text_says_why_a_path_is_not_feasible(capsys):
    from pierpath.app.cli import _summary

    text = _summary({"algorithm": "gam", "feasible": False, "path": [[1, 1], [2, 2]],
                     "length_m": 1.4, "inflections": 0, "converged_iteration": 3,
                     "infeasible_segments": [0, 4, 5]})
    assert "NOT feasible (3 segments against the current)" in text


# --- outputs that cannot be written, before any work -------------------------------------------
@pytest.mark.parametrize("output", ["DIR", "/proc/pierpath.vtu", "RO/f.vtu"])
def test_flow_output_checked_before_the_solve(tmp_path, output):
    (tmp_path / "ro").mkdir()
    os.chmod(tmp_path / "ro", 0o500)
    target = {"DIR": tmp_path, "RO/f.vtu": tmp_path / "ro" / "f.vtu"}.get(output, output)
    if output == "DIR":
        target = tmp_path / "d.vtu"
        target.mkdir()
    if output == "RO/f.vtu" and os.access(tmp_path / "ro", os.W_OK) and os.geteuid() == 0:
        pytest.skip("root writes into a read-only folder")
    proc = run_cli("flow", "--layout", "single", "--mesh-size", "100", "-o", target, timeout=30)
    one_line_error(proc, str(target))


def test_gridmap_does_not_overwrite_its_input(tmp_path):
    export = tmp_path / "export.csv"
    export.write_text("x,y,u,v\n0,0,1,0\n1,0,1,0\n0,1,1,0\n1,1,1,0\n")
    before = export.read_bytes()
    one_line_error(run_cli("gridmap", export, "--window", "0,0,1,1", "--n", "2", "-o", export),
                   "is the input file")
    assert export.read_bytes() == before


def test_mesh_output_format_is_checked(tmp_path):
    one_line_error(run_cli("mesh", "--layout", "single", "-o", tmp_path / "m.txt"), ".msh")
    assert not (tmp_path / "m.txt").exists()


def test_mesh_output_feeds_flow_mesh(tmp_path):
    msh = tmp_path / "m.msh"
    dom = ["--domain", "40,20", "--pier", "10,10,2"]
    assert main(["mesh", *dom, "-o", str(msh)]) == 0
    assert main(["flow", *dom, "--mesh", str(msh), "-o", str(tmp_path / "f.vtu"),
                 "--png", str(tmp_path / "f.png")]) == 0
    assert (tmp_path / "f.png").stat().st_size > 0


@pytest.mark.parametrize("args, fragment", [
    (["--layout", "single", "--inlet", "inf"], "finite positive"),
    (["--layout", "single", "--mesh-size", "0.01"], "limit 2e+06"),
    (["--domain", "1e6,1e6", "--pier", "5e5,5e5,2"], "about 2.31e+12 cells"),
    (["--domain", "1e300,1e300", "--pier", "5,5,2", "--mesh-size", "1e299"], "exceeds 1e+07 m"),
])
def test_unbounded_flow_inputs_are_refused_with_an_estimate(tmp_path, args, fragment):
    one_line_error(run_cli("flow", *args, "-o", tmp_path / "f.vtu", timeout=30), fragment)
    assert not (tmp_path / "f.vtu").exists()


def test_mesh_limit_has_a_way_past(tmp_path):
    proc = run_cli("mesh", "--domain", "40,20", "--pier", "10,10,2", "--max-cells", "100",
                   "-o", tmp_path / "m.msh")
    one_line_error(proc, "--max-cells")
    assert main(["mesh", "--domain", "40,20", "--pier", "10,10,2", "--max-cells", "10000",
                 "-o", str(tmp_path / "m.msh")]) == 0


def test_plan_png_draws_the_path_figure(tmp_path):
    png = tmp_path / "p.png"
    assert main(["plan", MAP20, "--start", "1,1", "--goal", "20,20", "--iterations", "3",
                 "--png", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_gridmap_n_is_bounded_with_an_estimate(tmp_path):
    export = tmp_path / "export.csv"
    export.write_text("x,y,u,v\n0,0,1,0\n1,0,1,0\n0,1,1,0\n1,1,1,0\n")
    one_line_error(run_cli("gridmap", export, "--window", "0,0,1,1", "--n", "10000",
                           "-o", tmp_path / "g.npz"), "1e+08 cells (limit 2e+06", "--max-cells")
