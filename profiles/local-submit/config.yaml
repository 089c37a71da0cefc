# Snakemake's cluster-generic executor with a local "submit" command: every job runs as its
# own detached process, as on a cluster. `snakemake --profile profiles/local-submit all`
executor: cluster-generic
cluster-generic-submit-cmd: "profiles/local-submit/submit.sh"
jobs: 4
latency-wait: 5
seconds-between-status-checks: 1
