"""A sweep's first guess: the curve through the last trims of the same form.

A study sweeps a condition in even steps (400 speeds, a row of bank angles), and each
trim starts from the one before (``TrimSession``'s warm start: its solution and its
Jacobian). When the point moves on along the line through the last two points, the
solutions move on along a smooth curve: the polynomial through the last k solutions on
the line (k <= ``KEPT`` = 4: the cubic; the parabola, the secant at a sweep's start) is
off by O(step^k), where the last solution is off by O(step), so Broyden's iterations
from it take fewer plant evaluations to the same tolerance (issue 30, 400 cruise trims in
chunks of 64, plant evaluations a trim: 7.00 from the last trim, 6.05 from the secant,
5.4 from the parabola, 4.65 from the cubic; the first residual of a warm trim ~0.1,
~1e-3, ~2e-5, ~5e-7 m/s^2). The
trim still converges to the solver's tolerance and is verified from scratch: the guess
changes where the iterations start, not what they must reach
(tests/test_trim_predictor.py compares the results with the plain warm start's).

A point is its fixed quantities: the condition's fields that are not free and the fixed
controls (SI). The curve is used only when the new point lies on the line through the
last two, ahead of the last by at most ``MAX_AHEAD`` of their step (and goes through the
earlier ones that lie on the line behind them); any other point (another row of a grid,
a step back) starts from the last trim, as before.
"""

from __future__ import annotations

import math

from .solver import CONDITION_NAMES, TrimResult, TrimSpec

__all__ = ["MAX_AHEAD", "SweepStart", "extrapolate", "point_of"]

#: the farthest ahead of the last point (in steps of the last two) the curve extrapolates
MAX_AHEAD = 2.0
#: how far off the line through the last two points a point may lie (relative to the
#: larger of the two distances) and still be on it: round-off of an even sweep
_ON_LINE = 1e-9
#: the trims of a form kept: a cubic's four
KEPT = 4


def point_of(spec: TrimSpec) -> tuple[float, ...]:
    """The fixed quantities of a trim: the condition's non-free fields, then the fixed
    controls by name (SI)."""
    fixed = [float(getattr(spec.condition, n)) for n in CONDITION_NAMES if n not in spec.free]
    return (*fixed, *(float(spec.controls[k]) for k in sorted(spec.controls)))


def _along(origin, d, n: float, p) -> float | None:
    """Where ``p`` lies on the line ``origin + u d`` (``n`` = d.d): u, or None if off it."""
    w = [b - a for a, b in zip(origin, p, strict=True)]
    u = math.fsum(a * b for a, b in zip(d, w, strict=True)) / n
    off = math.fsum((b - u * a) ** 2 for a, b in zip(d, w, strict=True))
    scale = max(n, math.fsum(x * x for x in w))
    return u if math.isfinite(u) and off <= _ON_LINE**2 * scale else None


def extrapolate(kept: list, p) -> list[float] | None:
    """z at point ``p`` on the polynomial (in the distance along the line) through the
    (point, z) pairs ``kept`` (oldest first) that lie on the line through the last two,
    each behind the ones after it: the cubic through four, the parabola through three,
    the secant through two. None when fewer than two are
    kept, or ``p`` is not on the line ahead of the last point by at most ``MAX_AHEAD``
    of the last step. A coordinate that is exactly 0 at any of them (a secondary-flow
    channel off: no flow) keeps its last value."""
    if len(kept) < 2 or any(len(q) != len(p) for q, _ in kept):
        return None
    (p1, _), (p2, z_last) = kept[-2:]
    d = [b - a for a, b in zip(p1, p2, strict=True)]
    n = math.fsum(x * x for x in d)
    if not (n > 0.0 and math.isfinite(n)):
        return None
    x = _along(p2, d, n, p)
    if x is None or not 0.0 < x <= MAX_AHEAD:
        return None
    nodes = [(-1.0, kept[-2][1]), (0.0, z_last)]
    for q, z in reversed(kept[:-2]):  # earlier points, each behind the ones after it
        u = _along(p2, d, n, q)
        if u is None or not u < nodes[0][0]:
            break
        nodes.insert(0, (u, z))
    weights = []
    for i, (ui, _) in enumerate(nodes):  # Lagrange's basis at x
        w = 1.0
        for j, (uj, _) in enumerate(nodes):
            if j != i:
                w *= (x - uj) / (ui - uj)
        weights.append(w)
    zs = [z for _, z in nodes]
    out = []
    for k, last in enumerate(z_last):
        vals = [z[k] for z in zs]
        out.append(last if 0.0 in vals else math.fsum(w * v for w, v in zip(weights, vals)))
    return out


class SweepStart:
    """The points and solutions of the last ``KEPT`` feasible trims of each form."""

    def __init__(self) -> None:
        self._last: dict[tuple, list[tuple[tuple[float, ...], list[float]]]] = {}

    def clear(self) -> None:
        self._last.clear()

    def note(self, key: tuple, spec: TrimSpec, res: TrimResult) -> None:
        """Keep a feasible trim of form ``key``."""
        if res.z is None:
            return
        kept = self._last.setdefault(key, [])
        kept.append((point_of(spec), [float(v) for v in res.z]))
        del kept[:-KEPT]

    def guess(self, key: tuple, spec: TrimSpec) -> list[float] | None:
        """The curve's z for ``spec`` (None: none, start from the last trim)."""
        kept = self._last.get(key)
        if not kept or len(kept[-1][1]) != len(spec.free):
            return None
        return extrapolate(kept, point_of(spec))
