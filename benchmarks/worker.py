"""One benchmark measurement per process: ``python -m benchmarks.worker TASK JSON-ARGS`` prints one JSON line.

Why one process each: pythonfmu instances corrupt memory when many are created in one interpreter, and the peak
resident memory (``ru_maxrss``) of a process is then the peak of that measurement alone.
"""

from __future__ import annotations

import hashlib
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
REF_FILE = RESULTS / "reference_sine_dop853_1e-10.npz"


def ref_file(case: str) -> Path:
    """The cached accurate reference of a case (DOP853, rtol = atol = 1e-10)."""
    return REF_FILE if case == "sine" else RESULTS / f"reference_{case}_dop853_1e-10.npz"


def peak_mb() -> float:
    """Peak resident set size of this process [MB] (Linux: ru_maxrss in kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def clock():
    return time.perf_counter(), time.process_time()


def since(start):
    w, c = clock()
    return w - start[0], c - start[1]


# -- the accurate reference (truth for every error) --------------------------------------------------------------
def reference_source() -> str:
    """sha256 (16 hex digits) of the code a reference solve runs: the core model, the reference and the cases."""
    import vesselpf

    pkg = Path(vesselpf.__file__).parent
    files = sorted((pkg / "model").glob("*.py")) + [pkg / "analysis" / n for n in ("reference.py", "actuated.py")]
    h = hashlib.sha256()
    for f in files + [pkg / "cases.py"]:
        h.update(f.relative_to(pkg).as_posix().encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:16]


def accurate_reference(case: str = "sine"):
    """DOP853 at rtol = atol = 1e-10 (about 1e-9 m), computed once per case and per :func:`reference_source`, and
    cached in benchmarks/results (a cache of other code is solved again)."""
    from vesselpf.analysis.reference import ReferenceResult, solve_reference
    from vesselpf.cases import CASES

    path, source = ref_file(case), reference_source()
    if path.is_file():
        d = np.load(path)
        meta = json.loads(str(d["meta"]))
        if meta.get("source") == source:
            cols = {k.replace("__", "."): d[k] for k in d.files if k not in ("time", "meta")}
            return ReferenceResult(d["time"], cols, True), meta
    start = clock()
    ref = solve_reference(CASES[case], output_interval=0.5)
    wall, cpu = since(start)
    meta = {"wall_s": wall, "cpu_s": cpu, "nfev": ref.nfev, "method": "DOP853", "rtol": 1e-10, "atol": 1e-10}
    meta["source"] = source
    RESULTS.mkdir(parents=True, exist_ok=True)
    np.savez(path, time=ref.time, meta=json.dumps(meta), **{k.replace(".", "__"): v for k, v in ref.columns.items()})
    return ref, meta


def pivot_error(result, ref, case: str = "sine") -> float:
    """max over the run of the distance between the pivot points of ``result`` and ``ref`` at ``result``'s times."""
    from vesselpf.cases import CASES

    eps = CASES[case].hull.pivot_offset()
    t, tr = np.asarray(result.time), np.asarray(ref.time)
    keep = t <= tr[-1] + 1e-9
    c = {k: np.asarray(result.columns[k])[keep] for k in ("plant.x", "plant.y", "plant.psi")}
    px, py = c["plant.x"] + eps * np.cos(c["plant.psi"]), c["plant.y"] + eps * np.sin(c["plant.psi"])
    rx, ry = (np.interp(t[keep], tr, np.asarray(ref.columns[k])) for k in ("pivot.x", "pivot.y"))
    return float(np.max(np.hypot(px - rx, py - ry)))


def errors(result, ref, case: str = "sine") -> dict:
    from vesselpf.analysis.verify import compare, settled_errors

    c = compare(result, ref)
    return {
        "position_m": c["position"],
        "pivot_position_m": pivot_error(result, ref, case),
        "x_bp_m": c["controller.x_bp"],
        "y_bp_m": c["controller.y_bp"],
        "V_hat_mps": max(c["observer.Vx_hat"], c["observer.Vy_hat"]),
        "settled_m": settled_errors(result, 600.0),
    }


# -- tasks ------------------------------------------------------------------------------------------------------------
def task_reference(args):
    _, meta = accurate_reference(args.get("case", "sine"))
    return meta


