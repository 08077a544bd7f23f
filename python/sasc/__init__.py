"""sasc: state estimation and optimal control by stochastic approximation (SASC), C++/Eigen core.

The paper's cart-pole example in three lines::

    import sasc
    result = sasc.solve(sasc.Problem.paper(), rng=0)
    print(result.table())
"""

from ._core import CartPole
from .problem import Problem, Settings
from .simulation import Simulation, simulate

__all__ = ["CartPole", "Problem", "Settings", "Simulation", "simulate"]
__version__ = "0.1.0"
