"""Co-flow (Coanda) fluidic thrust-vectoring maps: secondary-flow ratio -> deflection angle.

Contract (``CoflowMap``): ``r = ms/mp`` is the secondary mass flow as a **fraction** of the
primary (nozzle) mass flow of the same engine, ``r >= 0``; angles are in rad.

- ``angle(r)``: deflection magnitude; 0 in the dead zone ``r < r_dead``; non-decreasing;
  ``delta_max`` for ``r >= r_max`` (Coanda saturation: more blowing turns the jet no further);
- ``ratio_for_angle(delta)``: the smallest ``r`` giving ``delta`` in [0, delta_max] (0 for 0),
  exact inverse of ``angle`` on (r_dead, r_max]; an angle above ``delta_max`` raises
  ``CoflowRangeError`` naming the angle and the map's maximum (never a silent clamp);
- ``thrust_ratio(r)``: turned-jet thrust / unturned thrust (default 1);
- ``slope(r)``: d(angle)/dr (for Newton-type trims);
- signed helpers: the nozzle has secondary slots on both sides, so a signed ratio
  (positive: the slot that gives positive deflection) maps to ``deflection(r_signed) =
  sign(r) angle(|r|)`` and back with ``ratio_for_deflection``.

Variants:

- ``QuadraticCoflowMap``: ``delta = a0 + a1 r + a2 r^2`` past the dead zone (seed Fig. 11
  second-order trend line), zero at ``r_dead`` (1.12 % of the primary flow), exactly through
  the seed case study (13.86 %, 13.81 deg), one free curvature ``a2 > 0`` (convex: the
  co-flow gets more effective with blowing, seed section VI), saturating at ``delta_max``.
  Inverse in closed form (stable root of the quadratic).
- ``TabulatedCoflowMap.from_csv(path)``: monotone PCHIP interpolation of a table, exact
  inverse (cubic root in the bracketing cell) on the strictly increasing part.

CSV format of a tabulated map::

    # comment lines start with '#', blank lines are ignored
    ms_ratio [%],deflection [deg],thrust_ratio [1]
    0,0,1
    1.12,0,1
    2.0,0.43,0.9999
    ...

- header: ``name [unit]`` per column; columns ``ms_ratio`` (units ``%``, ``1`` or ``-``
  for a fraction) and ``deflection`` (``deg`` or ``rad``) are required, ``thrust_ratio``
  (``1``, ``-`` or ``%``) is optional (default 1); no other columns;
- rows: ``ms_ratio`` strictly increasing from 0; ``deflection`` 0 at ``ms_ratio = 0``,
  non-decreasing, zero only in a leading dead zone, strictly increasing after it; the last
  row gives ``r_max`` and ``delta_max``; ``thrust_ratio`` in (0, 1].
- errors (``CoflowTableError``) name the file, the column and the line.
"""

from __future__ import annotations

import bisect
import math
import re
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np

from .cubic import monotone_cubic_root


class CoflowRangeError(ValueError):
    """A ratio or angle outside what the co-flow map covers (or NaN)."""


class CoflowTableError(ValueError):
    """A co-flow table file is malformed (unit, number, monotonicity)."""


_DEG = math.pi / 180.0


