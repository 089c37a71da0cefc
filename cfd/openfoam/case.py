"""Writing an OpenFOAM case: the gmsh mesh extruded and converted, the dictionaries (foamlib).

Boundary conditions: see `cfd.openfoam`.
"""

from __future__ import annotations

import math
import re
import shutil
import time
from pathlib import Path

import numpy as np

from cfd.boundaries import add_physical_groups, extrude
from cfd.geometry import Domain
from cfd.mesh import build_geometry
from cfd.openfoam.environment import run_utility
from pierpath.ground.errors import UserError

TURBULENCE_MODELS = ("kOmegaSST", "kOmega")
#: Inlet turbulence: intensity I and mixing length as a fraction of the pier diameter.
INLET_INTENSITY = 0.05
INLET_LENGTH_FRACTION = 0.07
C_MU = 0.09
#: Residual targets of SIMPLE's residualControl (initial residuals).
RESIDUAL_TARGETS = {"p": 1e-4, "U": 1e-5, '"(k|omega)"': 1e-5}
#: Thickness of the one-cell 2D slab per (largest) pier diameter: the `empty` direction is not
#: solved, D/2 only keeps the cells' aspect ratio moderate for gmshToFoam's checks.
SLAB_THICKNESS_PER_D = 0.5
#: Fewest layers of a 3D extrusion (the default is about height / mesh_size).
MIN_LAYERS = 4


def add_boundary_layer(pier_curves, boundary_layer: dict) -> None:
    """Quad layers on the pier walls (gmsh BoundaryLayer field): first cell height `first`,
    growth `ratio`, total `thickness` (m); extruded, they become hexahedra."""
    import gmsh

    api = gmsh.model.mesh.field
    bl = api.add("BoundaryLayer")
    api.setNumbers(bl, "CurvesList", list(pier_curves))
    api.setNumber(bl, "Size", float(boundary_layer["first"]))
    api.setNumber(bl, "Ratio", float(boundary_layer["ratio"]))
    api.setNumber(bl, "Thickness", float(boundary_layer["thickness"]))
    api.setNumber(bl, "Quads", 1)
    api.setAsBoundaryLayer(bl)


def write_msh(domain: Domain, msh, mesh_size: float, near_size: float | None = None,
              layers: int | None = None, boundary_layer: dict | None = None) -> dict:
    """The gmsh mesh of `build_foam_mesh` written to `msh` (v2.2); {"thickness", "layers"}.

    The builtin solver reads the same file (`boundary_layer` meshes cannot be regenerated
    by `cfd.mesh.mesh_domain`). With wall layers gmsh's result depends on what the process
    meshed before (measured: 20 762–20 818 prisms for one layout), so such a mesh is made in a
    fresh interpreter; even so two variants were seen from different callers, so the
    references store their wall-layer mesh (`pierpath.app.references.reference_mesh`).
    """
    if boundary_layer:
        return _in_fresh_interpreter(domain, str(msh), mesh_size, near_size, layers,
                                     dict(boundary_layer))
    return _write_msh(domain, msh, mesh_size, near_size, layers, boundary_layer)


_CHILD = """
import pickle, sys
from cfd.openfoam.case import _write_msh
from pierpath.ground.errors import UserError
try:
    out = _write_msh(*pickle.load(sys.stdin.buffer))
except UserError as exc:
    sys.stderr.write(str(exc))
    sys.exit(3)
sys.stdout.buffer.write(pickle.dumps(out))
"""


def _in_fresh_interpreter(*args) -> dict:
    """`_write_msh(*args)` in a new Python process (same sys.path)."""
    import os
    import pickle
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    proc = subprocess.run([sys.executable, "-c", _CHILD], input=pickle.dumps(args),
                          capture_output=True, env=env, check=False)
    if proc.returncode == 3:
        raise UserError(proc.stderr.decode(errors="replace").strip())
    if proc.returncode != 0:
        tail = proc.stderr.decode(errors="replace").strip().splitlines()[-1:]
        raise UserError(f"gmsh failed to mesh the domain for OpenFOAM: {' '.join(tail)}")
    return pickle.loads(proc.stdout)


