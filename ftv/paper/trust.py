"""The report's case study by thrust-vectoring convention (issue 11 section 4): what the
co-flow nozzle turns - the jet (gross thrust; ram drag along the flight path: the nozzle
FMU's default) or the net thrust (seed eq. 5 as the seed applies it) - side by side, which
one reproduces the seed and why, and the size of the neglected secondary-jet momentum.

``convention_lines(case_rows)`` returns markdown lines for ``ftv.paper.report``; the numbers are
the case-study trims of the SSP variants (``case_rows``: variant -> row of the case table).
"""

from __future__ import annotations

import math

from ..core.environment.atmosphere import isa
from ..core.propulsion.bleed import ExternalAirSupply
from ..core.propulsion.engine import MicroJet
from ..core.propulsion.nozzle import secondary_jet_thrust_N
from ..core.vehicle import load_vehicle

#: (convention, external-air variant, engine-bleed variant)
PAIRS = (
    ("net (seed eq. 5)", "external-air-net-thrust", "net-thrust"),
    ("gross (the jet)", "external-air", "default"),
)


def _f(x, spec: str) -> str:
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def secondary_jet_momentum_N(row: dict, V_m_s: float, h_m: float) -> float | None:
    """Momentum flux (N) of one engine's secondary flow expanded from the co-flow slot's
    supply pressure (the primary nozzle's total pressure times the supply-pressure factor)
    to ambient at the free-stream total temperature - what the model leaves out."""
    if not row or not row.get("feasible") or row.get("throttle") is None:
        return None
    v = load_vehicle()
    jet, ext = MicroJet.from_vehicle(v), ExternalAirSupply.from_vehicle(v)
    atm = isa(h_m)
    N = jet.N_cmd(row["throttle"])
    p = jet.cycle.point(N, atm.T_K, atm.p_Pa, V_m_s)
    ps = ext.supply_pressure_Pa(atm.T_K, atm.p_Pa, V_m_s, N)
    return secondary_jet_thrust_N(row["ms_per_engine"], p.Tt2_K, ps, atm.p_Pa)


def convention_lines(case_rows: dict[str, dict], V_m_s: float, h_m: float) -> list[str]:
    rows = [(c, case_rows.get(e), case_rows.get(b)) for c, e, b in PAIRS]
    if not any(r[1] for r in rows):
        return []
    L = ["### What the nozzle turns: the jet (gross thrust) or the net thrust", ""]
    L.append(
        "The Coanda surface turns the **jet**: its momentum, the gross thrust G = T + D (net "
        "thrust plus ram drag D = compressor air flow x V), while the ram drag acts along "
        "the flight path. The seed applies its eq. (5) to the net thrust T, which turns the "
        "ram drag with the jet. Both conventions are in the nozzle FMU (`thrust_turned` = "
        "`gross`, the default for new studies, or `net`: `--set nozzle.thrust_turned=net`, "
        "variants `net-thrust` and `external-air-net-thrust`). Same vehicle data, same Cm0 "
        "offset:"
    )
    L.append("")
    L.append(
        "| convention | air supply | variant | \\|αT\\| [deg] | ms/mp [%] | throttle | "
        "T per engine [N] | thrust factor | bleed fraction [%] |"
    )
    L.append("|---|---|---|---|---|---|---|---|---|")
    for conv, e, b in rows:
        for supply, r in (("external", e), ("engine bleed", b)):
            if not r:
                continue
            variant = r["variant"]
            ok = r.get("feasible")
            L.append(
                f"| {conv} | {supply} | `{variant}` | "
                f"{_f(r['alpha_T_abs'], '.3f') if ok else 'not trimmable'} | "
                f"{_f(r['ms_ratio'], '.3f')} | {_f(r['throttle'], '.4f')} | "
                f"{_f(r['thrust_per_engine'], '.2f')} | {_f(r['thrust_factor'], '.4f')} | "
                f"{_f(r['bleed_fraction'], '.2f')} |"
            )
    L.append("")
    net_e, gross_e = rows[0][1], rows[1][1]
    if net_e and gross_e and net_e.get("feasible") and gross_e.get("feasible"):
        L.append(
            f"**The net-thrust convention reproduces the seed** ({_f(net_e['alpha_T_abs'], '.2f')} "
            f"deg at {_f(net_e['ms_ratio'], '.2f')} %), because the one calibrated term, the "
            "Cm0 offset, was tuned under it to the seed's 13.81 deg (`python -m "
            "ftv.calibration` gives the offset per convention). Turning the jet, whose "
            "momentum is larger than the net thrust by the ram drag, the same pitching "
            f"moment needs only {_f(gross_e['alpha_T_abs'], '.2f')} deg and "
            f"{_f(gross_e['ms_ratio'], '.2f')} % of the primary flow. With Cm0 calibrated "
            "under the gross convention instead, the 13.81 deg would return, with a "
            "different Cm0 - which of the two the seed's vehicle has cannot be told from the "
            "seed; the gross convention is the physical one."
        )
        L.append("")
    pairs = [(secondary_jet_momentum_N(r, V_m_s, h_m), r) for _, *rs in rows for r in rs]
    ms_e = [m for m, _ in pairs if m is not None]
    pct = [100 * m / r["thrust_per_engine"] for m, r in pairs if m is not None]
    if ms_e:
        L.append(
            "**Neglected: the secondary jet's own momentum.** The co-flow air leaves the slot "
            "at the supply pressure and merges with the turned jet; its momentum is not "
            f"added. Expanded from the slot supply pressure to ambient it is "
            f"{min(ms_e):.1f}-{max(ms_e):.1f} N per engine at this case study (about "
            f"{min(pct):.0f}-{max(pct):.0f} % of the net thrust, "
            "along the jet), an upper bound of what the trims leave out: with it the "
            "throttle would be somewhat lower and the deflection a little smaller."
        )
        L.append("")
    return L
