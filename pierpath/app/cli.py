"""`pierpath`: the command line, a thin layer over the same library calls the workflow runs.

    pierpath mesh     pier domain -> gmsh mesh (.msh + .vtu)
    pierpath flow     pier domain -> flow field (.vtu: vector U in m/s), builtin or OpenFOAM
    pierpath gridmap  flow field or CFD export -> planning grid (.npz or .csv)
    pierpath plan     grid map -> a planned path (JSON with --json)
    pierpath fly      a planned path + another grid map -> flyable?, travel time, ground speeds

A mistake in the input ends with one line on stderr and exit status 1; nothing is written.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import os
import re
import signal
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

from cfd.exports import FORMATS
from pierpath import __version__
from pierpath.app.settings import FLOW_DEFAULTS, GA_DEFAULTS, GRIDMAP_DEFAULTS, SCENARIO_DEFAULTS
from pierpath.ground.errors import UserError
from planning import registry
from planning.gridgraph import CLEARANCES, RULES


class _Parser(argparse.ArgumentParser):
    """argparse with the README's promise: a mistake is one line on stderr and exit status 1
    (argparse itself prints the whole usage and exits 2)."""

    def error(self, message):
        self.exit(1, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def parse_args(self, args=None, namespace=None):
        """argparse's, but an unrecognized argument points to the help of its subcommand."""
        args, extras = self.parse_known_args(args, namespace)
        if extras:
            command = getattr(args, "command", None)
            where = f"{self.prog} {command}" if command else self.prog
            self.exit(1, f"{self.prog}: error: unrecognized arguments: {' '.join(extras)} "
                         f"(see {where} --help)\n")
        return args


#: A value that starts like a negative number (``-1,1``, ``-.5``, ``-inf``): argparse would
#: read it as an option; `_join_negative_values` glues it to the option before it.
_NEGATIVE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


def _join_negative_values(argv: list[str], valued: set[str]) -> list[str]:
    """``--start -1,1`` → ``--start=-1,1`` for the options in `valued` (those taking a value),
    so a negative coordinate is read as the value it is meant to be."""
    out: list[str] = []
    for token in argv:
        if out and out[-1] in valued and _NEGATIVE.match(token):
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


def _valued_options(parser: argparse.ArgumentParser) -> set[str]:
    found = set()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                found |= _valued_options(sub)
        elif action.nargs != 0:
            found.update(o for o in action.option_strings if o.startswith("--"))
    return found


def _floats(text: str, n: tuple[int, ...], what: str, finite: bool = True) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{what} must be comma-separated numbers, got {text!r}") from None
    if len(values) not in n:
        raise argparse.ArgumentTypeError(
            f"{what} takes {' or '.join(map(str, n))} numbers, got {text!r}")
    if finite and not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{what} must be finite numbers, got {text!r}")
    return values


def _number(accept, what: str):
    """An argparse type: a number that `accept` takes, else "`what`, got …"."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not accept(value):
            raise argparse.ArgumentTypeError(f"{what}, got {text!r}")
        return value
    return parse


#: a finite positive number (a speed, a size in metres)
_positive = _number(lambda v: math.isfinite(v) and v > 0, "expected a finite positive number")
_probability = _number(lambda v: 0 <= v <= 1, "a probability in [0, 1]")


def _degrees(text: str) -> float:
    """The flow rule's angle threshold (`planning.checks.check_threshold`: degrees in
    (0, 180]), refused by argparse so that the message names the option."""
    from planning.checks import check_threshold

    try:
        return check_threshold(text)
    except UserError:
        raise argparse.ArgumentTypeError(f"an angle in (0, 180] degrees, got {text!r}") \
            from None


def _count(minimum: int):
    """A whole number ≥ `minimum` (argparse type)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"a whole number >= {minimum}, got {text!r}") \
                from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"a whole number >= {minimum}, got {text!r}")
        return value
    return parse


#: The largest inlet speed, the schema's `flow.inlet_speed` maximum (beyond it the solver
#: overflows and writes a field of inf).
MAX_INLET_SPEED = 100.0


def _inlet(text: str) -> float:
    value = _positive(text)
    if value > MAX_INLET_SPEED:
        raise argparse.ArgumentTypeError(f"an inlet speed is at most {MAX_INLET_SPEED:g} m/s, "
                                         f"got {text!r}")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a seed is a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"a seed is a whole number >= 0, got {text!r}")
    return value


