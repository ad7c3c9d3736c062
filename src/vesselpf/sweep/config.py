"""Study configuration (TOML): the base system, fixed parameters, a grid and/or random draws, expanded into runs.

A study parameter is either a raw FMU parameter ``'<component>.<variable>'`` or one of the names in :data:`ALIASES`
(pivot-point initial pose, current speed and direction, controller and observer gains, the macro step), which
:func:`resolve` turns into FMU parameter overrides with the core's own conversions (``cases.pivot_initial_to_cg``).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import random
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import tomllib

from ..cases import CASES, CaseStudy
from ..resources import data_dir

#: study-level names and what they set (documented in docs/sweeps.md)
ALIASES = {
    "x0": "pivot-point initial x [m]",
    "y0": "pivot-point initial y [m]",
    "psi0": "initial heading [rad]",
    "psi0_deg": "initial heading [deg]",
    "current_speed": "constant current |V_c| [m/s] (sets current.Vx1, Vy1, Vx2, Vy2: no switch)",
    "current_direction_deg": "direction the current flows towards, from the x axis [deg]",
    "u_rd": "controller.u_rd [m/s]",
    "k_u": "controller.k_u",
    "k1": "controller.k1",
    "k2": "controller.k2",
    "k_delta": "controller.k_delta",
    "mu": "controller.mu",
    "theta0": "controller.theta0 [m]",
    "kx1": "observer.kx1",
    "ky1": "observer.ky1",
    "kx2": "observer.kx2",
    "ky2": "observer.ky2",
    "step": 'fixed macro step of the master [s] (absent or "adaptive": the system\'s error-controlled steps)',
    "boost": "the case's saturation-aware yaw boost, scaled: controller.k1_boost, k2_boost = boost x the case's "
    "(0: off, the paper's law)",
    "rudder_max_deg": "actuators.rudder_max [deg]",
    "rudder_rate_deg": "actuators.rudder_rate [deg/s]",
}
_CONTROLLER = ("u_rd", "k_u", "k1", "k2", "k_delta", "mu", "theta0")
_OBSERVER = ("kx1", "ky1", "kx2", "ky2")
_POSE = ("x0", "y0", "psi0", "psi0_deg")
_CURRENT = ("current_speed", "current_direction_deg")
_ACTUATORS = {"rudder_max_deg": "actuators.rudder_max", "rudder_rate_deg": "actuators.rudder_rate"}
_STUDY_KEYS = {
    "name",
    "system",
    "step",
    "stop",
    "output_interval",
    "settle_tolerance",
    "timeout",
    "substep",
    "isolation",
    "figure",
}
FIGURES = ("initial_position", "current", "gains", "none")


class ConfigError(ValueError):
    """A study configuration cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a study: its study-level values, the FMU overrides they resolve to, and the experiment."""

    run_id: int
    key: str  # hash of system + experiment + overrides: identifies a run across resumes
    values: dict[str, float]  # study-level parameter values (the table's parameter columns)
    parameters: dict[str, float]  # '<component>.<variable>' -> value, passed to runner.simulate
    system: str
    step: float | None  # None: the system's error-controlled steps
    stop: float
    output_interval: float
    settle_tolerance: float
    timeout: float | None
    isolation: str


@dataclass
class StudyConfig:
    """A parsed study file (see docs/sweeps.md for the format)."""

    name: str
    system: str
    step: float | None  # None ("adaptive", the default): the system's error-controlled steps
    stop: float
    output_interval: float
    settle_tolerance: float = 1.0
    timeout: float | None = 1800.0
    substep: str | float | None = None  # "step": FMU max_substep = the run's macro step
    isolation: str = "process"  # "process": each run in a fresh interpreter; "worker": in the worker
    figure: str = "none"
    fixed: dict[str, float] = field(default_factory=dict)
    grid: dict[str, list[float]] = field(default_factory=dict)
    random_n: int = 0
    random_seed: int = 0
    random: dict[str, tuple] = field(default_factory=dict)  # name -> ("uniform", lo, hi) | ("normal", mean, sd)
    source: str = "<dict>"

    @property
    def case(self) -> CaseStudy | None:
        return CASES.get(self.system)

    def parameter_names(self) -> list[str]:
        """Study-level names that vary (the table's parameter columns), in file order."""
        return [*self.grid, *[n for n in self.random if n not in self.grid]]

    def runs(self) -> list[RunSpec]:
        """Every run: the grid's full factorial (times ``random_n`` draws if any), duplicates removed."""
        names = list(self.grid)
        combos = [dict(zip(names, c)) for c in itertools.product(*self.grid.values())] if names else [{}]
        if self.random:
            rng = random.Random(self.random_seed)
            draws = [{n: _draw(rng, spec) for n, spec in self.random.items()} for _ in range(self.random_n)]
            combos = [{**c, **d} for c in combos for d in draws]
        out, seen = [], set()
        for values in combos:
            spec = self._spec(len(out), values)
            if spec.key not in seen:
                seen.add(spec.key)
                out.append(spec)
        return out

    def _spec(self, run_id: int, values: dict[str, float]) -> RunSpec:
        merged = {**self.fixed, **values}
        step = merged.pop("step", self.step)
        step = None if step is None else float(step)
        params = resolve(merged, self.case, self.source)
        if self.substep == "step":
            if step is not None:  # error-controlled steps keep the FMUs' own substeps
                params.setdefault("plant.max_substep", step)
                params.setdefault("controller.max_substep", step)
        elif self.substep is not None:
            params.setdefault("plant.max_substep", float(self.substep))
            params.setdefault("controller.max_substep", float(self.substep))
        ident = json.dumps([self.system, step, self.stop, self.output_interval, sorted(params.items())])
        key = hashlib.sha1(ident.encode()).hexdigest()[:12]
        return RunSpec(
            run_id,
            key,
            {k: float(v) for k, v in values.items()},
            params,
            self.system,
            step,
            float(self.stop),
            float(self.output_interval),
            float(self.settle_tolerance),
            None if self.timeout is None else float(self.timeout),
            self.isolation,
        )


def _draw(rng: random.Random, spec: tuple) -> float:
    kind, a, b = spec
    return rng.uniform(a, b) if kind == "uniform" else rng.gauss(a, b)


def resolve(values: dict[str, float], case: CaseStudy | None, source: str = "<study>") -> dict[str, float]:
    """FMU parameter overrides for study-level ``values`` (aliases and raw '<component>.<variable>' names)."""
    params: dict[str, float] = {}
    for name, v in values.items():
        if "." in name:
            comp = name.partition(".")[0]
            if case is not None and comp not in case.values:
                raise ConfigError(
                    f"{source}: parameter {name!r}: the case {case.name!r} has no component {comp!r} "
                    f"(components: {', '.join(case.values)})"
                )
            params[name] = float(v)
        elif name in _CONTROLLER:
            params[f"controller.{name}"] = float(v)
        elif name in _OBSERVER:
            params[f"observer.{name}"] = float(v)
        elif name in _ACTUATORS:
            params[_ACTUATORS[name]] = math.radians(float(v))
        elif name == "boost":
            params.update(_boost(float(v), case, source))
        elif name not in _POSE and name not in _CURRENT:
            raise ConfigError(
                f"{source}: unknown study parameter {name!r}; use '<component>.<variable>' or one "
                f"of {', '.join(ALIASES)}"
            )
    if "psi0" in values and "psi0_deg" in values:
        raise ConfigError(f"{source}: give psi0 or psi0_deg, not both")
    if any(n in values for n in _POSE):
        if case is None:
            raise ConfigError(
                f"{source}: x0/y0/psi0 are pivot-point values converted with a built-in case's hull; "
                "for an .ssp system set 'plant.x0', 'plant.y0', 'plant.psi0' (the CG) instead"
            )
        from ..cases import pivot_initial_to_cg

        x, y, psi, u, v, r = case.initial_pivot
        x = float(values.get("x0", x))
        y = float(values.get("y0", y))
        psi = (
            float(values["psi0"])
            if "psi0" in values
            else (math.radians(float(values["psi0_deg"])) if "psi0_deg" in values else psi)
        )
        cg = pivot_initial_to_cg(case.hull, (x, y, psi, u, v, r))
        for i, n in enumerate(("x0", "y0", "psi0", "u0", "v0", "r0")):
            params[f"plant.{n}"] = float(cg[i])
    if any(n in values for n in _CURRENT):
        if "current_speed" not in values:
            raise ConfigError(f"{source}: current_direction_deg needs current_speed")
        speed = float(values["current_speed"])
        ang = math.radians(float(values.get("current_direction_deg", 0.0)))
        vx, vy = speed * math.cos(ang) + 0.0, speed * math.sin(ang) + 0.0
        vx, vy = (0.0 if abs(vx) < 1e-15 else vx), (0.0 if abs(vy) < 1e-15 else vy)
        params.update({"current.Vx1": vx, "current.Vy1": vy, "current.Vx2": vx, "current.Vy2": vy})
    return params


def _boost(scale: float, case: CaseStudy | None, source: str) -> dict[str, float]:
    """controller.k1_boost, k2_boost: ``scale`` times the case's (docs/saturation-design.md)."""
    if case is None or not case.gains.boosted:
        raise ConfigError(f"{source}: 'boost' scales the yaw boost of a built-in case that has one (sine-limited)")
    return {f"controller.{n}": scale * getattr(case.gains, n) for n in ("k1_boost", "k2_boost")}


def _values(source: str, key: str, spec) -> list[float]:
    """A grid axis: a list of numbers, or a table {start, stop, num} (inclusive, like numpy.linspace)."""
    if isinstance(spec, dict):
        missing = {"start", "stop", "num"} - set(spec)
        if missing or set(spec) - {"start", "stop", "num"}:
            raise ConfigError(f"{source}: [grid] {key}: a range needs exactly start, stop, num (got {sorted(spec)})")
        n = int(spec["num"])
        if n < 1:
            raise ConfigError(f"{source}: [grid] {key}: num must be >= 1")
        a, b = float(spec["start"]), float(spec["stop"])
        return [a] if n == 1 else [a + (b - a) * i / (n - 1) for i in range(n)]
    if isinstance(spec, list) and spec and all(isinstance(v, (int, float)) for v in spec):
        return [float(v) for v in spec]
    raise ConfigError(f"{source}: [grid] {key}: expected a list of numbers or {{start, stop, num}}, got {spec!r}")


def _number(source: str, where: str, value, positive=True) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(value)
        or (positive and value <= 0)
    ):
        raise ConfigError(f"{source}: {where} = {value!r} must be a {'positive ' if positive else ''}number")
    return float(value)


