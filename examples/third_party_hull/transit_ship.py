"""TransitShip: a 3-DOF manoeuvring model of an 80 m offshore vessel in transit, as a pythonfmu co-simulation FMU.

Third-party code: this file does not use vesselpf and follows its own conventions (README.md, datasheet). It plays
the kind of hull FMU a user finds published: a Fossen-style model at midships with quadratic damping (and, as an
option, without the added-mass Coriolis terms), the current and the wind as polar inputs, speeds over ground,
angles in degrees,
variables without units and without output dependencies, outputs updated in do_step. Build with
``python build_fmu.py`` (pythonfmu 0.7.0).

Model (at the body origin O = midships, CG x_g ahead of O; nu = (u, v, r) over ground, nu_r through the water):
    eta' = R(psi) nu,   nu = nu_r + R(psi)^T V_c,
    (M_RB + M_A) nu_r' + C_RB(nu_r) nu_r + c_A C_A(nu_r) nu_r + D_L nu_r + D_Q(nu_r) nu_r
        = tau_propulsion + tau_rudder + tau_wind,
with c_A = the parameter ``added_mass_coriolis`` (1: Fossen's C_A with the Munk moment; 0: omitted, as some
manoeuvring models do).
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

DEG = math.pi / 180.0

# -- ship data (README.md) -------------------------------------------------------------------------------------------
MASS = 6.0e6  # rigid-body mass [kg]
X_G = 2.0  # CG ahead of midships [m]
I_Z = 3.0e9  # yaw moment of inertia about midships [kg m2]
X_UDOT, Y_VDOT, Y_RDOT, N_VDOT, N_RDOT = -1.22e6, -6.1e6, 2.41e7, 2.41e7, -1.6532e9  # added mass
X_U, Y_V, Y_R, N_V, N_R = -9.507e4, -4.34e6, -6.41e6, 1.012e7, -7.3222e8  # linear damping
X_UU, Y_VV, N_RR = -5.0e3, -1.0e6, -3.0e9  # quadratic damping X_|u|u, Y_|v|v, N_|r|r
Y_DELTA, N_DELTA = -1.13e6, 9.404e7  # rudder force and moment per rad about midships
THRUST_DEDUCTION = 0.08  # effective surge force = (1 - t) * propeller thrust
RUDDER_LIMIT = 35.0  # [deg]
RHO_AIR, A_FRONT, A_LATERAL, LENGTH = 1.225, 180.0, 650.0, 76.0  # wind areas [m2], length overall [m]
C_WX, C_WY, C_WN = 0.7, 0.85, 0.1  # wind coefficients

M11 = MASS - X_UDOT
M22, M23 = MASS - Y_VDOT, MASS * X_G - Y_RDOT
M32, M33 = MASS * X_G - N_VDOT, I_Z - N_RDOT
DET = M22 * M33 - M23 * M32


class TransitShip(Fmi2Slave):
    """3-DOF ship in transit: propeller thrust [kN], rudder [deg], polar current and wind; motion of midships."""

    author = "Example Marine Lab"
    description = "3-DOF manoeuvring model of an 80 m offshore vessel in transit (midships, speeds over ground)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.propeller_thrust = 0.0  # kN
        self.rudder_angle = 0.0  # deg, positive turns to starboard, limited to +-35 deg
        self.current_speed = 0.0  # m/s
        self.current_direction = 0.0  # deg, the direction the current sets toward, clockwise from north
        self.wind_speed = 0.0  # m/s
        self.wind_direction = 0.0  # deg, the direction the wind comes from, clockwise from north
        self.north = self.east = self.heading = 0.0  # m, m, deg in [0, 360)
        self.surge_speed = self.sway_speed = self.yaw_rate = 0.0  # m/s and m/s over ground, deg/s
        self.initial_north = self.initial_east = self.initial_heading = 0.0
        self.initial_surge = self.initial_sway = self.initial_yaw_rate = 0.0  # over ground; deg/s
        self.integration_step = 0.05  # s
        self.added_mass_coriolis = 1.0  # 1: with the added-mass Coriolis terms C_A; 0: rigid-body Coriolis only
        self.state = [0.0] * 6  # north, east, psi [rad], u_r, v_r, r [rad/s]
        for name in ("propeller_thrust", "rudder_angle", "current_speed", "current_direction"):
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        for name in ("wind_speed", "wind_direction"):
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        for name in ("north", "east", "heading", "surge_speed", "sway_speed", "yaw_rate"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))
        for name in ("initial_north", "initial_east", "initial_heading", "initial_surge", "initial_sway"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        for name in ("initial_yaw_rate", "integration_step", "added_mass_coriolis"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))

    def current(self):
        beta = self.current_direction * DEG
        return self.current_speed * math.cos(beta), self.current_speed * math.sin(beta)

    def exit_initialization_mode(self):
        psi = self.initial_heading * DEG
        cn, ce = self.current()
        c, s = math.cos(psi), math.sin(psi)
        u_r = self.initial_surge - (c * cn + s * ce)
        v_r = self.initial_sway - (-s * cn + c * ce)
        self.state = [self.initial_north, self.initial_east, psi, u_r, v_r, self.initial_yaw_rate * DEG]

    def forces(self, psi, u, v, r):
        """Propulsion, rudder and wind force on the ship moving at (u, v, r) through the water."""
        delta = max(-RUDDER_LIMIT, min(RUDDER_LIMIT, self.rudder_angle)) * DEG
        X = (1.0 - THRUST_DEDUCTION) * 1000.0 * self.propeller_thrust
        Y, N = Y_DELTA * delta, N_DELTA * delta
        if self.wind_speed > 0.0:
            cn, ce = self.current()
            c, s = math.cos(psi), math.sin(psi)
            ug, vg = u + c * cn + s * ce, v - s * cn + c * ce
            wn = -self.wind_speed * math.cos(self.wind_direction * DEG)
            we = -self.wind_speed * math.sin(self.wind_direction * DEG)
            u_rw, v_rw = ug - (c * wn + s * we), vg - (-s * wn + c * we)
            gamma = -math.atan2(v_rw, u_rw)
            q = 0.5 * RHO_AIR * (u_rw * u_rw + v_rw * v_rw)
            X += -q * A_FRONT * C_WX * math.cos(gamma)
            Y += q * A_LATERAL * C_WY * math.sin(gamma)
            N += q * A_LATERAL * LENGTH * C_WN * math.sin(2.0 * gamma)
        return X, Y, N

    def derivatives(self, s):
        n, e, psi, u, v, r = s
        cn, ce = self.current()
        X, Y, N = self.forces(psi, u, v, r)
        # Coriolis about midships (rigid body, and c_A times the added mass'), linear and quadratic damping
        c_a = self.added_mass_coriolis
        fx = X + MASS * (v + X_G * r) * r - c_a * (Y_VDOT * v + Y_RDOT * r) * r + X_U * u + X_UU * abs(u) * u
        fy = Y - MASS * u * r + c_a * X_UDOT * u * r + Y_V * v + Y_R * r + Y_VV * abs(v) * v
        fn = N - MASS * X_G * u * r + c_a * ((Y_VDOT - X_UDOT) * u * v + Y_RDOT * u * r) + N_V * v + N_R * r
        fn += N_RR * abs(r) * r
        du = fx / M11
        dv = (M33 * fy - M23 * fn) / DET
        dr = (M22 * fn - M32 * fy) / DET
        c, sn = math.cos(psi), math.sin(psi)
        return [c * u - sn * v + cn, sn * u + c * v + ce, r, du, dv, dr]

    def do_step(self, current_time, step_size):
        n = max(1, int(math.ceil(step_size / self.integration_step - 1e-9)))
        h = step_size / n
        s = self.state
        for _ in range(n):
            k1 = self.derivatives(s)
            k2 = self.derivatives([a + 0.5 * h * b for a, b in zip(s, k1)])
            k3 = self.derivatives([a + 0.5 * h * b for a, b in zip(s, k2)])
            k4 = self.derivatives([a + h * b for a, b in zip(s, k3)])
            s = [a + h / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
        self.state = s
        n_, e, psi, u, v, r = s
        cn, ce = self.current()
        c, sn = math.cos(psi), math.sin(psi)
        self.north, self.east = n_, e
        self.heading = (psi / DEG) % 360.0
        self.surge_speed = u + c * cn + sn * ce
        self.sway_speed = v - sn * cn + c * ce
        self.yaw_rate = r / DEG
        return True