class CoflowMap(ABC):
    """Secondary-flow ratio -> thrust-vector angle of one co-flow nozzle (module docstring)."""

    name: str = "coflow map"

    @property
    @abstractmethod
    def r_dead(self) -> float:
        """End of the dead zone (fraction of the primary flow)."""

    @property
    @abstractmethod
    def r_max(self) -> float:
        """Ratio at which the map reaches ``delta_max`` (fraction)."""

    @property
    @abstractmethod
    def delta_max(self) -> float:
        """Largest deflection (rad)."""

    @abstractmethod
    def angle(self, r: float) -> float:
        """Deflection (rad) for secondary-flow ratio r >= 0 (fraction)."""

    @abstractmethod
    def ratio_for_angle(self, delta_rad: float) -> float:
        """Smallest ratio giving deflection ``delta_rad`` in [0, delta_max]."""

    def thrust_ratio(self, r: float) -> float:
        """Turned-jet thrust / unturned thrust at ratio r (default: no loss)."""
        self._check_r(r)
        return 1.0

    def slope(self, r: float) -> float:
        """d(angle)/dr (rad per unit ratio); central difference unless overridden."""
        h = 1e-7
        return (self.angle(r + h) - self.angle(max(r - h, 0.0))) / (r + h - max(r - h, 0.0))

    # -- signed helpers -------------------------------------------------------------------
    def deflection(self, r_signed: float) -> float:
        """Signed deflection sign(r) angle(|r|) (rad): slots on both sides of the nozzle."""
        if not (type(r_signed) is float and -math.inf < r_signed < math.inf) and not _finite(
            r_signed
        ):  # (the common case, a finite float, in one test)
            raise CoflowRangeError(
                f"{self.name}: secondary-flow ratio {r_signed!r} is not a finite number"
            )
        a = self.angle(abs(r_signed))
        return a if r_signed >= 0.0 else -a

    def ratio_for_deflection(self, delta_signed_rad: float) -> float:
        """Signed ratio for a signed deflection (inverse of ``deflection``)."""
        if not _finite(delta_signed_rad):
            raise CoflowRangeError(f"{self.name}: deflection {delta_signed_rad!r} is not finite")
        r = self.ratio_for_angle(abs(delta_signed_rad))
        return r if delta_signed_rad >= 0.0 else -r

    # -- checks ---------------------------------------------------------------------------
    def _check_r(self, r) -> float:
        if type(r) is float and 0.0 <= r < math.inf:  # the common case, in one test
            return r
        if not _finite(r) or r < 0.0:
            raise CoflowRangeError(
                f"{self.name}: secondary-flow ratio ms/mp = {r!r} must be a finite number >= 0 "
                "(a fraction of the primary flow; use deflection() for a signed ratio)"
            )
        return float(r)

    def _check_delta(self, delta) -> float:
        if not _finite(delta) or delta < 0.0:
            raise CoflowRangeError(
                f"{self.name}: deflection {delta!r} rad must be a finite number >= 0 "
                "(use ratio_for_deflection() for a signed angle)"
            )
        if delta > self.delta_max:
            raise CoflowRangeError(
                f"{self.name}: deflection {math.degrees(delta):.4g} deg is above the map's "
                f"maximum {math.degrees(self.delta_max):.4g} deg (reached at ms/mp = "
                f"{100 * self.r_max:.4g} %); the co-flow nozzle cannot turn the jet further"
            )
        return float(delta)


def _finite(x) -> bool:
    try:
        return math.isfinite(x)
    except TypeError:
        return False