#: a study name becomes file names (``<out>/<name>.csv``): letters, digits, '.', '_' and '-', not starting with '.'
NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]*")
#: study-level names each figure needs among the varied parameters
FIGURE_AXES = {"initial_position": ("x0", "y0"), "current": ("current_speed",), "gains": ("k1", "k2"), "none": ()}


def parse_config(doc: dict, source: str = "<dict>") -> StudyConfig:
    """A :class:`StudyConfig` from the TOML document ``doc``; every error names ``source`` and the key. Every run is
    resolved and checked here (names, steps, figure axes), so that a bad study fails before any run starts;
    :func:`check_against_fmus` checks the raw FMU parameter names against the built FMUs."""
    st = _study_table(doc, source)
    system, case = _system(st["system"], source)
    exp = _experiment(st, case, source)
    settings = _settings(st, source)
    grid = {k: _values(source, k, v) for k, v in (doc.get("grid") or {}).items()}
    fixed = {k: _number(source, f"[fixed] {k}", v, positive=False) for k, v in (doc.get("fixed") or {}).items()}
    n, seed, rnd = _random(doc.get("random") or {}, source)
    cfg = StudyConfig(st["name"], system, *exp.values(), *settings, fixed, grid, n, seed, rnd, source)
    if not cfg.grid and not cfg.random:
        raise ConfigError(f"{source}: nothing varies: give a [grid] and/or [random] table")
    missing = [a for a in FIGURE_AXES[cfg.figure] if a not in cfg.parameter_names()]
    if missing:
        raise ConfigError(
            f"{source}: [study] figure = {cfg.figure!r} needs {', '.join(missing)} in [grid] or [random] "
            f"(varied: {', '.join(cfg.parameter_names())}); set figure = 'none' or vary them"
        )
    for spec in cfg.runs():  # every run resolved now: a bad name or value fails before any run starts
        _check_experiment(spec, source)
    return cfg


