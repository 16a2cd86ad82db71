"""``ftv check-component FILE.fmu --slot SLOT``: does an FMU fit a slot of the system?

Two parts (:func:`check_component`):

1. **Interface**, from the modelDescription alone (no FMU code runs): FMI 2.0
   co-simulation; every connector of the slot's contract (:data:`ftv.core.slots.CONTRACTS`)
   present with its causality, type and a unit convertible to the contract's; each input's
   declared range contains the interval the system feeds it; each output depends on no
   input beyond the contract's (the master orders the components by these).
2. **Conformance run** (only if the interface fits; this loads the FMU, i.e. runs its
   code in this process): sweeps of the inputs in initialization mode and a few steps,
   checking the slot's assumptions (for a co-flow map: deflection odd in the command,
   zero inside the dead zone, monotonic in |r|, thrust ratio in [0, 1]; for a bleed
   penalty: no cost without secondary flow, thrust factor in [0, 1] and not rising with the
   flow; for an engine: no feed-through of the throttle, thrust proportional to the
   thrust factor and not falling with the throttle), that every value is finite and in its
   bounds, and, if the FMU says it can get and set its state, that a restored state
   repeats the same steps.

An FMU built for another slot is refused with the mismatch named (and the slot it looks
built for). ``--swap COMP=FILE.fmu`` runs this check before the swap (:func:`check_swaps`).
"""

from __future__ import annotations

import math
import shutil
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the slots load the physics core: imported where a check needs them
    from .core.slots import SlotContract

__all__ = ["CheckReport", "check_component", "check_swaps"]

_TOL = 1e-9
#: the slots' names for ``--help`` (the keys of :data:`ftv.core.slots.CONTRACTS`, tested), so
#: that building the command line does not load the physics core
SLOTS_HELP = "coflow_map, bleed_penalty, engine"


@dataclass
class CheckReport:
    """The result of a check: one (fits, message) line per check, ``fits`` overall."""

    fmu: str
    slot: str
    model: str = ""
    lines: list[tuple[bool, str]] = field(default_factory=list)
    ran: bool = False

    @property
    def fits(self) -> bool:
        return bool(self.lines) and all(ok for ok, _ in self.lines)

    @property
    def problems(self) -> list[str]:
        return [m for ok, m in self.lines if not ok]

    def add(self, ok: bool, msg: str) -> bool:
        self.lines.append((bool(ok), msg))
        return bool(ok)

    def format(self, only_problems: bool = False) -> str:
        out = [] if only_problems else [f"{self.fmu} ({self.model or '?'}) for slot {self.slot!r}:"]
        for ok, msg in self.lines:
            if not (only_problems and ok):
                out.append(f"  {'fits' if ok else 'DOES NOT FIT'}: {msg}")
        if not only_problems:
            verdict = "FITS" if self.fits else f"DOES NOT FIT ({len(self.problems)} problems)"
            out.append(f"{self.fmu}: {verdict} slot {self.slot!r}")
        return "\n".join(out)


# ------------------------------------------------------------------ interface
def _unit(var) -> str:
    if getattr(var, "declaredType", None) is not None and var.declaredType.unit:
        return var.declaredType.unit
    return var.unit or "1"


def _bound(x):
    try:
        return None if x is None else float(x)
    except (TypeError, ValueError):
        return None


def _interface(md, contract: SlotContract, rep: CheckReport) -> bool:
    from .units import UnitError, compatible

    byname = {v.name: v for v in md.modelVariables}
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        kind = "co-simulation" if md.coSimulation else "model exchange"
        rep.add(False, f"FMI {md.fmiVersion} {kind} FMU; the system needs FMI 2.0 co-simulation")
        return False
    rep.add(True, "FMI 2.0 co-simulation")
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    deps = {}
    for unk in md.outputs:
        d = unk.dependencies
        deps[unk.variable.name] = set(inputs) if d is None else {x.name for x in d}
    ok_all = True
    for c in contract.connectors:
        v = byname.get(c.name)
        if v is None:
            ok_all = rep.add(False, f"{c.name}: missing ({c.causality}, [{c.unit}])") and ok_all
            continue
        problems = []
        if v.causality != c.causality:
            problems.append(f"causality {v.causality}, the slot needs {c.causality}")
        if v.type != c.type:
            problems.append(f"type {v.type}, the slot needs {c.type}")
        u = _unit(v)
        try:
            same = compatible(u, c.unit)
        except UnitError:
            same = u == c.unit
        if not same:
            problems.append(f"unit [{u}] does not convert to the slot's [{c.unit}]")
        if c.causality == "input":
            lo, hi = _bound(v.min), _bound(v.max)
            alo, ahi = c.accepts
            if (alo is not None and lo is not None and lo > alo) or (
                ahi is not None and hi is not None and hi < ahi
            ):
                problems.append(
                    f"declared range [{lo}, {hi}] does not contain [{alo}, {ahi}], which the "
                    "system may feed it"
                )
        if c.causality == "output" and c.depends_on is not None:
            extra = deps.get(c.name, set(inputs)) - set(c.depends_on)
            if extra:
                problems.append(
                    f"depends on {sorted(extra)}, beyond the slot's {list(c.depends_on) or 'none'}"
                )
        if problems:
            ok_all = rep.add(False, f"{c.name}: " + "; ".join(problems)) and ok_all
        else:
            rep.add(True, f"{c.name}: {c.causality} [{u}]")
    if not ok_all:
        from .core.slots import CONTRACTS

        names = set(byname)
        score = {
            s: sum(x.name in names for x in k.connectors) / len(k.connectors)
            for s, k in CONTRACTS.items()
        }
        best = max(score, key=score.get)
        if best != contract.slot and score[best] > 0.8:
            rep.add(False, f"this FMU looks built for slot {best!r} (it has "
                    f"{100 * score[best]:.0f} % of that slot's connectors)")  # fmt: skip
    return ok_all


