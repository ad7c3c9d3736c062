"""A case study as data, read from its system's parameter files: the one source of a case's parameters.

:class:`CaseStudy` holds every parameter value the system's bindings apply (``ssp/<case>/*.ssv`` for the built-in
cases, or any ``.ssp``/folder), per component, and derives from them what the analysis needs: hull, gains, path,
currents, initial state. Every command (``run``, ``check``, ``verify``, ``sweep``) reads cases here, so an edited
``.ssv`` file changes all of them alike; overrides ('<component>.<variable>' -> value) go through
:meth:`CaseStudy.with_parameters`, the one way to change a case.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from .model.actuators import LIMIT_PARAMETERS, NO_LIMITS, ActuatorLimits, limits_from_parameters
from .model.control import BOOST_GAIN_NAMES, PAPER_GAIN_NAMES, ControllerGains
from .model.current import NO_SWITCH, SwitchingCurrent
from .model.hull import MATRIX_ENTRIES, Vessel, cg_to_point, point_to_cg
from .model.observer import ObserverGains
from .model.paths import Path as PathModel
from .model.paths import SinePath, make_path, zigzag_path

#: plant parameters of the initial CG state (x, y, psi, u_r, v_r, r)
INITIAL = ("x0", "y0", "psi0", "u0", "v0", "r0")
#: sine-path parameters of the controller -> keyword of :class:`SinePath`
SINE_OPTIONS = {"sine_amplitude": "amplitude", "sine_half_wavelength": "half_wavelength", "sine_x_end": "x_end"}
#: corner of the paper's zig-zag: arc length 1500 sqrt(2) m of the first segment
ZIGZAG_CORNER = zigzag_path().corners[0]

__all__ = ["CASES", "CaseStudy", "NO_SWITCH", "ZIGZAG_CORNER", "load_case", "pivot_initial_to_cg", "resolve_case"]


@dataclass(frozen=True)
class CaseStudy:
    """The parameters of one system and its default experiment.

    ``values``: component -> variable -> value of every parameter of the files bound to the component (an FMU
    takes those it has, as the master applies them).
    """

    name: str
    values: Mapping[str, Mapping[str, float]]
    stop_time: float
    step: float
    output_interval: float
    #: '<component>.<variable>' -> the file (or 'override') its value came from
    origins: Mapping[str, str] = field(default_factory=dict)
    source: str = ""
    #: the default run's longest macro step [s]: the error-controlled steps' max_step, None for a fixed ``step``
    longest_step: float | None = None

    # -- reading the values ----------------------------------------------------------------------------------------
    def value(self, component: str, variable: str) -> float:
        try:
            return self.values[component][variable]
        except KeyError:
            raise KeyError(
                f"case {self.name!r}: no value for '{component}.{variable}' (source {self.source})"
            ) from None

    def _hull_of(self, component: str) -> Vessel:
        return Vessel(**{n: float(self.value(component, n)) for n in MATRIX_ENTRIES})

    @property
    def hull(self) -> Vessel:
        """The plant's hull at the CG (the controller's if the plant has no hull parameters, e.g. a swapped hull)."""
        plant = self.values.get("plant", {})
        return self._hull_of("plant" if all(n in plant for n in MATRIX_ENTRIES) else "controller")

    @property
    def controller_hull(self) -> Vessel:
        """The hull model the controller is given."""
        return self._hull_of("controller")

    @property
    def gains(self) -> ControllerGains:
        """The controller's gains; the saturation-aware boost's only where the case sets them (else off)."""
        ctl = self.values.get("controller", {})
        values = {n: float(self.value("controller", n)) for n in PAPER_GAIN_NAMES}
        values.update({n: float(ctl[n]) for n in BOOST_GAIN_NAMES if n in ctl})
        return ControllerGains.from_parameters(**values)

    @property
    def actuator_limits(self) -> ActuatorLimits:
        """The limits of the ``actuators`` component (docs/actuators.md); none (ideal actuators) without one."""
        act = self.values.get("actuators")
        if act is None:
            return NO_LIMITS
        return limits_from_parameters(**{n: float(act[n]) for n in LIMIT_PARAMETERS if n in act})

    @property
    def observer(self) -> ObserverGains:
        return ObserverGains(**{f.name: float(self.value("observer", f.name)) for f in fields(ObserverGains)})

    @property
    def current(self) -> SwitchingCurrent:
        v = lambda n: float(self.value("current", n))
        return SwitchingCurrent((v("Vx1"), v("Vy1")), (v("Vx2"), v("Vy2")), v("switch_theta"))

    @property
    def current1(self) -> tuple[float, float]:
        return self.current.before

    @property
    def current2(self) -> tuple[float, float]:
        return self.current.after

    @property
    def switch_theta(self) -> float:
        return self.current.switch_theta

    @property
    def path(self) -> int:
        """The controller's path code (1 sine, 2 zig-zag)."""
        return int(self.value("controller", "path"))

    def build_path(self) -> PathModel:
        """The reference path, with the case's sine shape."""
        options = {}
        if self.path == SinePath.code:
            ctl = self.values.get("controller", {})
            options = {arg: float(ctl[name]) for name, arg in SINE_OPTIONS.items() if name in ctl}
        return make_path(self.path, **options)

    @property
    def theta0(self) -> float:
        return float(self.values.get("controller", {}).get("theta0", 0.0))

    def initial_cg(self) -> tuple[float, ...]:
        """Plant (CG) initial state (x, y, psi, u_r, v_r, r)."""
        return tuple(float(self.value("plant", n)) for n in INITIAL)

    @property
    def initial_pivot(self) -> tuple[float, ...]:
        """The initial state at the pivot point (the paper's [u_r, v_r, r, x, y, psi] as x, y, psi, u_r, v_r, r)."""
        return cg_to_point(self.initial_cg(), self.hull.pivot_offset())

    @property
    def overrides(self) -> dict[str, object]:
        """'<component>.<variable>' -> value of every value set by :meth:`with_parameters` (not from a file)."""
        return {
            key: self.values[comp][var]
            for key, origin in self.origins.items()
            if origin == "override"
            for comp, _, var in [key.partition(".")]
        }

    # -- changing a case -------------------------------------------------------------------------------------------
    def with_parameters(self, overrides: Mapping[str, float] | None) -> CaseStudy:
        """This case with '<component>.<variable>' -> value overrides (the components must exist)."""
        if not overrides:
            return self
        values = {c: dict(vs) for c, vs in self.values.items()}
        origins = dict(self.origins)
        for key, value in overrides.items():
            comp, _, var = str(key).partition(".")
            if comp not in values or not var:
                raise ValueError(
                    f"parameter override '{key}': expected '<component>.<variable>' with a component of "
                    f"{sorted(values)}"
                )
            values[comp][var] = value
            origins[f"{comp}.{var}"] = "override"
        return replace(self, values=values, origins=origins)

    def with_hull(self, hull: Vessel) -> CaseStudy:
        """This case with ``hull`` (at the CG) for the plant and the controller."""
        return self.with_parameters(
            {f"{c}.{n}": getattr(hull, n) for c in ("plant", "controller") if c in self.values for n in MATRIX_ENTRIES}
        )

    def with_initial_pivot(self, pose) -> CaseStudy:
        """This case started from ``pose`` = (x, y, psi, u_r, v_r, r) at the pivot point."""
        cg = pivot_initial_to_cg(self.hull, pose)
        return self.with_parameters({f"plant.{n}": float(v) for n, v in zip(INITIAL, cg)})


