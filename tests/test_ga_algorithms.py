"""The GA family end to end: recipes, run_planner, reproducibility, flow-aware GAM."""

import json

import numpy as np
import pytest

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from planning.algorithms import GAParams, PathProblem, RunResult
from planning.evolution import Evolution, Recipe, evolve
from planning.flowrule import infeasible_segments
from planning.paths import is_valid_path
from planning.registry import names, run_planner

SMALL = GAParams(population=20, iterations=15)


def block_map(seed=0, shape=(20, 20)):
    rng = np.random.default_rng(seed)
    obstacle = np.zeros(shape, dtype=bool)
    for _ in range(8):
        x, y = rng.integers(2, shape[0] - 4), rng.integers(2, shape[1] - 4)
        obstacle[x:x + 3, y:y + 2] = True
    obstacle[0, 0] = obstacle[-1, -1] = False
    return GridMap(obstacle=obstacle, cell_size=2.0)


@pytest.mark.parametrize("name", sorted(names("ga")))
def test_each_algorithm_finds_a_valid_path(name):
    gm = block_map()
    problem = PathProblem(gm, (1, 1), (20, 20))
    result = run_planner(problem, name, SMALL, np.random.default_rng(1))
    assert result.feasible
    assert is_valid_path(result.path, gm, (1, 1), (20, 20))
    assert len(result.history) == SMALL.iterations
    assert all(b <= a + 1e-12 for a, b in zip(result.history, result.history[1:]))
    assert result.length_m == pytest.approx(
        2.0 * np.linalg.norm(np.diff(result.path, axis=0), axis=1).sum())
    assert 0 <= result.converged_iteration <= SMALL.iterations
    assert result.infeasible_segments == [] and result.travel_time_s is None
    data = result.to_dict()
    assert set(data) == {"algorithm", "feasible", "path", "length_m", "inflections",
                         "smoothness", "fitness", "converged_iteration", "history",
                         "infeasible_segments", "travel_time_s", "fitness_history"}
    json.dumps(data, allow_nan=False)


def test_3d_gam_runs():
    obstacle = np.zeros((8, 8, 4), dtype=bool)
    obstacle[3:5, 2:8, :3] = True
    problem = PathProblem(GridMap(obstacle=obstacle), (1, 1, 1), (8, 8, 4))
    result = run_planner(problem, "gam", SMALL, np.random.default_rng(2))
    assert result.feasible and result.path.shape[1] == 3
    assert is_valid_path(result.path, problem.gridmap, (1, 1, 1), (8, 8, 4))
    assert len(result.to_dict()["path"][0]) == 3


def test_gam_beats_random_start_on_open_map():
    problem = PathProblem(GridMap(obstacle=np.zeros((15, 15), dtype=bool)), (1, 1), (15, 15))
    result = run_planner(problem, "gam", GAParams(population=30, iterations=30),
                         np.random.default_rng(0))
    # the exact optimum is the diagonal: 14·√2 with no turn
    assert result.length_m == pytest.approx(14 * np.sqrt(2), rel=0.03)
    assert result.inflections <= 2


def test_same_seed_same_result_different_seed_differs():
    problem = PathProblem(block_map(3), (1, 1), (20, 20))
    params = GAParams(population=20, iterations=6)
    a = run_planner(problem, "gam", params, np.random.default_rng(11)).to_dict()
    b = run_planner(problem, "gam", params, np.random.default_rng(11)).to_dict()
    c = run_planner(problem, "gam", params, np.random.default_rng(12)).to_dict()
    assert json.dumps(a) == json.dumps(b)
    assert a != c


def test_walled_off_goal_is_infeasible_not_a_crash():
    obstacle = np.zeros((10, 10), dtype=bool)
    obstacle[6, 6:] = True
    obstacle[6:, 6] = True
    problem = PathProblem(GridMap(obstacle=obstacle), (1, 1), (10, 10))
    for name in names("ga"):
        result = run_planner(problem, name, SMALL, np.random.default_rng(0))
        assert isinstance(result, RunResult)
        assert result.feasible is False and result.path is None
        assert result.to_dict()["path"] is None


