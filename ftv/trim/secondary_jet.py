"""The secondary jet's own momentum: a named convention of the trims, with its size.

Convention (issue 27): the trims leave out the momentum of the co-flow air itself. The
seed's model has none: its eq. (5) turns the engine's thrust T, and the secondary flow
enters only through the co-flow map (Fig. 11, the deflection of the merged jet against
ms/mp from its CFD, where the slot is a mass-flow inlet); the one calibrated term
(``aero.calibration.Cm0_offset``) reproduces the seed's case study under that model. Adding
the jet would need the slot's supply state (total pressure and temperature) at the
nozzle, which no connector carries. So its size is printed with every trim instead
(``secondary_jet_thrust_N`` per engine in the trim JSON, a line in the text output):

    V_exit = sqrt(2 cp Tt_s (1 - (p0 / pt_s)^((gamma - 1)/gamma)))    (isentropic slot)
    F_s    = ms V_exit                                           (``secondary_jet_thrust_N``)

with ms the nozzle's secondary flow, p0 the ambient pressure, pt_s =
``secondary_supply.supply_pressure_factor`` x pt5 (the slot is fed at the primary nozzle's
total pressure, coflow.toml) of the engine's operating point at the trim (spool speed,
bleed fraction, flight condition), and Tt_s the supply's total temperature: the
compressor-exit Tt3 of that point when the air is bled from the engine (a throttle keeps
the total temperature), the tank temperature (``secondary_supply.tank_temperature``)
when it comes from outside. It acts along the slot, i.e. along the turned jet: counted,
it would take its size off the thrust the engine must give (the turned force and its
moment being the same, the deflection to first order the same), so the throttle, and
with it the primary and secondary flows, would be lower. An upper bound (no slot loss,
full expansion).

Whose data: the cycle is that of the system's ``engine`` FMU, the supply factor and tank
temperature those of its ``bleed_penalty`` FMU, as each was built: ``ftv build`` writes
the vehicle's values into every FMU it builds (:mod:`.jet_record`), and :func:`jet_data`
reads them from the FMUs as loaded. Where a record is missing or not valid (a user's own
engine or bleed-penalty FMU, an FMU of another tool), or the engine runs efficiencies
other than its record's (``--set engine.eta_c``, a study's sample: the engine FMU
re-calibrates its cycle, which this would have to repeat), the figure is refused (None)
with the reason, never taken from another vehicle.
"""

from __future__ import annotations

import dataclasses
import math
import weakref

from ..core.environment.atmosphere import isa
from ..core.propulsion.nozzle import secondary_jet_thrust_N
from .jet_record import RecordError, read_record

#: the components whose data the figure takes (instance names of ftv/data/ctat/system.toml)
ENGINE, SUPPLY = "engine", "bleed_penalty"
#: what gives the figure where it is refused
REMEDY = (
    "the figure is given for a system whose engine and bleed-penalty FMUs were built by "
    "`ftv build` (they carry their vehicle's data) running their vehicle's eta_c, eta_t"
)


@dataclasses.dataclass(frozen=True)
class JetData:
    """The data of the figure (module doc): the engine FMU's record (its cycle design)
    and the bleed-penalty FMU's (supply factor, tank temperature)."""

    engine: object  #: the engine FMU's ``VehicleRecord``
    supply: object  #: the bleed-penalty FMU's ``VehicleRecord``
    #: where they come from, as the report says it (vehicle names and FMU files)
    source: str


