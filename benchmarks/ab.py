"""``python -m benchmarks.ab REV [case ...] [--runs N] [--step H --stop T]``: this tree against revision REV.

Each case's default run (or a fixed step ``--step`` up to ``--stop``), N times per tree in interleaved rounds (A, B,
A, B, ...), each in its own process with the tree's ``src`` first on the path (the built-in cases are built from that
tree's sources). Reports every run's CPU time of ``Simulation.run``, the least and the median per tree, and their
ratios (this tree / REV): on this shared machine only ratios of interleaved runs mean anything.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: what each run does (a child process): build the case, run it, print its CPU time and steps
_RUN = """
import json, os, sys, time
from vesselpf.master.simulation import Simulation
from vesselpf.runner import built_case, stepping_of
case, step, stop = sys.argv[1], sys.argv[2], sys.argv[3]
sim = Simulation(built_case(case))
control = stepping_of(sim.spec) if step == "default" else float(step)
stop = sim.spec.stop_time if stop == "default" else float(stop)
t = time.process_time()
result = sim.run(control, stop, 0.5)
cpu = time.process_time() - t
steps = len(result.step_log.sizes) if result.step_log is not None else round(stop / control)
print("AB " + json.dumps({"cpu_s": cpu, "steps": steps}), flush=True)
os._exit(0)
"""


def run_once(src: Path, case: str, step: str, stop: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src))
    proc = subprocess.run([sys.executable, "-c", _RUN, case, step, stop], env=env, capture_output=True, text=True)
    for line in proc.stdout.splitlines():
        if line.startswith("AB "):
            return json.loads(line[3:])
    raise RuntimeError(f"{src}: {case} failed: {proc.stderr.strip()[-400:]}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.ab")
    ap.add_argument("rev", help="the git revision to compare with (e.g. a commit before a change)")
    ap.add_argument("cases", nargs="*", default=["sine", "sine-limited"])
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--step", default="default", help="a fixed macro step [s] (default: the case's own steps)")
    ap.add_argument("--stop", default="default")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        other = Path(tmp) / "rev"
        subprocess.run(["git", "worktree", "add", "-q", "--detach", str(other), a.rev], cwd=ROOT, check=True)
        try:
            trees = {"this": ROOT / "src", a.rev: other / "src"}
            cpu: dict = {(c, t): [] for c in a.cases for t in trees}
            steps: dict = {}
            for k in range(a.runs):
                for case in a.cases:
                    for tree, src in trees.items():
                        out = run_once(src, case, a.step, a.stop)
                        cpu[(case, tree)].append(out["cpu_s"])
                        steps[(case, tree)] = out["steps"]
                        print(f"round {k + 1}: {case} {tree}: {out['cpu_s']:.3f} s, {out['steps']} steps", flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(other)], cwd=ROOT, check=False)
    print(f"\n| case | this tree: CPU [s] (least, median) | {a.rev}: CPU [s] | ratio least, median | steps |")
    print("|---|---|---|---|---|")
    for case in a.cases:
        mine, theirs = cpu[(case, "this")], cpu[(case, a.rev)]
        runs = ", ".join(f"{v:.2f}" for v in mine), ", ".join(f"{v:.2f}" for v in theirs)
        lo = min(mine) / min(theirs)
        med = statistics.median(mine) / statistics.median(theirs)
        print(
            f"| {case} | {runs[0]} ({min(mine):.2f}, {statistics.median(mine):.2f}) | {runs[1]} "
            f"({min(theirs):.2f}, {statistics.median(theirs):.2f}) | {lo:.2f}, {med:.2f} | "
            f"{steps[(case, 'this')]} vs {steps[(case, a.rev)]} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