def test_unknown_algorithm_lists_known_ones():
    problem = PathProblem(block_map(), (1, 1), (20, 20))
    with pytest.raises(UserError, match="gam"):
        run_planner(problem, "nope", SMALL, np.random.default_rng(0))


def test_params_from_mapping():
    assert GAParams.from_mapping({"population": 10, "pm": 0.3}).population == 10
    with pytest.raises(UserError, match="unknown GA parameter"):
        GAParams.from_mapping({"popsize": 10})
    with pytest.raises(UserError, match="pc"):
        GAParams(pc=1.5)


def current_band_map():
    """30×14 map, current +x everywhere; a strong band (2.0 m/s) in columns 13-16 except a
    weak gap in rows 11-12; the goal lies upstream (to the left) of the start."""
    shape = (30, 14)
    u = np.full(shape, 0.3)
    u[12:16, :] = 2.0
    u[12:16, 10:12] = 0.2
    v = np.zeros(shape)
    return GridMap(obstacle=np.zeros(shape, dtype=bool), u=u, v=v)


def test_flow_aware_gam_goes_through_the_gap():
    gm = current_band_map()
    problem = PathProblem(gm, (28, 3), (2, 3), vmax=1.3)
    params = GAParams(population=30, iterations=25)
    gam = run_planner(problem, "gam", params, np.random.default_rng(5))
    assert gam.feasible and gam.infeasible_segments == []
    assert infeasible_segments(gm, gam.path, 1.3).size == 0
    in_band = gam.path[(gam.path[:, 0] >= 13) & (gam.path[:, 0] <= 16)]
    assert len(in_band) and set(in_band[:, 1].tolist()) <= {11, 12}
    assert gam.travel_time_s is not None and np.isfinite(gam.travel_time_s)
    # the flow-blind GA crosses the band straight against the current
    ga = run_planner(problem, "ga", params, np.random.default_rng(5))
    assert ga.feasible is False and ga.infeasible_segments


def test_flow_aware_gam_3d_avoids_strong_layer():
    shape = (12, 6, 4)
    u = np.full(shape, 0.2)
    u[5:7, :, :3] = 2.0  # strong band in the lower three layers; the top layer is calm
    gm = GridMap(obstacle=np.zeros(shape, dtype=bool), u=u, v=np.zeros(shape))
    problem = PathProblem(gm, (11, 3, 1), (2, 3, 1), vmax=1.3)
    gam = run_planner(problem, "gam", GAParams(population=20, iterations=15),
                      np.random.default_rng(1))
    assert gam.feasible and gam.infeasible_segments == []


def test_evolve_works_for_permutations():
    """The loop is generic: a toy permutation recipe (sort a permutation by swaps)."""
    def initialize(problem, params, rng):
        return [tuple(rng.permutation(problem)) for _ in range(params.population)]

    def evaluate(individuals, problem, params):
        return np.array([sum(abs(a - i) for i, a in enumerate(p)) for p in individuals], float)

    def swap(population, costs, problem, params, rng):
        out = []
        for p in population:
            i, j = rng.integers(len(p), size=2)
            q = list(p)
            q[i], q[j] = q[j], q[i]
            out.append(tuple(q))
        return out

    recipe = Recipe("toy", initialize, evaluate, steps=(swap,))
    evo = evolve(recipe, 8, GAParams(population=10, iterations=30), np.random.default_rng(0))
    assert isinstance(evo, Evolution) and evo.feasible
    assert len(evo.history) == 30
    assert all(b <= a for a, b in zip(evo.history, evo.history[1:]))
    assert evo.best_cost == evo.history[-1] <= evo.initial_best_cost


def test_fitness_history_scores_every_planner_alike():
    from pierpath.ground.gridmap import load_gridmap

    gm = load_gridmap("config/maps/grid20.txt")
    problem = PathProblem(gm, (1, 1), (20, 20), weights=(1.0, 0.05))
    for name in ("ga", "gam"):
        run = run_planner(problem, name, GAParams(iterations=8), np.random.default_rng(1))
        assert len(run.fitness_history) == 8
        assert run.fitness_history[-1] == pytest.approx(run.fitness)   # E of the final best
    ga = run_planner(problem, "ga", GAParams(iterations=8), np.random.default_rng(1))
    assert ga.history[-1] == pytest.approx(ga.length_m)   # its own cost: length only
