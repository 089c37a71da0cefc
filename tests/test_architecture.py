"""The project's boundaries: `cfd` and `planning` never import each other (the grid map is
their only meeting point), including imports inside functions."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def imported_packages(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("package, forbidden", [("cfd", "planning"), ("planning", "cfd")])
def test_cfd_and_planning_never_import_each_other(package, forbidden):
    offenders = [str(p.relative_to(ROOT)) for p in sorted((ROOT / package).glob("*.py"))
                 if forbidden in imported_packages(p)]
    assert offenders == []


def test_the_shared_package_imports_neither_at_module_level():
    for name in ("errors.py", "files.py", "gridmap.py", "seeding.py", "plotting.py"):
        assert not imported_packages(ROOT / "pierpath" / name) & {"cfd", "planning"}, name
