"""The main job (``ftv paper --out report``): trim the seed's flight phases on the composed
FMU system, size the secondary air, fly the check runs and write ``report.md``.

What it reproduces of Saghafi & Banazadeh, AIAA 2006-4980 (the seed):

- section V: trim tables of take-off/transition (V, gamma), cruise (V), pull-up onset
  (V, cruise throttle, q = 2 deg/s) and the level turn at 216 km/h over bank angles
  (Table 4); Table 5's numbers did not survive the text dump, so the speed ranges are
  the ones its text implies (stated in the report);
- section VI: the 288 km/h case study (13.81 deg, 13.86 % of the primary flow), the
  co-flow map (Fig. 11) and the engine-bleed penalty (Fig. 12);
- Figs. 5-8: open-loop check flights from trim points (8 s transition, 15 s otherwise).

The trim tables use the seed's trim assumption - the secondary air does not change the
engine - i.e. the SSP variant ``external-air``; every point is trimmed again on the default
variant (engine compressor bleed) for the sizing table, to show what the bleed costs.

Output layout (``DIR``): ``report.md``, ``figures/*.png``, ``data/*.csv`` (header
``name [unit]``). Everything is written into a temporary directory inside ``DIR`` and moved
into place at the end, ``report.md`` last; an interrupted or failed run leaves ``DIR`` as
it was (no new ``report.md``, no half-written files presented as complete).
"""

from __future__ import annotations

import contextlib
import csv
import importlib.util
import math
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from .calibration import CASE_ALTITUDE_M, CASE_ANGLE_DEG, CASE_SPEED_M_S
from .core.vehicle import load_vehicle
from .master.errors import MasterError
from .master.system import CoSimSystem
from .trim import api
from .units import header_unit

REPO_ROOT = Path(__file__).resolve().parent.parent
#: the SSP that build_fmus.py packs (built by run_paper when it is asked for and missing)
BUILT_SSP = REPO_ROOT / "ssp" / "CTAT.ssp"
#: seed section VI: the case study's secondary flow, % of the primary flow of each engine
CASE_FLOW_PCT = 13.86
#: seed section V.C: pull-up pitch rate
PULLUP_Q_DEG_S = 2.0
#: seed section V.D / Table 4: the turn speed
TURN_SPEED_KMH = 216.0
#: the seed's trim assumptions (secondary air without engine change, eq. 5 on the net
#: thrust) and the bleed variant of the same convention; the case study also shows the
#: default convention (the nozzle turns the jet), ftv.paper_trust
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
_KMH = 1.0 / 3.6
#: the seed's check-flight figures as the text dump keeps them (tick labels only)
SEED_FIG_AXES = {
    "transition_first": "Fig. 5 (8 s): Xe 0 to 20 m, height 0 to 50 m (printed -50..0, NED)",
    "cruise_first": "Fig. 6 (15 s): Xe 0 to 1000 m, Ye or height -150 to 0 m",
    "pullup_432": "Fig. 7 (15 s, 432 km/h): Xe 0 to 1600 m, height 0 to 600 m (printed -600..0)",
    "turn_first": "Fig. 8 (15 s): axes 0 to 100, 0 to 6 and -100 to 50 (m)",
}
_SUBDIRS = ("figures", "data")
#: marks the directories and the report this module wrote (it only ever replaces those)
_MARKER = ".ftv-paper"
_REPORT_TAG = "<!-- written by ftv paper (ftv.paper.run_paper) -->"


class PaperError(RuntimeError):
    """The paper study cannot run (missing SSP that cannot be built, a broken step)."""


def _log(msg: str) -> None:
    print(f"ftv paper: {msg}", file=sys.stderr, flush=True)


# ----------------------------------------------------------------------------- settings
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


# ----------------------------------------------------------------------------- tables
@dataclass
class Col:
    """A table column: CSV name, report label, unit, number format (``s`` = text)."""

    key: str
    label: str
    unit: str
    fmt: str = ".3f"


