"""VesselActuators FMU: steering gear and propulsion between the controller and the hull (``vesselpf.model.actuators``).

Commands in (``T_u_cmd``, ``T_r_cmd``), the thrust and rudder angle the hull receives out. Each channel is static
(output = sat(command), direct feedthrough) or dynamic (a rate limit or a lag: the output is the channel's state,
advanced exactly over each step with the command held, or a pure rate-limited rudder after its command extrapolated
at the slope of its last two samples, ``command_extrapolation``; ``T_r_rate``, ``T_r_ramp_time``, ``T_r_rate_2``,
``T_r_ramp_time_2`` say how the angle moves over the next step, for the plant). The commands' velocity sensitivities
(the controller's ``dT_u_du_r`` ... ``dT_r_dr``, for the plant's expansion of the held commands) pass through a
static channel whose command is inside its limits and are 0 otherwise. With every limit off (the start values) the
FMU is the identity, bit for bit.
"""

from vesselpf.fmu.shell import VesselFmu
from vesselpf.model.actuators import (
    LIMIT_PARAMETERS,
    ActuatorOutput,
    Actuators,
    command_slope,
    limits_from_parameters,
)
from vesselpf.model.plant import SENSITIVITIES, SENSITIVITY_UNITS
from vesselpf.model.sampled_motion import SampleMemory, previous

COMMANDS = ("T_u_cmd", "T_r_cmd")
_THRUST, _RUDDER = ("T_u_cmd",), ("T_r_cmd",)
#: parameter -> (unit, description); 0 switches a limit off (an FMI start value cannot be infinite)
PARAMETERS = {
    "rudder_max": ("rad", "rudder angle limit delta_max: |T_r| <= rudder_max; 0: none"),
    "rudder_rate": ("rad/s", "steering-gear rate limit R: |rudder rate| <= rudder_rate; 0: none"),
    "rudder_time_constant": ("s", "first-order servo time constant of the rudder; 0: none"),
    "thrust_min": ("N", "lowest thrust (astern); thrust_min = thrust_max = 0: no thrust limits"),
    "thrust_max": ("N", "highest thrust (ahead); thrust_min = thrust_max = 0: no thrust limits"),
    "thrust_time_constant": ("s", "first-order lag of the thrust; 0: none"),
}
INITIAL = {
    "rudder0": ("rad", "initial rudder angle of a dynamic rudder channel (clipped into the limits)"),
    "thrust0": ("N", "initial thrust of a thrust channel with a lag (clipped into the limits)"),
}
#: output (an ``ActuatorOutput`` field) -> (unit, description, inputs it depends on, discrete)
OUTPUTS = {
    "T_u": ("N", "actual surge thrust the hull receives", _THRUST, False),
    "T_r": ("rad", "actual rudder angle the hull receives", _RUDDER, False),
    "T_r_rate": (
        "rad/s",
        "rudder rate at this instant (right-hand derivative); 0 for a static channel",
        _RUDDER,
        False,
    ),
    "T_r_ramp_time": (
        "s",
        "how long the rudder keeps moving at T_r_rate (the steering gear at its rate limit, or following the "
        "extrapolated command); 0: it rests. With the next two: its motion over the next step, for the plant "
        "(plant.RUDDER_RAMP)",
        _RUDDER,
        False,
    ),
    "T_r_rate_2": ("rad/s", "the rudder's rate after T_r_ramp_time (a second piece of its motion)", _RUDDER, False),
    "T_r_ramp_time_2": (
        "s",
        "how long the second piece lasts; then the rudder rests (0: no second piece)",
        _RUDDER,
        False,
    ),
    "rudder_saturated": ("1", "1 while |T_r_cmd| > rudder_max, else 0", _RUDDER, True),
    "rudder_rate_limited": ("1", "1 while the steering gear runs at its rate limit, else 0", _RUDDER, True),
    "thrust_saturated": ("1", "1 while T_u_cmd is outside [thrust_min, thrust_max], else 0", _THRUST, True),
    "rudder_deficit": ("rad", "T_r_cmd - T_r: the rudder angle asked for and not given", _RUDDER, False),
    "thrust_deficit": ("N", "T_u_cmd - T_u: the thrust asked for and not given", _THRUST, False),
}
_INDEX = {name: ActuatorOutput._fields.index(name) for name in OUTPUTS}
#: sensitivity output -> its input (the controller's, per command)
SENSITIVITY_INPUTS = {name: f"{name}_cmd" for name in SENSITIVITIES}
_SENS_CMD = tuple(SENSITIVITY_INPUTS.values())


