"""The communication steps of a run: the local coupling-error estimate of every step, the
step-size control with rollback, and the run's summary (issue 31).

**The estimate (every run, fixed steps too).** The master steps every FMU from t to t + h
with its connected inputs held at their values at t (zero-order hold, ZOH): the coupling
error of the step is first order in h (local error O(h^2)). The estimate is the
difference, per recorded output at t + h, between that step and a re-take of it from
the FMU states saved at t (fmi2GetFMUstate/fmi2SetFMUstate) with each connected input
held at an O(h^2) prediction of its value at the middle of the step, t + h/2, then
propagated at t + h. For x' = f(x, u(t)) with u smooth, the ZOH step's local error is
-f_u u' h^2 / 2 + O(h^3); a step with the input held at u(t + h/2) + O(h^2) has a local
error O(h^3) (the hold error of a linear input is odd about the midpoint), so the
difference is the local coupling error of the step taken, to leading order. Two
predictions of u(t + h/2):

* ``"midpoint"`` (with ``tolerance``): (u(t) + u(t + h)) / 2, u(t + h) the inputs the
  propagation after the ZOH step gives. It sees a change of the inputs in the step it
  happens in, which a rejection needs. It is taken after the ZOH step, so the FMU states
  at t + h are saved too and restored after it: two state saves and restores per FMU
  and step.
* ``"extrapolated"`` (fixed steps, the default): u(t) + (u(t) - u(t - h')) h / (2 h'),
  on the line through the inputs at the last two points (h' the last step); the first
  step of a run is a midpoint one. The re-take comes first and the ZOH step is then
  taken from the restored states at t: one state save and restore per FMU and step
  (the FMU steps twice), the least a re-take costs. An FMU held in the re-take at the
  inputs it holds (bit for bit: its inputs did not move over the last two points, or it
  has no connected input) would step there as in the run: it steps once, as the run's
  step, before the re-take, and is not restored after it (its inputs are written back
  if the re-take's propagation changed them); its state is saved all the same, for a
  re-take that fails (every state then goes back to t). It sees a change of the inputs
  one step late. (At a jump of a connected output both see a ramp between the two
  instants, an overestimate when the source jumps at the communication point itself.)

Why a re-take and not step doubling (two steps of h/2 against one of h): one extra
fmi2DoStep per FMU and step where doubling costs two, no extra output point, and the
error of the step the master takes (not of a finer one). Why not the difference of
Jacobi and Gauss-Seidel: along a Gauss-Seidel chain the two agree on the direct
feed-through path, so it misses the hold error it should see.

Cost (callgrind instruction counts, the default system at 10 ms from its trim, every
output recorded, load excluded; bench/bench_error_estimate.py, 24 Dec 2026, loadavg
4.7-7.6 on 2 cores, which does not move the counts): 246 M instructions per simulated
second without the estimate, 911 M with the extrapolated one (3.7x), 1159 M with the
midpoint one (4.7x); a whole 15 s ``ftv simulate`` process 2.8x (1.77 G to load); after
issue 30's changes of the master (the same bench, loadavg 16-30) 221 M, 732 M (3.3x) and
1131 M (5.1x). Before issue 30 about 40 % of the extra was the Python-backed FMUs
copying their state (a deep copy of the instance; since then :func:`ftv.core.fmi.state.
copy_state`, 55 % cheaper), the rest the re-take's step and propagation.
With the CSV written (``ftv simulate --out``; counted as the difference of a 120-step and
a 20-step process, issue 30): from the trim 295 M per simulated second without the
estimate and 948 M with it before the shared steps, the state calls on fmi2's C entry
points and the cheaper rows, 231 M and 739 M after (3.2x); kicked in pitch rate
(``airframe.q_0`` 0.0349 rad/s) 371 M and 1100 M before, 335 M and 1026 M after (3.1x).
``estimate=False`` (``--no-error-estimate``) runs without it. Issue 30's per-step cuts of
25 Dec 2026 (the re-take's row taken as the run's rows are, the FMU states copied and the
inputs' checks noted by C-level iteration, ``min``/``max`` written out; the same CSV byte
for byte, tests/test_step_cost.py), counted so (loadavg 1-3; two runs of the base, which
differ by 2 %, and of the kicked flight after, 3 %): from the trim 503 M -> 440 M with the
estimate (x0.87), 225 M -> 208 M without; kicked 648 M -> 553 M (x0.85), 271 M -> 252 M.
The closed-loop flight (``--variant closed-loop``, counted so, 25 Dec 2026, loadavg 3-6)
cost 3.0x the cruise, 1306 M per simulated second with the estimate: some 40 % of its step
was ``copy.deepcopy`` of the autopilot's gain schedule (its JSON's points) in every FMU
state saved and restored; the law's copy now shares that read-only schedule
(components/autopilot_fmu.py): 780 M (x0.60), and with the schedule's trim kept for the
commanded speed (half of a command) 698 M (x0.53, 1.7x the cruise), its CSV byte for byte.
With the engines' outputs written out and the bleed penalty's last answer kept (bit for
bit, tests/test_physics_step_cuts.py): from the trim 432 M -> 414 M with the estimate,
210 M -> 195 M without; kicked 553 M -> 536 M, 255 M -> 245 M. Fewer FMI calls a step
(25 Dec 2026: the recorded outputs nobody is connected to read with the connected ones,
:func:`.recorder.carry_plan`; a restore that forgets the inputs a re-take changed instead
of writing them back, :class:`Snapshot`; a stateless FMU's step leaving its outputs read;
the CSVs byte for byte, tests/test_step_cost.py): from the trim 49.3 -> 40.1 calls a step
with the estimate (fmi2GetReal 22 -> 15, fmi2SetReal 11.9 -> 9.7), 21.0 -> 17.0 without;
kicked 52.1 -> 43.1, 22.0 -> 18.1; bench/bench_targets.py --only rtf, both trees in one
run (over 3 s; loadavg 3-7, which does not move the counts): from the trim 415 M -> 382 M
with the estimate (x0.92), 200 M -> 185 M without; kicked 539 M -> 506 M, 247 M -> 232 M.

**Stateless FMUs (issue 30).** An FMU declared stateless (its outputs a function of its
current inputs and parameters only: :attr:`ftv.core.fmi.contract.Component.stateless`,
written as the ``ftv`` vendor annotation of its modelDescription, read by the master as
``FMUComponent.stateless``; absent: it has a state, as any user's FMU) is not saved,
restored or stepped again: an extrapolated re-take steps it once, as the run's step,
like an FMU held at the inputs it holds; a midpoint re-take and a rollback leave it as
it is (it has no state) and give it back the inputs the book says it holds. Its outputs
at t + h follow from the inputs the re-take's propagation gives it. The nozzle, the
co-flow maps and the bleed penalties declare it (tests/test_stateless.py checks each
claim). ``Run.skip_stateless = False`` is the old path: the same rows, CSV and summary
bit for bit (tested on 0.3 s from the trim, kicked and closed loop and under step-size
control; the 15 s ``ftv simulate`` CSVs of the three compared equal byte for byte, 24 Dec
2026). Cost (bench/bench_stateless.py's way: callgrind, a 120-step less a 20-step ``ftv
simulate --out`` process, two runs, loadavg 2-5; the counts move by a few percent from
run to run): from the trim 565 / 553 M instructions per simulated second with the
estimate on the old path, 494 / 501 M with the skip (x0.87 / x0.91; 220 / 200 M without
the estimate), kicked 746 / 747 M -> 677 / 676 M (x0.91).

The estimate does not perturb the run: the FMU states the run goes on from are restored
bit for bit (for an FMU whose state includes its inputs, as FMI's FMU state does: every
FMU of this set), and the master's own book (the connected values it holds, which inputs
each FMU holds) is put back; a fixed-step run with the estimate gives the same numbers as
one without (``estimate=False``). In a midpoint re-take, FMUs with no connected input are
not stepped again (their step does not depend on the coupling).

The scaled error of output i at a step is ``|d_i| / max(|y_i|, 1)``, ``y_i`` its value
after the step and 1 in the unit the FMU declares for it (the absolute floor: 1e-4
relative means 1e-4 m/s on a speed below 1 m/s, 1e-4 rad on an angle below 1 rad); the
step's error ``err`` is the largest scaled error over the recorded outputs, and its error
per unit step ``err * 1 s / h``. The run reports the largest ``err``
(``max_error_estimate``), the largest error per unit step (``max_error_per_s``) and the
sum of ``err`` over the steps (``error_estimate_sum``: the bound of the accumulated
coupling error when the system does not amplify it) and that sum per second of simulated
time (``mean_error_per_s``, the steps' errors per unit step averaged over the run). One
rule flags a run (``error_over_warn_tolerance``; the command line warns, the Python API
warns with :class:`CouplingErrorWarning`): ``mean_error_per_s`` above ``warn_error_per_s``,
which is ``tolerance`` under step-size control and :data:`WARN_TOLERANCE` on fixed steps
(``error_tolerance`` is then None: no tolerance was applied). A controlled run keeps every
step's error per unit step, hence their mean, within ``tolerance``, so it is flagged only
by its steps at ``min_step`` (below).

**Step-size control.** With ``tolerance`` a step is accepted when its error per unit step
is at most ``tolerance`` (error per unit step: the local errors then add up to at most
``tolerance`` per second of simulated time, so the global coupling error of a system that
does not amplify it stays below ``tolerance * (stop - start) / 1 s``; a bound per step
would let it grow with the number of steps). Else the FMU states saved at t are
restored and the step retried with ``h * max(FMIN, SAFETY * (tolerance / rate) ** (1 /
p))``, p = 1 (the coupling order of ZOH; the rate is O(h^p)). An accepted step's
successor is ``h * min(FMAX, max(FMIN, SAFETY * (tolerance / rate) ** (1 / p)))`` (FMAX 1
right after a rejection), within [min_step, max_step], and the last step is cut to end on
the stop time. A first step outside [min_step, max_step] is clipped into it, as
integrators clip theirs, with a note (the summary's ``notes``; the command line warns).
A step already at ``min_step`` whose error is still above the tolerance is accepted and
counted (``steps_at_min_step_over_tolerance``; the command line warns): refusing it
would stop a run a user can judge from the counts. An FMU that cannot save its state
(canGetAndSetFMUstate="false") makes the run fall back to fixed steps without estimate,
with a warning naming it.
"""

