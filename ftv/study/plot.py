"""Feasibility envelope maps of a study (PNG at 150 dpi with an SVG beside each;
matplotlib's Agg canvas, no pyplot state). Points that cannot be trimmed are marked
(grey in the maps, shaded bands in the curves), never dropped.

For every case, and every combination of the inputs that vary besides the two on the axes
(variant, mass, altitude, ...), one figure of three panels over the plane of two inputs
(speed and, by phase, flight-path angle, bank or pitch rate): the secondary flow the trim
needs, the thrust margin, and the constraint that limits the points that cannot be
trimmed. A case with only one varying input gets curves instead of maps.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from ..outputs import save_figure
from .columns import split_header
from .store import read_table

DEFAULT_Y = {"transition": "gamma", "turn": "bank", "pullup": "pitch_rate", "cruise": "altitude"}
#: limiting constraint -> (label, colour)
LIMIT_STYLE = {
    "feasible": ("trimmed", "#4daf4a"),
    "throttle": ("throttle at its limit", "#e41a1c"),
    "ms_pitch": ("pitch secondary flow at its limit", "#377eb8"),
    "ms_pitch_L": ("pitch secondary flow (left) at its limit", "#377eb8"),
    "ms_pitch_R": ("pitch secondary flow (right) at its limit", "#80b1d3"),
    "ms_yaw": ("yaw secondary flow at its limit", "#984ea3"),
    "alpha": ("angle of attack at the data limit", "#ff7f00"),
    "beta": ("sideslip", "#a65628"),
    "component": ("a component refused the condition", "#999999"),
    "convergence": ("no convergence", "#f781bf"),
    "error": ("error", "#000000"),
}
_DPI = 150


def _float(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.=+-]+", "_", text).strip("_")[:120]


def _input_headers(headers: list[str]) -> list[str]:
    """Display columns of the inputs (between 'variant' and 'status'; not the _SI twins)."""
    a, b = headers.index("variant"), headers.index("status")
    return [h for h in headers[a:b] if not split_header(h)[0].endswith("_SI")]


def _find(headers: list[str], name: str | None) -> str | None:
    if name is None:
        return None
    for h in headers:
        if h == name or split_header(h)[0] == name:
            return h
    return None


def _limit_class(row: dict) -> str:
    if row.get("status") == "ok":
        return "feasible"
    if row.get("status") != "infeasible":
        return "error"
    return row.get("limiting") or "convergence"


def _style(cls: str, k: int) -> tuple[str, str]:
    """Label and colour of a limiting class (unknown ones: their name, a spare colour)."""
    spare = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d"]
    if cls in LIMIT_STYLE:
        return LIMIT_STYLE[cls]
    return (f"{cls} (residual or variable) limits", spare[k % len(spare)])


def plot_study(
    study_dir: str | Path, out: str | Path | None = None, x: str = "speed", y: str | None = None
) -> list[Path]:
    """Write the envelope maps of a study (its directory, or its results.csv or
    results.parquet); returns the PNG paths (an SVG beside each)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: F401
    from matplotlib.figure import Figure  # noqa: F401

    from .spec import StudySpecError

    d = Path(study_dir)
    headers, rows, side = read_table(d)
    out_dir = Path(out) if out is not None else (d.parent if d.is_file() else d) / "plots"
    out_dir.mkdir(parents=True, exist_ok=True)
    inputs = _input_headers(headers)
    xh = _find(inputs, x)
    if xh is None:
        raise StudySpecError(f"--x {x}: not an input of the study (inputs: {', '.join(inputs)})")
    incomplete = side.get("state") != "complete"
    files: list[Path] = []
    cases: dict[str, list[dict]] = {}
    for r in rows:
        cases.setdefault(r["case"], []).append(r)
    for case, crow in cases.items():
        phase = crow[0]["phase"]
        varying = [h for h in inputs if len({r[h] for r in crow}) > 1 and h != xh]
        yh = _find(varying, y) if y else _find(varying, DEFAULT_Y.get(phase))
        if yh is None and varying and y is None:
            numeric = [h for h in varying if split_header(h)[1] is not None]
            yh = numeric[0] if numeric else None
        facets_by = _independent([h for h in varying if h != yh], crow)
        facets: dict[tuple, list[dict]] = {}
        for r in crow:
            facets.setdefault(tuple(r[h] for h in facets_by), []).append(r)
        for fkey, frows in facets.items():
            label = ", ".join(
                f"{split_header(h)[0]} = {v} {split_header(h)[1] or ''}".strip()
                for h, v in zip(facets_by, fkey, strict=True)
            )
            if "variant" not in facets_by:
                label = f"variant {frows[0]['variant']}" + (f", {label}" if label else "")
            title = f"{side.get('study', d.name)}: {case} ({phase}) - {label}"
            if incomplete:
                title += f" [INCOMPLETE: {side.get('state', '?')}]"
            parts = [case, split_header(xh)[0]] + ([split_header(yh)[0]] if yh else [])
            name = "_".join(_slug(p) for p in parts)
            if fkey:
                name += "__" + "_".join(
                    _slug(f"{split_header(h)[0]}={v}") for h, v in zip(facets_by, fkey, strict=True)
                )
            elif "variant" not in facets_by:
                name += "__" + _slug(frows[0]["variant"])
            path = out_dir / f"{name}.png"
            if yh is None:
                _curves(frows, xh, title, path)
            else:
                _maps(frows, xh, yh, title, path)
            files.append(path)
    return files