def task_cosim(args):
    """The master on the sine: wall, CPU, error vs the reference, peak memory (optionally instrumented)."""
    from vesselpf.master.simulation import Simulation
    from vesselpf.runner import built_case

    ssp = built_case("sine")
    ref, _ = accurate_reference() if args.get("errors", True) else (None, None)
    step, stop, every = args["step"], args.get("stop", 1200.0), args.get("output_interval", 0.5)
    timers = instrument() if args.get("instrument") else None
    sim = Simulation(ssp, args.get("parameters"))
    start = clock()
    out = {
        "step": step,
        "stop": stop,
        "output_interval": every,
        "extrapolate": args.get("extrapolate") or [],
        "parameters": args.get("parameters") or {},
    }
    try:
        res = sim.run(
            step,
            stop,
            every,
            csv_path=args.get("csv"),
            extrapolate=args.get("extrapolate"),
            keep_rows=args.get("keep_rows", True),
        )
    except Exception as exc:
        out.update(failed=str(exc).split(" FMU log")[0][:160])
        res = getattr(exc, "result", None)
    wall, cpu = since(start)
    n = round(stop / step)
    out.update(
        wall_s=wall,
        cpu_s=cpu,
        steps=n,
        us_per_step_wall=wall / n * 1e6,
        us_per_step_cpu=cpu / n * 1e6,
        rtf_wall=stop / wall,
        rtf_cpu=stop / cpu,
        peak_mb=peak_mb(),
    )
    if ref is not None and res is not None and "failed" not in out:
        out.update(errors(res, ref))
    if timers is not None:
        out["breakdown_s"] = {k: v for k, v in sorted(timers.items())}
        out["calls"] = dict(CALLS)
    return out


CALLS: dict = {}


def instrument():
    """Wrap doStep, the propagation get/set and the recording get of every component with timers (seconds)."""
    from vesselpf.master import component as C

    timers: dict = {}
    pc = time.perf_counter

    def timed(key, fn):
        timers.setdefault(key, 0.0)
        CALLS.setdefault(key, 0)

        def wrapper(*a, **k):
            t = pc()
            try:
                return fn(*a, **k)
            finally:
                timers[key] += pc() - t
                CALLS[key] += 1

        return wrapper

    orig_step, orig_get, orig_set, orig_rec = (
        C.ComponentInstance.do_step,
        C.ComponentInstance.real_getter,
        C.ComponentInstance.real_setter,
        C.ComponentInstance.getter,
    )

    def do_step(self, t, h):
        key = f"doStep {self.name}"
        fn = self.__dict__.get("_timed_step")
        if fn is None:
            fn = self._timed_step = timed(key, lambda t, h: orig_step(self, t, h))
        return fn(t, h)

    C.ComponentInstance.do_step = do_step
    C.ComponentInstance.real_getter = lambda self, names: timed(f"get {self.name}", orig_get(self, names))

    def real_setter(self, names):
        s, arr = orig_set(self, names)
        return timed(f"set {self.name}", s), arr

    C.ComponentInstance.real_setter = real_setter
    C.ComponentInstance.getter = lambda self, names: timed(f"record {self.name}", orig_rec(self, names))
    orig_save = C.ComponentInstance.save_state

    def save_state(self):
        fn = self.__dict__.get("_timed_save")
        if fn is None:
            fn = self._timed_save = timed(f"fmi2GetFMUstate {self.name}", lambda: orig_save(self))
        return fn()

    C.ComponentInstance.save_state = save_state
    return timers


def task_core_loop(args):
    """The same model work without FMI: verify.zoh_loop (core functions, the co-simulation's hold semantics)."""
    from vesselpf.analysis.verify import zoh_loop
    from vesselpf.cases import SINE

    ref, _ = accurate_reference()
    start = clock()
    res = zoh_loop(SINE, args["step"], args.get("stop", 1200.0), 0.5)
    wall, cpu = since(start)
    out = {"step": args["step"], "wall_s": wall, "cpu_s": cpu, "complete": bool(res.complete)}
    out.update(errors(res, ref))
    return out


def task_monolithic(args):
    """solve_reference (solve_ivp-style stepping) at a loose tolerance: cost and error vs the accurate one."""
    from vesselpf.analysis.reference import solve_reference
    from vesselpf.cases import CASES

    case = args.get("case", "sine")
    ref, _ = accurate_reference(case)
    start = clock()
    res = solve_reference(CASES[case], output_interval=0.5, rtol=args["rtol"], atol=args["atol"], method=args["method"])
    wall, cpu = since(start)
    out = {
        "case": case,
        "method": args["method"],
        "rtol": args["rtol"],
        "atol": args["atol"],
        "wall_s": wall,
        "cpu_s": cpu,
        "nfev": res.nfev,
        "peak_mb": peak_mb(),
    }
    out.update(errors(res, ref, case))
    return out


