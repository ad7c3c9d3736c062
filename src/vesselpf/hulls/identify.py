"""``vesselpf identify``: the paper's model ``COG_eq:relVelMod`` (M, D, B at the CG) fitted to a hull FMU.

The hull runs alone through the port map (``manoeuvres.py``); the fit is linear in the 12 unknowns
m11 m22 m23 m32 m33 d11 d22 d23 d32 d33 b22 b32 with b11 = 1 fixing the scale (the equations are homogeneous in
M, D, B otherwise). It uses the integral form over each interval [t_k, t_k+1] on which the input is held, so that
no measured signal is differentiated:

    M (nu(t_k+1) - nu(t_k)) + int C(nu) nu dt + D int nu dt = B int f dt,

with C(nu) nu = (-(m22 v + m23 r) r, m11 u r, (m22 v + m23 r) u - m11 u v) (``model.plant.coriolis_force``), the
integrals by Simpson's rule on the samples inside the interval, fitted by least squares one degree of freedom at
a time (:func:`fit`). On a hull that is exactly of the paper's form the fit is exact up to the quadrature (our
VesselPlant: better than 1e-6 relative, ``tests/test_identify.py``).

On a hull that is not of that form (quadratic damping, other Coriolis terms) the equation error is biased, and
badly so in a direction the paper's form leaves almost free: the sway and yaw equations are homogeneous (only the
Coriolis terms tie their scale to m11, whose own scale b11 = 1 fixes), so an unmodelled force lets the fit shrink
the yaw row (measured on ``examples/third_party_hull``: m33, d33, b32 at 0.09, 0.025, 0.11 of its linear part's;
without its Munk moment, a mass matrix that is not positive definite). When the integral equations leave more
than :data:`EXACT` of the force unexplained, :func:`refine` therefore fits the simulated motion instead (output
error): the model re-run from the measured state over windows of :data:`WINDOW` s, its (u, v, r) against the
hull's, with M symmetric positive definite by construction.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cases import CASES, CaseStudy
from ..model.hull import MATRIX_ENTRIES, Vessel, VesselError
from ..model.integrate import integrate
from ..model.plant import generalized_force, plant_rhs, relative_acceleration
from .manoeuvres import ActuatorLimits, Record, limits_of, run_manoeuvres
from .mapping import SwapError, hull_from_ssv, read_mapping

#: relative residual of the integral equations below which the fit is taken as exact (no refinement)
EXACT = 1e-4
#: output-error windows [s] and the largest number of model evaluations of the refinement
WINDOW, MAX_EVALUATIONS = 20.0, 80
#: the unknowns, in column order (b11 = 1)
THETA = ("m11", "m22", "m23", "m32", "m33", "d11", "d22", "d23", "d32", "d33", "b22", "b32")
DOF = ("surge", "sway", "yaw")


def simpson(g: np.ndarray, h: float, hold: int) -> np.ndarray:
    """The integral of the samples ``g`` over each interval of ``hold`` steps (``hold`` even: composite Simpson;
    odd: trapezoid)."""
    n = (len(g) - 1) // hold
    seg = g[: n * hold + 1]
    if hold % 2:
        w = np.full(hold + 1, 1.0)
        w[0] = w[-1] = 0.5
        w *= h
    else:
        w = np.ones(hold + 1)
        w[1:-1:2], w[2:-1:2] = 4.0, 2.0
        w *= h / 3.0
    idx = np.arange(n)[:, None] * hold + np.arange(hold + 1)[None, :]
    return seg[idx] @ w


def equations(rec: Record) -> tuple[np.ndarray, np.ndarray]:
    """(A, b): three rows per interval (surge, sway, yaw; row 3k + dof) with A theta = b."""
    _, _, _, u, v, r = rec.motion.T
    I = lambda g: simpson(g, rec.h, rec.hold)  # noqa: E741
    d = lambda g: g[rec.hold :: rec.hold] - g[: -rec.hold : rec.hold]
    n = len(rec.f)
    du, dv, dr = d(u)[:n], d(v)[:n], d(r)[:n]
    iu, iv, ir, ivr, irr, iur, iuv = (I(g)[:n] for g in (u, v, r, v * r, r * r, u * r, u * v))
    T, delta = rec.f[:, 0] * rec.h * rec.hold, rec.f[:, 1] * rec.h * rec.hold
    z = np.zeros(n)
    A = np.zeros((3 * n, len(THETA)))
    A[0::3] = np.column_stack([du, -ivr, -irr, z, z, iu, z, z, z, z, z, z])
    A[1::3] = np.column_stack([iur, dv, dr, z, z, z, iv, ir, z, z, -delta, z])
    A[2::3] = np.column_stack([-iuv, iuv, iur, dv, dr, z, z, z, iv, ir, z, -delta])
    b = np.zeros(3 * n)
    b[0::3] = T
    return A, b


def _lstsq(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least squares with the columns scaled to unit norm (the entries of M, D, B span ten decades)."""
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    x, *_ = np.linalg.lstsq(A / scale, b, rcond=None)
    return x / scale


