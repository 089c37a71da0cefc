"""Tests of the stored RANS references (cfd.references, data/references/) and of the
plan-on-builtin / fly-on-reference evaluation (pierpath.app.references)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from cfd.openfoam.urans import PERIODS
from cfd.references import (
    GRIDS,
    LAYOUTS,
    mirror_average,
    planning_grids,
    read_reference,
    write_reference,
)
from pierpath.app.references import fly_on_reference, reference_mesh, reference_pairs
from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap

ROOT = Path(__file__).resolve().parent.parent
REFS = ROOT / "data" / "references"


def test_protocol_has_disjoint_training_and_validation_layouts():
    roles = {lay.role for lay in LAYOUTS.values()}
    assert roles == {"training", "validation"}
    train = {n for n, lay in LAYOUTS.items() if lay.role == "training"}
    # the training kinds: several single-pier inlet speeds, tandem, side by side, stagger
    assert len({LAYOUTS[n].inlet_speed for n in train if len(LAYOUTS[n].offsets) == 1}) >= 3
    geoms = {n: sorted(LAYOUTS[n].offsets) for n in LAYOUTS}
    for n in LAYOUTS:
        if LAYOUTS[n].role == "validation":
            assert all(geoms[n] != geoms[t] or LAYOUTS[n].y_first is not None for t in train)


def test_mirror_symmetry_of_the_layouts():
    assert LAYOUTS["single_u1.2"].mirror_symmetric and LAYOUTS["side_4d"].mirror_symmetric
    assert not LAYOUTS["stagger_3x1.5"].mirror_symmetric
    assert not LAYOUTS["diagonal3_3x2"].mirror_symmetric


@pytest.mark.parametrize("name", list(LAYOUTS))
def test_every_layout_has_a_stored_reference_with_provenance(name):
    grids, fine, prov = read_reference(REFS, name)
    lay = LAYOUTS[name]
    assert prov["layout"] == name and prov["role"] == lay.role
    assert prov["solver"] == "pimpleFoam" and prov["turbulence"] == "kOmegaSST"
    assert prov["window"] == list(lay.window()) and prov["vmax"] == lay.vmax
    t0, t1 = prov["averaging_window"]
    assert t1 > t0 >= prov["transient_end"] - 1e-6
    assert prov["averaged_periods"] >= 2.5
    assert 0.1 < prov["strouhal"] < 0.6 and prov["cd_mean"] > 0
    assert prov["mesh"]["cells"] > 1000
    for key in GRIDS:
        g = grids[key]
        assert g.shape == (30, 30) and g.has_flow
        free = ~g.obstacle
        assert 0.5 * lay.inlet_speed < np.median(g.speed[free]) < 1.5 * lay.inlet_speed
    assert fine.shape == (120, 120, 2)


def test_the_regenerated_mesh_is_the_references_mesh(tmp_path):
    lay = LAYOUTS["single_u1.2"]
    _, _, prov = read_reference(REFS, "single_u1.2")
    assert reference_mesh(lay, prov, tmp_path / "m.msh", REFS).is_file()
    wrong = json.loads(json.dumps(prov))
    wrong["mesh"]["cells"] += 1
    with pytest.raises(UserError, match="regenerated mesh"):
        reference_mesh(lay, wrong, tmp_path / "m2.msh", REFS)


def _grid(u, v, obstacle=None):
    n = u.shape[0]
    obstacle = np.zeros((n, n), bool) if obstacle is None else obstacle
    return GridMap(obstacle=obstacle, cell_size=1.0, origin=(0.0, 0.0), u=u, v=v)


def test_write_and_read_round_trip(tmp_path):
    rng = np.random.default_rng(5)
    grids = {k: _grid(rng.normal(1, 0.1, (30, 30)), rng.normal(0, 0.1, (30, 30)))
             for k in GRIDS}
    write_reference(tmp_path, "x", grids, None, {"solver": "test", "mirror_symmetric": True})
    back, fine, prov = read_reference(tmp_path, "x")
    assert fine is None and prov["solver"] == "test"
    for k in GRIDS:
        assert np.allclose(back[k].u, grids[k].u, atol=1e-6)
    sym, _, _ = read_reference(tmp_path, "x", symmetrize=True)
    assert np.allclose(sym["m5"].u, sym["m5"].u[:, ::-1])
    assert np.allclose(sym["m5"].v, -sym["m5"].v[:, ::-1])
    with pytest.raises(UserError, match="no reference"):
        read_reference(tmp_path, "missing")


@given(st.integers(0, 2**32 - 1))
@settings(max_examples=20, deadline=None)
def test_mirror_average_is_symmetric_and_idempotent(seed):
    rng = np.random.default_rng(seed)
    u, v = rng.normal(size=(6, 8)), rng.normal(size=(6, 8))
    su, sv = mirror_average(u, v)
    assert np.allclose(su, su[:, ::-1]) and np.allclose(sv, -sv[:, ::-1])
    assert np.allclose(mirror_average(su, sv)[0], su)


def test_fly_on_the_planning_grid_itself_is_the_optimum():
    grids, _, _ = read_reference(REFS, "tandem_3d", symmetrize=True)
    g = grids["m5"]
    r = fly_on_reference(g, g, LAYOUTS["tandem_3d"].vmax)
    assert r["n_pairs"] == len(reference_pairs()) and r["share_flyable"] == 1.0
    assert abs(r["mean_time_ratio"] - 1.0) < 1e-12


@given(st.floats(0.0, 0.5))
@example(1.0)
@settings(max_examples=8, deadline=None)
def test_a_path_planned_elsewhere_is_never_faster_than_the_references_optimum(scale):
    """Paths planned on a weakened copy of the reference's current (scale ≤ 0.5, where some
    of them can still be flown on it; from about 0.8 to 0.95 none can) and on the reference
    itself never beat its optimum."""
    grids, _, _ = read_reference(REFS, "tandem_3d", symmetrize=True)
    ref = grids["m5"]
    plan = _grid(ref.u * scale, ref.v * scale, ref.obstacle)
    r = fly_on_reference(plan, ref, LAYOUTS["tandem_3d"].vmax)
    ratios = [p["ratio"] for p in r["pairs"] if p["ratio"] is not None]
    assert ratios, "no planned path could be flown on the reference: nothing compared"
    assert all(ratio >= 1.0 - 1e-9 for ratio in ratios)


def test_planning_grids_of_a_uniform_flow_have_no_strong_cell():
    from cfd.artifact import FlowField

    lay = LAYOUTS["single_u1.2"]
    x0, y0, x1, y1 = lay.window()
    g = np.arange(x0 - 2, x1 + 2.01, 0.5)
    h = np.arange(y0 - 2, y1 + 2.01, 0.5)
    x, y = (a.ravel() for a in np.meshgrid(g, h, indexing="ij"))
    pts = np.column_stack([x, y, np.zeros_like(x)])
    vel = np.column_stack([np.full_like(x, lay.inlet_speed), 0 * x, 0 * x])
    flow = FlowField(pts, vel, {"source": "export", "ndim": 2,
                                "piers": [{"x": p.x, "y": p.y, "d": p.d}
                                          for p in lay.domain().piers]})
    for grid in planning_grids(flow, lay).values():
        assert not np.any(~grid.obstacle & (grid.speed >= lay.vmax))


def test_crosscheck_layout_reports_planning_metrics(tmp_path):
    from pierpath.app.references import crosscheck_layout

    r = crosscheck_layout("single_u1.2", REFS, None, tmp_path, out_png=tmp_path / "c.png")
    assert r["role"] == "training" and r["builtin_cells"] == r["reference"]["mesh"]["cells"]
    for key in GRIDS:
        g = r["grids"][key]
        assert 0.0 <= g["iou_band_min"] <= g["iou"] <= 1.0   # the band includes vmax itself
        assert len(g["iou_band"]) == 9 and min(g["iou_band"]) == g["iou_band_min"]
        assert 0.0 < g["rmse"] < 0.2
    fly = r["grids"]["m5"]["fly"]
    assert fly["n_pairs"] == 25 and 0 <= fly["n_flyable"] <= 25
    assert fly["mean_time_ratio"] is None or fly["mean_time_ratio"] >= 1.0 - 1e-9
    assert (tmp_path / "c.png").stat().st_size > 10_000


def _fixed_setup(prov) -> bool:
    return bool((prov.get("mesh") or {}).get("boundary_layer"))


@pytest.mark.parametrize("name", list(LAYOUTS))
def test_a_reference_of_the_fixed_setup_has_its_full_provenance(name):
    """References computed with the fixed set-up (wall layers) record the set-up, y+, the
    upstream turbulence, the force normalisation and `PERIODS` whole periods of the
    shedding."""
    _, _, prov = read_reference(REFS, name)
    assert _fixed_setup(prov), f"{name}: still the legacy set-up (data/references/README.md)"
    setup = prov["setup"]
    assert setup["decay_control"] and 1 <= setup["viscosity_ratio"] <= 100
    # the pier sees the inlet's turbulence (decay control), not a decayed one
    up = prov["upstream_turbulence"]["viscosity_ratio"]
    assert up[1] == pytest.approx(up[0], rel=0.05)
    # the wall functions' range: the first cell's centre in the log layer
    assert 30 <= prov["y_plus"]["mean"] <= 300
    norm = prov["force_normalisation"]
    assert norm["d"] == 2.0 and norm["span"] == prov["mesh"]["thickness"]
    assert prov["cd_mean"] == pytest.approx(prov["cd_mean_forceCoeffs"], rel=0.05)
    assert prov["whole_periods"]
    n = prov["whole_periods_averaged"]
    assert n == prov["periods_asked"] == PERIODS     # the default window of run_urans
    assert prov["averaged_periods"] == pytest.approx(n, abs=0.15)
    assert "experiment" in prov["literature"] and "urans_2d" in prov["literature"]


def test_the_single_pier_of_the_fixed_setup_sheds_like_a_cylinder():
    """Against the literature (cfd.openfoam.urans.LITERATURE): St 0.2-0.3; Cd of a 2D URANS
    well above the legacy set-up's 0.13; the shedding does not die out."""
    _, _, prov = read_reference(REFS, "single_u1.2")
    assert _fixed_setup(prov), "single_u1.2: still the legacy set-up"
    assert 0.2 <= prov["strouhal"] <= 0.3
    assert 0.4 <= prov["cd_mean"] <= 1.0
    # modulated from period to period (0.57-1.12 over 20), so quarters of the window
    assert prov["cl_amplitude_last_quarter"] > 0.8 * prov["cl_amplitude_first_quarter"]


def test_urans_mesh_study_has_three_levels_and_the_planning_metrics():
    path = REFS / "urans_mesh_study.json"
    if not path.is_file():
        pytest.skip("no URANS mesh study stored")
    study = json.loads(path.read_text())
    levels = study["levels"]
    assert len(levels) == 3
    cells = [levels[name]["cells"] for name in ("coarse", "medium", "fine")]
    assert cells == sorted(cells) and cells[0] < cells[-1]
    for lv in levels.values():
        assert lv["strouhal"] is not None and lv["cd_mean"] > 0
    for change in study["changes"].values():
        for key in GRIDS:
            assert 0 <= change[key]["iou"] <= 1 and change[key]["rmse"] >= 0


def test_references_report_names_every_layout_and_the_literature(tmp_path):
    from pierpath.app.references import references_report

    text = references_report(REFS, tmp_path / "report.md")
    for name in LAYOUTS:
        assert f"| {name} |" in text
    assert "Roshko 1961" in text and "Ong" in text
    assert (tmp_path / "report.md").read_text() == text
