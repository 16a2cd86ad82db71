"""The monolithic right-hand side's lean path (``CTATModel.rhs``, issue 30) against the
full paths it stands for.

- ``EngineBleedPenalty.loads_for_ratio`` (the thrust factor and the bled engine's air flow,
  what the RHS needs of the bled point) is ``for_ratio(..., air=True)``'s second and fourth
  numbers bit for bit, or the same refusal, over the engine envelope, on the table and on
  the Newton path;
- the RHS's airframe pass is the plain-float ``FastAirframe``: its derivatives are the
  reference ``Airframe.evaluate``'s of the same propulsive loads within
  ``RTOL`` = 1e-13 of the magnitude of the terms summed into each (airframe_fast.py's
  stated tolerance), with the uncertainty increments set after the model was built too;
- the spool rates are the closed form (N_cmd - N) / tau, N_cmd = idle + throttle (1 -
  idle), from the vehicle data (engine.N_idle / engine.N_max, engine.tau_spool).
"""

from __future__ import annotations

import math
import random

import pytest

from ftv.core.environment.atmosphere import isa
from ftv.core.models.ctat import CTATModel
from ftv.core.propulsion.bleed import EngineBleedPenalty
from ftv.core.vehicle import load_vehicle

RTOL = 1e-13
#: the engine-side envelope: h (m), V (m/s), N/Nmax, ms/mp (as tests/test_bleed_table.py)
ENVELOPE = ((-500.0, 3000.0), (0.0, 195.0), (1.0 / 3.0, 1.05), (0.0, 0.29))


def _outcome(fn, *args):
    try:
        return fn(*args)
    except ValueError as exc:
        return type(exc), str(exc)


@pytest.mark.parametrize("table", [True, False])
def test_loads_for_ratio_is_for_ratios_thrust_factor_and_air(table):
    """600 envelope points (fixed seed), the feasibility edge and the refusals included:
    the same floats or the same error, each asked twice (the kept last answer)."""
    pen = EngineBleedPenalty.from_vehicle(load_vehicle(), table=table)
    ref = EngineBleedPenalty.from_vehicle(load_vehicle(), table=table)
    rng = random.Random(3001)
    kinds = {"answer": 0, "refusal": 0}
    for _ in range(600 if table else 150):
        (h0, h1), (v0, v1), (n0, n1), (r0, r1) = ENVELOPE
        a = isa(rng.uniform(h0, h1))
        args = (rng.uniform(r0, r1), a.T_K, a.p_Pa, rng.uniform(v0, v1), rng.uniform(n0, n1))
        full = _outcome(ref.for_ratio, *args, True)
        for _ in range(2):
            got = _outcome(pen.loads_for_ratio, *args)
            if isinstance(full[0], type):
                assert got == full  # the same refusal, the same message
            else:
                assert got == (full[1], full[3])
        kinds["refusal" if isinstance(full[0], type) else "answer"] += 1
    assert kinds["answer"] > 100 and kinds["refusal"] > 5  # both were sampled


def _states(n: int, seed: int):
    """Random states, spool speeds and controls of the monolithic model."""
    rng = random.Random(seed)
    for _ in range(n):
        x = [rng.uniform(30, 120), rng.uniform(-3, 3), rng.uniform(-5, 12),
             *(rng.uniform(-0.3, 0.3) for _ in range(3)), rng.uniform(-0.5, 0.5),
             rng.uniform(-0.3, 0.5), rng.uniform(-1, 1), 0.0, 0.0,
             rng.uniform(0, 1400)]  # fmt: skip
        c = dict(throttle_L=rng.uniform(0.3, 1), throttle_R=rng.uniform(0.3, 1),
                 ms_pitch_L=rng.uniform(-0.2, 0.2), ms_pitch_R=rng.uniform(-0.2, 0.2),
                 ms_yaw=rng.uniform(-0.05, 0.05))  # fmt: skip
        yield x, (rng.uniform(0.6, 1.0), rng.uniform(0.6, 1.0)), c


def _check_against_reference(m: CTATModel, x, N, c) -> bool:
    """The RHS at (x, N, c) against the reference airframe of the same loads; False where
    the model refuses the point (then the reference must refuse it too)."""
    try:
        y = m.rhs(c)(0.0, [*x, *N])
    except ValueError as exc:
        with pytest.raises(type(exc)):
            m.airframe.evaluate(x, *m._propulsive_loads(x, N, c, None))
        return False
    fp, mp = m._propulsive_loads(x, N, c, None)
    ref = m.airframe.evaluate(x, fp, mp)
    af, mass = m.airframe, m.airframe.mass
    omega = sum(map(abs, x[3:6]))
    trans = af.g + sum(map(abs, (*ref.force_aero_b, *fp))) / mass.m
    trans += omega * sum(map(abs, x[:3]))
    inertia = (mass.Ixx, mass.Iyy, mass.Izz)
    rot = sum(map(abs, (*ref.moment_aero_b, *mp))) / min(inertia) + omega * omega
    rot *= max(inertia) / min(inertia)
    for i in range(6):
        tol = RTOL * (trans if i < 3 else rot)
        assert abs(y[i] - ref.xdot[i]) <= tol, (i, y[i], ref.xdot[i], tol)
    assert y[6:12] == ref.xdot[6:]  # seed eqs. 6-7: the same call on the same state
    return True


def test_rhs_is_the_reference_airframe_to_round_off():
    vehicle = load_vehicle()
    m = CTATModel(vehicle, bleed="engine")
    assert sum(_check_against_reference(m, *s) for s in _states(60, 3002)) > 40
    # increments set on the model's aerodynamics after it was built are the RHS's too
    m.airframe.aero.set_increments(dCL0=0.02, dCD0=0.005, dCm0=-0.01, dSM=0.03)
    try:
        assert sum(_check_against_reference(m, *s) for s in _states(20, 3003)) > 10
    finally:
        m.airframe.aero.set_increments()


def test_rhs_spool_rates_are_the_closed_form():
    vehicle = load_vehicle()
    m = CTATModel(vehicle, bleed="external")
    idle = vehicle.si("engine.N_idle") / vehicle.si("engine.N_max")
    tau = vehicle.si("engine.tau_spool")
    for x, N, c in _states(10, 3004):
        y = m.rhs(c)(0.0, [*x, *N])
        for i, s in enumerate("LR"):
            want = (idle + c[f"throttle_{s}"] * (1.0 - idle) - N[i]) / tau
            assert y[12 + i] == pytest.approx(want, rel=1e-14, abs=1e-15)
    with pytest.raises(ValueError, match="throttle"):
        m.rhs({**c, "throttle_L": 1.5})(0.0, [*x, *N])
    with pytest.raises(ValueError, match="finite"):
        m.rhs(c)(0.0, [*x, math.nan, N[1]])