@dataclass
class Table:
    """A report table and the CSV behind it. A cell is a number, text, bool or None
    (not available: an infeasible trim's outputs)."""

    slug: str
    title: str
    cols: list[Col]
    rows: list[list] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def add(self, values: dict) -> None:
        missing = [c.key for c in self.cols if c.key not in values]
        if missing:
            raise PaperError(f"table {self.slug}: row without {missing}")
        self.rows.append([values[c.key] for c in self.cols])

    def column(self, key: str) -> list:
        i = [c.key for c in self.cols].index(key)
        return [r[i] for r in self.rows]

    def write_csv(self, path: Path) -> Path:
        with open(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            # one syntax in every result file: text and flags without a unit, units as
            # pint writes them (ftv.units.header_unit), flags true/false
            w.writerow([c.key if c.unit == "-" else f"{c.key} [{header_unit(c.unit)}]"
                        for c in self.cols])  # fmt: skip
            for row in self.rows:
                w.writerow([_csv_cell(v) for v in row])
        return path

    def markdown(self) -> list[str]:
        head = "| " + " | ".join(f"{c.label} [{c.unit}]" for c in self.cols) + " |"
        sep = "|" + "|".join("---" for _ in self.cols) + "|"
        lines = [head, sep]
        for row in self.rows:
            cells = [_md_cell(v, c.fmt) for v, c in zip(row, self.cols, strict=True)]
            lines.append("| " + " | ".join(cells) + " |")
        return lines


def _csv_cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    return str(v)


def _md_cell(v, fmt: str) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "**no**"
    if isinstance(v, float | int) and fmt != "s":
        if isinstance(v, float) and not math.isfinite(v):
            return str(v)
        return format(v, fmt)
    return str(v).replace("|", "\\|").replace("\n", " ")


# ----------------------------------------------------------------------------- trims
@dataclass
class Point:
    """One trim of the study: its inputs, the solver's result and the JSON-ready report."""

    phase: str
    label: str
    inputs: dict
    res: object
    rep: dict
    extra: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return bool(self.rep["feasible"])

    def get(self, key: str, idx: int | None = None, scale: float = 1.0):
        """A reported value (None for an infeasible trim)."""
        if not self.ok:
            return None
        v = self.rep.get(key)
        if v is None:
            return None
        if idx is not None:
            v = v[idx]
        return float(v) * scale


def _trim(system, phase: str, V: float, gamma_deg=0.0, bank_deg=0.0, throttle=None) -> Point:
    kw = dict(
        V=V,
        h=CASE_ALTITUDE_M,
        gamma=math.radians(gamma_deg),
        bank=math.radians(bank_deg),
        pitch_rate=math.radians(PULLUP_Q_DEG_S),
    )
    if throttle is not None:
        kw["throttle"] = throttle
    res = api.trim_phase(system, phase, **kw)
    rep = api.report(res)
    kmh = V / _KMH
    label = {
        "transition": f"transition {V:g} m/s, gamma {gamma_deg:g} deg",
        "cruise": f"cruise {kmh:g} km/h",
        "pullup": f"pull-up {kmh:g} km/h",
        "turn": f"turn {kmh:g} km/h, bank {bank_deg:g} deg",
    }[phase]
    inputs = {"V_m_s": V, "gamma_deg": gamma_deg, "bank_deg": bank_deg, "throttle": throttle}
    return Point(phase, label, inputs, res, rep)


def _engine_extras(system, p: Point) -> None:
    """Bleed fraction of a feasible trim (the plant's reported outputs do not carry it)."""
    if not p.ok:
        return
    plant = api.plant_for(system)
    plant.evaluate(p.res.state, p.res.controls)
    p.extra["bleed_fraction"] = [
        system.get("bleed_penalty.bleed_fraction_L"),
        system.get("bleed_penalty.bleed_fraction_R"),
    ]


def _nozzle_moment(system, p: Point) -> float | None:
    """Pitching moment M_y of the two nozzles (N.m, body axes, positive nose-up) at a trim."""
    if not p.ok:
        return None
    api.plant_for(system).evaluate(p.res.state, p.res.controls)
    return system.get("nozzle.M_y")


def _authority(system, p: Point, n: int) -> dict | None:
    """Pitch authority at a trim's throttle and state: the nozzles' pitching moment and the
    thrust per engine as the (symmetric, nose-up) secondary flow goes from 0 to r_max."""
    if not p.ok:
        return None
    from .trim.solver import PlantError

    plant = api.plant_for(system)
    r_max = system.get("coflow_map.r_max")
    sign = -1.0 if p.res.controls["ms_pitch_L"] < 0.0 else 1.0
    out = {"r_pct": [], "M": [], "T": [], "need": None}
    for i in range(n + 1):
        r = r_max * i / n
        c = dict(p.res.controls)
        c.update(ms_pitch_L=sign * r, ms_pitch_R=sign * r, ms_yaw=0.0)
        try:
            res = plant.evaluate(p.res.state, c)
            M, T = system.get("nozzle.M_y"), res.outputs["thrust_L_N"]
        except PlantError:  # e.g. more bleed than the engine cycle covers
            M = T = None
        out["r_pct"].append(100.0 * r)
        out["M"].append(M)
        out["T"].append(T)
    out["need"] = (p.get("secondary_flow_pct", 0), _nozzle_moment(system, p))
    out["throttle"] = p.get("throttle", 0)
    return out


def _trim_phases(system, g: Grids, tag: str) -> dict[str, list[Point]]:
    """Every trim point of the study on one system."""
    t0 = time.perf_counter()
    pts: dict[str, list[Point]] = {k: [] for k in ("transition", "cruise", "pullup", "turn")}
    for V in g.transition_V_m_s:
        for gam in g.transition_gamma_deg:
            pts["transition"].append(_trim(system, "transition", V, gamma_deg=gam))
    cruise_at = {}
    for kmh in g.cruise_kmh:
        p = _trim(system, "cruise", kmh * _KMH)
        pts["cruise"].append(p)
        cruise_at[kmh] = p
    for kmh in g.pullup_kmh:
        cp = cruise_at.get(kmh)
        thr = cp.rep["throttle"][0] if cp is not None and cp.ok else None
        if cp is not None and not cp.ok:  # the seed's pull-up needs the cruise thrust
            p = _trim(system, "pullup", kmh * _KMH)  # reports the failed cruise trim
        else:
            p = _trim(system, "pullup", kmh * _KMH, throttle=thr)
        p.inputs["throttle"] = p.rep["throttle"][0] if p.ok else thr
        pts["pullup"].append(p)
    for bank in g.turn_bank_deg:
        pts["turn"].append(_trim(system, "turn", TURN_SPEED_KMH * _KMH, bank_deg=bank))
    n = sum(len(v) for v in pts.values())
    _log(f"{tag}: {n} trim points in {time.perf_counter() - t0:.1f} s")
    return pts


def _bisect_limit(trim_at, lo: float, hi: float, p_lo: Point, p_hi: Point, iters: int):
    """Largest feasible value in [lo, hi] (feasible at lo, not at hi) by bisection."""
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        p = trim_at(mid)
        if p.ok:
            lo, p_lo = mid, p
        else:
            hi, p_hi = mid, p
    return lo, hi, p_lo, p_hi


def _climb_limits(system, g: Grids) -> list[dict]:
    """Per speed: the steepest trimmable climb and the vertical climb (gamma = 90 deg)."""
    out = []
    for V in g.climb_limit_V_m_s:
        vert = _trim(system, "transition", V, gamma_deg=90.0)
        level = _trim(system, "transition", V, gamma_deg=0.0)
        row = {"V": V, "vertical": vert, "level": level}
        if level.ok and not vert.ok:
            lo, hi, p_lo, p_hi = _bisect_limit(
                lambda gam, V=V: _trim(system, "transition", V, gamma_deg=gam),
                0.0,
                90.0,
                level,
                vert,
                g.limit_iterations,
            )
            row.update(gamma_ok=lo, gamma_bad=hi, p_ok=p_lo, p_bad=p_hi)
        out.append(row)
    return out


def _bank_limit(system, turn: list[Point], g: Grids) -> dict | None:
    """The steepest trimmable bank at the turn speed (between the table's points)."""
    ok = [p for p in turn if p.ok]
    if not ok:
        return None
    top = max(p.inputs["bank_deg"] for p in ok)
    bad = [p for p in turn if not p.ok and p.inputs["bank_deg"] > top]
    p_lo = max(ok, key=lambda p: p.inputs["bank_deg"])
    V = TURN_SPEED_KMH * _KMH
    if bad:
        p_hi = min(bad, key=lambda p: p.inputs["bank_deg"])
    else:
        p_hi = _trim(system, "turn", V, bank_deg=85.0)
        if p_hi.ok:
            return {"bank_ok": 85.0, "bank_bad": None, "p_ok": p_hi, "p_bad": None}
    lo, hi, p_lo, p_hi = _bisect_limit(
        lambda b: _trim(system, "turn", V, bank_deg=b),
        p_lo.inputs["bank_deg"],
        p_hi.inputs["bank_deg"],
        p_lo,
        p_hi,
        g.limit_iterations,
    )
    return {"bank_ok": lo, "bank_bad": hi, "p_ok": p_lo, "p_bad": p_hi}


# ----------------------------------------------------------------------------- tables
def _limit_text(p: Point) -> str:
    return "" if p.ok else f"{p.rep['limiting']}: {p.rep['message']}"


def _deg_abs(x):
    return None if x is None else abs(x)


def _transition_table(pts: list[Point]) -> Table:
    t = Table(
        "transition",
        "Take-off / transition: wings-level climb at airspeed V and flight-path angle gamma",
        [
            Col("V", "V", "m/s", ".1f"),
            Col("gamma", "γ", "deg", ".1f"),
            Col("feasible", "feasible", "-", "s"),
            Col("alpha", "α", "deg", ".3f"),
            Col("theta", "θ", "deg", ".3f"),
            Col("thrust_per_engine", "T per engine", "N", ".2f"),
            Col("throttle", "throttle", "1", ".4f"),
            Col("alpha_T", "αT", "deg", ".3f"),
            Col("ms_ratio", "ms/mp", "%", ".3f"),
            Col("ms_per_engine", "ms per engine", "kg/s", ".5f"),
            Col("to_stall", "α_stall − α", "deg", ".2f"),
            Col("limiting", "limiting", "-", "s"),
        ],
    )
    from .core.aero.model import AeroModel  # issue 11 sec. 6: how close each point is to stall

    a_stall = math.degrees(AeroModel.from_vehicle().alpha_stall)
    t.notes.append(
        f"α_stall = {a_stall:.2f} deg: the stall angle of DATCOM 4.1.3.4's low-aspect-ratio "
        "method where the trims stop (`limiting: stall`), see 'Stall' below."
    )
    for p in pts:
        t.add(
            dict(
                to_stall=None if p.get("alpha_deg") is None else a_stall - p.get("alpha_deg"),
                V=p.inputs["V_m_s"],
                gamma=p.inputs["gamma_deg"],
                feasible=p.ok,
                alpha=p.get("alpha_deg"),
                theta=p.get("theta_deg"),
                thrust_per_engine=p.get("thrust_N", 0),
                throttle=p.get("throttle", 0),
                alpha_T=p.get("tv_pitch_left_deg"),
                ms_ratio=p.get("secondary_flow_pct", 0),
                ms_per_engine=p.get("secondary_flow_kg_s", 0),
                limiting=_limit_text(p),
            )
        )
    return t


def _climb_table(rows: list[dict], tw: float) -> Table:
    t = Table(
        "climb_limits",
        "Transition: the steepest trimmable climb per speed, and the vertical climb",
        [
            Col("V", "V", "m/s", ".1f"),
            Col("gamma_max", "largest trimmable γ", "deg", ".2f"),
            Col("gamma_first_infeasible", "first untrimmable γ", "deg", ".2f"),
            Col("alpha_at_gamma_max", "α at γ max", "deg", ".3f"),
            Col("throttle_at_gamma_max", "throttle at γ max", "1", ".4f"),
            Col("limiting_beyond", "limiting beyond γ max", "-", "s"),
            Col("vertical_feasible", "vertical climb (γ = 90 deg) trimmable", "-", "s"),
            Col("vertical_limiting", "vertical climb: limiting", "-", "s"),
        ],
    )
    for r in rows:
        has = "gamma_ok" in r
        t.add(
            dict(
                V=r["V"],
                gamma_max=r["gamma_ok"] if has else None,
                gamma_first_infeasible=r["gamma_bad"] if has else None,
                alpha_at_gamma_max=r["p_ok"].get("alpha_deg") if has else None,
                throttle_at_gamma_max=r["p_ok"].get("throttle", 0) if has else None,
                limiting_beyond=_limit_text(r["p_bad"]) if has else "",
                vertical_feasible=r["vertical"].ok,
                vertical_limiting=_limit_text(r["vertical"]),
            )
        )
    t.notes.append(
        f"Thrust-to-weight ratio at full throttle, sea-level static: T/W = {tw:.3f} < 1, "
        "so a vertical climb or hover cannot be trimmed (the trim reports the throttle at "
        "its limit); the steepest climb is bounded by the throttle."
    )
    return t


def _cruise_table(pts: list[Point]) -> Table:
    t = Table(
        "cruise",
        "Cruise: level, wings-level flight at airspeed V",
        [
            Col("V_kmh", "V", "km/h", ".0f"),
            Col("V", "V", "m/s", ".2f"),
            Col("Mach", "Mach", "1", ".4f"),
            Col("feasible", "feasible", "-", "s"),
            Col("alpha", "α", "deg", ".3f"),
            Col("thrust_per_engine", "T per engine", "N", ".2f"),
            Col("throttle", "throttle", "1", ".4f"),
            Col("alpha_T", "αT", "deg", ".3f"),
            Col("ms_ratio", "ms/mp", "%", ".3f"),
            Col("ms_per_engine", "ms per engine", "kg/s", ".5f"),
            Col("fuel_flow", "fuel flow (both)", "g/min", ".1f"),
            Col("limiting", "limiting", "-", "s"),
        ],
    )
    for p in pts:
        V = p.inputs["V_m_s"]
        t.add(
            dict(
                V_kmh=V / _KMH,
                V=V,
                Mach=p.res.outputs.get("Mach") if p.ok else None,
                feasible=p.ok,
                alpha=p.get("alpha_deg"),
                thrust_per_engine=p.get("thrust_N", 0),
                throttle=p.get("throttle", 0),
                alpha_T=p.get("tv_pitch_left_deg"),
                ms_ratio=p.get("secondary_flow_pct", 0),
                ms_per_engine=p.get("secondary_flow_kg_s", 0),
                fuel_flow=p.get("fuel_flow_kg_s", scale=6e4),
                limiting=_limit_text(p),
            )
        )
    return t


def _pullup_table(pts: list[Point]) -> Table:
    t = Table(
        "pullup",
        f"Pull-up onset: gamma = 0, q = {PULLUP_Q_DEG_S:g} deg/s, throttle of the cruise trim",
        [
            Col("V_kmh", "V", "km/h", ".0f"),
            Col("throttle", "throttle (cruise)", "1", ".4f"),
            Col("feasible", "feasible", "-", "s"),
            Col("alpha", "α", "deg", ".3f"),
            Col("alpha_T", "αT", "deg", ".3f"),
            Col("q", "q", "deg/s", ".2f"),
            Col("radius", "pull-up radius", "m", ".1f"),
            Col("radius_closed_form", "V/q", "m", ".1f"),
            Col("V_dot", "along-path dV/dt", "m/s2", ".4f"),
            Col("ms_ratio", "ms/mp", "%", ".3f"),
            Col("ms_per_engine", "ms per engine", "kg/s", ".5f"),
            Col("limiting", "limiting", "-", "s"),
        ],
    )
    for p in pts:
        V = p.inputs["V_m_s"]
        thr = p.inputs.get("throttle")
        t.add(
            dict(
                V_kmh=V / _KMH,
                throttle=thr,
                feasible=p.ok,
                alpha=p.get("alpha_deg"),
                alpha_T=p.get("tv_pitch_left_deg"),
                q=PULLUP_Q_DEG_S,
                radius=p.get("radius_m"),
                radius_closed_form=V / math.radians(PULLUP_Q_DEG_S),
                V_dot=p.get("V_dot_m_s2"),
                ms_ratio=p.get("secondary_flow_pct", 0),
                ms_per_engine=p.get("secondary_flow_kg_s", 0),
                limiting=_limit_text(p),
            )
        )
    t.notes.append(
        "The thrust is held at the cruise trim's (seed), so the pull-up onset is not in "
        "equilibrium along the path: dV/dt is what the unchanged thrust leaves."
    )
    return t


def _turn_table(pts: list[Point], g0: float) -> Table:
    t = Table(
        "turn_table4",
        f"Table 4: level coordinated turn at {TURN_SPEED_KMH:g} km/h over bank angles",
        [
            Col("V", "V", "m/s", ".2f"),
            Col("bank", "bank μ (input)", "deg", ".1f"),
            Col("phi", "Euler φ", "deg", ".4f"),
            Col("feasible", "feasible", "-", "s"),
            Col("radius", "radius", "m", ".2f"),
            Col("radius_closed_form", "V²/(g tan μ)", "m", ".2f"),
            Col("radius_rel_diff", "radius/closed form − 1", "1", ".2e"),
            Col("alpha_T_L", "αT left", "deg", ".3f"),
            Col("alpha_T_R", "αT right", "deg", ".3f"),
            Col("beta_T", "βT (yaw)", "deg", ".4f"),
            Col("alpha", "α", "deg", ".3f"),
            Col("beta", "β", "deg", ".5f"),
            Col("turn_rate", "turn rate", "deg/s", ".4f"),
            Col("thrust_per_engine", "T per engine", "N", ".2f"),
            Col("throttle", "throttle", "1", ".4f"),
            Col("ms_ratio_L", "ms/mp left", "%", ".3f"),
            Col("ms_ratio_R", "ms/mp right", "%", ".3f"),
            Col("limiting", "limiting", "-", "s"),
        ],
    )
    for p in pts:
        V = p.inputs["V_m_s"]
        bank = p.inputs["bank_deg"]
        closed = V * V / (g0 * math.tan(math.radians(bank)))
        R = p.get("radius_m")
        t.add(
            dict(
                V=V,
                bank=bank,
                phi=p.get("phi_deg"),
                feasible=p.ok,
                radius=R,
                radius_closed_form=closed,
                radius_rel_diff=None if R is None else R / closed - 1.0,
                alpha_T_L=p.get("tv_pitch_left_deg"),
                alpha_T_R=p.get("tv_pitch_right_deg"),
                beta_T=p.get("tv_yaw_deg"),
                alpha=p.get("alpha_deg"),
                beta=p.get("beta_deg"),
                turn_rate=p.get("turn_rate_deg_s"),
                thrust_per_engine=p.get("thrust_N", 0),
                throttle=p.get("throttle", 0),
                ms_ratio_L=p.get("secondary_flow_pct", 0),
                ms_ratio_R=p.get("secondary_flow_pct", 1),
                limiting=_limit_text(p),
            )
        )
    t.notes.append(
        "μ is the bank of the lift vector about the velocity (wind-axis bank, the trim's "
        "input); with no wind-axis side force a level turn has tan μ = V ψ̇ / g exactly, so "
        "the closed form uses μ. The Euler bank φ differs from μ by the sideslip and "
        f"angle-of-attack coupling. g = {g0:g} m/s2."
    )
    t.notes.append(
        "The thrust vectors of the two engines differ (αT left ≠ right): the differential "
        "pitch deflection gives the rolling moment, the common yaw deflection βT the yawing "
        "moment that hold the coordinated turn."
    )
    return t


def _sizing_table(ext: dict[str, list[Point]], bleed: dict[str, list[Point]]) -> Table:
    t = Table(
        "secondary_air_sizing",
        "Secondary-air sizing at every trim point",
        [
            Col("point", "trim point", "-", "s"),
            Col("feasible_external", "trimmable, external air", "-", "s"),
            Col("ms_L", "ms left", "kg/s", ".5f"),
            Col("ms_R", "ms right", "kg/s", ".5f"),
            Col("ms_ratio_L", "ms/mp left", "%", ".3f"),
            Col("ms_ratio_R", "ms/mp right", "%", ".3f"),
            Col("supply_power", "external supply power (both)", "W", ".0f"),
            Col("fuel_external", "fuel flow, external air", "g/min", ".1f"),
            Col("feasible_bleed", "trimmable, engine bleed", "-", "s"),
            Col("throttle_external", "throttle, external air", "1", ".4f"),
            Col("throttle_bleed", "throttle, engine bleed", "1", ".4f"),
            Col("bleed_fraction", "bleed fraction (left)", "%", ".3f"),
            Col("thrust_factor", "thrust factor (left)", "1", ".4f"),
            Col("fuel_bleed", "fuel flow, engine bleed", "g/min", ".1f"),
            Col("fuel_increase", "fuel increase by bleeding", "%", ".2f"),
            Col("limiting_bleed", "limiting, engine bleed", "-", "s"),
        ],
    )
    for phase in ("transition", "cruise", "pullup", "turn"):
        for pe, pb in zip(ext[phase], bleed[phase], strict=True):
            fe = pe.get("fuel_flow_kg_s", scale=6e4)
            fb = pb.get("fuel_flow_kg_s", scale=6e4)
            bf = pb.extra.get("bleed_fraction")
            t.add(
                dict(
                    point=pe.label,
                    feasible_external=pe.ok,
                    ms_L=pe.get("secondary_flow_kg_s", 0),
                    ms_R=pe.get("secondary_flow_kg_s", 1),
                    ms_ratio_L=pe.get("secondary_flow_pct", 0),
                    ms_ratio_R=pe.get("secondary_flow_pct", 1),
                    supply_power=pe.get("supply_power_W"),
                    fuel_external=fe,
                    feasible_bleed=pb.ok,
                    throttle_external=pe.get("throttle", 0),
                    throttle_bleed=pb.get("throttle", 0),
                    bleed_fraction=None if bf is None else 100.0 * bf[0],
                    thrust_factor=pb.get("thrust_factor", 0),
                    fuel_bleed=fb,
                    fuel_increase=None if fe is None or fb is None else 100.0 * (fb / fe - 1.0),
                    limiting_bleed=_limit_text(pb),
                )
            )
    t.notes.append(
        "External air (tank or electric compressor; the seed's trim assumption): the engine "
        "is unchanged and the supply needs the shaft power shown (isentropic compressor from "
        "free-stream total conditions to the primary nozzle's total pressure, "
        "ftv.core.propulsion.bleed.ExternalAirSupply). Engine bleed (default variant): the same "
        "point trimmed again with the secondary air bled at the compressor exit at constant "
        "turbine entry temperature; the throttle rises to make up the thrust factor."
    )
    return t


def _authority_table(auth: dict) -> Table:
    t = Table(
        "pitch_authority",
        f"Pitch authority at the {CASE_SPEED_M_S / _KMH:g} km/h cruise trim: nozzle pitching "
        "moment vs secondary flow, each variant at its trim throttle",
        [
            Col("ms_ratio", "ms/mp", "%", ".2f"),
            Col("M_external", "M_y, external air", "N.m", ".2f"),
            Col("T_external", "T per engine, external air", "N", ".2f"),
            Col("M_bleed", "M_y, engine bleed", "N.m", ".2f"),
            Col("T_bleed", "T per engine, engine bleed", "N", ".2f"),
        ],
    )
    a_e, a_b = auth.get(TRIM_VARIANT), auth.get(BLEED_VARIANT)
    if not a_e or not a_b:
        return t
    for i, r in enumerate(a_e["r_pct"]):
        t.add(dict(ms_ratio=r, M_external=a_e["M"][i], T_external=a_e["T"][i],
                   M_bleed=a_b["M"][i], T_bleed=a_b["T"][i]))  # fmt: skip
    t.notes.append(
        "M_y is the pitching moment of both nozzles about the C.G. (body axes, positive "
        "nose-up), evaluated on the composed system at the trim's state and throttle with a "
        "symmetric nose-up secondary flow; — where a component rejects the point."
    )
    return t


# ----------------------------------------------------------------------------- case study
def _case_row(variant: str, p: Point, system) -> dict:
    mp = p.get("primary_flow_kg_s", 0)
    return dict(
        variant=variant,
        feasible=p.ok,
        alpha_T_abs=_deg_abs(p.get("tv_pitch_left_deg")),
        alpha_T_seed=CASE_ANGLE_DEG,
        ms_ratio=p.get("secondary_flow_pct", 0),
        ms_ratio_seed=CASE_FLOW_PCT,
        ms_per_engine=p.get("secondary_flow_kg_s", 0),
        mp_per_engine=mp,
        alpha=p.get("alpha_deg"),
        thrust_per_engine=p.get("thrust_N", 0),
        throttle=p.get("throttle", 0),
        thrust_factor=p.get("thrust_factor", 0),
        bleed_fraction=(
            None if "bleed_fraction" not in p.extra else 100.0 * p.extra["bleed_fraction"][0]
        ),
        fuel_flow=p.get("fuel_flow_kg_s", scale=6e4),
        EGT=p.res.outputs.get("EGT_L_K") if p.ok else None,
        supply_power=p.get("supply_power_W"),
        limiting=_limit_text(p),
    )


def _case_table() -> Table:
    return Table(
        "case_study",
        f"Case study: cruise at {CASE_SPEED_M_S / _KMH:g} km/h (seed section VI)",
        [
            Col("variant", "SSP variant", "-", "s"),
            Col("feasible", "feasible", "-", "s"),
            Col("alpha_T_abs", "|αT|", "deg", ".3f"),
            Col("alpha_T_seed", "|αT| seed", "deg", ".2f"),
            Col("ms_ratio", "ms/mp", "%", ".3f"),
            Col("ms_ratio_seed", "ms/mp seed", "%", ".2f"),
            Col("ms_per_engine", "ms per engine", "kg/s", ".5f"),
            Col("mp_per_engine", "mp per engine", "kg/s", ".4f"),
            Col("alpha", "α", "deg", ".3f"),
            Col("thrust_per_engine", "T per engine", "N", ".2f"),
            Col("throttle", "throttle", "1", ".4f"),
            Col("thrust_factor", "thrust factor", "1", ".4f"),
            Col("bleed_fraction", "bleed fraction", "%", ".3f"),
            Col("fuel_flow", "fuel flow (both)", "g/min", ".1f"),
            Col("EGT", "EGT", "K", ".1f"),
            Col("supply_power", "external supply power (both)", "W", ".0f"),
            Col("limiting", "limiting", "-", "s"),
        ],
    )


_VARIANT_TEXT = {
    "default": "quadratic co-flow map, engine compressor bleed, nozzle turns the jet",
    "external-air": "quadratic co-flow map, external air supply, nozzle turns the jet",
    "net-thrust": "quadratic co-flow map, engine compressor bleed, seed eq. 5 on the net thrust",
    "external-air-net-thrust": (
        "quadratic co-flow map, external air supply, seed eq. 5 on the net thrust "
        "(the seed's trim assumptions)"
    ),
    "tabulated-map": "tabulated co-flow map, engine compressor bleed",
    "tabulated-map-external-air": "tabulated co-flow map, external air supply",
}


# ----------------------------------------------------------------------------- flights
@dataclass
class Flight:
    slug: str
    title: str
    point: Point
    duration_s: float
    t: list[float] = field(default_factory=list)
    data: dict[str, list[float]] = field(default_factory=dict)
    stopped: str = ""
    wall_s: float = 0.0


def _read_rows(path: Path) -> list[list[float]]:
    with open(path, encoding="utf-8") as fh:
        r = csv.reader(fh)
        next(r, None)
        return [[float(x) for x in row] for row in r if row]


#: the check flights start from the trim with this pitch-rate perturbation (deg/s), so that
#: they show the vehicle's dynamics (an exact trim would only show round-off growing)
FLIGHT_Q_KICK_DEG_S = 2.0


def _perturbed(res):
    """The trim result with the initial pitch rate raised by FLIGHT_Q_KICK_DEG_S."""
    import dataclasses

    from .core.models.rigid_body import STATE_NAMES

    state = list(res.state)
    state[STATE_NAMES.index("q")] += math.radians(FLIGHT_Q_KICK_DEG_S)
    return dataclasses.replace(res, state=state)


def _fly(system, f: Flight, work: Path) -> None:
    raw = work / f"{f.slug}.raw.csv"
    t0 = time.perf_counter()
    try:
        out = api.check_flight(
            system, _perturbed(f.point.res), f.duration_s, FLIGHT_STEP_S, out=raw,
            record=FLIGHT_RECORD,
        )  # fmt: skip
        rows = out["rows"]
    except MasterError as exc:  # the vehicle left what a component accepts: keep the rows
        partial = raw.with_name(raw.name + ".partial")
        rows = _read_rows(partial) if partial.is_file() else []
        f.stopped = str(exc)
    f.wall_s = time.perf_counter() - t0
    for p in work.glob(f"{f.slug}.raw.csv*"):
        p.unlink()
    f.t = [r[0] for r in rows]
    for i, key in enumerate(FLIGHT_RECORD):
        f.data[key.split(".", 1)[1]] = [r[i + 1] for r in rows]


def _flight_csv(f: Flight, path: Path) -> Path:
    deg = math.degrees
    cols = [
        ("time", "s", None, None),
        ("north", "m", "p_N", None),
        ("east", "m", "p_E", None),
        ("height", "m", "h", None),
        ("V", "m/s", "V", None),
        ("alpha", "deg", "alpha", deg),
        ("beta", "deg", "beta", deg),
        ("phi", "deg", "phi", deg),
        ("theta", "deg", "theta", deg),
        ("psi", "deg", "psi", deg),
        ("q", "deg/s", "q", deg),
    ]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow([f"{n} [{u}]" for n, u, _, _ in cols])
        for k, t in enumerate(f.t):
            row = []
            for _, _, src, conv in cols:
                v = t if src is None else f.data[src][k]
                row.append(repr(conv(v) if conv else v))
            w.writerow(row)
    return path


def _flight_table(flights: list[Flight]) -> Table:
    t = Table(
        "check_flights",
        "Check flights: open-loop from the trim point (start and end values)",
        [
            Col("flight", "flight", "-", "s"),
            Col("duration", "flown", "s", ".2f"),
            Col("V0", "V(0)", "m/s", ".3f"),
            Col("V1", "V(end)", "m/s", ".3f"),
            Col("alpha0", "α(0)", "deg", ".3f"),
            Col("alpha1", "α(end)", "deg", ".3f"),
            Col("theta0", "θ(0)", "deg", ".3f"),
            Col("theta1", "θ(end)", "deg", ".3f"),
            Col("phi0", "φ(0)", "deg", ".3f"),
            Col("phi1", "φ(end)", "deg", ".3f"),
            Col("north_end", "north at end", "m", ".1f"),
            Col("east_end", "east at end", "m", ".1f"),
            Col("dh", "height change", "m", ".2f"),
            Col("dh_trim", "trimmed climb V sin γ · t", "m", ".2f"),
            Col("turn_rate_flown", "mean turn rate flown", "deg/s", ".4f"),
            Col("turn_rate_trim", "trim turn rate", "deg/s", ".4f"),
            Col("stopped", "stopped early", "-", "s"),
            Col("seed_axes", "seed figure's axis ranges (tick labels in the dump)", "-", "s"),
        ],
    )
    for f in flights:
        d = f.data
        if not f.t:
            blank = {c.key: None for c in t.cols}
            blank.update(flight=f.title, stopped=f.stopped, seed_axes=SEED_FIG_AXES.get(f.slug, ""))
            t.add(blank)
            continue
        dur = f.t[-1] - f.t[0]
        psi = _unwrap(d["psi"])
        gam = math.radians(f.point.inputs.get("gamma_deg", 0.0))
        turn = f.point.phase == "turn"
        t.add(
            dict(
                flight=f.title,
                duration=dur,
                V0=d["V"][0],
                V1=d["V"][-1],
                alpha0=math.degrees(d["alpha"][0]),
                alpha1=math.degrees(d["alpha"][-1]),
                theta0=math.degrees(d["theta"][0]),
                theta1=math.degrees(d["theta"][-1]),
                phi0=math.degrees(d["phi"][0]),
                phi1=math.degrees(d["phi"][-1]),
                north_end=d["p_N"][-1] - d["p_N"][0],
                east_end=d["p_E"][-1] - d["p_E"][0],
                dh=d["h"][-1] - d["h"][0],
                dh_trim=f.point.inputs["V_m_s"] * math.sin(gam) * dur,
                turn_rate_flown=math.degrees((psi[-1] - psi[0]) / dur) if turn and dur else None,
                turn_rate_trim=f.point.get("turn_rate_deg_s") if turn else None,
                stopped=f.stopped,
                seed_axes=SEED_FIG_AXES.get(f.slug, ""),
            )
        )
    t.notes.append(
        "The seed's Figs. 5-8 survive in the dump only as axis tick labels; their ranges bound "
        "the seed's flown paths (same durations) and are shown for the order of magnitude "
        "only. The seed's trim conditions of these figures are not known (except Fig. 7: "
        "432 km/h)."
    )
    return t


def _unwrap(a: list[float]) -> list[float]:
    out = [a[0]] if a else []
    for x in a[1:]:
        prev = out[-1]
        d = (x - prev + math.pi) % (2 * math.pi) - math.pi
        out.append(prev + d)
    return out


# ----------------------------------------------------------------------------- modes
def _modes(system, points: list[tuple[str, Point]]) -> tuple[str, list[tuple[str, list]]]:
    """Linear modes at trim points via ftv.trim.linearize, if that module exists.

    Returns (status, [(label, modes_table rows)]); status is "ok", "not available: ..."
    or "failed: ..." (stated in the report, never replaced by made-up data)."""
    name = f"{__package__}.trim.linearize"
    try:
        spec = importlib.util.find_spec(name)
    except ModuleNotFoundError:
        spec = None
    if spec is None:
        return f"not available: the module {name} does not exist in this installation", []
    out = []
    try:
        lin = importlib.import_module(name)
        plant = api.plant_for(system)
        for label, p in points:
            if not p.ok:
                continue
            model = lin.linearize(plant, p.res)
            out.append((label, list(lin.modes_table(model))))
    except Exception as exc:  # noqa: BLE001 - reported in the report, not hidden
        _log(f"modes: failed: {type(exc).__name__}: {exc}")
        return f"failed: {type(exc).__name__}: {exc}", out
    return "ok", out


def _modes_table(label: str, rows: list[dict], slug: str) -> Table:
    keys: list[str] = []
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    cols = []
    for k in keys:
        sample = _plain(next((r[k] for r in rows if r.get(k) is not None), None))
        numeric = isinstance(sample, float | int) and not isinstance(sample, bool)
        unit = _unit_from_key(k)
        if unit == "-" and numeric:
            unit = "1"
        fmt = ".4g" if numeric else "s"
        cols.append(Col(k, k, unit, fmt))
    t = Table(slug, f"Modes at {label}", cols)
    for r in rows:
        t.add({k: _plain(r.get(k)) for k in keys})
    return t


def _plain(v):
    if isinstance(v, list | tuple):
        return ", ".join(str(_plain(x)) for x in v)
    if isinstance(v, complex):
        return f"{v.real:.6g}{v.imag:+.6g}j"
    if hasattr(v, "item"):  # numpy scalar
        v = v.item()
        if isinstance(v, complex):
            return f"{v.real:.6g}{v.imag:+.6g}j"
    return v


_UNIT_SUFFIX = {
    "_rad_s": "rad/s",
    "_hz": "Hz",
    "_Hz": "Hz",
    "_s": "s",
    "_deg": "deg",
    "_1_s": "1/s",
    "_m_s": "m/s",
}


def _unit_from_key(key: str) -> str:
    for suf, unit in sorted(_UNIT_SUFFIX.items(), key=lambda kv: -len(kv[0])):
        if key.endswith(suf):
            return unit
    return "-"


# ----------------------------------------------------------------------------- figures data
def _coflow_curves():
    from .core.propulsion.coflow import QuadraticCoflowMap, TabulatedCoflowMap

    v = load_vehicle()
    q = QuadraticCoflowMap.from_vehicle(v)
    tab = TabulatedCoflowMap.from_vehicle(v)
    curves = []
    for label, m in (
        ("quadratic map (seed Fig. 11 trend line), saturating", q),
        ("tabulated map (coflow_table.csv, PCHIP)", tab),
    ):
        top = 1.15 * m.r_max
        rs = [top * i / 400 for i in range(401)]
        curves.append((label, [100 * r for r in rs], [math.degrees(m.angle(r)) for r in rs]))
    A0, A1, A2 = q.coefficients_deg_percent
    return q, curves, (A0, A1, A2)


def _bleed_curves():
    from .core.environment.atmosphere import isa
    from .core.propulsion.bleed import EngineBleedPenalty

    v = load_vehicle()
    pen = EngineBleedPenalty.from_vehicle(v)
    atm = isa(CASE_ALTITUDE_M)
    curves = []
    table = Table(
        "bleed_penalty_fig12",
        "Engine bleed at constant TIT (Fig. 12 data)",
        [
            Col("curve", "curve", "-", "s"),
            Col("bleed_fraction", "bleed fraction", "%", ".1f"),
            Col("thrust_factor", "thrust factor", "1", ".4f"),
            Col("fuel_factor", "fuel-flow factor", "1", ".4f"),
        ],
    )
    for V, N in ((0.0, 1.0), (0.0, 0.8), (80.0, 1.0), (80.0, 0.8)):
        label = f"V = {V:g} m/s, N/Nmax = {N:g}" + (" (max RPM)" if N == 1.0 else "")
        bs, tf, ff = [], [], []
        note = ""
        for i in range(26):
            b = 0.01 * i
            try:
                t_f, f_f = pen.factors(b, atm.T_K, atm.p_Pa, V, N)
            except ValueError as exc:  # no operating point past here: the curve ends
                note = f"ends at {100 * b:g} %: {exc}"
                break
            bs.append(100 * b)
            tf.append(t_f)
            ff.append(f_f)
            table.add(dict(curve=label, bleed_fraction=100 * b, thrust_factor=t_f, fuel_factor=f_f))
        curves.append(dict(label=label, bleed_pct=bs, thrust_factor=tf, fuel_factor=ff, note=note))
    return curves, table


# ----------------------------------------------------------------------------- facts
def _facts() -> dict:
    v = load_vehicle()
    counts = {"seed": 0, "assumption": 0, "calibrated": 0, "other": 0}
    for p in v.params.values():
        s = p.source.strip().lower()
        key = next((k for k in ("seed", "assumption", "calibrated") if s.startswith(k)), "other")
        counts[key] += 1
    g0 = v.si("mass.g0")
    return dict(
        vehicle=v,
        counts=counts,
        g0=g0,
        tw=2.0 * v.si("engine.thrust_max") / (v.si("mass.m") * g0),
        cm0=v["aero.calibration.Cm0_offset"],
        alpha_max_deg=math.degrees(v.si("aero.envelope.alpha_max")),
        alpha_min_deg=math.degrees(v.si("aero.envelope.alpha_min")),
        r_dead=v["coflow.r_dead"],
        r_case=v["coflow.r_case"],
        delta_case=v["coflow.delta_case"],
        a2=v["coflow.a2"],
        delta_max=v["coflow.delta_max"],
        EGT_max=v.si("engine.EGT_max"),
    )


# ----------------------------------------------------------------------------- building
def _load_build_module():
    """The repository's build_fmus.py as a module (it builds the FMUs and the SSP)."""
    script = REPO_ROOT / "build_fmus.py"
    if not script.is_file():
        raise PaperError(
            f"build_fmus.py not found at {script}: run the study from a source checkout, "
            "or build the SSP elsewhere and pass --ssp PATH"
        )
    mod = sys.modules.get("build_fmus")
    if mod is not None and Path(getattr(mod, "__file__", "")).resolve() == script.resolve():
        return mod
    spec = importlib.util.spec_from_file_location("build_fmus", script)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["build_fmus"] = mod
    spec.loader.exec_module(mod)
    return mod


def _ensure_ssp(ssp: Path) -> Path:
    """The SSP to study; the repository's ssp/CTAT.ssp is built (build_fmus.py) if missing."""
    if ssp.exists():
        return ssp
    if ssp.resolve() != BUILT_SSP.resolve():
        raise PaperError(
            f"SSP {ssp} not found: pass an existing .ssp archive or SSP folder with --ssp, or "
            f"omit --ssp to use {BUILT_SSP} (built by build_fmus.py when missing)"
        )
    _log(f"{ssp} does not exist: building the FMUs and the SSP (build_fmus.py)")
    mod = _load_build_module()
    rc = mod.main([])
    if rc != 0:
        raise PaperError(f"build_fmus.py failed (exit status {rc}); see its messages above")
    if not ssp.exists():
        raise PaperError(
            f"build_fmus.py ran but SSP {ssp} is still not found (it builds "
            f"{getattr(mod, 'SSP_FILE', 'ssp/CTAT.ssp')}); pass that with --ssp"
        )
    return ssp


# ----------------------------------------------------------------------------- report
def run_paper(out_dir: Path, ssp: Path, quick: bool = False) -> Path:
    """Run the paper study on the SSP ``ssp`` and write ``out_dir/report.md`` (returned),
    its figures (``figures/``) and CSVs (``data/``). ``quick``: a few points per table
    and 1 s flights (for tests)."""
    t_start = time.perf_counter()
    out_dir = Path(out_dir)
    ssp = _ensure_ssp(Path(ssp))
    _check_out_dir(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=".paper-tmp-", dir=out_dir))
    try:
        text = _study(work, ssp, QUICK if quick else FULL, quick, t_start)
        (work / "report.md").write_text(text, encoding="utf-8")
        _install(work, out_dir)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    report = out_dir / "report.md"
    _log(f"report written to {report} ({time.perf_counter() - t_start:.1f} s)")
    return report


