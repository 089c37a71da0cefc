"""The ground layer: what `cfd`, `planning` and the application all stand on.

The planning grid map format (`gridmap`, the one artifact `cfd` writes and `planning` reads),
the user-error type (`errors`), atomic files (`files`), seeding (`seeding`) and the figure
style (`plotting`). Nothing here imports `cfd`, `planning` or `pierpath.app`.
"""
