"""The trims of one composed FMU system: its plant, its warm starts and its counters.

A ``TrimSession(system)`` owns what successive trims of a system share, so that nothing is
kept in fields set on the system or on the plant from outside:

- the plant (``FMUPlant``, the system in FMI initialization mode), created on first use;
  a system that has stepped (a check flight) is reset first, and its plant made again;
- the warm starts: per trim form (phase, free variables, residuals) the last feasible
  trims (up to ``predictor.HISTORY``), whose solutions and Jacobians start the next trim
  of that form (the last one, or the one nearest a point off the sweep's line: a sweep
  over nearby conditions then takes a few plant evaluations per point,
  ``bench/bench_trim.py``);
- counters: trims solved, plant evaluations and the evaluations a component refused, over
  every plant the session made.

A caller that keeps a system for several trims (the study worker, ``ftv.api.System``, the
swap study) holds its session; the functions of :mod:`ftv.trim.api` take a system or a
session and find a system's session with :func:`session_for`.
"""

from __future__ import annotations

import math

from . import phases
from .min_air import COMBINATION_ITERATIONS, MinAirResult, check_objective, minimize_air
from .predictor import SweepStart
from .solver import TOLERANCE, TrimResult, TrimSolver
from .system_plant import FMUPlant


class TrimSession:
    """The plant, warm starts and counters of the trims of one ``CoSimSystem``."""

    def __init__(self, system):
        self.system = system
        self._plant: FMUPlant | None = None
        #: the last feasible trims of each form: a sweep's first guess (:mod:`.predictor`)
        self._sweep = SweepStart()
        #: trims solved in this session (each phase trim, and the cruise a pull-up needs)
        self.trims = 0
        self._retired = [0, 0]  # evaluations and refusals of the plants made before

    # -- the plant ------------------------------------------------------------------
    @property
    def plant(self) -> FMUPlant:
        """The system as a trim plant; a system that has stepped is reset first (its
        warm starts then go: they were trimmed from another state of the FMUs)."""
        if self.system.mode == "stepping":
            self.reset()
        if self._plant is None:
            self._plant = FMUPlant(self.system)
        return self._plant

    def reset(self) -> None:
        """fmi2Reset the system (back in initialization mode at the start time, parameter
        sets applied) and start again: a new plant, no warm starts."""
        self.system.reset()
        if self._plant is not None:
            self._retired[0] += self._plant.evaluations
            self._retired[1] += self._plant.errors
        self._plant = None
        self._sweep.clear()

    @property
    def evaluations(self) -> int:
        """Plant evaluations in this session (trims, thrust margins, linearisations)."""
        return self._retired[0] + (self._plant.evaluations if self._plant else 0)

    @property
    def plant_errors(self) -> int:
        """Plant evaluations that a component refused in this session (``PlantError``)."""
        return self._retired[1] + (self._plant.errors if self._plant else 0)

    # -- warm starts ----------------------------------------------------------------
    def clear_warm_starts(self) -> None:
        """Forget the warm starts: the next trims start cold, so that their results depend
        on the point alone, not on what was trimmed before (studies do this per chunk)."""
        self._sweep.clear()

    # -- trims ----------------------------------------------------------------------
    def solve(self, spec, tol: float = TOLERANCE, warm: bool = True) -> TrimResult:
        """Trim ``spec`` on the system's FMUs. With ``warm``, a trim of the same form as an
        earlier feasible one of this session starts from that one's Jacobian and solution,
        or, when the point goes on along the line through the last such trims, from the
        curve through their solutions; a point off that line from the kept trim nearest
        it (:meth:`.predictor.SweepStart.start`)."""
        plant = self.plant
        key = (spec.phase, tuple(spec.free), tuple(spec.residuals))
        start = self._sweep.start(key, spec) if warm else None
        res = TrimSolver(plant, tol=tol).solve(spec, warm=start)
        self.trims += 1
        if res.feasible:
            self._sweep.note(key, spec, res)
        return res

    def trim_phase(self, phase: str, V: float, warm: bool = True, **conditions) -> TrimResult:
        """Trim one of the seed's phases (SI inputs, :meth:`phase_spec`). ``warm=False``:
        start cold (from the phase's first guess), whatever was trimmed before."""
        spec, failed = self.phase_spec(phase, V, warm=warm, **conditions)
        return failed if spec is None else self.solve(spec, warm=warm)

    def phase_spec(
        self,
        phase: str,
        V: float,
        h: float = 0.0,
        gamma: float = 0.0,
        bank: float = 0.0,
        pitch_rate: float = math.radians(2.0),
        throttle: float | None = None,
        warm: bool = True,
    ):
        """The trim problem of a phase (:mod:`ftv.trim.phases`, SI conditions, each
        default typed here once), as ``(spec, None)``; a pull-up without ``throttle``
        holds the throttle of the cruise trim at the same V and h, and if that trim
        fails, ``(None, its result)`` (phase "pullup", saying why)."""
        if phase == "pullup" and throttle is None:
            cr = self.solve(phases.cruise(V, h), warm=warm)
            if not cr.feasible:
                cr.phase = "pullup"
                cr.message = f"the cruise trim that gives the pull-up thrust failed: {cr.message}"
                return None, cr
            throttle = cr.controls["throttle_L"]
        spec = phases.spec_of(
            phase, V=V, h=h, gamma=gamma, bank=bank, pitch_rate=pitch_rate, throttle=throttle
        )
        return spec, None

    def trim_min_air(
        self, phase: str, V: float, objective: str = "secondary-air", **conditions
    ) -> MinAirResult:
        """The minimum-air trim of a phase (:mod:`ftv.trim.min_air`): the plain trim
        (``trim_phase``, same SI ``conditions``), then every combination of slot states
        with the phase's redundant controls free. ``MinAirError`` for a phase in which
        nothing is redundant (refused before any trim) or an unknown objective."""
        check_objective(objective, phase)  # (a pull-up is refused: spec is never None)
        plain = self.trim_phase(phase, V, **conditions)
        spec, _ = self.phase_spec(phase, V, **conditions)
        solver = TrimSolver(self.plant, tol=TOLERANCE, max_iter=COMBINATION_ITERATIONS)
        m = minimize_air(solver, spec, plain, objective)
        self.trims += len(m.combinations)
        return m

    def trim_custom(self, V, h, free, residuals, fixed) -> TrimResult:
        """A custom trim (``phases.custom``) at V, h: ``fixed`` holds flight-condition
        variables and controls (SI), ``free`` and ``residuals`` pose the square problem."""
        from ..core.models.kinematics import FlightCondition
        from .plant import CONTROL_NAMES

        fc = FlightCondition(V=V, h=h)
        controls = {}
        for k, v in fixed.items():
            if k in CONTROL_NAMES:
                controls[k] = v
            elif hasattr(fc, k):
                setattr(fc, k, v)
            else:
                raise ValueError(f"--fix {k}: not a flight-condition variable or control")
        return self.solve(phases.custom(fc, free, residuals, controls))

    def check_flight(
        self,
        res: TrimResult,
        duration: float,
        step: float = 0.01,
        out=None,
        record: list[str] | None = None,
        progress: bool = False,
        **run,
    ) -> dict:
        """Fly the composed system open-loop from a trim point (the seed's check runs):
        the trim's state and controls are applied in initialization mode, then the system
        steps for ``duration`` s. ``run``: the master's run options (``tolerance``,
        ``loops``, ...: :meth:`CoSimSystem.simulate`). Returns the master's result dict
        (rows, names, ...)."""
        self.plant.evaluate(res.state, res.controls)
        system = self.system
        return system.simulate(
            system.time + duration,
            step,
            out=out,
            record=record,
            progress=progress,
            initialized=True,
            **run,
        )


#: the sessions of the systems trimmed through :func:`session_for` (open systems only)
_SESSIONS: dict[int, TrimSession] = {}


def session_for(target) -> TrimSession:
    """The session of a system (made on first use and kept while the system is open), or
    ``target`` itself when it is a session. A plain registry, not a field on the system:
    the master knows nothing of trims; a closed system's session goes at the next look-up."""
    if isinstance(target, TrimSession):
        return target
    for key in [k for k, s in _SESSIONS.items() if s.system.mode == "closed"]:
        del _SESSIONS[key]
    session = _SESSIONS.get(id(target))
    if session is None or session.system is not target:
        session = _SESSIONS[id(target)] = TrimSession(target)
    return session
