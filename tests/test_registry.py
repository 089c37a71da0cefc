"""The planner registry: one table, one `plan` entry for every kind."""

from __future__ import annotations

import numpy as np
import pytest

from pierpath.ground.errors import UserError
from pierpath.ground.gridmap import GridMap
from pierpath.ground.seeding import rng_for
from planning import registry
from planning.algorithms import GAParams, PathProblem, run_planner
from planning.checks import check_task

SMALL = GAParams(population=8, iterations=4)


def test_names_and_kinds():
    assert registry.names("ga") == ("ga", "improved-ga", "gam", "gam-physics")
    assert registry.names("exact") == ("exact", "exact-fitness", "exact-time")
    assert registry.names("tour") == ("ga+ga", "ga+improved-ga", "tsp-gam+gam",
                                      "tsp-gam+gam-physics")
    assert {p.kind for p in registry.PLANNERS} == set(registry.KINDS)
    assert len(registry.BY_NAME) == len(registry.PLANNERS)
    assert registry.exact_references(tour=False, vmax=None) == ["exact", "exact-fitness"]
    assert registry.exact_references(tour=True, vmax=1.2) == ["exact", "exact-fitness",
                                                              "exact-time"]
    # one colour per planner; a baseline and its tour strategy share it
    ga_colours = [registry.COLOURS[n] for n in registry.names("ga")]
    assert len(set(ga_colours)) == len(ga_colours)
    assert [registry.COLOURS[n] for n in registry.names("tour")] == ga_colours
    assert len({registry.COLOURS[n] for n in registry.names("exact")}) == 3
    with pytest.raises(UserError, match="unknown planner 'astar'"):
        registry.get("astar")


def test_plan_matches_the_direct_calls():
    g = GridMap(np.zeros((8, 8), bool))
    task = registry.Task(start=(1, 1), goal=(8, 6), weights=(1.0, 0.05))
    record = registry.plan("gam", g, task, SMALL, lambda *tag: rng_for("t", "gam", *tag))
    direct = run_planner(PathProblem(g, (1, 1), (8, 6), weights=(1.0, 0.05)),
                         registry.get("gam").recipe, SMALL, rng_for("t", "gam"))
    assert record == direct.to_dict()
    assert registry.plan("exact", g, task)["length_m"] == pytest.approx(2 + 5 * 2 ** 0.5)
    tour = registry.Task(targets=((1, 1), (8, 8), (1, 8)))
    assert registry.plan("exact", g, tour)["order"] == [0, 2, 1]
    with pytest.raises(UserError, match="plans one leg"):
        registry.plan("gam", g, tour, SMALL)
    with pytest.raises(UserError, match="plans a tour"):
        registry.plan("ga+ga", g, task, SMALL)


@pytest.mark.parametrize("kwargs, message", [
    ({"vmax": 0.0}, "vmax must be positive"),
    ({"vmax": -1}, "vmax must be positive"),
    ({"vmax": 1.2, "flow_map": GridMap(np.zeros((3, 3), bool))}, "no flow data"),
    ({"weights": (0.0, 1.0)}, "ω1 > 0"),
    ({"weights": (1.0, -0.1)}, "ω2 ≥ 0"),
    ({"weights": (float("nan"), 1.0)}, "finite"),
    ({"weights": (1.0,)}, "two numbers"),
    ({"threshold_deg": 0.0}, r"\(0, 180\]"),
    ({"threshold_deg": 181.0}, r"\(0, 180\]"),
])
def test_one_check_refuses(kwargs, message):
    with pytest.raises(UserError, match=message):
        check_task(**kwargs)


def test_one_check_accepts():
    assert check_task(1, (1, 0), 180) == (1.0, (1.0, 0.0), 180.0)
    assert check_task() == (None, None, None)
    # a GA problem takes vmax on a map without flow (it is then flow-blind)
    assert not PathProblem(GridMap(np.zeros((3, 3), bool)), (1, 1), (3, 3), vmax=1.0).flow_aware


def test_clearance_hook_reaches_every_planner(monkeypatch):
    """A clearance rule in planning.gridgraph is seen by the exact planners and the GA's path
    check alike (today every diagonal is allowed)."""
    from planning import gridgraph
    from planning.paths import Grid

    g = GridMap(np.zeros((3, 3), bool))
    diagonal = [np.array([0, 4, 8])]                      # (1,1) → (2,2) → (3,3)
    assert Grid(g.obstacle).valid_mask(diagonal, 0, 8).all()
    assert registry.plan("exact", g, registry.Task(start=(1, 1), goal=(3, 3)))["length_m"] \
        == pytest.approx(2 * 2 ** 0.5)
    monkeypatch.setattr(gridgraph, "clearance_ok",
                        lambda free, cells, move, clearance="no-squeeze":
                        np.full(len(cells), np.abs(move).sum() == 1))
    assert not Grid(g.obstacle).valid_mask(diagonal, 0, 8).any()
    assert registry.plan("exact", g, registry.Task(start=(1, 1), goal=(3, 3)))["length_m"] \
        == pytest.approx(4.0)


@pytest.mark.parametrize("name", registry.names())
def test_every_planner_refuses_what_no_planner_can_plan(name):
    """The same task mistake gets the same answer from every planner (red team: the exact
    planners returned a one-cell path for start == goal, the GAs a record without a path for
    an unreachable goal, and GAM ignored a vmax on a map without a current)."""
    from planning.exact import NoPath

    tour = registry.get(name).kind == "tour"
    obstacle = np.zeros((5, 5), dtype=bool)
    obstacle[2, :] = True                           # the wall x = 3 cuts the map in two
    flow = GridMap(obstacle, u=np.full((5, 5), 0.3), v=np.zeros((5, 5)))

    def task(a, b, **kw):
        return registry.Task(targets=(a, b), **kw) if tour else registry.Task(start=a, goal=b,
                                                                              **kw)

    small = GAParams(population=6, iterations=2)
    with pytest.raises(UserError, match="same cell"):
        registry.plan(name, flow, task((1, 1), (1, 1), vmax=1.0), small, lambda *t: rng_for(0))
    with pytest.raises(UserError, match=r"no path|reaches no other target") as error:
        registry.plan(name, flow, task((1, 1), (5, 5), vmax=1.0), small, lambda *t: rng_for(0))
    assert tour or error.type is NoPath
    with pytest.raises(UserError, match="vmax needs a map with flow data"):
        registry.plan(name, GridMap(np.zeros((5, 5), dtype=bool)), task((1, 1), (5, 5),
                                                                        vmax=1.0),
                      small, lambda *t: rng_for(0))