class VesselActuators(VesselFmu):
    """Actuators: saturation, steering-gear rate limit and servo lag, thrust lag; the states are the dynamic
    channels' actual values (rudder angle, thrust)."""

    description = (
        "Steering gear (rudder saturation, rate limit, first-order servo) and propulsion (thrust saturation, "
        "first-order lag) between the guidance-controller and the hull; identity with every limit off; vesselpf"
    )
    #: (rudder angle, thrust) and the last rudder commands; the cached outputs are recomputed after a restore
    internal_state = ("_state", "_commands")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.input("T_u_cmd", 0.0, "N", "commanded surge thrust (the controller's T_u)")
        self.input("T_r_cmd", 0.0, "rad", "commanded rudder angle (the controller's T_r)")
        for name, (unit, what) in {**PARAMETERS, **INITIAL}.items():
            self.parameter(name, 0.0, unit, what)
        self.parameter(
            "command_extrapolation",
            1,
            "1",
            "1: over a step a pure rate-limited gear follows its command extrapolated at the slope of the last two "
            "samples (both inside the rudder limits; else held); 0: the command is held (docs/master.md)",
            integer=True,
        )
        self._commands = SampleMemory()  # the rudder commands of the last two steps
        self.act = Actuators()
        self._state = (self.act.rudder, self.act.thrust)
        self._out = None  # cached outputs for the current inputs and state (None: to compute)
        for name, (unit, what, deps, discrete) in OUTPUTS.items():
            self.output(name, (lambda i=_INDEX[name]: self.outputs()[i]), unit, what, depends=deps, discrete=discrete)
        for i, (name, cmd) in enumerate(SENSITIVITY_INPUTS.items()):
            unit = SENSITIVITY_UNITS[name]
            self.input(cmd, 0.0, unit, f"the controller's {name} (sensitivity of the command)")
            channel = _RUDDER if name.startswith("dT_r") else _THRUST
            what = f"{name} as the hull receives it: {cmd} through an unsaturated static channel, else 0"
            self.output(name, (lambda i=i: self.sensitivities()[i]), unit, what, depends=(cmd, *channel))
        self._sens = None

    def _law(self) -> Actuators:
        limits = limits_from_parameters(**{n: self.value(n) for n in LIMIT_PARAMETERS})
        return Actuators(limits, self.value("rudder0"), self.value("thrust0"))

    def configure(self):
        self.option("command_extrapolation", (0, 1))
        self.act = self._law()
        self._state = (self.act.rudder, self.act.thrust)
        self._commands = SampleMemory()
        self._out = self._sens = None

    def restored(self):
        self._out = self._sens = None
        if self._config_error is None:
            self.act = self._law()

    def inputs_changed(self):
        self._out = self._sens = None

    def slope(self, t: float, memory: SampleMemory) -> float:
        """The rudder command's extrapolation slope at ``t`` from the samples of ``memory`` (0 if switched off)."""
        if not self.value("command_extrapolation") or memory.last is None:
            return 0.0
        before = memory.last if memory.last[0] < t else memory.before
        return command_slope(self.act.limits, before, t, self.value("T_r_cmd"))

    def outputs(self) -> ActuatorOutput:
        """The outputs at the current commands and state (cached until a command or the state changes)."""
        if self._out is None:
            self.act.rudder, self.act.thrust = self._state
            self._out = self.act.outputs(*self.values(COMMANDS), self.slope(self._now, self._commands))
        return self._out

    def sensitivities(self) -> tuple:
        """The sensitivities passed on (cached until an input changes; they do not depend on the state)."""
        if self._sens is None:
            self._sens = self.act.sensitivities(*self.values(COMMANDS), self.values(_SENS_CMD))
        return self._sens

    def step(self, t, dt):
        # the times of the command samples are those the outputs were computed at (the end of the last step, which
        # a master's t_0 + k h may differ from in the last bit): the gear then moves as the plant was told
        now = self._now
        self.act.rudder, self.act.thrust = self._state
        slope = self.slope(now, self._commands)
        self.act.advance(*self.values(COMMANDS), dt, slope)
        self._commands = previous(self._commands, now, self.value("T_r_cmd"))[0]
        self._state = (self.act.rudder, self.act.thrust)
        self._out = None
        return None
