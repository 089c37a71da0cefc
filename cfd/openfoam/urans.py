"""Time-averaged unsteady RANS (pimpleFoam, k-ω SST): the cross-check's reference flow.

At the paper's Re ≈ 2.4e6 a steady simpleFoam run around a bluff body does not converge (the
residuals stall at 1e-5–1e-4) and, for a symmetric layout, can settle lopsided. The mean flow
a vehicle meets is the time average of the unsteady flow, so the reference is that:

1. the case of `run_openfoam` (same gmsh mesh, boundary conditions, inlet turbulence),
   started from the uniform inflow (not from a steady run, whose lopsidedness it would
   inherit);
2. pimpleFoam, second-order backward time stepping, the step adjusted to a Courant number
   `max_co` (one outer corrector, two pressure correctors), for `transient` seconds,
   recording the lift and drag coefficients of all piers (forceCoeffs) and the velocity two
   diameters behind every pier (probes);
3. the shedding period P1 from the zero up-crossings of the transverse velocity at the probe
   that oscillates most (`shedding_probe`; the piers' total lift cancels for a pair shedding
   in antiphase), in the second half of the transient; a restart for `periods` + 1 periods
   that averages U (fieldAverage, time-weighted from the restart) and writes the running
   mean UMean every P1/8;
4. the window: from the first up-crossing after the restart to the last one, i.e. whole
   periods of the developed signal (its period P2 may differ from P1), each end snapped to the
   nearest written time; the mean over [t_s, t_e] from the running means,
   (M(t_e)·(t_e − t_a) − M(t_s)·(t_s − t_a)) / (t_e − t_s).

Strouhal number St = D / (P2·U∞) from that probe (D the largest pier diameter). For a
smooth cylinder Roshko (1961, J. Fluid Mech. 10, 345–356) measured supercritical drag
coefficients of 0.2–0.4 below Re = 3.5e6, and above it Cd ≈ 0.7 with definite shedding at
St ≈ 0.27; the metadata records ours beside it (`urans_summary`).
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import numpy as np

from cfd.artifact import FlowField
from cfd.geometry import Domain
from cfd.openfoam.case import (
    INLET_INTENSITY,
    INLET_LENGTH_FRACTION,
    _foam,
    build_foam_mesh,
    fresh_case_dir,
    inlet_turbulence,
    write_case,
)
from cfd.openfoam.environment import openfoam_available, openfoam_version, run_utility
from cfd.openfoam.results import parse_log, read_foam_case
from pierpath.ground.errors import UserError

#: Literature values for a smooth circular cylinder near Re = 2.4e6 (Roshko 1961).
LITERATURE = {"strouhal": (0.2, 0.3), "strouhal_transcritical": 0.27,
              "cd_supercritical": (0.2, 0.4), "source": "Roshko 1961, J. Fluid Mech. 10"}
#: Default transient (s), averaged periods and Courant number of `run_urans`.
TRANSIENT, PERIODS, MAX_CO = 30.0, 4, 2.0
#: Snapshots of the running mean per period (the window's ends snap to them).
WRITES_PER_PERIOD = 8
#: Probes sit this many diameters behind each pier centre.
PROBE_BEHIND_D = 2.0


def _dict_file(path: Path, content: dict) -> None:
    from foamlib import FoamFile

    if path.exists():
        path.unlink()
    path.touch()
    f = FoamFile(path)
    f.update({"FoamFile": {"version": 2.0, "format": "ascii", "class": "dictionary",
                           "object": path.name}})
    f.update(_foam(content))


def probe_points(domain: Domain, thickness: float) -> list[list[float]]:
    return [[p.x + PROBE_BEHIND_D * p.d, p.y, 0.5 * thickness] for p in domain.piers]


def _control(case_dir: Path, domain: Domain, end_time: float, max_co: float, thickness: float,
             avg_start: float | None = None, write_interval: float | None = None) -> None:
    d = max(p.d for p in domain.piers)
    functions = {
        "probes1": {"type": "probes", "libs": ['"libsampling.so"'], "writeControl": "timeStep",
                    "writeInterval": 1, "fields": ["U"],
                    "probeLocations": probe_points(domain, thickness)},
        "forceCoeffs1": {"type": "forceCoeffs", "libs": ['"libforces.so"'],
                         "writeControl": "timeStep", "writeInterval": 1, "patches": ["piers"],
                         "rho": "rhoInf", "rhoInf": 1.0, "magUInf": float(domain.inlet_speed),
                         "lRef": d, "Aref": d * thickness, "liftDir": [0, 1, 0],
                         "dragDir": [1, 0, 0], "CofR": [0, 0, 0], "pitchAxis": [0, 0, 1]},
    }
    if avg_start is not None:
        functions["fieldAverage1"] = {
            "type": "fieldAverage", "libs": ['"libfieldFunctionObjects.so"'],
            "writeControl": "writeTime", "timeStart": float(avg_start),
            "restartOnRestart": False,
            "fields": [("U", {"mean": True, "prime2Mean": False, "base": "time"})]}
    _dict_file(case_dir / "system" / "controlDict", {
        "application": "pimpleFoam", "startFrom": "latestTime", "startTime": 0,
        "stopAt": "endTime", "endTime": float(end_time), "deltaT": 0.02,
        "writeControl": "adjustableRunTime", "writeInterval": float(write_interval or end_time),
        "purgeWrite": 0, "writeFormat": "binary", "writePrecision": 8,
        "writeCompression": False, "timeFormat": "general", "timePrecision": 8,
        "runTimeModifiable": False, "adjustTimeStep": True, "maxCo": float(max_co),
        "maxDeltaT": 1.0, "functions": functions})


def _transient_dicts(case_dir: Path) -> None:
    div = "Gauss limitedLinear 1"
    _dict_file(case_dir / "system" / "fvSchemes", {
        "ddtSchemes": {"default": "backward"},
        "gradSchemes": {"default": "Gauss linear", "grad(U)": "cellLimited Gauss linear 1"},
        "divSchemes": {"default": "none", "div(phi,U)": "Gauss linearUpwind grad(U)",
                       "div(phi,k)": div, "div(phi,omega)": div,
                       "div((nuEff*dev2(T(grad(U)))))": "Gauss linear"},
        "laplacianSchemes": {"default": "Gauss linear limited corrected 0.33"},
        "interpolationSchemes": {"default": "linear"},
        "snGradSchemes": {"default": "limited corrected 0.33"},
        "wallDist": {"method": "meshWave"}})
    smooth = {"solver": "smoothSolver", "smoother": "symGaussSeidel", "tolerance": 1e-7}
    _dict_file(case_dir / "system" / "fvSolution", {
        "solvers": {
            "p": {"solver": "GAMG", "smoother": "GaussSeidel", "tolerance": 1e-6,
                  "relTol": 0.01},
            "pFinal": {"solver": "GAMG", "smoother": "GaussSeidel", "tolerance": 1e-6,
                       "relTol": 0},
            '"(U|k|omega)"': {**smooth, "relTol": 0.1},
            '"(U|k|omega)Final"': {**smooth, "relTol": 0}},
        "PIMPLE": {"nOuterCorrectors": 1, "nCorrectors": 2, "nNonOrthogonalCorrectors": 1}})


# ------------------------------------------------------------------------------- signals
def _series(folder: Path, parse) -> tuple[np.ndarray, np.ndarray]:
    """Time and values of a function object's output over all restarts (later wins)."""
    if not folder.is_dir():
        raise UserError(f"{folder}: pimpleFoam wrote no function-object output")
    ts, vs = [], []
    for sub in sorted(folder.iterdir(), key=lambda p: float(p.name)):
        t, v = parse(sub)
        ts.append(t)
        vs.append(v)
    t, v = np.concatenate(ts), np.concatenate(vs)
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    keep = np.r_[np.diff(t) > 0, True]
    return t[keep], v[keep]


