"""The run plan of the report: which flight conditions are trimmed (:class:`Grids`, the
full study and the quick one for tests), on which SSP variants, and which check flights
are flown from which trim points (seed Figs. 5-8)."""

from __future__ import annotations

import sys
from dataclasses import dataclass

from ..ssp.system import VARIANTS

#: seed section VI: the case study's secondary flow, % of the primary flow of each engine
CASE_FLOW_PCT = 13.86
#: seed section V.C: pull-up pitch rate
PULLUP_Q_DEG_S = 2.0
#: seed section V.D / Table 4: the turn speed
TURN_SPEED_KMH = 216.0
#: the seed's trim assumptions (secondary air without engine change, eq. 5 on the net
#: thrust) and the bleed variant of the same convention; the case study also shows the
#: default convention (the nozzle turns the jet), ftv.paper.trust
TRIM_VARIANT = "external-air-net-thrust"
BLEED_VARIANT = "net-thrust"
FLIGHT_STEP_S = 0.01
FLIGHT_RECORD = [
    "airframe.p_N",
    "airframe.p_E",
    "airframe.h",
    "airframe.V",
    "airframe.alpha",
    "airframe.beta",
    "airframe.phi",
    "airframe.theta",
    "airframe.psi",
    "airframe.q",
]
#: the check flights start from the trim with this pitch-rate perturbation (deg/s), so that
#: they show the vehicle's dynamics (an exact trim would only show round-off growing)
FLIGHT_Q_KICK_DEG_S = 2.0
KMH = 1.0 / 3.6
#: the seed's check-flight figures as the text dump keeps them (tick labels only)
SEED_FIG_AXES = {
    "transition_first": "Fig. 5 (8 s): Xe 0 to 20 m, height 0 to 50 m (printed -50..0, NED)",
    "cruise_first": "Fig. 6 (15 s): Xe 0 to 1000 m, Ye or height -150 to 0 m",
    "pullup_432": "Fig. 7 (15 s, 432 km/h): Xe 0 to 1600 m, height 0 to 600 m (printed -600..0)",
    "turn_first": "Fig. 8 (15 s): axes 0 to 100, 0 to 6 and -100 to 50 (m)",
}
#: the SSP variant each table of the report is computed on, as its title names it
#: (Markdown: variant names as code); tables over several variants have a variant column
#: or say which column is which
TABLE_VARIANT = {
    "transition": f"`{TRIM_VARIANT}`",
    "climb_limits": f"`{TRIM_VARIANT}`",
    "cruise": f"`{TRIM_VARIANT}`",
    "pullup": f"`{TRIM_VARIANT}`",
    "turn_table4": f"`{TRIM_VARIANT}`",
    "check_flights": f"`{TRIM_VARIANT}`",
    "secondary_air_sizing": f"`{TRIM_VARIANT}`, and `{BLEED_VARIANT}` in the bleed columns",
    "pitch_authority": f"`{TRIM_VARIANT}` and `{BLEED_VARIANT}`, one column each",
}
VARIANT_TEXT = {name: v.summary for name, v in VARIANTS.items()}  # ftv/data/ctat/system.toml


class PaperError(RuntimeError):
    """The paper study cannot run (missing SSP, a foreign output folder, a broken step)."""


def log(msg: str) -> None:
    print(f"ftv paper: {msg}", file=sys.stderr, flush=True)


@dataclass(frozen=True)
class Grids:
    """The flight conditions of the study (SI speeds in km/h or m/s as named, angles deg)."""

    transition_V_m_s: tuple[float, ...]
    transition_gamma_deg: tuple[float, ...]
    climb_limit_V_m_s: tuple[float, ...]
    cruise_kmh: tuple[float, ...]
    pullup_kmh: tuple[float, ...]
    turn_bank_deg: tuple[float, ...]
    limit_iterations: int
    transition_flight_s: float
    flight_s: float
    case_variants: tuple[str, ...]


FULL = Grids(
    transition_V_m_s=(20.0, 25.0, 30.0, 40.0, 50.0, 60.0),
    transition_gamma_deg=(0.0, 10.0, 20.0, 30.0),
    climb_limit_V_m_s=(20.0, 30.0, 40.0, 50.0, 60.0),
    cruise_kmh=(144.0, 180.0, 216.0, 252.0, 288.0, 324.0, 360.0, 396.0, 432.0),
    pullup_kmh=(216.0, 288.0, 360.0, 432.0),
    turn_bank_deg=(10.0, 20.0, 30.0, 40.0, 50.0, 60.0),
    limit_iterations=10,
    transition_flight_s=8.0,
    flight_s=15.0,
    case_variants=(
        TRIM_VARIANT,
        BLEED_VARIANT,
        "external-air",
        "default",
        "tabulated-map-external-air",
    ),
)
QUICK = Grids(
    transition_V_m_s=(20.0, 40.0),
    transition_gamma_deg=(0.0, 20.0),
    climb_limit_V_m_s=(40.0,),
    cruise_kmh=(144.0, 288.0, 432.0),
    pullup_kmh=(288.0, 432.0),
    turn_bank_deg=(10.0, 30.0, 60.0),
    limit_iterations=4,
    transition_flight_s=1.0,
    flight_s=1.0,
    case_variants=(TRIM_VARIANT, BLEED_VARIANT, "external-air", "default"),
)


def flight_plan(ext: dict, case, g: Grids) -> list[tuple[str, str, object, float]]:
    """The seed's check runs: Figs. 5-8 (and the case-study cruise), as
    (slug, title, trim point, duration in s)."""
    tr = ext["transition"]
    climbing = [p for p in tr if p.inputs["gamma_deg"] > 0.0]
    first_tr = climbing[0] if climbing else tr[0]
    pull = [p for p in ext["pullup"] if abs(p.inputs["V_m_s"] / KMH - 432.0) < 1e-9]
    pull_pt = pull[0] if pull else ext["pullup"][-1]
    return [
        ("transition_first", f"Fig. 5-like: {first_tr.label}", first_tr, g.transition_flight_s),
        ("cruise_first", f"Fig. 6-like: {ext['cruise'][0].label}", ext["cruise"][0], g.flight_s),
        ("cruise_288", f"case study: {case.label}", case, g.flight_s),
        ("pullup_432", f"Fig. 7-like: {pull_pt.label}", pull_pt, g.flight_s),
        ("turn_first", f"Fig. 8-like: {ext['turn'][0].label}", ext["turn"][0], g.flight_s),
    ]