def _check_output(path: Path, what: str, inputs=()) -> None:
    """UserError unless `path` can be written (BEFORE any work): not a folder, not one of the
    `inputs`, and a file can be created in its folder (nearest existing one: missing folders
    are created on writing)."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{path}: is a folder; give a file name for {what}")
    for source in inputs:
        if source is not None and Path(source).exists() and path.exists() and \
                os.path.samefile(path, source):
            raise UserError(f"{path}: is the input file; write {what} to another file")
    folder = path.absolute().parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".pierpath-probe-"):
            pass
    except OSError as exc:
        raise UserError(f"{path}: cannot write {what} in {folder} "
                        f"({exc.strerror or type(exc).__name__})") from None


def _check_figure(path: Path, inputs=()) -> None:
    """`_check_output` for a --png figure, whose name must say PNG (it is written as one)."""
    if Path(path).suffix.lower() != ".png":
        raise UserError(f"{path}: --png writes a PNG figure; give a name ending in .png")
    _check_output(path, "the figure", inputs=inputs)


def _check_distinct(output: Path, png: Path | None) -> None:
    """UserError when the figure would be written over the output (the last write won)."""
    if png is not None and Path(png).absolute() == Path(output).absolute():
        raise UserError(f"{png}: --png and -o name the same file; give the figure its own")


def _cell(text: str) -> tuple[int, ...]:
    values = _floats(text, (2, 3), "a cell", finite=False)
    if any(not math.isfinite(v) or v != int(v) for v in values):
        raise argparse.ArgumentTypeError(
            f"a cell is integer grid coordinates X,Y[,Z], got {text!r}")
    return tuple(int(v) for v in values)


def _pier(text: str):
    return _floats(text, (3,), "--pier (X,Y,D in metres)")


def _domain(text: str):
    return _floats(text, (2, 3), "--domain (LENGTH,WIDTH[,HEIGHT] in metres)")


def _window(text: str):
    return _floats(text, (4, 6), "--window (X0,Y0,X1,Y1, or X0,Y0,Z0,X1,Y1,Z1 in 3D, metres)")


def _add_domain_options(p: argparse.ArgumentParser, inlet: bool = True) -> None:
    """The pier domain's options; `inlet`: also --inlet (the flow's, not the mesh's)."""
    g = p.add_argument_group("pier domain (metres; origin at the inlet's lower corner, "
                             "inflow along +x)")
    g.add_argument("--layout", choices=("single", "tandem", "four"),
                   help="one of the paper's layouts (D = 2 m, Lu = 15D, L = 3D, Ld = 46D, "
                        "W = 30D) instead of --domain/--pier")
    g.add_argument("--domain", type=_domain, metavar="LENGTH,WIDTH[,HEIGHT]",
                   help="channel size; a HEIGHT makes the domain 3D")
    g.add_argument("--pier", type=_pier, action="append", metavar="X,Y,D",
                   help="a pier centre and diameter (repeat for several piers)")
    if inlet:
        g.add_argument("--inlet", type=_inlet, default=FLOW_DEFAULTS["inlet_speed"],
                       metavar="U", help="inlet speed in m/s (default %(default)s, the paper's)")
    g.add_argument("--height", type=_positive, metavar="Z",
                   help="domain height in metres with --layout (3D; the paper's is 5D = 10 m)")
    g.add_argument("--mesh-size", type=_positive, default=FLOW_DEFAULTS["mesh_size"], metavar="H",
                   help="mesh size away from the piers in metres (default %(default)s)")
    g.add_argument("--near-size", type=_positive, metavar="H",
                   help="mesh size at the pier walls in metres (default D/20)")


