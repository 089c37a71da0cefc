# Snakemake's default profile for this workflow (read automatically).
# An interrupted run leaves no half-written output (every stage writes to a temporary file and
# renames it into place); jobs it did not finish are simply run again next time.
rerun-incomplete: true
