"""The airframe's right-hand side in plain floats: ``Airframe.evaluate`` in one pass.

``FastAirframe(airframe).evaluate(x, force_prop_b, moment_prop_b)`` gives what
``airframe.evaluate`` (the reference) gives, to round-off, without its intermediate tuples,
calls and attribute look-ups: the hot path of the airframe FMU (4 evaluations per RK4
step). ``xdot`` gives the derivatives alone (an RK4 stage: ``integrators.rk4_step``).

The same physics: seed eqs. (1), (4), (6), (7) through ``rigid_body.derivatives`` itself,
the air data by the reference's expressions (alpha, beta, V, Mach, qbar, gamma and rho bit
for bit), the polynomial terms of ``AeroModel.coefficient_terms_floats`` (bit for bit).
What differs is the order of the sums in the aerodynamic loads: the alpha-dot/beta-dot
solve is done in wind axes, where it is diagonal (alpha_dot = a_z,W / (V cos beta),
beta_dot = a_y,W / V: the reference's k_a, k_b rotated by C_B^W, seed eq. 3), and the rate
terms' loads are rotated once; the uncertainty increments are added to the plain-float
sums (the reference adds them to a numpy product). Stated and tested tolerance
(tests/test_airframe_fast.py): every derivative, load and load factor within 1e-13 of the
magnitude of the terms summed into it (measured: <= 3e-16 of it).

Where the reference takes another branch - no aerodynamic model, an airspeed below
``Airframe.V_MIN``, alpha past the smooth polynomial range (linear continuation, stall),
an input outside the envelope or not finite, a state ``check_state`` refuses - the
reference itself is called: its results and its errors exactly.

After the airframe's mass properties, gravity or aerodynamic increments change, call
``update()`` (the FMU does at initialisation).
"""

from __future__ import annotations

import math

import numpy as np

from ..aero.model import V_RATE_MIN, float_rows
from ..environment.atmosphere import isa
from .airframe import Airframe, AirframeOutputs, airframe_outputs
from .rigid_body import THETA_SINGULAR_MARGIN_RAD, derivatives

_dot = np.dot  # (cheaper to call than the @ operator on a 54 x 7 matrix)


