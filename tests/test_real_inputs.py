"""Issue 15: real users' files and real users' mistakes, each read or refused in one line.

Every case is run through the CLI in a subprocess where the exit code or stderr matters (one
line, exit 1, no traceback, nothing written); the fixtures in tests/data/real/ are small
exports made from a real OpenFOAM v1912 run of our backend (see tests/data/real/README.md).
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pierpath.app.cli import main

MAP20 = "config/maps/grid20.txt"
DATA = Path(__file__).parent / "data" / "real"


def run_cli(*args, timeout=120, **kwargs):
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1]), "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-m", "pierpath", *map(str, args)], check=False,
                          capture_output=True, text=True, timeout=timeout, env=env, **kwargs)


def one_line_error(proc, *fragments):
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for fragment in fragments:
        assert fragment in proc.stderr, proc.stderr


# --- argparse and planning mistakes -----------------------------------------------------------
@pytest.mark.parametrize("args, fragment", [
    (["--goal", "2,2", "--algorithm", "astar"], "invalid choice: 'astar'"),
    (["--goal", "2,2", "--seed", "1.5"], "--seed"),
    (["--goal", "2,2", "--seed=-3"], "a seed is a whole number >= 0"),
    (["--goal", "2,2", "--vmax", "fast"], "--vmax"),
    (["--goal", "1,1", "--algorithm", "exact"], "start and goal are the same cell"),
    (["--goal", "1,1", "--algorithm", "gam"], "start and goal are the same cell"),
])
def test_plan_argument_mistakes_are_one_line_exit_1(args, fragment):
    one_line_error(run_cli("plan", MAP20, "--start", "1,1", *args), fragment)


def test_a_five_value_window_is_one_line(tmp_path):
    one_line_error(run_cli("gridmap", "x.vtu", "--window", "1,2,3,4,5", "--n", "3",
                           "-o", tmp_path / "a.npz"), "takes 4 or 6 numbers")


def test_a_negative_start_is_a_value_not_an_option():
    one_line_error(run_cli("plan", MAP20, "--start", "-1,1", "--goal", "2,2"),
                   "start (-1, 1) is outside")


@pytest.mark.parametrize("algorithm", ["gam", "ga", "improved-ga", "exact"])
def test_every_planner_exits_1_on_an_unreachable_goal(tmp_path, algorithm):
    wall = tmp_path / "wall.txt"
    wall.write_text("..#..\n..#..\n..#..\n")
    one_line_error(run_cli("plan", wall, "--start", "1,1", "--goal", "5,1",
                           "--algorithm", algorithm), "no path from (1, 1) to (5, 1)")


def test_verbose_after_the_command_and_integer_counts(capsys):
    assert main(["plan", MAP20, "--start", "1,1", "--goal", "20,20", "--iterations", "4",
                 "-v"]) == 0
    out = capsys.readouterr().out
    assert "converged  at iteration " in out
    assert ".0 inflection" not in out and not out.split("iteration ")[1].strip().count(".")


def test_plan_text_says_why_a_path_is_not_feasible(capsys):
    from pierpath.app.cli import _summary

    text = _summary({"algorithm": "gam", "found": True, "paper_rule_feasible": False,
                     "flyable": False, "path": [[1, 1], [2, 2]], "length_m": 1.4,
                     "inflections": 0, "converged_iteration": 3,
                     "paper_rule_infeasible_segments": [0, 4, 5], "unflyable_segments": [4]})
    assert "NOT feasible (3 segments against the current)" in text
    assert "NOT flyable (1 segment the vehicle cannot make headway on)" in text


# --- outputs that cannot be written, before any work -------------------------------------------
@pytest.mark.parametrize("output", ["DIR", "/proc/pierpath.vtu", "FILE/f.vtu"])
def test_flow_output_checked_before_the_solve(tmp_path, output):
    """An output that is a folder, in a file system that takes no files, or under a regular
    file (no folder can be made there, even by root) is refused before the solve."""
    (tmp_path / "plain").write_text("not a folder")
    target = {"FILE/f.vtu": tmp_path / "plain" / "f.vtu"}.get(output, output)
    if output == "DIR":
        target = tmp_path / "d.vtu"
        target.mkdir()
    proc = run_cli("flow", "--layout", "single", "--mesh-size", "100", "-o", target, timeout=30)
    one_line_error(proc, str(target))


def test_gridmap_does_not_overwrite_its_input(tmp_path):
    export = tmp_path / "export.csv"
    export.write_text("x,y,u,v\n0,0,1,0\n1,0,1,0\n0,1,1,0\n1,1,1,0\n")
    before = export.read_bytes()
    one_line_error(run_cli("gridmap", export, "--window", "0,0,1,1", "--n", "2", "-o", export),
                   "is the input file")
    assert export.read_bytes() == before


def test_mesh_output_format_is_checked(tmp_path):
    one_line_error(run_cli("mesh", "--layout", "single", "-o", tmp_path / "m.txt"), ".msh")
    assert not (tmp_path / "m.txt").exists()


def test_mesh_output_feeds_flow_mesh(tmp_path):
    msh = tmp_path / "m.msh"
    dom = ["--domain", "40,20", "--pier", "10,10,2"]
    assert main(["mesh", *dom, "-o", str(msh)]) == 0
    assert main(["flow", *dom, "--mesh", str(msh), "-o", str(tmp_path / "f.vtu"),
                 "--png", str(tmp_path / "f.png")]) == 0
    assert (tmp_path / "f.png").stat().st_size > 0


@pytest.mark.parametrize("args, fragment", [
    (["--layout", "single", "--inlet", "inf"], "finite positive"),
    (["--layout", "single", "--mesh-size", "0.01"], "limit 2e+06"),
    (["--domain", "1e6,1e6", "--pier", "5e5,5e5,2"], "about 2.31e+12 cells"),
    (["--domain", "1e300,1e300", "--pier", "5,5,2", "--mesh-size", "1e299"], "exceeds 1e+07 m"),
])
def test_unbounded_flow_inputs_are_refused_with_an_estimate(tmp_path, args, fragment):
    one_line_error(run_cli("flow", *args, "-o", tmp_path / "f.vtu", timeout=30), fragment)
    assert not (tmp_path / "f.vtu").exists()


def test_mesh_limit_has_a_way_past(tmp_path):
    proc = run_cli("mesh", "--domain", "40,20", "--pier", "10,10,2", "--max-cells", "100",
                   "-o", tmp_path / "m.msh")
    one_line_error(proc, "--max-cells")
    assert main(["mesh", "--domain", "40,20", "--pier", "10,10,2", "--max-cells", "10000",
                 "-o", str(tmp_path / "m.msh")]) == 0


def test_plan_png_draws_the_path_figure(tmp_path):
    png = tmp_path / "p.png"
    assert main(["plan", MAP20, "--start", "1,1", "--goal", "20,20", "--iterations", "3",
                 "--png", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_gridmap_n_is_bounded_with_an_estimate(tmp_path):
    export = tmp_path / "export.csv"
    export.write_text("x,y,u,v\n0,0,1,0\n1,0,1,0\n0,1,1,0\n1,1,1,0\n")
    one_line_error(run_cli("gridmap", export, "--window", "0,0,1,1", "--n", "10000",
                           "-o", tmp_path / "g.npz"), "1e+08 cells (limit 2e+06", "--max-cells")


# --- real files -------------------------------------------------------------------------------
FOAM_VTK = DATA / "foamToVTK"
INTERNAL = FOAM_VTK / "case_30" / "internal.vtu"
WINDOW = "2,1,20,11"


@pytest.fixture(scope="module")
def reference():
    """The grid map of the decomposed OpenFOAM case (its pieces merged): every path must give
    the same (foamToVTK of the reconstructed case, its multiblock and series)."""
    from cfd.exports import read_export
    from cfd.resample import flow_to_gridmap
    from pierpath.app.settings import GRIDMAP_DEFAULTS

    flow = read_export(DATA / "decomposed")
    assert flow.ndim == 2 and flow.metadata["decomposed"] == 2 and len(flow.points) == 375
    return flow_to_gridmap(flow, (2, 1, 20, 11), 18, m=GRIDMAP_DEFAULTS["m"],
                           inflate=GRIDMAP_DEFAULTS["inflate"])


@pytest.mark.parametrize("source, fmt", [
    ("foamToVTK/case_30/internal.vtu", "auto"), ("foamToVTK/case_30/internal.vtu", "vtk"),
    ("foamToVTK/case_30.vtm", "auto"), ("foamToVTK/case.vtm.series", "auto"),
    ("decomposed", "auto"), ("decomposed", "openfoam"),
])
def test_every_path_reads_the_2d_case_the_same(tmp_path, reference, source, fmt):
    import numpy as np

    from pierpath.ground.gridmap import load_gridmap

    out = tmp_path / "g.npz"
    proc = run_cli("gridmap", DATA / source, "--format", fmt, "--window", WINDOW, "--n", "18",
                   "-o", out, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "8 of 180 cells of the window have no flow data" in proc.stderr   # the pier holes
    got = load_gridmap(out)
    np.testing.assert_array_equal(got.obstacle, reference.obstacle)
    # the decomposed case orders its cells by processor: a probe on a shared edge may take the
    # neighbour cell, within 1e-3 m/s
    np.testing.assert_allclose(got.u, reference.u, atol=1e-3)
    np.testing.assert_allclose(got.v, reference.v, atol=1e-3)


def test_a_3d_window_on_the_2d_case_says_it_is_2d(tmp_path):
    one_line_error(run_cli("gridmap", FOAM_VTK / "case_30.vtm", "--window", "2,1,0,20,11,1",
                           "--n", "18", "-o", tmp_path / "g.npz", timeout=60), "this one is 2D")


def test_point_data_only_one_cell_thick_is_2d_without_delaunay(tmp_path):
    import pyvista as pv

    from cfd.exports import read_export

    grid = pv.read(INTERNAL)
    grid.cell_data.clear()
    path = tmp_path / "points_only.vtu"
    grid.save(path)
    flow = read_export(path)
    assert flow.ndim == 2 and flow.metadata["location"] == "point"
    assert flow.mesh is not None and flow.mesh.n_cells == 375      # the VTK cells, cut
    assert abs(flow.points[:, 2]).max() == 0 and abs(flow.velocity[:, 2]).max() == 0


def test_pvd_and_vtm_series_read_the_last_time_by_default_and_a_time_on_request(tmp_path):
    import numpy as np
    import pyvista as pv

    from cfd.exports import read_export

    grid = pv.read(INTERNAL)
    entries = []
    for t, scale in ((10, 0.5), (30, 1.0)):
        g = grid.copy()
        g.cell_data["U"] = np.asarray(grid.cell_data["U"]) * scale
        g.point_data.clear()
        g.save(tmp_path / f"f_{t}.vtu")
        entries.append(f'<DataSet timestep="{t}" part="0" file="f_{t}.vtu"/>')
    (tmp_path / "f.pvd").write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" '
                                    'version="0.1"><Collection>' + "".join(entries)
                                    + "</Collection></VTKFile>\n")
    (tmp_path / "f.vtu.series").write_text(json.dumps(
        {"file-series-version": "1.0",
         "files": [{"name": "f_10.vtu", "time": 10}, {"name": "f_30.vtu", "time": 30}]}))
    full = read_export(INTERNAL).speed.max()
    for name in ("f.pvd", "f.vtu.series"):
        assert read_export(tmp_path / name).speed.max() == pytest.approx(full)
        assert read_export(tmp_path / name, time=10).speed.max() == pytest.approx(full / 2)
    one_line_error(run_cli("gridmap", tmp_path / "f.pvd", "--time", "20", "--window", WINDOW,
                           "--n", "18", "-o", tmp_path / "g.npz"), "no time 20", "10, 30")
    assert run_cli("gridmap", tmp_path / "f.pvd", "--time", "10", "--window", WINDOW,
                   "--n", "18", "-o", tmp_path / "g.npz").returncode == 0


def test_a_series_naming_a_missing_vtm_reads_the_folder_beside_it(tmp_path):
    import shutil

    from cfd.exports import read_export

    shutil.copytree(FOAM_VTK, tmp_path / "VTK")
    (tmp_path / "VTK" / "case_30.vtm").unlink()           # as OpenFOAM v1912 leaves it
    assert read_export(tmp_path / "VTK" / "case.vtm.series").ndim == 2
    shutil.rmtree(tmp_path / "VTK" / "case_30")
    with pytest.raises(Exception, match=r"case_30\.vtm, does not exist"):
        read_export(tmp_path / "VTK" / "case.vtm.series")


def test_a_pyvista_multiblock_is_read(tmp_path):
    import pyvista as pv

    from cfd.exports import read_export

    blocks = pv.MultiBlock({"internal": pv.read(INTERNAL),
                            "boundary": pv.read(FOAM_VTK / "case_30" / "boundary.vtm")})
    blocks.save(tmp_path / "mine.vtm")
    flow = read_export(tmp_path / "mine.vtm")
    assert flow.ndim == 2 and len(flow.points) == 375


def test_foamtovtk_boundary_patches_are_named_as_such(tmp_path):
    """foamToVTK's boundary.vtm (patches with U) was read as a field and refused as 'no flow
    data in the window'; a multiblock of two horizontal slices is still a field."""
    import pyvista as pv

    from cfd.exports import read_export

    one_line_error(run_cli("gridmap", FOAM_VTK / "case_30" / "boundary.vtm", "--window",
                           "0,0,20,10", "--n", "10", "-o", tmp_path / "g.npz", timeout=60),
                   "boundary patches (foamToVTK's boundary.vtm?)")
    assert not (tmp_path / "g.npz").exists()
    plane = pv.Plane(center=(5, 5, 0), i_size=10, j_size=10, i_resolution=8, j_resolution=8)
    plane.point_data["U"] = np.tile([1.0, 0.0, 0.0], (plane.n_points, 1))
    slices = pv.MultiBlock({"left": plane, "right": plane.translate((10, 0, 0), inplace=False)})
    slices.save(tmp_path / "slices.vtm")
    assert read_export(tmp_path / "slices.vtm").ndim == 2
    depths = pv.MultiBlock({"z2": plane.translate((0, 0, 2), inplace=False),
                            "z5": plane.translate((0, 0, 5), inplace=False)})
    depths.save(tmp_path / "depths.vtm")                 # horizontal slices at two depths
    assert read_export(tmp_path / "depths.vtm").ndim == 3


