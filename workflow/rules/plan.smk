# Planning: one job per planner (its trials, one JSON each), one for a scenario's exact
# references (all of them: each takes well under the second a job costs to start).


def plan_inputs(wildcards):
    """The grid map (an ablation variant's: its base scenario's) and, for a single-target
    task, the exact references (the min-E one: the within-2% convergence measure)."""
    base = SETTINGS[wildcards.scenario].get("base", wildcards.scenario)
    out = {"gridmap": f"{WORK}/{base}/gridmap.npz"}
    if "targets" not in SETTINGS[wildcards.scenario]:
        out["exact"] = exact_dir(base)
    return out


def exact_fitness_file(wildcards):
    base = SETTINGS[wildcards.scenario].get("base", wildcards.scenario)
    single = "targets" not in SETTINGS[wildcards.scenario]
    return f"{exact_dir(base)}/exact-fitness.json" if single else None


rule plan:
    input:
        unpack(plan_inputs),
    output:
        runs=directory(f"{WORK}/{{scenario}}/runs/{{algorithm}}"),
    params:
        stage="plan",
        settings=settings,
        exact_fitness=exact_fitness_file,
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
        directory(exact_dir("{scenario}")),
    params:
        stage="exact",
        settings=settings,
        algorithms=lambda wc: exact_algorithms(SETTINGS[wc.scenario]),
    log:
        f"{WORK}/{{scenario}}/logs/exact.log",
    benchmark:
        f"{WORK}/{{scenario}}/benchmarks/exact.tsv"
    priority: PRIORITY["exact"]
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/run_stage.py"