from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Callable
from fractions import Fraction
from itertools import compress
from operator import gt, sub

from ..units import header_unit
from .errors import FMUStatusError, MasterError, fmt_t
from .values import bound

#: the error per unit step (1/s), averaged over a run without ``tolerance``, above which
#: the run is flagged (and warned about): ``warn_error_per_s`` of its summary
WARN_TOLERANCE = 1e-3
#: absolute floor of the scaled error, in the unit the FMU declares for each output
ABS_FLOOR = 1.0
#: the controller (Hairer, Norsett & Wanner, Solving ODE I, II.4, eq. 4.13)
SAFETY, FMIN, FMAX = 0.9, 0.2, 5.0
#: the coupling order of the zero-order hold
ORDER = 1
#: the unit step (s): a step's error per unit step is its scaled error times T_REF / h
T_REF = 1.0
#: default smallest step (s) with ``tolerance`` (never above the first step)
MIN_STEP = 1e-6
#: default largest step with ``tolerance``, in first steps: the estimate is the leading
#: term of the error, good while the step is short against the system's time scales
MAX_STEP = 10.0
#: the estimators (module docstring); by default extrapolated on fixed steps, midpoint
#: with ``tolerance``
METHODS = ("extrapolated", "midpoint")
#: how the messages of :func:`.recorder.count_steps` name an output grid's arguments
GRID_NAMES = {"stop_time": "--stop-time", "step": "--output-grid"}
#: the loop modes: ``iterate`` (fixed point, Newton fallback) or ``lag`` (one sweep)
LOOP_MODES = ("iterate", "lag")
#: the keys of a run's summary (:meth:`Run.summary`), in the result dict, JSON and sidecar
SUMMARY_KEYS = (
    "steps_accepted",
    "steps_rejected",
    "steps_at_min_step_over_tolerance",
    "step_min_s",
    "step_max_s",
    "max_error_estimate",
    "max_error_per_s",
    "mean_error_per_s",
    "error_estimate_sum",
    "error_estimate",
    "step_control",
    "error_tolerance",
    "warn_error_per_s",
    "error_over_warn_tolerance",
    "loops",
    "notes",
)


