"""Generic GA helpers on costs alone, whatever the individuals are (paths or visiting orders).

Roulette selection (Eq. 9), the migration rates and pairs of the biogeography step (Eqs. 4,
8), random pairing, the ranked thirds of the segmented crossover (Eq. 10) and the exempt top
fraction of the mutation (Eq. 11). Used by the path operators (`planning.operators`) and the
order operators (`planning.orders`).
"""

from __future__ import annotations

import math

import numpy as np

#: the smallest cost the roulette's fitness 1/E divides by (a zero-cost individual)
MIN_COST = 1e-12
#: the segmented crossover (Eq. 10) pairs within good / medium / poor groups by rank
RANK_GROUPS = 3


def roulette(weights: np.ndarray, rng: np.random.Generator, size=None):
    """Roulette wheel (Eq. 9): indices drawn with probability proportional to `weights`."""
    weights = np.asarray(weights, dtype=float)
    total = weights.sum()
    cumulative = np.cumsum(weights) / total
    draws = rng.random(size)
    return np.minimum(np.searchsorted(cumulative, draws, side="right"), len(weights) - 1)


def fitness_from_costs(costs: np.ndarray) -> np.ndarray:
    """Positive fitness for the roulette: 1/E (lower cost, higher fitness)."""
    costs = np.asarray(costs, dtype=float)
    return 1.0 / np.maximum(costs, MIN_COST)


def select_roulette(population, costs, problem, params, rng):
    """Roulette-wheel selection (Eq. 9) on the fitness 1/E, as many draws as individuals."""
    picks = roulette(fitness_from_costs(costs), rng, size=len(population))
    return [population[i] for i in picks]


def migration_rates(costs: np.ndarray, params):
    """Eq. 4: λ_i = I(1 − S_i/S_max), μ_i = E·S_i/S_max with species counts S_i by rank
    (the best individual has S = S_max = N, the worst S = 1)."""
    n = len(costs)
    rank = np.empty(n, dtype=np.int64)
    rank[np.argsort(costs, kind="stable")] = np.arange(n)
    species = n - rank
    immigration = params.migration_I * (1.0 - species / n)
    emigration = params.migration_E * species / n
    return immigration, emigration


def migration_pairs(costs, params, rng) -> list[tuple[int, int]]:
    """Who migrates (Eq. 8): (immigrant k, emigrant j) pairs; k immigrates with probability
    λ_k and its emigrant is chosen by roulette on μ (Eq. 4) among the others (all immigrants'
    wheels at once: one row of weights each, `roulette`'s arithmetic row by row)."""
    n = len(costs)
    if n < 2:
        return []
    immigration, emigration = migration_rates(costs, params)
    movers = np.flatnonzero(rng.random(n) < immigration)
    weights = np.repeat(emigration[None], len(movers), axis=0)
    weights[np.arange(len(movers)), movers] = 0.0
    totals = weights.sum(axis=1)
    spin = totals > 0
    if not spin.all():
        weights, totals, movers = weights[spin], totals[spin], movers[spin]
    cumulative = np.cumsum(weights, axis=1)
    cumulative /= totals[:, None]
    draws = rng.random(len(movers))
    picks = np.minimum((cumulative <= draws[:, None]).sum(axis=1), n - 1)
    return list(zip(movers.tolist(), picks.tolist(), strict=True))


def random_pairs(indices, rng) -> list[tuple[int, int]]:
    """The indices shuffled and paired off (an odd one out stays unpaired)."""
    order = rng.permutation(indices)
    return [(int(order[i]), int(order[i + 1])) for i in range(0, len(order) - 1, 2)]


def rank_groups(costs) -> list[np.ndarray]:
    """Indices by rank (stable), split into `RANK_GROUPS` groups: good, medium, poor (Eq. 10)."""
    return np.array_split(np.argsort(costs, kind="stable"), RANK_GROUPS)


def rank_bounds(costs) -> tuple[np.ndarray, np.ndarray]:
    """`rank_groups` as the stable rank order and the groups' bounds: group g is
    order[bounds[g]:bounds[g + 1]] (the first n mod `RANK_GROUPS` groups one longer)."""
    order = np.argsort(costs, kind="stable")
    size, extra = divmod(len(order), RANK_GROUPS)
    sizes = [size + (g < extra) for g in range(RANK_GROUPS)]
    return order, np.cumsum([0, *sizes])


def exempt_count(n: int, params) -> int:
    """How many of the best individuals Eq. 11 exempts from mutation: ceil(elite_fraction · N),
    the paper's 1/5."""
    return math.ceil(params.elite_fraction * n)
