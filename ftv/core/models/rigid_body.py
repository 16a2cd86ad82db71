"""Rigid-body 6-DOF equations of motion, exactly as seed eqs. (1), (4), (6), (7).

Axes: body x forward, y right, z down; earth NED with altitude h = -z_earth (seed eq. 7).
State vector (12), SI units, angles in rad::

    x = [u, v, w,  p, q, r,  phi, theta, psi,  p_N, p_E, h]
         m/s       rad/s     rad                m    m    m

Euler angles (seed eq. 6) are singular at theta = +-90 deg; the functions raise
``StateError`` within ``THETA_SINGULAR_MARGIN_RAD`` of it instead of returning inf.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

STATE_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "p_N", "p_E", "h")
STATE_UNITS = ("m/s",) * 3 + ("rad/s",) * 3 + ("rad",) * 3 + ("m",) * 3
THETA_SINGULAR_MARGIN_RAD = 1e-6


class RigidBodyDataError(ValueError):
    """Mass or inertia that is not physical."""


class StateError(ValueError):
    """A state vector that is NaN/inf, of the wrong length, or at the Euler singularity."""


@dataclass(frozen=True)
class MassProperties:
    """Mass (kg) and inertia tensor about the C.G. in body axes (kg m^2), seed eq. (1).

    ``Ixz`` follows the seed's sign convention (the tensor's off-diagonal term is -Ixz).
    """

    m: float
    Ixx: float
    Iyy: float
    Izz: float
    Ixz: float = 0.0

    def __post_init__(self) -> None:
        for name in ("m", "Ixx", "Iyy", "Izz", "Ixz"):
            val = getattr(self, name)
            if not math.isfinite(val):
                raise RigidBodyDataError(f"{name} = {val!r} is not a finite number")
        if self.m <= 0.0:
            raise RigidBodyDataError(
                f"mass m = {self.m!r} kg must be positive; check mass.m in the vehicle data"
            )
        for name in ("Ixx", "Iyy", "Izz"):
            if getattr(self, name) <= 0.0:
                raise RigidBodyDataError(
                    f"{name} = {getattr(self, name)!r} kg.m2 must be positive (inertia.{name})"
                )
        det = self.Ixx * self.Izz - self.Ixz**2
        if det <= 1e-12 * self.Ixx * self.Izz:
            raise RigidBodyDataError(
                f"inertia tensor is singular or indefinite: Ixx*Izz - Ixz^2 = {det:.3g} kg2.m4 "
                f"(Ixx={self.Ixx}, Izz={self.Izz}, Ixz={self.Ixz}); reduce |Ixz|"
            )
        # triangle inequalities of principal moments (a rigid body's inertia must satisfy them)
        a, b, c = self.Ixx, self.Iyy, self.Izz
        if a + b < c * (1 - 1e-12) or b + c < a * (1 - 1e-12) or a + c < b * (1 - 1e-12):
            raise RigidBodyDataError(
                f"inertia Ixx={a}, Iyy={b}, Izz={c} kg.m2 violates the triangle inequality "
                "(each moment must not exceed the sum of the other two): not a rigid body"
            )

    @property
    def det_xz(self) -> float:
        return self.Ixx * self.Izz - self.Ixz**2

    def tensor(self) -> np.ndarray:
        """The 3x3 inertia tensor (kg m^2) with the seed's Ixz sign convention."""
        return np.array(
            [[self.Ixx, 0.0, -self.Ixz], [0.0, self.Iyy, 0.0], [-self.Ixz, 0.0, self.Izz]]
        )


