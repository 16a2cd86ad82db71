"""What supplying the co-flow secondary air costs: bleed penalties (swappable component).

Contract (``BleedPenalty``):

- ``factors(bleed_fraction, T0_K, p0_Pa, V_m_s, spool_frac) -> (thrust_factor, fuel_factor)``:
  the engine's thrust and fuel flow are the unbled engine's times these (``MicroJet.outputs``).
  ``bleed_fraction`` is the fraction of the compressor air taken for the secondary flow,
  ``spool_frac`` the engine's spool state N/Nmax (it sets the unbled TIT), flight condition SI.
- ``supply_power_W(ms_kg_s, T0_K, p0_Pa, V_m_s, spool_frac)``: external power needed to
  deliver ``ms`` of secondary air (0 when the engine pays in thrust instead);
- ``description``: what the supply costs, in words.

Variants:

- ``EngineBleedPenalty``: the air is bled at the compressor exit at constant turbine entry
  temperature (seed Fig. 12), with the same cycle code as the engine, so at zero bleed the
  factors are exactly 1 and ``thrust_factor * thrust(unbled) == thrust(bled cycle)``.
  The CTAT micro-jet loses about 3 % of thrust per 1 % bled at SLS max RPM (a low-pressure-
  ratio, low-efficiency engine has little turbine margin; the seed calls it "severe"),
  against ~2 %/% often quoted for larger engines. ``bleed_for_ratio`` (the bleed fraction
  for a co-flow ratio ms/mp) takes two Newton steps on the exact bookkeeping over the
  tabulated cycle (three bled cycle points; within 1e-9 of the root-found solve, tested).
- ``ExternalAirSupply``: a compressed-air tank or an electric compressor; no engine penalty
  (factors 1). Reports the isentropic compressor power to raise ``ms`` from free-stream
  total conditions to the co-flow slot pressure (the primary nozzle's total pressure times
  ``secondary_supply.supply_pressure_factor``), and sizes a tank for an endurance.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import NamedTuple

from .bleed_table import table_for
from .cycle import BLEED_MAX, CycleDesign, TurbojetCycle, cycle_for

#: Newton steps of ``EngineBleedPenalty.bleed_for_ratio`` (each one bled cycle point)
NEWTON_BLEED = 2
#: bisection steps of the limits a refusal names (``EngineBleedPenalty._no_thrust_msg``)
LIMIT_BISECTIONS = 40


class BleedInputError(ValueError):
    """A bleed fraction, secondary mass flow or endurance outside its range (or NaN)."""


class BleedThrustError(BleedInputError):
    """The engine cannot deliver the bleed with positive net thrust at its spool speed (the
    thrust factor, a ratio of net thrusts, would leave (0, 1])."""


def _finite(x) -> bool:
    try:
        return math.isfinite(x)
    except TypeError:
        return False


class BleedPenalty(ABC):
    """What taking the co-flow secondary air costs (module docstring)."""

    name: str = "bleed penalty"
    description: str = ""

    @abstractmethod
    def factors(
        self, bleed_fraction: float, T0_K: float, p0_Pa: float, V_m_s: float, spool_frac: float
    ) -> tuple[float, float]:
        """(thrust factor, fuel-flow factor) of the engine."""

    @abstractmethod
    def supply_power_W(
        self, ms_kg_s: float, T0_K: float, p0_Pa: float, V_m_s: float, spool_frac: float
    ) -> float:
        """External power (W) needed to deliver ``ms_kg_s`` of secondary air."""

    def _check_bleed(self, b) -> float:
        if not _finite(b) or not 0.0 <= b <= BLEED_MAX:
            raise BleedInputError(
                f"{self.name}: bleed fraction {b!r} is outside [0, {BLEED_MAX:g}] (a fraction "
                "of the compressor flow, not percent)"
            )
        return float(b)

    def _check_ms(self, ms) -> float:
        if not _finite(ms) or ms < 0.0:
            raise BleedInputError(
                f"{self.name}: secondary mass flow {ms!r} kg/s must be a finite number >= 0"
            )
        return float(ms)


class EngineBleedPenalty(BleedPenalty):
    """Secondary air bled from the engine compressor at constant TIT (cycle.py)."""

    name = "engine compressor bleed"
    description = (
        "secondary air bled at the compressor exit at constant turbine entry temperature: "
        "no external power, the engine pays in thrust (and fuel) - seed Fig. 12"
    )

    def __init__(self, cycle: TurbojetCycle, table: bool = True):
        self.cycle = cycle
        #: ``for_ratio`` from the table (bleed_table.py; the default), or None
        #: (``table=False``): the Newton path. The table is the cycle's own
        #: (``bleed_table.table_for``: one per cycle and process, its nodes shared by every
        #: penalty of that cycle, each node the Newton path's value whoever asked first,
        #: the default system's from ftv/data/ctat/bleed_nodes.json). Against the Newton
        #: path in the FMU system (bench/bleed_compare.py): the README's trims' throttles
        #: within 2.4e-6 (1.5e-5 at the slowest design speed, 36 m/s: the table's thrust
        #: error there, 0.0017 N, over the thrust's slope, 107 N per unit throttle),
        #: alpha 1e-13 deg, the 400-point cruise study's throttle 5.4e-6 and ms 2.1e-7,
        #: the LQR gains 2.9e-4 relative
        self.table = (
            table_for(cycle, lambda: EngineBleedPenalty(cycle, table=False)) if table else None
        )

    @classmethod
    def from_vehicle(cls, vehicle, table: bool = True) -> EngineBleedPenalty:
        return cls(cycle_for(CycleDesign.from_vehicle(vehicle)), table)

    def factors(self, bleed_fraction, T0_K, p0_Pa, V_m_s, spool_frac):
        """(thrust factor, fuel factor) = the bled cycle's net thrust and fuel flow over the
        unbled engine's, at the same spool command (the same TIT).

        The thrust factor is a ratio of net thrusts, and in flight at a low spool speed
        the ram drag of the intake air comes close to the gross thrust: the unbled net
        thrust passes through zero (at 80 m/s, sea level, at N/Nmax = 0.361) and so does
        the bled engine's, at a higher spool speed. A ratio taken there is meaningless
        (it grew without bound, changed sign, and exceeded 1 where both thrusts were
        negative: bleeding seemed to add thrust). Where both thrusts are positive the
        bled engine gives less (the bled air is compressed but never expanded through the
        turbine and the nozzle, and the spool slows at the held TIT), so the factor is in
        (0, 1) and falls with the bleed; elsewhere the engine cannot pay for that bleed
        with thrust, and ``BleedThrustError`` names the spool speed, the bleed asked,
        the most this engine gives with positive thrust there and the spool speed this
        bleed needs."""
        b = self._check_bleed(bleed_fraction)
        r0 = self.cycle.point(spool_frac, T0_K, p0_Pa, V_m_s)  # validates the condition
        if b == 0.0:
            return 1.0, 1.0
        rb = self.cycle.point(spool_frac, T0_K, p0_Pa, V_m_s, b)
        if not (r0.thrust_N > 0.0 and rb.thrust_N > 0.0):
            raise BleedThrustError(self._no_thrust_msg(b, r0, rb, T0_K, p0_Pa, V_m_s, spool_frac))
        if rb.thrust_N > r0.thrust_N:  # bleeding never adds thrust (docstring)
            raise BleedThrustError(
                f"{self.name}: the bled cycle gives more net thrust ({rb.thrust_N:.6g} N) "
                f"than the unbled one ({r0.thrust_N:.6g} N) at N/Nmax = {spool_frac:.4g}, "
                f"bleed fraction {b:.4g}, V = {V_m_s:.4g} m/s: the cycle model is wrong "
                "there (report it); no thrust factor above 1 is returned"
            )
        return rb.thrust_N / r0.thrust_N, rb.mdot_fuel_kg_s / r0.mdot_fuel_kg_s

    def _net_thrust(self, N, T0_K, p0_Pa, V_m_s, b) -> float:
        """Net thrust (N) of the engine bled ``b`` at spool command ``N``; -inf where it has
        no operating point (for the limit searches of ``_no_thrust_msg``)."""
        try:
            return self.cycle.point(N, T0_K, p0_Pa, V_m_s, b).thrust_N
        except ValueError:
            return -math.inf

    def _no_thrust_msg(self, b, r0, rb, T0_K, p0_Pa, V_m_s, N) -> str:
        """Why no thrust factor: the limits around (N, b) where the bled (or the unbled)
        net thrust is not positive, found by bisection (only when refusing)."""
        F = self._net_thrust
        b_max = 0.0  # the largest bleed with positive net thrust at this spool speed
        if r0.thrust_N > 0.0:
            lo, hi = 0.0, b
            for _ in range(LIMIT_BISECTIONS):
                m = 0.5 * (lo + hi)
                lo, hi = (m, hi) if F(N, T0_K, p0_Pa, V_m_s, m) > 0.0 else (lo, m)
            b_max = lo
        if b_max > 0.0:
            p = self.cycle.point(N, T0_K, p0_Pa, V_m_s, b_max)
            most = (
                f"at most {100 * b_max:.4g} % of its compressor air (ms/mp "
                f"{100 * p.mdot_bleed_kg_s / p.mdot_primary_kg_s:.4g} %)"
            )
        else:
            most = "no bleed air at all"
        if F(1.0, T0_K, p0_Pa, V_m_s, b) > 0.0:  # the lowest spool speed for this bleed
            lo, hi = N, 1.0
            for _ in range(LIMIT_BISECTIONS):
                m = 0.5 * (lo + hi)
                lo, hi = (lo, m) if F(m, T0_K, p0_Pa, V_m_s, b) > 0.0 else (m, hi)
            need = f"needs N/Nmax >= {hi:.4g}"
        else:
            need = "leaves no positive net thrust even at max RPM"
        already = " already" if not r0.thrust_N > 0.0 else ""
        # the limits first: a host may show only the first few hundred characters
        return (
            f"{self.name}: bleeding {100 * b:.4g} % of the compressor air at N/Nmax = {N:.4g} "
            f"{need} (V = {V_m_s:.4g} m/s, T0 = {T0_K:.2f} K, p0 = {p0_Pa:.0f} Pa): at "
            f"N/Nmax = {N:.4g} the engine gives {most} with positive net thrust; this bleed "
            f"would leave {rb.thrust_N:.4g} N (unbled {r0.thrust_N:.4g} N{already}: the ram "
            "drag of the intake air exceeds the gross thrust), so no thrust factor in (0, 1] "
            "exists. Raise the throttle, bleed less, or use an external air supply"
        )

    def supply_power_W(self, ms_kg_s, T0_K, p0_Pa, V_m_s, spool_frac):
        self._check_ms(ms_kg_s)
        return 0.0

    def secondary_flow_kg_s(self, bleed_fraction, T0_K, p0_Pa, V_m_s, spool_frac) -> float:
        """Bled air (kg/s) at this bleed fraction (the compressor flow drops with the spool)."""
        b = self._check_bleed(bleed_fraction)
        return self.cycle.point(spool_frac, T0_K, p0_Pa, V_m_s, b).mdot_bleed_kg_s

    def bleed_for_ratio(self, r, T0_K, p0_Pa, V_m_s, spool_frac, solve=False) -> float:
        """Bleed fraction whose bled air is ``r`` times the (bled engine's) primary flow.

        The bookkeeping ``mb = b m_air``, ``mp = (1 - b) m_air (1 + f)`` makes the ratio
        ``mb/mp = b/((1 - b)(1 + f(b)))`` exactly, with ``f(b)`` the bled engine's fuel-air
        ratio (it rises a little as the spool slows at constant TIT). So ``b = F(f(b))``
        with ``F(f) = q/(1 + q)``, ``q = r (1 + f)``: from the unbled ``f``, two Newton
        steps on ``g(b) = b - F(f(b))`` with the secant slope of ``f`` (``NEWTON_BLEED``;
        three bled cycle points, the last one the point the factors use). Within 1e-9
        relative of the root-found solve (``solve=True``: brentq on the same residual,
        ~10 cycle points) over the engine envelope (tested), and smooth in every input (a
        fixed number of steps). Outside the fast path's reach (a point not sustainable,
        b beyond the tables) it falls back to the solve, which names the limit."""
        if not _finite(r) or r < 0.0:
            raise BleedInputError(f"{self.name}: secondary-flow ratio {r!r} must be >= 0")
        if r == 0.0:
            return 0.0
        if not solve:
            try:
                b = self._bleed_newton(r, T0_K, p0_Pa, V_m_s, spool_frac)
            except ValueError:
                b = None
            if b is not None:
                return b
        return self._bleed_solve(r, T0_K, p0_Pa, V_m_s, spool_frac)

    def _bleed_newton(self, r, T0_K, p0_Pa, V_m_s, N) -> float | None:
        """``bleed_for_ratio``'s Newton steps (None where they leave the tables)."""
        f_prev = self.cycle.point(N, T0_K, p0_Pa, V_m_s).fuel_air_ratio
        fuel_air = self.cycle.bled_fuel_air  # (the iterates need nothing else of a point)
        q = r * (1.0 + f_prev)
        b_prev, b = 0.0, q / (1.0 + q)  # the fixed point at the unbled fuel-air ratio
        slope = 0.0
        for _ in range(NEWTON_BLEED):
            if not 0.0 < b <= BLEED_MAX:
                return None
            f = fuel_air(N, T0_K, p0_Pa, V_m_s, b)
            if b != b_prev:
                slope = (f - f_prev) / (b - b_prev)  # secant slope df/db
            q = r * (1.0 + f)
            F = q / (1.0 + q)
            b_prev, f_prev = b, f
            b -= (b - F) / (1.0 - r / ((1.0 + q) * (1.0 + q)) * slope)  # dF/df = r/(1+q)^2
        return b if 0.0 < b <= BLEED_MAX else None

    def _bleed_solve(self, r, T0_K, p0_Pa, V_m_s, spool_frac) -> float:
        """``bleed_for_ratio`` by a root finder on ``mb/mp - r`` (the full path)."""

        def ratio(b):
            p = self.cycle.point(spool_frac, T0_K, p0_Pa, V_m_s, b)
            return p.mdot_bleed_kg_s / p.mdot_primary_kg_s - r

        hi = BLEED_MAX
        try:
            top = ratio(hi)
        except ValueError:  # not sustainable at the table's top: find the largest that is
            lo_ok, hi_bad = 0.0, hi
            for _ in range(50):
                m = 0.5 * (lo_ok + hi_bad)
                try:
                    ratio(m)
                    lo_ok = m
                except ValueError:
                    hi_bad = m
            hi, top = lo_ok, ratio(lo_ok) if lo_ok > 0.0 else -r
        if top < 0.0:
            raise BleedInputError(
                f"{self.name}: a secondary flow of {100 * r:.4g} % of the primary flow cannot be "
                f"bled at N/Nmax = {spool_frac:.4g} (the most is {100 * (top + r):.4g} % at bleed "
                f"fraction {hi:.4g}); use an external air supply"
            )
        from scipy.optimize import brentq  # here: the components only evaluate

        return brentq(ratio, 0.0, hi, xtol=1e-14, rtol=1e-14)

    def for_ratio(self, r, T0_K, p0_Pa, V_m_s, spool_frac, air: bool = False) -> tuple:
        """(bleed fraction, thrust factor, fuel factor) for a secondary flow ``r`` times
        the bled engine's own primary jet flow (the co-flow map's ms/mp). The bookkeeping
        from the compressor to the jet: compressor flow = primary jet flow - fuel flow +
        bled flow, bled flow = r x primary jet flow = bleed fraction x compressor flow.

        By default (``table=True``) from the table (``bleed_table.BleedTable``, within
        its ``TABLE_TOLERANCE`` of the Newton path, bench/bench_bleed.py for the speed)
        where it answers, else (the feasibility edge, outside the table)
        ``for_ratio_newton``, which also gives every refusal; with ``table=False`` the
        Newton path everywhere.

        ``air``: a fourth number, the bled engine's compressor air flow (kg/s: the bled
        cycle point's ``mdot_air_kg_s``, from the table where it answers, within
        ``bleed_table.TABLE_TOLERANCE["air_rel"]``), for the ram drag of a right-hand side
        that needs nothing else of the bled point (``CTATModel.rhs``).

        The last answer is kept with its arguments and given again for the same ones, bit
        for bit (it is a function of them; a zero among them is not taken as the same,
        as ``-0.0 == 0.0`` would): the bleed penalty asks for each engine in turn, and
        the two of a symmetric flight ask the same (issue 30)."""
        key = (r, T0_K, p0_Pa, V_m_s, spool_frac)
        last = self._last
        if last is not None and last[0] == key and last[1] is air and 0.0 not in key:
            return last[2]
        got = self._for_ratio(r, T0_K, p0_Pa, V_m_s, spool_frac, air)
        self._last = (key, air, got)
        return got

    #: (arguments, ``air``, answer) of the last ``for_ratio`` (None: none yet)
    _last: tuple | None = None

    def loads_for_ratio(self, r, T0_K, p0_Pa, V_m_s, spool_frac) -> tuple[float, float]:
        """(thrust factor, bled compressor air flow kg/s): the second and fourth numbers of
        ``for_ratio(..., air=True)``, the same floats, which is all a right-hand side needs
        of the bled point (its thrust and ram drag; ``CTATModel.rhs``): from the table
        without its bleed-fraction and fuel-factor polynomials (``BleedTable.lookup_loads``),
        else the Newton path's. The last answer is kept as ``for_ratio``'s is."""
        key = (r, T0_K, p0_Pa, V_m_s, spool_frac)
        last = self._last_loads
        if last is not None and last[0] == key and 0.0 not in key:
            return last[1]
        got = None
        if self.table is not None:
            got = self.table.lookup_loads(r, T0_K, p0_Pa, V_m_s, spool_frac)
        if got is None:
            _, tf, _, air = self._for_ratio(r, T0_K, p0_Pa, V_m_s, spool_frac, True)
            got = tf, air
        self._last_loads = (key, got)
        return got

    #: (arguments, answer) of the last ``loads_for_ratio`` (None: none yet)
    _last_loads: tuple | None = None

    def _for_ratio(self, r, T0_K, p0_Pa, V_m_s, spool_frac, air) -> tuple:
        if self.table is not None:
            got = self.table.lookup(r, T0_K, p0_Pa, V_m_s, spool_frac, air)
            if got is not None:
                return got
        got = self.for_ratio_newton(r, T0_K, p0_Pa, V_m_s, spool_frac)
        if air:  # the point ``factors`` just computed (memoised)
            b = got[0]
            return (*got, self.cycle.point(spool_frac, T0_K, p0_Pa, V_m_s, b).mdot_air_kg_s)
        return got

    def for_ratio_newton(self, r, T0_K, p0_Pa, V_m_s, spool_frac) -> tuple[float, float, float]:
        """``for_ratio`` by ``bleed_for_ratio`` and ``factors`` (the Newton path: three
        bled cycle points; the reference of the table)."""
        b = self.bleed_for_ratio(r, T0_K, p0_Pa, V_m_s, spool_frac)
        tf, ff = self.factors(b, T0_K, p0_Pa, V_m_s, spool_frac)
        return b, tf, ff


