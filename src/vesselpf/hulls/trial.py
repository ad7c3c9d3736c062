"""The trial instantiation of ``swap-hull``: are their outputs defined after initialization, at the case's start?

Why: our master (and libcosim, ecos) pass every output on at the start; a hull that computes its outputs only in
doStep reads (0, 0, 0, ...) there, the observer initialises its estimate at that pose and the controller starts
from it (a run that overflows within a second). The trial runs their FMU alone: initialization with the case's
start, the outputs, one macro step with zero thrust and rudder, the outputs again. Outputs that jump over that step
were not defined; the fix is the adapter's hold of the initial state for the first step(s) (``hold_steps``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..cases import CaseStudy
from ..model.hull import point_to_cg
from .driver import HullDriver
from .mapping import INPUT_SIGNALS, OUTPUT_SIGNALS, SwapError
from .plan import SwapPlan

#: allowed change of each output over the trial step besides the motion itself (x, y [m], psi [rad], u, v [m/s],
#: r [rad/s]): far below what an undefined output jumps by (its whole value)
TOLERANCE = (0.5, 0.5, math.radians(1.0), 0.05, 0.05, math.radians(0.3))


@dataclass(frozen=True)
class Trial:
    """Their motion (ours, at the CG) after initialization and after one step, and the case's start."""

    after_init: tuple[float, ...]
    after_step: tuple[float, ...]
    expected: tuple[float, ...]
    step: float

    def _far(self, a, b) -> list[str]:
        h, (_, _, _, u, v, r) = self.step, b
        allow = (abs(u) + abs(v) + 2.0) * h, (abs(u) + abs(v) + 2.0) * h, abs(r) * h, 0.0, 0.0, 0.0
        return [
            f"{n} {x:.6g} vs {y:.6g}"
            for n, x, y, tol, extra in zip(OUTPUT_SIGNALS, a, b, TOLERANCE, allow)
            if not (math.isfinite(x) and abs(x - y) <= tol + extra)
        ]

    @property
    def undefined(self) -> list[str]:
        """Outputs that jump over the first step (not defined after initialization)."""
        return self._far(self.after_init, self.after_step)

    @property
    def off_start(self) -> list[str]:
        """Outputs that are not at the case's start after the first step."""
        return self._far(self.after_step, self.expected)


def run_trial(plan: SwapPlan, case: CaseStudy) -> Trial:
    """Initialise their hull at the case's start, read, step once with f = 0, read (all at the CG)."""
    current = tuple(case.current1)
    f = (0.0,) * len(INPUT_SIGNALS[plan.mapping.input_kind])
    try:
        with HullDriver(plan, "trial") as d:
            d.start(f, current)
            d.previous_psi = plan.initial[2]
            a = d.motion(current)
            b = d.step(case.step, current)
    except SwapError:
        raise
    except Exception as exc:
        raise SwapError(f"{plan.fmu_name}: the trial run of the hull alone failed: {exc}") from None
    expected = point_to_cg(plan.initial, plan.mapping.ref_offset - plan.mapping.adapter_ref_offset)
    return Trial(a, b, expected, case.step)


def warm_up_steps(plan: SwapPlan, trial: Trial) -> int:
    """The adapter's hold (macro steps) for ``[hull] warm_up``; notes and warnings go to the plan."""
    undefined, warm = trial.undefined, plan.mapping.warm_up
    label = plan.fmu_name
    if trial.off_start:
        plan.warnings.append(
            f"{label}: after the first step its motion is not at the case's start ({'; '.join(trial.off_start)}; "
            f"at the CG): map its initial-state parameters in [parameters] (x0 ... r0, ug0, vg0, see "
            f"docs/own-hull.md), or the run starts from its own pose"
        )
    if not undefined:
        return 0 if warm == "auto" else int(warm)
    what = (
        f"{label}: its outputs are not defined after initialization (they change over the first step of "
        f"{trial.step:g} s with zero thrust and rudder: {'; '.join(undefined)})"
    )
    if warm == 0:
        raise SwapError(f"{what}; the controller would start from that pose. Set [hull] warm_up = 'auto' (or 1)")
    steps = 1 if warm == "auto" else int(warm)
    plan.notes.append(
        f"{what}; the adapter holds the case's initial state for the first {steps} macro step(s) "
        f"([hull] warm_up), so the observer and the controller start from the case's pose"
    )
    return steps
