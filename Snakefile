# pierpath workflow: flow field around bridge piers -> planning grid -> GA path plans -> tables.
#   snakemake -c2 results/piers4     one scenario (its folder under results/)
#   snakemake -c2 all                every scenario (the default target)
# The config is config/config.yaml (documented in config/README.md); it is validated on start.
import sys

from pierpath.config import scenario_settings, validate_config
from pierpath.errors import UserError


configfile: "config/config.yaml"


try:
    validate_config(config, source=", ".join(map(str, workflow.configfiles)) or "config")
except UserError as error:
    sys.stderr.write(f"pierpath: {error}\n")
    sys.exit(1)

SCENARIOS = list(config["scenarios"])
SETTINGS = {name: scenario_settings(config, name) for name in SCENARIOS}
WORK = "results/_work"


wildcard_constraints:
    scenario="|".join(SCENARIOS),
    algorithm=r"[a-z+-]+",


include: "workflow/rules/common.smk"
include: "workflow/rules/cfd.smk"
include: "workflow/rules/plan.smk"
include: "workflow/rules/report.smk"


rule all:
    default_target: True
    input:
        expand("results/{scenario}", scenario=SCENARIOS),