# ------------------------------------------------------------------ conformance run
class _Unit:
    """One FMU instance for the run (fmpy, via the master's FMUComponent)."""

    def __init__(self, path: Path, workdir: Path):
        from .master.adapter import FMUComponent

        self.comp = FMUComponent("check", path, workdir, logger=None)
        self.fmu = self.comp.fmu
        self.vr = self.comp.vr

    def call(self, what, *args, **kw):
        try:
            return getattr(self.fmu, what)(*args, **kw)
        except Exception as exc:  # noqa: BLE001 - fmpy's FMICallException
            raise RuntimeError(f"fmi2{what[0].upper()}{what[1:]}: "
                               f"{self.comp.pop_error() or exc}") from None  # fmt: skip

    def set(self, **values):
        self.call("setReal", [self.vr[k] for k in values], list(values.values()))

    def get(self, *names):
        vals = self.call("getReal", [self.vr[n] for n in names])
        return vals if len(names) > 1 else vals[0]

    def start(self):
        self.call("setupExperiment", startTime=0.0)
        self.call("enterInitializationMode")

    def close(self):
        self.comp.terminate()


def _finite_in(rep, contract, u, names, where) -> bool:
    cons = contract.by_name()
    vals = u.get(*names) if len(names) > 1 else [u.get(*names)]
    for n, v in zip(names, vals, strict=True):
        lo, hi = cons[n].bounds
        if not math.isfinite(v):
            return rep.add(False, f"{n} = {v!r} {where}: not finite")
        if (lo is not None and v < lo - _TOL) or (hi is not None and v > hi + _TOL):
            return rep.add(False, f"{n} = {v:.6g} {where}: outside the slot's [{lo}, {hi}]")
    return True


def _run_coflow(u: _Unit, rep: CheckReport, contract: SlotContract) -> None:
    u.start()
    u.set(ms_pitch_L=0.0, ms_pitch_R=0.0, ms_yaw=0.0)
    r_dead, r_max, d_max = u.get("r_dead", "r_max", "delta_max")
    if not (0.0 < r_dead < r_max <= 1.0 and 0.0 < d_max < math.pi / 2):
        rep.add(False, f"r_dead = {r_dead:.6g}, r_max = {r_max:.6g}, delta_max = {d_max:.6g} rad: "
                "need 0 < r_dead < r_max <= 1 and 0 < delta_max < pi/2")  # fmt: skip
        return
    rep.add(True, f"r_dead = {100 * r_dead:.4g} %, r_max = {100 * r_max:.4g} %, "
            f"delta_max = {math.degrees(d_max):.4g} deg")  # fmt: skip
    tr0 = u.get("thrust_ratio_L")
    rep.add(abs(tr0 - 1.0) <= 1e-9, f"thrust ratio at r = 0 is {tr0:.9g} (1 expected)")
    grid = sorted({*(r_max * k / 40 for k in range(41)), r_dead * 0.999, min(1.0, 1.2 * r_max)})
    odd = dead = mono = totals = indep = bounds = True
    prev = -1.0
    outs = [c.name for c in contract.connectors if c.causality == "output"]
    for r in grid:
        u.set(ms_pitch_L=r, ms_pitch_R=-r, ms_yaw=0.0)
        if not _finite_in(rep, contract, u, outs, f"at ms_pitch = {r:.4g}"):
            bounds = False
            break
        aL, aR, trL, trR, mL, mR = u.get("alpha_T_L", "alpha_T_R", "thrust_ratio_L",
                                         "thrust_ratio_R", "ms_total_L", "ms_total_R")  # fmt: skip
        odd &= abs(aL + aR) <= 1e-9 * max(1.0, abs(aL)) and abs(trL - trR) <= 1e-9
        if r < r_dead:
            dead &= aL == 0.0
        mono &= aL >= prev - 1e-12
        prev = aL
        totals &= abs(mL - r) <= 1e-12 and abs(mR - r) <= 1e-12
        u.set(ms_yaw=0.5 * r_max)  # the yaw slot must not move a pitch deflection
        indep &= u.get("alpha_T_L") == aL
        bY, mLy = u.get("beta_T", "ms_total_L")
        totals &= abs(mLy - (r + 0.5 * r_max)) <= 1e-12
        u.set(ms_yaw=-0.5 * r_max)
        odd &= abs(u.get("beta_T") + bY) <= 1e-9 * max(1.0, abs(bY))
    if bounds:
        rep.add(odd, "deflection odd in the command, thrust ratio even (pitch and yaw slots)")
        rep.add(dead, f"no deflection inside the dead zone |r| < {100 * r_dead:.4g} %")
        rep.add(mono, "deflection does not decrease with |r|")
        rep.add(
            abs(prev - d_max) <= 1e-6 * d_max,
            f"deflection at |r| >= r_max is {math.degrees(prev):.5g} deg = delta_max",
        )
        rep.add(totals, "ms_total = |ms_pitch| + |ms_yaw|")
        rep.add(indep, "a pitch deflection does not depend on the yaw slot")
    u.call("exitInitializationMode")
    for _ in range(3):
        u.call("doStep", currentCommunicationPoint=0.0, communicationStepSize=0.01)
    rep.add(True, "steps (stateless map)")


