"""The unrolled RK4 of ``vesselpf.model.integrate``: the textbook step bit for bit, its order, its work bound."""

import math
import random

import pytest

from vesselpf.model.integrate import MAX_SUBSTEPS, integrate, rk4


def textbook_rk4(rhs, state, h):
    """The classical step over the components, as the integrator was written before it was unrolled."""
    hh, h6 = 0.5 * h, h / 6.0
    k1 = rhs(state)
    k2 = rhs(tuple([s + hh * k for s, k in zip(state, k1)]))
    k3 = rhs(tuple([s + hh * k for s, k in zip(state, k2)]))
    k4 = rhs(tuple([s + h * k for s, k in zip(state, k3)]))
    return tuple([s + h6 * (a + 2.0 * b + 2.0 * c + d) for s, a, b, c, d in zip(state, k1, k2, k3, k4)])


def coupled_rhs(n):
    """A nonlinear, coupled right-hand side of n states (every rounding of the step shows in its bits)."""
    return lambda s: tuple(math.sin(s[(i + 1) % n]) - 0.3 * s[i] * s[i - 1] + 0.1 * i for i in range(n))


@pytest.mark.parametrize("n", [1, 2, 5, 6, 7, 9])
def test_unrolled_step_is_the_textbook_step_bit_for_bit(n):
    rng = random.Random(n)
    rhs = coupled_rhs(n)
    for _ in range(50):
        state = tuple(rng.uniform(-3, 3) for _ in range(n))
        h = rng.uniform(1e-4, 0.7)
        assert rk4(rhs, state, h) == textbook_rk4(rhs, state, h)
        s, ref = state, state
        for _ in range(3):
            ref = textbook_rk4(rhs, ref, h / 3)
        assert integrate(rhs, s, h, h / 3 * (1 + 1e-12)) == ref


def test_fourth_order_on_a_rotation():
    """x'' = -x from (1, 0) over 1 s: the error falls by 2^4 per halving of the substep."""
    errors = [abs(integrate(lambda s: (s[1], -s[0]), (1.0, 0.0), 1.0, 1.0 / n)[0] - math.cos(1.0)) for n in (8, 16)]
    assert 14.0 < errors[0] / errors[1] < 18.0


def test_list_state_and_wrong_rhs_length():
    assert rk4(lambda s: (s[1], -s[0]), [1.0, 0.0], 0.1) == rk4(lambda s: (s[1], -s[0]), (1.0, 0.0), 0.1)
    with pytest.raises(ValueError):
        rk4(lambda s: (1.0,), (0.0, 0.0), 0.1)


def test_work_bound_refuses_before_any_work():
    calls = []
    with pytest.raises(ValueError, match="RK4 substeps"):
        integrate(lambda s: calls.append(1) or (1.0,), (0.0,), 1.0, 1.0 / (2 * MAX_SUBSTEPS))
    assert not calls