CFDPOST = ("[Name],,,,,\r\nplane 1,,,,,\r\n,,,,,\r\n[Data],,,,,\r\n"
           "X [ m ], Y [ m ], Z [ m ], Velocity u [ m s^-1 ], Velocity v [ m s^-1 ],\r\n")


def test_cfdpost_csv_resaved_by_a_spreadsheet(tmp_path):
    from cfd.exports import read_export

    rows = "".join(f"{x},{y},0,1.5,0.1,\r\n" for x in range(4) for y in range(3))
    path = tmp_path / "post.csv"
    path.write_bytes((CFDPOST + rows + ",,,,,\r\n[Faces],,,,,\r\n0,1,2,,,\r\n").encode())
    flow = read_export(path)
    assert flow.metadata["format"] == "cfdpost" and len(flow.points) == 12
    assert flow.velocity[:, 0].tolist() == [1.5] * 12


@pytest.mark.parametrize("kind, fragment", [
    ("line", "the export is a line (20 samples along x)"),
    ("xz", "a surface with no extent in y"),
])
def test_line_and_surface_exports_say_so(tmp_path, kind, fragment):
    path = tmp_path / f"{kind}.csv"
    if kind == "line":
        rows = "".join(f"{x},5,1,0\n" for x in range(20))
        path.write_text("x,y,u,v\n" + rows)
    else:
        rows = "".join(f"{x},5,{z},1,0,0\n" for x in range(5) for z in range(4))
        path.write_text("x,y,z,u,v,w\n" + rows)
    one_line_error(run_cli("gridmap", path, "--window", "0,0,4,4", "--n", "4",
                           "-o", tmp_path / "g.npz"), str(path), fragment)


