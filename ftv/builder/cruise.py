"""The case-study cruise (seed section VI) at which a built SSP starts, and its trim.

Typed once here for ``ftv build`` (:mod:`.make`), ``build_fmus.py`` and the default system
(:mod:`.default_system`): the speed and altitude are the ``[start]`` table of
ftv/data/ctat/system.toml."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ..ssp.system import SYSTEM

#: the cruise's true airspeed (m/s) and altitude (m): system.toml [start]
CRUISE_SPEED_M_S = SYSTEM.si("start.speed")
CRUISE_ALTITUDE_M = SYSTEM.si("start.altitude")


def untrimmed_start() -> dict[str, float]:
    """The airframe's initial-state parameters of an untrimmed system: the cruise's
    altitude ``h_0`` (m) and forward speed ``u_0`` (m/s), every other state at its default."""
    return {"h_0": CRUISE_ALTITUDE_M, "u_0": CRUISE_SPEED_M_S}


def cruise_trim(
    ssp_dir: str | Path, variant: str | None = None, *, refuse: Callable[[str], Exception]
) -> tuple[dict, dict]:
    """The trimmed cruise of ``variant`` (None: the SSP's default) of the system in
    ``ssp_dir``: ({"<control>_cmd": value}, {"<state>_0": value}), the Controls and
    initial-state parameter sets. A cruise that does not trim raises ``refuse(reason)``
    (the caller words the error and its fix)."""
    from ..core.models.rigid_body import STATE_NAMES
    from ..master.system import CoSimSystem
    from ..trim import api

    with CoSimSystem(ssp_dir, variant) as system:
        res = api.trim_phase(system, "cruise", V=CRUISE_SPEED_M_S, h=CRUISE_ALTITUDE_M)
    if not res.feasible:
        raise refuse(f"{res.limiting}: {res.message}" if res.limiting else res.message)
    controls = {f"{k}_cmd": v for k, v in res.controls.items()}
    state = {f"{n}_0": v for n, v in zip(STATE_NAMES, res.state, strict=True)}
    return controls, state


def cruise_label() -> str:
    """The cruise as a message names it, e.g. "288 km/h"."""
    return f"{CRUISE_SPEED_M_S * 3.6:.4g} km/h"
