"""Time-averaged unsteady RANS (pimpleFoam, k-ω SST): the cross-check's reference flow.

At the paper's Re ≈ 2.4e6 a steady simpleFoam run around a bluff body does not converge (the
residuals stall at 1e-5–1e-4) and, for a symmetric layout, can settle lopsided. The mean flow
a vehicle meets is the time average of the unsteady flow, so the reference is that:

1. the case of `run_openfoam` (same boundary conditions) with the set-up `Setup`: inlet
   turbulence I = 5 % with ν_t/ν = 10, held in the free stream by k-ω SST's decayControl;
   quad wall layers on the piers (first cell 4 mm, the cell centre at y+ ≈ 100–200, inside
   the log layer the wall functions assume); started from potentialFoam's potential flow;
2. pimpleFoam, second-order backward time stepping, the step adjusted to a Courant number
   `max_co` (one outer corrector, two pressure correctors), for `transient` seconds,
   recording the forces on all piers (`forces`; coefficients by `force_coefficients`, and
   forceCoeffs' own as a check) and the velocity two diameters behind every pier (probes),
   k, ω, ν_t at the inlet and ahead of the first pier, and y+ on the piers;
3. the shedding period P1 from the zero up-crossings of the transverse velocity at the probe
   that oscillates most (`shedding_probe`; the piers' total lift cancels for a pair shedding
   in antiphase), in the second half of the transient; a restart for `periods` + 1¼ periods
   that averages U (fieldAverage, time-weighted from the restart) and writes the running
   mean UMean every P1/8, extended while fewer than `periods` whole periods were recorded;
4. the window: the last `periods` whole periods between up-crossings (`whole_periods`), each
   end snapped to the nearest written time; the mean over [t_s, t_e] from the running means,
   (M(t_e)·(t_e − t_a) − M(t_s)·(t_s − t_a)) / (t_e − t_s).

Strouhal number St = D / (P·U∞) from that probe (D the largest pier diameter); Cd, Cl are the
piers' total force over ½ U∞² D s (s the slab's thickness). Why this set-up (the earlier
one, `LEGACY`, gave Cd 0.13 and decaying shedding for one pier): data/references/README.md.
The literature the metadata records beside ours: `LITERATURE`.
"""

from __future__ import annotations

import itertools
import re
import time
from dataclasses import dataclass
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

#: Literature values for a smooth circular cylinder near Re = 2.4e6 the references are checked
#: against (`docs`): experiment and 2D URANS with wall functions.
LITERATURE = {
    "experiment": {
        "source": "Roshko 1961, J. Fluid Mech. 10, 345-356",
        "cd_supercritical_below_3.5e6": [0.2, 0.4],
        "cd_above_3.5e6": 0.7, "strouhal_above_3.5e6": 0.27},
    "urans_2d": {
        "source": "Ong, Utnes, Holmedal, Myrhaug & Pettersen 2009, Marine Structures 22, "
                  "142-153 (2D URANS, k-epsilon, wall functions, Re 1e6-3.6e6)",
        "cd": [0.45, 0.52], "strouhal": [0.28, 0.31]},
    "strouhal": [0.2, 0.3], "cd_2d_urans_typical": [0.4, 0.6],
    "note": "2D URANS over-predicts Cd against experiment and LES after the drag crisis "
            "(Catalano, Wang, Iaccarino & Moin 2003, Int. J. Heat Fluid Flow 24, 463-469)"}
#: Default transient (s), averaged periods and Courant number of `run_urans`. Twenty whole
#: periods: with five, the groups' means were as noisy as the builtin's error there (the two
#: half-windows' means differed by 0.06–0.11 m/s RMS on the planning grid, their strong-cell
#: sets overlapped with IoU 0.30–0.60: row3_3d, row3_4d, grid2x2_*); a time mean's noise falls
#: as 1/sqrt(periods).
TRANSIENT, PERIODS, MAX_CO = 30.0, 20, 2.0
#: Snapshots of the running mean per period (the window's ends snap to them).
WRITES_PER_PERIOD = 8
#: Probes sit this many diameters behind each pier centre.
PROBE_BEHIND_D = 2.0
#: Upstream turbulence probes: this many diameters ahead of the first pier, and at the inlet.
PROBE_AHEAD_D = 3.0


