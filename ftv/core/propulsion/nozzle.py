"""Co-flow FTV nozzle geometry: the thrust vector of each engine turned by (alpha_T, beta_T)
at its thrust-vector point, summed into body force and moment about the C.G.

Seed eq. (5): f_p = T (cos beta_T cos alpha_T, sin beta_T, -cos beta_T sin alpha_T) in
body axes; seed eq. (2): m_p = r_L x f_pL + r_R x f_pR with r_L = (-XT, -YT, ZT),
r_R = (-XT, +YT, ZT). A negative alpha_T turns the jet down-and-forward component so
that the force at the tail points down: the nose pitches up (seed).

What the Coanda surface turns (``thrust_turned``):

- ``"gross"`` (the physical default): the jet, i.e. the gross thrust G = T + D (net
  thrust plus ram drag D = intake air flow x V), is turned by eq. (5); the ram drag acts
  along the flight path, f_ram = -D (cos a cos b, sin b, sin a cos b) (the free-stream
  direction in body axes), through the same thrust-vector point (the engine's axis; at
  the trim's small alpha its moment is a few tenths of a N.m);
- ``"net"``: the seed's eq. (5) applied to the net thrust T (ram drag turned with the jet),
  kept to reproduce the seed.

The secondary jet's own momentum is not added (see ``secondary_jet_thrust_N`` for its
size): the co-flow air leaves the slot at the supply pressure and merges with the jet.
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
        return cls(*(vehicle.si(f"thrust_point.{k}") for k in ("XT", "YT", "ZT")))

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


#: values of the nozzle's ``thrust_turned`` parameter (FMU Enumeration items, in order)
THRUST_TURNED = ("gross", "net")


def twin_nozzle_loads(
    pts: ThrustVectorPoints,
    thrust_L_N: float,
    thrust_R_N: float,
    alpha_T_L: float,
    alpha_T_R: float,
    beta_T: float,
    *,
    turned: str = "net",
    ram_drag_L_N: float = 0.0,
    ram_drag_R_N: float = 0.0,
    alpha: float = 0.0,
    beta: float = 0.0,
    thrust_ratio_L: float = 1.0,
    thrust_ratio_R: float = 1.0,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Body force (N) and moment about the C.G. (N m) of both nozzles, seed eqs. (2), (5).

    ``thrust_*_N``: each engine's net thrust; ``alpha_T_L``/``alpha_T_R``: pitch deflection
    of each jet (rad, may differ left/right); ``beta_T``: common yaw deflection (rad).
    ``turned`` (module docstring): ``"net"`` turns ``thrust_ratio * T`` (seed eq. 5);
    ``"gross"`` turns the jet ``thrust_ratio * (T + D)`` and adds the ram drag ``D`` along
    the flight path given by the airframe's ``alpha``, ``beta`` (rad).
    """
    if not math.isfinite(  # one test in the common case (a sum of finite values that
        # overflows is inf too: then each is looked at)
        thrust_L_N + thrust_R_N + alpha_T_L + alpha_T_R + beta_T + ram_drag_L_N + ram_drag_R_N
        + alpha + beta
    ):  # fmt: skip
        for name, val in (
            ("thrust_L", thrust_L_N),
            ("thrust_R", thrust_R_N),
            ("alpha_T_L", alpha_T_L),
            ("alpha_T_R", alpha_T_R),
            ("beta_T", beta_T),
            ("ram_drag_L", ram_drag_L_N),
            ("ram_drag_R", ram_drag_R_N),
            ("alpha", alpha),
            ("beta", beta),
        ):
            if not math.isfinite(val):
                raise NozzleInputError(f"nozzle input {name} = {val!r} is not a finite number")
    if turned == "net":
        fL = thrust_vector(thrust_L_N * thrust_ratio_L, alpha_T_L, beta_T)
        fR = thrust_vector(thrust_R_N * thrust_ratio_R, alpha_T_R, beta_T)
    elif turned == "gross":
        ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
        wind = (ca * cb, sb, sa * cb)  # unit vector along the velocity, body axes
        jL = thrust_vector((thrust_L_N + ram_drag_L_N) * thrust_ratio_L, alpha_T_L, beta_T)
        jR = thrust_vector((thrust_R_N + ram_drag_R_N) * thrust_ratio_R, alpha_T_R, beta_T)
        fL = (
            jL[0] - ram_drag_L_N * wind[0],
            jL[1] - ram_drag_L_N * wind[1],
            jL[2] - ram_drag_L_N * wind[2],
        )
        fR = (
            jR[0] - ram_drag_R_N * wind[0],
            jR[1] - ram_drag_R_N * wind[1],
            jR[2] - ram_drag_R_N * wind[2],
        )
    else:
        raise NozzleInputError(f"thrust_turned {turned!r}: choose from {THRUST_TURNED}")
    mL = _cross(pts.r_left, fL)
    mR = _cross(pts.r_right, fR)
    force = (fL[0] + fR[0], fL[1] + fR[1], fL[2] + fR[2])
    moment = (mL[0] + mR[0], mL[1] + mR[1], mL[2] + mR[2])
    return force, moment


def secondary_jet_thrust_N(
    ms_kg_s: float, Tt_K: float, pt_Pa: float, p0_Pa: float, cp: float = 1004.5, gamma: float = 1.4
) -> float:
    """Momentum flux (N) of a secondary flow ``ms_kg_s`` expanded isentropically from
    total conditions (Tt_K, pt_Pa) to ambient p0_Pa: ms * sqrt(2 cp Tt (1 - (p0/pt)^k)),
    k = (gamma - 1)/gamma - an upper bound of what the neglected secondary jet adds."""
    if pt_Pa <= p0_Pa or ms_kg_s <= 0.0:
        return 0.0
    k = (gamma - 1.0) / gamma
    return ms_kg_s * math.sqrt(2.0 * cp * Tt_K * (1.0 - (p0_Pa / pt_Pa) ** k))
