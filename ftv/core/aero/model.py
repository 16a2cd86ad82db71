"""The CTAT aerodynamic model: seed Table 3 derivatives by speed regime, evaluated fast.

``AeroModel.coefficients(alpha, beta, mach, V, p, q, r, alpha_dot, beta_dot, delta)``
returns ``[CL, CD, CY, Cl, Cm, Cn]``: wind-axis force coefficients (lift, drag, side
force) and stability/wind-axis moment coefficients about the C.G., the coefficients of
seed eqs. (2)-(4) which the airframe rotates to body axes with C_B^W (seed eq. 3).

In each regime k (Ma < 0.185, 0.185 <= Ma <= 0.3, 0.3 < Ma <= 0.7, seed Sec. II), with
every derivative a polynomial in alpha (:mod:`ftv.core.aero.datcom`)::

    CL = CL(a) + CLu(a) mu + CLq(a) q^ + CLad(a) ad^ + CLd delta
    CD = CD(a) + CDu(a) mu + CDq(a) q^ + CDad(a) ad^ + CDd delta
    Cm = Cm(a) + Cmu(a) mu + Cmq(a) q^ + Cmad(a) ad^ + Cmd delta
    CY = CY0 + CYb(a) beta + CYp(a) p^ + CYr(a) r^ + CYbd bd^ + CYd delta   (Cl, Cn alike)

    p^ = p b/2V, q^ = q cbar/2V, r^ = r b/2V, ad^ = alpha_dot cbar/2V, bd^ = beta_dot b/2V
    mu = (Ma^2 - Ma_k^2) / (2 Ma_k^2)   (speed term about the regime's Mach Ma_k)

so the result is affine in (p, q, r, alpha_dot, beta_dot) at fixed (alpha, beta, mach, V);
the airframe solves the alpha_dot, beta_dot dependence exactly on that property. Below
V = 1e-3 m/s the rate terms are zero (no division by V).

Regime continuity: within ``blend_half_width`` (aero.toml, default 0.02) of a regime
boundary the two derivative sets are blended linearly in Mach, so every coefficient is a
continuous function of Mach: there is no jump at Ma = 0.185 or 0.3. Stated tolerance:
the coefficients on the two sides of a boundary, Ma_b -+ 1e-7, differ by less than 1e-6
(tested); in general by at most max|C_k - C_k+1| dMa / (2 blend_half_width).

Stall (ftv/core/aero/stall.py): above the stall angle (DATCOM 4.1.3.4; below) every term
is frozen at its stall value and CL, CD, Cm follow the post-stall shape up to
``alpha_max`` (aero.stall.alpha_max_post); between the polynomial fit range
(``alpha_fit_max``, aero.envelope.alpha_max) and the stall angle the polynomials continue
linearly. The stall angle is that of the current Mach, ``stall_angle(mach)``: each regime's
angle (where its CL reaches CLmax) blended across the regime boundaries exactly as the
derivatives are, so it is continuous in Mach (20.33 deg at Ma 0.0925, 20.15 deg at 0.2425,
19.42 deg at 0.5 for the CTAT) and is the angle of the largest CL of the model at that
Mach (the terms freeze there and the post-stall shape only lowers CL). Trims stop at it
(issue 27: they stopped at the lowest of the three, 19.42 deg, for every speed: CL 0.960
instead of 1.000 at 12 m/s). ``alpha_stall`` is that lowest angle (the bound for all Mach
at once: the airframe's ``alpha_max`` parameter).

Envelope: alpha outside [alpha_min, alpha_max], |beta| > beta_max, Ma > mach_max,
negative Ma or V, or any non-finite input raises :class:`AeroEnvelopeError` naming the
value, the limit and the fix; nothing is extrapolated or clamped.

Cost: one call is about 5-10 us (a 54x7 matrix-vector product and a 6x9 one).
"""

from __future__ import annotations

import math

import numpy as np

from .data import POLY_DEGREE, AeroData

#: below this airspeed (m/s) the rate terms are set to zero
V_RATE_MIN = 1e-3

