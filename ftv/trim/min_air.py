"""Minimum-air trims (issue 28): of the trims of a phase, the one that takes the least
secondary air - what sizes the air supply - with the co-flow map's dead zone explicit.

A plain trim (:mod:`ftv.trim.phases`) poses a square problem with symmetric controls and
returns the root the solver meets. The minimum-air trim poses the same phase with the
controls it leaves redundant as decision variables (``FORMS``): each engine's throttle
(differential throttle), each slot's command (left and right pitch slots, the yaw slot)
and the sideslip, with the lateral residuals that split controls need::

    minimise    m_s = mdot_s_L + mdot_s_R        (kg/s, both nozzles' secondary flow)
    subject to  residuals(z) = 0                 (the phase's, ``MinAirForm.residuals``)
                lo <= z <= hi                    (throttle range, r_max, alpha range, stall)
                each slot: r = 0 (off) or r_dead <= |r| <= r_max (on)

The last line is the dead zone (seed Fig. 11: no deflection for |r| < r_dead): a slot on
takes at least r_dead of its engine's primary flow, so the feasible set is disjoint. It is
handled by enumeration, not smoothed: each slot off, on with r > 0 or on with r < 0, 3**3
= 27 combinations; each is a smooth problem in the solver's dead-zone-free coordinate s
(``r = sign(s) (r_dead + |s|)``) with s of the combination's sign (s = 0: the slot at its
dead-zone minimum, reported as an active constraint) and the slots off held at zero flow.

Per combination, with ``dof`` = unknowns - residuals:

- ``dof <= 0``: the combination has isolated trims at most; Gauss-Newton
  (``TrimSolver.solve_least_squares``) from the plain trim finds one (verified from
  scratch) or reports the least residual it reached (a local method: "no trim found");
- ``dof > 0``: a start on the constraint set (the square trim with the redundant
  unknowns, ``HELD``, held at a start value), SLSQP (``scipy.optimize.minimize``) on the
  whole problem from there, and the answer polished: the square trim with the redundant
  unknowns held at SLSQP's values, solved to the trim tolerance and verified. Of the start
  and the polished trim (both trims) the one with less air is the combination's.

Every Gauss-Newton solve of a combination runs in stages of ``STAGE_ITERATIONS`` and
stops when a stage lowers the largest residual by less than ``1 / STALL_RATIO``: most
combinations cannot trim (a slot of the wrong sign pinned at its dead-zone edge) and
would spend all ``COMBINATION_ITERATIONS`` creeping along that bound. On the report's 39
sizing points this cut the plant evaluations 252296 -> 49844 with the same combination
and air at every point (bench/bench_min_air.py; tests/test_min_air.py compares with the
solve without the stop). A lower bound on a combination's air (its slots on at their
dead-zone minimum flow) does not prune: at 288 km/h it is 0.0094 kg/s for all three
slots on against the answer's 0.0778 kg/s.

The answer is the feasible combination with the least air (ties: the first in
``COMBINATIONS``' order); every combination is reported, with why it did not trim.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from .plant import PlantError
from .solver import TrimResult, TrimSolver, TrimSpec

#: the objectives ``--minimize`` accepts
OBJECTIVES = ("secondary-air",)
SLOTS = ("ms_pitch_L", "ms_pitch_R", "ms_yaw")
SLOT_LABELS = {"ms_pitch_L": "left pitch slot", "ms_pitch_R": "right pitch slot",
               "ms_yaw": "yaw slot"}  # fmt: skip
#: a slot's state in a combination: its command's sign (0: off, zero flow)
STATES = {"off": 0, "on-": -1, "on+": 1}
#: every combination of slot states, in the order ties are broken (the plain trims' signs
#: first: nose-up pitch slots, yaw off)
COMBINATIONS = tuple(
    dict(zip(SLOTS, c, strict=True))
    for c in itertools.product(("on-", "on+", "off"), ("on-", "on+", "off"), ("off", "on-", "on+"))
)
#: the unknowns held when a combination has more unknowns than residuals, in this order
#: (the start of the optimisation and the polish of its answer solve the square rest)
HELD = ("ms_yaw", "throttle_R", "ms_pitch_R")
#: Gauss-Newton iterations per combination solve: a feasible combination converges from
#: the plain trim in a few; one that cannot trim would spend every iteration it is given
COMBINATION_ITERATIONS = 15
#: the Gauss-Newton of a combination runs in stages of this many iterations ...
STAGE_ITERATIONS = 3
#: ... and goes on to the next stage only while a stage lowers the largest residual to at
#: most this fraction of its value at the stage's start: a stall (a slot pinned at its
#: dead-zone edge, a residual with a non-zero minimum) ends the solve. The trims that
#: converge fall by 1e2 to 1e4 per three iterations (cruise 288 km/h with the yaw slot
#: on: 1.1e-2 -> 1.5e-5); those that do not, by 1.0 to 0.4 (bench/bench_min_air.py)
STALL_RATIO = 0.1
#: a slot on at its dead-zone minimum: the smallest positive dead-zone-free coordinate
S_MIN = 1e-12
#: the start value of a held slot that the plain trim has off or of the other sign
S_START = 1e-3


class MinAirError(ValueError):
    """A minimum-air trim asked of what cannot give one (unknown objective, a phase in
    which no control is redundant)."""


@dataclass(frozen=True)
class MinAirForm:
    """A phase's minimum-air problem: flight-condition unknowns, throttle unknowns
    (both engines), residuals, and what is redundant (words for the report)."""

    conditions: tuple[str, ...]
    throttles: tuple[str, ...]
    residuals: tuple[str, ...]
    redundant: str


_LATERAL = ("du", "dv", "dw", "dp", "dq", "dr")
_WINGS_LEVEL = MinAirForm(
    ("alpha", "beta"),
    ("throttle_L", "throttle_R"),
    _LATERAL,
    "differential throttle, each slot's on/off state and flow, sideslip (wings level: "
    "the lateral residuals dv, dp, dr join du, dw, dq)",
)
FORMS = {
    "cruise": _WINGS_LEVEL,
    "transition": _WINGS_LEVEL,
    "turn": MinAirForm(
        ("alpha", "beta", "chi_dot"),
        ("throttle_L", "throttle_R"),
        (*_LATERAL, "fy_wind"),
        "differential throttle, each slot's on/off state and flow (the sideslip is set by "
        "the coordination, fy_wind = 0)",
    ),
}
#: phases in which no control is redundant: why
NOT_REDUNDANT = {
    "pullup": "the pull-up holds both throttles at the cruise trim's (a phase input), so "
    "neither collective nor differential throttle is free; its unknowns (alpha, sideslip, "
    "the two pitch slots, the yaw slot) are as many as its residuals (alpha_dot, dq, dv, "
    "dp, dr): no continuous freedom is left to spend on less air",
    "custom": "a custom trim poses its own free variables and residuals: nothing is "
    "declared redundant in it; trim one of the seed's phases (cruise, transition, turn)",
}


def check_objective(objective: str, phase: str) -> None:
    """Refuse (``MinAirError``) an unknown objective or a phase with nothing redundant.
    The message starts with the objective (``fuel: unknown objective; ...``): the caller
    puts its option's name before it (``--minimize fuel: ...``, ``[run] minimize: ...``)."""
    if objective not in OBJECTIVES:
        known = " / ".join(OBJECTIVES)
        the = "the objective is" if len(OBJECTIVES) == 1 else "the objectives are"
        raise MinAirError(f"{objective}: unknown objective; {the} {known}")
    if phase in NOT_REDUNDANT:
        raise MinAirError(
            f"{objective}: nothing is redundant in the {phase} trim: {NOT_REDUNDANT[phase]}"
        )
    if phase not in FORMS:
        raise MinAirError(f"{objective}: phase {phase!r} has no minimum-air form")


