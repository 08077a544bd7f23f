"""A fixed amount of single-core work, timed: .ci/run prints it before and after its stages.

The machine's speed varies between days and within one (docs/performance.md); this loop's time says
how fast the machine was during a run, so that two runs' stage times can be compared. It takes a
second or two on the 2-core machine CI uses.
"""

from __future__ import annotations

import sys
import time


def main() -> int:
    start = time.perf_counter()
    total = 0
    for i in range(30_000_000):
        total += i
    assert total == 30_000_000 * (30_000_000 - 1) // 2
    label = sys.argv[1] if len(sys.argv) > 1 else "now"
    print(f"ci: the reference loop (30e6 additions in Python, one core) took {time.perf_counter() - start:.2f} s ({label})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
