"""Tests of cfd.crosscheck: metrics on synthetic fields with exact answers, the figure, and one
small real OpenFOAM-vs-builtin run."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from cfd.artifact import FlowField
from cfd.crosscheck import compare_flows, compare_grids, crosscheck, plot_comparison, resample_pair
from cfd.openfoam import openfoam_available
from pierpath.ground.errors import UserError

PIERS = [{"x": 10.0, "y": 10.0, "d": 2.0}]
WINDOW = (0.0, 0.0, 20.0, 20.0)


def lattice_flow(fu, fv=lambda x, y: 0.0 * x, step=0.5) -> FlowField:
    """A point-cloud FlowField on a regular lattice over 0..20 m with u = fu(x, y), v = fv."""
    g = np.arange(0.0, 20.0 + step / 2, step)
    x, y = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))
    vel = np.column_stack([fu(x, y), fv(x, y), np.zeros_like(x)])
    return FlowField(np.column_stack([x, y, np.zeros_like(x)]), vel,
                     {"source": "export", "ndim": 2, "piers": PIERS})


def bump(cx, cy):
    return lambda x, y: 1.0 + 0.6 * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / 4.0)


def test_identical_fields_agree_exactly():
    f = lattice_flow(bump(5.0, 5.0))
    r = compare_flows(f, f, WINDOW, 20, vmax=1.3)
    assert r["iou"] == 1.0 and r["rmse"] == 0.0 and r["agreement"] == 1.0
    assert r["strong_reference"] == r["strong_candidate"] == r["strong_both"] > 0
    assert r["only_reference"] == [] and r["only_candidate"] == []
    assert r["n_free"] == 400 - 4          # the 2 m pier on a vertex of 1 m cells: 2×2 cells


def test_disjoint_strong_zones_have_zero_iou():
    a, b = lattice_flow(bump(4.0, 4.0)), lattice_flow(bump(16.0, 16.0))
    r = compare_flows(a, b, WINDOW, 20, vmax=1.3)
    assert r["strong_reference"] > 0 and r["strong_candidate"] > 0
    assert r["iou"] == 0.0 and r["strong_both"] == 0
    assert len(r["only_reference"]) == r["strong_reference"]
    assert all(c[0] <= 10 and c[1] <= 10 for c in r["only_reference"])
    assert all(c[0] > 10 and c[1] > 10 for c in r["only_candidate"])


def test_known_shift_gives_known_rmse_and_iou():
    # u = 0.1 x: cell centres x = 0.5 … 19.5; strong (≥ 1.3) from x = 13.5: 7 columns × 20.
    # The candidate adds (0.1, 0.2) m/s: |Δu| = √0.05 everywhere; its u ≥ 1.3 from x = 12.5
    # (8 columns), so IoU = 140 / 160. Linear interpolation of linear fields is exact.
    ref = lattice_flow(lambda x, y: 0.1 * x)
    cand = lattice_flow(lambda x, y: 0.1 * x + 0.1, lambda x, y: 0.2 + 0.0 * x)
    r = compare_flows(ref, cand, WINDOW, 20, vmax=1.3)
    assert r["rmse"] == pytest.approx(math.sqrt(0.05), abs=1e-9)
    assert r["strong_reference"] == 140 and r["strong_candidate"] == 160
    assert r["iou"] == pytest.approx(140 / 160)
    assert r["agreement"] == pytest.approx((396 - 20) / 396)
    assert sorted({c[0] for c in r["only_candidate"]}) == [13]   # the column x = 12.5 m
    assert r["peak_grid_reference"] == pytest.approx(1.95)
    assert r["peak_raw_candidate"] == pytest.approx(math.hypot(2.1, 0.2))


def test_no_strong_cells_anywhere_counts_as_full_agreement():
    f = lattice_flow(lambda x, y: 1.0 + 0.0 * x)
    r = compare_flows(f, lattice_flow(lambda x, y: 1.1 + 0.0 * x), WINDOW, 10, vmax=1.3)
    assert r["strong_union"] == 0 and r["iou"] == 1.0
    assert r["rmse"] == pytest.approx(0.1)


def test_bad_vmax_and_mismatched_grids_are_user_errors():
    f = lattice_flow(bump(5.0, 5.0))
    g1, g2 = resample_pair(f, f, WINDOW, 20)
    with pytest.raises(UserError, match="vmax"):
        compare_grids(g1, g2, vmax=-1.0)
    g3, _ = resample_pair(f, f, WINDOW, 10)
    with pytest.raises(UserError, match="shapes differ"):
        compare_grids(g1, g3, vmax=1.3)


def test_plot_comparison_writes_a_byte_stable_png(tmp_path):
    a, b = lattice_flow(bump(6.0, 6.0)), lattice_flow(bump(7.0, 6.0))
    ga, gb = resample_pair(a, b, WINDOW, 20)
    out1 = plot_comparison(a, b, ga, gb, tmp_path / "cmp.png", vmax=1.3, titles=("A", "B"))
    first = out1.read_bytes()
    assert first[:8] == b"\x89PNG\r\n\x1a\n" and len(first) > 10_000
    plot_comparison(a, b, ga, gb, tmp_path / "cmp.png", vmax=1.3, titles=("A", "B"))
    assert (tmp_path / "cmp.png").read_bytes() == first
    assert b"Software" not in first
    assert [p.name for p in tmp_path.iterdir()] == ["cmp.png"]     # no temporary left behind


def _need_openfoam():
    if not openfoam_available():
        if os.environ.get("CI") == "true":
            pytest.fail("OpenFOAM (simpleFoam, gmshToFoam) must be installed in CI")
        pytest.skip("OpenFOAM not installed")


def test_small_real_crosscheck(tmp_path):
    _need_openfoam()
    from cfd.builtin import WakeParams
    from cfd.geometry import tandem_piers

    domain = tandem_piers(lu=5, ld=10, w=10)          # 36 m × 20 m, piers at (10, 10), (16, 10)
    r = crosscheck(domain, 1.0, (4.0, 2.0, 24.0, 18.0), 20, 1.3, tmp_path / "case",
                   WakeParams(), iterations=300, average_last=100, out_png=tmp_path / "c.png")
    assert r["n_free"] == 20 * 16 - 8
    # both solvers on the same mesh: the builtin reads the OpenFOAM case's mesh.msh
    assert r["openfoam_cells"] == r["builtin_cells"]
    assert r["openfoam_seconds"] > r["builtin_seconds"] > 0
    assert r["speed_ratio"] == pytest.approx(r["openfoam_seconds"] / r["builtin_seconds"])
    assert 1.3 < r["peak_raw_reference"] < 3.0 and 1.3 < r["peak_raw_candidate"] < 3.0
    assert r["strong_reference"] > 0 and r["strong_candidate"] > 0
    assert 0.0 < r["rmse"] < 0.6 and 0.0 < r["iou"] <= 1.0
    assert (tmp_path / "c.png").stat().st_size > 10_000


def test_small_mesh_study(tmp_path):
    """Two levels of the mesh study: both solvers on each level's one mesh, the change of the
    planning-grid metrics between levels, the mirror symmetry of the steady field."""
    _need_openfoam()
    from cfd.builtin import WakeParams
    from cfd.crosscheck import mesh_study
    from cfd.geometry import single_pier

    domain = single_pier(lu=5, ld=10, w=10)           # 30 m × 20 m, the pier at (10, 10)
    levels = (("coarse", 1.4, 0.3), ("fine", 1.0, 0.2))
    r = mesh_study(domain, levels, (2.0, 2.0, 18.0, 18.0), 1.3, tmp_path, WakeParams(),
                   n=16, iterations=150, average_last=50)
    lv = r["levels"]
    assert lv["fine"]["cells"] > lv["coarse"]["cells"]
    for level in lv.values():
        assert level["cells"] == level["builtin_cells"]
        assert not level["converged"] or level["field"] == "U"
        assert 0.0 <= level["mirror_iou_openfoam"]["m5"] <= 1.0
        assert 0.0 < level["builtin_vs_openfoam"]["m5"]["rmse"] < 0.6
    change = r["changes"]["coarse->fine"]
    assert set(change) == {"openfoam", "builtin"}
    # the builtin changes less between meshes than its distance to OpenFOAM
    assert change["builtin"]["m5"]["rmse"] < lv["fine"]["builtin_vs_openfoam"]["m5"]["rmse"]
