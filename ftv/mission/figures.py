"""Figures of a flown mission (PNG and SVG): altitude, speed, thrust-vector angles,
secondary flow and throttle against time with the segment boundaries; the ground track."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..outputs import save_figure


def mission_figures(cols, labels, boundaries, out: Path, name: str, stopped=None) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = cols["time"]
    deg = 180.0 / math.pi
    panels = [
        ("altitude h [m]", [("airframe.h", 1.0, "h")]),
        ("airspeed V [m/s]", [("airframe.V", 1.0, "V"), ("autopilot.V_ref", 1.0, "V_ref")]),
        ("thrust-vector angle [deg]", [("coflow_map.alpha_T_L", deg, "alpha_T L"),
                                       ("coflow_map.alpha_T_R", deg, "alpha_T R"),
                                       ("coflow_map.beta_T", deg, "beta_T")]),
        ("secondary flow [kg/s]", [("nozzle.mdot_s_L", 1.0, "L"), ("nozzle.mdot_s_R", 1.0, "R")]),
        ("throttle [1]", [("autopilot.throttle_L", 1.0, "L"), ("autopilot.throttle_R", 1.0, "R")]),
    ]  # fmt: skip
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 11), sharex=True)
    for ax, (ylabel, series) in zip(axes, panels, strict=True):
        for key, f, lab in series:
            ax.plot(t, np.asarray(cols[key]) * f, label=lab, lw=1.2)
        ax.ticklabel_format(axis="y", useOffset=False)  # values as they are, no offset
        for _seg, tb in boundaries:
            ax.axvline(tb, color="0.6", lw=0.8, ls="--")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if len(series) > 1:
            ax.legend(fontsize=7, loc="best")
    for seg, tb in boundaries:
        axes[0].text(tb, axes[0].get_ylim()[1], f" {seg}", fontsize=7, va="top", rotation=90)
    axes[-1].set_xlabel("time [s]")
    title = f"mission {name}" + (f" (stopped in {stopped['segment']})" if stopped else "")
    fig.suptitle(title)
    fig.tight_layout()
    files = list(save_figure(fig, out / "mission_time.png"))  # PNG (150 dpi) + SVG
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 6))
    for seg in dict.fromkeys(labels):
        m = labels == seg
        ax.plot(cols["airframe.p_E"][m], cols["airframe.p_N"][m], label=seg, lw=1.5)
    ax.set_xlabel("east p_E [m]")
    ax.set_ylabel("north p_N [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"ground track, mission {name}")
    fig.tight_layout()
    files += save_figure(fig, out / "ground_track.png")
    plt.close(fig)
    return files
