"""Seeds for every random draw: one `numpy.random.Generator` per (scenario, algorithm, trial).

The seed depends only on those names and numbers, never on the order jobs run in or on how
many cores there are, so the same config gives the same bytes.
"""

from __future__ import annotations

import hashlib

import numpy as np


def _word(part) -> int:
    if isinstance(part, (int, np.integer)) and not isinstance(part, bool):
        return int(part)
    digest = hashlib.sha256(str(part).encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "little")


def seed_sequence(*parts) -> np.random.SeedSequence:
    """A SeedSequence from names and integers, e.g. ("grid20", "gam", 3)."""
    return np.random.SeedSequence([_word(p) for p in parts])


def rng_for(*parts) -> np.random.Generator:
    """The generator for (scenario, algorithm, trial[, sub-task …])."""
    return np.random.default_rng(seed_sequence(*parts))


def seed_int(*parts) -> int:
    """A 63-bit integer summarizing the seed, for the run records."""
    return int(seed_sequence(*parts).generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
