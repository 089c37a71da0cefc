"""OpenFOAM RANS backend: a steady simpleFoam (k-ω SST or Wilcox k-ω) run around the piers.

The paper (section 4.1.1) solves the tandem-pier flow with Fluent, a k-ω model and wall
refinement; this is the open equivalent on Debian's OpenFOAM v1912. The case is written as
Python dicts through foamlib, the mesh comes from gmsh (`cfd.mesh.build_geometry`) as a
one-cell-thick extrusion (2D) or a coarse layered extrusion (3D), converted with gmshToFoam.

Boundary conditions: inlet U = domain.inlet_speed along +x with 5 % turbulence intensity and a
mixing length 0.07·D (D the largest pier diameter); outlet p = 0 and U inletOutlet; sides
symmetry; piers no-slip walls with wall functions (kqRWallFunction, omegaWallFunction,
nutkWallFunction); front/back `empty` in 2D. In 3D the bed (z = 0) is a no-slip wall with
wall functions and the top (z = height) a symmetry plane (a rigid, slip free surface).

At the paper's Re ≈ 2.4e6 the wake keeps the residuals from settling, so the last
`average_last` iterations are averaged (fieldAverage, UMean); UMean is the result when the run
did not converge, U when it did. The metadata records which.
"""

from __future__ import annotations

import logging
import math
import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np

from cfd.artifact import FlowField
from cfd.geometry import Domain
from pierpath.ground.errors import UserError

log = logging.getLogger(__name__)

#: Debian's share folder of the openfoam package (its etc/ holds the mandatory controlDict).
DEFAULT_SHARE = Path("/usr/share/openfoam")
TURBULENCE_MODELS = ("kOmegaSST", "kOmega")
#: Inlet turbulence: intensity I and mixing length as a fraction of the pier diameter.
INLET_INTENSITY = 0.05
INLET_LENGTH_FRACTION = 0.07
C_MU = 0.09
#: Residual targets of SIMPLE's residualControl (initial residuals).
RESIDUAL_TARGETS = {"p": 1e-4, "U": 1e-5, '"(k|omega)"': 1e-5}


def _share_dir() -> Path:
    """The OpenFOAM project folder: $WM_PROJECT_DIR, Debian's default, or the `dpkg -L` one."""
    env = os.environ.get("WM_PROJECT_DIR")
    if env and (Path(env) / "etc" / "controlDict").is_file():
        return Path(env)
    if (DEFAULT_SHARE / "etc" / "controlDict").is_file():
        return DEFAULT_SHARE
    if shutil.which("dpkg"):
        out = subprocess.run(["dpkg", "-L", "openfoam"], capture_output=True, text=True,
                             check=False).stdout
        for line in out.splitlines():
            if line.endswith("/etc/controlDict"):
                return Path(line).parent.parent
    return DEFAULT_SHARE


def foam_env() -> dict:
    """The environment OpenFOAM's utilities need (FOAM_ETC, WM_PROJECT_DIR, MPI as root)."""
    share = _share_dir()
    env = dict(os.environ)
    env.update({
        "WM_PROJECT_DIR": str(share),
        "FOAM_ETC": str(share / "etc"),
        "WM_PROJECT": "OpenFOAM",
        "FOAM_SIGFPE": "true",
        "OMPI_ALLOW_RUN_AS_ROOT": "1",
        "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
        "OMPI_MCA_rmaps_base_oversubscribe": "1",
    })
    return env


def openfoam_available() -> bool:
    """True when simpleFoam, gmshToFoam and the share folder are there."""
    return (shutil.which("simpleFoam") is not None and shutil.which("gmshToFoam") is not None
            and (_share_dir() / "etc" / "controlDict").is_file())


def openfoam_version() -> str:
    """The installed OpenFOAM version (Debian package version, e.g. '1912.200626-1+b1')."""
    if shutil.which("dpkg-query"):
        out = subprocess.run(["dpkg-query", "-W", "-f=${Version}", "openfoam"],
                             capture_output=True, text=True, check=False)
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip()
    return "unknown"


