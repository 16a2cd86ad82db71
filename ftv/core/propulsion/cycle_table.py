"""Matching tables of the micro-jet cycle, computed once at build time and cached as data.

The turbine-nozzle matching of ``cycle.py`` (a root solve per operating point) is
tabulated on a grid of corrected speed ``n``, flight Mach ``M`` and bleed fraction ``b``
at the reference temperature:

- ``tau = Tt4/Tt2``, the matched turbine entry temperature ratio;
- ``S = (dR/df)/(dR/dtau)``, its first-order sensitivity to the fuel-air ratio (the only
  way the ambient temperature breaks the similarity at fixed ``n``, ``M``);
- ``D = dR/dtau``, the slope of the matching residual ``R = A_needed/A8 - 1``.

Each is a tensor-product not-a-knot cubic spline (C2) of its nodes. The cache stores the
nodes and, per axis, the linear map from node values to the cells' cubic coefficients
(computed with scipy at build time), so loading is three small tensor products and needs
no scipy. A run-time point starts
from ``tau`` (corrected with ``S`` away from ``T_ref``) and takes Newton steps on the
closed-form residual with the tabulated slope ``D`` (``cycle.TurbojetCycle.point``); the
station chain is then evaluated in closed form, so the only approximation left is the
residual after those steps (tested: <= 1e-6 relative against the exact solve over the
operating range). The SLS calibration (``cycle._calibrate``: air flow, combustion
efficiency, nozzle area, running-line exponent) is stored with the tables.

The cache lives in ``ftv/data/_derived/cycle-<key>.npz`` (numpy arrays only, read with
``allow_pickle=False``); ``<key>`` hashes the design data, the grids and the code of
``cycle.py`` and this module, so changed engine data or code re-derive.
``python build_fmus.py`` warms it before the core is vendored into the FMUs, so every
FMU ships it in its resources; a miss at run time builds the tables in the process (about
0.5-1 s) and writes nothing.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from pathlib import Path

import numpy as np

from ..vehicle import DATA_DIR

CACHE_DIR = DATA_DIR / "_derived"
_HERE = Path(__file__).resolve().parent
#: hash of the cycle code and this module, taken at import (an FMU's files may go later)
_CODE_HASH = hashlib.sha256(
    (_HERE / "cycle.py").read_bytes() + Path(__file__).read_bytes()
).hexdigest()

# --- numerical settings of the matching tables (not vehicle data) ------------------------
N_CORR_MIN = 0.25  #: lowest corrected spool speed tabulated (micro-jets self-sustain ~25-30 %)
N_CORR_MAX = 1.10  #: highest corrected spool speed tabulated (cold day / overspeed margin)
MACH_MAX = 0.6  #: highest flight Mach tabulated (seed envelope: Ma <= 0.7, trims to ~0.35)
BLEED_MAX = 0.30  #: highest bleed fraction tabulated (seed needs up to ~0.2)
N_GRID = np.linspace(N_CORR_MIN, N_CORR_MAX, 35)
M_GRID = np.linspace(0.0, MACH_MAX, 13)
B_GRID = np.linspace(0.0, BLEED_MAX, 13)
_TABLES = ("tau2", "S2", "D2", "tau3", "S3", "D3")
CAL_FIELDS = (
    "mdot_air_kg_s",
    "w_corr_kg_s",
    "eta_b",
    "A_nozzle_m2",
    "TIT_K",
    "q3_design",
    "flow_exponent",
)


class TensorCubic:
    """Tensor-product cubic spline on a uniform rectangular grid, evaluated in pure Python.

    Every cell holds the local polynomial coefficients (powers of the offsets from the
    cell's lower corner, highest first, the first axis outermost), computed from the nodes
    the first time the cell is used (so loading costs nothing, a new cell ~0.1 ms, and
    repeated use is a list look-up). One evaluation is a cell look-up and a nested Horner
    scheme (2-D: 16 terms, 3-D: 64).
    """

    def __init__(self, axes: list[np.ndarray], nodes: np.ndarray, maps: list):
        self.dim = len(axes)
        self.axes = [[float(v) for v in ax] for ax in axes]
        self._x0 = [ax[0] for ax in self.axes]
        self._h = [ax[1] - ax[0] for ax in self.axes]
        self._last = [len(ax) - 2 for ax in self.axes]
        self._shape = [len(ax) - 1 for ax in self.axes]
        self._maps = maps
        self._rows: list = [None] * math.prod(self._shape)
        self._nodes = np.asarray(nodes, dtype=float)
        self._node_rows: dict = {}

    @classmethod
    def from_nodes(cls, axes: list[np.ndarray], values: np.ndarray, maps: list) -> TensorCubic:
        """The spline through ``values`` on ``axes``; ``maps[a]`` (shape ``(4, n_a-1, n_a)``)
        takes the node values along axis ``a`` to the cells' cubic coefficients (linear).
        A cell's coefficients are computed when the cell is first used."""
        return cls(axes, values, maps)

    def _cell_coefficients(self, idx: int) -> list:
        """The 4**d coefficients of cell ``idx`` (row-major over the cells): the spline
        maps of each axis at the cell's interval applied to the nodes (separable)."""
        cell = []
        for n in reversed(self._shape):
            idx, i = divmod(idx, n)
            cell.append(i)
        c = self._nodes
        for A, i in zip(self._maps, reversed(cell), strict=True):
            c = np.moveaxis(np.tensordot(A[:, i, :], c, axes=([1], [0])), 0, -1)
        return c.ravel().tolist()

    @property
    def nodes(self) -> np.ndarray:
        return self._nodes

    def _cell(self, axis: int, x: float) -> tuple[int, float]:
        x0, h = self._x0[axis], self._h[axis]
        i = int((x - x0) // h)
        last = self._last[axis]
        if i > last:
            i = last
        elif i < 0:
            i = 0
        return i, x - (x0 + i * h)

    def _row(self, idx: int) -> list:
        row = self._rows[idx]
        if row is None:
            row = self._rows[idx] = self._cell_coefficients(idx)
        return row

    def __call__(self, x: float, y: float, z: float | None = None) -> float:
        i, dx = self._cell(0, x)
        j, dy = self._cell(1, y)
        if z is None:
            return horner2(self._row(i * self._shape[1] + j), dx, dy)
        k, dz = self._cell(2, z)
        a0, a1, a2, a3 = self.cubic0(i, j, dy, k, dz)
        return ((a0 * dx + a1) * dx + a2) * dx + a3

    def cell2(self, x: float, y: float) -> tuple[int, float, float]:
        """2-D: (cell index, dx, dy) of (x, y): ``horner2(t._row(index), dx, dy)`` is
        ``t(x, y)`` for every table ``t`` on the same axes (one look-up for several)."""
        i, dx = self._cell(0, x)
        j, dy = self._cell(1, y)
        return i * self._shape[1] + j, dx, dy

    def cubic0(self, i: int, j: int, dy: float, k: int, dz: float) -> tuple:
        """3-D: the cubic in the first variable of cell (i, j, k) at offsets dy, dz."""
        c = self._row((i * self._shape[1] + j) * self._shape[2] + k)
        # unrolled nested Horner: for each power of dx, a cubic in dy of cubics in dz (unrolled
        # for speed, as are the four powers alike: it runs in every engine step, and a helper
        # per power measured ~1.5x slower)
        a0 = (
            (
                (((c[0] * dz + c[1]) * dz + c[2]) * dz + c[3]) * dy
                + (((c[4] * dz + c[5]) * dz + c[6]) * dz + c[7])
            )
            * dy
            + (((c[8] * dz + c[9]) * dz + c[10]) * dz + c[11])
        ) * dy + (((c[12] * dz + c[13]) * dz + c[14]) * dz + c[15])
        a1 = (
            (
                (((c[16] * dz + c[17]) * dz + c[18]) * dz + c[19]) * dy
                + (((c[20] * dz + c[21]) * dz + c[22]) * dz + c[23])
            )
            * dy
            + (((c[24] * dz + c[25]) * dz + c[26]) * dz + c[27])
        ) * dy + (((c[28] * dz + c[29]) * dz + c[30]) * dz + c[31])
        a2 = (
            (
                (((c[32] * dz + c[33]) * dz + c[34]) * dz + c[35]) * dy
                + (((c[36] * dz + c[37]) * dz + c[38]) * dz + c[39])
            )
            * dy
            + (((c[40] * dz + c[41]) * dz + c[42]) * dz + c[43])
        ) * dy + (((c[44] * dz + c[45]) * dz + c[46]) * dz + c[47])
        a3 = (
            (
                (((c[48] * dz + c[49]) * dz + c[50]) * dz + c[51]) * dy
                + (((c[52] * dz + c[53]) * dz + c[54]) * dz + c[55])
            )
            * dy
            + (((c[56] * dz + c[57]) * dz + c[58]) * dz + c[59])
        ) * dy + (((c[60] * dz + c[61]) * dz + c[62]) * dz + c[63])
        return a0, a1, a2, a3

    def approx_node0(self, i: int, j: int, u: float, k: int, v: float) -> float:
        """3-D: bilinear estimate of the value at first-axis node i, from the nodes in (y, z)."""
        n = self._node_rows.get(i)
        if n is None:
            n = self._node_rows[i] = self._nodes[i].tolist()
        nj, nj1 = n[j], n[j + 1]
        return (1.0 - u) * ((1.0 - v) * nj[k] + v * nj[k + 1]) + u * (
            (1.0 - v) * nj1[k] + v * nj1[k + 1]
        )


def horner2(c: list, dx: float, dy: float) -> float:
    """The bicubic of a 2-D cell's 16 coefficients ``c`` at offsets (dx, dy) (nested Horner)."""
    r0 = ((c[0] * dy + c[1]) * dy + c[2]) * dy + c[3]
    r1 = ((c[4] * dy + c[5]) * dy + c[6]) * dy + c[7]
    r2 = ((c[8] * dy + c[9]) * dy + c[10]) * dy + c[11]
    r3 = ((c[12] * dy + c[13]) * dy + c[14]) * dy + c[15]
    return ((r0 * dx + r1) * dx + r2) * dx + r3


def key(design) -> str:
    """Cache key of a ``cycle.CycleDesign``: its data, the grids and the code."""
    h = hashlib.sha256()
    for f in dataclasses.fields(design):
        h.update(f"{f.name}={getattr(design, f.name)!r}\n".encode())
    for g in (N_GRID, M_GRID, B_GRID):
        h.update(np.asarray(g, dtype="<f8").tobytes())
    h.update(_CODE_HASH.encode())
    return h.hexdigest()[:20]


def path_for(design) -> Path:
    return CACHE_DIR / f"cycle-{key(design)}.npz"


def spline_map(x: np.ndarray) -> np.ndarray:
    """The linear map (shape ``(4, n-1, n)``) from node values on ``x`` to the cell
    coefficients of their not-a-knot cubic spline (scipy, build time)."""
    from scipy.interpolate import CubicSpline

    n = len(x)
    return np.ascontiguousarray(CubicSpline(x, np.eye(n), axis=0, bc_type="not-a-knot").c)


def to_tables(data: dict) -> tuple[dict, dict]:
    """(calibration fields, {"tau2": TensorCubic, ...}) from the cache's content."""
    ax2 = [data["N_GRID"], data["M_GRID"]]
    ax3 = [*ax2, data["B_GRID"]]
    maps2 = [data["N_map"], data["M_map"]]
    maps3 = [*maps2, data["B_map"]]
    cal = {f: float(data[f"cal_{f}"]) for f in CAL_FIELDS}
    tabs = {}
    for name in _TABLES:
        axes, maps = (ax2, maps2) if name.endswith("2") else (ax3, maps3)
        tabs[name] = TensorCubic.from_nodes(axes, data[f"{name}_nodes"], maps)
    return cal, tabs


def load(design) -> tuple[dict, dict] | None:
    """``to_tables`` of the cached content for ``design``, or None (missing or damaged)."""
    path = path_for(design)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            return to_tables({name: z[name] for name in z.files})
    except (OSError, ValueError, KeyError, IndexError):
        return None


def store(design, data: dict) -> Path:
    """Store the tables ``data`` of ``design`` (stale cycle entries are removed)."""
    CACHE_DIR.mkdir(parents=True, exist_ok=True)
    path = path_for(design)
    for old in CACHE_DIR.glob("cycle-*.npz"):
        if old != path:
            old.unlink()
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez(tmp, **data)
    tmp.replace(path)
    return path
