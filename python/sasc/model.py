"""Models of your own: a plant written in Python (`Model.from_python`) and the linear model of any
size (`LinearModel`). Both are run-time-sized models of the core's model concept
(cpp/include/sasc/model.hpp): `sasc.Problem(model=...)` takes them like the built-in
`sasc.CartPole` and `sasc.DoublePendulumCart`, and every solver runs on them.

A Python model costs a call into Python per evaluation of f, h or their Jacobians, with the GIL
taken: about 1 us of overhead per call plus the function itself (bench/python_model.py), so a
solve is one to three orders of magnitude slower than with a built-in model (bench/README.md). A
model in C++ is one header; see examples/cpp_model.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from . import _core

#: The relative step of the central differences that stand in for Jacobians that are not given:
#: h_i = cbrt(machine epsilon) * max(1, |z_i|) for each entry z_i of x and u (about 6e-6), which
#: balances truncation against rounding for a smooth f (error about eps^(2/3), 4e-11, relative).
FINITE_DIFFERENCE_STEP = float(np.cbrt(np.finfo(float).eps))

#: Given Jacobians are compared with central differences (`Model.check_jacobians`, run by
#: `Model.from_python` when Jacobians are given): an entry may differ from its difference quotient
#: by at most this times (1 + the largest entry of that Jacobian's difference quotients). The
#: differences are accurate to about 1e-10 of that scale for a smooth f, so a wrong factor, sign or
#: term is far above it.
JACOBIAN_TOLERANCE = 1e-5

#: Where `Model.check_jacobians` looks by default: the model's equilibrium z = (x_eq, u_eq) and the
#: points z +- JACOBIAN_CHECK_OFFSET * (1 + |z|) * s, s = (+1, -1, +1, ...) entry by entry (where f
#: is finite there; a point where f raises or overflows is skipped).
JACOBIAN_CHECK_OFFSET = 0.1


def _differences(fn: Callable[[np.ndarray], np.ndarray], z: np.ndarray) -> np.ndarray:
    """Central differences of fn at z, with the solvers' step (`FINITE_DIFFERENCE_STEP`)."""
    columns = []
    for i in range(z.size):
        h = FINITE_DIFFERENCE_STEP * max(1.0, abs(float(z[i])))
        up, down = z.copy(), z.copy()
        up[i] += h
        down[i] -= h
        columns.append((np.atleast_1d(np.asarray(fn(up), dtype=float)) - np.atleast_1d(np.asarray(fn(down), dtype=float)))
                       / (up[i] - down[i]))
    return np.column_stack(columns)


def _compare(given: np.ndarray, reference: np.ndarray, what: str, where: str, tolerance: float) -> float:
    """The largest difference of given from reference, relative to 1 + max |reference|; ValueError over tolerance."""
    given = np.asarray(given, dtype=float).reshape(reference.shape)
    scale = 1.0 + float(np.max(np.abs(reference), initial=0.0))
    diff = np.abs(given - reference)
    worst = float(np.max(diff, initial=0.0)) / scale
    if not worst <= tolerance:
        i, j = np.unravel_index(int(np.argmax(diff)), diff.shape)
        raise ValueError(f"{what} is not the derivative of the model {where}: entry ({i}, {j}) is {float(given[i, j])!r} "
                         f"where central differences give {float(reference[i, j])!r} (a difference of {worst:.3g} "
                         f"relative to 1 + max |entry| = {scale:.3g}, over the tolerance {tolerance:g}); "
                         "pass check_jacobians=False to Model.from_python to use them anyway")
    return worst


