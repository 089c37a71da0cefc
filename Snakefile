# pierpath workflow: flow field around bridge piers -> planning grid -> GA path plans -> tables.
#   snakemake -c2 results/piers4     one scenario (its folder under results/)
#   snakemake -c2 all                every scenario (the default target)
#   snakemake -c2 crosscheck         builtin solver against the stored RANS references
#   snakemake -c2 references         the URANS references and the mesh study (needs OpenFOAM)
#   snakemake -c2 sweeps             every parameter sweep of the config's `sweeps`
# The config is config/config.yaml (documented in config/README.md); it is validated on start.
import sys

from pierpath.app.config import expand_sweeps, sweep_scenarios, validate_config
from pierpath.app.settings import crosscheck_settings, scenario_settings
from pierpath.ground.errors import UserError


configfile: "config/config.yaml"


try:
    validate_config(config, source=", ".join(map(str, workflow.configfiles)) or "config")
except UserError as error:
    sys.stderr.write(f"pierpath: {error}\n")
    sys.exit(1)

PAPER_SCENARIOS = list(config["scenarios"])
SWEEPS = sweep_scenarios(config)
EXPANDED = expand_sweeps(config)
SCENARIOS = list(EXPANDED["scenarios"])
SETTINGS = {name: scenario_settings(EXPANDED, name) for name in SCENARIOS}
WORK = "results/_work"
# Scenarios with the same `flow` block share one mesh and flow field (a "flow case", named
# after the first scenario that uses it): results/_work/flows/<case>/.
FLOW_CASE = {}
for _name, _s in SETTINGS.items():
    if "flow" in _s:
        FLOW_CASE[_name] = next(other for other in SCENARIOS
                                if SETTINGS[other].get("flow") == _s["flow"])
FLOW_CASES = sorted(set(FLOW_CASE.values()))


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


rule all:
    default_target: True
    input:
        expand("results/{scenario}", scenario=PAPER_SCENARIOS),
        "results/tables",
        "results/report.md",
