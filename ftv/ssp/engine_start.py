"""The engine's start spools in every variant's parameter set (issue 29).

A component whose FMU declares the parameters ``spool_L_0``, ``spool_R_0`` (the TwinEngine)
gets them bound, in each variant's set, to the steady spool speed of that variant's
trimmed ``throttle_L_cmd``, ``throttle_R_cmd`` (the Controls values written just before
it): N_cmd(throttle) = N_idle/N_max + throttle (1 - N_idle/N_max), computed by the engine
FMU's own ``MicroJet.N_cmd`` (ftv.core.propulsion.engine) on the written float.

Why: the engine FMU starts at ``spool_*_0`` (``start_steady`` false by default), so

* a host that sets only Reals (cofmupy 1.0.0 sets FMI 2.0 values with ``fmi2SetReal``)
  starts every variant at its trim's spools, with no Boolean to set;
* at t = 0 the spool outputs depend on no throttle input: the closed-loop variants'
  autopilot reads them, and no algebraic loop is left to solve (libcosim and Ecos solve
  none);
* an open-loop variant flies bit for bit as it did started steady: the value written is
  the very float the steady start computes from the throttle the controls' set holds
  (``repr``, read back exactly).

The throttle is read back from the controls' .ssv as it is on disk after its write, not
taken from the fresh trim: a tracked set within the trim tolerance of the fresh trim is
kept (ftv.ssp.generated), and the engine's spools must be N_cmd of the throttle kept.
(A set rewritten for another number, its throttle moved by less than the tolerance, leaves
a kept engine set 1e-9 off at most: tests/test_engine_start.py names it; delete the
engine's .ssv and build again.)
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from ..core.propulsion.engine import MicroJet
from ..core.vehicle import load_vehicle
from .validate import validate_ssv

SIDES = ("L", "R")
SOURCE = "ftv.ssp.engine_start: the steady spool N_cmd of the variant's trimmed throttle"


class EngineStartError(ValueError):
    """A variant's engine set cannot be given its start spools (the message says why)."""


def engine_of(vehicle) -> MicroJet:
    """The engine whose N_cmd the engine FMU computes: the one of the vehicle the writer
    binds (``ftv build --vehicle``: its FMUs carry that vehicle's data, idle and maximum
    spool speeds included, which are no FMU parameters), or the CTAT's when that vehicle
    has no complete engine (a folder of a few files binding values over the CTAT's FMUs)."""
    if vehicle is not None and "engine.N_idle" in vehicle.params:
        try:
            return MicroJet.from_vehicle(vehicle)
        except (KeyError, ValueError):  # no cycle data beside it: not an engine's vehicle
            pass
    return MicroJet.from_vehicle(load_vehicle())


def start_spools(variables: Mapping, written: Mapping[str, float], vehicle=None) -> list[dict]:
    """The rows (``name``, ``type``, ``value``, ``unit``, ``description``, ``source``,
    ``provenance``: ftv.ssp.write's parameter values) binding ``spool_{L,R}_0`` of an FMU
    whose ``variables`` (name -> variable) declare them; [] for another FMU.

    ``written``: the Real values written so far into the variant's sets, by name (the
    controls' ``throttle_*_cmd``, unit 1). N_cmd is the engine FMU's (:func:`engine_of`
    ``vehicle``, the vehicle the writer binds)."""
    names = [f"spool_{s}_0" for s in SIDES]
    if not all(n in variables for n in names):
        return []
    jet = engine_of(vehicle)
    rows = []
    for s, name in zip(SIDES, names, strict=True):
        cmd = f"throttle_{s}_cmd"
        if cmd not in written:
            raise EngineStartError(
                f"{name}: no {cmd} was written before the engine's set, so its start spool "
                "(the steady speed of the trimmed throttle) is unknown; list the controls "
                "instance before the engine in ftv/data/ctat/system.toml [instances]"
            )
        thr = float(written[cmd])
        rows.append(
            dict(
                name=name,
                type="Real",
                value=jet.N_cmd(thr),
                unit="1",
                description=f"{s} spool N/Nmax at the trim: N_cmd({cmd} = {thr!r})",
                source=SOURCE,
                provenance={"throttle": repr(thr), "unit": "1"},
            )
        )
    return rows


def written_reals(ssv: Path) -> dict[str, float]:
    """name -> value of the ``ssv:Real`` parameters of the .ssv file ``ssv`` as written
    (read back by the validator, :func:`ftv.ssp.validate.validate_ssv`)."""
    return {n: p.value for n, p in validate_ssv(ssv).parameters.items() if p.type == "Real"}
