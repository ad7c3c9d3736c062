"""The paper's assumptions, Lemma 2, Lemma 3 and Condition 1, evaluated from a case's own parameters.

Everything is computed from the hull, gains, path and currents of a :class:`~vesselpf.cases.CaseStudy` (never from
the paper's printed numbers): X(u), Y(u) of ``COG-eq:Xur``/``COG-eq:Yur`` at the pivot point
(``PivotModel(hull.at_pivot())``) over u in [-V_max, u_rd].

Lemma 3 is printed as ``COG-eq:mu``: mu > 8 X_max / (Y_min - 2 X_max kappa_max). Its proof needs
X_max (2 kappa_max + 8/Delta) < Y_min (``COG-eq:condlem3``) for every path error, and Delta = sqrt(mu + x^2 + y^2)
(``COG-eq:Delta``) is smallest, sqrt(mu), at zero error, so the condition holds for all errors iff
sqrt(mu) > 8 X_max / (Y_min - 2 X_max kappa_max), i.e. mu > (8 X_max / (Y_min - 2 X_max kappa_max))^2 [m^2].
Both are reported (docs/conditions.md).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from ..cases import CaseStudy, resolve_case
from ..model.hull import PivotModel
from ..model.paths import Path

#: samples of u over [-V_max, u_rd] (X and Y are linear, so the end points already give the extremes)
_U_SAMPLES = 201


@dataclass(frozen=True)
class Conditions:
    """Numbers of the paper's conditions for one case, and a warning per condition that fails."""

    case: str
    V_max: float  # Assumption 1: max |V_c| over the case's currents [m/s]
    current_switches: bool  # the current changes once (Assumption 1 holds on each interval only)
    u_rd: float  # [m/s]
    Y_max: float  # max Y(u) over [-V_max, u_rd] (Assumption 2: < 0) [1/s]
    Y_min: float  # -Y_max: Y(u) <= -Y_min < 0 [1/s]
    X_max: float  # max |X(u)| over [-V_max, u_rd] [m/s]
    kappa_max: float  # max |kappa| of the path [1/m]
    kappa_bound: float  # Lemma 2: Y_min / (2 X_max) [1/m]
    mu: float  # the case's look-ahead constant [m^2]
    mu_bound_printed: float  # COG-eq:mu as printed: 8 X_max / (Y_min - 2 X_max kappa_max)
    mu_bound_consistent: float  # its square: mu > this makes X_max (2 kappa_max + 8/Delta) < Y_min [m^2]
    min_C_r: float | None = None  # Condition 1 from a run (C_r > 0 throughout)
    warnings: dict[str, str] = field(default_factory=dict)
    #: gains against the actuator limits (``analysis.saturation.compatibility``); None for ideal actuators
    actuators: dict[str, float] | None = None

    @property
    def assumption2(self) -> bool:
        return self.Y_max < 0

    @property
    def assumption3(self) -> bool:
        return self.u_rd > 2 * self.V_max

    @property
    def lemma2(self) -> bool:
        return self.assumption2 and self.kappa_max < self.kappa_bound

    @property
    def lemma3_printed(self) -> bool:
        return self.lemma2 and self.mu > self.mu_bound_printed

    @property
    def lemma3_consistent(self) -> bool:
        return self.lemma2 and self.mu > self.mu_bound_consistent


def case_currents(case: CaseStudy) -> list[Sequence[float]]:
    """The currents a run of ``case`` can meet: current1, and current2 if the switch is reachable."""
    switches = case.current.can_switch
    return [case.current1, case.current2] if switches else [case.current1]


def path_max_curvature(path: Path) -> float:
    """max |kappa| of ``path``: its closed form if it has one, else sampled every metre of arc length."""
    if hasattr(path, "max_curvature"):
        return float(path.max_curvature())
    n = max(2, int(math.ceil(path.length)) + 1)
    return max(abs(path.point(path.length * i / (n - 1)).kappa) for i in range(n))