def _study_table(doc: dict, source: str) -> dict:
    """The [study] table, its keys and its name checked."""
    unknown = set(doc) - {"study", "fixed", "grid", "random"}
    if unknown:
        raise ConfigError(f"{source}: unknown table(s) {sorted(unknown)}; expected [study], [fixed], [grid], [random]")
    st = doc.get("study")
    if not isinstance(st, dict):
        raise ConfigError(f"{source}: missing [study] table")
    bad = set(st) - _STUDY_KEYS
    if bad:
        raise ConfigError(f"{source}: [study] unknown key(s) {sorted(bad)}; allowed: {sorted(_STUDY_KEYS)}")
    for k in ("name", "system"):
        if not isinstance(st.get(k), str) or not st[k]:
            raise ConfigError(f"{source}: [study] {k} must be a non-empty string")
    if not NAME_PATTERN.fullmatch(st["name"]):
        raise ConfigError(
            f"{source}: [study] name = {st['name']!r}: the name makes the table's file name; use letters, digits, "
            f"'.', '_' and '-' only (no '/', no leading '.')"
        )
    return st


def _system(system: str, source: str) -> tuple[str, CaseStudy | None]:
    """(system as runs give it, its built-in case or None): a path relative to the study file."""
    case = CASES.get(system)
    if case is None:
        p = Path(system)
        if not p.is_absolute():
            p = (Path(source).parent / p) if Path(source).exists() else p
        system = str(p)
    return system, case


