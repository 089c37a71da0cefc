"""The GA family as recipes over one loop: conventional GA, improved GA [31] and GAM.

- ``ga``: the conventional GA: fitness D only (Eq. 5 with ω2 = 0); roulette selection,
  crossover at a common node between pairs drawn from the whole population, plain mutation
  (path-segment replacement with probability Pm for every path).
- ``improved-ga``: the improved GA of the paper's reference [31]: the same operators with the
  smoothness factor added to the fitness (E = ω1·D + ω2·S, Eqs. 5-7).
- ``gam``: Algorithm 1: E = ω1·D + ω2·S, migration (Eqs. 4, 8), roulette selection (Eq. 9),
  segmented crossover (Eq. 10), adaptive mutation (Eq. 11: the top ``elite_fraction`` = 1/5
  exempt, the others at Pm·(1 + rank share), doubled when the population has converged), loop
  removal (inside every operator, `planning.operators`); with ``problem.vmax`` set (and a map
  with flow) also the flow rule of section 3.2 (Algorithm 2): a penalty
  ``params.flow_penalty`` per infeasible segment in the cost and a replanning step.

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
from scipy import ndimage, sparse

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from planning import gridgraph
from planning import operators as op
from planning.checks import check_task
from planning.evolution import Recipe, evolve
from planning.flowrepair import replan_flow
from planning.flowrule import DEFAULT_THRESHOLD_DEG
from planning.paths import Grid, is_valid_path
from planning.scoring import path_record, score_path
from planning.selection import select_roulette


@dataclass(frozen=True)
class GAParams:
    """Parameters of the GA family (paper section 4.1.1: N = 50, 50 iterations, Pc 0.8, Pm 0.2).

    ``flow_penalty``: cost added per flow-rule-infeasible segment (GAM with vmax): 1000, far
    above any length/smoothness difference on the paper's maps, so feasibility comes first.
    ``exact_repairs``: paths per iteration whose flow repair may fall back to the exact detour.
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
    exact_repairs: int = 2

    def __post_init__(self):
        checks = [("population", self.population >= 2, "an integer ≥ 2"),
                  ("iterations", self.iterations >= 0, "an integer ≥ 0"),
                  ("crossover_attempts", self.crossover_attempts >= 1, "an integer ≥ 1"),
                  ("bridge_attempts", self.bridge_attempts >= 1, "an integer ≥ 1"),
                  ("exact_repairs", self.exact_repairs >= 0, "an integer ≥ 0"),
                  ("flow_penalty", self.flow_penalty >= 0, "≥ 0")]
        for name in ("pc", "pm", "migration_I", "migration_E", "elite_fraction"):
            checks.append((name, 0.0 <= getattr(self, name) <= 1.0, "in [0, 1]"))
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
            try:
                kwargs[name] = int(value) if isinstance(default, int) else float(value)
            except (TypeError, ValueError):
                raise UserError(f"{source}: GA parameter {name} = {value!r} is not a number") \
                    from None
            if isinstance(default, int) and kwargs[name] != value:
                raise UserError(f"{source}: GA parameter {name} = {value!r} must be an integer")
        return cls(**kwargs)


class PathProblem:
    """One single-target planning task on a grid map (Eq. 5 weights, optional flow rule)."""

    def __init__(self, gridmap: GridMap, start: tuple, goal: tuple,
                 weights=(1.0, 1.0), vmax: float | None = None,
                 threshold_deg: float = DEFAULT_THRESHOLD_DEG):
        self.gridmap = gridmap
        self.start = gridmap.check_cell(start, "start")
        self.goal = gridmap.check_cell(goal, "goal")
        if self.start == self.goal:
            raise UserError(f"start and goal are the same cell {self.start}")
        # vmax on a map without flow is accepted: the problem is then flow-blind
        self.vmax, self.weights, self.threshold_deg = check_task(vmax, weights, threshold_deg)

    @property
    def ndim(self) -> int:
        return self.gridmap.ndim

    @property
    def flow_aware(self) -> bool:
        """True when the flow rule applies: vmax is set and the map carries a current."""
        return self.vmax is not None and self.gridmap.has_flow

    @functools.cached_property
    def _component(self) -> np.ndarray:
        free = ~self.gridmap.obstacle
        labels, _ = ndimage.label(free, structure=np.ones((3,) * self.ndim, dtype=bool))
        return labels == labels[tuple(c - 1 for c in self.start)]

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
        step = 1 if g > s else -1
        cells = np.argwhere(self._component) + 1
        out = []
        for value in range(s + step, g, step):
            layer = cells[cells[:, axis] == value]
            if len(layer):
                out.append(layer)
        return out

    @functools.cached_property
    def grid(self) -> Grid:
        """Lookup tables of the grid and `blocked` for cell-number paths (`planning.paths`)."""
        return Grid(self.blocked)

    @functools.cached_property
    def start_cell(self) -> int:
        return int(self.gridmap.number(self.start))

    @functools.cached_property
    def goal_cell(self) -> int:
        return int(self.gridmap.number(self.goal))

    @functools.cached_property
    def layer_cells(self) -> list[np.ndarray]:
        """`layers` as cell numbers."""
        return [self.gridmap.number(layer) for layer in self.layers]

    @functools.cached_property
    def strong_cells(self) -> np.ndarray:
        """`strong` by cell number."""
        return self.strong.ravel(order="F")

    @functools.cached_property
    def flow_grid(self) -> Grid:
        """Tables of the mask `blocked | strong` (the flow repair's free cells)."""
        return Grid(self.blocked | self.strong)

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
            grid_graph=lambda: self.grid_graph, flow_graph=lambda: self.flow_graph)

    @functools.cached_property
    def flow_bad(self) -> np.ndarray:
        """(n_cells, 3**ndim) bool: the move of that code from that cell breaks the flow rule
        (`planning.gridgraph.flow_bad_table`); all False when flow-blind."""
        grid = self.grid
        if not self.flow_aware:
            return np.zeros((grid.size, 3 ** self.ndim), dtype=bool)
        return gridgraph.flow_bad_table(grid.coords, grid.hi, self._cell_velocity, self.vmax,
                                        self.threshold_deg)

    @functools.cached_property
    def _cell_velocity(self) -> np.ndarray:
        """(n_cells, ndim) current by cell number."""
        return self.gridmap.velocity[tuple(self.grid.coords.T - 1)]

    @functools.cached_property
    def strong(self) -> np.ndarray:
        """Cells whose current is at least vmax (where moving against it is infeasible)."""
        if not self.flow_aware:
            return np.zeros(self.gridmap.shape, dtype=bool)
        return self.gridmap.speed >= self.vmax

    @functools.cached_property
    def flow_graph(self) -> sparse.csr_matrix:
        """Directed graph of the moves that obey the flow rule between reachable cells
        (edge weight: the move's length in cells); the plain grid graph when flow-blind."""
        return self._graph(self.flow_aware)

    @functools.cached_property
    def grid_graph(self) -> sparse.csr_matrix:
        """The 8/26-connected graph of the reachable cells (edge weight: move length)."""
        return self._graph(False)

    def _graph(self, with_flow: bool) -> sparse.csr_matrix:
        edges = gridgraph.grid_edges(self._component)
        if with_flow:
            edges = edges.subset(gridgraph.flow_allowed(edges, self._cell_velocity, self.vmax,
                                                        self.threshold_deg))
        return edges.graph()


