"""The CTAT system without FMI: the same components and signal flow as the SSP system
(docs/CONNECTORS.md), composed in one Python object.

It serves three purposes:

* the component FMUs call the per-component functions here (``coflow_outputs``,
  ``bleed_outputs``), so FMU and monolithic model share one implementation of each;
* it is the tests' reference for the *wiring*: a monolithic ``solve_ivp`` integration
  of the same equations against which the co-simulation master (its coupling, the zero-order
  hold of the loads) is checked, and (wrapped as ``ftv.trim.reference.CTATPlant``) a fast
  trim plant against which the FMU-system trim is checked. It is built from the same core
  classes as the FMUs, so it checks the composition (connections, units, signal flow), not
  the physics: a wrong equation in the core is wrong in both. The independent second method
  of the trims is JSBSim (tests/test_jsbsim_trim.py);
* the aerodynamic calibration (Cm0 offset for the seed's case study) runs on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..propulsion.bleed import BleedPenalty, EngineBleedPenalty, ExternalAirSupply
from ..propulsion.coflow import CoflowMap, QuadraticCoflowMap, TabulatedCoflowMap
from ..propulsion.engine import MicroJet
from ..propulsion.nozzle import THRUST_TURNED, ThrustVectorPoints, twin_nozzle_loads
from ..vehicle import load_vehicle
from .airframe import Airframe
from .airframe_fast import FastAirframe


def coflow_outputs(cmap: CoflowMap, ms_pitch_L: float, ms_pitch_R: float, ms_yaw: float):
    """The CoflowMap component: signed slot ratios -> (alpha_T_L, alpha_T_R, beta_T,
    thrust_ratio_L, thrust_ratio_R, ms_total_L, ms_total_R). Pitch and yaw slots act
    independently (small-angle superposition); the turned-jet thrust ratios multiply."""
    ty = cmap.thrust_ratio(abs(ms_yaw))
    return (
        cmap.deflection(ms_pitch_L),
        cmap.deflection(ms_pitch_R),
        cmap.deflection(ms_yaw),
        cmap.thrust_ratio(abs(ms_pitch_L)) * ty,
        cmap.thrust_ratio(abs(ms_pitch_R)) * ty,
        abs(ms_pitch_L) + abs(ms_yaw),
        abs(ms_pitch_R) + abs(ms_yaw),
    )


def bleed_outputs(
    penalty: BleedPenalty,
    ms_total: float,
    mdot_p: float,
    T0_K: float,
    p0_Pa: float,
    V: float,
    spool: float,
) -> tuple[float, float, float, float]:
    """The BleedPenalty component for one engine: (thrust_factor, fuel_factor,
    bleed_fraction, supply_power_W). ``ms_total`` is the secondary flow as a fraction of
    the engine's own primary jet flow (the co-flow map's ms/mp). Bled from the engine
    (``EngineBleedPenalty``), the bleed fraction b of the compressor air is the one whose
    bled air is ``ms_total`` times the bled engine's primary jet flow (at constant TIT the
    bled engine slows, so its flows are not the unbled engine's): compressor flow =
    primary jet flow - fuel flow + bled flow. From an external supply it costs the engine
    nothing (b = 0) and ``ms_total * mdot_p`` (the engine's primary flow) is supplied."""
    if isinstance(penalty, EngineBleedPenalty) and ms_total > 0.0:
        b, tf, ff = penalty.for_ratio(ms_total, T0_K, p0_Pa, V, spool)
    else:
        b = 0.0
        tf, ff = penalty.factors(b, T0_K, p0_Pa, V, spool)
    return tf, ff, b, penalty.supply_power_W(ms_total * mdot_p, T0_K, p0_Pa, V, spool)


@dataclass
class CTATOutputs:
    xdot: list[float]
    Ndot: tuple[float, float]
    n_body: tuple[float, float, float]
    outputs: dict[str, float]


class CTATModel:
    """Monolithic CTAT: airframe + twin engine + co-flow map + bleed penalty + nozzles.

    ``coflow``: "quadratic", "tabulated" or a CoflowMap; ``bleed``: "engine",
    "external" or a BleedPenalty.
    """

    def __init__(self, vehicle=None, coflow="quadratic", bleed="engine", thrust_turned="gross"):
        v = vehicle if vehicle is not None else load_vehicle()
        if thrust_turned not in THRUST_TURNED:
            raise ValueError(f"thrust_turned {thrust_turned!r}: choose from {THRUST_TURNED}")
        #: what the nozzles turn: "gross" (the jet; ram drag along the flight path) or
        #: "net" (the seed's eq. 5), as the FTVNozzle FMU's thrust_turned parameter
        self.thrust_turned = thrust_turned
        self.vehicle = v
        self.airframe = Airframe.from_vehicle(v)
        #: the airframe's plain-float pass, which ``evaluate_full`` and ``rhs`` use (equal
        #: to ``airframe.evaluate`` to round-off: airframe_fast.py, tested); after changing
        #: ``airframe``'s mass properties or gravity, call ``fast.update()``
        self.fast = FastAirframe(self.airframe)
        self.jet = MicroJet.from_vehicle(v)
        self.points = ThrustVectorPoints.from_vehicle(v)
        if coflow == "quadratic":
            coflow = QuadraticCoflowMap.from_vehicle(v)
        elif coflow == "tabulated":
            coflow = TabulatedCoflowMap.from_vehicle(v)
        self.coflow: CoflowMap = coflow
        if bleed == "engine":
            bleed = EngineBleedPenalty.from_vehicle(v)
        elif bleed == "external":
            bleed = ExternalAirSupply.from_vehicle(v)
        self.bleed: BleedPenalty = bleed

    def evaluate_full(self, x, N, controls) -> CTATOutputs:
        """Everything at state x (airframe, 12) and spool speeds N = (N_L, N_R)."""
        out: dict[str, float] = {}
        force, moment = self._propulsive_loads(x, N, controls, out)
        af = self.fast.evaluate(x, force, moment)
        out.update(
            alpha_rad=af.alpha, beta_rad=af.beta, Mach=af.mach, qbar_Pa=af.qbar, gamma_rad=af.gamma
        )
        return CTATOutputs(af.xdot, self._spool_rates(N, controls), (af.n_x, af.n_y, af.n_z), out)

    def _spool_rates(self, N, controls) -> tuple[float, float]:
        return (
            self.jet.spool_derivative(N[0], controls["throttle_L"]),
            self.jet.spool_derivative(N[1], controls["throttle_R"]),
        )

    def _propulsive_loads(self, x, N, controls, out: dict | None):
        """Body force and moment of both nozzles (N, N m) at state x and spool speeds N;
        every engine-side output into ``out`` (None: only the loads, the RHS's path)."""
        V = (x[0] ** 2 + x[1] ** 2 + x[2] ** 2) ** 0.5
        atm = self.fast.atmosphere(x[11])  # (isa, kept for the airframe's pass)
        T, p = atm.T_K, atm.p_Pa
        aL, aR, bT, trL, trR, msL, msR = coflow_outputs(
            self.coflow, controls["ms_pitch_L"], controls["ms_pitch_R"], controls["ms_yaw"]
        )
        jet, thrust, ram = self.jet, [0.0, 0.0], [0.0, 0.0]
        fuel = power = 0.0
        engine_bleed = isinstance(self.bleed, EngineBleedPenalty)
        for i, (s, ms) in enumerate((("L", msL), ("R", msR))):
            # the unbled point: thrust and fuel flow x the factors (MicroJet.outputs' product
            # with factors 1: the same floats; its checks are the outputs' below, and the
            # spool rates')
            u0 = jet.cycle.point(N[i], T, p, V)
            if ms > 0.0 and engine_bleed:
                # the bled point's compressor flow (ram drag) from the penalty, from its
                # table if it has one: the RHS needs nothing else of the bled point
                if out is None:
                    tf, air = self.bleed.loads_for_ratio(ms, T, p, V, N[i])
                    b = ff = math.nan  # (not needed: no outputs)
                else:
                    b, tf, ff, air = self.bleed.for_ratio(ms, T, p, V, N[i], air=True)
                pw = 0.0
            else:
                tf, ff, b, pw = bleed_outputs(self.bleed, ms, u0.mdot_primary_kg_s, T, p, V, N[i])
                air = u0.mdot_air_kg_s  # (nothing bled)
            thrust[i] = u0.thrust_N * tf  # (MicroJet.outputs' product)
            ram[i] = air * V
            if out is not None:
                fuel += u0.mdot_fuel_kg_s * ff
                power += pw
                eo = jet.outputs(N[i], T, p, V, tf, ff, b)
                out[f"mdot_c_{s}_kg_s"] = air
                out[f"fuel_flow_{s}_kg_s"] = eo.mdot_fuel_kg_s
                out[f"bleed_fraction_{s}"] = b
                out[f"ram_drag_{s}_N"] = ram[i]
                out[f"thrust_{s}_N"] = eo.thrust_N
                out[f"mdot_p_{s}_kg_s"] = eo.mdot_p_kg_s
                out[f"mdot_s_{s}_kg_s"] = ms * eo.mdot_p_kg_s
                out[f"thrust_factor_{s}"] = tf
                out[f"fuel_factor_{s}"] = ff
                out[f"ms_total_{s}"] = ms
                out[f"EGT_{s}_K"] = eo.EGT_K
                out["supply_power_W"] = power
        if out is not None:
            out["fuel_flow_kg_s"] = fuel
            out["alpha_T_L_rad"], out["alpha_T_R_rad"], out["beta_T_rad"] = aL, aR, bT
        u, v, w = x[0], x[1], x[2]
        alpha = math.atan2(w, u) if V > 0.0 else 0.0
        beta = math.asin(max(-1.0, min(1.0, v / V))) if V > 0.0 else 0.0
        return twin_nozzle_loads(
            self.points, thrust[0], thrust[1], aL, aR, bT, turned=self.thrust_turned,
            ram_drag_L_N=ram[0], ram_drag_R_N=ram[1], alpha=alpha, beta=beta,
            thrust_ratio_L=trL, thrust_ratio_R=trR,
        )  # fmt: skip

    def rhs(self, controls):
        """f(t, y) for solve_ivp with y = [x (12), N_L, N_R] and constant controls (the
        numbers of ``evaluate_full``, without its outputs dictionary)."""

        def f(t, y):
            x, N = y[:12], (y[12], y[13])
            xdot = self.fast.xdot(x, *self._propulsive_loads(x, N, controls, None))
            return [*xdot, *self._spool_rates(N, controls)]

        return f