#: the SSP variant each table of the report is computed on (named in its title); tables
#: over several variants have a variant column or say which column is which
_TABLE_VARIANT = {
    "transition": TRIM_VARIANT,
    "climb_limits": TRIM_VARIANT,
    "cruise": TRIM_VARIANT,
    "pullup": TRIM_VARIANT,
    "turn_table4": TRIM_VARIANT,
    "check_flights": TRIM_VARIANT,
    "secondary_air_sizing": f"{TRIM_VARIANT}, and {BLEED_VARIANT} in the bleed columns",
    "pitch_authority": f"{TRIM_VARIANT} and {BLEED_VARIANT}, one column each",
}


def _check_out_dir(out_dir: Path) -> None:
    """Refuse to replace a report.md, figures/ or data/ that this module did not write."""
    rep = out_dir / "report.md"
    if rep.exists():
        with open(rep, encoding="utf-8", errors="replace") as fh:
            first = fh.readline().strip()
        if first != _REPORT_TAG:
            raise PaperError(
                f"{rep} exists and was not written by 'ftv paper'; choose another --out "
                "directory or remove it"
            )
    for sub in _SUBDIRS:
        d = out_dir / sub
        if d.exists() and not (d / _MARKER).is_file():
            raise PaperError(
                f"{d} exists and was not written by 'ftv paper' (the run replaces its "
                f"{', '.join(_SUBDIRS)} folders); choose another --out directory or remove it"
            )


