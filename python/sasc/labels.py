"""Names and units of each model's states, outputs and controls, for tables and figures.

The built-in models have their own; any other model gets x[i], y[i] and u[i] without units.
"""

from __future__ import annotations

from typing import Any

#: (name, unit) of the states, outputs and controls of the built-in models, by model name, and the
#: state columns their linear output map picks.
LABELS: dict[str, dict[str, tuple[Any, ...]]] = {
    "cartpole": {
        "states": (("theta", "rad"), ("theta_dot", "rad/s"), ("x", "m"), ("x_dot", "m/s")),
        "outputs": (("theta", "rad"), ("x", "m")),
        "controls": (("force", "N"),),
        "measured": (0, 2),  # the state columns h picks: y = (theta, x_cart)
    },
    "double_pendulum": {
        "states": (("x", "m"), ("theta1", "rad"), ("theta2", "rad"), ("x_dot", "m/s"), ("theta1_dot", "rad/s"),
                   ("theta2_dot", "rad/s")),
        "outputs": (("x", "m"), ("theta1", "rad"), ("theta2", "rad")),
        "controls": (("force", "N"),),
        "measured": (0, 1, 2),
    },
}


def _labels(model: str, kind: str, n: int, symbol: str) -> list[tuple[str, str]]:
    known = LABELS.get(model, {}).get(kind)
    if known is not None and len(known) == n:
        return list(known)
    return [(f"{symbol}[{i}]", "") for i in range(n)]


def state_labels(model: str, nx: int) -> list[tuple[str, str]]:
    return _labels(model, "states", nx, "x")


def output_labels(model: str, ny: int) -> list[tuple[str, str]]:
    return _labels(model, "outputs", ny, "y")


def control_labels(model: str, nu: int) -> list[tuple[str, str]]:
    return _labels(model, "controls", nu, "u")


def axis_label(label: tuple[str, str]) -> str:
    name, unit = label
    return f"{name} [{unit}]" if unit else name
