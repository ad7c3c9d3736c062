"""Fixed-step integration of the components' state equations over a communication step (inputs held).

Classical Runge-Kutta, standard library only: the plant, observer and controller FMUs integrate with it. The step
is written once (:data:`_RK4_TEMPLATE`) and unrolled for each state length the first time it is met: the loop over
the components through ``zip`` and list comprehensions cost 4 µs of a 7.7 µs plant substep, the unrolled scalar
arithmetic 1.1 µs (``timeit``, the plant's 6 states); the operations are the same, in the same order (identical
bits, tested).
"""

from __future__ import annotations

import math

#: one classical RK4 step, unrolled: ``{s}`` etc. are replaced by the components' names for one state length
_RK4_TEMPLATE = """
def rk4_{n}(rhs, state, h):
    hh, h6 = 0.5 * h, h / 6.0
    {s} = state
    {a} = rhs(state)
    {b} = rhs(({s_a}))
    {c} = rhs(({s_b}))
    {d} = rhs(({s_c}))
    return ({new})
"""

_UNROLLED: dict[int, object] = {}


def _unrolled(n: int):
    """The RK4 step for states of length ``n``, generated from :data:`_RK4_TEMPLATE` on first use."""
    step = _UNROLLED.get(n)
    if step is None:
        names = {k: [f"{k}{i}" for i in range(n)] for k in "sabcd"}

        def stage(factor: str, k: str) -> str:
            return ", ".join(f"s{i} + {factor} * {k}{i}" for i in range(n)) + ","

        source = _RK4_TEMPLATE.format(
            n=n,
            **{k: ", ".join(v) + "," for k, v in names.items()},
            s_a=stage("hh", "a"),
            s_b=stage("hh", "b"),
            s_c=stage("h", "c"),
            new=", ".join(f"s{i} + h6 * (a{i} + 2.0 * b{i} + 2.0 * c{i} + d{i})" for i in range(n)) + ",",
        )
        namespace: dict[str, object] = {}
        exec(compile(source, f"<rk4 unrolled for {n} states>", "exec"), namespace)
        step = _UNROLLED[n] = namespace[f"rk4_{n}"]
    return step


def rk4(rhs, state, h: float):
    """One classical Runge-Kutta step of an autonomous ODE ``rhs(state) -> tuple``:
    k1 = f(s), k2 = f(s + h/2 k1), k3 = f(s + h/2 k2), k4 = f(s + h k3), s + h/6 (k1 + 2 k2 + 2 k3 + k4)."""
    return _unrolled(len(state))(rhs, tuple(state), h)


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
    state = tuple(state)
    step = _unrolled(len(state))
    for _ in range(n):
        state = step(rhs, state, h)
    return state