def _domain_from(args):
    from cfd import geometry

    # a mesh has no inlet speed (`pierpath mesh` has no --inlet): the domain's default then
    inlet = getattr(args, "inlet", FLOW_DEFAULTS["inlet_speed"])
    if args.layout:
        if args.domain or args.pier:
            raise UserError("give either --layout or --domain with --pier, not both")
        return geometry.LAYOUTS[args.layout](inlet_speed=inlet, height=args.height)
    if not args.domain or not args.pier:
        raise UserError("the pier domain needs --domain LENGTH,WIDTH[,HEIGHT] and at least one "
                        "--pier X,Y,D (or --layout single|tandem|four)")
    if len(args.domain) == 3 and args.height is not None and args.height != args.domain[2]:
        raise UserError(f"--domain gives the height {args.domain[2]:g} m and --height "
                        f"{args.height:g} m: give it once")
    height = args.domain[2] if len(args.domain) == 3 else args.height
    return geometry.custom_piers(args.domain[0], args.domain[1], args.pier,
                                 inlet_speed=inlet, height=height)


def cmd_mesh(args) -> int:
    from cfd.mesh import MSH_SUFFIX, mesh_domain

    if args.output.suffix.lower() != MSH_SUFFIX:
        raise UserError(f"{args.output}: a mesh is written as gmsh {MSH_SUFFIX} (a .vtu copy "
                        f"goes beside it); `pierpath flow --mesh` reads it")
    domain = _domain_from(args)
    if args.layers is not None and domain.height is None:
        raise UserError("--layers meshes the height of a 3D domain: give --height (or a "
                        "third --domain value) too")
    vtu = args.output.with_suffix(".vtu")
    _check_output(args.output, "the mesh")
    info = mesh_domain(domain, args.mesh_size, near_size=args.near_size, msh_path=args.output,
                       vtu_path=vtu, layers=args.layers, max_cells=args.max_cells)
    print(f"{args.output}: {info.n_cells} cells, {info.n_nodes} nodes")
    return 0


def cmd_flow(args) -> int:
    from cfd.artifact import write_flow

    if not str(args.output).endswith(".vtu"):
        raise UserError(f"{args.output}: the flow field is written as .vtu")
    domain = _domain_from(args)
    _check_output(args.output, "the flow field")
    _check_distinct(args.output, args.png)
    if args.png:
        _check_figure(args.png)
    if args.solver == "builtin":
        from cfd.builtin import CALIBRATED_WAKE, WakeParams, solve_builtin
        from cfd.mesh import _check_count, _check_sizes

        if args.mesh is None:
            _check_count(domain, args.mesh_size, _check_sizes(domain, args.mesh_size,
                                                             args.near_size, None),
                         1, args.max_cells)
        elif not args.mesh.is_file():
            raise UserError(f"{args.mesh}: no such mesh file (make one with `pierpath mesh`)")
        wake = {"calibrated": CALIBRATED_WAKE, "law": WakeParams(), "none": None}[args.wake]
        flow = solve_builtin(domain, msh_path=args.mesh, mesh_size=args.mesh_size,
                             near_size=args.near_size, wake=wake, profile=args.profile)
    else:
        from cfd.mesh import _check_count, _check_sizes

        if args.mesh is not None:
            raise UserError("--mesh is for the builtin solver; OpenFOAM meshes its own case")
        _check_count(domain, args.mesh_size, _check_sizes(domain, args.mesh_size,
                                                         args.near_size, None),
                     1, args.max_cells)
        import tempfile

        from cfd.openfoam import run_openfoam

        with tempfile.TemporaryDirectory(prefix="pierpath-openfoam-") as scratch:
            flow = run_openfoam(domain, args.case or scratch, args.mesh_size,
                                near_size=args.near_size, turbulence=args.turbulence,
                                iterations=args.iterations, average_last=args.average_last,
                                threads=args.threads)
    write_flow(args.output, flow)
    if args.png:
        from cfd import figures

        if flow.ndim == 3:
            figures.plot_flow_depths(flow, args.png)
        else:
            figures.plot_flow_field(flow, args.png, title=f"{args.output.stem}: current speed")
    speed = flow.speed
    print(f"{args.output}: {len(speed)} samples, peak speed {speed.max():.3f} m/s "
          f"({args.solver})")
    return 0


