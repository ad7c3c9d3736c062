"""``vesselpf verify``: the co-simulation against the monolithic reference, macro-step convergence, the paper's theory.

* :func:`compare` — max |difference| of position, heading, path errors and current estimate on common times;
* :func:`theory_checks` — V = (x_b/p^2 + y_b/p^2)/2 non-increasing once the observer has converged, the observer's
  W(t) non-increasing on each constant-current interval, ||V~_c|| <= sqrt(max k2/min k2) V_max, psi~ and r~
  converging, |V_N_hat| < u_rd (section ``COG-subsec:obs`` and the proof of the theorem);
* :func:`convergence` — error against the reference over a range of macro steps, with the fitted order;
* :func:`global_grid` — initial poses far from the path (reference at moderate tolerance): do the errors converge?

:func:`zoh_loop` is a fixed-step monolithic loop with exactly the co-simulation's semantics (outputs exchanged at
communication points, inputs held over a macro step, RK4 substeps of ``max_substep`` inside each component); it
stands in for ``vesselpf.runner.simulate`` where that is unavailable and cross-checks the master where it is.
"""

from __future__ import annotations

import math
import tempfile
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..cases import CASES, CaseStudy
from ..model.actuators import Actuators, command_slope
from ..model.control import ControlError, Controller
from ..model.guidance import current_in_path_frame, wrap_angle
from ..model.integrate import integrate
from ..model.observer import estimate, initial_state, observer_rhs, predicted_step, trend_step
from ..model.plant import plant_step
from ..model.sampled_motion import SampleMemory, previous, remember
from .reference import ClosedLoop, Mode, ReferenceResult, ReferenceSolveError, solve_reference

#: compared quantities: column -> (label, unit)
COMPARED = {
    "plant.x": ("x", "m"),
    "plant.y": ("y", "m"),
    "plant.psi": ("psi", "rad"),
    "controller.x_bp": ("x_b/p", "m"),
    "controller.y_bp": ("y_b/p", "m"),
    "observer.Vx_hat": ("Vx_hat", "m/s"),
    "observer.Vy_hat": ("Vy_hat", "m/s"),
}
#: the macro steps of the convergence study [s]
CONVERGENCE_STEPS = (0.2, 0.1, 0.05, 0.04, 0.025, 0.02, 0.01, 0.005, 0.004, 0.0025, 0.002, 0.001)


# -- the co-simulation ---------------------------------------------------------------------------------------------
def cosimulate(
    case: CaseStudy, step: float, stop: float, output_interval: float | None = None, engine: str = "fmu", system=None
):
    """Run the co-simulation of ``case`` (with its overrides, :meth:`CaseStudy.with_parameters`) with
    ``vesselpf.runner.simulate`` (``engine="fmu"``; ``system``: an .ssp to run instead of the case's current
    build), or with the equivalent :func:`zoh_loop` (``engine="zoh"``)."""
    if engine == "fmu":
        from ..runner import simulate

        return simulate(
            case if system is None else str(system),
            step=step,
            stop=stop,
            output_interval=case.output_interval if output_interval is None else output_interval,
            parameters=case.overrides if system is not None else None,
        )
    if engine != "zoh":
        raise ValueError(f"engine = {engine!r}: choose 'fmu' or 'zoh'")
    return zoh_loop(case, step, stop, output_interval)


def snapshot_build(case: CaseStudy, dest) -> tuple[str, str]:
    """Copy the case's current .ssp build to ``dest`` (the FMUs carry their own copy of the core), so that a long
    study runs one build even if the sources change meanwhile: (path, source hash)."""
    import shutil
    from pathlib import Path

    from ..runner import built_case, source_hash

    src = source_hash()
    ssp = built_case(case.name)
    target = Path(dest) / f"{case.name}-{src}.ssp"
    shutil.copyfile(ssp, target)
    return str(target), src


