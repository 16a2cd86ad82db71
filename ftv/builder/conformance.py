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
    from ..core.slots import SlotContract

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
    from ..units import UnitError, compatible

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
        from ..core.slots import CONTRACTS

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
        from ..master.adapter import FMUComponent

        self.comp = FMUComponent("check", path, workdir, logger=None)
        self.fmu = self.comp.fmu
        self.vr = self.comp.vr
        self.t = 0.0

    def call(self, what, *args, **kw):
        if what == "doStep":  # the FMU's time after it (a step starts there: FMI 2.0 4.2.4)
            self.t = kw["currentCommunicationPoint"] + kw["communicationStepSize"]
        try:
            return getattr(self.fmu, what)(*args, **kw)
        except Exception as exc:  # noqa: BLE001 - fmpy's FMICallException
            raise RuntimeError(f"fmi2{what[0].upper()}{what[1:]}: "
                               f"{self.comp.pop_error() or exc}") from None  # fmt: skip

    def set(self, **values):
        """Set Reals (and a Boolean given as a bool, through fmi2SetBoolean)."""
        flags = {k: v for k, v in values.items() if isinstance(v, bool)}
        reals = {k: v for k, v in values.items() if k not in flags}
        if flags:
            self.call("setBoolean", [self.vr[k] for k in flags], list(flags.values()))
        if reals:
            self.call("setReal", [self.vr[k] for k in reals], list(reals.values()))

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


def _deg(x: float) -> str:
    return f"{math.degrees(x):.5g} deg"


def _pct(r: float) -> str:
    return f"{100 * r:.4g} %"


class _Finding:
    """One assumption checked at many points: the first violation's message (the measured
    value, the expected one and where), or None while every point satisfies it."""

    def __init__(self) -> None:
        self.violation: str | None = None

    def fail(self, message: str) -> None:
        """The assumption fails at a point (only the first one is kept)."""
        if self.violation is None:
            self.violation = message

    def report(self, rep: CheckReport, holds: str) -> None:
        """One report line: ``holds`` (the assumption) if it held, else the violation."""
        rep.add(self.violation is None, holds if self.violation is None else self.violation)