def cmd_gridmap(args) -> int:
    from cfd.artifact import NotAnArtifact, read_flow
    from cfd.exports import read_export
    from cfd.resample import flow_to_gridmap

    if args.n < 1 or args.m < 1:
        raise UserError(f"--n and --m must be at least 1, got n = {args.n}, m = {args.m}")
    suffix = args.output.suffix.lower()
    if suffix not in (".npz", ".csv"):
        raise UserError(f"{args.output}: a grid map is written as .npz or .csv")
    _check_output(args.output, "the grid map", inputs=[args.field])
    _check_distinct(args.output, args.png)
    if args.png:
        _check_figure(args.png, inputs=[args.field])
    if args.format == "auto" and args.field.suffix.lower() == ".vtu" and args.time is None:
        try:
            flow = read_flow(args.field)
        except NotAnArtifact:
            flow = read_export(args.field, "auto", time=args.time)
    else:
        flow = read_export(args.field, args.format, time=args.time)
    gridmap = flow_to_gridmap(flow, args.window, args.n, m=args.m, piers=args.pier,
                              inflate=args.inflate, near=args.near, k=args.k,
                              file=str(args.field), max_cells=args.max_cells)
    gridmap.save(args.output)
    if args.png:
        from planning.figures import plot_gridmap

        plot_gridmap(gridmap, args.png, title=args.output.stem, vmax=args.vmax)
    print(f"{args.output}: {'×'.join(map(str, gridmap.shape))} cells, "
          f"{int(gridmap.obstacle.sum())} obstacles")
    return 0


def cmd_plan(args) -> int:
    from pierpath.app.config import check_ga_size
    from pierpath.ground.gridmap import load_gridmap
    from pierpath.ground.seeding import rng_for
    from planning.checks import check_task

    check_ga_size(args.population, args.iterations,
                  ("--population", "--iterations", "--population × --iterations"))
    if args.png:
        _check_figure(args.png, inputs=[args.map])
    gridmap = load_gridmap(args.map)
    check_task(args.vmax, (args.w_length, args.w_smoothness), args.threshold, flow_map=gridmap,
               name="--vmax", where=f"{args.map}: ")
    if args.algorithm is None:
        args.algorithm = "tsp-gam+gam" if args.via else "gam"
    planner = registry.get(args.algorithm)
    common = {"vmax": args.vmax, "threshold_deg": args.threshold,
              "weights": (args.w_length, args.w_smoothness), "clearance": args.clearance,
              "rule": args.rule}
    if args.via:
        if args.goal is not None:
            raise UserError("a tour is --start X,Y with --via X,Y …; it has no --goal")
        if not planner.tours:
            raise UserError(f"--algorithm {args.algorithm} plans one leg; for a tour use one of "
                            f"{', '.join(registry.names(tours=True))}")
        targets = (tuple(args.start), *(tuple(v) for v in args.via))
        task = registry.Task(targets=targets, **common)
    else:
        if args.goal is None:
            raise UserError("plan needs --goal X,Y (or --via X,Y for a multi-target tour)")
        if planner.kind == "tour":
            raise UserError(f"--algorithm {args.algorithm} plans a tour: give the targets "
                            f"with --via X,Y")
        task = registry.Task(start=tuple(args.start), goal=tuple(args.goal), **common)
    try:
        planned = registry.plan(args.algorithm, gridmap, task, _ga_params(args),
                                lambda *tag: rng_for(args.seed, args.algorithm, *tag))
    except UserError as error:
        if TASK_ON_MAP.match(str(error)):       # a task point or route: name the map it is on
            raise UserError(f"{args.map}: {error}") from None
        raise
    record = {"algorithm": args.algorithm, "seed": args.seed, "grid": _grid_record(gridmap),
              "threshold_deg": args.threshold, **planned}
    if gridmap.has_flow and args.vmax is None:
        sys.stderr.write(f"pierpath: note: {args.map} carries a current; without --vmax it is "
                         f"ignored (no flow rule, no travel time)\n")
    if args.png:
        _plan_figure(gridmap, record, args)
    if args.json:
        sys.stdout.write(json.dumps(record, indent=2, sort_keys=True) + "\n")
    else:
        print(_summary(record))
    return 0


#: the planners' messages about the task's cells on the map (prefixed with the map's path)
TASK_ON_MAP = re.compile(r"(start|goal|target|targets|the start) |no path ")


def _grid_record(gridmap) -> dict:
    """The planning grid a path's cells refer to: shape, cell size (m) and origin (m)."""
    return {"shape": list(gridmap.shape), "cell_size_m": gridmap.cell_size,
            "origin_m": list(gridmap.origin)}


