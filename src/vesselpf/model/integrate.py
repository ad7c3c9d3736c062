"""Fixed-step integration of the components' state equations over a communication step (inputs held).

Classical Runge-Kutta, standard library only: the plant, observer and controller FMUs integrate with it.
"""

from __future__ import annotations

import math


def rk4(rhs, state, h: float):
    """One classical Runge-Kutta step of an autonomous ODE ``rhs(state) -> tuple``."""
    hh, h6 = 0.5 * h, h / 6.0  # the same products as s + 0.5 * h * k and s + h / 6.0 * (...): identical bits
    k1 = rhs(state)
    k2 = rhs(tuple([s + hh * k for s, k in zip(state, k1)]))
    k3 = rhs(tuple([s + hh * k for s, k in zip(state, k2)]))
    k4 = rhs(tuple([s + h * k for s, k in zip(state, k3)]))
    return tuple([s + h6 * (a + 2.0 * b + 2.0 * c + d) for s, a, b, c, d in zip(state, k1, k2, k3, k4)])


#: most RK4 substeps of one call of :func:`integrate` (one communication step of an FMU): a longer step is refused
#: before any work, so that a doStep always returns (1e5 plant substeps take about a second; docs/fmus.md)
MAX_SUBSTEPS = 100_000


def substeps(duration: float, max_substep: float) -> int:
    """Number of RK4 substeps of :func:`integrate`; ValueError (naming the step) above :data:`MAX_SUBSTEPS`."""
    ratio = duration / max_substep
    if not ratio <= MAX_SUBSTEPS:
        raise ValueError(
            f"step size = {duration!r} s needs {ratio:.3g} RK4 substeps of at most max_substep = {max_substep!r} s, "
            f"more than the bound of {MAX_SUBSTEPS} per doStep: take shorter communication steps"
        )
    return max(1, int(math.ceil(ratio - 1e-9)))


def integrate(rhs, state, duration: float, max_substep: float):
    """Fixed-substep RK4 over ``duration`` with substeps no longer than ``max_substep`` (inputs held)."""
    n = substeps(duration, max_substep)
    h = duration / n
    for _ in range(n):
        state = rk4(rhs, state, h)
    return state