# --- recipes ----------------------------------------------------------------------------------
def _evaluate_length(paths, problem, params):
    return op.path_costs(paths, problem, (problem.weights[0], 0.0))


def _evaluate_smooth(paths, problem, params):
    return op.path_costs(paths, problem, problem.weights)


def _evaluate_gam(paths, problem, params):
    return op.path_costs(paths, problem, problem.weights, params.flow_penalty)


CONVENTIONAL_GA = Recipe(
    name="ga", initialize=op.initialize_paths, evaluate=_evaluate_length,
    steps=(select_roulette, op.crossover_common, op.mutate))

IMPROVED_GA = Recipe(
    name="improved-ga", initialize=op.initialize_paths, evaluate=_evaluate_smooth,
    steps=(select_roulette, op.crossover_common, op.mutate))

GAM = Recipe(
    name="gam", initialize=op.initialize_paths, evaluate=_evaluate_gam,
    steps=(op.migrate, select_roulette, op.crossover_segmented, op.mutate_adaptive,
           replan_flow))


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

    def to_dict(self) -> dict:
        """JSON-ready dict; floats rounded to 10 significant digits (byte-stable output).
        Non-finite numbers (an unreachable travel time) become null. ``history`` is the
        planner's own best cost per iteration (what it optimizes, convergence is judged on it);
        ``fitness_history`` is E = ω1·D + ω2·S of that iteration's best path with the
        problem's weights, the same measure for every planner (the convergence figures)."""
        return {"algorithm": self.algorithm, **path_record(self),
                "converged_iteration": int(self.converged_iteration)}


def run_planner(problem: PathProblem, recipe: Recipe, params: GAParams,
                rng: np.random.Generator) -> RunResult:
    """Run one GA recipe of the family on a problem and measure its best path (by name:
    `planning.registry.run_planner`)."""
    algorithm = recipe.name
    fitness_history = []

    def report(iteration, cost, best):
        coords = problem.grid.to_coords(best)
        fitness_history.append(score_path(problem.gridmap, coords, problem.weights).fitness)

    evolution = evolve(recipe, problem.tables, params, rng, on_iteration=report)
    path = None if evolution.best is None else problem.grid.to_coords(evolution.best)
    if path is None or not is_valid_path(path, problem.gridmap, problem.start, problem.goal):
        return RunResult(algorithm=algorithm, path=None, feasible=False, length_m=None,
                         inflections=None, smoothness=None, fitness=None,
                         converged_iteration=0, history=[None] * int(params.iterations),
                         fitness_history=[None] * int(params.iterations))
    path = np.asarray(path, dtype=np.int64)
    score = score_path(problem.gridmap, path, problem.weights, problem.vmax,
                       problem.threshold_deg)
    return RunResult(algorithm=algorithm, path=path, feasible=score.flow_feasible,
                     length_m=score.length_m, inflections=score.inflections,
                     smoothness=score.smoothness, fitness=score.fitness,
                     converged_iteration=evolution.converged_iteration,
                     history=list(evolution.history),
                     infeasible_segments=score.infeasible_segments,
                     travel_time_s=score.travel_time_s, fitness_history=fitness_history)
