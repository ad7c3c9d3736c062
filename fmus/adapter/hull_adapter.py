"""HullAdapter FMU: what a linear transformation cannot do between a third-party hull and our plant interface.

``vesselpf swap-hull`` wires it beside a hull (``docs/own-hull.md``): the hull's motion (already in SI by the
connections' unit factors) comes in as ``*_hull`` and leaves as our x, y, psi, u_r, v_r, r (heading unwrapped,
velocities through the water, at the CG: ``vesselpf.model.adapters.MotionAdapter``); our current (V_x, V_y) leaves
as a polar current for the hull; eight constant outputs feed hull inputs that nothing else drives (wind, sea state).
For a hull whose outputs are defined only after its first doStep, the adapter holds the initial state x0 ... r0
for the first ``hold_steps`` steps. Parameters select each conversion, so one FMU serves every mapping.
"""

from vesselpf.fmu.shell import VesselFmu
from vesselpf.model.adapters import MotionAdapter, PolarConvention, polar_from_current
from vesselpf.model.plant import STATE

#: our motion signals (outputs) and the hull's (inputs), in the same order
MOTION_IN = tuple(f"{n}_hull" for n in ("x", "y", "psi", "u", "v", "r"))
UNITS = ("m", "m", "rad", "m/s", "m/s", "rad/s")
INITIAL = ("x0", "y0", "psi0", "u0", "v0", "r0")
#: number of constant outputs
CONSTANTS = 8
#: the inputs each motion output depends on (MotionAdapter.convert: the CG shift uses psi and r, the velocity over
#: ground the heading and the current); declared per output so that a master orders the initialization right
DEPENDS = {
    "x": ("x_hull", "psi_hull"),
    "y": ("y_hull", "psi_hull"),
    "psi": ("psi_hull",),
    "u_r": ("u_hull", "v_hull", "psi_hull", "V_x", "V_y"),
    "v_r": ("u_hull", "v_hull", "r_hull", "psi_hull", "V_x", "V_y"),
    "r": ("r_hull",),
}


class HullAdapter(VesselFmu):
    """Adapter: motion conversions (direct feedthrough), polar current, constants, initial hold."""

    description = (
        "Signal adapter between a third-party hull FMU and the vesselpf plant interface: heading unwrapping, "
        "velocity over ground to through the water, reference point to the CG, polar current, constants, "
        "initial hold for hulls whose outputs are defined only after their first step; vesselpf"
    )
    internal_state = ("_steps", "_psi_prev", "_motion")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, unit, what in zip(MOTION_IN, UNITS, ("x", "y", "heading", "surge", "sway", "yaw rate")):
            self.input(name, 0.0, unit, f"the hull's {what} (SI, the hull's conventions)")
        self.input("V_x", 0.0, "m/s", "ocean current, inertial x (north) component")
        self.input("V_y", 0.0, "m/s", "ocean current, inertial y (east) component")
        self._parameters_()
        self._steps, self._psi_prev, self._motion = 0, None, None
        self.adapter, self.polar = MotionAdapter(), PolarConvention()
        for i, (name, unit) in enumerate(zip(STATE, UNITS)):
            self.output(
                name,
                (lambda i=i: self.motion()[i]),
                unit,
                f"our {name}: at the CG, through the water, heading continuous",
                depends=DEPENDS[name],
            )
        self.output("current_speed", lambda: self.current()[0], "m/s", "current speed", depends=("V_x", "V_y"))
        self.output(
            "current_direction",
            lambda: self.current()[1],
            "rad",
            "current direction in the hull's convention (current_toward, current_zero, current_sense)",
            depends=("V_x", "V_y"),
        )
        for k in range(1, CONSTANTS + 1):
            self.output(f"constant_{k}", (lambda k=k: self.value(f"value_{k}")), "1", f"the parameter value_{k}")

    def _parameters_(self):
        self.parameter("unwrap_heading", 0, "1", "1: the hull's heading wraps (e.g. [0, 2 pi)); unwrap it", True)
        self.parameter("velocities", 0, "1", "0: through the water; 1: over ground -> water; -1: water -> ground", True)
        self.parameter("ref_offset", 0.0, "m", "the hull's motion is that of a point this far ahead of the CG")
        self.parameter("current_toward", 1, "1", "1: direction the current flows toward; 0: where it comes from", True)
        self.parameter("current_zero", 0.0, "rad", "zero of the current direction, from north towards east")
        self.parameter("current_sense", 1, "1", "+1: direction grows from north towards east; -1: the other way", True)
        self.parameter("current_signed", 0, "1", "0: direction in [0, 2 pi); 1: in [-pi, pi)", True)
        self.parameter("hold_steps", 0, "1", "output x0 ... r0 for this many first steps (hull not yet defined)", True)
        for name, unit in zip(INITIAL, UNITS):
            self.parameter(name, 0.0, unit, f"initial {name[:-1]} of our motion (held for hold_steps steps)")
        for k in range(1, CONSTANTS + 1):
            self.parameter(f"value_{k}", 0.0, "1", f"value of the output constant_{k} (the hull's unit)")

    def configure(self):
        self.adapter = MotionAdapter(
            bool(self.value("unwrap_heading")), int(self.value("velocities")), float(self.value("ref_offset"))
        )
        self.polar = PolarConvention(
            bool(self.value("current_toward")),
            float(self.value("current_zero")),
            int(self.value("current_sense")),
            bool(self.value("current_signed")),
        )
        if self.value("hold_steps") < 0:
            raise ValueError(f"parameter hold_steps = {self.value('hold_steps')!r} must not be negative")
        self._steps, self._psi_prev, self._motion = 0, self.value("psi0"), None

    def restored(self):
        if self._config_error is None:
            psi_prev, motion = self._psi_prev, self._motion
            self.configure()
            self._psi_prev, self._motion = psi_prev, motion

    def inputs_changed(self):
        self._motion = None

    def holding(self) -> bool:
        return self._steps < self.value("hold_steps")

    def motion(self):
        """Our motion now: the held initial state, or the hull's converted (cached until an input changes)."""
        if self.holding():
            return self.values(INITIAL)
        if self._motion is None:
            hull = self.values(MOTION_IN)
            self._motion = self.adapter.convert(hull, self.values(("V_x", "V_y")), self._psi_prev)
        return self._motion

    def current(self):
        return polar_from_current(self.value("V_x"), self.value("V_y"), self.polar)

    def step(self, t, dt):
        if not self.holding():
            self._psi_prev = self.motion()[2]
        self._steps += 1
        self._motion = None
        return None
