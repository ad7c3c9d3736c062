"""OceanCurrent FMU: the uniform ocean current as part of the system, switching once when theta reaches a value.

V = (Vx1, Vy1) until the path variable theta reaches ``switch_theta``, then (Vx2, Vy2) for good: the switch is
latched in doStep, and the outputs also follow theta directly (direct feedthrough), so there is no one-step lag.
"""
import math

from vesselpf.cases import NO_SWITCH, ZIGZAG
from vesselpf.fmu_support import VesselFmu

CURRENTS = ("Vx1", "Vy1", "Vx2", "Vy2")


class OceanCurrent(VesselFmu):
    """Current: (V_x, V_y) and the 0/1 flag ``switched``, all direct feedthrough from ``theta``."""

    description = ("Uniform, constant ocean current that switches once, when the path variable theta reaches "
                   "switch_theta (the zig-zag case study); vesselpf, after Belleter et al.")
    internal_state = ("_latched",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.input("theta", 0.0, "m", "path variable from the controller")
        for name, value in zip(CURRENTS, ZIGZAG.current1 + ZIGZAG.current2):
            axis, phase = name[1], "before" if name.endswith("1") else "after"
            self.parameter(name, value, "m/s", f"current {axis} component {phase} the switch")
        self.parameter("switch_theta", NO_SWITCH, "m", "switch when theta reaches this value (latched); 1e300: never")
        self._latched = False
        self.output("V_x", lambda: self.current()[0], "m/s", "current, inertial x component", depends=("theta",))
        self.output("V_y", lambda: self.current()[1], "m/s", "current, inertial y component", depends=("theta",))
        self.output("switched", lambda: float(self.switched()), "1", "1 once the switch happened, else 0",
                    depends=("theta",), discrete=True)

    def configure(self):
        self._latched = False

    def switched(self) -> bool:
        theta = self.value("theta")
        if not math.isfinite(theta):
            raise ValueError(f"input theta = {theta!r} is not finite")
        return self._latched or theta >= self.value("switch_theta")

    def current(self):
        if self.switched():
            return self.values(("Vx2", "Vy2"))
        return self.values(("Vx1", "Vy1"))

    def step(self, t, dt):
        self._latched = self.switched()
        return None