def test_a_line_export_in_workflow_mode_names_the_file(tmp_path):
    from pierpath.app.settings import scenario_settings
    from pierpath.app.stages import flow_stage

    path = tmp_path / "centreline.csv"
    path.write_text("x,y,u,v\n" + "".join(f"{x},5,1,0\n" for x in range(20)))
    config = {"scenarios": {"s": {"flow": {"source": "export", "path": str(path)},
                                  "gridmap": {"window": [0, 0, 19, 10], "n": 19},
                                  "start": [1, 1], "goal": [2, 2]}}}
    with pytest.raises(Exception, match=f"{path}: the export is a line"):
        flow_stage(scenario_settings(config, "s"), tmp_path / "flow.vtu", tmp_path / "f.png")
    assert not (tmp_path / "flow.vtu").exists()


def test_a_streamline_export_with_gaps_is_reported_then_refused(tmp_path):
    import numpy as np

    rng = np.random.default_rng(0)
    # samples along 5 streamlines: cells between them have no data
    pts = [(x, y) for y in (1, 3, 5, 7, 9) for x in np.linspace(0, 12, 60)]
    path = tmp_path / "streamlines.csv"
    path.write_text("x,y,u,v\n" + "".join(f"{x:.4f},{y + 0.3 * rng.random():.4f},1,0\n"
                                          for x, y in pts))
    proc = run_cli("gridmap", path, "--window", "0,1,12,10", "--n", "12", "-o",
                   tmp_path / "g.npz")
    assert proc.returncode == 0 and "have no flow data and become obstacles" in proc.stderr
    proc = run_cli("gridmap", path, "--window", "0,0,12,12", "--n", "12", "-o",
                   tmp_path / "g2.npz")
    one_line_error(proc, "no flow data (more than 25%)")