def evaluate_conditions(case: CaseStudy, results_csv: str | None = None, path: Path | None = None) -> Conditions:
    """All conditions of the paper for ``case`` (and Condition 1 from ``results_csv`` if given)."""
    currents = case_currents(case)
    V_max = max(math.hypot(vx, vy) for vx, vy in currents)
    switches = len(currents) > 1 and tuple(case.current1) != tuple(case.current2)
    u_rd = case.gains.u_rd
    model = PivotModel(case.hull.validate().at_pivot())
    lo, hi = -V_max, u_rd
    us = [lo + (hi - lo) * i / (_U_SAMPLES - 1) for i in range(_U_SAMPLES)]
    Y_max = max(model.Y(u) for u in us)
    X_max = max(abs(model.X(u)) for u in us)
    Y_min = -Y_max
    path = path if path is not None else case.build_path()
    kappa_max = path_max_curvature(path)
    kappa_bound = Y_min / (2 * X_max) if X_max > 0 else math.inf
    margin = Y_min - 2 * X_max * kappa_max
    printed = 8 * X_max / margin if margin > 0 else math.inf
    consistent = printed**2
    mu = case.gains.mu
    min_C_r = read_min_column(results_csv, "C_r") if results_csv else None

    w: dict[str, str] = {}
    if switches:
        w["Assumption 1"] = (
            f"the current is not constant: it switches from {tuple(case.current1)} to "
            f"{tuple(case.current2)} m/s at theta = {case.switch_theta:.6g} m (the proofs cover "
            "each constant interval only)"
        )
    if not Y_max < 0:
        w["Assumption 2"] = f"Y(u) reaches {Y_max:.6g} 1/s >= 0 on [-V_max, u_rd] = [{lo:.6g}, {hi:.6g}] m/s"
    if not u_rd > 2 * V_max:
        w["Assumption 3"] = f"u_rd = {u_rd:.6g} m/s is not above 2 V_max = {2 * V_max:.6g} m/s"
    if not (Y_max < 0 and kappa_max < kappa_bound):
        w["Lemma 2"] = f"kappa_max = {kappa_max:.6g} 1/m is not below Y_min/(2 X_max) = {kappa_bound:.6g} 1/m"
    if not mu > printed:
        w["Lemma 3 (printed)"] = f"mu = {mu:.6g} is not above the printed bound {printed:.6g}"
    if not mu > consistent:
        w["Lemma 3"] = (
            f"mu = {mu:.6g} m^2 is not above (8 X_max/(Y_min - 2 X_max kappa_max))^2 = "
            f"{consistent:.6g} m^2: the sufficient condition of the proof does not hold at small path "
            "errors (Delta < 8 X_max/(Y_min - 2 X_max kappa_max))"
        )
    if min_C_r is not None and not min_C_r > 0:
        w["Condition 1"] = f"min C_r = {min_C_r:.6g} is not positive in {results_csv}"
    actuators = None
    limits = case.actuator_limits
    if not limits.ideal:  # the theorem assumes exact actuators: test the gains against the limits
        from .saturation import compatibility

        comp = compatibility(case.hull, case.gains, limits, kappa_max, V_max, case.longest_step or case.step)
        actuators = comp.numbers
        w.update(comp.warnings)
    return Conditions(
        case.name,
        V_max,
        switches,
        u_rd,
        Y_max,
        Y_min,
        X_max,
        kappa_max,
        kappa_bound,
        mu,
        printed,
        consistent,
        min_C_r,
        w,
        actuators,
    )