def _check_same_grid(planned, gridmap, args) -> bool:
    """`fly` only over the grid the path was planned on: the same cells, sizes and origin (a
    path's cell numbers mean other places on another grid). False for a record without its
    grid (not from `pierpath plan --json`): flown on trust, `cmd_fly` says so."""
    if not isinstance(planned, dict):
        return False
    here = _grid_record(gridmap)
    same = (list(planned.get("shape", [])) == here["shape"]
            and math.isclose(float(planned.get("cell_size_m", math.nan)), here["cell_size_m"])
            and len(planned.get("origin_m", [])) == len(here["origin_m"])
            and all(math.isclose(float(a), b, abs_tol=1e-6 * here["cell_size_m"])
                    for a, b in zip(planned.get("origin_m", []), here["origin_m"], strict=False)))
    if not same:
        def text(grid):
            origin = ", ".join(f"{float(o):.12g}" for o in grid.get("origin_m", []))
            return (f"{'×'.join(map(str, grid.get('shape', [])))} cells of "
                    f"{float(grid.get('cell_size_m', math.nan)):.12g} m from origin ({origin})")
        raise UserError(f"{args.plan}: planned on {text(planned)}, but {args.map} has "
                        f"{text(here)}; fly it over a map of the same grid (`pierpath gridmap` "
                        f"with the same window and n)")
    return True


