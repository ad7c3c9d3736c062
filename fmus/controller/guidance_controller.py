"""GuidanceController FMU: surge and yaw laws with the path variable theta as state (``COG-eq:teta``).

theta is integrated by RK4 over each step with the inputs held (``Controller.theta_rate``), the measured pose carried
along by the motion of the last two samples (``predict_pose = 2``, the default), at the held velocities (1) or held
(0); the outputs are
``Controller.evaluate`` at the current theta and inputs, computed lazily when an input changed (direct feedthrough).
"""

import inspect
import math

from vesselpf.fmu.shell import VesselFmu, declare_hull, hull_from
from vesselpf.model.control import (
    BOOST_GAIN_NAMES,
    PAPER_GAIN_NAMES,
    PATH_OUTPUTS,
    Controller,
    ControllerGains,
    ControlOutput,
    Sensitivity,
)
from vesselpf.model.hull import SUPPLY_VESSEL
from vesselpf.model.observer import CurrentEstimate
from vesselpf.model.paths import PathPoint, SinePath, make_path
from vesselpf.model.plant import STATE
from vesselpf.model.sampled_motion import PREDICT_BY_TREND, SampleMemory, remember

MEAS = STATE
EST = CurrentEstimate._fields
GAINS = PAPER_GAIN_NAMES + BOOST_GAIN_NAMES
SINE = {"sine_amplitude": "amplitude", "sine_half_wavelength": "half_wavelength", "sine_x_end": "x_end"}

_ALL = MEAS + EST
_POSE = ("x", "y", "psi")
_HEADING = _POSE + ("v_r", "r", "Vx_hat", "Vy_hat")
_RATE = _POSE + ("u_r", "v_r", "r", "Vx_hat", "Vy_hat", "dVx_hat", "dVy_hat")
_SURGE = ("u_r", "v_r", "r")
#: output (a ``ControlOutput`` field, or a path-point output of ``PATH_OUTPUTS``) -> (unit, description, inputs it
#: depends on directly); the dependencies are those of the control law, checked by perturbation in the tests
OUTPUTS = {
    "T_u": ("N", "surge thrust", _SURGE),
    "T_r": ("rad", "rudder angle", _ALL),
    "X": ("N", "generalized force B f at the CG: surge force", _SURGE),
    "Y": ("N", "generalized force B f at the CG: sway force", _ALL),
    "N": ("N.m", "generalized force B f at the CG: yaw moment", _ALL),
    "x_bp": ("m", "along-track error x_b/p (pivot point, path frame at theta)", _POSE),
    "y_bp": ("m", "cross-track error y_b/p (pivot point, path frame at theta)", _POSE),
    "psi_d": ("rad", "desired heading, COG-eq:psidgl", _HEADING),
    "psi_tilde": ("rad", "heading error psi - psi_d, wrapped to [-pi, pi)", _HEADING),
    "r_d": ("rad/s", "yaw-rate reference, COG-eq:rdgl", _RATE),
    "r_tilde": ("rad/s", "yaw-rate error r - r_d", _RATE),
    "C_r": ("1", "C_r of Condition 1 (must stay positive)", _POSE + ("u_r", "v_r", "r", "Vx_hat", "Vy_hat")),
    "g": ("m", "current compensation g of the guidance", _HEADING),
    "Delta": ("m", "look-ahead distance, COG-eq:Delta", _POSE),
    "tau_u": ("m/s2", "surge acceleration command, COG-eq:tauu", _SURGE),
    "tau_r": ("rad/s2", "yaw acceleration command, COG-eq:tau_rgl", _ALL),
    "x_path": ("m", "path point at theta: x", ()),
    "y_path": ("m", "path point at theta: y", ()),
    "gamma_path": ("rad", "path heading gamma_p at theta", ()),
    "kappa_path": ("1/m", "path curvature at theta", ()),
}

#: sensitivity outputs (``Controller.sensitivities``, for a plant with the inputs of ``plant.SENSITIVITIES``)
SENSITIVITY_OUTPUTS = {
    "dT_u_du_r": ("N.s/m", "dT_u/du_r at the measured motion (surge law, exact)", ()),
    "dT_u_dv_r": ("N.s/m", "dT_u/dv_r at the measured motion (surge law, exact)", ("r",)),
    "dT_u_dr": ("N.s", "dT_u/dr at the measured motion (surge law, exact)", ("v_r", "r")),
    "dT_r_dr": ("s", "dT_r/dr of the yaw law's damping and cancelled F_r (guidance terms held)", ("u_r",)),
}
assert tuple(SENSITIVITY_OUTPUTS) == Sensitivity._fields