class CouplingErrorWarning(UserWarning):
    """The Python API's warning about a run's coupling error or its step-size control
    (the lines of :func:`warnings`, and a first step clipped into [min_step, max_step])."""


def exact_time(t0: float, k: int, h: float) -> float:
    """``t0 + k h`` as the decimals the times are written in give it (``repr``: 199 steps
    of 0.025 from 0 end at 4.975, not at 4.9750000000000005), correctly rounded; no drift
    from repeated addition."""
    a, b, d = _grid_line(t0, h)
    return (a + k * b) / d  # int / int: correctly rounded (what float(Fraction) does)


@functools.lru_cache(maxsize=64)
def _grid_line(t0: float, h: float) -> tuple[int, int, int]:
    """Integers (a, b, d) with t0 + k h = (a + k b) / d exactly, t0 and h as their
    ``repr`` decimals (the Fraction sum of :func:`exact_time`, without a Fraction a step)."""
    x, y = Fraction(repr(t0)), Fraction(repr(h))
    return x.numerator * y.denominator, y.numerator * x.denominator, x.denominator * y.denominator


def _number(value, what: str) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if not (ok and math.isfinite(value) and value > 0):
        raise MasterError(f"{what} {value!r}: give a positive, finite number")
    return float(value)


class Control:
    """The options of one run (checked); :meth:`for_system` adapts them to the FMUs."""

    def __init__(self, step, tolerance, min_step, max_step, loops, output_grid, estimate):
        self.step, self.tolerance = step, tolerance
        self.min_step, self.max_step = min_step, max_step
        self.loops, self.output_grid, self.estimate = loops, output_grid, estimate
        self.max_rows: int | None = None
        self.requested = step  # the step asked for (``step``: the first one, clipped)
        #: what the run's summary tells (:func:`warnings`): a first step clipped
        self.notes: list[str] = []

    @property
    def fixed(self) -> bool:
        return self.tolerance is None

    @classmethod
    def checked(cls, step, tolerance=None, min_step=None, max_step=None, loops="iterate",
                output_grid=None, estimate=True) -> Control:  # fmt: skip
        """Refuse bad options before the system initializes (names as the command line's)."""
        if loops not in LOOP_MODES:
            raise MasterError(f"--loops {loops!r}: choose 'iterate' or 'lag'")
        if output_grid is not None:
            output_grid = _number(output_grid, "--output-grid")
        if estimate not in (True, False, *METHODS):
            raise MasterError(f"estimate {estimate!r}: give True, False or one of {METHODS}")
        if tolerance is None:
            if min_step is not None or max_step is not None:
                raise MasterError(
                    "--min-step/--max-step bound the controlled step: give --tolerance"
                )
            method = "extrapolated" if estimate is True else estimate
            return cls(step, None, None, None, loops, output_grid, method)
        tolerance = _number(tolerance, "--tolerance")
        if not estimate:
            raise MasterError("--tolerance needs the error estimate; do not turn it off")
        estimate = "midpoint" if estimate is True else estimate
        lo = _number(min_step, "--min-step") if min_step is not None else min(MIN_STEP, step)
        hi = _number(max_step, "--max-step") if max_step is not None else max(MAX_STEP * step, lo)
        if lo > hi:
            raise MasterError(f"--min-step {lo:g} s is above --max-step {hi:g} s; swap them")
        control = cls(min(max(step, lo), hi), tolerance, lo, hi, loops, output_grid, estimate)
        control.requested = step
        if control.step != step:  # clipped, as integrators clip their first step, with a note
            side = f"above --max-step {hi:g}" if step > hi else f"below --min-step {lo:g}"
            control.notes.append(f"--step {step:g} s (the first step) is {side} s: the run "
                                 f"starts with a step of {control.step:g} s")  # fmt: skip
        return control

    def for_system(self, system, say: Callable[..., None]) -> Control:
        """These options, or fixed steps without estimate when an FMU cannot save its state
        (a warning names it)."""
        if not self.estimate:
            return self
        cannot = [c for c in system.components if not c.md.coSimulation.canGetAndSetFMUstate]
        if not cannot:
            return self
        which = ", ".join(f"{c.name!r} ({c.path.name})" for c in cannot)
        h = self.requested  # (the step the run was counted in: recorder.count_steps)
        what = "fixed steps of " + (f"{h:g} s" if self.fixed else f"{h:g} s, "
                                   "no step-size control")  # fmt: skip
        say(f"component {which} cannot save its state (canGetAndSetFMUstate=\"false\"): "
            f"no coupling-error estimate; {what}", warning=True)  # fmt: skip
        fixed = Control(h, None, None, None, self.loops, self.output_grid, False)
        fixed.max_rows = self.max_rows
        return fixed

    def provenance(self) -> dict:
        return {
            "tolerance": self.tolerance,
            "min_step_s": self.min_step,
            "max_step_s": self.max_step,
            "loops": self.loops,
            "output_grid_s": self.output_grid,
            "error_estimate_method": self.estimate or None,
        }


