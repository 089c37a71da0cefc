"""The application layer: scenario settings, the pipeline stages and the command line.

It is the only layer that imports both `cfd` and `planning`; the Snakemake rules and the CLI
call the same functions here.
"""