def _plant_step(hull, plant, out, act, sens, current, step: float, max_substep: float, slope: float = 0.0):
    """The plant FMU's doStep: the commands (through the actuators, whose state advances too, the rudder after its
    command extrapolated at ``slope``) held over ``step``, expanded in the velocities by the sensitivities they pass
    on, the rudder moving within the step as the actuators say, RK4 substeps kept stable for that feedback."""
    T_u, T_r = act.actual(out.T_u, out.T_r) if act is not None else out[:2]
    ramp = (0.0, 0.0)
    if act is not None:
        if sens is not None:
            sens = act.sensitivities(out.T_u, out.T_r, sens)
        o = act.outputs(out.T_u, out.T_r, slope)
        ramp = (o.T_r_rate, o.T_r_ramp_time, o.T_r_rate_2, o.T_r_ramp_time_2)
        act.advance(out.T_u, out.T_r, step, slope)
    return plant_step(hull, T_u, T_r, current, sens, plant, step, max_substep, ramp)


def _observer_step(k, obs, meas, trend, step: float, mode: int):
    """The observer FMU's doStep with ``predict_pose`` = ``mode`` (2 falls back to 1 while there is no trend)."""
    if mode == 2 and trend is not None:
        return trend_step(k, obs, *meas, trend, step)
    if mode:
        return predicted_step(k, obs, *meas, step)
    return integrate(lambda s: observer_rhs(k, s, *meas[:5]), obs, step, 0.01)


def zoh_loop(
    case: CaseStudy,
    step: float,
    stop: float,
    output_interval: float | None = None,
    plant_substep: float = 0.1,
    theta_substep: float = 0.5,
    predict_pose: int = 2,
    predict_observer: int = 2,
    sensitivities: bool = True,
) -> ReferenceResult:
    """The co-simulation's hold as one fixed-step loop over the core functions, with the case FMUs' defaults.

    At each communication point t_n the outputs are exchanged (plant -> observer, controller; observer ->
    controller; controller -> plant, with the commands' velocity sensitivities if ``sensitivities``; theta ->
    current, latched switch), then over [t_n, t_n + step] the plant integrates ``plant.held_rhs`` by RK4 substeps
    (at most ``plant_substep``, shorter where the sensitivities make it stiff), the observer takes
    ``observer.trend_step`` (``predict_observer`` = 2, from the second step on), ``observer.predicted_step`` (1) or
    RK4 substeps of 0.01 s with its inputs held (0), and theta advances by ``Controller.advance_theta``
    (``predict_pose``: 2 on the trend of the last two samples, 1 at held velocities, 0 held; substeps of at most
    ``theta_substep``) — as the FMUs do with their ``predict_pose`` parameters. With actuators in the case the plant
    gets the actuators' values (a dynamic channel: its state, advanced exactly over the step with the command held, as
    the actuator FMU does) and the sensitivities they pass on (``Actuators.sensitivities``). On a ControlError the
    result so far is returned with ``complete=False`` and the message names the time.
    """
    dt = float(case.output_interval if output_interval is None else output_interval)
    if not (step > 0 and dt > 0 and stop > 0):
        raise ValueError(f"step = {step!r}, output_interval = {dt!r}, stop = {stop!r} must be positive")
    loop = ClosedLoop(case)  # for the sampled diagnostics (same columns as the reference)
    hull, k, law = loop.hull, loop.obs_gains, loop.current_law
    ctl = Controller(case.controller_hull, loop.path, case.gains)
    plant = tuple(case.initial_cg())
    obs, theta, memory, commands = initial_state(plant[0], plant[1]), float(case.theta0), SampleMemory(), SampleMemory()
    switched = law.switched(False, theta)
    act = Actuators(case.actuator_limits) if loop.act is not None else None
    n_steps = int(round(stop / step))
    every = max(1, int(round(dt / step)))
    times, states, modes = [], [], []
    message, ok = "", True
    start = _time.perf_counter()
    for n in range(n_steps + 1):
        t = n * step
        switched = law.switched(switched, theta)
        if n % every == 0:
            times.append(t)
            states.append(list(plant) + list(obs) + [theta] + (loop.act.state_of(act) if act is not None else []))
            modes.append(Mode(loop.path.segment(theta), switched))
        if n == n_steps:
            break
        try:
            est = estimate(k, obs, *plant[:5])
            out = ctl.evaluate(theta, plant, est.current)
        except ControlError as exc:
            ok, message = False, f"control law undefined at t = {t:.6g} s: {exc}"
            break
        meas = plant
        memory, trend = remember(memory, t, meas)
        now = (n - 1) * step + step if n else 0.0  # the actuator FMU's time: the end of its last step
        commands, before = previous(commands, now, out.T_r)  # its command_extrapolation = 1
        slope = command_slope(act.limits, before, now, out.T_r) if act is not None else 0.0
        sens = ctl.sensitivities(meas) if sensitivities else None
        plant = _plant_step(hull, plant, out, act, sens, loop.current(switched), step, plant_substep, slope)
        obs = _observer_step(k, obs, meas, trend, step, predict_observer)
        pose_trend = trend if predict_pose == 2 else None
        theta = ctl.advance_theta(theta, meas, est.Vx_hat, est.Vy_hat, step, theta_substep, predict_pose, pose_trend)
        if not all(math.isfinite(v) for v in plant + obs + (theta,)):
            ok, message = False, f"state not finite after the step at t = {t:.6g} s (step {step} s unstable?)"
            break
    wall = _time.perf_counter() - start
    tt = np.asarray(times)
    try:
        cols = loop.sample(tt, np.asarray(states).T, modes)
    except ControlError as exc:
        keep = len(times) - 1
        cols = loop.sample(tt[:keep], np.asarray(states[:keep]).T, modes[:keep])
        tt, ok, message = tt[:keep], False, message or f"control law undefined at t = {times[-1]:.6g} s: {exc}"
    return ReferenceResult(tt, cols, ok and tt.size > 0 and tt[-1] >= stop - 1e-9 * stop, message, 0, wall)


