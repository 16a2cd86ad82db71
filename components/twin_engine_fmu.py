"""TwinEngine FMU: two micro-jets (seed Table 1) over the calibrated turbojet cycle, with
first-order spool dynamics; thrust and fuel flow scaled by the bleed penalty's factors."""

import math

from ftv.core.environment.atmosphere import isa
from ftv.core.fmi.slave import Experiment, FtvSlave, Var
from ftv.core.propulsion.cycle import ETA_RANGES
from ftv.core.propulsion.engine import MicroJet
from ftv.core.slots import CONTRACTS
from ftv.core.start_point import start_value
from ftv.core.vehicle import load_vehicle

_V = load_vehicle()
_SIDES = ("L", "R")
#: the slot's connectors (ftv.core.slots): the contract declares the flight envelope the
#: engine accepts (ENVELOPE_H_M, ENVELOPE_V_M_S: inside it the cycle tables hold at every
#: throttle) and the bleed fraction up to the cycle tables' end (BLEED_FRACTION_MAX)
_CONTRACT = CONTRACTS["engine"]
_IDLE = _V.si("engine.N_idle") / _V.si("engine.N_max")
#: the throttles' start, the default trim's (ftv/data/ctat/trimmed_start.json), and the steady
#: spool speed it commands, N_cmd (the FMU's own: ftv.core.propulsion.engine.MicroJet)
_THROTTLE = {s: start_value("controls", f"throttle_{s}_cmd", "1") for s in _SIDES}
_SPOOL = {s: MicroJet.from_vehicle(_V).N_cmd(_THROTTLE[s]) for s in _SIDES}


class TwinEngine(FtvSlave):
    model_name = "TwinEngine"
    init_inputs = ("throttle_L", "throttle_R")  # start_steady: the spools at the throttles
    description = (
        "Two CTAT micro-jets (108,000 rpm, PR 4, 190 N, 640 g/min at max RPM, AIAA 2006-4980 "
        "Table 1): 0-D turbojet cycle, first-order spool dynamics, bleed-penalty factors"
    )
    default_experiment = Experiment(start=0.0, stop=15.0, step=0.01)
    state_exclude = ("jet",)

    variables = (
        # the throttles' and spools' start: the trimmed cruise's, so that a host setting
        # nothing (fmpy.ssp) starts the spools steady where the trim has them, and a host
        # that sets only Reals (cofmupy's fmi2SetReal) sets the spools with no Boolean
        *_CONTRACT.vars("input", override={
            f"throttle_{s}": dict(start=_THROTTLE[s]) for s in _SIDES
        }),
        Var("tau_spool", "parameter", start=_V.si("engine.tau_spool"), unit="s",
            range=(1e-3, None), description=_V["engine.tau_spool"].description),
        *(Var(f"spool_{s}_0", "parameter", start=_SPOOL[s], unit="1", range=(_IDLE, 1.0),
              description=f"{s} initial spool speed N/Nmax, idle .. max (unless "
                          "start_steady); start: the default trim's steady spool")
          for s in _SIDES),
        *(Var(n, "parameter", start=_V.si(f"cycle.{n}"), unit="1", range=ETA_RANGES[n],
              description=f"{_V[f'cycle.{n}'].description} (the uncertainty study varies it; "
                          "the cycle is re-calibrated when it differs from the data)")
          for n in ("eta_c", "eta_t")),
        Var("start_steady", "parameter", type=bool, start=False,
            description="initialise the spools at the steady speed of the throttle inputs "
                        "(off: at spool_L_0, spool_R_0)"),
        *_CONTRACT.vars("output"),
    )  # fmt: skip

    def setup(self) -> None:
        self.jet = MicroJet.from_vehicle(_V)

    def initialize(self, t0: float) -> None:
        if (self.eta_c, self.eta_t) != (_V.si("cycle.eta_c"), _V.si("cycle.eta_t")):
            v = _V.set("cycle.eta_c", self.eta_c).set("cycle.eta_t", self.eta_t)
            self.jet = MicroJet.from_vehicle(v)
        self.jet.tau_spool_s = self.tau_spool
        if self.start_steady:
            self.N = [self.jet.N_cmd(self.throttle_L), self.jet.N_cmd(self.throttle_R)]
        else:
            self.N = [self.spool_L_0, self.spool_R_0]

    def outputs(self, t: float) -> None:
        atm = isa(self.h)
        T, p, V, jet = atm.T_K, atm.p_Pa, self.V, self.jet
        # each side written out (``getattr``/``setattr`` of a formatted name cost more than
        # the rest of a side's bookkeeping; the same values in the same order)
        NL, NR = self.N
        L = jet.outputs(NL, T, p, V, self.thrust_factor_L, self.fuel_factor_L,
                        self.bleed_fraction_L)  # fmt: skip
        R = jet.outputs(NR, T, p, V, self.thrust_factor_R, self.fuel_factor_R,
                        self.bleed_fraction_R)  # fmt: skip
        self.thrust_L, self.mdot_p_L, self.mdot_c_L = L.thrust_N, L.mdot_p_kg_s, L.mdot_air_kg_s
        self.ram_drag_L, self.mdot_bleed_L = L.mdot_air_kg_s * V, L.mdot_bleed_kg_s
        self.fuel_flow_L, self.EGT_L, self.spool_L = L.mdot_fuel_kg_s, L.EGT_K, NL
        self.thrust_R, self.mdot_p_R, self.mdot_c_R = R.thrust_N, R.mdot_p_kg_s, R.mdot_air_kg_s
        self.ram_drag_R, self.mdot_bleed_R = R.mdot_air_kg_s * V, R.mdot_bleed_kg_s
        self.fuel_flow_R, self.EGT_R, self.spool_R = R.mdot_fuel_kg_s, R.EGT_K, NR
        self.fuel_flow = 0.0 + L.mdot_fuel_kg_s + R.mdot_fuel_kg_s

    def state_outputs(self, t: float) -> None:
        """The spool speeds alone (a state: what a master reads before it sets the inputs)."""
        self.spool_L, self.spool_R = self.N

    def step(self, t: float, dt: float) -> None:
        # exact first-order response to the throttle held over the step
        decay = math.exp(-dt / self.jet.tau_spool_s)
        for i, thr in enumerate((self.throttle_L, self.throttle_R)):
            Nc = self.jet.N_cmd(thr)
            self.N[i] = Nc + (self.N[i] - Nc) * decay
