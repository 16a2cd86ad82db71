"""Trim as a root-finding problem on a plant (the composed FMU system, or the monolithic
model of the same core classes, a check of the wiring): free variables -> airframe state
and control inputs, residuals = the airframe's state derivatives (and constraints such as
coordination).

The solver is a damped Gauss-Newton (least squares, so that a redundant or singular
Jacobian does not blow up) with forward-difference Jacobians and a backtracking line
search, projected onto the bounds that the components declare (throttle range, secondary
flow range of the co-flow map, the aerodynamic data envelope in alpha). A point that
cannot be trimmed inside those bounds is reported infeasible with the limiting variable
and a linear estimate of how far past its limit the trim would need to go; a converged
answer never violates a limit.

Secondary-flow commands are solved in a dead-zone-free coordinate s:
r = sign(s) (r_dead + |s|), so the co-flow map's dead zone (no deflection for
|r| < r_dead, seed Fig. 11) does not leave the Newton iteration with a zero derivative.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field, fields, replace

import numpy as np

from ..core.models.kinematics import FlightCondition, state_from_condition, wind_specific_force
from .plant import CONTROL_NAMES, Plant, PlantError, PlantResult

#: combined free variables: one unknown drives several inputs (symmetric trim)
COMBINED = {"throttle": ("throttle_L", "throttle_R"), "ms_pitch": ("ms_pitch_L", "ms_pitch_R")}
CONDITION_NAMES = tuple(f.name for f in fields(FlightCondition))
STATE_RESIDUALS = {"du": 0, "dv": 1, "dw": 2, "dp": 3, "dq": 4, "dr": 5}
RESIDUAL_NAMES = (*STATE_RESIDUALS, "alpha_dot", "fy_wind", "dh")
#: the unit of each residual (the body-axis accelerations, the angle-of-attack rate, the
#: side specific force in wind axes in g, the climb rate) - printed with its value
RESIDUAL_UNITS = {"du": "m/s**2", "dv": "m/s**2", "dw": "m/s**2", "dp": "rad/s**2",
                  "dq": "rad/s**2", "dr": "rad/s**2", "alpha_dot": "rad/s", "fy_wind": "g",
                  "dh": "m/s"}  # fmt: skip


#: the residual tolerance of a trim (each residual in its unit, RESIDUAL_UNITS): TrimSolver's
#: default
TOLERANCE = 1e-10


class TrimSpecError(ValueError):
    """A trim posed wrongly: unknown variable or residual, or not square."""


@dataclass
class TrimSpec:
    """A trim problem: fixed condition and controls, free variables, residuals."""

    phase: str
    condition: FlightCondition
    controls: dict[str, float]
    free: list[str]
    residuals: list[str]
    guess: dict[str, float] = field(default_factory=dict)
    #: bounds of free variables in the solver's coordinates (secondary flow: the
    #: dead-zone-free s), intersected with the plant's limits: e.g. ``(1e-12, inf)`` keeps
    #: a slot on with a positive command (the minimum-air trim, ftv/trim/min_air.py)
    z_bounds: dict[str, tuple[float, float]] = field(default_factory=dict)

    def validate(self) -> None:
        known = set(CONDITION_NAMES) | set(CONTROL_NAMES) | set(COMBINED)
        for name in self.free:
            if name not in known:
                raise TrimSpecError(
                    f"free variable {name!r} is unknown; choose from {', '.join(sorted(known))}"
                )
        for name in self.residuals:
            if name not in RESIDUAL_NAMES:
                raise TrimSpecError(
                    f"residual {name!r} is unknown; choose from {', '.join(RESIDUAL_NAMES)}"
                )
        if len(self.free) != len(self.residuals):
            raise TrimSpecError(
                f"trim {self.phase!r} has {len(self.free)} free variables {self.free} but "
                f"{len(self.residuals)} residuals {self.residuals}: pose a square problem"
            )
        if len(set(self.free)) != len(self.free):
            raise TrimSpecError(f"free variables repeat: {self.free}")
        for name in self.controls:
            if name not in CONTROL_NAMES:
                raise TrimSpecError(
                    f"control {name!r} unknown; choose from {', '.join(CONTROL_NAMES)}"
                )


@dataclass
class TrimResult:
    """The answer of one trim (SI units, angles in rad)."""

    phase: str
    feasible: bool
    converged: bool
    condition: FlightCondition
    controls: dict[str, float]
    state: list[float]
    xdot: list[float]
    outputs: dict[str, float]
    max_residual: float
    residuals: dict[str, float]
    iterations: int
    evaluations: int
    wall_s: float
    limiting: str | None = None
    message: str = ""
    #: the free variables' values (solver coordinates) and the last Jacobian: a warm start
    #: for the next trim of the same form (see ``TrimSolver.solve(warm=...)``)
    z: list[float] | None = None
    jacobian: np.ndarray | None = None
    #: plant evaluations a component refused during the solve (trial points the line
    #: search stepped back from, one-sided differences); none of them is the answer
    plant_errors: int = 0
    #: the converged point evaluated from scratch (fresh inputs through every component:
    #: the step that reached it, when that step was evaluated so, ``FRESH_BELOW``, else
    #: once more) gave no error and the residuals within tolerance; the reported
    #: residuals, derivatives and outputs are that evaluation's
    verified: bool = False
    #: the data of the report's secondary-jet figure (``ftv.trim.secondary_jet.JetData``)
    #: or why it is refused (a str); set by ``ftv.trim.api`` (None: not known)
    jet_data: object = None
    #: when the reported trim has a channel off (the zero-flow re-solve of ``solve``): how
    #: the re-solve moved the solution, ``z`` less the solution of the trim with every
    #: channel free (that channel at its dead-zone edge); None otherwise. A nearby trim
    #: starts from the free trim's solution (``ftv.trim.predictor``: its neighbours, the
    #: channel on again, lie on that branch) and its own re-solve from its free solution
    #: moved by this step
    zero_flow_step: list[float] | None = None
    #: the last Jacobian of the solve made by finite differences (at an iterate whose
    #: largest residual was within ``TrimSolver.FD_NEAR``: near the solution), None if it
    #: made none there; a sweep's next trims start from these (``ftv.trim.predictor``),
    #: not from the Broyden updates, which correct J only along the steps taken
    fd_jacobian: np.ndarray | None = None


def _is_ms(name: str) -> bool:
    return name.startswith("ms_")


def _unmoved(zn, z) -> bool:
    """No unknown moved by more than 1e-15 (``np.allclose(zn, z, rtol=0, atol=1e-15)``,
    NaN counting as moved, in a tenth of its time)."""
    return bool(np.max(np.abs(zn - z)) <= 1e-15)


def _step_of(warm: TrimResult | None, n: int) -> list[float]:
    """The zero-flow re-solve's step of a warm start that had a channel off
    (``TrimResult.zero_flow_step``: a neighbour's re-solve moves the solution by nearly
    as much), else none. Only where the re-solve starts: it converges to its own
    tolerance and is verified from scratch whatever the start."""
    step = None if warm is None else warm.zero_flow_step
    return [0.0] * n if step is None or len(step) != n else list(step)


class TrimSolver:
    """Solve a TrimSpec on a Plant."""

    def __init__(
        self, plant: Plant, tol: float = TOLERANCE, max_iter: int = 40, reuse_jacobian: bool = True
    ):
        self.plant = plant
        self.tol = tol
        self.max_iter = max_iter
        #: the zero-flow re-solve (``solve``) starts from the full trim's Jacobian; False:
        #: from fresh finite differences (the full-Jacobian start the tests compare with)
        self.reuse_jacobian = reuse_jacobian

    # -- mapping between unknown vector z and (condition, controls)
    def _bounds(self, spec: TrimSpec) -> tuple[np.ndarray, np.ndarray]:
        lim = self.plant.limits()
        stall = getattr(self.plant, "stall_angle", None)
        if stall is not None and "alpha" in spec.free and not {"V", "h"} & set(spec.free):
            # the stall of the trim's own Mach (issue 27); with V or h free the Mach moves
            # during the solve, and the plant's one bound for every Mach is kept
            try:  # a component refusing the condition is reported by the first evaluation
                a_hi = stall(spec.condition)
            except PlantError:
                a_hi = math.nan
            if math.isfinite(a_hi):
                lim["alpha"] = (lim["alpha"][0], a_hi)
        lo, hi = [], []
        for name in spec.free:
            key = COMBINED.get(name, (name,))[0]
            a, b = lim.get(key, (-math.inf, math.inf))
            if _is_ms(key):
                r0 = self.plant.dead_zone(key)
                a, b = (-(abs(a) - r0) if math.isfinite(a) else a), b - r0
            za, zb = spec.z_bounds.get(name, (-math.inf, math.inf))
            lo.append(max(a, za))
            hi.append(min(b, zb))
        return np.array(lo), np.array(hi)

    def bounds(self, spec: TrimSpec) -> tuple[np.ndarray, np.ndarray]:
        """The bounds (lower, upper) of the free variables of ``spec`` in the solver's
        coordinates: the plant's limits, the stall angle, ``spec.z_bounds``."""
        return self._bounds(spec)

    def residuals_at(self, spec: TrimSpec, z):
        """(residuals, condition, controls) of ``spec`` at solver coordinates ``z`` (one
        plant evaluation; ``PlantError`` when a component refuses the point)."""
        self._plant_errors = 0
        r, fc, controls, _x, _res = self._residual(spec, np.asarray(z, dtype=float))
        return r, fc, controls

    def solve_least_squares(self, spec: TrimSpec, warm: TrimResult | None = None) -> TrimResult:
        """One Gauss-Newton solve of ``spec`` as posed, square or not (no zero-flow
        re-solve): an over-determined spec converges only where its residuals can all
        vanish, an under-determined one at a solution near the start (minimum-norm
        steps). ``warm``: a result whose ``z`` (and Jacobian) start the solve."""
        return self._solve(spec, warm)

    def _apply(self, spec: TrimSpec, z) -> tuple[FlightCondition, dict[str, float]]:
        fc = copy.copy(spec.condition)  # (a plain dataclass of floats: no __post_init__)
        controls = dict.fromkeys(CONTROL_NAMES, 0.0)
        controls.update(spec.controls)
        for name, val in zip(spec.free, z, strict=True):
            val = float(val)
            targets = COMBINED.get(name, (name,))
            for t in targets:
                if t in CONTROL_NAMES:
                    if _is_ms(t):
                        r0 = self.plant.dead_zone(t)
                        val_r = 0.0 if val == 0.0 else math.copysign(r0 + abs(val), val)
                        controls[t] = val_r
                    else:
                        controls[t] = val
                else:
                    setattr(fc, t, val)
        return fc, controls

    def _z_from_value(self, spec: TrimSpec, name: str, value: float) -> float:
        key = COMBINED.get(name, (name,))[0]
        if _is_ms(key):
            r0 = self.plant.dead_zone(key)
            return 0.0 if value == 0.0 else math.copysign(max(abs(value) - r0, 1e-6), value)
        return value

    def _residual(self, spec: TrimSpec, z, fresh: bool = False):
        """(residuals, condition, controls, state, PlantResult) at ``z``. A trial point's
        PlantResult may lack the reported outputs (a plant's ``evaluate_residuals``); the
        point ``fresh`` evaluates from scratch (the verification) has them."""
        fc, controls = self._apply(spec, z)
        x = state_from_condition(fc)
        evaluate = getattr(self.plant, "evaluate_residuals", self.plant.evaluate)
        if fresh:  # every component computes again from its inputs (no cached outputs)
            evaluate = getattr(self.plant, "evaluate_fresh", self.plant.evaluate)
        try:
            res = evaluate(x, controls)
        except PlantError:
            self._plant_errors += 1
            raise
        out = []
        for name in spec.residuals:
            if name in STATE_RESIDUALS:
                out.append(res.xdot[STATE_RESIDUALS[name]])
            elif name == "alpha_dot":
                u, w = x[0], x[2]
                out.append((u * res.xdot[2] - w * res.xdot[0]) / (u * u + w * w))
            elif name == "fy_wind":
                out.append(float(wind_specific_force(fc, res.n_body)[1]))
            elif name == "dh":
                out.append(res.xdot[11])
        return np.array(out), fc, controls, x, res

    def _jacobian(self, spec, z, r, lo, hi):
        """Forward-difference Jacobian at z (backward at a bound or where the plant fails)."""
        nev = 0
        J = np.empty((len(r), len(z)))
        for j in range(len(z)):
            h = 1e-7 * max(1.0, abs(z[j]))
            sides = (1.0, -1.0)  # forward difference, backward at a bound/failure
            if 0.0 < abs(z[j]) < h and _is_ms(COMBINED.get(spec.free[j], (spec.free[j],))[0]):
                # a secondary-flow unknown near s = 0: the flow is r_dead + |s|, a kink at 0
                # (and no flow at 0 exactly): the difference on z's own side of it. One
                # across it gave a wrong column, and the 0-deg-bank turn, whose yaw channel
                # goes to s = 0, stalled there (40 damped steps closing in on s = 0 by
                # 5 % each)
                sides = (math.copysign(1.0, z[j]), -math.copysign(1.0, z[j]))
            for sgn in sides:
                zp = z.copy()
                zp[j] = z[j] + sgn * h
                if not lo[j] <= zp[j] <= hi[j]:
                    continue
                try:
                    rp = self._residual(spec, zp)[0]
                    nev += 1
                    break
                except PlantError:
                    nev += 1
            else:
                raise PlantError(f"the plant fails on both sides of {spec.free[j]} = {z[j]:.6g}")
            J[:, j] = (rp - r) / (zp[j] - z[j])
        return J, nev

    #: a secondary-flow unknown this close to zero (dead-zone-free coordinate) is tried at
    #: exactly zero flow (deflection below ~1e-5 deg: the channel is not needed)
    ZERO_FLOW_Z = 1e-6
    #: a finite-difference Jacobian made where the largest residual is at most this (in
    #: the residuals' units) is the trim's ``fd_jacobian``: near enough the solution to
    #: start the next trims of a sweep from
    FD_NEAR = 1e-1
    #: a Newton step from a largest residual of at most this times the tolerance is
    #: evaluated from scratch (as the verification evaluates a converged point): if it
    #: converges it is verified, one plant evaluation less than a step and its check
    FRESH_BELOW = 1e4

    def _damped_step(self, spec, z, r, J, lo, hi, norm0):
        """The first Levenberg-Marquardt step (J'J + lam diag(J'J)) dz = -J'r, lam from
        1e-6 up, that lowers the residual: ((z_new, residual tuple) or None, evaluations)."""
        JtJ = J.T @ J
        g = J.T @ r
        d = np.diag(JtJ).copy()
        d[d <= 0.0] = max(float(np.max(d)), 1.0) * 1e-12
        nev = 0
        for lam in 10.0 ** np.arange(-6.0, 7.0):
            try:
                dz = -np.linalg.solve(JtJ + lam * np.diag(d), g)
            except np.linalg.LinAlgError:
                continue
            zn = np.clip(z + dz, lo, hi)
            if _unmoved(zn, z):
                continue
            try:
                out = self._residual(spec, zn)
            except PlantError:
                nev += 1
                continue
            nev += 1
            if np.linalg.norm(out[0]) < (1 - 1e-4) * norm0:
                return (zn, out), nev
        return None, nev

    def solve(self, spec: TrimSpec, warm: TrimResult | None = None) -> TrimResult:
        """Solve ``spec``. ``warm``: an earlier result of the same form (free variables and
        residuals) to start from - its solution as the first guess and its Jacobian as
        the first one (Broyden keeps it up to date; a poor step brings a fresh one).

        A secondary-flow channel that needs no deflection carries no flow: the map's dead
        zone makes every ratio below ``r_dead`` give no deflection, so the coordinate
        ``s -> 0`` is the dead-zone edge (``r_dead`` of air for nothing) while ``s = 0``
        exactly is no flow. If a converged trim has such a channel, the trim is solved
        again with the channel at zero flow (least squares on the remaining unknowns, all
        residuals); that trim, when it balances to the tolerance, is reported: among the
        trims that balance the aircraft it uses the least secondary air."""
        spec.validate()
        res = self._solve(spec, warm)
        if not res.feasible or res.z is None:
            return res
        idle = [
            i
            for i, n in enumerate(spec.free)
            if _is_ms(COMBINED.get(n, (n,))[0]) and 0.0 < abs(res.z[i]) <= self.ZERO_FLOW_Z
        ]
        if not idle:
            return res
        controls = dict(spec.controls)
        for i in idle:
            for t in COMBINED.get(spec.free[i], (spec.free[i],)):
                controls[t] = 0.0
        keep = [i for i in range(len(spec.free)) if i not in idle]
        guess = dict(spec.guess)
        for i in keep:
            n = spec.free[i]
            t = COMBINED.get(n, (n,))[0]
            guess[n] = res.controls[t] if t in CONTROL_NAMES else getattr(res.condition, t)
        reduced = replace(spec, controls=controls, free=[spec.free[i] for i in keep], guess=guess)
        # started from the full trim's solution and its Jacobian's columns of the kept
        # unknowns (the same partial derivatives at nearly the same point): no new finite
        # differences before the first step
        start = None
        if self.reuse_jacobian and res.jacobian is not None:
            jac = np.array(res.jacobian)[:, keep]
            step = _step_of(warm, len(spec.free))
            start = replace(res, z=[res.z[i] + step[i] for i in keep], jacobian=jac)
        red = self._solve(reduced, start)
        red.evaluations += res.evaluations
        red.iterations += res.iterations
        red.plant_errors += res.plant_errors
        red.wall_s += res.wall_s
        if not red.feasible:
            return res
        z = [0.0] * len(spec.free)  # the form of ``spec``, for a warm start
        for k, i in enumerate(keep):
            z[i] = red.z[k]
        red.z, red.jacobian, red.fd_jacobian = z, res.jacobian, res.fd_jacobian
        red.zero_flow_step = [a - b for a, b in zip(z, res.z, strict=True)]
        return red

    def _solve(self, spec: TrimSpec, warm: TrimResult | None = None) -> TrimResult:
        """One solve of ``spec``: start point, Newton iterations, verification of a
        converged point from scratch, and the diagnosis of a point that did not trim."""
        t0 = time.perf_counter()
        lo, hi = self._bounds(spec)
        z, J = self._start(spec, warm, lo, hi)
        self._stalled = False
        self._fd = None  # the last finite-difference Jacobian near the solution
        self._fresh_pt = None  # the last trial evaluated from scratch (``_trial``)
        self._plant_errors = 0
        self._nev = 0  # plant evaluations of this solve (kept when a component refuses)
        limiting, message, verified = None, "", False
        try:
            pt = self._residual(spec, z)
            self._nev += 1
            z, pt, J, it, stuck = self._newton(spec, z, pt, J, lo, hi)
            max_res = float(np.max(np.abs(pt[0])))
            converged = max_res <= self.tol
            if converged and pt is self._fresh_pt:  # the step that converged: from scratch
                verified = True
            elif converged:
                pt, max_res, verified, limiting, message = self._verify(spec, z, pt)
            converged = converged and verified
            if not converged and limiting is None:
                limiting, message = self._diagnose(spec, z, pt[0], J, lo, hi, max_res, stuck)
            if not converged and not pt[4].outputs and math.isfinite(max_res):
                pt = self._with_outputs(pt)
        except PlantError as exc:
            return self._refused(spec, z, exc, t0)
        r, fc, controls, x, res = pt
        residuals = dict(zip(spec.residuals, map(float, r), strict=True))
        jacobian = None if J is None else np.array(J)
        return TrimResult(  # the fields in their order (TrimResult)
            spec.phase,
            converged,  # feasible: converged (and verified) within the limits
            converged,
            fc,
            controls,
            x,
            list(res.xdot),
            dict(res.outputs),
            max_res,
            residuals,
            it,
            self._nev,
            time.perf_counter() - t0,
            limiting,
            message,
            [float(v) for v in z],
            jacobian,
            self._plant_errors,
            verified,
            fd_jacobian=self._fd,
        )

    def _start(self, spec: TrimSpec, warm: TrimResult | None, lo, hi):
        """The first z (the spec's guess, or a warm start's solution) inside the bounds,
        and the first Jacobian (a warm start's, or None)."""
        z = np.array(
            [self._z_from_value(spec, n, spec.guess.get(n, 0.0)) for n in spec.free], dtype=float
        )
        J0 = None
        if warm is not None and warm.z is not None and len(warm.z) == len(spec.free):
            z = np.array(warm.z, dtype=float)
            J0 = None if warm.jacobian is None else np.array(warm.jacobian)
            # a channel the warm start has off (s = 0 exactly: no flow) starts just on, at
            # the dead-zone edge: at s = 0 the flow jumps by r_dead (finite differences
            # across it see the jump, and a turn warm-started from wings level stalled
            # there); the zero-flow re-solve turns it off again if it stays unneeded
            off = [i for i, n in enumerate(spec.free)
                   if _is_ms(COMBINED.get(n, (n,))[0]) and z[i] == 0.0]  # fmt: skip
            z[off] = self.ZERO_FLOW_Z
        return np.clip(z, lo, hi), J0

    @staticmethod
    def _broyden(J, dz, dr):
        """Broyden's (good) rank-one update of J along the step dz that changed r by dr."""
        return J + np.outer(dr - J @ dz, dz) / float(dz @ dz)

    def _line_search(self, spec: TrimSpec, z, dz, lo, hi, norm0, fresh: bool = False):
        """Backtracking along dz from 1 down to 1e-3: (z_new, its residual tuple) at the
        first fraction that lowers the residual, (z, None) if none does. ``fresh``: the
        full step is evaluated from scratch (``_residual(fresh=True)``: it is expected to
        converge, and is then the trim's verification, ``self._fresh_pt``); a component
        refusing it from scratch, the step is evaluated again as any trial."""
        t = 1.0
        while True:
            zn = np.clip(z + t * dz, lo, hi)
            try:
                pt = self._trial(spec, zn, fresh and t == 1.0)
                ok = np.linalg.norm(pt[0]) < (1 - 1e-4 * t) * norm0
            except PlantError:  # a trial outside what a component accepts: shorten
                ok = False
            self._nev += 1
            if ok:
                return zn, pt
            if t < 1e-3:
                return z, None  # no acceptable step along the Newton direction
            t *= 0.5

    def _trial(self, spec: TrimSpec, z, fresh: bool):
        """The residual tuple of a trial point; ``fresh``: evaluated from scratch (kept as
        ``self._fresh_pt``), or, if a component refuses it so, once more as a trial."""
        if fresh:
            try:
                self._fresh_pt = self._residual(spec, z, fresh=True)
                return self._fresh_pt
            except PlantError:
                self._nev += 1
        return self._residual(spec, z)

    def _newton(self, spec: TrimSpec, z, pt, J, lo, hi):
        """Gauss-Newton iterations from z (residual tuple ``pt``) with Broyden updates of
        J: (z, pt, J, iterations, stuck). ``stuck``: no descent along
        Gauss-Newton with a fresh Jacobian, nor along a damped step."""
        it = 0
        fresh = False  # is J a finite-difference Jacobian at the current z?
        for _ in range(self.max_iter):
            r = pt[0]
            if np.max(np.abs(r)) <= self.tol:
                break
            it += 1
            if J is None or not fresh and self._stalled:
                J, n = self._jacobian(spec, z, r, lo, hi)
                self._nev += n
                fresh = True
                if np.max(np.abs(r)) <= self.FD_NEAR:
                    self._fd = J.copy()
            dz = -np.linalg.lstsq(J, r, rcond=1e-12)[0]
            norm0 = np.linalg.norm(r)
            # a step from a residual within FRESH_BELOW of the tolerance is expected to
            # converge: evaluated from scratch, it needs no verification of its own
            fresh_step = np.max(np.abs(r)) <= self.FRESH_BELOW * self.tol
            zn, ptn = self._line_search(spec, z, dz, lo, hi, norm0, fresh_step)
            if ptn is None or _unmoved(zn, z):
                if not fresh:  # a stale (Broyden) Jacobian: recompute before giving up
                    self._stalled = True
                    continue
                # a nearly singular Jacobian (e.g. a map that is flat where a channel
                # leaves its dead zone) gives a Gauss-Newton step that is huge along
                # a direction that does nothing: damped (Levenberg-Marquardt) steps
                lm, n = self._damped_step(spec, z, r, J, lo, hi, norm0)
                self._nev += n
                if lm is None:
                    return z, pt, J, it, True  # stuck (at a bound, or no descent)
                zn, ptn = lm
                J = self._broyden(J, zn - z, ptn[0] - r)
                self._stalled = True  # a fresh Jacobian at the new point
                fresh = False
                z, pt = zn, ptn
                continue
            # Broyden's update: J carries on without new finite differences as long as
            # the residual keeps falling fast; a slow step brings a fresh Jacobian
            J = self._broyden(J, zn - z, ptn[0] - r)
            self._stalled = np.linalg.norm(ptn[0]) > 0.5 * norm0
            fresh = False
            z, pt = zn, ptn
        return z, pt, J, it, False

    def _with_outputs(self, pt):
        """A trial point's residual tuple with the plant's reported outputs (one more
        evaluation of the same state and controls): the answer of a trim that did not
        converge reports what the components give at its last point."""
        r, fc, controls, x, res = pt
        self._nev += 1
        try:
            full = self.plant.evaluate(x, controls)
        except PlantError:  # (it gave residuals there a moment ago; nothing to add)
            self._plant_errors += 1
            return pt
        return r, fc, controls, x, PlantResult(res.xdot, res.n_body, dict(full.outputs))

    def _verify(self, spec: TrimSpec, z, pt):
        """The converged point evaluated again from scratch: fresh inputs through every
        component, so that no output a component computed earlier (or failed to
        recompute) can stand in for the answer's own. (pt, max residual, verified,
        limiting, message)."""
        self._nev += 1
        try:
            pt = self._residual(spec, z, fresh=True)
        except PlantError as exc:
            nan = PlantResult([math.nan] * 12, (math.nan,) * 3, {})
            r = np.full(len(spec.residuals), math.nan)
            message = f"a component refuses the converged point: {exc}"
            return (r, *pt[1:4], nan), math.inf, False, exc.limiting, message
        max_res = float(np.max(np.abs(pt[0])))
        if max_res <= self.tol:
            return pt, max_res, True, None, ""
        message = (
            "the converged point evaluated again from scratch gives residual "
            f"{max_res:.3g} > {self.tol:g}: a component's outputs depended "
            "on what it computed before"
        )
        return pt, max_res, False, "verification", message

    def _diagnose(self, spec: TrimSpec, z, r, J, lo, hi, max_res: float, stuck: bool):
        """Why z does not trim: (limiting, message). A variable at its bound
        (with a linear estimate of the value the trim would need), a non-zero minimum of
        the residual inside the limits, or no convergence."""
        at_bound = [i for i in range(len(z)) if z[i] <= lo[i] + 1e-12 or z[i] >= hi[i] - 1e-12]
        worst = spec.residuals[int(np.argmax(np.abs(r)))]
        if at_bound and J is not None:
            want = z - np.linalg.lstsq(J, r, rcond=1e-12)[0]
            i = max(at_bound, key=lambda k: abs(want[k] - z[k]))
            name = spec.free[i]
            lim_val = lo[i] if z[i] <= lo[i] + 1e-12 else hi[i]
            need = self._apply(spec, want)[1].get(COMBINED.get(name, (name,))[0], want[i])
            have = self._apply(spec, np.where(np.arange(len(z)) == i, lim_val, z))[1]
            have_v = have.get(COMBINED.get(name, (name,))[0], lim_val)
            # alpha at its upper bound is the stall angle (ftv/core/aero/stall.py), of the
            # trim's Mach when the plant gives it (``stall_angle``)
            limiting = "stall" if name == "alpha" and lim_val == hi[i] else name
            message = (
                f"{name} is at its limit {have_v:.6g}; trimming would need about "
                f"{need:.6g} (linear estimate); largest residual {worst} = {max_res:.3g} "
                f"{RESIDUAL_UNITS[worst]}"
            )
            return limiting, message
        Jd, n = self._jacobian(spec, z, r, lo, hi)  # a fresh one to judge by
        self._nev += n
        grad = Jd.T @ r
        ratio = np.linalg.norm(grad) / max(np.linalg.norm(Jd) * np.linalg.norm(r), 1e-300)
        # a Gauss-Newton step with a fresh Jacobian is a descent direction: if none of its
        # fractions lowers the residual, z is a (local) minimum
        if stuck or ratio <= 1e-3:
            # the residual has a non-zero minimum inside the limits: what the components
            # can give (e.g. the pitch moment of the nozzles when bleeding costs thrust)
            # falls short of what the trim needs
            message = (
                f"no trim within the limits: residual {worst} cannot be brought "
                f"below {abs(r[spec.residuals.index(worst)]):.4g} {RESIDUAL_UNITS[worst]} "
                "(a minimum of "
                "what the components can give; e.g. not enough control authority)"
            )
            return worst, message
        message = (
            f"no convergence in {self.max_iter} iterations "
            f"(largest residual {worst} = {max_res:.3g} {RESIDUAL_UNITS[worst]})"
        )
        return "convergence", message

    def _refused(self, spec: TrimSpec, z, exc: PlantError, t0: float) -> TrimResult:
        """The result when a component refuses a point the solve cannot do without (the
        start point, or both sides of a finite difference)."""
        fc, controls = self._apply(spec, z)
        x = state_from_condition(fc)
        return TrimResult(
            spec.phase,
            False,
            False,
            fc,
            controls,
            x,
            [math.nan] * 12,
            {},
            math.inf,
            {},
            0,
            self._nev,
            time.perf_counter() - t0,
            exc.limiting,
            str(exc),
            plant_errors=self._plant_errors,
        )
