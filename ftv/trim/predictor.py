"""A sweep's first guess: the curve through the last trims of the same form.

A study sweeps a condition in even steps (400 speeds, a row of bank angles), and each
trim starts from the one before (``TrimSession``'s warm start: its solution and its
Jacobian). When the point moves on along the line through the last two points, the
solutions move on along a smooth curve: the polynomial through the last k solutions on
the line (k <= ``KEPT`` = 5: the quartic; the cubic, parabola, secant at a sweep's start) is
off by O(step^k), where the last solution is off by O(step), so Broyden's iterations
from it take fewer plant evaluations to the same tolerance (issue 30, 400 cruise trims in
chunks of 64, plant evaluations a trim: 7.00 from the last trim, 6.05 from the secant,
5.4 from the parabola, 4.65 from the cubic, 4.37 from the quartic (a sixth point:
4.5); the first residual of a warm trim ~0.1, ~1e-3, ~2e-5, ~5e-7 m/s^2; the turn
sweep 20 x 20, 8.64 -> 8.32 from the cubic to the quartic). The
trim still converges to the solver's tolerance and is verified from scratch: the guess
changes where the iterations start, not what they must reach
(tests/test_trim_predictor.py compares the results with the plain warm start's).

A point is its fixed quantities: the condition's fields that are not free and the fixed
controls (SI). The curve is used only when the new point lies on the line through the
last two, ahead of the last by at most ``MAX_AHEAD`` of their step (and goes through the
earlier ones that lie on the line behind them); any other point (another row of a grid,
a step back) starts from the kept trim nearest it (``nearest``: the fewest coordinates
differing, then the fewest grid steps), with its Jacobian, and z on the polynomial
through the kept trims on the line from the point through that one (``along_axis``): a
turn grid's row of banks starts at bank 0 from the previous row's bank 0, on the curve
along the speed axis, not from the previous row's last bank (turn sweep 20 x 20 in
chunks of 64, plant evaluations of a row's first point 43.8 -> 20.7, a trim 9.61 ->
8.64 with the cubic). A trim whose channel the zero-flow re-solve turned off is kept at the solution
with the channel free (on the smooth branch its neighbours, the channel on, lie on).
The kept trims go with ``clear``: a study chunk's starts come from the chunk alone.

On a grid of more than one axis the curve along the point's line is corrected by its
miss on the line beside it (``corrected``: a turn row's banks from the row before, one
speed back; turn sweep 7.58 -> 7.32 plant evaluations a trim). The first Jacobian is
not the last trim's Broyden-updated one (Broyden corrects J only along the steps taken:
20-50 % off in the columns a cruise sweep never probes, and the steps then shrank the
residual by 0.3-0.6 each) but the kept finite-difference Jacobians' (``jacobian_at``:
the line through the last two, else the nearest, a fresh one past ``JAC_STEPS`` grid
steps); with the solver's step evaluated from scratch near convergence (it is then the
verification, ``TrimSolver.FRESH_BELOW``), the 400-point cruise study takes 3.05 plant
evaluations a trim, was 4.33 (tests/test_trim_sweep_jacobian.py).
"""

from __future__ import annotations

import math
from dataclasses import replace
from operator import mul

import numpy as np

from .solver import CONDITION_NAMES, TrimResult, TrimSpec

__all__ = [
    "HISTORY", "JAC_STEPS", "MAX_AHEAD", "SweepStart", "along_axis", "extrapolate",
    "jacobian_at", "nearest", "point_of",
]  # fmt: skip

#: the farthest ahead of the last point (in steps of the last two) the curve extrapolates
MAX_AHEAD = 2.0
#: how far off the line through the last two points a point may lie (relative to the
#: larger of the two distances) and still be on it: round-off of an even sweep
_ON_LINE = 1e-9
#: the trims of a form the curve goes through: a quartic's five
KEPT = 5
#: the trims of a form kept as starts for points off the sweep's line (a chunk of a study)
HISTORY = 64
#: a trim starts from the finite-difference Jacobians of kept trims (``jacobian_at``) no
#: more than this many grid steps away; farther, it makes a fresh one at its start
JAC_STEPS = 8.0
#: the finite-difference Jacobians a trim's first one goes through (2: the line)
JAC_KEPT = 2


def point_of(spec: TrimSpec) -> tuple[float, ...]:
    """The fixed quantities of a trim: the condition's non-free fields, then the fixed
    controls by name (SI)."""
    fixed = [float(getattr(spec.condition, n)) for n in CONDITION_NAMES if n not in spec.free]
    return (*fixed, *(float(spec.controls[k]) for k in sorted(spec.controls)))