def _install(work: Path, out_dir: Path) -> None:
    """Move the finished files from the work directory into place, report.md last."""
    old = out_dir / "report.md"
    if old.exists():  # no report.md while its figures and data are being swapped
        os.replace(old, work / "old-report.md")
    for sub in _SUBDIRS:
        dest = out_dir / sub
        if dest.exists():
            os.replace(dest, work / f"old-{sub}")
        os.replace(work / sub, dest)
    os.replace(work / "report.md", out_dir / "report.md")


def _study(work: Path, ssp: Path, g: Grids, quick: bool, t_start: float) -> str:
    from . import plots

    figs, data = work / "figures", work / "data"
    for d in (figs, data):
        d.mkdir()
        (d / _MARKER).write_text("written by ftv paper; replaced by its next run\n")
    facts = _facts()
    timings: list[tuple[str, float]] = []

    def mark(name, t0):
        timings.append((name, time.perf_counter() - t0))

    # The systems stay open until every trim and flight is done: a Python-backed FMU's
    # vendored modules stay imported after its instance is freed, and a later instance of
    # the same FMU reuses them, so the first instance's unpacked files must still exist.
    with contextlib.ExitStack() as systems:
        # 1. the seed's assumption: external air
        t0 = time.perf_counter()
        case_rows: dict[str, dict] = {}
        s = systems.enter_context(CoSimSystem(ssp, TRIM_VARIANT))
        _log(f"loaded {ssp} variant {TRIM_VARIANT} ({time.perf_counter() - t0:.1f} s)")
        ext = _trim_phases(s, g, TRIM_VARIANT)
        climb = _climb_limits(s, g)
        bank_lim = _bank_limit(s, ext["turn"], g)
        case_ext = _trim(s, "cruise", CASE_SPEED_M_S)
        _engine_extras(s, case_ext)
        case_rows[TRIM_VARIANT] = _case_row(TRIM_VARIANT, case_ext, s)
        auth = {TRIM_VARIANT: _authority(s, case_ext, 24)}
        pull_need = {p.inputs["V_m_s"]: _nozzle_moment(s, p) for p in ext["pullup"] if p.ok}
        mark(f"trims, {TRIM_VARIANT}", t0)

        flights = _flight_plan(ext, case_ext, g)
        t0 = time.perf_counter()
        modes_status, modes = _modes(s, [(f.title, f.point) for f in flights])
        mark("modes", t0)

        t0 = time.perf_counter()
        for f in flights:
            if f.point.ok:
                _fly(s, f, work)
        mark("check flights", t0)
        _log(f"check flights: {len(flights)} in {timings[-1][1]:.1f} s")

        # 2. the same points with the secondary air bled from the engine
        t0 = time.perf_counter()
        s = systems.enter_context(CoSimSystem(ssp, BLEED_VARIANT))
        bleed = _trim_phases(s, g, BLEED_VARIANT)
        for pts in bleed.values():
            for p in pts:
                _engine_extras(s, p)
        case_b = _trim(s, "cruise", CASE_SPEED_M_S)
        _engine_extras(s, case_b)
        case_rows[BLEED_VARIANT] = _case_row(BLEED_VARIANT, case_b, s)
        auth[BLEED_VARIANT] = _authority(s, case_b, 24)
        mark(f"trims, {BLEED_VARIANT}", t0)

        # 3. the case study on the other variants (a component swap changes the trim)
        t0 = time.perf_counter()
        case_errors = {}
        for variant in g.case_variants:
            if variant in case_rows:
                continue
            try:
                s = systems.enter_context(CoSimSystem(ssp, variant))
                p = _trim(s, "cruise", CASE_SPEED_M_S)
                _engine_extras(s, p)
                case_rows[variant] = _case_row(variant, p, s)
            except MasterError as exc:
                case_errors[variant] = str(exc)
                _log(f"case study on {variant} failed: {exc}")
        mark("case study, other variants", t0)

    # tables and CSVs
    t0 = time.perf_counter()
    tables = {
        "transition": _transition_table(ext["transition"]),
        "climb": _climb_table(climb, facts["tw"]),
        "cruise": _cruise_table(ext["cruise"]),
        "pullup": _pullup_table(ext["pullup"]),
        "turn": _turn_table(ext["turn"], facts["g0"]),
        "sizing": _sizing_table(ext, bleed),
    }
    case = _case_table()
    for variant in g.case_variants:
        if variant in case_rows:
            case.add(case_rows[variant])
        else:
            case.add({c.key: None for c in case.cols} | {
                "variant": variant, "limiting": f"system failed: {case_errors[variant]}",
                "alpha_T_seed": CASE_ANGLE_DEG, "ms_ratio_seed": CASE_FLOW_PCT})  # fmt: skip
    tables["case"] = case
    ftab = _flight_table(flights)
    tables["flights"] = ftab
    q_map, curves, coefs = _coflow_curves()
    bleed_curves, bleed_tab = _bleed_curves()
    tables["bleed_fig12"] = bleed_tab
    tables["authority"] = _authority_table(auth)
    modes_tables = [
        _modes_table(label, rows, f"modes_{i}") for i, (label, rows) in enumerate(modes)
    ]
    for t in [*tables.values(), *modes_tables]:
        t.write_csv(data / f"{t.slug}.csv")
    for f in flights:
        if f.t:
            _flight_csv(f, data / f"flight_{f.slug}.csv")

    # figures
    ce = case_rows[TRIM_VARIANT]
    cruise_pts = [p for p in ext["cruise"] if p.ok]
    plots.coflow_map_figure(
        figs / "fig11_coflow_map.png",
        curves,
        100.0 * q_map.r_dead,
        (ce["ms_ratio"] or math.nan, ce["alpha_T_abs"] or math.nan),
        trim_points=[
            (
                "cruise trims (external air)",
                [p.get("secondary_flow_pct", 0) for p in cruise_pts],
                [abs(p.get("tv_pitch_left_deg")) for p in cruise_pts],
            )
        ],
    )
    plots.bleed_figure(figs / "fig12_bleed_penalty.png", bleed_curves)
    plots.trim_curves_figure(
        figs / "trim_curves.png",
        _trim_panels(ext, bleed, g),
        title=f"Trims on SSP variant {TRIM_VARIANT} (external air); the throttle panel also "
        f"on {BLEED_VARIANT} (engine bleed)",
    )
    if all(auth.values()):
        a_e, a_b = auth[TRIM_VARIANT], auth[BLEED_VARIANT]
        plots.authority_figure(
            figs / "pitch_authority.png",
            [
                (f"external air, throttle {a_e['throttle']:.4f}", a_e["r_pct"], a_e["M"]),
                (f"engine bleed, throttle {a_b['throttle']:.4f}", a_b["r_pct"], a_b["M"]),
            ],
            need=a_e["need"],
            title=f"Pitch authority at the {CASE_SPEED_M_S / _KMH:g} km/h cruise trim "
            "(each at its trim throttle)",
        )
    for f in flights:
        if f.t:
            d = f.data
            plots.flight_figure(
                figs / f"flight_{f.slug}.png",
                f"{f.title}: open-loop from the trim point (variant {TRIM_VARIANT})"
                + (f" (stopped at t = {f.t[-1]:g} s)" if f.stopped else ""),
                f.t,
                d["p_N"],
                d["p_E"],
                d["h"],
                [math.degrees(x) for x in d["alpha"]],
                [math.degrees(x) for x in d["theta"]],
                [math.degrees(x) for x in d["phi"]],
                d["V"],
            )
    mark("tables and figures", t0)

    # the swap study (co-flow map x air supply), its table and figure join the report
    t0 = time.perf_counter()
    swap_md = _swap_section(ssp, work, quick)
    from .mission.paper import mission_section  # issue 16: the example mission, its sizing

    swap_md += mission_section(ssp, work, quick, log=_log)
    mark("swap study", t0)
    t0 = time.perf_counter()  # issue 11 sec. 6-7: two-method aerodynamics, uncertainty bands
    from . import paper_aero_uq

    aero_uq_md = paper_aero_uq.sections(ssp, work, quick)
    mark("aerodynamics by two methods, uncertainty study", t0)

    return (
        _markdown(
            ssp=ssp,
            g=g,
            quick=quick,
            facts=facts,
            tables=tables,
            ext=ext,
            bleed=bleed,
            climb=climb,
            bank_lim=bank_lim,
            case_rows=case_rows,
            coefs=coefs,
            q_map=q_map,
            bleed_curves=bleed_curves,
            auth=auth,
            pull_need=pull_need,
            flights=flights,
            modes_status=modes_status,
            modes_tables=modes_tables,
            modes=modes,
            timings=timings,
            total_s=time.perf_counter() - t_start,
            work=work,
        )
        + swap_md
        + aero_uq_md
    )


