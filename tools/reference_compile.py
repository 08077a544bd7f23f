"""A fixed compilation, timed: .ci/run prints it between its stages.

The machine's speed varies between days and within one (docs/performance.md), and what varies is
mostly the compiler's throughput: a Python loop ran at the same speed in a run whose units compiled
1.45 times slower. This compiles one fixed Eigen unit (the same text whatever the project's code
is, so runs of different commits can be compared) and prints how long it took.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

SOURCE = r"""
#include <Eigen/Dense>
double work(const double* p) {
  const Eigen::Map<const Eigen::Matrix4d> a(p);
  const Eigen::Map<const Eigen::Vector4d> b(p + 16);
  const Eigen::Matrix4d s = a * a.transpose() + Eigen::Matrix4d::Identity();
  const Eigen::Vector4d x = s.llt().solve(b);
  return x.norm() + (s * x - b).squaredNorm();
}
"""


def main() -> int:
    label = sys.argv[1] if len(sys.argv) > 1 else "now"
    compiler = os.environ.get("CXX", "c++")
    with tempfile.TemporaryDirectory() as tmp:
        source = os.path.join(tmp, "reference.cpp")
        with open(source, "w") as f:
            f.write(SOURCE)
        start = time.perf_counter()
        run = subprocess.run([compiler, "-O3", "-std=c++17", "-isystem", "/usr/include/eigen3", "-c", source,
                              "-o", os.path.join(tmp, "reference.o")], capture_output=True, text=True)
        took = time.perf_counter() - start
    if run.returncode != 0:
        print(f"ci: the reference compile failed ({label}): {run.stderr.strip()[:500]}")
        return 0  # a measurement, not a check: it never fails the run
    print(f"ci: the reference compile (one fixed Eigen unit, one core) took {took:.2f} s ({label})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
