"""The public Python API of ftv (re-exported by ``import ftv``).

Open an SSP system of FMUs, set and read its variables, step it, simulate it into a
:class:`pandas.DataFrame`, trim it in a flight phase of the seed; run a study; write the
paper's report::

    import ftv

    with ftv.open_system("ssp/CTAT.ssp") as system:
        trim = system.trim("cruise", speed="288 km/h")
        print(trim.feasible, trim.to_dict()["tv_pitch_left_deg"])
        df = system.fly(trim, duration=15.0, step=0.01, record=["airframe.alpha"])
        print(df["airframe.alpha"].iloc[-1], df.attrs["units"]["airframe.alpha"])

Names are ``component.variable`` as in the SSP (``airframe.alpha``, ``controls.throttle_L_cmd``);
values are SI (angles in rad) unless a unit is given. Quantities such as ``"288 km/h"``,
``"30 deg"`` or ``"2 deg/s"`` are accepted wherever a condition is asked for; a bare number is
SI. Errors are :class:`ValueError` or :class:`RuntimeError` subclasses (:class:`TypeError`
for an argument of the wrong type) whose message names the file, component or variable and
the fix, and the argument as it was given (``stop_time``, ``swaps['coflow_map']``,
``parameters['airframe.m']``), not the command line's flag.

Time: one clock, the system's (:attr:`System.time`); ``stop_time`` is a time on it,
``duration`` a length of time, in :meth:`System.simulate` and :meth:`System.fly` alike.
"""

from __future__ import annotations

import contextlib
import math
import re
import warnings as _warnings
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from .builder.default_system import default_ssp

__all__ = ["System", "TrimPoint", "calibrate", "open_system", "paper", "run_study"]


def _quantity(value, unit: str, what: str) -> float:
    """A trim condition in SI; a bare angle (or angular rate) is refused, as on the
    command line: 30 could be degrees or radians."""
    from .units import UnitError, parse_quantity

    if isinstance(value, bool):
        raise ValueError(f"{what} = {value!r}: give a number (SI) or a quantity such as '80 m/s'")
    try:
        return parse_quantity(value, None if unit == "1" else unit, bare_angles=False)
    except (UnitError, ValueError, TypeError) as exc:
        raise ValueError(_said_once(what, value, str(exc))) from None


def _said_once(what: str, value, msg: str) -> str:
    """``what = value: msg`` with the value said once: the parser's message may begin
    with it (``30: give the unit...``) or quote it (``cannot read 'x' as...``)."""
    shown = repr(value)
    if msg.startswith(shown + ": "):
        msg = msg[len(shown) + 2 :]
    elif shown in msg:
        return f"{what}: {msg}"
    return f"{what} = {shown}: {msg}"


def _plausible(value: float, what: str) -> float:
    """Refuse a condition outside its plausible range (before any FMU runs)."""
    from .trim.phases import CONDITIONS  # units and ranges: the phase registry
    from .units import from_si

    c = CONDITIONS[what]
    lo, hi, open_lo, open_hi, shown = c.low, c.high, c.open_low, c.open_high, c.unit_shown
    bad_lo = value <= lo if open_lo else value < lo
    bad_hi = value >= hi if open_hi else value > hi
    if not math.isfinite(value) or bad_lo or bad_hi:
        br = ("(" if open_lo else "[") + f"{from_si(lo, shown):g}, {from_si(hi, shown):g}"
        br += ")" if open_hi else "]"
        raise ValueError(
            f"{what} = {from_si(value, shown):.6g} {shown}: outside the plausible range "
            f"{br} {shown}"
        )
    return value


#: how the API's messages name the arguments of a run (the master's default: the CLI's flags)
_RUN_NAMES = {"stop_time": "stop_time =", "step": "step =", "out": "out ="}

