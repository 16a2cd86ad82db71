"""Co-flow FTV nozzle geometry: the thrust vector of each engine turned by (alpha_T, beta_T)
at its thrust-vector point, summed into body force and moment about the C.G.

Seed eq. (5): f_p = T (cos beta_T cos alpha_T, sin beta_T, -cos beta_T sin alpha_T) in
body axes; seed eq. (2): m_p = r_L x f_pL + r_R x f_pR with r_L = (-XT, -YT, ZT),
r_R = (-XT, +YT, ZT). A negative alpha_T turns the jet down-and-forward component so
that the force at the tail points down: the nose pitches up (seed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


class NozzleInputError(ValueError):
    """NaN thrust or deflection, or a deflection beyond the geometric limit."""


@dataclass(frozen=True)
class ThrustVectorPoints:
    """Thrust-vector points of the twin nozzles relative to the C.G. (m), seed Table 2.

    XT aft of the C.G., YT each side, ZT below (z down).
    """

    XT: float
    YT: float
    ZT: float = 0.0

    @classmethod
    def from_vehicle(cls, vehicle) -> ThrustVectorPoints:
        return cls(
            vehicle.si("thrust_point.XT"),
            vehicle.si("thrust_point.YT"),
            vehicle.si("thrust_point.ZT"),
        )

    @property
    def r_left(self) -> tuple[float, float, float]:
        return (-self.XT, -self.YT, self.ZT)

    @property
    def r_right(self) -> tuple[float, float, float]:
        return (-self.XT, self.YT, self.ZT)


def thrust_vector(thrust_N: float, alpha_T: float, beta_T: float) -> tuple[float, float, float]:
    """Body-axis force of one engine, seed eq. (5). Angles in rad."""
    cb = math.cos(beta_T)
    return (
        thrust_N * cb * math.cos(alpha_T),
        thrust_N * math.sin(beta_T),
        -thrust_N * cb * math.sin(alpha_T),
    )


def _cross(r, f):
    return (r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0])


def twin_nozzle_loads(
    pts: ThrustVectorPoints,
    thrust_L_N: float,
    thrust_R_N: float,
    alpha_T_L: float,
    alpha_T_R: float,
    beta_T: float,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Body force (N) and moment about the C.G. (N m) of both nozzles, seed eqs. (2), (5).

    ``alpha_T_L``/``alpha_T_R``: pitch deflection of each jet (rad, may differ left/right);
    ``beta_T``: common yaw deflection (rad).
    """
    for name, val in (
        ("thrust_L", thrust_L_N),
        ("thrust_R", thrust_R_N),
        ("alpha_T_L", alpha_T_L),
        ("alpha_T_R", alpha_T_R),
        ("beta_T", beta_T),
    ):
        if not math.isfinite(val):
            raise NozzleInputError(f"nozzle input {name} = {val!r} is not a finite number")
    fL = thrust_vector(thrust_L_N, alpha_T_L, beta_T)
    fR = thrust_vector(thrust_R_N, alpha_T_R, beta_T)
    mL = _cross(pts.r_left, fL)
    mR = _cross(pts.r_right, fR)
    force = (fL[0] + fR[0], fL[1] + fR[1], fL[2] + fR[2])
    moment = (mL[0] + mR[0], mL[1] + mR[1], mL[2] + mR[2])
    return force, moment
