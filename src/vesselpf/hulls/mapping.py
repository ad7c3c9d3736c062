"""The port map of a third-party hull (a TOML file, ``docs/own-hull.md``) and the hull-matrix file (``.ssv``).

The map says which of their variables plays which of our plant's signals, with linear unit conversions, and which
nonlinear adapters (``vesselpf.model.adapters``) sit between: a polar current, a wrapped heading, velocities over
ground, a reference point moved to the CG, constants for inputs nothing of ours drives, a declaration that their
outputs do not depend directly on their inputs, and a warm-up hold for outputs defined only after the first step.
Every error names the file, the table and the key (:class:`SwapError`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

from ..model.adapters import PolarConvention
from ..model.hull import MATRIX_ENTRIES, Vessel, VesselError
from ..ssp.standard import NS

#: our signals that drive a hull, per input kind, and the signals a hull must provide
INPUT_SIGNALS = {"thrust_rudder": ("T_u", "T_r"), "force": ("X", "Y", "N")}
CURRENT_SIGNALS = ("V_x", "V_y")
OUTPUT_SIGNALS = ("x", "y", "psi", "u_r", "v_r", "r")
#: quantities a [parameters] entry may name, besides the hull matrices m11 ... b32 (ug0, vg0: over ground)
INITIAL = ("x0", "y0", "psi0", "u0", "v0", "r0")
QUANTITY_UNITS = {
    "x0": "m",
    "y0": "m",
    "psi0": "rad",
    "u0": "m/s",
    "v0": "m/s",
    "r0": "rad/s",
    "ug0": "m/s",
    "vg0": "m/s",
    "ref_offset": "m",
}
#: [hull] keys and their allowed values (the first is the default); warm_up also takes a number of macro steps
HULL_OPTIONS = {
    "reference": ("matrices", "adapter"),
    "velocities": ("water", "ground"),
    "heading": ("continuous", "wrapped"),
    "feedthrough": ("declared", "none"),
}
#: the adapter FMU's number of constant outputs (one per distinct value)
MAX_CONSTANTS = 8


class SwapError(ValueError):
    """The mapping, parameter file or FMU cannot make a system; the message names the file, table and port."""


@dataclass(frozen=True)
class PortMap:
    """One of our signals mapped to their variable; ``factor``/``offset`` explicit (None: from the units)."""

    signal: str
    name: str
    factor: float | None = None
    offset: float | None = None


@dataclass(frozen=True)
class PolarCurrent:
    """Their current inputs: speed and direction (in radians after ``direction``'s factor), and the convention."""

    speed: PortMap
    direction: PortMap
    convention: PolarConvention


@dataclass
class Mapping:
    """The parsed mapping file."""

    source: str
    input_kind: str = "thrust_rudder"
    ref_offset: float = 0.0
    reference: str = "matrices"
    velocities: str = "water"
    heading: str = "continuous"
    feedthrough: str = "declared"
    warm_up: str | int = "auto"
    inputs: dict[str, PortMap] = field(default_factory=dict)
    current: PolarCurrent | None = None
    constants: dict[str, float] = field(default_factory=dict)
    outputs: dict[str, PortMap] = field(default_factory=dict)
    parameters: dict[str, float | int | tuple[str, float | None]] = field(default_factory=dict)

    @property
    def adapter_ref_offset(self) -> float:
        """The offset the adapter moves to the CG (0 when the controller is given the hull at their point)."""
        return self.ref_offset if self.reference == "adapter" else 0.0

    def needs_adapter(self, warm_up_steps: int = 0) -> bool:
        """Whether anything here needs the adapter FMU (a linear map cannot express it)."""
        return bool(
            self.current is not None
            or self.constants
            or self.velocities == "ground"
            or self.heading == "wrapped"
            or self.adapter_ref_offset
            or warm_up_steps
        )

    def their_inputs(self) -> list[str]:
        """Every input of theirs the map feeds."""
        names = [p.name for p in self.inputs.values()]
        if self.current is not None:
            names += [self.current.speed.name, self.current.direction.name]
        return names + list(self.constants)


def _number(source: str, where: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SwapError(f"{source}: {where} = {v!r} is not a finite number")
    return float(v)


def _port(source: str, table: str, signal: str, value) -> PortMap:
    if isinstance(value, str):
        return PortMap(signal, value)
    if isinstance(value, dict):
        unknown = set(value) - {"name", "factor", "offset"}
        if unknown or "name" not in value:
            raise SwapError(
                f"{source}: [{table}] {signal}: expected a variable name or a table with keys name, "
                f"factor, offset; got keys {sorted(value)}"
            )
        nums = {k: _number(source, f"[{table}] {signal}.{k}", value[k]) for k in ("factor", "offset") if k in value}
        if nums.get("factor", 1.0) == 0.0:
            raise SwapError(f"{source}: [{table}] {signal}.factor must not be 0 (a constant input goes in [constants])")
        return PortMap(signal, str(value["name"]), nums.get("factor"), nums.get("offset"))
    raise SwapError(
        f"{source}: [{table}] {signal} = {value!r}: expected their variable name (a string) or "
        f"{{ name = ..., factor = ..., offset = ... }}"
    )


def _hull_table(m: Mapping, hull: dict) -> None:
    source = m.source
    bad = set(hull) - {"inputs", "ref_offset", "warm_up", *HULL_OPTIONS}
    if bad:
        raise SwapError(
            f"{source}: [hull] has unknown key(s) {sorted(bad)}; expected inputs, ref_offset, "
            f"{', '.join(HULL_OPTIONS)}, warm_up"
        )
    m.input_kind = hull.get("inputs", "thrust_rudder")
    if m.input_kind not in INPUT_SIGNALS:
        raise SwapError(f"{source}: [hull] inputs = {m.input_kind!r}; expected one of {sorted(INPUT_SIGNALS)}")
    ref = hull.get("ref_offset", 0.0)
    if isinstance(ref, bool) or not isinstance(ref, (int, float)) or not math.isfinite(ref):
        raise SwapError(f"{source}: [hull] ref_offset = {ref!r} is not a finite number of metres")
    m.ref_offset = float(ref)
    for key, allowed in HULL_OPTIONS.items():
        value = hull.get(key, allowed[0])
        if value not in allowed:
            raise SwapError(f"{source}: [hull] {key} = {value!r}; expected one of {', '.join(map(repr, allowed))}")
        setattr(m, key, value)
    warm = hull.get("warm_up", "auto")
    if warm != "auto" and (isinstance(warm, bool) or not isinstance(warm, int) or warm < 0):
        raise SwapError(f"{source}: [hull] warm_up = {warm!r}; expected 'auto' or a number of macro steps >= 0")
    m.warm_up = warm
    if m.reference == "adapter" and m.input_kind == "force" and m.ref_offset:
        raise SwapError(
            f"{source}: [hull] reference = 'adapter' with inputs = 'force': the controller's yaw moment is then "
            f"about the CG; for a hull that takes N about its reference point use reference = 'matrices'"
        )


def _polar(source: str, value) -> PolarCurrent:
    """The [inputs] current = { speed, direction, convention, zero, sense, range } table."""
    keys = {"speed", "direction", "convention", "zero", "sense", "range"}
    if not isinstance(value, dict) or set(value) - keys or not {"speed", "direction"} <= set(value):
        raise SwapError(
            f"{source}: [inputs] current: expected a table {{ speed = ..., direction = ..., convention = "
            f"'toward' | 'from', zero = 'north' | 'east', sense = 'clockwise' | 'counterclockwise', range = "
            f"'positive' | 'signed' }}; got {value!r}"
        )
    convention = value.get("convention", "toward")
    if convention not in ("toward", "from"):
        raise SwapError(f"{source}: [inputs] current.convention = {convention!r}; expected 'toward' or 'from'")
    try:
        polar = PolarConvention.named(
            convention == "toward",
            value.get("zero", "north"),
            value.get("sense", "clockwise"),
            value.get("range", "positive"),
        )
    except ValueError as exc:
        raise SwapError(f"{source}: [inputs] {exc}") from None
    return PolarCurrent(
        _port(source, "inputs", "current.speed", value["speed"]),
        _port(source, "inputs", "current.direction", value["direction"]),
        polar,
    )


def _signal_tables(m: Mapping, data: dict) -> None:
    source = m.source
    entries = dict(data.get("inputs", {}))
    if "current" in entries:
        if any(k in entries for k in CURRENT_SIGNALS):
            raise SwapError(f"{source}: [inputs]: give either V_x and V_y or the polar current, not both")
        m.current = _polar(source, entries.pop("current"))
        expected_in = INPUT_SIGNALS[m.input_kind]
    else:
        expected_in = INPUT_SIGNALS[m.input_kind] + CURRENT_SIGNALS
    for table, expected, target, given in (
        ("inputs", expected_in, m.inputs, entries),
        ("outputs", OUTPUT_SIGNALS, m.outputs, data.get("outputs", {})),
    ):
        extra = [k for k in given if k not in expected]
        if extra:
            other = INPUT_SIGNALS["force" if m.input_kind == "thrust_rudder" else "thrust_rudder"]
            hint = ""
            if table == "inputs" and any(k in other for k in extra):
                hint = f" (with [hull] inputs = {m.input_kind!r}; set inputs = 'force' for X, Y, N)"
            raise SwapError(
                f"{source}: [{table}] {', '.join(map(repr, extra))}: not a signal of ours here; "
                f"expected {', '.join(expected)}{' or current' if table == 'inputs' else ''}{hint}"
            )
        missing = [k for k in expected if k not in given]
        if missing:
            raise SwapError(
                f"{source}: [{table}]: our signal(s) {', '.join(missing)} are not connected; map each to "
                f"one of their {table[:-1]} variables"
            )
        for k in expected:
            target[k] = _port(source, table, k, given[k])


def _constants(m: Mapping, data: dict) -> None:
    for name, value in data.get("constants", {}).items():
        m.constants[name] = _number(m.source, f"[constants] {name!r}", value)
    if len(set(m.constants.values())) > MAX_CONSTANTS:
        raise SwapError(
            f"{m.source}: [constants]: {len(set(m.constants.values()))} distinct values; the adapter has "
            f"{MAX_CONSTANTS} constant outputs (inputs with the same value share one)"
        )
    names = m.their_inputs()
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SwapError(
            f"{m.source}: [inputs]/[constants]: their input(s) {dup} are fed by more than one of our signals or "
            f"constants"
        )


def _parameters(m: Mapping, data: dict) -> None:
    source = m.source
    allowed = set(MATRIX_ENTRIES) | set(QUANTITY_UNITS) | {f"cg_{q}" for q in INITIAL}
    for pname, value in data.get("parameters", {}).items():
        if isinstance(value, bool):
            raise SwapError(f"{source}: [parameters] {pname!r} = {value!r}: booleans are not supported")
        if isinstance(value, (int, float)):
            if not math.isfinite(value):
                raise SwapError(f"{source}: [parameters] {pname!r} = {value!r} is not finite")
            m.parameters[pname] = value
            continue
        factor = None
        if isinstance(value, dict):
            if set(value) - {"quantity", "factor"} or "quantity" not in value:
                raise SwapError(
                    f"{source}: [parameters] {pname!r}: expected a number, a quantity name or "
                    f"{{ quantity = ..., factor = ... }}"
                )
            factor = _number(source, f"[parameters] {pname!r}.factor", value.get("factor", 1.0))
            value = value["quantity"]
        if not isinstance(value, str) or value not in allowed:
            raise SwapError(
                f"{source}: [parameters] {pname!r} = {value!r}: not a number nor a known quantity; "
                f"quantities: {', '.join(MATRIX_ENTRIES)}, {', '.join(QUANTITY_UNITS)}, "
                f"{', '.join('cg_' + q for q in INITIAL)}"
            )
        m.parameters[pname] = (value, factor)


def parse_mapping(data: dict, source: str = "mapping") -> Mapping:
    """A :class:`Mapping` from the TOML tables ``[hull]``, ``[inputs]``, ``[constants]``, ``[outputs]``,
    ``[parameters]``."""
    tables = ("hull", "inputs", "constants", "outputs", "parameters")
    unknown = set(data) - set(tables)
    if unknown:
        raise SwapError(f"{source}: unknown table(s) {sorted(unknown)}; expected {', '.join(f'[{t}]' for t in tables)}")
    m = Mapping(source)
    _hull_table(m, data.get("hull", {}))
    _signal_tables(m, data)
    _constants(m, data)
    _parameters(m, data)
    return m


def read_mapping(path) -> Mapping:
    """Parse a mapping TOML file (errors name the file and line)."""
    import tomllib

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SwapError(f"{path}: mapping file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise SwapError(f"{path}: not valid TOML: {exc}") from None
    return parse_mapping(data, str(path))


# -- the hull parameters -------------------------------------------------------------------------------------------
def read_ssv(path) -> dict[str, float]:
    """name -> value of every Real/Integer parameter of an ``ssv:ParameterSet`` file."""
    path = Path(path)
    try:
        root = etree.parse(str(path)).getroot()
    except OSError:
        raise SwapError(f"{path}: parameter file not found") from None
    except etree.XMLSyntaxError as exc:
        raise SwapError(f"{path}: not well-formed XML: {exc}") from None
    if etree.QName(root).localname != "ParameterSet":
        raise SwapError(f"{path}: root element is {etree.QName(root).localname!r}, not ssv:ParameterSet")
    out: dict[str, float] = {}
    for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        typed = [c for c in p if etree.QName(c).localname in ("Real", "Integer")]
        if not typed:
            raise SwapError(f"{path}, line {p.sourceline}: parameter {name!r} is not Real or Integer")
        text = typed[0].get("value")
        try:
            out[name] = float(text)
        except (TypeError, ValueError):
            raise SwapError(f"{path}, line {p.sourceline}: parameter {name!r} value {text!r} is not a number") from None
    return out


def hull_from_ssv(path) -> Vessel:
    """The hull (at the CG) of a ``.ssv`` holding ``m11 ... b32``; errors name the file and the entry."""
    values = read_ssv(path)
    missing = [n for n in MATRIX_ENTRIES if n not in values]
    if missing:
        raise SwapError(
            f"{path}: hull parameter(s) {', '.join(missing)} missing (need {', '.join(MATRIX_ENTRIES)} "
            f"at the CG, SI units)"
        )
    try:
        return Vessel(**{n: values[n] for n in MATRIX_ENTRIES}).validate()
    except VesselError as exc:
        raise SwapError(f"{path}: {exc}") from None
