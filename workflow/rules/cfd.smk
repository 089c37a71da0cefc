# CFD stage: gmsh mesh and flow field (builtin | openfoam | export), planning grid.
# The builtin solver's mesh is made in its flow job (one job start-up instead of two); an
# OpenFOAM case meshes itself and an export needs no mesh.
import os
from pathlib import Path

from pierpath.app.settings import resolve

BUILTIN_CASES = sorted(c for c, s in CASE_SETTINGS.items() if s["flow"]["source"] == "builtin")
OTHER_CASES = sorted(set(CASE_SETTINGS) - set(BUILTIN_CASES))


def flow_threads(wildcards):
    return CASE_SETTINGS[wildcards.case]["flow"]["threads"]


rule builtin_flow:
    output:
        msh=f"{FLOWS}/{{case}}/mesh.msh",
        mesh_vtu=f"{FLOWS}/{{case}}/mesh.vtu",
        vtu=f"{FLOWS}/{{case}}/flow.vtu",
        png=report(f"{FLOWS}/{{case}}/flow.png", category="Flow fields",
                   caption="../report/flow.rst"),
    wildcard_constraints:
        case="|".join(BUILTIN_CASES) or "(?!)",
    params:
        stage="builtin_flow",
        settings=case_settings,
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


def export_files(wildcards):
    """An export's file, or every file of its case folder, as the flow job's input: a change
    to the export reruns the job (OpenFOAM runs read nothing)."""
    flow = CASE_SETTINGS[wildcards.case]["flow"]
    if flow["source"] != "export":
        return []
    root = resolve(flow["path"])       # as the stage finds it (checked on start to exist)
    if not root.is_dir():
        return [str(root)]
    files = (Path(d) / f for d, _, names in os.walk(root) for f in names)
    return sorted(str(f) for f in files if f.exists())      # not a dangling link


rule flow:
    input:
        export_files,
    output:
        vtu=f"{FLOWS}/{{case}}/flow.vtu",
        png=report(f"{FLOWS}/{{case}}/flow.png", category="Flow fields",
                   caption="../report/flow.rst"),
    wildcard_constraints:
        case="|".join(OTHER_CASES) or "(?!)",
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
