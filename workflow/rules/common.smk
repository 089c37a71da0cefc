# Helpers shared by the rules: which files a scenario's stages read and write.
from pierpath.app.settings import exact_algorithms


FLOWS = f"{WORK}/flows"

# Job priorities (Snakemake runs the ready job of highest priority first; no result depends
# on the order): the flow cases and grid maps first, as every planning job waits for them;
# then the exact references the single-target plans read; then the plans, the tours that plan
# a GA leg per pair of targets (the longest jobs) before the rest, so that the longest job
# does not start last; reports last.
PRIORITY = {"flow": 50, "gridmap": 40, "exact": 30, "tour": 25, "plan": 20}


def plan_priority(wildcards):
    from planning import registry

    planner = registry.get(wildcards.algorithm)
    legs = planner.kind == "tour" and planner.strategy.matrix == "legs"
    return PRIORITY["tour" if legs else "plan"]


def settings(wildcards):
    return SETTINGS[wildcards.scenario]


def case_settings(wildcards):
    return CASE_SETTINGS[wildcards.case]


def has_flow(scenario):
    return "flow" in SETTINGS[scenario]


def run_dirs(scenario):
    return expand(f"{WORK}/{scenario}/runs/{{algorithm}}",
                  algorithm=SETTINGS[scenario]["algorithms"])


def exact_dir(scenario):
    """The folder of the scenario's exact references, written by one `exact` job."""
    return f"{WORK}/{scenario}/exact"


def exact_files(scenario):
    """The files in it, in the order the report reads them (its first is drawn)."""
    return expand(f"{exact_dir(scenario)}/{{algorithm}}.json",
                  algorithm=exact_algorithms(SETTINGS[scenario]))
