# CFD stage: gmsh mesh, flow field (builtin | openfoam | export), planning grid.


rule mesh:
    output:
        msh=f"{WORK}/{{scenario}}/mesh.msh",
        vtu=f"{WORK}/{{scenario}}/mesh.vtu",
    params:
        stage="mesh",
        settings=settings,
    log:
        f"{WORK}/{{scenario}}/logs/mesh.log",
    benchmark:
        f"{WORK}/{{scenario}}/benchmarks/mesh.tsv"
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/run_stage.py"


def flow_inputs(wildcards):
    source = SETTINGS[wildcards.scenario]["flow"]["source"]
    return {"msh": f"{WORK}/{wildcards.scenario}/mesh.msh"} if source == "builtin" else {}


def flow_threads(wildcards):
    return SETTINGS[wildcards.scenario]["flow"].get("threads", 1)


rule flow:
    input:
        unpack(flow_inputs),
    output:
        vtu=f"{WORK}/{{scenario}}/flow.vtu",
        png=f"{WORK}/{{scenario}}/flow.png",
    params:
        stage="flow",
        settings=settings,
        case=lambda wc: f"{WORK}/{wc.scenario}/openfoam",
    threads: flow_threads
    log:
        f"{WORK}/{{scenario}}/logs/flow.log",
    benchmark:
        f"{WORK}/{{scenario}}/benchmarks/flow.tsv"
    resources:
        mem_mb=4000,
        runtime=60,
    script:
        "../scripts/run_stage.py"


def gridmap_inputs(wildcards):
    s = SETTINGS[wildcards.scenario]
    if "map" in s:
        return {"map": s["map"]}
    return {"flow": f"{WORK}/{wildcards.scenario}/flow.vtu"}


rule gridmap:
    input:
        unpack(gridmap_inputs),
    output:
        npz=f"{WORK}/{{scenario}}/gridmap.npz",
        png=f"{WORK}/{{scenario}}/gridmap.png",
    params:
        stage="gridmap",
        settings=settings,
    log:
        f"{WORK}/{{scenario}}/logs/gridmap.log",
    benchmark:
        f"{WORK}/{{scenario}}/benchmarks/gridmap.tsv"
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/run_stage.py"
