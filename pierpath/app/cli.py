"""`pierpath`: the command line, a thin layer over the same library calls the workflow runs.

    pierpath mesh     pier domain -> gmsh mesh (.msh + .vtu)
    pierpath flow     pier domain -> flow field (.vtu: vector U in m/s), builtin or OpenFOAM
    pierpath gridmap  flow field or CFD export -> planning grid (.npz or .csv)
    pierpath plan     grid map -> a planned path (JSON with --json)

A mistake in the input ends with one line on stderr and exit status 1; nothing is written.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys

from cfd.exports import FORMATS
from pierpath import __version__
from pierpath.app.settings import FLOW_DEFAULTS, GA_DEFAULTS, GRIDMAP_DEFAULTS, SCENARIO_DEFAULTS
from pierpath.ground.errors import UserError
from planning import registry


def _floats(text: str, n: tuple[int, ...], what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be comma-separated numbers, got {text!r}")
    if len(values) not in n:
        raise argparse.ArgumentTypeError(
            f"{what} takes {' or '.join(map(str, n))} numbers, got {text!r}")
    return values


def _cell(text: str) -> tuple[int, ...]:
    values = _floats(text, (2, 3), "a cell")
    if any(not math.isfinite(v) or v != int(v) for v in values):
        raise argparse.ArgumentTypeError(f"a cell is integer grid coordinates X,Y[,Z], got {text!r}")
    return tuple(int(v) for v in values)


def _pier(text: str):
    return _floats(text, (3,), "--pier (X,Y,D in metres)")


def _domain(text: str):
    return _floats(text, (2, 3), "--domain (LENGTH,WIDTH[,HEIGHT] in metres)")


def _window(text: str):
    return _floats(text, (4, 6), "--window (X0,Y0,X1,Y1, or X0,Y0,Z0,X1,Y1,Z1 in 3D, metres)")


def _add_domain_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("pier domain (metres; origin at the inlet's lower corner, "
                             "inflow along +x)")
    g.add_argument("--layout", choices=("single", "tandem", "four"),
                   help="one of the paper's layouts (D = 2 m, Lu = 15D, L = 3D, Ld = 46D, "
                        "W = 30D) instead of --domain/--pier")
    g.add_argument("--domain", type=_domain, metavar="LENGTH,WIDTH[,HEIGHT]",
                   help="channel size; a HEIGHT makes the domain 3D")
    g.add_argument("--pier", type=_pier, action="append", metavar="X,Y,D",
                   help="a pier centre and diameter (repeat for several piers)")
    g.add_argument("--inlet", type=float, default=FLOW_DEFAULTS["inlet_speed"], metavar="U",
                   help="inlet speed in m/s (default %(default)s, the paper's)")
    g.add_argument("--height", type=float, metavar="Z",
                   help="domain height in metres with --layout (3D; the paper's is 5D = 10 m)")
    g.add_argument("--mesh-size", type=float, default=FLOW_DEFAULTS["mesh_size"], metavar="H",
                   help="mesh size away from the piers in metres (default %(default)s)")
    g.add_argument("--near-size", type=float, metavar="H",
                   help="mesh size at the pier walls in metres (default D/20)")


def _domain_from(args):
    from cfd import geometry

    if args.layout:
        if args.domain or args.pier:
            raise UserError("give either --layout or --domain with --pier, not both")
        return geometry.LAYOUTS[args.layout](inlet_speed=args.inlet, height=args.height)
    if not args.domain or not args.pier:
        raise UserError("the pier domain needs --domain LENGTH,WIDTH[,HEIGHT] and at least one "
                        "--pier X,Y,D (or --layout single|tandem|four)")
    height = args.domain[2] if len(args.domain) == 3 else args.height
    return geometry.custom_piers(args.domain[0], args.domain[1], args.pier,
                                 inlet_speed=args.inlet, height=height)


def cmd_mesh(args) -> int:
    from cfd.mesh import mesh_domain

    domain = _domain_from(args)
    if args.layers is not None and domain.height is None:
        raise UserError("--layers meshes the height of a 3D domain: give --height (or a "
                        "third --domain value) too")
    vtu = args.output.with_suffix(".vtu") if str(args.output).endswith(".msh") else None
    info = mesh_domain(domain, args.mesh_size, near_size=args.near_size, msh_path=args.output,
                       vtu_path=vtu, layers=args.layers)
    print(f"{args.output}: {info.n_cells} cells, {info.n_nodes} nodes")
    return 0


def cmd_flow(args) -> int:
    from cfd.artifact import write_flow

    if not str(args.output).endswith(".vtu"):
        raise UserError(f"{args.output}: the flow field is written as .vtu")
    domain = _domain_from(args)
    if args.solver == "builtin":
        from cfd.builtin import CALIBRATED_WAKE, WakeParams, solve_builtin

        wake = {"calibrated": CALIBRATED_WAKE, "law": WakeParams(), "none": None}[args.wake]
        flow = solve_builtin(domain, mesh_size=args.mesh_size, near_size=args.near_size,
                             wake=wake, profile=args.profile)
    else:
        import tempfile

        from cfd.openfoam import run_openfoam

        with tempfile.TemporaryDirectory(prefix="pierpath-openfoam-") as scratch:
            flow = run_openfoam(domain, args.case or scratch, args.mesh_size,
                                near_size=args.near_size, turbulence=args.turbulence,
                                iterations=args.iterations, average_last=args.average_last,
                                threads=args.threads)
    write_flow(args.output, flow)
    speed = flow.speed
    print(f"{args.output}: {len(speed)} samples, peak speed {speed.max():.3f} m/s "
          f"({args.solver})")
    return 0


def cmd_gridmap(args) -> int:
    from cfd.artifact import read_flow
    from cfd.exports import read_export
    from cfd.resample import flow_to_gridmap

    if args.n < 1 or args.m < 1:
        raise UserError(f"--n and --m must be at least 1, got n = {args.n}, m = {args.m}")
    suffix = args.output.suffix.lower()
    if suffix not in (".npz", ".csv"):
        raise UserError(f"{args.output}: a grid map is written as .npz or .csv")
    if args.format == "auto" and args.field.suffix.lower() == ".vtu":
        try:
            flow = read_flow(args.field)
        except UserError:
            flow = read_export(args.field, "auto")
    else:
        flow = read_export(args.field, args.format)
    gridmap = flow_to_gridmap(flow, args.window, args.n, m=args.m, piers=args.pier,
                              inflate=args.inflate, near=args.near, k=args.k,
                              file=str(args.field))
    gridmap.save(args.output)
    print(f"{args.output}: {'×'.join(map(str, gridmap.shape))} cells, "
          f"{int(gridmap.obstacle.sum())} obstacles")
    return 0


def cmd_plan(args) -> int:
    from pierpath.ground.gridmap import load_gridmap
    from pierpath.ground.seeding import rng_for
    from planning.checks import check_task

    gridmap = load_gridmap(args.map)
    check_task(args.vmax, flow_map=gridmap, name="--vmax", where=f"{args.map}: ")
    if args.algorithm is None:
        args.algorithm = "tsp-gam+gam" if args.via else "gam"
    planner = registry.get(args.algorithm)
    common = {"vmax": args.vmax, "threshold_deg": args.threshold,
              "weights": (args.w_length, args.w_smoothness)}
    if args.via:
        if args.goal is not None:
            raise UserError("a tour is --start X,Y with --via X,Y …; it has no --goal")
        if not planner.tours:
            raise UserError(f"--algorithm {args.algorithm} plans one leg; for a tour use one of "
                            f"{', '.join(registry.names(tours=True))}")
        targets = (tuple(args.start),) + tuple(tuple(v) for v in args.via)
        task = registry.Task(targets=targets, **common)
    else:
        if args.goal is None:
            raise UserError("plan needs --goal X,Y (or --via X,Y for a multi-target tour)")
        if planner.kind == "tour":
            raise UserError(f"--algorithm {args.algorithm} plans a tour: give the targets "
                            f"with --via X,Y")
        task = registry.Task(start=gridmap.check_cell(args.start, "start"),
                             goal=gridmap.check_cell(args.goal, "goal"), **common)
    record = {"algorithm": args.algorithm, "seed": args.seed,
              **registry.plan(args.algorithm, gridmap, task, _ga_params(args),
                              lambda *tag: rng_for(args.seed, args.algorithm, *tag))}
    if args.json:
        sys.stdout.write(json.dumps(record, indent=2, sort_keys=True) + "\n")
    else:
        print(_summary(record))
    return 0


def _ga_params(args):
    from planning.algorithms import GAParams

    return GAParams(population=args.population, iterations=args.iterations, pc=args.pc,
                    pm=args.pm)


def _summary(record: dict) -> str:
    lines = [f"{record['algorithm']}: {'feasible' if record['feasible'] else 'NOT feasible'}"]
    if record.get("order") is not None:
        lines.append("  order      " + " → ".join(f"P{i + 1}" for i in record["order"]))
    if record.get("path"):
        lines.append(f"  length     {record['length_m']:.2f} m over {len(record['path'])} cells, "
                     f"{record['inflections']} inflection points")
    if record.get("converged_iteration") is not None:
        lines.append(f"  converged  at iteration {record['converged_iteration']}")
    if record.get("travel_time_s") is not None:
        lines.append(f"  travel     {record['travel_time_s']:.1f} s in the current, "
                     f"{len(record.get('infeasible_segments') or [])} infeasible segments")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pierpath",
        description="Plan an underwater vehicle's path through the current around bridge "
                    "piers: CFD flow field -> planning grid -> genetic algorithm with "
                    "migration (GAM). Units: metres, m/s, degrees.")
    parser.add_argument("--version", action="version", version=f"pierpath {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="progress lines on stderr")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    import pathlib

    p = sub.add_parser("mesh", help="mesh a pier domain with gmsh (.msh, plus .vtu beside it)",
                       description="Mesh a pier domain with gmsh: triangles refined near the "
                                   "piers (prisms in 3D), named boundaries inlet, outlet, "
                                   "sides, piers.")
    _add_domain_options(p)
    p.add_argument("--layers", type=int, metavar="K", help="layers over the height (3D)")
    p.add_argument("-o", "--output", type=pathlib.Path, required=True, metavar="MESH.msh",
                   help="the gmsh mesh (msh 4.1); a .vtu copy is written beside it")
    p.set_defaults(func=cmd_mesh)

    p = sub.add_parser("flow", help="compute the current around the piers (.vtu)",
                       description="Compute the flow field around the piers and write the "
                                   "canonical flow artifact (.vtu, vector U in m/s).")
    p.add_argument("--solver", choices=("builtin", "openfoam"), default="builtin",
                   help="builtin: finite-volume potential flow + wake (seconds, pip only); "
                        "openfoam: simpleFoam RANS k-omega SST (needs Debian's openfoam)")
    _add_domain_options(p)
    p.add_argument("--profile", choices=("uniform", "inverse-c"), default=FLOW_DEFAULTS["profile"],
                   help="vertical inlet profile in 3D (inverse-c: fastest at mid-depth)")
    p.add_argument("--wake", choices=("calibrated", "law", "none"), default="calibrated",
                   help="builtin: wake constants fitted to OpenFOAM on tandem piers (default), "
                        "the textbook plane-wake law, or none (potential flow only)")
    p.add_argument("--turbulence", choices=("kOmegaSST", "kOmega"),
                   default=FLOW_DEFAULTS["turbulence"],
                   help="openfoam: turbulence model (default %(default)s)")
    p.add_argument("--iterations", type=int, default=FLOW_DEFAULTS["iterations"],
                   help="openfoam: SIMPLE iterations (default %(default)s)")
    p.add_argument("--average-last", type=int, default=FLOW_DEFAULTS["average_last"], metavar="N",
                   help="openfoam: average the last N iterations when the residuals plateau "
                        "(default %(default)s)")
    p.add_argument("--threads", type=int, default=FLOW_DEFAULTS["threads"],
                   help="openfoam: MPI ranks (default %(default)s)")
    p.add_argument("--case", metavar="DIR", help="openfoam: case directory (kept)")
    p.add_argument("-o", "--output", type=pathlib.Path, required=True, metavar="FIELD.vtu",
                   help="the flow artifact: VTK unstructured grid with U (m/s) and speed")
    p.set_defaults(func=cmd_flow)

    p = sub.add_parser("gridmap", help="resample a flow field onto the planning grid",
                       description="Resample a flow field (our .vtu or a Fluent / CFD-Post / "
                                   "ParaView / VTK / OpenFOAM export) onto an n×n planning "
                                   "grid; piers inflated to obstacle cells.")
    p.add_argument("field", type=pathlib.Path, metavar="FIELD",
                   help="the flow field file (or OpenFOAM case directory)")
    p.add_argument("--window", type=_window, required=True, metavar="X0,Y0,X1,Y1",
                   help="planning window in metres: X0,Y0,X1,Y1 (2D) or X0,Y0,Z0,X1,Y1,Z1 (3D)")
    p.add_argument("--n", type=int, required=True, help="cells along x (square cells)")
    p.add_argument("--m", type=int, default=GRIDMAP_DEFAULTS["m"],
                   help="m×m sub-samples per cell near the piers; a cell keeps its strongest "
                        "(default %(default)s)")
    p.add_argument("--k", type=int, help="layers in depth (3D)")
    p.add_argument("--near", type=float, help="distance from a pier wall (m) within which "
                                              "cells are sub-sampled")
    p.add_argument("--pier", type=_pier, action="append", metavar="X,Y,D",
                   help="piers to inflate (default: those recorded in the field)")
    p.add_argument("--inflate", type=float, default=GRIDMAP_DEFAULTS["inflate"], metavar="R",
                   help="margin added to each pier radius, metres (default %(default)s)")
    p.add_argument("--format", default=FLOW_DEFAULTS["format"],
                   choices=FORMATS,
                   help="the field's format (default: detected from the content)")
    p.add_argument("-o", "--output", type=pathlib.Path, required=True, metavar="MAP.npz|MAP.csv",
                   help="the grid map; CSV columns ix,iy,x,y,u,v,speed,obstacle (x, y: cell "
                        "centre in m; u, v, speed in m/s)")
    p.set_defaults(func=cmd_gridmap)

    p = sub.add_parser("plan", help="plan a path (or a multi-target tour) on a grid map",
                       description="Plan a path on a grid map (.txt, .npz or .csv) with one of "
                                   "the paper's planners or an exact reference.")
    p.add_argument("map", type=pathlib.Path, metavar="MAP",
                   help="grid map: text (.txt, top row first, '.'/'0' free, '#'/'1' obstacle), "
                        ".npz or .csv from `pierpath gridmap`")
    p.add_argument("--start", type=_cell, required=True, metavar="X,Y",
                   help="start cell, 1-based grid coordinates")
    p.add_argument("--goal", type=_cell, metavar="X,Y", help="goal cell")
    p.add_argument("--via", type=_cell, action="append", metavar="X,Y",
                   help="a target of a multi-target tour from --start (repeat)")
    p.add_argument("--algorithm", choices=registry.names(),
                   help="planner (default gam, or tsp-gam+gam with --via); exact = shortest "
                        "path, exact-fitness = minimum E, exact-time = fastest in the current")
    p.add_argument("--seed", type=int, default=0,
                   help="random seed (default 0); the generator is seeded from (SEED, algorithm"
                        "[, sub-task]) like the workflow's (scenario, algorithm, trial)")
    p.add_argument("--vmax", type=float, metavar="V",
                   help="vehicle speed in m/s: applies the paper's flow rule (map with flow)")
    p.add_argument("--threshold", type=float, default=SCENARIO_DEFAULTS["threshold_deg"],
                   metavar="DEG",
                   help="flow rule angle between move and current, degrees (default %(default)s)")
    p.add_argument("--population", type=int, default=GA_DEFAULTS["population"],
                   help="GA population (default %(default)s)")
    p.add_argument("--iterations", type=int, default=GA_DEFAULTS["iterations"],
                   help="GA iterations (default %(default)s)")
    p.add_argument("--pc", type=float, default=GA_DEFAULTS["pc"],
                   help="crossover probability (default %(default)s)")
    p.add_argument("--pm", type=float, default=GA_DEFAULTS["pm"],
                   help="mutation probability (default %(default)s)")
    weights = SCENARIO_DEFAULTS["weights"]
    p.add_argument("--w-length", type=float, default=weights["length"],
                   help="ω1 of Eq. 5 (default %(default)s)")
    p.add_argument("--w-smoothness", type=float, default=weights["smoothness"],
                   help="ω2 of Eq. 5 (default %(default)s)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_plan)
    return parser


def quiet_vtk() -> None:
    """VTK reports a bad file on stderr itself, many lines at a time; our readers turn the
    failure into one line, so its own messages (and pyvista's echo of them) are switched off."""
    import warnings

    logging.getLogger("pyvista").setLevel(logging.CRITICAL)
    warnings.filterwarnings("ignore", message=r"The VTK reader .* raised an error")
    try:
        from vtkmodules.vtkCommonCore import vtkLogger, vtkObject
    except ImportError:
        return
    vtkObject.GlobalWarningDisplayOff()
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="pierpath: %(message)s")
    quiet_vtk()
    try:
        return args.func(args)
    except UserError as error:
        sys.stderr.write(f"pierpath: error: {error}\n")
        return 1


if __name__ == "__main__":
    sys.exit(main())
