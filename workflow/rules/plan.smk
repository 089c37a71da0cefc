# Planning: one job per planner (its trials, one JSON each), one per exact reference.


rule plan:
    input:
        gridmap=f"{WORK}/{{scenario}}/gridmap.npz",
    output:
        runs=directory(f"{WORK}/{{scenario}}/runs/{{algorithm}}"),
    params:
        stage="plan",
        settings=settings,
    log:
        f"{WORK}/{{scenario}}/logs/plan-{{algorithm}}.log",
    benchmark:
        f"{WORK}/{{scenario}}/benchmarks/plan-{{algorithm}}.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    script:
        "../scripts/run_stage.py"


rule exact:
    input:
        gridmap=f"{WORK}/{{scenario}}/gridmap.npz",
    output:
        json=f"{WORK}/{{scenario}}/exact/{{algorithm}}.json",
    params:
        stage="exact",
        settings=settings,
    log:
        f"{WORK}/{{scenario}}/logs/exact-{{algorithm}}.log",
    benchmark:
        f"{WORK}/{{scenario}}/benchmarks/exact-{{algorithm}}.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/run_stage.py"