def _swap_section(ssp: Path, work: Path, quick: bool) -> str:
    """Run ftv.swap_study on the report's SSP; its CSV and figure go with the others."""
    from . import swap_study

    points = swap_study.POINTS[::3] if quick else swap_study.POINTS
    rows = swap_study.run(ssp, points=points)
    tmp = work / "swap_tmp"
    paths = swap_study.write(rows, tmp)
    shutil.move(str(paths["csv"]), str(work / "data" / "swap_study.csv"))
    shutil.move(str(paths["png"]), str(work / "figures" / "swap_study.png"))
    svg = paths["png"].with_suffix(".svg")
    if svg.is_file():  # the SVG beside the PNG
        shutil.move(str(svg), str(work / "figures" / "swap_study.svg"))
    table = paths["md"].read_text(encoding="utf-8")
    shutil.rmtree(tmp)
    _log(f"swap study: {len(rows)} trims over {len(swap_study.VARIANTS)} variants")
    return (
        "\n## Swap study: co-flow map x secondary-air supply\n\n"
        "The same trims on each SSP variant (`ftv study swap`): only the swapped component "
        "changes between rows of one point. With engine bleed the same thrust and angle "
        "need more throttle and fuel; the tabulated map (a denser sampling of the quadratic "
        "one, with a turned-jet thrust loss) needs slightly other secondary flows for the "
        "same angle. Data: [swap_study.csv](data/swap_study.csv).\n\n"
        + table
        + "\n![swap study](figures/swap_study.png)\n\n([SVG](figures/swap_study.svg))\n"
    )


