"""Figures: each writes a non-empty PNG, reruns give identical bytes, planning stays cfd-free."""

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from cfd.artifact import FlowField
from cfd.figures import plot_flow_depths, plot_flow_field
from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from planning import registry
from planning.figures import planner_colours, plot_convergence, plot_gridmap, plot_paths

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def flow_2d(mesh: bool) -> FlowField:
    grid = pv.ImageData(dimensions=(61, 31, 1), spacing=(0.5, 0.5, 1.0)) \
        .cast_to_unstructured_grid()
    c = np.asarray(grid.cell_centers().points)
    keep = np.hypot(c[:, 0] - 10, c[:, 1] - 7.5) > 1.0
    grid = grid.extract_cells(np.flatnonzero(keep))
    c = np.asarray(grid.cell_centers().points)
    dx, dy = c[:, 0] - 10, c[:, 1] - 7.5
    r2 = dx**2 + dy**2
    vel = np.column_stack([1.2 * (1 - (dx**2 - dy**2) / r2**2), -1.2 * 2 * dx * dy / r2**2,
                           np.zeros(len(c))])
    meta = {"ndim": 2, "source": "analytic", "piers": [{"x": 10.0, "y": 7.5, "d": 2.0}]}
    return FlowField(c, vel, meta, mesh=grid if mesh else None)


def flow_3d() -> FlowField:
    grid = pv.ImageData(dimensions=(21, 11, 6), spacing=(1.0, 1.0, 1.0)) \
        .cast_to_unstructured_grid()
    c = np.asarray(grid.cell_centers().points)
    grid = grid.extract_cells(np.flatnonzero(np.hypot(c[:, 0] - 8, c[:, 1] - 5) > 1.0))
    c = np.asarray(grid.cell_centers().points)
    vel = np.column_stack([0.4 + 0.2 * c[:, 2], 0.05 * np.sin(c[:, 0]), np.zeros(len(c))])
    return FlowField(c, vel, {"ndim": 3, "piers": [{"x": 8.0, "y": 5.0, "d": 2.0}]}, mesh=grid)


def map_2d(flow=True) -> GridMap:
    obstacle = np.zeros((12, 10), dtype=bool)
    obstacle[5:7, 4:6] = True
    if not flow:
        return GridMap(obstacle)
    x, y = np.meshgrid(np.arange(12), np.arange(10), indexing="ij")
    u = 1.0 + 0.6 * np.exp(-((x - 5.5) ** 2 + (y - 7) ** 2) / 3)
    return GridMap(obstacle, cell_size=1.0, u=u, v=0.1 * np.cos(x), provenance={"a": 1})


def map_3d() -> GridMap:
    obstacle = np.zeros((8, 6, 3), dtype=bool)
    obstacle[3:5, 2:4, :] = True
    z = np.broadcast_to(np.arange(3), (8, 6, 3))
    return GridMap(obstacle, u=1.0 + 0.3 * z, v=np.zeros((8, 6, 3)), w=np.zeros((8, 6, 3)))


PATH_2D = np.array([[1, 1], [2, 2], [3, 3], [4, 4], [5, 4], [5, 3], [6, 3], [7, 3], [8, 4],
                    [9, 5], [10, 6]])
PATH_3D = np.array([[1, 1, 1], [2, 2, 1], [3, 2, 2], [4, 1, 2], [5, 1, 3], [6, 2, 3],
                    [7, 3, 3]])
HISTORIES = {"GA": [[30, 28, 28, 27, 25], [31, 29, 26, 26, 26], [33, 30, 29]],
             "GAM": [[29, 26, 25, 25, 25], [float("inf"), 27, 25, 24, 24]]}

