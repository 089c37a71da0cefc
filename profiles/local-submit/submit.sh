#!/usr/bin/env bash
# A stand-in for a batch system's submit command (sbatch, qsub) for Snakemake's
# cluster-generic executor: runs the job script as a separate, detached process, records the
# submission, and prints a job id. Used by tests/test_cluster.py and for trying the
# cluster path on one machine.
set -euo pipefail
jobscript="$1"
log_dir="${PIERPATH_SUBMIT_LOG:-.snakemake/local-submit}"
mkdir -p "$log_dir"
id="local-$(date +%s%N)-$$"
echo "$id $jobscript" >> "$log_dir/submissions.txt"
nohup bash "$jobscript" > "$log_dir/$id.out" 2>&1 &
echo "$id"