def _parse_coefficients(sub: Path):
    path = next(iter(sorted(sub.glob("*.dat"))))
    header, rows = None, []
    for line in path.read_text().splitlines():
        if line.startswith("#"):
            if "Time" in line:
                header = line[1:].split()
            continue
        if line.strip():
            rows.append([float(x) for x in line.split()])
    a = np.array(rows)
    return a[:, 0], np.column_stack([a[:, header.index("Cd")], a[:, header.index("Cl")]])


def _parse_probes(sub: Path):
    rows = []
    for line in (sub / "U").read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        rows.append([float(x) for x in line.replace("(", " ").replace(")", " ").split()])
    a = np.array(rows)
    return a[:, 0], a[:, 1:].reshape(len(a), -1, 3)


def read_signals(case_dir) -> dict:
    """{"t_coeffs", "cd", "cl", "t_probes", "probes" (T, P, 3)} of a pimpleFoam case."""
    case_dir = Path(case_dir)
    tc, c = _series(case_dir / "postProcessing" / "forceCoeffs1", _parse_coefficients)
    tp, u = _series(case_dir / "postProcessing" / "probes1", _parse_probes)
    return {"t_coeffs": tc, "cd": c[:, 0], "cl": c[:, 1], "t_probes": tp, "probes": u}