def _flight_plan(ext: dict[str, list[Point]], case: Point, g: Grids) -> list[Flight]:
    """The seed's check runs: Figs. 5-8 (and the case-study cruise)."""
    tr = ext["transition"]
    climbing = [p for p in tr if p.inputs["gamma_deg"] > 0.0]
    first_tr = climbing[0] if climbing else tr[0]
    pull = [p for p in ext["pullup"] if abs(p.inputs["V_m_s"] / _KMH - 432.0) < 1e-9]
    pull_pt = pull[0] if pull else ext["pullup"][-1]
    plan = [
        ("transition_first", f"Fig. 5-like: {first_tr.label}", first_tr, g.transition_flight_s),
        ("cruise_first", f"Fig. 6-like: {ext['cruise'][0].label}", ext["cruise"][0], g.flight_s),
        ("cruise_288", f"case study: {case.label}", case, g.flight_s),
        ("pullup_432", f"Fig. 7-like: {pull_pt.label}", pull_pt, g.flight_s),
        ("turn_first", f"Fig. 8-like: {ext['turn'][0].label}", ext["turn"][0], g.flight_s),
    ]
    return [Flight(slug, title, p, dur) for slug, title, p, dur in plan]


def _trim_panels(ext, bleed, g: Grids) -> list[dict]:
    def xs(pts, key):
        return [p.inputs[key] for p in pts]

    def kmh(pts):
        return [p.inputs["V_m_s"] / _KMH for p in pts]

    cr, crb = ext["cruise"], bleed["cruise"]
    panels = [
        dict(
            title="cruise: thrust-vector angle and AOA",
            xlabel="V [km/h]",
            ylabel="angle [deg]",
            series=[
                ("αT", kmh(cr), [p.get("tv_pitch_left_deg") for p in cr]),
                ("α", kmh(cr), [p.get("alpha_deg") for p in cr]),
            ],
        ),
        dict(
            title="cruise: throttle (external air vs engine bleed)",
            xlabel="V [km/h]",
            ylabel="throttle [1]",
            series=[
                ("external air", kmh(cr), [p.get("throttle", 0) for p in cr]),
                ("engine bleed", kmh(crb), [p.get("throttle", 0) for p in crb]),
            ],
        ),
        dict(
            title="cruise: secondary flow per engine",
            xlabel="V [km/h]",
            ylabel="ms/mp [%]",
            series=[("external air", kmh(cr), [p.get("secondary_flow_pct", 0) for p in cr])],
            legend=True,
        ),
    ]
    tr = ext["transition"]
    series = []
    for gam in g.transition_gamma_deg:
        pts = [p for p in tr if p.inputs["gamma_deg"] == gam]
        series.append((f"γ = {gam:g} deg", kmh(pts), [p.get("tv_pitch_left_deg")
                                                     for p in pts]))  # fmt: skip
    # (km/h as the other panels: one unit of speed in the figure)
    panels.append(dict(title="transition: αT", xlabel="V [km/h]", ylabel="αT [deg]", series=series))
    pu = ext["pullup"]
    panels.append(
        dict(
            title=f"pull-up onset (q = {PULLUP_Q_DEG_S:g} deg/s)",
            xlabel="V [km/h]",
            ylabel="angle [deg]",
            series=[
                ("αT", kmh(pu), [p.get("tv_pitch_left_deg") for p in pu]),
                ("α", kmh(pu), [p.get("alpha_deg") for p in pu]),
            ],
        )
    )
    tu = ext["turn"]
    panels.append(
        dict(
            title=f"turn at {TURN_SPEED_KMH:g} km/h",
            xlabel="bank μ [deg]",
            ylabel="deflection [deg]",
            series=[
                ("αT left", xs(tu, "bank_deg"), [p.get("tv_pitch_left_deg") for p in tu]),
                ("αT right", xs(tu, "bank_deg"), [p.get("tv_pitch_right_deg") for p in tu]),
                ("βT", xs(tu, "bank_deg"), [p.get("tv_yaw_deg") for p in tu]),
            ],
        )
    )
    return panels


def _fmt(x, f=".3f", none="—"):
    return none if x is None else format(x, f)