#: the rows of the output of AeroModel.coefficients
OUTPUTS = ("CL", "CD", "CY", "Cl", "Cm", "Cn")
_NCOL = 9
#: (row, column, polynomial name). Columns: 0 static, 1 speed (Ma^2 after folding, see
#: AeroModel.__init__), 2 beta, 3 p^, 4 q^, 5 r^, 6 alpha_dot^, 7 beta_dot^, 8 delta
_LAYOUT = (
    (0, 0, "CL"), (0, 1, "CLu"), (0, 4, "CLq"), (0, 6, "CLad"), (0, 8, "CLd"),
    (1, 0, "CD"), (1, 1, "CDu"), (1, 4, "CDq"), (1, 6, "CDad"), (1, 8, "CDd"),
    (2, 0, "CY0"), (2, 2, "CYb"), (2, 3, "CYp"), (2, 5, "CYr"), (2, 7, "CYbd"), (2, 8, "CYd"),
    (3, 0, "Cl0"), (3, 2, "Clb"), (3, 3, "Clp"), (3, 5, "Clr"), (3, 7, "Clbd"), (3, 8, "Cld"),
    (4, 0, "Cm"), (4, 1, "Cmu"), (4, 4, "Cmq"), (4, 6, "Cmad"), (4, 8, "Cmd"),
    (5, 0, "Cn0"), (5, 2, "Cnb"), (5, 3, "Cnp"), (5, 5, "Cnr"), (5, 7, "Cnbd"), (5, 8, "Cnd"),
)  # fmt: skip


class AeroEnvelopeError(ValueError):
    """An input is outside the aerodynamic data envelope of aero.toml (or not finite)."""


def float_rows(g: list, mach, beta, p, q, r, kb, kc, delta) -> tuple[list, list, list]:
    """(c0, dc/d alpha_dot, dc/d beta_dot) of the six coefficients in plain floats from the
    54 alpha polynomials ``g`` (``AeroModel._g``) and the rate scales ``kb``, ``kc``
    (b/2V, cbar/2V): rows of ``_LAYOUT``: CL, CD, Cm in (1, Ma^2, q^, delta), CY, Cl, Cn
    in (1, beta, p^, r^, delta); column 6 (alpha_dot^) and 7 (beta_dot^) are the rate
    terms."""
    M2, ph, qh, rh = mach * mach, p * kb, q * kc, r * kb
    c0 = [
        g[0] + g[1] * M2 + g[4] * qh + g[8] * delta,
        g[9] + g[10] * M2 + g[13] * qh + g[17] * delta,
        g[18] + g[20] * beta + g[21] * ph + g[23] * rh + g[26] * delta,
        g[27] + g[29] * beta + g[30] * ph + g[32] * rh + g[35] * delta,
        g[36] + g[37] * M2 + g[40] * qh + g[44] * delta,
        g[45] + g[47] * beta + g[48] * ph + g[50] * rh + g[53] * delta,
    ]
    cA = [g[6] * kc, g[15] * kc, g[24] * kc, g[33] * kc, g[42] * kc, g[51] * kc]
    cB = [g[7] * kb, g[16] * kb, g[25] * kb, g[34] * kb, g[43] * kb, g[52] * kb]
    return c0, cA, cB