def _run_coflow(u: _Unit, rep: CheckReport, contract: SlotContract) -> None:
    u.start()
    u.set(ms_pitch_L=0.0, ms_pitch_R=0.0, ms_yaw=0.0)
    r_dead, r_max, d_max = u.get("r_dead", "r_max", "delta_max")
    if not (0.0 < r_dead < r_max <= 1.0 and 0.0 < d_max < math.pi / 2):
        rep.add(False, f"r_dead = {r_dead:.6g}, r_max = {r_max:.6g}, delta_max = {d_max:.6g} rad: "
                "need 0 < r_dead < r_max <= 1 and 0 < delta_max < pi/2")  # fmt: skip
        return
    rep.add(True, f"r_dead = {_pct(r_dead)}, r_max = {_pct(r_max)}, delta_max = {_deg(d_max)}")
    tr0 = u.get("thrust_ratio_L")
    ok = abs(tr0 - 1.0) <= 1e-9
    rep.add(ok, f"thrust ratio at r = 0 is {tr0:.9g}" + ("" if ok else ", 1 expected (no loss)"))
    grid = sorted({*(r_max * k / 40 for k in range(41)), r_dead * 0.999, min(1.0, 1.2 * r_max)})
    odd, dead, mono, sat, totals, indep = (_Finding() for _ in range(6))
    prev = None  # (|r|, deflection) of the previous grid point
    outs = [c.name for c in contract.connectors if c.causality == "output"]
    y = 0.5 * r_max  # the yaw command of the yaw checks
    for r in grid:
        u.set(ms_pitch_L=r, ms_pitch_R=-r, ms_yaw=0.0)
        if not _finite_in(rep, contract, u, outs, f"at ms_pitch = {r:.4g}"):
            return
        aL, aR, trL, trR, mL, mR = u.get("alpha_T_L", "alpha_T_R", "thrust_ratio_L",
                                         "thrust_ratio_R", "ms_total_L", "ms_total_R")  # fmt: skip
        at = f"ms_pitch_L = +{_pct(r)} and ms_pitch_R = -{_pct(r)}"
        if abs(aL + aR) > 1e-9 * max(1.0, abs(aL)):
            odd.fail(
                f"alpha_T_R = {_deg(aR)} where alpha_T_L = {_deg(aL)} at {at}: the slot "
                f"needs a deflection odd in the command ({_deg(-aL)} expected)"
            )
        if abs(trL - trR) > 1e-9:
            odd.fail(
                f"thrust_ratio_R = {trR:.9g} where thrust_ratio_L = {trL:.9g} at {at}: "
                "the slot needs a thrust ratio even in the command (and a deflection odd "
                "in the command)"
            )
        if r < r_dead and aL != 0.0:
            dead.fail(
                f"deflection {_deg(aL)} at |r| = {_pct(r)}, inside the dead zone |r| < "
                f"{_pct(r_dead)} (0 expected)"
            )
        if prev is not None and aL < prev[1] - 1e-12:
            mono.fail(
                f"deflection decreases with |r|: {_deg(prev[1])} at |r| = {_pct(prev[0])} "
                f"> {_deg(aL)} at |r| = {_pct(r)} (a co-flow map's deflection must not "
                "decrease as the secondary flow grows)"
            )
        prev = (r, aL)
        if r >= r_max and abs(aL - d_max) > 1e-6 * d_max:
            sat.fail(
                f"deflection {_deg(aL)} at |r| = {_pct(r)} (>= r_max = {_pct(r_max)}), "
                f"delta_max = {_deg(d_max)} expected (the map saturates at its largest "
                "deflection from r_max on)"
            )
        if abs(mL - r) > 1e-12 or abs(mR - r) > 1e-12:
            totals.fail(
                f"ms_total_L = {mL:.9g}, ms_total_R = {mR:.9g} at {at} and ms_yaw = "
                f"0: {r:.9g} expected (ms_total = |ms_pitch| + |ms_yaw|)"
            )
        u.set(ms_yaw=y)  # the yaw slot must not move a pitch deflection
        aLy = u.get("alpha_T_L")
        if aLy != aL:
            indep.fail(
                f"alpha_T_L = {_deg(aLy)} at ms_yaw = {_pct(y)} but {_deg(aL)} at "
                f"ms_yaw = 0 (ms_pitch_L = {_pct(r)}): the same deflection expected (a "
                "pitch deflection must not depend on the yaw slot)"
            )
        bY, mLy = u.get("beta_T", "ms_total_L")
        if abs(mLy - (r + y)) > 1e-12:
            totals.fail(
                f"ms_total_L = {mLy:.9g} at ms_pitch_L = {_pct(r)} and ms_yaw = "
                f"{_pct(y)}: {r + y:.9g} expected (ms_total = |ms_pitch| + |ms_yaw|)"
            )
        u.set(ms_yaw=-y)
        bYm = u.get("beta_T")
        if abs(bYm + bY) > 1e-9 * max(1.0, abs(bY)):
            odd.fail(
                f"beta_T = {_deg(bYm)} at ms_yaw = -{_pct(y)} where beta_T = {_deg(bY)} "
                f"at ms_yaw = +{_pct(y)}: the slot needs a deflection odd in the command "
                f"({_deg(-bY)} expected)"
            )
    odd.report(rep, "deflection odd in the command, thrust ratio even (pitch and yaw slots)")
    dead.report(rep, f"no deflection inside the dead zone |r| < {_pct(r_dead)}")
    mono.report(rep, "deflection does not decrease with |r|")
    sat.report(rep, f"deflection at |r| >= r_max is delta_max = {_deg(d_max)}")
    totals.report(rep, "ms_total = |ms_pitch| + |ms_yaw|")
    indep.report(rep, "a pitch deflection does not depend on the yaw slot")
    u.call("exitInitializationMode")
    for _ in range(3):
        u.call("doStep", currentCommunicationPoint=u.t, communicationStepSize=0.01)
    rep.add(True, "steps (stateless map)")


