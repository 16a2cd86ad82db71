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

import numpy as np

from .rigid_body import wind_to_body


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


def _r1(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, s], [0, -s, c]])


def _r2(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])


def _r3(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])


def body_from_ned(fc: FlightCondition) -> np.ndarray:
    """C_B^N for the flight condition (3x3)."""
    c_wn = _r1(fc.mu) @ _r2(fc.gamma) @ _r3(fc.chi)
    return wind_to_body(fc.alpha, fc.beta) @ c_wn


def euler_from_dcm(c_bn: np.ndarray) -> tuple[float, float, float]:
    """(phi, theta, psi) of a body-from-NED matrix, 3-2-1 sequence."""
    theta = -math.asin(max(-1.0, min(1.0, c_bn[0, 2])))
    phi = math.atan2(c_bn[1, 2], c_bn[2, 2])
    psi = math.atan2(c_bn[0, 1], c_bn[0, 0])
    return phi, theta, psi


def state_from_condition(fc: FlightCondition) -> list[float]:
    """The 12-element airframe state [u v w p q r phi theta psi p_N p_E h]."""
    cbw = wind_to_body(fc.alpha, fc.beta)
    vel = fc.V * cbw[:, 0]
    c_bn = body_from_ned(fc)
    omega = c_bn @ np.array([0.0, 0.0, fc.chi_dot]) + cbw @ np.array([0.0, fc.pitch_rate, 0.0])
    phi, theta, psi = euler_from_dcm(c_bn)
    return [*map(float, vel), *map(float, omega), phi, theta, psi, 0.0, 0.0, fc.h]


def wind_specific_force(fc: FlightCondition, n_body) -> np.ndarray:
    """Specific force (in g) resolved in wind axes (x along the velocity, z down), from the
    airframe's load factors ``(n_x, n_y, n_z)`` (body axes, n_z positive *up*: 1 in level
    flight, the airframe's output convention)."""
    f = np.array([n_body[0], n_body[1], -n_body[2]], dtype=float)
    return wind_to_body(fc.alpha, fc.beta).T @ f
