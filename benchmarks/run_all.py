"""Every measurement in one run: the planning benchmark, the CFD benchmark (builtin against
OpenFOAM per mesh size), and the wall time and peak memory of `snakemake -c2 all` from scratch
with the builtin solver (in a temporary copy of the project, so results/ is left alone).

    python benchmarks/run_all.py            # everything (about 15-20 minutes here)
    python benchmarks/run_all.py --quick    # fewer repeats, OpenFOAM at two sizes only
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HERE = Path(__file__).resolve().parent


def run(title: str, command: list[str], cwd: Path = ROOT) -> float:
    """Run one benchmark script, streaming its output; returns wall seconds."""
    print(f"\n=== {title}: {' '.join(command)}", flush=True)
    start = time.perf_counter()
    subprocess.run(command, cwd=cwd, check=True)
    return time.perf_counter() - start


def workflow_all(cores: int = 2) -> None:
    """`snakemake -c2 all` in a fresh copy of the project; prints wall time and peak memory."""
    with tempfile.TemporaryDirectory(prefix="pierpath-all-") as tmp:
        copy = Path(tmp) / "project"
        shutil.copytree(ROOT, copy, ignore=shutil.ignore_patterns(
            "results", ".snakemake", ".git", "benchmarks", "__pycache__", ".hypothesis"))
        seconds = run(f"snakemake -c{cores} all (fresh copy)",
                      [sys.executable, "-m", "snakemake", f"-c{cores}", "all", "--quiet",
                       "all"], cwd=copy)
        totals, peak = {}, 0.0
        for tsv in sorted(copy.glob("results/_work/**/benchmarks/*.tsv")):
            rule = tsv.stem.split("-")[0]
            header, row = tsv.read_text().splitlines()[:2]
            values = dict(zip(header.split("\t"), row.split("\t"), strict=True))
            totals[rule] = totals.get(rule, 0.0) + float(values["s"])
            peak = max(peak, float(values["max_rss"]))
        print(f"snakemake -c{cores} all: {seconds:.0f} s wall, peak memory of one job "
              f"{peak:.0f} MB (Snakemake's max_rss; target: under 10 minutes)")
        print("where the time went (sum of Snakemake's benchmark: files per rule):")
        for rule, seconds_rule in sorted(totals.items(), key=lambda kv: -kv[1]):
            print(f"  {rule:10s} {seconds_rule:7.1f} s")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and sizes")
    args = parser.parse_args()
    py = sys.executable
    run("planning", [py, str(HERE / "bench_planning.py")] + (["--quick"] if args.quick else []))
    run("builtin CFD", [py, str(HERE / "bench_cfd.py")])
    run("OpenFOAM against builtin", [py, str(HERE / "bench_openfoam.py")]
        + (["--sizes", "2,1"] if args.quick else []))
    workflow_all()
    return 0


if __name__ == "__main__":
    sys.exit(main())
