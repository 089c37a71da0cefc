"""The Snakemake workflow end to end on small configs: outputs, byte-identical reruns, errors."""

import hashlib
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SNAKEFILE = ROOT / "Snakefile"
TINY_MAP = """\
........
..##....
..##..#.
......#.
.#....#.
.#......
....##..
........
"""
TINY_CONFIG = """\
defaults:
  trials: 2
  ga: {population: 12, iterations: 6}
scenarios:
  tiny_static:
    table: 1
    title: "tiny static map"
    map: maps/tiny.txt
    start: [1, 1]
    goal: [8, 8]
"""

# The interrupted-run tests need planner jobs that last long enough to be caught midway.
KILL_CONFIG = TINY_CONFIG.replace("trials: 2", "trials: 6").replace(
    "ga: {population: 12, iterations: 6}", "ga: {population: 30, iterations: 30}")

pytestmark = pytest.mark.workflow


def make_workdir(path: Path, config: str = TINY_CONFIG) -> Path:
    (path / "config").mkdir(parents=True)
    (path / "maps").mkdir()
    (path / "maps" / "tiny.txt").write_text(TINY_MAP)
    (path / "config" / "config.yaml").write_text(config)
    return path


def snakemake(workdir: Path, *targets, cores=2):
    return subprocess.run(
        [sys.executable, "-m", "snakemake", "-s", str(SNAKEFILE), "-d", str(workdir),
         f"-c{cores}", *targets], check=False, capture_output=True, text=True, timeout=600)


def digests(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()
            and p.name != ".snakemake_timestamp"}


