"""Aerodynamics of the ftv physics core: DATCOM-style derivatives by speed regime.

- :mod:`.datcom`: estimation from the geometry of ``aero.toml`` (:func:`derive` ->
  :class:`AeroData`, seed Table 3 derivatives as alpha polynomials per regime);
- :mod:`.vlm`: the vortex lattice of wing and fin (rates, sideslip), the second method;
- :mod:`.methods`: both methods side by side and the one used per derivative
  (``aero.method.*`` in aero.toml);
- :mod:`.stall`: CLmax and the stall angle (DATCOM 4.1.3.4), the post-stall shape;
- :mod:`.data`: :class:`AeroData`, the data set (polynomials per regime) that
  :mod:`.cache` stores;
- :mod:`.model`: :class:`AeroModel`, the fast evaluator the airframe calls
  (``coefficients(alpha, beta, mach, V, p, q, r, alpha_dot, beta_dot, delta)``).

The estimation (``derive``, ``helmbold_cla``) is imported on first use: an FMU that reads
the cached data never loads it.
"""

from .data import POLY_NAMES, REGIMES, TABLE3_NAMES, AeroData
from .model import AeroEnvelopeError, AeroModel


def __getattr__(name: str):
    if name in ("derive", "helmbold_cla"):
        from . import datcom

        return getattr(datcom, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "POLY_NAMES",
    "REGIMES",
    "TABLE3_NAMES",
    "AeroData",
    "AeroEnvelopeError",
    "AeroModel",
    "derive",
    "helmbold_cla",
]