def label(combo: dict[str, str]) -> str:
    """``pitch L on-, pitch R on-, yaw off``: a combination in words."""
    return ", ".join(f"{n.removeprefix('ms_').replace('_', ' ')} {combo[n]}" for n in SLOTS)


@dataclass
class Combination:
    """One combination of slot states and what it gave."""

    slots: dict[str, str]
    dof: int
    feasible: bool = False
    #: total secondary mass flow (kg/s) of its trim (None: no trim)
    air_kg_s: float | None = None
    note: str = ""
    result: TrimResult | None = None
    evaluations: int = 0


@dataclass
class MinAirResult:
    """The minimum-air trim: the best combination's trim, the plain trim it is compared
    with, every combination, and the active constraints of the answer."""

    phase: str
    result: TrimResult
    plain: TrimResult | None
    combinations: list[Combination]
    chosen: Combination | None
    active: list[str] = field(default_factory=list)
    redundant: str = ""
    wall_s: float = 0.0


# ----------------------------------------------------------------------- the problem
def _air(res: TrimResult) -> float:
    o = res.outputs
    return o.get("mdot_s_L_kg_s", math.nan) + o.get("mdot_s_R_kg_s", math.nan)


def _spec(plain: TrimSpec, form: MinAirForm, combo: dict[str, str], start: dict) -> TrimSpec:
    """The combination's trim problem: the form's unknowns and the slots on (of their
    sign, ``z_bounds``), the slots off held at zero flow; ``start``: physical values."""
    on = [n for n in SLOTS if STATES[combo[n]]]
    free = [*form.conditions, *form.throttles, *on]
    controls = {n: 0.0 for n in SLOTS if n not in on}
    controls.update({k: v for k, v in plain.controls.items() if k not in free})
    guess, zb = {}, {}
    for n in free:
        v = start.get(n, 0.0)
        if n in on:
            sg = STATES[combo[n]]
            guess[n] = v if v * sg > 0.0 else sg * 0.05  # (the plain's, or 5 % of its sign)
            zb[n] = (S_MIN, math.inf) if sg > 0 else (-math.inf, -S_MIN)
        else:
            guess[n] = v
    return TrimSpec(plain.phase, plain.condition, controls, free, list(form.residuals), guess, zb)


