"""The plain-float airframe pass (ftv.core.models.airframe_fast) against the reference
``Airframe.evaluate``, and the FMU that runs on it against closed-form steady flight.

Tolerance (the module's stated one): every derivative, load and load factor within
``RTOL`` = 1e-13 of the magnitude of the terms summed into it (gravity, the loads over the
mass or inertia, the rate products); the air data that both compute by the same
expressions (alpha, beta, V, Mach, qbar, gamma, rho) and the kinematic rows of the
derivative (seed eqs. 6-7) bit for bit.
"""

from __future__ import annotations

import math
import random
import sys
from pathlib import Path

import pytest

from ftv.core.aero.model import AeroEnvelopeError
from ftv.core.models.airframe import Airframe
from ftv.core.models.airframe_fast import FastAirframe
from ftv.core.models.integrators import rk4_step
from ftv.core.models.kinematics import FlightCondition, state_from_condition
from ftv.core.models.rigid_body import STATE_NAMES
from ftv.core.vehicle import load_vehicle

RTOL = 1e-13
EXACT = ("alpha", "beta", "V", "mach", "qbar", "gamma", "rho")


@pytest.fixture(scope="module")
def ref() -> Airframe:
    return Airframe.from_vehicle(load_vehicle())


def _sample(rng: random.Random, aero) -> tuple[list[float], tuple, tuple]:
    """A state inside the aerodynamic envelope (V 12-200 m/s below its Mach limit, alpha
    and beta over the data's range, rates +-1.5 rad/s, attitudes, 0-4000 m) and loads."""
    V = rng.uniform(12.0, 200.0)
    fc = FlightCondition(
        V=V,
        alpha=rng.uniform(aero.alpha_min, aero._a_smooth),
        beta=rng.uniform(-aero.beta_max, aero.beta_max),
        gamma=rng.uniform(-0.6, 0.6),
        mu=rng.uniform(-1.2, 1.2),
        chi=rng.uniform(-3.0, 3.0),
        h=rng.uniform(0.0, 4000.0),
    )
    x = state_from_condition(fc)
    x[3:6] = [rng.uniform(-1.5, 1.5) for _ in range(3)]
    x[9:11] = [rng.uniform(-5e3, 5e3) for _ in range(2)]
    f = (rng.uniform(-50, 300), rng.uniform(-50, 50), rng.uniform(-300, 50))
    m = tuple(rng.uniform(-20, 20) for _ in range(3))
    return x, f, m


def _scales(af: Airframe, out, x, f, m) -> dict[str, float]:
    """The magnitude of the terms summed into each output (their units)."""
    mp = af.mass
    omega = abs(x[3]) + abs(x[4]) + abs(x[5])
    trans = af.g + sum(map(abs, (*out.force_aero_b, *f))) / mp.m
    trans += omega * (abs(x[0]) + abs(x[1]) + abs(x[2]))
    rot = sum(map(abs, (*out.moment_aero_b, *m))) / min(mp.Ixx, mp.Iyy, mp.Izz)
    rot = (rot + omega * omega) * max(mp.Ixx, mp.Iyy, mp.Izz) / min(mp.Ixx, mp.Iyy, mp.Izz)
    return {"trans": trans, "rot": rot, "force": trans * mp.m, "moment": rot * mp.Izz}


def _compare(af: Airframe, a, b, x, f, m) -> None:
    """``b`` (fast) equals ``a`` (reference) to the module's tolerance."""
    s = _scales(af, a, x, f, m)
    for name in EXACT:
        assert getattr(a, name) == getattr(b, name), name
    assert a.xdot[6:] == b.xdot[6:]  # seed eqs. 6-7: the same call, the same state
    for i in range(6):
        tol = RTOL * s["trans" if i < 3 else "rot"]
        assert abs(a.xdot[i] - b.xdot[i]) <= tol, (i, a.xdot[i], b.xdot[i], tol)
    for name in ("alpha_dot", "beta_dot"):
        tol = RTOL * s["trans"] / a.V
        assert abs(getattr(a, name) - getattr(b, name)) <= tol, name
    for name in ("n_x", "n_y", "n_z"):
        assert abs(getattr(a, name) - getattr(b, name)) <= RTOL * s["trans"] / af.g, name
    for i in range(3):
        assert abs(a.force_aero_b[i] - b.force_aero_b[i]) <= RTOL * s["force"], i
        assert abs(a.moment_aero_b[i] - b.moment_aero_b[i]) <= RTOL * s["moment"], i


def test_fast_evaluate_is_the_reference_to_round_off(ref):
    """400 random states and loads (fixed seed) over the envelope, Mach blend zones
    included, with and without the uncertainty increments."""
    rng = random.Random(30)
    fast = FastAirframe(ref)
    blend = 0
    try:
        for k in range(400):
            inc = (0.05, 0.01, -0.02, 0.03) if k % 4 == 3 else (0.0, 0.0, 0.0, 0.0)
            ref.aero.set_increments(*inc)
            fast.update()
            x, f, m = _sample(rng, ref.aero)
            a = ref.evaluate(x, f, m)
            blend += ref.aero._regime(a.mach)[1] > 0.0
            _compare(ref, a, fast.evaluate(x, f, m), x, f, m)
            assert fast.xdot(x, f, m) == fast.evaluate(x, f, m).xdot
    finally:
        ref.aero.set_increments()
    assert blend >= 10  # the Mach blend zones were sampled