def cmd_fly(args) -> int:
    from pierpath.ground.files import not_a_file
    from pierpath.ground.gridmap import load_gridmap
    from planning.checks import check_task, check_threshold
    from planning.flight import check_path_on, fly

    problem = not_a_file(args.plan, "plan file")
    if problem:
        raise UserError(f"{args.plan}: {problem} (a record of `pierpath plan --json`)")
    try:
        record = json.loads(args.plan.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as error:
        raise UserError(f"{args.plan}: cannot read ({error.__class__.__name__})") from None
    except json.JSONDecodeError as error:
        raise UserError(f"{args.plan}: not JSON (line {error.lineno}); give the JSON "
                        f"`pierpath plan --json` writes") from None
    path = record.get("path") if isinstance(record, dict) else None
    if path is None:
        raise UserError(f"{args.plan}: no 'path' to fly (a record of `pierpath plan --json` "
                        f"whose planner found a path)")
    gridmap = load_gridmap(args.map)
    if not gridmap.has_flow:
        raise UserError(f"{args.map}: has no current (u, v) to fly through; give a grid map "
                        f"made from a flow field by `pierpath gridmap`")
    threshold = args.threshold
    if threshold is None:          # the plan's own, as it was judged; else the default
        try:
            threshold = check_threshold(record.get("threshold_deg",
                                                   SCENARIO_DEFAULTS["threshold_deg"]))
        except UserError as error:
            raise UserError(f"{args.plan}: the record's {error}; or give --threshold") \
                from None
    check_task(args.vmax, None, threshold, flow_map=gridmap, name="--vmax",
               where=f"{args.map}: ")
    known_grid = _check_same_grid(record.get("grid"), gridmap, args)
    check_path_on(gridmap, path, where=f"{args.plan}: path on {args.map}")
    clearance = args.clearance or record.get("clearance") or SCENARIO_DEFAULTS["clearance"]
    if clearance not in CLEARANCES:
        raise UserError(f"{args.plan}: clearance {clearance!r} is not one of "
                        f"{', '.join(CLEARANCES)}")
    flight = fly(gridmap, path, args.vmax, threshold, clearance)
    if not known_grid:
        sys.stderr.write(f"pierpath: note: {args.plan} does not say which grid it was planned "
                         f"on; its cells are taken as cells of {args.map}\n")
    if args.json:
        sys.stdout.write(json.dumps(flight.to_dict(), sort_keys=True) + "\n")
        return 0
    n = len(flight.segment_time_s)
    verdict = "flyable" if flight.flyable else "NOT flyable"
    lines = [f"{args.plan} over {args.map} at vmax {args.vmax:g} m/s: {verdict}"]
    if flight.flyable:
        lines.append(f"  travel     {flight.travel_time_s:.1f} s over {n} segments")
    else:
        lines.append(f"  unflyable  {len(flight.unflyable_segments)} of {n} segments "
                     f"(first: {flight.unflyable_segments[:5]})" if flight.unflyable_segments
                     else f"  unflyable  0 of {n} segments")
        if flight.obstacle_nodes:
            lines.append(f"  obstacles  {len(flight.obstacle_nodes)} of the path's cells are "
                         f"obstacles on this map (first node {flight.obstacle_nodes[0]})")
        if flight.squeezed_segments:
            lines.append(f"  clearance  {_segments(len(flight.squeezed_segments))} against the "
                         f"{flight.clearance} rule near this map's obstacles (first: "
                         f"{flight.squeezed_segments[:5]})")
    lines.append(f"  paper rule {len(flight.paper_rule_infeasible_segments)} infeasible segments")
    finite = flight.ground_speed_m_s[np.isfinite(flight.ground_speed_m_s)]
    if finite.size:
        lines.append(f"  ground     {finite.min():.2f}–{finite.max():.2f} m/s along the path")
    print("\n".join(lines))
    return 0


def _plan_figure(gridmap, record: dict, args) -> None:
    """The workflow's path figure (`planning.figures.plot_paths`) for this one path."""
    import numpy as np

    from planning.figures import plot_paths

    paths = {args.algorithm: np.asarray(record["path"])} if record.get("path") else {}
    infeasible = {args.algorithm: record.get("paper_rule_infeasible_segments") or []}
    tour = bool(args.via)
    plot_paths(gridmap, paths, args.png, title=Path(args.map).stem, infeasible=infeasible,
               start=None if tour else tuple(args.start),
               goal=None if tour else tuple(args.goal),
               targets=[tuple(args.start)] + [tuple(v) for v in args.via] if tour else None,
               vmax=args.vmax)


def _ga_params(args):
    from planning.algorithms import GAParams

    return GAParams(population=args.population, iterations=args.iterations, pc=args.pc,
                    pm=args.pm)


def _segments(n: int) -> str:
    return f"{n} segment{'s' if n != 1 else ''}"


def _verdict(record: dict) -> str:
    """Both verdicts in words, each saying why when it fails (its segment count)."""
    if not record["found"]:
        return "no path found"
    bad = record["paper_rule_infeasible_segments"]
    paper = ("feasible" if record["paper_rule_feasible"]
             else f"NOT feasible ({_segments(len(bad))} against the current)")
    if record["flyable"] is None:
        return f"{paper} (no current judged)"
    unflyable = record.get("unflyable_segments") or []
    fly = ("flyable" if record["flyable"]
           else f"NOT flyable ({_segments(len(unflyable))} the vehicle cannot make headway on)")
    return f"{paper} under the paper's rule, {fly}"


def _summary(record: dict) -> str:
    lines = [f"{record['algorithm']}: {_verdict(record)}"]
    if record.get("order") is not None:
        lines.append("  order      " + " → ".join(f"P{i + 1}" for i in record["order"]))
    if record.get("path"):
        lines.append(f"  length     {record['length_m']:.2f} m over {len(record['path'])} cells, "
                     f"{int(record['inflections'])} inflection points")
    if record.get("converged_iteration") is not None:
        lines.append(f"  converged  at iteration {int(record['converged_iteration'])}")
    if record.get("travel_time_s") is not None:
        lines.append(f"  travel     {record['travel_time_s']:.1f} s in the current, "
                     f"{len(record['paper_rule_infeasible_segments'])} segments infeasible "
                     f"under the paper's rule")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="pierpath",
        description="Plan an underwater vehicle's path through the current around bridge "
                    "piers: CFD flow field -> planning grid -> genetic algorithm with "
                    "migration (GAM). Units: metres, m/s, degrees.")
    parser.add_argument("--version", action="version", version=f"pierpath {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="progress lines on stderr")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    verbose = argparse.ArgumentParser(add_help=False)       # -v after the command, too
    verbose.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                         help="progress lines on stderr")
    sub.add_parser = _with_parents(sub.add_parser, [verbose])

    import pathlib

    p = sub.add_parser("mesh", help="mesh a pier domain with gmsh (.msh, plus .vtu beside it)",
                       description="Mesh a pier domain with gmsh: triangles refined near the "
                                   "piers (prisms in 3D), named boundaries inlet, outlet, "
                                   "sides, piers.")
    _add_domain_options(p, inlet=False)
    p.add_argument("--layers", type=int, metavar="K", help="layers over the height (3D)")
    _add_max_cells(p)
    p.add_argument("-o", "--output", type=pathlib.Path, required=True, metavar="MESH.msh",
                   help="the gmsh mesh (msh 4.1, binary); a .vtu copy is written beside it")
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
                   help="builtin: wake constants fitted to time-averaged OpenFOAM URANS on "
                        "the training layouts of cfd.references (default), the textbook "
                        "plane-wake law, or none (potential flow only)")
    p.add_argument("--turbulence", choices=("kOmegaSST", "kOmega"),
                   default=FLOW_DEFAULTS["turbulence"],
                   help="openfoam: turbulence model (default %(default)s)")
    p.add_argument("--iterations", type=_count(1), default=FLOW_DEFAULTS["iterations"],
                   help="openfoam: SIMPLE iterations (default %(default)s)")
    p.add_argument("--average-last", type=int, default=FLOW_DEFAULTS["average_last"], metavar="N",
                   help="openfoam: average the last N iterations when the residuals plateau "
                        "(default %(default)s)")
    p.add_argument("--threads", type=int, default=FLOW_DEFAULTS["threads"],
                   help="openfoam: MPI ranks (default %(default)s)")
    p.add_argument("--case", metavar="DIR", help="openfoam: case directory (kept)")
    p.add_argument("--mesh", type=pathlib.Path, metavar="MESH.msh",
                   help="builtin: solve on this mesh from `pierpath mesh` (same domain options)")
    _add_max_cells(p)
    p.add_argument("--png", type=pathlib.Path, metavar="FIGURE.png",
                   help="also draw the workflow's flow figure (speed map)")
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
    p.add_argument("--time", type=float, metavar="T",
                   help="the time to read from a series (.pvd, .vtm.series) or an OpenFOAM "
                        "case (default: the last)")
    p.add_argument("-o", "--output", type=pathlib.Path, required=True, metavar="MAP.npz|MAP.csv",
                   help="the grid map; CSV columns ix,iy,x,y,u,v,speed,obstacle (x, y: cell "
                        "centre in m; u, v, speed in m/s)")
    p.add_argument("--max-cells", type=int, metavar="N",
                   help="refuse a grid (cells × samples) larger than N (default "
                        "2,000,000, about 1 GB)")
    p.add_argument("--png", type=pathlib.Path, metavar="FIGURE.png",
                   help="also draw the workflow's grid map figure")
    p.add_argument("--vmax", type=_positive, metavar="V",
                   help="with --png: mark the cells whose current exceeds V m/s")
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
    p.add_argument("--seed", type=_seed, default=0,
                   help="random seed (default 0); the generator is seeded from (SEED, algorithm"
                        "[, sub-task]) like the workflow's (scenario, algorithm, trial)")
    p.add_argument("--vmax", type=float, metavar="V",
                   help="vehicle speed in m/s: applies the flow rule (map with flow); without "
                        "it a map's current is ignored (a note on stderr says so)")
    p.add_argument("--rule", choices=RULES, default="physics",
                   help="flow rule of the flow-aware planners (gam, exact, exact-fitness, "
                        "tours): physics = every move flyable (the vehicle makes headway in "
                        "both cells it touches), the verdict an operator can trust; paper = "
                        "the paper's Algorithm 2 (angle ≥ threshold and current ≥ vmax), which "
                        "lets through currents faster than the vehicle across a move; the "
                        "workflow reproduces the paper with it (default %(default)s)")
    p.add_argument("--threshold", type=_degrees, default=SCENARIO_DEFAULTS["threshold_deg"],
                   metavar="DEG",
                   help="the paper's rule: angle between move and current, degrees in "
                        "(0, 180] (default %(default)s)")
    p.add_argument("--clearance", choices=CLEARANCES, default=SCENARIO_DEFAULTS["clearance"],
                   help="diagonal moves: no-squeeze = a free staircase of axis moves between "
                        "the two cells (never between two obstacles touching at a corner); "
                        "corner-cut = any move between free cells (the paper's grid); "
                        "no-corner-cut = every cell of the move's box free "
                        "(default %(default)s)")
    p.add_argument("--population", type=_count(2), default=GA_DEFAULTS["population"],
                   help="GA population (default %(default)s)")
    p.add_argument("--iterations", type=_count(0), default=GA_DEFAULTS["iterations"],
                   help="GA iterations (default %(default)s)")
    p.add_argument("--pc", type=_probability, default=GA_DEFAULTS["pc"],
                   help="crossover probability (default %(default)s)")
    p.add_argument("--pm", type=_probability, default=GA_DEFAULTS["pm"],
                   help="mutation probability (default %(default)s)")
    weights = SCENARIO_DEFAULTS["weights"]
    p.add_argument("--w-length", type=float, default=weights["length"],
                   help="ω1 of Eq. 5 (default %(default)s)")
    p.add_argument("--w-smoothness", type=float, default=weights["smoothness"],
                   help="ω2 of Eq. 5 (default %(default)s)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--png", type=pathlib.Path, metavar="FIGURE.png",
                   help="also draw the workflow's path figure for this path")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("fly", help="fly a planned path over another grid map's current",
                       description="Fly the path of a `pierpath plan --json` record over a grid "
                                   "map of the same grid (shape, cell size and origin, which the "
                                   "record holds; for example one made from a better "
                                   "flow field): whether every move can be flown, the travel "
                                   "time, the paper's rule's infeasible segments, obstacles on "
                                   "the path, diagonal moves that squeeze between obstacles and "
                                   "the ground speed of every segment.")
    p.add_argument("plan", type=pathlib.Path, metavar="PATH.json",
                   help="the JSON `pierpath plan --json` wrote (its 'path' is flown)")
    p.add_argument("map", type=pathlib.Path, metavar="MAP",
                   help="grid map with a current (.npz or .csv from `pierpath gridmap`)")
    p.add_argument("--vmax", type=float, required=True, metavar="V",
                   help="vehicle speed through the water, m/s")
    p.add_argument("--threshold", type=_degrees, default=None, metavar="DEG",
                   help="the paper's rule's angle, degrees (default: the plan's, from its "
                        f"record, else {SCENARIO_DEFAULTS['threshold_deg']:g})")
    p.add_argument("--clearance", choices=CLEARANCES, default=None,
                   help="the rule for diagonal moves near this map's obstacles: no-squeeze, "
                        "corner-cut or no-corner-cut, as for `pierpath plan` (default: the "
                        "one the plan was made with, from its record, else "
                        f"{SCENARIO_DEFAULTS['clearance']}); a move that breaks it makes the "
                        "path not flyable")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object: flyable, travel_time_s, obstacle_nodes, "
                        "clearance, squeezed_segments, paper_rule_infeasible_segments, "
                        "unflyable_segments, ground_speed_m_s (both halves of each segment; "
                        "null where no headway), segment_time_s")
    p.set_defaults(func=cmd_fly)
    return parser


