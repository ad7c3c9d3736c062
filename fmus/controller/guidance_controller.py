"""GuidanceController FMU: surge and yaw laws with the path variable theta as state (``COG-eq:teta``).

theta is integrated by RK4 over each step with the inputs held (``Controller.theta_rate``); the outputs are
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
)
from vesselpf.model.hull import SUPPLY_VESSEL
from vesselpf.model.observer import CurrentEstimate
from vesselpf.model.paths import PathPoint, SinePath, make_path
from vesselpf.model.plant import STATE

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
    internal_state = ("_theta",)  # the cached outputs are recomputed from theta and the inputs after a restore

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
        self.parameter("path", SinePath.code, "1", "path: 1 = sine, 2 = zig-zag", integer=True)
        sine = inspect.signature(SinePath).parameters
        for name, arg in SINE.items():
            self.parameter(name, sine[arg].default, "m", f"sine path y = A sin(pi x / L): {arg}")
        self.parameter("theta0", 0.0, "m", "initial path variable (arc length)")
        self.parameter("max_substep", 0.01, "s", "longest RK4 substep of theta inside doStep")
        self.parameter(
            "predict_pose",
            1,
            "1",
            "1: carry the measured pose along by the kinematics between samples "
            "while integrating theta; 0: hold it (docs/master.md)",
            integer=True,
        )
        self._theta = 0.0
        self._out = None  # cached outputs for the current theta and inputs (None: to compute)
        self.controller = None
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

    def _build(self) -> Controller:
        options = {arg: self.value(name) for name, arg in SINE.items()}
        path = make_path(self.value("path"), **options)
        return Controller(hull_from(self), path, ControllerGains.from_parameters(**{n: self.value(n) for n in GAINS}))

    def configure(self):
        self.controller = self._build()
        h = self.value("max_substep")
        if not h > 0:
            raise ValueError(f"parameter max_substep = {h!r} must be positive")
        self._theta = float(self.value("theta0"))
        self._out = None

    def restored(self):
        self._out = None
        if self._config_error is None:
            self.controller = self._build()

    def inputs_changed(self):
        self._out = None

    def _output_getter(self, name):
        i, j = _INDEX[name]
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
            self._out = self.controller.evaluate(self._theta, self.values(MEAS), CurrentEstimate(*self.values(EST)))
        return self._out

    def step(self, t, dt):
        self.outputs()  # the law must be defined at the inputs the master used over this step (ControlError)
        meas, (Vx, Vy) = self.values(MEAS), self.values(("Vx_hat", "Vy_hat"))
        theta = self.controller.advance_theta(
            self._theta, meas, Vx, Vy, dt, self.value("max_substep"), predict=bool(self.value("predict_pose"))
        )
        if not math.isfinite(theta):
            return f"theta = {theta!r} after the step is not finite (a smaller step may help)"
        self._theta = theta
        self._out = None
        return None