@dataclass(frozen=True)
class Setup:
    """The URANS set-up's physical choices (see `docs`: the defaults and why).

    `intensity` and `viscosity_ratio` (ν_t/ν) fix the inlet k = 1.5 (I U)² and ω = k/(r ν);
    `decay_control` holds k, ω at the inlet values in the free stream (k-ω SST's
    decayControl, Spalart & Rumsey 2007), so the pier sees the inlet turbulence instead of its
    decay; `legacy_inlet` is the earlier mixing-length inlet (ℓ = 0.07 D, ν_t/ν ≈ 5600 at
    U = 1.2 m/s), kept to reproduce the stored references made with it. `wall_function`:
    the ν_t wall function of the piers. `potential_start`: start from potentialFoam's
    (symmetric) potential flow rather than the uniform inflow, whose impulsive start diverges
    at a realistic inlet ν_t.
    """

    intensity: float = 0.05
    viscosity_ratio: float = 10.0
    decay_control: bool = True
    legacy_inlet: bool = False
    wall_function: str = "nutkWallFunction"
    potential_start: bool = True
    #: quad layers on the pier walls: (first cell height m, growth ratio, total thickness m);
    #: for D = 2 m at 0.9-1.5 m/s the first cell's centre sits at y+ ≈ 100-200
    boundary_layer: tuple[float, float, float] | None = (0.004, 1.2, 0.08)

    @property
    def boundary_layer_dict(self) -> dict | None:
        if not self.boundary_layer:
            return None
        return dict(zip(("first", "ratio", "thickness"), map(float, self.boundary_layer),
                        strict=True))

    def inlet(self, domain: Domain, nu: float) -> tuple[float, float]:
        """Inlet (k, ω)."""
        if self.legacy_inlet:
            return inlet_turbulence(domain)
        k = 1.5 * (self.intensity * float(domain.inlet_speed)) ** 2
        return k, k / (self.viscosity_ratio * float(nu))

    def describe(self, domain: Domain, nu: float) -> dict:
        k, w = self.inlet(domain, nu)
        return {"intensity": INLET_INTENSITY if self.legacy_inlet else self.intensity,
                "viscosity_ratio": k / (w * nu), "k": k, "omega": w,
                "rule": ("k = 1.5 (I U)^2, omega = sqrt(k)/(Cmu^0.25 l), l = 0.07 D"
                         if self.legacy_inlet else "k = 1.5 (I U)^2, omega = k/(r nu)"),
                "decay_control": self.decay_control, "wall_function": self.wall_function,
                "start": ("potentialFoam potential flow" if self.potential_start
                          else "uniform inflow"),
                "boundary_layer": self.boundary_layer_dict}


#: The set-up of the stored references before the set-up study (`docs`): mixing-length inlet,
#: free decay.
LEGACY = Setup(legacy_inlet=True, decay_control=False, potential_start=False,
               boundary_layer=None)


def force_coefficients(force: np.ndarray, u_ref: float, d: float, span: float,
                       rho: float = 1.0) -> np.ndarray:
    """(Cd, Cl) = (Fx, Fy) / (½ ρ U² D s): `force` (…, ≥2) in N (kinematic: ρ = 1), D the
    pier diameter, s the span the force acts on (the 2D slab's thickness)."""
    q = 0.5 * rho * float(u_ref) ** 2 * float(d) * float(span)
    return np.asarray(force, dtype=float)[..., :2] / q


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


def upstream_points(domain: Domain, thickness: float) -> list[list[float]]:
    """Just behind the inlet and `PROBE_AHEAD_D` diameters ahead of the first pier."""
    first = min(domain.piers, key=lambda p: p.x)
    return [[0.5, first.y, 0.5 * thickness],
            [first.x - PROBE_AHEAD_D * first.d, first.y, 0.5 * thickness]]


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
        "forces1": {"type": "forces", "libs": ['"libforces.so"'], "writeControl": "timeStep",
                    "writeInterval": 1, "patches": ["piers"], "rho": "rhoInf", "rhoInf": 1.0,
                    "CofR": [0, 0, 0]},
        "upstream1": {"type": "probes", "libs": ['"libsampling.so"'],
                      "writeControl": "timeStep", "writeInterval": 10,
                      "fields": ["k", "omega", "nut"],
                      "probeLocations": upstream_points(domain, thickness)},
        "yPlus1": {"type": "yPlus", "libs": ['"libfieldFunctionObjects.so"'],
                   "writeControl": "writeTime"},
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
                       "div((nuEff*dev2(T(grad(U)))))": "Gauss linear",
                       "div(div(phi,U))": "Gauss linear"},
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
            '"(U|k|omega)Final"': {**smooth, "relTol": 0},
            "Phi": {"solver": "GAMG", "smoother": "GaussSeidel", "tolerance": 1e-6,
                    "relTol": 0.01}},
        "PIMPLE": {"nOuterCorrectors": 1, "nCorrectors": 2, "nNonOrthogonalCorrectors": 1},
        "potentialFlow": {"nNonOrthogonalCorrectors": 3}})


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


