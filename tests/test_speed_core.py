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


def _states(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x = [rng.uniform(30, 120), rng.uniform(-3, 3), rng.uniform(-5, 12),
             *rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.5),
             rng.uniform(-1, 1), 0.0, 0.0, rng.uniform(0, 1400)]  # fmt: skip
        c = dict(throttle_L=rng.uniform(0, 1), throttle_R=rng.uniform(0, 1),
                 ms_pitch_L=rng.uniform(-0.2, 0.2), ms_pitch_R=rng.uniform(-0.2, 0.2),
                 ms_yaw=rng.uniform(-0.05, 0.05))  # fmt: skip
        yield [float(v) for v in x], (rng.uniform(0.6, 1.0), rng.uniform(0.6, 1.0)), c


@pytest.mark.parametrize("bleed", ["external", "engine"])
def test_rhs_is_evaluate_full_bit_for_bit(vehicle, bleed):
    """The RHS's lean path (no outputs dictionary) gives evaluate_full's derivatives."""
    from ftv.core.models.ctat import CTATModel

    m = CTATModel(vehicle, bleed=bleed)
    for x, N, c in _states(25, 3):
        o = m.evaluate_full(x, N, c)
        assert m.rhs(c)(0.0, [*x, *N]) == [*o.xdot, *o.Ndot]