def _values(res: TrimResult) -> dict[str, float]:
    """The physical values of every unknown of a result (conditions and controls)."""
    fc = res.condition
    return {**res.controls, "alpha": fc.alpha, "beta": fc.beta, "chi_dot": fc.chi_dot}


def _held(spec: TrimSpec, dof: int) -> list[str]:
    held = [n for n in HELD if n in spec.free][:dof]
    if len(held) < dof:
        raise MinAirError(f"{spec.phase}: {dof} redundant unknowns but only {held} to hold")
    return held


def _square(spec: TrimSpec, held: dict[str, float], guess: dict[str, float]) -> TrimSpec:
    """``spec`` with the ``held`` unknowns fixed at physical values: a square trim."""
    controls = {**spec.controls, **held}
    free = [n for n in spec.free if n not in held]
    return replace(spec, controls=controls, free=free, guess={**spec.guess, **guess})


class _Problem:
    """The smooth problem of one combination for SLSQP: scaled unknowns y = z / scale,
    objective m_s / m_s0, constraints residuals / (their row norms at the start); one
    plant evaluation per point gives both (cached), forward differences (backward where
    the forward point is refused or out of bounds)."""

    #: the objective and constraints given at a point a component refuses: far worse than
    #: any trim, so that SLSQP's line search steps back
    REFUSED = 1e3

    def __init__(self, solver: TrimSolver, spec: TrimSpec, z0, lo, hi):
        self.solver, self.spec = solver, spec
        self.scale = np.maximum(np.abs(np.asarray(z0, dtype=float)), 1e-2)
        self.lo, self.hi = lo / self.scale, hi / self.scale
        #: per point, the plant's (m_s, residuals) unscaled: the scales are set from the
        #: start point and its derivatives, which the solve then reuses (one evaluation each)
        self._cache: dict[bytes, tuple[float, np.ndarray]] = {}
        self._jac: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self.f0, self.r0 = 1.0, np.ones(len(spec.residuals))
        y0 = np.asarray(z0, dtype=float) / self.scale
        f0, _ = self.point(y0)
        self.f0 = f0
        _, J = self.derivatives(y0)  # (residuals unscaled: r0 is still 1)
        self.r0 = np.maximum(np.linalg.norm(J, axis=1), 1e-12)
        self._jac.clear()

    def point(self, y) -> tuple[float, np.ndarray]:
        key = np.asarray(y, dtype=float).tobytes()
        if key not in self._cache:
            try:
                r = self.solver.residuals_at(self.spec, np.asarray(y) * self.scale)[0]
                f = self.solver.plant.secondary_flow_kg_s()
                self._cache[key] = (f, np.array(r, dtype=float))
            except PlantError:
                return self.REFUSED, np.full(len(self.r0), self.REFUSED)
        f, r = self._cache[key]
        return f / self.f0, r / self.r0

    def derivatives(self, y) -> tuple[np.ndarray, np.ndarray]:
        y = np.asarray(y, dtype=float)
        key = y.tobytes()
        if key in self._jac:
            return self._jac[key]
        f0, c0 = self.point(y)
        g, J = np.empty(len(y)), np.empty((len(c0), len(y)))
        for j in range(len(y)):
            h = 1e-7 * max(1.0, abs(y[j]))
            for step in (h, -h):
                yp = y.copy()
                yp[j] += step
                if not self.lo[j] <= yp[j] <= self.hi[j]:
                    continue
                f, c = self.point(yp)
                if f != self.REFUSED:
                    break
            g[j], J[:, j] = (f - f0) / step, (c - c0) / step
        self._jac[key] = (g, J)
        return g, J

    def solve(self, y0, maxiter: int = 60):
        from scipy.optimize import minimize  # (imported when used: the CLI starts faster)

        bounds = list(zip(self.lo, self.hi, strict=True))
        cons = [{"type": "eq", "fun": lambda y: self.point(y)[1],
                 "jac": lambda y: self.derivatives(y)[1]}]  # fmt: skip
        return minimize(
            lambda y: self.point(y)[0],
            y0,
            jac=lambda y: self.derivatives(y)[0],
            method="SLSQP",
            bounds=bounds,
            constraints=cons,
            options={"maxiter": maxiter, "ftol": 1e-12},
        )


