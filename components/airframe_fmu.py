"""Airframe FMU: the CTAT rigid body (seed eqs. 1-7) with its aerodynamics and the ISA
atmosphere, driven by the propulsive body force and moment (docs/CONNECTORS.md).

Start values: the default system's trimmed cruise (ftv/data/ctat/trimmed_start.json, the
build's trim of the default system: ftv.core.start_point), and as the inputs' start
values the propulsive loads that hold the airframe there. A host that sets
nothing (``fmpy.simulate_fmu("Airframe.fmu")``) flies that steady cruise for the default
experiment, instead of falling with zero thrust out of the ISA range in 11 s (issue 26).
"""

import math

import numpy as np

from ftv.core.environment.atmosphere import H_MAX_M, H_MIN_M
from ftv.core.fmi.slave import Experiment, FtvSlave, Var
from ftv.core.models.airframe import Airframe as AirframeCore
from ftv.core.models.airframe_fast import FastAirframe
from ftv.core.models.integrators import rk4_step
from ftv.core.models.rigid_body import STATE_NAMES, STATE_UNITS, MassProperties
from ftv.core.start_point import start_value
from ftv.core.vehicle import load_vehicle

_V = load_vehicle()
_LOADS = ("F_x", "F_y", "F_z", "M_x", "M_y", "M_z")
_STATE_DESC = {
    "u": "body x velocity", "v": "body y velocity", "w": "body z velocity",
    "p": "roll rate", "q": "pitch rate", "r": "yaw rate",
    "phi": "roll Euler angle", "theta": "pitch Euler angle", "psi": "yaw Euler angle",
    "p_N": "north position", "p_E": "east position", "h": "altitude",
}  # fmt: skip
_DER_UNIT = {"m/s": "m/s2", "rad/s": "rad/s2", "rad": "rad/s", "m": "m/s"}
_X0 = tuple(f"{n}_0" for n in STATE_NAMES)
_HALF_TURN = (-math.pi / 2, math.pi / 2)
#: the altitude's bounds: the ISA model's, outside which every evaluation of the airframe
#: (each step's stages, each output) raises AtmosphereRangeError: no state beyond is handed out
_STATE_RANGE = {"h": (H_MIN_M, H_MAX_M)}


def _trimmed_start() -> tuple[dict[str, float], tuple[float, ...]]:
    """The initial state of the default system's start trim (ftv/data/ctat/
    trimmed_start.json: the build's trim, checked by every build) and the propulsive loads
    (F_x ... M_z) for which the airframe does not accelerate there (u' = ... = r' = 0).

    The derivatives are affine in the loads (seed eqs. 1 and 4; the alpha-dot terms are
    solved exactly by the core), so one 6x6 linear solve from the accelerations at zero
    loads and at one step of each load gives them to rounding. These are the loads the
    trimmed propulsion delivers (tests/test_defaults_and_trim_cli.py checks them against
    the nozzle's outputs in a fresh system trim)."""
    x0 = {n: start_value("airframe", f"{n}_0", u) for n, u in zip(STATE_NAMES, STATE_UNITS)}
    x = [x0[n] for n in STATE_NAMES]
    core = AirframeCore.from_vehicle(_V)

    def acc(loads) -> np.ndarray:  # (u', v', w', p', q', r')
        return np.array(core.evaluate(x, tuple(loads[:3]), tuple(loads[3:])).xdot[:6])

    scale = core.mass.m * core.g  # a step of the order of the loads themselves
    a0 = acc(np.zeros(6))
    jac = np.column_stack([(acc(scale * e) - a0) / scale for e in np.eye(6)])
    loads = np.linalg.solve(jac, -a0)
    return x0, tuple(0.0 if abs(f) < 1e-9 else float(f) for f in loads)


_X_START, _LOADS_START = _trimmed_start()
_V_START = math.hypot(_X_START["u"], _X_START["v"], _X_START["w"])
_ALPHA_START = math.atan2(_X_START["w"], _X_START["u"])


def _param(name, key, unit):
    """Mass or a moment of inertia: within a factor 10 of the CTAT's (the aerodynamic data
    are the CTAT's; far from its mass and inertia the model describes no aircraft, and
    the pitch-damping mode outruns the 10 ms RK4 substep below about Iyy/20). The
    moments must also obey the triangle inequality (a rigid body; checked at
    initialisation, naming them)."""
    p = _V[key]
    x = p.si()[0]
    return Var(
        name,
        "parameter",
        start=x,
        unit=unit,
        range=(x / 10.0, x * 10.0),
        description=f"{p.description} ({p.source}); {x / 10:g} .. {x * 10:g} {unit}",
    )