#: output -> (index into ControlOutput, index into its PathPoint or None): read from the evaluated tuple directly
_PATH_FIELD = {name: PathPoint._fields.index(field) for field, name in PATH_OUTPUTS.items()}
_INDEX = {
    name: (
        (ControlOutput._fields.index("path"), _PATH_FIELD[name])
        if name in _PATH_FIELD
        else (ControlOutput._fields.index(name), None)
    )
    for name in OUTPUTS
}


class GuidanceController(VesselFmu):
    """Controller: thrust and rudder angle (direct feedthrough) and the path variable theta (state)."""

    description = (
        "Guidance-controller of Belleter et al.: surge law COG-eq:tauu, LOS-like guidance COG-eq:psidgl "
        "with current compensation, yaw law COG-eq:tau_rgl, path-variable update COG-eq:teta; vesselpf"
    )
    #: the cached outputs are recomputed from theta and the inputs after a restore
    internal_state = ("_theta", "_read", "_in_force", "_memory")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        gains = ControllerGains()
        for name, unit, what in zip(
            MEAS,
            ("m", "m", "rad", "m/s", "m/s", "rad/s"),
            (
                "measured CG position x",
                "measured CG position y",
                "measured heading",
                "measured surge velocity relative to the water, at the CG (default u_rd)",
                "measured sway velocity relative to the water, at the CG",
                "measured yaw rate",
            ),
        ):
            self.input(name, gains.u_rd if name == "u_r" else 0.0, unit, what)
        for name, unit, what in zip(
            EST,
            ("m/s", "m/s", "m/s2", "m/s2", "m/s3", "m/s3"),
            (
                "current estimate x",
                "current estimate y",
                "rate of Vx_hat",
                "rate of Vy_hat",
                "known part of the second derivative of Vx_hat",
                "known part of the second derivative of Vy_hat",
            ),
        ):
            self.input(name, 0.0, unit, "observer output: " + what)
        for name, unit, what in zip(
            GAINS,
            ("m/s", "1/s", "1/s", "1/s2", "m/s", "m2", "1/s", "1/s2", "rad/s", "rad"),
            (
                "desired relative surge speed",
                "surge gain, COG-eq:tauu",
                "yaw-rate gain, COG-eq:tau_rgl",
                "yaw-angle gain, COG-eq:tau_rgl",
                "path-variable gain, COG-eq:teta",
                "look-ahead constant, COG-eq:Delta",
                "bounded yaw-rate gain boost near the origin (docs/saturation-design.md); 0: the paper's law",
                "bounded yaw-angle gain boost near the origin (docs/saturation-design.md); 0: the paper's law",
                "width w_r of the yaw-rate boost; 0: no layer",
                "width w_psi of the heading layer of the boost; 0: no layer",
            ),
            strict=True,
        ):
            value = getattr(gains, name)
            self.parameter(name, 0.0 if math.isinf(value) else value, unit, what)
        declare_hull(self, SUPPLY_VESSEL)
        self._declare_options()
        self._theta = 0.0
        self._memory = SampleMemory()  # the samples of the last two steps (predict_pose = 2)
        self._read: dict[str, float] = {}  # the commands and sensitivities as the host read them last
        self._in_force: dict[str, float] = {}  # ... as read before the last doStep: what the plant applies now
        self._out = None  # cached outputs for the current theta and inputs (None: to compute)
        self._meas = None  # the measurement they were evaluated at (``measurement``)
        self.controller = None
        self._built_for = None  # the parameter values the controller was built from
        self.output(
            "theta",
            lambda: self._theta,
            "m",
            "path variable (state), COG-eq:teta",
            depends=(),
            initial_depends=("theta0",),
        )
        for name, (unit, what, deps) in OUTPUTS.items():
            self.output(name, self._output_getter(name), unit, what, depends=deps)
        self._sens = None  # cached sensitivities for the current inputs (None: to compute)
        for i, (name, (unit, what, deps)) in enumerate(SENSITIVITY_OUTPUTS.items()):
            self.output(name, (lambda i=i, name=name: self._note(name, self.sensitivities()[i])), unit, what, deps)

    def _declare_options(self) -> None:
        """The path, theta's start and integration, and the inter-sample options."""
        self.parameter("path", SinePath.code, "1", "path: 1 = sine, 2 = zig-zag", integer=True)
        sine = inspect.signature(SinePath).parameters
        for name, arg in SINE.items():
            self.parameter(name, sine[arg].default, "m", f"sine path y = A sin(pi x / L): {arg}")
        self.parameter("theta0", 0.0, "m", "initial path variable (arc length)")
        self.parameter("max_substep", 0.5, "s", "longest RK4 substep of theta inside doStep")
        self.parameter(
            "predict_pose",
            PREDICT_BY_TREND,
            "1",
            "while integrating theta, carry the measured pose along between samples: 2: by the motion of the last "
            "two samples (velocity rates, current seen); 1: by the kinematics at the held velocities and the "
            "current estimate; 0: hold it (docs/master.md)",
            integer=True,
        )
        self.declare_transfer_delay("the hull model under the commands in force before the law is evaluated")

    def _build(self) -> Controller:
        options = {arg: self.value(name) for name, arg in SINE.items()}
        path = make_path(self.value("path"), **options)
        return Controller(hull_from(self), path, ControllerGains.from_parameters(**{n: self.value(n) for n in GAINS}))

    def _build_key(self) -> tuple:
        return tuple(self.value(n) for n in self._parameters)

    def configure(self):
        self.controller, self._built_for = self._build(), self._build_key()
        h = self.value("max_substep")
        if not h > 0:
            raise ValueError(f"parameter max_substep = {h!r} must be positive")
        self.option("predict_pose", (0, 1, 2))
        self.transfer_delay()
        self._theta = float(self.value("theta0"))
        self._memory = SampleMemory()
        self._out = None

    def restored(self):
        self._out = self._sens = None
        if self._config_error is None and self._build_key() != self._built_for:  # rebuild only if parameters differ
            self.controller, self._built_for = self._build(), self._build_key()

    def inputs_changed(self):
        self._out = self._sens = None

    def _note(self, name: str, value: float) -> float:
        self._read[name] = value
        return value

    def measurement(self) -> tuple[float, ...]:
        """The measured CG motion the law is evaluated at: the inputs, carried forward over ``transfer_delay`` if
        they were set before the current communication point (a host that passes values on after the step)."""
        meas = self.values(MEAS)
        delay, force = self.value("transfer_delay"), self._in_force
        if delay > 0 and self.inputs_are_stale() and "T_u" in force and "T_r" in force:
            sens = tuple(force.get(n, 0.0) for n in SENSITIVITY_OUTPUTS)
            Vx, Vy = self.values(("Vx_hat", "Vy_hat"))
            meas = self.controller.predict_measurement(meas, Vx, Vy, force["T_u"], force["T_r"], sens, delay)
        return meas

    def sensitivities(self) -> Sensitivity:
        """``Controller.sensitivities`` at the measurement (cached until an input changes)."""
        if self._sens is None:
            self.outputs()  # defined only where the law is (else the outputs keep their last values, as all do)
            self._sens = self.controller.sensitivities(self._meas)
        return self._sens

    def _output_getter(self, name):
        i, j = _INDEX[name]
        if name in ("T_u", "T_r"):
            return lambda: self._note(name, self.outputs()[i])
        if j is None:
            return lambda: self.outputs()[i]
        return lambda: self.outputs()[i][j]

    def outputs(self):
        """The ControlOutput at the current theta and inputs, cached until an input or theta changes (raises the
        core's ControlError naming the variable)."""
        if self._out is None:
            if self.controller is None:
                raise ValueError(self._config_error or "not initialized")
            bad = self.check_inputs()
            if bad:
                raise ValueError(bad)
            self._meas = self.measurement()
            self._out = self.controller.evaluate(self._theta, self._meas, CurrentEstimate(*self.values(EST)))
        return self._out

    def step(self, t, dt):
        self.outputs()  # the law must be defined at the inputs the master used over this step (ControlError)
        meas, (Vx, Vy), mode = self.values(MEAS), self.values(("Vx_hat", "Vy_hat")), self.value("predict_pose")
        memory, trend = remember(self._memory, t, meas)
        theta = self.controller.advance_theta(
            self._theta, meas, Vx, Vy, dt, self.value("max_substep"), bool(mode), trend if mode == 2 else None
        )
        if not math.isfinite(theta):
            return f"theta = {theta!r} after the step is not finite (a smaller step may help)"
        self._theta, self._memory = theta, memory
        self._in_force = dict(self._read)
        self._out = self._sens = None
        return None