class Snapshot:
    """The FMU states of ``comps`` and the master's book of every component at one time.
    ``shared``: components that took their step of the run already (an extrapolated
    re-take, :meth:`Run._attempt`): a restore that succeeds leaves their states as they
    are (the step after t) and gives them back the inputs the book says they hold; a
    restore after a failure puts every state back. ``free`` (kept as ``unsaved``): the
    declared-stateless components (no state saved: their outputs follow from their
    inputs), given back the inputs the book says they hold on every restore.

    "Given back" (issue 30): a component of either kind whose inputs the re-take's
    propagation changed is not written the book's inputs again (an fmi2SetReal per
    component and step, of values no step or read uses: the run's propagation writes it
    its inputs at t + h before it steps or is read); the book forgets them instead
    (:meth:`~.adapter.FMUComponent.forget_inputs`, the component dirty), so that
    propagation writes every input. Not under Jacobi coupling (its propagation reads
    every output before it writes an input) nor for a member of an algebraic loop (its
    first sweep may read a member before it writes its inputs): those are written back.
    ``write_back = True`` is the old path, the reference the tests compare it with, bit
    for bit. A component held at the inputs it holds keeps its outputs read at t if it is
    declared stateless (a step changes none of them)."""

    #: put the book's inputs back with an fmi2SetReal (True: the old path, see above)
    write_back = False

    def __init__(self, system, comps, free=()):
        self.system, self.time = system, system.time
        self.states = [(c, c.save_state(system.time)) for c in comps]
        self.book = [
            (c, list(c.out_val), list(c.carried), c._last_in, c.held, c.dirty)
            for c in system.components
        ]
        self.shared: list = []
        self.unsaved = list(free)

    def restore(self, states: bool = True) -> None:
        keep = self.shared
        if states:
            for comp, state in self.states:
                if comp not in keep:
                    comp.restore_state(state, self.time)
        put = keep + [c for c in self.unsaved if c not in keep]  # the inputs to put back
        now = [comp._last_in for comp in put]  # what the re-take's propagation wrote
        for comp, out_val, carried, last_in, held, dirty in self.book:
            comp.out_val[:] = out_val  # in place: the inputs' sources refer to this list
            comp.carried[:] = carried
            comp._last_in, comp.held, comp.dirty = last_in, held, dirty
        for comp in keep:  # it stepped: its outputs at t + h are still to be read
            comp.dirty = comp.step_dirties
        system = self.system
        back = self.write_back or system.algorithm == "jacobi"
        looped = [system.components[c] for grp in system.loops for c in grp]
        for comp, wrote in zip(put, now, strict=True):
            want = comp._last_in
            if want is not None and not _identical(wrote, want):
                if back or comp in looped:
                    comp._in_val[:] = want
                    comp.write_reals(comp._in_vr, comp._in_val)
                else:  # the next propagation writes them all (class docstring)
                    comp._last_in = None
                    comp.dirty = True
        self.system.time = self.time

    def fail_safe(self) -> None:
        """The next restore puts every state back (the block failed)."""
        self.shared = []

    def free(self) -> None:
        for comp, state in self.states:
            comp.free_state(state, self.time)
        self.states = []


