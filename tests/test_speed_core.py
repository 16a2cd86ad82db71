"""Fast paths of the physics core (issue 14) against the full computations: the engine
bleed's Newton inverse against the root-found one, the monolithic right-hand side against
``evaluate_full``, the plain-float aerodynamic terms against the model's numpy ones."""

import math

import numpy as np
import pytest

from ftv.core.environment.atmosphere import isa
from ftv.core.propulsion.bleed import BleedInputError, EngineBleedPenalty
from ftv.core.vehicle import load_vehicle

BLEED_REL_TOL = 1e-9  #: the Newton inverse against brentq (documented in bleed.py)


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


@pytest.fixture(scope="module")
def engine_bleed(vehicle):
    return EngineBleedPenalty.from_vehicle(vehicle)


def _bleed_points(n, seed):
    """Random points over the engine envelope: 0-1500 m (+-15 K off ISA), Mach 0-0.5,
    spool idle..max, secondary flow 0.1-30 % of the primary jet."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        at = isa(rng.uniform(0.0, 1500.0))
        T0 = at.T_K + rng.uniform(-15.0, 15.0)
        V = rng.uniform(0.0, 0.5) * math.sqrt(1.4 * 287.05 * T0)
        yield rng.uniform(0.34, 1.0), T0, at.p_Pa, V, rng.uniform(0.001, 0.3)


@pytest.mark.parametrize("seed", [1, 2])
def test_bleed_for_ratio_newton_equals_the_solve(engine_bleed, seed):
    """The two Newton steps give the root-found bleed fraction to 1e-9 relative, and the
    bled engine's secondary/primary ratio is the one asked for; where the solve finds no
    bleed fraction, the fast path raises the same error."""
    cyc = engine_bleed.cycle
    worst, n_ok = 0.0, 0
    for N, T0, p0, V, r in _bleed_points(80, seed):
        try:
            b_solve = engine_bleed.bleed_for_ratio(r, T0, p0, V, N, solve=True)
        except ValueError as e:
            with pytest.raises(type(e)):
                engine_bleed.bleed_for_ratio(r, T0, p0, V, N)
            continue
        b = engine_bleed.bleed_for_ratio(r, T0, p0, V, N)
        p = cyc.point(N, T0, p0, V, b)
        assert p.mdot_bleed_kg_s / p.mdot_primary_kg_s == pytest.approx(r, rel=BLEED_REL_TOL)
        worst = max(worst, abs(b / b_solve - 1.0))
        n_ok += 1
    assert n_ok > 50
    assert worst <= BLEED_REL_TOL


def test_bleed_for_ratio_is_smooth(engine_bleed):
    """C2 in the spool speed and in the ratio (what a trim's finite differences need):
    third differences small against second differences."""
    a = isa(0.0)
    for xs, fn in (
        (np.linspace(0.6, 0.95, 141), lambda x: engine_bleed.bleed_for_ratio(0.14, a.T_K,
                                                                             a.p_Pa, 80.0, x)),
        (np.linspace(0.05, 0.2, 141), lambda x: engine_bleed.bleed_for_ratio(x, a.T_K, a.p_Pa,
                                                                             80.0, 0.85)),
    ):  # fmt: skip
        y = np.array([fn(float(x)) for x in xs])
        d2 = np.diff(y, 2)
        assert np.max(np.abs(np.diff(d2))) < 2e-2 * np.max(np.abs(d2))


def test_bleed_for_ratio_errors(engine_bleed):
    a = isa(0.0)
    with pytest.raises(BleedInputError, match="cannot be bled"):
        engine_bleed.bleed_for_ratio(0.9, a.T_K, a.p_Pa, 80.0, 0.5)
    with pytest.raises(BleedInputError, match=">= 0"):
        engine_bleed.bleed_for_ratio(-0.1, a.T_K, a.p_Pa, 80.0, 0.5)
    assert engine_bleed.bleed_for_ratio(0.0, a.T_K, a.p_Pa, 80.0, 0.5) == 0.0
