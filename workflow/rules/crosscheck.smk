# CFD cross-check: the builtin solver against OpenFOAM on each listed scenario's grid.
CROSSCHECK = crosscheck_settings(config)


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


rule crosscheck:
    input:
        expand(f"{WORK}/crosscheck/{{scenario}}.json", scenario=CROSSCHECK["scenarios"]),
    output:
        directory("results/crosscheck"),
    params:
        stage="crosscheck",
        settings={"name": "crosscheck"},
    log:
        f"{WORK}/crosscheck/logs/report.log",
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    script:
        "../scripts/run_stage.py"
