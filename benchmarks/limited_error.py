"""``python -m benchmarks.limited_error [case] [stop]``: a case's co-simulation against its accurate monolithic
reference (default: sine-limited over its first 300 s), at fixed steps of 0.1 s and 0.05 s with the observer's and
the controller's pose carried along at the held velocities (``predict_pose = 1``) and on the trend of the last two
samples (2, the default), then with the default error-controlled steps (docs/master.md, docs/performance.md)."""

from __future__ import annotations

import json
import sys
import time

from .worker import accurate_reference, pivot_error

HELD_VELOCITIES = {"controller.predict_pose": 1, "observer.predict_pose": 1}


def main(argv=None) -> int:
    from vesselpf.runner import simulate

    args = argv if argv is not None else sys.argv[1:]
    case = args[0] if args else "sine-limited"
    stop = float(args[1]) if len(args) > 1 else 300.0
    ref, _ = accurate_reference(case)
    runs = [dict(step=h, parameters=p) for h in (0.1, 0.05) for p in (HELD_VELOCITIES, {})] + [{}]
    for kw in runs:
        c0 = time.process_time()
        r = simulate(case, stop=stop, **kw)
        cpu = time.process_time() - c0
        mode = 1 if kw.get("parameters") else 2
        out = {"case": case, "stop": stop, "step": kw.get("step", "error-controlled"), "predict_pose": mode}
        out.update({"pivot_position_m": pivot_error(r, ref, case), "cpu_s": cpu})
        print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