class QuadraticCoflowMap(CoflowMap):
    """Seed Fig. 11 trend: delta = a0 + a1 r + a2 r^2 on [r_dead, r_max], 0 below, saturated.

    Built from the dead-zone edge ``r_dead``, one point ``(r_case, delta_case)`` and the
    curvature ``a2``: ``delta = x (c1 + a2 x)``, ``x = r - r_dead``,
    ``c1 = delta_case/(r_case - r_dead) - a2 (r_case - r_dead)`` (the slope at the dead-zone
    edge, >= 0 for a monotone map).
    """

    name = "quadratic co-flow map"

    def __init__(
        self, r_dead: float, r_case: float, delta_case: float, a2: float, delta_max: float
    ):
        vals = dict(r_dead=r_dead, r_case=r_case, delta_case=delta_case, a2=a2,
                    delta_max=delta_max)  # fmt: skip
        for k, v in vals.items():
            if not _finite(v):
                raise CoflowRangeError(f"{self.name}: parameter {k} = {v!r} is not finite")
        if not 0.0 <= r_dead < r_case:
            raise CoflowRangeError(
                f"{self.name}: need 0 <= r_dead < r_case, got r_dead = {r_dead!r}, "
                f"r_case = {r_case!r} (fractions of the primary flow)"
            )
        if not 0.0 < delta_case < delta_max:
            raise CoflowRangeError(
                f"{self.name}: need 0 < delta_case < delta_max, got {delta_case!r} rad and "
                f"{delta_max!r} rad"
            )
        dx = r_case - r_dead
        c1 = delta_case / dx - a2 * dx
        a2_max = delta_case / dx**2
        if a2 < 0.0 or c1 < 0.0:
            raise CoflowRangeError(
                f"{self.name}: curvature a2 = {a2!r} rad must lie in [0, {a2_max:.6g}] for a "
                "convex map that rises monotonically from the dead zone (coflow.a2)"
            )
        self._r0 = float(r_dead)
        self._c1 = float(c1)
        self._a2 = float(a2)
        self._dmax = float(delta_max)
        self.r_case = float(r_case)
        self.delta_case = float(delta_case)
        self._rmax = self._r0 + self._x_for(self._dmax)

    @classmethod
    def from_vehicle(cls, vehicle) -> QuadraticCoflowMap:
        keys = ("r_dead", "r_case", "delta_case", "a2", "delta_max")
        return cls(*(vehicle.si(f"coflow.{k}") for k in keys))

    @property
    def r_dead(self) -> float:
        return self._r0

    @property
    def r_max(self) -> float:
        return self._rmax

    @property
    def delta_max(self) -> float:
        return self._dmax

    @property
    def coefficients(self) -> tuple[float, float, float]:
        """(a0, a1, a2) of delta = a0 + a1 r + a2 r^2, rad, r as a fraction (r_dead..r_max)."""
        r0, c1, a2 = self._r0, self._c1, self._a2
        return a2 * r0 * r0 - c1 * r0, c1 - 2.0 * a2 * r0, a2

    @property
    def coefficients_deg_percent(self) -> tuple[float, float, float]:
        """(A0, A1, A2) of delta[deg] = A0 + A1 r[%] + A2 r[%]^2 (the seed's units)."""
        a0, a1, a2 = self.coefficients
        return a0 / _DEG, a1 / _DEG / 100.0, a2 / _DEG / 1e4

    def _x_for(self, delta: float) -> float:
        # stable root of a2 x^2 + c1 x - delta = 0, x >= 0
        return 2.0 * delta / (self._c1 + math.sqrt(self._c1 * self._c1 + 4.0 * self._a2 * delta))

    def angle(self, r: float) -> float:
        r = self._check_r(r)
        if r <= self._r0:
            return 0.0
        if r >= self._rmax:
            return self._dmax
        x = r - self._r0
        return x * (self._c1 + self._a2 * x)

    def slope(self, r: float) -> float:
        r = self._check_r(r)
        if r < self._r0 or r > self._rmax:
            return 0.0
        return self._c1 + 2.0 * self._a2 * (r - self._r0)

    def ratio_for_angle(self, delta_rad: float) -> float:
        d = self._check_delta(delta_rad)
        if d == 0.0:
            return 0.0
        if d == self._dmax:
            return self._rmax
        return self._r0 + self._x_for(d)


def _pchip_edge(h0, h1, m0, m1):
    d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)  # one-sided three-point estimate
    if np.sign(d) != np.sign(m0):
        return 0.0
    if np.sign(m0) != np.sign(m1) and abs(d) > 3.0 * abs(m0):
        return 3.0 * m0
    return d


