"""The root of an increasing cubic on one cell of a piecewise-cubic table.

Both inverse look-ups of the propulsion tables need it: the tabulated co-flow map's
ratio for a deflection (``coflow.TabulatedCoflowMap.ratio_for_angle``) and the engine
cycle's spool speed for a turbine entry temperature (``cycle``'s line search). Plain
floats: it runs in every step of an FMU.
"""

from __future__ import annotations


def monotone_cubic_root(c0, c1, c2, c3, target, h, g0, gh, tol, iterations) -> float:
    """Root t in [0, h] of the increasing cubic ((c0 t + c1) t + c2) t + c3 = target.

    ``g0`` and ``gh`` are the residuals at 0 and h (g0 <= 0 <= gh brackets the root).
    Newton's method from the secant start, each step kept inside the shrinking bracket by
    bisection (so it converges on any monotone cubic); it stops at an exact root, at a
    step of at most ``tol``, or after ``iterations`` steps.
    """
    lo, hi = 0.0, h
    t = h * (-g0) / (gh - g0) if gh != g0 else 0.5 * h
    for _ in range(iterations):
        g = ((c0 * t + c1) * t + c2) * t + c3 - target
        if g == 0.0:
            return t
        if g > 0.0:
            hi = t
        else:
            lo = t
        dg = (3.0 * c0 * t + 2.0 * c1) * t + c2
        tn = t - g / dg if dg > 0.0 else 0.5 * (lo + hi)
        if not lo <= tn <= hi:
            tn = 0.5 * (lo + hi)
        if abs(tn - t) <= tol:
            return tn
        t = tn
    return t