def _fail_note(res: TrimResult, what: str) -> str:
    return f"{what}: {res.limiting}: {res.message}" if res.message else f"{what}: {res.limiting}"


def _least_squares(solver: TrimSolver, spec: TrimSpec) -> TrimResult:
    """``solver.solve_least_squares(spec)`` in stages of ``STAGE_ITERATIONS`` (each warm-
    started from the last's point and Jacobian), at most ``solver.max_iter`` iterations in
    all, stopped when a stage does not lower the largest residual to ``STALL_RATIO`` of
    its start (the result's message then says so)."""
    budget = solver.max_iter
    z0 = [solver._z_from_value(spec, n, spec.guess.get(n, 0.0)) for n in spec.free]
    lo, hi = solver.bounds(spec)
    try:
        start = float(np.max(np.abs(solver.residuals_at(spec, np.clip(z0, lo, hi))[0])))
    except PlantError:
        start = math.inf
    used, res = 0, None
    try:
        while used < budget:
            solver.max_iter = min(STAGE_ITERATIONS, budget - used)
            res = solver.solve_least_squares(spec, res)
            used += max(res.iterations, 1)
            if res.feasible or not res.max_residual <= STALL_RATIO * start:
                break
            start = res.max_residual
    finally:
        solver.max_iter = budget
    if not res.feasible and used < budget and math.isfinite(res.max_residual):
        res.message += (
            f" (stopped after {used} Gauss-Newton iterations: the largest residual fell "
            f"by less than a factor {1 / STALL_RATIO:g} in the last {STAGE_ITERATIONS})"
        )
    return res


def _solve_combination(solver: TrimSolver, spec: TrimSpec, combo: dict[str, str]) -> Combination:
    """One combination's trim: isolated (``dof <= 0``) or optimised (``dof > 0``)."""
    dof = len(spec.free) - len(spec.residuals)
    c = Combination(combo, dof)
    n0 = solver.plant.evaluations
    if dof <= 0:
        res = _least_squares(solver, spec)
        c.evaluations = solver.plant.evaluations - n0
        if not res.feasible:
            c.note = _fail_note(
                res,
                f"no trim found (Gauss-Newton from the plain trim, at most {solver.max_iter} "
                "iterations)",
            )
            return c
        c.feasible, c.air_kg_s, c.result = True, _air(res), res
        c.note = "isolated trim (as many unknowns as residuals, or fewer)"
        return c
    held = _held(spec, dof)
    hold = {}
    for n in held:
        v = spec.guess[n]
        if n in SLOTS:  # a slot the plain trim has off, or of the other sign: just on
            sg = 1.0 if spec.z_bounds[n][0] > 0 else -1.0
            v = (
                v
                if v * sg > solver.plant.dead_zone(n)
                else sg * (solver.plant.dead_zone(n) + S_START)
            )
        hold[n] = v
    start = _least_squares(solver, _square(spec, hold, {}))
    if not start.feasible:
        c.evaluations = solver.plant.evaluations - n0
        c.note = _fail_note(start, f"no trim found with {_held_text(hold)}")
        return c
    best, how = start, f"the start trim ({_held_text(hold)}): SLSQP found no less air"
    opt, polished = _optimise(solver, spec, start, held)
    if polished is not None and polished.feasible and _air(polished) < _air(best):
        best, how = polished, f"SLSQP ({opt.nit} iterations: {opt.message}), polished"
    elif polished is None or not polished.feasible:
        how += f" (SLSQP: {opt.message if opt is not None else 'refused'}; its point did not trim)"
    c.evaluations = solver.plant.evaluations - n0
    c.feasible, c.air_kg_s, c.result, c.note = True, _air(best), best, how
    return c


