"""Seeds: every random draw in the core comes from one 64-bit seed derived here."""

from __future__ import annotations

import numbers

import numpy as np


def seed_from(rng: int | np.random.Generator | None) -> int:
    """A 64-bit seed for the C++ generator from an int seed or a numpy Generator (SPEC 7 style).

    An int is used as it is, so `rng=0` always gives the same draw; a Generator is advanced by one
    draw, so passing the same Generator twice gives two different realisations.
    """
    if isinstance(rng, np.random.Generator):
        return int(rng.integers(0, 2**63, dtype=np.int64))
    if isinstance(rng, bool) or not isinstance(rng, numbers.Integral):
        raise TypeError(f"rng must be an int seed or a numpy.random.Generator, got {type(rng).__name__}")
    if not 0 <= rng < 2**64:
        raise ValueError(f"rng must be in [0, 2**64), got {rng}")
    return int(rng)