def _with_parents(add_parser, parents):
    def add(name, **kwargs):
        return add_parser(name, parents=parents, **kwargs)
    return add


def _add_max_cells(p: argparse.ArgumentParser) -> None:
    p.add_argument("--max-cells", type=int, metavar="N",
                   help="refuse a mesh estimated above N cells (default 2,000,000, about "
                        "1 GB); the estimate is checked before meshing")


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
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = parser.parse_args(_join_negative_values(argv, _valued_options(parser)))
    except SystemExit as done:          # --help, --version, or a one-line argument error
        return done.code
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="pierpath: %(message)s")
    quiet_vtk()
    # a SIGTERM (a scheduler cancelling the job) unwinds as Ctrl-C does, so that the atomic
    # writers remove their unfinished temporary files (signals reach only the main thread)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if main_thread else None
    try:
        return args.func(args)
    except UserError as error:
        sys.stderr.write(f"pierpath: error: {error}\n")
        return 1
    except KeyboardInterrupt:
        sys.stderr.write("pierpath: interrupted\n")
        return 130
    except Terminated:
        sys.stderr.write("pierpath: terminated\n")
        return 143
    except BrokenPipeError:
        # the reader of stdout (e.g. `| head`) stopped reading: quietly, as other tools do
        with contextlib.suppress(OSError, ValueError, AttributeError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


class Terminated(BaseException):
    """A SIGTERM, raised where the command is, so that its `finally` blocks run."""


def _terminate(signum, frame):
    raise Terminated


if __name__ == "__main__":
    sys.exit(main())