class Airframe(FtvSlave):
    model_name = "Airframe"
    init_inputs = ()  # initialize reads parameters only
    description = (
        "CTAT airframe: 6-DOF rigid body (AIAA 2006-4980 eqs. 1-7), DATCOM-style aerodynamics "
        "in three Mach regimes, ISA atmosphere; inputs are the propulsive force and moment. "
        f"Start values: the default system's trimmed cruise (V = {_V_START:.4f} m/s, "
        f"h = {_X_START['h']:g} m, alpha = {math.degrees(_ALPHA_START):.4f} deg, theta = "
        f"{math.degrees(_X_START['theta']):.4f} deg: ftv/data/ctat/trimmed_start.json) with "
        "the propulsive loads that hold it steady "
        f"(F_x = {_LOADS_START[0]:.2f} N, F_z = {_LOADS_START[2]:.2f} N, M_y = "
        f"{_LOADS_START[4]:.3f} N.m): with nothing set, the default experiment flies that cruise"
    )
    default_experiment = Experiment(start=0.0, stop=15.0, step=0.01)
    state_exclude = ("core", "fast")

    variables = (
        *(Var(n, "input", start=f0, unit="N" if n[0] == "F" else "N.m",
              description=f"propulsive {'force' if n[0] == 'F' else 'moment'} about the C.G., "
                          f"body {n[-1]} axis")
          for n, f0 in zip(_LOADS, _LOADS_START, strict=True)),
        *(Var(f"{n}_0", "parameter", start=_X_START[n], unit=u,
              description=f"initial {_STATE_DESC[n]} (the trim sets it in initialization mode)")
          for n, u in zip(STATE_NAMES, STATE_UNITS)),
        _param("m", "mass.m", "kg"),
        _param("Ixx", "inertia.Ixx", "kg.m2"),
        _param("Iyy", "inertia.Iyy", "kg.m2"),
        _param("Izz", "inertia.Izz", "kg.m2"),
        Var("Ixz", "parameter", start=_V.si("inertia.Ixz"), unit="kg.m2",
            description=f"product of inertia, seed eq. 1 convention ({_V['inertia.Ixz'].source})"),
        *(Var(n, "parameter", start=0.0, unit="1", description=d) for n, d in (
            ("dCL0", "uncertainty increment of CL (ftv/data/ctat/uncertainty.toml; 0: estimate)"),
            ("dCD0", "uncertainty increment of CD (0: the estimate)"),
            ("dCm0", "uncertainty increment of Cm about the C.G. (0: the estimate)"),
            ("dSM", "static-margin increment, cbar: a.c. moved aft, Cm += -dSM CL (0: estimate)"),
        )),
        Var("max_substep", "parameter", start=0.01, unit="s", range=(1e-6, None),
            description="largest internal RK4 step; a communication step is split to it"),
        *(Var(n, "output", unit=u, depends_on=(), initial_depends_on=(f"{n}_0",),
              range=_STATE_RANGE.get(n), description=f"{_STATE_DESC[n]} (state)"
              + (" (the ISA model's range: beyond it the airframe refuses the state, "
                 "AtmosphereRangeError)" if n == "h" else ""))
          for n, u in zip(STATE_NAMES, STATE_UNITS)),
        Var("alpha_min", "calculatedParameter", unit="rad",
            description="lowest angle of attack of the aerodynamic data (aero.toml envelope)"),
        Var("alpha_max", "calculatedParameter", unit="rad",
            description="stall angle of attack (DATCOM 4.1.3.4, aero.toml [aero.stall]): the "
                        "highest trimmable alpha; a post-stall shape continues beyond it"),
        Var("alpha_stall", "output", unit="rad", depends_on=(), initial_depends_on=_X0,
            description="stall angle of attack at the current Mach (DATCOM 4.1.3.4 per "
                        "regime, blended in Mach as the derivatives are): the highest "
                        "trimmable alpha there"),
        Var("alpha", "output", unit="rad", depends_on=(), initial_depends_on=_X0,
            range=(-math.pi, math.pi), description="angle of attack (atan2(w, u): -pi .. pi)"),
        Var("beta", "output", unit="rad", depends_on=(), initial_depends_on=_X0,
            range=_HALF_TURN, description="angle of sideslip (asin(v/V): -pi/2 .. pi/2)"),
        Var("V", "output", unit="m/s", depends_on=(), initial_depends_on=_X0,
            range=(0.0, None), description="true airspeed (a magnitude: >= 0)"),
        Var("Mach", "output", unit="1", depends_on=(), initial_depends_on=_X0,
            range=(0.0, None), description="Mach number (>= 0)"),
        Var("qbar", "output", unit="Pa", depends_on=(), initial_depends_on=_X0,
            range=(0.0, None), description="dynamic pressure (>= 0)"),
        Var("gamma", "output", unit="rad", depends_on=(), initial_depends_on=_X0,
            range=_HALF_TURN, description="flight-path angle (asin(h'/V): -pi/2 .. pi/2)"),
        *(Var(f"n_{a}", "output", unit="1", depends_on=_LOADS,
              description=f"load factor (specific force / g), body {a} axis") for a in "xyz"),
        *(Var(f"der_{n}", "output", unit=_DER_UNIT[u], depends_on=_LOADS,
              description=f"time derivative of {_STATE_DESC[n]} (trim residual)")
          for n, u in zip(STATE_NAMES, STATE_UNITS)),
        Var("alpha_dot", "output", unit="rad/s", depends_on=_LOADS,
            description="rate of change of angle of attack"),
        Var("beta_dot", "output", unit="rad/s", depends_on=_LOADS,
            description="rate of change of sideslip"),
    )  # fmt: skip

    def setup(self) -> None:
        self.core = AirframeCore.from_vehicle(_V)
        # the plain-float pass of core.evaluate (round-off equal; tests/test_airframe_fast.py)
        self.fast = FastAirframe(self.core)
        self.alpha_min, self.alpha_max = self.core.aero.alpha_min, self.core.aero.alpha_stall

    def initialize(self, t0: float) -> None:
        self.core.mass = MassProperties(self.m, self.Ixx, self.Iyy, self.Izz, self.Ixz)
        self.core.aero.set_increments(self.dCL0, self.dCD0, self.dCm0, self.dSM)
        self.fast.update()
        self.x = [getattr(self, f"{n}_0") for n in STATE_NAMES]
        self._xdot_at = None  # (state, force, moment, xdot) of the last ``outputs``

    def _forces(self):
        return (self.F_x, self.F_y, self.F_z), (self.M_x, self.M_y, self.M_z)

    def outputs(self, t: float) -> None:
        f, m = self._forces()
        out = self.fast.evaluate(self.x, f, m)
        self._xdot_at = (tuple(self.x), f, m, out.xdot)
        self._set_state()
        (self.der_u, self.der_v, self.der_w, self.der_p, self.der_q, self.der_r,
         self.der_phi, self.der_theta, self.der_psi, self.der_p_N, self.der_p_E,
         self.der_h) = out.xdot  # fmt: skip
        self.alpha, self.beta, self.V, self.Mach = out.alpha, out.beta, out.V, out.mach
        self.qbar, self.gamma = out.qbar, out.gamma
        self.alpha_stall = self.core.aero.stall_angle(out.mach)
        self.n_x, self.n_y, self.n_z = out.n_x, out.n_y, out.n_z
        self.alpha_dot, self.beta_dot = out.alpha_dot, out.beta_dot

    def _set_state(self) -> None:
        """The state outputs, in the order of STATE_NAMES (attribute stores: ``setattr`` in
        a loop costs ~1 k instructions each on this class; tests/test_airframe_fast.py
        checks every name against its state)."""
        (self.u, self.v, self.w, self.p, self.q, self.r, self.phi, self.theta, self.psi,
         self.p_N, self.p_E, self.h) = self.x  # fmt: skip

    def state_outputs(self, t: float) -> None:
        """The state and air data alone (what a master reads before it sets the loads)."""
        self._set_state()
        self.alpha, self.beta, self.V, self.Mach, self.qbar, self.gamma = self.core.air_data(self.x)
        # (beyond the data's Mach range stall_angle refuses, naming aero.envelope.mach_max,
        # as the aerodynamics do in ``outputs``)
        self.alpha_stall = self.core.aero.stall_angle(self.Mach)

    def step(self, t: float, dt: float) -> None:
        forces, moments = self._forces()
        n = max(1, math.ceil(dt / self.max_substep - 1e-9))
        h = dt / n
        # the derivative at the communication point is the one ``outputs`` computed for
        # the master (same state, same loads): RK4's first stage takes it, bit for bit
        at = self._xdot_at
        first = at is not None and at[1] == forces and at[2] == moments and at[0] == tuple(self.x)
        k1 = at[3] if first else None
        xdot = self.fast.xdot

        def f(x):
            return xdot(x, forces, moments)

        x = self.x
        for _ in range(n):  # inputs held over the communication step
            x = rk4_step(f, x, h, k1)
            k1 = None
        self.x = x
