"""The command line: JSON output, human summary, and one clear line for every user mistake."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from pierpath.app.cli import main

MAP20 = "config/maps/grid20.txt"


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "pierpath.app.cli", *args], check=False,
                          capture_output=True,
                          text=True, timeout=120)


def test_plan_json_has_the_documented_fields(capsys):
    assert main(["plan", MAP20, "--start", "1,1", "--goal", "20,20", "--algorithm", "gam",
                 "--seed", "3", "--iterations", "10", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    for key in ("algorithm", "seed", "paper_rule_feasible", "flyable", "path", "length_m",
                "inflections",
                "converged_iteration"):
        assert key in record
    assert record["algorithm"] == "gam" and record["seed"] == 3
    assert record["path"][0] == [1, 1] and record["path"][-1] == [20, 20]


def test_plan_is_reproducible(capsys):
    args = ["plan", MAP20, "--start", "1,1", "--goal", "20,20", "--seed", "5",
            "--iterations", "8", "--json"]
    main(args)
    first = capsys.readouterr().out
    main(args)
    assert capsys.readouterr().out == first


def test_exact_summary(capsys):
    assert main(["plan", MAP20, "--start", "1,1", "--goal", "20,20",
                 "--algorithm", "exact"]) == 0
    assert "29.80 m" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["--start", "0,1", "--goal", "20,20"], "start (0, 1) is outside the 20×20 grid"),
    (["--start", "1,1", "--goal", "12,1"], None),
    (["--start", "1,1", "--goal", "20,20", "--vmax", "1.3"], "needs a map with flow data"),
    (["--start", "1,1", "--goal", "20,20", "--vmax", "-1"], "--vmax must be positive"),
    (["--start", "1,1", "--goal", "20,20", "--png", "figure.txt"],
     "figure.txt: --png writes a PNG figure; give a name ending in .png"),
    (["--start", "2,2", "--goal", "2,2"], "start and goal are the same cell (2, 2)"),
])
def test_plan_mistakes_are_one_line(args, message, capsys):
    gm_text = Path(MAP20).read_text().splitlines()
    if message is None:   # the goal on an obstacle: find one in the map
        row = next(i for i, line in enumerate(gm_text) if "#" in line)
        x = gm_text[row].index("#") + 1
        y = len(gm_text) - row
        args = ["--start", "1,1", "--goal", f"{x},{y}"]
        message = f"goal ({x}, {y}) is on an obstacle"
    assert main(["plan", MAP20, *args]) == 1
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_unreachable_goal_for_exact(tmp_path, capsys):
    walled = tmp_path / "walled.txt"
    walled.write_text("....#.\n....#.\n....#.\n....#.\n")
    assert main(["plan", str(walled), "--start", "1,1", "--goal", "6,4",
                 "--algorithm", "exact"]) == 1
    assert "no path" in capsys.readouterr().err


def test_ga_refuses_an_unreachable_goal_like_exact(tmp_path, capsys):
    walled = tmp_path / "walled.txt"
    walled.write_text("....#.\n....#.\n....#.\n....#.\n")
    assert main(["plan", str(walled), "--start", "1,1", "--goal", "6,4", "--iterations", "3",
                 "--json"]) == 1
    err = capsys.readouterr().err
    assert "no path" in err and err.count("\n") == 1


@pytest.mark.parametrize("content, message", [
    ("", "the map is empty"),
    ("...\n..\n", "line 2 has 2 cells"),
])
def test_bad_map_files(tmp_path, content, message):
    bad = tmp_path / "bad.txt"
    bad.write_text(content)
    proc = run_cli("plan", str(bad), "--start", "1,1", "--goal", "2,2")
    assert proc.returncode == 1
    assert message in proc.stderr and "Traceback" not in proc.stderr


def test_unknown_algorithm_is_refused():
    proc = run_cli("plan", MAP20, "--start", "1,1", "--goal", "2,2", "--algorithm", "astar")
    assert proc.returncode == 1
    assert "invalid choice: 'astar'" in proc.stderr and proc.stderr.count("\n") == 1


def test_help_explains_units():
    proc = run_cli("plan", "--help")
    assert proc.returncode == 0
    assert "m/s" in proc.stdout and "1-based" in proc.stdout


def test_plan_a_tour_with_via(capsys):
    assert main(["plan", MAP20, "--start", "1,1", "--via", "20,20", "--via", "1,20",
                 "--algorithm", "tsp-gam+gam", "--iterations", "6", "--population", "12",
                 "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["order"][0] == 0 and sorted(record["order"]) == [0, 1, 2]
    assert len(record["legs"]) == 2
    assert record["path"][0] == [1, 1]
    for key in ("length_m", "inflections", "converged_iteration", "paper_rule_feasible"):
        assert key in record


@pytest.mark.parametrize("args, message", [
    (["--via", "1,1"], "are the same cell"),
    (["--via", "20,20", "--goal", "2,2"], "no --goal"),
    (["--via", "20,20", "--algorithm", "gam"], "plans one leg"),
])
def test_tour_mistakes(args, message, capsys):
    assert main(["plan", MAP20, "--start", "1,1", *args]) == 1
    err = capsys.readouterr().err
    assert message in err.lower() and err.count("\n") == 1


@pytest.mark.parametrize("args, message", [
    (["--start", "inf,1", "--goal", "20,20"], "a cell is integer grid coordinates"),
    (["--start", "1,1", "--goal", "20,20", "--w-length", "nan"], "must be ω1 > 0"),
    (["--start", "1,1", "--goal", "20,20", "--w-length", "0"], "must be ω1 > 0"),
    # the config's GA limits: beyond them a MemoryError traceback after minutes
    (["--start", "1,1", "--goal", "20,20", "--population", "1000000"],
     "--population: 1000000 is above the limit 100000"),
    (["--start", "1,1", "--goal", "20,20", "--population", "10000", "--iterations", "100000"],
     "--population × --iterations = 1e+09 is above the limit"),
])
def test_bad_numbers_are_one_line(args, message):
    proc = run_cli("plan", MAP20, *args)
    assert proc.returncode == 1
    assert message in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("args, message", [
    (["--threshold", "0"], "argument --threshold: an angle in (0, 180] degrees, got '0'"),
    (["--population", "0"], "argument --population: a whole number >= 2, got '0'"),
    (["--iterations", "-1"], "argument --iterations: a whole number >= 0"),
    (["--pm", "1.5"], "argument --pm: a probability in [0, 1]"),
    (["--bogus"], "unrecognized arguments: --bogus (see pierpath plan --help)"),
])
def test_option_mistakes_name_the_option_and_its_help(args, message, capsys):
    assert main(["plan", MAP20, "--start", "1,1", "--goal", "20,20", *args]) == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def _not_files(tmp_path):
    """A folder, a device and a FIFO, each where a file is wanted."""
    import os

    folder = tmp_path / "folder.txt"
    folder.mkdir()
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    return {"folder": (folder, "is a folder"), "device": (Path("/dev/null"), "is a device"),
            "fifo": (fifo, "is a FIFO (named pipe)")}


@pytest.mark.parametrize("kind", ["folder", "device", "fifo"])
def test_a_map_or_plan_that_is_no_file_is_one_line_at_once(kind, tmp_path, capsys):
    from tests.limits import time_limit

    path, message = _not_files(tmp_path)[kind]
    with time_limit(20, "reading a FIFO"):
        assert main(["plan", str(path), "--start", "1,1", "--goal", "2,2"]) == 1
        err = capsys.readouterr().err
        assert f"{path}: {message}, not a map file" in err and err.count("\n") == 1
        assert main(["fly", str(path), MAP20, "--vmax", "1"]) == 1
        err = capsys.readouterr().err
        assert f"{path}: {message}, not a plan file" in err and err.count("\n") == 1
    assert main(["fly", str(tmp_path / "absent.json"), MAP20, "--vmax", "1"]) == 1
    assert "absent.json: no such plan file" in capsys.readouterr().err


def test_fly_over_a_map_without_current_says_what_to_give(tmp_path, capsys):
    plan = tmp_path / "plan.json"
    assert main(["plan", MAP20, "--start", "1,1", "--goal", "20,20", "--algorithm", "exact",
                 "--json"]) == 0
    plan.write_text(capsys.readouterr().out)
    assert main(["fly", str(plan), MAP20, "--vmax", "1.3"]) == 1
    err = capsys.readouterr().err
    assert "has no current (u, v) to fly through" in err and "plan without" not in err


def test_mesh_has_no_inlet_option(capsys):
    """A mesh carries no inlet speed (the flow's --inlet sets it), so `mesh` offers none."""
    assert main(["mesh", "--help"]) == 0
    assert "--inlet" not in capsys.readouterr().out
    assert main(["flow", "--help"]) == 0
    assert "--inlet" in capsys.readouterr().out


def test_layers_need_a_height(tmp_path, capsys):
    assert main(["mesh", "--layout", "tandem", "--layers", "3", "-o",
                 str(tmp_path / "m.msh")]) == 1
    assert "--layers meshes the height" in capsys.readouterr().err
    assert not (tmp_path / "m.msh").exists()


def test_a_closed_pipe_ends_quietly():
    """`pierpath … | head` closing its end: no BrokenPipeError traceback."""
    import subprocess
    import sys

    proc = subprocess.run(f"{sys.executable} -m pierpath plan {MAP20} --start 1,1 --goal 20,20 "
                          f"--json --iterations 2 | head -c 1", shell=True, capture_output=True,
                          text=True, check=False)
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr, proc.stderr


def test_a_termination_unwinds_and_leaves_no_temporary_file(tmp_path, monkeypatch, capsys):
    """A SIGTERM (a scheduler cancelling the job) while a command writes: one line, exit 143,
    the atomic writer's unfinished temporary file removed."""
    import os
    import signal

    from pierpath.app import cli
    from pierpath.ground.files import atomic_path

    def writing(args):
        with atomic_path(tmp_path / "out.npz") as tmp:
            tmp.write_bytes(b"half")
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(10**7):      # the handler raises at the next bytecode
                pass
        return 0

    monkeypatch.setattr(cli, "cmd_plan", writing)
    before = signal.getsignal(signal.SIGTERM)
    assert main(["plan", MAP20, "--start", "1,1", "--goal", "20,20"]) == 143
    assert capsys.readouterr().err == "pierpath: terminated\n"
    assert list(tmp_path.iterdir()) == []
    assert signal.getsignal(signal.SIGTERM) is before


def test_main_runs_in_a_worker_thread_without_touching_signals(capsys):
    """Signals reach only the main thread: main() called from another thread (a notebook's
    executor) runs the command instead of failing on signal.signal (reviewer)."""
    import threading

    out = {}
    worker = threading.Thread(target=lambda: out.setdefault("code", main(
        ["plan", MAP20, "--start", "1,1", "--goal", "20,20", "--algorithm", "exact"])))
    worker.start()
    worker.join()
    assert out["code"] == 0 and "29.80 m" in capsys.readouterr().out
