"""Base class of the pythonfmu shells in ``fmus/``: variables with units, a full ModelStructure, complete FMU state.

Why: pythonfmu 0.7.0 writes no units, no dependencies and no ``InitialUnknowns``, saves only registered variables
in an FMU state, and turns every Python exception into ``fmi2Fatal`` with the exception's repr in the log. Here:

- ``parameter``/``input``/``output`` declare a variable with unit, description and start value; outputs list the
  inputs they depend on (``ModelStructure/Outputs``) and the knowns their initial value depends on
  (``InitialUnknowns``); ``to_xml`` adds ``UnitDefinitions`` and those attributes.
- Status mapping of the pythonfmu C wrapper (0.7.0, measured with fmpy): ``do_step`` returning a false value ->
  ``fmi2Discard``, a true value -> ``fmi2OK``; the return value of ``exit_initialization_mode`` is ignored; any
  exception in any callback -> ``fmi2Fatal`` (message "Fatal py exception encountered: ..."). No Python path leads
  to ``fmi2Error``. So nothing here raises: a failure is logged ONCE with status fmi2Error (naming the variable and
  its value), the outputs keep their last good values, and every following ``doStep`` returns ``fmi2Discard`` until
  the cause is gone (a bad parameter stays: the instance never steps).
- ``_get_fmu_state``/``_set_fmu_state`` save every input and parameter value plus the attributes a shell lists in
  ``internal_state`` (states, latches, cached outputs), so restoring reproduces the run exactly. A state is tagged
  with its FMU's class and :data:`STATE_FORMAT`; a state of another FMU (or format, or set of variables) is refused
  before anything is changed -- by an exception, so fmi2SetFMUstate returns fmi2Fatal: pythonfmu 0.7.0 has no
  other non-OK status for it (its return value is ignored).
- pythonfmu 0.7.0's C++ layer mishandles references (:mod:`vesselpf.fmu.pythonfmu_quirks`): every callback is
  guarded so an exception that still leaves one (KeyboardInterrupt, a bug) cannot free the slave under the C++ side,
  and the constructor's ``sys.path`` entry is removed again.
- Work bound: a ``doStep`` whose RK4 substeps would exceed ``vesselpf.model.integrate.MAX_SUBSTEPS`` is refused
  (fmi2Discard, logged) before any work, so ``doStep`` always returns in bounded time.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from operator import itemgetter
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from .. import __version__
from ..model.hull import MATRIX_ENTRIES, Vessel
from .pythonfmu_quirks import drop_resources_path, guard_callbacks, mark_instantiated

#: SI base-unit exponents of every unit the FMUs use (FMI 2.0 ``BaseUnit``: kg, m, s, rad)
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "m": {"m": 1},
    "m2": {"m": 2},
    "1/m": {"m": -1},
    "s": {"s": 1},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "m/s3": {"m": 1, "s": -3},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "kg": {"kg": 1},
    "kg.m": {"kg": 1, "m": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N.s": {"kg": 1, "m": 1, "s": -1},
    "N.m.s": {"kg": 1, "m": 2, "s": -1},
    "N/rad": {"kg": 1, "m": 1, "s": -2, "rad": -1},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
}

#: nominal values (FMI ``nominal``) of the case studies' coupling signals, by variable name. A master scales the
#: absolute tolerance of its step-size control by them (``vesselpf.master.stepping``): a hold error of tol x nominal
#: is what a step may make. Positions, angles, speeds and the current: their typical magnitude in the case studies
#: (the yaw rate's in a manoeuvre, 1 rad/s). The two commands: the scale at which their hold error matters, not their
#: size. The plant closes their fast velocity feedback itself (``plant.SENSITIVITIES``), so a command error shifts the
#: velocity the plant settles to by the error over the sensitivity: T_u's nominal is |dT_u/du_r| (6.3e5 N.s/m) x
#: nominal(u_r), T_r's is |dT_r/dr| (~2000 s) x nominal(r), and the velocity moves by at most its own tolerance
#: (behind a rate-limited gear the rudder angle is a plain angle: the limited systems give it 1 rad, docs/master.md).
#: The sensitivities: holding one makes an error of (its change) x (the velocity's change over the step), second order;
#: with the velocity's change within its tolerance, a change of nominal(T) / nominal(velocity) is harmless, and their
#: nominal is that over the default tolerance 2e-3 (x 500). Measured with them: docs/performance.md.
_T_U, _T_R = 6.3e5 * 5.0, 2000.0 * 1.0
NOMINALS: dict[str, float] = {
    "x": 1000.0,
    "y": 1000.0,
    "psi": math.pi,
    "u_r": 5.0,
    "v_r": 1.0,
    "r": 1.0,
    "Vx_hat": 1.0,
    "Vy_hat": 1.0,
    "dVx_hat": 0.1,
    "dVy_hat": 0.1,
    "ddVx_known": 0.1,
    "ddVy_known": 0.1,
    "T_u": _T_U,
    "T_r": _T_R,
    # the rudder's motion over a step (plant.RUDDER_RAMP): what the plant does with it within the step shows in the
    # hold error of T_r itself, and a jump between two steps (the gear reaching its target or reversing, +-R to -+R)
    # is no hold error of theirs. Their nominals are therefore far above a rate's value (1e4 rad/s) and a step's
    # length (1e6 s), for hosts that scale tolerances by nominals. Not far enough for a duration, which reaches
    # actuators.HORIZON (1e4 s): our systems leave these inputs and the sensitivities out of their step control
    # (StepControl.excluded, docs/master.md)
    "T_r_rate": 1e4,
    "T_r_ramp_time": 1e6,
    "T_r_rate_2": 1e4,
    "T_r_ramp_time_2": 1e6,
    "theta": 1000.0,
    "V_x": 1.0,
    "V_y": 1.0,
    "dT_u_du_r": 500 * _T_U / 5.0,
    "dT_u_dv_r": 500 * _T_U / 1.0,
    "dT_u_dr": 500 * _T_U / 1.0,
    "dT_r_dr": 500 * _T_R / 1.0,
}

#: exceptions the core raises for inputs or parameters it cannot use (VesselError, ControlError are ValueErrors)
EXPECTED_ERRORS = (ValueError, ArithmeticError)
#: version of the layout of a saved FMU state (``_get_fmu_state``); a state of another version is refused
STATE_FORMAT = 1


def _picker(names: tuple[str, ...]) -> Callable[[dict], tuple]:
    """``picker(values) -> tuple`` of ``values[n]`` for ``names`` in order (``operator.itemgetter``, a tuple for any
    number of names)."""
    if len(names) == 1:
        (name,) = names
        return lambda values: (values[name],)
    return itemgetter(*names) if names else (lambda values: ())


def first_non_finite(values: Iterable[tuple[str, float]]) -> str | None:
    """``"name = value"`` of the first pair whose value is NaN or infinite, else None."""
    for name, value in values:
        if not math.isfinite(value):
            return f"{name} = {value!r}"
    return None


class VesselFmu(Fmi2Slave):
    """Common FMU machinery of the vesselpf shells (see the module docstring)."""

    author = "the vesselpf developers"
    license = "MIT"
    version = __version__
    copyright = "Copyright (c) 2026 the vesselpf developers (MIT License)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=100.0, step_size=0.02)

    #: attribute names (besides variable values) that make up the FMU state; values: float/int/bool/None,
    #: tuples of floats, or dicts name -> float
    internal_state: tuple[str, ...] = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        guard_callbacks(cls)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        if mark_instantiated(self, kwargs):  # created by the FMU binary (not by pythonfmu's builder)
            drop_resources_path(self.resources)
        self._values: dict[str, float] = {}
        self._units: dict[str, str] = {}
        self._nominal: dict[str, float] = {}  # FMI nominal values (a master scales its step-size tolerance by them)
        self._inputs: list[str] = []
        self._input_names: tuple[str, ...] = ()  # the same, as a tuple (:meth:`values` caches a picker per tuple)
        self._pickers: dict[tuple[str, ...], Callable[[dict], tuple]] = {}
        self._input_set: set = set()
        self._parameters: list[str] = []
        self._output_deps: dict[str, tuple[str, ...]] = {}
        self._initial_deps: dict[str, tuple[str, ...]] = {}
        self._failure_key: str | None = None  # cause of the failure logged last (logged once)
        self._config_error: str | None = None  # parameters the model cannot use: never step
        self._last_out: dict[str, float] = {}  # last good value of each output (0 before the first one)
        self._in_init = True  # until exitInitializationMode: outputs follow the values set so far
        self._configured = False  # configure() ran on the current parameters and inputs
        self._now = 0.0  # the current communication point: setupExperiment's start, then the end of each doStep
        self._inputs_at = 0.0  # the communication point at which an input was set last
        self._real_get: dict[int, Callable[[], float]] = {}  # value reference -> getter of a Real variable
        self._real_set: dict[int, tuple[str, bool]] = {}  # value reference -> (name, is an input)
        self._real_out: dict[int, tuple[str, Callable[[], float]]] = {}  # output value reference -> (name, getter)

    # -- declaring variables ------------------------------------------------------------------------------------
    def _store(self, name: str, unit: str, nominal: float | None = None) -> None:
        if name in self._values:
            raise RuntimeError(f"variable {name!r} declared twice")
        if unit not in UNITS:
            raise RuntimeError(f"unit {unit!r} of {name!r} is not in vesselpf.fmu.shell.UNITS")
        self._units[name] = unit
        nominal = NOMINALS.get(name) if nominal is None else nominal
        if nominal is not None:
            self._nominal[name] = float(nominal)

    def parameter(self, name: str, start, unit: str, description: str, integer: bool = False) -> None:
        """A fixed parameter (read at ``exitInitializationMode``)."""
        self._store(name, unit)
        self._values[name] = int(start) if integer else float(start)
        self._parameters.append(name)
        kind = Integer if integer else Real
        self._register(
            kind(
                name,
                causality=Fmi2Causality.parameter,
                variability=Fmi2Variability.fixed,
                initial=Fmi2Initial.exact,
                description=description,
                getter=lambda: self._values[name],
                setter=lambda v: self._set_value(name, v),
            ),
            False,
        )

    def input(self, name: str, start: float, unit: str, description: str, nominal: float | None = None) -> None:
        """A continuous Real input, held constant over each step; setting it calls :meth:`inputs_changed`.
        ``nominal``: its typical magnitude (FMI ``nominal``; default from :data:`NOMINALS`)."""
        self._store(name, unit, nominal)
        self._values[name] = float(start)
        self._inputs.append(name)
        self._input_names = tuple(self._inputs)
        self._input_set.add(name)
        self._register(
            Real(
                name,
                causality=Fmi2Causality.input,
                variability=Fmi2Variability.continuous,
                description=description,
                getter=lambda: self._values[name],
                setter=lambda v: self._set_value(name, v),
            ),
            True,
        )

    def output(
        self,
        name: str,
        getter: Callable[[], float],
        unit: str,
        description: str,
        depends: Sequence[str] = (),
        initial_depends: Sequence[str] | None = None,
        discrete: bool = False,
        nominal: float | None = None,
    ) -> None:
        """A continuous Real output; ``depends``: inputs it depends on directly (feedthrough);
        ``initial_depends``: inputs and parameters its value after initialization depends on (default: all);
        ``discrete``: piecewise constant (a 0/1 flag); ``nominal``: its typical magnitude (FMI ``nominal``; default
        from :data:`NOMINALS`)."""
        self._store(name, unit, nominal)
        self._output_deps[name] = tuple(depends)
        if initial_depends is not None:
            self._initial_deps[name] = tuple(initial_depends)
        self._last_out[name] = 0.0
        self._register(
            Real(
                name,
                causality=Fmi2Causality.output,
                initial=Fmi2Initial.calculated,
                description=description,
                variability=Fmi2Variability.discrete if discrete else Fmi2Variability.continuous,
                getter=lambda: self._get_output(name, getter),
            ),
            None,
        )
        self._real_out[self.vars[len(self.vars) - 1].value_reference] = (name, getter)

    def _register(self, var, is_input: bool | None) -> None:
        """Register ``var`` with pythonfmu and in the fast Real get/set tables (``is_input`` None: not settable)."""
        self.register_variable(var)
        if isinstance(var, Real):
            self._real_get[var.value_reference] = var.getter
            if is_input is not None:
                self._real_set[var.value_reference] = (var.name, is_input)

    # -- fast fmi2GetReal / fmi2SetReal (pythonfmu calls these by name) ---------------------------------------------
    def get_real(self, vrs):
        """Values of Real variables (pythonfmu's version tests each variable's type and converts on every call).
        Outputs after initialization, all finite and computable: in one pass; else each through ``_get_output``."""
        if self._config_error is None and not self._in_init:
            outs = self._real_out
            try:  # a reference that is no output fails the lookup before any getter runs
                items = [outs[vr] for vr in vrs]
                values = [float(getter()) for _, getter in items]
            except Exception:
                values = None
            if values is not None and math.isfinite(sum(values)):
                last = self._last_out
                for (name, _), value in zip(items, values):
                    last[name] = value
                return values
        get = self._real_get
        return [get[vr]() for vr in vrs]

    def set_real(self, vrs, values):
        """Set Real variables; the shell's :meth:`inputs_changed` runs once per call, not once per value."""
        table, store = self._real_set, self._values
        changed = False
        for vr, value in zip(vrs, values):
            name, is_input = table[vr]
            store[name] = value
            changed = changed or is_input
        if self._in_init:
            self._configured = False
        if changed:
            self._inputs_at = self._now
            self.inputs_changed()

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._now = self._inputs_at = float(start_time)

    def inputs_are_stale(self) -> bool:
        """Whether the inputs were set before the current communication point: a host that steps first and
        transfers values afterwards (libcosim, ecos) reads the outputs of a step before it sets the new inputs."""
        return self._inputs_at < self._now

    def declare_transfer_delay(self, carried_by: str) -> None:
        """The ``transfer_delay`` parameter [s] of a shell that carries stale inputs forward (``carried_by``: how)."""
        self.parameter(
            "transfer_delay",
            0.0,
            "s",
            "known delay of the measured inputs in the host (one macro step in libcosim and ecos, 0 in vesselpf's "
            f"master): inputs older than the current communication point are carried forward over it by {carried_by} "
            "(docs/interoperability.md)",
        )

    def option(self, name: str, allowed: tuple[int, ...]) -> int:
        """An Integer parameter that selects a mode, checked (at configure): one of ``allowed``."""
        value = self.value(name)
        if value not in allowed:
            choices = ", ".join(str(a) for a in allowed[:-1]) + f" or {allowed[-1]}"
            raise ValueError(f"parameter {name} = {value!r} must be {choices}")
        return value

    def transfer_delay(self) -> float:
        """The ``transfer_delay`` parameter, checked (at configure): finite and non-negative."""
        delay = self.value("transfer_delay")
        if not (delay >= 0 and math.isfinite(delay)):
            raise ValueError(f"parameter transfer_delay = {delay!r} must be finite and non-negative")
        return delay

    def _get_output(self, name: str, getter: Callable[[], float]) -> float:
        """Value of an output; on failure or a non-finite value: log once, return its last good value."""
        if self._config_error is not None:  # already logged; the model was never configured
            return self._last_out[name]
        if self._in_init and not self._configured:
            # Initialization Mode: importers such as libcosim read outputs before exitInitializationMode, so the
            # outputs follow the parameters and inputs set so far (errors are logged at exitInitializationMode)
            try:
                self.configure()
                self._configured = True
            except Exception:
                return self._last_out[name]
        try:
            value = float(getter())
            if not math.isfinite(value):
                raise ValueError(f"output {name} = {value!r} is not finite")
        except Exception as exc:
            message = self._describe(exc)
            if isinstance(exc, ArithmeticError):
                message = f"output {name} cannot be computed: {message}"
            self.fail(message.split(" = ")[0], f"{message}; the outputs keep their last values")
            return self._last_out[name]
        self._last_out[name] = value
        return value

    def _set_value(self, name: str, value) -> None:
        self._values[name] = value
        if self._in_init:
            self._configured = False
        if name in self._input_set:
            self._inputs_at = self._now
            self.inputs_changed()

    def value(self, name: str):
        return self._values[name]

    def values(self, names: Iterable[str]) -> tuple[float, ...]:
        """The values of ``names`` (a tuple of names gets one cached ``itemgetter``: this runs several times per
        step)."""
        if type(names) is not tuple:  # a list, a generator: no cache (a generator's key would be its id)
            return tuple(self._values[n] for n in names)
        get = self._pickers.get(names)
        if get is None:
            get = self._pickers[names] = _picker(names)
        return get(self._values)

    # -- hooks for the shells -----------------------------------------------------------------------------------
    def inputs_changed(self) -> None:
        """Called after every input set (direct-feedthrough shells invalidate their cached outputs)."""

    def configure(self) -> None:
        """Build the model from the parameters; raise a core error (naming the parameter) if unusable."""

    def step(self, current_time: float, step_size: float) -> str | None:
        """Advance one communication step (inputs finite, step positive: checked before); return None on success
        or a failure message (state unchanged)."""
        raise NotImplementedError

    # -- FMI callbacks (never raise) ----------------------------------------------------------------------------
    def exit_initialization_mode(self):
        self._in_init = False
        try:
            bad = first_non_finite((n, float(self._values[n])) for n in self._parameters)
            if bad is not None:
                raise ValueError(f"parameter {bad} is not finite")
            self.configure()
        except Exception as exc:
            self._config_error = f"cannot initialize: {self._describe(exc)}; the FMU will not step"
            self.fail("configuration", self._config_error)
        return True

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._config_error is not None:
            return self.fail("configuration", self._config_error)
        try:
            # every shell steps only finite inputs over a positive step
            message = self.check_inputs()
            if message is None and not step_size > 0:
                message = f"step size = {step_size!r} must be positive"
            if message is None:
                message = self.step(current_time, step_size)
        except Exception as exc:
            message = self._describe(exc)
        if message is not None:
            return self.fail(
                message.split(" = ")[0],
                f"doStep at t = {current_time:.6g} s (step {step_size:.6g} s): {message}; "
                f"state and outputs keep their last values",
            )
        self.clear_failure()
        self._now = current_time + step_size
        return True

    def _describe(self, exc: BaseException) -> str:
        """The message of a core error; a bare arithmetic error (an overflow names nothing) gets the largest inputs
        and parameters, the likely cause."""
        if isinstance(exc, ArithmeticError) and " = " not in str(exc):
            what = {OverflowError: "numerical overflow", ZeroDivisionError: "division by zero"}.get(
                type(exc), type(exc).__name__
            )
            return f"{what} ({exc}){self._largest_values()}"
        if isinstance(exc, EXPECTED_ERRORS):
            return str(exc)
        return f"internal error {type(exc).__name__}: {exc}"

    def _largest_values(self, n: int = 3, above: float = 1e100) -> str:
        """``" at x = 1e+300, ..."``: the inputs and parameters of largest magnitude, those above ``above`` only
        (squared, they overflow a float: the likely cause)."""
        big = sorted(
            ((abs(float(v)), k) for k, v in self._values.items() if isinstance(v, (int, float)) and abs(v) > above),
            reverse=True,
        )[:n]
        return " at " + ", ".join(f"{k} = {self._values[k]!r}" for _, k in big) if big else ""

    def check_inputs(self) -> str | None:
        """Failure message if an input is NaN or infinite."""
        values = self._values
        if math.isfinite(sum(self.values(self._input_names))):  # the usual case: one test (a sum overflowing to inf
            return None  # alone is looked at below)
        bad = first_non_finite((n, values[n]) for n in self._inputs)
        return None if bad is None else f"input {bad} is not finite"

    def fail(self, key: str, message: str) -> bool:
        """Log ``message`` with status fmi2Error unless the same cause (``key``) was logged last; return False."""
        if key != self._failure_key:
            self._failure_key = key
            self.log(message, Fmi2Status.error)
        return False

    def clear_failure(self) -> None:
        self._failure_key = None

    # -- FMU state ----------------------------------------------------------------------------------------------
    def _get_fmu_state(self):
        internal = {}
        for attr in self.internal_state:
            value = getattr(self, attr)
            internal[attr] = dict(value) if isinstance(value, dict) else value
        return {
            "fmu": type(self).__name__,  # = the modelIdentifier (pythonfmu names the model after the class)
            "format": STATE_FORMAT,
            "values": dict(self._values),
            "internal": internal,
            "last_out": dict(self._last_out),
            "failure": [self._failure_key, self._config_error],
            "time": [self._now, self._inputs_at],
        }

    def _foreign_state(self, state) -> str | None:
        """Why ``state`` is not a state of this FMU (None if it is)."""
        if not isinstance(state, dict) or "invalid" in state:
            return f"not an FMU state ({state.get('invalid') if isinstance(state, dict) else type(state).__name__})"
        owner = state.get("fmu")
        if owner != type(self).__name__:
            return f"a state of {owner or 'an unknown FMU'}, not of {type(self).__name__}"
        if state.get("format") != STATE_FORMAT:
            return f"a state of format {state.get('format')!r}, not this {owner}'s format {STATE_FORMAT}"
        same = (
            set(state.get("values", ())) == set(self._values)
            and set(state.get("internal", ())) == set(self.internal_state)
            and set(state.get("last_out", ())) == set(self._last_out)
        )
        return None if same else f"a state of {owner} with other variables than this {type(self).__name__}"

    @staticmethod
    def _fmu_state_from_bytes(state: bytes):
        """Deserialized state; bytes that are no JSON give a state :meth:`_set_fmu_state` refuses (raising here, in a
        method pythonfmu calls on the class, could not be compensated)."""
        try:
            return Fmi2Slave._fmu_state_from_bytes(state)
        except Exception as exc:
            return {"invalid": f"{type(exc).__name__}: {exc}"}

    def _set_fmu_state(self, state):
        why = self._foreign_state(state)
        if why is not None:
            message = f"fmi2SetFMUstate refused: {why}; the instance is unchanged"
            self.log(message, Fmi2Status.error)
            raise ValueError(message)
        for name, value in state["values"].items():
            self._values[name] = value
        for attr, value in state["internal"].items():
            if isinstance(value, list):  # JSON (serialized state) turns tuples into lists
                value = tuple(value)
                current = getattr(self, attr, None)
                if isinstance(current, tuple) and hasattr(current, "_fields"):  # ... and a NamedTuple into a list
                    value = type(current)(*value)
            elif isinstance(value, dict):
                value = dict(value)
            setattr(self, attr, value)
        self._last_out = dict(state["last_out"])
        self._failure_key, self._config_error = state["failure"]
        self._now, self._inputs_at = state.get("time", (self._now, self._inputs_at))
        try:
            self.restored()
        except Exception as exc:
            self._config_error = f"cannot restore the FMU state: {self._describe(exc)}; the FMU will not step"
            self.fail("configuration", self._config_error)

    def restored(self) -> None:
        """Called after an FMU state was set (rebuild objects derived from the parameters)."""

    # -- modelDescription.xml -----------------------------------------------------------------------------------
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        options = {"needsExecutionTool": False, "canGetAndSetFMUstate": True, "canSerializeFMUstate": True}
        options.update(model_options or {})
        root = super().to_xml(options)
        by_name = {v.name: v for v in self.vars.values()}
        index = {v.name: str(i + 1) for i, v in enumerate(self.vars.values())}  # pythonfmu: index = vr + 1

        units = Element("UnitDefinitions")
        for unit in sorted(set(self._units.values())):
            SubElement(SubElement(units, "Unit", name=unit), "BaseUnit", {k: str(e) for k, e in UNITS[unit].items()})
        children = list(root)
        position = [c.tag for c in children].index("CoSimulation") + 1
        root.insert(position, units)

        for sv in root.find("ModelVariables"):
            if isinstance(by_name[sv.get("name")], Real):
                sv.find("Real").set("unit", self._units[sv.get("name")])
                if sv.get("name") in self._nominal:
                    sv.find("Real").set("nominal", repr(self._nominal[sv.get("name")]))

        root.remove(root.find("ModelStructure"))
        structure = SubElement(root, "ModelStructure")
        outputs = SubElement(structure, "Outputs")
        for name, deps in self._output_deps.items():
            SubElement(
                outputs, "Unknown", index=index[name], dependencies=" ".join(sorted((index[d] for d in deps), key=int))
            )
        initial = SubElement(structure, "InitialUnknowns")
        knowns = self._inputs + self._parameters
        for name in self._output_deps:
            deps = self._initial_deps.get(name, knowns)
            SubElement(
                initial, "Unknown", index=index[name], dependencies=" ".join(sorted((index[d] for d in deps), key=int))
            )
        return root