def task_adaptive(args):
    """The master with the case's error-controlled steps (the default): CPU and wall of run() (instantiate .. last
    step), of loading the system too, steps taken and rejected, errors vs the accurate reference."""
    from vesselpf.master.simulation import Simulation
    from vesselpf.runner import built_case, stepping_of

    case = args.get("case", "sine")
    ref, _ = accurate_reference(case)
    timers = instrument() if args.get("instrument") else None
    load = clock()
    sim = Simulation(built_case(case))
    control = stepping_of(sim.spec, None, args.get("tolerance"), args.get("rtol"), args.get("max_step"))
    start = clock()
    res = sim.run(control, args.get("stop", sim.spec.stop_time), 0.5)
    wall, cpu = since(start)
    wall_all, cpu_all = since(load)
    stop = res.time[-1]
    out = {"case": case, "stop": stop, "wall_s": wall, "cpu_s": cpu, "wall_with_load_s": wall_all}
    out.update(cpu_with_load_s=cpu_all, rtf_cpu=stop / cpu, rtf_wall=stop / wall, peak_mb=peak_mb())
    out.update({k: v for k, v in res.step_log.summary().items()}, settings=control.__dict__)
    out["us_per_step_cpu"] = cpu / out["steps"] * 1e6
    out.update(errors(res, ref, case))
    if timers is not None:
        out["breakdown_s"], out["calls"] = dict(sorted(timers.items())), dict(CALLS)
    return out


def task_libcosim_accuracy(args):
    """The built-in sine in libcosim at a fixed step, with the controller's and observer's transfer_delay set to
    ``delay`` (0: off): settled path errors after ``settle`` s, from the controller's outputs."""
    import tempfile

    from vesselpf import osp
    from vesselpf.runner import built_case
    from vesselpf.ssp.write import single_binding_ssp

    step, stop, delay, who = args["step"], args["stop"], args.get("delay", 0.0), args.get("who", ["controller"])
    tmp = Path(tempfile.mkdtemp(prefix="bench_osp_"))
    overrides = {f"{c}.transfer_delay": delay for c in who} if delay else None
    ssp = single_binding_ssp(built_case("sine"), tmp / "sine.ssp", overrides)
    start = clock()
    tr = osp.run_libcosim(ssp, step, stop, 0.5, ["controller.x_bp", "controller.y_bp"])
    wall, cpu = since(start)
    t = np.asarray(tr.time)
    sel = t >= args.get("settle", 600.0)
    x, y = (np.abs(np.asarray(tr.columns[k]))[sel] for k in ("controller.x_bp", "controller.y_bp"))
    out = {"step": step, "stop": stop, "delay": delay, "who": who if delay else [], "wall_s": wall, "cpu_s": cpu}
    out.update(settled_x_bp_m=float(x.max()), settled_y_bp_m=float(y.max()), settled_m=float(max(x.max(), y.max())))
    out["us_per_step_cpu"] = cpu / round(stop / step) * 1e6
    return out


def task_fmpy_ssp(args):
    """fmpy's stock fmpy.ssp.simulate_ssp on the same .ssp (per-step cost only: it is not accurate here)."""
    from fmpy.ssp.simulation import simulate_ssp

    from vesselpf.runner import built_case

    ssp = built_case("sine")
    step, stop = args["step"], args["stop"]
    start = clock()
    out = {"step": step, "stop": stop}
    try:
        res = simulate_ssp(str(ssp), stop_time=stop, step_size=step)
        out["rows"] = int(len(res))
    except Exception as exc:
        out["failed"] = str(exc)[:160]
    wall, cpu = since(start)
    n = round(stop / step)
    out.update(
        wall_s=wall, cpu_s=cpu, us_per_step_wall=wall / n * 1e6, us_per_step_cpu=cpu / n * 1e6, peak_mb=peak_mb()
    )
    return out


def task_libcosim(args):
    """libcosimpy (OSP libcosim) on the same .ssp, one parameter set per component (vesselpf.osp)."""
    import tempfile

    from vesselpf import osp
    from vesselpf.runner import built_case

    step, stop = args["step"], args["stop"]
    tmp = Path(tempfile.mkdtemp(prefix="bench_osp_"))
    ssp = osp.single_binding_ssp(built_case("sine"), tmp / "sine.ssp")
    start = clock()
    traj = osp.run_libcosim(ssp, step, stop, args.get("output_interval", 0.5), ["plant.x", "plant.y"])
    wall, cpu = since(start)
    n = round(stop / step)
    return {
        "step": step,
        "stop": stop,
        "rows": len(traj.time) if hasattr(traj, "time") else None,
        "wall_s": wall,
        "cpu_s": cpu,
        "us_per_step_wall": wall / n * 1e6,
        "us_per_step_cpu": cpu / n * 1e6,
        "peak_mb": peak_mb(),
    }


TASKS = {name[5:]: fn for name, fn in globals().items() if name.startswith("task_")}

if __name__ == "__main__":
    task, raw = sys.argv[1], (sys.argv[2] if len(sys.argv) > 2 else "{}")
    result = TASKS[task](json.loads(raw))
    print("RESULT " + json.dumps(result), flush=True)
