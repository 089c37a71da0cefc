# Planning: one job per planner (its trials, one JSON each), one per exact reference.


def plan_inputs(wildcards):
    """The grid map (an ablation variant's: its base scenario's) and, for a single-target
    task, the exact min-E reference of the within-2% convergence measure."""
    s = SETTINGS[wildcards.scenario]
    base = s.get("base", wildcards.scenario)
    out = {"gridmap": f"{WORK}/{base}/gridmap.npz"}
    if "targets" not in s:
        out["exact_fitness"] = f"{WORK}/{base}/exact/exact-fitness.json"
    return out


rule plan:
    input:
        unpack(plan_inputs),
    output:
        runs=directory(f"{WORK}/{{scenario}}/runs/{{algorithm}}"),
    params:
        stage="plan",
        settings=settings,
    log:
        f"{WORK}/{{scenario}}/logs/plan-{{algorithm}}.log",
    benchmark:
        f"{WORK}/{{scenario}}/benchmarks/plan-{{algorithm}}.tsv"
    priority: plan_priority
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
    priority: PRIORITY["exact"]
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/run_stage.py"