CASES = {
    "flow_2d_mesh": lambda p: plot_flow_field(flow_2d(True), p, window=(2, 1, 18, 14)),
    "flow_2d_cloud": lambda p: plot_flow_field(flow_2d(False), p, title="cloud"),
    "flow_3d_mid": lambda p: plot_flow_field(flow_3d(), p, window=(0, 0, 0, 20, 10, 5)),
    "flow_depths": lambda p: plot_flow_depths(flow_3d(), p, depths=(0.5, 2.5, 4.5)),
    "gridmap_2d": lambda p: plot_gridmap(map_2d(), p, title="map", vmax=1.3),
    "gridmap_plain": lambda p: plot_gridmap(map_2d(flow=False), p),
    "gridmap_3d": lambda p: plot_gridmap(map_3d(), p, vmax=1.5),
    "paths_2d": lambda p: plot_paths(
        map_2d(), {"GAM": PATH_2D, "GA": map_2d().number(PATH_2D[:6])}, p, title="paths",
        infeasible={"GA": [2, 3]}, start=(1, 1), goal=(10, 6), targets=[(1, 1), (10, 6)],
        vmax=1.3),
    "paths_3d": lambda p: plot_paths(map_3d(), {"GAM": PATH_3D}, p, infeasible={"GAM": [1]},
                                     start=(1, 1, 1), goal=(7, 3, 3), targets=[(4, 1, 2)]),
    "convergence": lambda p: plot_convergence(HISTORIES, p, title="convergence"),
    "convergence_gap": lambda p: plot_convergence(
        HISTORIES, p, reference={"GA": 24.0, "GAM": 24.0}, marked={"GA": [True, False, False]}),
    "paths_2d_failed": lambda p: plot_paths(
        map_2d(), {"GAM": PATH_2D}, p, failed={"Conventional GA": [PATH_2D[:6], PATH_2D[:4]]},
        vmax=1.3),
    "paths_3d_failed": lambda p: plot_paths(map_3d(), {"GAM": PATH_3D}, p, vmax=1.2,
                                            failed={"Conventional GA": [PATH_3D[:4]]}),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_figure_is_a_png_and_rerun_is_byte_identical(name, tmp_path):
    first = CASES[name](tmp_path / f"{name}.png")
    second = CASES[name](tmp_path / "again" / f"{name}.png")
    assert Path(first) == tmp_path / f"{name}.png"
    data = Path(first).read_bytes()
    assert data.startswith(PNG_MAGIC) and len(data) > 5000
    assert data == Path(second).read_bytes()
    assert [p.name for p in tmp_path.iterdir() if p.is_file()] == [f"{name}.png"]


def test_one_colour_per_planner_whatever_the_order():
    labels = [registry.LABELS[n] for n in ("ga", "improved-ga", "gam")]
    forward = planner_colours(labels)
    backward = planner_colours(labels[::-1])
    assert forward == backward == {registry.LABELS[n]: registry.COLOURS[n]
                                   for n in ("ga", "improved-ga", "gam")}
    assert planner_colours(["GAM", "mine"])["GAM"] == registry.COLOURS["gam"]
    assert planner_colours(["mine"])["mine"] not in registry.COLOURS.values()


def test_failed_trials_and_marked_runs_change_the_picture(tmp_path):
    gm = map_2d()
    a = plot_paths(gm, {"GAM": PATH_2D}, tmp_path / "a.png")
    b = plot_paths(gm, {"GAM": PATH_2D}, tmp_path / "b.png", failed={"GA": [PATH_2D[:5]]})
    assert a.read_bytes() != b.read_bytes()
    ref = {"GA": 24.0, "GAM": 24.0}
    c = plot_convergence(HISTORIES, tmp_path / "c.png", reference=ref)
    d = plot_convergence(HISTORIES, tmp_path / "d.png", reference=ref,
                         marked={"GAM": [False, True]})
    assert c.read_bytes() != d.read_bytes()


def test_flow_colours_differ_from_plain_map(tmp_path):
    a = plot_gridmap(map_2d(), tmp_path / "a.png")
    b = plot_gridmap(map_2d(flow=False), tmp_path / "b.png")
    assert a.read_bytes() != b.read_bytes()


def test_bad_figure_input_raises_user_error(tmp_path):
    gm = map_2d()
    with pytest.raises(UserError, match="expected cell numbers or"):
        plot_paths(gm, {"bad": np.zeros((3, 3), dtype=int)}, tmp_path / "x.png")
    with pytest.raises(UserError, match="leaves the 12×10 grid"):
        plot_paths(gm, {"bad": np.array([[1, 1], [13, 2]])}, tmp_path / "x.png")
    with pytest.raises(UserError, match="out of range"):
        plot_paths(gm, {"p": PATH_2D}, tmp_path / "x.png", infeasible={"p": [10]})
    with pytest.raises(UserError, match="needs a 3D flow field"):
        plot_flow_depths(flow_2d(True), tmp_path / "x.png")
    with pytest.raises(UserError, match="outside the field"):
        plot_flow_depths(flow_3d(), tmp_path / "x.png", depths=(9.0,))
    with pytest.raises(UserError, match="no convergence history"):
        plot_convergence({}, tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


def test_planning_figures_do_not_import_cfd():
    source = Path(__import__("planning.figures").figures.__file__).read_text(encoding="utf-8")
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            assert not any(a.name.split(".")[0] == "cfd" for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert (node.module or "").split(".")[0] != "cfd"
    code = "import sys, planning.figures; print(any(m.split('.')[0] == 'cfd' for m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
