"""The seed's flight phases (section V) posed as trim problems, and the quantities each
reports. Inputs and outputs follow the seed:

- transition (take-off): V, gamma -> alpha, thrust, alpha_T (and the secondary flow)
- cruise: V, level -> alpha, thrust, alpha_T
- pull-up onset: V and the cruise throttle, gamma = 0, q (2 deg/s) -> alpha, alpha_T,
  radius V/q, and the along-path acceleration the fixed thrust leaves
- level coordinated turn: V, bank mu -> alpha, beta, thrust, alpha_T left/right, beta_T,
  turn rate and radius (coordinated = no side force in wind axes)
"""

from __future__ import annotations

import math

from ..core.models.kinematics import FlightCondition
from .solver import TrimSpec

PHASES = ("transition", "cruise", "pullup", "turn")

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
    g = 9.80665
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
            "chi_dot": g * math.tan(mu) / V,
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
        out["radius_m"] = V * math.cos(fc.gamma) / fc.chi_dot if fc.chi_dot else math.inf
    if result.phase == "pullup" or fc.pitch_rate != 0.0:
        ad = (u * xd[2] - w * xd[0]) / (u * u + w * w)
        gamma_dot = fc.pitch_rate - ad
        out["gamma_dot_rad_s"] = gamma_dot
        out["radius_m"] = V / gamma_dot if gamma_dot else math.inf
    return out