def _run_bleed(u: _Unit, rep: CheckReport, contract: SlotContract) -> None:
    u.start()
    outs = [c.name for c in contract.connectors if c.causality == "output"]
    zero = noninc = side = True
    ok = True
    for V in (0.0, 80.0):
        for spool in (0.85, 1.0):  # the trims' range (cruise: 0.87, 13.9 % of the flow)
            prev = 2.0
            for ms in (0.0, 0.02, 0.05, 0.1, 0.15):
                u.set(ms_total_L=ms, ms_total_R=0.0, h=0.0, V=V, spool_L=spool, spool_R=spool,
                      mdot_p_L=0.4, mdot_p_R=0.4)  # fmt: skip
                where = f"at ms_total_L = {ms:g}, V = {V:g} m/s, spool {spool:g}"
                if not _finite_in(rep, contract, u, outs, where):
                    ok = False
                    break
                tfL, ffL, tfR, ffR = u.get("thrust_factor_L", "fuel_factor_L",
                                           "thrust_factor_R", "fuel_factor_R")  # fmt: skip
                if ms == 0.0:
                    zero &= abs(tfL - 1.0) <= 1e-9 and abs(ffL - 1.0) <= 1e-9
                noninc &= tfL <= prev + 1e-12
                prev = tfL
                side &= abs(tfR - 1.0) <= 1e-9 and abs(ffR - 1.0) <= 1e-9
            if not ok:
                return
    rep.add(zero, "no secondary flow, no cost: thrust and fuel factors 1")
    rep.add(noninc, "thrust factor does not rise with the secondary flow")
    rep.add(side, "the left secondary flow does not move the right engine's factors")
    u.call("exitInitializationMode")
    u.call("doStep", currentCommunicationPoint=0.0, communicationStepSize=0.01)
    rep.add(True, "steps")


def _run_engine(u: _Unit, rep: CheckReport, contract: SlotContract) -> None:
    u.start()
    outs = [c.name for c in contract.connectors if c.causality == "output"]
    prev, mono = -1.0, True
    for thr in (0.0, 0.25, 0.5, 0.75, 1.0):
        u.set(throttle_L=thr, throttle_R=thr, thrust_factor_L=1.0, thrust_factor_R=1.0,
              fuel_factor_L=1.0, fuel_factor_R=1.0, h=0.0, V=0.0)  # fmt: skip
        if not _finite_in(rep, contract, u, outs, f"at throttle {thr:g} (initialization)"):
            return
        t = u.get("thrust_L")
        mono &= t >= prev - 1e-9
        prev = t
    rep.add(mono, f"steady thrust does not fall with the throttle (max {prev:.5g} N static)")
    u.set(throttle_L=0.7, throttle_R=0.7)
    t1 = u.get("thrust_L")
    u.set(thrust_factor_L=0.5)
    t2 = u.get("thrust_L")
    rep.add(
        abs(t2 - 0.5 * t1) <= 1e-9 * max(1.0, t1),
        f"thrust proportional to the thrust factor ({t1:.5g} N at 1, {t2:.5g} N at 0.5)",
    )
    u.set(thrust_factor_L=1.0)
    u.call("exitInitializationMode")
    s0 = u.get("spool_L")
    u.set(throttle_L=1.0)
    s1 = u.get("spool_L")
    rep.add(s1 == s0, "no feed-through: the spool speed does not jump with the throttle")
    u.call("doStep", currentCommunicationPoint=0.0, communicationStepSize=0.05)
    s2 = u.get("spool_L")
    rep.add(s2 > s0, f"the spool speeds up after a throttle step ({s0:.5g} -> {s2:.5g})")