def _held_text(hold: dict[str, float]) -> str:
    return ", ".join(f"{n} held at {v:.6g}" for n, v in hold.items())


def _optimise(solver: TrimSolver, spec: TrimSpec, start: TrimResult, held: list[str]):
    """SLSQP from a start trim over every unknown of ``spec``, then the square trim with
    ``held`` at SLSQP's values: (scipy's OptimizeResult or None, the polished trim)."""
    vals = _values(start)
    z0 = np.array([solver._z_from_value(spec, n, vals[n]) for n in spec.free])
    lo, hi = solver.bounds(spec)
    z0 = np.clip(z0, lo, hi)
    try:
        prob = _Problem(solver, spec, z0, lo, hi)
        opt = prob.solve(z0 / prob.scale)
        r, fc, controls = solver.residuals_at(spec, opt.x * prob.scale)
    except PlantError:
        return None, None
    point = {**controls, "alpha": fc.alpha, "beta": fc.beta, "chi_dot": fc.chi_dot}
    hold = {n: point[n] for n in held}
    guess = {n: point[n] for n in spec.free if n not in held}
    return opt, _least_squares(solver, _square(spec, hold, guess))


# ----------------------------------------------------------------------- the answer
def minimize_air(
    solver: TrimSolver, spec: TrimSpec, plain: TrimResult | None, objective: str = "secondary-air"
) -> MinAirResult:
    """The minimum-air trim of the phase posed by ``spec`` (a registered phase's plain
    trim problem) on ``solver``'s plant; ``plain``: that problem's trim (the start and
    the comparison; None or infeasible: the phase's first guess starts every
    combination). Every combination of ``COMBINATIONS`` is solved; the answer is the
    feasible one with the least air. No combination trims: ``result`` is infeasible and
    its message lists why each did not."""
    check_objective(objective, spec.phase)
    t0 = time.perf_counter()
    form = FORMS[spec.phase]
    start = dict(spec.guess)
    for a, b in (("throttle", "throttle_L"), ("throttle", "throttle_R"),
                 ("ms_pitch", "ms_pitch_L"), ("ms_pitch", "ms_pitch_R")):  # fmt: skip
        if a in start and b not in start:
            start[b] = start[a]
    if plain is not None and plain.feasible:
        start.update(_values(plain))
    combos = [_solve_combination(solver, _spec(spec, form, c, start), c) for c in COMBINATIONS]
    ok = [c for c in combos if c.feasible]
    if not ok:
        why = "; ".join(f"[{label(c.slots)}] {c.note}" for c in combos)
        res = replace(plain) if plain is not None else None
        if res is None:
            raise MinAirError(f"{spec.phase}: no combination of slot states trims: {why}")
        res.limiting = "minimum-air: no combination trims"
        res.message = f"no combination of slot states ({len(combos)} tried) trims: {why}"
        if res.feasible:  # (its numbers are the plain trim's, not a minimum's: left out)
            res.outputs, res.xdot = {}, [math.nan] * len(res.xdot)
            res.message = (
                "the plain trim trims but no combination's local solve from it did (a "
                f"defect of the minimum-air search: report it); {res.message}"
            )
        res.feasible = res.converged = res.verified = False
        return MinAirResult(spec.phase, res, plain, combos, None, [], form.redundant,
                            time.perf_counter() - t0)  # fmt: skip
    best = min(ok, key=lambda c: c.air_kg_s)
    res = replace(best.result, phase=spec.phase)
    active = active_constraints(solver, _spec(spec, form, best.slots, start), res)
    return MinAirResult(spec.phase, res, plain, combos, best, active, form.redundant,
                        time.perf_counter() - t0)  # fmt: skip


