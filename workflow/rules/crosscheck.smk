# CFD cross-checks.
# `snakemake -c2 crosscheck`: the builtin solver against the stored RANS references of
# data/references/ (no OpenFOAM needed) on every layout of the training / validation protocol
# (cfd.references.LAYOUTS), on the planning grid and by flying builtin-planned paths on the
# reference; results/crosscheck/report.md has one table per role.
# `snakemake -c2 crosscheck_steady` (needs OpenFOAM): the builtin against a steady simpleFoam
# run on the same mesh, on each listed scenario's grid (results/crosscheck_steady/).
CROSSCHECK = crosscheck_settings(config)


rule crosscheck:
    input:
        expand(f"{REFERENCES}/{{layout}}.{{ext}}", layout=LAYOUTS, ext=("npz", "json")),
    output:
        directory("results/crosscheck"),
    params:
        stage="crosscheck",
        work=f"{WORK}/crosscheck/protocol",
    log:
        f"{WORK}/crosscheck/logs/protocol.log",
    benchmark:
        f"{WORK}/crosscheck/benchmarks/protocol.tsv"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    script:
        "../scripts/run_reference.py"


rule crosscheck_case:
    output:
        json=f"{WORK}/crosscheck/{{scenario}}.json",
        png=f"{WORK}/crosscheck/{{scenario}}.png",
    params:
        stage="crosscheck_case",
        settings=settings,
        crosscheck=CROSSCHECK,
        case=lambda wc: f"{WORK}/crosscheck/{wc.scenario}.openfoam",
    threads: lambda wc: SETTINGS[wc.scenario]["flow"]["threads"]
    log:
        f"{WORK}/crosscheck/logs/{{scenario}}.log",
    benchmark:
        f"{WORK}/crosscheck/benchmarks/{{scenario}}.tsv"
    resources:
        mem_mb=4000,
        runtime=60,
    script:
        "../scripts/run_stage.py"


rule crosscheck_steady:
    input:
        expand(f"{WORK}/crosscheck/{{scenario}}.json", scenario=CROSSCHECK["scenarios"]),
    output:
        directory("results/crosscheck_steady"),
    params:
        stage="crosscheck_steady_report",
        settings={"name": "crosscheck_steady"},
    log:
        f"{WORK}/crosscheck/logs/report.log",
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    script:
        "../scripts/run_stage.py"
