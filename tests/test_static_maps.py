"""The static maps reproduce the paper's optimal lengths (Tables 1 and 2) exactly."""

import math

import pytest

from pierpath.ground.gridmap import load_gridmap
from planning.exact import shortest_path


@pytest.mark.parametrize("name, n, straight, diagonal", [
    ("grid20", 20, 10, 14),   # 29.80 m
    ("grid30", 30, 16, 21),   # 45.70 m
])
def test_exact_optimum_is_the_papers(name, n, straight, diagonal):
    gm = load_gridmap(f"config/maps/{name}.txt")
    result = shortest_path(gm, (1, 1), (n, n))            # the default clearance: no-squeeze
    assert result.clearance == "no-squeeze"
    assert result.length_m == pytest.approx(straight + diagonal * math.sqrt(2), abs=1e-9)
