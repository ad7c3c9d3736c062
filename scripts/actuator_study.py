"""Numbers of docs/saturation-design.md, section 4: the paper's gains under the supply vessel's limits, the design on
both limited cases, a servo lag; each on the monolithic reference and on the FMU co-simulation (``simulate``).

    PYTHONPATH=src python scripts/actuator_study.py paper      # the paper's gains with the limits
    PYTHONPATH=src python scripts/actuator_study.py design     # sine-limited, zigzag-limited
    PYTHONPATH=src python scripts/actuator_study.py lag        # a first-order servo on the rudder
    PYTHONPATH=src python scripts/actuator_study.py table docs/figures/limited-gains.csv   # the study's digest

One process at a time (the co-simulations are the FMU runs of ``vesselpf run``); each part prints its rows.
"""

from __future__ import annotations

import math
import sys
import time

from vesselpf.analysis.limited import summarize
from vesselpf.analysis.reference import solve_reference
from vesselpf.cases import CASES, SINE, ZIGZAG_CORNER
from vesselpf.master import SimulationError
from vesselpf.runner import simulate

#: the paper's gains on the limited case's system (the boost off)
PAPER = {f"controller.{n}": getattr(SINE.gains, n) for n in ("k1", "k2", "mu")}
PAPER.update({"controller.k1_boost": 0.0, "controller.k2_boost": 0.0})


def show(label: str, res, corner=None, wall=None) -> None:
    """One row: completion, the error windows, the actuator extremes, min C_r, the times."""
    s = summarize(res, corner)
    status = (
        "complete"
        if res.complete
        else f"STOPPED at {res.time[-1]:.1f} s: {getattr(res, 'message', '') or getattr(res, 'error', '')}"
    )
    times = f"settled {s.settled:g} s" + (
        f", corner {s.corner:g} s, before it {s.before_corner:.2g} m, peak after {s.peak_after_corner:.4g} m"
        if corner is not None
        else ""
    )
    print(
        f"{label}: {status}; last 100 s max(|x_b/p|, |y_b/p|) {s.last_window:.3g} m; {times}; "
        f"max |rudder| {math.degrees(s.max_rudder):.4g} deg, max |rate| {math.degrees(s.max_rudder_rate):.4g} deg/s, "
        f"thrust {s.thrust_min:.4g} ... {s.thrust_max:.4g} N, min C_r {res['controller.C_r'].min():.3g}"
        + (f" ({wall:.0f} s wall)" if wall is not None else ""),
        flush=True,
    )


def both(label: str, case, stop=None, step=None, corner=None) -> None:
    """The monolithic reference and the FMU co-simulation of ``case`` (a CaseStudy with overrides)."""
    t0 = time.perf_counter()
    ref = solve_reference(case, stop=stop, raise_on_failure=False)
    show(f"{label}, monolithic (DOP853 1e-10)", ref, corner, time.perf_counter() - t0)
    overrides = {k: v for k, v in case.origins.items() if v == "override"}
    params = {k: case.value(*k.split(".", 1)) for k in overrides}
    t0 = time.perf_counter()
    try:
        cos = simulate(case.name, step=step, stop=stop, parameters=params)
    except SimulationError as exc:
        cos = exc.result
    steps = f"h = {step:g} s" if step else "the case's error-controlled steps"
    show(f"{label}, co-simulation, {steps}", cos, corner, time.perf_counter() - t0)


def part_paper() -> None:
    base = CASES["sine-limited"].with_parameters(PAPER)
    both(
        "paper gains, +-35 deg, thrust -0.5 ... 1 MN, no rate limit",
        base.with_parameters({"actuators.rudder_rate": 0.0}),
        stop=3000.0,
    )
    both("paper gains, +-35 deg, 3 deg/s, thrust -0.5 ... 1 MN", base, stop=1200.0)


def part_design() -> None:
    both("sine-limited", CASES["sine-limited"])
    both("zigzag-limited", CASES["zigzag-limited"], corner=ZIGZAG_CORNER)


def part_lag() -> None:
    for tau in (0.2, 1.0):
        both(
            f"sine-limited, servo T_delta = {tau:g} s",
            CASES["sine-limited"].with_parameters({"actuators.rudder_time_constant": tau}),
        )


def part_table(path: str) -> None:
    """Markdown digest of the limited-gains study's table: per rudder rate and boost, the settle time [s] of each
    (k1, k2), or the final |p_b/p| [m] of a run that did not settle, or why it failed."""
    import csv

    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    num = lambda r, k: float(r[k]) if r[k] else math.nan
    k1s, k2s = sorted({num(r, "k1") for r in rows}), sorted({num(r, "k2") for r in rows})
    for rate in sorted({num(r, "rudder_rate_deg") for r in rows}):
        for boost in sorted({num(r, "boost") for r in rows}):
            print(f"\n**{rate:g}°/s, boost {'off' if boost == 0 else 'on'}** (k1 down, k2 across)\n")
            print("| k1 \\ k2 | " + " | ".join(f"{k:.3g}" for k in k2s) + " |")
            print("|---" * (len(k2s) + 1) + "|")
            for k1 in k1s:
                cells = []
                for k2 in k2s:
                    hit = [
                        r
                        for r in rows
                        if (num(r, "k1"), num(r, "k2"), num(r, "rudder_rate_deg"), num(r, "boost"))
                        == (k1, k2, rate, boost)
                    ]
                    r = hit[0] if hit else {"status": "—"}
                    if r["status"] == "settled":
                        cells.append(f"**{num(r, 'settle_time'):.0f} s**")
                    elif r["status"] == "not_settled":
                        cells.append(f"{math.hypot(num(r, 'final_abs_x_bp'), num(r, 'final_abs_y_bp')):.2g} m")
                    else:
                        cells.append(r["status"])
                print(f"| {k1:.3g} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    parts = {"paper": part_paper, "design": part_design, "lag": part_lag}
    if sys.argv[1:2] == ["table"]:
        part_table(sys.argv[2])
    for p in [a for a in sys.argv[1:] if a in parts] or ([] if sys.argv[1:2] == ["table"] else list(parts)):
        parts[p]()