@dataclass
class Identification:
    """The fitted hull, its residuals per degree of freedom and the check by simulation."""

    hull: Vessel
    rms: dict[str, float]  # RMS residual of each DOF's interval equation [N.s, N.s, N.m.s]
    relative: dict[str, float]  # ... relative to the RMS of its force impulse
    simulation: list[dict] = field(default_factory=list)  # per manoeuvre: max errors of the identified model
    record: Record | None = None
    equation_error: Vessel | None = None  # the integral-equation fit, when refined by output error
    output_error: dict[str, float] = field(default_factory=dict)  # RMS error per channel over the windows

    @property
    def exact(self) -> bool:
        return max(self.relative.values()) <= EXACT

    @property
    def eps(self) -> float:
        """Pivot-point offset ahead of the CG [m]."""
        return self.hull.pivot_offset()


def fit(rec: Record, iterations: int = 200) -> Identification:
    """Least squares of :func:`equations`, one degree of freedom at a time (see the module docstring).

    Each DOF's equation is fitted in its own force units for its own unknowns (surge: m11, d11; sway: m22, m23,
    d22, d23, b22; yaw: m32, m33, d32, d33, b32), with the Coriolis coefficients it shares with the other DOFs
    (m11 in sway and yaw, m22, m23 in surge and yaw) taken from their fits, repeated until nothing changes. No
    weighting between DOFs is needed, and the homogeneous sway and yaw equations cannot trade their scale against
    the surge equation's (a joint fit of all three lets a mismatched hull collapse M, D, B towards 0)."""
    A, b = equations(rec)
    col = {n: k for k, n in enumerate(THETA)}
    own = {0: ("m11", "d11"), 1: ("m22", "m23", "d22", "d23", "b22"), 2: ("m32", "m33", "d32", "d33", "b32")}
    theta = np.zeros(len(THETA))
    for _ in range(iterations):
        before = theta.copy()
        for k, names in own.items():
            idx = [col[n] for n in names]
            others = [j for j in range(len(THETA)) if j not in idx]
            rows = A[k::3]
            theta[idx] = _lstsq(rows[:, idx], b[k::3] - rows[:, others] @ theta[others])
        if np.all(np.abs(theta - before) <= 1e-14 * np.abs(theta)):
            break
    hull = Vessel(b11=1.0, **dict(zip(THETA, (float(x) for x in theta))))
    return Identification(hull, *residuals(rec, hull), record=rec)


def residuals(rec: Record, hull: Vessel) -> tuple[dict[str, float], dict[str, float]]:
    """RMS residual of each DOF's interval equation for ``hull``, absolute and relative to its force impulse."""
    A, b = equations(rec)
    theta = np.asarray([getattr(hull, n) for n in THETA])
    res = A @ theta - b
    impulse = (b[0::3], -hull.b22 * A[1::3, THETA.index("b22")], -hull.b32 * A[2::3, THETA.index("b32")])
    rms = {n: float(np.sqrt(np.mean(res[k::3] ** 2))) for k, n in enumerate(DOF)}
    rel = {n: rms[n] / (float(np.sqrt(np.mean(impulse[k] ** 2))) or 1.0) for k, n in enumerate(DOF)}
    return rms, rel


