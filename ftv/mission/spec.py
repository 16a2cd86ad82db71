"""A mission file (TOML, the units grammar of the study specs: ``"80 m/s"``, ``"8 deg"``).

::

    [mission]
    name = "example"
    [system]                      # optional
    ssp = "../ssp/CTAT.ssp"       # relative to the mission file
    variant = "closed-loop"
    step = "0.05 s"               # communication step (default)
    [launch]                      # a launch (catapult or carried), not a vertical take-off
    speed = "40 m/s"
    gamma = "6 deg"
    altitude = "20 m"
    heading = "0 deg"
    [[segment]]
    name = "climb"
    kind = "climb"                # climb | cruise | turn | pullup | descent
    speed = "45 m/s"
    gamma = "8 deg"
    altitude = "150 m"            # end condition: this altitude reached
    max_time = "60 s"             # optional: the segment fails if not done by then

Kinds, what the autopilot is commanded, and the end condition:

=========  =====================================================  =========================
kind       commands                                               ends when
=========  =====================================================  =========================
climb      speed, flight-path angle ``gamma`` (> 0), heading       altitude >= ``altitude``
descent    speed, ``gamma`` (< 0), heading held                    altitude <= ``altitude``
cruise     speed, altitude (default: the last one reached),        ``duration`` or
           heading held                                            ``distance`` flown
turn       speed, bank ``bank`` (sign: direction), altitude held   heading changed by
                                                                   ``heading_change``
pullup     speed, pitch rate ``pitch_rate``                        ``duration``
=========  =====================================================  =========================

Why a launch: the CTAT's two engines give 2 x 190 N = 380 N at most (seed Table 1) for a
46 kg vehicle (451 N weight, seed Table 2): thrust/weight 0.84 < 1, so it cannot take off
vertically or hover (``thrust_to_weight``); a mission starts from a launch at a given
speed and flight-path angle.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..core.environment.atmosphere import G0
from ..units import UnitError, parse_quantity

KINDS = ("climb", "descent", "cruise", "turn", "pullup")


class MissionError(ValueError):
    """A mission file that cannot be flown as written (the message names the field)."""


@dataclass
class Segment:
    name: str
    kind: str
    speed: float  # m/s
    gamma: float = 0.0  # rad
    altitude: float | None = None  # m (climb/descent target; cruise/turn hold)
    bank: float = 0.0  # rad
    heading_change: float = 0.0  # rad
    pitch_rate: float = 0.0  # rad/s
    duration: float | None = None  # s
    distance: float | None = None  # m
    max_time: float = 300.0  # s


@dataclass
class Launch:
    speed: float
    gamma: float
    altitude: float
    heading: float


@dataclass
class Mission:
    name: str
    path: Path | None
    launch: Launch
    segments: list[Segment]
    ssp: Path | None = None
    variant: str = "closed-loop"
    step: float = 0.05
    min_altitude: float = -20.0
    saturation_limit_s: float = 5.0
    description: str = ""
    raw: dict = field(default_factory=dict)


def thrust_to_weight(vehicle=None) -> float:
    """Static thrust of both engines at max RPM / weight (seed Tables 1 and 2)."""
    from ..core.vehicle import load_vehicle

    v = vehicle or load_vehicle()
    return 2.0 * v.si("engine.thrust_max") / (v.si("mass.m") * G0)


def _q(table: dict, key: str, unit: str, where: str, default=None, required=False):
    if key not in table:
        if required:
            raise MissionError(f"{where}: '{key}' is missing (a quantity in {unit})")
        return default
    try:
        return parse_quantity(table[key], expect=unit)
    except (UnitError, KeyError) as exc:
        raise MissionError(f"{where}.{key} = {table[key]!r}: {exc}") from None


_FIELDS = {
    "climb": ({"speed", "gamma", "altitude"}, set()),
    "descent": ({"speed", "gamma", "altitude"}, set()),
    "cruise": ({"speed"}, {"altitude", "duration", "distance"}),
    "turn": ({"speed", "bank", "heading_change"}, {"altitude"}),
    "pullup": ({"speed", "pitch_rate", "duration"}, set()),
}
_UNITS = {"speed": "m/s", "gamma": "rad", "altitude": "m", "bank": "rad",
          "heading_change": "rad", "pitch_rate": "rad/s", "duration": "s", "distance": "m",
          "max_time": "s"}  # fmt: skip


def _segment(k: int, t: dict) -> Segment:
    where = f"segment {k + 1}"
    if not isinstance(t, dict):
        raise MissionError(f"{where}: a [[segment]] table is expected")
    kind = t.get("kind")
    if kind not in KINDS:
        raise MissionError(f"{where}: kind {kind!r} unknown; choose from {', '.join(KINDS)}")
    name = str(t.get("name", f"{k + 1}-{kind}"))
    where = f"segment {k + 1} ({name})"
    need, opt = _FIELDS[kind]
    extra = set(t) - need - opt - {"name", "kind", "max_time"}
    if extra:
        raise MissionError(
            f"{where}: {kind} takes no {', '.join(sorted(extra))} "
            f"(it takes {', '.join(sorted(need | opt | {'max_time'}))})"
        )
    vals = {f: _q(t, f, _UNITS[f], where, required=True) for f in need}
    vals.update({f: _q(t, f, _UNITS[f], where) for f in opt if f in t})
    seg = Segment(name, kind, **vals, max_time=_q(t, "max_time", "s", where, default=300.0))
    if seg.speed <= 0:
        raise MissionError(f"{where}: speed must be > 0")
    if kind == "cruise" and (seg.duration is None) == (seg.distance is None):
        raise MissionError(f"{where}: a cruise ends after a 'duration' or a 'distance' (one)")
    if kind == "climb" and seg.gamma <= 0:
        raise MissionError(f"{where}: a climb needs gamma > 0 (a descent has gamma < 0)")
    if kind == "descent" and seg.gamma >= 0:
        raise MissionError(f"{where}: a descent needs gamma < 0")
    if kind == "turn" and (seg.bank == 0 or seg.heading_change == 0):
        raise MissionError(f"{where}: a turn needs a non-zero bank and heading_change")
    if kind == "turn" and math.copysign(1, seg.bank) != math.copysign(1, seg.heading_change):
        raise MissionError(
            f"{where}: bank {math.degrees(seg.bank):g} deg turns the other way "
            f"than heading_change {math.degrees(seg.heading_change):g} deg"
        )
    for f in ("duration", "distance"):
        v = getattr(seg, f)
        if v is not None and v <= 0:
            raise MissionError(f"{where}: {f} must be > 0")
    return seg


def parse_mission(data: dict, path: Path | None = None) -> Mission:
    where = str(path or "mission")
    m = data.get("mission", {})
    launch_t = data.get("launch")
    if not isinstance(launch_t, dict):
        tw = thrust_to_weight()
        raise MissionError(
            f"{where}: [launch] is missing: the CTAT's thrust/weight is {tw:.2f} < 1, so it "
            "cannot take off vertically; give a launch speed and flight-path angle"
        )
    speed = _q(launch_t, "speed", "m/s", "launch", required=True)
    if speed <= 0.0:
        tw = thrust_to_weight()
        raise MissionError(
            f"{where}: launch speed {speed:g} m/s: a vertical take-off or hover is not "
            f"possible (thrust/weight {tw:.2f} < 1, seed Tables 1-2); launch at a speed"
        )
    launch = Launch(
        speed,
        _q(launch_t, "gamma", "rad", "launch", default=0.0),
        _q(launch_t, "altitude", "m", "launch", default=0.0),
        _q(launch_t, "heading", "rad", "launch", default=0.0),
    )
    if abs(launch.gamma) >= math.radians(60):
        raise MissionError(
            f"{where}: launch gamma {math.degrees(launch.gamma):g} deg: steeper "
            "than 60 deg is beyond what thrust/weight 0.84 can hold"
        )
    segs = data.get("segment")
    if not isinstance(segs, list) or not segs:
        raise MissionError(f"{where}: no [[segment]] given")
    sysd = data.get("system", {})
    ssp = None
    if "ssp" in sysd:
        ssp = Path(sysd["ssp"])
        if path is not None and not ssp.is_absolute():
            ssp = (path.parent / ssp).resolve()
    return Mission(
        name=str(m.get("name", path.stem if path else "mission")),
        path=path,
        launch=launch,
        segments=[_segment(k, t) for k, t in enumerate(segs)],
        ssp=ssp,
        variant=str(sysd.get("variant", "closed-loop")),
        step=_q(sysd, "step", "s", "system", default=0.05),
        min_altitude=_q(m, "min_altitude", "m", "mission", default=launch.altitude - 20.0),
        saturation_limit_s=_q(m, "saturation_limit", "s", "mission", default=5.0),
        description=str(m.get("description", "")),
        raw=data,
    )


def load_mission(path: str | Path) -> Mission:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise MissionError(f"mission file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise MissionError(f"{path}: not valid TOML: {exc}") from None
    return parse_mission(data, path)