def _along(origin, d, n: float, p) -> float | None:
    """Where ``p`` lies on the line ``origin + u d`` (``n`` = d.d): u, or None if off it."""
    w = [b - a for a, b in zip(origin, p, strict=True)]
    u = sum(map(mul, d, w)) / n  # (plain sums: a test of geometry, run for every node)
    r = [b - u * a for a, b in zip(d, w, strict=True)]
    scale = max(n, sum(map(mul, w, w)))
    return u if math.isfinite(u) and sum(map(mul, r, r)) <= _ON_LINE**2 * scale else None


def extrapolate(kept: list, p) -> list[float] | None:
    """z at point ``p`` on the polynomial (in the distance along the line) through the
    (point, z) pairs ``kept`` (oldest first) that lie on the line through the last two,
    each behind the ones after it: the quartic through five, the cubic through four, the
    parabola through three,
    the secant through two. None when fewer than two are
    kept, or ``p`` is not on the line ahead of the last point by at most ``MAX_AHEAD``
    of the last step. A coordinate that is exactly 0 at any of them (a secondary-flow
    channel off: no flow) keeps its last value."""
    return _extrapolate(kept, p)[0]


def _extrapolate(kept: list, p) -> tuple[list[float] | None, int]:
    """:func:`extrapolate`'s z, and how many of the last ``kept`` it goes through."""
    line = _line_nodes(kept, p)
    if line is None:
        return None, 0
    x, nodes = line
    return _on_curve(nodes, x), len(nodes)


def _line_nodes(kept: list, p) -> tuple[float, list] | None:
    """(x, nodes) of :func:`extrapolate`: ``p``'s place on the line through the last two
    of ``kept`` (in steps of theirs, the last at 0) and the (place, z) of the last ones on
    it, each behind the ones after it, oldest first; None when there is no such curve."""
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
    return x, nodes


def _on_curve(nodes: list, x: float) -> list[float]:
    """z at place ``x`` on the polynomial through ``nodes`` ((place, z), oldest first); a
    coordinate that is exactly 0 at any node keeps its last value."""
    weights = []
    for i, (ui, _) in enumerate(nodes):  # Lagrange's basis at x
        w = 1.0
        for j, (uj, _) in enumerate(nodes):
            if j != i:
                w *= (x - uj) / (ui - uj)
        weights.append(w)
    zs = [z for _, z in nodes]
    out = []
    for k, last in enumerate(zs[-1]):
        vals = [z[k] for z in zs]
        out.append(last if 0.0 in vals else math.fsum(map(mul, weights, vals)))
    return out


def _steps(history: list, p) -> list[float]:
    """Per coordinate of ``p``, the smallest non-zero distance of a kept point's from it:
    the grid's step along that axis as seen from ``p`` (1 where none differs)."""
    steps = []
    for i, pi in enumerate(p):
        d = [abs(q[i] - pi) for q, _, _ in history if q[i] != pi]
        steps.append(min(d) if d else 1.0)
    return steps


def _ranked(history: list, p, steps: list[float]) -> tuple[int | None, float]:
    """(index, grid steps from ``p``) of the entry of ``history`` ((point, ...) tuples,
    oldest first) nearest ``p``: the fewest coordinates differing, then the fewest grid
    steps (``steps`` per coordinate), then the newest; (None, inf) for no entry."""
    best, key = None, None
    for k, (q, *_) in enumerate(history):
        diff = [abs(a - b) / s for a, b, s in zip(q, p, steps, strict=True) if a != b]
        rank = (len(diff), math.fsum(diff), -k)
        if key is None or rank < key:
            best, key = k, rank
    return best, (math.inf if key is None else key[1])


def nearest(history: list, p) -> int | None:
    """The index in ``history`` ((point, z, result) triples, oldest first) of the kept
    point nearest ``p``: the fewest coordinates differing, then the fewest grid steps
    (:func:`_steps`), then the newest. None when nothing of ``p``'s form is kept."""
    if not history or any(len(q) != len(p) for q, _, _ in history):
        return None
    return _ranked(history, p, _steps(history, p))[0]


