"""A sweep's first Jacobian (ftv.trim.predictor.jacobian_at) and the step evaluated from
scratch (ftv.trim.solver: ``TrimSolver.FRESH_BELOW``).

* ``jacobian_at`` against closed forms: finite-difference Jacobians that are linear in
  the point give the Jacobian at a point ahead on their line exactly (to round-off); a
  point off the line takes the nearest one as it is; none within ``JAC_STEPS`` grid
  steps, or none kept, asks for a fresh one (None).
* a cruise sweep on the default system's FMUs started as a study chunk starts it, against
  the same sweep started as before (each trim from the last trim's Broyden-updated
  Jacobian, every converged point checked by an evaluation of its own): every trim
  feasible and verified, residuals within the trim tolerance (1e-10), states and
  controls the same within 1e-8 (relative, at least 1 unit: the residual tolerance moves
  a solution by ~1e-10), and fewer plant evaluations; each trim's derivatives against
  an evaluation from scratch made after the sweep at its state and controls (a second
  evaluation, not the solver's): within the tolerance.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from ftv.trim import predictor
from ftv.trim.predictor import JAC_STEPS, jacobian_at
from ftv.trim.solver import TrimSolver


def _J(u: float) -> np.ndarray:
    """A 2 x 2 Jacobian linear in u."""
    return np.array([[1.0 + 0.5 * u, -2.0], [0.1 + 0.25 * u, 3.0 - 0.1 * u]])


def _kept(us, fd_at=None):
    """History triples of a sweep along u (points (40 + u, 0)), with a finite-difference
    Jacobian at the u in ``fd_at`` (default every one)."""
    fd_at = us if fd_at is None else fd_at
    return [((40.0 + u, 0.0), [u], SimpleNamespace(fd_jacobian=_J(u) if u in fd_at else None))
            for u in us]  # fmt: skip


def test_a_jacobian_ahead_on_the_line_of_two_is_exact_for_a_linear_one():
    kept = _kept([0.0, 1.0, 2.0, 3.0, 4.0], fd_at=(0.0, 4.0))
    for u in (5.0, 8.0):
        np.testing.assert_allclose(jacobian_at(kept, (40.0 + u, 0.0)), _J(u), rtol=0, atol=1e-12)


def test_off_the_line_the_nearest_and_too_far_none():
    kept = _kept([0.0, 1.0, 2.0], fd_at=(0.0, 1.0))
    off = jacobian_at(kept, (42.0, 1.0))  # another altitude: off the line
    np.testing.assert_array_equal(off, _J(1.0))  # the nearest, as it is
    assert jacobian_at(kept, (41.0 + JAC_STEPS + 0.5, 0.0)) is None  # too many steps away
    assert jacobian_at(_kept([0.0, 1.0], fd_at=()), (42.0, 0.0)) is None  # none kept
    assert jacobian_at([], (42.0, 0.0)) is None


def _sweep(ssp, n: int = 20):
    from ftv.master.system import CoSimSystem
    from ftv.trim.session import TrimSession

    with CoSimSystem(ssp) as system:
        session = TrimSession(system)
        out = [session.trim_phase("cruise", 150 / 3.6 + i * 0.1875) for i in range(n)]
        plant = session.plant
        again = [plant.evaluate_fresh(r.state, r.controls).xdot for r in out]
    return out, again


def test_a_sweep_trims_as_the_sweep_from_the_last_jacobian(ctat_ssp, monkeypatch):
    monkeypatch.setattr(predictor, "jacobian_at", lambda hist, p, steps: hist[-1][2].jacobian)
    monkeypatch.setattr(TrimSolver, "FRESH_BELOW", 0.0)  # a check of its own, always
    before, _ = _sweep(ctat_ssp)
    monkeypatch.undo()
    now, again = _sweep(ctat_ssp)
    for a, b, xdot in zip(now, before, again, strict=True):
        assert a.feasible and a.verified and b.feasible and b.verified
        assert a.max_residual <= 1e-10 and b.max_residual <= 1e-10
        for x, y in zip(a.state, b.state, strict=True):
            assert math.isclose(x, y, rel_tol=1e-8, abs_tol=1e-8)
        for k in b.controls:
            assert math.isclose(a.controls[k], b.controls[k], rel_tol=1e-8, abs_tol=1e-8)
        # du, dw, dq (the cruise residuals) evaluated again from scratch
        for i in (0, 2, 4):
            assert xdot[i] == pytest.approx(a.xdot[i], rel=0, abs=1e-10)
    n_now, n_before = sum(r.evaluations for r in now), sum(r.evaluations for r in before)
    assert n_now < n_before, (n_now, n_before)


def test_the_curve_along_a_row_corrected_by_the_row_before_is_exact_across_it():
    """z(v, b) = sin(3 b) + v**2 + 0.5 v b: the curve through a row's last points misses
    sin's higher terms, which the row before (one step of v back) misses alike; the
    correction leaves only round-off (the cross term is linear in b, the v**2 constant)."""
    from ftv.trim.predictor import corrected, extrapolate

    def z(v, b):
        return [math.sin(3.0 * b) + v * v + 0.5 * v * b]

    banks = [0.1 * k for k in range(6)]
    kept = [((v, 0.0, b), z(v, b), None) for v, n in ((50.0, 6), (52.5, 5)) for b in banks[:n]]
    p = (52.5, 0.0, banks[5])
    nodes = [(q, zq) for q, zq, _ in kept[-3:]]  # the row's last three: a parabola in b
    plain = extrapolate(nodes, p)
    assert abs(plain[0] - z(*p[::2])[0]) > 1e-4  # sin's cubic term
    got = corrected(kept, p, nodes, plain, [2.5, 1.0, 0.1])
    assert got[0] == pytest.approx(z(*p[::2])[0], rel=0, abs=1e-9)
    # no row before within 2 steps: the curve as it is
    assert corrected(kept[6:], p, nodes, plain, [2.5, 1.0, 0.1]) == plain