def _experiment(st: dict, case: CaseStudy | None, source: str) -> dict[str, float | None]:
    defaults = (case.stop_time, case.output_interval) if case else (None, None)
    step = st.get("step", "adaptive")  # absent or "adaptive": the system's own stepping (error-controlled)
    exp = {"step": None if step == "adaptive" else _number(source, "[study] step", step)}
    for k, d in zip(("stop", "output_interval"), defaults):
        v = st.get(k, d if k != "output_interval" or case else exp["step"])
        if v is None:
            raise ConfigError(f"{source}: [study] {k} is required for a system that is not a built-in case")
        exp[k] = _number(source, f"[study] {k}", v)
    return exp


def _settings(st: dict, source: str) -> tuple:
    """(settle_tolerance, timeout, substep, isolation, figure) of the [study] table."""
    tol = _number(source, "[study] settle_tolerance", st.get("settle_tolerance", 1.0))
    timeout = st.get("timeout", 1800.0)
    timeout = None if timeout in (0, None) else _number(source, "[study] timeout", timeout)
    substep = st.get("substep")
    if substep is not None and substep != "step":
        substep = _number(source, "[study] substep", substep)
    isolation = st.get("isolation", "process")
    if isolation not in ("process", "worker"):
        raise ConfigError(f"{source}: [study] isolation = {isolation!r}: expected 'process' or 'worker'")
    figure = st.get("figure", "none")
    if figure not in FIGURES:
        raise ConfigError(f"{source}: [study] figure = {figure!r}: expected one of {FIGURES}")
    return tol, timeout, substep, isolation, figure


