"""One CTAT micro-jet: throttle schedule, first-order spool dynamics, steady map and inverse.

- Throttle ``t`` in [0, 1] commands the spool speed linearly between idle and max:
  ``N_cmd = N_idle + t (1 - N_idle)`` (fractions of Nmax; idle = 36,000/108,000 rpm = 1/3,
  AMT Olympus data, ``engine.N_idle``).
- Spool dynamics: ``dN/dt = (N_cmd(t) - N)/tau`` with ``tau = engine.tau_spool`` (0.8 s: the
  ECU acceleration schedule, not rotor inertia, sets a micro-jet's response; see engine.toml).
  From ``N(0) = N0`` at constant throttle: ``N(t) = N_cmd + (N0 - N_cmd) exp(-t/tau)``.
- Thrust, primary mass flow, fuel flow and EGT at the current spool speed come from the
  calibrated cycle (``cycle.py``): the spool speed sets the turbine entry temperature of the
  unbled engine; with compressor bleed that temperature is held (seed: constant TIT).
- The steady map ``steady(throttle, ...)`` is ``outputs(N_cmd(throttle), ...)``; thrust is a C2
  function of throttle, strictly increasing over the whole throttle range for flight Mach
  <= 0.4 (the seed's envelope reaches Mach 0.35); above, net thrust near idle is negative and
  has a shallow minimum (ram drag grows faster than gross thrust), and ``throttle_for_thrust``
  works on the increasing branch above that minimum.

Errors (all ``ValueError``): ``EngineInputError`` for a throttle outside [0, 1] or NaN (and
other non-finite inputs), ``ThrustRangeError`` for a thrust the engine cannot give at the
flight condition, and the cycle's ``CycleRangeError``/``CycleOperatingError``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .cycle import CycleDesign, CycleOperatingError, CycleResult, TurbojetCycle, cycle_for


class EngineInputError(ValueError):
    """A throttle outside [0, 1], NaN, or another non-finite engine input."""


class ThrustRangeError(EngineInputError):
    """The requested thrust is outside what the engine gives at the flight condition."""


class EngineOutputs(NamedTuple):
    """Engine outputs at the current spool state (SI)."""

    thrust_N: float
    mdot_p_kg_s: float  #: primary jet through the nozzle (core air - bleed + fuel)
    mdot_fuel_kg_s: float
    EGT_K: float
    N_frac: float  #: actual spool speed / Nmax (with bleed: the constant-TIT speed)
    rpm: float
    mdot_bleed_kg_s: float  #: air taken at the compressor exit (0 without bleed)
    #: compressor (intake) air flow: primary jet - fuel + bled (with bleed: the slower,
    #: constant-TIT engine's)
    mdot_air_kg_s: float = math.nan


class MicroJet:
    """One micro-jet engine (seed Table 1) over the calibrated cycle."""

    def __init__(self, cycle: TurbojetCycle, idle_fraction: float, tau_spool_s: float):
        if not 0.0 < idle_fraction < 1.0:
            raise EngineInputError(
                f"idle spool speed fraction {idle_fraction!r} must be in (0, 1); "
                "check engine.N_idle and engine.N_max"
            )
        if not tau_spool_s > 0.0:
            raise EngineInputError(f"spool time constant {tau_spool_s!r} s must be > 0")
        self.cycle = cycle
        self.idle_fraction = float(idle_fraction)
        self.tau_spool_s = float(tau_spool_s)

    @classmethod
    def from_vehicle(cls, vehicle) -> MicroJet:
        design = CycleDesign.from_vehicle(vehicle)
        return cls(cycle_for(design), design.idle_fraction, vehicle.si("engine.tau_spool"))

    # -- throttle and spool ---------------------------------------------------------------
    def _check_throttle(self, throttle) -> float:
        try:
            ok = 0.0 <= throttle <= 1.0  # False for NaN
        except TypeError:
            ok = False
        if not ok:
            raise EngineInputError(
                f"throttle {throttle!r} is outside [0, 1] (0 = idle, 1 = max RPM); "
                "give a throttle fraction in that range"
            )
        return float(throttle)

    def N_cmd(self, throttle: float) -> float:
        """Commanded spool speed fraction N/Nmax for a throttle in [0, 1]."""
        if type(throttle) is float and 0.0 <= throttle <= 1.0:  # the common case
            t = throttle
        else:
            t = self._check_throttle(throttle)
        return self.idle_fraction + t * (1.0 - self.idle_fraction)

    def throttle_for_N(self, N_frac: float) -> float:
        """Inverse of ``N_cmd``: the throttle that commands spool speed fraction ``N_frac``."""
        return (N_frac - self.idle_fraction) / (1.0 - self.idle_fraction)

    def spool_derivative(self, N_frac: float, throttle: float) -> float:
        """dN/dt (1/s) of the spool speed fraction: (N_cmd(throttle) - N)/tau."""
        if not (type(N_frac) is float and -math.inf < N_frac < math.inf) and (
            not isinstance(N_frac, int | float) or not math.isfinite(N_frac)
        ):  # (the common case, a finite float, in the first test)
            raise EngineInputError(f"spool speed fraction N/Nmax {N_frac!r} is not a finite number")
        return (self.N_cmd(throttle) - N_frac) / self.tau_spool_s

    def spool_response(self, N0_frac: float, throttle: float, t_s: float) -> float:
        """Closed-form spool speed after ``t_s`` seconds at constant throttle from ``N0_frac``."""
        Nc = self.N_cmd(throttle)
        return Nc + (N0_frac - Nc) * math.exp(-t_s / self.tau_spool_s)

    # -- maps -----------------------------------------------------------------------------
    def steady(
        self,
        throttle: float,
        T0_K: float,
        p0_Pa: float,
        V_m_s: float,
        bleed_fraction: float = 0.0,
    ) -> CycleResult:
        """Steady operating point at a throttle (full cycle result, see ``CycleResult``).

        ``bleed_fraction`` of the compressor flow is taken at constant turbine entry
        temperature (the unbled engine's at this throttle).
        """
        return self.cycle.point(self.N_cmd(throttle), T0_K, p0_Pa, V_m_s, bleed_fraction)

    def outputs(
        self,
        N_frac: float,
        T0_K: float,
        p0_Pa: float,
        V_m_s: float,
        thrust_factor: float = 1.0,
        fuel_factor: float = 1.0,
        bleed_fraction: float = 0.0,
    ) -> EngineOutputs:
        """Thrust (N), primary mass flow (kg/s), fuel flow (kg/s), EGT (K) at spool state N.

        Thrust and fuel flow are the unbled engine's times the bleed penalty's factors (from
        a ``BleedPenalty``: with ``EngineBleedPenalty`` they reproduce the bled cycle exactly).
        ``bleed_fraction`` is the fraction of compressor air taken by the secondary supply
        (0 when the air comes from a tank or an electric compressor): it lowers the primary
        flow and changes EGT and spool speed (constant-TIT cycle), not the thrust.
        """
        if not (
            type(thrust_factor) is float  # the common case, checked without a loop
            and type(fuel_factor) is float
            and type(N_frac) is float
            and math.isfinite(thrust_factor + fuel_factor + N_frac)
        ):
            for name, val in (("thrust factor", thrust_factor), ("fuel factor", fuel_factor)):
                if not isinstance(val, int | float) or not math.isfinite(val):
                    raise EngineInputError(f"{name} {val!r} is not a finite number")
            if not isinstance(N_frac, int | float) or not math.isfinite(N_frac):
                raise EngineInputError(
                    f"spool speed fraction N/Nmax {N_frac!r} is not a finite number"
                )
        r = self.cycle.point(N_frac, T0_K, p0_Pa, V_m_s)
        if bleed_fraction:
            rb = self.cycle.point(N_frac, T0_K, p0_Pa, V_m_s, bleed_fraction)
            return EngineOutputs(
                r.thrust_N * thrust_factor,
                rb.mdot_primary_kg_s,
                r.mdot_fuel_kg_s * fuel_factor,
                rb.EGT_K,
                rb.N_frac,
                rb.rpm,
                rb.mdot_bleed_kg_s,
                rb.mdot_air_kg_s,
            )
        return EngineOutputs(
            r.thrust_N * thrust_factor,
            r.mdot_primary_kg_s,
            r.mdot_fuel_kg_s * fuel_factor,
            r.EGT_K,
            N_frac,
            r.rpm,
            0.0,
            r.mdot_air_kg_s,
        )

    def thrust_range(self, T0_K: float, p0_Pa: float, V_m_s: float) -> tuple[float, float]:
        """(lowest, highest) thrust on the increasing branch of the steady map (N)."""
        t_lo, F_lo = self._branch_start(T0_K, p0_Pa, V_m_s)
        return F_lo, self.steady(1.0, T0_K, p0_Pa, V_m_s).thrust_N

    def throttle_for_thrust(
        self, thrust_N: float, T0_K: float, p0_Pa: float, V_m_s: float
    ) -> float:
        """The throttle whose steady thrust is ``thrust_N`` (exact inverse, root to 1e-14).

        Raises ThrustRangeError above the max-RPM thrust or below the lowest thrust of the
        increasing branch at this flight condition.
        """
        if not isinstance(thrust_N, int | float) or not math.isfinite(thrust_N):
            raise EngineInputError(f"thrust {thrust_N!r} N is not a finite number")
        F_max = self.steady(1.0, T0_K, p0_Pa, V_m_s).thrust_N
        cond = f"T0 = {T0_K:.2f} K, p0 = {p0_Pa:.0f} Pa, V = {V_m_s:.2f} m/s"
        if thrust_N > F_max:
            raise ThrustRangeError(
                f"thrust {thrust_N:.4g} N is above the engine's max-RPM thrust {F_max:.4g} N at "
                f"{cond}; the engine cannot give it (lower the demand or add engines)"
            )
        if thrust_N == F_max:
            return 1.0
        t_lo, F_lo = self._branch_start(T0_K, p0_Pa, V_m_s)
        if thrust_N < F_lo:
            raise ThrustRangeError(
                f"thrust {thrust_N:.4g} N is below the lowest thrust {F_lo:.4g} N the engine "
                f"gives at {cond} (idle or windmilling limit); the steady map covers "
                f"[{F_lo:.4g}, {F_max:.4g}] N"
            )
        if thrust_N == F_lo:
            return t_lo

        def res(t):
            return self.steady(t, T0_K, p0_Pa, V_m_s).thrust_N - thrust_N

        from scipy.optimize import brentq  # here: a component that only evaluates never needs it

        return brentq(res, t_lo, 1.0, xtol=1e-15, rtol=8.9e-16, maxiter=200)

    def _branch_start(self, T0_K, p0_Pa, V_m_s) -> tuple[float, float]:
        """Throttle and thrust where the increasing branch of the steady map starts."""
        n = 32
        ts, Fs = [], []
        for i in range(n + 1):
            t = i / n
            try:
                Fs.append(self.steady(t, T0_K, p0_Pa, V_m_s).thrust_N)
                ts.append(t)
            except CycleOperatingError:
                if ts:
                    raise
        if not ts:
            raise ThrustRangeError("the engine has no operating point at any throttle here")
        if ts[0] > 0.0:  # windmilling below some throttle: refine the boundary
            a, b = ts[0] - 1.0 / n, ts[0]
            for _ in range(50):
                m = 0.5 * (a + b)
                try:
                    self.steady(m, T0_K, p0_Pa, V_m_s)
                    b = m
                except CycleOperatingError:
                    a = m
            ts.insert(0, b)
            Fs.insert(0, self.steady(b, T0_K, p0_Pa, V_m_s).thrust_N)
        i = min(range(len(Fs)), key=Fs.__getitem__)
        return ts[i], Fs[i]