def _run(cmd: list[str], case_dir: Path, name: str, timeout: float | None = None) -> Path:
    """Run one OpenFOAM utility in `case_dir` with its output in log.<name>; UserError on failure."""
    logfile = case_dir / f"log.{name}"
    log.info("running %s in %s", " ".join(cmd), case_dir)
    try:
        with open(logfile, "w") as fh:
            proc = subprocess.run(cmd, cwd=case_dir, env={**foam_env(), "PWD": str(case_dir)},
                                  stdout=fh, stderr=subprocess.STDOUT, timeout=timeout,
                                  check=False)
    except FileNotFoundError:
        raise UserError(f"{cmd[0]} not found: install Debian's openfoam package") from None
    except subprocess.TimeoutExpired:
        raise UserError(f"{name} did not finish within {timeout:g} s (see {logfile})") from None
    if proc.returncode != 0:
        text = logfile.read_text(errors="replace")
        if name.startswith("simpleFoam") and _diverged(text):
            raise UserError(f"simpleFoam diverged (floating point exception / NaN residuals) in "
                            f"{case_dir}: see {logfile}")
        last = _fatal_message(text)
        raise UserError(f"OpenFOAM utility {name} failed (exit {proc.returncode}): see "
                        f"{logfile}{': ' + last[:200] if last else ''}")
    return logfile


