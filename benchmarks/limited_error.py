"""``python -m benchmarks.limited_error [case]``: the limited case's co-simulation against its accurate monolithic
reference over the first 300 s, at fixed steps of 0.02 s and 0.005 s and with error-controlled steps at tenfold
tighter tolerances than the case's (docs/performance.md: the error is the steering gear's switching timed by the
communication points, first order in the step)."""

from __future__ import annotations

import json
import sys
import time

from .worker import accurate_reference, pivot_error


def main(argv=None) -> int:
    from vesselpf.runner import simulate

    case = (argv if argv is not None else sys.argv[1:] or ["sine-limited"])[0]
    ref, _ = accurate_reference(case)
    for kw in (dict(step=0.02), dict(step=0.005), dict(tolerance=2e-4, rtol=2e-3, max_step=0.25)):
        c0 = time.process_time()
        r = simulate(case, stop=300.0, **kw)
        cpu = time.process_time() - c0
        out = {"case": case, **kw, "pivot_position_m": pivot_error(r, ref, case), "cpu_s": cpu}
        print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
