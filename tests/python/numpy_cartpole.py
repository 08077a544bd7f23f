"""The paper's cart-pole in numpy, independent of the C++ core, as the functions of a PythonModel.

State x = (theta, theta_dot, x_cart, x_cart_dot), control u = (force,), output y = (theta, x_cart).
The discrete map is the Euler step of eqs. (15)-(18) with the accelerations of eq. (13); the
Jacobians are their derivatives (the quotient rule on theta_ddot = N2 / D2, x_ddot = N4 / D4).

    import numpy_cartpole
    model = numpy_cartpole.make_model()            # a sasc._core.PythonModel, nx = 4, nu = 1, ny = 2
    model = numpy_cartpole.make_model(jacobians=False, output_jacobian=False)  # central differences
"""

import numpy as np

from sasc import _core

#: Paper Table 1 (M, m, l, g) and Table 2 (tau): the defaults of sasc.CartPole.
PARAMS = {"M": 0.6, "m": 0.3, "l": 0.35, "g": 9.81, "tau": 0.05}
C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])


def _force(u):
    """The force from u of shape (1,) (as a PythonModel passes it) or a scalar."""
    return float(np.asarray(u, dtype=float).reshape(-1)[0])


def accelerations(x, u, M=0.6, m=0.3, l=0.35, g=9.81):  # noqa: E741 (the paper's l)
    """(theta_ddot, x_ddot) of eq. (13) at x (4,) under the force u."""
    u = _force(u)
    s, c, w2 = np.sin(x[0]), np.cos(x[0]), x[1] ** 2
    theta_ddot = (u * c - (M + m) * g * s + m * l * w2 * c * s) / (m * l * c**2 - (M + m) * l)
    x_ddot = (u + m * l * w2 * s - m * g * c * s) / (M + m - m * c**2)
    return theta_ddot, x_ddot


def step(x, u, M=0.6, m=0.3, l=0.35, g=9.81, tau=0.05):  # noqa: E741
    """f(x, u): one Euler step, eqs. (15)-(18). x (4,) -> (4,)."""
    x = np.asarray(x, dtype=float)
    theta_ddot, x_ddot = accelerations(x, u, M, m, l, g)
    return np.array([x[0] + tau * x[1], x[1] + tau * theta_ddot, x[2] + tau * x[3], x[3] + tau * x_ddot])


def jacobians(x, u, M=0.6, m=0.3, l=0.35, g=9.81, tau=0.05):  # noqa: E741
    """(A, B) = (df/dx (4, 4), df/du (4, 1)) of the Euler step."""
    x = np.asarray(x, dtype=float)
    f = _force(u)
    s, c, w = np.sin(x[0]), np.cos(x[0]), x[1]
    Mm, ml = M + m, m * l
    N2 = f * c - Mm * g * s + ml * w**2 * c * s
    D2 = ml * c**2 - Mm * l
    N4 = f + ml * w**2 * s - m * g * c * s
    D4 = Mm - m * c**2
    dN2 = -f * s - Mm * g * c + ml * w**2 * (c**2 - s**2)  # d/dtheta
    dD2 = -2 * ml * c * s
    dN4 = ml * w**2 * c - m * g * (c**2 - s**2)
    dD4 = 2 * m * c * s
    A = np.eye(4)
    A[0, 1] = A[2, 3] = tau
    A[1, 0] = tau * (dN2 * D2 - N2 * dD2) / D2**2
    A[1, 1] = 1 + tau * 2 * ml * w * c * s / D2
    A[3, 0] = tau * (dN4 * D4 - N4 * dD4) / D4**2
    A[3, 1] = tau * 2 * ml * w * s / D4
    B = np.array([[0.0], [tau * c / D2], [0.0], [tau / D4]])
    return A, B


def output(x):
    """h(x) = (theta, x_cart), eq. (20)."""
    return np.array([x[0], x[2]], dtype=float)


def output_jacobian(x):
    """C = dh/dx (2, 4), constant."""
    return C.copy()


def make_model(*, jacobians=True, output_jacobian=True, equilibrium=True, name="numpy_cartpole", **params):
    """The cart-pole as a PythonModel; `params` override PARAMS (M, m, l, g, tau).

    jacobians, output_jacobian: the analytic ones (True) or central differences (False).
    equilibrium: the upright rest (x, u) = (0, 0), checked by the model (True), or none.
    """
    p = {**PARAMS, **params}
    unknown = set(p) - set(PARAMS)
    if unknown:
        raise TypeError(f"unknown parameters {sorted(unknown)}")
    jac, outjac = globals()["jacobians"], globals()["output_jacobian"]
    return _core.PythonModel(
        lambda x, u: step(x, u, **p), output, 4, 1, 2,
        jacobians=(lambda x, u: jac(x, u, **p)) if jacobians else None,
        output_jacobian=outjac if output_jacobian else None,
        equilibrium=(np.zeros(4), np.zeros(1)) if equilibrium else None, name=name)