# --- files that are not exports ---------------------------------------------------------------
def test_passwd_is_not_quoted(tmp_path):
    proc = run_cli("gridmap", "/etc/passwd", "--window", WINDOW, "--n", "4",
                   "-o", tmp_path / "g.npz")
    one_line_error(proc, "unknown export format")
    assert "root" not in proc.stderr
    proc = run_cli("gridmap", "/etc/passwd", "--format", "paraview", "--window", WINDOW,
                   "--n", "4", "-o", tmp_path / "g.npz")
    one_line_error(proc, "not an export")
    assert "root" not in proc.stderr


def test_dev_zero_and_a_fifo_are_refused_at_once(tmp_path):
    one_line_error(run_cli("gridmap", "/dev/zero", "--window", WINDOW, "--n", "4",
                           "-o", tmp_path / "g.npz", timeout=20), "is a device")
    fifo = tmp_path / "field.txt"
    os.mkfifo(fifo)
    one_line_error(run_cli("gridmap", fifo, "--window", WINDOW, "--n", "4",
                           "-o", tmp_path / "g.npz", timeout=20), "is a FIFO")
    from cfd.artifact import read_flow

    with pytest.raises(Exception, match="not a regular file"):
        read_flow(Path("/dev/zero"))
    (tmp_path / "a.vtu").symlink_to(tmp_path / "b.vtu")
    (tmp_path / "b.vtu").symlink_to(tmp_path / "a.vtu")
    with pytest.raises(Exception, match=r"a\.vtu: a loop of symbolic links"):
        read_flow(tmp_path / "a.vtu")                   # it said "no such flow file"
    with pytest.raises(Exception, match=r"gone\.vtu: no such flow file"):
        read_flow(tmp_path / "gone.vtu")