def _random(table: dict, source: str) -> tuple[int, int, dict[str, tuple]]:
    """(n, seed, name -> (kind, a, b)) of the [random] table; a uniform range must be ordered, a normal sd > 0."""
    rnd_doc = dict(table)
    n = rnd_doc.pop("n", 0)
    seed = rnd_doc.pop("seed", 0)
    rnd = {}
    for k, spec in rnd_doc.items():
        if not (isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in ("uniform", "normal")):
            raise ConfigError(f"{source}: [random] {k}: expected {{uniform = [lo, hi]}} or {{normal = [mean, sd]}}")
        kind, ab = next(iter(spec.items()))
        if not (isinstance(ab, list) and len(ab) == 2):
            raise ConfigError(f"{source}: [random] {k}: {kind} needs two numbers")
        a, b = (_number(source, f"[random] {k}", x, False) for x in ab)
        if kind == "uniform" and not a < b:
            raise ConfigError(f"{source}: [random] {k}: uniform = [{a:g}, {b:g}]: the low end must be below the high")
        if kind == "normal" and not b > 0:
            raise ConfigError(f"{source}: [random] {k}: normal = [{a:g}, {b:g}]: the standard deviation must be > 0")
        rnd[k] = (kind, a, b)
    if rnd and not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
        raise ConfigError(f"{source}: [random] n = {n!r} must be a positive integer when draws are given")
    return (int(n) if rnd else 0), int(seed), rnd


def _check_experiment(spec: RunSpec, source: str) -> None:
    """The master would take this run's step, stop and output interval (whole numbers of steps)."""
    from ..master.simulation import Experiment
    from ..master.stepping import StepControl

    adaptive = spec.step is None  # the system's error-controlled steps: stop and output interval checked
    try:
        Experiment.check(0.0, StepControl() if adaptive else spec.step, spec.stop, spec.output_interval, spec.timeout)
    except ValueError as exc:
        step = "error-controlled steps" if adaptive else f"step {spec.step:g} s"
        raise ConfigError(
            f"{source}: run {spec.run_id} ({', '.join(f'{k} = {v:g}' for k, v in spec.values.items())}): {step}, "
            f"stop {spec.stop:g} s, output_interval {spec.output_interval:g} s: {exc}"
        ) from None


def check_against_fmus(cfg: StudyConfig, model_descriptions: dict[str, object]) -> None:
    """Every '<component>.<variable>' a run sets is a parameter of that component's FMU (``model_descriptions``:
    component -> fmpy ModelDescription); ConfigError naming the study file, the name and the choices."""
    for spec in cfg.runs():
        for key in spec.parameters:
            comp, _, var = key.partition(".")
            md = model_descriptions.get(comp)
            if md is None:
                raise ConfigError(
                    f"{cfg.source}: parameter {key!r}: no component {comp!r} in {cfg.system} "
                    f"(components: {', '.join(model_descriptions)})"
                )
            settable = {v.name for v in md.modelVariables if v.causality in ("parameter", "input")}
            if var not in settable:
                raise ConfigError(
                    f"{cfg.source}: parameter {key!r}: the FMU of {comp!r} has no parameter {var!r}"
                    + (f" (parameters: {', '.join(sorted(settable))})" if len(settable) < 40 else "")
                )


def studies_dir() -> Path:
    """Folder of the built-in studies (``studies/``)."""
    return data_dir("studies")


def load_config(path_or_name: str | Path) -> StudyConfig:
    """Read a study TOML file, or a built-in study by name (``studies/<name>.toml``)."""
    p = Path(path_or_name)
    if not p.exists() and (studies_dir() / f"{path_or_name}.toml").exists():
        p = studies_dir() / f"{path_or_name}.toml"
    if not p.is_file():
        builtin = sorted(q.stem for q in studies_dir().glob("*.toml"))
        raise ConfigError(f"{path_or_name}: no such study file (built-in studies: {', '.join(builtin) or 'none'})")
    try:
        doc = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    return parse_config(doc, str(p))


def builtin_studies() -> Sequence[str]:
    return sorted(q.stem for q in studies_dir().glob("*.toml"))
