"""The checks on a planning task's numbers, written once for every planner and the CLI.

`check_task` checks what it is given: the vehicle's speed vmax (m/s, positive; on a map with
flow data where the planner needs one), the Eq. 5 weights (ω1 > 0, ω2 ≥ 0, finite) and the
flow rule's angle threshold (degrees in (0, 180]). A refusal is a `UserError` naming the value.
"""

from __future__ import annotations

import math

from pierpath.ground.errors import UserError

#: (ω1, ω2) of Eq. 5, the one default of every API, the CLI and the config: 1 per metre and
#: 0.05 per unit of smoothness cost (config/README.md says why)
DEFAULT_WEIGHTS = (1.0, 0.05)
#: the largest vehicle speed, m/s (the config schema's `vmax` maximum): far above any vehicle,
#: below the speeds whose square overflows the ground-speed formula
MAX_VMAX = 100.0


def check_vmax(vmax, gridmap=None, name: str = "vmax", where: str = "") -> float | None:
    """vmax as a float (None stays None); refused unless positive, and, when `gridmap` is
    given, unless the map carries flow data."""
    if vmax is None:
        return None
    value = float(vmax)
    if not value > 0:
        raise UserError(f"{where}{name} must be positive (a speed in m/s), got {vmax}")
    if not value <= MAX_VMAX:
        raise UserError(f"{where}{name} = {vmax} m/s is above the limit {MAX_VMAX:g} m/s")
    if gridmap is not None and not gridmap.has_flow:
        raise UserError(f"{where}{name} needs a map with flow data (u, v) and this map has no "
                        f"flow data; plan without {name} or build a flow grid map with "
                        f"`pierpath gridmap`")
    return value


def check_weights(weights) -> tuple[float, float]:
    """(ω1, ω2) of Eq. 5 as floats: two finite numbers, ω1 > 0 (per metre), ω2 ≥ 0."""
    try:
        w1, w2 = (float(w) for w in weights)
    except (TypeError, ValueError):
        raise UserError(f"weights must be two numbers (ω1, ω2), got {weights!r}") from None
    if not (w1 > 0 and w2 >= 0 and math.isfinite(w1) and math.isfinite(w2)):
        raise UserError(f"weights {(w1, w2)} must be ω1 > 0 (per metre) and ω2 ≥ 0 (per unit "
                        f"of smoothness cost), both finite")
    return w1, w2


def check_threshold(threshold_deg) -> float:
    """The flow rule's angle threshold (degrees) as a float in (0, 180] (NaN refused)."""
    try:
        value = float(threshold_deg)
    except (TypeError, ValueError):
        raise UserError(f"threshold_deg = {threshold_deg!r} must be a number of degrees "
                        f"in (0, 180]") from None
    if not 0 < value <= 180:
        raise UserError(f"threshold_deg = {threshold_deg} must be in (0, 180]")
    return value


def check_task(vmax=None, weights=None, threshold_deg=None, flow_map=None, name: str = "vmax",
               where: str = ""):
    """(vmax, weights, threshold_deg), each checked when given (None: not checked, returned
    as None). ``flow_map``: the grid map vmax needs flow data on (None: vmax on any map)."""
    return (check_vmax(vmax, flow_map, name, where),
            None if weights is None else check_weights(weights),
            None if threshold_deg is None else check_threshold(threshold_deg))