def _run_bleed(u: _Unit, rep: CheckReport, contract: SlotContract) -> None:
    u.start()
    outs = [c.name for c in contract.connectors if c.causality == "output"]
    zero, noninc, side = _Finding(), _Finding(), _Finding()
    for V in (0.0, 80.0):
        for spool in (0.85, 1.0):  # the trims' range (cruise: 0.87, 13.9 % of the flow)
            prev = None  # (ms_total_L, thrust_factor_L) of the previous flow
            for ms in (0.0, 0.02, 0.05, 0.1, 0.15):
                u.set(ms_total_L=ms, ms_total_R=0.0, h=0.0, V=V, spool_L=spool, spool_R=spool,
                      mdot_p_L=0.4, mdot_p_R=0.4)  # fmt: skip
                where = f"at ms_total_L = {ms:g}, V = {V:g} m/s, spool {spool:g}"
                if not _finite_in(rep, contract, u, outs, where):
                    return
                tfL, ffL, tfR, ffR = u.get("thrust_factor_L", "fuel_factor_L",
                                           "thrust_factor_R", "fuel_factor_R")  # fmt: skip
                if ms == 0.0 and (abs(tfL - 1.0) > 1e-9 or abs(ffL - 1.0) > 1e-9):
                    zero.fail(
                        f"thrust_factor_L = {tfL:.9g}, fuel_factor_L = {ffL:.9g} {where}: "
                        "1 and 1 expected (no secondary flow, no cost)"
                    )
                if prev is not None and tfL > prev[1] + 1e-12:
                    noninc.fail(
                        f"thrust factor rises with the secondary flow: {prev[1]:.9g} at "
                        f"ms_total_L = {prev[0]:g} < {tfL:.9g} {where} (taking air "
                        "must not add thrust)"
                    )
                prev = (ms, tfL)
                if abs(tfR - 1.0) > 1e-9 or abs(ffR - 1.0) > 1e-9:
                    side.fail(
                        f"thrust_factor_R = {tfR:.9g}, fuel_factor_R = {ffR:.9g} with "
                        f"ms_total_R = 0 {where}: 1 and 1 expected (the left secondary "
                        "flow must not move the right engine's factors)"
                    )
    zero.report(rep, "no secondary flow, no cost: thrust and fuel factors 1")
    noninc.report(rep, "thrust factor does not rise with the secondary flow")
    side.report(rep, "the left secondary flow does not move the right engine's factors")
    u.call("exitInitializationMode")
    u.call("doStep", currentCommunicationPoint=0.0, communicationStepSize=0.01)
    rep.add(True, "steps")


def _run_engine(u: _Unit, rep: CheckReport, contract: SlotContract) -> None:
    u.start()
    if "start_steady" in u.vr:  # TwinEngine starts at given spools unless told (the trim
        u.set(start_steady=True)  # sets it, ftv.trim.system_plant): the steady values here
    outs = [c.name for c in contract.connectors if c.causality == "output"]
    mono, prev = _Finding(), None
    for thr in (0.0, 0.25, 0.5, 0.75, 1.0):
        u.set(throttle_L=thr, throttle_R=thr, thrust_factor_L=1.0, thrust_factor_R=1.0,
              fuel_factor_L=1.0, fuel_factor_R=1.0, h=0.0, V=0.0)  # fmt: skip
        if not _finite_in(rep, contract, u, outs, f"at throttle {thr:g} (initialization)"):
            return
        t = u.get("thrust_L")
        if prev is not None and t < prev[1] - 1e-9:
            mono.fail(
                f"steady thrust falls with the throttle: {prev[1]:.6g} N at throttle "
                f"{prev[0]:g} > {t:.6g} N at throttle {thr:g} (static, sea level); it "
                "must not fall"
            )
        prev = (thr, t)
    mono.report(rep, f"steady thrust does not fall with the throttle (max {prev[1]:.5g} N static)")
    u.set(throttle_L=0.7, throttle_R=0.7)
    t1 = u.get("thrust_L")
    u.set(thrust_factor_L=0.5)
    t2 = u.get("thrust_L")
    if abs(t2 - 0.5 * t1) <= 1e-9 * max(1.0, t1):
        rep.add(
            True, f"thrust proportional to the thrust factor ({t1:.5g} N at 1, {t2:.5g} N at 0.5)"
        )
    else:
        rep.add(
            False,
            f"thrust_L = {t2:.6g} N at thrust factor 0.5 (throttle 0.7): "
            f"{0.5 * t1:.6g} N expected, half the {t1:.6g} N at factor 1 (thrust "
            "proportional to the thrust factor)",
        )
    u.set(thrust_factor_L=1.0)
    u.call("exitInitializationMode")
    s0 = u.get("spool_L")
    u.set(throttle_L=1.0)
    s1 = u.get("spool_L")
    if s1 == s0:
        rep.add(True, "no feed-through: the spool speed does not jump with the throttle")
    else:
        rep.add(
            False,
            f"spool_L jumps from {s0:.9g} to {s1:.9g} when throttle_L is set from "
            "0.7 to 1, before any step: no change expected (the spool speed is a state; "
            "no feed-through of the throttle)",
        )
    u.call("doStep", currentCommunicationPoint=0.0, communicationStepSize=0.05)
    s2 = u.get("spool_L")
    if s2 > s0:
        rep.add(True, f"the spool speeds up after a throttle step ({s0:.5g} -> {s2:.5g})")
    else:
        rep.add(
            False,
            f"spool_L = {s2:.9g} after a 0.05 s step at throttle 1, from {s0:.9g} "
            "at throttle 0.7: a faster spool expected",
        )


