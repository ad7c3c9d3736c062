"""Measure the libcosim numbers of docs/interoperability.md (needs libcosimpy and gcc for the native hull).

    python scripts/measure_interop.py            # a few minutes

The sine with the native C hull swapped in (tests/native), 300 s, at macro steps 0.02 s and 0.01 s, in our master
and in libcosim: the largest difference of the path variable theta, and the final |x_b/p|, |y_b/p| of each; then
the built-in sine (the archive `vesselpf build` writes) in libcosim.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "native"))

STOP, EVERY = 300.0, 10.0
RECORD = ["controller.x_bp", "controller.y_bp", "controller.theta", "observer.Vx_hat", "observer.Vy_hat"]


def main() -> int:
    import native_tools as nt

    from vesselpf import osp
    from vesselpf.fmu.build import build_fmus
    from vesselpf.hulls.swap import swap_hull
    from vesselpf.master import run
    from vesselpf.ssp.systems import pack_case_archives

    with tempfile.TemporaryDirectory() as td:
        d = Path(td)
        fmus = build_fmus(d / "fmus")
        hull = nt.hull_builder().build(d / "TheirHull.fmu", "TheirHull")
        theirs = swap_hull(
            hull, ROOT / "examples/native_hull/their_hull.toml", ROOT / "ssp/sine/vessel.ssv", d / "t.ssp", "sine", fmus
        )
        for step in (0.02, 0.01):
            ours = run(theirs, step=step, stop=STOP, output_interval=EVERY)
            cosim = osp.run_libcosim(theirs, step, STOP, EVERY, RECORD)
            dtheta = np.max(
                np.abs(np.asarray(cosim.columns["controller.theta"]) - ours.columns["controller.theta"][1:])
            )
            print(f"swapped sine, step {step:g} s: max |theta_libcosim - theta_ours| = {dtheta:.3g} m")
            for label, cols in (("ours", ours.columns), ("libcosim", cosim.columns)):
                x, y = abs(cols["controller.x_bp"][-1]), abs(cols["controller.y_bp"][-1])
                print(f"  {label:9s} final |x_b/p| = {x:.3g} m, |y_b/p| = {y:.3g} m")
        sine = [p for p in pack_case_archives(d / "dist", fmus) if p.name == "sine.ssp"][0]
        tr = osp.run_libcosim(sine, 0.02, STOP, EVERY, RECORD)
        x, y = abs(tr.columns["controller.x_bp"][-1]), abs(tr.columns["controller.y_bp"][-1])
        vx, vy = tr.columns["observer.Vx_hat"][-1], tr.columns["observer.Vy_hat"][-1]
        print(
            f"built-in sine in libcosim, 0.02 s, {STOP:g} s: t_end = {tr.time[-1]:g} s, final |x_b/p| = {x:.3g} m, "
            f"|y_b/p| = {y:.3g} m, V_hat = ({vx:.4g}, {vy:.4g}) m/s"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
