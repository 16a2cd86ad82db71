"""BleedPenalty FMUs (swappable): what supplying the co-flow secondary air costs.
``BleedPenaltyEngine``: air bled at the compressor exit at constant turbine entry
temperature (seed Fig. 12), same cycle code as the engine; ``BleedPenaltyExternal``: a
tank or electric compressor, no engine penalty, reports the supply power."""

from ftv.core.environment.atmosphere import isa
from ftv.core.fmi.slave import Experiment, FtvSlave, Var
from ftv.core.models.ctat import bleed_outputs
from ftv.core.propulsion.bleed import EngineBleedPenalty, ExternalAirSupply
from ftv.core.propulsion.cycle import ENVELOPE_H_M, ENVELOPE_V_M_S, ETA_RANGES
from ftv.core.vehicle import load_vehicle

_V = load_vehicle()
_SIDES = ("L", "R")
_ALL_IN = ("ms_total_L", "ms_total_R", "h", "V", "spool_L", "spool_R", "mdot_p_L", "mdot_p_R")


def _side_in(s):
    return (f"ms_total_{s}", "h", "V", f"spool_{s}", f"mdot_p_{s}")


def _connectors(ms_total_max: float, note: str):
    return (
        *(Var(f"ms_total_{s}", "input", start=0.0, unit="1", range=(0.0, ms_total_max),
              description=f"{s} secondary/primary mass-flow ratio of all slots{note}")
          for s in _SIDES),
        Var("h", "input", start=0.0, unit="m", range=ENVELOPE_H_M, description="altitude"),
        Var("V", "input", start=0.0, unit="m/s", range=ENVELOPE_V_M_S, description="flight speed"),
        *(Var(f"spool_{s}", "input", start=0.8, unit="1", range=(0.0, 1.05),
              description=f"{s} engine spool speed N/Nmax (the engine cycle needs a running "
                          "engine, N/Nmax >= ~0.26, only while secondary air flows)")
          for s in _SIDES),
        *(Var(f"mdot_p_{s}", "input", start=0.31, unit="kg/s", range=(0.0, None),
              description=f"{s} engine primary jet (nozzle) mass flow (the external supply "
                          "delivers ms_total times it; start: spool 0.8 at sea level)")
          for s in _SIDES),
        *_OUTPUTS,
    )  # fmt: skip


_OUTPUTS = (
    *(Var(f"thrust_factor_{s}", "output", unit="1", depends_on=_side_in(s),
          description=f"{s} engine thrust / unbled thrust") for s in _SIDES),
    *(Var(f"fuel_factor_{s}", "output", unit="1", depends_on=_side_in(s),
          description=f"{s} engine fuel flow / unbled fuel flow") for s in _SIDES),
    *(Var(f"bleed_fraction_{s}", "output", unit="1", depends_on=_side_in(s),
          description=f"{s} fraction of the compressor air bled (0: external supply)")
      for s in _SIDES),
    Var("supply_power", "output", unit="W", depends_on=_ALL_IN,
        description="external power the secondary-air supply needs (0 for engine bleed)"),
)  # fmt: skip


class _BleedSlave(FtvSlave):
    default_experiment = Experiment(start=0.0, stop=15.0, step=0.01)
    state_exclude = ("penalty",)

    def make(self):
        raise NotImplementedError

    def setup(self) -> None:
        self.penalty = self.make()

    def outputs(self, t: float) -> None:
        atm = isa(self.h)
        power = 0.0
        for s in _SIDES:
            ms = getattr(self, f"ms_total_{s}")
            if ms * getattr(self, f"mdot_p_{s}") == 0.0:
                # no secondary air drawn: no penalty and no supply power, exactly, whatever
                # the engine's state (a stopped engine, or a master's zero start values)
                setattr(self, f"thrust_factor_{s}", 1.0)
                setattr(self, f"fuel_factor_{s}", 1.0)
                setattr(self, f"bleed_fraction_{s}", 0.0)
                continue
            try:
                tf, ff, b, pw = bleed_outputs(
                    self.penalty,
                    ms,
                    getattr(self, f"mdot_p_{s}"),
                    atm.T_K,
                    atm.p_Pa,
                    self.V,
                    getattr(self, f"spool_{s}"),
                )
            except ValueError as exc:  # name the input that asks too much
                raise type(exc)(f"ms_total_{s} = {ms!r}: {exc}") from None
            setattr(self, f"thrust_factor_{s}", tf)
            setattr(self, f"fuel_factor_{s}", ff)
            setattr(self, f"bleed_fraction_{s}", b)
            power += pw
        self.supply_power = power


class BleedPenaltyEngine(_BleedSlave):
    model_name = "BleedPenaltyEngine"
    description = (
        "Secondary air bled from each engine's compressor exit at constant turbine entry "
        "temperature (AIAA 2006-4980 Fig. 12): thrust and fuel-flow factors from the cycle"
    )
    # the cycle's bleed tables end at 30 % of the compressor air, and the unbled primary
    # flow is 1.6-2.7 % more than the compressor air (fuel): 0.29 of the engine's primary
    # flow is inside the tables at every spool speed and flight condition of the envelope
    variables = (
        *_connectors(0.29, " (at most 0.29: the bleed tables end at 30 % of the compressor air)"),
        *(Var(n, "parameter", start=_V.si(f"cycle.{n}"), unit="1", range=ETA_RANGES[n],
              description=f"{_V[f'cycle.{n}'].description} (as the engine's: the uncertainty "
                          "study sets both)")
          for n in ("eta_c", "eta_t")),
    )  # fmt: skip

    def make(self):
        return EngineBleedPenalty.from_vehicle(_V)

    def initialize(self, t0: float) -> None:
        if (self.eta_c, self.eta_t) != (_V.si("cycle.eta_c"), _V.si("cycle.eta_t")):
            v = _V.set("cycle.eta_c", self.eta_c).set("cycle.eta_t", self.eta_t)
            self.penalty = EngineBleedPenalty.from_vehicle(v)
        super().initialize(t0)


class BleedPenaltyExternal(_BleedSlave):
    model_name = "BleedPenaltyExternal"
    description = (
        "Secondary air from a tank or an electric compressor: no engine penalty (factors 1); "
        "reports the compressor power the supply needs"
    )
    variables = _connectors(1.0, "")

    def make(self):
        return ExternalAirSupply.from_vehicle(_V)