_RUNS = {"coflow_map": _run_coflow, "bleed_penalty": _run_bleed, "engine": _run_engine}


def _state_roundtrip(u: _Unit, rep: CheckReport, contract: SlotContract) -> None:
    outs = [c.name for c in contract.connectors if c.causality == "output"]
    state, t0 = u.call("getFMUstate"), u.t
    a = []
    for k in range(3):
        u.call("doStep", currentCommunicationPoint=t0 + 0.01 * k, communicationStepSize=0.01)
        a.append(u.get(*outs))
    u.call("setFMUstate", state)
    b = []
    for k in range(3):
        u.call("doStep", currentCommunicationPoint=t0 + 0.01 * k, communicationStepSize=0.01)
        b.append(u.get(*outs))
    u.call("freeFMUstate", state)
    diff = next(((k, n, x, y) for k, (ra, rb) in enumerate(zip(a, b, strict=True))
                 for n, x, y in zip(outs, ra, rb, strict=True) if x != y), None)  # fmt: skip
    if diff is None:
        rep.add(True, "state save/restore: a restored state repeats the same steps")
    else:
        k, n, x, y = diff
        rep.add(False, f"state save/restore: {n} = {y!r} after step {k + 1} from the "
                f"restored state, {x!r} from the saved one (the same value expected)")  # fmt: skip


def check_component(fmu: str | Path, slot: str, run: bool = True) -> CheckReport:
    """Check ``fmu`` against the contract of ``slot`` (module docstring); never raises on a
    misfit (the report says what does not fit), raises ValueError on a bad slot or file."""
    from fmpy import read_model_description

    from ..core.slots import CONTRACTS
    from ..ssp.archive import SSPArchiveError, extract_ssp
    from ..ssp.xmlsafe import DTDError, parse_without_dtd

    if slot not in CONTRACTS:
        raise ValueError(f"--slot {slot!r}: choose from {', '.join(CONTRACTS)}")
    fmu = Path(fmu)
    if not fmu.is_file():
        from ..master.errors import InputFileError

        raise InputFileError(f"{fmu}: no such FMU file")
    contract = CONTRACTS[slot]
    rep = CheckReport(str(fmu), slot)
    tmp = Path(tempfile.mkdtemp(prefix="ftv_check_"))
    try:
        unz = tmp / "fmu"
        try:
            extract_ssp(fmu, unz, require_ssd=False)
            # the master's reader first: a DTD anywhere is refused (FMI 2.0 uses none; an
            # internal entity would put the author's text where the values are read)
            parse_without_dtd(unz / "modelDescription.xml")
            md = read_model_description(str(unz / "modelDescription.xml"))
        except DTDError as exc:
            rep.add(False, f"modelDescription.xml declares a DTD ({exc.dtd}), which FMI 2.0 "
                    "does not use; the master refuses this FMU (remove the DOCTYPE)")  # fmt: skip
            return rep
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


def check_swaps(swaps: dict[str, str | Path] | None, label: str = "--swap {comp}={fmu}") -> None:
    """Check every swap ``{component: fmu}`` whose component is a slot; raise ValueError
    naming what does not fit (other components are left to the master's connector check).
    ``label``: how a message names one swap (``comp`` and ``fmu`` filled in; default the
    command line's ``--swap COMP=FILE``)."""
    if not swaps:
        return
    from ..core.slots import CONTRACTS
    from ..master.errors import InputFileError

    for comp, fmu in swaps.items():
        if comp in CONTRACTS:
            what = label.format(comp=comp, fmu=str(fmu))
            if not Path(fmu).is_file():
                raise InputFileError(f"{what}: no such FMU file")
            rep = check_component(fmu, comp)
            if not rep.fits:
                raise ValueError(
                    f"{what}: the FMU does not fit slot {comp!r} "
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