def whole_periods(crossings: np.ndarray, periods: int) -> tuple[float, float, int] | None:
    """The averaging window: the last `periods` whole periods between up-crossings
    (t_s, t_e, n), or None with fewer than `periods` + 1 crossings."""
    tc = np.asarray(crossings, dtype=float)
    if periods < 1 or len(tc) < periods + 1:
        return None
    return float(tc[-periods - 1]), float(tc[-1]), int(periods)


def _forces(case_dir: Path, domain: Domain, thickness: float):
    """Time and (Cd, Cl) of all piers from the `forces` output (`force_coefficients`)."""
    def parse(sub: Path):
        path = sub / "force.dat"
        rows = []
        for line in path.read_text().splitlines():
            if line.startswith("#") or not line.strip():
                continue
            rows.append([float(x) for x in line.replace("(", " ").replace(")", " ").split()])
        a = np.array(rows)
        return a[:, 0], a[:, 1:4]          # total force (x, y, z)

    t, f = _series(case_dir / "postProcessing" / "forces1", parse)
    d = max(p.d for p in domain.piers)
    return t, force_coefficients(f, domain.inlet_speed, d, thickness)


def _upstream(case_dir: Path, nu: float) -> dict:
    """Last k, ω, ν_t/ν and intensity at the upstream probes (inlet, ahead of the pier)."""
    out = {}
    for name in ("k", "omega", "nut"):
        f = None
        for sub in sorted((case_dir / "postProcessing" / "upstream1").iterdir(),
                          key=lambda p: float(p.name)):
            if (sub / name).is_file():
                f = sub / name
        rows = [ln.split() for ln in f.read_text().splitlines()
                if ln.strip() and not ln.startswith("#")]
        out[name] = [float(x) for x in rows[-1][1:]]
    return {"where": ["0.5 m behind the inlet", f"{PROBE_AHEAD_D:g} D ahead of the first pier"],
            "k": out["k"], "omega": out["omega"],
            "viscosity_ratio": [v / nu for v in out["nut"]]}


def _y_plus(case_dir: Path) -> dict | None:
    """min / max / mean y+ on the piers at the last write (yPlus function object)."""
    root = case_dir / "postProcessing" / "yPlus1"
    if not root.is_dir():
        return None
    last = None
    for sub in sorted(root.iterdir(), key=lambda p: float(p.name)):
        for line in (sub / "yPlus.dat").read_text().splitlines():
            parts = line.split()
            if len(parts) >= 5 and parts[1] == "piers":
                last = [float(x) for x in parts[2:5]]
    return None if last is None else {"min": last[0], "max": last[1], "mean": last[2]}