# -- comparison ------------------------------------------------------------------------------------------------------
def _on_common_times(a, b, name):
    """Values of column ``name`` of ``a`` and of ``b`` interpolated onto ``a``'s times within both ranges."""
    ta, tb = np.asarray(a.time), np.asarray(b.time)
    keep = (ta >= tb[0] - 1e-9) & (ta <= tb[-1] + 1e-9)
    ya = np.asarray(a.columns[name])[keep]
    yb = np.asarray(b.columns[name])
    if name.endswith("psi"):  # compare headings modulo 2 pi
        yb = np.unwrap(yb)
        return ta[keep], ya, np.interp(ta[keep], tb, yb)
    return ta[keep], ya, np.interp(ta[keep], tb, yb)


def compare(cosim, ref, names: Sequence[str] = tuple(COMPARED)) -> dict[str, float]:
    """max |cosim - ref| of each column (headings modulo 2 pi) and of the position distance, on common times."""
    out = {}
    for name in names:
        _, a, b = _on_common_times(cosim, ref, name)
        d = a - b
        if name.endswith("psi"):
            d = np.array([wrap_angle(v) for v in d])
        out[name] = float(np.max(np.abs(d))) if d.size else math.nan
    _, xa, xb = _on_common_times(cosim, ref, "plant.x")
    _, ya, yb = _on_common_times(cosim, ref, "plant.y")
    out["position"] = float(np.max(np.hypot(xa - xb, ya - yb))) if xa.size else math.nan
    return out


def settled_errors(result, after: float) -> float:
    """max(|x_b/p|, |y_b/p|) over t >= ``after`` (the settled path-following error)."""
    t = np.asarray(result.time)
    sel = t >= after
    if not sel.any():
        return math.nan
    return float(
        max(
            np.max(np.abs(result.columns["controller.x_bp"][sel])),
            np.max(np.abs(result.columns["controller.y_bp"][sel])),
        )
    )


# -- the paper's theory ----------------------------------------------------------------------------------------------
@dataclass
class Check:
    name: str
    passed: bool
    detail: str


