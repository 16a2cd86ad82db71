"""Swappable slots of the CTAT system: their contracts, and a base class per slot.

A *slot* is a component of the SSP system that can be replaced by another FMU with the
same connectors: ``coflow_map``, ``bleed_penalty`` and ``engine``. Each slot has

* a **contract** (:data:`CONTRACTS`): its connectors (name, causality, type, unit, the
  range an input must accept, the inputs an output may depend on), the calculated
  parameters the trim reads, and the assumptions the master and the trim make about the
  component's behaviour (docs/SLOTS.md states them in words; ``ftv check-component``
  tests them on an FMU);
* a **base class** (:class:`CoflowMapSlot`, :class:`BleedPenaltySlot`,
  :class:`EngineSlot`) that declares those connectors; a user subclasses it in their own
  file, fills in one method with their physics, and builds an FMU with
  ``ftv build-component my_file.py:MyClass --slot SLOT --out my.fmu``.

Data files a component needs at run time (a table from CFD, an engine deck) are read with
:func:`bundled_text`: at build time from beside the user's script, inside the FMU from a
copy the build embeds in the component's code (an FMU must carry its own data).
:class:`Var` (re-exported from ``ftv.core.fmi.slave``) declares any extra parameter a subclass
adds (``variables = (*EngineSlot.variables, Var("T0", "parameter", ...))``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from pathlib import Path

from .environment.atmosphere import isa
from .fmi.slave import Experiment, FtvSlave, Var
from .models.ctat import bleed_outputs, coflow_outputs
from .propulsion.cycle import ENVELOPE_H_M, ENVELOPE_V_M_S  # every engine-side slot accepts it
from .propulsion.cycle_table import BLEED_MAX

__all__ = [
    "CONTRACTS",
    "BleedPenaltySlot",
    "CoflowMapSlot",
    "Connector",
    "EngineSlot",
    "SlotContract",
    "Var",
    "bundled_text",
]


# ------------------------------------------------------------------ contracts
@dataclass(frozen=True)
class Connector:
    """One variable of a slot's contract, and the FMU variable that declares it.

    ``accepts``: for an input, the interval the component must accept (its declared
    min/max must contain it); ``bounds``: for an output, the interval every value must lie
    in. ``depends_on``: for an output, the inputs it may depend on (the master orders the
    components by these; an undeclared dependency breaks the Gauss-Seidel coupling).
    ``start`` and ``range`` (inputs) are what the shipped components and the base classes
    declare: the start value, and the declared min/max when it is wider than ``accepts``
    (None: ``accepts``). The contract is the one place these connectors are typed: the
    base classes and the shipped components take their ``Var`` tables from it
    (:meth:`SlotContract.vars`).
    """

    name: str
    causality: str
    unit: str = "1"
    type: str = "Real"
    accepts: tuple[float | None, float | None] = (None, None)
    bounds: tuple[float | None, float | None] = (None, None)
    depends_on: tuple[str, ...] | None = None
    description: str = ""
    start: float | None = None
    range: tuple[float | None, float | None] | None = None

    def var(self, **override) -> Var:
        """The FMU variable declaring this connector; ``override``: fields a component
        declares otherwise (a wider ``range``; a ``description`` in which ``{}`` stands for
        the contract's)."""
        desc = override.pop("description", "{}").replace("{}", self.description)
        if self.causality == "input":
            kw = dict(start=self.start, range=self.accepts if self.range is None else self.range)
        elif self.causality == "output":  # its bounds, the contract's promise, as min/max
            kw = dict(depends_on=self.depends_on, range=self.bounds)
        else:
            kw = {}
        kw.update(override)
        return Var(self.name, self.causality, unit=self.unit, description=desc, **kw)


@dataclass(frozen=True)
class SlotContract:
    """What a component must offer to sit in a slot of the system (module docstring)."""

    slot: str
    description: str
    connectors: tuple[Connector, ...]
    assumptions: tuple[str, ...] = ()
    shipped: tuple[str, ...] = ()
    base_class: str = ""
    extra: dict = field(default_factory=dict)

    def by_name(self) -> dict[str, Connector]:
        return {c.name: c for c in self.connectors}

    def vars(self, *causalities: str, override: dict | None = None) -> tuple[Var, ...]:
        """The ``Var`` table of the connectors (of ``causalities``; all if none given), in
        the contract's order. ``override``: connector-name pattern (``fnmatch``, e.g.
        ``"ms_total_?"``) -> the :meth:`Connector.var` fields a component declares
        otherwise."""
        out = []
        for c in self.connectors:
            if causalities and c.causality not in causalities:
                continue
            kw = {}
            for pattern, fields in (override or {}).items():
                if fnmatchcase(c.name, pattern):
                    kw.update(fields)
            out.append(c.var(**kw))
        return tuple(out)


_SIDES = ("L", "R")
_SIDE_WORD = {"L": "left", "R": "right"}


def _conn(name: str, causality: str, unit: str = "1", **kw) -> tuple[Connector, ...]:
    """The connector ``name``, or the pair of them if ``name`` has ``{s}``: then ``{s}`` (L,
    R) and ``{side}`` (left, right) are filled in, in the name, the description and the
    names of ``depends_on``."""
    sides = _SIDES if "{s}" in name else ("",)

    def fill(text: str, s: str) -> str:
        return text.format(s=s, side=_SIDE_WORD.get(s, ""))

    out = []
    for s in sides:
        k = dict(kw, description=fill(kw.get("description", ""), s))
        if kw.get("depends_on") is not None:
            k["depends_on"] = tuple(fill(d, s) for d in kw["depends_on"])
        out.append(Connector(fill(name, s), causality, unit, **k))
    return tuple(out)


def _table(*rows: tuple[Connector, ...]) -> tuple[Connector, ...]:
    return tuple(c for row in rows for c in row)


_R = (-1.0, 1.0)
_HALF_PI = (-math.pi / 2, math.pi / 2)
# fmt: off
_COFLOW = SlotContract(
    slot="coflow_map",
    description="signed secondary/primary mass-flow ratio per slot -> jet deflections and "
    "turned-jet thrust ratios (seed Fig. 11)",
    connectors=_table(
        _conn("ms_pitch_L", "input", accepts=_R, start=0.0,
              description="left pitch-slot secondary/primary mass-flow ratio (signed: slot side)"),
        _conn("ms_pitch_R", "input", accepts=_R, start=0.0,
              description="right pitch-slot secondary/primary mass-flow ratio (signed)"),
        _conn("ms_yaw", "input", accepts=_R, start=0.0,
              description="yaw-slot secondary/primary mass-flow ratio of both engines (signed)"),
        _conn("alpha_T_L", "output", "rad", bounds=_HALF_PI, depends_on=("ms_pitch_L",),
              description="left jet pitch deflection (negative pitches the nose up)"),
        _conn("alpha_T_R", "output", "rad", bounds=_HALF_PI, depends_on=("ms_pitch_R",),
              description="right jet pitch deflection"),
        _conn("beta_T", "output", "rad", bounds=_HALF_PI, depends_on=("ms_yaw",),
              description="common jet yaw deflection"),
        _conn("thrust_ratio_{s}", "output", bounds=(0.0, 1.0),
              depends_on=("ms_pitch_{s}", "ms_yaw"),
              description="{side} turned-jet thrust / unturned thrust"),
        _conn("ms_total_{s}", "output", bounds=(0.0, None), depends_on=("ms_pitch_{s}", "ms_yaw"),
              description="{side} secondary/primary ratio of all slots, |pitch| + |yaw|"),
        _conn("r_dead", "calculatedParameter", bounds=(0.0, 1.0),
              description="dead zone: no deflection below"),
        _conn("r_max", "calculatedParameter", bounds=(0.0, 1.0),
              description="ratio of the largest deflection"),
        _conn("delta_max", "calculatedParameter", "rad", bounds=(0.0, math.pi / 2),
              description="largest deflection"),
    ),
    assumptions=(
        "deflection is odd in the command: alpha_T(-r) = -alpha_T(r), beta_T likewise",
        "zero deflection inside the dead zone |r| < r_dead, and 0 < r_dead < r_max",
        "|deflection| does not decrease with |r| and reaches delta_max at r_max",
        "thrust ratio in [0, 1], 1 at r = 0; even in the command",
        "ms_total = |ms_pitch| + |ms_yaw| (the bleed penalty and the nozzle's secondary flow)",
        "each deflection depends only on its own slot's command (declared dependencies)",
    ),
    shipped=("CoflowMapQuadratic", "CoflowMapTabulated"),
    base_class="ftv.core.slots.CoflowMapSlot",
)
# fmt: on


#: the secondary/primary ratio a bleed-penalty slot must accept per engine: 0.29, where
#: the engine-bleed FMU's tables end (30 % of the compressor air; the unbled primary flow
#: is 1.6-2.7 % more than the compressor air, the fuel: 0.29 of it is inside the tables at
#: every spool speed and flight condition of the envelope); the co-flow maps' largest
#: ratio per slot is 0.2224 (quadratic map), so trims stay well inside
MS_TOTAL_MAX = 0.29
#: the bleed fraction (of the compressor air) an engine slot must accept: 0.3, where the
#: engine cycle's bleed tables end
BLEED_FRACTION_MAX = BLEED_MAX
#: the largest spool speed N/Nmax an engine slot may report and a bleed-penalty slot
#: must declare (the bleed penalty reads the engine's spool; one number, so the engine's
#: bound and the bleed penalty's range cannot disagree)
SPOOL_MAX = 1.05
#: what each side's factors depend on: not the engine's ``mdot_p`` (the penalty's factors
#: are a function of the ratio ms_total, the flight condition and the spool:
#: ``bleed_outputs``), so a master has no engine <-> bleed-penalty loop (issue 30); only
#: the supply power reads ``mdot_p``
_BLEED_SIDE = ("ms_total_{s}", "h", "V", "spool_{s}")
_BLEED_IN_ALL = ("ms_total_L", "ms_total_R", "h", "V", "spool_L", "spool_R", "mdot_p_L",
                 "mdot_p_R")  # fmt: skip

# fmt: off
_BLEED = SlotContract(
    slot="bleed_penalty",
    description="what supplying the co-flow secondary air costs each engine (seed Fig. 12): "
    "secondary flow, flight condition, spool -> thrust and fuel-flow factors, supply power",
    connectors=_table(
        _conn("ms_total_{s}", "input", accepts=(0.0, MS_TOTAL_MAX), start=0.0,
              description="{s} secondary/primary mass-flow ratio of all slots"),
        _conn("h", "input", "m", accepts=ENVELOPE_H_M, start=0.0, description="altitude"),
        _conn("V", "input", "m/s", accepts=ENVELOPE_V_M_S, start=0.0, description="flight speed"),
        _conn("spool_{s}", "input", accepts=(0.0, 1.0), range=(0.0, SPOOL_MAX), start=0.8,
              description="{s} engine spool speed N/Nmax (the engine cycle needs a running "
                          "engine, N/Nmax >= ~0.26, only while secondary air flows)"),
        _conn("mdot_p_{s}", "input", "kg/s", accepts=(0.0, None), start=0.31,
              description="{s} engine primary jet (nozzle) mass flow (the external supply "
                          "delivers ms_total times it; start: spool 0.8 at sea level)"),
        _conn("thrust_factor_{s}", "output", bounds=(0.0, 1.0), depends_on=_BLEED_SIDE,
              description="{s} engine thrust / unbled thrust"),
        _conn("fuel_factor_{s}", "output", bounds=(0.0, None), depends_on=_BLEED_SIDE,
              description="{s} engine fuel flow / unbled fuel flow"),
        _conn("bleed_fraction_{s}", "output", bounds=(0.0, 1.0), depends_on=_BLEED_SIDE,
              description="{s} fraction of the compressor air bled (0: external supply)"),
        _conn("supply_power", "output", "W", bounds=(0.0, None), depends_on=_BLEED_IN_ALL,
              description="external power the secondary-air supply needs (0 for engine bleed)"),
    ),
    assumptions=(
        "no secondary flow costs nothing: thrust_factor = fuel_factor = 1 at ms_total = 0",
        "thrust_factor in [0, 1] and does not increase with the secondary flow",
        "the left outputs depend on the left inputs only (and h, V), the right likewise",
    ),
    shipped=("BleedPenaltyEngine", "BleedPenaltyExternal"),
    base_class="ftv.core.slots.BleedPenaltySlot",
)
# fmt: on

# the bled engine's cycle (issue 11 sec. 3: compressor flow = primary jet flow - fuel flow
# + bled flow): its air flows and temperatures depend on the bleed and the flight condition
_BLED = ("bleed_fraction_{s}", "h", "V")
# fmt: off
_ENGINE = SlotContract(
    slot="engine",
    description="the two engines: throttle, bleed-penalty factors, flight condition -> "
    "thrust, primary and fuel flow, EGT, spool speed (a state)",
    connectors=_table(
        _conn("throttle_{s}", "input", accepts=(0.0, 1.0), start=0.8,
              description="{s} engine throttle (0 idle .. 1 max RPM)"),
        _conn("thrust_factor_{s}", "input", accepts=(0.0, 1.0), range=(0.0, 1.5), start=1.0,
              description="{s} thrust factor of the bleed penalty"),
        _conn("fuel_factor_{s}", "input", accepts=(0.0, 1.5), range=(0.0, 3.0), start=1.0,
              description="{s} fuel-flow factor of the bleed penalty"),
        _conn("bleed_fraction_{s}", "input", accepts=(0.0, BLEED_FRACTION_MAX), start=0.0,
              description="{s} fraction of the compressor air bled for the secondary flow "
                          "(bleed penalty; 0: external supply)"),
        _conn("h", "input", "m", accepts=ENVELOPE_H_M, start=0.0,
              description="altitude (ISA ambient of the intake)"),
        _conn("V", "input", "m/s", accepts=ENVELOPE_V_M_S, start=0.0,
              description="flight speed (ram)"),
        _conn("thrust_{s}", "output", "N", bounds=(None, None),
              depends_on=("thrust_factor_{s}", "h", "V"),
              description="{s} engine net thrust (negative at a low spool speed in flight, "
                          "where the intake's ram drag exceeds the gross thrust)"),
        _conn("mdot_p_{s}", "output", "kg/s", bounds=(0.0, None), depends_on=_BLED,
              description="{s} engine primary jet (nozzle) mass flow: compressor - bled + fuel"),
        _conn("mdot_c_{s}", "output", "kg/s", bounds=(0.0, None), depends_on=_BLED,
              description="{s} engine compressor (intake) air flow"),
        _conn("ram_drag_{s}", "output", "N", bounds=(0.0, None), depends_on=_BLED,
              description="{s} engine ram drag: compressor air flow x flight speed (net "
                          "thrust = gross - ram drag)"),
        _conn("mdot_bleed_{s}", "output", "kg/s", bounds=(0.0, None), depends_on=_BLED,
              description="{s} air bled at the compressor exit"),
        _conn("fuel_flow_{s}", "output", "kg/s", bounds=(0.0, None),
              depends_on=("fuel_factor_{s}", "h", "V"), description="{s} engine fuel flow"),
        _conn("fuel_flow", "output", "kg/s", bounds=(0.0, None),
              depends_on=("fuel_factor_L", "fuel_factor_R", "h", "V"),
              description="fuel flow of both engines"),
        _conn("EGT_{s}", "output", "K", bounds=(0.0, None), depends_on=_BLED,
              description="{s} exhaust (turbine exit) temperature"),
        _conn("spool_{s}", "output", bounds=(0.0, SPOOL_MAX), depends_on=(),
              description="{s} spool speed N/Nmax (state)"),
    ),
    assumptions=(
        "the spool speed is a state: no output depends on the throttle within a step",
        "thrust is proportional to the thrust factor (thrust_factor scales the unbled thrust)",
        "the steady thrust does not decrease with the throttle",
        "the trim initialises in initialization mode: outputs there are the steady values",
    ),
    shipped=("TwinEngine",),
    base_class="ftv.core.slots.EngineSlot",
)
# fmt: on

#: every slot's contract, by slot name (the SSP component name)
CONTRACTS: dict[str, SlotContract] = {c.slot: c for c in (_COFLOW, _BLEED, _ENGINE)}


# ------------------------------------------------------------------ data files
_EMBEDDED_DATA: dict[str, str] | None = None


def _embed_data(texts: dict[str, str] | None) -> None:
    """Used by the code ``ftv build-component`` generates: the data files as text."""
    global _EMBEDDED_DATA
    _EMBEDDED_DATA = None if texts is None else dict(texts)


_READ_LOG: list[str] | None = None  # names read while the build imports a user's script


def bundled_text(anchor: str | Path, name: str) -> str:
    """The text of data file ``name`` beside ``anchor`` (pass ``__file__``).

    At build time the file is read from the user's folder (and the build records it); in
    the FMU the copy that ``ftv build-component`` embedded is returned, so the FMU carries
    its data and works wherever it is unpacked.
    """
    if _EMBEDDED_DATA is not None and name in _EMBEDDED_DATA:
        return _EMBEDDED_DATA[name]
    path = Path(anchor).resolve().parent / name
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise FileNotFoundError(
            f"data file {name!r} for {anchor}: cannot read {path}: {exc}"
        ) from None
    if _READ_LOG is not None:
        _READ_LOG.append(name)
    return text


# ------------------------------------------------------------------ base classes
class _SlotBase(FtvSlave):
    """What every slot's base class shares: the connectors come from the slot's contract
    (``variables = CONTRACTS[slot].vars()``) and the system's default experiment."""

    slot: str = ""
    default_experiment = Experiment(start=0.0, stop=15.0, step=0.01)


class CoflowMapSlot(_SlotBase):
    """Base class of a co-flow map component (slot ``coflow_map``).

    Subclass it and implement :meth:`make_map` to return a
    :class:`ftv.core.propulsion.coflow.CoflowMap` (its ``angle(r)`` for r >= 0, ``thrust_ratio``,
    ``r_dead``, ``r_max``, ``delta_max``); the base class provides the slot's connectors
    (pitch and yaw slots independent, deflection odd in the command, thrust ratios
    multiplied). Give the class a ``description``. Example (examples/my_coflow_map.py)::

        from ftv.core.propulsion.coflow import TabulatedCoflowMap
        from ftv.core.slots import CoflowMapSlot, bundled_text

        TABLE = bundled_text(__file__, "my_coflow_table.csv")

        class MyMap(CoflowMapSlot):
            description = "co-flow map from our rig's table"
            def make_map(self):
                return TabulatedCoflowMap.from_text(TABLE, "my_coflow_table.csv")
    """

    slot = "coflow_map"
    variables = _COFLOW.vars()
    state_exclude = ("map",)

    def setup(self) -> None:
        # built at instantiation too, so that a map whose data do not hold fails there
        # (``ftv build-component`` instantiates the class before it builds)
        self._make()

    def initialize(self, t0: float) -> None:
        self._make()  # again: the map may depend on parameters, final only now

    def _make(self) -> None:
        self.map = self.make_map()
        self.r_dead, self.r_max, self.delta_max = (
            self.map.r_dead,
            self.map.r_max,
            self.map.delta_max,
        )

    def make_map(self):
        """Return the co-flow map object (a :class:`~ftv.core.propulsion.coflow.CoflowMap`)."""
        raise NotImplementedError(f"{type(self).__name__} must implement make_map()")

    def outputs(self, t: float) -> None:
        (self.alpha_T_L, self.alpha_T_R, self.beta_T, self.thrust_ratio_L, self.thrust_ratio_R,
         self.ms_total_L, self.ms_total_R) = coflow_outputs(
            self.map, self.ms_pitch_L, self.ms_pitch_R, self.ms_yaw)  # fmt: skip


class BleedPenaltySlot(_SlotBase):
    """Base class of a secondary-air supply / bleed penalty (slot ``bleed_penalty``).

    Implement :meth:`make_penalty` to return a :class:`ftv.core.propulsion.bleed.BleedPenalty`
    (``factors(bleed_fraction, T0_K, p0_Pa, V, spool)`` -> (thrust factor, fuel factor)
    and ``supply_power_W(ms_kg_s, T0_K, p0_Pa, V, spool)``). An ``EngineBleedPenalty``
    gets the bleed fraction from its cycle; any other supply bleeds nothing (fraction 0).
    """

    slot = "bleed_penalty"
    state_exclude = ("penalty", "_factors_of")
    variables = _BLEED.vars()

    def make_penalty(self):
        """Return the penalty object (a :class:`~ftv.core.propulsion.bleed.BleedPenalty`)."""
        raise NotImplementedError(f"{type(self).__name__} must implement make_penalty()")

    def setup(self) -> None:
        self.penalty = self.make_penalty()

    #: per side, the penalty and (ms_total, h, V, spool) of the last evaluation and its
    #: (thrust factor, fuel factor, bleed fraction): the factors do not depend on
    #: ``mdot_p``, which a master writes after the engine's outputs (issue 30); the
    #: outputs are then computed again for the supply power alone
    _factors_of: dict | None = None

    def outputs(self, t: float) -> None:
        atm = isa(self.h)
        power = 0.0
        if self._factors_of is None:
            self._factors_of = {}
        memo = self._factors_of
        for s in _SIDES:
            ms = getattr(self, f"ms_total_{s}")
            mdot_p = getattr(self, f"mdot_p_{s}")
            if ms == 0.0:
                # no secondary air asked for: no penalty and no supply power, exactly,
                # whatever the engine's state. (mdot_p is not asked: the factors do not
                # depend on it, as declared; a master's zero start value of it changes
                # the supply power alone)
                setattr(self, f"thrust_factor_{s}", 1.0)
                setattr(self, f"fuel_factor_{s}", 1.0)
                setattr(self, f"bleed_fraction_{s}", 0.0)
                continue
            spool = getattr(self, f"spool_{s}")
            key = (ms, self.h, self.V, spool)
            held = memo.get(s)
            try:
                if held is not None and held[0] is self.penalty and held[1] == key:
                    tf, ff, b = held[2]  # the same inputs: the same factors, bit for bit
                    pw = self.penalty.supply_power_W(ms * mdot_p, atm.T_K, atm.p_Pa, self.V,
                                                     spool)  # fmt: skip
                else:
                    tf, ff, b, pw = bleed_outputs(self.penalty, ms, mdot_p, atm.T_K, atm.p_Pa,
                                                  self.V, spool)  # fmt: skip
                    memo[s] = (self.penalty, key, (tf, ff, b))
            except ValueError as exc:  # name the input that asks too much
                raise type(exc)(f"ms_total_{s} = {ms!r}: {exc}") from None
            setattr(self, f"thrust_factor_{s}", tf)
            setattr(self, f"fuel_factor_{s}", ff)
            setattr(self, f"bleed_fraction_{s}", b)
            power += pw
        self.supply_power = power


class EngineSlot(_SlotBase):
    """Base class of an engine pair (slot ``engine``), e.g. from your own engine deck.

    Implement :meth:`steady` (one engine, unbled, at spool speed ``N`` = N/Nmax) and,
    if your engine's spool does not follow the throttle linearly from ``idle`` to 1,
    :meth:`spool_command`. The base class does the rest: first-order spool dynamics with
    time constant ``tau_spool`` (a parameter), started at the steady speed of the throttle,
    thrust and fuel flow scaled by the bleed penalty's factors, the primary jet flow less
    the bled air (the intake air taken as the unbled jet flow less its fuel) and the ram
    drag (intake air x flight speed) that the nozzle needs.
    """

    slot = "engine"
    #: spool speed N/Nmax at throttle 0
    idle = 1.0 / 3.0
    variables = (
        *_ENGINE.vars(),
        Var("tau_spool", "parameter", start=0.8, unit="s", range=(1e-3, None),
            description="first-order spool time constant"),
    )  # fmt: skip

    def steady(self, N: float, T0_K: float, p0_Pa: float, V: float):
        """(thrust N, primary mass flow kg/s, fuel flow kg/s, EGT K) of one unbled engine."""
        raise NotImplementedError(f"{type(self).__name__} must implement steady()")

    def spool_command(self, throttle: float) -> float:
        """Steady spool speed N/Nmax of a throttle setting (default: linear idle .. 1)."""
        return self.idle + (1.0 - self.idle) * throttle

    def initialize(self, t0: float) -> None:
        self.N = [self.spool_command(self.throttle_L), self.spool_command(self.throttle_R)]

    def outputs(self, t: float) -> None:
        atm = isa(self.h)
        total = 0.0
        for i, s in enumerate(_SIDES):
            thrust, mdot_p, fuel, egt = self.steady(self.N[i], atm.T_K, atm.p_Pa, self.V)
            # one bookkeeping from the compressor to the jet (issue 11 sec. 3): the intake
            # (compressor) air is the unbled jet flow less its fuel; the bleed takes its
            # fraction of it; compressor flow = primary jet flow - fuel flow + bled flow
            # (the jet flow uses the deck's unbled fuel flow: the fuel factor's change, a
            # few percent of ~2 % of the jet, is left out so that the jet flow does not
            # depend on the bleed penalty's output, which depends on it: no algebraic loop)
            mdot_c = max(mdot_p - fuel, 0.0)
            bled = getattr(self, f"bleed_fraction_{s}") * mdot_c
            setattr(self, f"mdot_p_{s}", mdot_c - bled + fuel)
            setattr(self, f"mdot_c_{s}", mdot_c)
            setattr(self, f"mdot_bleed_{s}", bled)
            fuel = fuel * getattr(self, f"fuel_factor_{s}")
            setattr(self, f"thrust_{s}", thrust * getattr(self, f"thrust_factor_{s}"))
            setattr(self, f"ram_drag_{s}", mdot_c * self.V)
            setattr(self, f"fuel_flow_{s}", fuel)
            setattr(self, f"EGT_{s}", egt)
            setattr(self, f"spool_{s}", self.N[i])
            total += fuel
        self.fuel_flow = total

    def state_outputs(self, t: float) -> None:
        """The spool speeds alone (a state: what a master reads before it sets the inputs)."""
        self.spool_L, self.spool_R = self.N

    def step(self, t: float, dt: float) -> None:
        decay = math.exp(-dt / self.tau_spool)
        for i, thr in enumerate((self.throttle_L, self.throttle_R)):
            nc = self.spool_command(thr)
            self.N[i] = nc + (self.N[i] - nc) * decay


#: slot name -> base class
BASE_CLASSES: dict[str, type[FtvSlave]] = {
    "coflow_map": CoflowMapSlot,
    "bleed_penalty": BleedPenaltySlot,
    "engine": EngineSlot,
}


# ------------------------------------------------------------------ the contract page
def _fmt_interval(iv) -> str:
    lo, hi = iv
    if lo is None and hi is None:
        return ""
    f = lambda x: "-inf" if x is None and x is lo else ("inf" if x is None else f"{x:g}")  # noqa: E731
    return f"[{f(lo)}, {f(hi)}]"


def contracts_markdown() -> str:
    """docs/SLOTS.md, generated from :data:`CONTRACTS` (``python -m ftv.core.slots``)."""
    out = [
        "# Slot contracts: what a component must offer to be swapped into the system",
        "",
        "<!-- generated by `python -m ftv.core.slots > docs/SLOTS.md` from ftv/core/slots.py; "
        "a test checks it is current -->",
        "",
        "A slot is a component of the SSP system (`ssp/CTAT.ssp`) that another FMU can "
        "replace: `ftv trim --swap SLOT=FILE.fmu`, `ftv simulate --swap ...`, "
        "`ftv.open_system(ssp, swaps={SLOT: FILE})`. The swapped FMU must have the slot's "
        "connectors below (name, causality, type Real, a unit convertible to the one given; "
        "the connection converts), accept the input ranges given (its declared min/max must "
        "contain them: the system may feed any value in them), keep every output within the "
        "bounds given, and declare no output dependency beyond the inputs listed (the master "
        "orders the components by the declared direct feed-through; an undeclared one breaks "
        "the Gauss-Seidel coupling, a superfluous one can create an algebraic loop). "
        "Parameters of the FMU it replaces need not exist in it.",
        "",
        "`ftv check-component FILE.fmu --slot SLOT` checks all of this on an FMU: the "
        "interface from its modelDescription (without running its code), then a short "
        "conformance run (input sweeps in initialization mode, a few steps, the assumptions "
        "below, and a state save/restore if the FMU declares canGetAndSetFMUstate). It prints "
        "what fits and what does not and exits 0 only when the FMU fits; `--swap` runs the "
        "same check first. To write such a component, subclass the slot's base class and "
        "build it with `ftv build-component FILE.py:CLASS --slot SLOT --out FILE.fmu` "
        "(example: `examples/my_coflow_map.py`).",
        "",
        "Causality: an *input* is set by the master from a connection at every "
        "communication point; an *output* is read after it; a *calculatedParameter* is "
        "read once after initialization (the trim reads these). Every FMU is FMI 2.0 "
        "co-simulation. In initialization mode the trim sets inputs and reads outputs many "
        "times without stepping: outputs there must be the steady (trim) values (an "
        "engine with a Boolean parameter `start_steady`, as the shipped TwinEngine, which "
        "starts at given spools: with it true, as the trim and check-component set it).",
        "",
    ]
    for c in CONTRACTS.values():
        out += [
            f"## `{c.slot}`",
            "",
            f"{c.description[0].upper()}{c.description[1:]}. Base class: `{c.base_class}`; "
            f"shipped: {', '.join(f'`{s}`' for s in c.shipped)}.",
            "",
            "| connector | causality | unit | accepts (input) / bounds (output) | may depend on |",
            "|---|---|---|---|---|",
        ]
        for k in c.connectors:
            iv = _fmt_interval(k.accepts if k.causality == "input" else k.bounds)
            dep = "" if k.depends_on is None else (", ".join(k.depends_on) or "none (a state)")
            out.append(f"| `{k.name}` | {k.causality} | {k.unit} | {iv} | {dep} |")
        out += ["", "Assumptions of the master and the trim (tested by check-component):", ""]
        out += [f"- {a}" for a in c.assumptions]
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":
    print(contracts_markdown(), end="")
