"""What every figure of the project shares: matplotlib's built-in style (so a user's
matplotlibrc cannot change the bytes), a fixed resolution, and byte-stable, atomic PNGs."""

from __future__ import annotations

from pathlib import Path

import matplotlib
from matplotlib.figure import Figure

from pierpath.ground.files import atomic_path

DPI = 110
STYLE = {"font.size": 9, "axes.titlesize": 10, "legend.fontsize": 8}


class Style:
    """matplotlib's built-in defaults plus STYLE (and `extra`), for the duration of a figure."""

    def __init__(self, extra: dict | None = None):
        self._extra = extra or {}

    def __enter__(self):
        self._ctx = matplotlib.rc_context()
        self._ctx.__enter__()
        matplotlib.rcdefaults()
        matplotlib.rcParams.update({**STYLE, **self._extra})

    def __exit__(self, *exc):
        return self._ctx.__exit__(*exc)


def new_figure(width: float, height: float) -> Figure:
    """A figure of `width` × `height` inches at DPI, constrained layout, no pyplot state."""
    return Figure(figsize=(width, height), dpi=DPI, layout="constrained")


def save_png(fig: Figure, out_png) -> Path:
    """Write `fig` as a PNG without the (version-dependent) Software tag, atomically."""
    out_png = Path(out_png)
    with atomic_path(out_png) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI, metadata={"Software": None})
    return out_png