def shedding_probe(signals: dict, t_from: float) -> int:
    """The probe whose transverse velocity oscillates most after t_from (the period is taken
    there: the total lift of a side-by-side pair cancels when the piers shed in antiphase)."""
    m = signals["t_probes"] >= t_from
    v = signals["probes"][m, :, 1]
    return int(np.argmax(np.percentile(v, 98, axis=0) - np.percentile(v, 2, axis=0)))


def up_crossings(t: np.ndarray, signal: np.ndarray, t_from: float) -> np.ndarray:
    """Times where signal − its mean (over t ≥ t_from) crosses zero upwards (interpolated)."""
    m = t >= t_from
    t, s = t[m], signal[m] - signal[m].mean()
    i = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    return t[i] - s[i] * (t[i + 1] - t[i]) / (s[i + 1] - s[i])


# ---------------------------------------------------------------------------------- run
def _times(case_dir: Path) -> list[float]:
    out = []
    for p in case_dir.iterdir():
        try:
            t = float(p.name)
        except ValueError:
            continue
        if p.is_dir() and t > 0:
            out.append(t)
    return sorted(out)


def _flow(case_dir: Path, domain: Domain, field: str, t: float) -> FlowField:
    pts, vel, mesh, _, _ = read_foam_case(case_dir, field, t, two_d=True)
    if not np.all(np.isfinite(vel)):
        raise UserError(f"pimpleFoam diverged (NaN velocity) in {case_dir}")
    meta = {"source": "openfoam", "ndim": 2, "inlet_speed": float(domain.inlet_speed),
            "piers": [{"x": p.x, "y": p.y, "d": p.d} for p in domain.piers],
            "domain": {"length": domain.length, "width": domain.width},
            "layout": domain.layout, "field": field, "time": t}
    return FlowField(pts, vel, meta, mesh=mesh)


def _cpu_seconds(logfile: Path) -> float:
    """The solver's own CPU time (its last `ExecutionTime`) from a log."""
    found = re.findall(r"ExecutionTime = ([0-9.eE+-]+) s", logfile.read_text(errors="replace"))
    return float(found[-1]) if found else float("nan")