def pchip_coefficients(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Cell coefficients (shape ``(4, n-1)``, highest power first) of the monotone PCHIP
    interpolant (Fritsch-Carlson; Moler's end conditions): the same arithmetic as
    ``scipy.interpolate.PchipInterpolator(x, y).c``, without importing scipy (tested)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    hk = x[1:] - x[:-1]
    mk = (y[1:] - y[:-1]) / hk
    dk = np.zeros_like(y)
    if len(y) == 2:
        dk[:] = mk[0]
    else:
        smk = np.sign(mk)
        cond = (smk[1:] != smk[:-1]) | (mk[1:] == 0) | (mk[:-1] == 0)
        w1 = 2 * hk[1:] + hk[:-1]
        w2 = hk[1:] + 2 * hk[:-1]
        with np.errstate(divide="ignore", invalid="ignore"):
            whmean = (w1 / mk[:-1] + w2 / mk[1:]) / (w1 + w2)
        dk[1:-1][~cond] = 1.0 / whmean[~cond]
        dk[0] = _pchip_edge(hk[0], hk[1], mk[0], mk[1])
        dk[-1] = _pchip_edge(hk[-1], hk[-2], mk[-1], mk[-2])
    slope = np.diff(y) / hk
    t = (dk[:-1] + dk[1:] - 2 * slope) / hk
    return np.stack((t / hk, (slope - dk[:-1]) / hk - t, dk[:-1], y[:-1]))


class TabulatedCoflowMap(CoflowMap):
    """Co-flow map from a table (module docstring): PCHIP in r, exact monotone inverse."""

    name = "tabulated co-flow map"

    def __init__(self, r, delta_rad, thrust_ratio=None, source: str = "<array>", lines=None):
        """``r`` fractions, ``delta_rad`` rad, ``thrust_ratio`` (default 1); ``lines`` are the
        file line numbers of the rows (for error messages)."""
        r = np.asarray(r, dtype=float)
        d = np.asarray(delta_rad, dtype=float)
        tr = np.ones_like(r) if thrust_ratio is None else np.asarray(thrust_ratio, dtype=float)
        lines = list(lines) if lines is not None else list(range(1, len(r) + 1))
        _validate_table(r, d, tr, source, lines)
        self.source = source
        self.name = f"tabulated co-flow map {Path(source).name}"
        self._r = r
        self._d = d
        zero = np.nonzero(d == 0.0)[0]
        self._i0 = int(zero[-1])  # last node of the dead zone
        self._rlist = r.tolist()
        self._dlist = d.tolist()
        # per-interval cubic coefficients (highest power first) for fast scalar evaluation
        self._cd = pchip_coefficients(r, d).T.tolist()
        self._ctr = pchip_coefficients(r, tr).T.tolist()

    @property
    def _dpchip(self):
        """scipy's PCHIP derivative of the angle (for checks; the map does not need scipy)."""
        from scipy.interpolate import PchipInterpolator

        return PchipInterpolator(self._r, self._d, extrapolate=False).derivative()

    def _eval(self, coefs, r: float, nu: int = 0) -> float:
        rs = self._rlist
        i = min(max(bisect.bisect_right(rs, r) - 1, 0), len(rs) - 2)
        c0, c1, c2, c3 = coefs[i]
        t = r - rs[i]
        if nu:
            return (3.0 * c0 * t + 2.0 * c1) * t + c2
        return ((c0 * t + c1) * t + c2) * t + c3

    @classmethod
    def from_csv(cls, path: str | Path) -> TabulatedCoflowMap:
        r, d, tr, lines = _read_csv(Path(path))
        return cls(r, d, tr, source=str(path), lines=lines)

    @classmethod
    def from_text(cls, text: str, source: str = "<text>") -> TabulatedCoflowMap:
        """A map from the text of a CSV table (the module's format); ``source`` names it."""
        r, d, tr, lines = _read_csv(Path(source), text)
        return cls(r, d, tr, source=source, lines=lines)

    @classmethod
    def from_vehicle(cls, vehicle) -> TabulatedCoflowMap:
        name = vehicle.value("coflow.table")
        if str(name) in getattr(vehicle, "files", {}):  # embedded in an FMU (ftv build)
            return cls.from_text(vehicle.files[str(name)], str(name))
        base = vehicle.directory if vehicle.directory is not None else Path(".")
        return cls.from_csv(Path(base) / str(name))

    @property
    def r_dead(self) -> float:
        return self._rlist[self._i0]

    @property
    def r_max(self) -> float:
        return self._rlist[-1]

    @property
    def delta_max(self) -> float:
        return self._dlist[-1]

    def angle(self, r: float) -> float:
        r = self._check_r(r)
        if r <= self._rlist[self._i0]:
            return 0.0
        if r >= self._rlist[-1]:
            return self._dlist[-1]
        return self._eval(self._cd, r)

    def slope(self, r: float) -> float:
        r = self._check_r(r)
        if r < self._rlist[self._i0] or r > self._rlist[-1]:
            return 0.0
        return self._eval(self._cd, r, 1)

    def thrust_ratio(self, r: float) -> float:
        r = self._check_r(r)
        return self._eval(self._ctr, min(r, self._rlist[-1]))

    def ratio_for_angle(self, delta_rad: float) -> float:
        d = self._check_delta(delta_rad)
        if d == 0.0:
            return 0.0
        ds = self._dlist
        if d == ds[-1]:
            return self._rlist[-1]
        i = bisect.bisect_left(ds, d) - 1  # cell of the strictly increasing part with
        i = max(i, self._i0)  # d_i < d <= d_i+1
        h = self._rlist[i + 1] - self._rlist[i]
        return self._rlist[i] + _cubic_root(self._cd[i], h, d)


def _cubic_root(c, h, target) -> float:
    """Root in [0, h] of the increasing cubic c0 t^3 + c1 t^2 + c2 t + c3 = target."""
    c0, c1, c2, c3 = c
    g_hi = ((c0 * h + c1) * h + c2) * h + c3 - target
    return monotone_cubic_root(c0, c1, c2, c3, target, h, c3 - target, g_hi, 4e-16 * h, 100)


# --- CSV ---------------------------------------------------------------------------------
_COLUMNS = {
    "ms_ratio": {"%": 0.01, "1": 1.0, "-": 1.0},
    "deflection": {"deg": _DEG, "rad": 1.0},
    "thrust_ratio": {"1": 1.0, "-": 1.0, "%": 0.01},
}
#: a header cell ``name [unit]``, matched on the stripped cell (unambiguous, so linear:
#: the lazy groups between runs of spaces took 10 s on a 2000-space cell)
_HEADER = re.compile(r"([A-Za-z_][A-Za-z0-9_ ]*)\[([^\]]*)\]")


def _read_csv(path: Path, text: str | None = None):
    try:
        if text is None:
            text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise CoflowTableError(f"co-flow table {path}: cannot be read ({exc})") from None
    header = None
    rows: list[tuple[int, list[str]]] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cells = [c.strip() for c in line.split(",")]
        if header is None:
            header = (lineno, cells)
        else:
            rows.append((lineno, cells))
    if header is None:
        raise CoflowTableError(
            f"co-flow table {path}: no header line 'ms_ratio [%],deflection [deg]'"
        )
    hline, hcells = header
    cols: dict[str, tuple[int, float]] = {}
    for j, cell in enumerate(hcells):
        m = _HEADER.fullmatch(cell.strip())
        if not m:
            shown = repr(cell[:40]) + ("..." if len(cell) > 40 else "")
            raise CoflowTableError(
                f"co-flow table {path}, line {hline}, column {j + 1}: header {shown} is not "
                "'name [unit]' (e.g. 'ms_ratio [%]')"
            )
        name, unit = m.group(1).strip().lower(), m.group(2).strip()
        if name not in _COLUMNS:
            raise CoflowTableError(
                f"co-flow table {path}, line {hline}: unknown column {name!r}; "
                f"expected {', '.join(_COLUMNS)}"
            )
        if unit not in _COLUMNS[name]:
            raise CoflowTableError(
                f"co-flow table {path}, line {hline}, column {name!r}: unit [{unit}] cannot be "
                f"converted; use one of {', '.join('[' + u + ']' for u in _COLUMNS[name])}"
            )
        if name in cols:
            raise CoflowTableError(f"co-flow table {path}, line {hline}: column {name!r} twice")
        cols[name] = (j, _COLUMNS[name][unit])
    for req in ("ms_ratio", "deflection"):
        if req not in cols:
            raise CoflowTableError(f"co-flow table {path}, line {hline}: missing column {req!r}")
    if len(rows) < 3:
        raise CoflowTableError(f"co-flow table {path}: needs at least 3 data rows, has {len(rows)}")
    out = {name: [] for name in cols}
    lines = []
    for lineno, cells in rows:
        if len(cells) != len(hcells):
            raise CoflowTableError(
                f"co-flow table {path}, line {lineno}: {len(cells)} cells, header has {len(hcells)}"
            )
        for name, (j, fac) in cols.items():
            try:
                v = float(cells[j])
            except ValueError:
                raise CoflowTableError(
                    f"co-flow table {path}, line {lineno}, column {name!r}: {cells[j]!r} is not "
                    "a number"
                ) from None
            if not math.isfinite(v):
                raise CoflowTableError(
                    f"co-flow table {path}, line {lineno}, column {name!r}: {cells[j]!r} is not "
                    "finite"
                )
            out[name].append(v * fac)
        lines.append(lineno)
    tr = out.get("thrust_ratio")
    return np.array(out["ms_ratio"]), np.array(out["deflection"]), tr, lines


def _validate_table(r, d, tr, source, lines) -> None:
    def err(col, i, msg):
        raise CoflowTableError(f"co-flow table {source}, line {lines[i]}, column {col!r}: {msg}")

    if not (r.shape == d.shape == tr.shape) or r.ndim != 1 or len(r) < 3:
        raise CoflowTableError(f"co-flow table {source}: needs >= 3 rows of equal length")
    for name, arr in (("ms_ratio", r), ("deflection", d), ("thrust_ratio", tr)):
        bad = np.nonzero(~np.isfinite(arr))[0]
        if len(bad):
            err(name, bad[0], "value is not finite")
    r, d, tr = r.tolist(), d.tolist(), tr.tolist()  # plain floats in the messages
    if r[0] != 0.0:
        err("ms_ratio", 0, f"the first row must be ms_ratio = 0, got {r[0]!r}")
    if d[0] != 0.0:
        err("deflection", 0, f"the deflection at ms_ratio = 0 must be 0, got {d[0]!r}")
    for i in range(1, len(r)):
        if not r[i] > r[i - 1]:
            err("ms_ratio", i, f"not strictly increasing ({r[i - 1]!r} then {r[i]!r})")
    started = False
    for i in range(1, len(d)):
        if d[i] < d[i - 1] or (started and d[i] == d[i - 1]):
            err(
                "deflection",
                i,
                f"not monotonic ({d[i - 1]!r} then {d[i]!r}); the deflection must be 0 in a "
                "leading dead zone and strictly increasing after it",
            )
        if d[i] > 0.0:
            started = True
    if not started:
        err("deflection", len(d) - 1, "the table never deflects the jet (all zeros)")
    for i in range(len(tr)):
        if not 0.0 < tr[i] <= 1.0:
            err("thrust_ratio", i, f"{tr[i]!r} is outside (0, 1]")


def turned_thrust_ratio(delta_rad: float, loss_at_max: float, delta_max: float) -> float:
    """Thrust-ratio model of the shipped table: 1 - loss (delta/delta_max)^2."""
    return 1.0 - loss_at_max * (delta_rad / delta_max) ** 2


def write_quadratic_table(path, qmap: QuadraticCoflowMap, ratios_percent, loss_at_max: float):
    """Write a CSV table (module format) sampling ``qmap`` at ``ratios_percent`` (%).

    The thrust-ratio column is ``turned_thrust_ratio``. The dead-zone edge, the case study
    and ``r_max`` are always included, so the table passes exactly through them.
    """
    pmax = 100.0 * qmap.r_max
    special = {0.0, round(100.0 * qmap.r_dead, 12), round(100.0 * qmap.r_case, 12), pmax}
    rs = sorted({float(x) for x in ratios_percent if 0.0 <= x < pmax} | special)
    out = [
        "# CTAT co-flow map sampled from QuadraticCoflowMap (ftv/data/ctat/coflow.toml):",
        "# delta = a0 + a1 r + a2 r^2 past the dead zone r < 1.12 %, through (13.86 %, 13.81 deg),",
        f"# saturating at {math.degrees(qmap.delta_max):g} deg; thrust_ratio = 1 - "
        f"{loss_at_max:g} (delta/{math.degrees(qmap.delta_max):g} deg)^2 (turned-jet loss, "
        "assumption: coflow.turned_thrust_loss).",
        "# Generated by ftv.core.propulsion.coflow.write_quadratic_table; do not edit by hand.",
        "ms_ratio [%],deflection [deg],thrust_ratio [1]",
    ]
    for x in rs:
        r = x * 0.01  # the reader's conversion, so that the rows reproduce the map exactly
        d = qmap.angle(r) if x < pmax else qmap.delta_max
        tr = turned_thrust_ratio(d, loss_at_max, qmap.delta_max)
        out.append(f"{x!r},{math.degrees(d)!r},{tr!r}")
    Path(path).write_text("\n".join(out) + "\n", encoding="utf-8")