_RUNS = {"coflow_map": _run_coflow, "bleed_penalty": _run_bleed, "engine": _run_engine}


def _state_roundtrip(u: _Unit, rep: CheckReport, contract: SlotContract) -> None:
    outs = [c.name for c in contract.connectors if c.causality == "output"]
    state = u.call("getFMUstate")
    a = []
    for k in range(3):
        u.call("doStep", currentCommunicationPoint=1.0 + 0.01 * k, communicationStepSize=0.01)
        a.append(u.get(*outs))
    u.call("setFMUstate", state)
    b = []
    for k in range(3):
        u.call("doStep", currentCommunicationPoint=1.0 + 0.01 * k, communicationStepSize=0.01)
        b.append(u.get(*outs))
    u.call("freeFMUstate", state)
    rep.add(a == b, "state save/restore: a restored state repeats the same steps")


def check_component(fmu: str | Path, slot: str, run: bool = True) -> CheckReport:
    """Check ``fmu`` against the contract of ``slot`` (module docstring); never raises on a
    misfit (the report says what does not fit), raises ValueError on a bad slot or file."""
    from fmpy import read_model_description

    from .core.slots import CONTRACTS
    from .ssp.archive import SSPArchiveError, extract_ssp

    if slot not in CONTRACTS:
        raise ValueError(f"--slot {slot!r}: choose from {', '.join(CONTRACTS)}")
    fmu = Path(fmu)
    if not fmu.is_file():
        from .master.errors import InputFileError

        raise InputFileError(f"{fmu}: no such FMU file")
    contract = CONTRACTS[slot]
    rep = CheckReport(str(fmu), slot)
    tmp = Path(tempfile.mkdtemp(prefix="ftv_check_"))
    try:
        unz = tmp / "fmu"
        try:
            extract_ssp(fmu, unz, require_ssd=False)
            md = read_model_description(str(unz / "modelDescription.xml"))
        except (SSPArchiveError, OSError, Exception) as exc:  # noqa: BLE001 - any bad file
            rep.add(False, f"not a readable FMU: {exc}")
            return rep
        rep.model = md.modelName
        if not _interface(md, contract, rep) or not run:
            return rep
        u = None
        try:
            u = _Unit(fmu, tmp / "run")
            _RUNS[slot](u, rep, contract)
            cs = md.coSimulation
            if cs.canGetAndSetFMUstate:
                _state_roundtrip(u, rep, contract)
            rep.ran = True
        except Exception as exc:  # noqa: BLE001 - the FMU failed: that is the finding
            rep.add(False, f"conformance run failed: {exc}")
        finally:
            if u is not None:
                u.close()
        return rep
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def check_swaps(swaps: dict[str, str | Path] | None) -> None:
    """Check every swap ``{component: fmu}`` whose component is a slot; raise ValueError
    naming what does not fit (other components are left to the master's connector check)."""
    if not swaps:
        return
    from .core.slots import CONTRACTS

    for comp, fmu in swaps.items():
        if comp in CONTRACTS:
            rep = check_component(fmu, comp)
            if not rep.fits:
                raise ValueError(
                    f"--swap {comp}={fmu}: the FMU does not fit slot {comp!r} "
                    f"(ftv check-component {fmu} --slot {comp}):\n" + rep.format(only_problems=True)
                )


# ------------------------------------------------------------------ command line
def register(subparsers) -> None:
    """Add ``check-component`` to the ``ftv`` command's subparsers."""
    p = subparsers.add_parser("check-component", help="does an FMU fit a slot of the system?")
    p.add_argument("fmu", metavar="FILE.fmu", help="the FMU to check (.fmu archive)")
    p.add_argument("--slot", required=True, help=SLOTS_HELP)
    p.add_argument("--no-run", action="store_true",
                   help="check the interface only (do not load the FMU's code)")  # fmt: skip
    p.set_defaults(handler=cmd_check_component)


def cmd_check_component(args) -> int:
    rep = check_component(args.fmu, args.slot, run=not args.no_run)
    print(rep.format())
    sys.stdout.flush()
    return 0 if rep.fits else 1