class Model:
    """Makers of run-time models (a namespace: the models themselves are `sasc._core.DynamicModel` objects)."""

    @staticmethod
    def from_python(f: Callable[[np.ndarray, np.ndarray], np.ndarray], h: Callable[[np.ndarray], np.ndarray], *,
                    nx: int, nu: int, ny: int,
                    jacobians: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
                    output_jacobian: Callable[[np.ndarray], np.ndarray] | None = None,
                    equilibrium: tuple[np.ndarray, np.ndarray] | None = None, name: str = "python",
                    check_jacobians: bool = True) -> Any:
        """A model from Python functions.

        Parameters
        ----------
        f : callable
            f(x, u) -> x_next: the discrete map, x (nx,) and u (nu,) in, (nx,) out.
        h : callable
            h(x) -> y: the output map, (ny,) out.
        nx, nu, ny : int
            The numbers of states, inputs and outputs (1 to 1000 each).
        jacobians : callable, optional
            jacobians(x, u) -> (A, B): df/dx (nx, nx) and df/du (nx, nu). Default: central
            differences of f with the step `FINITE_DIFFERENCE_STEP` (2 (nx + nu) calls of f).
        output_jacobian : callable, optional
            output_jacobian(x) -> C: dh/dx (ny, nx). Default: central differences of h.
        equilibrium : (x_eq, u_eq), optional
            A point with f(x_eq, u_eq) = x_eq (checked to 1e-8): the cost and the stabilising LQR
            gain are taken about it. Default: the origin.
        name : str
            For messages and results.
        check_jacobians : bool
            When `jacobians` or `output_jacobian` is given, compare them with central differences
            of f and h first (`Model.check_jacobians` at its default points) and raise ValueError,
            with both numbers, where they differ: a wrong Jacobian otherwise goes unnoticed (the
            solvers can stop "converged" far from the optimum).

        Every function gets fresh float64 arrays and must return arrays (or nested lists) of the
        stated shapes with real entries; otherwise the solver stops with a ValueError that names
        the function, the shape it returned and the input. A non-finite entry (an overflow) reaches
        the solver as a compiled model's would: SASC and iLQR stop with status "diverged", a
        simulation counts a non-finite episode; the model's own methods (`step`, `jacobians`,
        `output`, `output_jacobian`) raise ValueError for it. An exception the function raises
        comes back as itself, with a note naming the function and the input (KeyboardInterrupt
        stays a KeyboardInterrupt).
        """
        model = _core.PythonModel(f, h, nx, nu, ny, jacobians=jacobians, output_jacobian=output_jacobian,
                                  equilibrium=equilibrium, name=name)
        if check_jacobians and (jacobians is not None or output_jacobian is not None):
            Model.check_jacobians(model)
        return model

    @staticmethod
    def check_jacobians(model: Any, points: list[tuple[Any, Any]] | None = None, *,
                        tolerance: float = JACOBIAN_TOLERANCE) -> float:
        """Compare a model's Jacobians with central differences of its maps.

        Parameters
        ----------
        model : a model (`sasc.CartPole`, `sasc.DoublePendulumCart`, or a run-time model)
            Its `jacobians(x, u)` against differences of `step(x, u)`, and `output_jacobian(x)`
            against differences of `output(x)`, with the step `FINITE_DIFFERENCE_STEP`.
        points : list of (x, u), optional
            Where to compare. Default: the model's equilibrium and two points around it
            (`JACOBIAN_CHECK_OFFSET`), those of them where the model is finite.
        tolerance : float
            The largest difference allowed, relative to 1 + the largest entry of the differences.

        Returns
        -------
        float
            The largest relative difference found.

        Raises
        ------
        ValueError
            Where a Jacobian differs by more than `tolerance`: the message names the Jacobian, the
            point, the entry, the given value and the difference quotient.
        """
        if not (np.isfinite(tolerance) and tolerance > 0):
            raise ValueError(f"tolerance must be finite and > 0, got {tolerance!r}")
        x_eq = np.atleast_1d(np.asarray(getattr(model, "x_eq", np.zeros(model.nx)), dtype=float))
        u_eq = np.atleast_1d(np.asarray(getattr(model, "u_eq", np.zeros(getattr(model, "nu", 1))), dtype=float))
        scalar_u = not hasattr(model, "x_eq")  # the built-in plants take u as a number
        n, nu = x_eq.size, u_eq.size

        def control(u: np.ndarray) -> Any:
            return float(u[0]) if scalar_u and nu == 1 else u

        chosen: list[tuple[np.ndarray, np.ndarray]] = []
        if points is None:
            z = np.concatenate([x_eq, u_eq])
            signs = np.where(np.arange(z.size) % 2 == 0, 1.0, -1.0)
            chosen.append((x_eq, u_eq))
            for direction in (1.0, -1.0):
                p = z + direction * JACOBIAN_CHECK_OFFSET * (1.0 + np.abs(z)) * signs
                try:
                    finite = bool(np.all(np.isfinite(model.step(p[:n], control(p[n:])))))
                except Exception:  # the model is not defined there: that point is not checked
                    finite = False
                if finite:
                    chosen.append((p[:n], p[n:]))
        else:
            for x, u in points:
                chosen.append((np.atleast_1d(np.asarray(x, dtype=float)), np.atleast_1d(np.asarray(u, dtype=float))))
        worst = 0.0
        for x, u in chosen:
            where = f"at x = {np.array2string(x, precision=6)}, u = {np.array2string(u, precision=6)}"
            z = np.concatenate([x, u])
            J = _differences(lambda w: model.step(w[:n], control(w[n:])), z)
            A, B = model.jacobians(x, control(u))
            worst = max(worst, _compare(A, J[:, :n], "jacobians: A = df/dx", where, tolerance),
                        _compare(B, J[:, n:], "jacobians: B = df/du", where, tolerance),
                        _compare(model.output_jacobian(x), _differences(model.output, x), "output_jacobian: C = dh/dx",
                                 f"at x = {np.array2string(x, precision=6)}", tolerance))
        return worst


class LinearModel:
    """x(k+1) = A x(k) + B u(k), y = C x: `LinearModel(A, B, C=None)` returns a run-time model
    (a `sasc._core.DynamicModel`) with A (nx, nx), B (nx, nu) (a vector (nx,) for one input) and
    C (ny, nx) (default: the identity, every state measured). With it the EKF is the Kalman filter
    and the noise-free problem is linear-quadratic, solved exactly by the finite-horizon LQR.
    """

    def __new__(cls, A: np.ndarray, B: np.ndarray, C: np.ndarray | None = None, name: str = "linear") -> Any:
        A = np.asarray(A, dtype=float)
        B = np.asarray(B, dtype=float)
        if B.ndim == 1:
            B = B.reshape(-1, 1)
        C = np.eye(A.shape[0] if A.ndim == 2 else 1) if C is None else np.asarray(C, dtype=float)
        return _core.DynamicModel.linear(A, B, C, name)

    @staticmethod
    def linearize(model: Any, x: np.ndarray, u: Any, name: str = "linear") -> Any:
        """The linearisation of `model`'s discrete map and output map at (x, u): A, B = its Jacobians
        there, C = its output Jacobian at x (the deviations from (x, u) are the new model's states)."""
        A, B = model.jacobians(x, u)
        return LinearModel(A, B, model.output_jacobian(x), name)
