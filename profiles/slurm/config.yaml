# Snakemake profile for a SLURM cluster (snakemake-executor-plugin-slurm):
#   pip install snakemake-executor-plugin-slurm
#   snakemake --profile profiles/slurm all
# Every rule declares threads and resources (mem_mb, runtime in minutes), which the plugin
# turns into sbatch requests; the flow rule asks for `flow.threads` cores, and the OpenFOAM
# backend then decomposes the case and runs simpleFoam under MPI on them.
# Jobs share nothing but files: the working directory must be on a shared filesystem.
executor: slurm
jobs: 100                      # jobs in the queue at once
latency-wait: 60               # seconds to wait for files to appear on the shared filesystem
retries: 1
printshellcmds: true
default-resources:
  slurm_partition: "normal"    # set to your cluster's partition
  slurm_account: ""            # set to your account if the cluster needs one
  mem_mb: 2000
  runtime: 30
set-resources:
  flow:
    mem_mb: 8000
    runtime: 240
