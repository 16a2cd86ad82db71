"""Flight condition -> airframe state: the kinematics every trim phase shares.

A trim point is posed in the quantities a flight mechanic thinks in: airspeed V,
angle of attack alpha, sideslip beta, flight-path angle gamma, wind-axis bank mu (the
bank of the lift vector about the velocity), heading chi, turn rate chi_dot about the
vertical, an extra pitch rate about the wind y axis (pull-up), and altitude h. This
module builds the 12-element airframe state (seed eqs. 6-7 variables) from them:

    C_B^N = C_B^W(alpha, beta) . C_W^N(mu, gamma, chi)        (C_B^W is seed eq. 3)
    omega_B = C_B^N (0, 0, chi_dot) + C_B^W (0, pitch_rate, 0)

With the wind-axis bank mu, a steady level turn with no wind-axis side force has
tan mu = V chi_dot / g exactly, so the turn radius is V^2 / (g tan mu); for wings level
(mu = 0) and beta = 0 the wind and Euler bank angles coincide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class FlightCondition:
    """One trim point's kinematic quantities (SI, angles in rad)."""

    V: float
    alpha: float = 0.0
    beta: float = 0.0
    gamma: float = 0.0
    mu: float = 0.0
    chi: float = 0.0
    chi_dot: float = 0.0
    pitch_rate: float = 0.0
    h: float = 0.0


def _wind_to_body(alpha: float, beta: float) -> tuple[float, ...]:
    """C_B^W of seed eq. (3), row-major (``rigid_body.wind_to_body`` in plain floats)."""
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    return (ca * cb, -ca * sb, -sa, sb, cb, 0.0, sa * cb, -sa * sb, ca)


def _wind_from_ned(mu: float, gamma: float, chi: float) -> tuple[float, ...]:
    """C_W^N = R1(mu) R2(gamma) R3(chi), row-major, multiplied out."""
    cm, sm = math.cos(mu), math.sin(mu)
    cg, sg = math.cos(gamma), math.sin(gamma)
    cx, sx = math.cos(chi), math.sin(chi)
    return (
        cg * cx, cg * sx, -sg,
        sm * sg * cx - cm * sx, sm * sg * sx + cm * cx, sm * cg,
        cm * sg * cx + sm * sx, cm * sg * sx - sm * cx, cm * cg,
    )  # fmt: skip


def body_from_ned(fc: FlightCondition) -> tuple[float, ...]:
    """C_B^N = C_B^W(alpha, beta) C_W^N(mu, gamma, chi) for the flight condition, row-major
    (9 floats; plain floats: a trim evaluates it at every plant evaluation)."""
    a = _wind_to_body(fc.alpha, fc.beta)
    b = _wind_from_ned(fc.mu, fc.gamma, fc.chi)
    rows, cols = (0, 3, 6), (0, 1, 2)
    return tuple(
        a[i] * b[k] + a[i + 1] * b[k + 3] + a[i + 2] * b[k + 6] for i in rows for k in cols
    )


def euler_from_dcm(c_bn) -> tuple[float, float, float]:
    """(phi, theta, psi) of a body-from-NED matrix (row-major 9 floats), 3-2-1 sequence."""
    theta = -math.asin(max(-1.0, min(1.0, c_bn[2])))
    phi = math.atan2(c_bn[5], c_bn[8])
    psi = math.atan2(c_bn[1], c_bn[0])
    return phi, theta, psi


def state_from_condition(fc: FlightCondition) -> list[float]:
    """The 12-element airframe state [u v w p q r phi theta psi p_N p_E h]: the velocity
    V along the wind x axis, omega_B = C_B^N (0, 0, chi_dot) + C_B^W (0, pitch_rate, 0)."""
    w = _wind_to_body(fc.alpha, fc.beta)
    c = body_from_ned(fc)
    V, cd, q = fc.V, fc.chi_dot, fc.pitch_rate
    phi, theta, psi = euler_from_dcm(c)
    # (each sum from 0.0, as a matrix product accumulates: a rate that is zero is +0.0)
    return [V * w[0], V * w[3], V * w[6], 0.0 + c[2] * cd + w[1] * q, 0.0 + c[5] * cd + w[4] * q,
            0.0 + c[8] * cd + w[7] * q, phi, theta, psi, 0.0, 0.0, fc.h]  # fmt: skip


def wind_specific_force(fc: FlightCondition, n_body) -> tuple[float, float, float]:
    """Specific force (in g) resolved in wind axes (x along the velocity, z down), from the
    airframe's load factors ``(n_x, n_y, n_z)`` (body axes, n_z positive *up*: 1 in level
    flight, the airframe's output convention): C_W^B f = (C_B^W)^T f."""
    c = _wind_to_body(fc.alpha, fc.beta)
    f0, f1, f2 = float(n_body[0]), float(n_body[1]), -float(n_body[2])
    return (c[0] * f0 + c[3] * f1 + c[6] * f2, c[1] * f0 + c[4] * f1 + c[7] * f2,
            c[2] * f0 + c[5] * f1 + c[8] * f2)  # fmt: skip