def _identical(a: list[float] | None, b: list[float]) -> bool:
    """``a`` holds the floats of ``b`` bit for bit (a signed zero too)."""
    if a is None or a != b:
        return False
    if 0.0 in b:
        return all(math.copysign(1.0, x) == math.copysign(1.0, y) for x, y in zip(a, b))
    return True


@contextlib.contextmanager
def _restoring(system, snap: Snapshot, guarded: bool = True):
    """``snap`` restored after the block, also when it fails or is interrupted (the system
    is then where the run is, not where a re-take left it); the block's failure is the
    one told."""
    restore = (lambda: system._guarded("restoring the FMU states", snap.restore)) if guarded \
        else snap.restore  # fmt: skip
    try:
        yield
    except BaseException:
        snap.fail_safe()
        with contextlib.suppress(MasterError):
            restore()
        raise
    restore()


def _on_line(start: list, end: list, w: float) -> list:
    """Per component, the inputs ``a + w (b - a)`` between its inputs ``a`` in ``start``
    and ``b`` in ``end`` (None where either is unknown)."""
    return [
        None if a is None or b is None else [x + w * (y - x) for x, y in zip(a, b, strict=True)]
        for a, b in zip(start, end, strict=True)
    ]


def _clip(held: list, bounds: list) -> list:
    """``held`` (per component, inputs or None) inside the declared bounds of each input:
    ``max(lo, min(hi, v))``, a side without a bound left out. (The builtins written out:
    ``min(hi, v)`` is ``v if v < hi else hi``, ``max(lo, x)`` is ``x if x > lo else lo``,
    the same value in every case, a signed zero and NaN too; a call of either costs more
    than the rest of the line.)"""
    out = []
    for vs, lims in zip(held, bounds, strict=True):
        if vs is not None:
            if len(vs) != len(lims):
                raise ValueError("held inputs and their bounds differ in length")
            vs = [v if hi is None or v < hi else hi for v, (_, hi) in zip(vs, lims)]
            vs = [v if lo is None or v > lo else lo for v, (lo, _) in zip(vs, lims)]
        out.append(vs)
    return out


def factor(rate: float, tolerance: float, fmax: float) -> float:
    """The step's factor from its error per unit step: min(fmax, max(FMIN, SAFETY
    (tol/rate)^(1/p))) (the rate is O(h^p))."""
    if rate <= 0.0:
        return fmax
    return min(fmax, max(FMIN, SAFETY * (tolerance / rate) ** (1.0 / ORDER)))


