"""``python -m benchmarks.percall``: CPU µs per FMI call on the instantiated case FMUs, and per core-model call.

Prints a markdown table. FMU part: the four sine FMUs instantiated and initialised with their default parameters,
each call repeated N times (``time.process_time``). Core part: the same model functions called directly (no FMI).
"""

from __future__ import annotations

import os
import time

N = 20000


def bench(rows, label, fn, n=N):
    c0 = time.process_time()
    for _ in range(n):
        fn()
    rows.append((label, 1e6 * (time.process_time() - c0) / n))


def core_rows(rows):
    from vesselpf.cases import SINE
    from vesselpf.model.control import Controller
    from vesselpf.model.integrate import integrate
    from vesselpf.model.observer import estimate, initial_state, observer_rhs
    from vesselpf.model.paths import make_path
    from vesselpf.model.plant import generalized_force, plant_rhs

    hull, k = SINE.hull, SINE.observer
    ctl = Controller(hull, make_path(1), SINE.gains)
    plant = SINE.initial_cg()
    obs = initial_state(plant[0], plant[1])
    est = estimate(k, obs, *plant[:5]).current
    force, cur = generalized_force(hull, 1e5, 0.01), SINE.current1
    bench(rows, "core: Controller.evaluate", lambda: ctl.evaluate(0.0, plant, est))
    bench(
        rows,
        "core: Controller.advance_theta (0.02 s, substep 0.01 s)",
        lambda: ctl.advance_theta(0.0, plant, 0.0, 0.0, 0.02, 0.01, predict=True),
    )
    bench(rows, "core: SinePath.point", lambda: ctl.path.point(100.0))
    bench(
        rows,
        "core: plant RK4 over 0.02 s (2 substeps)",
        lambda: integrate(lambda s: plant_rhs(hull, s, force, cur), plant, 0.02, 0.01),
    )
    bench(
        rows,
        "core: observer RK4 over 0.02 s (2 substeps)",
        lambda: integrate(lambda s: observer_rhs(k, s, *plant[:5]), obs, 0.02, 0.01),
    )


def fmu_rows(rows):
    from vesselpf.master.simulation import Simulation
    from vesselpf.runner import built_case

    sim = Simulation(built_case("sine"))
    cs = sim.components
    for c in cs.values():
        c.instantiate()
        c.setup(0.0, 1e6)
    for c in cs.values():
        c.enter_initialization()
    for c in cs.values():
        c.exit_initialization()
    cur, plant, obs, ctl = cs["current"], cs["plant"], cs["observer"], cs["controller"]
    bench(rows, "FMI: current doStep (trivial model), master's direct call", lambda: cur.do_step(0.0, 0.02))
    bench(
        rows,
        "FMI: current doStep through fmpy's FMU2Slave.fmi2DoStep",
        lambda: cur.fmu.fmi2DoStep(cur.fmu.component, 0.0, 0.02, 1),
    )
    bench(rows, "FMI: current getReal, 3 values, master's getter", cur.real_getter(["V_x", "V_y", "switched"]))
    vrs = [cur.info.variables[v].vr for v in ("V_x", "V_y", "switched")]
    bench(rows, "FMI: current getReal, 3 values, fmpy's FMU2Slave.getReal", lambda: cur.fmu.getReal(vrs))
    bench(rows, "FMI: current setReal, 1 value", cur.real_setter(["theta"])[0])
    bridge_rows(rows, cur, vrs)
    bench(rows, "FMI: plant getReal, 6 states", plant.real_getter(["x", "y", "psi", "u_r", "v_r", "r"]))
    s, arr = plant.real_setter(["T_u", "T_r"])
    arr[0] = 1e5
    bench(rows, "FMI: plant setReal, 2 values", s)
    bench(rows, "FMU: plant doStep 0.02 s", lambda: plant.do_step(0.0, 0.02))
    bench(rows, "FMU: observer doStep 0.02 s", lambda: obs.do_step(0.0, 0.02))
    so, ao = ctl.real_setter(["x"])
    ao[0] = 10.0
    gt = ctl.real_getter(["T_u", "T_r"])

    def evaluate():
        so()
        gt()

    def full():
        so()
        gt()
        ctl.do_step(0.0, 0.02)

    bench(rows, "FMU: controller setReal x + getReal T_u, T_r (evaluates)", evaluate)
    bench(rows, "FMU: controller set + get + doStep 0.02 s", full)


def bridge_rows(rows, cur, vrs):
    """The same calls on the current's Python object inside the FMU (found through ``gc``): what the master's call
    costs beyond it is fmpy's ctypes call and pythonfmu's C++ layer (the GIL, a Python list built value by value,
    the method looked up by name, the log queue checked), the same for every pythonfmu FMU."""
    import gc

    slave = next(o for o in gc.get_objects() if type(o).__name__ == "OceanCurrent")
    bench(rows, "Python inside the FMU: current get_real, 3 values", lambda: slave.get_real(vrs))
    bench(rows, "Python inside the FMU: current do_step", lambda: slave.do_step(0.0, 0.02))


if __name__ == "__main__":
    rows = []
    core_rows(rows)
    fmu_rows(rows)
    print("| call | CPU µs per call |\n|---|---|")
    for label, us in rows:
        print(f"| {label} | {us:.1f} |")
    os._exit(0)  # pythonfmu instances are not freed (docs/master.md): skip the interpreter's teardown