def _markdown(**k) -> str:
    g: Grids = k["g"]
    facts = k["facts"]
    tables = k["tables"]
    ext, bleed = k["ext"], k["bleed"]
    ce = k["case_rows"][TRIM_VARIANT]
    cb = k["case_rows"].get(BLEED_VARIANT)
    L: list[str] = []

    def table(t: Table, level="###"):
        on = _TABLE_VARIANT.get(t.slug) or (TRIM_VARIANT if t.slug.startswith("modes") else "")
        L.append(f"{level} {t.title}" + (f" (SSP variant `{on}`)" if on else ""))
        L.append("")
        L.extend(t.markdown())
        L.append("")
        for n in t.notes:
            L.append(f"*{n}*")
            L.append("")
        L.append(f"Data: [data/{t.slug}.csv](data/{t.slug}.csv)")
        L.append("")

    def fig(name, caption):
        L.append(f"![{caption}](figures/{name})")
        L.append("")
        svg = name[: -len(".png")] + ".svg" if name.endswith(".png") else None
        L.append(f"*{caption}* ([figures/{name}](figures/{name})"
                 + (f", [SVG](figures/{svg})" if svg else "") + ")")  # fmt: skip
        L.append("")

    all_ext = [p for pts in ext.values() for p in pts]
    n_ok = sum(p.ok for p in all_ext)
    L.append(_REPORT_TAG)
    L.append("# CTAT co-flow fluidic thrust vectoring: trim and secondary-air study")
    L.append("")
    L.append(
        "Reproduction of Saghafi & Banazadeh, *Co-flow Fluidic Thrust Vectoring Requirements "
        "for Longitudinal and Lateral Trim Purposes*, AIAA 2006-4980 (the seed), sections V-VI, "
        "on the composed FMI 2.0 co-simulation system (SSP 1.0). Every trim below is solved on "
        "the FMUs themselves (the airframe's state-derivative outputs are the residuals)."
    )
    L.append("")
    L.append(f"- SSP: `{k['ssp']}`; trim tables on variant `{TRIM_VARIANT}` "
             f"({_VARIANT_TEXT[TRIM_VARIANT]}); sizing also on `{BLEED_VARIANT}` "
             f"({_VARIANT_TEXT[BLEED_VARIANT]})")  # fmt: skip
    L.append(f"- altitude: ISA, h = {CASE_ALTITUDE_M:g} m (the seed: below 1500 m, altitude "
             "effect negligible)")  # fmt: skip
    mode = "QUICK (few points, 1 s flights: a test run, not the study)" if k["quick"] else "full"
    L.append(f"- run: {mode}; "
             f"{len(all_ext)} trim points on `{TRIM_VARIANT}` ({n_ok} trimmable), "
             f"{sum(len(v) for v in bleed.values())} on `{BLEED_VARIANT}`; "
             f"total {k['total_s']:.1f} s")  # fmt: skip
    L.append("- sign convention (seed): negative αT pitches the nose up; angles in deg; "
             "ms/mp = secondary mass flow per engine, % of that engine's primary flow")  # fmt: skip
    L.append("")

    # --- assumptions
    cm0 = facts["cm0"]
    cnt = facts["counts"]
    A0, A1, A2 = k["coefs"]
    L.append("## What is assumed, what is calibrated, gaps to the seed")
    L.append("")
    L.append("**Calibrated (one term).** `aero.calibration.Cm0_offset` = "
             f"{cm0.value:g} (ftv/data/ctat/{cm0.file}; source: \"{cm0.source}\"). "
             "It is the only aerodynamic number tuned to a seed result.")  # fmt: skip
    L.append("")
    L.append("**By construction, not predicted.** The quadratic co-flow map is "
             f"δ = 0 for ms/mp < {facts['r_dead'].value:g} % (dead zone), "
             f"δ[deg] = {A0:.4f} + {A1:.5f} r + {A2:.6f} r² (r in %) up to "
             f"{facts['delta_max'].value:g} deg, and passes through the seed's case study "
             f"({facts['r_case'].value:g} %, {facts['delta_case'].value:g} deg) exactly; its "
             f"curvature a2 = {facts['a2'].value:g} {facts['a2'].unit} is an assumption "
             f"(\"{facts['a2'].source[:120]}...\"). The Cm0 offset makes the 288 km/h cruise "
             f"need {CASE_ANGLE_DEG} deg. So the case study's 13.81 deg / 13.86 % below "
             "**match the seed by calibration, not as a prediction.**")  # fmt: skip
    L.append("")
    L.append("**Predicted (not tuned to the seed).** Everything else: thrust, throttle, fuel "
             "flow, angle of attack, every other trim point and phase, the turn deflections, "
             "the secondary-air supply power and the engine-bleed cost.")  # fmt: skip
    L.append("")
    L.append(f"**Vehicle data.** {cnt['seed']} parameters from the seed, {cnt['assumption']} "
             f"assumptions (each with its reason in ftv/data/ctat/*.toml), {cnt['calibrated']} "
             f"calibrated, {cnt['other']} standards and constants (ISA, fuel, gas properties). "
             "The engine cycle is calibrated to seed Table 1 (190 N, 640 g/min, PR 4, EGT "
             "973 K at max RPM).")  # fmt: skip
    L.append("")
    L.append("**Ranges chosen here.** The seed's Tables 4 and 5 were images and did not survive "
             "the text dump, so the conditions are the ones its text implies: transition "
             f"V = {min(g.transition_V_m_s):g}-{max(g.transition_V_m_s):g} m/s at γ = "
             f"{min(g.transition_gamma_deg):g}-{max(g.transition_gamma_deg):g} deg (seed: inputs V "
             f"and γ, AOA < 16 deg); cruise {min(g.cruise_kmh):g}-{max(g.cruise_kmh):g} km/h "
             "(seed: the case study at 288 km/h, the pull-up's 'fourth condition' at 432 km/h); "
             f"pull-up onset {', '.join(f'{x:g}' for x in g.pullup_kmh)} km/h at q = "
             f"{PULLUP_Q_DEG_S:g} deg/s (the seed's fourth pull-up point is 432 km/h); turn at "
             f"{TURN_SPEED_KMH:g} km/h, bank {', '.join(f'{x:g}' for x in g.turn_bank_deg)} deg "
             "(Table 4). No seed numbers of these tables can be compared.")  # fmt: skip
    L.append("")
    # gaps generated from the results
    gaps = []
    tr_ok = [p for p in ext["transition"] if p.ok]
    if tr_ok:
        amax = max(tr_ok, key=lambda p: p.get("alpha_deg"))
        gaps.append(
            f"Transition AOA: the seed found α < 16 deg; here the largest is "
            f"{amax.get('alpha_deg'):.2f} deg ({amax.label})"
            + (" - above the seed's bound." if amax.get("alpha_deg") > 16 else ".")
        )
    gaps.append(
        f"Thrust-to-weight: 2 × {facts['vehicle'].si('engine.thrust_max'):g} N / "
        f"({facts['vehicle'].si('mass.m'):g} kg × {facts['g0']:g} m/s2) = {facts['tw']:.3f} < 1: "
        "the vertical take-off and hover that start the seed's mission cannot be trimmed "
        "with the seed's own data (see the climb-limit table); the seed does not discuss it."
    )
    allok = [p for p in all_ext if p.ok]
    if allok:
        amx = max(allok, key=lambda p: max(abs(p.get("tv_pitch_left_deg")),
                                            abs(p.get("tv_pitch_right_deg"))))  # fmt: skip
        gaps.append(
            f"Thrust-vector angles: the seed needed up to 30 deg; the largest here is "
            f"{max(abs(amx.get('tv_pitch_left_deg')), abs(amx.get('tv_pitch_right_deg'))):.2f} "
            f"deg ({amx.label}); the map saturates at {facts['delta_max'].value:g} deg "
            "(an assumption), which limits the steep turns and the slowest flight."
        )
    infeas_b = [p.label for pts in bleed.values() for p in pts if not p.ok]
    infeas_e = {p.label for p in all_ext if not p.ok}
    only_b = [x for x in infeas_b if x not in infeas_e]
    if only_b:
        gaps.append(
            "Engine bleed: trimmable with external air but not with the air bled from the "
            f"engine: {', '.join(only_b)} (the seed calls the bleed's thrust loss 'severe' "
            "but trims without it)."
        )
    if cb and cb.get("EGT") is not None:
        gaps.append(
            f"EGT with bleed at constant TIT: {cb['EGT']:.1f} K at the case study (limit "
            f"{facts['EGT_max']:g} K, seed Table 1); nothing in the model limits it."
        )
    gaps.append("Seed Figs. 11 and 12 are curves without numbers in the dump: Fig. 11 is "
                "rebuilt from its stated form (second order, dead zone, the case-study point), "
                "Fig. 12 from our cycle model (no seed curve to compare).")  # fmt: skip
    L.append("**Gaps to the seed (from the results below).**")
    L.append("")
    for x in gaps:
        L.append(f"- {x}")
    L.append("")

    # --- transition
    L.append("## Take-off / transition")
    L.append("")
    table(tables["transition"])
    table(tables["climb"])

    L.append("## Cruise")
    L.append("")
    L.append("The seed: 'increasing flight speed decreases required thrust vectoring angle'.")
    L.append("")
    table(tables["cruise"])

    L.append("## Pull-up onset")
    L.append("")
    table(tables["pullup"])

    L.append("## Level turn (Table 4)")
    L.append("")
    table(tables["turn"])
    bl = k["bank_lim"]
    if bl:
        if bl["bank_bad"] is None:
            L.append(f"Every bank up to {bl['bank_ok']:g} deg trims at {TURN_SPEED_KMH:g} km/h.")
        else:
            L.append(
                f"Steepest trimmable bank at {TURN_SPEED_KMH:g} km/h: {bl['bank_ok']:.2f} deg "
                f"(untrimmable from {bl['bank_bad']:.2f} deg: {_limit_text(bl['p_bad'])})."
            )
        L.append("")

    # --- case study
    L.append("## Case study: 288 km/h")
    L.append("")
    L.append(
        f"Seed section VI: cruising at 288 km/h needs {CASE_ANGLE_DEG} deg of thrust vectoring, "
        f"obtained with {CASE_FLOW_PCT} % of the primary flow of each engine. Here "
        f"(`{TRIM_VARIANT}`): |αT| = {_fmt(ce['alpha_T_abs'], '.4f')} deg, ms/mp = "
        f"{_fmt(ce['ms_ratio'], '.4f')} % = {_fmt(ce['ms_per_engine'], '.5f')} kg/s per engine "
        f"(primary flow {_fmt(ce['mp_per_engine'], '.4f')} kg/s). **This agreement is by "
        "calibration**: the Cm0 offset was tuned so that this trim needs 13.81 deg, and the "
        "quadratic map passes through (13.86 %, 13.81 deg) by construction. What the model "
        f"predicts at this point is the rest: thrust {_fmt(ce['thrust_per_engine'], '.2f')} N "
        f"per engine, throttle {_fmt(ce['throttle'], '.4f')}, fuel flow "
        f"{_fmt(ce['fuel_flow'], '.1f')} g/min, α = {_fmt(ce['alpha'], '.3f')} deg, and an "
        f"external supply power of {_fmt(ce['supply_power'], '.0f')} W."
    )
    L.append("")
    if cb and cb["feasible"] and ce["feasible"]:
        L.append(
            f"**What the bleed costs** (`{BLEED_VARIANT}`: the same air bled from the compressor "
            f"at constant TIT): bleed fraction {_fmt(cb['bleed_fraction'], '.2f')} % of the "
            f"compressor flow, thrust factor {_fmt(cb['thrust_factor'], '.4f')} (the bled "
            f"engine gives {100 * (1 - cb['thrust_factor']):.1f} % less thrust at the same "
            f"spool command), so the throttle rises from {ce['throttle']:.4f} to "
            f"{cb['throttle']:.4f} and the fuel flow from {ce['fuel_flow']:.1f} to "
            f"{cb['fuel_flow']:.1f} g/min (+{100 * (cb['fuel_flow'] / ce['fuel_flow'] - 1):.1f} "
            f"%); EGT {cb['EGT']:.1f} K. The deflection and the secondary-flow ratio are the "
            "same (the trim needs the same thrust and moment)."
        )
        L.append("")
    from .paper_trust import convention_lines

    L.extend(convention_lines(k["case_rows"], CASE_SPEED_M_S, CASE_ALTITUDE_M))
    auth_text = _authority_text(k["auth"], k["pull_need"], bleed)
    if auth_text:
        L.append(auth_text)
        L.append("")
    tank = _tank_line(ce)
    if tank:
        L.append(tank)
        L.append("")
    table(k["tables"]["case"])
    if (k["work"] / "figures" / "pitch_authority.png").is_file():
        fig("pitch_authority.png",
            "Pitch authority: nose-up pitching moment of the nozzles vs secondary flow at the "
            "case-study trim, external air vs engine bleed")  # fmt: skip
    table(k["tables"]["authority"])

    # --- sizing
    L.append("## Secondary-air sizing")
    L.append("")
    table(tables["sizing"])

    # --- figures
    L.append("## Co-flow map and bleed penalty")
    L.append("")
    fig("fig11_coflow_map.png",
        "Fig. 11-like: thrust-vector angle vs secondary flow, quadratic and tabulated maps, "
        "dead zone shaded, the case study and the cruise trims marked")  # fmt: skip
    notes = [c["note"] for c in k["bleed_curves"] if c["note"]]
    fig("fig12_bleed_penalty.png",
        "Fig. 12-like: engine thrust and fuel-flow factors vs compressor bleed at constant TIT "
        "(ftv.core.propulsion.bleed.EngineBleedPenalty), static and 80 m/s, max RPM and "
        "N/Nmax = 0.8")  # fmt: skip
    for n in notes:
        L.append(f"- curve {n}")
    if notes:
        L.append("")
    slug = tables["bleed_fig12"].slug
    L.append(f"Data: [data/{slug}.csv](data/{slug}.csv)")
    L.append("")
    L.append("## Trim curves")
    L.append("")
    fig("trim_curves.png", "Trim curves: cruise, transition, pull-up onset and turn")

    # --- flights
    L.append("## Check flights (Figs. 5-8)")
    L.append("")
    L.append(
        "Open-loop runs of the composed system from trim points (seed: "
        f"{FULL.transition_flight_s:g} s transition, {FULL.flight_s:g} s cruise, pull-up and "
        "turn; this run: "
        f"{g.transition_flight_s:g} s / {g.flight_s:g} s), communication step "
        f"{FLIGHT_STEP_S:g} s. The controls stay at their trim values; each run starts "
        f"from the trim state with the pitch rate raised by {FLIGHT_Q_KICK_DEG_S:g} deg/s "
        "(an initial perturbation), so the runs show how the vehicle answers it. The "
        "transition run starts from the first climbing point of the transition table (its "
        "first row is level flight, the same as the first cruise point). Variant "
        f"`{TRIM_VARIANT}`."
    )  # fmt: skip
    L.append("")
    for label, rows in k.get("modes", []):  # what each flight shows: its unstable modes
        bad = [r for r in rows if r.get("stable") is False]
        if bad:
            growth = "; ".join(
                f"{r['mode']} (real part {r['eigenvalue_real_1_s']:.3g} 1/s, doubles in "
                f"{r['t_double_s']:.3g} s)" for r in bad if r.get("t_double_s") is not None
            )  # fmt: skip
            L.append(f"- {label}: {len(bad)} unstable mode(s), the perturbation grows: "
                     f"{growth or ', '.join(str(r['mode']) for r in bad)}.")  # fmt: skip
        else:
            L.append(f"- {label}: every mode is stable; the perturbation decays.")
    if k.get("modes"):
        L.append("")
    table(tables["flights"])
    for f in k["flights"]:
        if f.t:
            fig(f"flight_{f.slug}.png", f"{f.title}: path and α, θ, φ, V, h against time")
            L.append(f"Data: [data/flight_{f.slug}.csv](data/flight_{f.slug}.csv)")
            L.append("")
        else:
            L.append(f"- {f.title}: not flown (the trim point is not trimmable: "
                     f"{_limit_text(f.point)})")  # fmt: skip
            L.append("")

    # --- modes
    L.append("## Linear modes")
    L.append("")
    status = k["modes_status"]
    if status == "ok" and k["modes_tables"]:
        L.append("Linearised about the check-flight trim points (ftv.trim.linearize).")
        L.append("")
        for t in k["modes_tables"]:
            table(t, level="####")
    else:
        L.append(f"modes: {status}" if status != "ok" else "modes: no trimmable point")
        L.append("")

    # --- timings and files
    L.append("## Files")
    L.append("")
    L.append("| file | what |")
    L.append("|---|---|")
    for t in [*tables.values(), *k["modes_tables"]]:
        L.append(f"| [data/{t.slug}.csv](data/{t.slug}.csv) | {t.title} |")
    for f in k["flights"]:
        if f.t:
            L.append(f"| [data/flight_{f.slug}.csv](data/flight_{f.slug}.csv) | {f.title} |")
    for p in sorted((k["work"] / "figures").glob("*.png")):
        L.append(f"| [figures/{p.name}](figures/{p.name}) | figure |")
    L.append("")
    L.append("Timings: " + ", ".join(f"{n} {s:.1f} s" for n, s in k["timings"]) + ".")
    L.append("")
    return "\n".join(L)