def _true_current(case: CaseStudy, result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(V_x, V_y, interval index) at each sample: from the run's current columns, else from theta (latched)."""
    c, law = result.columns, case.current
    if "current.V_x" in c and "current.switched" in c:
        sw = np.asarray(c["current.switched"]) > 0.5
    else:
        latched, flags = False, []
        for theta in c["controller.theta"]:
            latched = law.switched(latched, float(theta))
            flags.append(latched)
        sw = np.array(flags, dtype=bool)
    vx = np.where(sw, law.after[0], law.before[0])
    vy = np.where(sw, law.after[1], law.before[1])
    return vx, vy, sw.astype(int)


def _lyapunov_checks(t, W, V, Vt, interval, converged: float, rel_tol: float, floor: float) -> list[Check]:
    """W non-increasing on each constant-current interval; V non-increasing once ||V~_c|| <= ``converged`` for the
    rest of the interval (rises below ``rel_tol`` x value + ``floor`` are round-off)."""
    worst_W, worst_V, conv_times = 0.0, 0.0, []
    for i in np.unique(interval):
        idx = np.flatnonzero(interval == i)
        w = W[idx]
        rise = np.diff(w) - (rel_tol * np.abs(w[:-1]) + floor)
        worst_W = max(worst_W, float(np.max(rise)) if rise.size else 0.0)
        bad = np.flatnonzero(Vt[idx] > converged)
        first = idx[bad[-1] + 1] if bad.size and bad[-1] + 1 < idx.size else (idx[0] if not bad.size else None)
        if first is None:
            continue
        conv_times.append(float(t[first]))
        v = V[idx[idx >= first]]
        rise_v = np.diff(v) - (rel_tol * v[:-1] + floor)
        if rise_v.size:
            worst_V = max(worst_V, float(np.max(rise_v)))
    name_v = "V non-increasing after observer convergence"
    checks = [
        Check(
            "W non-increasing",
            worst_W <= 0,
            f"max rise of W between samples beyond {rel_tol:g} W + {floor:g}: {max(worst_W, 0):.3g} "
            "(per constant-current interval, from its start)",
        )
    ]
    if not conv_times:
        return [*checks, Check(name_v, False, f"the observer has not converged (||V~|| <= {converged:g} m/s)")]
    detail = (
        f"from t = {', '.join(f'{x:.1f}' for x in conv_times)} s (||V~|| <= {converged:g} m/s): max rise of V "
        f"beyond {rel_tol:g} V + {floor:g} m^2: {max(worst_V, 0):.3g} m^2"
    )
    return [*checks, Check(name_v, worst_V <= 0, detail)]


def theory_checks(
    case: CaseStudy,
    result,
    converged_tol: float = 1e-3,
    settle_tol: float = 1e-6,
    rel_tol: float = 1e-6,
    floor: float = 1e-18,
) -> list[Check]:
    """The paper's properties on one run (reference or co-simulation); tolerances are stated in each detail.

    V non-increasing: from the first sample after which ||V~_c|| <= ``converged_tol`` * V_max for the rest of the
    constant-current interval. W non-increasing: on each constant-current interval from its start. A rise between
    samples counts only if larger than ``rel_tol`` times the value plus ``floor`` (round-off of x - x_hat, x_b/p at
    positions of kilometres is ~1e-12 m, so squares below ~1e-18 m^2 are noise).
    """
    c = result.columns
    t = np.asarray(result.time)
    k = case.observer
    vx, vy, interval = _true_current(case, result)
    xt = c["plant.x"] - c["observer.x_hat"]
    yt = c["plant.y"] - c["observer.y_hat"]
    Vxt = vx - c["observer.Vx_hat"]
    Vyt = vy - c["observer.Vy_hat"]
    W = xt**2 + yt**2 + Vxt**2 / k.kx2 + Vyt**2 / k.ky2  # observer.lyapunov_W, vectorised
    Vt = np.hypot(Vxt, Vyt)
    V = 0.5 * (c["controller.x_bp"] ** 2 + c["controller.y_bp"] ** 2)
    V_max = max(math.hypot(*case.current1), math.hypot(*case.current2) if interval.max() > 0 else 0.0)
    checks = _lyapunov_checks(t, W, V, Vt, interval, converged_tol * V_max, rel_tol, floor)
    bound = math.sqrt(max(k.kx2, k.ky2) / min(k.kx2, k.ky2)) * V_max
    checks.append(
        Check(
            "||V~_c|| <= sqrt(max k2/min k2) V_max",
            float(Vt.max()) <= bound * (1 + 1e-12),
            f"max ||V~_c|| = {Vt.max():.6g} m/s, bound {bound:.6g} m/s",
        )
    )
    tail = t >= t[-1] - 0.1 * (t[-1] - t[0])
    pt, rt = (
        float(np.max(np.abs(c["controller.psi_tilde"][tail]))),
        float(np.max(np.abs(c["controller.r_tilde"][tail]))),
    )
    checks.append(
        Check(
            "psi~, r~ converge",
            pt < settle_tol and rt < settle_tol,
            f"over the last 10 % of the run max |psi~| = {pt:.3g} rad, max |r~| = {rt:.3g} rad/s "
            f"(threshold {settle_tol:g})",
        )
    )
    gam = c["controller.gamma_path"]
    _, VN = current_in_path_frame(c["observer.Vx_hat"], c["observer.Vy_hat"], gam, ops=np)
    vn = float(np.max(np.abs(VN)))
    checks.append(
        Check("|V_N_hat| < u_rd", vn < case.gains.u_rd, f"max |V_N_hat| = {vn:.6g} m/s, u_rd = {case.gains.u_rd:g} m/s")
    )
    return checks


def format_checks(checks: Sequence[Check]) -> str:
    return "\n".join(f"  [{'ok' if c.passed else 'FAIL'}] {c.name}: {c.detail}" for c in checks)


# -- convergence study -----------------------------------------------------------------------------------------------
@dataclass
class ConvergenceRow:
    step: float
    complete: bool
    wall_time: float
    errors: dict[str, float] = field(default_factory=dict)
    settled: float = math.nan
    message: str = ""
    source: str = ""  # runner.source_hash() of the FMUs the row ran (a study must not mix builds)


def convergence(
    case: CaseStudy,
    ref,
    steps: Sequence[float] = CONVERGENCE_STEPS,
    stop: float | None = None,
    engine: str = "fmu",
    settle_after: float | None = None,
    output_interval: float = 1.0,
    progress: Callable[[str], None] = lambda s: None,
    system=None,
    src: str = "",
) -> list[ConvergenceRow]:
    """Co-simulate ``case`` at each macro step and compare with ``ref`` (the reference over the same horizon) at
    the co-simulation's output times (every ``output_interval``, a whole number of every step studied).

    Every row runs one build: ``system`` (an .ssp, its source hash ``src``) or a snapshot of the current build."""
    stop = float(ref.time[-1] if stop is None else stop)
    settle_after = 0.75 * stop if settle_after is None else settle_after
    rows = []
    with tempfile.TemporaryDirectory(prefix="vesselpf-convergence-") as tmp:
        if system is None and engine == "fmu":
            system, src = snapshot_build(case, tmp)
        for h in steps:
            rows.append(_convergence_row(case, ref, h, stop, output_interval, engine, system, src, settle_after))
            r = rows[-1]
            progress(
                f"  step {h:g} s: {'complete' if r.complete else 'FAILED ' + r.message}, "
                f"position error {r.errors.get('position', math.nan):.3g} m, {r.wall_time:.1f} s"
            )
    return rows


def _convergence_row(case, ref, h, stop, output_interval, engine, system, src, settle_after) -> ConvergenceRow:
    t0 = _time.perf_counter()
    try:
        res = cosimulate(case, h, stop, output_interval=output_interval, engine=engine, system=system)
        msg = getattr(res, "message", "") or getattr(res, "error", "") or ""
    except Exception as exc:  # a failed co-simulation is a finding of the study, not a crash
        res, msg = getattr(exc, "result", None), f"{type(exc).__name__}: {exc}"
    wall = _time.perf_counter() - t0
    if res is None or len(res.time) < 2:
        return ConvergenceRow(h, False, wall, {}, math.nan, msg, src)
    complete = bool(getattr(res, "complete", True)) and res.time[-1] >= stop - 1e-6
    errors = compare(res, ref) if complete else {}
    return ConvergenceRow(
        h,
        complete,
        wall,
        errors,
        settled_errors(res, settle_after) if complete else math.nan,
        msg if not complete else "",
        src,
    )


def fitted_order(rows: Sequence[ConvergenceRow], name: str = "position", finest: int | None = None) -> float:
    """Slope of log(error) against log(step) over the complete rows (least squares), or over the ``finest`` ones."""
    pts = sorted((r.step, r.errors[name]) for r in rows if r.complete and r.errors.get(name, 0) > 0)
    pts = pts[:finest] if finest else pts
    if len(pts) < 2:
        return math.nan
    h, e = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(h, e, 1)[0])


