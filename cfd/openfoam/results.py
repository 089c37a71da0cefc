"""Reading an OpenFOAM case: solver logs, the velocity at the cell centres, the mass balance."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from cfd.artifact import FlowField
from cfd.geometry import Domain
from pierpath.ground.errors import UserError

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
        "diverged": diverged(text) or any(not math.isfinite(v) for v in residuals.values()),
    }


def fatal_message(text: str) -> str:
    """The first line of OpenFOAM's FATAL ERROR message in a log, or ''."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if "FATAL" in line:
            rest = [ln.strip() for ln in lines[i + 1:i + 6] if ln.strip()]
            return rest[0] if rest else line.strip()
    return ""


def diverged(text: str) -> bool:
    """True when a log shows a floating point exception or NaN residuals."""
    return ("sigFpe::sigHandler" in text or "Floating point exception (core" in text
            or re.search(r"residual = -?nan", text, re.IGNORECASE) is not None)


def latest_time(case_dir: Path) -> Path:
    """The folder of the latest time simpleFoam wrote in `case_dir`."""
    from foamlib import FoamCase

    case = FoamCase(case_dir)
    if len(case) < 2:
        raise UserError(f"simpleFoam wrote no results in {case_dir}: see "
                        f"{case_dir / 'log.simpleFoam'}")
    return Path(case[-1].path)


def read_foam_case(case_dir, field: str = "U", time_value: float | None = None,
                   two_d: bool | None = None, decomposed: bool = False):
    """Read `field` at the cell centres of an OpenFOAM case (latest time unless given).

    Returns (points, velocity, mesh, ndim, time). A 2D case (one cell thick, `empty`
    front/back; detected from the boundary file unless `two_d` is given) is cut at mid-depth:
    its cells become polygons at z = 0 and w is set to 0. `decomposed`: read the results in
    processor*/ (a parallel run not reconstructed) with VTK's parallel reader.
    """
    import pyvista as pv

    case_dir = Path(case_dir)
    control = case_dir / "system" / "controlDict"
    if not control.is_file():
        raise UserError(f"{case_dir}: not an OpenFOAM case (no system/controlDict)")
    mesh_root = case_dir / "processor0" if decomposed else case_dir
    if not has_mesh(mesh_root):
        raise UserError(f"{case_dir}: OpenFOAM case without a mesh (no constant/polyMesh)")
    try:
        if decomposed:
            reader = pv.POpenFOAMReader(str(control))
            reader.case_type = "decomposed"
        else:
            reader = pv.OpenFOAMReader(str(control))
        zero = time_value is not None and float(time_value) == 0
        if zero:                     # potentialFoam writes its solution into 0/
            reader.skip_zero_time = False
        times = [t for t in reader.time_values if t > 0 or zero]
        if not times:
            hint = ("; only 0/ holds U: pass --time 0 if that is the solution (potentialFoam "
                    "writes there)" if field == "U" and has_file(mesh_root / "0" / "U") else "")
            raise UserError(f"{case_dir}: OpenFOAM case has no results (no time after 0){hint}")
        t = times[-1] if time_value is None else float(time_value)
        if time_value is not None and not np.isclose(times, t).any():
            raise UserError(f"{case_dir}: no time {t:g} in the case (times: "
                            f"{', '.join(f'{v:g}' for v in times)})")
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
    if decomposed:                     # the processors' pieces share their boundary points
        grid = grid.clean()
    if field not in grid.cell_data:
        raise UserError(f"{case_dir}: no field '{field}' at time {t:g} (fields: "
                        f"{', '.join(grid.cell_data) or 'none'})")
    vel = np.asarray(grid.cell_data[field], dtype=float)
    if vel.ndim != 2 or vel.shape[1] != 3:
        raise UserError(f"{case_dir}: field '{field}' is not a vector field")
    if two_d is None:
        two_d = _has_empty_patch(mesh_root)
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


def has_file(path: Path) -> bool:
    """True if `path` or its compressed `path.gz` (``writeCompression on``) is a file."""
    return path.is_file() or path.with_name(path.name + ".gz").is_file()


def has_mesh(case_dir: Path) -> bool:
    """True if the case has a polyMesh (its owner file, gzipped or not)."""
    return has_file(Path(case_dir) / "constant" / "polyMesh" / "owner")


def _has_empty_patch(case_dir: Path) -> bool:
    from foamlib import FoamFile

    bfile = case_dir / "constant" / "polyMesh" / "boundary"
    if not bfile.is_file():
        bfile = bfile.with_name("boundary.gz")
    if not bfile.is_file():
        return False
    try:
        return any(dict(spec).get("type") == "empty" for _, spec in FoamFile(bfile)[None])
    except Exception:  # noqa: BLE001 - an unparsable boundary file: let VTK's reader judge the case
        return False


def to_flowfield(case_dir: Path, domain: Domain, use_mean: bool) -> FlowField:
    """The latest time's U (or UMean) at the cell centres as the canonical FlowField."""
    latest = latest_time(case_dir)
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


def mass_balance(case_dir: Path) -> dict | None:
    """Volume flux through inlet and outlet (m³/s) from the latest phi, read with foamlib."""
    from foamlib import FoamFieldFile, FoamFile

    phi_path = latest_time(case_dir) / "phi"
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
