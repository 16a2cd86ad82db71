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
the default (``EngineBleedPenalty(cycle)``; ``table=False`` gives the Newton path, and the
BleedPenaltyEngine FMU's parameter ``tabulated`` the same choice).

What it stores (per node, from the Newton path at ``p0 = p_ref``), all smooth and none a
ratio through zero:

- ``f_eff = b/((1 - b) r) - 1``, the bled engine's fuel-air ratio that the bookkeeping
  ``mb/mp = b/((1 - b)(1 + f))`` gives (at ``r = 0`` the unbled engine's): the table returns
  ``b = q/(1 + q)`` with ``q = r (1 + f_eff)``, exact bookkeeping around a ~0.02 quantity;
- ``dF = F_unbled (1 - thrust_factor)``, the corrected net-thrust loss (N at ``p_ref``),
  and ``F_unbled``: the thrust factor is ``1 - dF/F_unbled`` (the thrust factor itself
  interpolates badly: at a low spool speed in flight ``F_unbled`` passes through zero);
- ``dff = 1 - fuel_factor``, the relative fuel-flow saving;
- ``dair``, the bled engine's compressor air flow over the unbled engine's, less 1: the
  only part of the bled cycle point the monolithic right-hand side needs (its ram drag,
  ``for_ratio(..., air=True)``; the RHS asks ``lookup_loads``, the thrust factor and this
  alone: two of the four polynomials), which without it computes that point (a line
  search for the bled spool speed, Newton steps and the station chain: ~30 % of the
  RHS). A ratio,
  not the flow itself: the flow varies as ``1/sqrt(T0)`` and with the ram pressure, and
  bilinear in ``(Mach, T0)`` it was 1e-4 off.

At ``r = 0`` every ``dF`` and ``dff`` node is exactly 0, so zero bleed gives the factors
exactly 1 (and ``b = 0``). Interpolation: cubic in ``r`` (the cubic through four r nodes,
i-1..i+2, shifted inwards at the ends), a cubic Hermite in ``n`` (each node's slope the
central difference of its neighbours, one-sided of second order at the axis' ends and
the feasibility edge: C1 in ``n`` wherever the table answers), bilinear in ``(Mach, T0)``
(both fixed in a trim at a given speed and height). A cell keeps its 64 power-basis
coefficients per quantity (nested Horner, unrolled: 63 multiply-adds a quantity).
Cubic in ``r`` because the two engines of a turn differ only in ``r`` (same spool, same
flight condition): a multilinear table's slope error in ``r`` moved the yaw trim's ms_yaw
of a 5 deg turn at 61.1 m/s by 3.6e-3 relative (the engines' thrust difference by
0.008 N), the cubic by 5e-5. The Hermite in ``n`` because the throttle moves ``n``: linear
in ``n`` (the last stop's table) the thrust's slope in throttle jumped at every node, the
error p99 was 0.012 N (now 0.006 N) and the cruise trim's throttle 1.7e-5 from the Newton
path's (now 2.3e-6). ``TABLE_TOLERANCE`` says what the table gives against the Newton path
(tested in ``tests/test_bleed_table.py`` on a dense random sample of the envelope).

The feasibility edge: a table cell is used only when every node it reads has an operating
point with both net thrusts at least ``F_MARGIN_N`` (corrected) and a thrust loss > 0;
anywhere else (a cell touching the edge, an input outside the table, NaN, a non-number)
``lookup`` returns None and the caller takes the Newton path, which gives the refusal
(``BleedThrustError``, ``BleedInputError``, the cycle's errors) with its message.

Where the nodes come from: the shipped ones (``bleed_nodes.py``: the nodes the default
system's trims read, precomputed from the Newton path, for the vehicle's cycle), else
computed from the Newton path the first time a cell is read (up to 64 nodes of ~300 us
each: up to 20 ms a new cell, less where it shares nodes with cells already read);
kept for the life of the process in the cycle's table (``table_for``: one per cycle,
shared by every penalty, model and FMU instance of that cycle in the process):
deterministic (a node is the Newton path's value at the node, whatever asked first, the
shipped ones rounded to 12 digits). Nothing is written at run time; a shipped file of
another cycle, or missing or damaged, is ignored (the nodes are then computed).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math

from . import bleed_nodes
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
#: (tests/test_bleed_table.py; measured on its 955 points: 4.0e-7, 0.0062 N, 0.0081 N,
#: 4.4e-4; the last stop's table linear in n: 0.012 N p99, 0.018 N max on 380 points)
TABLE_TOLERANCE = {
    "bleed_fraction_abs": 1e-6,
    "thrust_N_p99": 0.01,
    "thrust_N_max": 0.015,
    "fuel_factor_abs": 1e-3,
    # the bled engine's compressor flow (``air=True``), relative, and as ram drag (N):
    # measured 1.07e-3 (p99 2.8e-4) at a bled spool speed of 0.27 near the edge, 0.0017 N
    "air_rel": 2e-3,
    "ram_drag_N_max": 0.004,
}
#: how far a trim with the table may lie from the Newton path's (the monolithic model's
#: 288 km/h cruise, tests/test_bleed_table.py; measured: throttle 2.3e-6, ms_pitch 7.2e-8,
#: alpha 6e-18 rad). Slower, the thrust's slope in throttle is smaller and the throttle
#: moves more for the table's thrust error: 1.75e-5 at 36 m/s (0.0017 N over 107 N per
#: unit throttle; tested as that quotient, within ``TABLE_TOLERANCE["thrust_N_max"]``)
TRIM_TOLERANCE = {"throttle_abs": 1e-5, "ms_abs": 1e-6, "alpha_rad_abs": 1e-6}


def design_digest(cycle) -> str:
    """SHA-256 of what a node's value depends on besides the code: the cycle's design
    data (``CycleDesign``, SI) and the table's axes and edge margin (the shipped nodes'
    file carries it: bleed_nodes.py)."""
    text = json.dumps(
        {
            "design": dataclasses.asdict(cycle.design),
            "axes": AXES,
            "F_MARGIN_N": F_MARGIN_N,
            "inside": _INSIDE,
        },
        sort_keys=True,
    )
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def table_for(cycle, newton) -> BleedTable:
    """The table of ``cycle`` (a ``TurbojetCycle``), one per cycle and process: its nodes
    are filled once whichever penalty asks (``cycle_for`` shares the cycle of a design).
    ``newton()`` makes the cycle's Newton-path ``EngineBleedPenalty`` a new table fills
    its nodes from (passed by bleed.py, which imports this module). The last
    ``TABLES_KEPT`` cycles' tables are kept (an uncertainty study makes a cycle per
    sample)."""
    table = _TABLES.pop(id(cycle), None)
    if table is None or table.penalty.cycle is not cycle:
        table = BleedTable(newton())
    _TABLES[id(cycle)] = table  # (last: the most recently used)
    while len(_TABLES) > TABLES_KEPT:
        del _TABLES[next(iter(_TABLES))]
    return table


#: ``table_for``'s tables by the id of their cycle (a table holds its cycle, so the id
#: stays that cycle's while the table is kept), least recently asked first
_TABLES: dict = {}
#: how many cycles' tables ``table_for`` keeps (as ``cycle.cycle_for`` keeps cycles)
TABLES_KEPT = 8


class BleedTable:
    """Lazily filled table of one ``EngineBleedPenalty`` (module docstring)."""

    def __init__(self, penalty, shipped: bool = True):
        """``shipped``: start from the shipped nodes (bleed_nodes.py); False: every node
        from the Newton path."""
        self.penalty = penalty
        d = penalty.cycle.design
        self._a_fac = d.gamma_air * d.cp_air * (d.gamma_air - 1.0) / d.gamma_air
        self._cpa2 = 2.0 * d.cp_air
        self._Tref = d.T_ref_K
        self._pref = d.p_ref_Pa
        self._nodes: dict = {}
        self._cells: dict = {}
        #: the shipped nodes of this cycle (``bleed_nodes.load``), read at the first miss
        self._shipped = None if shipped else bleed_nodes.ShippedNodes()

    def node(self, i: int, j: int, k: int, m: int):
        """(f_eff, dF, dff, F_unbled, dair) at node (i, j, k, m) of (r, n, Mach, T0),
        from the Newton path at ``p_ref``, or None off the feasible set (module
        docstring)."""
        key = (i, j, k, m)
        try:
            return self._nodes[key]
        except KeyError:
            pass
        if self._shipped is None:  # the first miss: the shipped nodes (bleed_nodes.py)
            self._shipped = bleed_nodes.load(design_digest(self.penalty.cycle))
        if self._shipped:
            found, val = self._shipped.get(key)
            if found:
                self._nodes[key] = val
                return val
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
                val = (p.fuel_air_ratio, 0.0, 0.0, F0, 0.0)
            else:
                b, tf, ff = pen.for_ratio_newton(r, T0, p0, V, N)
                dF = F0 * (1.0 - tf)
                if dF > 0.0 and F0 - dF >= F_MARGIN_N:
                    air = pen.cycle.point(N, T0, p0, V, b).mdot_air_kg_s  # (factors' point)
                    val = (b / ((1.0 - b) * r) - 1.0, dF, 1.0 - ff, F0, air / p.mdot_air_kg_s - 1.0)
            if F0 < F_MARGIN_N:
                val = None
        except ValueError:  # no operating point, or a refusal: the edge
            val = None
        self._nodes[key] = val
        return val

    def _cell(self, i: int, j: int, k: int, m: int):
        """The coefficients of cell (i, j, k, m) (``_poly``'s layout) of f_eff, dF, dff,
        F_unbled and dair, or False where a node of the cell is off the feasible set.

        The r nodes are i0..i0+3 (i0 = i - 1 inside, shifted inwards at the ends); per r
        node and (Mach, T0) corner the cubic Hermite in n (``_HERMITE``: its slopes from
        the n nodes j-1..j+2 that are feasible), then the bilinear coefficients in
        (Mach, T0) by forward differences, then the cubic in r through the four r nodes,
        as powers of the cell's own offsets."""
        i0 = min(max(i - 1, 0), R_AXIS[2] - 3)
        if 1 <= j <= N_AXIS[2] - 2:  # every node with both n neighbours: one linear map
            vals = [self.node(i0 + a, j + dj, k + c, m + d) for a in range(4)
                    for c in (0, 1) for d in (0, 1) for dj in (-1, 0, 1, 2)]  # fmt: skip
            if None not in vals:
                import numpy as np

                X = np.array(vals)  # (64 nodes in _INTERIOR's order, 5 quantities)
                out = (_INTERIOR[i - i0] @ X).T.tolist()
                out[3] = (_INTERIOR0 @ X[16 * (i - i0) : 16 * (i - i0 + 1), 3]).tolist()
                return out
        herm = []  # herm[a][corner][q][p]: the cubic in n of quantity q at that node
        for a in range(4):
            per = []
            for c in (0, 1):
                for d in (0, 1):
                    f = {dj: self.node(i0 + a, j + dj, k + c, m + d)
                         for dj in (-1, 0, 1, 2) if 0 <= j + dj <= N_AXIS[2]}  # fmt: skip
                    if f[0] is None or f[1] is None:
                        return False
                    hw = _HERMITE[(f.get(-1) is None) + 2 * (f.get(2) is None)]
                    per.append([[sum(w[p] * f[dj][q] for dj, w in hw) for p in range(4)]
                                for q in range(5)])  # fmt: skip
            herm.append(per)
        W = _TO_POWERS[i - i0]
        out = []
        for q in range(5):
            bil = []  # bil[a][p][t]: t = 2 c + d of Mach^c T0^d
            for corners in herm:
                y00, y01, y10, y11 = (h[q] for h in corners)
                bil.append([(y00[p], y01[p] - y00[p], y10[p] - y00[p],
                             y11[p] - y10[p] - y01[p] + y00[p]) for p in range(4)])  # fmt: skip
            if q == 3:  # F_unbled: no r dependence (the lower r node's; ``_poly0``)
                out.append([bil[i - i0][p][t] for p in range(4) for t in range(4)])
                continue
            out.append([sum(W[P][a] * bil[a][p][t] for a in range(4))
                        for P in range(4) for p in range(4) for t in range(4)])  # fmt: skip
        return out

    def lookup(self, r, T0_K, p0_Pa, V_m_s, spool_frac, air: bool = False):
        """(bleed fraction, thrust factor, fuel factor) as ``for_ratio``, or None where the
        table does not answer (the caller takes the Newton path). ``air``: and the bled
        engine's compressor air flow (kg/s), as ``for_ratio(..., air=True)``: the unbled
        point's (the cycle's, memoised: the caller has just asked for it) times
        ``1 + dair`` (None at ``r = 0``: the unbled point is exact)."""
        at = self._locate(r, T0_K, p0_Pa, V_m_s, spool_frac)
        if at is None:
            return None
        if r == 0.0:
            return None if air else (0.0, 1.0, 1.0)
        (cf, cF, cm, c0, cA), u, v, w, s = at
        q = r * (1.0 + _poly(cf, u, v, w, s))
        F0 = _poly0(c0, v, w, s)
        got = q / (1.0 + q), 1.0 - _poly(cF, u, v, w, s) / F0, 1.0 - _poly(cm, u, v, w, s)
        if air:
            m0 = self.penalty.cycle.point(spool_frac, T0_K, p0_Pa, V_m_s).mdot_air_kg_s
            return (*got, m0 * (1.0 + _poly(cA, u, v, w, s)))
        return got

    def lookup_loads(self, r, T0_K, p0_Pa, V_m_s, spool_frac):
        """(thrust factor, bled compressor air flow kg/s): the second and fourth numbers of
        ``lookup(..., air=True)``, the same floats, without the bleed fraction's and the
        fuel factor's polynomials (what a right-hand side needs of the bled point: its
        thrust and ram drag); None where ``lookup(..., air=True)`` is None."""
        at = self._locate(r, T0_K, p0_Pa, V_m_s, spool_frac)
        if at is None or r == 0.0:
            return None
        (_, cF, _, c0, cA), u, v, w, s = at
        tf = 1.0 - _poly(cF, u, v, w, s) / _poly0(c0, v, w, s)
        m0 = self.penalty.cycle.point(spool_frac, T0_K, p0_Pa, V_m_s).mdot_air_kg_s
        return tf, m0 * (1.0 + _poly(cA, u, v, w, s))

    def _locate(self, r, T0_K, p0_Pa, V_m_s, spool_frac):
        """(the cell's coefficients, u, v, w, s: the offsets in it) of a point, or None
        where the table does not answer (outside it, not a number, a cell at the edge)."""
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
        return cell, u - i, v - j, w - k, s - m


def _powers(o: int) -> list[list[float]]:
    """W with ``W[p][a]`` the weight of r node a (at offset a - o from the cell's lower
    node) in the coefficient of u**p of the cubic through the four nodes."""
    import numpy as np

    V = np.array([[float(a - o) ** p for p in range(4)] for a in range(4)])
    return np.linalg.inv(V).tolist()


#: ``_powers`` for the cell's lower node at stencil position 0, 1, 2
_TO_POWERS = [_powers(o) for o in range(3)]


def _hermite(offsets: tuple[int, ...]) -> list:
    """[(node offset, w)] with ``w[p]`` the weight of that node in the coefficient of
    v**p of the cubic Hermite on [0, 1] from the n nodes at ``offsets`` (0 and 1 the
    cell's): the slope at node 0 (1) the central difference of its neighbours where both
    are among them, else one-sided of second order (j..j+2, or j-1..j+1), else the
    chord. A node's slope so depends on that node's neighbours alone, the same in both
    cells beside it: the interpolant is C1 in n wherever the table answers."""
    import numpy as np

    e = dict(zip(offsets, np.eye(len(offsets)), strict=True))
    f0, f1 = e[0], e[1]
    if -1 in e:
        m0 = (f1 - e[-1]) / 2.0
    else:
        m0 = (-3.0 * f0 + 4.0 * f1 - e[2]) / 2.0 if 2 in e else f1 - f0
    if 2 in e:
        m1 = (e[2] - f0) / 2.0
    else:
        m1 = (3.0 * f1 - 4.0 * f0 + e[-1]) / 2.0 if -1 in e else f1 - f0
    c = [f0, m0, 3.0 * (f1 - f0) - 2.0 * m0 - m1, 2.0 * (f0 - f1) + m0 + m1]
    return [(o, [float(c[p][q]) for p in range(4)]) for q, o in enumerate(offsets)]


#: ``_hermite`` by which of the n nodes j-1, j+2 a cell's node has: both, not j-1, not
#: j+2, neither (at the table's ends and its feasibility edge)
_HERMITE = [_hermite((-1, 0, 1, 2)), _hermite((0, 1, 2)), _hermite((-1, 0, 1)), _hermite((0, 1))]


def _interior() -> tuple[list, object]:
    """``BleedTable._cell``'s coefficients as one linear map of a cell's 64 node values
    (r node a, corner (c, d), n node j + dj: index 16 a + 4 (2 c + d) + dj + 1) where
    every node has both n neighbours (the Hermite weights ``_HERMITE[0]``): by the cell's
    offset in its r stencil, the (64, 64) map to ``_poly``'s coefficients, and the
    (16, 16) map of one r node's values to ``_poly0``'s (F_unbled)."""
    import numpy as np

    Hm = np.zeros((4, 4))  # Hm[dj + 1, p]
    for dj, w in _HERMITE[0]:
        Hm[dj + 1] = w
    B = np.array(
        [[1.0, 0.0, 0.0, 0.0], [-1.0, 1.0, 0.0, 0.0], [-1.0, 0.0, 1.0, 0.0], [1.0, -1.0, -1.0, 1.0]]
    )  # fmt: skip  B[t, corner]: forward differences
    # (P, p, t) x (a, corner, dj + 1), each flattened in that order
    full = [np.einsum("Pa,tc,dp->Pptacd", np.array(W), B, Hm).reshape(64, 64)
            for W in _TO_POWERS]  # fmt: skip
    one = np.einsum("tc,dp->ptcd", B, Hm).reshape(16, 16)
    return full, one


def _poly(c: list, u: float, v: float, w: float, s: float) -> float:
    """The cubic in u of cubics in v of bilinears in (w, s): ``c[4 (4 P + p) + t]`` the
    coefficient of u^P v^p w^c s^d, t = 2 c + d (nested Horner, unrolled: it runs for
    every engine in every right-hand side)."""
    r0 = (
        (
            ((c[12] + s * c[13]) + w * (c[14] + s * c[15])) * v
            + ((c[8] + s * c[9]) + w * (c[10] + s * c[11]))
        )
        * v
        + ((c[4] + s * c[5]) + w * (c[6] + s * c[7]))
    ) * v + ((c[0] + s * c[1]) + w * (c[2] + s * c[3]))
    r1 = (
        (
            ((c[28] + s * c[29]) + w * (c[30] + s * c[31])) * v
            + ((c[24] + s * c[25]) + w * (c[26] + s * c[27]))
        )
        * v
        + ((c[20] + s * c[21]) + w * (c[22] + s * c[23]))
    ) * v + ((c[16] + s * c[17]) + w * (c[18] + s * c[19]))
    r2 = (
        (
            ((c[44] + s * c[45]) + w * (c[46] + s * c[47])) * v
            + ((c[40] + s * c[41]) + w * (c[42] + s * c[43]))
        )
        * v
        + ((c[36] + s * c[37]) + w * (c[38] + s * c[39]))
    ) * v + ((c[32] + s * c[33]) + w * (c[34] + s * c[35]))
    r3 = (
        (
            ((c[60] + s * c[61]) + w * (c[62] + s * c[63])) * v
            + ((c[56] + s * c[57]) + w * (c[58] + s * c[59]))
        )
        * v
        + ((c[52] + s * c[53]) + w * (c[54] + s * c[55]))
    ) * v + ((c[48] + s * c[49]) + w * (c[50] + s * c[51]))
    return ((r3 * u + r2) * u + r1) * u + r0


def _poly0(c: list, v: float, w: float, s: float) -> float:
    """``_poly`` of coefficients without u (16: ``c[4 p + t]``)."""
    return (
        (
            ((c[12] + s * c[13]) + w * (c[14] + s * c[15])) * v
            + ((c[8] + s * c[9]) + w * (c[10] + s * c[11]))
        )
        * v
        + ((c[4] + s * c[5]) + w * (c[6] + s * c[7]))
    ) * v + ((c[0] + s * c[1]) + w * (c[2] + s * c[3]))


#: ``_interior``'s maps, built once
_INTERIOR, _INTERIOR0 = _interior()
