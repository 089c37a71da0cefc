"""The project's layers, as the import-linter contracts in pyproject.toml state them: the
application above `cfd` and `planning`, which never import each other, above the ground.
Imports inside functions count too."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_import_linter_contracts_are_kept():
    exe = shutil.which("lint-imports") or str(Path(sys.executable).parent / "lint-imports")
    proc = subprocess.run([exe, "--config", str(ROOT / "pyproject.toml")], cwd=ROOT,
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert "BROKEN" not in proc.stdout and "KEPT" in proc.stdout


def test_a_forbidden_import_is_caught(tmp_path):
    """The contracts can fail: a copy of the tree where the ground imports planning breaks them."""
    for name in ("pierpath", "cfd", "planning"):
        shutil.copytree(ROOT / name, tmp_path / name,
                        ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    with (tmp_path / "pierpath" / "ground" / "errors.py").open("a") as f:
        f.write("\nimport planning.costs  # noqa: E402\n")
    exe = shutil.which("lint-imports") or str(Path(sys.executable).parent / "lint-imports")
    proc = subprocess.run([exe, "--config", str(tmp_path / "pyproject.toml")], cwd=tmp_path,
                          capture_output=True, text=True, check=False,
                          env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"})
    assert proc.returncode != 0
    assert "pierpath.ground.errors -> planning.costs" in proc.stdout


def test_ruff_is_clean_under_the_project_rules():
    """The rule set in pyproject.toml ([tool.ruff.lint]) holds for the whole tree."""
    exe = shutil.which("ruff") or str(Path(sys.executable).parent / "ruff")
    proc = subprocess.run([exe, "check", "--output-format", "concise", str(ROOT)], cwd=ROOT,
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-1000:]


def test_every_job_rule_declares_threads_and_resources():
    """README: every rule that runs a job declares ``threads`` and ``resources`` (``mem_mb``,
    ``runtime``), so a cluster profile or ``--resources`` can schedule it."""
    missing = []
    for path in [ROOT / "Snakefile", *sorted((ROOT / "workflow" / "rules").glob("*.smk"))]:
        for block in re.split(r"^(?=rule \w+:)", path.read_text(), flags=re.M)[1:]:
            name = block.split(":", 1)[0].removeprefix("rule ")
            if not re.search(r"^    (script|shell|run):", block, flags=re.M):
                continue                                   # a target: no job of its own
            for key in ("threads:", "resources:", "mem_mb=", "runtime="):
                if key not in block:
                    missing.append(f"{path.name}:{name} has no {key}")
    assert not missing, missing