def _fatal_message(text: str) -> str:
    """The first line of OpenFOAM's FATAL ERROR message in a log, or ''."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if "FATAL" in line:
            rest = [ln.strip() for ln in lines[i + 1:i + 6] if ln.strip()]
            return rest[0] if rest else line.strip()
    return ""


def _diverged(text: str) -> bool:
    return ("sigFpe::sigHandler" in text or "Floating point exception (core" in text
            or re.search(r"residual = -?nan", text, re.IGNORECASE) is not None)


# --------------------------------------------------------------------------------------- mesh

def _classify_lateral(surfaces, domain: Domain, height: float) -> dict[str, list[int]]:
    """Name the extruded boundary surfaces by where they lie (inlet, outlet, sides, piers, …)."""
    import gmsh

    tol = 1e-6 * max(domain.length, domain.width)
    groups: dict[str, list[int]] = {"inlet": [], "outlet": [], "sides": [], "piers": [],
                                    "bottom": [], "top": []}
    for dim, tag in surfaces:
        x0, y0, z0, x1, y1, z1 = gmsh.model.getBoundingBox(dim, tag)
        if abs(z1 - z0) < tol:
            groups["bottom" if abs(z0) < tol else "top"].append(tag)
        elif abs(x0) < tol and abs(x1) < tol:
            groups["inlet"].append(tag)
        elif abs(x0 - domain.length) < tol and abs(x1 - domain.length) < tol:
            groups["outlet"].append(tag)
        elif abs(y1 - y0) < tol and (abs(y0) < tol or abs(y0 - domain.width) < tol):
            groups["sides"].append(tag)
        else:
            groups["piers"].append(tag)
    return groups


def build_foam_mesh(domain: Domain, case_dir, mesh_size: float, near_size: float | None = None,
                    layers: int | None = None, geometry_builder=None) -> dict:
    """Mesh `domain` with gmsh (extruded), write case_dir/mesh.msh (v2.2), run gmshToFoam.

    2D: one layer of thickness D/2 (front/back patch `frontAndBack`, type empty). 3D: the
    domain height in `layers` layers (default: about height / mesh_size, at least 4), with
    `bottom` (wall) and `top` (symmetry) patches. Returns {"cells", "seconds", "thickness"}.
    """
    import gmsh

    if geometry_builder is None:
        from cfd.mesh import build_geometry as geometry_builder
    case_dir = Path(case_dir)
    t0 = time.perf_counter()
    d_max = max(p.d for p in domain.piers)
    if domain.height is None:
        thickness, nlayers = d_max / 2.0, 1
    else:
        thickness = float(domain.height)
        nlayers = layers or max(4, round(thickness / mesh_size))
    msh = case_dir / "mesh.msh"
    initialized_here = not gmsh.isInitialized()
    if initialized_here:
        gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("pierpath_openfoam")
        built = geometry_builder(domain, mesh_size, near_size=near_size)
        gmsh.model.occ.synchronize()
        fluid = ([built["surface"]] if isinstance(built, dict) and "surface" in built
                 else [t for _, t in gmsh.model.getEntities(2)])
        gmsh.model.removePhysicalGroups()
        extruded = gmsh.model.occ.extrude([(2, t) for t in fluid], 0, 0, thickness,
                                          numElements=[nlayers], recombine=True)
        gmsh.model.occ.synchronize()
        volumes = [t for d, t in extruded if d == 3]
        boundary = gmsh.model.getBoundary([(3, v) for v in volumes], combined=True,
                                          oriented=False)
        groups = _classify_lateral(boundary, domain, thickness)
        if domain.height is None:
            groups["frontAndBack"] = groups.pop("bottom") + groups.pop("top")
        for name, tags in groups.items():
            if tags:
                gmsh.model.addPhysicalGroup(2, tags, name=name)
        gmsh.model.addPhysicalGroup(3, volumes, name="fluid")
        gmsh.option.setNumber("Mesh.MshFileVersion", 2.2)
        gmsh.option.setNumber("Mesh.SaveAll", 0)
        gmsh.model.mesh.generate(3)
        case_dir.mkdir(parents=True, exist_ok=True)
        gmsh.write(str(msh))
    except UserError:
        raise
    except Exception as exc:  # noqa: BLE001 - gmsh raises plain Exception
        raise UserError(f"gmsh failed to mesh the domain for OpenFOAM: {exc}") from None
    finally:
        if initialized_here:
            gmsh.finalize()
        else:
            gmsh.model.remove()
    t_gmsh = time.perf_counter() - t0
    _run(["gmshToFoam", "mesh.msh"], case_dir, "gmshToFoam")
    _set_patch_types(case_dir, three_d=domain.height is not None)
    cells = _count_cells(case_dir)
    return {"cells": cells, "seconds": time.perf_counter() - t0, "gmsh_seconds": t_gmsh,
            "thickness": thickness, "layers": nlayers}


PATCH_TYPES = {"inlet": "patch", "outlet": "patch", "sides": "symmetry", "piers": "wall",
               "frontAndBack": "empty", "bottom": "wall", "top": "symmetry"}


def _set_patch_types(case_dir: Path, three_d: bool) -> None:
    """Set the patch types of constant/polyMesh/boundary (gmshToFoam writes all as `patch`)."""
    from foamlib import FoamFile

    bfile = FoamFile(case_dir / "constant" / "polyMesh" / "boundary")
    entries = list(bfile[None])
    names = [name for name, _ in entries]
    for required in ("inlet", "outlet", "piers"):
        if required not in names:
            raise UserError(f"{case_dir}/constant/polyMesh/boundary: no patch '{required}' after "
                            f"gmshToFoam (patches: {', '.join(names)})")
    new = []
    for name, spec in entries:
        spec = dict(spec)
        spec["type"] = PATCH_TYPES.get(name, spec.get("type", "patch"))
        if spec["type"] in ("wall", "empty", "symmetry"):
            spec["inGroups"] = [spec["type"]]
        new.append((name, spec))
    bfile[None] = new


def _count_cells(case_dir: Path) -> int:
    owner = (case_dir / "constant" / "polyMesh" / "owner").read_text(errors="replace")[:4000]
    m = re.search(r"nCells:\s*(\d+)", owner)
    if m:
        return int(m.group(1))
    from foamlib import FoamFile
    return int(np.max(np.asarray(FoamFile(case_dir / "constant/polyMesh/owner")[None]))) + 1


# --------------------------------------------------------------------------------------- case

def inlet_turbulence(domain: Domain) -> tuple[float, float]:
    """Inlet k (m²/s²) and ω (1/s): k = 1.5 (I U)², ω = √k / (Cμ^¼ ℓ), ℓ = 0.07 D."""
    u = domain.inlet_speed
    k = 1.5 * (INLET_INTENSITY * u) ** 2
    ell = INLET_LENGTH_FRACTION * max(p.d for p in domain.piers)
    return k, math.sqrt(k) / (C_MU ** 0.25 * ell)


def _patches(three_d: bool) -> list[str]:
    base = ["inlet", "outlet", "sides", "piers"]
    return base + (["bottom", "top"] if three_d else ["frontAndBack"])


def _token(word: str):
    try:
        return int(word)
    except ValueError:
        try:
            return float(word)
        except ValueError:
            return word


def _foam(obj):
    """Turn 'Gauss linear'-style strings into the word tuples foamlib writes space-separated."""
    if isinstance(obj, dict):
        return {k: _foam(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_foam(v) for v in obj]
    if isinstance(obj, tuple):
        return tuple(_foam(v) for v in obj)
    if isinstance(obj, str) and " " in obj:
        return tuple(_token(w) for w in obj.split())
    return obj


def _write_case(case_dir: Path, domain: Domain, turbulence: str, iterations: int,
                average_last: int, threads: int, nu: float) -> None:
    """Write system/, constant/ and 0/ as dicts through foamlib."""
    from foamlib import FoamFieldFile, FoamFile

    three_d = domain.height is not None
    u = float(domain.inlet_speed)
    k_in, w_in = inlet_turbulence(domain)
    avg_start = max(0, iterations - average_last)
    (case_dir / "system").mkdir(parents=True, exist_ok=True)
    (case_dir / "0").mkdir(exist_ok=True)

    def dict_file(rel, class_, content):
        path = case_dir / rel
        path.touch()
        f = FoamFile(path)
        f.update({"FoamFile": {"version": 2.0, "format": "ascii", "class": class_,
                               "object": path.name}})
        f.update(_foam(content))

    dict_file("system/controlDict", "dictionary", {
        "application": "simpleFoam", "startFrom": "startTime", "startTime": 0,
        "stopAt": "endTime", "endTime": int(iterations), "deltaT": 1,
        "writeControl": "timeStep", "writeInterval": int(iterations), "purgeWrite": 0,
        "writeFormat": "ascii", "writePrecision": 8, "writeCompression": False,
        "timeFormat": "general", "timePrecision": 6, "runTimeModifiable": False,
        "functions": {"fieldAverage1": {
            "type": "fieldAverage", "libs": ['"libfieldFunctionObjects.so"'],
            "writeControl": "writeTime", "timeStart": avg_start, "restartOnRestart": False,
            "fields": [("U", {"mean": True, "prime2Mean": False, "base": "time"})],
        }},
    })
    div_turb = "bounded Gauss limitedLinear 1"
    dict_file("system/fvSchemes", "dictionary", {
        "ddtSchemes": {"default": "steadyState"},
        "gradSchemes": {"default": "Gauss linear",
                        "grad(U)": "cellLimited Gauss linear 1"},
        "divSchemes": {"default": "none",
                       "div(phi,U)": "bounded Gauss linearUpwind grad(U)",
                       "div(phi,k)": div_turb, "div(phi,omega)": div_turb,
                       "div((nuEff*dev2(T(grad(U)))))": "Gauss linear"},
        "laplacianSchemes": {"default": "Gauss linear limited corrected 0.33"},
        "interpolationSchemes": {"default": "linear"},
        "snGradSchemes": {"default": "limited corrected 0.33"},
        "wallDist": {"method": "meshWave"},
    })
    dict_file("system/fvSolution", "dictionary", {
        "solvers": {
            "p": {"solver": "GAMG", "smoother": "GaussSeidel", "tolerance": 1e-7,
                  "relTol": 0.05},
            '"(U|k|omega)"': {"solver": "smoothSolver", "smoother": "symGaussSeidel",
                            "tolerance": 1e-8, "relTol": 0.1},
        },
        "SIMPLE": {"nNonOrthogonalCorrectors": 0, "consistent": True,
                   "residualControl": dict(RESIDUAL_TARGETS)},
        "relaxationFactors": {"equations": {"U": 0.9, '".*"': 0.7}},
    })
    if threads > 1:
        dict_file("system/decomposeParDict", "dictionary",
                  {"numberOfSubdomains": int(threads), "method": "simple",
                   "simpleCoeffs": {"n": [int(threads), 1, 1], "delta": 0.001}})
    (case_dir / "constant").mkdir(exist_ok=True)
    dict_file("constant/transportProperties", "dictionary",
              {"transportModel": "Newtonian", "nu": float(nu)})
    dict_file("constant/turbulenceProperties", "dictionary", {
        "simulationType": "RAS",
        "RAS": {"RASModel": turbulence, "turbulence": True, "printCoeffs": True}})

    def field(name, class_, dims, internal, bcs):
        path = case_dir / "0" / name
        path.touch()
        f = FoamFieldFile(path)
        f.update({"FoamFile": {"version": 2.0, "format": "ascii", "class": class_,
                               "object": name}})
        f.dimensions = dims
        f.internal_field = internal
        bf = {}
        for patch in _patches(three_d):
            kind = PATCH_TYPES[patch]
            if kind in ("empty", "symmetry"):
                bf[patch] = {"type": kind}
            elif kind == "wall":
                bf[patch] = bcs["wall"]
            else:
                bf[patch] = bcs[patch]
        f.boundary_field = _foam(bf)

    vel = [u, 0.0, 0.0]
    zero = [0.0, 0.0, 0.0]
    field("U", "volVectorField", [0, 1, -1, 0, 0, 0, 0], vel, {
        "inlet": {"type": "fixedValue", "value": vel},
        "outlet": {"type": "inletOutlet", "inletValue": zero, "value": vel},
        "wall": {"type": "noSlip"}})
    field("p", "volScalarField", [0, 2, -2, 0, 0, 0, 0], 0.0, {
        "inlet": {"type": "zeroGradient"},
        "outlet": {"type": "fixedValue", "value": 0.0},
        "wall": {"type": "zeroGradient"}})
    field("k", "volScalarField", [0, 2, -2, 0, 0, 0, 0], k_in, {
        "inlet": {"type": "fixedValue", "value": k_in},
        "outlet": {"type": "inletOutlet", "inletValue": k_in, "value": k_in},
        "wall": {"type": "kqRWallFunction", "value": k_in}})
    field("omega", "volScalarField", [0, 0, -1, 0, 0, 0, 0], w_in, {
        "inlet": {"type": "fixedValue", "value": w_in},
        "outlet": {"type": "inletOutlet", "inletValue": w_in, "value": w_in},
        "wall": {"type": "omegaWallFunction", "value": w_in}})
    field("nut", "volScalarField", [0, 2, -1, 0, 0, 0, 0], 0.0, {
        "inlet": {"type": "calculated", "value": 0.0},
        "outlet": {"type": "calculated", "value": 0.0},
        "wall": {"type": "nutkWallFunction", "value": 0.0}})


# ---------------------------------------------------------------------------------- log, run

_RESIDUAL = re.compile(r"Solving for (\w+), Initial residual = ([^,]+), Final residual = "
                       r"([^,]+), No Iterations (\d+)")
_TIME = re.compile(r"^Time = (\S+)", re.MULTILINE)


def parse_log(text: str) -> dict:
    """Iterations run, convergence and the last initial residual of each field from a log."""
    residuals: dict[str, float] = {}
    last_block = text[text.rfind("\nTime = "):] if "\nTime = " in text else text
    for m in _RESIDUAL.finditer(last_block):
        residuals.setdefault(m.group(1), float(m.group(2)))
    times = _TIME.findall(text)
    converged = re.search(r"SIMPLE solution converged in (\S+) iterations", text)
    version = re.search(r"^Build\s*:\s*(.+)$", text, re.MULTILINE)
    return {
        "iterations_run": int(float(times[-1])) if times else 0,
        "converged": converged is not None,
        "final_residuals": residuals,
        "build": version.group(1).strip() if version else None,
        "diverged": _diverged(text) or any(not math.isfinite(v) for v in residuals.values()),
    }


def run_openfoam(domain: Domain, case_dir, mesh_size: float, near_size: float | None = None,
                 turbulence: str = "kOmegaSST", iterations: int = 2000, average_last: int = 200,
                 threads: int = 1, nu: float = 1.0e-6, progress=None,
                 timeout: float | None = None, geometry_builder=None) -> FlowField:
    """Mesh `domain`, run simpleFoam in `case_dir` and return the (averaged) velocity field.

    `progress`, if given, is called with a short status string at each stage.
    `geometry_builder` replaces `cfd.mesh.build_geometry` (same signature) if given.
    """
    if not openfoam_available():
        raise UserError("simpleFoam not found: install Debian's openfoam package")
    if turbulence not in TURBULENCE_MODELS:
        raise UserError(f"openfoam: turbulence model must be one of "
                        f"{', '.join(TURBULENCE_MODELS)}, got '{turbulence}'")
    if int(iterations) < 1 or int(average_last) < 0 or int(threads) < 1:
        raise UserError(f"openfoam: iterations ({iterations}) and threads ({threads}) must be "
                        f"positive and average_last ({average_last}) non-negative")
    if not nu > 0:
        raise UserError(f"openfoam: viscosity nu must be positive, got {nu}")
    domain.validate()
    say = progress or (lambda msg: None)
    case_dir = Path(case_dir)
    _fresh_case_dir(case_dir)
    timings: dict[str, float] = {}

    _write_case(case_dir, domain, turbulence, int(iterations), int(average_last), int(threads),
                float(nu))
    say("meshing")
    mesh_info = build_foam_mesh(domain, case_dir, mesh_size, near_size,
                                geometry_builder=geometry_builder)
    timings["mesh"] = mesh_info["seconds"]

    say(f"simpleFoam: {mesh_info['cells']} cells, {iterations} iterations, {threads} thread(s)")
    t0 = time.perf_counter()
    if threads > 1:
        _run(["decomposePar", "-force"], case_dir, "decomposePar")
        logfile = _run(["mpirun", "--allow-run-as-root", "--oversubscribe", "-np",
                        str(int(threads)), "simpleFoam", "-parallel"], case_dir, "simpleFoam",
                       timeout)
        _run(["reconstructPar", "-latestTime"], case_dir, "reconstructPar")
    else:
        logfile = _run(["simpleFoam"], case_dir, "simpleFoam", timeout)
    timings["simpleFoam"] = time.perf_counter() - t0
    info = parse_log(logfile.read_text(errors="replace"))
    if info["diverged"]:
        raise UserError(f"simpleFoam diverged (NaN residuals) in {case_dir}: see {logfile}")

    say("converting")
    t0 = time.perf_counter()
    flow = _to_flowfield(case_dir, domain, use_mean=not info["converged"] and average_last > 0)
    timings["conversion"] = time.perf_counter() - t0
    flow.metadata.update({
        "solver": "simpleFoam", "turbulence": turbulence, "openfoam_version": openfoam_version(),
        "openfoam_build": info["build"], "cells": mesh_info["cells"], "mesh_size": mesh_size,
        "near_size": near_size, "thickness": mesh_info["thickness"],
        "layers": mesh_info["layers"], "iterations": int(iterations),
        "iterations_run": info["iterations_run"], "converged": info["converged"],
        "final_residuals": info["final_residuals"], "residual_targets": {k.strip('"'): v for k, v in RESIDUAL_TARGETS.items()},
        "average_last": int(average_last), "threads": int(threads), "nu": float(nu),
        "inlet_k": inlet_turbulence(domain)[0], "inlet_omega": inlet_turbulence(domain)[1],
        "inlet_intensity": INLET_INTENSITY,
        "inlet_length_scale": INLET_LENGTH_FRACTION * max(p.d for p in domain.piers),
        "seconds": timings, "case_dir": str(case_dir),
    })
    flow.metadata["mass_balance"] = _mass_balance(case_dir)
    return flow


CASE_MARKER = ".pierpath_openfoam"


def _fresh_case_dir(case_dir: Path) -> None:
    """Empty `case_dir` for a new run; refuse to wipe a folder pierpath did not write."""
    if case_dir.is_file():
        raise UserError(f"{case_dir}: is a file, expected a folder for the OpenFOAM case")
    if case_dir.is_dir() and any(case_dir.iterdir()):
        if not (case_dir / CASE_MARKER).is_file():
            raise UserError(f"{case_dir}: folder exists and was not written by pierpath's "
                            f"OpenFOAM backend; choose an empty or new case folder")
        shutil.rmtree(case_dir)
    case_dir.mkdir(parents=True, exist_ok=True)
    (case_dir / CASE_MARKER).write_text("written by pierpath (cfd.openfoam); safe to delete\n")


def _latest_time(case_dir: Path) -> Path:
    from foamlib import FoamCase

    case = FoamCase(case_dir)
    if len(case) < 2:
        raise UserError(f"simpleFoam wrote no results in {case_dir}: see "
                        f"{case_dir / 'log.simpleFoam'}")
    return Path(case[-1].path)


def read_foam_case(case_dir, field: str = "U", time_value: float | None = None,
                   two_d: bool | None = None):
    """Read `field` at the cell centres of an OpenFOAM case (latest time unless given).

    Returns (points, velocity, mesh, ndim, time). A 2D case (one cell thick, `empty`
    front/back; detected from the boundary file unless `two_d` is given) is cut at mid-depth:
    its cells become polygons at z = 0 and w is set to 0.
    """
    import pyvista as pv

    case_dir = Path(case_dir)
    control = case_dir / "system" / "controlDict"
    if not control.is_file():
        raise UserError(f"{case_dir}: not an OpenFOAM case (no system/controlDict)")
    if not (case_dir / "constant" / "polyMesh" / "owner").is_file():
        raise UserError(f"{case_dir}: OpenFOAM case without a mesh (no constant/polyMesh)")
    try:
        reader = pv.OpenFOAMReader(str(control))
        times = [t for t in reader.time_values if t > 0]
        if not times:
            raise UserError(f"{case_dir}: OpenFOAM case has no results (no time after 0)")
        t = times[-1] if time_value is None else float(time_value)
        reader.set_active_time_value(t)
        reader.cell_to_point_creation = False
        reader.disable_all_patch_arrays()
        reader.enable_patch_array("internalMesh")
        grid = reader.read()["internalMesh"]
    except UserError:
        raise
    except Exception as exc:  # noqa: BLE001 - VTK's reader raises many types for a broken case
        raise UserError(f"{case_dir}: unreadable OpenFOAM case ({exc})") from None
    if grid is None or grid.n_cells == 0:
        raise UserError(f"{case_dir}: OpenFOAM case has no cells at time {t:g}")
    if field not in grid.cell_data:
        raise UserError(f"{case_dir}: no field '{field}' at time {t:g} (fields: "
                        f"{', '.join(grid.cell_data) or 'none'})")
    vel = np.asarray(grid.cell_data[field], dtype=float)
    if vel.ndim != 2 or vel.shape[1] != 3:
        raise UserError(f"{case_dir}: field '{field}' is not a vector field")
    if two_d is None:
        two_d = _has_empty_patch(case_dir)
    grid.clear_data()
    grid.cell_data[field] = vel
    if two_d:
        zmid = 0.5 * (grid.bounds[4] + grid.bounds[5])
        mesh = grid.slice(normal="z", origin=(0.0, 0.0, zmid)).cast_to_unstructured_grid()
        mesh.points[:, 2] = 0.0
        vel = np.asarray(mesh.cell_data[field], dtype=float).copy()
        vel[:, 2] = 0.0
    else:
        mesh = grid.cast_to_unstructured_grid()
    points = np.asarray(mesh.cell_centers().points)
    mesh.clear_data()
    return points, vel, mesh, 2 if two_d else 3, t


def _has_empty_patch(case_dir: Path) -> bool:
    from foamlib import FoamFile

    bfile = case_dir / "constant" / "polyMesh" / "boundary"
    if not bfile.is_file():
        return False
    try:
        return any(dict(spec).get("type") == "empty" for _, spec in FoamFile(bfile)[None])
    except Exception:  # noqa: BLE001 - an unparsable boundary file: let VTK's reader judge the case
        return False


def _to_flowfield(case_dir: Path, domain: Domain, use_mean: bool) -> FlowField:
    """The latest time's U (or UMean) at the cell centres as the canonical FlowField."""
    latest = _latest_time(case_dir)
    name = "UMean" if use_mean and (latest / "UMean").is_file() else "U"
    points, vel, mesh, ndim, _ = read_foam_case(case_dir, name, float(latest.name),
                                                two_d=domain.height is None)
    if not np.all(np.isfinite(vel)):
        raise UserError(f"simpleFoam diverged ({int((~np.isfinite(vel)).any(axis=1).sum())} "
                        f"cells with NaN velocity) in {case_dir}: see "
                        f"{case_dir / 'log.simpleFoam'}")
    meta = {"source": "openfoam", "ndim": ndim, "inlet_speed": float(domain.inlet_speed),
            "piers": [{"x": p.x, "y": p.y, "d": p.d} for p in domain.piers],
            "domain": {k: v for k, v in (("length", domain.length), ("width", domain.width),
                                         ("height", domain.height)) if v is not None},
            "layout": domain.layout, "field": name, "averaged": name == "UMean",
            "time": latest.name}
    return FlowField(points, vel, meta, mesh=mesh)


def _mass_balance(case_dir: Path) -> dict | None:
    """Volume flux through inlet and outlet (m³/s) from the latest phi, read with foamlib."""
    from foamlib import FoamFieldFile, FoamFile

    phi_path = _latest_time(case_dir) / "phi"
    if not phi_path.is_file():
        return None
    bf = FoamFieldFile(phi_path).boundary_field
    n_faces = {name: int(dict(spec)["nFaces"]) for name, spec in
               FoamFile(case_dir / "constant" / "polyMesh" / "boundary")[None]}
    flux = {}
    for patch in ("inlet", "outlet"):
        value = bf[patch].get("value") if patch in bf else None
        if value is None:
            flux[patch] = None
            continue
        value = np.asarray(value, dtype=float)
        flux[patch] = float(value.sum() if value.ndim else value * n_faces[patch])
    if flux["inlet"] and flux["outlet"] is not None:
        flux["imbalance"] = (flux["inlet"] + flux["outlet"]) / abs(flux["inlet"])
    return flux
