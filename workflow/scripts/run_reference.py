"""Run a reference or cross-check stage for a Snakemake rule (pierpath.app.references)."""

import logging
import sys
from pathlib import Path

from pierpath.app import references
from pierpath.app.cli import quiet_vtk
from pierpath.ground.errors import UserError

smk = snakemake  # noqa: F821  (injected by Snakemake)
logging.basicConfig(filename=smk.log[0] if smk.log else None, level=logging.INFO,
                    format="%(asctime)s %(name)s: %(message)s")
quiet_vtk()
stage = smk.params.stage
try:
    if stage == "reference":
        references.reference_stage(smk.wildcards.layout, smk.params.case,
                                   Path(smk.output.json).parent)
    elif stage == "mesh_study":
        references.mesh_study_stage(smk.params.case, smk.output[0])
    elif stage == "urans_mesh_study":
        references.urans_mesh_study_stage(smk.params.case, smk.output[0], smk.params.layout,
                                          steady_level=smk.params.steady_level or None)
    elif stage == "references_report":
        references.references_report(references.REFERENCES, smk.output[0])
    elif stage == "crosscheck":
        references.crosscheck_stage(references.REFERENCES, smk.output[0], references.wake(),
                                    smk.params.work)
    else:
        raise RuntimeError(f"unknown stage {stage!r}")
except UserError as error:
    sys.stderr.write(f"pierpath: {stage}: {error}\n")
    sys.exit(1)