def run_urans(domain: Domain, case_dir, mesh_size: float, near_size: float | None = None,
              transient: float = TRANSIENT, periods: int = PERIODS, max_co: float = MAX_CO,
              nu: float = 1.0e-6, progress=None, timeout: float | None = None) -> FlowField:
    """Run the time-averaged URANS reference (see the module docstring) in `case_dir`.

    Returns the mean velocity over whole shedding periods as a FlowField; its metadata has
    the solver, mesh, time steps, averaging window, periods, Strouhal number, force
    coefficients, the last step's residuals, timings and the two half-windows' means
    (``halves``: FlowFields are not JSON, so their velocity arrays, for the caller).
    """
    if not openfoam_available() or domain.height is not None:
        raise UserError("openfoam: run_urans needs Debian's openfoam package and a 2D domain")
    if not (transient > 0 and int(periods) >= 1 and max_co > 0):
        raise UserError(f"openfoam: transient ({transient}), periods ({periods}) and max_co "
                        f"({max_co}) must be positive")
    domain.validate()
    say = progress or (lambda msg: None)
    case_dir = Path(case_dir)
    fresh_case_dir(case_dir)
    t_start = time.perf_counter()
    write_case(case_dir, domain, "kOmegaSST", 1, 0, 1, float(nu))
    _transient_dicts(case_dir)
    say("meshing")
    mesh = build_foam_mesh(domain, case_dir, mesh_size, near_size)
    thickness = mesh["thickness"]
    _control(case_dir, domain, transient, max_co, thickness)
    say(f"pimpleFoam: {mesh['cells']} cells, transient {transient:g} s")
    t0 = time.perf_counter()
    log1 = run_utility(["pimpleFoam"], case_dir, "pimpleFoam.transient", timeout)
    seconds = {"mesh": mesh["seconds"], "transient": time.perf_counter() - t0}
    d = max(p.d for p in domain.piers)
    sig = read_signals(case_dir)
    probe = shedding_probe(sig, transient / 2)
    tc = up_crossings(sig["t_probes"], sig["probes"][:, probe, 1], transient / 2)
    # without shedding (fewer than 3 up-crossings) the window is `periods` times the period
    # a Strouhal number of 0.3 would give, and no Strouhal number is reported
    p1 = float(np.diff(tc).mean()) if len(tc) >= 3 else d / (0.3 * domain.inlet_speed)
    t_end = transient + (int(periods) + 1) * p1
    _control(case_dir, domain, t_end, max_co, thickness, avg_start=transient,
             write_interval=p1 / WRITES_PER_PERIOD)
    say(f"pimpleFoam: averaging {periods} periods of {p1:.2f} s")
    t0 = time.perf_counter()
    log2 = run_utility(["pimpleFoam"], case_dir, "pimpleFoam.average", timeout)
    seconds["average"] = time.perf_counter() - t0
    sig = read_signals(case_dir)
    tc = up_crossings(sig["t_probes"], sig["probes"][:, probe, 1], transient)
    written = [t for t in _times(case_dir) if t > transient + 1e-9]
    if not written:
        raise UserError(f"pimpleFoam wrote no mean field in {case_dir}")
    shedding = len(tc) >= 3

    def snap(t):
        return min(written, key=lambda w: abs(w - t))

    if shedding:
        p2 = float(np.diff(tc).mean())
        t_s, t_e = snap(tc[0]), snap(tc[-1])
    else:
        p2, t_s, t_e = p1, transient, written[-1]
    t_mid = snap(0.5 * (t_s + t_e))

    def mean_over(t0_, t1_):
        f1 = _flow(case_dir, domain, "UMean", t1_)
        if t0_ <= transient + 1e-9:
            return f1.velocity
        f0 = _flow(case_dir, domain, "UMean", t0_)
        w0, w1 = t0_ - transient, t1_ - transient
        return (f1.velocity * w1 - f0.velocity * w0) / (w1 - w0)

    base = _flow(case_dir, domain, "UMean", t_e)
    flow = FlowField(base.points, mean_over(t_s, t_e), base.metadata, mesh=base.mesh)
    in_window = (sig["t_coeffs"] >= t_s) & (sig["t_coeffs"] <= t_e)
    cl, cd = sig["cl"][in_window], sig["cd"][in_window]
    t_w = sig["t_coeffs"][in_window]
    first = (t_w < t_s + p2)
    last = (t_w > t_e - p2)
    text = log1.read_text(errors="replace") + log2.read_text(errors="replace")
    info = parse_log(log2.read_text(errors="replace"))
    k_in, omega_in = inlet_turbulence(domain)
    flow.metadata.update({
        "solver": "pimpleFoam", "kind": "URANS, time mean over whole shedding periods",
        "turbulence": "kOmegaSST", "openfoam_version": openfoam_version(),
        "openfoam_build": info["build"], "cells": mesh["cells"], "mesh_size": mesh_size,
        "near_size": near_size, "thickness": thickness, "nu": float(nu),
        "inlet_intensity": INLET_INTENSITY, "inlet_k": k_in, "inlet_omega": omega_in,
        "inlet_length_scale": INLET_LENGTH_FRACTION * d,
        "start": "uniform inflow at t = 0", "max_co": float(max_co),
        "schemes": "backward; linearUpwind (U), limitedLinear (k, omega); PIMPLE 1 outer, "
                   "2 pressure correctors",
        "time_steps": text.count("\nTime = "), "transient_end": transient,
        "averaging_window": [t_s, t_e], "period_transient": p1, "period": p2,
        "averaged_periods": (t_e - t_s) / p2, "whole_periods": shedding,
        "strouhal": d / (p2 * domain.inlet_speed) if shedding else None,
        "strouhal_signal": f"transverse velocity at probe {probe} ({PROBE_BEHIND_D:g} D behind "
                           f"pier {probe + 1})",
        "cd_mean": float(cd.mean()), "cl_rms": float(np.sqrt(np.mean((cl - cl.mean()) ** 2))),
        "cl_amplitude_first_period": float(np.ptp(cl[first]) / 2) if first.any() else None,
        "cl_amplitude_last_period": float(np.ptp(cl[last]) / 2) if last.any() else None,
        "final_residuals": info["final_residuals"], "literature": LITERATURE,
        "seconds": {**seconds, "wall": time.perf_counter() - t_start,
                    "cpu_pimpleFoam": _cpu_seconds(log1) + _cpu_seconds(log2)},
        "case_dir": str(case_dir),
    })
    flow.metadata["halves"] = (mean_over(t_s, t_mid), mean_over(t_mid, t_e))
    return flow