def _grid_steps(history: list, p) -> list[float]:
    """Per coordinate, the grid's step: the smallest non-zero difference of the values
    the kept points and ``p`` take (1 where they all agree)."""
    steps = []
    for i, pi in enumerate(p):
        vals = sorted({pi, *(q[i] for q, _, _ in history)})
        steps.append(min((b - a for a, b in zip(vals, vals[1:])), default=1.0))
    return steps


def jacobian_at(history: list, p, steps: list[float] | None = None):
    """The first Jacobian of a trim at ``p`` from the finite-difference Jacobians of the
    kept trims (``TrimResult.fd_jacobian``; ``history``: (point, z, result) triples,
    oldest first): the line through the last two of them where ``p`` goes on along it
    (:func:`extrapolate`, its entries as coordinates; the Jacobian moves with the
    condition: reused as it is, a neighbour's is off by ~0.5 % a step of a cruise
    sweep, on the line through two 8 steps apart by ~1e-3), else the one nearest ``p``
    (:func:`nearest`'s order). None when none lies within ``JAC_STEPS`` grid steps: the
    trim then makes a fresh one at its start. ``steps``: the grid's step per coordinate
    (default :func:`_grid_steps`; ``SweepStart`` keeps them as the trims come)."""
    if not history or any(len(q) != len(p) for q, _, _ in history):
        return None
    fd = [(q, r.fd_jacobian) for q, _, r in history if r.fd_jacobian is not None]
    if not fd:
        return None
    k, dist = _ranked(fd, p, steps or _grid_steps(history, p))
    if k is None or dist > JAC_STEPS:
        return None
    J = fd[k][1]
    if len(fd) >= 2 and k == len(fd) - 1 and fd[-2][1].shape == J.shape:
        nodes = [(q, list(j.ravel())) for q, j in fd[-JAC_KEPT:] if j.shape == J.shape]
        line = extrapolate(nodes, p)
        if line is not None:
            return np.array(line).reshape(J.shape)
    return np.array(J)


def along_axis(history: list, k: int, p) -> list[float]:
    """z at ``p`` from the kept point ``history[k]`` and the kept points on the line from
    ``p`` through it, behind it (:func:`extrapolate`: the polynomial through up to
    ``KEPT`` of them, oldest first); the point's own z when no other lies on that line."""
    return _along_axis(history, k, p)[0]


def _along_axis(history: list, k: int, p) -> tuple[list[float], list]:
    """:func:`along_axis`'s z, and the (point, z) pairs it goes through."""
    q, zq, _ = history[k]
    d = [b - a for a, b in zip(p, q, strict=True)]  # from p towards q: behind q is u > 1
    n = math.fsum(x * x for x in d)
    if not (n > 0.0 and math.isfinite(n)):  # the same point again
        return list(zq), [(q, zq)]
    behind = []
    for j, (o, zo, _) in enumerate(history):
        u = _along(p, d, n, o) if j != k else None
        if u is not None and u > 1.0:
            behind.append((u, o, zo))
    line, last_u = [], 1.0
    for u, o, zo in sorted(behind, key=lambda t: t[0]):  # nearest q first
        if u > last_u and len(line) < KEPT - 1:
            line.insert(0, (o, zo))
            last_u = u
    nodes = [*line, (q, zq)]
    z, m = _extrapolate(nodes, p) if line else (None, 0)
    return (list(zq), [(q, zq)]) if z is None else (z, nodes[-m:])


def corrected(kept: list, p, nodes: list, z: list[float], steps: list[float]) -> list[float]:
    """``z`` at ``p``, the curve through ``nodes`` ((point, z) pairs of ``kept``, the
    (point, z, result) triples), less that curve's error at the kept point ``p2`` nearest
    ``p`` across its line (one coordinate differing, along which the nodes all lie with
    ``p``, at most 2 grid ``steps`` away): the same curve through the nodes moved to p2's
    line gives z there off by nearly as much (a turn grid's row of banks, from the row
    before: ``z + z(p2) - curve(p2)``). ``z`` as it is when there is no such point or a
    moved node is not kept; a coordinate 0 at any of them (a channel off) as it is."""
    index = {q: zq for q, zq, _ in kept}
    best = None
    for q in index:
        diff = [i for i, (a, b) in enumerate(zip(q, p, strict=True)) if a != b]
        if len(diff) != 1 or any(n[0][diff[0]] != p[diff[0]] for n in nodes):
            continue
        dist = abs(q[diff[0]] - p[diff[0]]) / steps[diff[0]]
        if dist <= 2.0 and (best is None or dist < best[0]):
            best = (dist, q, diff[0])
    if best is None:
        return z
    _, p2, i = best
    moved = [(n[:i] + (p2[i],) + n[i + 1 :], None) for n, _ in nodes]
    if any(m not in index for m, _ in moved):
        return z
    moved = [(m, index[m]) for m, _ in moved]
    z2 = extrapolate(moved, p2) if len(moved) >= 2 else moved[0][1]
    if z2 is None:
        return z
    return [
        a if 0.0 in (a, b, c) else a + (b - c) for a, b, c in zip(z, index[p2], z2, strict=True)
    ]


