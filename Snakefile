# pierpath workflow: flow field around bridge piers -> planning grid -> GA path plans -> tables.
#   snakemake -c2 results/piers4     one scenario (its folder under results/)
#   snakemake -c2 all                every scenario (the default target)
#   snakemake -c2 crosscheck         builtin solver against the stored RANS references
#   snakemake -c2 references         the URANS references and the mesh study (needs OpenFOAM)
#   snakemake -c2 sweeps             every parameter sweep of the config's `sweeps`
#   snakemake -c2 ablation           each departure from the paper flipped alone (results/ablation)
# The config is config/config.yaml (documented in config/README.md); it is validated on start.
import sys

from pierpath.app.config import (
    ablation_variants,
    check_config_files,
    expand_sweeps,
    flow_case_name,
    sweep_scenarios,
    validate_config,
)
from pierpath.app.settings import crosscheck_settings, scenario_settings
from pierpath.ground.errors import UserError


configfile: "config/config.yaml"


CONFIG_SOURCE = ", ".join(map(str, workflow.configfiles)) or "config"
if workflow.config_settings.config:        # values given on the command line win over the files
    CONFIG_SOURCE += f" with --config {', '.join(workflow.config_settings.config)}"
try:
    check_config_files(workflow.configfiles)
    validate_config(config, source=CONFIG_SOURCE)
except UserError as error:
    sys.stderr.write(f"pierpath: {error}\n")
    sys.exit(1)

PAPER_SCENARIOS = list(config["scenarios"])
SWEEPS = sweep_scenarios(config)
EXPANDED = expand_sweeps(config)
ABLATION = ablation_variants(config)
EXPANDED["scenarios"].update(ABLATION)
SCENARIOS = list(EXPANDED["scenarios"])
SETTINGS = {name: scenario_settings(EXPANDED, name) for name in SCENARIOS}
WORK = "results/_work"
# Scenarios with the same `flow` block share one mesh and flow field, a "flow case" named by
# its content (layout, source and a short hash of the block), not by the scenarios' order: an
# override that reorders or changes another scenario leaves it alone. results/_work/flows/<case>/.
FLOW_CASE = {_name: flow_case_name(_s["flow"]) for _name, _s in SETTINGS.items() if "flow" in _s}
FLOW_CASES = sorted(set(FLOW_CASE.values()))
# A case's settings: its flow block, and the window and title of its first user by name (the
# flow figure's), so a rule's params do not change with unrelated keys of its scenarios.
CASE_SETTINGS = {}
for _name in sorted(FLOW_CASE):
    _s = SETTINGS[_name]
    CASE_SETTINGS.setdefault(FLOW_CASE[_name], {
        "name": FLOW_CASE[_name], "title": _s["title"], "flow": _s["flow"],
        "gridmap": {"window": _s["gridmap"]["window"]}})


wildcard_constraints:
    scenario="|".join(SCENARIOS),
    case="|".join(FLOW_CASES) or "(?!)",
    sweep="|".join(SWEEPS) or "(?!)",
    algorithm=r"[a-z+-]+",


include: "workflow/rules/common.smk"
include: "workflow/rules/cfd.smk"
include: "workflow/rules/plan.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/sweep.smk"
include: "workflow/rules/references.smk"
include: "workflow/rules/crosscheck.smk"
include: "workflow/rules/ablation.smk"


rule all:
    default_target: True
    input:
        expand("results/{scenario}", scenario=PAPER_SCENARIOS),
        "results/tables",
        "results/report.md",