def test_airframe_loads_against_numpy_rotation(vehicle):
    """The unrolled airframe against an independent computation: the aerodynamic loads
    of seed eqs. (2)-(4) with numpy's C_B^W at the airframe's alpha_dot, beta_dot, and
    those rates the kinematic ones of the derivatives it returns."""
    from ftv.core.models.airframe import Airframe
    from ftv.core.models.rigid_body import derivatives, wind_to_body

    af = Airframe.from_vehicle(vehicle)
    fp, mp = (30.0, 2.0, -15.0), (0.5, 4.0, -0.3)
    for x, _, _ in _states(25, 4):
        o = af.evaluate(x, fp, mp)
        u, v, w = x[:3]
        c = af.aero.coefficients(o.alpha, o.beta, o.mach, o.V, *x[3:6], o.alpha_dot, o.beta_dot)
        C = wind_to_body(o.alpha, o.beta)
        qS = o.qbar * af.S
        f = qS * C @ np.array([-c[1], c[2], -c[0]])
        m = C @ (qS * np.array([af.b * c[3], af.cbar * c[4], af.b * c[5]]))
        np.testing.assert_allclose(o.force_aero_b, f, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(o.moment_aero_b, m, rtol=1e-12, atol=1e-9)
        xd = derivatives(x, f + np.array(fp), m + np.array(mp), af.mass, af.g)
        np.testing.assert_allclose(o.xdot, xd, rtol=1e-12, atol=1e-12)
        ad = (u * xd[2] - w * xd[0]) / (u * u + w * w)
        assert o.alpha_dot == pytest.approx(ad, rel=1e-10, abs=1e-12)


def test_aero_float_terms_equal_numpy_terms(vehicle):
    """The plain-float aerodynamic terms against the numpy ones (54 polynomials and the
    (6, 9) products) to round-off over the envelope, every Mach regime and blend zone,
    with rates, sideslip and control; above the fit range and with increments they are
    the numpy ones."""
    from ftv.core.aero.model import AeroModel

    aero = AeroModel.from_vehicle(vehicle)
    rng = np.random.default_rng(5)
    for i in range(400):
        alpha = rng.uniform(aero.alpha_min, aero.alpha_max if i % 4 == 0 else aero.alpha_stall)
        args = (alpha, rng.uniform(-1, 1) * aero.beta_max, rng.uniform(0, aero.mach_max),
                rng.uniform(5, 200), *rng.uniform(-1, 1, 3), rng.uniform(-0.2, 0.2))  # fmt: skip
        ref = [c.tolist() for c in aero.coefficient_terms(*args)]
        got = aero.coefficient_terms_floats(*args)
        for r, g in zip(ref, got, strict=True):
            assert type(g) is list and len(g) == 6
            np.testing.assert_allclose(g, r, rtol=1e-13, atol=1e-15)
    aero.set_increments(dCL0=0.01, dSM=0.02)
    try:
        args = (0.05, 0.0, 0.2, 70.0, 0.0, 0.1, 0.0, 0.0)
        ref = [c.tolist() for c in aero.coefficient_terms(*args)]
        assert list(aero.coefficient_terms_floats(*args)) == ref
    finally:
        aero.set_increments()


def _r(axis: int, a: float) -> np.ndarray:
    """The elementary frame rotation about ``axis`` (0, 1, 2) by ``a`` (a passive DCM)."""
    c, s = math.cos(a), math.sin(a)
    m = np.eye(3)
    i, j = [(1, 2), (0, 2), (0, 1)][axis]
    m[i, i] = m[j, j] = c
    m[i, j], m[j, i] = (s, -s) if axis != 1 else (-s, s)
    return m


@pytest.mark.parametrize("seed", range(3))
def test_state_from_condition_equals_numpy_rotation_matrices(seed):
    """The trim's kinematics in plain floats against the module docstring's equations in
    numpy: C_B^N = C_B^W(alpha, beta) R1(mu) R2(gamma) R3(chi), the velocity along wind x,
    omega_B = C_B^N (0, 0, chi_dot) + C_B^W (0, q, 0), 3-2-1 Euler angles of C_B^N; and the
    wind-axis specific force C_W^B n. To 2e-15 (velocities relative to V)."""
    from ftv.core.models.kinematics import (
        FlightCondition,
        state_from_condition,
        wind_specific_force,
    )

    rng = np.random.default_rng(seed)
    for _ in range(300):
        V, al, be, ga, mu, chi, cd, q, h = rng.uniform(
            [10, -0.3, -0.3, -1.0, -1.2, -3.0, -0.5, -0.3, 0],
            [150, 0.6, 0.3, 1.0, 1.2, 3.0, 0.5, 0.3, 3000],
        )
        fc = FlightCondition(V=V, alpha=al, beta=be, gamma=ga, mu=mu, chi=chi, chi_dot=cd,
                             pitch_rate=q, h=h)  # fmt: skip
        ca, sa, cb, sb = math.cos(al), math.sin(al), math.cos(be), math.sin(be)
        cbw = np.array([[ca * cb, -ca * sb, -sa], [sb, cb, 0.0], [sa * cb, -sa * sb, ca]])
        c = cbw @ _r(0, mu) @ _r(1, ga) @ _r(2, chi)
        omega = c @ [0.0, 0.0, cd] + cbw @ [0.0, q, 0.0]
        euler = [math.atan2(c[1, 2], c[2, 2]), -math.asin(c[0, 2]), math.atan2(c[0, 1], c[0, 0])]
        want = [*(V * cbw[:, 0] / V), *omega, *euler]
        x = state_from_condition(fc)
        got = [*(v / V for v in x[:3]), *x[3:9]]
        assert np.max(np.abs(np.array(got) - want)) < 2e-15
        assert x[9:] == [0.0, 0.0, h]
        n = rng.uniform(-2, 2, 3)
        f = cbw.T @ [n[0], n[1], -n[2]]
        assert np.max(np.abs(np.array(wind_specific_force(fc, n)) - f)) < 2e-15
    # a level coordinated turn, wings and wind axes aligned: the Euler bank is mu, and the
    # body rates are chi_dot (-sin theta, sin phi cos theta, cos phi cos theta) (seed eq. 6)
    fc = FlightCondition(V=60.0, alpha=0.0, mu=0.5, chi_dot=0.12)
    x = state_from_condition(fc)
    assert x[6] == pytest.approx(0.5, abs=1e-15) and x[7] == pytest.approx(0.0, abs=1e-15)
    assert x[3:6] == pytest.approx([0.0, 0.12 * math.sin(0.5), 0.12 * math.cos(0.5)], abs=1e-16)
    assert state_from_condition(FlightCondition(V=80.0))[3:6] == [0.0, 0.0, 0.0]
    assert all(
        math.copysign(1.0, r) == 1.0 for r in state_from_condition(FlightCondition(V=80.0))[3:6]
    )