# --- the flow artifact ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def artifact(tmp_path_factory):
    from cfd.artifact import write_flow
    from cfd.exports import read_export

    path = tmp_path_factory.mktemp("artifact") / "flow.vtu"
    flow = read_export(INTERNAL)
    flow.metadata["piers"] = [{"x": 6.0, "y": 6.0, "d": 2.0}]
    write_flow(path, flow)
    return path


def test_the_artifact_is_read_by_meshio_pyvista_and_vtk(artifact):
    import meshio
    import numpy as np
    import pyvista as pv
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

    mesh = meshio.read(artifact)                       # meshio 5.3 exited on a String array
    assert sum(len(c.data) for c in mesh.cells) == 375
    meta = json.loads(bytes(mesh.field_data["pierpath"].astype(np.uint8)).decode())
    assert meta["piers"][0]["d"] == 2.0
    grid = pv.read(artifact)
    assert grid.n_cells == 375 and "U" in grid.cell_data
    reader = vtkXMLUnstructuredGridReader()            # ParaView's reader
    reader.SetFileName(str(artifact))
    reader.Update()
    out = reader.GetOutput()
    assert out.GetNumberOfCells() == 375
    assert out.GetFieldData().GetArray("pierpath").GetNumberOfTuples() == len(
        json.dumps(meta, sort_keys=True).encode())


def test_read_flow_round_trip_and_old_string_metadata(artifact, tmp_path):
    import numpy as np
    import pyvista as pv

    from cfd.artifact import read_flow

    flow = read_flow(artifact)
    assert flow.metadata["piers"][0]["x"] == 6.0 and flow.ndim == 2
    grid = pv.read(artifact)
    grid.field_data["pierpath"] = np.array([json.dumps(flow.metadata)])
    grid.save(tmp_path / "old.vtu")
    assert read_flow(tmp_path / "old.vtu").metadata == flow.metadata