#: the records of each system, read once (CoSimSystem -> JetData or the reason there is none)
_RECORDS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _records(system) -> JetData | str:
    """The figure's data from the system's FMUs as loaded, or why there is none."""
    recs = {}
    for inst in (ENGINE, SUPPLY):
        if inst not in system.index:
            return f"the system has no component {inst!r}; {REMEDY}"
        comp = system.components[system.index[inst]]
        where = f"component {inst!r} ({comp.path.name})"
        try:
            recs[inst] = read_record(comp.unzipdir, where)
        except RecordError as exc:
            return f"{exc}; {REMEDY}"
    e, s = recs[ENGINE], recs[SUPPLY]
    names = {inst: system.components[system.index[inst]].path.name for inst in recs}
    if e.vehicle == s.vehicle:
        source = f"vehicle {e.vehicle!r} ({names[ENGINE]}, {names[SUPPLY]} as built)"
    else:
        source = (f"the cycle of vehicle {e.vehicle!r} ({names[ENGINE]}), the supply of "
                  f"vehicle {s.vehicle!r} ({names[SUPPLY]})")  # fmt: skip
    return JetData(e, s, source)


def jet_data(system) -> JetData | str:
    """The figure's data for a trim on ``system`` (a ``CoSimSystem``) as it is now: the
    records of its FMUs (read once per system), checked against the engine's efficiencies
    as set; or the reason the figure is refused (module doc)."""
    got = _RECORDS.get(system)
    if got is None:
        got = _RECORDS[system] = _records(system)
    if isinstance(got, str):
        return got
    d = got.engine.design
    for name, want in (("eta_c", d.eta_c), ("eta_t", d.eta_t)):
        try:
            value = system.get(f"{ENGINE}.{name}")
        except Exception as exc:  # noqa: BLE001 - the engine has no such parameter
            return f"cannot read {ENGINE}.{name}: {exc}; {REMEDY}"
        if value != want:  # (the engine FMU compares so: any difference re-calibrates)
            return (
                f"{ENGINE}.{name} = {value!r} differs from the {got.engine.vehicle!r} "
                f"record's {want!r} (a --set or a study's sample: the engine re-calibrates "
                f"its cycle, which the figure would have to repeat); {REMEDY}"
            )
    return got


def secondary_jet(
    data: JetData, ms_kg_s: float, spool: float, bleed_fraction: float, V_m_s: float, h_m: float
) -> dict[str, float] | str:
    """One engine's secondary jet (module doc) from ``data`` (:func:`jet_data`):
    ``{"thrust_N", "exit_velocity_m_s", "supply_pressure_Pa", "supply_temperature_K"}``,
    or why it is not given (a str): an input is not a finite number, the engine's
    operating point cannot be computed from the record's cycle, or what it gives is not a
    finite figure (nothing is guessed)."""
    import numpy as np

    from ..core.propulsion.cycle import cycle_for  # (the cycle tables: only for the figure)

    vals = {"ms": ms_kg_s, "spool": spool, "bleed_fraction": bleed_fraction, "V": V_m_s, "h": h_m}
    bad = [k for k, x in vals.items() if not isinstance(x, (int, float)) or not math.isfinite(x)]
    if bad:
        return f"the trim gives no finite {', '.join(bad)} for it"
    design = data.engine.design
    try:
        with np.errstate(all="raise"):  # (an overflow is a refusal, not a warning)
            atm = isa(h_m)
            pt = cycle_for(design).point(spool, atm.T_K, atm.p_Pa, V_m_s, bleed_fraction)
            ps = data.supply.supply_pressure_factor * pt.pt5_Pa
            Tt = pt.Tt3_K if bleed_fraction > 0.0 else data.supply.tank_temperature_K
            F = secondary_jet_thrust_N(ms_kg_s, Tt, ps, atm.p_Pa, cp=design.cp_air,
                                       gamma=design.gamma_air)  # fmt: skip
    except (ValueError, ArithmeticError) as exc:  # (FloatingPointError is one)
        return (f"the engine's operating point from the {data.engine.vehicle!r} record's cycle "
                f"cannot be computed there ({exc})")  # fmt: skip
    if not math.isfinite(F) or F < 0.0:
        return f"the {data.engine.vehicle!r} record's data give {F!r} N, not a figure"
    return {
        "thrust_N": F,
        "exit_velocity_m_s": F / ms_kg_s if ms_kg_s > 0.0 else 0.0,
        "supply_pressure_Pa": ps,
        "supply_temperature_K": Tt,
    }
