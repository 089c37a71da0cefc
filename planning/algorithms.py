"""The GA family as recipes over one loop: conventional GA, improved GA [31] and GAM.

- ``ga``: the conventional GA: fitness D only (Eq. 5 with ω2 = 0); roulette selection,
  crossover at a common node between pairs drawn from the whole population, plain mutation
  (path-segment replacement with probability Pm for every path).
- ``improved-ga``: the improved GA of the paper's reference [31]: the same operators with the
  smoothness factor added to the fitness (E = ω1·D + ω2·S, Eqs. 5-7).
- ``gam``: Algorithm 1: E = ω1·D + ω2·S, migration (Eqs. 4, 8), roulette selection (Eq. 9),
  segmented crossover (Eq. 10), mutation (Eq. 11: the top ``elite_fraction`` = 1/5 exempt,
  the others at Pm; ``adaptive_mutation``: our rank-scaled rate, doubled when the population
  has converged, `planning.operators.mutate_adaptive`), loop removal (inside every operator,
  `planning.operators`); with ``problem.vmax`` set (and a map with flow) also the flow rule
  of section 3.2 (Algorithm 2): a penalty ``params.flow_penalty`` per infeasible segment in
  the cost and a replanning step.

All three keep the best path out of the operators (elitism, `planning.evolution.evolve`).
The conventional and improved GA are flow-blind, as in the paper. `RunResult.fitness` is E of
Eq. 5 with the problem's weights (no penalty), so it compares across algorithms; the history
is each algorithm's own cost.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field

import numpy as np
from scipy import sparse

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from planning import gridgraph
from planning import operators as op
from planning.checks import DEFAULT_WEIGHTS, check_task
from planning.evolution import Recipe, evolve, first_settled, first_within
from planning.exact import mask_graph
from planning.flowrepair import replan_flow
from planning.flowrule import DEFAULT_THRESHOLD_DEG, at_least_vmax
from planning.paths import Grid
from planning.scoring import fitness_terms, path_record, round_sig, score_path
from planning.selection import select_roulette

#: what `RunResult.converged_iteration` may count (`GAParams.convergence_measure`)
CONVERGENCE_MEASURES = ("length", "cost")


@dataclass(frozen=True)
class GAParams:
    """Parameters of the GA family (paper section 4.1.1: N = 50, 50 iterations, Pc 0.8, Pm 0.2).

    ``flow_penalty``: cost added per flow-rule-infeasible segment (GAM with vmax): 1000, far
    above any length/smoothness difference on the paper's maps, so feasibility comes first.

    The departures from the paper's text, each a switch whose default is the paper's reading
    (config/README.md quotes the sentence each reads; `OURS` holds our stronger variant):
    ``adaptive_mutation`` (GAM's mutation at Pm·(1 + rank share), doubled when converged;
    the paper: Eq. 11's plain elite-exempt mutation), ``elite_emigrates`` (the loop's elite
    may donate in GAM's migration, Eq. 8's roulette over μ of Eq. 4; it is never altered),
    ``baseline_loop_removal`` (GAM's remove-loops operator also in the conventional and
    improved GA), ``shared_initialization`` (the baselines start from GAM's row-by-row
    initialization instead of random waypoints), ``init_fallback`` (initial connections that
    keep failing are joined on the grid graph by Dijkstra instead of redrawn),
    ``exact_repairs`` (paths per iteration whose flow repair may fall back to the exact
    detour; 0: the GA's own replanning only) and ``convergence_measure`` (what a run's
    ``converged_iteration`` counts: ``length``, the first iteration from which the best path
    has its final length, or ``cost``, the first at the planner's final own cost).
    """

    population: int = 50
    iterations: int = 50
    pc: float = 0.8
    pm: float = 0.2
    crossover_attempts: int = 100
    migration_I: float = 1.0
    migration_E: float = 1.0
    bridge_attempts: int = 10
    elite_fraction: float = 0.2
    flow_penalty: float = 1000.0
    exact_repairs: int = 0
    adaptive_mutation: bool = False
    elite_emigrates: bool = True
    baseline_loop_removal: bool = False
    shared_initialization: bool = False
    init_fallback: bool = True
    convergence_measure: str = "length"

    def __post_init__(self):
        checks = [("population", self.population >= 2, "an integer ≥ 2"),
                  ("iterations", self.iterations >= 0, "an integer ≥ 0"),
                  ("crossover_attempts", self.crossover_attempts >= 1, "an integer ≥ 1"),
                  ("bridge_attempts", self.bridge_attempts >= 1, "an integer ≥ 1"),
                  ("exact_repairs", self.exact_repairs >= 0, "an integer ≥ 0"),
                  ("flow_penalty", self.flow_penalty >= 0, "≥ 0")]
        for name in ("pc", "pm", "migration_I", "migration_E", "elite_fraction"):
            checks.append((name, 0.0 <= getattr(self, name) <= 1.0, "in [0, 1]"))
        checks.append(("convergence_measure", self.convergence_measure in CONVERGENCE_MEASURES,
                       f"one of {', '.join(CONVERGENCE_MEASURES)}"))
        for name, ok, what in checks:
            if not ok:
                raise UserError(f"GA parameters: {name} = {getattr(self, name)!r} must be {what}")

    @classmethod
    def from_mapping(cls, values: dict, source: str = "config") -> GAParams:
        """Build from a config mapping; unknown keys or wrong types are a UserError."""
        known = {f.name: f.type for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise UserError(f"{source}: unknown GA parameter(s) {', '.join(unknown)} "
                            f"(known: {', '.join(known)})")
        kwargs = {}
        for name, value in values.items():
            default = getattr(cls, name)
            if isinstance(default, (bool, str)):
                if type(value) is not type(default):
                    kind = "true or false" if isinstance(default, bool) else "a string"
                    raise UserError(f"{source}: GA parameter {name} = {value!r} must be {kind}")
                kwargs[name] = value
                continue
            try:
                kwargs[name] = int(value) if isinstance(default, int) else float(value)
            except (TypeError, ValueError):
                raise UserError(f"{source}: GA parameter {name} = {value!r} is not a number") \
                    from None
            if isinstance(default, int) and kwargs[name] != value:
                raise UserError(f"{source}: GA parameter {name} = {value!r} must be an integer")
        return cls(**kwargs)


#: our stronger variant: every switch at our value (config/README.md)
OURS = {"adaptive_mutation": True, "elite_emigrates": False, "baseline_loop_removal": True,
        "shared_initialization": True, "init_fallback": True, "exact_repairs": 2,
        "convergence_measure": "cost"}
#: the value the ablation flips each switch to from the default: ours, or for
#: ``init_fallback`` (default and ours agree) the literal text's (no fallback)
FLIPS = {"adaptive_mutation": True, "elite_emigrates": False, "baseline_loop_removal": True,
         "shared_initialization": True, "init_fallback": False, "exact_repairs": 2,
         "convergence_measure": "cost"}


#: the GA planners each switch changes (the ablation runs only those; `convergence_measure`
#: changes none, every run records every measure)
AFFECTS = {"adaptive_mutation": ("gam",), "elite_emigrates": ("gam",),
           "baseline_loop_removal": ("ga", "improved-ga"),
           "shared_initialization": ("ga", "improved-ga"),
           "init_fallback": ("ga", "improved-ga", "gam"), "exact_repairs": ("gam",),
           "convergence_measure": ()}


def reach_component(free: np.ndarray, start: int, clearance: str) -> np.ndarray:
    """The cells of `free` connected to cell number `start` (Fortran order, as
    `GridMap.number`) by the moves of `planning.gridgraph.grid_edges` under `clearance`
    (empty when the start is not free).

    Labelled with `scipy.ndimage.label` instead of building the grid graph: every move
    between free cells is allowed under ``corner-cut`` (the full 3**ndim − 1 neighbourhood),
    while under ``no-squeeze`` and ``no-corner-cut`` a diagonal needs free intermediate cells
    that join its ends by axis moves, so the components are those of the axis neighbourhood
    (`planning.gridgraph.CLEARANCES`; tests/test_problem_setup.py checks it against the
    graph under each rule)."""
    from scipy import ndimage  # here: the jobs that plan no GA skip its import

    free = np.asarray(free, dtype=bool)
    connectivity = free.ndim if gridgraph.check_clearance(clearance) == "corner-cut" else 1
    structure = ndimage.generate_binary_structure(free.ndim, connectivity)
    labels, _ = ndimage.label(free, structure=structure)
    label = labels.ravel(order="F")[int(start)]
    if label == 0:
        return np.zeros_like(free)
    return labels == label


class SharedSetup:
    """The read-only tables of `PathProblem` (the grids, the flow table, the graphs) shared
    by the problems of one map that have the same reachable cells and rules: the legs of a
    tour and the trials of one job. They depend on no start, goal or seed, so sharing them
    changes no result, only the set-up time. Holds the maps it saw, so a key's map id stays
    theirs."""

    def __init__(self):
        self._tables: dict = {}
        self._maps: list = []

    def get(self, key, build, gridmap):
        if key not in self._tables:
            if not any(m is gridmap for m in self._maps):
                self._maps.append(gridmap)
            self._tables[key] = build()
        return self._tables[key]


class PathProblem:
    """One single-target planning task on a grid map (Eq. 5 weights, the clearance rule, an
    optional flow rule: ``rule`` paper or physics, `planning.gridgraph.RULES`); ``shared``: a
    `SharedSetup` whose tables it may reuse (and adds its own to)."""

    def __init__(self, gridmap: GridMap, start: tuple, goal: tuple,
                 weights=DEFAULT_WEIGHTS, vmax: float | None = None,
                 threshold_deg: float = DEFAULT_THRESHOLD_DEG,
                 clearance: str = gridgraph.DEFAULT_CLEARANCE,
                 rule: str = gridgraph.DEFAULT_RULE, shared: SharedSetup | None = None):
        self.gridmap = gridmap
        self.shared = shared
        self.start = gridmap.check_cell(start, "start")
        self.goal = gridmap.check_cell(goal, "goal")
        if self.start == self.goal:
            raise UserError(f"start and goal are the same cell {self.start}")
        # vmax on a map without flow is accepted: the problem is then flow-blind
        self.vmax, self.weights, self.threshold_deg = check_task(vmax, weights, threshold_deg)
        self.clearance = gridgraph.check_clearance(clearance)
        self.rule = gridgraph.check_rule(rule)

    @property
    def ndim(self) -> int:
        return self.gridmap.ndim

    @property
    def flow_aware(self) -> bool:
        """True when the flow rule applies: vmax is set and the map carries a current."""
        return self.vmax is not None and self.gridmap.has_flow

    @property
    def flow_judged(self) -> bool:
        """Both flow verdicts can be judged: vmax is set and the map carries a current."""
        return self.flow_aware

    @functools.cached_property
    def _component(self) -> np.ndarray:
        """The free cells the start reaches by moves the clearance rule allows
        (`reach_component`)."""
        return reach_component(~self.gridmap.obstacle, self.gridmap.number(self.start),
                               self.clearance)

    @functools.cached_property
    def blocked(self) -> np.ndarray:
        """Cells a path may not use: obstacles and free cells not connected to the start."""
        return ~self._component

    @property
    def goal_reachable(self) -> bool:
        return bool(self._component[tuple(c - 1 for c in self.goal)])

    @functools.cached_property
    def layer_axis(self) -> int:
        """Initialization layers run along the axis with the largest |goal − start|; ties go to
        y (the paper's rows), then x, then z."""
        delta = np.abs(np.subtract(self.goal, self.start))
        preference = [1, 0, 2][: self.ndim]
        return max(preference, key=lambda a: (delta[a], -preference.index(a)))

    @functools.cached_property
    def layers(self) -> list[np.ndarray]:
        """Reachable cells (1-based coordinates) of each layer strictly between the start's and
        the goal's layer, in order from start to goal."""
        axis = self.layer_axis
        s, g = self.start[axis], self.goal[axis]
        # every reachable cell in the order of np.argwhere, then grouped by layer (stable)
        cells = np.argwhere(self._component) + 1
        cells = cells[np.argsort(cells[:, axis], kind="stable")]
        values, first = np.unique(cells[:, axis], return_index=True)
        groups = dict(zip(values.tolist(), np.split(cells, first[1:]), strict=True))
        step = 1 if g > s else -1
        return [groups[v] for v in range(s + step, g, step) if v in groups]

    @functools.cached_property
    def grid(self) -> Grid:
        """Lookup tables of the grid and `blocked` for cell-number paths (`planning.paths`)."""
        return self._share("grid", lambda: Grid(self.blocked, self.clearance))

    @functools.cached_property
    def start_cell(self) -> int:
        return int(self.gridmap.number(self.start))

    @functools.cached_property
    def goal_cell(self) -> int:
        return int(self.gridmap.number(self.goal))

    @functools.cached_property
    def layer_cells(self) -> list[np.ndarray]:
        """`layers` as cell numbers."""
        layers = self.layers
        if not layers:
            return []
        sizes = np.cumsum([len(layer) for layer in layers])[:-1]
        return np.split(self.gridmap.number(np.concatenate(layers)), sizes)

    @functools.cached_property
    def strong_cells(self) -> np.ndarray:
        """`strong` by cell number."""
        return self.strong.ravel(order="F")

    @functools.cached_property
    def flow_grid(self) -> Grid:
        """Tables of the mask `blocked | strong` (the flow repair's free cells)."""
        return self._share("flow_grid", lambda: Grid(self.blocked | self.strong, self.clearance))

    @functools.cached_property
    def tables(self) -> op.PathTables:
        """The tables the operators use (`planning.operators.PathTables`), built once."""
        flow = self.flow_aware
        return op.PathTables(
            grid=self.grid, start_cell=self.start_cell, goal_cell=self.goal_cell,
            goal_reachable=self.goal_reachable, layer_cells=tuple(self.layer_cells),
            cell_size=float(self.gridmap.cell_size), weights=self.weights, flow_aware=flow,
            flow_bad=self.flow_bad, strong_cells=self.strong_cells,
            flow_grid=self.flow_grid if flow else None,
            flow_graph=lambda: self.flow_graph)

    @functools.cached_property
    def flow_bad(self) -> np.ndarray:
        """(n_cells, 3**ndim) bool: the move of that code from that cell breaks the flow rule
        (`planning.gridgraph.flow_bad_table`); all False when flow-blind."""
        return self._share("flow_bad", self._flow_bad)

    def _flow_bad(self) -> np.ndarray:
        grid = self.grid
        if not self.flow_aware:
            # a read-only view of one all-False row: no (n_cells, 3**ndim) table on big maps
            return np.broadcast_to(np.zeros(3 ** self.ndim, dtype=bool),
                                   (grid.size, 3 ** self.ndim))
        return gridgraph.flow_bad_table(grid.coords, grid.hi, self._cell_velocity, self.vmax,
                                        self.threshold_deg, self.rule)

    @functools.cached_property
    def _cell_velocity(self) -> np.ndarray:
        """(n_cells, ndim) current by cell number (computed once per problem)."""
        return self.gridmap.velocity_by_cell

    @functools.cached_property
    def strong(self) -> np.ndarray:
        """Cells whose current is at least vmax (where moving against it is infeasible under
        either rule; below vmax every move is flyable)."""
        if not self.flow_aware:
            return np.zeros(self.gridmap.shape, dtype=bool)
        return at_least_vmax(self.gridmap.speed, self.vmax)

    @functools.cached_property
    def flow_graph(self) -> sparse.csr_matrix:
        """Directed graph of the moves that obey the flow rule between reachable cells
        (edge weight: the move's length in cells); the plain grid graph when flow-blind."""
        return self._share("flow_graph", lambda: self._graph(self.flow_aware))

    @functools.cached_property
    def grid_graph(self) -> sparse.csr_matrix:
        """The 8/26-connected graph of the reachable cells (edge weight: move length)."""
        return self._share("grid_graph", lambda: self._graph(False))

    def _share(self, name: str, build):
        """The table `name`, built once per `SharedSetup` for every problem with the same
        reachable cells and rules (or for this problem alone, without one)."""
        if self.shared is None:
            return build()
        key = (name, id(self.gridmap), self.clearance, self.vmax, self.threshold_deg,
               self.rule, np.packbits(self._component).tobytes())
        return self.shared.get(key, build, self.gridmap)

    def _graph(self, with_flow: bool) -> sparse.csr_matrix:
        if not with_flow:
            return mask_graph(self._component, self.clearance)
        edges = gridgraph.grid_edges(self._component, self.clearance)
        edges = edges.subset(gridgraph.flow_allowed(edges, self._cell_velocity, self.vmax,
                                                    self.threshold_deg, self.rule))
        return edges.graph()


# --- recipes ----------------------------------------------------------------------------------
def _evaluate_length(paths, problem, params):
    return op.path_costs(paths, problem, (problem.weights[0], 0.0))


def _evaluate_smooth(paths, problem, params):
    return op.path_costs(paths, problem, problem.weights)


def _evaluate_gam(paths, problem, params):
    return op.path_costs(paths, problem, problem.weights, params.flow_penalty)


CONVENTIONAL_GA = Recipe(
    name="ga", initialize=op.initialize_baseline, evaluate=_evaluate_length,
    steps=(select_roulette, op.crossover_common, op.mutate), keeps_loops=True)

IMPROVED_GA = Recipe(
    name="improved-ga", initialize=op.initialize_baseline, evaluate=_evaluate_smooth,
    steps=(select_roulette, op.crossover_common, op.mutate), keeps_loops=True)

GAM = Recipe(
    name="gam", initialize=op.initialize_paths, evaluate=_evaluate_gam,
    steps=(op.migrate, select_roulette, op.crossover_segmented, op.mutate_gam, replan_flow))

#: the convergence measure's "close to the optimum": E within this share of the exact min E
WITHIN_SHARE = 0.02


# --- results ----------------------------------------------------------------------------------
@dataclass
class RunResult:
    """The outcome of one planner run (JSON through `to_dict`)."""

    algorithm: str
    path: np.ndarray | None
    feasible: bool
    length_m: float | None
    inflections: int | None
    smoothness: float | None
    fitness: float | None
    converged_iteration: int
    history: list = field(default_factory=list)
    infeasible_segments: list = field(default_factory=list)
    travel_time_s: float | None = None
    fitness_history: list = field(default_factory=list)
    convergence: dict = field(default_factory=dict)
    paper_infeasible: list = field(default_factory=list)
    unflyable: list | None = None
    rule: str | None = None
    clearance: str | None = None

    def to_dict(self) -> dict:
        """JSON-ready dict; floats rounded to 10 significant digits (byte-stable output).
        Non-finite numbers (an unreachable travel time) become null. ``fitness_history`` is
        E = ω1·D + ω2·S of each iteration's best path (best by the planner's own cost, which
        `history` holds in memory) with the problem's weights, the same measure for every
        planner. ``convergence``: the iteration measures (`convergence_record`);
        ``converged_iteration`` is the one ``GAParams.convergence_measure`` names."""
        conv = {k: round_sig(v) if isinstance(v, float) else v
                for k, v in self.convergence.items()}
        return {"algorithm": self.algorithm, **path_record(self), "convergence": conv,
                "converged_iteration": int(self.converged_iteration)}


def convergence_record(evolution, lengths: list, initial_length: float | None,
                       initial_fitness: float | None, measure: str) -> dict:
    """The convergence measures of one run (section 4.1.1's "average iteration", read as the
    iteration at which the best solution is first reached):

    - ``best_cost``: the first iteration whose best path has the planner's final own cost;
    - ``best_length``: the first iteration from which the best path has its final length
      (the paper's primary metric, section 3.1);
    - ``initial_fitness``: E of the initial population's best path (iteration 0), from which
      with ``fitness_history`` the iterations to within 2% of the exact min E follow
      (`within_iteration`, added by the planning stage, which knows the exact reference).
    """
    by_length = (first_settled(lengths, initial_length, lengths[-1])
                 if lengths and initial_length is not None else 0)
    return {"best_cost": int(evolution.converged_iteration), "best_length": int(by_length),
            "initial_fitness": initial_fitness, "measure": measure}


def within_iteration(record: dict, exact_fitness: float | None,
                     share: float = WITHIN_SHARE) -> int | None:
    """Iterations until a run's best path is within `share` of the exact min E (0: the initial
    population already is; None: never, or no reference)."""
    if exact_fitness is None or not record.get("fitness_history"):
        return None
    initial = (record.get("convergence") or {}).get("initial_fitness")
    return first_within(record["fitness_history"], initial, exact_fitness, share)


def _obeys_flow(recipe: Recipe) -> bool:
    """The recipe obeys the flow rule: it penalizes or repairs the moves the rule forbids."""
    return recipe.evaluate is _evaluate_gam or replan_flow in recipe.steps


def run_planner(problem: PathProblem, recipe: Recipe, params: GAParams,
                rng: np.random.Generator) -> RunResult:
    """Run one GA recipe of the family on a problem and measure its best path (by name:
    `planning.registry.run_planner`)."""
    algorithm = recipe.name
    tables = problem.tables
    if recipe.keeps_loops and not params.baseline_loop_removal:
        tables = dataclasses.replace(tables, remove_loops=False)
    fitness_history, lengths = [], []

    def measure(best):
        fitness, length, _ = fitness_terms(problem.grid.to_coords(best),
                                           problem.gridmap.cell_size, problem.weights)
        return fitness, length

    last: list = [None, None]  # the best reported last and its measure (often unchanged)

    def report(iteration, cost, best):
        if best is not last[0]:
            last[:] = [best, measure(best)]
        fitness, length = last[1]
        fitness_history.append(fitness)
        lengths.append(length)

    evolution = evolve(recipe, tables, params, rng, on_iteration=report)
    rule = problem.rule if _obeys_flow(recipe) and problem.flow_aware else None
    if evolution.best is None or not _valid(evolution.best, tables):
        return RunResult(algorithm=algorithm, path=None, feasible=False, length_m=None,
                         inflections=None, smoothness=None, fitness=None,
                         converged_iteration=0, history=[None] * int(params.iterations),
                         fitness_history=[None] * int(params.iterations),
                         unflyable=[] if problem.flow_judged else None, rule=rule,
                         clearance=problem.clearance,
                         convergence={"best_cost": None, "best_length": None,
                                      "initial_fitness": None,
                                      "measure": params.convergence_measure})
    path = np.asarray(problem.grid.to_coords(evolution.best), dtype=np.int64)
    score = score_path(problem.gridmap, path, problem.weights, problem.vmax,
                       problem.threshold_deg)
    initial_fitness, initial_length = measure(evolution.initial_best)
    convergence = convergence_record(evolution, lengths, initial_length, initial_fitness,
                                     params.convergence_measure)
    converged = convergence["best_length" if params.convergence_measure == "length"
                            else "best_cost"]
    return RunResult(algorithm=algorithm, path=path, converged_iteration=converged,
                     history=list(evolution.history), fitness_history=fitness_history,
                     rule=rule, clearance=problem.clearance, convergence=convergence,
                     **score.result_fields(rule))


def _valid(cells: np.ndarray, tables) -> bool:
    """A final path is continuous, unblocked (clearance rule included: `Grid.valid_mask`),
    start → goal, and loop-free unless the recipe keeps loops (the baselines without
    remove-loops)."""
    ok = bool(tables.grid.valid_mask([cells], tables.start_cell, tables.goal_cell)[0])
    return ok and (not tables.remove_loops or len(np.unique(cells)) == len(cells))