def _authority_text(auth: dict, pull_need: dict, bleed: dict) -> str:
    a_e, a_b = auth.get(TRIM_VARIANT), auth.get(BLEED_VARIANT)
    if not a_e or not a_b:
        return ""
    mb = [(m, r, t) for m, r, t in zip(a_b["M"], a_b["r_pct"], a_b["T"], strict=True) if m]
    me = [m for m in a_e["M"] if m is not None]
    if not mb or not me:
        return ""
    m_pk, r_pk, t_pk = max(mb)
    need = a_e["need"][1]
    text = (
        f"**Pitch authority.** With engine bleed, at its trim throttle {a_b['throttle']:.4f}, "
        f"the nozzles' nose-up moment peaks at {m_pk:.2f} N.m at ms/mp = {r_pk:.1f} % (thrust "
        f"{t_pk:.1f} N per engine there): past that, bleeding more air cuts the thrust faster "
        f"than the co-flow turns it. With external air the moment rises to {max(me):.2f} N.m "
        f"at the map's limit. The cruise trim needs {need:.2f} N.m, so with engine bleed "
        f"the margin left for manoeuvre is {100 * (m_pk / need - 1):.1f} %."
    )
    failed = [p for p in bleed["pullup"] if not p.ok and p.inputs["V_m_s"] in pull_need]
    for p in failed:
        m_need = pull_need[p.inputs["V_m_s"]]
        if p.inputs["V_m_s"] == CASE_SPEED_M_S and m_need is not None and m_need > m_pk:
            text += (
                f" The {p.label} onset needs {m_need:.2f} N.m (external-air trim) - more than "
                "the bled engine can give at the cruise throttle, which is why that pull-up "
                f"does not trim with engine bleed ({p.rep['limiting']})."
            )
    return text


def _tank_line(ce: dict) -> str:
    """Tank and compressor sizing at the case study (external supply)."""
    if not ce["feasible"]:
        return ""
    from .core.environment.atmosphere import isa
    from .core.propulsion.bleed import ExternalAirSupply
    from .core.propulsion.engine import MicroJet

    v = load_vehicle()
    sup = ExternalAirSupply.from_vehicle(v)
    jet = MicroJet.from_vehicle(v)
    atm = isa(CASE_ALTITUDE_M)
    N = jet.N_cmd(ce["throttle"])
    ms = 2.0 * ce["ms_per_engine"]
    parts = []
    for endurance in (60.0, 600.0):
        tk = sup.tank(ms, endurance, atm.T_K, atm.p_Pa, CASE_SPEED_M_S, N)
        parts.append(
            f"{endurance / 60:g} min: {tk.air_used_kg:.1f} kg of air, {1e3 * tk.volume_m3:.1f} L "
            f"at {tk.p_tank_Pa / 1e5:g} bar, {tk.loaded_mass_kg:.1f} kg loaded"
        )
    return (
        f"An external supply for both engines ({ms:.4f} kg/s) needs "
        f"{_fmt(ce['supply_power'], '.0f')} W of compressor shaft power, or a tank "
        f"(ftv.core.propulsion.bleed.ExternalAirSupply.tank) for "
        + "; ".join(parts)
        + " - against "
        f"a take-off mass of {v.si('mass.m'):g} kg."
    )


__all__ = ["run_paper", "PaperError", "FULL", "QUICK"]


class _CallablePaperModule(type(sys.modules[__name__])):
    """This module is also the public ``ftv.paper(out, ssp=None, quick=False)``."""

    def __call__(self, out, ssp=None, quick: bool = False):
        from .api import paper as _paper

        return _paper(out, ssp, quick)


sys.modules[__name__].__class__ = _CallablePaperModule
