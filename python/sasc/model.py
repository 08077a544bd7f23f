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


class Model:
    """Makers of run-time models (a namespace: the models themselves are `sasc._core.DynamicModel` objects)."""

    @staticmethod
    def from_python(f: Callable[[np.ndarray, np.ndarray], np.ndarray], h: Callable[[np.ndarray], np.ndarray], *,
                    nx: int, nu: int, ny: int,
                    jacobians: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
                    output_jacobian: Callable[[np.ndarray], np.ndarray] | None = None,
                    equilibrium: tuple[np.ndarray, np.ndarray] | None = None, name: str = "python") -> Any:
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

        Every function gets fresh float64 arrays and must return arrays (or nested lists) of the
        stated shapes with finite real entries; otherwise the solver stops with a ValueError that
        names the function, the shape it returned and the input. An exception the function raises
        comes back as itself, with a note naming the function and the input (KeyboardInterrupt
        stays a KeyboardInterrupt).
        """
        return _core.PythonModel(f, h, nx, nu, ny, jacobians=jacobians, output_jacobian=output_jacobian,
                                 equilibrium=equilibrium, name=name)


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
