"""Every row of issue 16's table in one run, each against its reference measured in the same run:

- one GAM run on 30×30 random block maps against the exact Dijkstra (`planning.exact`) on the
  same maps (median seconds of each, in this process), and how much of a run is spent inside
  the compiled kernels (`planning.kernels`, each call from Python timed): the floor that no
  speed-up of the Python around them can go below;
- GAM on 1000² and 2000² maps, seconds and peak memory, against the exact shortest path on the
  same map (`bench_bigmaps.py --json`, each run its own subprocess);
- `snakemake -c2 results/piers4` and `snakemake -c2 all` from scratch, each in a fresh
  temporary copy of the project (results/ is left alone), twice: the copy's first run (no
  numba cache: the jobs compile the kernels) and again with results/ removed (kernels cached),
  wall seconds, and where the time went (Snakemake's benchmark files per rule);
- the builtin solver at about 335k cells including meshing, potential flow and the default
  (calibrated wake) solve (`bench_cfd.py`), and its potential solve against potentialFoam on
  the same mesh, wall and CPU seconds, medians of 3 alternating runs (`bench_openfoam.py
  --sizes "" --repeat 3`, where OpenFOAM is installed; its simpleFoam table is no row of the
  issue's, run bench_openfoam.py alone for it); each ends with a ``SUMMARY key=value ...``
  line read here;
- with ``--pytest``, the wall time of ``python -m pytest -q`` here and on a fresh clone of
  HEAD (with ``CI=true`` where OpenFOAM is installed, as in CI; long).

A command that fails is shown as failed, never as a time that meets its target.

It ends with one table: what / measured / reference / ratio / target / met?

    python benchmarks/run_all.py                 # everything but the test suite (~10 min)
    python benchmarks/run_all.py --quick         # fewer repeats, 1000² only, one potential run
    python benchmarks/run_all.py --pytest        # also the test suite's wall time
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HERE = Path(__file__).resolve().parent
#: rows of the summary table: (what, measured, reference, ratio, target, met)
ROWS: list[tuple] = []


def row(what, measured, reference="-", ratio=None, target="-", met=None) -> None:
    ROWS.append((what, measured, reference, "-" if ratio is None else f"{ratio:.1f}×", target,
                 "-" if met is None else ("yes" if met else "no")))


def run(title: str, command: list[str], cwd: Path = ROOT, env=None) -> tuple[float, str, bool]:
    """Run a command, echoing its output; returns (wall seconds, its stdout, whether it
    exited 0)."""
    print(f"\n=== {title}: {' '.join(map(str, command))}", flush=True)
    start = time.perf_counter()
    done = subprocess.run(command, cwd=cwd, env=env, stdout=subprocess.PIPE, text=True)
    seconds = time.perf_counter() - start
    print(done.stdout, end="", flush=True)
    if done.returncode:
        print(f"(exit status {done.returncode})")
    return seconds, done.stdout, done.returncode == 0


def gam_vs_exact(maps: int, repeats: int) -> None:
    """Median seconds of one GAM run (population 50, 50 iterations, weights (1, 0.05)) and of
    the exact Dijkstra shortest path, on the same random 30×30 block maps."""
    import numpy as np

    sys.path.insert(0, str(HERE))
    from bench_planning import PROJECT_WEIGHTS, block_map

    from planning.algorithms import GAParams, PathProblem
    from planning.exact import shortest_path
    from planning.registry import run_planner

    print(f"\n=== one GAM run against the exact Dijkstra, {maps} random 30x30 maps, "
          f"{repeats} repeat(s)", flush=True)
    rng = np.random.default_rng(20240601)
    warm = block_map((30, 30), np.random.default_rng(0), keep=((1, 1), (30, 30)))
    shortest_path(warm, (1, 1), (30, 30))                  # first calls: imports and caches
    run_planner(PathProblem(warm, (1, 1), (30, 30)), "gam", GAParams(), np.random.default_rng(0))
    gam, exact = [], []
    for k in range(maps):
        gm = block_map((30, 30), rng, keep=((1, 1), (30, 30)))
        for r in range(repeats):
            t0 = time.perf_counter()
            shortest_path(gm, (1, 1), (30, 30))
            exact.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            problem = PathProblem(gm, (1, 1), (30, 30), weights=PROJECT_WEIGHTS)
            run_planner(problem, "gam", GAParams(), np.random.default_rng(1000 * r + k))
            gam.append(time.perf_counter() - t0)
    g, e = statistics.median(gam), statistics.median(exact)
    print(f"GAM median {g:.3f} s, exact Dijkstra median {e * 1000:.1f} ms, ratio {g / e:.0f}× "
          f"(the issue's target: ≤ 20×, 'about 0.05 s quiet' when its Dijkstra took ~2.5 ms)")
    row("GAM 30×30 (s), vs exact Dijkstra", f"{g:.3f} s", f"{e * 1000:.1f} ms", g / e,
        "≤ 20×", g / e <= 20)
    # the same runs again, the seconds spent inside the compiled kernels summed per run:
    # what would remain of a run with no Python at all around them
    inside = []
    rng = np.random.default_rng(20240601)
    with kernel_clock() as clock:
        for k in range(maps):
            gm = block_map((30, 30), rng, keep=((1, 1), (30, 30)))
            for r in range(repeats):
                clock[0] = 0.0
                problem = PathProblem(gm, (1, 1), (30, 30), weights=PROJECT_WEIGHTS)
                run_planner(problem, "gam", GAParams(), np.random.default_rng(1000 * r + k))
                inside.append(clock[0])
    i = statistics.median(inside)
    print(f"of which inside the compiled kernels (planning.kernels, calls from Python timed): "
          f"median {i * 1000:.1f} ms per run, {i / e:.0f}× the exact Dijkstra: the floor of "
          f"any speed-up of the Python around them")
    row("GAM 30×30, its compiled kernels alone", f"{i * 1000:.1f} ms", f"{e * 1000:.1f} ms",
        i / e)


@contextlib.contextmanager
def kernel_clock():
    """While active, every kernel of `planning.kernels` called from Python adds its wall
    seconds to ``clock[0]`` (the callers look the kernels up on the module at each call)."""
    from numba.core.registry import CPUDispatcher

    from planning import kernels

    clock = [0.0]
    originals = {name: f for name, f in vars(kernels).items() if isinstance(f, CPUDispatcher)}

    def timed(f):
        def call(*args):
            t0 = time.perf_counter()
            try:
                return f(*args)
            finally:
                clock[0] += time.perf_counter() - t0
        return call

    for name, f in originals.items():
        setattr(kernels, name, timed(f))
    try:
        yield clock
    finally:
        for name, f in originals.items():
            setattr(kernels, name, f)


def bigmaps(sizes: list[int]) -> None:
    """GAM and exact on big maps: seconds and peak RSS (`bench_bigmaps.py`)."""
    _, out, _ = run("big maps", [sys.executable, str(HERE / "bench_bigmaps.py"), "--json",
                              "--sizes", *map(str, sizes)])
    records = {}
    for line in out.splitlines():
        if line.startswith("{"):
            r = json.loads(line)
            records[(r["planner"], r["n"])] = r
    targets = {1000: (15.0, 1.0), 2000: (None, 2.0)}
    for n in sizes:
        gam, exact = records.get(("gam", n)), records.get(("exact", n))
        if gam is None or "failed" in gam:
            row(f"GAM {n}² (s, GB)", f"failed: {(gam or {}).get('failed', '?')}")
            continue
        seconds_t, gb_t = targets.get(n, (None, None))
        ref_s = exact["seconds"] if exact and "failed" not in exact else None
        row(f"GAM {n}² seconds, vs exact", f"{gam['seconds']:.1f} s",
            f"{ref_s:.1f} s" if ref_s else "-", gam["seconds"] / ref_s if ref_s else None,
            f"≤ {seconds_t:g} s" if seconds_t else "-",
            gam["seconds"] <= seconds_t if seconds_t else None)
        ref_gb = exact["peak_rss_gb"] if ref_s else None
        row(f"GAM {n}² peak RSS, vs exact", f"{gam['peak_rss_gb']:.2f} GB",
            f"{ref_gb:.2f} GB" if ref_gb else "-", gam["peak_rss_gb"] / ref_gb if ref_gb else None,
            f"≤ {gb_t:g} GB" if gb_t else "-", gam["peak_rss_gb"] <= gb_t if gb_t else None)


def fresh_copy(tmp: str) -> Path:
    copy = Path(tmp) / "project"
    shutil.copytree(ROOT, copy, ignore=shutil.ignore_patterns(
        "results", ".snakemake", ".git", "benchmarks", "__pycache__", ".hypothesis",
        ".pytest_cache"))
    return copy


def _rule_seconds(copy: Path) -> tuple[dict, float]:
    """Seconds per rule (sum of Snakemake's benchmark files) and the largest job's max_rss."""
    totals, peak = {}, 0.0
    for tsv in sorted(copy.glob("results/_work/**/benchmarks/*.tsv")):
        rule = tsv.stem.split("-")[0]
        header, values_line = tsv.read_text().splitlines()[:2]
        values = dict(zip(header.split("\t"), values_line.split("\t"), strict=True))
        totals[rule] = totals.get(rule, 0.0) + float(values["s"])
        peak = max(peak, float(values["max_rss"]))
    return totals, peak


def workflow(target: str, limit: float, cores: int = 2) -> None:
    """`snakemake -c<cores> <target>` from scratch in a fresh copy of the project, twice: first
    with no numba cache (a fresh clone's first run: each job compiles the kernels it uses),
    then with results/ and .snakemake removed and the kernels' cache kept (every later run
    from scratch); wall seconds of both and, for the second, the seconds per rule."""
    with tempfile.TemporaryDirectory(prefix="pierpath-wf-") as tmp:
        copy = fresh_copy(tmp)
        env = {**os.environ, "PYTHONPATH": str(copy), "MPLBACKEND": "Agg"}
        command = [sys.executable, "-m", "snakemake", f"-c{cores}", target, "--quiet", "all"]
        cold, _, cold_ok = run(f"snakemake -c{cores} {target} (fresh copy, no kernel cache)",
                               command, cwd=copy, env=env)
        shutil.rmtree(copy / "results", ignore_errors=True)
        shutil.rmtree(copy / ".snakemake", ignore_errors=True)
        warm, _, warm_ok = run(f"snakemake -c{cores} {target} (results removed, kernels cached)",
                               command, cwd=copy, env=env)
        totals, peak = _rule_seconds(copy)
        print(f"snakemake -c{cores} {target}: {cold:.1f} s wall cold, {warm:.1f} s warm; peak "
              f"memory of one job {peak:.0f} MB (Snakemake's max_rss)")
        print("seconds per rule, warm run (sum of Snakemake's benchmark files):")
        for rule, s in sorted(totals.items(), key=lambda kv: -kv[1]):
            print(f"  {rule:10s} {s:7.1f} s")
    row(f"snakemake -c{cores} {target} from scratch, kernels cached", _timed(warm, warm_ok),
        target=f"≤ {limit:g} s", met=warm_ok and warm <= limit)
    row("  the same, first run of a fresh copy (compiles)", _timed(cold, cold_ok),
        target=f"≤ {limit:g} s", met=cold_ok and cold <= limit)


def _timed(seconds: float, ok: bool) -> str:
    """A measured wall time, or that its command failed (its time then means nothing)."""
    return f"{seconds:.1f} s" if ok else f"failed after {seconds:.0f} s"


SUMMARY = re.compile(r"^SUMMARY\s+(.*)$")


def _summary(output: str) -> dict:
    """The ``SUMMARY key=value ...`` line that bench_cfd.py and bench_openfoam.py end with."""
    for line in reversed(output.splitlines()):
        match = SUMMARY.match(line.strip())
        if match:
            return dict(re.findall(r"(\w+)=(\S+)", match.group(1)))
    return {}


def cfd(quick: bool) -> None:
    """The builtin solver at the paper's mesh size including meshing (bench_cfd.py), and its
    potential solve against potentialFoam on the same mesh (bench_openfoam.py)."""
    py = sys.executable
    builtin = _summary(run("builtin CFD", [py, str(HERE / "bench_cfd.py")])[1])
    if "builtin_335k_total_s" in builtin:
        cells = builtin.get("builtin_335k_cells", "?")
        for kind, key, mesh in (("wall", "builtin_335k_total_s", "mesh_s"),
                                ("CPU", "builtin_335k_cpu_s", "mesh_cpu_s")):
            if key in builtin:
                total = float(builtin[key])
                row(f"builtin solver, {cells} cells, incl. meshing ({kind})",
                    f"{total:.2f} s (mesh {builtin.get(mesh, '?')} s)", target="≤ 5 s",
                    met=total <= 5)
        if "calibrated_total_s" in builtin:        # the default: potential flow plus the wake
            total = float(builtin["calibrated_total_s"])
            row(f"  the default (calibrated wake), {cells} cells, incl. meshing (wall)",
                f"{total:.2f} s", target="≤ 5 s", met=total <= 5)
    else:
        row("builtin solver ~335k cells incl. meshing", "no SUMMARY line", target="≤ 5 s")
    if shutil.which("potentialFoam") is None:
        row("builtin potential solve vs potentialFoam", "OpenFOAM not installed",
            target="≤ potentialFoam")
        return
    foam = _summary(run("OpenFOAM against builtin", [py, str(HERE / "bench_openfoam.py"),
                                                     "--sizes", "", "--repeat",
                                                     "1" if quick else "3"])[1])
    if "potentialFoam_s" not in foam:
        row("builtin potential solve vs potentialFoam", "no SUMMARY line",
            target="≤ potentialFoam")
        return
    cells = foam.get("potential_cells", "?")
    for kind, mine, theirs in (("wall", "builtin_potential_s", "potentialFoam_s"),
                               ("CPU", "builtin_potential_cpu_s", "potentialFoam_cpu_s")):
        if mine in foam and theirs in foam:
            a, b = float(foam[mine]), float(foam[theirs])
            row(f"builtin potential solve, {cells} cells, vs potentialFoam ({kind})",
                f"{a:.2f} s", f"{b:.2f} s", a / b, "≤ 1×", a <= b)


def pytest_wall() -> None:
    """``python -m pytest -q`` here (kernels cached) and on a fresh clone of HEAD, with
    ``CI=true`` where OpenFOAM is installed (what .ci/run runs: the numba kernels compile
    during the suite)."""
    seconds, _, ok = run("test suite",
                         [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"])
    row("python -m pytest, kernels cached", _timed(seconds, ok), target="≤ 120 s",
        met=ok and seconds <= 120)
    with tempfile.TemporaryDirectory(prefix="pierpath-clone-") as tmp:
        clone = Path(tmp) / "clone"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        # CI=true makes a missing OpenFOAM a failure (as in CI); without it, its tests skip
        ci = shutil.which("simpleFoam") is not None
        env = {**os.environ, "PYTHONPATH": str(clone), **({"CI": "true"} if ci else {})}
        fresh, _, ok = run("test suite, fresh clone", [sys.executable, "-m", "pytest", "-q"],
                           cwd=clone, env=env)
    row(f"python -m pytest, fresh clone{' (CI=true)' if ci else ' (no OpenFOAM)'}",
        _timed(fresh, ok), target="≤ 120 s", met=ok and fresh <= 120)


def print_table() -> None:
    head = ("what", "measured", "reference", "ratio", "target", "met?")
    widths = [max(len(str(r[i])) for r in [head, *ROWS]) for i in range(len(head))]
    print("\n=== summary")
    for r in [head, tuple("-" * w for w in widths), *ROWS]:
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="fewer repeats, big maps at 1000² only, OpenFOAM at two sizes")
    parser.add_argument("--pytest", action="store_true", help="also time the test suite")
    parser.add_argument("--skip", nargs="+", default=[],
                        choices=("gam", "bigmaps", "piers4", "all", "cfd"),
                        help="leave these rows out")
    args = parser.parse_args()
    if "gam" not in args.skip:
        gam_vs_exact(maps=3 if args.quick else 5, repeats=1 if args.quick else 3)
    if "bigmaps" not in args.skip:
        bigmaps([1000] if args.quick else [1000, 2000])
    if "piers4" not in args.skip:
        workflow("results/piers4", limit=20)
    if "all" not in args.skip:
        workflow("all", limit=60)
    if "cfd" not in args.skip:
        cfd(args.quick)
    if args.pytest:
        pytest_wall()
    print_table()
    return 0


if __name__ == "__main__":
    sys.exit(main())
