"""``python -m benchmarks [--quick] [--jobs N]``: every benchmark of docs/performance.md, then the doc's tables.

Each measurement runs in its own process (``benchmarks.worker``); raw results go to
``benchmarks/results/latest.json``, the figure to ``docs/figures/accuracy_cost.png``, the tables to
``benchmarks/results/tables.md`` (pasted into docs/performance.md). ``--quick``: shorter runs (smoke test).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
FIGURE = ROOT / "docs" / "figures" / "accuracy_cost.png"

CURVE_STEPS = (0.2, 0.1, 0.05, 0.04, 0.025, 0.02, 0.01, 0.005, 0.004)  # 0.004: where ZOH reaches 0.1 m
FOH_STEPS = (0.02, 0.01, 0.005)
MONOLITHIC = (("DOP853", 1e-3), ("DOP853", 1e-4), ("DOP853", 1e-5), ("LSODA", 1e-4), ("LSODA", 1e-5), ("LSODA", 1e-6))
LONG = (600.0, 1200.0, 2400.0, 4800.0)


def run_task(task: str, args: dict) -> dict:
    cmd = [sys.executable, "-m", "benchmarks.worker", task, json.dumps(args)]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            out = json.loads(line[7:])
            out["task"] = task
            return out
    return {"task": task, "args": args, "failed": f"exit {proc.returncode}: {proc.stderr.strip()[-300:]}"}


def speed_probe(repeat: int = 10, n: int = 50000) -> float:
    """CPU µs per iteration of a fixed pure-Python loop (math and float arithmetic, no project code), the least of
    ``repeat``: how fast this shared machine runs Python at the moment, to tell a slow hour from a slower change."""
    import math

    best = math.inf
    for _ in range(repeat):
        c0, s = time.process_time(), 0.0
        for i in range(n):
            x = i * 1e-3
            s += math.sin(x) * math.cos(x) + x * x / (1.0 + x)
        best = min(best, time.process_time() - c0)
    return 1e6 * best / n


def machine() -> dict:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import fmpy

    return {
        "date": time.strftime("%Y-%m-%d %H:%M %Z"),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "load_avg_at_start": os.getloadavg(),
        "speed_probe_us_at_start": speed_probe(),
        "python": platform.python_version(),
        "fmpy": getattr(fmpy, "__version__", "?"),
        "platform": platform.platform(),
    }


def job_list(q: bool, stop: float, tmp: Path) -> list:
    """(label, task, arguments) of every measurement (``q``: the quick smoke-test variant)."""
    jobs = [
        ("sine", "cosim", {"step": 0.02, "stop": stop}),
        ("sine_instrumented", "cosim", {"step": 0.02, "stop": stop, "instrument": True, "errors": False}),
        ("core_loop", "core_loop", {"step": 0.02, "stop": stop}),
        ("fmpy_ssp", "fmpy_ssp", {"step": 0.02, "stop": 10.0 if q else 100.0}),
        ("libcosim", "libcosim", {"step": 0.02, "stop": 10.0 if q else 100.0}),
    ]
    jobs += [
        (f"monolithic {m} {tol:g}", "monolithic", {"method": m, "rtol": tol, "atol": tol})
        for m, tol in (MONOLITHIC[:1] if q else MONOLITHIC)
    ]
    jobs += [
        (f"curve zoh {h:g}", "cosim", {"step": h, "stop": stop, "output_interval": 1.0})
        for h in (CURVE_STEPS[:6] if q else CURVE_STEPS)
    ]
    jobs += [
        (f"curve foh {h:g}", "cosim", {"step": h, "stop": stop, "output_interval": 1.0, "extrapolate": ["plant"]})
        for h in (FOH_STEPS[:1] if q else FOH_STEPS)
    ]
    coarse = {"controller.max_substep": 0.02, "plant.max_substep": 0.02}
    jobs += [
        (f"substeps 0.02 {h:g}", "cosim", {"step": h, "stop": stop, "output_interval": 1.0, "parameters": coarse})
        for h in (0.02,)
    ]  # at h <= 0.01 s the substep is the macro step either way
    jobs += [
        (
            f"long {s:g}",
            "cosim",
            {
                "step": 0.02,
                "stop": s / (20.0 if q else 1.0),
                "output_interval": 0.5,
                "errors": False,
                "keep_rows": False,
                "csv": str(tmp / f"long{s:g}.csv"),
            },
        )
        for s in LONG
    ]
    jobs.append(
        (
            "long 4800 rows kept",
            "cosim",
            {
                "step": 0.02,
                "stop": LONG[-1] / (20.0 if q else 1.0),
                "output_interval": 0.5,
                "errors": False,
                "csv": str(tmp / "long_kept.csv"),
            },
        )
    )

    return jobs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks")
    ap.add_argument("--quick", action="store_true", help="short runs (a smoke test, not the documented numbers)")
    ap.add_argument("--jobs", type=int, default=2, help="measurements run at once (default 2)")
    a = ap.parse_args(argv)
    q = a.quick
    stop = 60.0 if q else 1200.0
    RESULTS.mkdir(parents=True, exist_ok=True)
    info = machine()
    print(f"machine: {info}", flush=True)
    print("reference:", run_task("reference", {}), flush=True)  # computes and caches the truth once

    tmp = Path(tempfile.mkdtemp(prefix="vesselpf_bench_"))
    jobs = job_list(q, stop, tmp)

    def one(job):
        label, task, args = job
        t = time.time()
        out = run_task(task, args)
        out["label"] = label
        print(
            f"{label}: {time.time() - t:.0f} s  "
            f"{json.dumps({k: v for k, v in out.items() if k not in ('breakdown_s', 'calls')})}",
            flush=True,
        )
        return out

    with ThreadPoolExecutor(max_workers=a.jobs) as pool:
        results = list(pool.map(one, sorted(jobs, key=lambda j: -cost_hint(j))))
    doc = {"machine": info, "quick": q, "jobs": a.jobs, "results": {r["label"]: r for r in results}}
    out = RESULTS / ("quick.json" if q else "latest.json")
    out.write_text(json.dumps(doc, indent=1) + "\n")
    from .report import figure, tables

    if not q:
        figure(doc, FIGURE)
    percall = subprocess.run([sys.executable, "-m", "benchmarks.percall"], cwd=ROOT, capture_output=True, text=True)
    text = tables(doc) + "\n### CPU per call (`python -m benchmarks.percall`, run after the above)\n\n" + percall.stdout
    (RESULTS / ("quick.md" if q else "tables.md")).write_text(text)
    print(text)
    return 0


def cost_hint(job) -> float:
    """Rough CPU seconds (longest first, so two workers finish together)."""
    _, task, args = job
    if task == "cosim":
        return args["stop"] / args["step"] * 3e-4
    return {"monolithic": 20.0, "core_loop": 10.0}.get(task, 5.0)


if __name__ == "__main__":
    sys.exit(main())
