"""Figures of the paper study (PNG, matplotlib's Agg canvas; no pyplot state).

Every function takes plain numbers (SI unless the argument name says otherwise, angles
in degrees where the name ends in ``_deg``) and a PNG path, draws one figure and returns
the path. The data come from ``ftv.paper``; nothing here computes physics.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

_DPI = 150


def _save(fig: Figure, path: Path) -> Path:
    """PNG at 150 dpi with an SVG beside it, each renamed into place when complete."""
    from ..outputs import save_figure

    FigureCanvasAgg(fig)
    return save_figure(fig, Path(path), dpi=_DPI)[0]


def coflow_map_figure(
    path: Path,
    curves: Sequence[tuple[str, Sequence[float], Sequence[float]]],
    r_dead_pct: float,
    case_pct_deg: tuple[float, float],
    trim_points: Sequence[tuple[str, Sequence[float], Sequence[float]]] = (),
    title: str = "Co-flow map: thrust-vector angle vs secondary mass flow (seed Fig. 11)",
) -> Path:
    """Seed Fig. 11: deflection (deg) vs ms/mp (%) for each map, dead zone shaded,
    the case study marked; ``trim_points``: (label, ms/mp %, |alpha_T| deg) series."""
    fig = Figure(figsize=(7.5, 5.0))
    ax = fig.add_subplot()
    ax.axvspan(0.0, r_dead_pct, color="0.85", label=f"dead zone (ms/mp < {r_dead_pct:g} %)")
    styles = ["-", "--", ":", "-."]
    for i, (label, r_pct, d_deg) in enumerate(curves):
        ax.plot(r_pct, d_deg, styles[i % len(styles)], lw=1.8, label=label)
    markers = ["s", "^", "v", "D", "o"]
    for i, (label, r_pct, d_deg) in enumerate(trim_points):
        ax.plot(r_pct, d_deg, markers[i % len(markers)], ms=5, mfc="none", label=label)
    r_c, d_c = case_pct_deg
    ax.plot([r_c], [d_c], "r*", ms=14, label=f"case study 288 km/h ({r_c:.2f} %, {d_c:.2f} deg)")
    ax.annotate(
        f"({r_c:.2f} %, {d_c:.2f} deg)",
        (r_c, d_c),
        textcoords="offset points",
        xytext=(10, -14),
        color="r",
    )
    ax.set_xlabel("secondary mass flow ms/mp [%]")
    ax.set_ylabel("thrust-vector angle |alpha_T| [deg]")
    ax.set_title(title, fontsize=10)
    ax.set_xlim(left=0.0)
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.4)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return _save(fig, path)


def bleed_figure(
    path: Path,
    curves: Sequence[dict],
    title: str = "Engine compressor bleed at constant TIT (seed Fig. 12)",
) -> Path:
    """Seed Fig. 12: thrust factor and fuel-flow factor vs bleed fraction.

    ``curves``: dicts with ``label``, ``bleed_pct`` (% of the compressor flow),
    ``thrust_factor``, ``fuel_factor`` (both [1]) and optionally ``note``."""
    fig = Figure(figsize=(10.0, 4.4))
    ax1 = fig.add_subplot(1, 2, 1)
    ax2 = fig.add_subplot(1, 2, 2)
    styles = ["-", "--", "-.", ":"]
    for i, c in enumerate(curves):
        st = styles[i % len(styles)]
        ax1.plot(c["bleed_pct"], c["thrust_factor"], st, lw=1.8, label=c["label"])
        ax2.plot(c["bleed_pct"], c["fuel_factor"], st, lw=1.8, label=c["label"])
    ax1.set_ylabel("thrust factor F(bled)/F(unbled) [1]")
    ax2.set_ylabel("fuel-flow factor mf(bled)/mf(unbled) [1]")
    for ax in (ax1, ax2):
        ax.set_xlabel("bleed fraction of the compressor flow [%]")
        ax.grid(True, alpha=0.4)
        ax.set_xlim(left=0.0)
    ax1.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def trim_curves_figure(path: Path, panels: Sequence[dict], title: str = "") -> Path:
    """A grid of line plots. ``panels``: dicts with ``title``, ``xlabel``, ``ylabel`` and
    ``series`` = [(label, x, y)] (None in y: an infeasible point, marked x on the axis)."""
    n = len(panels)
    ncol = 3 if n > 4 else 2
    nrow = (n + ncol - 1) // ncol
    fig = Figure(figsize=(4.6 * ncol, 3.6 * nrow))
    for k, p in enumerate(panels):
        ax = fig.add_subplot(nrow, ncol, k + 1)
        marked = 0  # series with infeasible points so far
        for label, x, y in p["series"]:
            yy = [float("nan") if v is None else v for v in y]
            line = ax.plot(x, yy, "o-", ms=3.5, lw=1.4, label=label)[0]
            bad = [xv for xv, v in zip(x, y, strict=True) if v is None]
            if bad:  # infeasible points are marked on the axis, not dropped; each
                # series on its own row, so that no series' mark hides another's
                y_mark = 0.03 + 0.04 * marked
                ax.plot(bad, [y_mark] * len(bad), "x", ms=6, mew=1.5, color=line.get_color(),
                        transform=ax.get_xaxis_transform(), clip_on=False)  # fmt: skip
                marked += 1
        if marked:  # one legend entry for the marks of every series (their colour is theirs)
            ax.plot([], [], "x", ms=6, mew=1.5, color="k",
                    label="x on the axis: not trimmable there")  # fmt: skip
        ax.set_title(p["title"], fontsize=9)
        ax.set_xlabel(p["xlabel"])
        ax.set_ylabel(p["ylabel"])
        ax.grid(True, alpha=0.4)
        if len(p["series"]) > 1 or p.get("legend") or marked:
            ax.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def _min_span_3d(ax, x, y, z) -> None:
    """Axis limits with a span of at least 1 m and 2 % of the longest one, so that a
    straight path is not drawn as a wiggle magnified from round-off."""
    spans = [max(v) - min(v) for v in (x, y, z)]
    floor = max(1.0, 0.02 * max(spans))
    for setter, v, s in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), (x, y, z), spans, strict=True):
        if s < floor:
            mid = 0.5 * (max(v) + min(v))
            setter(mid - 0.5 * floor, mid + 0.5 * floor)


def authority_figure(
    path: Path,
    curves: Sequence[tuple[str, Sequence[float], Sequence[float | None]]],
    need: tuple[float, float] | None = None,
    title: str = "",
) -> Path:
    """Nose-up pitching moment of the two nozzles (N.m) vs ms/mp (%) at a fixed throttle;
    ``need``: (ms/mp %, moment) of the trim point, marked."""
    fig = Figure(figsize=(7.0, 4.6))
    ax = fig.add_subplot()
    for label, r_pct, m in curves:
        ax.plot(r_pct, [float("nan") if v is None else v for v in m], "-", lw=1.8, label=label)
    if need is not None:
        ax.axhline(need[1], color="k", lw=0.8, ls=":")
        ax.plot([need[0]], [need[1]], "r*", ms=12, label="the trim's need")
    ax.set_xlabel("secondary mass flow ms/mp [%]")
    ax.set_ylabel("nose-up pitching moment of the nozzles [N.m]")
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.4)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def flight_figure(
    path: Path,
    title: str,
    t_s: Sequence[float],
    north_m: Sequence[float],
    east_m: Sequence[float],
    height_m: Sequence[float],
    alpha_deg: Sequence[float],
    theta_deg: Sequence[float],
    phi_deg: Sequence[float],
    V_m_s: Sequence[float],
) -> Path:
    """Seed Figs. 5-8: the 3-D flight path (x north, y east, height up) and alpha,
    theta, phi, V, h against time."""
    fig = Figure(figsize=(12.0, 7.0))
    gs = fig.add_gridspec(5, 2, width_ratios=[1.25, 1.0])
    ax3 = fig.add_subplot(gs[:, 0], projection="3d")
    ax3.plot(north_m, east_m, height_m, lw=1.6)
    ax3.plot([north_m[0]], [east_m[0]], [height_m[0]], "go", label="trim point (t = 0)")
    ax3.plot([north_m[-1]], [east_m[-1]], [height_m[-1]], "rs", label=f"t = {t_s[-1]:g} s")
    _min_span_3d(ax3, north_m, east_m, height_m)
    ax3.set_xlabel("x north [m]")
    ax3.set_ylabel("y east [m]")
    ax3.set_zlabel("height [m]")
    ax3.set_title("flight path", fontsize=9)
    ax3.legend(fontsize=7, loc="upper left")
    series = [
        ("alpha [deg]", alpha_deg),
        ("theta [deg]", theta_deg),
        ("phi [deg]", phi_deg),
        ("V [m/s]", V_m_s),
        ("h [m]", height_m),
    ]
    first = None
    for i, (label, y) in enumerate(series):
        ax = fig.add_subplot(gs[i, 1], sharex=first)
        first = first or ax
        ax.plot(t_s, y, lw=1.4)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.4)
        ax.tick_params(labelsize=7)
        # a constant signal would get a meaningless offset axis: give it a visible band
        lo, hi = min(y), max(y)
        if hi - lo < 1e-6 * max(1.0, abs(hi)):
            pad = 1e-3 * max(1.0, abs(hi))
            ax.set_ylim(lo - pad, hi + pad)
        if i < len(series) - 1:
            ax.tick_params(labelbottom=False)
    ax.set_xlabel("time [s]", fontsize=8)
    fig.suptitle(title, fontsize=10)
    # a fixed layout: tight_layout costs as much as drawing the figure twice
    fig.subplots_adjust(left=0.0, right=0.98, bottom=0.07, top=0.93, wspace=0.22, hspace=0.3)
    return _save(fig, path)