def check_state(x) -> None:
    """Raise StateError for a state of the wrong length, NaN/inf, or at theta = +-90 deg."""
    if len(x) != 12:
        raise StateError(f"state vector has {len(x)} elements, expected 12 {STATE_NAMES}")
    try:  # one test for the common case: 0 * sum is 0 unless an element is NaN/inf (an
        # overflowing sum of finite elements is inf too: then the loop looks at each)
        if 0.0 * sum(x) == 0.0 and abs(math.cos(x[7])) >= THETA_SINGULAR_MARGIN_RAD:
            return
    except TypeError:
        pass
    for i, val in enumerate(x):
        if not math.isfinite(val):
            raise StateError(
                f"state {STATE_NAMES[i]} = {val!r} ({STATE_UNITS[i]}) is not finite; "
                "the simulation diverged or an input was NaN"
            )
    if abs(math.cos(x[7])) < THETA_SINGULAR_MARGIN_RAD:
        raise StateError(
            f"theta = {math.degrees(x[7]):.6f} deg is at the Euler-angle singularity (+-90 deg) "
            "of seed eq. (6); start the vertical phase slightly off vertical"
        )


def dcm_body_from_ned(phi: float, theta: float, psi: float) -> np.ndarray:
    """Rotation matrix taking NED vectors into body axes (3-2-1 Euler sequence)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [ct * cp, ct * sp, -st],
            [sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct],
            [cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct],
        ]
    )


def derivatives(x, force_b, moment_b, mp: MassProperties, g: float) -> list[float]:
    """State derivative dx/dt for body force/moment (N, N m) excluding gravity.

    ``force_b`` = aerodynamic + propulsive force in body axes (seed eq. 4 f_a + f_p);
    ``moment_b`` = [L, M, N] about the C.G. (seed eq. 1 right-hand sides).
    Returns a list of 12 floats in the order of STATE_NAMES.
    """
    u, v, w, p, q, r, phi, theta, psi = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8]
    fx, fy, fz = force_b[0], force_b[1], force_b[2]
    L, M, N = moment_b[0], moment_b[1], moment_b[2]
    m = mp.m
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)

    # seed eq. (4): m (u' + q w - r v) = -m g s(theta) + fx, ...
    du = -g * st + fx / m - q * w + r * v
    dv = g * ct * sf + fy / m - r * u + p * w
    dw = g * ct * cf + fz / m - p * v + q * u

    # seed eq. (1), the p and r equations coupled through Ixz, solved for p', r'
    Ixx, Iyy, Izz, Ixz = mp.Ixx, mp.Iyy, mp.Izz, mp.Ixz
    a = L + Ixz * p * q - (Izz - Iyy) * q * r
    c = N - (Iyy - Ixx) * p * q - Ixz * q * r
    det = Ixx * Izz - Ixz * Ixz
    dp = (Izz * a + Ixz * c) / det
    dr = (Ixz * a + Ixx * c) / det
    dq = (M - (Ixx - Izz) * p * r - Ixz * (p * p - r * r)) / Iyy

    # seed eq. (6): Euler-angle kinematics
    tt = st / ct
    dphi = p + (q * sf + r * cf) * tt
    dtheta = q * cf - r * sf
    dpsi = (q * sf + r * cf) / ct

    # seed eq. (7): navigation
    dpn = u * ct * cp + v * (-cf * sp + sf * st * cp) + w * (sf * sp + cf * st * cp)
    dpe = u * ct * sp + v * (cf * cp + sf * st * sp) + w * (-sf * cp + cf * st * sp)
    dh = u * st - v * sf * ct - w * cf * ct
    return [du, dv, dw, dp, dq, dr, dphi, dtheta, dpsi, dpn, dpe, dh]


def wind_to_body(alpha: float, beta: float) -> np.ndarray:
    """C_B^W of seed eq. (3): takes wind-axis components into body axes."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    return np.array([[ca * cb, -ca * sb, -sa], [sb, cb, 0.0], [sa * cb, -sa * sb, ca]])


def air_data(u: float, v: float, w: float) -> tuple[float, float, float]:
    """True airspeed V (m/s), angle of attack alpha and sideslip beta (rad), no wind."""
    V = math.sqrt(u * u + v * v + w * w)
    if V < 1e-9:
        return 0.0, 0.0, 0.0
    alpha = math.atan2(w, u)
    beta = math.asin(max(-1.0, min(1.0, v / V)))
    return V, alpha, beta
