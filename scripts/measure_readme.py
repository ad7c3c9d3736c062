"""Measure the README's tables of the case studies: each built-in case run with its defaults (as `vesselpf run`).

    python scripts/measure_readme.py [sine zigzag sine-limited zigzag-limited]   # about a minute in all

Per case: the macro steps taken and the CPU time of the run, the path errors over the last 100 s and when they fall
below 0.01 m for good, the current-estimate error and |u_r - u_rd| over the last 100 s, min C_r; for a case with
actuators the rudder, rudder-rate and thrust extremes and the zig-zag's corner and re-convergence times
(``vesselpf.analysis.limited.summarize``).
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time

import numpy as np

from vesselpf.analysis.limited import summarize
from vesselpf.cases import CASES, ZIGZAG_CORNER
from vesselpf.runner import simulate


def measure(name: str) -> dict:
    case = CASES[name]
    cpu0 = time.process_time()
    r = simulate(name)
    cpu = time.process_time() - cpu0
    last = r.time >= r.time[-1] - 100.0
    c = r.columns
    vx, vy = case.current.after if "zigzag" in name else case.current.before
    out = {
        "steps": len(r.step_log.sizes) if r.step_log is not None else round(r.time[-1] / r.step),
        "cpu_s": cpu,
        "last100_abs_x_bp": float(np.abs(c["controller.x_bp"][last]).max()),
        "last100_abs_y_bp": float(np.abs(c["controller.y_bp"][last]).max()),
        "last100_current_error": float(
            np.hypot(c["observer.Vx_hat"][last] - vx, c["observer.Vy_hat"][last] - vy).max()
        ),
        "last100_abs_u_r_error": float(np.abs(c["plant.u_r"][last] - case.gains.u_rd).max()),
        "min_C_r": float(np.min(c["controller.C_r"])),
    }
    s = summarize(r, ZIGZAG_CORNER if "zigzag" in name else None, tol=0.01)
    out.update({k: float(v) for k, v in dataclasses.asdict(s).items()})
    out["max_rudder_deg"], out["max_rudder_rate_deg_s"] = np.degrees(s.max_rudder), np.degrees(s.max_rudder_rate)
    return out


if __name__ == "__main__":
    for name in sys.argv[1:] or ["sine", "zigzag", "sine-limited", "zigzag-limited"]:
        print(name, json.dumps(measure(name), indent=1), flush=True)
