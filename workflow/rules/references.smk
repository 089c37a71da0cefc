# RANS references (needs OpenFOAM): `snakemake -c2 references` runs the time-averaged URANS of
# every protocol layout (cfd.references.LAYOUTS), the tandem (steady), single-pier and tandem
# (URANS) mesh studies into results/references/ (FRESH). The committed set the cross-check and the
# tests read is data/references/ (REFERENCES): no rule writes there, so no run can rerun
# OpenFOAM over it or delete it; a fresh reference is adopted by copying its files there
# (data/references/README.md).
import re

from cfd.references import LAYOUTS

REFERENCES = "data/references"
FRESH = "results/references"


wildcard_constraints:
    layout="|".join(re.escape(name) for name in LAYOUTS),


rule reference:
    output:
        npz=f"{FRESH}/{{layout}}.npz",
        json=f"{FRESH}/{{layout}}.json",
    params:
        stage="reference",
        case=lambda wc: f"{WORK}/references/{wc.layout}.openfoam",
    log:
        f"{WORK}/references/logs/{{layout}}.log",
    benchmark:
        f"{WORK}/references/benchmarks/{{layout}}.tsv"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
    script:
        "../scripts/run_reference.py"


rule mesh_study:
    output:
        f"{FRESH}/mesh_study.json",
    params:
        stage="mesh_study",
        case=f"{WORK}/references/mesh_study",
    log:
        f"{WORK}/references/logs/mesh_study.log",
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
    script:
        "../scripts/run_reference.py"


rule urans_mesh_study:
    output:
        f"{FRESH}/urans_mesh_study.json",
    params:
        stage="urans_mesh_study",
        layout="single_u1.2",
        steady_level="medium",
        case=f"{WORK}/references/urans_mesh_study",
    log:
        f"{WORK}/references/logs/urans_mesh_study.log",
    threads: 1
    resources:
        mem_mb=4000,
        runtime=90,
    script:
        "../scripts/run_reference.py"


rule tandem_urans_mesh_study:
    output:
        f"{FRESH}/urans_mesh_study_tandem_3d.json",
    params:
        stage="urans_mesh_study",
        layout="tandem_3d",
        steady_level="",
        case=f"{WORK}/references/urans_mesh_study_tandem_3d",
    log:
        f"{WORK}/references/logs/urans_mesh_study_tandem_3d.log",
    threads: 1
    resources:
        mem_mb=4000,
        runtime=90,
    script:
        "../scripts/run_reference.py"


rule references_report:
    input:
        expand(f"{REFERENCES}/{{layout}}.json", layout=LAYOUTS),
        f"{REFERENCES}/urans_mesh_study.json",
        f"{REFERENCES}/urans_mesh_study_tandem_3d.json",
    output:
        "results/references/report.md",
    params:
        stage="references_report",
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    script:
        "../scripts/run_reference.py"


rule references:
    input:
        expand(f"{FRESH}/{{layout}}.json", layout=LAYOUTS),
        f"{FRESH}/mesh_study.json",
        f"{FRESH}/urans_mesh_study.json",
        f"{FRESH}/urans_mesh_study_tandem_3d.json",
        "results/references/report.md",
