"""Rigid-body 6-DOF (seed eqs. 1, 4, 6, 7) against closed forms, conservation laws and a
rotation-matrix integration of the same motion."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ftv.core.environment.atmosphere import AtmosphereRangeError, isa
from ftv.core.models.airframe import Airframe
from ftv.core.models.rigid_body import (
    MassProperties,
    RigidBodyDataError,
    StateError,
    check_state,
    dcm_body_from_ned,
    derivatives,
)
from ftv.core.propulsion.nozzle import NozzleInputError, ThrustVectorPoints, twin_nozzle_loads
from ftv.core.vehicle import load_vehicle

MP = MassProperties(46.0, 13.9, 7.4, 20.6, 0.45)
G = 9.80665
TIGHT = dict(method="DOP853", rtol=1e-12, atol=1e-12)


def integrate(x0, t_end, force=(0, 0, 0), moment=(0, 0, 0), mp=MP, t_eval=None):
    def f(t, x):
        return derivatives(x, force, moment, mp, G)

    return solve_ivp(f, (0, t_end), x0, t_eval=t_eval, **TIGHT)


def test_free_fall_matches_closed_form():
    # level attitude, at rest: z accelerates at g, h = h0 - g t^2 / 2
    x0 = [0.0] * 11 + [1000.0]
    sol = integrate(x0, 5.0)
    t = sol.t[-1]
    assert sol.y[2, -1] == pytest.approx(G * t, rel=1e-10)
    assert sol.y[11, -1] == pytest.approx(1000.0 - 0.5 * G * t * t, rel=1e-10)


def test_straight_line_with_balanced_force():
    # gravity cancelled by an upward body force, flying north-east at 30 m/s with psi = 45 deg
    x0 = [30.0, 0, 0, 0, 0, 0, 0, 0, math.radians(45), 0, 0, 100.0]
    sol = integrate(x0, 10.0, force=(0, 0, -MP.m * G))
    assert sol.y[9, -1] == pytest.approx(300 * math.cos(math.radians(45)), rel=1e-10)
    assert sol.y[10, -1] == pytest.approx(300 * math.sin(math.radians(45)), rel=1e-10)
    assert sol.y[11, -1] == pytest.approx(100.0, abs=1e-9)


def test_pure_pitch_moment_gives_q_dot():
    x = [0.0] * 11 + [0.0]
    xd = derivatives(x, (0, 0, 0), (0, 37.0, 0), MP, G)
    assert xd[4] == pytest.approx(37.0 / MP.Iyy, rel=1e-14)
    assert xd[3] == 0.0 and xd[5] == 0.0


def test_roll_yaw_coupling_through_ixz():
    # pure roll moment: p' = Izz L / det, r' = Ixz L / det (seed eq. 1 solved by hand)
    x = [0.0] * 12
    L = 10.0
    xd = derivatives(x, (0, 0, 0), (L, 0, 0), MP, G)
    det = MP.Ixx * MP.Izz - MP.Ixz**2
    assert xd[3] == pytest.approx(MP.Izz * L / det, rel=1e-14)
    assert xd[5] == pytest.approx(MP.Ixz * L / det, rel=1e-14)


def test_torque_free_rotation_conserves_momentum_and_energy():
    x0 = [0, 0, 0, 0.6, 0.25, -0.4, 0.1, 0.2, 0.3, 0, 0, 0]

    # no gravity, no force, no moment
    def f(t, x):
        return derivatives(x, (0, 0, 0), (0, 0, 0), MP, 0.0)

    sol = solve_ivp(f, (0, 10.0), x0, t_eval=np.linspace(0, 10, 41), **TIGHT)
    inertia = MP.tensor()
    H0 = E0 = None
    for k in range(sol.y.shape[1]):
        if abs(math.cos(sol.y[7, k])) < 1e-3:
            continue
        w = sol.y[3:6, k]
        Hb = inertia @ w
        C = dcm_body_from_ned(*sol.y[6:9, k])
        Hn = C.T @ Hb
        E = 0.5 * w @ inertia @ w
        if H0 is None:
            H0, E0 = Hn, E
        assert np.linalg.norm(Hn - H0) / np.linalg.norm(H0) < 1e-9
        assert abs(E - E0) / E0 < 1e-9


def test_euler_kinematics_and_navigation_match_rotation_matrix_integration():
    # a tumbling, translating body under a body-fixed force: integrate the seed equations
    # (6)-(7) and, separately, the DCM ODE C' = -[w x] C with p_ned' = C^T v_b
    force = (20.0, -5.0, -300.0)
    moment = (1.0, -2.0, 0.5)
    x0 = [40.0, 1.0, 2.0, 0.2, 0.1, -0.05, 0.1, 0.3, -0.2, 0, 0, 500.0]
    T = 6.0
    sol = integrate(x0, T, force, moment, t_eval=[T])

    def g(t, y):
        xb = y[:6]
        C = y[6:15].reshape(3, 3)
        vel = xb[:3]
        full = list(xb) + [0.2, 0.3, 0.0, 0, 0, 500.0]  # Euler angles unused for forces below
        # body dynamics need gravity in body axes: take it from C (independent of Euler angles)
        gb = C @ np.array([0, 0, G])
        d = derivatives(full, force, moment, MP, 0.0)
        acc = np.array(d[:3]) + gb
        w = xb[3:6]
        W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        dC = -W @ C
        pos = C.T @ vel
        return np.concatenate([acc, d[3:6], dC.ravel(), [pos[0], pos[1], -pos[2]]])

    C0 = dcm_body_from_ned(*x0[6:9])
    y0 = np.concatenate([x0[:6], C0.ravel(), [0, 0, 500.0]])
    ref = solve_ivp(g, (0, T), y0, t_eval=[T], **TIGHT)
    Ce = dcm_body_from_ned(*sol.y[6:9, -1])
    Cr = ref.y[6:15, -1].reshape(3, 3)
    assert np.max(np.abs(Ce - Cr)) < 1e-9
    assert np.allclose(sol.y[0:6, -1], ref.y[0:6, -1], rtol=1e-9, atol=1e-9)
    assert np.allclose(sol.y[9:12, -1], ref.y[15:18, -1], rtol=1e-10, atol=1e-7)


def test_thrust_vector_moment_equals_hand_cross_product():
    pts = ThrustVectorPoints(0.91, 0.25, 0.05)
    T, aL, aR, b = 150.0, math.radians(-10), math.radians(-12), math.radians(3)
    F, M = twin_nozzle_loads(pts, T, T + 5, aL, aR, b)
    fL = np.array([math.cos(b) * math.cos(aL), math.sin(b), -math.cos(b) * math.sin(aL)]) * T
    fR = np.array([math.cos(b) * math.cos(aR), math.sin(b), -math.cos(b) * math.sin(aR)]) * (T + 5)
    rL, rR = np.array([-0.91, -0.25, 0.05]), np.array([-0.91, 0.25, 0.05])
    assert np.allclose(F, fL + fR, rtol=1e-14)
    assert np.allclose(M, np.cross(rL, fL) + np.cross(rR, fR), rtol=1e-13, atol=1e-12)
    # negative alpha_T pitches the nose up (seed): positive pitching moment
    _, M_up = twin_nozzle_loads(ThrustVectorPoints(0.91, 0.25, 0.0), T, T, -0.1, -0.1, 0.0)
    assert M_up[1] > 0


def test_isa_against_tabulated_values():
    # ICAO standard atmosphere table values
    assert isa(0.0).rho_kg_m3 == pytest.approx(1.225, rel=1e-4)
    assert isa(1500.0).rho_kg_m3 == pytest.approx(1.0581, rel=1e-3)
    assert isa(1500.0).T_K == pytest.approx(278.4, abs=0.01)
    assert isa(0.0).a_m_s == pytest.approx(340.294, rel=1e-5)
    assert isa(15000.0).p_Pa == pytest.approx(12044.6, rel=1e-4)  # geopotential 15 km
    with pytest.raises(AtmosphereRangeError, match="altitude"):
        isa(float("nan"))


def test_bad_inputs_name_the_value():
    with pytest.raises(RigidBodyDataError, match="mass m = -1"):
        MassProperties(-1.0, 1, 1, 1)
    with pytest.raises(RigidBodyDataError, match="singular"):
        MassProperties(1.0, 1.0, 1.0, 1.0, 1.0)
    with pytest.raises(RigidBodyDataError, match="triangle"):
        MassProperties(1.0, 1.0, 1.0, 5.0)
    with pytest.raises(StateError, match="state w = nan"):
        check_state([0, 0, float("nan")] + [0] * 9)
    with pytest.raises(StateError, match="singularity"):
        check_state([0] * 7 + [math.pi / 2] + [0] * 4)
    with pytest.raises(NozzleInputError, match="thrust_L"):
        twin_nozzle_loads(ThrustVectorPoints(1, 1), float("nan"), 1, 0, 0, 0)


def test_airframe_without_aero_is_the_rigid_body(vehicle):
    """Without aerodynamics the airframe's derivatives are the rigid-body equations written
    out here (seed eqs. 4, 1 with Ixz, 6, 7) with airframe.toml's mass and inertia, not the
    ``derivatives`` function the airframe calls."""
    af = Airframe.from_vehicle(vehicle, aero=None)
    x = [30.0, 1.0, 2.0, 0.1, 0.2, 0.3, 0.1, 0.2, 0.3, 0, 0, 200.0]
    F, Mo = (10.0, 20.0, -300.0), (1.0, 2.0, 3.0)
    out = af.evaluate(x, F, Mo)
    u, v, w, p, q, r, phi, th, psi = x[:9]
    m, g = vehicle.si("mass.m"), vehicle.si("mass.g0")
    Ixx, Iyy, Izz, Ixz = (vehicle.si(f"inertia.{k}") for k in ("Ixx", "Iyy", "Izz", "Ixz"))
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
    # m (V' + omega x V) = F + m g (gravity along the body axes)
    acc = np.array(F) / m + g * np.array([-st, ct * sf, ct * cf]) - np.cross([p, q, r], [u, v, w])
    # I omega' + omega x (I omega) = M
    inertia = np.array([[Ixx, 0.0, -Ixz], [0.0, Iyy, 0.0], [-Ixz, 0.0, Izz]])
    om = np.array([p, q, r])
    rates = np.linalg.solve(inertia, np.array(Mo) - np.cross(om, inertia @ om))
    euler = [p + (q * sf + r * cf) * st / ct, q * cf - r * sf, (q * sf + r * cf) / ct]
    ned = dcm_body_from_ned(phi, th, psi).T @ np.array([u, v, w])
    ref = [*acc, *rates, *euler, ned[0], ned[1], -ned[2]]
    assert out.xdot == pytest.approx(ref, rel=1e-12, abs=1e-14)
    # alpha_dot from the exact kinematics
    assert out.alpha_dot == pytest.approx((u * acc[2] - w * acc[0]) / (u * u + w * w), rel=1e-12)


def test_alpha_dot_terms_solved_exactly_without_a_loop():
    """With CL_alphadot, Cm_alphadot in the model the returned derivatives satisfy the
    kinematic definitions alpha_dot = (u w' - w u')/(u^2+w^2) and beta_dot =
    d/dt asin(v/V) exactly: the implicit dependence is solved, not lagged."""
    af = Airframe.from_vehicle(load_vehicle())
    x = [70.0, 2.0, 6.0, 0.05, 0.1, -0.03, 0.1, 0.2, 0.3, 0, 0, 300.0]
    out = af.evaluate(x, (120.0, 5.0, -30.0), (1.0, 15.0, -2.0))
    u, v, w = x[0], x[1], x[2]
    ud, vd, wd = out.xdot[:3]
    assert out.alpha_dot == pytest.approx((u * wd - w * ud) / (u * u + w * w), rel=1e-12)
    V2 = u * u + v * v + w * w
    Vd = (u * ud + v * vd + w * wd) / math.sqrt(V2)
    bd = (vd * math.sqrt(V2) - v * Vd) / (V2 * math.sqrt(1 - v * v / V2))
    assert out.beta_dot == pytest.approx(bd, rel=1e-12)
    # and the alpha_dot terms matter: the model without them gives other accelerations
    assert abs(out.alpha_dot) > 1e-3
