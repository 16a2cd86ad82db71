"""Fly a system from the point its SSP starts at, checking that the point is still a trim.

An SSP variant carries the controls and initial state trimmed for it (``build_fmus.py``).
Swapping a component (``--swap bleed_penalty=BleedPenaltyExternal.fmu``) can move the
trim: the controls that balanced the default system no longer balance the swapped one,
and the flight drifts away from the start point. :func:`fly` evaluates the airframe's
state derivatives at the start point (the FMUs' own residuals, at initialisation), warns
when they are not zero and, with ``retrim``, trims the system again (a cruise at the start
point's speed and altitude) and flies from the new trim.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from . import api

#: airframe derivatives that a trim zeroes (body accelerations and angular accelerations)
RESIDUALS = ("der_u", "der_v", "der_w", "der_p", "der_q", "der_r")
#: above this (m/s2 or rad/s2) the start point is not a trim point; a build's trims
#: converge to ~1e-9, a swap of the air supply moves du/dt by ~1e-1
TRIM_TOLERANCE = 1e-4


def start_residuals(system) -> dict[str, float]:
    """The airframe's trim residuals at the start point (the system is initialised and
    stays in initialization mode)."""
    system.initialize()
    return {n: system.get(f"airframe.{n}") for n in RESIDUALS}


def out_of_trim(residuals: dict[str, float], tol: float = TRIM_TOLERANCE) -> dict[str, float]:
    """The residuals that are larger than ``tol`` (all of them when one is not finite)."""
    if not all(math.isfinite(v) for v in residuals.values()):
        return dict(residuals)
    return {k: v for k, v in residuals.items() if abs(v) > tol}


def fly(
    system,
    stop_time: float,
    step: float,
    out=None,
    progress: bool = True,
    *,
    swapped: bool = False,
    retrim: bool = False,
    warn: Callable[[str], None] | None = None,
    **options,
) -> dict:
    """Simulate ``system`` to ``stop_time``; see the module docstring.

    ``swapped``: a component was swapped, so the start point is checked (a warning, via
    ``warn``, when it is not a trim point); ``retrim``: trim a cruise at the start point's
    speed and altitude and fly from it (raises ValueError when it does not trim).
    Returns the master's result dict, with ``"retrim"`` (the trim's report) if re-trimmed.
    ``options``: the master's run options (``tolerance=``, ``loops=``, ...:
    ``CoSimSystem.simulate``), for a flight without ``retrim``.
    """
    if not (swapped or retrim):
        return system.simulate(stop_time, step, out=out, progress=progress, **options)
    res0 = start_residuals(system)
    off = out_of_trim(res0)
    if off and not retrim and warn is not None:
        from ..units import header_unit  # the unit syntax pint reads: m/s**2

        units = dict(system.output_names())
        text = ", ".join(
            f"{k} = {v:.3g} {header_unit(units[f'airframe.{k}'])}" for k, v in off.items()
        )
        warn(
            f"the swap changes the trim: at the SSP's start point the airframe has {text} "
            f"(a trim has |.| <= {TRIM_TOLERANCE:g} in these units), so the flight leaves "
            "the start point; give --retrim to trim the swapped system before flying"
        )
    if not retrim:
        return system.simulate(
            stop_time, step, out=out, progress=progress, initialized=True, **options
        )
    if options:
        raise ValueError(
            f"--retrim flies the trim's check run; it takes no {', '.join(sorted(options))}"
        )
    u, v, w = (system.get(f"airframe.{n}") for n in ("u", "v", "w"))
    V, h = math.sqrt(u * u + v * v + w * w), system.get("airframe.h")
    trim = api.trim_phase(system, "cruise", V=V, h=h, warm=False)
    if not trim.feasible:
        raise ValueError(
            f"--retrim: the system does not trim in cruise at V = {V:.4g} m/s, h = {h:.4g} m "
            f"(the SSP's start point): {trim.message}"
        )
    result = api.check_flight(
        system, trim, stop_time - system.time, step, out=out, progress=progress
    )
    result["retrim"] = api.report(trim)
    return result
