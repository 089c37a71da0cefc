"""Scale-out: a small scenario through Snakemake's cluster-generic executor, every job a
separately submitted process (profiles/local-submit/submit.sh stands in for sbatch)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.test_workflow import SNAKEFILE, make_workdir

ROOT = Path(__file__).resolve().parent.parent
SUBMIT = ROOT / "profiles" / "local-submit" / "submit.sh"

pytestmark = pytest.mark.workflow


def test_jobs_run_as_submitted_processes(tmp_path):
    workdir = make_workdir(tmp_path / "w")
    log_dir = tmp_path / "submissions"
    proc = subprocess.run(
        [sys.executable, "-m", "snakemake", "-s", str(SNAKEFILE), "-d", str(workdir),
         "--executor", "cluster-generic", "--cluster-generic-submit-cmd", str(SUBMIT),
         "--jobs", "4", "--latency-wait", "5", "--seconds-between-status-checks", "0",
         "results/tiny_static"],
        capture_output=True, text=True, timeout=600, check=False,
        env={**os.environ, "PIERPATH_SUBMIT_LOG": str(log_dir)})
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (workdir / "results" / "tiny_static" / "table.md").is_file()
    submissions = (log_dir / "submissions.txt").read_text().splitlines()
    # gridmap, 3 planners, the exact references (one job), report: each submitted on its own
    assert len(submissions) == 6
    assert len({line.split()[0] for line in submissions}) == 6