class SweepStart:
    """The points, solutions and results of the last feasible trims of each form (at most
    ``HISTORY``): a trim's start."""

    def __init__(self) -> None:
        self._last: dict[tuple, list[tuple[tuple[float, ...], list[float], TrimResult]]] = {}
        #: per form, the smallest non-zero change of each coordinate from one kept trim's
        #: point to the next (inf: none yet): the grid's steps (:func:`jacobian_at`)
        self._steps: dict[tuple, list[float]] = {}

    def clear(self) -> None:
        self._last.clear()
        self._steps.clear()

    def _grid(self, key: tuple, p) -> list[float]:
        """The grid's steps seen by ``p`` of form ``key``: the kept ones, and p's own
        change from the last point (1 along a coordinate that never changed)."""
        last = self._last[key][-1][0]
        steps = self._steps.get(key) or [math.inf] * len(p)
        out = [min(s, abs(a - b)) if a != b else s for s, a, b in zip(steps, p, last, strict=True)]
        return [1.0 if math.isinf(s) else s for s in out]

    def note(self, key: tuple, spec: TrimSpec, res: TrimResult) -> None:
        """Keep a feasible trim of form ``key``: its solution, or, when it has a channel off,
        the solution with the channel at its dead-zone edge (``z`` less
        ``TrimResult.zero_flow_step``: on the smooth branch the neighbours lie on)."""
        if res.z is None:
            return
        z = res.z
        if res.zero_flow_step is not None:
            z = [a - b for a, b in zip(res.z, res.zero_flow_step, strict=True)]
        kept = self._last.setdefault(key, [])
        p, z = point_of(spec), [float(v) for v in z]
        if kept and len(kept[-1][0]) == len(p):
            steps = self._steps.get(key) or [math.inf] * len(p)
            self._steps[key] = [min(s, abs(a - b)) if a != b else s
                                for s, a, b in zip(steps, p, kept[-1][0], strict=True)]  # fmt: skip
        kept.append((p, z, res))
        del kept[:-HISTORY]

    def guess(self, key: tuple, spec: TrimSpec) -> list[float] | None:
        """The curve's z for ``spec`` (None: none, start from the last trim)."""
        kept = self._last.get(key)
        if not kept or len(kept[-1][1]) != len(spec.free):
            return None
        return extrapolate([(q, z) for q, z, _ in kept[-KEPT:]], point_of(spec))

    def start(self, key: tuple, spec: TrimSpec) -> TrimResult | None:
        """The warm start of ``spec``: the last trim of its form with the curve's z when
        the point goes on along the line of the last ones (:meth:`guess`); else the kept
        trim nearest the point (:func:`nearest`: a grid's neighbour on another axis, such
        as a row's first point after the last of the row before) with z on the polynomial
        along the line from it (:func:`along_axis`). None: nothing of the form is kept."""
        kept = self._last.get(key)
        if not kept or len(kept[-1][1]) != len(spec.free):
            return None
        p = point_of(spec)
        if len(kept[-1][0]) != len(p):
            return kept[-1][2]
        steps = self._grid(key, p)
        J = jacobian_at(kept, p, steps)
        # a grid of more than one axis: the curve along p's line corrected by its error on
        # the line beside it (:func:`corrected`)
        grid = sum(not math.isinf(s) for s in self._steps.get(key, ())) > 1
        z = self.guess(key, spec)
        if z is not None:
            if grid:
                last = [(q, z) for q, z, _ in kept[-KEPT:]]
                z = corrected(kept, p, last[-_extrapolate(last, p)[1] :], z, steps)
            return replace(kept[-1][2], z=z, jacobian=J)
        k = nearest(kept, p)
        if k is None:
            return replace(kept[-1][2], jacobian=J)
        z, nodes = _along_axis(kept, k, p)
        z = corrected(kept, p, nodes, z, steps) if grid else z
        return replace(kept[k][2], z=z, jacobian=J)
