"""VesselPlant FMU: the 3-DOF hull at the CG, ``COG_eq:relVelMod``, RK4 substeps with inputs held over each step.

The optional inputs ``dT_u_du_r`` ... ``dT_r_dr`` (default 0: plain hold) give the commands' first-order dependence on
the velocities; the plant then applies ``plant.expanded_commands`` within the step, so the fast velocity feedback
of the controller acts inside the step instead of once per step (docs/master.md). The optional inputs ``T_r_rate``,
``T_r_ramp_time``, ``T_r_rate_2``, ``T_r_ramp_time_2`` (default 0: held) say how the rudder angle moves over the
step: at the first rate for the first time, then at the second for the second, then it stays (a rate-limited
steering gear; ``plant.plant_step``).
"""

from vesselpf.fmu.shell import VesselFmu, declare_hull, first_non_finite, hull_from
from vesselpf.model.hull import SUPPLY_VESSEL
from vesselpf.model.plant import RUDDER_RAMP, SENSITIVITIES, SENSITIVITY_UNITS, STATE, plant_step

INITIAL = ("x0", "y0", "psi0", "u0", "v0", "r0")


class VesselPlant(VesselFmu):
    """Plant: position, heading and velocity relative to the water of the hull's CG (no direct feedthrough)."""

    description = (
        "3-DOF underactuated vessel at the centre of gravity (COG_eq:relVelMod) in a uniform ocean current; "
        "vesselpf, after Belleter et al., observer-based path following in ocean currents"
    )
    internal_state = ("_state",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.input("T_u", 5e5, "N", "surge thrust (default 5e5 N: the vessel accelerates ahead)")
        self.input("T_r", 0.0, "rad", "rudder angle")
        self.input("V_x", 0.0, "m/s", "ocean current, inertial x component")
        self.input("V_y", 0.0, "m/s", "ocean current, inertial y component")
        for name, what in zip(SENSITIVITIES, ("T_u per u_r", "T_u per v_r", "T_u per r", "T_r per r"), strict=True):
            self.input(
                name,
                0.0,
                SENSITIVITY_UNITS[name],
                f"sensitivity of the command {what} (0: the command is held over the step)",
            )
        for name, unit, what in zip(
            RUDDER_RAMP,
            ("rad/s", "s", "rad/s", "s"),
            (
                "rate of the rudder angle over the step, for T_r_ramp_time (0: held)",
                "time after the communication point during which the rudder angle moves at T_r_rate",
                "rate of the rudder angle after T_r_ramp_time, for T_r_ramp_time_2",
                "time the second rate lasts; then the rudder angle stays",
            ),
            strict=True,
        ):
            self.input(name, 0.0, unit, what)
        declare_hull(self, SUPPLY_VESSEL)
        for name, unit, what in zip(
            INITIAL,
            ("m", "m", "rad", "m/s", "m/s", "rad/s"),
            ("x", "y", "heading", "relative surge velocity", "relative sway velocity", "yaw rate"),
        ):
            self.parameter(name, 0.0, unit, f"initial {what} of the CG")
        self.parameter(
            "max_substep",
            0.1,
            "s",
            "longest RK4 substep inside doStep (shorter where the command sensitivities make the loop stiff)",
        )
        self._state = self.values(INITIAL)
        self.hull = SUPPLY_VESSEL
        for i, (name, unit, what, x0) in enumerate(
            zip(
                STATE,
                ("m", "m", "rad", "m/s", "m/s", "rad/s"),
                (
                    "CG position x",
                    "CG position y",
                    "heading",
                    "surge velocity relative to the water, at the CG",
                    "sway velocity relative to the water, at the CG",
                    "yaw rate",
                ),
                INITIAL,
            )
        ):
            self.output(name, (lambda i=i: self._state[i]), unit, what, depends=(), initial_depends=(x0,))

    def configure(self):
        self.hull = hull_from(self)
        h = self.value("max_substep")
        if not h > 0:
            raise ValueError(f"parameter max_substep = {h!r} must be positive")
        self._state = self.values(INITIAL)

    def restored(self):
        if self._config_error is None:
            self.hull = hull_from(self)

    def step(self, t, dt):
        hull, current = self.hull, (self.value("V_x"), self.value("V_y"))
        sens, ramp = self.values(SENSITIVITIES), self.values(RUDDER_RAMP)
        commands = self.value("T_u"), self.value("T_r")
        new = plant_step(hull, *commands, current, sens, self._state, dt, self.value("max_substep"), ramp)
        bad = first_non_finite(zip(STATE, new))
        if bad:
            return f"state {bad} after the step is not finite (a smaller step may help)"
        self._state = tuple(new)
        return None
