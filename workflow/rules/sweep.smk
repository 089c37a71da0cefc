# Parameter sweeps: one scenario per value (see config/README.md), then a summary per sweep.


rule sweep:
    input:
        summaries=lambda wc: [f"{WORK}/{name}/summary.json" for value, name in SWEEPS[wc.sweep]],
    output:
        directory("results/sweeps/{sweep}"),
    params:
        stage="sweep",
        settings=lambda wc: {"name": wc.sweep, **config["sweeps"][wc.sweep],
                             "points": SWEEPS[wc.sweep]},
    log:
        f"{WORK}/logs/sweep-{{sweep}}.log",
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    script:
        "../scripts/run_stage.py"


rule sweeps:
    input:
        expand("results/sweeps/{sweep}", sweep=SWEEPS),
