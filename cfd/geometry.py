"""Pier layouts and the computational domain of the paper's Fig. 7 (and Fig. 16 in 3D).

Coordinates are metres with the origin at the inlet's lower corner: x runs from the inlet
(x = 0) to the outlet (x = length), y across the channel (0 … width), z up (0 … height).
The inlet flow is along +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pierpath.ground.errors import UserError

#: The paper's section 4.1.1: D = 2 m, Lu = 15D, L = 3D, Ld = 46D, W = 30D; Z = 5D (section 4.2).
PAPER_D = 2.0
PAPER_LU = 15.0
PAPER_L = 3.0
PAPER_LD = 46.0
PAPER_W = 30.0
PAPER_Z = 5.0
#: Lateral (y) centre-to-centre spacing of the two tandem pairs of the four-pier layout
#: (Fig. 12 gives no number): 4D, so the gap between the columns is 3D, as wide as the
#: tandem spacing, and both pairs fit a 30 m planning window with room around them.
FOUR_PIER_LATERAL = 4.0


@dataclass(frozen=True)
class Pier:
    """A circular pier (cylinder) of diameter `d` centred at (x, y), metres."""

    x: float
    y: float
    d: float

    @property
    def r(self) -> float:
        return self.d / 2.0


@dataclass(frozen=True)
class Domain:
    """A rectangular channel (a box in 3D) with piers in it and a uniform inflow along +x."""

    length: float
    width: float
    piers: tuple[Pier, ...]
    inlet_speed: float = 1.2
    height: float | None = None
    layout: str = "custom"

    @property
    def ndim(self) -> int:
        return 2 if self.height is None else 3

    def validate(self) -> Domain:
        """Raise a UserError naming the first problem with the domain, else return it."""
        if not self.length > 0 or not self.width > 0:
            raise UserError(f"domain: length and width must be positive, got "
                            f"{self.length} × {self.width} m")
        if self.height is not None and not self.height > 0:
            raise UserError(f"domain: height must be positive, got {self.height} m")
        if not self.inlet_speed > 0:
            raise UserError(f"domain: inlet speed must be positive, got {self.inlet_speed} m/s")
        if not self.piers:
            raise UserError("domain: at least one pier is needed")
        for i, p in enumerate(self.piers, start=1):
            if not p.d > 0:
                raise UserError(f"pier {i} at ({p.x:g}, {p.y:g}): diameter must be positive, "
                                f"got {p.d:g} m")
            if (p.x - p.r <= 0 or p.x + p.r >= self.length
                    or p.y - p.r <= 0 or p.y + p.r >= self.width):
                raise UserError(f"pier {i} at ({p.x:g}, {p.y:g}) with D = {p.d:g} m touches or "
                                f"crosses the domain boundary (0..{self.length:g} × "
                                f"0..{self.width:g} m)")
        for i, a in enumerate(self.piers, start=1):
            for j, b in enumerate(self.piers[i:], start=i + 1):
                if math.hypot(a.x - b.x, a.y - b.y) <= a.r + b.r:
                    raise UserError(f"piers {i} at ({a.x:g}, {a.y:g}) and {j} at "
                                    f"({b.x:g}, {b.y:g}) overlap")
        return self


def single_pier(d=PAPER_D, lu=PAPER_LU, ld=PAPER_LD, w=PAPER_W, inlet_speed=1.2,
                height=None) -> Domain:
    """One pier at Lu·D from the inlet, mid-width. Lu, Ld, W are multiples of D."""
    return Domain(length=(lu + ld) * d, width=w * d, piers=(Pier(lu * d, w * d / 2, d),),
                  inlet_speed=inlet_speed, height=height, layout="single").validate()


def tandem_piers(d=PAPER_D, lu=PAPER_LU, spacing=PAPER_L, ld=PAPER_LD, w=PAPER_W,
                 inlet_speed=1.2, height=None) -> Domain:
    """Tandem twin piers (Fig. 7): front pier at Lu·D, rear pier L·D behind it, mid-width."""
    yc = w * d / 2
    piers = (Pier(lu * d, yc, d), Pier((lu + spacing) * d, yc, d))
    return Domain(length=(lu + spacing + ld) * d, width=w * d, piers=piers,
                  inlet_speed=inlet_speed, height=height, layout="tandem").validate()


def four_piers(d=PAPER_D, lu=PAPER_LU, spacing=PAPER_L, lateral=FOUR_PIER_LATERAL, ld=PAPER_LD,
               w=PAPER_W, inlet_speed=1.2, height=None) -> Domain:
    """The double-column layout of Fig. 12: two tandem pairs side by side, `lateral`·D apart."""
    yc = w * d / 2
    piers = tuple(Pier(x, yc + s * lateral * d / 2, d)
                  for s in (-1, 1) for x in (lu * d, (lu + spacing) * d))
    return Domain(length=(lu + spacing + ld) * d, width=w * d, piers=piers,
                  inlet_speed=inlet_speed, height=height, layout="four").validate()


def custom_piers(length, width, piers, inlet_speed=1.2, height=None) -> Domain:
    """Any list of (x, y, D) triples in a length × width (× height) domain."""
    return Domain(length=float(length), width=float(width),
                  piers=tuple(Pier(*map(float, p)) for p in piers), inlet_speed=inlet_speed,
                  height=None if height is None else float(height), layout="custom").validate()


LAYOUTS = {"single": single_pier, "tandem": tandem_piers, "four": four_piers}