def active_constraints(solver: TrimSolver, spec: TrimSpec, res: TrimResult) -> list[str]:
    """The inequality constraints the trim ``res`` of the combination ``spec`` meets with
    equality: slots off (zero flow), slots at their dead-zone minimum or at r_max,
    throttles and alpha at a limit (the equality constraints, residuals = 0, always are)."""
    plant = solver.plant
    lim = plant.limits()
    vals = _values(res)
    out = []
    for n in SLOTS:
        r, r0 = vals[n], plant.dead_zone(n)
        if n not in spec.free:
            out.append(f"{n} off (zero flow)")
        elif abs(abs(r) - r0) <= 1e-9:
            out.append(f"{n} at its dead-zone minimum |r| = r_dead = {100 * r0:.4g} %")
        elif abs(abs(r) - lim[n][1]) <= 1e-9:
            out.append(f"{n} at r_max = {100 * lim[n][1]:.4g} %")
    lo, hi = solver.bounds(spec)
    for i, n in enumerate(spec.free):
        if n in SLOTS:
            continue
        v = vals[n]
        for end, bound in (("lower", lo[i]), ("upper", hi[i])):
            if math.isfinite(bound) and abs(v - bound) <= 1e-9 * max(1.0, abs(bound)):
                out.append(f"{n} at its {end} limit {bound:.6g}")
    return out


def _total_pct(o: dict) -> float:
    """Total secondary flow as % of the total primary flow (both engines)."""
    ms = o.get("mdot_s_L_kg_s", math.nan) + o.get("mdot_s_R_kg_s", math.nan)
    mp = o.get("mdot_p_L_kg_s", math.nan) + o.get("mdot_p_R_kg_s", math.nan)
    return 100.0 * ms / mp


def report_keys(m: MinAirResult) -> dict:
    """The keys a minimum-air trim adds to a trim report (``ftv.trim.api.report``): the
    objective, the plain trim's air and the air saved, the combination chosen, the active
    constraints, and every combination with its air or why it did not trim."""
    res, plain = m.result, m.plain
    air = _air(res) if res.feasible else None
    p_air = _air(plain) if plain is not None and plain.feasible else None
    pct = _total_pct(res.outputs) if res.feasible else None
    p_pct = _total_pct(plain.outputs) if p_air is not None else None
    both = air is not None and p_air is not None
    return {
        "minimize": "secondary-air",
        "objective": "total secondary mass flow, both nozzles (kg/s)",
        "redundant": m.redundant,
        "method": "each slot's state (off / on-: r <= -r_dead / on+: r >= r_dead) "
        f"enumerated ({len(m.combinations)} combinations), a smooth problem per "
        "combination (Gauss-Newton where isolated, SLSQP then a polished square trim "
        "where unknowns are redundant), the least air of the feasible combinations",
        "secondary_air_kg_s": air,
        "secondary_air_pct": pct,
        "plain_secondary_air_kg_s": p_air,
        "plain_secondary_air_pct": p_pct,
        "air_saved_kg_s": p_air - air if both else None,
        "air_saved_pct_points": p_pct - pct if both else None,
        "air_saved_relative_pct": 100.0 * (p_air - air) / p_air if both and p_air else None,
        "plain_throttle": [plain.controls["throttle_L"], plain.controls["throttle_R"]]
        if p_air is not None
        else None,
        "combination": m.chosen.slots if m.chosen else None,
        "combination_label": label(m.chosen.slots) if m.chosen else None,
        "active_constraints": m.active,
        "combinations": [
            {
                "slots": c.slots,
                "label": label(c.slots),
                "dof": c.dof,
                "feasible": c.feasible,
                "secondary_air_kg_s": c.air_kg_s,
                "evaluations": c.evaluations,
                "note": c.note,
            }
            for c in m.combinations
        ],  # fmt: skip
        "combinations_infeasible": [label(c.slots) for c in m.combinations if not c.feasible],
        "min_air_evaluations": sum(c.evaluations for c in m.combinations),
        "min_air_wall_s": m.wall_s,
    }
