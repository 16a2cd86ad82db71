"""BleedPenalty FMUs (swappable): what supplying the co-flow secondary air costs.
``BleedPenaltyEngine``: air bled at the compressor exit at constant turbine entry
temperature (seed Fig. 12), same cycle code as the engine; ``BleedPenaltyExternal``: a
tank or electric compressor, no engine penalty, reports the supply power. The connectors
and their computation are the slot's (ftv.core.slots.BleedPenaltySlot)."""

from ftv.core.propulsion.bleed import EngineBleedPenalty, ExternalAirSupply
from ftv.core.propulsion.bleed_table import TABLE_TOLERANCE as _TOL
from ftv.core.propulsion.cycle import ETA_RANGES
from ftv.core.slots import CONTRACTS, MS_TOTAL_MAX, BleedPenaltySlot, Var
from ftv.core.vehicle import load_vehicle

_V = load_vehicle()
_CONTRACT = CONTRACTS["bleed_penalty"]
#: the contract's ms_total range (MS_TOTAL_MAX) is the engine bleed's own: its tables' end
_TABLE_END = f" (at most {MS_TOTAL_MAX:g}: the bleed tables end at 30 % of the compressor air)"
_FACTORS = ("thrust_factor", "fuel_factor", "bleed_fraction")


def _factors_depend_on(*inputs: str) -> dict:
    """The declared direct feed-through of each side's factors (a ``vars`` override): on
    that side's ``inputs`` ("{s}" the side) and h, V; none of them on ``mdot_p``, which
    the contract allows (so the master has no engine / bleed-penalty loop, issue 30)."""
    return {
        f"{f}_{s}": dict(depends_on=(*(i.format(s=s) for i in inputs), "h", "V") if inputs else ())
        for f in _FACTORS
        for s in ("L", "R")
    }


class BleedPenaltyEngine(BleedPenaltySlot):
    model_name = "BleedPenaltyEngine"
    init_inputs = ()  # initialize reads parameters only
    stateless = True  # the bled cycle at the current inputs (the memo: the same values)
    description = (
        "Secondary air bled from each engine's compressor exit at constant turbine entry "
        "temperature (AIAA 2006-4980 Fig. 12): thrust and fuel-flow factors from the cycle"
    )
    variables = (
        *_CONTRACT.vars(override={
            "ms_total_?": dict(description="{}" + _TABLE_END),
            # the bled cycle at the engine's spool; the supply power is 0 (no inputs)
            **_factors_depend_on("ms_total_{s}", "spool_{s}"),
            "supply_power": dict(depends_on=()),
        }),
        *(Var(n, "parameter", start=_V.si(f"cycle.{n}"), unit="1", range=ETA_RANGES[n],
              description=f"{_V[f'cycle.{n}'].description} (as the engine's: the uncertainty "
                          "study sets both)")
          for n in ("eta_c", "eta_t")),
        Var("tabulated", "parameter", type=bool, start=True,
            description="the factors from the bleed table (within "
                        f"{_TOL['bleed_fraction_abs']:g} of the bleed fraction and "
                        f"{_TOL['thrust_N_max']:g} N of the thrust of the cycle's Newton "
                        "solve; the solve at the feasibility edge); false: the solve "
                        "everywhere"),
    )  # fmt: skip

    def make_penalty(self):
        return EngineBleedPenalty.from_vehicle(_V)

    def initialize(self, t0: float) -> None:
        v = _V
        if (self.eta_c, self.eta_t) != (_V.si("cycle.eta_c"), _V.si("cycle.eta_t")):
            v = _V.set("cycle.eta_c", self.eta_c).set("cycle.eta_t", self.eta_t)
        if v is not _V or (self.penalty.table is not None) != self.tabulated:
            self.penalty = EngineBleedPenalty.from_vehicle(v, table=self.tabulated)
        super().initialize(t0)


class BleedPenaltyExternal(BleedPenaltySlot):
    model_name = "BleedPenaltyExternal"
    stateless = True  # the supply power of the current inputs
    description = (
        "Secondary air from a tank or an electric compressor: no engine penalty (factors 1); "
        "reports the compressor power the supply needs"
    )
    # a tank or compressor supplies any ratio the co-flow maps ask for (the contract asks 0.29)
    # factors 1 and no bleed whatever the inputs; the supply power depends on all of them
    variables = _CONTRACT.vars(
        override={"ms_total_?": dict(range=(0.0, 1.0)), **_factors_depend_on()}
    )

    def make_penalty(self):
        return ExternalAirSupply.from_vehicle(_V)