def shared_run(tmp_path_factory, worker_id, name, build):
    """A workdir built once per test session by `build(path)` and only read by the tests that
    take it: under xdist the first worker to ask builds it, the others wait on a lock."""
    import fcntl
    import shutil

    root = tmp_path_factory.getbasetemp()
    if worker_id != "master":
        root = root.parent          # the session's folder, above each worker's own
    path = root / name
    with open(root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (root / f"{name}.done").exists():
            shutil.rmtree(path, ignore_errors=True)
            build(path)
            (root / f"{name}.done").touch()
    return path


@pytest.fixture(scope="session")
def clean_kill_run(tmp_path_factory, worker_id):
    """results/tiny_static of KILL_CONFIG from scratch with one core: the reference every
    interrupted-and-rerun test compares its bytes with."""
    def build(path):
        make_workdir(path, KILL_CONFIG)
        proc = snakemake(path, "results/tiny_static", cores=1)
        assert proc.returncode == 0, proc.stderr[-3000:]

    return shared_run(tmp_path_factory, worker_id, "clean-kill", build) / "results" / \
        "tiny_static"


def seeded_kill_workdir(path: Path, clean_kill_run: Path, *stages: str) -> Path:
    """A KILL_CONFIG workdir holding copies of the clean run's outputs of `stages` (names
    under results/_work/tiny_static, copied in the workflow's order with fresh times), so that
    Snakemake starts at the stage a test interrupts instead of rerunning the ones before it,
    which no interruption test interrupts (each is a job start-up of about a CPU-second)."""
    import shutil

    workdir = make_workdir(path, KILL_CONFIG)
    source = clean_kill_run.parent / "_work" / "tiny_static"
    target = workdir / "results" / "_work" / "tiny_static"
    target.mkdir(parents=True)
    for stage in stages:
        if (source / stage).is_dir():
            shutil.copytree(source / stage, target / stage, copy_function=shutil.copy)
        else:
            shutil.copy(source / stage, target / stage)
    return workdir


#: the outputs of the stages before the planners: the grid map and the exact references
BEFORE_PLANS = ("gridmap.npz", "gridmap.png", "exact")


def test_static_scenario_end_to_end_and_byte_identical(tmp_path, clean_kill_run):
    first = make_workdir(tmp_path / "a", KILL_CONFIG)
    proc = snakemake(first, "all")
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = first / "results" / "tiny_static"
    assert "tiny static map" in (first / "results" / "tables" / "table1.md").read_text()
    assert "## Claims" in (first / "results" / "report.md").read_text()
    for name in ("table.md", "table.csv", "paths.png", "convergence.png", "gridmap.png",
                 "README.md", "runs/gam/trial0.json", "runs/ga/trial1.json",
                 "exact/exact.json", "exact/exact-fitness.json"):
        assert (out / name).is_file(), name
    table = (out / "table.md").read_text()
    assert "| Optimal path length (m) |" in table and "exact shortest" in table
    # a run from scratch with one core (the shared clean run) gives the same bytes
    assert digests(out) == digests(clean_kill_run)


def test_bad_config_is_one_line(tmp_path):
    workdir = make_workdir(tmp_path, TINY_CONFIG + "    colour: red\n")
    proc = snakemake(workdir, "results/tiny_static")
    assert proc.returncode != 0
    assert ("scenarios.tiny_static: unknown key 'colour'" in proc.stderr)
    assert "Traceback" not in proc.stderr
    assert not (workdir / "results").exists()


@pytest.mark.parametrize("extra, message", [
    ("ablation:\n  scenarios: {nope: 3}\n", "ablation.scenarios: unknown scenario 'nope'"),
    ("sweeps:\n  s: {scenario: tiny_static, parameter: trials, values: [.nan]}\n",
     "sweeps.s.values.0: nan is not a finite number"),
])
def test_config_mistakes_beyond_the_schema_are_one_line(tmp_path, extra, message):
    """Both ended in a Python error with its frames (an ablation of an unknown scenario was
    only caught after validation, a NaN sweep value crashed it)."""
    workdir = make_workdir(tmp_path, TINY_CONFIG + extra)
    proc = snakemake(workdir, "-n", "results/tiny_static")
    assert proc.returncode != 0
    assert f"pierpath: config/config.yaml: {message}" in proc.stderr
    assert 'File "' not in proc.stdout + proc.stderr and "Traceback" not in proc.stderr
    assert not (workdir / "results").exists()


def test_start_on_an_obstacle_fails_cleanly(tmp_path):
    workdir = make_workdir(tmp_path, TINY_CONFIG.replace("start: [1, 1]", "start: [3, 7]"))
    proc = snakemake(workdir, "results/tiny_static")
    assert proc.returncode != 0
    assert "start (3, 7) is on an obstacle" in proc.stderr
    assert not (workdir / "results" / "tiny_static").exists()
    assert list((workdir / "results").rglob("*.json")) == []


def test_interrupted_run_leaves_nothing_trusted_and_the_rerun_completes(tmp_path, clean_kill_run):
    import time

    import psutil

    workdir = seeded_kill_workdir(tmp_path / "killed", clean_kill_run, *BEFORE_PLANS)
    proc = subprocess.Popen(
        [sys.executable, "-m", "snakemake", "-s", str(SNAKEFILE), "-d", str(workdir), "-c1",
         "results/tiny_static"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    runs = workdir / "results" / "_work" / "tiny_static" / "runs"
    deadline = time.monotonic() + 120
    killed = None
    while time.monotonic() < deadline and killed is None:
        if any(runs.glob("*/trial0.json")):      # a planner job is midway through its trials
            for child in psutil.Process(proc.pid).children(recursive=True):
                if any("run_stage" in part for part in child.cmdline()):
                    child.kill()
                    killed = child.pid
        time.sleep(0.02)
    assert killed, "no planner job was caught running"
    assert proc.wait(timeout=120) != 0
    assert not (workdir / "results" / "tiny_static").exists()
    rerun = snakemake(workdir, "results/tiny_static")
    assert rerun.returncode == 0, rerun.stderr[-3000:]
    assert "rule plan:" in rerun.stderr          # the killed job's output was not trusted
    assert digests(workdir / "results" / "tiny_static") == digests(clean_kill_run)


def write_fluent_export(path: Path) -> None:
    """A Fluent ASCII export (nodenumber, x-/y-coordinate, x-/y-velocity, padded commas) of a
    real flow: our builtin solution around one pier, as a user's Fluent run would give it."""
    from cfd.builtin import solve_builtin
    from cfd.geometry import custom_piers

    flow = solve_builtin(custom_piers(40, 20, [(12, 10, 2)]), mesh_size=1.0)
    lines = ["nodenumber,    x-coordinate,    y-coordinate,      x-velocity,      y-velocity"]
    rows = zip(flow.points, flow.velocity, strict=True)
    for i, ((x, y, _), (u, v, _)) in enumerate(rows, start=1):
        lines.append(f"{i:10d},{x:16.9E},{y:16.9E},{u:16.9E},{v:16.9E}")
    path.write_text("\n".join(lines) + "\n")


# The flow-aware planners only (the openfoam scenario below runs all four on a flow field).
EXPORT_CONFIG = """\
defaults:
  trials: 2
  ga: {population: 12, iterations: 6}
scenarios:
  from_fluent:
    flow: {source: export, path: fluent.csv, format: auto, piers: [[12, 10, 2]]}
    gridmap: {window: [4, 2, 24, 18], n: 20, m: 3, near: 1.5}
    vmax: 1.3
    start: [19, 8]
    goal: [1, 8]
    algorithms: [gam, gam-physics]
"""


SWEEP_CONFIG = EXPORT_CONFIG + """\
sweeps:
  speed:
    scenario: from_fluent
    parameter: vmax
    values: [0.5, 1.3]
"""


@pytest.fixture(scope="session")
def fluent_export(tmp_path_factory, worker_id):
    """The Fluent export (`write_fluent_export`), solved once for the tests that copy it."""
    def build(path):
        path.mkdir()
        write_fluent_export(path / "fluent.csv")

    return shared_run(tmp_path_factory, worker_id, "fluent-export", build) / "fluent.csv"


@pytest.fixture(scope="session")
def fluent_run(tmp_path_factory, worker_id, fluent_export):
    """One workdir on a user's Fluent export and its vmax sweep, run by one snakemake call;
    the export and sweep tests below only read it. The sweep's point vmax = 1.3 ('speed-1')
    is the scenario itself (from_fluent has vmax 1.3) under another name and title: the export
    test reads its results folder instead of running the same five jobs again."""
    import shutil

    def build(path):
        make_workdir(path, SWEEP_CONFIG)
        shutil.copy(fluent_export, path / "fluent.csv")
        proc = snakemake(path, "sweeps")
        assert proc.returncode == 0, proc.stderr[-3000:]

    return shared_run(tmp_path_factory, worker_id, "fluent", build)


def test_a_users_export_replaces_the_flow_source(fluent_run):
    out = fluent_run / "results" / "speed-1"        # from_fluent, as its sweep's point 1.3
    table = (out / "table.md").read_text()
    assert "Travel time in the current" in table and "exact fastest" in table
    import numpy as np

    grid = np.load(out / "gridmap.npz")
    assert grid["obstacle"].sum() >= 4                 # the pier, from the config's piers
    assert "fluent" in str(grid["provenance"])


def test_an_export_that_misses_the_window_is_one_line(tmp_path, fluent_export):
    import shutil

    # a 20 × 6 grid: the task points moved into it (they are checked on start)
    config = EXPORT_CONFIG.replace("[4, 2, 24, 18]", "[30, 2, 80, 18]")
    config = config.replace("start: [19, 8]", "start: [19, 3]").replace("goal: [1, 8]",
                                                                          "goal: [1, 3]")
    workdir = make_workdir(tmp_path / "w", config)
    shutil.copy(fluent_export, workdir / "fluent.csv")
    proc = snakemake(workdir, "results/from_fluent")
    assert proc.returncode != 0
    assert "beyond the field's extent" in proc.stderr and "Traceback" not in proc.stderr
    assert "fluent.csv: 96 of 120 cells of the window have no flow data" in proc.stderr


def test_a_changed_export_reruns_its_flow_job(tmp_path, fluent_export):
    """The export (a file, or any file of a case folder) is the flow job's input: editing it
    in place reruns the job, as any other input would (it was only a string in the params,
    so the old grid map and results stayed)."""
    import os
    import re
    import shutil
    import time

    folder_scenario = EXPORT_CONFIG.split("scenarios:\n", 1)[1].replace(
        "from_fluent:", "from_case:").replace("path: fluent.csv, format: auto",
                                               "path: case, format: fluent")
    workdir = make_workdir(tmp_path / "w", EXPORT_CONFIG + folder_scenario)
    shutil.copy(fluent_export, workdir / "fluent.csv")
    (workdir / "case" / "sub").mkdir(parents=True)     # a folder export: any file counts
    (workdir / "case" / "sub" / "notes.txt").write_text("v1\n")
    plan = snakemake(workdir, "-n", "results/from_fluent", "results/from_case")
    assert plan.returncode == 0, plan.stderr[-2000:]
    flows = sorted(set(re.findall(r"results/_work/flows/[^/\s]+/flow\.vtu", plan.stdout)))
    assert len(flows) == 2
    for flow_vtu in flows:
        (workdir / flow_vtu).parent.mkdir(parents=True)
        (workdir / flow_vtu).write_text("made before the export changed")
    later = time.time() + 5
    for export in (workdir / "fluent.csv", workdir / "case" / "sub" / "notes.txt"):
        os.utime(export, (later, later))
    again = snakemake(workdir, "-n", *flows)
    assert again.returncode == 0, again.stderr[-2000:]
    assert re.search(r"^flow\s+2$", again.stdout, flags=re.M), again.stdout[-2000:]
    assert "updated input files" in again.stdout.lower()


def test_a_flow_scenario_s_point_on_a_pier_is_refused_before_any_job(tmp_path):
    """The goal on the export's pier: one line naming the scenario's field, before the export
    is read or anything is written (the flow would be computed first for an OpenFOAM case)."""
    workdir = make_workdir(tmp_path / "w", EXPORT_CONFIG.replace("goal: [1, 8]", "goal: [8, 8]"))
    (workdir / "fluent.csv").write_text("not read on start\n")   # it must exist, unread
    proc = snakemake(workdir, "results/from_fluent")
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("pierpath:")]
    assert lines == ["pierpath: config/config.yaml: scenarios.from_fluent: goal (8, 8) is on an "
                     "obstacle (the grid of gridmap.window, whose obstacles are the piers of "
                     "flow.piers inflated by 0 m)"]
    assert not (workdir / "results").exists()


OPENFOAM_CONFIG = """\
defaults:
  trials: 1
  ga: {population: 10, iterations: 4}
scenarios:
  rans:
    flow: {source: openfoam, layout: custom, domain: [24, 12], piers: [[8, 6, 1.5]],
           mesh_size: 1.0, iterations: 150, average_last: 50}
    gridmap: {window: [2, 1, 20, 11], n: 18}
    vmax: 1.3
    start: [17, 5]
    goal: [1, 5]
"""


def test_openfoam_flow_source_through_the_workflow(tmp_path):
    import os

    from cfd.openfoam import openfoam_available

    if not openfoam_available():
        if os.environ.get("CI") == "true":
            pytest.fail("OpenFOAM (simpleFoam) is missing in CI: .ci/run must install it")
        pytest.skip("OpenFOAM is not installed")
    workdir = make_workdir(tmp_path / "w", OPENFOAM_CONFIG)
    proc = snakemake(workdir, "results/rans")
    assert proc.returncode == 0, proc.stderr[-3000:]
    from cfd.artifact import read_flow

    (case,) = (workdir / "results" / "_work" / "flows").glob("custom-openfoam-*")
    assert read_flow(case / "flow.vtu").metadata["source"] == "openfoam"
    assert (workdir / "results" / "rans" / "table.md").is_file()


def test_a_sweep_expands_and_summarizes(fluent_run):
    import json
    import re

    from pierpath.ground.seeding import seed_int

    summary = (fluent_run / "results" / "sweeps" / "speed" / "summary.md").read_text()
    assert "| 0.5 | GAM |" in summary and "| 1.3 | GAM |" in summary
    assert "common random numbers" in summary
    # each cell shows the spread over the trials (mean ± SD), not the mean alone
    assert re.search(r"^\| 1\.3 \| GAM \| [^|]+ \| \d+\.\d+ ± \d+\.\d+ \|", summary, re.M)
    assert (fluent_run / "results" / "sweeps" / "speed" / "sweep.png").is_file()
    # every point draws as its scenario does: a difference between points is not seed noise
    for point in ("speed-0", "speed-1"):
        run = json.loads((fluent_run / "results" / point / "runs" / "gam" / "trial1.json")
                         .read_text())
        assert run["seed"] == seed_int("from_fluent", "gam", 1)


@pytest.mark.parametrize("vmax", [None, 3.0, 1.0])
def test_exact_stage_returns_the_record_it_writes(tmp_path, vmax):
    """Against a 2 m/s current a 1 m/s vehicle cannot go upstream: a record, not an error."""
    import json

    import numpy as np

    from pierpath.app.settings import scenario_settings
    from pierpath.app.stages import exact_stage
    from pierpath.ground.gridmap import GridMap

    GridMap(np.zeros((5, 5), bool), u=np.full((5, 5), 2.0), v=np.zeros((5, 5))).save(
        tmp_path / "g.npz")
    task = {"map": str(tmp_path / "g.npz"), "start": [5, 3], "goal": [1, 3], "vmax": vmax}
    settings = scenario_settings({"scenarios": {"t": task}}, "t")
    record = exact_stage(settings, tmp_path / "g.npz", "exact", tmp_path / "exact.json")
    assert json.loads((tmp_path / "exact.json").read_text()) == record
    assert record["paper_rule_feasible"] == (vmax != 1.0)
    assert (record["path"] is None) == (vmax == 1.0)



def _wait_for(predicate, seconds=180):
    import time

    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        found = predicate()
        if found:
            return found
        time.sleep(0.02)
    return None


@pytest.mark.parametrize("how", ["main", "group", "report"])
def test_kill_remove_snakemake_metadata_and_rerun(tmp_path, how, clean_kill_run):
    """Issue 15: kill snakemake (its main process, its whole process group, or the report job)
    midway, remove .snakemake so nothing remembers the interrupted jobs, rerun: the results are
    complete and byte-identical to a clean run, and no temporary file is left behind."""
    import os
    import shutil
    import signal

    import psutil

    # the run starts at the stage it interrupts: the planners (from the clean run's grid map
    # and exact references), or the report (from all of its inputs)
    seeded = (*BEFORE_PLANS, "runs") if how == "report" else BEFORE_PLANS
    workdir = seeded_kill_workdir(tmp_path / "killed", clean_kill_run, *seeded)
    proc = subprocess.Popen(
        [sys.executable, "-m", "snakemake", "-s", str(SNAKEFILE), "-d", str(workdir), "-c1",
         "results/tiny_static"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True)
    work = workdir / "results" / "_work" / "tiny_static"
    if how == "report":
        ready = _wait_for(lambda: (work / "logs" / "report.log").exists())
    else:       # a planner job has written some of its trials into its temporary folder
        ready = _wait_for(lambda: any((work / "runs").glob(".*/trial1.json")))
    assert ready, "the run never reached the stage to interrupt"
    children = psutil.Process(proc.pid).children(recursive=True)
    if how == "group":
        os.killpg(proc.pid, signal.SIGKILL)
    elif how == "main":
        proc.kill()
    else:
        for child in children:
            if any("run_stage" in part for part in child.cmdline()):
                child.kill()
    proc.wait(timeout=60)
    psutil.wait_procs(children, timeout=120)        # an orphaned job may finish its output
    # nothing partial is trusted: every trial folder present is complete
    for runs in (work / "runs").glob("[!.]*"):
        assert len(list(runs.glob("trial*.json"))) == 6, runs
    shutil.rmtree(workdir / ".snakemake", ignore_errors=True)
    rerun = snakemake(workdir, "results/tiny_static")
    assert rerun.returncode == 0, rerun.stderr[-3000:]
    left = [p for p in (workdir / "results").rglob(".*") if p.name != ".snakemake_timestamp"]
    assert left == [], left
    assert not list((workdir / "results").rglob("*.part.*"))
    assert digests(workdir / "results" / "tiny_static") == digests(clean_kill_run)
    table = (workdir / "results" / "tiny_static" / "table.md").read_text()
    assert "2 trials" not in table


def test_a_yaml_typed_config_override_is_accepted(tmp_path):
    workdir = make_workdir(tmp_path / "w")
    proc = subprocess.run(
        [sys.executable, "-m", "snakemake", "-s", str(SNAKEFILE), "-d", str(workdir), "-c1",
         "-n", "results/tiny_static", "--config", 'defaults={"trials": 3, "ga": '
         '{"population": 12, "iterations": 6}}'], check=False, capture_output=True, text=True,
        timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    bad = subprocess.run(
        [sys.executable, "-m", "snakemake", "-s", str(SNAKEFILE), "-d", str(workdir), "-c1",
         "-n", "--config", 'defaults={"trials": "many"}'], check=False, capture_output=True,
        text=True, timeout=300)
    assert bad.returncode != 0 and "defaults.trials: 'many' is not of type 'integer'" in \
        bad.stderr and "Traceback" not in bad.stderr
    assert "with --config defaults: " in bad.stderr      # not blamed on the config file alone


def test_config_upper_bounds_fail_on_start(tmp_path):
    big = TINY_CONFIG.replace("population: 12", "population: 100000000")
    proc = snakemake(make_workdir(tmp_path / "w", big), "-n", "results/tiny_static")
    assert proc.returncode != 0 and "tiny_static.ga.population: 100000000 is above" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_the_crosscheck_never_reruns_openfoam_over_the_committed_references():
    """data/references/ is a source: the crosscheck's plan has no `reference` job even when
    forced, and `references` writes its fresh runs under results/references/ only."""
    def dry(*targets):
        proc = subprocess.run(
            [sys.executable, "-m", "snakemake", "-s", str(SNAKEFILE), "-d", str(ROOT), "-c1",
             "-n", "--nolock", *targets], check=False, capture_output=True, text=True,
            timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        return proc.stdout + proc.stderr

    plan = dry("crosscheck", "--forcerun", "crosscheck")
    assert "rule crosscheck:" in plan and "rule reference:" not in plan
    fresh = dry("references", "--forcerun", "reference")
    assert "rule reference:" in fresh and "results/references/tandem_3d.json" in fresh
    assert "output: data/references" not in fresh
