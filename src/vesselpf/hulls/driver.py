"""Their hull FMU alone, driven through a swap plan: our inputs in, our motion at the CG out.

Why: the trial of ``swap-hull``, the open-loop probe and ``vesselpf identify`` run the hull by itself with inputs
they generate (a manoeuvre, a zig-zag with feedback on the heading). The driver applies exactly what the swapped
system applies: the connections' linear transformations of the plan, the constants, and the conversions of
``vesselpf.model.adapters`` (the functions the adapter FMU runs). It always returns the motion at the CG (their
reference point moved there), through the water, with a continuous heading: the form of ``COG_eq:relVelMod``.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from ..master.component import ComponentInstance
from ..model.adapters import MotionAdapter, polar_from_current
from .mapping import INPUT_SIGNALS, OUTPUT_SIGNALS, SwapError
from .plan import SwapPlan


class HullDriver:
    """One instance of their FMU (``ComponentInstance``: every FMI call checked, the FMU's log quoted)."""

    def __init__(self, plan: SwapPlan, name: str = "hull"):
        m = plan.mapping
        self.plan = plan
        self._tmp = tempfile.TemporaryDirectory(prefix="vesselpf_hull_")
        try:
            self.comp = ComponentInstance(name, Path(plan.fmu), Path(self._tmp.name))
        except Exception as exc:
            self._tmp.cleanup()
            raise SwapError(f"{plan.fmu_name}: cannot load the FMU: {exc}") from None
        self.force_signals = INPUT_SIGNALS[m.input_kind]
        self.adapter = MotionAdapter(m.heading == "wrapped", 1 if m.velocities == "ground" else 0, m.ref_offset)
        self._out = [plan.wires[("output", s)] for s in OUTPUT_SIGNALS]
        self._in_names = [plan.wires[("input", s)].end_connector for s in self.force_signals]
        self.polar = m.current is not None
        if self.polar:
            self._in_names += [plan.wires[("current", p)].end_connector for p in ("speed", "direction")]
        else:
            self._in_names += [plan.wires[("input", s)].end_connector for s in ("V_x", "V_y")]
        self._in_names += list(m.constants)
        self._set = None
        self.previous_psi: float | None = None
        self.time = 0.0

    # -- lifecycle --------------------------------------------------------------------------------------------------
    def start(self, f, current, t0: float = 0.0, parameters=None) -> None:
        """Instantiate, set the plan's parameters (or ``parameters``: (name, type, value) list), the inputs, and
        leave Initialization Mode."""
        c = self.comp
        c.instantiate()
        c.setup(t0, None)
        for name, vtype, value in self.plan.hull_parameters if parameters is None else parameters:
            c.set_start(name, vtype, repr(value), "the port map's [parameters]")
        self._set, self._values = c.real_setter(self._in_names)
        self._get = c.real_getter([w.start_connector for w in self._out])
        c.enter_initialization()
        self.set_inputs(f, current)
        c.exit_initialization()
        self.time = t0

    def close(self) -> None:
        self.comp.close()
        self._tmp.cleanup()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- values -----------------------------------------------------------------------------------------------------
    def set_inputs(self, f, current) -> None:
        """Set their inputs from our f ((T_u, T_r) or (X, Y, N)) and our current (V_x, V_y)."""
        p, vals = self.plan, self._values
        i = 0
        for sig, value in zip(self.force_signals, f):
            w = p.wires[("input", sig)]
            vals[i] = w.factor * value + w.offset
            i += 1
        if self.polar:
            pair = polar_from_current(current[0], current[1], p.mapping.current.convention)
            keys = [("current", "speed"), ("current", "direction")]
        else:
            pair, keys = current, [("input", "V_x"), ("input", "V_y")]
        for key, value in zip(keys, pair):
            w = p.wires[key]
            vals[i] = w.factor * value + w.offset
            i += 1
        for name in p.mapping.constants:
            vals[i] = p.mapping.constants[name]
            i += 1
        self._set()

    def their_motion(self) -> tuple[float, ...]:
        """Their six mapped outputs in SI (after the connections' factors), in their conventions."""
        raw = self._get()
        return tuple(w.factor * raw[k] + w.offset for k, w in enumerate(self._out))

    def motion(self, current) -> tuple[float, ...]:
        """Our (x, y, psi, u_r, v_r, r) at the CG, through the water, heading continuous."""
        return self.adapter.convert(self.their_motion(), current, self.previous_psi)

    def step(self, h: float, current) -> tuple[float, ...]:
        """doStep over ``h`` with the inputs set; returns :meth:`motion` after it (and keeps its heading)."""
        self.comp.do_step(self.time, h)
        self.time += h
        m = self.motion(current)
        self.previous_psi = m[2]
        return m
