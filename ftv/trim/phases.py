"""The seed's flight phases (section V) posed as trim problems, and the quantities each
reports. Inputs and outputs follow the seed:

- transition (take-off): V, gamma -> alpha, thrust, alpha_T (and the secondary flow)
- cruise: V, level -> alpha, thrust, alpha_T
- pull-up onset: V and the cruise throttle, gamma = 0, q (2 deg/s) -> alpha, alpha_T,
  radius V/q, and the along-path acceleration the fixed thrust leaves
- level coordinated turn: V, bank mu -> alpha, beta, thrust, alpha_T left/right, beta_T,
  turn rate and radius (coordinated = no side force in wind axes)

The registry at the end (``REGISTRY``, ``CONDITIONS``) is the one catalog of the phases
and their conditions (inputs, required inputs, labels, SI units, plausible ranges,
defaults) that the command line, the study spec, the Python API and the report read.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ..core.environment.atmosphere import G0, H_MAX_M, H_MIN_M
from ..core.models.kinematics import FlightCondition
from .solver import TOLERANCE, TrimSpec

#: first guesses: a statically stable airframe with Cm0 < 0 needs a nose-up moment, i.e. a
#: negative alpha_T (seed), so the pitch secondary flow starts on the negative slot
_GUESS = {"alpha": math.radians(3.0), "throttle": 0.8, "ms_pitch": -0.06}


def transition(V: float, gamma: float, h: float = 0.0) -> TrimSpec:
    """Wings-level climb at flight-path angle gamma (rad), airspeed V (m/s)."""
    return TrimSpec(
        "transition",
        FlightCondition(V=V, gamma=gamma, h=h),
        {},
        ["alpha", "throttle", "ms_pitch"],
        ["du", "dw", "dq"],
        dict(_GUESS),
    )


def cruise(V: float, h: float = 0.0) -> TrimSpec:
    """Level, wings-level flight at airspeed V."""
    spec = transition(V, 0.0, h)
    spec.phase = "cruise"
    return spec


def pullup(V: float, throttle: float, pitch_rate: float, h: float = 0.0) -> TrimSpec:
    """Pull-up onset: gamma = 0, wings level, body pitch rate q, throttle held fixed."""
    return TrimSpec(
        "pullup",
        FlightCondition(V=V, gamma=0.0, pitch_rate=pitch_rate, h=h),
        {"throttle_L": throttle, "throttle_R": throttle},
        ["alpha", "ms_pitch"],
        ["alpha_dot", "dq"],
        dict(_GUESS),
    )


def turn(V: float, mu: float, h: float = 0.0) -> TrimSpec:
    """Level coordinated turn at airspeed V and wind-axis bank mu (rad, right positive)."""
    return TrimSpec(
        "turn",
        FlightCondition(V=V, gamma=0.0, mu=mu, h=h),
        {},
        ["alpha", "beta", "throttle", "ms_pitch_L", "ms_pitch_R", "ms_yaw", "chi_dot"],
        ["du", "dv", "dw", "dp", "dq", "dr", "fy_wind"],
        {
            **_GUESS,
            "ms_pitch_L": -0.06,
            "ms_pitch_R": -0.06,
            "ms_yaw": 0.0,
            "chi_dot": G0 * math.tan(mu) / V,  # the first guess: g tan(mu) / V
        },
    )


def custom(
    condition: FlightCondition,
    free: list[str],
    residuals: list[str],
    controls: dict[str, float] | None = None,
    guess: dict[str, float] | None = None,
) -> TrimSpec:
    """The general form: any square choice of free variables and residuals."""
    return TrimSpec(
        "custom",
        condition,
        dict(controls or {}),
        list(free),
        list(residuals),
        {**_GUESS, **(guess or {})},
    )


def derived(result) -> dict[str, float]:
    """Radius, turn rate, along-path acceleration and the like of a trim result (SI)."""
    fc = result.condition
    x, xd = result.state, result.xdot
    V = fc.V
    out: dict[str, float] = {}
    u, v, w = x[0], x[1], x[2]
    out["V_dot_m_s2"] = (u * xd[0] + v * xd[1] + w * xd[2]) / V if V > 0 else 0.0
    if result.phase == "turn" or fc.chi_dot != 0.0:
        out["turn_rate_rad_s"] = fc.chi_dot
        out["radius_m"] = _radius(V * math.cos(fc.gamma), fc.chi_dot)
    if result.phase == "pullup" or fc.pitch_rate != 0.0:
        ad = (u * xd[2] - w * xd[0]) / (u * u + w * w)
        gamma_dot = fc.pitch_rate - ad
        out["gamma_dot_rad_s"] = gamma_dot
        out["radius_m"] = _radius(V, gamma_dot)
    return out


def _radius(v_m_s: float, rate_rad_s: float) -> float:
    """The path's radius v / rate (m); infinite where the turning acceleration v x rate is
    within the trim's residual tolerance (m/s**2, the body accelerations'): the path is
    straight to what the trim resolves, and the quotient would be one of round-off (a turn
    at bank 0 gave 1.1e20 m)."""
    return v_m_s / rate_rad_s if abs(v_m_s * rate_rad_s) > TOLERANCE else math.inf


# --------------------------------------------------------------------------- registry
# One catalog of the phases and of their conditions, as data: the command line (``ftv
# trim`` options and their ranges), the study spec (inputs a case may give, required
# inputs, defaults), the Python API (``System.trim``) and the report read it from here.

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class Condition:
    """A trim condition (an input of one or more phases), SI inside.

    ``argument``: the keyword of ``TrimSession.trim_phase``; ``low``/``high``: the
    plausible range (SI), ``open_low``/``open_high`` whether an end is excluded;
    ``shown``: the unit a message gives it in; ``default``: the SI value a phase that
    takes it uses when it is not given (None: no default)."""

    argument: str
    unit: str
    description: str
    low: float
    high: float
    open_low: bool = False
    open_high: bool = False
    shown: str = ""
    default: float | None = None

    @property
    def unit_shown(self) -> str:
        return self.shown or self.unit


CONDITIONS = {
    "speed": Condition("V", "m/s", "airspeed", 0.0, 1000.0, open_low=True),
    "altitude": Condition("h", "m", "altitude", H_MIN_M, H_MAX_M, default=0.0),
    "gamma": Condition(
        "gamma", "rad", "flight-path angle", -90 * _DEG, 90 * _DEG, shown="deg", default=0.0
    ),
    "bank": Condition(
        "bank", "rad", "wind-axis bank angle", -90 * _DEG, 90 * _DEG, True, True, "deg", 0.0
    ),
    "pitch_rate": Condition(
        "pitch_rate",
        "rad/s",
        "pull-up pitch rate",
        -90 * _DEG,
        90 * _DEG,
        shown="deg/s",
        default=math.radians(2.0),
    ),  # fmt: skip
    "throttle": Condition(
        "throttle", "1", "pull-up throttle (default: the cruise trim's)", 0.0, 1.0
    ),
}


@dataclass(frozen=True)
class Phase:
    """A phase of the seed: the conditions it takes (``inputs``), those it cannot do
    without (``required``), a label for tables, and the trim problem it poses
    (``build``: SI keywords ``V, h, gamma, bank, pitch_rate, throttle`` -> TrimSpec)."""

    name: str
    label: str
    inputs: tuple[str, ...]
    required: tuple[str, ...]
    build: Callable[..., TrimSpec]


REGISTRY = {
    p.name: p
    for p in (
        Phase("transition", "transition (take-off)", ("speed", "gamma", "altitude"),
              ("speed",), lambda V, h, gamma, **_: transition(V, gamma, h)),
        Phase("cruise", "cruise", ("speed", "altitude"), ("speed",),
              lambda V, h, **_: cruise(V, h)),
        Phase("pullup", "pull-up onset", ("speed", "pitch_rate", "throttle", "altitude"),
              ("speed",),
              lambda V, h, pitch_rate, throttle, **_: pullup(V, throttle, pitch_rate, h)),
        Phase("turn", "level coordinated turn", ("speed", "bank", "altitude"), ("speed", "bank"),
              lambda V, h, bank, **_: turn(V, bank, h)),
    )
}  # fmt: skip
#: the seed's phases, in the order of its section V
PHASES = tuple(REGISTRY)


def spec_of(phase: str, **conditions: float | None) -> TrimSpec:
    """The trim problem of a registered phase at SI ``conditions`` (the keywords of
    ``Phase.build``; a pull-up needs its throttle)."""
    if phase not in REGISTRY:
        raise ValueError(f"phase {phase!r} unknown; choose from {', '.join(PHASES)}")
    return REGISTRY[phase].build(**conditions)