class TankSizing(NamedTuple):
    """Compressed-air tank for a secondary flow and an endurance (SI)."""

    air_used_kg: float
    volume_m3: float
    shell_mass_kg: float
    loaded_mass_kg: float  #: shell + full charge of air
    p_tank_Pa: float
    p_empty_Pa: float  #: tank pressure at which the regulator can no longer hold the supply


class ExternalAirSupply(BleedPenalty):
    """Secondary air from a tank or an electric compressor: no engine penalty."""

    name = "external air supply"
    description = (
        "secondary air from a compressed-air tank or an electric compressor: no engine "
        "penalty (factors 1); costs compressor power or tank mass"
    )

    def __init__(
        self,
        cycle: TurbojetCycle,
        eta_compressor: float,
        supply_pressure_factor: float,
        tank_pressure_Pa: float,
        tank_min_pressure_factor: float,
        tank_temperature_K: float,
        tank_pv_per_mass_J_kg: float,
    ):
        for k, v in (("eta_compressor", eta_compressor), ("tank_pressure", tank_pressure_Pa),
                     ("tank_temperature", tank_temperature_K),
                     ("tank_pv_per_mass", tank_pv_per_mass_J_kg),
                     ("supply_pressure_factor", supply_pressure_factor),
                     ("tank_min_pressure_factor", tank_min_pressure_factor)):  # fmt: skip
            if not _finite(v) or v <= 0.0:
                raise BleedInputError(f"{self.name}: parameter {k} = {v!r} must be > 0")
        if eta_compressor > 1.0:
            raise BleedInputError(f"{self.name}: eta_compressor {eta_compressor!r} exceeds 1")
        self.cycle = cycle
        self.eta_compressor = float(eta_compressor)
        self.supply_pressure_factor = float(supply_pressure_factor)
        self.tank_pressure_Pa = float(tank_pressure_Pa)
        self.tank_min_pressure_factor = float(tank_min_pressure_factor)
        self.tank_temperature_K = float(tank_temperature_K)
        self.tank_pv_per_mass_J_kg = float(tank_pv_per_mass_J_kg)
        d = cycle.design
        self._cp = d.cp_air
        self._k = (d.gamma_air - 1.0) / d.gamma_air
        self._R = d.cp_air * self._k

    @classmethod
    def from_vehicle(cls, vehicle) -> ExternalAirSupply:
        s = "secondary_supply."
        return cls(
            cycle_for(CycleDesign.from_vehicle(vehicle)),
            vehicle.si(s + "eta_compressor"),
            vehicle.si(s + "supply_pressure_factor"),
            vehicle.si(s + "tank_pressure"),
            vehicle.si(s + "tank_min_pressure_factor"),
            vehicle.si(s + "tank_temperature"),
            vehicle.si(s + "tank_pv_per_mass"),
        )

    def factors(self, bleed_fraction, T0_K, p0_Pa, V_m_s, spool_frac):
        self._check_bleed(bleed_fraction)
        return 1.0, 1.0

    def supply_pressure_Pa(self, T0_K, p0_Pa, V_m_s, spool_frac) -> float:
        """Total pressure the secondary air must be delivered at (the primary nozzle's pt5)."""
        return self.cycle.point(spool_frac, T0_K, p0_Pa, V_m_s).pt5_Pa * self.supply_pressure_factor

    def supply_power_W(self, ms_kg_s, T0_K, p0_Pa, V_m_s, spool_frac):
        """Shaft power (W): ms cp Tt0 ((p_supply/pt0)^((g-1)/g) - 1)/eta from free-stream
        total conditions (a ram-fed compressor); 0 if ram pressure alone suffices."""
        ms = self._check_ms(ms_kg_s)
        r = self.cycle.point(spool_frac, T0_K, p0_Pa, V_m_s)
        ps = r.pt5_Pa * self.supply_pressure_factor
        if ps <= r.pt0_Pa or ms == 0.0:
            return 0.0
        return ms * self._cp * r.Tt2_K * ((ps / r.pt0_Pa) ** self._k - 1.0) / self.eta_compressor

    def tank(self, ms_kg_s, endurance_s, T0_K, p0_Pa, V_m_s, spool_frac) -> TankSizing:
        """Tank holding ``ms_kg_s`` for ``endurance_s`` s above the regulator's minimum inlet
        pressure (isothermal blow-down at ``tank_temperature``)."""
        ms = self._check_ms(ms_kg_s)
        if not _finite(endurance_s) or endurance_s < 0.0:
            raise BleedInputError(f"{self.name}: endurance {endurance_s!r} s must be >= 0")
        p_min = self.tank_min_pressure_factor * self.supply_pressure_Pa(T0_K, p0_Pa, V_m_s,
                                                                        spool_frac)  # fmt: skip
        if p_min >= self.tank_pressure_Pa:
            raise BleedInputError(
                f"{self.name}: tank pressure {self.tank_pressure_Pa:.4g} Pa is below the "
                f"regulator's minimum inlet pressure {p_min:.4g} Pa"
            )
        RT = self._R * self.tank_temperature_K
        m_used = ms * endurance_s
        vol = m_used * RT / (self.tank_pressure_Pa - p_min)
        shell = self.tank_pressure_Pa * vol / self.tank_pv_per_mass_J_kg
        full = self.tank_pressure_Pa * vol / RT
        return TankSizing(m_used, vol, shell, shell + full, self.tank_pressure_Pa, p_min)