def _independent(cols: list[str], rows: list[dict]) -> list[str]:
    """Drop the columns that the others determine (the variant, given map and penalty)."""
    cols = sorted(cols, key=lambda h: h != "variant")  # try the variant first
    keep = list(cols)
    for h in cols:
        rest = [c for c in keep if c != h]
        if rest and len({tuple(r[c] for c in rest) for r in rows}) == len(
            {tuple(r[c] for c in keep) for r in rows}
        ):
            keep = rest
    return [c for c in cols if c in keep]


def _axis_label(h: str) -> str:
    n, u = split_header(h)
    return f"{n} [{u}]" if u else n


def _grid(xs, ys):
    """Sorted unique axes if (xs, ys) fill a full grid, else None."""
    ux, uy = sorted(set(xs)), sorted(set(ys))
    if len(ux) * len(uy) != len(set(zip(xs, ys, strict=True))) or len(ux) < 2 or len(uy) < 2:
        return None
    return ux, uy


def _edges(v):
    import numpy as np

    v = np.asarray(v, float)
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


#: the value panels of a map: column, label, colour map
_MAP_FIELDS = (
    ("secondary_flow_max [%]", "required secondary flow [% of primary]", "viridis"),
    ("thrust_margin [N]", "thrust margin at full throttle [N]", "plasma"),
)


