"""The engine bleed penalty as a table: ``EngineBleedPenalty.for_ratio`` without the solve.

``EngineBleedPenalty.for_ratio(r, T0, p0, V, N)`` (bleed.py, "the Newton path") finds the
bleed fraction ``b`` whose bled air is ``r`` times the bled engine's primary jet flow and the
bled cycle's thrust and fuel-flow factors: three to four matched cycle points, ~600 k
instructions per engine. ``BleedTable`` gives the same numbers from a 4-D table over

- the secondary-flow ratio ``r = ms/mp`` (the FMU's input ``ms_total``), 0-0.29;
- the corrected spool speed ``n = (N/Nmax)/sqrt(Tt2/T_ref)``, 0.30-1.10;
- the flight Mach number, 0-0.6;
- the free-stream static temperature ``T0``, 260-300 K (ISA: 291.4 K at -500 m, 268.7 K at
  3000 m);

over which the cycle is similar: at fixed ``(n, Mach, T0)`` every thrust scales with ``p0``
and the factors do not depend on it (``cycle.py``: the matching is exact in ``p0``). It is
opt-in (``EngineBleedPenalty(cycle, table=True)``; bleed.py says why the Newton path is the
default).

What it stores (per node, from the Newton path at ``p0 = p_ref``), all smooth and none a
ratio through zero:

- ``f_eff = b/((1 - b) r) - 1``, the bled engine's fuel-air ratio that the bookkeeping
  ``mb/mp = b/((1 - b)(1 + f))`` gives (at ``r = 0`` the unbled engine's): the table returns
  ``b = q/(1 + q)`` with ``q = r (1 + f_eff)``, exact bookkeeping around a ~0.02 quantity;
- ``dF = F_unbled (1 - thrust_factor)``, the corrected net-thrust loss (N at ``p_ref``),
  and ``F_unbled``: the thrust factor is ``1 - dF/F_unbled`` (the thrust factor itself
  interpolates badly: at a low spool speed in flight ``F_unbled`` passes through zero);
- ``dff = 1 - fuel_factor``, the relative fuel-flow saving.

At ``r = 0`` every ``dF`` and ``dff`` node is exactly 0, so zero bleed gives the factors
exactly 1 (and ``b = 0``). Interpolation: multilinear in ``(n, Mach, T0)`` and cubic in
``r`` (the cubic through four r nodes, i-1..i+2, shifted inwards at the ends; a cell keeps
the power-basis coefficients, nested Horner: ~100 multiply-adds). Cubic in ``r`` because
the two engines of a turn differ only in ``r`` (same spool, same flight condition): a
multilinear table's slope error in ``r`` moved the yaw trim's ms_yaw of a 5 deg turn at
61.1 m/s by 3.6e-3 relative (the engines' thrust difference by 0.008 N), the cubic by
5e-5. ``TABLE_TOLERANCE`` says what the table gives against the Newton path (tested in
``tests/test_bleed_table.py`` on a dense random sample of the envelope); cubic in
``(r, n, Mach)`` on a grid twice as coarse measured 1.5x less error in thrust but leaves
~4x as many feasible points to the Newton path (its wider stencil reaches the edge
sooner), so the finer grid multilinear in ``(n, Mach, T0)`` is used.

The feasibility edge: a table cell is used only when every node it reads has an operating
point with both net thrusts at least ``F_MARGIN_N`` (corrected) and a thrust loss > 0;
anywhere else (a cell touching the edge, an input outside the table, NaN, a non-number)
``lookup`` returns None and the caller takes the Newton path, which gives the refusal
(``BleedThrustError``, ``BleedInputError``, the cycle's errors) with its message.

Where the nodes come from: computed from the Newton path the first time a cell is read
(up to 32 nodes of ~50-100 us each: 2-4 ms a new cell, less where it shares nodes with
cells already read) and kept in the table object for the life of the process: deterministic (a
node is the Newton path's value at the node, whatever asked first), nothing on disk, so
nothing can be stale or damaged.
"""

from __future__ import annotations

import math

from .cycle_table import MACH_MAX, N_CORR_MAX

