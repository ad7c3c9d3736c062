"""Measure the numbers the README and docs/choices.md quote about the case-study runs, at every macro step.

    python scripts/measure_docs.py [sine|zigzag ...]      # about a minute per case

For each case: the run at its default step with a row at every macro step (not the 0.5 s of the recorded CSV,
which misses the first second's peaks), then the peak |v_r| (CG) with its time (over the run, as the 0.5 s CSV
shows it, and after the first 10 s), min C_r, and the settled path errors max(|x_b/p|, |y_b/p|) after 250 s and
over the last 300 s and 100 s.
"""

from __future__ import annotations

import sys

import numpy as np

from vesselpf.cases import CASES
from vesselpf.runner import simulate


def measure(name: str) -> dict[str, float]:
    case = CASES[name]
    r = simulate(name, output_interval=case.step)
    t = r.time
    v = np.abs(r.columns["plant.v_r"])
    err = np.maximum(np.abs(r.columns["controller.x_bp"]), np.abs(r.columns["controller.y_bp"]))
    i = int(np.argmax(v))
    every = round(case.output_interval / case.step)
    sampled = np.abs(r.columns["plant.v_r"][::every])
    j = int(np.argmax(sampled))
    late = t >= 10.0
    k = int(np.argmax(np.where(late, v, -1.0)))
    return {
        "step_s": case.step,
        "peak_abs_v_r": float(v[i]),
        "peak_abs_v_r_time_s": float(t[i]),
        "peak_abs_v_r_at_output_interval": float(sampled[j]),
        "peak_abs_v_r_at_output_interval_time_s": float(t[::every][j]),
        "peak_abs_v_r_after_10_s": float(v[k]),
        "peak_abs_v_r_after_10_s_time_s": float(t[k]),
        "min_C_r": float(r.columns["controller.C_r"].min()),
        "settled_after_250_s": float(err[t >= 250.0].max()),
        "settled_last_300_s": float(err[t >= t[-1] - 300.0].max()),
        "settled_last_100_s": float(err[t >= t[-1] - 100.0].max()),
    }


def main(argv) -> int:
    for name in argv or list(CASES):
        for key, value in measure(name).items():
            print(f"{name:7s} {key:40s} {value:.4g}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
