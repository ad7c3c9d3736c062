"""``python -m benchmarks.targets``: the figures of issue 13 side by side, in one run, one measurement at a time.

The cases with their default (error-controlled) steps against every monolithic solve of the same loop (scipy,
methods and tolerances below), the CPU per macro step at the fixed step 0.02 s, and libcosim's settled errors with and
without the controller's and observer's ``transfer_delay``. Each measurement in its own process
(``benchmarks.worker``); raw results to ``benchmarks/results/targets.json``, the tables to ``targets.md``.

The CPU time of this shared machine varies by up to 2x within an hour, more than the differences measured here (the
header gives a speed probe of plain Python at the start and the end, to tell a slow hour from a slower code): the
timed measurements (the default runs, the monolithic solves, the fixed step) run :data:`REPEAT` times, in interleaved
rounds, and report the least CPU time of their runs (every run's is in the JSON, ``cpu_s_runs``); the ratios compare
those. Everything else a run reports (steps, errors) is the same in every repetition, or the result says so.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from .__main__ import RESULTS, machine, run_task, speed_probe

#: monolithic solves compared with each case (method, rtol = atol)
MONOLITHIC = {
    "sine": (
        ("BDF", 1e-4),
        ("BDF", 3e-5),
        ("BDF", 1e-5),
        ("BDF", 3e-6),
        ("Radau", 1e-3),
        ("Radau", 3e-4),
        ("Radau", 1e-4),
        ("LSODA", 1e-6),
        ("LSODA", 1e-7),
        ("LSODA", 1e-8),
        ("RK23", 1e-3),
        ("RK45", 1e-3),
        ("DOP853", 1e-3),
    ),
    "zigzag": (("BDF", 1e-4), ("BDF", 3e-5), ("BDF", 1e-5), ("Radau", 1e-3), ("Radau", 3e-4), ("LSODA", 1e-7)),
}
#: the cases with actuator limits (issue 11): their default runs against their accurate reference
LIMITED = ("sine-limited", "zigzag-limited")
#: runs of each timed measurement (interleaved rounds; the least CPU time is reported)
REPEAT = 3
#: the tasks whose CPU time is compared (repeated); the references, libcosim and the instrumented run go once
TIMED = ("adaptive", "monolithic", "cosim")


def jobs(quick: bool) -> list:
    """(label, task, arguments) of every measurement; ``quick``: one solve per case, 100 s in libcosim."""
    out = [(f"reference {c}", "reference", {"case": c}) for c in (*MONOLITHIC, *LIMITED)]
    out += [(f"adaptive {c}", "adaptive", {"case": c}) for c in (*MONOLITHIC, *LIMITED)]
    out.append(("adaptive sine instrumented", "adaptive-instrumented", {"case": "sine", "instrument": True}))
    out += [
        (f"monolithic {c} {m} {tol:g}", "monolithic", {"case": c, "method": m, "rtol": tol, "atol": tol})
        for c, solves in MONOLITHIC.items()
        for m, tol in (solves[:1] if quick else solves)
    ]
    out.append(("fixed 0.02", "cosim", {"step": 0.02, "stop": 100.0 if quick else 1200.0, "errors": not quick}))
    stop = 100.0 if quick else 1200.0
    for label, delay, who in (
        ("off", 0.0, []),
        ("controller", 0.02, ["controller"]),
        ("controller+observer", 0.02, ["controller", "observer"]),
    ):
        out.append(
            (
                f"libcosim {label}",
                "libcosim_accuracy",
                {"step": 0.02, "stop": stop, "delay": delay, "who": who, "settle": 0.5 * stop},
            )
        )
    return out


def least_cpu(runs: list[dict]) -> dict:
    """One measurement's result from its repeated ``runs``: the first run's, with the least CPU and wall time of all
    (and the rates and per-step figures from them), every run's CPU in ``cpu_s_runs``, and ``differs`` naming the
    figures other than times that were not the same in every run."""
    ok = [r for r in runs if "cpu_s" in r]
    if not ok:
        return runs[0]
    out = dict(ok[0])
    for key in ("cpu_s", "wall_s", "cpu_with_load_s", "wall_with_load_s"):
        if key in out:
            out[key] = min(r[key] for r in ok)
    out["cpu_s_runs"] = [r["cpu_s"] for r in ok]
    steps, stop = out.get("steps"), out.get("stop")
    if stop:
        out["rtf_cpu"], out["rtf_wall"] = stop / out["cpu_s"], stop / out["wall_s"]
    if steps and "us_per_step_cpu" in out:
        out["us_per_step_cpu"] = out["cpu_s"] / steps * 1e6
    timing = ("cpu", "wall", "rtf", "us_per_step", "peak_mb")
    differs = sorted(
        k for k in out if not k.startswith(timing) and k != "cpu_s_runs" and any(r.get(k) != out[k] for r in ok)
    )
    if differs:
        out["differs"] = differs
    return out


def _cheapest(R: dict, case: str, error: float):
    """The monolithic solve of ``case`` with the least CPU among those at least as accurate as ``error``."""
    rows = [r for k, r in R.items() if k.startswith(f"monolithic {case} ") and r.get("pivot_position_m", 1e9) <= error]
    return min(rows, key=lambda r: r["cpu_s"]) if rows else None


def _solve_rows(R: dict, case: str) -> list:
    L = [
        f"#### {case}: the default run and every monolithic solve",
        "",
        "| run | CPU [s] | wall [s] | pivot position error [m] | note |",
        "|---|---|---|---|---|",
    ]
    a = R.get(f"adaptive {case}", {})
    if "cpu_s" in a:
        L.append(
            f"| co-simulation, error-controlled (default) | {a['cpu_s']:.2f} | {a['wall_s']:.2f} | "
            f"{a['pivot_position_m']:.3g} | {a['steps']} steps ({a['rejected']} rejected), "
            f"{a['rtf_cpu']:.0f}x real time (CPU); loading the system too: {a['cpu_with_load_s']:.2f} s CPU |"
        )
    for k, r in R.items():
        if k.startswith(f"monolithic {case} ") and "cpu_s" in r:
            L.append(
                f"| {r['method']} rtol = atol = {r['rtol']:g} | {r['cpu_s']:.2f} | {r['wall_s']:.2f} | "
                f"{r['pivot_position_m']:.3g} | {r['nfev']} RHS evaluations |"
            )
    return [*L, ""]


def _target_rows(R: dict) -> list:
    L = ["| target | measured (this run) | met? |", "|---|---|---|"]
    for case in MONOLITHIC:
        a = R.get(f"adaptive {case}", {})
        if "cpu_s" not in a:
            L.append(f"| {case} default run | failed: {a.get('failed', '')[:100]} | no |")
            continue
        err, best = a["pivot_position_m"], _cheapest(R, case, a["pivot_position_m"])
        L.append(f"| {case}: within 0.1 m of the monolithic solution | {err:.3g} m | {'yes' if err <= 0.1 else 'no'} |")
        if case == "sine":
            L.append(
                f"| sine: >= 300x real time (CPU) | {a['rtf_cpu']:.0f}x ({a['cpu_s']:.2f} s) | "
                f"{'yes' if a['rtf_cpu'] >= 300 else 'no'} |"
            )
        if best is not None:
            ok = a["cpu_s"] <= best["cpu_s"]
            L.append(
                f"| {case}: CPU <= cheapest monolithic solve at least as accurate | {a['cpu_s']:.2f} s vs "
                f"{best['method']} {best['rtol']:g}: {best['cpu_s']:.2f} s ({best['pivot_position_m']:.3g} m); "
                f"ratio {a['cpu_s'] / best['cpu_s']:.2f} | {'yes' if ok else 'no'} |"
            )
    for case in LIMITED:
        a = R.get(f"adaptive {case}", {})
        if "cpu_s" not in a:
            L.append(f"| {case} default run | failed: {a.get('failed', '')[:100]} | no |")
            continue
        ok = a["rtf_cpu"] >= 1000 and a["pivot_position_m"] <= 0.1
        L.append(
            f"| {case}: >= 1000x real time (CPU) within 0.1 m of the monolithic solution | {a['rtf_cpu']:.0f}x "
            f"({a['cpu_s']:.2f} s, {a['steps']} steps), {a['pivot_position_m']:.3g} m | {'yes' if ok else 'no'} |"
        )
    f = R.get("fixed 0.02", {})
    if "us_per_step_cpu" in f:
        L.append(
            f"| CPU per macro step, fixed step 0.02 s | {f['us_per_step_cpu']:.0f} µs | "
            f"{'yes' if f['us_per_step_cpu'] <= 100 else 'no'} |"
        )
    for k, r in R.items():
        if k.startswith("libcosim ") and "settled_m" in r:
            met = "yes" if r["settled_m"] < 1e-3 else "no"
            L.append(
                f"| libcosim, h = 0.02 s, transfer_delay on {', '.join(r['who']) or 'no FMU'}: settled "
                f"max(\\|x_b/p\\|, \\|y_b/p\\|) < 1 mm | {r['settled_m']:.3g} m | {met if r['who'] else '—'} |"
            )
    return [*L, ""]


def _breakdown_rows(R: dict) -> list:
    b = R.get("adaptive sine instrumented", {})
    if "breakdown_s" not in b:
        return []
    tot, n = b["wall_s"], b["steps"]
    L = [
        "#### Where the default sine run's time goes (wall-clock timers around every FMI call; instrumented run)",
        "",
        "The getReal of each component includes the row at the output times: the propagation fetches it then.",
        "",
        f"{tot:.2f} s wall ({b['cpu_s']:.2f} s CPU) for {n} accepted macro steps.",
        "",
        "| part | s | % | calls | µs per macro step |",
        "|---|---|---|---|---|",
    ]
    acc = 0.0
    for k, v in b["breakdown_s"].items():
        if not b["calls"].get(k):  # e.g. the rows' own fetches, which the propagation makes at output times
            continue
        acc += v
        L.append(f"| {k} | {v:.3f} | {100 * v / tot:.1f} | {b['calls'].get(k, 0)} | {1e6 * v / n:.1f} |")
    L.append(
        f"| the master's loop, error estimate, state saving, recording, timers (rest) | {tot - acc:.3f} | "
        f"{100 * (tot - acc) / tot:.1f} | | {1e6 * (tot - acc) / n:.1f} |"
    )
    return [*L, ""]


def tables(doc: dict) -> str:
    m, R = doc["machine"], doc["results"]
    head = (
        f"Measured {m['date']} on {m['cpu']} ({m['cores']} cores, load average at start "
        f"{', '.join(f'{v:.1f}' for v in m['load_avg_at_start'])}; at the end "
        f"{', '.join(f'{v:.1f}' for v in doc['load_avg_at_end'])}), Python {m['python']}, one measurement at a time"
        f"{' (QUICK: short runs)' if doc['quick'] else ''}; CPU times: the least of "
        f"{doc.get('repeat', 1)} interleaved runs of each measurement."
    )
    if "speed_probe_us_at_start" in m:
        head += (
            f" Python speed probe (`benchmarks.__main__.speed_probe`, a fixed loop without project code): "
            f"{m['speed_probe_us_at_start']:.3f} µs at the start, {doc['speed_probe_us_at_end']:.3f} µs at the end."
        )
    differing = [f"{k} ({', '.join(r['differs'])})" for k, r in R.items() if r.get("differs")]
    if differing:
        head += f" Not the same in every run: {'; '.join(differing)}."
    L = [head, "", "#### Targets of issue 13", "", *_target_rows(R)]
    for case in MONOLITHIC:
        L += _solve_rows(R, case)
    L += _breakdown_rows(R)
    return "\n".join(L) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.targets")
    ap.add_argument("--quick", action="store_true", help="short runs (a smoke test, not the documented numbers)")
    a = ap.parse_args(argv)
    RESULTS.mkdir(parents=True, exist_ok=True)
    info = machine()
    print(f"machine: {info}", flush=True)
    todo, runs = jobs(a.quick), {}
    rounds = 1 if a.quick else REPEAT
    for k in range(rounds):
        for label, task, args in todo:
            if k > 0 and task not in TIMED:
                continue
            t = time.time()
            out = run_task(task.removesuffix("-instrumented"), args)
            runs.setdefault(label, []).append(out)
            print(f"{label} ({k + 1}/{rounds}): {time.time() - t:.0f} s {json.dumps(out)[:300]}", flush=True)
    results = {label: least_cpu(r) for label, r in runs.items()}
    import os

    doc = {"machine": info, "quick": a.quick, "repeat": rounds, "results": results, "load_avg_at_end": os.getloadavg()}
    doc["speed_probe_us_at_end"] = speed_probe()
    name = "targets_quick" if a.quick else "targets"
    (RESULTS / f"{name}.json").write_text(json.dumps(doc, indent=1) + "\n")
    text = tables(doc)
    (RESULTS / f"{name}.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