#: the table's axes: (first node, spacing, number of cells) of r, n, Mach, T0 (K)
R_AXIS = (0.0, 0.01, 29)
N_AXIS = (0.30, 0.01, 80)
M_AXIS = (0.0, 0.0125, 48)
T_AXIS = (260.0, 10.0, 4)
_INSIDE = 1.0 - 1e-12
#: (r, n, Mach, T0), in the order of a node's indices
AXES = (R_AXIS, N_AXIS, M_AXIS, T_AXIS)
#: the static pressures (Pa) the table answers for (the factors do not depend on p0; the
#: envelope's ISA range is 70.1-107.5 kPa): outside, the Newton path and its checks
P_RANGE = (5.0e4, 1.2e5)
#: a cell is used only if every node it reads has both net thrusts >= this (N at p_ref)
F_MARGIN_N = 1.0
#: the accuracy the table is tested to against the Newton path over the envelope
#: (tests/test_bleed_table.py; measured on 3000 points: 4.9e-7, 0.014 N, 0.028 N, 4.8e-4)
TABLE_TOLERANCE = {
    "bleed_fraction_abs": 1e-6,
    "thrust_N_p99": 0.02,
    "thrust_N_max": 0.04,
    "fuel_factor_abs": 1e-3,
}


class BleedTable:
    """Lazily filled table of one ``EngineBleedPenalty`` (module docstring)."""

    def __init__(self, penalty):
        self.penalty = penalty
        d = penalty.cycle.design
        self._a_fac = d.gamma_air * d.cp_air * (d.gamma_air - 1.0) / d.gamma_air
        self._cpa2 = 2.0 * d.cp_air
        self._Tref = d.T_ref_K
        self._pref = d.p_ref_Pa
        self._nodes: dict = {}
        self._cells: dict = {}

    def node(self, i: int, j: int, k: int, m: int):
        """(f_eff, dF, dff, F_unbled) at node (i, j, k, m) of (r, n, Mach, T0), from the
        Newton path at ``p_ref``, or None off the feasible set (module docstring)."""
        key = (i, j, k, m)
        try:
            return self._nodes[key]
        except KeyError:
            pass
        r, n, mach, T0 = (ax[0] + q * ax[1] for ax, q in zip(AXES, key, strict=True))
        # the last nodes lie on the cycle tables' ends: 1e-12 inside (or round-off in the
        # grid and in V -> Mach puts them out, and the cells at the end would be lost)
        n, mach = min(n, N_CORR_MAX * _INSIDE), min(mach, MACH_MAX * _INSIDE)
        V = mach * math.sqrt(self._a_fac * T0)
        N = n * math.sqrt((T0 + V * V / self._cpa2) / self._Tref)
        pen, p0 = self.penalty, self._pref
        val = None
        try:
            p = pen.cycle.point(N, T0, p0, V)
            F0 = p.thrust_N
            if r == 0.0:
                val = (p.fuel_air_ratio, 0.0, 0.0, F0)
            else:
                b, tf, ff = pen.for_ratio_newton(r, T0, p0, V, N)
                dF = F0 * (1.0 - tf)
                if dF > 0.0 and F0 - dF >= F_MARGIN_N:
                    val = (b / ((1.0 - b) * r) - 1.0, dF, 1.0 - ff, F0)
            if F0 < F_MARGIN_N:
                val = None
        except ValueError:  # no operating point, or a refusal: the edge
            val = None
        self._nodes[key] = val
        return val

    def _cell(self, i: int, j: int, k: int, m: int):
        """The coefficients of cell (i, j, k, m) (``_poly``'s layout) of f_eff, dF, dff and
        (over the first r node) F_unbled, or False where a node is off the feasible set.

        The r nodes are i0..i0+3 (i0 = i - 1 inside, shifted inwards at the ends); per r
        node the trilinear coefficients in (n, Mach, T0) by forward differences, then the
        cubic in r through the four as powers of the cell's own offset u."""
        i0 = min(max(i - 1, 0), R_AXIS[2] - 3)
        ys = []
        for a in range(4):
            for b in (0, 1):
                for c in (0, 1):
                    for d in (0, 1):
                        v = self.node(i0 + a, j + b, k + c, m + d)
                        if v is None:
                            return False
                        ys.append(v)
        W = _TO_POWERS[i - i0]
        out = []
        for q in range(4):
            y = [v[q] for v in ys]
            for base in range(0, 32, 8):  # trilinear coefficients of each r node
                for stride in (1, 2, 4):  # forward differences along T0, Mach, n
                    for t in range(8):
                        if t & stride:
                            y[base + t] -= y[base + t - stride]
            out.append([sum(W[p][a] * y[8 * a + t] for a in range(4))
                        for p in range(4) for t in range(8)])  # fmt: skip
        return out[0], out[1], out[2], out[3][:8]

    def lookup(self, r, T0_K, p0_Pa, V_m_s, spool_frac):
        """(bleed fraction, thrust factor, fuel factor) as ``for_ratio``, or None where the
        table does not answer (the caller takes the Newton path)."""
        try:
            if not (P_RANGE[0] <= p0_Pa <= P_RANGE[1] and V_m_s >= 0.0 and T0_K > 0.0):
                return None
            # the four coordinates in cells of their axes (AXES)
            u = (r - R_AXIS[0]) / R_AXIS[1]
            v = spool_frac / math.sqrt((T0_K + V_m_s * V_m_s / self._cpa2) / self._Tref)
            v = (v - N_AXIS[0]) / N_AXIS[1]
            w = (V_m_s / math.sqrt(self._a_fac * T0_K) - M_AXIS[0]) / M_AXIS[1]
            s = (T0_K - T_AXIS[0]) / T_AXIS[1]
        except (TypeError, ValueError):  # not a number: the Newton path's checks name it
            return None
        if not (
            0.0 <= u <= R_AXIS[2]
            and 0.0 <= v <= N_AXIS[2]
            and 0.0 <= w <= M_AXIS[2]
            and 0.0 <= s <= T_AXIS[2]
        ):
            return None  # outside the table, or NaN
        i, j, k, m = int(u), int(v), int(w), int(s)
        i -= i == R_AXIS[2]  # the last node: the last cell's far side
        j -= j == N_AXIS[2]
        k -= k == M_AXIS[2]
        m -= m == T_AXIS[2]
        key = ((i * 128 + j) * 64 + k) * 8 + m
        cell = self._cells.get(key)
        if cell is None:
            cell = self._cells[key] = self._cell(i, j, k, m)
        if cell is False:
            return None
        if r == 0.0:
            return 0.0, 1.0, 1.0
        u -= i
        v -= j
        w -= k
        s -= m
        cf, cF, cm, c0 = cell
        q = r * (1.0 + _poly(cf, u, v, w, s))
        F0 = ((c0[0] + s * c0[1]) + w * (c0[2] + s * c0[3])) + v * (
            (c0[4] + s * c0[5]) + w * (c0[6] + s * c0[7])
        )
        return q / (1.0 + q), 1.0 - _poly(cF, u, v, w, s) / F0, 1.0 - _poly(cm, u, v, w, s)


