"""A grid's point off the sweep's line (ftv.trim.predictor): the start from the kept trim
nearest it, on the polynomial along that axis.

* ``nearest`` and ``along_axis`` against hand-worked grids: a row's first point picks the
  previous row's first point (same bank: one coordinate, one step), not the previous
  row's last (two coordinates); a chunk that starts inside a row picks the kept point
  fewest grid steps away; ``along_axis`` through two or three kept points on a line
  gives a linear or quadratic z exactly (to round-off).
* a small turn grid (3 speeds x 4 banks, the study's order: speed outer, bank inner) on
  the default system's FMUs, warm-started as a study chunk is, against every point
  trimmed cold in a fresh session (a second start that shares nothing with the warm
  ones): every trim feasible and verified, residuals within the trim tolerance 1e-10,
  states and controls the same within 1e-8 (relative, at least 1 unit); and the rows'
  first points take fewer plant evaluations than from the previous row's last trim (the
  start before this one).
* the chunking property of ``ftv study run``: a chunk run after other trims and
  ``clear_warm_starts`` gives the results of the same chunk in a fresh session, the same
  plant evaluations and states within 1e-12 (relative, at least 1 unit).
"""

from __future__ import annotations

import math

import pytest

from ftv.master.system import CoSimSystem
from ftv.trim import predictor
from ftv.trim.predictor import along_axis, nearest
from ftv.trim.session import TrimSession

DEG = math.pi / 180


def _grid(speeds, banks, z):
    """History triples of a grid in the study's order (speed outer, bank inner); a point
    is (V, h, mu) with h = 0 throughout."""
    return [((v, 0.0, b), z(v, b), None) for v in speeds for b in banks]


def test_a_rows_first_point_starts_from_the_previous_rows_first():
    hist = _grid((50.0, 52.5), (0.0, 0.1, 0.2, 0.3), lambda v, b: [v, b])
    assert nearest(hist, (55.0, 0.0, 0.0)) == 4  # (52.5, 0): not the last, (52.5, 0.3)
    # a chunk starting inside a row: the kept point fewest grid steps away in bank
    assert nearest(hist[2:4], (52.5, 0.0, 0.0)) == 0  # (50, 0.2), not (50, 0.3)
    # equally near: the newest
    twin = [((1.0, 0.0, 0.0), [1.0], None), ((3.0, 0.0, 0.0), [3.0], None)]
    assert nearest(twin, (2.0, 0.0, 0.0)) == 1
    assert nearest([], (2.0, 0.0, 0.0)) is None
    assert nearest(twin, (2.0, 0.0)) is None  # another form of point


def test_along_the_other_axis_the_polynomial_is_exact():
    def z(v, b):  # linear and quadratic in V, and a coordinate set by the bank alone
        return [0.3 - 0.02 * v, 1e-3 * (v - 40.0) ** 2, 5.0 * b + 1.0]

    p = (57.5, 0.0, 0.0)
    two = _grid((52.5, 55.0), (0.0, 0.1), z)
    k = nearest(two, p)
    got = along_axis(two, k, p)
    want = z(57.5, 0.0)
    assert got[0] == pytest.approx(want[0], rel=0, abs=1e-12)
    # the secant through V = 52.5, 55: off by the remainder c (x - 52.5)(x - 55)
    assert got[1] - want[1] == pytest.approx(-1e-3 * 5.0 * 2.5, rel=1e-9)
    three = _grid((50.0, 52.5, 55.0), (0.0, 0.1), z)
    got = along_axis(three, nearest(three, p), p)
    for a, b in zip(got, want, strict=True):
        assert a == pytest.approx(b, rel=0, abs=1e-12)
    # nothing else on the line: the nearest point's own z
    lone = _grid((55.0,), (0.0, 0.1), z)
    assert along_axis(lone, nearest(lone, p), p) == z(55.0, 0.0)


SPEEDS = (180 / 3.6, 188.4 / 3.6, 196.8 / 3.6)  # m/s, bench/targets_turn.toml's step
BANKS = tuple(j * 45 / 19 * DEG for j in range(4))  # rad, its first four banks


def _chunk(session, points, **kw):
    """Trim the turn ``points`` in order after forgetting the warm starts (a study
    chunk): (feasible, verified, max residual, state, controls, chi_dot, evaluations)."""
    session.clear_warm_starts()
    out = []
    for V, mu in points:
        r = session.trim_phase("turn", V, bank=mu, **kw)
        out.append((r.feasible, r.verified, r.max_residual, list(r.state), dict(r.controls),
                    r.condition.chi_dot, r.evaluations))  # fmt: skip
    return out


def _same(a, b, tol):
    assert a[0] and a[1] and b[0] and b[1]
    assert a[2] <= 1e-10 and b[2] <= 1e-10
    for x, y in zip(a[3], b[3], strict=True):
        assert math.isclose(x, y, rel_tol=tol, abs_tol=tol)
    for k in b[4]:
        assert math.isclose(a[4][k], b[4][k], rel_tol=tol, abs_tol=tol)
    assert math.isclose(a[5], b[5], rel_tol=tol, abs_tol=tol)


def test_a_turn_grid_from_the_nearest_trim_gives_the_cold_trims(ctat_ssp, monkeypatch):
    points = [(V, mu) for V in SPEEDS for mu in BANKS]
    with CoSimSystem(ctat_ssp) as system:
        session = TrimSession(system)
        warm = _chunk(session, points)
        cold = [_chunk(session, [p], warm=False)[0] for p in points]
        # the start before: off the sweep's line, the last trim of the form
        monkeypatch.setattr(predictor, "nearest", lambda history, p: None)
        before = _chunk(session, points)
    for a, b in zip(warm, cold, strict=True):
        _same(a, b, 1e-8)
    firsts = range(len(BANKS), len(points), len(BANKS))  # each row's first but the first
    n_new, n_before = (sum(r[k][6] for k in firsts) for r in (warm, before))
    assert n_new < n_before, (n_new, n_before)


def test_a_chunk_after_other_trims_gives_the_chunk_alone(ctat_ssp):
    points = [(V, mu) for V in SPEEDS for mu in BANKS]
    with CoSimSystem(ctat_ssp) as a, CoSimSystem(ctat_ssp) as b:
        busy, fresh = TrimSession(a), TrimSession(b)
        _chunk(busy, points[:6])  # the chunk before, ending inside a row
        after = _chunk(busy, points[6:])
        alone = _chunk(fresh, points[6:])
    for x, y in zip(after, alone, strict=True):
        _same(x, y, 1e-12)
        assert x[6] == y[6]
