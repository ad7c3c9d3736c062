"""The open-loop probe of ``swap-hull``: does the mapped hull move the way our conventions and its matrices say?

A short manoeuvre of their hull alone through the port map (``driver.py``), from the case's start: thrust ahead,
then positive rudder, once in the case's current and once in still water. Checks, on the motion as our signals:

1. kinematics: the mapped position and heading agree with the mapped velocities, (x, y)' = R(psi) (u_r, v_r) + V
   and psi' = r (``COG_eq:relVelMod``);
2. the current: the velocity through the water is the same in the current and in still water (a uniform current
   carries the hull without changing its motion through the water);
3. thrust: positive T_u accelerates the hull ahead, about as fast as the hull matrices predict;
4. rudder: positive T_r turns the hull the way the matrices say (the sign of b32), about as fast.

When a check fails, the mistakes a port map typically makes (a mirrored axis, x and y swapped, degrees read as
radians, speeds over ground read as through the water, the current's 'from' read as 'toward', a unit off by 1000)
are applied in reverse to what their FMU reported and the check repeated; the error names those that pass.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ..cases import CaseStudy
from ..model.adapters import MotionAdapter
from ..model.hull import Vessel
from ..model.integrate import integrate
from ..model.plant import generalized_force, plant_rhs
from .driver import HullDriver
from .mapping import SwapError
from .plan import SwapPlan

#: probe: time step [s], duration of each phase [s], rudder angle [rad], target speed for the thrust [m/s], the
#: time over which the initial surge acceleration is compared [s]
STEP, PHASE, RUDDER, SPEED, ONSET = 0.1, 40.0, math.radians(10.0), 3.0, 2.0
#: relative residual accepted by the kinematic and current checks; measured/predicted ratio accepted
TOLERANCE, RATIO_RANGE = 0.05, (1.0 / 3.0, 3.0)
DEG = 180.0 / math.pi
#: the current used when the case has none
PROBE_CURRENT = (0.5, -0.3)


class ProbeError(SwapError):
    """The probe found the mapped hull inconsistent; the message names the check and the likely mistake."""


@dataclass
class Recording:
    """One probe run: times, what their FMU reported (six mapped outputs in SI, their conventions), the current it
    was run in, the inputs held after each sample (T_u, T_r), and the adapter that makes our motion of it."""

    t: np.ndarray
    raw: np.ndarray
    current: tuple[float, float]
    f: np.ndarray
    turn_from: int  # sample where the rudder phase starts
    adapter: MotionAdapter
    start_psi: float

    def motion(self, raw=None, adapter=None, current=None) -> np.ndarray:
        """Our motion at the CG (columns x y psi u v r) of ``raw`` (default: as recorded) through ``adapter``."""
        a, cur = adapter or self.adapter, self.current if current is None else current
        out, prev = [], self.start_psi
        for row in self.raw if raw is None else raw:
            m = a.convert(tuple(row), cur, prev)
            prev = m[2]
            out.append(m)
        return np.asarray(out)


def kinematic_residual(t: np.ndarray, m: np.ndarray, current) -> float:
    """sum |(dx, dy) - int R(psi) (u, v) + V| / sum |(dx, dy)| over the samples (trapezoid)."""
    x, y, psi, u, v = (m[:, k] for k in range(5))
    gx = u * np.cos(psi) - v * np.sin(psi) + current[0]
    gy = u * np.sin(psi) + v * np.cos(psi) + current[1]
    h = np.diff(t)
    ex = np.diff(x) - 0.5 * h * (gx[1:] + gx[:-1])
    ey = np.diff(y) - 0.5 * h * (gy[1:] + gy[:-1])
    moved = np.sum(np.hypot(np.diff(x), np.diff(y)))
    return float(np.sum(np.hypot(ex, ey)) / moved) if moved > 0 else math.inf


def heading_residual(t: np.ndarray, m: np.ndarray, start: int) -> float:
    """sum |dpsi - int r| / sum |dpsi| from sample ``start`` (trapezoid)."""
    psi, r, h = m[start:, 2], m[start:, 5], np.diff(t[start:])
    turned = np.sum(np.abs(np.diff(psi)))
    return float(np.sum(np.abs(np.diff(psi) - 0.5 * h * (r[1:] + r[:-1]))) / turned) if turned > 0 else math.inf


def _raw(rec: Recording, **cols) -> np.ndarray:
    raw = rec.raw.copy()
    for k, v in cols.items():
        raw[:, ["x", "y", "psi", "u", "v", "r"].index(k)] = v
    return raw


def _currents(rec: Recording) -> list[tuple[str, tuple[float, float]]]:
    vx, vy = rec.current
    return [
        ("the current reversed: its direction is 'from' where the map says 'toward', or the other way", (-vx, -vy)),
        ("the current mirrored: its direction grows the other way (clockwise vs counter-clockwise)", (vx, -vy)),
        ("the current direction measured from the other axis (north vs east)", (vy, vx)),
    ]


def _hypotheses(rec: Recording) -> list[tuple[str, np.ndarray, tuple[float, float]]]:
    """(likely mistake, our motion as it would be without it, the current the hull really got)."""
    x, y, psi, u, v, r = rec.raw.T
    ground = replace(rec.adapter, velocities=0 if rec.adapter.velocities else 1)
    found = [
        ("x and y swapped (their east mapped to our x)", _raw(rec, x=y, y=x)),
        ("the y axis mirrored (their y counts to the west / to port)", _raw(rec, y=-y)),
        ("the sway velocity mirrored (their v counts to port)", _raw(rec, v=-v)),
        ("the heading counted the other way (counter-clockwise)", _raw(rec, psi=-psi)),
        ("the heading measured from east (a mathematical angle)", _raw(rec, psi=0.5 * math.pi - psi)),
        ("the heading in degrees read as radians (give factor = 0.017453292519943295)", _raw(rec, psi=psi / DEG)),
        ("the yaw rate in deg/s read as rad/s (give factor = 0.017453292519943295)", _raw(rec, r=r / DEG)),
    ]
    out = [(name, rec.motion(raw), rec.current) for name, raw in found]
    speeds = "'ground'" if ground.velocities else "'water'"
    out.append(
        (
            f"speeds {'over ground' if ground.velocities else 'through the water'} read as the other: set "
            f"[hull] velocities = {speeds}",
            rec.motion(adapter=ground),
            rec.current,
        )
    )
    return out + [(name, rec.motion(current=c), c) for name, c in _currents(rec)]


def _kinematic_mistakes(rec: Recording, m: np.ndarray) -> list[str]:
    base = kinematic_residual(rec.t, m, rec.current)
    if base < TOLERANCE:
        return []
    fits = sorted((kinematic_residual(rec.t, mm, c), name) for name, mm, c in _hypotheses(rec))
    likely = [f"{name} (residual {100 * e:.2g} %)" for e, name in fits if e < TOLERANCE]
    return [
        f"the mapped position does not follow the mapped velocities: (x, y)' - R(psi) (u_r, v_r) - V leaves "
        f"{100 * base:.3g} % of the motion unexplained. Likely: "
        + ("; or ".join(likely) if likely else "none of the usual mistakes explains it (check every port's unit)")
    ]


def _heading_mistakes(rec: Recording, m: np.ndarray) -> list[str]:
    jumps = np.abs(np.diff(m[:, 2]))
    if np.any(jumps > math.pi):
        return ["the mapped heading jumps by a full turn: it wraps (e.g. [0, 360) deg); set [hull] heading = 'wrapped'"]
    base = heading_residual(rec.t, m, rec.turn_from)
    if not math.isfinite(base) or base < TOLERANCE:
        return []
    i = rec.turn_from
    dpsi = m[-1, 2] - m[i, 2]
    integral = float(np.sum(0.5 * np.diff(rec.t[i:]) * (m[i + 1 :, 5] + m[i:-1, 5])))
    ratio = dpsi / integral if integral else math.inf
    guesses = {
        -1.0: "the yaw rate or the heading mirrored (one of them counts to port)",
        DEG: "the heading in degrees read as radians, or the yaw rate in rad/s converted as deg/s",
        1.0 / DEG: "the yaw rate in deg/s read as rad/s (give factor = 0.017453292519943295)",
    }
    likely = [g for k, g in guesses.items() if abs(ratio / k - 1.0) < 0.1]
    return [
        f"the mapped heading does not follow the mapped yaw rate: it turned {dpsi * DEG:.4g} deg while the "
        f"integral of r is {integral * DEG:.4g} deg (ratio {ratio:.4g}). Likely: "
        + ("; or ".join(likely) if likely else "a unit or sign of heading or yaw rate")
    ]


def _current_mistakes(rec: Recording, m: np.ndarray, still: np.ndarray) -> list[str]:
    """Through the water, the run in the current must be the run in still water (same inputs, same start)."""
    scale = float(np.max(np.abs(still[:, 3:5]))) or 1.0
    base = float(np.max(np.abs(m[:, 3:5] - still[:, 3:5]))) / scale
    if base < TOLERANCE:
        return []
    fits = []
    for name, c in _currents(rec):
        e = float(np.max(np.abs(rec.motion(current=c)[:, 3:5] - still[:, 3:5]))) / scale
        fits.append((e, name))
    likely = [f"{name} (difference {100 * e:.2g} %)" for e, name in sorted(fits) if e < TOLERANCE]
    return [
        f"the mapped velocity through the water depends on the current: in {rec.current} m/s it differs from the "
        f"same run in still water by up to {100 * base:.3g} % (a uniform current carries the hull without changing "
        "its motion through the water). Likely: "
        + ("; or ".join(likely) if likely else "the current does not reach the hull as the map says")
    ]


def _ratio_text(ratio: float, what: str, unit: float, hint: str) -> str | None:
    lo, hi = RATIO_RANGE
    if lo <= ratio <= hi:
        return None
    if abs(math.log(abs(ratio) / unit)) < 0.5 or abs(math.log(abs(ratio) * unit)) < 0.5:
        return f"{what} is {ratio:.3g} times what the hull matrices predict: a unit off by {unit:.4g}; {hint}"
    return f"{what} is {ratio:.3g} times what the hull matrices predict: check its unit, or the matrices"


def _predicted(rec: Recording, m: np.ndarray, hull: Vessel) -> np.ndarray:
    """Our plant model (the given matrices) from the first sample with the recorded inputs."""
    s, out = tuple(m[0]), [tuple(m[0])]
    for k in range(len(rec.t) - 1):
        fk = generalized_force(hull, *rec.f[k])
        s = integrate(lambda st, fk=fk: plant_rhs(hull, st, fk, rec.current), s, rec.t[k + 1] - rec.t[k], 0.05)
        out.append(s)
    return np.asarray(out)


def _actuator_mistakes(rec: Recording, m: np.ndarray, hull: Vessel) -> tuple[list[str], dict]:
    pred = _predicted(rec, m, hull)
    i, k = rec.turn_from, int(round(ONSET / STEP))
    numbers = {"du": m[i, 3] - m[0, 3], "du_pred": pred[i, 3] - pred[0, 3], "r": m[-1, 5], "r_pred": pred[-1, 5]}
    if not numbers["du"] > 0:
        return [
            f"positive thrust does not move the hull ahead: u_r went {m[0, 3]:.3g} -> {m[i, 3]:.3g} m/s (the "
            f"matrices predict {pred[i, 3]:.3g}). Likely: the thrust sign reversed (factor < 0 on T_u), or the "
            f"surge velocity or the x axis mirrored"
        ], numbers
    onset = (m[k, 3] - m[0, 3]) / (pred[k, 3] - pred[0, 3])
    text = _ratio_text(onset, "the surge acceleration under thrust", 1000.0, "give T_u a factor (N vs kN: 0.001)")
    if text:
        return [text], numbers  # the turn depends on the speed: judge the rudder once the thrust is right
    r, r_p = numbers["r"], numbers["r_pred"]
    if r * r_p < 0:
        side = "starboard (psi increasing)" if r_p > 0 else "port (psi decreasing)"
        return [
            f"positive rudder turns the hull the other way than its matrices say (b32 = {hull.b32:.4g}: to {side}): "
            f"r = {r:.3g} rad/s, predicted {r_p:.3g}. Likely: their rudder counts the other way (factor < 0 on "
            f"T_r), or the yaw rate and heading mirrored, or b22, b32 with the wrong sign"
        ], numbers
    text = _ratio_text(r / r_p, "the yaw rate under rudder", DEG, "give T_r a factor (rad vs deg: 57.29577951308232)")
    return ([text] if text else []), numbers


@dataclass
class ProbeResult:
    """What the probe measured; :meth:`summary` for the notes of ``swap-hull``."""

    kinematic: float
    heading: float
    numbers: dict = field(default_factory=dict)

    def summary(self) -> str:
        n = self.numbers
        return (
            f"probe: position and heading follow the velocities (residuals {100 * self.kinematic:.2g} %, "
            f"{100 * self.heading:.2g} %), the motion through the water does not depend on the current; thrust "
            f"ahead: u_r +{n['du']:.3g} m/s in {PHASE:g} s (matrices: +{n['du_pred']:.3g}); rudder "
            f"+{math.degrees(RUDDER):g} deg: r = {n['r']:.3g} rad/s (matrices: {n['r_pred']:.3g})"
        )


def record_probe(plan: SwapPlan, current) -> Recording:
    """Run the probe manoeuvre on their hull alone from the plan's start (its parameters), initialised in still
    water and then in ``current``: whatever a hull makes of its current when it initialises, it starts from the same
    motion through the water in every run."""
    hull = plan.hull_ref
    thrust = hull.d11 * SPEED / hull.b11
    n = int(round(PHASE / STEP))
    phases = [(0.0, 0.0)] + [(thrust, 0.0)] * n + [(thrust, RUDDER)] * n
    force = _forces(plan)
    t, raw, f = [], [], []
    with HullDriver(plan, "probe") as d:
        d.start(force(0.0, 0.0), (0.0, 0.0))
        for k, fk in enumerate(phases):
            d.set_inputs(force(*fk), current)
            d.comp.do_step(d.time, STEP)
            d.time += STEP
            t.append(d.time)
            raw.append(d.their_motion())
            f.append(phases[k + 1] if k + 1 < len(phases) else fk)
        adapter = d.adapter
    return Recording(np.asarray(t), np.asarray(raw), tuple(current), np.asarray(f), n, adapter, plan.initial[2])


def _forces(plan: SwapPlan) -> Callable:
    if plan.mapping.input_kind == "force":
        return lambda T, d: generalized_force(plan.hull_ref, T, d)
    return lambda T, d: (T, d)


def _with_current(case: CaseStudy, current) -> CaseStudy:
    names = ("Vx1", "Vy1", "Vx2", "Vy2")
    return case.with_parameters({f"current.{n}": float(v) for n, v in zip(names, (*current, *current))})


def probe_hull(plan: SwapPlan, case: CaseStudy, our_mds: dict) -> ProbeResult:
    """Run the probe; raise :class:`ProbeError` listing every failed check and its likely mistakes.

    ``our_mds``: our FMUs' model descriptions (to plan the start in still water)."""
    from .plan import plan_swap

    current = tuple(case.current1) if any(case.current1) else PROBE_CURRENT
    still = plan_swap(plan.fmu, plan.mapping, plan.hull_cg, _with_current(case, (0.0, 0.0)), our_mds)
    rec = record_probe(still, current)
    m = rec.motion()
    found = _kinematic_mistakes(rec, m) + _heading_mistakes(rec, m)
    if not found:
        found = _current_mistakes(rec, m, record_probe(still, (0.0, 0.0)).motion())
    numbers: dict = {}
    if not found:
        found, numbers = _actuator_mistakes(rec, m, plan.hull_cg)
    if found:
        raise ProbeError(
            f"{plan.fmu_name} with {plan.mapping.source}: the open-loop probe (thrust ahead for {PHASE:g} s, then "
            f"rudder +{math.degrees(RUDDER):g} deg, in the current {current} m/s and in still water) finds:\n  - "
            + "\n  - ".join(found)
            + "\n(skip the probe with --no-probe)"
        )
    return ProbeResult(kinematic_residual(rec.t, m, current), heading_residual(rec.t, m, rec.turn_from), numbers)