class _Windows:
    """The output-error problem: the model re-run over windows of the record from the measured (u, v, r)."""

    def __init__(self, rec: Record, seconds: float):
        n, T = len(rec.f), rec.h * rec.hold
        self.T, self.L = T, max(1, min(n, int(round(seconds / T))))
        starts = np.arange(0, n - self.L + 1, self.L)
        j = (starts[:, None] + np.arange(1, self.L + 1)[None, :]) * rec.hold
        self.measured = np.stack([rec.motion[j, k] for k in (3, 4, 5)], axis=-1)
        self.sigma = np.asarray([np.std(rec.motion[:, k]) or 1.0 for k in (3, 4, 5)])
        self.start = tuple(rec.motion[starts * rec.hold, k] for k in (3, 4, 5))
        self.f = rec.f[starts[:, None] + np.arange(self.L)[None, :]]

    def simulate(self, hull: Vessel) -> np.ndarray:
        """(window, interval, u v r) of ``hull`` (``COG_eq:relVelMod`` via ``model.plant``, on arrays)."""
        state, out = self.start, []
        for j in range(self.L):
            force = generalized_force(hull, self.f[:, j, 0], self.f[:, j, 1])
            state = integrate(lambda s, fo=force: relative_acceleration(hull, s, fo), state, self.T, 0.1)
            out.append(np.stack(state, axis=-1))
        return np.stack(out, axis=1)

    def residual(self, hull: Vessel) -> np.ndarray:
        with np.errstate(all="ignore"):
            r = ((self.simulate(hull) - self.measured) / self.sigma).ravel()
        return np.where(np.isfinite(r), r, 1e3)


def _spd_hull(p) -> Vessel:
    """The hull of the refinement's parameters: log m11, log m22, log m33, atanh(m23 / sqrt(m22 m33)) (M symmetric
    positive definite), d11 d22 d23 d32 d33 b22 b32."""
    m11, m22, m33 = (math.exp(x) for x in p[:3])
    m23 = math.tanh(p[3]) * math.sqrt(m22 * m33)
    d11, d22, d23, d32, d33, b22, b32 = (float(x) for x in p[4:])
    return Vessel(m11, m22, m23, m23, m33, d11, d22, d23, d32, d33, 1.0, b22, b32)


def _spd_parameters(h: Vessel) -> np.ndarray:
    m11, m22, m33 = (max(abs(x), 1.0) for x in (h.m11, h.m22, h.m33))
    limit = 0.95 * math.sqrt(m22 * m33)
    m23 = max(-limit, min(limit, 0.5 * (h.m23 + h.m32)))
    return np.asarray(
        [math.log(m11), math.log(m22), math.log(m33), math.atanh(m23 / math.sqrt(m22 * m33)), h.d11, h.d22, h.d23]
        + [h.d32, h.d33, h.b22, h.b32]
    )


def refine(ident: Identification, window: float = WINDOW, evaluations: int = MAX_EVALUATIONS) -> Identification:
    """Output-error fit from the integral-equation fit (see the module docstring); the residuals of the returned
    :class:`Identification` are those of the refined hull."""
    from scipy.optimize import least_squares

    rec, problem = ident.record, _Windows(ident.record, window)
    p0 = _spd_parameters(ident.hull)
    scale = np.concatenate([np.ones(4), np.maximum(np.abs(p0[4:]), 1.0)])
    sol = least_squares(lambda p: problem.residual(_spd_hull(p)), p0, x_scale=scale, max_nfev=evaluations)
    hull = _spd_hull(sol.x)
    err = (problem.simulate(hull) - problem.measured).reshape(-1, 3)
    output = {n: float(np.sqrt(np.mean(err[:, k] ** 2))) for k, n in enumerate(("u", "v", "r"))}
    out = Identification(hull, *residuals(rec, hull), record=rec, equation_error=ident.hull, output_error=output)
    return out