def _powers(o: int) -> list[list[float]]:
    """W with ``W[p][a]`` the weight of r node a (at offset a - o from the cell's lower
    node) in the coefficient of u**p of the cubic through the four nodes."""
    import numpy as np

    V = np.array([[float(a - o) ** p for p in range(4)] for a in range(4)])
    return np.linalg.inv(V).tolist()


#: ``_powers`` for the cell's lower node at stencil position 0, 1, 2
_TO_POWERS = [_powers(o) for o in range(3)]


def _poly(c: list, u: float, v: float, w: float, s: float) -> float:
    """The cubic in u of trilinear polynomials in (v, w, s): ``c[8 p + t]`` is the
    coefficient of u^p v^b w^c s^d, t = 4 b + 2 c + d (nested Horner)."""
    a3 = ((c[24] + s * c[25]) + w * (c[26] + s * c[27])) + v * (
        (c[28] + s * c[29]) + w * (c[30] + s * c[31])
    )
    a2 = ((c[16] + s * c[17]) + w * (c[18] + s * c[19])) + v * (
        (c[20] + s * c[21]) + w * (c[22] + s * c[23])
    )
    a1 = ((c[8] + s * c[9]) + w * (c[10] + s * c[11])) + v * (
        (c[12] + s * c[13]) + w * (c[14] + s * c[15])
    )
    a0 = ((c[0] + s * c[1]) + w * (c[2] + s * c[3])) + v * (
        (c[4] + s * c[5]) + w * (c[6] + s * c[7])
    )
    return ((a3 * u + a2) * u + a1) * u + a0
