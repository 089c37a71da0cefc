"""pierpath: CFD flow fields around bridge piers and genetic-algorithm path planning.

The shared ground of the two halves of the project: `pierpath.gridmap` (the planning grid,
the one artifact that `cfd` writes and `planning` reads), `pierpath.errors` (the user-error
type) and the command line (`pierpath.cli`). `cfd` and `planning` never import each other.
"""

__version__ = "0.1.0"
