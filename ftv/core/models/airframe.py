"""The CTAT airframe: rigid body (seed eqs. 1, 4, 6, 7) + aerodynamics (seed eqs. 2-4)
+ ISA atmosphere, driven by the propulsive body force and moment.

The alpha-dot and beta-dot terms of the aerodynamic model (CL_alphadot, Cm_alphadot, ...)
make the forces depend on the state derivative. Because the aerodynamic coefficients are
affine in (alpha_dot, beta_dot) and alpha_dot, beta_dot are linear in (u', v', w'), the
dependence is solved exactly with a 2x2 linear system: no algebraic loop, no lag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..environment.atmosphere import isa
from .rigid_body import MassProperties, check_state, derivatives


@dataclass
class AirframeOutputs:
    """Everything the airframe computes at one instant (SI, angles in rad)."""

    xdot: list[float]
    alpha: float
    beta: float
    V: float
    mach: float
    qbar: float
    gamma: float
    alpha_dot: float
    beta_dot: float
    rho: float
    n_x: float
    n_y: float
    n_z: float
    force_aero_b: tuple[float, float, float]
    moment_aero_b: tuple[float, float, float]


def airframe_outputs(xdot, air, fa, ma, fp, weight_N: float) -> AirframeOutputs:
    """The outputs of one evaluation: the state derivative ``xdot``, the air data ``air`` =
    (alpha, beta, V, mach, qbar, gamma, alpha_dot, beta_dot, rho) in SI units, the
    aerodynamic force ``fa`` [N] and moment ``ma`` [N.m] and the propulsive force ``fp`` [N]
    (body axes), the weight ``weight_N`` [N]: the load factors are the total force over
    the weight (n_z positive up). Shared by :class:`Airframe` and the plain-float
    :class:`~.airframe_fast.FastAirframe` (the same expressions, so the same bits)."""
    alpha, beta, V, mach, qbar, gamma, ad, bd, rho = air
    return AirframeOutputs(
        xdot=xdot,
        alpha=alpha,
        beta=beta,
        V=V,
        mach=mach,
        qbar=qbar,
        gamma=gamma,
        alpha_dot=ad,
        beta_dot=bd,
        rho=rho,
        n_x=(fa[0] + fp[0]) / weight_N,
        n_y=(fa[1] + fp[1]) / weight_N,
        n_z=-(fa[2] + fp[2]) / weight_N,
        force_aero_b=fa,
        moment_aero_b=ma,
    )


class Airframe:
    """Airframe of the vehicle: evaluate state derivatives and air data.

    ``aero`` is an object with ``coefficient_terms(alpha, beta, mach, V, p, q, r, delta)
    -> (c0, dc/d alpha_dot, dc/d beta_dot)`` of [CL, CD, CY, Cl, Cm, Cn] (wind axes), the
    model being affine in alpha_dot/beta_dot (``ftv.core.aero.model.AeroModel``), or None for
    an airframe without aerodynamics (vacuum tests); its ``coefficient_terms_floats`` (the
    same as lists of floats) is used when it has one.
    """

    #: below this airspeed (m/s) alpha, beta and their rates are set to 0
    V_MIN = 1e-3

    def __init__(self, mass: MassProperties, S: float, b: float, cbar: float, g: float, aero):
        self.mass = mass
        self.S, self.b, self.cbar, self.g = S, b, cbar, g
        self.aero = aero

    @classmethod
    def from_vehicle(cls, vehicle, aero="default") -> Airframe:
        """Build from vehicle data; ``aero="default"`` builds the DATCOM model of the data."""
        mp = MassProperties(
            vehicle.si("mass.m"),
            vehicle.si("inertia.Ixx"),
            vehicle.si("inertia.Iyy"),
            vehicle.si("inertia.Izz"),
            vehicle.si("inertia.Ixz"),
        )
        if aero == "default":
            from ..aero.model import AeroModel

            aero = AeroModel.from_vehicle(vehicle)
        return cls(
            mp,
            vehicle.si("geometry.S"),
            vehicle.si("geometry.b"),
            vehicle.si("geometry.cbar"),
            vehicle.si("mass.g0"),
            aero,
        )

    def evaluate(self, x, force_prop_b, moment_prop_b, delta: float = 0.0) -> AirframeOutputs:
        """State derivatives and air data for state ``x`` (see rigid_body.STATE_NAMES)
        and the propulsive force/moment in body axes (N, N m)."""
        check_state(x)
        u, v, w = x[0], x[1], x[2]
        atm = isa(x[11])
        Vsq = u * u + v * v + w * w
        V = math.sqrt(Vsq)
        mach = V / atm.a_m_s
        qbar = 0.5 * atm.rho_kg_m3 * Vsq
        fp, mp_ = force_prop_b, moment_prop_b
        uw2 = u * u + w * w
        if self.aero is None or V < self.V_MIN or uw2 < 1e-18:
            alpha, beta, fa, ma, xdot, ad, bd = self._without_aero(x, fp, mp_, V, Vsq, uw2)
        else:
            alpha = math.atan2(w, u)
            beta = math.asin(max(-1.0, min(1.0, v / V)))
            fast = getattr(self.aero, "coefficient_terms_floats", None)
            if fast is not None:  # plain-float lists (AeroModel)
                terms = fast(alpha, beta, mach, V, x[3], x[4], x[5], delta)
            else:
                terms = self.aero.coefficient_terms(alpha, beta, mach, V, x[3], x[4], x[5], delta)
                terms = [c.tolist() for c in terms]
            fa, ma, xdot, ad, bd = self._with_aero(x, fp, mp_, terms, alpha, beta, qbar, Vsq)
        gamma = math.asin(max(-1.0, min(1.0, xdot[11] / V))) if V >= self.V_MIN else 0.0
        air = (alpha, beta, V, mach, qbar, gamma, ad, bd, atm.rho_kg_m3)
        return airframe_outputs(xdot, air, fa, ma, fp, self.mass.m * self.g)

    def air_data(self, x) -> tuple[float, float, float, float, float, float]:
        """(alpha, beta, V, mach, qbar, gamma) of state ``x``: the outputs of ``evaluate``
        that depend on the state alone, by the same expressions (no aerodynamics: what a
        host reads before it sets the loads costs ~1/10 of ``evaluate``)."""
        check_state(x)
        u, v, w = x[0], x[1], x[2]
        atm = isa(x[11])
        Vsq = u * u + v * v + w * w
        V = math.sqrt(Vsq)
        if V < self.V_MIN:
            alpha = beta = gamma = 0.0
        else:
            alpha = math.atan2(w, u)
            beta = math.asin(max(-1.0, min(1.0, v / V)))
            phi, theta = x[6], x[7]
            cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
            dh = u * st - v * sf * ct - w * cf * ct  # seed eq. (7), as in ``derivatives``
            gamma = math.asin(max(-1.0, min(1.0, dh / V)))
        return alpha, beta, V, V / atm.a_m_s, 0.5 * atm.rho_kg_m3 * Vsq, gamma

    def _without_aero(self, x, fp, mp_, V, Vsq, uw2):
        """No aerodynamic loads (no model, or too slow for air data): the propulsive loads
        alone; alpha, beta and their rates where the airspeed defines them."""
        u, v, w = x[0], x[1], x[2]
        alpha = math.atan2(w, u) if V >= self.V_MIN else 0.0
        beta = math.asin(max(-1.0, min(1.0, v / V))) if V >= self.V_MIN else 0.0
        xdot = derivatives(x, fp, mp_, self.mass, self.g)
        ad = bd = 0.0
        if V >= self.V_MIN and uw2 > 1e-18:
            ad = (u * xdot[2] - w * xdot[0]) / uw2
            bd = (xdot[1] * uw2 - v * (u * xdot[0] + w * xdot[2])) / (Vsq * math.sqrt(uw2))
        return alpha, beta, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), xdot, ad, bd

    def _with_aero(self, x, fp, mp_, terms, alpha, beta, qbar, Vsq):
        """Aerodynamic loads (body axes, N and N m) and state derivatives, with the
        alpha-dot and beta-dot terms: ``terms`` = (c0, dc/d alpha_dot, dc/d beta_dot) of
        [CL, CD, CY, Cl, Cm, Cn] (wind axes, lists of floats); the loads are affine in
        (alpha_dot, beta_dot) and these are linear in the accelerations, so a 2x2 linear
        system gives them exactly (module docstring)."""
        c0, cA, cB = terms
        ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
        # C_B^W of seed eq. (3), row by row (plain floats: faster than numpy at 3x3)
        C = (ca * cb, -ca * sb, -sa, sb, cb, 0.0, sa * cb, -sa * sb, ca)
        qS = qbar * self.S
        ref = (qS * self.b, qS * self.cbar, qS * self.b)
        f0, m0 = _wind_loads(C, qS, ref, c0)
        dfA, dmA = _wind_loads(C, qS, ref, cA)
        dfB, dmB = _wind_loads(C, qS, ref, cB)
        u, v, w = x[0], x[1], x[2]
        uw2 = u * u + w * w
        m = self.mass.m
        # accelerations at alpha_dot = beta_dot = 0 (the derivatives are affine in the loads)
        x0 = derivatives(
            x,
            (f0[0] + fp[0], f0[1] + fp[1], f0[2] + fp[2]),
            (m0[0] + mp_[0], m0[1] + mp_[1], m0[2] + mp_[2]),
            self.mass,
            self.g,
        )
        # alpha_dot = k_a . acc, beta_dot = k_b . acc (exact kinematics of alpha, beta)
        ka0, ka2 = -w / uw2, u / uw2
        den = Vsq * math.sqrt(uw2)
        kb0, kb1, kb2 = -v * u / den, uw2 / den, -v * w / den
        kaA = (ka0 * dfA[0] + ka2 * dfA[2]) / m
        kaB = (ka0 * dfB[0] + ka2 * dfB[2]) / m
        kbA = (kb0 * dfA[0] + kb1 * dfA[1] + kb2 * dfA[2]) / m
        kbB = (kb0 * dfB[0] + kb1 * dfB[1] + kb2 * dfB[2]) / m
        a11, a12, b1 = 1.0 - kaA, -kaB, ka0 * x0[0] + ka2 * x0[2]
        a21, a22, b2 = -kbA, 1.0 - kbB, kb0 * x0[0] + kb1 * x0[1] + kb2 * x0[2]
        det = a11 * a22 - a12 * a21
        ad = (b1 * a22 - a12 * b2) / det
        bd = (a11 * b2 - a21 * b1) / det
        dF = (dfA[0] * ad + dfB[0] * bd, dfA[1] * ad + dfB[1] * bd, dfA[2] * ad + dfB[2] * bd)
        dM = (dmA[0] * ad + dmB[0] * bd, dmA[1] * ad + dmB[1] * bd, dmA[2] * ad + dmB[2] * bd)
        fa = (f0[0] + dF[0], f0[1] + dF[1], f0[2] + dF[2])
        ma = (m0[0] + dM[0], m0[1] + dM[1], m0[2] + dM[2])
        # patch the six dynamic derivatives (seed eqs. 1, 4 are linear in the loads)
        mass = self.mass
        dL, dMy, dN = dM
        xdot = x0
        xdot[0] += dF[0] / m
        xdot[1] += dF[1] / m
        xdot[2] += dF[2] / m
        det_xz = mass.det_xz
        xdot[3] += (mass.Izz * dL + mass.Ixz * dN) / det_xz
        xdot[4] += dMy / mass.Iyy
        xdot[5] += (mass.Ixz * dL + mass.Ixx * dN) / det_xz
        return fa, ma, xdot, ad, bd


def _wind_loads(C, qS, ref, c):
    """Body-axis force and moment (N, N m) of wind-axis coefficients ``c`` = [CL, CD, CY,
    Cl, Cm, Cn] with ``C`` = C_B^W row-major (9 floats): seed eq. (4) ``f = qS C [-CD, CY,
    -CL]`` and seed eq. (2) ``m = C qbar S [b Cl, cbar Cm, b Cn]`` - the dimensional
    moments rotated (each coefficient scaled by its own reference length ``ref`` in wind
    axes first; scaling after the rotation would give the Cm-into-roll term at beta != 0
    the span instead of the chord). Plain floats, unrolled (hot path)."""
    fw0, fw1, fw2 = -c[1], c[2], -c[0]
    mw0, mw1, mw2 = ref[0] * c[3], ref[1] * c[4], ref[2] * c[5]
    C0, C1, C2, C3, C4, C5, C6, C7, C8 = C
    return (
        (
            qS * (C0 * fw0 + C1 * fw1 + C2 * fw2),
            qS * (C3 * fw0 + C4 * fw1 + C5 * fw2),
            qS * (C6 * fw0 + C7 * fw1 + C8 * fw2),
        ),
        (
            C0 * mw0 + C1 * mw1 + C2 * mw2,
            C3 * mw0 + C4 * mw1 + C5 * mw2,
            C6 * mw0 + C7 * mw1 + C8 * mw2,
        ),
    )