#: a master message that begins with a command-line flag -> the API argument it stands for
_FLAG_WORDS = (
    (re.compile(r"^--swap (?P<key>[^=\s]+)=\.\.\.: "), "swaps[{key!r}]: "),
    (re.compile(r"^--swap (?P<key>[^=\s]+)=(?P<value>.*?): "), "swaps[{key!r}] = {value!r}: "),
    (re.compile(r"^swap (?P<key>[^=\s]+)=(?P<value>.*?): "), "swaps[{key!r}] = {value!r}: "),
    (re.compile(r"^--set (?P<key>\S+): "), "parameters[{key!r}]: "),
    (re.compile(r"^--stop-time (?P<value>\S+)"), "stop_time = {value}"),
    (re.compile(r"^--step (?P<value>\S+)"), "step = {value}"),
    (re.compile(r"^--out (?P<value>\S+)"), "out = {value}"),
    (re.compile(r"^--(?P<flag>tolerance|min-step|max-step|loops|output-grid) "), "{flag} = "),
    (re.compile(r"^--(?P<flag>tolerance|min-step|max-step|loops|output-grid)(?=/)"), "{flag}"),
)


def _api_words(msg: str) -> str:
    """A master message in the API's words: a leading ``--swap C=F``, ``--set K``,
    ``--stop-time``, ``--step`` or ``--out`` (the command line's flags, as the master names
    its inputs) becomes the argument the caller gave (``swaps['C']``, ``parameters['K']``,
    ``stop_time``...). Any other message is returned as it is."""
    for pattern, words in _FLAG_WORDS:
        m = pattern.match(msg)
        if m:
            rest = msg[m.end() :]
            if words.startswith("out"):  # the fix it names is the same argument
                rest = rest.replace("give another --out", "give another out")
            found = m.groupdict()
            if "flag" in found:  # a run option: every flag in the message is its argument
                found["flag"] = found["flag"].replace("-", "_")
                rest = re.sub(r"--([a-z-]+)", lambda f: f.group(1).replace("-", "_"), rest)
            return words.format(**found) + rest
    return msg


@contextlib.contextmanager
def _in_api_words():
    """Errors raised inside, told in the API's words (:func:`_api_words`); same type. An
    FMU's error that a Ctrl-C caused (the signal's exception raised in the FMU's code) is
    the KeyboardInterrupt it was, with the master's message (the rows kept, if any)."""
    from .master.errors import MasterError, interruption

    try:
        yield
    except (ValueError, RuntimeError, OSError) as exc:
        if exc.args and isinstance(exc.args[0], str):
            said = _api_words(exc.args[0])
            if said != exc.args[0]:
                exc.args = (said, *exc.args[1:])
        if isinstance(exc, MasterError) and interruption(exc):
            raise KeyboardInterrupt(str(exc)) from exc
        raise


def _mapping(value, what: str, example: str) -> dict:
    """``value`` as a dict of str keys; TypeError naming the argument otherwise."""
    if value is None:
        return {}
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise TypeError(
            f"{what}={value!r}: give a dict with one entry per name, e.g. {what}={example}"
        )
    return dict(value)


def _names(record, what: str = "record") -> list[str] | None:
    """``record`` as a list of ``component.variable`` names (None: every output). A single
    string is refused: it would be read one character at a time."""
    if record is None:
        return None
    if isinstance(record, str | bytes) or not isinstance(record, Iterable):
        e_g = [record] if isinstance(record, str) else ["airframe.alpha", "airframe.V"]
        raise TypeError(
            f"{what}={record!r}: give a list of names component.variable, e.g. {what}={e_g!r}"
        )
    names = list(record)
    bad = [n for n in names if not isinstance(n, str)]
    if bad:
        raise TypeError(f"{what}: {bad[0]!r} is not a name; give names component.variable")
    return names


