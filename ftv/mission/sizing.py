"""Size the secondary-air supply for a flown mission: air, power and fuel per segment and
in total, and the three supplies side by side (a tank, an electric compressor, engine
bleed).

From the trajectory (one row per communication step, the step ``dt``, rectangle rule with
each step's values at its start - the values the FMUs held over the step):

- secondary air: ``sum (mdot_s_L + mdot_s_R) dt`` (the nozzle's secondary flows);
- supply power: the electric compressor's shaft power for that flow at each instant
  (``ExternalAirSupply.supply_power_W``, the model of the BleedPenaltyExternal FMU, ram-fed
  compressor delivering at the primary nozzle's total pressure; ftv/data/ctat/coflow.toml);
  computed for every variant, so the supplies compare on the same flight;
- extra fuel of engine bleed: the fuel the bleed costs for the thrust flown, at the
  unbled engine's thrust-specific fuel consumption at the same spool speed (a first-order
  estimate: TSFC taken as constant over the spool-speed change the bleed's thrust loss
  needs). With the engine-bleed supply flown (thrust factor ``tf``, fuel factor ``ff``
  of the BleedPenaltyEngine FMU): ``fuel_flow (1 - tf/ff)``; with an external supply
  flown, the bleed model's factors for the same secondary flow (``EngineBleedPenalty``):
  ``fuel_flow (ff/tf - 1)``. Bleeding at constant turbine entry temperature lowers the
  fuel flow at a given spool speed (ff < 1: less air is heated) but lowers the thrust
  more (seed Fig. 12), so the extra fuel is positive;
- tank: isothermal blow-down (``ExternalAirSupply.tank``): the tank holds the mission's air
  above the regulator's minimum inlet pressure (tank_min_pressure_factor x the highest
  supply pressure of the mission); volume ``m R T / (p_tank - p_min)``, shell mass
  ``p_tank V / (pV/m)``, loaded = shell + full charge;
- battery: ``max(E / e, P_peak / p)`` with ``E = sum P dt / eta_motor`` and
  ``P_peak = max P / eta_motor`` (ftv/data/supply/electric.toml).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from ..core.environment.atmosphere import isa

SUPPLY_DATA = Path(__file__).resolve().parent.parent / "data" / "supply" / "electric.toml"
_EXPECT = {"specific_energy": "J/kg", "specific_power": "W/kg", "motor_efficiency": "1"}


def battery_data(path: Path = SUPPLY_DATA) -> dict[str, dict]:
    data = tomllib.loads(path.read_text(encoding="utf-8"))["battery"]
    for k, unit in _EXPECT.items():
        if k not in data or data[k].get("unit") != unit:
            raise ValueError(f"{path}: battery.{k} must be given in {unit}")
    return data


class SupplyModels:
    """The Python models behind the bleed-penalty FMUs, for the side-by-side comparison."""

    def __init__(self):
        from ..core.propulsion.bleed import EngineBleedPenalty, ExternalAirSupply
        from ..core.vehicle import load_vehicle

        v = load_vehicle()
        self.external = ExternalAirSupply.from_vehicle(v)
        self.bleed = EngineBleedPenalty.from_vehicle(v)
        self.vehicle = v

    def row(self, ms_kg_s, h, V, spool, with_bleed: bool) -> tuple[float, float, float]:
        """(compressor shaft power W, supply pressure Pa, bleed fuel ratio ff/tf) of one
        engine (the ratio only if ``with_bleed``, else 1)."""
        atm = isa(h)
        ps = self.external.supply_pressure_Pa(atm.T_K, atm.p_Pa, V, spool)
        if ms_kg_s <= 0.0:
            return 0.0, ps, 1.0
        P = self.external.supply_power_W(ms_kg_s, atm.T_K, atm.p_Pa, V, spool)
        ratio = 1.0
        if with_bleed:
            pt = self.bleed.cycle.point(spool, atm.T_K, atm.p_Pa, V)
            tf, ff = self.bleed.factors(ms_kg_s / pt.mdot_air_kg_s, atm.T_K, atm.p_Pa, V, spool)
            ratio = ff / tf
        return P, ps, ratio


def per_row(cols: dict[str, np.ndarray], engine_bleed: bool, models: SupplyModels) -> dict:
    """Per-row air flow, compressor power, supply pressure and bleed extra fuel flow."""
    n = len(cols["time"])
    flow = cols["nozzle.mdot_s_L"] + cols["nozzle.mdot_s_R"]
    power = np.zeros(n)
    p_supply = np.zeros(n)
    extra_fuel = np.zeros(n)
    for i in range(n):
        for s in ("L", "R"):
            P, ps, ratio = models.row(
                cols[f"nozzle.mdot_s_{s}"][i],
                cols["airframe.h"][i],
                cols["airframe.V"][i],
                cols[f"engine.spool_{s}"][i],
                with_bleed=not engine_bleed,
            )
            power[i] += P
            p_supply[i] = max(p_supply[i], ps)
            fuel = cols[f"engine.fuel_flow_{s}"][i]
            if engine_bleed:  # the factors the BleedPenaltyEngine FMU applied
                tf = cols[f"bleed_penalty.thrust_factor_{s}"][i]
                ff = cols[f"bleed_penalty.fuel_factor_{s}"][i]
                extra_fuel[i] += fuel * (1.0 - tf / ff)
            else:
                extra_fuel[i] += fuel * (ratio - 1.0)
    return {"flow": flow, "power": power, "p_supply": p_supply, "extra_fuel": extra_fuel}


def segment_sizing(name: str, dt: float, rows: dict, sat: np.ndarray, sl: slice) -> dict:
    f, P, x = rows["flow"][sl], rows["power"][sl], rows["extra_fuel"][sl]
    n = len(f)
    return {
        "name": name,
        "duration_s": n * dt,
        "secondary_air_kg": float(np.sum(f) * dt),
        "peak_secondary_flow_kg_s": float(np.max(f)) if n else 0.0,
        "mean_supply_power_W": float(np.mean(P)) if n else 0.0,
        "peak_supply_power_W": float(np.max(P)) if n else 0.0,
        "extra_fuel_kg": float(np.sum(x) * dt),
        "saturated_s": float(np.sum(sat[sl] > 0.5) * dt),
    }


def totals(segments: list[dict], rows: dict, dt: float, models: SupplyModels) -> tuple[dict, dict]:
    """The ``total`` block of sizing.json and the assumptions it used."""
    ext = models.external
    air = sum(s["secondary_air_kg"] for s in segments)
    p_supply = float(np.max(rows["p_supply"])) if len(rows["p_supply"]) else 0.0
    p_min = ext.tank_min_pressure_factor * p_supply
    RT = ext._R * ext.tank_temperature_K
    vol = air * RT / (ext.tank_pressure_Pa - p_min) if air > 0 else 0.0
    shell = ext.tank_pressure_Pa * vol / ext.tank_pv_per_mass_J_kg
    charge = ext.tank_pressure_Pa * vol / RT
    bat = battery_data()
    eta = bat["motor_efficiency"]["value"]
    E = float(np.sum(rows["power"]) * dt) / eta
    P_peak = (float(np.max(rows["power"])) if len(rows["power"]) else 0.0) / eta
    m_bat = max(E / bat["specific_energy"]["value"], P_peak / bat["specific_power"]["value"])
    total = {
        "secondary_air_kg": air,
        "peak_secondary_flow_kg_s": max((s["peak_secondary_flow_kg_s"] for s in segments),
                                        default=0.0),
        "peak_supply_power_W": max((s["peak_supply_power_W"] for s in segments), default=0.0),
        "tank_air_mass_kg": charge,
        "tank_volume_L": vol * 1000.0,
        "tank_loaded_mass_kg": shell + charge,
        "compressor_battery_mass_kg": m_bat,
        "bleed_extra_fuel_kg": sum(s["extra_fuel_kg"] for s in segments),
    }  # fmt: skip
    v = models.vehicle
    assumptions = {
        "tank_pressure_Pa": {"value": ext.tank_pressure_Pa,
                             "source": v["secondary_supply.tank_pressure"].source},
        "tank_min_pressure_Pa": {"value": p_min, "source": (
            f"tank_min_pressure_factor {ext.tank_min_pressure_factor:g} x the highest supply "
            f"pressure of the mission {p_supply:.6g} Pa ("
            f"{v['secondary_supply.tank_min_pressure_factor'].source})")},
        "tank_temperature_K": {"value": ext.tank_temperature_K,
                               "source": v["secondary_supply.tank_temperature"].source},
        "tank_pv_per_mass_J_kg": {"value": ext.tank_pv_per_mass_J_kg,
                                  "source": v["secondary_supply.tank_pv_per_mass"].source},
        "tank_specific_mass_kg_per_L": {
            "value": ext.tank_pressure_Pa / ext.tank_pv_per_mass_J_kg / 1000.0,
            "source": "p_tank / (pV/m), shell only"},
        "compressor_efficiency": {"value": ext.eta_compressor,
                                  "source": v["secondary_supply.eta_compressor"].source},
        "battery_specific_energy_J_kg": {"value": bat["specific_energy"]["value"],
                                         "source": bat["specific_energy"]["source"]},
        "battery_specific_power_W_kg": {"value": bat["specific_power"]["value"],
                                        "source": bat["specific_power"]["source"]},
        "motor_efficiency": {"value": eta, "source": bat["motor_efficiency"]["source"]},
        "battery_energy_J": {"value": E, "source": "sum of compressor power dt / motor efficiency"},
    }  # fmt: skip
    return total, assumptions