def _maps(rows, xh, yh, title, path: Path) -> None:
    """Three panels over (x, y): the secondary flow, the thrust margin, the limit."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    xs = [_float(r[xh]) for r in rows]
    ys = [_float(r[yh]) for r in rows]
    feas = [r.get("status") == "ok" for r in rows]
    fig = Figure(figsize=(16.5, 5.2))
    FigureCanvasAgg(fig)
    grid = _grid(xs, ys)
    for k, (col, label, cmap) in enumerate(_MAP_FIELDS):
        ax = fig.add_subplot(1, 3, k + 1)
        vals = [_float(r.get(col, "")) if f else math.nan for r, f in zip(rows, feas, strict=True)]
        m = _value_panel(ax, xs, ys, vals, feas, grid, cmap)
        fig.colorbar(m, ax=ax, label=label)
        _label_axes(ax, xh, yh, label + " (grey: not trimmable)")
    ax = fig.add_subplot(1, 3, 3)
    _limit_panel(ax, [_limit_class(r) for r in rows], xs, ys, grid)
    _label_axes(ax, xh, yh, "limiting constraint")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=_DPI)  # PNG and SVG, renamed into place


def _label_axes(ax, xh: str, yh: str, title: str) -> None:
    ax.set_xlabel(_axis_label(xh))
    ax.set_ylabel(_axis_label(yh))
    ax.set_title(title, fontsize=9)


def _value_panel(ax, xs, ys, vals, feas, grid, cmap):
    """A value over the plane (cells on a full grid, else points), the points that cannot
    be trimmed in grey; returns the mappable for the colour bar."""
    import numpy as np

    if grid is None:
        xi = [a for a, f in zip(xs, feas, strict=True) if not f]
        yi = [b for b, f in zip(ys, feas, strict=True) if not f]
        ax.scatter(xi, yi, c="0.8", s=14, marker="x", lw=0.8)
        return ax.scatter(xs, ys, c=vals, cmap=cmap, s=18)
    ux, uy = grid
    Z = np.full((len(uy), len(ux)), np.nan)
    I = np.zeros((len(uy), len(ux)), bool)
    for xv, yv, v, f in zip(xs, ys, vals, feas, strict=True):
        i, j = uy.index(yv), ux.index(xv)
        Z[i, j] = v
        I[i, j] = not f
    ex, ey = _edges(ux), _edges(uy)
    ax.pcolormesh(ex, ey, np.where(I, 1.0, np.nan), cmap="Greys", vmin=0, vmax=4, shading="flat")
    return ax.pcolormesh(ex, ey, Z, cmap=cmap, shading="flat")


def _limit_panel(ax, classes: list[str], xs, ys, grid) -> None:
    """The limiting constraint of each point, one colour a class, with its legend."""
    import numpy as np
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    present = [c for c in LIMIT_STYLE if c in classes]
    present += sorted(set(classes) - set(present))
    styles = {c: _style(c, k) for k, c in enumerate(present)}
    idx = {c: i for i, c in enumerate(present)}
    colours = ListedColormap([styles[c][1] for c in present])
    scale = {"cmap": colours, "vmin": -0.5, "vmax": len(present) - 0.5}
    if grid is not None:
        ux, uy = grid
        Z = np.full((len(uy), len(ux)), np.nan)
        for xv, yv, c in zip(xs, ys, classes, strict=True):
            Z[uy.index(yv), ux.index(xv)] = idx[c]
        ax.pcolormesh(_edges(ux), _edges(uy), Z, shading="flat", **scale)
    else:
        ax.scatter(xs, ys, c=[idx[c] for c in classes], s=18, **scale)
    ax.legend(
        handles=[Patch(color=styles[c][1], label=styles[c][0]) for c in present],
        fontsize=7,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.13),
        ncol=2,
        framealpha=0.85,
    )


def _curves(rows, xh, title, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = sorted(rows, key=lambda r: _float(r[xh]))
    xs = [_float(r[xh]) for r in rows]
    fig = Figure(figsize=(9, 5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax2 = ax.twinx()

    def series(col):
        return [_float(r.get(col, "")) if r.get("status") == "ok" else math.nan for r in rows]

    ax.plot(
        xs,
        series("secondary_flow_max [%]"),
        "o-",
        color="C0",
        ms=3,
        label="required secondary flow",
    )
    ax2.plot(xs, series("thrust_margin [N]"), "s--", color="C3", ms=3, label="thrust margin")
    ax.set_xlabel(_axis_label(xh))
    ax.set_ylabel("secondary flow [% of primary]", color="C0")
    ax2.set_ylabel("thrust margin at full throttle [N]", color="C3")
    seen: set[str] = set()
    classes = sorted({_limit_class(r) for r in rows})
    for i, r in enumerate(rows):
        c = _limit_class(r)
        if c == "feasible":
            continue
        lo = (xs[i - 1] + xs[i]) / 2 if i > 0 else xs[i]
        hi = (xs[i + 1] + xs[i]) / 2 if i + 1 < len(xs) else xs[i]
        lab, col = _style(c, classes.index(c))
        ax.axvspan(lo, hi, color=col, alpha=0.2, lw=0, label=None if c in seen else lab)
        seen.add(c)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="best")
    ax.grid(True, alpha=0.4)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=_DPI)  # PNG and SVG, renamed into place