def _short(message: str) -> str:
    """The gist of a co-simulation failure: where it failed and the FMU's error."""
    import re

    where = re.search(r"at t = [0-9.eE+-]+ s", message)
    what = re.search(r"\[error\] (?:doStep at [^:]*: )?([^;:]+)", message) or re.search(
        r"(state not finite|C_r = [^:]+)", message
    )
    return ((where.group(0) + ": ") if where else "") + (what.group(1) if what else message[:100]).replace("|", "/")


def convergence_table(rows: Sequence[ConvergenceRow], ref_settled: float) -> str:
    """Markdown table of a convergence study."""
    lines = [
        "| macro step [s] | position [m] | psi [rad] | x_b/p [m] | y_b/p [m] | V_hat [m/s] | settled "
        "max(\\|x_b/p\\|, \\|y_b/p\\|) [m] | local order | wall [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    prev = None
    for r in sorted(rows, key=lambda r: -r.step):
        if not r.complete:
            lines.append(f"| {r.step:g} | failed: {_short(r.message)} | | | | | | | {r.wall_time:.1f} |")
            continue
        e = r.errors
        local = (
            f"{math.log(prev.errors['position'] / e['position']) / math.log(prev.step / r.step):.2f}"
            if prev is not None
            else ""
        )
        lines.append(
            f"| {r.step:g} | {e['position']:.3g} | {e['plant.psi']:.3g} | {e['controller.x_bp']:.3g} | "
            f"{e['controller.y_bp']:.3g} | {max(e['observer.Vx_hat'], e['observer.Vy_hat']):.3g} | "
            f"{r.settled:.3g} | {local} | {r.wall_time:.1f} |"
        )
        prev = r
    lines.append(f"| reference | 0 | 0 | 0 | 0 | 0 | {ref_settled:.3g} | | |")
    return "\n".join(lines)


def plot_convergence(studies: dict[str, list[ConvergenceRow]], path) -> None:
    """Log-log plot of the position error against the macro step, with the fitted order, one line per case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    failed = sorted({r.step for rows in studies.values() for r in rows if not r.complete})
    for i, h in enumerate(failed):
        ax.axvline(h, color="grey", ls=":", lw=1, label="run failed (unstable)" if i == 0 else None)
    for (name, rows), marker in zip(studies.items(), "os^v"):
        pts = [(r.step, r.errors["position"]) for r in rows if r.complete]
        if not pts:
            continue
        h, e = np.array(pts).T
        p = fitted_order(rows)
        ax.loglog(h, e, marker + "-", label=f"{name}: fitted order {p:.2f}")
    if studies:
        hh = np.array([min(CONVERGENCE_STEPS), max(CONVERGENCE_STEPS)])
        first = next(iter(studies.values()))
        ok = [r for r in first if r.complete]
        if ok:
            e, h0 = ok[-1].errors["position"], ok[-1].step
            ax.loglog(hh, e * hh / h0, "k--", lw=0.8, label="first order")
            ax.loglog(hh, e * (hh / h0) ** 2, "k:", lw=0.8, label="second order")
    ax.axhline(0.1, color="r", lw=0.8, ls="-.", label="0.1 m goal")
    ax.set_xlabel("macro step [s]")
    ax.set_ylabel("max position error vs reference [m]")
    ax.set_title("Co-simulation against the monolithic reference")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


# -- global behaviour ------------------------------------------------------------------------------------------------
@dataclass
class GridRun:
    dx: float
    dy: float
    psi0: float
    converged: bool
    final_error: float
    t_settle: float
    min_C_r: float
    message: str


def global_grid(
    case: CaseStudy,
    offsets: Sequence[float] = (-2000.0, 0.0, 2000.0),
    n_headings: int = 8,
    stop: float = 2000.0,
    rtol: float = 1e-8,
    tol: float = 1e-3,
) -> list[GridRun]:
    """Reference runs from initial poses (x0 + dx, y0 + dy, psi0) far from the path; converged if the path errors
    are below ``tol`` m at the end. (dx, dy) = (0, 0) is skipped; headings psi0 = 2 pi j / n_headings."""
    runs = []
    x0, y0 = case.initial_pivot[0], case.initial_pivot[1]
    for dx in offsets:
        for dy in offsets:
            if dx == 0 and dy == 0:
                continue
            for j in range(n_headings):
                psi0 = 2 * math.pi * j / n_headings
                pose = (x0 + dx, y0 + dy, psi0) + tuple(case.initial_pivot[3:])
                varied = case.with_initial_pivot(pose)
                try:
                    r = solve_reference(
                        varied,
                        stop=stop,
                        output_interval=1.0,
                        rtol=rtol,
                        atol=rtol,
                        method="LSODA",
                        raise_on_failure=False,
                    )
                except ReferenceSolveError as exc:  # pragma: no cover - raise_on_failure=False
                    r = exc.result
                c = r.columns
                if not r.time.size:
                    runs.append(GridRun(dx, dy, psi0, False, math.nan, math.nan, math.nan, r.message))
                    continue
                e = np.hypot(c["controller.x_bp"], c["controller.y_bp"])
                above = np.flatnonzero(e > 1.0)
                t_settle = (
                    float(r.time[above[-1] + 1])
                    if above.size and above[-1] + 1 < e.size
                    else (0.0 if not above.size else math.nan)
                )
                conv = r.complete and float(e[-1]) < tol
                runs.append(
                    GridRun(dx, dy, psi0, conv, float(e[-1]), t_settle, float(np.min(c["controller.C_r"])), r.message)
                )
    return runs


# -- command line ----------------------------------------------------------------------------------------------------
def _print_actuator_differences(cos, ref) -> None:
    """max |co-simulation - reference| of the actuators' thrust and rudder angle, for a system with actuators."""
    acts = [n for n in ("actuators.T_u", "actuators.T_r") if n in cos.columns and n in ref.columns]
    if acts:
        for name, value in compare(cos, ref, acts).items():
            if name != "position":
                print(f"  {name:<20} {value:.3e} {'N' if name.endswith('T_u') else 'rad'}")


def verify_command(args) -> int:
    """``vesselpf verify sine|zigzag [--step] [--stop] [--convergence]``.

    Exit status 0; 1 if the reference or the co-simulation fails or a theory check fails on the reference (a run
    too short for the errors to settle fails "psi~, r~ converge"); 2 on bad arguments."""
    if args.case not in CASES:
        print(f"vesselpf verify: unknown case {args.case!r}; choose one of {', '.join(CASES)}")
        return 2
    case = CASES[args.case]
    step = case.step if args.step is None else args.step
    stop = case.stop_time if args.stop is None else args.stop
    if not (step > 0 and stop > 0):
        print(f"vesselpf verify: --step {step!r} and --stop {stop!r} must be positive")
        return 2
    print(f"reference: solve_ivp DOP853, rtol = atol = 1e-10, case {case.name}, 0..{stop:g} s ...", flush=True)
    try:
        ref = solve_reference(case, stop=stop)
    except ReferenceSolveError as exc:
        print(f"vesselpf verify: {exc}")
        return 1
    print(
        f"  {ref.wall_time:.1f} s, {ref.nfev} right-hand-side evaluations"
        + (f", restarts at {', '.join(f'{e[1]} t = {e[0]:.3f} s' for e in ref.events)}" if ref.events else "")
    )
    engine = "fmu"
    print(f"co-simulation: macro step {step:g} s ...", flush=True)
    status = 0
    try:
        cos = cosimulate(case, step, stop, engine=engine)
    except Exception as exc:
        cos = getattr(exc, "result", None)
        print(f"  co-simulation failed: {exc}")
        status = 1
        if cos is None or len(cos.time) < 2:
            return 1
    if not getattr(cos, "complete", True):
        print(f"  co-simulation incomplete: {getattr(cos, 'message', '') or getattr(cos, 'error', '')}")
        status = 1
    errs = compare(cos, ref)
    print(f"max |co-simulation - reference| over 0..{min(cos.time[-1], ref.time[-1]):g} s:")
    print(f"  position (distance)  {errs['position']:.3e} m")
    for name, (label, unit) in COMPARED.items():
        print(f"  {label:<20} {errs[name]:.3e} {unit}")
    _print_actuator_differences(cos, ref)
    after = 0.75 * stop
    print(
        f"settled max(|x_b/p|, |y_b/p|) for t >= {after:g} s: co-simulation {settled_errors(cos, after):.3e} m, "
        f"reference {settled_errors(ref, after):.3e} m"
    )
    for label, res in (("reference", ref), ("co-simulation", cos)):
        checks = theory_checks(case, res)
        print(f"paper's theory on the {label}:")
        print(format_checks(checks))
        if label == "reference" and not all(c.passed for c in checks):
            status = 1  # the paper's theory fails on the exact loop (or the run is too short to settle)
    if args.convergence:
        print("convergence study (error against the reference over the same run):", flush=True)
        rows = convergence(case, ref, stop=stop, engine=engine, progress=lambda s: print(s, flush=True))
        print(convergence_table(rows, settled_errors(ref, after)))
        print(f"fitted order (position): {fitted_order(rows):.2f}")
    return status


def write_docs_data(out_dir="docs/figures", cases: Sequence[str] = ("sine", "zigzag"), grid: bool = True) -> None:
    """Regenerate the numbers of docs/verification.md: per case ``convergence_<case>.json`` (reference cost and
    accuracy, convergence study, theory checks at the default step, global grid), then the figure and the table
    from every JSON present. Long (tens of minutes): ``python -m vesselpf.analysis.verify [--no-grid] [case ...]``
    (``--no-grid`` keeps the global grid of the JSON already there)."""
    import json
    from dataclasses import asdict
    from pathlib import Path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name in cases:
        case = CASES[name]
        print(f"[{name}] reference ...", flush=True)
        ref = solve_reference(case)
        tight = solve_reference(case, rtol=1e-12, atol=1e-12)
        entry = {
            "reference": {
                "wall_time": ref.wall_time,
                "nfev": ref.nfev,
                "events": ref.events,
                "vs_rtol_1e-12": compare(ref, tight),
                "wall_time_1e-12": tight.wall_time,
                "settled": settled_errors(ref, 0.75 * case.stop_time),
                "checks": [asdict(c) for c in theory_checks(case, ref)],
            }
        }
        print(f"[{name}] reference {ref.wall_time:.1f} s; convergence study ...", flush=True)
        with tempfile.TemporaryDirectory(prefix="vesselpf-docs-") as tmp:
            system, src = snapshot_build(case, tmp)
            rows = convergence(
                case, ref, progress=lambda m, name=name: print(f"[{name}] {m}", flush=True), system=system, src=src
            )
            cos = cosimulate(case, case.step, case.stop_time, system=system)
        entry["source"] = src
        entry["convergence"] = [asdict(r) for r in rows]
        entry["order"] = {
            k: fitted_order(rows, k) for k in ("position", "plant.psi", "controller.y_bp", "observer.Vx_hat")
        }
        entry["order_finest3"] = fitted_order(rows, finest=3)
        entry["default_step"] = {
            "step": case.step,
            "errors": compare(cos, ref),
            "settled": settled_errors(cos, 0.75 * case.stop_time),
            "checks": [asdict(c) for c in theory_checks(case, cos)],
        }
        path = out / f"convergence_{name}.json"
        if grid:
            print(f"[{name}] global grid ...", flush=True)
            t0 = _time.perf_counter()
            entry["grid"] = [asdict(g) for g in global_grid(case)]
            entry["grid_wall"] = _time.perf_counter() - t0
        elif path.is_file():  # the grid solves the reference only, which no FMU change moves: keep the last one
            old = json.loads(path.read_text())
            entry.update({k: old[k] for k in ("grid", "grid_wall") if k in old})
        path.write_text(json.dumps(entry, indent=1, default=float))
    write_docs_figure(out)


def write_docs_figure(out_dir="docs/figures") -> None:
    """``convergence.png`` and ``convergence.md`` from the ``convergence_<case>.json`` files in ``out_dir``."""
    import json
    from pathlib import Path

    out = Path(out_dir)
    studies, tables = {}, []
    for name in CASES:
        f = out / f"convergence_{name}.json"
        if not f.is_file():
            continue
        entry = json.loads(f.read_text())
        rows = [ConvergenceRow(**r) for r in entry["convergence"]]
        studies[name] = rows
        tables.append(
            f"### {name}\n\n"
            + convergence_table(rows, entry["reference"]["settled"])
            + f"\n\nfitted order (position, complete runs): {fitted_order(rows):.2f}\n"
        )
    plot_convergence(studies, out / "convergence.png")
    (out / "convergence.md").write_text("\n".join(tables))


if __name__ == "__main__":  # pragma: no cover - documentation data
    import sys

    argv = sys.argv[1:]
    if "--figure" in argv:
        write_docs_figure()
    else:
        write_docs_data(
            cases=[a for a in argv if not a.startswith("--")] or ("sine", "zigzag"), grid="--no-grid" not in argv
        )
