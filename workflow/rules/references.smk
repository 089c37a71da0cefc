# RANS references (needs OpenFOAM): `snakemake -c2 references` runs the time-averaged URANS of
# every protocol layout (cfd.references.LAYOUTS), the tandem (steady) and single-pier (URANS)
# mesh studies into
# data/references/ (committed: the cross-check and the tests read them without OpenFOAM).
import re

from cfd.references import LAYOUTS

REFERENCES = "data/references"


wildcard_constraints:
    layout="|".join(re.escape(name) for name in LAYOUTS),


rule reference:
    output:
        npz=f"{REFERENCES}/{{layout}}.npz",
        json=f"{REFERENCES}/{{layout}}.json",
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
        f"{REFERENCES}/mesh_study.json",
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
        f"{REFERENCES}/urans_mesh_study.json",
    params:
        stage="urans_mesh_study",
        case=f"{WORK}/references/urans_mesh_study",
    log:
        f"{WORK}/references/logs/urans_mesh_study.log",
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
    output:
        "results/references/report.md",
    params:
        stage="references_report",
    script:
        "../scripts/run_reference.py"


rule references:
    input:
        expand(f"{REFERENCES}/{{layout}}.json", layout=LAYOUTS),
        f"{REFERENCES}/mesh_study.json",
        f"{REFERENCES}/urans_mesh_study.json",
        "results/references/report.md",
