"""Simulation of the stochastic system of a problem's model, paper eqs. (21)-(24)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import _core, _display
from ._rng import seed_from
from .problem import Problem, _check_bool

if TYPE_CHECKING:
    from matplotlib.figure import Figure


@_display.summarised(_display.simulation_summary)
@_display.arrays_compared(key_hint="id() or its seed")
@dataclass(frozen=True)
class Simulation:
    """One realisation of eqs. (21)-(22).

    Attributes
    ----------
    x : (N+1, nx) array
        States x(0..N).
    y : (N+1, ny) array
        Measured outputs y(k) = h(x(k)) + eta(k).
    w : (N, nx) array
        Process noise w(k) (it enters the state as G w(k)).
    eta : (N+1, ny) array
        Measurement noise eta(k).
    u : (N,) array, or (N, nu)
        The control sequence applied [N].
    seed : int or None
        The seed of the C++ generator this realisation was drawn with (``simulate(problem, u,
        rng=seed)`` repeats it); None when not known.
    """

    x: np.ndarray
    y: np.ndarray
    w: np.ndarray
    eta: np.ndarray
    u: np.ndarray
    seed: int | None = None

    def plot(self, *, problem: Problem | None = None) -> Figure:
        """One panel per state of x, per output of y (the measured points) and per input of u (needs
        matplotlib). Given `problem` (the one simulated), the time axis is in seconds and the panels
        carry the model's names and units (else time steps k and x[i], y[i], u[i])."""
        from ._figures import simulation_figure

        return simulation_figure(self, problem)


def simulate(problem: Problem, u: np.ndarray | None = None, *, rng: int | np.random.Generator | None = None,
             random_x0: bool = False, noise: bool = True) -> Simulation:
    """Simulate the stochastic system under an open-loop control sequence.

    Parameters
    ----------
    problem : Problem
        Model, noise covariances, G, N and x0_bar.
    u : (N,) array (or (N, nu) for a model with several inputs), optional
        Control sequence (the cart-pole's force [N]); zeros when omitted.
    rng : int, numpy.random.Generator or None
        Seed of the C++ generator. None: fresh entropy from the OS (SPEC 7); an int: that seed; a
        Generator: one draw from it. The same seed gives the same realisation bit for bit, and
        `Simulation.seed` is the seed used.
    random_x0 : bool
        Draw x(0) from N(x0_bar, M0) (eq. 24) instead of taking the mean.
    noise : bool
        False gives the noise-free trajectory (w = 0, eta = 0, x(0) = x0_bar).

    Raises
    ------
    ValueError
        On bad input, and when the trajectory overflows double precision (the model is open-loop
        unstable, so a huge u or x0 can do that): a Simulation is always finite.
    """
    if not isinstance(problem, Problem):
        raise TypeError(f"problem must be a sasc.Problem, got {type(problem).__name__}")
    random_x0 = _check_bool("random_x0", random_x0)
    noise = _check_bool("noise", noise)
    plant = problem.plant()
    u_arr = (np.zeros(problem.N) if plant.nu == 1 else np.zeros((problem.N, plant.nu))) if u is None else u
    seed = seed_from(rng)
    out = _core.simulate(plant, problem.G, problem.Q_w, problem.R_eta, problem.M0, problem.x0, u_arr,
                         problem.N, seed, random_x0, noise)
    return Simulation(u=np.array(u_arr, dtype=float), seed=seed, **out)