def pivot_initial_to_cg(hull: Vessel, pivot_state) -> tuple[float, ...]:
    """The CG state of a pose given at the hull's pivot point."""
    return point_to_cg(tuple(pivot_state), hull.pivot_offset())


def load_case(system, name: str | None = None) -> CaseStudy:
    """The :class:`CaseStudy` of a system (``.ssp``, folder or ``.ssd``): its bindings merged in order, as the
    master applies them, and its DefaultExperiment."""
    from .master.ssd import read_system

    spec = read_system(system)
    values: dict[str, dict[str, float]] = {}
    origins: dict[str, str] = {}
    for cname, comp in spec.components.items():
        vals = values.setdefault(cname, {})
        for origin, params in comp.bindings:
            for p in params:
                vals[p.name] = int(str(p.value).strip()) if p.type == "Integer" else float(p.value)
                origins[f"{cname}.{p.name}"] = origin
    missing = [k for k, v in (("stop time", spec.stop_time), ("macro step", spec.step)) if v is None]
    if missing:
        raise ValueError(f"{spec.location}: the DefaultExperiment gives no {' and no '.join(missing)}")
    return CaseStudy(
        name or spec.name,
        values,
        float(spec.stop_time),
        float(spec.step),
        float(spec.output_interval or spec.step),
        origins,
        spec.location,
        spec.step_control.max_step if spec.step_control is not None else None,
    )


def resolve_case(system) -> CaseStudy:
    """A built-in case by name, or the case of a system file or folder; ValueError naming what was given."""
    if isinstance(system, CaseStudy):
        return system
    if str(system) in CASES:
        return CASES[str(system)]
    if Path(system).exists():
        return load_case(system)
    raise ValueError(f"{system}: not a built-in case ({', '.join(CASES)}) nor an existing .ssp/.ssd/folder")


class _BuiltinCases(Mapping):
    """The built-in cases by name (``ssp/<case>/``), read from their files on each access after a change."""

    def __init__(self):
        self._cache: dict[str, tuple[tuple, CaseStudy]] = {}

    def __getitem__(self, name: str) -> CaseStudy:
        from .ssp.systems import CASES as SYSTEMS
        from .ssp.systems import case_folder

        if name not in SYSTEMS:
            raise KeyError(name)
        folder = case_folder(name)
        stamp = tuple((p.name, p.stat().st_mtime_ns, p.stat().st_size) for p in sorted(folder.iterdir()))
        hit = self._cache.get(name)
        if hit is None or hit[0] != stamp:
            hit = self._cache[name] = (stamp, load_case(folder, name))
        return hit[1]

    def __iter__(self) -> Iterator[str]:
        from .ssp.systems import CASES as SYSTEMS

        return iter(SYSTEMS)

    def __len__(self) -> int:
        from .ssp.systems import CASES as SYSTEMS

        return len(SYSTEMS)


#: the built-in cases, by name
CASES: Mapping[str, CaseStudy] = _BuiltinCases()


def __getattr__(name: str):
    """``SINE``, ``ZIGZAG``, ``SINE_LIMITED``, ``ZIGZAG_LIMITED``: the built-in cases, read from ``ssp/``."""
    if name in ("SINE", "ZIGZAG", "SINE_LIMITED", "ZIGZAG_LIMITED"):
        return CASES[name.lower().replace("_", "-")]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