def shedding_statistics(crossings, t_force, coeffs, t_s, t_e, d, u) -> dict:
    """Strouhal number (from the up-crossings in [t_s, t_e]) and the force coefficients'
    statistics over [t_s, t_e] (whole periods). The lift amplitude (half its range) per
    period between up-crossings, meaned over the window's first and last quarter of periods
    (at least one each): 2D URANS shedding is modulated from period to period (single pier:
    0.57–1.12 over 20 periods), so one period against another says little about a decay."""
    tc = np.asarray(crossings, dtype=float)
    tc = tc[(tc >= t_s - 1e-9) & (tc <= t_e + 1e-9)]
    n = len(tc) - 1
    p = (tc[-1] - tc[0]) / n if n >= 1 else None
    m = (t_force >= t_s) & (t_force <= t_e)
    tw, cd, cl = t_force[m], coeffs[m, 0], coeffs[m, 1]
    # time-weighted means (the step adapts to the Courant number)
    cd_mean = float(np.trapezoid(cd, tw) / (tw[-1] - tw[0])) if len(tw) > 1 else float("nan")
    cl_mean = float(np.trapezoid(cl, tw) / (tw[-1] - tw[0])) if len(tw) > 1 else float("nan")
    out = {"strouhal": d / (p * u) if p else None, "period": p,
           "cd_mean": cd_mean,
           "cl_rms": float(np.sqrt(np.trapezoid((cl - cl_mean) ** 2, tw) / (tw[-1] - tw[0])))
           if len(tw) > 1 else float("nan"),
           "cl_amplitude_first_period": None, "cl_amplitude_last_period": None}
    if p:
        first, last = tw < t_s + p, tw > t_e - p
        if first.any() and last.any():
            out["cl_amplitude_first_period"] = float(np.ptp(cl[first]) / 2)
            out["cl_amplitude_last_period"] = float(np.ptp(cl[last]) / 2)
    periods = ((tw >= a) & (tw < b) for a, b in itertools.pairwise(tc))
    amps = [float(np.ptp(cl[m]) / 2) for m in periods if m.any()]
    q = max(1, len(amps) // 4)
    out["cl_amplitude_first_quarter"] = float(np.mean(amps[:q])) if amps else None
    out["cl_amplitude_last_quarter"] = float(np.mean(amps[-q:])) if amps else None
    return out


def run_urans(domain: Domain, case_dir, mesh_size: float, near_size: float | None = None,
              transient: float = TRANSIENT, periods: int = PERIODS, max_co: float = MAX_CO,
              nu: float = 1.0e-6, progress=None, timeout: float | None = None,
              setup: Setup = Setup(), max_extensions: int = 2) -> FlowField:
    """Run the time-averaged URANS reference (see the module docstring) in `case_dir`.

    Returns the mean velocity over `periods` whole shedding periods as a FlowField; its
    metadata has the solver, set-up, mesh, time steps, averaging window, periods, Strouhal
    number, force coefficients, y+, upstream turbulence, the last step's residuals, timings
    and the two half-windows' means (``halves``: velocity arrays, for the caller). When the
    averaging run ends with fewer whole periods than asked (the period grew), it is extended
    up to `max_extensions` times.
    """
    if not openfoam_available() or domain.height is not None:
        raise UserError("openfoam: run_urans needs Debian's openfoam package and a 2D domain")
    if not (transient > 0 and int(periods) >= 1 and max_co > 0):
        raise UserError(f"openfoam: transient ({transient}), periods ({periods}) and max_co "
                        f"({max_co}) must be positive")
    domain.validate()
    periods = int(periods)
    say = progress or (lambda msg: None)
    case_dir = Path(case_dir)
    fresh_case_dir(case_dir)
    t_start = time.perf_counter()
    k_in, omega_in = setup.inlet(domain, nu)
    coeffs = ({"decayControl": True, "kInf": k_in, "omegaInf": omega_in}
              if setup.decay_control else None)
    write_case(case_dir, domain, "kOmegaSST", 1, 0, 1, float(nu), inlet=(k_in, omega_in),
               ras_coeffs=coeffs, nut_wall=setup.wall_function)
    _transient_dicts(case_dir)
    say("meshing")
    mesh = build_foam_mesh(domain, case_dir, mesh_size, near_size,
                           boundary_layer=setup.boundary_layer_dict)
    thickness = mesh["thickness"]
    _control(case_dir, domain, transient, max_co, thickness)
    t0 = time.perf_counter()
    if setup.potential_start:
        say("potentialFoam: the initial field")
        run_utility(["potentialFoam", "-writep"], case_dir, "potentialFoam", timeout)
    say(f"pimpleFoam: {mesh['cells']} cells, transient {transient:g} s")
    logs = [run_utility(["pimpleFoam"], case_dir, "pimpleFoam.transient", timeout)]
    seconds = {"mesh": mesh["seconds"], "transient": time.perf_counter() - t0}
    d = max(p.d for p in domain.piers)
    u = float(domain.inlet_speed)
    sig = read_signals(case_dir)
    probe = shedding_probe(sig, transient / 2)
    tc = up_crossings(sig["t_probes"], sig["probes"][:, probe, 1], transient / 2)
    # without shedding (fewer than 3 up-crossings) the window is `periods` times the period
    # a Strouhal number of 0.3 would give, and no Strouhal number is reported
    p1 = float(np.diff(tc).mean()) if len(tc) >= 3 else d / (0.3 * u)
    t_end = transient + (periods + 1.25) * p1
    t0 = time.perf_counter()
    for attempt in range(int(max_extensions) + 1):
        _control(case_dir, domain, t_end, max_co, thickness, avg_start=transient,
                 write_interval=p1 / WRITES_PER_PERIOD)
        say(f"pimpleFoam: averaging to t = {t_end:.2f} s (period {p1:.2f} s)")
        logs.append(run_utility(["pimpleFoam"], case_dir,
                                "pimpleFoam.average" + (f".{attempt}" if attempt else ""),
                                timeout))
        sig = read_signals(case_dir)
        tc = up_crossings(sig["t_probes"], sig["probes"][:, probe, 1], transient)
        if len(tc) >= periods + 1 or len(tc) < 3:
            break
        p_now = float(np.diff(tc).mean())
        t_end = t_end + (periods + 1 - len(tc) + 0.5) * p_now
    seconds["average"] = time.perf_counter() - t0
    written = [t for t in _times(case_dir) if t > transient + 1e-9]
    if not written:
        raise UserError(f"pimpleFoam wrote no mean field in {case_dir}")

    def snap(t):
        return min(written, key=lambda w: abs(w - t))

    window = whole_periods(tc, periods)
    if window is None and len(tc) >= 3:
        window = whole_periods(tc, len(tc) - 1)
    shedding = window is not None
    if shedding:
        t_s, t_e = snap(window[0]), snap(window[1])
        n_periods = window[2]
    else:
        t_s, t_e, n_periods = transient, written[-1], 0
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
    t_f, cf = _forces(case_dir, domain, thickness)
    stats = shedding_statistics(tc, t_f, cf, window[0] if shedding else t_s,
                                window[1] if shedding else t_e, d, u)
    # forceCoeffs' own Cd over the same window (a check of the normalisation)
    m = (sig["t_coeffs"] >= t_s) & (sig["t_coeffs"] <= t_e)
    text = "".join(lg.read_text(errors="replace") for lg in logs)
    info = parse_log(logs[-1].read_text(errors="replace"))
    p2 = stats["period"] if shedding else p1
    flow.metadata.update({
        "solver": "pimpleFoam", "kind": "URANS, time mean over whole shedding periods",
        "turbulence": "kOmegaSST", "openfoam_version": openfoam_version(),
        "openfoam_build": info["build"], "cells": mesh["cells"], "mesh_size": mesh_size,
        "near_size": near_size, "thickness": thickness, "nu": float(nu),
        "reynolds": u * d / float(nu),
        "setup": setup.describe(domain, nu),
        "inlet_intensity": setup.intensity if not setup.legacy_inlet else INLET_INTENSITY,
        "inlet_k": k_in, "inlet_omega": omega_in,
        "inlet_length_scale": (INLET_LENGTH_FRACTION * d if setup.legacy_inlet
                               else k_in ** 0.5 / (0.09 ** 0.25 * omega_in)),
        "upstream_turbulence": _upstream(case_dir, nu), "y_plus": _y_plus(case_dir),
        "start": ("potentialFoam's potential flow at t = 0" if setup.potential_start
                  else "uniform inflow at t = 0"), "max_co": float(max_co),
        "schemes": "backward; linearUpwind (U), limitedLinear (k, omega); PIMPLE 1 outer, "
                   "2 pressure correctors",
        "time_steps": text.count("\nTime = "), "transient_end": transient,
        "averaging_window": [t_s, t_e],
        "averaging_window_crossings": list(window[:2]) if shedding else None,
        "period_transient": p1, "period": p2,
        "averaged_periods": (t_e - t_s) / p2, "periods_asked": periods,
        "whole_periods_averaged": n_periods, "whole_periods": shedding,
        "strouhal": stats["strouhal"] if shedding else None,
        "strouhal_signal": f"transverse velocity at probe {probe} ({PROBE_BEHIND_D:g} D behind "
                           f"pier {probe + 1})",
        "force_normalisation": {"rho": 1.0, "u_ref": u, "d": d, "span": thickness,
                                "formula": "C = F / (0.5 rho U^2 D span), F from the forces "
                                           "function object (pressure + viscous)"},
        "cd_mean": stats["cd_mean"], "cl_rms": stats["cl_rms"],
        "cd_mean_forceCoeffs": float(sig["cd"][m].mean()) if m.any() else None,
        "cl_amplitude_first_period": stats["cl_amplitude_first_period"],
        "cl_amplitude_last_period": stats["cl_amplitude_last_period"],
        "cl_amplitude_first_quarter": stats["cl_amplitude_first_quarter"],
        "cl_amplitude_last_quarter": stats["cl_amplitude_last_quarter"],
        "final_residuals": info["final_residuals"], "literature": LITERATURE,
        "seconds": {**seconds, "wall": time.perf_counter() - t_start,
                    "cpu_pimpleFoam": sum(_cpu_seconds(lg) for lg in logs)},
        "case_dir": str(case_dir),
    })
    flow.metadata["halves"] = (mean_over(t_s, t_mid), mean_over(t_mid, t_e))
    return flow