def test_rk4_step_on_the_fast_pass_is_the_reference_step(ref):
    """One RK4 step of 10 ms from 100 random points: the fast derivative's step within
    RTOL of the state plus the step times the derivatives' magnitudes."""
    rng = random.Random(31)
    fast = FastAirframe(ref)
    h = 0.01
    for _ in range(100):
        x, f, m = _sample(rng, ref.aero)
        s = _scales(ref, ref.evaluate(x, f, m), x, f, m)
        a = rk4_step(lambda y, f=f, m=m: ref.evaluate(y, f, m).xdot, x, h)
        b = rk4_step(lambda y, f=f, m=m: fast.xdot(y, f, m), x, h)
        rates = s["trans"] + s["rot"] + math.hypot(*x[:3])  # every row's derivative bound
        for i in range(12):
            assert abs(a[i] - b[i]) <= RTOL * (abs(x[i]) + h * rates), (i, a[i], b[i])


def test_other_branches_are_the_reference_exactly(ref):
    """Post-stall alpha, the hover below the air-data speed, an input outside the
    envelope and a bad state: the reference's result or its error, exactly."""
    fast = FastAirframe(ref)
    f, m = (10.0, 0.0, -400.0), (0.0, 1.0, 0.0)
    stall = state_from_condition(FlightCondition(V=25.0, alpha=math.radians(24.0), h=500.0))
    hover = [1e-4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 10.0]
    for x in (stall, hover):
        assert repr(fast.evaluate(x, f, m)) == repr(ref.evaluate(x, f, m))
    fast_mach = state_from_condition(FlightCondition(V=300.0, alpha=0.05, h=500.0))
    with pytest.raises(AeroEnvelopeError, match="mach_max"):
        fast.xdot(fast_mach, f, m)
    with pytest.raises(ValueError, match="not finite"):
        fast.evaluate([*stall[:11], math.nan], f, m)


def _fmu():
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "components"))
    from airframe_fmu import Airframe as AirframeFMU

    return AirframeFMU


def test_fmu_outputs_are_the_reference_outputs(ref):
    """The FMU's outputs at random states and loads are the reference evaluate's (every
    state and derivative output under its own name)."""
    cls = _fmu()
    a = cls(instance_name="fast", resources=None)
    a.setup_experiment(0.0)
    a.enter_initialization_mode()
    a.exit_initialization_mode()
    rng = random.Random(32)
    names = {"mach": "Mach"}
    for _ in range(50):
        x, f, m = _sample(rng, ref.aero)
        a.x = x
        a.F_x, a.F_y, a.F_z = f
        a.M_x, a.M_y, a.M_z = m
        a.outputs(0.0)
        r = ref.evaluate(x, f, m)
        s = _scales(ref, r, x, f, m)
        for name in EXACT[:-1]:
            assert getattr(a, names.get(name, name)) == getattr(r, name), name
        for i, n in enumerate(STATE_NAMES):
            assert getattr(a, n) == x[i], n
            tol = RTOL * s["trans" if i < 3 else "rot"] if i < 6 else 0.0
            assert abs(getattr(a, f"der_{n}") - r.xdot[i]) <= tol, n


def test_trimmed_cruise_stays_steady_closed_form():
    """The FMU at its start values (the trimmed level cruise and the loads that hold it)
    flies 5 s at 10 ms: velocity, rates, attitude and altitude stay constant and the
    north position is V t (level, wings level, heading north: closed-form kinematics,
    independent of the code)."""
    a = _fmu()(instance_name="steady", resources=None)
    a.setup_experiment(0.0)
    a.enter_initialization_mode()
    a.exit_initialization_mode()
    x0 = list(a.x)
    V = math.sqrt(x0[0] ** 2 + x0[1] ** 2 + x0[2] ** 2)
    dt, n = 0.01, 500
    for k in range(n):
        a.outputs(k * dt)  # the master reads every output each step
        assert a.do_step(k * dt, dt)
    x = a.x
    for i in (0, 1, 2, 6, 7, 8):  # m/s, rad
        assert abs(x[i] - x0[i]) <= 1e-9 * max(1.0, abs(x0[i])), (i, x[i], x0[i])
    for i in (3, 4, 5):  # rad/s
        assert abs(x[i]) <= 1e-10, (i, x[i])
    assert abs(x[9] - V * n * dt) <= 1e-8 * V * n * dt  # p_N = V t
    assert abs(x[10]) <= 1e-9 and abs(x[11] - x0[11]) <= 1e-8
