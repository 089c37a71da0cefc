# Ablation: each departure from the paper (a `ga` switch) flipped alone from the paper's
# reading, on the scenarios of the config's `ablation` block (config/README.md).


def ablation_bases():
    return sorted({s["base"] for s in ABLATION.values()})


rule ablation:
    input:
        runs=[d for name in ABLATION for d in run_dirs(name)],
        exact=[exact_dir(base) for base in ablation_bases()],
        gridmaps=[f"{WORK}/{base}/gridmap.npz" for base in ablation_bases()],
    output:
        directory("results/ablation"),
    params:
        stage="ablation",
        settings={"name": "ablation"},
        variants=ABLATION,
        exact=[f for base in ablation_bases() for f in exact_files(base)],
        bases={base: SETTINGS[base] for base in ablation_bases()},
    log:
        f"{WORK}/logs/ablation.log",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    script:
        "../scripts/run_stage.py"
