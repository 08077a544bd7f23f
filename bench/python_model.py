"""The cost of one call of a model's function from C++, through the DynamicModel adapter.

Run: .venv/bin/python bench/python_model.py [repeats]
Each case evaluates a copy of the model from C++ with the GIL released, as a solver does
(sasc._core._exercise_model), `inner` times per repeat, after one warm-up; one parseable line per
case, `case=... unit=ns median=... min=... max=...` (nanoseconds per call). Cases:
- identity_*: f(x, u) = x and h(x) = x[:2] in Python, so the time is the adapter's (taking the GIL,
  two numpy arrays in, the call, the checked read of the result);
- cartpole_*: the numpy cart-pole of tests/python/numpy_cartpole.py (analytic or central-difference
  Jacobians: 2 (nx + nu) + 1 = 11 calls of f for jacobians, 8 of h for output_jacobian);
- linear_*: DynamicModel.linear (4, 1, 2), no Python at all: std::function and heap vectors only;
- *_thread: the same from a C++ thread Python did not start (a kept thread state, see
  bind_dynamic_model.cpp);
- solve_*: a whole sasc.solve of the paper's problem (noise-free) with the built-in C++ cart-pole
  and with the numpy cart-pole as a Python model: microseconds per solve, and the ratio.
"""

from __future__ import annotations

import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "python"))
import numpy_cartpole  # noqa: E402

from sasc import _core  # noqa: E402


def case(name: str, model, what: str, inner: int, repeats: int, thread: bool = False) -> None:
    x, u = np.array([0.1, 0.2, 0.3, 0.4]), np.array([0.5])
    _core._exercise_model(model, x, u, calls=inner, what=what, thread=thread)  # warm-up
    times = [_core._exercise_model(model, x, u, calls=inner, what=what, thread=thread)[1] for _ in range(repeats)]
    print(f"case={name} unit=ns median={statistics.median(times):.1f} min={min(times):.1f} max={max(times):.1f} "
          f"repeats={repeats} inner={inner}", flush=True)


def solve_case(name: str, problem, repeats: int, mode: str = "none") -> float:
    """One whole sasc.solve of `problem` (the paper's, noise-free by default), wall time per solve."""
    import time

    import sasc

    sasc.solve(problem, noise=mode, rng=0)  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = sasc.solve(problem, noise=mode, rng=0)
        times.append((time.perf_counter() - t0) * 1e6)
    med = statistics.median(times)
    print(f"case={name} unit=us median={med:.1f} min={min(times):.1f} max={max(times):.1f} repeats={repeats} "
          f"inner=1 iterations={r.iterations} status={r.status} cost={r.cost:.9f}", flush=True)
    return med


def solves(repeats: int) -> None:
    """The paper's problem solved with the built-in C++ cart-pole and with the same plant written in
    numpy (analytic Jacobians, or central differences): the cost of a Python model per solve."""
    import sasc

    paper = sasc.Problem.paper()
    builtin = solve_case("solve_builtin_cartpole", paper, repeats)
    for label, given in (("analytic", True), ("differences", False)):
        model = numpy_cartpole.make_model(jacobians=given, output_jacobian=given)
        p = sasc.Problem(model=model, x0=paper.x0, Q=paper.Q, R=paper.R)
        t = solve_case(f"solve_numpy_cartpole_{label}", p, repeats)
        print(f"ratio=solve_numpy_cartpole_{label}/solve_builtin_cartpole value={t / builtin:.0f}", flush=True)


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 7
    identity = _core.PythonModel(lambda x, u: x, lambda x: x[:2], 4, 1, 2)
    cartpole = numpy_cartpole.make_model()
    cartpole_fd = numpy_cartpole.make_model(jacobians=False, output_jacobian=False)
    C = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    linear = _core.DynamicModel.linear(np.eye(4) + 0.01, np.ones((4, 1)), C)
    for thread in (False, True):
        tail = "_thread" if thread else ""
        case("identity_step" + tail, identity, "step", 20000, repeats, thread)
        case("identity_jacobians_fd" + tail, identity, "jacobians", 2000, repeats, thread)
        case("identity_output" + tail, identity, "output", 20000, repeats, thread)
    case("cartpole_step", cartpole, "step", 5000, repeats)
    case("cartpole_jacobians", cartpole, "jacobians", 1000, repeats)
    case("cartpole_jacobians_fd", cartpole_fd, "jacobians", 500, repeats)
    case("cartpole_output_jacobian_fd", cartpole_fd, "output_jacobian", 1000, repeats)
    case("linear_step", linear, "step", 200000, repeats)
    case("linear_jacobians", linear, "jacobians", 200000, repeats)
    case("linear_output", linear, "output", 200000, repeats)
    solves(repeats)


if __name__ == "__main__":
    main()
