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

Modules, by job: `environment` (finding the installation, its environment, running a
utility), `case` (the gmsh mesh extruded and converted, the dictionaries), `results` (log
parsing, reading the velocity, the mass balance), `backend` (`run_openfoam`, all in a row),
`urans` (`run_urans`: the time-averaged pimpleFoam run, the cross-check's reference; the
steady runs above do not converge at this Reynolds number). The URANS reference has its own
set-up (`urans.Setup`: inlet ν_t/ν = 10 held by decay control, quad wall layers for y+ in
the log layer, potentialFoam start); `run_openfoam(setup=...)` runs the steady case with it.
"""

from cfd.openfoam.backend import run_openfoam
from cfd.openfoam.case import (
    C_MU,
    CASE_MARKER,
    INLET_INTENSITY,
    INLET_LENGTH_FRACTION,
    PATCH_TYPES,
    RESIDUAL_TARGETS,
    TURBULENCE_MODELS,
    build_foam_mesh,
    inlet_turbulence,
)
from cfd.openfoam.environment import DEFAULT_SHARE, foam_env, openfoam_available, openfoam_version
from cfd.openfoam.results import parse_log, read_foam_case
from cfd.openfoam.urans import run_urans

__all__ = [
    "CASE_MARKER",
    "C_MU",
    "DEFAULT_SHARE",
    "INLET_INTENSITY",
    "INLET_LENGTH_FRACTION",
    "PATCH_TYPES",
    "RESIDUAL_TARGETS",
    "TURBULENCE_MODELS",
    "build_foam_mesh",
    "foam_env",
    "inlet_turbulence",
    "openfoam_available",
    "openfoam_version",
    "parse_log",
    "read_foam_case",
    "run_openfoam",
    "run_urans",
]
