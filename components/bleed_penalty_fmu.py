"""BleedPenalty FMUs (swappable): what supplying the co-flow secondary air costs.
``BleedPenaltyEngine``: air bled at the compressor exit at constant turbine entry
temperature (seed Fig. 12), same cycle code as the engine; ``BleedPenaltyExternal``: a
tank or electric compressor, no engine penalty, reports the supply power. The connectors
and their computation are the slot's (ftv.core.slots.BleedPenaltySlot)."""

from ftv.core.propulsion.bleed import EngineBleedPenalty, ExternalAirSupply
from ftv.core.propulsion.cycle import ETA_RANGES
from ftv.core.slots import CONTRACTS, MS_TOTAL_MAX, BleedPenaltySlot, Var
from ftv.core.vehicle import load_vehicle

_V = load_vehicle()
_CONTRACT = CONTRACTS["bleed_penalty"]
#: the contract's ms_total range (MS_TOTAL_MAX) is the engine bleed's own: its tables' end
_TABLE_END = f" (at most {MS_TOTAL_MAX:g}: the bleed tables end at 30 % of the compressor air)"


class BleedPenaltyEngine(BleedPenaltySlot):
    model_name = "BleedPenaltyEngine"
    description = (
        "Secondary air bled from each engine's compressor exit at constant turbine entry "
        "temperature (AIAA 2006-4980 Fig. 12): thrust and fuel-flow factors from the cycle"
    )
    variables = (
        *_CONTRACT.vars(override={"ms_total_?": dict(description="{}" + _TABLE_END)}),
        *(Var(n, "parameter", start=_V.si(f"cycle.{n}"), unit="1", range=ETA_RANGES[n],
              description=f"{_V[f'cycle.{n}'].description} (as the engine's: the uncertainty "
                          "study sets both)")
          for n in ("eta_c", "eta_t")),
    )  # fmt: skip

    def make_penalty(self):
        return EngineBleedPenalty.from_vehicle(_V)

    def initialize(self, t0: float) -> None:
        if (self.eta_c, self.eta_t) != (_V.si("cycle.eta_c"), _V.si("cycle.eta_t")):
            v = _V.set("cycle.eta_c", self.eta_c).set("cycle.eta_t", self.eta_t)
            self.penalty = EngineBleedPenalty.from_vehicle(v)
        super().initialize(t0)


class BleedPenaltyExternal(BleedPenaltySlot):
    model_name = "BleedPenaltyExternal"
    description = (
        "Secondary air from a tank or an electric compressor: no engine penalty (factors 1); "
        "reports the compressor power the supply needs"
    )
    # a tank or compressor supplies any ratio the co-flow maps ask for (the contract asks 0.29)
    variables = _CONTRACT.vars(override={"ms_total_?": dict(range=(0.0, 1.0))})

    def make_penalty(self):
        return ExternalAirSupply.from_vehicle(_V)
