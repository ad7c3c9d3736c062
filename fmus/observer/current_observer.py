"""CurrentObserver FMU: ocean-current observer ``COG-eq:obs``, initialised as ``eq:estim``.

Over a step the measured pose is carried along by the motion the last two samples show (``predict_pose = 2``, the
default: velocities at their rates, the current seen; ``observer.trend_step``, closed form; the first step as 1), by
the kinematics at the held velocities, yaw rate and current estimate (``predict_pose = 1``;
``observer.predicted_step``, closed form), or held (``predict_pose = 0``: RK4 substeps with every input held).
"""

from dataclasses import fields

from vesselpf.fmu.shell import VesselFmu, first_non_finite
from vesselpf.model.integrate import integrate
from vesselpf.model.observer import (
    Estimate,
    ObserverGains,
    carried_pose,
    estimate,
    initial_state,
    observer_rhs,
    predicted_step,
    trend_step,
)
from vesselpf.model.sampled_motion import PREDICT_BY_TREND, SampleMemory, remember

INPUTS = ("x", "y", "psi", "u_r", "v_r")
MOTION = INPUTS + ("r",)
STATE = ("x_hat", "y_hat", "Vx_hat", "Vy_hat")
GAINS = tuple(f.name for f in fields(ObserverGains))
#: longest RK4 substep inside doStep [s] (not a parameter of docs/fmu-interfaces.md; the error dynamics are ~1 s)
MAX_SUBSTEP = 0.01

#: rate outputs (``Estimate`` fields) -> (unit, description, inputs it depends on directly)
RATES = {
    "dx_hat": ("m/s", "rate of x_hat", ("x", "psi", "u_r", "v_r")),
    "dy_hat": ("m/s", "rate of y_hat", ("y", "psi", "u_r", "v_r")),
    "dVx_hat": ("m/s2", "rate of Vx_hat: k_x2 x~", ("x",)),
    "dVy_hat": ("m/s2", "rate of Vy_hat: k_y2 y~", ("y",)),
    "ddVx_known": ("m/s3", "known part -k_x1 k_x2 x~ of the second derivative of Vx_hat", ("x",)),
    "ddVy_known": ("m/s3", "known part -k_y1 k_y2 y~ of the second derivative of Vy_hat", ("y",)),
}


class CurrentObserver(VesselFmu):
    """Observer: position and current estimates (states) and their rates (direct feedthrough from the inputs)."""

    description = (
        "Ocean-current observer COG-eq:obs (estimate set to the measured position and zero current at "
        "initialization, eq:estim); vesselpf, after Belleter et al."
    )
    #: the cached rates are recomputed from the state and inputs after a restore
    internal_state = ("_state", "_memory")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, unit, what in zip(
            INPUTS,
            ("m", "m", "rad", "m/s", "m/s"),
            (
                "measured CG position x",
                "measured CG position y",
                "measured heading",
                "measured surge velocity relative to the water (default 1 m/s at a fixed position: the "
                "estimate converges to a current of -1 m/s)",
                "measured sway velocity relative to the water",
            ),
        ):
            self.input(name, 1.0 if name == "u_r" else 0.0, unit, what)
        self.input("r", 0.0, "rad/s", "measured yaw rate (carries the heading along between samples)")
        defaults = ObserverGains()
        for name, unit, what in zip(
            GAINS,
            ("1/s", "1/s", "1/s2", "1/s2"),
            (
                "position injection gain k_x1",
                "position injection gain k_y1",
                "current estimate gain k_x2",
                "current estimate gain k_y2",
            ),
        ):
            self.parameter(name, getattr(defaults, name), unit, what)
        self.parameter(
            "predict_pose",
            PREDICT_BY_TREND,
            "1",
            "2: carry the measured pose along between samples by the motion of the last two samples (velocity "
            "rates, current seen; closed form); 1: by the kinematics at the held velocities, yaw rate and current "
            "estimate (closed form); 0: hold it (RK4 substeps of 0.01 s); docs/master.md",
            integer=True,
        )
        self.declare_transfer_delay("the kinematics before the rates are evaluated")
        self.gains = defaults
        self._state = initial_state(*self.values(("x", "y")))
        self._memory = SampleMemory()  # the samples of the last two steps (predict_pose = 2)
        self._rates = None  # cached rate outputs for the current inputs and state (None: to compute)
        for i, (name, unit, what) in enumerate(
            zip(
                STATE,
                ("m", "m", "m/s", "m/s"),
                (
                    "estimate of the CG position x",
                    "estimate of the CG position y",
                    "estimate of the current x component",
                    "estimate of the current y component",
                ),
            )
        ):
            self.output(
                name,
                (lambda i=i: self._state[i]),
                unit,
                what,
                depends=(),
                initial_depends=("x",) if i == 0 else ("y",) if i == 1 else (),
            )
        for name, (unit, what, deps) in RATES.items():
            index = Estimate._fields.index(name)
            self.output(
                name,
                (lambda i=index: self.rates()[i]),
                unit,
                what,
                depends=deps,
                initial_depends=deps + GAINS,
            )

    def configure(self):
        self.gains = ObserverGains(**{n: self.value(n) for n in GAINS}).validate()
        self.transfer_delay()
        bad = first_non_finite(zip(("x", "y"), self.values(("x", "y"))))
        if bad:
            raise ValueError(f"input {bad} is not finite: the estimate starts at the measured position")
        self.option("predict_pose", (0, 1, 2))
        self._state = initial_state(*self.values(("x", "y")))
        self._memory = SampleMemory()
        self._rates = None

    def restored(self):
        self._rates = None
        if self._config_error is None:
            self.gains = ObserverGains(**{n: self.value(n) for n in GAINS}).validate()

    def inputs_changed(self):
        self._rates = None

    def rates(self):
        """Rate outputs at the current inputs and state (cached until an input or the state changes)."""
        if self._rates is None:
            bad = self.check_inputs()
            if bad:
                raise ValueError(bad)
            meas = self.values(INPUTS)
            delay = self.value("transfer_delay")
            if delay > 0 and self.inputs_are_stale():
                pose = carried_pose(*meas, self.value("r"), self._state[2], self._state[3], delay)
                meas = (*pose, meas[3], meas[4])
            self._rates = estimate(self.gains, self._state, *meas)
        return self._rates

    def step(self, t, dt):
        meas, mode = self.values(INPUTS), self.value("predict_pose")
        memory, trend = remember(self._memory, t, self.values(MOTION))
        if mode == 2 and trend is not None:
            new = trend_step(self.gains, self._state, *meas, self.value("r"), trend, dt)
        elif mode:
            new = predicted_step(self.gains, self._state, *meas, self.value("r"), dt)
        else:
            new = integrate(lambda s: observer_rhs(self.gains, s, *meas), self._state, dt, MAX_SUBSTEP)
        bad = first_non_finite(zip(STATE, new))
        if bad:
            return f"state {bad} after the step is not finite (a smaller step may help)"
        self._state, self._memory = tuple(new), memory
        self._rates = None
        return None