class FastAirframe:
    """Plain-float evaluation of ``airframe`` (see module doc); ``airframe`` is the
    reference it falls back to."""

    def __init__(self, airframe: Airframe) -> None:
        self.airframe = airframe
        self.update()

    def update(self) -> None:
        """Read the airframe's mass properties, gravity and aerodynamic data again."""
        af, aero = self.airframe, self.airframe.aero
        mp = self._mass = af.mass
        self._g, self._S, self._b, self._cbar = af.g, af.S, af.b, af.cbar
        # (mass.det_xz is a property: its value once)
        self._inertia = (mp.m, mp.Ixx, mp.Iyy, mp.Izz, mp.Ixz, mp.det_xz)
        self._aero = aero
        self._atm = (math.nan, None)  # (altitude, isa there): the last one
        if aero is not None:
            self._env = (aero.alpha_min, aero._a_smooth, aero.beta_max, aero.mach_max)
            self._rates = (0.5 * aero.b, 0.5 * aero.cbar)  # AeroModel._rate_scales
            self._polys = (aero._mats, aero._diffs, aero._regime)

    # ------------------------------------------------------------------ public
    def evaluate(self, x, force_prop_b, moment_prop_b, delta: float = 0.0) -> AirframeOutputs:
        """``Airframe.evaluate`` (same arguments, same result bit for bit)."""
        r = self._rhs(x, force_prop_b, moment_prop_b, delta)
        if r is None:
            return self.airframe.evaluate(x, force_prop_b, moment_prop_b, delta)
        xdot, alpha, beta, V, mach, qbar, ad, bd, rho, fa, ma = r
        gamma = math.asin(max(-1.0, min(1.0, xdot[11] / V)))
        air = (alpha, beta, V, mach, qbar, gamma, ad, bd, rho)
        return airframe_outputs(xdot, air, fa, ma, force_prop_b, self._inertia[0] * self._g)

    def xdot(self, x, force_prop_b, moment_prop_b, delta: float = 0.0) -> list[float]:
        """The state derivative alone: ``Airframe.evaluate(...).xdot``."""
        r = self._rhs(x, force_prop_b, moment_prop_b, delta)
        if r is None:
            return self.airframe.evaluate(x, force_prop_b, moment_prop_b, delta).xdot
        return r[0]

    def atmosphere(self, h_m: float):
        """``isa(h_m)``, the last altitude's kept (the stages of a level flight, and a
        host that asks for it before the airframe's pass, share it): the same object."""
        h, atm = self._atm
        if h_m != h:  # (NaN too: isa refuses it)
            atm = isa(h_m)
            self._atm = (h_m, atm)
        return atm

    # ------------------------------------------------------------------ the pass
    def _rhs(self, x, fp, mp_, delta):
        """(xdot, alpha, beta, V, mach, qbar, alpha_dot, beta_dot, rho, aero force, aero
        moment), or None where the reference takes another branch (module doc)."""
        if len(x) != 12 or not 0.0 * sum(x) == 0.0 or self._aero is None:
            return None  # (check_state's test: the reference raises, naming the element)
        if abs(math.cos(x[7])) < THETA_SINGULAR_MARGIN_RAD:
            return None
        u, v, w, p, q, r = x[0], x[1], x[2], x[3], x[4], x[5]
        atm = self.atmosphere(x[11])
        rho = atm.rho_kg_m3
        Vsq = u * u + v * v + w * w
        V = math.sqrt(Vsq)
        mach = V / atm.a_m_s
        qbar = 0.5 * rho * Vsq
        if V < Airframe.V_MIN or u * u + w * w < 1e-18:
            return None
        alpha = math.atan2(w, u)
        beta = math.asin(max(-1.0, min(1.0, v / V)))
        a_min, a_top, b_max, m_max = self._env
        if not (
            a_min <= alpha <= a_top
            and -b_max <= beta <= b_max
            and 0.0 <= mach <= m_max
            and V >= 0.0
            and math.isfinite(p + q + r + delta + V)
        ):
            return None
        c0, cA, cB = self._coefficients(alpha, beta, mach, V, p, q, r, delta)
        xdot, ad, bd, fa, ma = self._with_aero(x, fp, mp_, c0, cA, cB, alpha, beta, qbar, V)
        return xdot, alpha, beta, V, mach, qbar, ad, bd, rho, fa, ma

    def _with_aero(self, x, fp, mp_, c0, cA, cB, alpha, beta, qbar, V):
        """(xdot, alpha_dot, beta_dot, aerodynamic force, moment): ``Airframe._with_aero``
        with the alpha-dot/beta-dot solve in wind axes, where it is diagonal: the body
        accelerations enter alpha_dot = a_z,W / (V cos beta) and beta_dot = a_y,W / V only
        through their wind-axis components (the reference's k_a, k_b rotated by C_B^W, seed
        eq. 3), so the rate terms' loads are rotated once, not once per rate."""
        ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
        # C_B^W of seed eq. (3), row-major; its (1, 2) element is 0
        C0, C1, C2, C3, C4, C6, C7, C8 = ca * cb, -ca * sb, -sa, sb, cb, sa * cb, -sa * sb, ca
        qS = qbar * self._S
        qSb, qSc = qS * self._b, qS * self._cbar
        # seed eqs. (2), (4) at alpha_dot = beta_dot = 0: wind axes, then body axes
        w0, w1, w2 = -qS * c0[1], qS * c0[2], -qS * c0[0]
        fx, fy, fz = C0 * w0 + C1 * w1 + C2 * w2, C3 * w0 + C4 * w1, C6 * w0 + C7 * w1 + C8 * w2
        w0, w1, w2 = qSb * c0[3], qSc * c0[4], qSb * c0[5]
        mx, my, mz = C0 * w0 + C1 * w1 + C2 * w2, C3 * w0 + C4 * w1, C6 * w0 + C7 * w1 + C8 * w2
        x0 = derivatives(
            x, (fx + fp[0], fy + fp[1], fz + fp[2]), (mx + mp_[0], my + mp_[1], mz + mp_[2]),
            self._mass, self._g,
        )  # fmt: skip
        # alpha_dot, beta_dot: those of the accelerations x0 plus those of the rate terms'
        # wind-axis force qS (-dCD, dCY, -dCL) / m; a 2x2 linear system
        m, Ixx, Iyy, Izz, Ixz, det_xz = self._inertia
        u, v, w = x[0], x[1], x[2]
        uw2 = u * u + w * w
        kz, ky = qS / (m * V * cb), qS / (m * V)
        a11, a12 = 1.0 + kz * cA[0], kz * cB[0]
        a21, a22 = -ky * cA[2], 1.0 - ky * cB[2]
        du, dv, dw = x0[0], x0[1], x0[2]
        b1 = (u * dw - w * du) / uw2
        b2 = (dv * uw2 - v * (u * du + w * dw)) / (V * V * math.sqrt(uw2))
        det = a11 * a22 - a12 * a21
        ad = (b1 * a22 - a12 * b2) / det
        bd = (a11 * b2 - a21 * b1) / det
        w0, w1, w2 = (
            -qS * (cA[1] * ad + cB[1] * bd),
            qS * (cA[2] * ad + cB[2] * bd),
            -qS * (cA[0] * ad + cB[0] * bd),
        )
        dX, dY, dZ = C0 * w0 + C1 * w1 + C2 * w2, C3 * w0 + C4 * w1, C6 * w0 + C7 * w1 + C8 * w2
        w0, w1 = qSb * (cA[3] * ad + cB[3] * bd), qSc * (cA[4] * ad + cB[4] * bd)
        w2 = qSb * (cA[5] * ad + cB[5] * bd)
        dL, dM, dN = C0 * w0 + C1 * w1 + C2 * w2, C3 * w0 + C4 * w1, C6 * w0 + C7 * w1 + C8 * w2
        # the derivatives are affine in the loads (seed eqs. 1, 4): add the rate terms'
        x0[0] = du + dX / m
        x0[1] = dv + dY / m
        x0[2] = dw + dZ / m
        x0[3] += (Izz * dL + Ixz * dN) / det_xz
        x0[4] += dM / Iyy
        x0[5] += (Ixz * dL + Ixx * dN) / det_xz
        return x0, ad, bd, (fx + dX, fy + dY, fz + dZ), (mx + dL, my + dM, mz + dN)

    def _coefficients(self, alpha, beta, mach, V, p, q, r, delta):
        """``AeroModel.coefficient_terms_floats`` for an input inside its float path (and
        the increments added to the float sums): (c0, dc/d alpha_dot, dc/d beta_dot)."""
        if V > V_RATE_MIN:  # AeroModel._rate_scales
            kb, kc = self._rates
            kb, kc = kb / V, kc / V
        else:
            kb = kc = 0.0
        mats, diffs, regime = self._polys
        k, t = regime(mach)
        a2 = alpha * alpha  # AeroModel._g
        a3 = a2 * alpha
        pw = np.array((1.0, alpha, a2, a3, a2 * a2, a2 * a3, a3 * a3))
        g = _dot(mats[k], pw)
        if t > 0.0:
            g += t * _dot(diffs[k], pw)
        c0, cA, cB = float_rows(g.tolist(), mach, beta, p, q, r, kb, kc, delta)
        inc = self._aero._inc  # (read each time: ``set_increments`` may have changed it)
        if inc is not None:  # AeroModel.coefficient_terms
            dCL0, dCD0, dCm0, dSM = inc
            c0[0] += dCL0
            c0[1] += dCD0
            c0[4] += dCm0 - dSM * c0[0]
        return c0, cA, cB
