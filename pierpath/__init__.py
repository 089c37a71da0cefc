"""pierpath: CFD flow fields around bridge piers and genetic-algorithm path planning.

Layers, bottom to top: `pierpath.ground` (grid map format, errors, atomic files, seeding,
plotting style), then `cfd` and `planning` (independent of each other), then `pierpath.app`
(settings, stages, CLI). The contracts in pyproject.toml ([tool.importlinter]) enforce them.
"""

__version__ = "0.1.0"
