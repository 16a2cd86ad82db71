"""Stall of the CTAT wing: CLmax and the stall angle by DATCOM's low-aspect-ratio method,
and the post-stall shape of the static coefficients (issue 11 sec. 6).

DATCOM 4.1.3.4 (USAF Stability and Control DATCOM, wing maximum lift, subsonic; the same
method as Raymer, *Aircraft Design*, sec. 12.4.2, Figs. 12.11-12.13). The low-aspect-ratio
method applies when

    A <= 3 / ((C1 + 1) cos L_LE)                                          (DATCOM 4.1.3.4)

with C1 the taper-ratio correction (Fig. 4.1.3.4-24a). Then

    CLmax = (CLmax)_base + dCLmax                                         (4.1.3.4-c)
    alpha_CLmax = CLmax / CLa + alpha_0L + d(alpha_CLmax)                 (4.1.3.4-d)

(CLmax)_base from Fig. 4.1.3.4-23a against (C1 + 1) A cos L_LE and the leading-edge
sharpness Dy (Fig. 2.2.1-8: Dy = 26 t/c for a NACA four-digit-like section), dCLmax from
Fig. 4.1.3.4-24b against L_LE and Dy, d(alpha_CLmax) from Fig. 4.1.3.4-25 against
(C1 + 1) A cos L_LE. The chart readings are data (``aero.stall.*`` in aero.toml, with
what they were read at); this module checks the criterion and does the arithmetic.

Stall angle used by the model: DATCOM's alpha_CLmax, but not beyond the angle at which
the data's own CL(alpha) (DATCOM lift slope with the Polhamus vortex-lift fraction,
continued linearly past the polynomial fit range) reaches CLmax - the model cannot lift
more than CLmax. Both angles are reported.

Post-stall shape (alpha above the stall angle alpha_s, up to ``aero.stall.alpha_max_post``):
the attached-flow coefficients are frozen at alpha_s and the static ones blend, with a
smoothstep weight s over ``aero.stall.blend_width``, into flat-plate normal-force flow
(the high-alpha limit of a low-aspect-ratio wing; Hoerner, *Fluid-Dynamic Lift*, ch. 17):

    CL = (1 - s) CL_s + s CN90 sin(a) cos(a)
    CD = CD_s + CN90 (sin^2 a - sin^2 a_s)
    Cm = Cm_s   (the pitch break of an A = 2.4, 38 deg swept wing lies at the
                 Shortal-Maggin boundary, DATCOM Fig. 4.1.4.3: its sign is not known)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..vehicle import VehicleDataError


@dataclass(frozen=True)
class Stall:
    """Stall numbers (angles in rad)."""

    low_aspect_ratio: bool  # the DATCOM low-aspect-ratio criterion holds
    criterion_A_max: float  # 3 / ((C1 + 1) cos L_LE)
    parameter: float  # (C1 + 1) A cos L_LE, the chart abscissa
    dy: float  # leading-edge sharpness parameter (% chord)
    CLmax: float
    alpha_CLmax_datcom: float  # DATCOM 4.1.3.4-d
    alpha_stall: float  # used by the model (see module doc)
    CL_at_stall: float  # the data's CL at alpha_stall
    alpha_max_post: float  # end of the post-stall data
    blend_width: float
    CN90: float

    def summary(self) -> dict[str, float]:
        return {
            "low_aspect_ratio_method": float(self.low_aspect_ratio),
            "criterion_A_max": self.criterion_A_max,
            "chart_parameter_(C1+1)AcosLE": self.parameter,
            "leading_edge_dy_pct": self.dy,
            "CLmax": self.CLmax,
            "alpha_CLmax_datcom_deg": math.degrees(self.alpha_CLmax_datcom),
            "alpha_stall_deg": math.degrees(self.alpha_stall),
            "CL_at_stall": self.CL_at_stall,
            "alpha_max_post_deg": math.degrees(self.alpha_max_post),
        }


def datcom_clmax(g, vehicle, CLa: float) -> tuple[float, float, dict]:
    """(CLmax, alpha_CLmax rad, details) by DATCOM 4.1.3.4's low-aspect-ratio method.
    Outside its criterion (a changed planform) the arithmetic is the same and
    ``Stall.low_aspect_ratio`` is False: the chart readings of aero.toml then need the
    high-aspect-ratio method (section CLmax, Fig. 4.1.3.4-21), which the report says."""
    C1 = vehicle.si("aero.stall.C1")
    base = vehicle.si("aero.stall.CLmax_base")
    dcl = vehicle.si("aero.stall.dCLmax")
    dal = vehicle.si("aero.stall.dalpha_CLmax")
    cos_le = 1.0 / math.sqrt(1.0 + g.tan_le**2)
    A_max = 3.0 / ((C1 + 1.0) * cos_le)
    CLmax = base + dcl
    alpha = CLmax / CLa + g.alpha0 - g.incidence + dal
    return CLmax, alpha, {"A_max": A_max, "parameter": (C1 + 1.0) * g.A * cos_le}


def stall_of(g, vehicle, CLa: float, CL_of_alpha, alpha_fit_hi: float) -> Stall:
    """The stall of ``g``; ``CL_of_alpha(a)`` = the data's CL (mid regime) valid up to
    ``alpha_fit_hi`` (rad); beyond it, its linear continuation is used."""
    CLmax, a_dat, det = datcom_clmax(g, vehicle, CLa)
    h = 1e-4
    s_hi = (CL_of_alpha(alpha_fit_hi) - CL_of_alpha(alpha_fit_hi - h)) / h

    def cl(a):
        if a <= alpha_fit_hi:
            return CL_of_alpha(a)
        return CL_of_alpha(alpha_fit_hi) + s_hi * (a - alpha_fit_hi)

    # the angle at which the data's CL reaches CLmax (bisection; CL rises monotonically)
    lo, hi = 0.0, a_dat
    if cl(hi) <= CLmax:
        a_cl = a_dat
    else:
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if cl(mid) < CLmax else (lo, mid)
        a_cl = 0.5 * (lo + hi)
    a_s = min(a_dat, a_cl)
    post = vehicle.si("aero.stall.alpha_max_post")
    if not a_s < post < math.pi / 2:
        raise VehicleDataError(
            f"aero.stall.alpha_max_post = {math.degrees(post):g} deg must lie between the "
            f"stall angle {math.degrees(a_s):.2f} deg and 90 deg"
        )
    return Stall(
        low_aspect_ratio=g.A <= det["A_max"],
        criterion_A_max=det["A_max"],
        parameter=det["parameter"],
        dy=26.0 * g.tc,
        CLmax=CLmax,
        alpha_CLmax_datcom=a_dat,
        alpha_stall=a_s,
        CL_at_stall=cl(a_s),
        alpha_max_post=post,
        blend_width=vehicle.si("aero.stall.blend_width"),
        CN90=vehicle.si("aero.stall.CN90"),
    )


def smoothstep(t: float) -> float:
    """0 for t <= 0, 1 for t >= 1, 3t^2 - 2t^3 between (C1-continuous)."""
    if t <= 0.0:
        return 0.0
    if t >= 1.0:
        return 1.0
    return t * t * (3.0 - 2.0 * t)


def post_stall(
    alpha: float, alpha_s: float, CL_s: float, CD_s: float, Cm_s: float, CN90: float, width: float
) -> tuple[float, float, float]:
    """(CL, CD, Cm) at alpha >= alpha_s (rad) from the values at the stall angle (module
    doc)."""
    s = smoothstep((alpha - alpha_s) / width)
    sa, ca = math.sin(alpha), math.cos(alpha)
    ss = math.sin(alpha_s)
    CL = (1.0 - s) * CL_s + s * CN90 * sa * ca
    CD = CD_s + CN90 * (sa * sa - ss * ss)
    return CL, CD, Cm_s