def simulate_check(ident: Identification) -> list[dict]:
    """The identified model re-run with the recorded inputs from the recorded state at the start of each manoeuvre:
    its largest errors in u, v, r and heading against the hull (the model mismatch, in the units of the motion)."""
    rec, hull = ident.record, ident.hull
    bounds = [s for s, _ in rec.segments] + [len(rec.f)]
    out = []
    for (start, name), end in zip(rec.segments, bounds[1:]):
        j = start * rec.hold
        s = tuple(rec.motion[j])
        err = np.zeros(4)
        for k in range(start, end):
            force = generalized_force(hull, *rec.f[k])
            s = integrate(lambda st, fo=force: plant_rhs(hull, st, fo, (0.0, 0.0)), s, rec.h * rec.hold, 0.05)
            m = rec.motion[(k + 1) * rec.hold]
            err = np.maximum(err, np.abs(np.asarray([s[3] - m[3], s[4] - m[4], s[5] - m[5], s[2] - m[2]])))
        seconds = (end - start) * rec.h * rec.hold
        out.append({"manoeuvre": name, "seconds": seconds, "u": err[0], "v": err[1], "r": err[2], "psi": err[3]})
    ident.simulation = out
    return out


def identify(
    plan, case: CaseStudy, limits: ActuatorLimits, h: float = 0.1, hold: int = 2, refined: bool = True
) -> Identification:
    """Run the manoeuvres on their hull (``plan``: the port map resolved, ``plan.py``) and fit the model (refined
    by output error unless the integral equations fit exactly, or ``refined`` is False)."""
    if plan.mapping.input_kind != "thrust_rudder":
        raise SwapError(
            f"{plan.mapping.source}: identify fits B of f = (thrust, rudder); a hull with [hull] inputs = 'force' "
            f"takes [X, Y, N] (give its matrices in an .ssv instead)"
        )
    ident = fit(run_manoeuvres(plan, case, limits, h, hold))
    if refined and not ident.exact:
        ident = refine(ident)
    simulate_check(ident)
    return ident


def format_identification(ident: Identification, case: CaseStudy, compare: Vessel | None = None) -> str:
    """The fit, its residuals and check, ε, and the paper's conditions for ``case`` with the identified hull."""
    from ..analysis.conditions import evaluate_conditions, format_conditions

    rec, h = ident.record, ident.hull
    lines = [
        f"identified hull at the CG (b11 = 1), from {len(rec.segments)} manoeuvres, {rec.duration:.0f} s, "
        f"{len(rec.f)} intervals of {rec.h * rec.hold:g} s:"
    ]
    for n in MATRIX_ENTRIES:
        value = getattr(h, n)
        extra = ""
        if compare is not None:
            ref = getattr(compare, n)
            extra = f"   (given {ref:.7g}, relative difference {abs(value - ref) / abs(ref):.2e})" if ref else ""
        lines.append(f"  {n} = {value:.7g}{extra}")
    if ident.equation_error is not None:
        e = ident.equation_error
        lines.append(
            f"  (refined by output error over {WINDOW:g} s windows, M symmetric positive definite: the integral "
            f"equations alone gave m33 = {e.m33:.4g}, d33 = {e.d33:.4g}, b32 = {e.b32:.4g}, "
            f"m22 m33 - m23 m32 = {e.m22 * e.m33 - e.m23 * e.m32:.4g}; RMS output error "
            + ", ".join(f"{k} {v:.3g}" for k, v in ident.output_error.items())
            + ")"
        )
    lines.append("residuals of the interval equations (RMS; relative to the RMS force impulse):")
    for n in DOF:
        lines.append(f"  {n:5s} {ident.rms[n]:.4g}  ({100 * ident.relative[n]:.3g} %)")
    lines.append("the identified model re-run with the recorded inputs (largest error over each manoeuvre):")
    for s in ident.simulation:
        lines.append(
            f"  {s['manoeuvre']:26s} {s['seconds']:5.0f} s: u {s['u']:.3g} m/s, v {s['v']:.3g} m/s, "
            f"r {math.degrees(s['r']):.3g} deg/s, heading {math.degrees(s['psi']):.3g} deg"
        )
    try:
        lines.append(f"pivot point: eps = {ident.eps:.6g} m ahead of the CG")
        lines.append(format_conditions(evaluate_conditions(case.with_hull(h))))
    except (VesselError, ValueError) as exc:
        lines.append(f"the identified hull cannot be used by the controller: {exc}")
    return "\n".join(lines)