@pytest.mark.parametrize("edit, fragment", [
    ("not json", "metadata is not JSON"),
    ("array", "metadata is a JSON list, not an object"),
    ("nan", "with NaN or infinite U"),
    ("none", "not a pierpath flow artifact"),
])
def test_bad_artifacts_are_one_line(artifact, tmp_path, edit, fragment):
    import numpy as np
    import pyvista as pv

    grid = pv.read(artifact)
    if edit == "not json":
        grid.field_data["pierpath"] = np.frombuffer(b"{oops", dtype=np.uint8)
    elif edit == "array":
        grid.field_data["pierpath"] = np.frombuffer(b"[1, 2]", dtype=np.uint8)
    elif edit == "nan":
        u = np.asarray(grid.cell_data["U"]).copy()
        u[3] = np.nan
        grid.cell_data["U"] = u
    else:
        grid.field_data.clear()
    path = tmp_path / "bad.vtu"
    grid.save(path)
    from cfd.artifact import read_flow

    with pytest.raises(Exception, match=fragment):
        read_flow(path)
    if edit != "none":     # the CLI falls back to the export reader only without metadata
        proc = run_cli("gridmap", path, "--window", WINDOW, "--n", "6", "-o", tmp_path / "g.npz")
        assert proc.returncode == 1 and "Traceback" not in proc.stderr


# --- progress of long OpenFOAM runs -----------------------------------------------------------
def test_openfoam_progress_line_from_the_log(tmp_path, caplog):
    import logging
    import subprocess as sp

    from cfd.openfoam import environment

    text = ("Time = 1\n\nsmoothSolver:  Solving for Ux, Initial residual = 1, Final residual = "
            "0.01, No Iterations 2\nGAMG:  Solving for p, Initial residual = 0.5, Final "
            "residual = 0.001, No Iterations 7\nTime = 2\n\n")
    assert environment.progress_line(text) == "iteration 1: Ux 1.00e+00, p 5.00e-01"
    log = tmp_path / "log.simpleFoam"
    script = f"printf '{text}' > {log}; sleep 2.5"
    with open(tmp_path / "out", "w") as fh:
        proc = sp.Popen(["sh", "-c", script], stdout=fh)
        environment.PROGRESS_PERIOD, old = 0.0, environment.PROGRESS_PERIOD
        try:
            with caplog.at_level(logging.INFO, logger="cfd.openfoam.environment"):
                environment.follow_log(proc, log, "simpleFoam")
        finally:
            environment.PROGRESS_PERIOD = old
    assert "simpleFoam: iteration 1: Ux 1.00e+00, p 5.00e-01" in caplog.text
    sleeper = sp.Popen(["sleep", "30"])
    with pytest.raises(sp.TimeoutExpired):
        environment.follow_log(sleeper, log, "simpleFoam", timeout=1.5)
    assert sleeper.poll() is not None


def test_the_workflow_export_source_reads_foam_to_vtk_as_2d(tmp_path, reference):
    """flow stage (artifact + flow figure, no Delaunay hang) then gridmap stage, as the
    workflow runs them on `flow: {source: export, path: internal.vtu}`."""
    import time

    import numpy as np

    from pierpath.app.settings import scenario_settings
    from pierpath.app.stages import flow_stage, gridmap_stage

    config = {"scenarios": {"s": {
        "flow": {"source": "export", "path": str(INTERNAL)},
        "gridmap": {"window": [2, 1, 20, 11], "n": 18}, "start": [1, 1], "goal": [2, 2]}}}
    settings = scenario_settings(config, "s")
    t0 = time.perf_counter()
    flow_stage(settings, tmp_path / "flow.vtu", tmp_path / "flow.png")
    grid = gridmap_stage(settings, tmp_path / "g.npz", tmp_path / "g.png",
                         flow_path=tmp_path / "flow.vtu")
    assert time.perf_counter() - t0 < 30
    np.testing.assert_array_equal(grid.obstacle, reference.obstacle)
    np.testing.assert_allclose(grid.u, reference.u, atol=1e-3)


def test_a_parallel_potentialfoam_solution_in_processor_zero_is_read_with_time_0(tmp_path):
    """potentialFoam run in parallel writes its solution into processor*/0/ and leaves the
    case folder's 0/ the initial field: --time 0 must read the processors' (reviewer: it
    read the unsolved 0/U)."""
    from cfd.exports import read_export

    case = tmp_path / "decomposed"
    shutil.copytree(DATA / "decomposed", case)
    solved = read_export(case)
    for processor in case.glob("processor[0-9]*"):
        shutil.rmtree(processor / "0")
        (processor / "30").rename(processor / "0")
    flow = read_export(case, time=0)
    assert flow.metadata["decomposed"] == 2 and flow.metadata["time"] == 0
    np.testing.assert_array_equal(np.sort(flow.velocity, axis=0), np.sort(solved.velocity, axis=0))