class Run:
    """The steps of one run of ``system`` recording ``names`` (see the module docstring);
    :meth:`advance` takes one accepted step and returns the recorded row after it."""

    #: an extrapolated re-take steps an FMU held at the inputs it holds once, as the run's
    #: step (False: every FMU steps twice but the stateless ones ``skip_stateless`` skips,
    #: the reference the tests compare it with)
    share_steps = True
    #: a declared-stateless FMU (:attr:`.adapter.FMUComponent.stateless`) is not saved,
    #: restored or stepped again by the estimate's re-take and the rollback: its outputs
    #: follow from the inputs the propagation gives it (False: treated as any FMU, the
    #: reference the tests compare it with, bit for bit)
    skip_stateless = True

    def __init__(self, system, names: list[str], units: dict[str, str], control: Control):
        self.system, self.names, self.control = system, list(names), control
        self.units = {n: header_unit(units.get(n)) for n in names}  # pint's syntax
        self.t0 = system.time
        self.h = control.step
        self.fmax = FMAX
        self.accepted = self.rejected = self.over_at_min = 0
        self.smallest = self.largest = None
        n = len(self.names)
        self.err_max, self.err_time = [0.0] * n, [math.nan] * n
        self.scaled_max = [0.0] * n
        self.estimated = 0
        self.err_sum = self.rate_max = 0.0
        self.previous = None  # (inputs at the last point, the last step) once stepped
        self._diffs = None  # (|d_i|, scaled |d_i|) of the last step's estimate
        if control.estimate:
            #: the re-take's row: taken as the run's rows are (:func:`.recorder.row_getter`:
            #: the connected outputs as the propagation read them, the others read)
            self.direct = system.recorder(self.names)
            skip = self.skip_stateless
            #: the declared-stateless FMUs (none without ``skip_stateless``)
            self.free = [c for c in system.components if skip and c.stateless]
            #: the FMUs a midpoint re-take restores and steps again
            self.retaken = [c for c in system.components if c.in_names and c not in self.free]
            #: the FMUs whose state is saved at t (a midpoint re-take's, or every one)
            self.saved = [c for c in system.components if c not in self.free]
            #: per component, the declared (min, max) of each connected input: an
            #: extrapolated input is kept inside them (the FMU would refuse it)
            self.bounds = [
                [(bound(c.vars[n].min), bound(c.vars[n].max)) for n in c.in_names]
                for c in system.components
            ]

    # ------------------------------------------------------------------ stepping
    def step_size(self, stop: float) -> float:
        """The next step: the fixed one, or the controlled one cut to end on ``stop``."""
        if self.control.fixed:
            return self.control.step
        t, h = self.system.time, self.h
        left = stop - t
        if h >= left * (1.0 - 1e-9):
            return left
        if 2.0 * h > left:  # no sliver of a last step: two halves
            return max(left / 2.0, min(self.control.min_step, left))
        return h

    def advance(self, getter, k: int, stop: float) -> list[float]:
        """One accepted step (retried after each rejection); the row of ``getter()``.
        ``system.step_history``, if a list, gets (t, h, scaled error or None, accepted)
        of every step tried."""
        system, c = self.system, self.control
        while True:
            h, t = self.step_size(stop), system.time
            snap = None
            if c.estimate:  # every FMU steps twice, except in a midpoint run of fixed steps
                save = self.retaken if c.fixed and not self._extrapolating() else self.saved
                snap = system._guarded("saving the FMU states", Snapshot, system, save,
                                       self.free)  # fmt: skip
            try:
                row, err, row1 = self._attempt(getter, snap, t, h, k, stop)
            except BaseException:
                if snap is not None:
                    with contextlib.suppress(MasterError):  # the first failure is the one told
                        system._guarded("freeing the FMU states", snap.free)
                raise
            rate = None if err is None else err * T_REF / h  # the error per unit step
            done = err is None or c.fixed or rate <= c.tolerance
            if not done and h <= c.min_step * (1.0 + 1e-12):
                self.over_at_min += 1
                done = True
            if system.step_history is not None:
                system.step_history.append((t, h, err, done))
            if not done:
                system._guarded("the rollback", snap.restore)
                self.rejected += 1
                self.h = max(c.min_step, h * factor(rate, c.tolerance, 1.0))
                self.fmax = 1.0
            if snap is not None:
                system._guarded("freeing the FMU states", snap.free)
            if done:
                break
        if err is not None:
            self._keep(row, row1, system.time)
            self.err_sum += err
            self.rate_max = max(self.rate_max, rate)
            if not c.fixed:
                self.h = min(c.max_step, max(c.min_step, h * factor(rate, c.tolerance, self.fmax)))
                self.fmax = FMAX
        self.accepted += 1
        self.smallest = h if self.smallest is None else min(self.smallest, h)
        self.largest = h if self.largest is None else max(self.largest, h)
        return row

    def _extrapolating(self) -> bool:
        return self.control.estimate == "extrapolated" and self.previous is not None

    def _attempt(self, getter, snap, t: float, h: float, k: int, stop: float):
        """The ZOH step from t by h and, with ``snap``, its re-take (before it when
        extrapolated, after it at the midpoint): (row, scaled error or None, the
        re-take's row or None)."""
        system = self.system
        u_n = [comp._last_in for comp in system.components]
        row1 = None
        stepped = None  # (None: every FMU) the FMUs the run's step below steps
        extrapolating = snap is not None and self._extrapolating()
        if extrapolating:
            u_p, h_p = self.previous
            w = h / (2.0 * h_p)  # u(t + h/2) on the line through u(t - h_p) and u(t)
            held = _clip(_on_line(u_n, u_p, -w), self.bounds)
            # an FMU held at the inputs it holds (or with none known) steps in the re-take
            # as in the run: that step is taken once, as the run's, before the re-take
            shared, stepped = [], []
            free = self.free
            for comp, v, u in zip(system.components, held, u_n, strict=True):
                same = self.share_steps and (v is None or _identical(v, u)) or comp in free
                (shared if same else stepped).append(comp)
            snap.shared = shared
            with _restoring(system, snap):
                system._guarded("the communication step", system.do_steps, shared, t, h)
                if stepped:
                    row1 = system._guarded("the error estimate", self._held_step, t, h, held,
                                           stepped)  # fmt: skip
        system.step(h, stepped)
        if self.control.fixed:
            system.time = exact_time(self.t0, k, h)  # no drift from repeated addition
            if abs(system.time - stop) <= 1e-9 * max(1.0, abs(stop)):
                system.time = stop  # (the step divides the run to 1e-9: count_steps)
        else:
            system.time = stop if h == stop - t else t + h
        row = getter()
        self.previous = (u_n, h)
        if snap is None:
            return row, None, None
        if extrapolating and row1 is None:  # no FMU held at other inputs: no error
            row1 = row
        elif row1 is None:
            row1 = system._guarded("the error estimate", self._retake, t, h, u_n, snap)
        return row, self._error(row, row1), row1

    def _retake(self, t: float, h: float, u_n: list, snap: Snapshot) -> list[float]:
        """The step from ``snap`` again with midpoint-held inputs; its row at t + h. The
        states and book after the ZOH step are put back (module docstring)."""
        system = self.system
        after = Snapshot(system, self.retaken, self.free)
        try:
            with _restoring(system, after, guarded=False):
                for comp, state in snap.states:
                    if comp.in_names:
                        comp.restore_state(state, t)
                held = _on_line(u_n, [c._last_in for c in system.components], 0.5)
                settled = [c for c in system.components if not c.in_names]
                return self._held_step(t, h, held, self.retaken, settled)
        finally:
            with contextlib.suppress(MasterError):  # (a failure is told by _restoring)
                after.free()

    def _held_step(self, t: float, h: float, held: list, stepped: list,
                   settled: list = ()) -> list[float]:  # fmt: skip
        """The FMUs ``stepped`` step from t by h with their inputs held at ``held`` (per
        component of the system, None: as they are), then the values are propagated at
        t + h; the recorded row. The others stepped already (``settled``: and hold their
        values at t + h: an FMU without connected input in a midpoint re-take, whose step
        does not depend on the coupling)."""
        system = self.system
        for comp in settled:
            comp.dirty = False
        retaken = set(stepped)
        for comp, values in zip(system.components, held, strict=True):
            if comp in retaken and comp.in_names and values is not None:
                comp._in_val[:] = values
                comp.write_reals(comp._in_vr, comp._in_val)
                comp._last_in = None  # the propagation writes them again
        system.time = t
        system.loop_stats.paused = True
        loggers = [comp.logger for comp in system.components]
        for comp in system.components:  # a warning of the re-take is not the run's
            comp.logger = None
        try:
            for comp in stepped:
                comp.do_step(t, h)
            system.time = t + h
            system.after_step()
            return self.direct()
        except FMUStatusError as exc:
            raise exc.located(t, h) from None
        finally:
            system.loop_stats.paused = False
            for comp, logger in zip(system.components, loggers, strict=True):
                comp.logger = logger

    def _error(self, row: list[float], row1: list[float]) -> float:
        """The step's scaled error (module docstring; NaN if one output's is); the
        per-output maxima are kept by :meth:`_keep` once the step is accepted."""
        if row1 is row:  # (no FMU re-taken: the same step)
            self._diffs = None
            return 0.0
        if len(row1) != len(row):
            raise ValueError("the re-take's row and the step's differ in length")
        # |y1 - y| and |y1 - y| / max(|y|, ABS_FLOOR) per output (max(a, f) written out as
        # f if f > a else a: the builtin's call costs more than the rest of the line)
        diffs = list(map(abs, map(sub, row1, row)))
        f = ABS_FLOOR
        scaled = [d / (f if f > a else a) for d, a in zip(diffs, map(abs, row))]
        self._diffs = diffs, scaled
        total = sum(scaled)  # (NaN if one is: they are >= 0)
        return total if total != total else max(scaled, default=0.0)

    def _keep(self, row: list[float], row1: list[float], t: float) -> None:
        """The per-output maxima after the accepted step (from the last :meth:`_error`)."""
        self.estimated += 1
        if self._diffs is None:
            return
        diffs, scaled = self._diffs
        err_max, err_time = self.err_max, self.err_time
        at = range(len(diffs))
        for i in compress(at, map(gt, diffs, err_max)):  # a new largest (NaN: none)
            err_max[i], err_time[i] = diffs[i], t
        scaled_max = self.scaled_max
        for i in compress(at, map(gt, scaled, scaled_max)):
            scaled_max[i] = scaled[i]

    # ------------------------------------------------------------------ summary
    def summary(self, loops) -> dict:
        """What the run's JSON and sidecar report of its steps, errors and loops."""
        c = self.control
        est = None
        if c.estimate and self.estimated:
            est = {
                n: {
                    "max": self.err_max[i],
                    "time_s": self.err_time[i] if self.err_max[i] > 0 else None,
                    "unit": self.units[n],
                    "max_scaled": self.scaled_max[i],
                }
                for i, n in enumerate(self.names)
            }
        worst = max(self.scaled_max, default=0.0) if est is not None else None
        limit = WARN_TOLERANCE if c.fixed else c.tolerance
        rate = self.rate_max if est is not None else None
        span = (self.system.time - self.t0) / T_REF
        mean = self.err_sum / span if est is not None and span > 0 else None
        return {
            "steps_accepted": self.accepted,
            "steps_rejected": self.rejected,
            "steps_at_min_step_over_tolerance": self.over_at_min,
            "step_min_s": self.smallest,
            "step_max_s": self.largest,
            "max_error_estimate": worst,
            "max_error_per_s": rate,
            "mean_error_per_s": mean,
            "error_estimate_sum": self.err_sum if est is not None else None,
            "error_estimate": est or {},
            "step_control": not c.fixed,
            "error_tolerance": c.tolerance,
            "warn_error_per_s": limit if c.estimate else None,
            "error_over_warn_tolerance": bool(mean is not None and mean > limit),
            "loops": loops.summary(),
            "notes": list(c.notes),
        }


