"""sasc: state estimation and optimal control by stochastic approximation (SASC), C++/Eigen core.

The paper's cart-pole example in three lines::

    import sasc
    result = sasc.solve(sasc.Problem.paper(), rng=0)
    print(result.table())
"""

from ._core import CartPole, DoublePendulumCart
from .model import LinearModel, Model
from .monte_carlo import MonteCarloResult, monte_carlo
from .mpc import MpcController, MpcPolicy
from .mpc import mpc  # the function; the module stays importable as sasc.mpc through sys.modules
from .policy import Lqr, Policy, lqr
from .problem import Problem, Settings
from .result import History, Result
from .simulation import Simulation, simulate
from .solvers import Estimate, IlqrResult, cost_and_gradient, ekf, estimate, ilqr, solve
from .sweep import load as load_sweep
from .sweep import save as save_sweep
from .sweep import sweep  # the function; the module stays importable as sasc.sweep through sys.modules
from .sweep import table as sweep_table

__all__ = ["CartPole", "DoublePendulumCart", "Estimate", "History", "IlqrResult", "LinearModel", "Lqr", "Model", "MonteCarloResult", "MpcController",
           "MpcPolicy",
           "Policy",
           "Problem", "Result", "Settings", "Simulation", "cost_and_gradient", "ekf", "estimate", "ilqr", "lqr",
           "load_sweep", "monte_carlo", "mpc", "save_sweep", "simulate", "solve", "sweep", "sweep_table"]
__version__ = "0.1.0"
