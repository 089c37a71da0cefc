"""Time and peak memory of GAM and the exact shortest path on big random block maps.

Each run (one planner, one map size) is its own subprocess, so each peak RSS is its own: the
child builds the random block map (`bench_planning.block_map`, ~25 % obstacles, start (1, 1),
goal (n, n)), runs the planner once (GAM: population 50, 50 iterations, weights (1, 0.05),
seed 0; exact: `planning.exact` shortest path) and reports wall seconds for the map and for the
planner, its peak RSS (``ru_maxrss``, the map's making included: "peak GB") and the peak of
the planner run alone, the map in memory ("plan GB"; Linux, where the peak can be reset once
the map is made). ``--profile DIR`` also writes a
cProfile of each planner run to DIR, ``--limit-gb`` caps each child's address space so a run
that would exhaust the machine fails instead (reported as such).

Run: ``python benchmarks/bench_bigmaps.py [--sizes 1000 2000] [--planners gam exact] [--json]``
(``--json``: one JSON record per run, as `run_all.py` reads them).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def child(planner: str, n: int, seed: int, profile: str | None) -> dict:
    sys.path.insert(0, str(HERE))
    from bench_planning import PROJECT_WEIGHTS, block_map

    from planning.algorithms import GAParams, PathProblem
    from planning.registry import run_exact, run_planner

    t0 = time.perf_counter()
    gm = block_map((n, n), np.random.default_rng(seed), keep=((1, 1), (n, n)))
    map_s = time.perf_counter() - t0
    map_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    reset = _reset_peak()

    def run():
        if planner == "exact":
            return run_exact("exact", gm, (1, 1), (n, n), weights=PROJECT_WEIGHTS).length_m
        problem = PathProblem(gm, (1, 1), (n, n), weights=PROJECT_WEIGHTS)
        return run_planner(problem, planner, GAParams(), np.random.default_rng(0)).length_m

    t0 = time.perf_counter()
    if profile:
        import cProfile

        prof = cProfile.Profile()
        length = prof.runcall(run)
        prof.dump_stats(str(Path(profile) / f"{planner}_{n}.prof"))
    else:
        length = run()
    seconds = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    return {"planner": planner, "n": n, "map_s": map_s, "map_rss_gb": map_rss,
            "seconds": seconds, "peak_rss_gb": max(rss, map_rss), "length_m": float(length),
            "plan_peak_gb": _peak_gb() if reset else None}


def _reset_peak() -> bool:
    """Reset the process's peak RSS (Linux: /proc/self/clear_refs), so that `_peak_gb` after
    the planner is the planner's peak (the map still in memory) without the map's making."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        return False
    return True


def _peak_gb() -> float | None:
    """The peak RSS since `_reset_peak` (VmHWM of /proc/self/status), GB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 2**20
    return None


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 2000])
    parser.add_argument("--planners", nargs="+", default=["gam", "exact"])
    parser.add_argument("--seed", type=int, default=0, help="seed of the random map")
    parser.add_argument("--profile", metavar="DIR", help="write a cProfile per run to DIR")
    parser.add_argument("--limit-gb", type=float, help="address-space cap per child (GB)")
    parser.add_argument("--json", action="store_true",
                        help="print each run's record as one JSON line instead of the table")
    parser.add_argument("--child", nargs=2, metavar=("PLANNER", "N"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        if args.limit_gb:
            cap = int(args.limit_gb * 2**30)
            resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
        print(json.dumps(child(args.child[0], int(args.child[1]), args.seed, args.profile)))
        return
    if args.profile:
        Path(args.profile).mkdir(parents=True, exist_ok=True)
    if not args.json:
        print(f"{'planner':<7} {'grid':>10} {'map s':>7} {'plan s':>8} {'peak GB':>8} "
              f"{'map GB':>7} {'plan GB':>8} {'length m':>10}")
    for n in args.sizes:
        for planner in args.planners:
            cmd = [sys.executable, __file__, "--child", planner, str(n), "--seed", str(args.seed)]
            if args.profile:
                cmd += ["--profile", args.profile]
            if args.limit_gb:
                cmd += ["--limit-gb", str(args.limit_gb)]
            done = subprocess.run(cmd, capture_output=True, text=True)
            if done.returncode:
                last = (done.stderr.strip().splitlines() or ["?"])[-1]
                if args.json:
                    print(json.dumps({"planner": planner, "n": n, "failed": last}), flush=True)
                else:
                    print(f"{planner:<7} {f'{n}x{n}':>10}   failed: {last}", flush=True)
                continue
            r = json.loads(done.stdout.strip().splitlines()[-1])
            if args.json:
                print(json.dumps(r), flush=True)
                continue
            plan_gb = "-" if r["plan_peak_gb"] is None else f"{r['plan_peak_gb']:.2f}"
            print(f"{planner:<7} {f'{n}x{n}':>10} {r['map_s']:>7.1f} {r['seconds']:>8.1f} "
                  f"{r['peak_rss_gb']:>8.2f} {r['map_rss_gb']:>7.2f} {plan_gb:>8} "
                  f"{r['length_m']:>10.1f}", flush=True)


if __name__ == "__main__":
    main()
