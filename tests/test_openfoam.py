"""The OpenFOAM backend (cfd.openfoam): a real coarse simpleFoam case and its error paths.

Tests that need OpenFOAM skip when it is missing, except under CI=true, where they fail.
"""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest

from cfd import openfoam
from cfd.artifact import read_flow, write_flow
from cfd.exports import read_export
from cfd.geometry import tandem_piers
from cfd.openfoam import environment, results
from pierpath.ground.errors import UserError

needs_openfoam = pytest.mark.skipif(
    not openfoam.openfoam_available() and os.environ.get("CI") != "true",
    reason="OpenFOAM (Debian's openfoam package) is not installed")

U0 = 1.2


@pytest.fixture(scope="module")
def short_tandem():
    """The paper's tandem piers (D = 2 m, L = 3D) in a shortened domain: Lu 5D, Ld 10D, W 10D."""
    return tandem_piers(lu=5, ld=10, w=10, inlet_speed=U0)


@pytest.fixture(scope="module")
def tandem_run(short_tandem, tmp_path_factory):
    case = tmp_path_factory.mktemp("of") / "case"
    stages = []
    flow = openfoam.run_openfoam(short_tandem, case, mesh_size=1.0, near_size=0.15,
                                 iterations=400, average_last=100, progress=stages.append)
    return flow, case, stages


@needs_openfoam
def test_tandem_case_metadata_and_shape(tandem_run, short_tandem):
    flow, case, stages = tandem_run
    meta = flow.metadata
    assert meta["source"] == "openfoam" and meta["ndim"] == 2
    assert meta["turbulence"] == "kOmegaSST" and meta["inlet_speed"] == U0
    assert meta["piers"] == [{"x": 10.0, "y": 10.0, "d": 2.0}, {"x": 16.0, "y": 10.0, "d": 2.0}]
    assert meta["domain"] == {"length": short_tandem.length, "width": short_tandem.width}
    assert 1500 < meta["cells"] < 8000
    assert len(flow.points) == meta["cells"]
    assert meta["iterations_run"] <= 400 and meta["iterations_run"] > 0
    assert set(meta["final_residuals"]) >= {"Ux", "Uy", "p", "k", "omega"}
    assert meta["averaged"] == (not meta["converged"])
    assert meta["field"] == ("UMean" if meta["averaged"] else "U")
    assert meta["openfoam_version"].startswith("1912")
    assert set(meta["seconds"]) == {"mesh", "simpleFoam", "conversion"}
    assert np.all(flow.points[:, 2] == 0) and np.all(flow.velocity[:, 2] == 0)
    assert (case / "log.simpleFoam").is_file() and stages[0] == "meshing"
    boundary = (case / "constant" / "polyMesh" / "boundary").read_text()
    for patch, kind in [("frontAndBack", "empty"), ("piers", "wall"), ("sides", "symmetry")]:
        assert f"{patch}" in boundary and f"type {kind}" in boundary


@needs_openfoam
def test_tandem_case_is_physical(tandem_run):
    flow, _, _ = tandem_run
    x, y = flow.points[:, 0], flow.points[:, 1]
    speed = flow.speed
    mass = flow.metadata["mass_balance"]
    assert mass["inlet"] == pytest.approx(-U0 * 20.0 * flow.metadata["thickness"], rel=1e-6)
    assert abs(mass["imbalance"]) < 1e-3
    # no sample inside a pier
    for p in flow.metadata["piers"]:
        assert np.min(np.hypot(x - p["x"], y - p["y"])) > 0.9 * p["d"] / 2
    # speed-up beside the front pier, within one diameter of its wall
    beside = (np.abs(x - 10.0) < 1.0) & (np.abs(y - 10.0) > 1.0) & (np.abs(y - 10.0) < 3.0)
    assert speed[beside].max() > 1.25 * U0
    assert 1.3 * U0 < speed.max() < 2.5 * U0
    # a wake deficit behind the rear pier, on the centreline
    wake = (x > 18.0) & (x < 24.0) & (np.abs(y - 10.0) < 1.0)
    assert speed[wake].mean() < 0.6 * U0
    # free stream ahead of the piers
    ahead = x < 3.0
    assert np.median(speed[ahead]) == pytest.approx(U0, rel=0.05)


@needs_openfoam
def test_tandem_case_round_trips_and_reads_as_export(tandem_run, tmp_path):
    flow, case, _ = tandem_run
    write_flow(tmp_path / "flow.vtu", flow)
    back = read_flow(tmp_path / "flow.vtu")
    np.testing.assert_allclose(back.points, flow.points)
    np.testing.assert_allclose(back.velocity, flow.velocity)
    assert back.metadata["source"] == "openfoam"
    exported = read_export(case)
    assert exported.metadata["format"] == "openfoam" and exported.metadata["ndim"] == 2
    assert len(exported.points) == len(flow.points)