def _write_msh(domain: Domain, msh, mesh_size: float, near_size: float | None = None,
               layers: int | None = None, boundary_layer: dict | None = None) -> dict:
    import gmsh

    d_max = max(p.d for p in domain.piers)
    if domain.height is None:
        thickness, nlayers = d_max * SLAB_THICKNESS_PER_D, 1
    else:
        thickness = float(domain.height)
        nlayers = layers or max(MIN_LAYERS, round(thickness / mesh_size))
    msh = Path(msh)
    initialized_here = not gmsh.isInitialized()
    if initialized_here:
        gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("pierpath_openfoam")
        built = build_geometry(domain, mesh_size, near_size=near_size)
        if boundary_layer:
            add_boundary_layer(built["piers"], boundary_layer)
        volumes, groups = extrude(domain, [built["surface"]], thickness, nlayers)
        if domain.height is None:
            groups["frontAndBack"] = groups.pop("bottom") + groups.pop("top")
        add_physical_groups(groups, volumes)
        gmsh.option.setNumber("Mesh.MshFileVersion", 2.2)
        gmsh.option.setNumber("Mesh.SaveAll", 0)
        gmsh.model.mesh.generate(3)
        msh.parent.mkdir(parents=True, exist_ok=True)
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
    return {"thickness": thickness, "layers": nlayers}


def build_foam_mesh(domain: Domain, case_dir, mesh_size: float, near_size: float | None = None,
                    layers: int | None = None, boundary_layer: dict | None = None) -> dict:
    """Mesh `domain` with gmsh (extruded), write case_dir/mesh.msh (v2.2), run gmshToFoam.

    2D: one layer of thickness D/2 (front/back patch `frontAndBack`, type empty). 3D: the
    domain height in `layers` layers (default: about height / mesh_size, at least 4), with
    `bottom` (wall) and `top` (symmetry) patches. `boundary_layer`: see
    `add_boundary_layer`. Returns {"cells", "seconds", "thickness"}.
    """
    case_dir = Path(case_dir)
    t0 = time.perf_counter()
    case_dir.mkdir(parents=True, exist_ok=True)
    info = write_msh(domain, case_dir / "mesh.msh", mesh_size, near_size, layers,
                     boundary_layer)
    thickness, nlayers = info["thickness"], info["layers"]
    t_gmsh = time.perf_counter() - t0
    run_utility(["gmshToFoam", "mesh.msh"], case_dir, "gmshToFoam")
    _set_patch_types(case_dir)
    cells = _count_cells(case_dir)
    return {"cells": cells, "seconds": time.perf_counter() - t0, "gmsh_seconds": t_gmsh,
            "thickness": thickness, "layers": nlayers}


PATCH_TYPES = {"inlet": "patch", "outlet": "patch", "sides": "symmetry", "piers": "wall",
               "frontAndBack": "empty", "bottom": "wall", "top": "symmetry"}


def _set_patch_types(case_dir: Path) -> None:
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


def write_case(case_dir: Path, domain: Domain, turbulence: str, iterations: int,
                average_last: int, threads: int, nu: float,
                inlet: tuple[float, float] | None = None, ras_coeffs: dict | None = None,
                nut_wall: str = "nutkWallFunction") -> None:
    """Write system/, constant/ and 0/ as dicts through foamlib.

    `inlet`: (k, ω) at the inlet (default `inlet_turbulence`); `ras_coeffs`: entries of the
    model's coefficient dict (e.g. k-ω SST's decayControl); `nut_wall`: the piers' ν_t wall
    function.
    """
    from foamlib import FoamFieldFile, FoamFile

    three_d = domain.height is not None
    u = float(domain.inlet_speed)
    k_in, w_in = inlet if inlet is not None else inlet_turbulence(domain)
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
        "RAS": {"RASModel": turbulence, "turbulence": True, "printCoeffs": True,
                **({f"{turbulence}Coeffs": dict(ras_coeffs)} if ras_coeffs else {})}})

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
        "wall": {"type": nut_wall, "value": 0.0}})



CASE_MARKER = ".pierpath_openfoam"


def fresh_case_dir(case_dir: Path) -> None:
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