class AeroModel:
    """Fast evaluator of an :class:`~ftv.core.aero.datcom.AeroData` set (see module doc)."""

    def __init__(self, data: AeroData):
        self.data = data
        self.S, self.b, self.cbar = data.S, data.b, data.cbar
        self.alpha_min, self.alpha_max = data.alpha_range
        #: end of the polynomial fit (attached flow); the stall angle and the post-stall
        #: end of the data (ftv/core/aero/stall.py); a data set without stall info keeps the
        #: polynomial range as its envelope
        self.alpha_fit_max = self.alpha_max
        #: stall angle per regime (``stall_angle`` blends them in Mach); ``alpha_stall``: the
        #: lowest, the one bound valid at every Mach
        self._stall = tuple(data.info.get("alpha_stall", (self.alpha_max,) * 3))
        self.alpha_stall = min(self._stall)
        if "alpha_max_post" in data.info:
            self.alpha_max = max(data.info["alpha_max_post"])
            self._CN90 = data.info["stall_CN90"][0]
            self._stall_width = data.info["stall_blend_width"][0]
        self._a_smooth = min(self.alpha_fit_max, self.alpha_stall)
        #: increments of the uncertainty study (issue 11 sec. 7; all zero by default)
        self._inc = None

        self.beta_max = data.beta_max
        self.mach_max = data.mach_max
        self.mach_1, self.mach_2 = data.mach_bounds
        self.blend = data.blend_half_width
        self.mach_rep = data.mach_rep
        # Fold the speed term into the matrices, so that all regimes share one input
        # vector x = (1, Ma^2, beta, p^, q^, r^, ad^, bd^, delta): with
        # mu_k = Ma^2 / (2 Ma_k^2) - 1/2, U mu_k = U/(2 Ma_k^2) Ma^2 - U/2.
        mats = np.zeros((3, 6, _NCOL, POLY_DEGREE + 1))
        for row, col, name in _LAYOUT:
            mats[:, row, col, :] = data.coeffs[name]
        for k, m_k in enumerate(data.mach_rep):
            U = mats[k, :, 1, :].copy()
            mats[k, :, 0, :] -= 0.5 * U
            mats[k, :, 1, :] = U * (0.5 / (m_k * m_k))
        flat = mats.reshape(3, 6 * _NCOL, POLY_DEGREE + 1)
        self._mats = tuple(np.ascontiguousarray(flat[k]) for k in range(3))
        #: differences to the next regime, for the blend zones
        self._diffs = tuple(np.ascontiguousarray(flat[k + 1] - flat[k]) for k in range(2))

    def set_increments(
        self, dCL0: float = 0.0, dCD0: float = 0.0, dCm0: float = 0.0, dSM: float = 0.0
    ) -> None:
        """Uncertain-input increments: CL += dCL0, CD += dCD0, Cm += dCm0 - dSM CL (dSM: the
        aerodynamic centre moved aft by dSM cbar at unchanged Cm0, i.e. the static margin
        plus dSM; ftv/data/ctat/uncertainty.toml). All zero: the estimate itself."""
        vals = (float(dCL0), float(dCD0), float(dCm0), float(dSM))
        if not all(math.isfinite(v) for v in vals):
            raise AeroEnvelopeError(f"aerodynamic increments {vals} must be finite numbers")
        self._inc = vals if any(vals) else None

    @classmethod
    def from_vehicle(cls, vehicle=None) -> AeroModel:
        """DATCOM estimate of ``vehicle`` (default: the CTAT data in ftv/data/ctat)."""
        if vehicle is None:
            from ..vehicle import load_vehicle

            vehicle = load_vehicle()
        from .cache import derive_cached

        return cls(derive_cached(vehicle))

    # ------------------------------------------------------------------ checks
    def _fail(self, alpha, beta, mach, V, p, q, r, alpha_dot, beta_dot, delta):
        """Raise the AeroEnvelopeError for the first bad input (slow path only)."""
        inputs = {
            "alpha": alpha,
            "beta": beta,
            "mach": mach,
            "V": V,
            "p": p,
            "q": q,
            "r": r,
            "alpha_dot": alpha_dot,
            "beta_dot": beta_dot,
            "delta": delta,
        }
        for name, val in inputs.items():
            if not math.isfinite(val):
                raise AeroEnvelopeError(
                    f"{name} = {val!r} is not a finite number; the aerodynamic model needs "
                    f"finite inputs (rad, rad/s, m/s): check the state or signal that produced it"
                )
        lo, hi = math.degrees(self.alpha_min), math.degrees(self.alpha_max)
        if not (self.alpha_min <= alpha <= self.alpha_max):
            raise AeroEnvelopeError(
                f"alpha = {math.degrees(alpha):.4g} deg is outside the aerodynamic data "
                f"envelope [{lo:g}, {hi:g}] deg of aero.toml (aero.envelope.alpha_min, "
                f"aero.stall.alpha_max_post: the post-stall shape ends there); nothing is "
                f"extrapolated: keep the flight inside the envelope, or widen it only with "
                f"data valid there"
            )
        if not abs(beta) <= self.beta_max:
            raise AeroEnvelopeError(
                f"beta = {math.degrees(beta):.4g} deg is outside the aerodynamic data "
                f"envelope |beta| <= {math.degrees(self.beta_max):g} deg of aero.toml "
                f"(aero.envelope.beta_max; the derivatives are linear in beta): reduce the "
                f"sideslip or widen the envelope only with data valid there"
            )
        if mach < 0.0:
            raise AeroEnvelopeError(
                f"mach = {mach:.4g} is negative; Mach is V/a >= 0: check the air-data input"
            )
        if mach > self.mach_max:
            raise AeroEnvelopeError(
                f"mach = {mach:.4g} exceeds the aerodynamic data envelope Ma <= "
                f"{self.mach_max:g} of aero.toml (aero.envelope.mach_max; seed: no derivatives "
                f"beyond Ma = 0.7): fly slower or supply data for higher Mach numbers"
            )
        if V < 0.0:
            raise AeroEnvelopeError(
                f"V = {V:.4g} m/s is negative; airspeed is a magnitude: check the input"
            )
        raise AssertionError("unreachable")  # pragma: no cover

    # ------------------------------------------------------------------ evaluation
    def _regime(self, mach: float) -> tuple[int, float]:
        """(k, t): regime k, and the weight t of regime k+1 (0 outside blend zones)."""
        h = self.blend
        if mach < self.mach_1 - h:
            return 0, 0.0
        if mach <= self.mach_1 + h:
            return 0, (mach - self.mach_1 + h) / (2.0 * h)
        if mach < self.mach_2 - h:
            return 1, 0.0
        if mach <= self.mach_2 + h:
            return 1, (mach - self.mach_2 + h) / (2.0 * h)
        return 2, 0.0

    def stall_angle(self, mach: float) -> float:
        """The stall angle (rad) at Mach ``mach``: the regimes' angles blended as the
        derivatives are (``_regime``), continuous in Mach; the highest trimmable alpha.
        Raises AeroEnvelopeError for a Mach outside [0, mach_max] (or not finite)."""
        if not 0.0 <= mach <= self.mach_max:
            raise AeroEnvelopeError(
                f"mach = {mach!r} is outside the aerodynamic data envelope [0, "
                f"{self.mach_max:g}] of aero.toml (aero.envelope.mach_max): the stall angle "
                f"is known only there; check the air data"
            )
        return self._stall_at(*self._regime(mach))

    def _stall_at(self, k: int, t: float) -> float:
        s = self._stall
        return s[k] + t * (s[min(k + 1, 2)] - s[k])

    def coefficients(
        self,
        alpha: float,
        beta: float,
        mach: float,
        V: float,
        p: float,
        q: float,
        r: float,
        alpha_dot: float,
        beta_dot: float,
        delta: float = 0.0,
    ) -> np.ndarray:
        """[CL, CD, CY, Cl, Cm, Cn] (see module doc). alpha, beta, delta in rad; p, q, r,
        alpha_dot, beta_dot in rad/s; V in m/s; mach = V/a. Shape (6,), float64."""
        if not math.isfinite(alpha_dot + beta_dot):
            self._fail(alpha, beta, mach, V, p, q, r, alpha_dot, beta_dot, delta)
        c0, ca, cb = self.coefficient_terms(alpha, beta, mach, V, p, q, r, delta)
        return c0 + ca * alpha_dot + cb * beta_dot

    def coefficient_terms(self, alpha: float, beta: float, mach: float, V: float, p: float,
                          q: float, r: float, delta: float = 0.0
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
        """(c0, dc/d alpha_dot, dc/d beta_dot): the coefficients at alpha_dot = beta_dot = 0
        and their (exact, the model being affine) derivatives in alpha_dot and beta_dot
        (per rad/s), from one polynomial evaluation. Same checks as ``coefficients``."""
        self._check(alpha, beta, mach, V, p, q, r, delta)
        kb, kc = self._rate_scales(V)
        k, t = self._regime(mach)
        x = np.array((1.0, mach * mach, beta, p * kb, q * kc, r * kb, 0.0, 0.0, delta))
        if self._inc is not None:
            c0, ca, cb = self._terms(alpha, k, t, x, kb, kc)
            dCL0, dCD0, dCm0, dSM = self._inc
            c0 = c0.copy()
            c0[0] += dCL0
            c0[1] += dCD0
            c0[4] += dCm0 - dSM * c0[0]
            return c0, ca, cb
        return self._terms(alpha, k, t, x, kb, kc)

    def coefficient_terms_floats(self, alpha: float, beta: float, mach: float, V: float,
                                 p: float, q: float, r: float, delta: float = 0.0
                                 ) -> tuple[list, list, list]:  # fmt: skip
        """``coefficient_terms`` as three lists of plain floats (the airframe's hot path):
        the 54 alpha polynomials by one matrix-vector product, then the few nonzero
        entries of each row (``_LAYOUT``) in plain floats instead of small numpy products.
        Equal to ``coefficient_terms`` to round-off (the sums' order differs; tested)."""
        if self._inc is not None or not alpha <= self._a_smooth:
            return tuple(c.tolist() for c in self.coefficient_terms(alpha, beta, mach, V, p,
                                                                    q, r, delta))  # fmt: skip
        self._check(alpha, beta, mach, V, p, q, r, delta)
        kb, kc = self._rate_scales(V)
        k, t = self._regime(mach)
        g = self._g(alpha, k, t).tolist()
        return float_rows(g, mach, beta, p, q, r, kb, kc, delta)

    def _check(self, alpha, beta, mach, V, p, q, r, delta) -> None:
        if not (
            self.alpha_min <= alpha <= self.alpha_max
            and -self.beta_max <= beta <= self.beta_max
            and 0.0 <= mach <= self.mach_max
            and V >= 0.0
            and math.isfinite(p + q + r + delta + V)
        ):
            self._fail(alpha, beta, mach, V, p, q, r, 0.0, 0.0, delta)

    def _rate_scales(self, V) -> tuple[float, float]:
        """(b/2V, cbar/2V): the rate normalisations (0 below V_RATE_MIN)."""
        if V > V_RATE_MIN:
            return 0.5 * self.b / V, 0.5 * self.cbar / V
        return 0.0, 0.0

    def _g(self, alpha, k, t) -> np.ndarray:
        """The 54 derivative polynomials at alpha (flat (6, 9) rows), blended in Mach."""
        a2 = alpha * alpha
        a3 = a2 * alpha
        pw = np.array((1.0, alpha, a2, a3, a2 * a2, a2 * a3, a3 * a3))
        g = self._mats[k] @ pw
        if t > 0.0:
            g += t * (self._diffs[k] @ pw)
        return g

    def _terms(self, alpha, k, t, x, kb, kc):
        if alpha > self._a_smooth:  # past the fit range or the stall angle
            return self._high_alpha(alpha, k, t, x, kb, kc)
        G = self._g(alpha, k, t).reshape(6, _NCOL)
        return G @ x, G[:, 6] * kc, G[:, 7] * kb

    def _G(self, a: float, k: int, t: float, deriv: bool = False) -> np.ndarray:
        """The (6, 9) derivative matrix at alpha = a (or its alpha derivative)."""
        if deriv:
            pw = np.array((0.0, 1.0, 2 * a, 3 * a**2, 4 * a**3, 5 * a**4, 6 * a**5))
        else:
            pw = a ** np.arange(POLY_DEGREE + 1)
        g = self._mats[k] @ pw
        if t > 0.0:
            g += t * (self._diffs[k] @ pw)
        return g.reshape(6, _NCOL)

    def _high_alpha(self, alpha, k, t, x, kb, kc):
        """Above the polynomial fit range: its linear continuation; above the stall
        angle: every term frozen at the stall angle and the static CL, CD, Cm on the
        post-stall shape (ftv/core/aero/stall.py)."""
        from .stall import post_stall

        a_s = self._stall_at(k, t)
        a_e = min(alpha, a_s)
        a0 = min(a_e, self.alpha_fit_max)
        G = self._G(a0, k, t)
        if a_e > a0:
            G = G + self._G(a0, k, t, deriv=True) * (a_e - a0)
        c0 = G @ x
        if alpha > a_s:
            c0 = c0.copy()
            c0[0], c0[1], c0[4] = post_stall(
                alpha, a_s, c0[0], c0[1], c0[4], self._CN90, self._stall_width
            )
        return c0, G[:, 6] * kc, G[:, 7] * kb

    # ------------------------------------------------------------------ report
    def table(self) -> dict:
        """name -> regime -> alpha-polynomial coefficients (see AeroData.table)."""
        return self.data.table()

    def table3(self, alpha: float = 0.0) -> dict:
        """Seed Table 3 derivatives at alpha (rad) per regime (see AeroData.table3)."""
        return self.data.table3(alpha)
