"""International Standard Atmosphere (ISO 2533 / ICAO Doc 7488), 0-20 km geopotential.

The seed flies below 1500 m; the model covers the troposphere (lapse -6.5 K/km up to
11 km) and the lower stratosphere (isothermal to 20 km) so that studies may go beyond.
"""

from __future__ import annotations

import math
from typing import NamedTuple

T0_K = 288.15  #: sea-level temperature, ISA
P0_PA = 101325.0  #: sea-level pressure, ISA
R_AIR = 287.05287  #: specific gas constant of dry air, J/(kg K) (ISA)
GAMMA_AIR = 1.4  #: ratio of specific heats of air
G0 = 9.80665  #: standard gravity, m/s^2
LAPSE_K_PER_M = -0.0065  #: troposphere lapse rate, K/m
H_TROPOPAUSE_M = 11000.0
H_MIN_M = -500.0
H_MAX_M = 20000.0

_T11 = T0_K + LAPSE_K_PER_M * H_TROPOPAUSE_M
_P11 = P0_PA * (_T11 / T0_K) ** (-G0 / (LAPSE_K_PER_M * R_AIR))


class AtmosphereRangeError(ValueError):
    """Altitude outside the model's range (or NaN)."""


class AtmosphereState(NamedTuple):
    """Ambient state at one altitude (SI)."""

    T_K: float
    p_Pa: float
    rho_kg_m3: float
    a_m_s: float


def isa(h_m: float) -> AtmosphereState:
    """ISA temperature, pressure, density and speed of sound at geopotential altitude h_m.

    Raises AtmosphereRangeError outside [-500, 20000] m (and for NaN).
    """
    if not (H_MIN_M <= h_m <= H_MAX_M):
        raise AtmosphereRangeError(
            f"altitude {h_m!r} m is outside the ISA model range [{H_MIN_M:g}, {H_MAX_M:g}] m; "
            "check the altitude input (NED: altitude = -z)"
        )
    if h_m <= H_TROPOPAUSE_M:
        T = T0_K + LAPSE_K_PER_M * h_m
        p = P0_PA * (T / T0_K) ** (-G0 / (LAPSE_K_PER_M * R_AIR))
    else:
        T = _T11
        p = _P11 * math.exp(-G0 * (h_m - H_TROPOPAUSE_M) / (R_AIR * _T11))
    rho = p / (R_AIR * T)
    return AtmosphereState(T, p, rho, math.sqrt(GAMMA_AIR * R_AIR * T))
