"""The aerodynamic data set of the CTAT: every derivative per speed regime as a polynomial
in alpha (what :mod:`.datcom` derives, :mod:`.cache` stores and :class:`.model.AeroModel`
evaluates).

A module of its own so that an FMU reading the cached data (the airframe) imports only
this and the evaluator, not the estimation methods (DATCOM, the vortex lattice, the stall
model: ~35 ms of its first instantiation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: degree of every alpha polynomial (ascending powers of alpha in rad)
POLY_DEGREE = 6
#: names of the three speed regimes, in Mach order
REGIMES = ("low", "mid", "high")

#: the polynomial sets kept per regime. "CL", "CD", "Cm" are the static coefficients
#: (their value and slope at alpha = 0 are CL0, CLa, ... of seed Table 3); the rest are
#: derivatives, each itself a polynomial in alpha.
POLY_NAMES = (
    "CL", "CLad", "CLq", "CLu", "CLd",
    "CD", "CDad", "CDq", "CDu", "CDd",
    "Cm", "Cmad", "Cmq", "Cmu", "Cmd",
    "Cl0", "Clb", "Clbd", "Clp", "Clr", "Cld",
    "Cn0", "Cnb", "Cnbd", "Cnp", "Cnr", "Cnd",
    "CY0", "CYb", "CYbd", "CYp", "CYr", "CYd",
)  # fmt: skip

#: the 36 derivatives of seed Table 3, in its order
TABLE3_NAMES = (
    "CL0", "CLa", "CLad", "CLq", "CLu", "CLd",
    "CD0", "CDa", "CDad", "CDq", "CDu", "CDd",
    "Cm0", "Cma", "Cmad", "Cmq", "Cmu", "Cmd",
    "Cl0", "Clb", "Clbd", "Clp", "Clr", "Cld",
    "Cn0", "Cnb", "Cnbd", "Cnp", "Cnr", "Cnd",
    "CY0", "CYb", "CYbd", "CYp", "CYr", "CYd",
)  # fmt: skip


@dataclass(frozen=True)
class AeroData:
    """The CTAT aerodynamic data: per speed regime, every derivative as a polynomial in
    alpha.

    ``coeffs[name]`` is an array of shape (3, POLY_DEGREE + 1): row k = regime
    ``REGIMES[k]`` ("low" Ma < mach_bounds[0], "mid", "high" Ma > mach_bounds[1]),
    column j = coefficient of alpha**j, alpha in rad. Names: :data:`POLY_NAMES`.
    "CL", "CD", "Cm" are the static coefficients at the regime's representative Mach
    ``mach_rep[k]``; "CLu", "CDu", "Cmu" are Ma dC/dMa there (seed Table 3's speed
    derivatives); a model applies them as C += C_u (Ma^2 - Ma_r^2)/(2 Ma_r^2), the
    first-order expansion in Ma^2 that Prandtl-Glauert compressibility has. Rate and
    alpha-dot derivatives are per non-dimensional rate (p b/2V, q cbar/2V, r b/2V,
    alpha_dot cbar/2V, beta_dot b/2V); beta and control derivatives per rad.

    ``info[name]`` holds the scalars behind the estimate per regime (CLa, x_np, static
    margin, CD0 build-up, Oswald e, fin and body parts, ...), for the report.
    """

    coeffs: dict[str, np.ndarray]
    mach_bounds: tuple[float, float]
    mach_rep: tuple[float, float, float]
    blend_half_width: float
    alpha_range: tuple[float, float]
    beta_max: float
    mach_max: float
    S: float
    b: float
    cbar: float
    info: dict[str, tuple[float, float, float]]
    fit_residual: float = 0.0

    def value(self, name: str, regime: int, alpha: float) -> float:
        """Polynomial ``name`` of regime index ``regime`` at alpha (rad)."""
        from numpy.polynomial import polynomial as P  # the report's, not an FMU's

        return float(P.polyval(alpha, self.coeffs[name][regime]))

    def table(self) -> dict[str, dict[str, list[float]]]:
        """name -> regime name -> polynomial coefficients (ascending powers of alpha in
        rad), for the report."""
        return {
            name: {REGIMES[k]: [float(c) for c in arr[k]] for k in range(3)}
            for name, arr in self.coeffs.items()
        }

    def table3(self, alpha: float = 0.0) -> dict[str, tuple[float, float, float]]:
        """Seed Table 3's 36 derivatives at ``alpha`` (rad) per regime (low, mid, high):
        CL0/CD0/Cm0 = static coefficient at alpha; CLa/CDa/Cma = its alpha slope (1/rad)."""
        from numpy.polynomial import polynomial as P

        out: dict[str, tuple[float, float, float]] = {}
        for name in TABLE3_NAMES:
            vals = []
            for k in range(3):
                if name in ("CL0", "CD0", "Cm0"):
                    vals.append(self.value(name[:-1], k, alpha))
                elif name in ("CLa", "CDa", "Cma"):
                    d = P.polyder(self.coeffs[name[:-1]][k])
                    vals.append(float(P.polyval(alpha, d)))
                else:
                    vals.append(self.value(name, k, alpha))
            out[name] = tuple(vals)
        return out