@needs_openfoam
def test_komega_in_parallel(short_tandem, tmp_path):
    flow = openfoam.run_openfoam(short_tandem, tmp_path / "par", mesh_size=2.0, near_size=0.5,
                                 turbulence="kOmega", iterations=60, average_last=20, threads=2)
    assert flow.metadata["turbulence"] == "kOmega" and flow.metadata["threads"] == 2
    assert (tmp_path / "par" / "log.decomposePar").is_file()
    assert (tmp_path / "par" / "log.reconstructPar").is_file()
    assert np.isfinite(flow.velocity).all() and flow.speed.max() > U0


@needs_openfoam
def test_3d_domain(tmp_path):
    domain = tandem_piers(lu=4, ld=6, w=8, height=6.0, inlet_speed=U0)
    flow = openfoam.run_openfoam(domain, tmp_path / "c3", mesh_size=2.5, near_size=0.5,
                                 iterations=40, average_last=10)
    assert flow.metadata["ndim"] == 3 and flow.metadata["layers"] >= 4
    assert np.ptp(flow.points[:, 2]) > 3.0
    assert flow.metadata["domain"]["height"] == 6.0
    assert abs(flow.metadata["mass_balance"]["imbalance"]) < 1e-2
    boundary = (tmp_path / "c3" / "constant" / "polyMesh" / "boundary").read_text()
    assert "bottom" in boundary and "top" in boundary and "frontAndBack" not in boundary


# ------------------------------------------------------------------------------ error paths

def test_missing_openfoam_is_one_line(monkeypatch, short_tandem, tmp_path):
    monkeypatch.setattr(environment.shutil, "which", lambda name: None)
    assert not openfoam.openfoam_available()
    with pytest.raises(UserError, match=r"^simpleFoam not found: install Debian's openfoam "
                                        r"package$"):
        openfoam.run_openfoam(short_tandem, tmp_path / "c", mesh_size=2.0)
    assert not (tmp_path / "c").exists()


@needs_openfoam
def test_bad_settings(short_tandem, tmp_path):
    with pytest.raises(UserError, match="turbulence model must be one of kOmegaSST, kOmega"):
        openfoam.run_openfoam(short_tandem, tmp_path / "c", 2.0, turbulence="kEpsilon")
    with pytest.raises(UserError, match="iterations"):
        openfoam.run_openfoam(short_tandem, tmp_path / "c", 2.0, iterations=0)


def fake_tool(tmp_path, name, text, code):
    script = tmp_path / name
    script.write_text(f"#!/bin/sh\necho '{text}'\nexit {code}\n")
    script.chmod(script.stat().st_mode | stat.S_IEXEC)
    return str(script)


def test_failed_utility_names_it_and_its_log(tmp_path):
    tool = fake_tool(tmp_path, "gmshToFoam",
                     "--> FOAM FATAL ERROR:\n\ncannot find file mesh.msh\n", 1)
    with pytest.raises(UserError, match=r"utility gmshToFoam failed \(exit 1\): see "
                                        r".*log\.gmshToFoam: cannot find file mesh\.msh"):
        environment.run_utility([tool], tmp_path, "gmshToFoam")


def test_diverged_solver_points_at_its_log(tmp_path):
    tool = fake_tool(tmp_path, "simpleFoam",
                     "#1  Foam::sigFpe::sigHandler(int) at ??\nFloating point exception", 136)
    with pytest.raises(UserError, match=r"simpleFoam diverged .* see .*log\.simpleFoam"):
        environment.run_utility([tool], tmp_path, "simpleFoam")


LOG = """Build  : OPENFOAM=1912 patch=200626
Time = 1

smoothSolver:  Solving for Ux, Initial residual = 1, Final residual = 0.01, No Iterations 2
GAMG:  Solving for p, Initial residual = 1, Final residual = 0.04, No Iterations 5
Time = 2

smoothSolver:  Solving for Ux, Initial residual = 0.5, Final residual = 0.004, No Iterations 2
smoothSolver:  Solving for Uy, Initial residual = 0.25, Final residual = 0.004, No Iterations 2
GAMG:  Solving for p, Initial residual = 0.125, Final residual = 0.01, No Iterations 5
"""


