"""Run one pipeline stage for a Snakemake rule: wire its files to pierpath.app.stages / reports."""

import logging
import sys

from pierpath.app import reports, stages
from pierpath.ground.errors import UserError

smk = snakemake  # noqa: F821  (injected by Snakemake)
logging.basicConfig(filename=smk.log[0] if smk.log else None, level=logging.INFO,
                    format="%(asctime)s %(name)s: %(message)s")
settings = smk.params.settings
stage = smk.params.stage
# only the jobs that read or write VTK files import it (about half a second a job)
if stage in ("builtin_flow", "flow", "gridmap", "crosscheck_case"):
    from pierpath.app.cli import quiet_vtk

    quiet_vtk()
for stale in stages.clear_stale_parts(smk.output):     # left by a killed run of this job
    logging.info("removed %s, left by an interrupted run", stale)
try:
    if stage == "builtin_flow":      # mesh and solve in one job: one start-up, not two
        stages.mesh_stage(settings, smk.output.msh, smk.output.mesh_vtu)
        stages.flow_stage(settings, smk.output.vtu, smk.output.png, msh_path=smk.output.msh,
                          threads=smk.threads)
    elif stage == "flow":
        stages.flow_stage(settings, smk.output.vtu, smk.output.png, work_dir=smk.params.case,
                          threads=smk.threads)
    elif stage == "gridmap":
        stages.gridmap_stage(settings, smk.output.npz, smk.output.png,
                             flow_path=smk.input.get("flow"))
    elif stage == "plan":
        stages.plan_trials_stage(settings, smk.input.gridmap, smk.wildcards.algorithm,
                                 smk.output.runs, exact_json=smk.params.exact_fitness)
    elif stage == "exact":
        stages.exact_references_stage(settings, smk.input.gridmap, smk.params.algorithms,
                                      smk.output[0])
    elif stage == "report":          # the table and figures, then the results folder
        out = dict(smk.output.items())
        stages.report_stage(settings, smk.input.gridmap, smk.input.runs, smk.params.exact, out)
        folder = out.pop("folder")
        stages.assemble_stage(settings, [*out.values(), *smk.input.copied], smk.input.runs,
                              smk.params.exact, folder)
    elif stage == "tables":
        reports.tables_stage(smk.input.summaries, smk.output.tables, smk.output.report)
    elif stage == "sweep":
        reports.sweep_stage(settings, smk.input.summaries, smk.output[0])
    elif stage == "crosscheck_case":
        stages.crosscheck_case_stage(settings, smk.params.crosscheck, smk.params.case,
                                     smk.output.json, smk.output.png, threads=smk.threads)
    elif stage == "ablation":
        bases = {base: (smk.params.bases[base], path)
                 for base, path in zip(smk.params.bases, smk.input.gridmaps, strict=True)}
        reports.ablation_stage(smk.params.variants, smk.input.runs, smk.params.exact,
                               smk.output[0], bases)
    elif stage == "crosscheck_steady_report":
        reports.crosscheck_steady_report_stage(smk.input, smk.output[0])
    else:
        raise RuntimeError(f"unknown stage {stage!r}")
except UserError as error:
    sys.stderr.write(f"pierpath: {settings['name']}: {error}\n")
    sys.exit(1)