def warnings(s: dict) -> list[str]:
    """What the command line says on stderr about a run's summary ``s`` (:meth:`Run.summary`;
    the Python API warns the same lines, its arguments' names for the flags)."""
    out = list(s.get("notes") or [])
    if s.get("error_over_warn_tolerance"):
        est = s["error_estimate"]
        name = max(est, key=lambda n: est[n]["max_scaled"])
        e = est[name]
        which = "--tolerance" if s.get("step_control") else "the warning threshold"
        out.append(
            f"estimated coupling error {s['mean_error_per_s']:.3g} per second of simulated "
            f"time on average (mean_error_per_s: the steps' estimated local errors, each the "
            f"largest |error| / max(|value|, 1 unit) over the outputs, add up to "
            f"{s['error_estimate_sum']:.3g} over the run), above {which} "
            f"{s['warn_error_per_s']:g} per second (warn_error_per_s); the largest of one step "
            f"{s['max_error_per_s']:.3g} per second (max_error_per_s); the largest on one "
            f"output: {name}, {e['max']:.3g} {e['unit']} at t = {fmt_t(e['time_s'])} s; give a "
            + ("smaller --min-step" if s.get("step_control") else "smaller --step, or --tolerance")
        )
    if s.get("steps_at_min_step_over_tolerance"):
        out.append(
            f"{s['steps_at_min_step_over_tolerance']} steps at --min-step kept an estimated "
            f"error per second above --tolerance {s['error_tolerance']:g}; give a smaller "
            "--min-step"
        )
    return out
