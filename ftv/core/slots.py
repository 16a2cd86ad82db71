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
from pathlib import Path

from .environment.atmosphere import isa
from .fmi.slave import Experiment, FtvSlave, Var
from .models.ctat import bleed_outputs, coflow_outputs
from .propulsion.cycle import ENVELOPE_H_M, ENVELOPE_V_M_S  # every engine-side slot accepts it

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
    """One variable of a slot's contract.

    ``accepts``: for an input, the interval the component must accept (its declared
    min/max must contain it); ``bounds``: for an output, the interval every value must lie
    in. ``depends_on``: for an output, the inputs it may depend on (the master orders the
    components by these; an undeclared dependency breaks the Gauss-Seidel coupling).
    """

    name: str
    causality: str
    unit: str = "1"
    type: str = "Real"
    accepts: tuple[float | None, float | None] = (None, None)
    bounds: tuple[float | None, float | None] = (None, None)
    depends_on: tuple[str, ...] | None = None
    description: str = ""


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


_R = (-1.0, 1.0)
_COFLOW = SlotContract(
    slot="coflow_map",
    description="signed secondary/primary mass-flow ratio per slot -> jet deflections and "
    "turned-jet thrust ratios (seed Fig. 11)",
    connectors=(
        Connector("ms_pitch_L", "input", accepts=_R, description="left pitch-slot ms/mp, signed"),
        Connector("ms_pitch_R", "input", accepts=_R, description="right pitch-slot ms/mp, signed"),
        Connector("ms_yaw", "input", accepts=_R, description="yaw-slot ms/mp, signed"),
        Connector(
            "alpha_T_L",
            "output",
            "rad",
            bounds=(-math.pi / 2, math.pi / 2),
            depends_on=("ms_pitch_L",),
            description="left jet pitch deflection",
        ),
        Connector(
            "alpha_T_R",
            "output",
            "rad",
            bounds=(-math.pi / 2, math.pi / 2),
            depends_on=("ms_pitch_R",),
            description="right jet pitch deflection",
        ),
        Connector(
            "beta_T",
            "output",
            "rad",
            bounds=(-math.pi / 2, math.pi / 2),
            depends_on=("ms_yaw",),
            description="common jet yaw deflection",
        ),
        Connector(
            "thrust_ratio_L",
            "output",
            bounds=(0.0, 1.0),
            depends_on=("ms_pitch_L", "ms_yaw"),
            description="left turned/unturned thrust",
        ),
        Connector(
            "thrust_ratio_R",
            "output",
            bounds=(0.0, 1.0),
            depends_on=("ms_pitch_R", "ms_yaw"),
            description="right turned/unturned thrust",
        ),
        Connector(
            "ms_total_L",
            "output",
            bounds=(0.0, None),
            depends_on=("ms_pitch_L", "ms_yaw"),
            description="left |pitch| + |yaw| ratio",
        ),
        Connector(
            "ms_total_R",
            "output",
            bounds=(0.0, None),
            depends_on=("ms_pitch_R", "ms_yaw"),
            description="right |pitch| + |yaw| ratio",
        ),
        Connector(
            "r_dead",
            "calculatedParameter",
            bounds=(0.0, 1.0),
            description="dead zone: no deflection for |ms/mp| below (the trim reads it)",
        ),
        Connector(
            "r_max",
            "calculatedParameter",
            bounds=(0.0, 1.0),
            description="ratio of the largest deflection (the trim's bound on ms)",
        ),
        Connector(
            "delta_max",
            "calculatedParameter",
            "rad",
            bounds=(0.0, math.pi / 2),
            description="largest deflection",
        ),
    ),  # fmt: skip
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

_SIDES = ("L", "R")
_BLEED_IN_ALL = ("ms_total_L", "ms_total_R", "h", "V", "spool_L", "spool_R", "mdot_p_L",
                 "mdot_p_R")  # fmt: skip


#: the secondary/primary ratio a bleed-penalty slot must accept per engine: 0.29, where
#: the engine-bleed FMU's tables end (30 % of the compressor air); the co-flow maps'
#: largest ratio per slot is 0.2224 (quadratic map), so trims stay well inside
MS_TOTAL_MAX = 0.29
#: the bleed fraction (of the compressor air) an engine slot must accept
BLEED_FRACTION_MAX = 0.3


def _bleed_side(s):
    return (f"ms_total_{s}", "h", "V", f"spool_{s}", f"mdot_p_{s}")


_BLEED = SlotContract(
    slot="bleed_penalty",
    description="what supplying the co-flow secondary air costs each engine (seed Fig. 12): "
    "secondary flow, flight condition, spool -> thrust and fuel-flow factors, supply power",
    connectors=(
        *(
            Connector(
                f"ms_total_{s}",
                "input",
                accepts=(0.0, MS_TOTAL_MAX),
                description=f"{s} secondary/primary ratio of all slots",
            )
            for s in _SIDES
        ),
        Connector("h", "input", "m", accepts=ENVELOPE_H_M, description="altitude"),
        Connector("V", "input", "m/s", accepts=ENVELOPE_V_M_S, description="flight speed"),
        *(
            Connector(
                f"spool_{s}", "input", accepts=(0.0, 1.0), description=f"{s} spool speed N/Nmax"
            )
            for s in _SIDES
        ),
        *(
            Connector(
                f"mdot_p_{s}",
                "input",
                "kg/s",
                accepts=(0.0, None),
                description=f"{s} primary mass flow, unbled",
            )
            for s in _SIDES
        ),
        *(
            Connector(
                f"thrust_factor_{s}",
                "output",
                bounds=(0.0, 1.0),
                depends_on=_bleed_side(s),
                description=f"{s} thrust / unbled thrust",
            )
            for s in _SIDES
        ),
        *(
            Connector(
                f"fuel_factor_{s}",
                "output",
                bounds=(0.0, None),
                depends_on=_bleed_side(s),
                description=f"{s} fuel flow / unbled fuel flow",
            )
            for s in _SIDES
        ),
        *(
            Connector(
                f"bleed_fraction_{s}",
                "output",
                bounds=(0.0, 1.0),
                depends_on=_bleed_side(s),
                description=f"{s} fraction of compressor air bled",
            )
            for s in _SIDES
        ),
        Connector(
            "supply_power",
            "output",
            "W",
            bounds=(0.0, None),
            depends_on=_BLEED_IN_ALL,
            description="external power the secondary-air supply needs",
        ),
    ),  # fmt: skip
    assumptions=(
        "no secondary flow costs nothing: thrust_factor = fuel_factor = 1 at ms_total = 0",
        "thrust_factor in [0, 1] and does not increase with the secondary flow",
        "the left outputs depend on the left inputs only (and h, V), the right likewise",
    ),
    shipped=("BleedPenaltyEngine", "BleedPenaltyExternal"),
    base_class="ftv.core.slots.BleedPenaltySlot",
)


def _eng_dep(s, factor):
    return (f"{factor}_{s}", "h", "V")


def _bled(s):
    """Outputs of the bled engine's cycle: its air flows and temperatures (issue 11 sec. 3:
    compressor flow = primary jet flow - fuel flow + bled flow)."""
    return (f"bleed_fraction_{s}", "h", "V")


_ENGINE = SlotContract(
    slot="engine",
    description="the two engines: throttle, bleed-penalty factors, flight condition -> "
    "thrust, primary and fuel flow, EGT, spool speed (a state)",
    connectors=(
        *(
            Connector(
                f"throttle_{s}",
                "input",
                accepts=(0.0, 1.0),
                description=f"{s} throttle (0 idle .. 1 max)",
            )
            for s in _SIDES
        ),
        *(
            Connector(
                f"thrust_factor_{s}",
                "input",
                accepts=(0.0, 1.0),
                description=f"{s} thrust factor of the bleed penalty",
            )
            for s in _SIDES
        ),
        *(
            Connector(
                f"fuel_factor_{s}",
                "input",
                accepts=(0.0, 1.5),
                description=f"{s} fuel-flow factor of the bleed penalty",
            )
            for s in _SIDES
        ),
        *(
            Connector(
                f"bleed_fraction_{s}",
                "input",
                accepts=(0.0, BLEED_FRACTION_MAX),
                description=f"{s} fraction of the compressor air bled (0: external supply)",
            )
            for s in _SIDES
        ),
        Connector("h", "input", "m", accepts=ENVELOPE_H_M, description="altitude"),
        Connector("V", "input", "m/s", accepts=ENVELOPE_V_M_S, description="flight speed"),
        *(
            Connector(
                f"mdot_c_{s}",
                "output",
                "kg/s",
                bounds=(0.0, None),
                depends_on=_bled(s),
                description=f"{s} compressor (intake) air flow",
            )
            for s in _SIDES
        ),
        *(
            Connector(
                f"mdot_bleed_{s}",
                "output",
                "kg/s",
                bounds=(0.0, None),
                depends_on=_bled(s),
                description=f"{s} air bled at the compressor exit",
            )
            for s in _SIDES
        ),
        *(
            Connector(
                f"ram_drag_{s}",
                "output",
                "N",
                bounds=(0.0, None),
                depends_on=_bled(s),
                description=f"{s} ram drag: compressor air flow x flight speed",
            )
            for s in _SIDES
        ),
        *(
            Connector(
                f"thrust_{s}",
                "output",
                "N",
                bounds=(0.0, None),
                depends_on=_eng_dep(s, "thrust_factor"),
                description=f"{s} net thrust",
            )
            for s in _SIDES
        ),
        *(
            Connector(
                f"mdot_p_{s}",
                "output",
                "kg/s",
                bounds=(0.0, None),
                depends_on=_bled(s),
                description=f"{s} primary jet mass flow of the bled engine",
            )
            for s in _SIDES
        ),
        *(
            Connector(
                f"fuel_flow_{s}",
                "output",
                "kg/s",
                bounds=(0.0, None),
                depends_on=_eng_dep(s, "fuel_factor"),
                description=f"{s} fuel flow",
            )
            for s in _SIDES
        ),
        Connector(
            "fuel_flow",
            "output",
            "kg/s",
            bounds=(0.0, None),
            depends_on=("fuel_factor_L", "fuel_factor_R", "h", "V"),
            description="fuel flow of both engines",
        ),
        *(
            Connector(
                f"EGT_{s}",
                "output",
                "K",
                bounds=(0.0, None),
                depends_on=_bled(s),
                description=f"{s} exhaust temperature",
            )
            for s in _SIDES
        ),
        *(
            Connector(
                f"spool_{s}",
                "output",
                bounds=(0.0, 1.1),
                depends_on=(),
                description=f"{s} spool speed N/Nmax (a state: no feed-through)",
            )
            for s in _SIDES
        ),
    ),  # fmt: skip
    assumptions=(
        "the spool speed is a state: no output depends on the throttle within a step",
        "thrust is proportional to the thrust factor (thrust_factor scales the unbled thrust)",
        "the steady thrust does not decrease with the throttle",
        "the trim initialises in initialization mode: outputs there are the steady values",
    ),
    shipped=("TwinEngine",),
    base_class="ftv.core.slots.EngineSlot",
)

#: every slot's contract, by slot name (the SSP component name)
CONTRACTS: dict[str, SlotContract] = {c.slot: c for c in (_COFLOW, _BLEED, _ENGINE)}


def _vars(contract: SlotContract) -> tuple[Var, ...]:
    out = []
    for c in contract.connectors:
        if c.causality == "input":
            lo, hi = c.accepts
            start = 0.0 if (lo is None or lo <= 0.0 <= (hi if hi is not None else 1.0)) else lo
            if c.name.startswith(("throttle_", "spool_")):
                start = 0.8
            if c.name.startswith(("thrust_factor_", "fuel_factor_")):
                start = 1.0
            if c.name.startswith("mdot_p_"):
                start = 0.4
            out.append(Var(c.name, "input", start=start, unit=c.unit, range=c.accepts,
                           description=c.description))  # fmt: skip
        elif c.causality == "output":
            out.append(Var(c.name, "output", unit=c.unit, depends_on=c.depends_on,
                           description=c.description))  # fmt: skip
        else:
            out.append(Var(c.name, c.causality, unit=c.unit, description=c.description))
    return tuple(out)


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
class CoflowMapSlot(FtvSlave):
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
    default_experiment = Experiment(start=0.0, stop=15.0, step=0.01)
    state_exclude = ("map",)
    variables = _vars(_COFLOW)

    def make_map(self):
        """Return the co-flow map object (a :class:`~ftv.core.propulsion.coflow.CoflowMap`)."""
        raise NotImplementedError(f"{type(self).__name__} must implement make_map()")

    def setup(self) -> None:
        self.map = self.make_map()
        self.r_dead, self.r_max, self.delta_max = (
            self.map.r_dead,
            self.map.r_max,
            self.map.delta_max,
        )

    def outputs(self, t: float) -> None:
        (self.alpha_T_L, self.alpha_T_R, self.beta_T, self.thrust_ratio_L, self.thrust_ratio_R,
         self.ms_total_L, self.ms_total_R) = coflow_outputs(
            self.map, self.ms_pitch_L, self.ms_pitch_R, self.ms_yaw)  # fmt: skip


class BleedPenaltySlot(FtvSlave):
    """Base class of a secondary-air supply / bleed penalty (slot ``bleed_penalty``).

    Implement :meth:`make_penalty` to return a :class:`ftv.core.propulsion.bleed.BleedPenalty`
    (``factors(bleed_fraction, T0_K, p0_Pa, V, spool)`` -> (thrust factor, fuel factor)
    and ``supply_power_W(ms_kg_s, T0_K, p0_Pa, V, spool)``). An ``EngineBleedPenalty``
    gets the bleed fraction from its cycle; any other supply bleeds nothing (fraction 0).
    """

    slot = "bleed_penalty"
    default_experiment = Experiment(start=0.0, stop=15.0, step=0.01)
    state_exclude = ("penalty",)
    variables = _vars(_BLEED)

    def make_penalty(self):
        """Return the penalty object (a :class:`~ftv.core.propulsion.bleed.BleedPenalty`)."""
        raise NotImplementedError(f"{type(self).__name__} must implement make_penalty()")

    def setup(self) -> None:
        self.penalty = self.make_penalty()

    def outputs(self, t: float) -> None:
        atm = isa(self.h)
        power = 0.0
        for s in _SIDES:
            tf, ff, b, pw = bleed_outputs(
                self.penalty,
                getattr(self, f"ms_total_{s}"),
                getattr(self, f"mdot_p_{s}"),
                atm.T_K,
                atm.p_Pa,
                self.V,
                getattr(self, f"spool_{s}"),
            )
            setattr(self, f"thrust_factor_{s}", tf)
            setattr(self, f"fuel_factor_{s}", ff)
            setattr(self, f"bleed_fraction_{s}", b)
            power += pw
        self.supply_power = power


class EngineSlot(FtvSlave):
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
    default_experiment = Experiment(start=0.0, stop=15.0, step=0.01)
    #: spool speed N/Nmax at throttle 0
    idle = 1.0 / 3.0
    variables = (
        *_vars(_ENGINE),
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
        "times without stepping: outputs there must be the steady (trim) values.",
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
