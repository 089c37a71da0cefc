# CFD stage: gmsh mesh, flow field (builtin | openfoam | export), planning grid.


rule mesh:
    output:
        msh=f"{FLOWS}/{{case}}/mesh.msh",
        vtu=f"{FLOWS}/{{case}}/mesh.vtu",
    params:
        stage="mesh",
        settings=case_settings,
    log:
        f"{FLOWS}/{{case}}/logs/mesh.log",
    benchmark:
        f"{FLOWS}/{{case}}/benchmarks/mesh.tsv"
    priority: PRIORITY["mesh"]
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/run_stage.py"


def flow_inputs(wildcards):
    source = CASE_SETTINGS[wildcards.case]["flow"]["source"]
    return {"msh": f"{FLOWS}/{wildcards.case}/mesh.msh"} if source == "builtin" else {}


def flow_threads(wildcards):
    return CASE_SETTINGS[wildcards.case]["flow"]["threads"]


rule flow:
    input:
        unpack(flow_inputs),
    output:
        vtu=f"{FLOWS}/{{case}}/flow.vtu",
        png=report(f"{FLOWS}/{{case}}/flow.png", category="Flow fields",
                   caption="../report/flow.rst"),
    params:
        stage="flow",
        settings=case_settings,
        case=lambda wc: f"{FLOWS}/{wc.case}/openfoam",
    priority: PRIORITY["flow"]
    threads: flow_threads
    log:
        f"{FLOWS}/{{case}}/logs/flow.log",
    benchmark:
        f"{FLOWS}/{{case}}/benchmarks/flow.tsv"
    resources:
        mem_mb=4000,
        runtime=60,
    script:
        "../scripts/run_stage.py"


def gridmap_inputs(wildcards):
    s = SETTINGS[wildcards.scenario]
    if "map" in s:
        return {"map": s["map"]}
    return {"flow": f"{FLOWS}/{FLOW_CASE[wildcards.scenario]}/flow.vtu"}


rule gridmap:
    input:
        unpack(gridmap_inputs),
    output:
        npz=f"{WORK}/{{scenario}}/gridmap.npz",
        png=report(f"{WORK}/{{scenario}}/gridmap.png", category="Grid maps",
                   subcategory="{scenario}", caption="../report/gridmap.rst"),
    params:
        stage="gridmap",
        settings=settings,
    log:
        f"{WORK}/{{scenario}}/logs/gridmap.log",
    benchmark:
        f"{WORK}/{{scenario}}/benchmarks/gridmap.tsv"
    priority: PRIORITY["gridmap"]
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/run_stage.py"
