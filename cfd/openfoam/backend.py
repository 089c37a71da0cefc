"""Running the OpenFOAM backend end to end: case, mesh, simpleFoam, the FlowField."""

from __future__ import annotations

import time
from pathlib import Path

from cfd.artifact import FlowField
from cfd.geometry import Domain
from cfd.openfoam.case import (
    INLET_INTENSITY,
    INLET_LENGTH_FRACTION,
    RESIDUAL_TARGETS,
    TURBULENCE_MODELS,
    build_foam_mesh,
    fresh_case_dir,
    inlet_turbulence,
    write_case,
)
from cfd.openfoam.environment import openfoam_available, openfoam_version, run_utility
from cfd.openfoam.results import mass_balance, parse_log, to_flowfield
from pierpath.ground.errors import UserError


def run_openfoam(domain: Domain, case_dir, mesh_size: float, near_size: float | None = None,
                 turbulence: str = "kOmegaSST", iterations: int = 2000, average_last: int = 200,
                 threads: int = 1, nu: float = 1.0e-6, progress=None,
                 timeout: float | None = None, setup=None) -> FlowField:
    """Mesh `domain`, run simpleFoam in `case_dir` and return the (averaged) velocity field.

    `progress`, if given, is called with a short status string at each stage. `setup`: a
    `cfd.openfoam.urans.Setup` (inlet turbulence, decay control, wall layers) to run the
    steady case exactly as the URANS reference (default: the backend's own inlet, no layers).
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
    fresh_case_dir(case_dir)
    timings: dict[str, float] = {}

    kw, layers = {}, None
    if setup is not None:
        k_s, w_s = setup.inlet(domain, nu)
        kw = {"inlet": (k_s, w_s), "nut_wall": setup.wall_function,
              "ras_coeffs": ({"decayControl": True, "kInf": k_s, "omegaInf": w_s}
                             if setup.decay_control else None)}
        layers = setup.boundary_layer_dict
    write_case(case_dir, domain, turbulence, int(iterations), int(average_last), int(threads),
               float(nu), **kw)
    say("meshing")
    mesh_info = build_foam_mesh(domain, case_dir, mesh_size, near_size, boundary_layer=layers)
    timings["mesh"] = mesh_info["seconds"]

    say(f"simpleFoam: {mesh_info['cells']} cells, {iterations} iterations, {threads} thread(s)")
    t0 = time.perf_counter()
    if threads > 1:
        run_utility(["decomposePar", "-force"], case_dir, "decomposePar")
        logfile = run_utility(["mpirun", "--allow-run-as-root", "--oversubscribe", "-np",
                               str(int(threads)), "simpleFoam", "-parallel"], case_dir,
                              "simpleFoam", timeout)
        run_utility(["reconstructPar", "-latestTime"], case_dir, "reconstructPar")
    else:
        logfile = run_utility(["simpleFoam"], case_dir, "simpleFoam", timeout)
    timings["simpleFoam"] = time.perf_counter() - t0
    info = parse_log(logfile.read_text(errors="replace"))
    if info["diverged"]:
        raise UserError(f"simpleFoam diverged (NaN residuals) in {case_dir}: see {logfile}")

    say("converting")
    t0 = time.perf_counter()
    flow = to_flowfield(case_dir, domain, use_mean=not info["converged"] and average_last > 0)
    timings["conversion"] = time.perf_counter() - t0
    k_in, omega_in = kw["inlet"] if kw else inlet_turbulence(domain)
    flow.metadata.update({
        "solver": "simpleFoam", "turbulence": turbulence, "openfoam_version": openfoam_version(),
        "openfoam_build": info["build"], "cells": mesh_info["cells"], "mesh_size": mesh_size,
        "near_size": near_size, "thickness": mesh_info["thickness"],
        "layers": mesh_info["layers"], "iterations": int(iterations),
        "iterations_run": info["iterations_run"], "converged": info["converged"],
        "final_residuals": info["final_residuals"],
        "residual_targets": {k.strip('"'): v for k, v in RESIDUAL_TARGETS.items()},
        "average_last": int(average_last), "threads": int(threads), "nu": float(nu),
        "inlet_k": k_in, "inlet_omega": omega_in,
        "inlet_intensity": INLET_INTENSITY,
        "inlet_length_scale": INLET_LENGTH_FRACTION * max(p.d for p in domain.piers),
        "seconds": timings, "case_dir": str(case_dir),
        "setup": None if setup is None else setup.describe(domain, nu),
    })
    flow.metadata["mass_balance"] = mass_balance(case_dir)
    return flow
