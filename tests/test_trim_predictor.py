"""A sweep's first guess (ftv.trim.predictor): the curve through the last trims.

* ``extrapolate`` against closed forms: the cubic through four collinear points of a
  cubic z(u) gives z at a fifth exactly (to round-off), the parabola through three of a
  quadratic and the secant through two of a linear one likewise; a point off the line,
  behind the last one or too far ahead gives
  no guess; a coordinate that is 0 at a kept point (a channel off) keeps its last value.
* a sweep of cruise trims on the default system's FMUs started from the curve against the
  same sweep started from the last trim (the path before it: ``SweepStart.guess`` and
  ``predictor.nearest`` giving
  nothing): every trim feasible and verified with residuals within the trim tolerance
  (1e-10) in both, states and controls the same within 1e-8 (relative, at least 1 unit:
  the residual tolerance moves a solution by ~1e-10), and fewer plant evaluations.
"""

from __future__ import annotations

import math

import pytest

from ftv.trim import predictor
from ftv.trim.predictor import extrapolate


def _z(u: float) -> list[float]:
    """A quadratic and a linear coordinate, and one that is off (0) throughout."""
    return [0.3 - 0.7 * u + 0.05 * u * u, 2.0 + 0.25 * u, 0.0]


def _p(u: float) -> tuple[float, ...]:
    """A point on a line through 3-D space, u along it (a speed and altitude sweep)."""
    return (40.0 + 0.5 * u, 1000.0 - 2.0 * u, 0.1)


def test_parabola_through_three_points_is_exact_for_a_quadratic():
    kept = [(_p(u), _z(u)) for u in (0.0, 1.0, 2.0)]
    for u in (2.5, 3.0, 4.0):  # up to MAX_AHEAD = 2 steps ahead
        got = extrapolate(kept, _p(u))
        assert got is not None
        assert got[0] == pytest.approx(_z(u)[0], rel=0, abs=1e-12)
        assert got[1] == pytest.approx(_z(u)[1], rel=0, abs=1e-12)
        assert got[2] == 0.0


def test_cubic_through_four_points_is_exact_for_a_cubic():
    def z(u):
        return [1.0 - 0.2 * u + 0.03 * u**2 - 0.004 * u**3]

    kept = [(_p(u), z(u)) for u in (-1.0, 0.5, 1.0, 2.0)]  # uneven steps
    for u in (2.5, 4.0):
        assert extrapolate(kept, _p(u))[0] == pytest.approx(z(u)[0], rel=0, abs=1e-12)
    # the oldest point off the line: the parabola through the last three
    bent = [((0.0, 0.0, 0.0), [5.0]), *kept[1:]]
    par = extrapolate(bent, _p(3.0))[0]
    assert par - z(3.0)[0] == pytest.approx(0.004 * (3 - 0.5) * (3 - 1) * (3 - 2), rel=1e-9)


def test_secant_through_two_points_is_exact_for_a_line():
    kept = [(_p(u), _z(u)) for u in (1.0, 2.0)]
    got = extrapolate(kept, _p(3.0))
    assert got[1] == pytest.approx(_z(3.0)[1], rel=0, abs=1e-12)
    # the quadratic coordinate: the secant's error is the interpolation remainder,
    # -c (u - 1)(u - 2) = -0.05 * 2 * 1 at u = 3
    assert got[0] - _z(3.0)[0] == pytest.approx(-0.1, rel=1e-9)
    # a third point off the line: the secant through the last two, not a parabola
    bent = [((0.0, 0.0, 0.0), [9.0, 9.0, 0.0]), *kept]
    assert extrapolate(bent, _p(3.0)) == got


def test_no_guess_off_the_line_behind_or_too_far():
    kept = [(_p(u), _z(u)) for u in (0.0, 1.0, 2.0)]
    assert extrapolate(kept, (41.5, 995.0, 0.1)) is None  # off the line (altitude)
    assert extrapolate(kept, _p(1.5)) is None  # behind the last point
    assert extrapolate(kept, _p(2.0)) is None  # the last point itself
    assert extrapolate(kept, _p(2.0 + predictor.MAX_AHEAD + 0.01)) is None
    assert extrapolate(kept[-1:], _p(3.0)) is None  # one trim: nothing to go on
    assert extrapolate(kept, _p(3.0)[:2]) is None  # another form of point


def test_a_channel_off_at_a_kept_point_keeps_its_last_value():
    kept = [(_p(u), [_z(u)[0], 0.0 if u == 0.0 else 0.4 + u]) for u in (0.0, 1.0, 2.0)]
    got = extrapolate(kept, _p(3.0))
    assert got[1] == 2.4
    assert got[0] == pytest.approx(_z(3.0)[0], abs=1e-12)


def _sweep(ssp):
    from ftv.master.system import CoSimSystem
    from ftv.trim.session import TrimSession

    with CoSimSystem(ssp) as system:
        session = TrimSession(system)
        out = []
        for i in range(24):
            V = 150 / 3.6 + i * 0.75  # m/s, an even sweep (bench/targets_cruise.toml's step)
            res = session.trim_phase("cruise", V)
            out.append((res.feasible, res.verified, res.max_residual, res.state,
                        dict(res.controls), res.evaluations))  # fmt: skip
    return out


def test_a_sweep_from_the_curve_trims_as_the_sweep_from_the_last_trim(ctat_ssp, monkeypatch):
    monkeypatch.setattr(predictor.SweepStart, "guess", lambda self, key, spec: None)
    monkeypatch.setattr(predictor, "nearest", lambda history, p: None)  # the last trim
    plain = _sweep(ctat_ssp)
    monkeypatch.undo()
    curve = _sweep(ctat_ssp)
    for a, b in zip(curve, plain, strict=True):
        assert a[0] and a[1] and b[0] and b[1]
        assert a[2] <= 1e-10 and b[2] <= 1e-10
        for x, y in zip(a[3], b[3], strict=True):
            assert math.isclose(x, y, rel_tol=1e-8, abs_tol=1e-8)
        for k in b[4]:
            assert math.isclose(a[4][k], b[4][k], rel_tol=1e-8, abs_tol=1e-8)
    n_curve, n_plain = sum(r[5] for r in curve), sum(r[5] for r in plain)
    assert n_curve < n_plain, (n_curve, n_plain)