def test_parse_log():
    info = openfoam.parse_log(LOG)
    assert info["iterations_run"] == 2 and not info["converged"] and not info["diverged"]
    assert info["final_residuals"] == {"Ux": 0.5, "Uy": 0.25, "p": 0.125}
    assert info["build"] == "OPENFOAM=1912 patch=200626"
    done = openfoam.parse_log(LOG + "\nSIMPLE solution converged in 2 iterations\n")
    assert done["converged"]
    bad = openfoam.parse_log(LOG.replace("Initial residual = 0.125", "Initial residual = nan"))
    assert bad["diverged"]


def test_inlet_turbulence():
    k, omega = openfoam.inlet_turbulence(tandem_piers())
    assert k == pytest.approx(1.5 * (0.05 * 1.2) ** 2)
    assert omega == pytest.approx(np.sqrt(k) / (0.09 ** 0.25 * 0.07 * 2.0))


def test_foam_env_points_at_the_share_folder():
    env = openfoam.foam_env()
    assert env["FOAM_ETC"] == os.path.join(env["WM_PROJECT_DIR"], "etc")
    assert env["OMPI_ALLOW_RUN_AS_ROOT"] == "1"


@needs_openfoam
def test_refuses_to_wipe_a_foreign_folder(short_tandem, tmp_path):
    (tmp_path / "mine.txt").write_text("keep me")
    with pytest.raises(UserError, match="not written by pierpath"):
        openfoam.run_openfoam(short_tandem, tmp_path, mesh_size=2.0)
    assert (tmp_path / "mine.txt").read_text() == "keep me"


@needs_openfoam
def test_converged_run_would_take_u_not_umean(tandem_run, short_tandem):
    flow, case, _ = tandem_run
    inst = results.to_flowfield(case, short_tandem, use_mean=False)
    assert inst.metadata["field"] == "U" and not inst.metadata["averaged"]
    assert flow.metadata["field"] == "UMean"
    np.testing.assert_allclose(inst.points, flow.points)
    assert not np.allclose(inst.velocity, flow.velocity)
    assert np.abs(inst.speed - flow.speed).mean() < 0.1 * U0


@pytest.fixture(scope="module")
def urans_run(tmp_path_factory):
    """The URANS reference procedure on a small single-pier case (Lu 5D, Ld 10D, W 10D)."""
    from cfd.geometry import single_pier
    from cfd.openfoam import urans

    dom = single_pier(lu=5, ld=10, w=10, inlet_speed=U0)
    case = tmp_path_factory.mktemp("urans") / "case"
    return dom, urans.run_urans(dom, case, mesh_size=1.0, near_size=0.2, transient=10.0,
                                periods=2), case


@needs_openfoam
@pytest.mark.openfoam
def test_urans_mean_over_whole_periods(urans_run):
    dom, flow, case = urans_run
    md = flow.metadata
    assert md["solver"] == "pimpleFoam" and md["turbulence"] == "kOmegaSST"
    assert (case / "log.pimpleFoam.transient").is_file()
    t0, t1 = md["averaging_window"]
    assert t0 >= md["transient_end"] - 1e-9 and t1 > t0
    if md["whole_periods"]:
        # the window spans whole periods of the shedding signal (ends snapped to P/8)
        n = md["averaged_periods"]
        assert abs(n - round(n)) < 0.3 and round(n) >= 1
        assert md["whole_periods_averaged"] == round(n)
        assert 0.1 < md["strouhal"] < 0.8
    # the fixed set-up: wall layers put y+ in the log layer, the inlet's nu_t/nu reaches the pier
    assert md["setup"]["boundary_layer"] and 20 < md["y_plus"]["mean"] < 400
    up = md["upstream_turbulence"]["viscosity_ratio"]
    assert up[1] == pytest.approx(up[0], rel=0.05) and 1 <= up[0] <= 100
    assert md["cd_mean"] == pytest.approx(md["cd_mean_forceCoeffs"], rel=0.05)
    assert np.all(np.isfinite(flow.velocity))
    assert len(flow.velocity) == md["cells"]
    a, b = md["halves"]
    assert a.shape == b.shape == flow.velocity.shape
    # the upstream flow is the inlet's: mean speed 2 D ahead of the pier within 5 %
    p = dom.piers[0]
    ahead = ((np.abs(flow.points[:, 0] - (p.x - 2 * p.d)) < 0.5)
             & (np.abs(flow.points[:, 1] - p.y) > 3 * p.d))
    assert abs(np.linalg.norm(flow.velocity[ahead], axis=1).mean() / U0 - 1) < 0.05


@needs_openfoam
@pytest.mark.openfoam
def test_urans_bad_settings(tmp_path):
    from cfd.geometry import single_pier
    from cfd.openfoam import urans

    with pytest.raises(UserError, match="must be positive"):
        urans.run_urans(single_pier(), tmp_path / "c", 1.0, transient=0.0)