#: unit and meaning of each hull-matrix entry at the CG (``COG_eq:B``), shared by the plant and the controller
HULL_ENTRIES: dict[str, tuple[str, str]] = {
    "m11": ("kg", "mass matrix M[1,1]: surge inertia incl. added mass"),
    "m22": ("kg", "mass matrix M[2,2]: sway inertia incl. added mass"),
    "m23": ("kg.m", "mass matrix M[2,3]: sway-yaw coupling"),
    "m32": ("kg.m", "mass matrix M[3,2]: yaw-sway coupling"),
    "m33": ("kg.m2", "mass matrix M[3,3]: yaw inertia incl. added inertia"),
    "d11": ("N.s/m", "damping matrix D[1,1]: surge"),
    "d22": ("N.s/m", "damping matrix D[2,2]: sway"),
    "d23": ("N.s", "damping matrix D[2,3]: sway force per yaw rate"),
    "d32": ("N.s", "damping matrix D[3,2]: yaw moment per sway velocity"),
    "d33": ("N.m.s", "damping matrix D[3,3]: yaw"),
    "b11": ("1", "actuator matrix B[1,1]: surge force per unit thrust"),
    "b22": ("N/rad", "actuator matrix B[2,2]: sway force per rudder angle"),
    "b32": ("N.m/rad", "actuator matrix B[3,2]: yaw moment per rudder angle"),
}


def declare_hull(fmu: VesselFmu, hull) -> None:
    """Declare the 13 hull parameters of ``MATRIX_ENTRIES``, start values from ``hull`` (a ``Vessel``)."""
    for name in MATRIX_ENTRIES:
        unit, description = HULL_ENTRIES[name]
        fmu.parameter(name, getattr(hull, name), unit, description + " (at the CG)")


def hull_from(fmu: VesselFmu):
    """The ``Vessel`` of the current hull parameter values, validated (raises ``VesselError`` naming the entry)."""
    return Vessel(**{name: fmu.value(name) for name in MATRIX_ENTRIES}).validate()