def _run_span(method: str, t0: float, stop_time, duration) -> float:
    """The stop time of a run that starts at ``t0`` (s, the system's clock), from exactly
    one of ``stop_time`` (a time on that clock) and ``duration`` (s from ``t0``)."""
    if (stop_time is None) == (duration is None):
        which = "not both" if stop_time is not None else "one of them"
        raise ValueError(
            f"{method}(): give stop_time= (the time on the system's clock, System.time, at "
            f"which the run ends) or duration= (how long it runs, s), {which}"
        )
    if duration is not None:
        d = _quantity(duration, "s", "duration")
        if not (d > 0 and math.isfinite(d)):
            raise ValueError(f"duration = {d:g} s: give a positive, finite time")
        return t0 + d
    stop = _quantity(stop_time, "s", "stop_time")
    if not math.isfinite(stop):
        raise ValueError(f"stop_time = {stop:g} s: give a finite time")
    if not stop > t0:
        if method == "fly":
            raise ValueError(
                f"fly(stop_time={stop:.10g}): a flight starts at the system's start time "
                f"t = {t0:.10g} s (where the trim puts it); give a later stop_time, or a "
                "duration="
            )
        if stop > 0:
            fix = (
                f"stop_time is a time on that clock, not a duration: to run {stop:.10g} s "
                f"more, give duration={stop:.10g} (or stop_time={t0 + stop:.10g})"
            )
        else:
            fix = "give a stop_time after it, or a duration="
        raise ValueError(
            f"{method}(stop_time={stop:.10g}): the system's clock is already at "
            f"t = {t0:.10g} s (System.time; a run goes on from where the last one ended); {fix}"
        )
    return stop


def _checked_run(t0: float, stop: float, step: float, out, controlled: bool = False) -> None:
    """The master's checks of a run (step divides, unless ``controlled`` (a tolerance),
    count bounded, out a file), in the API's words, before anything runs."""
    from .master import recorder

    try:
        recorder.check_step_args(stop, step, out, names=_RUN_NAMES)
        if not controlled:
            recorder.count_steps(t0, stop, step, names=_RUN_NAMES)
    except RuntimeError as exc:
        raise ValueError(str(exc)) from None


class TrimPoint:
    """The result of :meth:`System.trim`: feasible or not, why, and every trimmed value.

    ``to_dict()`` gives the same keys as ``ftv trim --json`` (degrees, percent and SI, as the
    key names say). ``controls`` (SI, the Controls outputs) and ``state`` (the 12 airframe
    states, SI) are what :meth:`System.fly` starts from.
    """

    def __init__(self, result, min_air=None):
        from .trim import api as _trim

        self._result = result
        #: a minimum-air trim's ``MinAirResult`` (``trim(..., minimize=...)``), else None
        self.min_air = min_air
        self._report = _trim.report_min_air(min_air) if min_air else _trim.report(result)

    @property
    def feasible(self) -> bool:
        """True if the trim converged with every control and state within its range."""
        return bool(self._report["feasible"])

    @property
    def limiting(self) -> str | None:
        """What stops an infeasible trim (``throttle``, a co-flow map's maximum, ``alpha``,
        a residual), or None."""
        return self._report["limiting"]

    @property
    def message(self) -> str:
        return str(self._report["message"] or "")

    @property
    def controls(self) -> dict[str, float]:
        return dict(self._result.controls)

    @property
    def state(self) -> list[float]:
        return list(self._result.state)

    def to_dict(self) -> dict[str, Any]:
        """The trim as a JSON-ready dict (the keys of ``ftv trim --json``)."""
        return dict(self._report)

    def __str__(self) -> str:
        from .trim import api as _trim

        return _trim.format_report(self._report)

    def __repr__(self) -> str:
        r = self._report
        return (
            f"TrimPoint({r['phase']!r}, V={r['V_m_s']:.3f} m/s, feasible={self.feasible}, "
            f"limiting={self.limiting!r})"
        )


