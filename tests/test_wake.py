"""The builtin wake model's physics (near-wake bubble, recovering far wake) and the fit protocol:
only training layouts enter the fit, and the crosscheck reports both sets."""

from __future__ import annotations

import importlib.util
import json
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest

from cfd.builtin import CALIBRATED_WAKE, BuiltinSolver, WakeParams, bubble_deficit, wake_deficit
from cfd.geometry import custom_piers
from cfd.references import LAYOUTS
from pierpath.ground.errors import UserError

ROOT = Path(__file__).resolve().parent.parent
D, U = 1.0, 1.0
XP, YP = 8.0, 10.0
LONE = custom_piers(30.0, 20.0, [(XP, YP, D)], inlet_speed=U)


def _bench():
    spec = importlib.util.spec_from_file_location("bench_crosscheck",
                                                  ROOT / "benchmarks" / "crosscheck.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def lone_runs():
    solver = BuiltinSolver(LONE, mesh_size=0.5, near_size=0.06)
    return {"off": solver.solve(None), "cal": solver.solve(CALIBRATED_WAKE),
            "nobubble": solver.solve(replace(CALIBRATED_WAKE, bubble=0.0))}


def test_bubble_is_a_closed_region_behind_the_pier():
    w = WakeParams(bubble=1.0, bubble_length=1.1, bubble_width=0.9, bubble_edge=0.1)
    p = LONE.piers[0]
    x = np.linspace(XP - 5.0, XP + 6.0, 1101)
    centre = bubble_deficit(np.column_stack([x, np.full_like(x, YP)]), p, w, U)
    assert np.all(centre[x <= XP] == 0.0)                          # nothing upstream
    assert centre[np.argmin(abs(x - XP - 0.8))] == pytest.approx(U, rel=0.01)  # stagnant
    assert np.all(centre[x > XP + 1.1 + 0.6] < 1e-4 * U)           # closes
    y = np.linspace(YP - 3.0, YP + 3.0, 601)
    prof = bubble_deficit(np.column_stack([np.full_like(y, XP + 0.8), y]), p, w, U)
    assert np.allclose(prof, prof[::-1], atol=1e-12)               # symmetric
    assert np.all(prof[np.abs(y - YP) > 0.45 + 0.4] < 1e-3 * U)    # as wide as the pier
    assert WakeParams().bubble == 0.0                               # the textbook law: none
    with pytest.raises(UserError, match="bubble"):
        WakeParams(bubble=2.0)
    with pytest.raises(UserError, match="bubble_edge"):
        WakeParams(bubble=0.5, bubble_edge=0.0)


def test_calibrated_deficit_is_zero_upstream_symmetric_and_recovers():
    w = CALIBRATED_WAKE
    x = np.linspace(0.0, 30.0, 3001)
    centre = wake_deficit(np.column_stack([x, np.full_like(x, YP)]), LONE, w)
    assert np.all(centre[x <= XP] == 0.0)
    far = x > XP + (w.bubble_length + 1.0) * D
    assert np.all(np.diff(centre[far]) <= 1e-12)                   # recovers downstream
    at = {k: centre[np.argmin(abs(x - XP - k * D))] / U for k in (3, 8, 15)}
    assert at[3] > at[8] > at[15] > 0
    y = np.linspace(0.0, 20.0, 401)
    for xs in (XP + 0.8, XP + 4.0):
        prof = wake_deficit(np.column_stack([np.full_like(y, xs), y]), LONE, w)
        assert np.allclose(prof, prof[::-1], atol=1e-9)



def test_a_wake_beside_a_side_wall_keeps_its_momentum_deficit_in_the_channel():
    """Method of images: a wake whose Gaussian reaches the side wall is reflected, so the
    deficit integrated across the channel is the drag's, U·C_D·D/2, however near the wall."""
    w = WakeParams(cd=0.7, k_width=0.4, x_origin=1.0)
    y = np.linspace(0.0, 20.0, 40001)
    for y_pier in (10.0, 1.5, 0.8):
        dom = custom_piers(60.0, 20.0, [(XP, y_pier, D)], inlet_speed=U)
        for x in (XP + 5.0, XP + 40.0):
            prof = wake_deficit(np.column_stack([np.full_like(y, x), y]), dom, w)
            assert np.trapezoid(prof, y) == pytest.approx(U * w.cd * D / 2, rel=2e-3)
    far = wake_deficit(np.array([[XP + 40.0, 0.0], [XP + 40.0, 20.0]]), dom, w)
    assert far[0] > far[1] > 0   # the wall side keeps more of it


def test_solved_single_pier_is_symmetric_and_fast_beside_the_bubble(lone_runs):
    off, cal, nob = lone_runs["off"], lone_runs["cal"], lone_runs["nobubble"]
    p = cal.points[:, :2]
    from scipy.spatial import cKDTree

    tree = cKDTree(p)
    sel = (np.abs(p[:, 0] - XP) < 6) & (np.abs(p[:, 1] - YP) < 5)
    mirror = np.column_stack([p[sel, 0], 2 * YP - p[sel, 1]])
    _, idx = tree.query(mirror, k=4)
    s_m = cal.speed[idx].mean(axis=1)
    _, idx0 = tree.query(p[sel], k=4)
    s_0 = cal.speed[idx0].mean(axis=1)
    assert np.median(np.abs(s_m - s_0)) < 0.01 * U                 # mirror symmetric
    upstream = p[:, 0] < XP - 3 * D
    assert np.max(np.abs(cal.speed[upstream] - off.speed[upstream])) < 0.03 * U
    # behind the shoulders, beside the bubble: the bubble (part of the body) keeps it fast
    beside = (p[:, 0] > XP + 0.6) & (p[:, 0] < XP + 1.2) & (np.abs(np.abs(p[:, 1] - YP) - 0.8)
                                                            < 0.15)
    assert cal.speed[beside].mean() > nob.speed[beside].mean()
    inside = (p[:, 0] > XP + 0.6) & (p[:, 0] < XP + 1.0) & (np.abs(p[:, 1] - YP) < 0.2)
    assert cal.speed[inside].mean() < 0.4 * U                       # recirculation: slow
    assert cal.metadata["mass_balance_error"] < 0.005


def test_the_fit_sees_training_layouts_only():
    bench = _bench()
    names = bench.training_names()
    assert names and all(LAYOUTS[n].role == "training" for n in names)
    assert set(names) == {n for n, lay in LAYOUTS.items() if lay.role == "training"}
    validation = [n for n, lay in LAYOUTS.items() if lay.role == "validation"]
    assert validation
    for name in validation:
        with pytest.raises(ValueError, match=name):
            bench.Training([*names[:1], name], ROOT / "unused")
    fit = json.loads((ROOT / "data" / "references" / "wake_fit.json").read_text())
    assert fit["training"] == names                                 # the stored fit: training
    assert fit["best"] == asdict(CALIBRATED_WAKE)                   # and it is the default


def test_crosscheck_report_has_both_sets():
    from pierpath.app.references import crosscheck_report

    def row(name, role):
        g = {"iou": 0.9, "iou_band_min": 0.8, "rmse": 0.02, "strong_reference": 10,
             "strong_candidate": 11}
        fly = {"n_flyable": 25, "n_pairs": 25, "mean_time_ratio": 1.01,
               "pairs": [{"ratio": 1.01}]}
        return {"layout": name, "role": LAYOUTS[name].role, "vmax": 1.3,
                "builtin_seconds": 1.0, "speed_ratio": 100.0, "speed_ratio_cpu": 120.0,
                "grids": {"m5": {**g, "fly": fly}, "m1": g}}

    names = ["single_u1.2", "row3_4d"]
    text = crosscheck_report([row(n, "") for n in names], names,
                             ROOT / "data" / "references")
    train, val = text.index("## Training layouts"), text.index("## Validation layouts")
    assert train < text.index("| single_u1.2 |") < val < text.index("| row3_4d |")
    for column in ("IoU m5", "min IoU m5 ±4 %", "RMSE m5", "flyable", "time ratio",
                   "speed-up"):
        assert column in text
    assert "## Targets on the validation layouts" in text
    assert "its minimum over vmax ±4 % ≥ 0.75 | 0.80 | yes |" in text


def test_crosscheck_report_says_when_the_reference_set_mixes_set_ups(tmp_path):
    """A set with one fixed-set-up reference (wall layers) and one legacy one: the report names
    the recomputed one and each reference row says its set-up; a uniform set gets no note."""
    import shutil

    from pierpath.app.references import _reference_table, _setup_note

    refs = ROOT / "data" / "references"
    for name, layers in (("single_u1.2", {"first_cell": 0.004}), ("row3_4d", None)):
        for ext in ("npz", "json"):
            shutil.copy(refs / f"{name}.{ext}", tmp_path / f"{name}.{ext}")
        record = json.loads((tmp_path / f"{name}.json").read_text())
        record["mesh"]["boundary_layer"] = layers
        (tmp_path / f"{name}.json").write_text(json.dumps(record))
    note = "\n".join(_setup_note(["single_u1.2", "row3_4d"], tmp_path))
    assert "Mixed reference set" in note and "single_u1.2" in note and "row3_4d" not in note
    table = "\n".join(_reference_table(["single_u1.2", "row3_4d"], tmp_path))
    assert "| single_u1.2 | wall layers |" in table and "| row3_4d | legacy |" in table
    assert _setup_note(["row3_4d"], tmp_path) == []


def test_calibrated_single_pier_wake_follows_its_urans_reference(tmp_path):
    """On the reference's own mesh, the calibrated builtin's centreline speed behind one pier
    (1.2 m/s) is within 0.1 U of the stored URANS mean from 2 D to 7 D downstream, and it
    recovers as the reference does (the numbers of data/references/README.md: the fit, on
    groups as well, keeps the far wake 0.05–0.09 U deeper than the single pier's 20-period
    mean from 2.5 D on; potential flow alone is 0.13–0.25 U off)."""
    from cfd.builtin import solve_builtin
    from cfd.references import raster, read_reference
    from pierpath.app.references import reference_mesh

    lay = LAYOUTS["single_u1.2"]
    _, fine, prov = read_reference(ROOT / "data" / "references", lay.name, symmetrize=True)
    msh = reference_mesh(lay, prov, tmp_path / "m.msh", ROOT / "data" / "references")
    ours = raster(solve_builtin(lay.domain(), msh_path=msh, wake=CALIBRATED_WAKE), lay)
    x0, y0, _, _ = lay.window()
    pier = lay.domain().piers[0]
    j = int((pier.y - y0) / 0.25)
    speeds = {}
    for xd in (2, 3, 4, 5, 6, 7):
        i = int((pier.x + xd * pier.d - x0) / 0.25)
        speeds[xd] = [float(np.hypot(*f[i, j]) / lay.inlet_speed) for f in (fine, ours)]
    for xd, (ref, cand) in speeds.items():
        assert abs(ref - cand) < 0.1, (xd, ref, cand)
    assert speeds[7][0] > speeds[2][0] and speeds[7][1] > speeds[2][1]  # both recover
