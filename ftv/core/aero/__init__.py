"""Aerodynamics of the ftv physics core: DATCOM-style derivatives by speed regime.

- :mod:`.datcom`: estimation from the geometry of ``aero.toml`` (:func:`derive` ->
  :class:`AeroData`, seed Table 3 derivatives as alpha polynomials per regime);
- :mod:`.vlm`: the vortex lattice of wing and fin (rates, sideslip), the second method;
- :mod:`.methods`: both methods side by side and the one used per derivative
  (``aero.method.*`` in aero.toml);
- :mod:`.stall`: CLmax and the stall angle (DATCOM 4.1.3.4), the post-stall shape;
- :mod:`.model`: :class:`AeroModel`, the fast evaluator the airframe calls
  (``coefficients(alpha, beta, mach, V, p, q, r, alpha_dot, beta_dot, delta)``).
"""

from .datcom import POLY_NAMES, REGIMES, TABLE3_NAMES, AeroData, derive, helmbold_cla
from .model import AeroEnvelopeError, AeroModel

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