def read_min_column(csv_path: str, variable: str) -> float:
    """Minimum of the column named ``variable`` (or ``<instance>.variable``) of a results CSV."""
    try:
        with open(csv_path, newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader, None)
            if header is None:
                raise ValueError(f"{csv_path}: empty file")
            names = [h.strip() for h in header]
            hits = [i for i, n in enumerate(names) if n == variable or n.endswith("." + variable)]
            if not hits:
                raise ValueError(f"{csv_path}: no column {variable!r} (or '<instance>.{variable}') in the header")
            col, values = hits[0], []
            for line_no, row in enumerate(reader, start=2):
                if not row:
                    continue
                if line_no == 2 and not _is_number(row[0]):
                    continue  # the units row of vesselpf's results CSV (docs/master.md)
                try:
                    values.append(float(row[col]))
                except (IndexError, ValueError):
                    raise ValueError(
                        f"{csv_path}, line {line_no}: column {names[col]!r} is not a number: "
                        f"{row[col] if col < len(row) else '<missing>'!r}"
                    ) from None
    except OSError as exc:
        raise ValueError(f"cannot read results file {csv_path}: {exc.strerror}") from None
    if not values:
        raise ValueError(f"{csv_path}: no data rows")
    return min(values)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def format_conditions(c: Conditions) -> str:
    """Human-readable report of :func:`evaluate_conditions`."""
    ok = lambda b: "holds" if b else "FAILS"
    lines = [
        f"case {c.case}: conditions computed from the case's parameters (X, Y at the pivot point)",
        f"  Assumption 1  V_max = max |V_c| = {c.V_max:.6g} m/s"
        + ("  (current switches once: constant on each interval only)" if c.current_switches else ""),
        f"  Assumption 2  Y(u) < 0 on [-V_max, u_rd] = [{-c.V_max:.6g}, {c.u_rd:.6g}] m/s: max Y = {c.Y_max:.6g} 1/s, "
        f"Y_min = {c.Y_min:.6g} 1/s  -> {ok(c.assumption2)}",
        f"  Assumption 3  u_rd = {c.u_rd:.6g} > 2 V_max = {2 * c.V_max:.6g} m/s  -> {ok(c.assumption3)}",
        f"  X_max = max |X(u)| on [-V_max, u_rd] = {c.X_max:.6g} m/s",
        f"  kappa_max = {c.kappa_max:.6g} 1/m",
        f"  Lemma 2       kappa_max < Y_min/(2 X_max) = {c.kappa_bound:.6g} 1/m  -> {ok(c.lemma2)}",
        f"  Lemma 3       printed COG-eq:mu:        mu > 8 X_max/(Y_min - 2 X_max kappa_max) = "
        f"{c.mu_bound_printed:.6g}   (case mu = {c.mu:.6g})  -> {ok(c.lemma3_printed)}",
        f"                dimensionally consistent: mu > (8 X_max/(Y_min - 2 X_max kappa_max))^2 = "
        f"{c.mu_bound_consistent:.6g} m^2  -> {ok(c.lemma3_consistent)}",
    ]
    if c.min_C_r is not None:
        lines.append(f"  Condition 1   min C_r over the run = {c.min_C_r:.6g}  -> {ok(c.min_C_r > 0)}")
    else:
        lines.append("  Condition 1   C_r > 0: needs a run (--results CSV)")
    if c.actuators is not None:
        lines += _actuator_lines(c.actuators)
    for name, msg in c.warnings.items():
        lines.append(f"warning [{name}]: {msg}")
    return "\n".join(lines)


def _actuator_lines(a: dict[str, float]) -> list[str]:
    """The gains-against-limits items of docs/saturation-design.md ("The check")."""
    deg = math.degrees
    lines = [
        f"  Actuators     far-field loop: crossover {a['far_crossover']:.4g} rad/s, phase margin "
        f"{a['far_phase_margin']:.0f} deg; full-scale rudder swing = {a['far_rate_ratio']:.3g} x the rate limit, "
        f"describing-function margin {a['far_df_phase_margin']:.0f} deg (>= 30)",
        f"                LOS turn-in needs {deg(a['los_rudder']):.3g} deg, {deg(a['los_rudder_rate']):.3g} deg/s; "
        f"steady turn on the tightest bend {deg(a['turn_rudder']):.3g} deg; thrust {a['thrust_needed']:.4g} N",
    ]
    if "near_crossover" in a:
        lines.append(
            f"                boost layer: crossover {a['near_crossover']:.4g} rad/s, swing "
            f"{a['near_rate_ratio']:.3g} x the rate limit, describing-function margin "
            f"{a['near_df_phase_margin']:.0f} deg (>= 30)"
        )
    if "sampling" in a:
        lines.append(f"                sampling: (k1 + k1_boost) h = {a['sampling']:.3g} (< 1)")
    return lines


def hull_source(case: CaseStudy, hull_file: str | None = None) -> str:
    """Which matrices the conditions are computed from: the plant's, or, for a plant that is not ours (a swapped
    hull, identified or given), those its controller was given."""
    from ..model.hull import MATRIX_ENTRIES

    if hull_file:
        return f"{hull_file} (given)"
    if all(n in case.values.get("plant", {}) for n in MATRIX_ENTRIES):
        return "the plant's matrices"
    return (
        "the matrices the controller was given (the plant is not ours: an identified or given hull, docs/own-hull.md)"
    )


def check_command(args) -> int:
    """``vesselpf check <case or system> [--results CSV] [--hull SSV]``: print the conditions computed from the
    system's parameter files; exit 1 if Condition 1 fails, 2 on bad input."""
    try:
        case = resolve_case(args.case)
        if getattr(args, "hull", None):  # a user's hull (docs/own-hull.md): its matrices at the CG from an .ssv
            from ..hulls.swap import hull_from_ssv

            case = case.with_hull(hull_from_ssv(args.hull))
        c = evaluate_conditions(case, getattr(args, "results", None))
    except ValueError as exc:
        print(f"vesselpf check: {exc}")
        return 2
    print(f"hull: {hull_source(case, getattr(args, 'hull', None))}")
    print(format_conditions(c))
    return 1 if "Condition 1" in c.warnings else 0
