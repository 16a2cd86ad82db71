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
SI. Errors are :class:`ValueError` or :class:`RuntimeError` subclasses whose message names
the file, component or variable and the fix.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .default_system import default_ssp

__all__ = ["System", "TrimPoint", "open_system", "paper", "run_study"]


def _quantity(value, unit: str, what: str) -> float:
    """A trim condition in SI; a bare angle (or angular rate) is refused, as on the
    command line: 30 could be degrees or radians."""
    from .units import UnitError, parse_quantity

    if isinstance(value, bool):
        raise ValueError(f"{what} = {value!r}: give a number (SI) or a quantity such as '80 m/s'")
    try:
        return parse_quantity(value, None if unit == "1" else unit, bare_angles=False)
    except (UnitError, ValueError, TypeError) as exc:
        raise ValueError(f"{what} = {value!r}: {exc}") from None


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


class TrimPoint:
    """The result of :meth:`System.trim`: feasible or not, why, and every trimmed value.

    ``to_dict()`` gives the same keys as ``ftv trim --json`` (degrees, percent and SI, as the
    key names say). ``controls`` (SI, the Controls outputs) and ``state`` (the 12 airframe
    states, SI) are what :meth:`System.fly` starts from.
    """

    def __init__(self, result):
        from .trim import api as _trim

        self._result = result
        self._report = _trim.report(result)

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

        self._sys = CoSimSystem(
            ssp, variant, parameters=dict(parameters or {}), swaps=dict(swaps or {}), **options
        )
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

    def simulate(self, stop_time, step, record: list[str] | None = None, out=None):
        """Run to ``stop_time`` (s) with communication step ``step`` (s); a DataFrame.

        Index: ``time`` [s]; columns: ``record`` (default every output), named
        ``component.variable``; ``df.attrs["units"]``: unit per column. ``out``: also write
        the CSV (with its ``.meta.json`` provenance sidecar).
        """
        self._ready()
        stop, h = _quantity(stop_time, "s", "stop_time"), _quantity(step, "s", "step")
        res = self._sys.simulate(stop, h, out=out, record=record, progress=False, initialized=True)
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

    def fly(self, trim: TrimPoint, duration, step=0.01, record: list[str] | None = None):
        """Fly open-loop from a trim point for ``duration`` s (the seed's check runs); a
        DataFrame as :meth:`simulate`'s, time from the trim's start."""
        from .trim import api as _trim

        if not isinstance(trim, TrimPoint):
            raise TypeError("fly() needs the TrimPoint that System.trim returned")
        if not trim.feasible:
            raise ValueError(
                f"cannot fly from an infeasible trim (limiting: {trim.limiting}: {trim.message})"
            )
        d, h = _quantity(duration, "s", "duration"), _quantity(step, "s", "step")
        res = _trim.check_flight(self._sys, trim._result, d, h, record=record)
        return self._frame(res)

    def _frame(self, res: dict):
        import pandas as pd

        names = res["names"]
        df = pd.DataFrame(res["rows"], columns=["time", *names]).set_index("time")
        df.attrs["units"] = {"time": "s", **{n: self._units.get(n, "1") for n in names}}
        if res.get("csv"):
            df.attrs["csv"] = res["csv"]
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
        An infeasible trim is a result (``feasible`` False, ``limiting`` says why), not an
        exception.
        """
        from .trim import api as _trim
        from .trim.phases import CONDITIONS, PHASES

        warm = bool(conditions.pop("warm", True))
        free = conditions.pop("free", None)
        residuals = conditions.pop("residuals", None)
        fix = conditions.pop("fix", None)
        unknown = set(conditions) - set(CONDITIONS)
        if unknown:
            raise ValueError(
                f"trim({phase!r}): unknown condition(s) {sorted(unknown)}; "
                f"choose from {sorted(CONDITIONS)} (custom: free, residuals, fix)"
            )
        kw = {"V": 80.0}
        for key, value in conditions.items():
            unit, arg = CONDITIONS[key].unit, CONDITIONS[key].argument
            kw[arg] = _plausible(_quantity(value, unit, key), key)
        self._ready()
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
            raise ValueError(f"trim phase {phase!r} unknown; choose from {PHASES} or 'custom'")
        return TrimPoint(res)


def _quantity_any(value, what: str) -> float:
    from .units import UnitError, parse_quantity

    try:
        return parse_quantity(value)
    except (UnitError, ValueError) as exc:
        raise ValueError(f"{what} = {value!r}: {exc}") from None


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
    (:func:`ftv.conformance.check_component`; ``check_swaps=False`` skips that check, the
    master still checks the connectors). ``parameters``: overrides
    ``{"airframe.m": "50 kg"}``. Other keyword ``options`` go to the master
    (``step_timeout``, ``algorithm``, ``log``).

    **An FMU is a program**: loading one runs its code in this process (README, security).
    """
    if ssp is None:
        ssp = default_ssp(env=False)
        if not ssp.exists():
            raise FileNotFoundError(
                f"{ssp} does not exist; build it with 'python build_fmus.py' or give an SSP"
            )
    if swaps and check_swaps:
        from .conformance import check_swaps as _check

        _check(swaps)
    return System(ssp, variant, swaps, parameters, **options)


def run_study(spec_or_path, out: str | Path, **options) -> dict:
    """Run (or resume) a study spec (a TOML path or a loaded spec) into ``out``; returns its
    summary (also in ``out/study.json``). ``options``: ``workers`` (0: in this process),
    ``scheduler`` (a Dask address), ``resume``, ``force``, ``progress`` ... as
    ``ftv study run``."""
    from .study.runner import run_study as _run

    return _run(spec_or_path, out, **options)


def paper(out: str | Path, ssp: str | Path | None = None, quick: bool = False) -> Path:
    """Reproduce the seed's study on ``ssp`` (default the CTAT) and write ``out/report.md``
    with its figures and CSVs; returns the report's path. ``quick``: few points (tests)."""
    from .paper import paper as _paper

    return _paper(out, ssp, quick)