def write_hull_ssv(hull: Vessel, path) -> Path:
    """``hull.ssv`` (the matrices at the CG, SI) for ``vesselpf swap-hull --params``."""
    from ..ssp.write import ssv_xml, validate

    data = ssv_xml("hull", [(n, "Real", float(getattr(hull, n))) for n in MATRIX_ENTRIES])
    validate(data, "ssv", str(path))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


def identify_command(args) -> int:
    """``vesselpf identify``: fit, print, write ``hull.ssv``; exit 2 on a bad input, 1 if the hull is unusable."""
    from ..ssp.systems import model_descriptions
    from .plan import plan_swap
    from .swap import our_fmus_or_build

    case = CASES[args.case]
    limits = limits_of(
        case,
        ActuatorLimits(
            args.rudder_max * math.pi / 180, args.rudder_rate * math.pi / 180, args.thrust_min, args.thrust_max
        ),
    )
    try:
        mds = model_descriptions(our_fmus_or_build(args.fmus, ["plant", "controller"]))
        mapping = read_mapping(args.map)
        uses_matrices = any(isinstance(v, tuple) and v[0] in MATRIX_ENTRIES for v in mapping.parameters.values())
        if uses_matrices and not args.params:
            raise SwapError(f"{args.map}: [parameters] sets their hull matrices from m11 ...: give --params")
        given = hull_from_ssv(args.params) if args.params else None
        compare = hull_from_ssv(args.compare) if args.compare else None
        plan = plan_swap(args.fmu, mapping, given or case.hull, case, mds)
        print(f"identifying {Path(args.fmu).name} ({limits.describe()}) ...", flush=True)
        ident = identify(plan, case, limits, args.step, args.hold, not args.no_refine)
    except SwapError as exc:
        print(f"vesselpf identify: {exc}", file=sys.stderr)
        return 2
    print(format_identification(ident, case, compare))
    try:
        ident.hull.validate()
    except VesselError as exc:
        print(f"vesselpf identify: the identified hull is not usable: {exc}", file=sys.stderr)
        return 1
    print(write_hull_ssv(ident.hull, args.out))
    return 0


def add_identify_parser(subparsers) -> None:
    """Register ``identify`` on the CLI's subparsers."""
    s = subparsers.add_parser("identify", help="fit M, D, B (COG_eq:relVelMod) to your hull FMU; writes hull.ssv")
    s.add_argument("--fmu", required=True, help="your hull FMU (FMI 2.0 co-simulation)")
    s.add_argument("--map", required=True, help="its port map (TOML, docs/own-hull.md)")
    s.add_argument("--out", default="hull.ssv", help="the .ssv to write (default: hull.ssv)")
    s.add_argument("--case", default="sine", choices=sorted(CASES), help="case for the conditions and the start")
    s.add_argument("--params", default=None, help=".ssv for [parameters] that take m11 ... b32 (if the map has any)")
    s.add_argument("--compare", default=None, help=".ssv of known matrices to compare with")
    s.add_argument("--fmus", default="dist", help="folder with our built FMUs (for our units; built if missing)")
    s.add_argument("--step", type=float, default=0.1, help="communication step [s] (default 0.1)")
    s.add_argument("--hold", type=int, default=2, help="steps per held input interval (default 2: Simpson)")
    s.add_argument("--no-refine", action="store_true", help="the integral-equation fit only (no output-error step)")
    s.add_argument("--rudder-max", type=float, default=35.0, help="[deg] unless the case has actuator limits")
    s.add_argument("--rudder-rate", type=float, default=3.0, help="[deg/s] unless the case has actuator limits")
    s.add_argument("--thrust-min", type=float, default=-0.5e6, help="[N] unless the case has actuator limits")
    s.add_argument("--thrust-max", type=float, default=1.0e6, help="[N] unless the case has actuator limits")
    s.set_defaults(func=identify_command)
