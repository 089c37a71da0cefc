# Helpers shared by the rules: which files a scenario's stages read and write.
from pierpath.app.settings import exact_algorithms


FLOWS = f"{WORK}/flows"


def settings(wildcards):
    return SETTINGS[wildcards.scenario]


def case_settings(wildcards):
    return SETTINGS[wildcards.case]


def has_flow(scenario):
    return "flow" in SETTINGS[scenario]


def run_dirs(scenario):
    return expand(f"{WORK}/{scenario}/runs/{{algorithm}}",
                  algorithm=SETTINGS[scenario]["algorithms"])


def exact_files(scenario):
    return expand(f"{WORK}/{scenario}/exact/{{algorithm}}.json",
                  algorithm=exact_algorithms(SETTINGS[scenario]))
