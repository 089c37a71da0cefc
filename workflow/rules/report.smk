# Reporting: the scenario's table and figures, and its results folder, in one job.


def copied_inputs(wildcards):
    """The stages' files shown in the results folder beside the report's own."""
    base = f"{WORK}/{wildcards.scenario}"
    files = [f"{base}/gridmap.npz", f"{base}/gridmap.png"]
    if has_flow(wildcards.scenario):
        files.append(f"{FLOWS}/{FLOW_CASE[wildcards.scenario]}/flow.png")
    return files


rule report:
    input:
        gridmap=f"{WORK}/{{scenario}}/gridmap.npz",
        runs=lambda wc: run_dirs(wc.scenario),
        exact=lambda wc: exact_dir(wc.scenario),
        copied=copied_inputs,
    output:
        csv=f"{WORK}/{{scenario}}/table.csv",
        md=f"{WORK}/{{scenario}}/table.md",
        summary=f"{WORK}/{{scenario}}/summary.json",
        paths_png=report(f"{WORK}/{{scenario}}/paths.png", category="Paths",
                         subcategory="{scenario}", caption="../report/paths.rst"),
        convergence_png=report(f"{WORK}/{{scenario}}/convergence.png", category="Convergence",
                               subcategory="{scenario}", caption="../report/convergence.rst"),
        folder=directory("results/{scenario}"),
    params:
        stage="report",
        settings=settings,
        exact=lambda wc: exact_files(wc.scenario),
    log:
        f"{WORK}/{{scenario}}/logs/report.log",
    benchmark:
        f"{WORK}/{{scenario}}/benchmarks/report.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    script:
        "../scripts/run_stage.py"


rule tables:
    input:
        summaries=expand(f"{WORK}/{{scenario}}/summary.json", scenario=PAPER_SCENARIOS),
        folders=expand("results/{scenario}", scenario=PAPER_SCENARIOS),
    output:
        tables=directory("results/tables"),
        report="results/report.md",
    params:
        stage="tables",
        settings={"name": "all"},
    log:
        f"{WORK}/logs/tables.log",
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    script:
        "../scripts/run_stage.py"
