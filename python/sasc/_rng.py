"""Seeds: every random draw in the core comes from one 64-bit seed derived here.

Every public function that takes `rng` reads it as numpy's `default_rng` does (Scientific Python
SPEC 7): None (the default) is fresh entropy from the OS, an int is that seed, a Generator gives
one draw. The seed used is returned by `seed_from` and recorded in the result (`Result.seed`,
`MonteCarloResult.seed`, `Simulation.seed`), so that a run with fresh entropy can be repeated.
"""

from __future__ import annotations

import numbers

import numpy as np

#: The text every `rng` parameter's docstring gives for what it takes.
RNG_DOC = "None: fresh entropy from the OS (SPEC 7); an int: that seed; a Generator: one draw from it"


def seed_from(rng: int | np.random.Generator | None) -> int:
    """A 64-bit seed for the C++ generator from `rng` (SPEC 7 style).

    None draws a fresh seed in [0, 2**64) from `np.random.default_rng()` (OS entropy), so two calls
    give two different realisations; pass the seed it returns (recorded in the result) to repeat
    the run. An int in [0, 2**64) is used as it is, so `rng=0` always gives the same draw; a
    Generator is advanced by one draw (a seed in [0, 2**63)), so passing the same Generator twice
    gives two different realisations.

    Raises
    ------
    TypeError
        `rng` is none of these (a bool, a float, a string, ...), naming rng.
    ValueError
        An int outside [0, 2**64), naming rng.
    """
    if rng is None:
        return int(np.random.default_rng().integers(0, 2**64, dtype=np.uint64))
    if isinstance(rng, np.random.Generator):
        return int(rng.integers(0, 2**63, dtype=np.int64))
    if isinstance(rng, bool) or not isinstance(rng, numbers.Integral):
        raise TypeError(f"rng must be an int seed, a numpy.random.Generator or None, got {type(rng).__name__}")
    if not 0 <= rng < 2**64:
        raise ValueError(f"rng must be in [0, 2**64), got {rng}")
    return int(rng)