class System:
    """An SSP system of FMUs loaded in this process (use :func:`open_system`).

    A context manager: ``with ftv.open_system(...) as s:``; :meth:`close` frees the FMUs and
    the work directory. The system is initialized (parameter sets applied, initialization
    mode entered) on first use; :meth:`step` and :meth:`simulate` then leave initialization.
    """

    def __init__(self, ssp, variant=None, swaps=None, parameters=None, **options):
        from .master.system import CoSimSystem

        parameters = _mapping(parameters, "parameters", "{'airframe.m': '50 kg'}")
        swaps = _mapping(swaps, "swaps", "{'coflow_map': 'my_map.fmu'}")
        with _in_api_words():
            self._sys = CoSimSystem(ssp, variant, parameters=parameters, swaps=swaps, **options)
        self._units = dict(self._sys.output_names())

    # -- life cycle -----------------------------------------------------------------
    def __enter__(self) -> System:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Free every FMU and remove the work directory (idempotent)."""
        self._sys.close()

    @property
    def time(self) -> float:
        """The current simulation time (s)."""
        return self._sys.time

    @property
    def components(self) -> list[str]:
        """The component names of the system (``airframe``, ``engine``, ...)."""
        return list(self._sys.index)

    @property
    def units(self) -> dict[str, str]:
        """Every output connector ``component.variable`` with its unit."""
        return dict(self._units)

    def provenance(self) -> dict:
        """What the system loaded (FMUs with GUIDs and SHA-256, parameter values...)."""
        return self._sys.provenance()

    def _ready(self) -> None:
        if self._sys.mode == "closed":
            raise RuntimeError("the system is closed; open it again with ftv.open_system")
        if self._sys.mode == "instantiated":
            with _in_api_words():  # the parameters are applied now
                self._sys.initialize()

    # -- variables ------------------------------------------------------------------
    def get(self, name: str) -> float:
        """The value of ``component.variable`` (SI unit of the FMU variable)."""
        self._ready()
        if self._sys.mode == "initialization":
            self._sys.propagate()
        return self._sys.get(name)

    def set(self, name: str, value, unit: str | None = None) -> None:
        """Set ``component.variable`` to ``value`` (in ``unit``, or the variable's own; a
        string with a unit such as ``"50 kg"`` works too). A connected input is overwritten
        by its connection at the next propagation: set the source (e.g. ``controls.*_cmd``)."""
        self._ready()
        self._sys.set(name, value, unit)

    # -- time -----------------------------------------------------------------------
    def step(self, h: float) -> None:
        """Advance every FMU by ``h`` s (inputs held), then propagate the connections."""
        self._ready()
        if self._sys.mode == "initialization":
            self._sys.exit_initialization()
        h = _quantity(h, "s", "step")
        if not (h > 0 and math.isfinite(h)):
            raise ValueError(f"step h = {h!r} s must be a positive number")
        self._sys.step(h)

    def simulate(
        self,
        stop_time=None,
        step=0.01,
        record: list[str] | None = None,
        out=None,
        *,
        duration=None,
        tolerance: float | None = None,
        min_step=None,
        max_step=None,
        loops: str = "iterate",
        output_grid=None,
        estimate: bool | str = True,
    ):
        """Run the system on from its current time with communication step ``step`` (s); a
        DataFrame.

        **Time** (the same in :meth:`fly`): there is one clock, the system's
        (:attr:`time`, s; the SSP's start time when it is opened, 0 for the CTAT). Give
        either ``stop_time``, the time on that clock at which the run ends, or
        ``duration``, how long it runs (s). A run goes on from where the last one ended:
        after ``fly(trim, duration=10)`` the clock is at 10 s, and ``simulate(duration=5)``
        or ``simulate(stop_time=15)`` runs from 10 s to 15 s; ``simulate(stop_time=10)``
        is refused (nothing to run). The step must divide the run.

        Index: ``time`` [s] on that clock; columns: ``record`` (a list of names
        ``component.variable``; default every output; a single string is refused);
        ``df.attrs["units"]``: unit per column. ``out``: also write the CSV (with its
        ``.meta.json`` provenance sidecar). Argument errors name the argument
        (``stop_time``, ``step``, ``duration``, ``record``, ``out``). Ctrl-C ends the run
        with KeyboardInterrupt (also when it arrives inside an FMU's step); the rows so far
        stay in ``out``'s ``.partial`` file, with ``.error.txt`` saying where it stopped.

        **Coupling error** (``ftv.master.stepping``): every step's local coupling error is
        estimated (``estimate=False``: not; ``"midpoint"`` or ``"extrapolated"``: that
        re-take); ``tolerance`` (e.g. 1e-3 per second of simulated time, relative with a
        floor of 1 in each output's unit) controls the step between ``min_step`` and
        ``max_step`` (s; ``step`` is then the first one; default 1e-6 s and 10 ``step``),
        rejecting and retrying steps from the saved FMU states; ``output_grid`` (s): rows
        on that grid (linear interpolation); ``loops``: "iterate" (default; fixed point,
        Newton fallback) or "lag". ``df.attrs["run"]``: ``steps_accepted``,
        ``steps_rejected``, ``steps_at_min_step_over_tolerance``, ``step_min_s``,
        ``step_max_s``; the largest estimated error per output with its time and unit
        (``error_estimate``), the largest over the outputs (``max_error_estimate``, scaled:
        |error| / max(|value|, 1 unit)), the largest error per unit step
        (``max_error_per_s``, what ``tolerance`` bounds), the sum of the steps' errors
        (``error_estimate_sum``) and that sum per second of the run (``mean_error_per_s``);
        ``step_control``, ``error_tolerance`` (``tolerance``, None without),
        ``warn_error_per_s`` (``tolerance``, or 1e-3 on fixed steps) and
        ``error_over_warn_tolerance`` (``mean_error_per_s`` above ``warn_error_per_s``);
        the loops' convergence (``loops``); ``notes`` (a first step clipped into
        [``min_step``, ``max_step``]). A run over its ``warn_error_per_s``, with steps at
        ``min_step`` over the tolerance, or with a clipped first step warns
        (:class:`ftv.master.stepping.CouplingErrorWarning`, Python's ``warnings``: the
        lines ``ftv simulate`` prints).
        """
        names = _names(record)
        self._ready()
        t0 = self._sys.time
        stop = _run_span("simulate", t0, stop_time, duration)
        h = _quantity(step, "s", "step")
        _checked_run(t0, stop, h, out, controlled=tolerance is not None)
        opts = {
            "tolerance": tolerance,
            "loops": loops,
            "estimate": estimate,
            **{
                k: None if v is None else _quantity(v, "s", k)
                for k, v in (
                    ("min_step", min_step),
                    ("max_step", max_step),
                    ("output_grid", output_grid),
                )
            },
        }
        from .master.errors import MasterError
        from .master.stepping import Control

        try:  # refused before anything runs, as a ValueError naming the argument
            Control.checked(h, **opts)
        except MasterError as exc:
            raise ValueError(_api_words(str(exc))) from None
        with _in_api_words():
            res = self._sys.simulate(
                stop, h, out=out, record=names, progress=False, initialized=True, **opts
            )
        return self._frame(res)

    def start_from(self, trim: TrimPoint, **values) -> None:
        """Put the system at a trim point (its state and controls, in initialization mode),
        then set ``values`` (e.g. ``{"airframe.q_0": 0.03}``, a disturbance of the initial
        state); the next :meth:`step` starts the flight from there."""
        from .trim.api import plant_for

        if not isinstance(trim, TrimPoint) or not trim.feasible:
            raise ValueError("start_from() needs a feasible TrimPoint from System.trim")
        plant_for(self._sys).evaluate(trim._result.state, trim._result.controls)
        for name, value in values.items():
            self._sys.set(name.replace("__", "."), value)
        self._sys.propagate()

    def fly(
        self,
        trim: TrimPoint,
        duration=None,
        step=0.01,
        record: list[str] | None = None,
        *,
        stop_time=None,
    ):
        """Fly open-loop from a trim point (the seed's check runs); a DataFrame as
        :meth:`simulate`'s.

        The system is put back at its start time (the SSP's, 0 for the CTAT) in the trim's
        state, then runs for ``duration`` s, or up to ``stop_time`` on the system's clock
        (the time convention of :meth:`simulate`: give one of the two). The index is that
        clock, so it starts at the start time (time since the trim for the CTAT); the clock
        ends at the last row, where a following :meth:`simulate` goes on.
        """
        from .trim import api as _trim

        if not isinstance(trim, TrimPoint):
            raise TypeError("fly() needs the TrimPoint that System.trim returned")
        if not trim.feasible:
            raise ValueError(
                f"cannot fly from an infeasible trim (limiting: {trim.limiting}: {trim.message})"
            )
        names = _names(record)
        t0 = self._sys.structure.start_time  # where the trim puts the system back
        stop = _run_span("fly", t0, stop_time, duration)
        h = _quantity(step, "s", "step")
        _checked_run(t0, stop, h, None)
        with _in_api_words():
            res = _trim.check_flight(self._sys, trim._result, stop - t0, h, record=names)
        return self._frame(res)

    def _frame(self, res: dict):
        import pandas as pd

        names = res["names"]
        df = pd.DataFrame(res["rows"], columns=["time", *names]).set_index("time")
        df.attrs["units"] = {"time": "s", **{n: self._units.get(n, "1") for n in names}}
        if res.get("csv"):
            df.attrs["csv"] = res["csv"]
        from .master.stepping import SUMMARY_KEYS, CouplingErrorWarning, warnings

        df.attrs["run"] = {k: res[k] for k in SUMMARY_KEYS if k in res}
        for line in warnings(res):  # what the command line warns, the flags as arguments
            line = re.sub(r"--([a-z-]+)", lambda f: f.group(1).replace("-", "_"), line)
            _warnings.warn(line, CouplingErrorWarning, stacklevel=3)
        return df

    # -- trim -----------------------------------------------------------------------
    def trim(self, phase: str, **conditions) -> TrimPoint:
        """Trim the composed system in a phase: ``cruise``, ``transition``, ``pullup``,
        ``turn`` (the seed's), or ``custom``.

        Conditions (quantities with units, or SI numbers): ``speed`` (default 288 km/h),
        ``altitude`` (0 m), ``gamma`` (transition), ``bank`` (turn), ``pitch_rate`` and
        ``throttle`` (pull-up; default: the cruise trim's throttle). ``custom`` also takes
        ``free`` and ``residuals`` (lists of names) and ``fix`` (``{name: quantity}``).
        ``warm=False`` starts from the phase's first guess, not from an earlier trim.
        ``minimize="secondary-air"``: the trim with the least secondary air, the phase's
        redundant controls optimised and every slot on/off combination tried
        (:mod:`ftv.trim.min_air`; ``to_dict()`` then adds the objective, the air saved over
        the plain trim, the combination and the active constraints; a phase in which
        nothing is redundant raises ValueError). An infeasible trim is a result
        (``feasible`` False, ``limiting`` says why), not an exception.
        """
        from .trim import api as _trim
        from .trim.phases import CONDITIONS, PHASES

        warm = bool(conditions.pop("warm", True))
        minimize = conditions.pop("minimize", None)
        free = conditions.pop("free", None)
        residuals = conditions.pop("residuals", None)
        fix = conditions.pop("fix", None)
        unknown = set(conditions) - set(CONDITIONS)
        if unknown:
            raise ValueError(
                f"trim({phase!r}): unknown condition(s) {', '.join(sorted(unknown))}; choose "
                f"from {', '.join(sorted(CONDITIONS))} (custom: free, residuals, fix)"
            )
        kw = {"V": 80.0}
        for key, value in conditions.items():
            unit, arg = CONDITIONS[key].unit, CONDITIONS[key].argument
            kw[arg] = _plausible(_quantity(value, unit, key), key)
        self._ready()
        if minimize is not None:
            from .trim.min_air import MinAirError

            try:
                m = _trim.trim_min_air(self._sys, phase, kw.pop("V"), minimize, warm=warm, **kw)
            except MinAirError as exc:
                raise ValueError(str(exc)) from None
            return TrimPoint(m.result, m)
        if phase == "custom":
            if not free or not residuals:
                raise ValueError("trim('custom') needs free=[...] and residuals=[...]")
            fixed = {k: _quantity_any(v, f"fix {k}") for k, v in (fix or {}).items()}
            res = _trim.trim_custom(
                self._sys, kw["V"], kw.get("h", 0.0), list(free), list(residuals), fixed
            )
        elif phase in PHASES:
            res = _trim.trim_phase(self._sys, phase, warm=warm, **kw)
        else:
            raise ValueError(
                f"trim phase {phase!r} unknown; choose from {', '.join(PHASES)} or custom"
            )
        return TrimPoint(res)


def _quantity_any(value, what: str) -> float:
    from .units import UnitError, parse_quantity

    try:
        return parse_quantity(value)
    except (UnitError, ValueError) as exc:
        raise ValueError(_said_once(what, value, str(exc))) from None


def open_system(
    ssp: str | Path | None = None,
    variant: str | None = None,
    swaps: dict[str, str | Path] | None = None,
    parameters: dict[str, Any] | None = None,
    *,
    check_swaps: bool = True,
    **options,
) -> System:
    """Load an SSP system (``.ssp`` archive or unpacked folder; default the repository's
    ``ssp/CTAT.ssp``) and return a :class:`System`.

    ``variant``: an SSP variant (``tabulated-map``, ``external-air``, ...). ``swaps``:
    ``{"coflow_map": "my_map.fmu"}``, each FMU first checked against its slot's contract
    (:func:`ftv.builder.conformance.check_component`; ``check_swaps=False`` skips that check, the
    master still checks the connectors). ``parameters``: overrides
    ``{"airframe.m": "50 kg"}``. Both are dicts (anything else is a TypeError naming the
    argument); an error about one entry names it as given (``swaps['coflow_map']``,
    ``parameters['airframe.m']``). Other keyword ``options`` go to the master
    (``step_timeout``, ``algorithm``, ``log``).

    **An FMU is a program**: loading one runs its code in this process (README, security).
    """
    if ssp is None:
        ssp = default_ssp(env=False)
        if not ssp.exists():
            raise FileNotFoundError(
                f"{ssp} does not exist; build it with 'python build_fmus.py' or give an SSP"
            )
    swaps = _mapping(swaps, "swaps", "{'coflow_map': 'my_map.fmu'}")
    if swaps and check_swaps:
        from .builder.conformance import check_swaps as _check

        _check(swaps, label="swaps[{comp!r}] = {fmu!r}")
    return System(ssp, variant, swaps, parameters, **options)


def run_study(spec_or_path, out: str | Path, **options) -> dict:
    """Run (or resume) a study spec (a TOML path or a loaded spec) into ``out``; returns its
    summary (also in ``out/study.json``). ``options``: ``workers`` (0: in this process),
    ``scheduler`` (a Dask address), ``resume``, ``force``, ``progress`` ... as
    ``ftv study run``."""
    from .study.runner import run_study as _run

    return _run(spec_or_path, out, **options)


def calibrate(spec: str | Path, out: str | Path, **options) -> dict:
    """Update the uncertain inputs from a calibration spec's measurements and rerun the
    uncertainty study from the prior and the posterior, as ``ftv calibrate SPEC --out
    DIR`` (ftv/inference/run.py); returns posterior.json's content. ``options``: ``ssp``
    (default: the uncertainty study's system), ``samples`` (per case of the reruns),
    ``check_samples`` (importance-weighting draws), ``log`` (a function of one line)."""
    from .inference import calibrate as _calibrate

    return _calibrate(spec, out, **options)


def paper(out: str | Path, ssp: str | Path | None = None, quick: bool = False) -> Path:
    """Reproduce the seed's study on ``ssp`` (default the CTAT) and write ``out/report.md``
    with its figures and CSVs; returns the report's path. ``quick``: few points (tests)."""
    from .paper import paper as _paper

    return _paper(out, ssp, quick)
