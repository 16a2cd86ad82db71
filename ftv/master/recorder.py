"""Recording a run: the values at each communication point, the CSV they stream to
(:class:`~.results.ResultWriter`), the progress bar, and what is kept when the run fails
(the rows so far, ``NAME.partial`` and ``NAME.error.txt``; also when the step timeout ends
the process).

The recorded connected outputs are the values the propagation just read from the FMUs
(bit for bit the FMUs' current values: nothing was set after they were read); so are the
recorded outputs nobody is connected to that the propagation can read with them, in the
same fmi2GetReal (:func:`carry_plan`: those that depend on no input, and those whose
inputs are final when the propagation reads the component; issue 30: 20 -> 15 fmi2GetReal
per step of the default system with the error estimate); the other recorded variables
take one fmi2GetReal per FMU and point.
"""

from __future__ import annotations

import contextlib
import math
from operator import itemgetter
from pathlib import Path

from .errors import FMUValueError, MasterError, fmt_t, interruption, step_hint
from .graph import WriteOnly
from .results import ResultWriter
from .stepping import exact_time
from .variables import ssp_type

#: refuse a run of more communication steps than this (a typo in --step, not a study)
MAX_STEPS = 100_000_000


#: how the command line names the arguments of a run (the Python API passes its own)
CLI_NAMES = {"stop_time": "--stop-time", "step": "--step", "out": "--out"}


def count_steps(t0: float, stop_time, step, names: dict[str, str] = CLI_NAMES) -> int:
    """The number of communication steps from ``t0`` to ``stop_time``; the step must
    divide the span (to 1e-9 relative) and the count stay below MAX_STEPS (the types of
    both were checked by :func:`check_step_args`). ``names``: how the messages name the
    arguments (:data:`CLI_NAMES`: the command line's flags)."""
    stop_name, step_name = names["stop_time"], names["step"]
    if not (stop_time > t0):
        raise MasterError(f"{stop_name} {stop_time!r} s must be after the start {fmt_t(t0)} s")
    n_steps = int(round((stop_time - t0) / step))
    span = stop_time - t0
    if n_steps < 1 or abs(n_steps * step - span) > 1e-9 * max(1.0, abs(stop_time)):
        raise MasterError(
            f"{step_name} {step:g} s does not divide the run from {t0:g} s to "
            f"{stop_time:g} s ({span / step:.6g} steps); give a step that does, "
            + step_hint(t0, stop_time, step, stop_name)
        )
    if n_steps > MAX_STEPS:
        raise MasterError(
            f"{stop_name} {stop_time!r} with {step_name} {step!r}: {n_steps} steps, more "
            f"than the limit of {MAX_STEPS}; give a larger step or a shorter run"
        )
    return n_steps


def check_step_args(stop_time, step, out, names: dict[str, str] = CLI_NAMES) -> None:
    """What can be refused before the system initializes (count_steps checks the rest)."""
    ok = isinstance(step, int | float) and not isinstance(step, bool)
    if not (ok and step > 0 and math.isfinite(step)):
        raise MasterError(f"{names['step']} {step!r}: the communication step must be positive")
    ok = isinstance(stop_time, int | float) and not isinstance(stop_time, bool)
    if not (ok and math.isfinite(stop_time)):
        raise MasterError(f"{names['stop_time']} {stop_time!r}: give a finite time in s")
    if out is not None and Path(out).is_dir():
        raise MasterError(f"{names['out']} {out}: is a directory; give a file name (results.csv)")


def picker(where: list[int], n_values: int):
    """f(values) -> ``[values[w] for w in where]`` (one C call), or None when that is
    ``values`` itself (``where`` is 0 .. n_values - 1)."""
    if where == list(range(n_values)):
        return None
    if len(where) <= 1:
        return (lambda values: [values[where[0]]]) if where else (lambda values: [])
    pick = itemgetter(*where)
    return lambda values: list(pick(values))


#: the recorded outputs nobody is connected to are read with the connected ones
#: (:func:`carry_plan`; False: one fmi2GetReal per FMU and row of their own, the old path
#: the tests compare it with, bit for bit)
CARRY = True


def row_getter(system, keys: list[str]):
    """A getter of ``keys`` at each communication point (module docstring). Falls back to
    ``system.vr_getter`` while a component is dirty (written since it was read), outside
    step mode and under Jacobi coupling (inputs set after reads). The recorded outputs
    nobody is connected to are read with the connected ones (:data:`CARRY`)."""
    direct = system.vr_getter(keys)
    if system.algorithm == "jacobi":
        return direct
    comps = system.components
    if CARRY:
        for comp, (st, ft) in zip(comps, carry_plan(system, keys), strict=True):
            comp.carry(st, ft)
    slots, at = {}, 0  # recorded output -> its place among the values the FMUs gave
    for comp in comps:
        for slot, n in enumerate(comp.out_names):
            slots[f"{comp.name}.{n}"] = at + slot
        at += len(comp.out_names)
    held = [comp for comp in comps if comp.carried_names]
    for comp in held:
        for slot, n in enumerate(comp.carried_names):
            slots[f"{comp.name}.{n}"] = at + slot
        at += len(comp.carried_names)
    carried = [(comp, comp.carried_names) for comp in held]
    rest = [i for i, k in enumerate(keys) if k not in slots]
    read_rest = system.vr_getter([keys[i] for i in rest]) if rest else None
    # the row: one pick from the connected values (out_val of every component, in order),
    # the carried ones and the other recorded values read
    where = [slots.get(k, 0) for k in keys]
    for j, i in enumerate(rest):
        where[i] = at + j
    pick = picker(where, at + len(rest))

    def getter():
        if system.mode != "stepping":
            return direct()
        for comp in comps:
            if comp.dirty:
                return direct()
        values: list[float] = []
        for comp in comps:
            values += comp.out_val
        for comp, names in carried:
            if comp.carried_names is not names:  # (another recorder's since)
                return direct()
            values += comp.carried
        if read_rest is not None:
            values += read_rest()
        return values if pick is None else pick(values)

    return getter


def carry_plan(system, keys: list[str]) -> list[tuple[list[str], list[str]]]:
    """Per component, the recorded Real outputs among ``keys`` that are not connected and
    can be read with its connected ones in step mode (:meth:`.adapter.FMUComponent.carry`):
    (those that depend on no input, read with its state outputs; those that depend on
    inputs, read with its feed-through outputs when it is visited, if the propagation
    visits it outside a loop and writes none of the inputs they depend on after its last
    visit). The others are read on their own."""
    groups, loops = system._orders["step"]
    comps = system.components
    visited = {grp[0] for grp in groups if not isinstance(grp, WriteOnly) and grp not in loops}
    looped = {c for grp in loops for c in grp}
    late: dict[int, set[str]] = {}
    for grp in groups:
        if isinstance(grp, WriteOnly):
            comp = comps[grp[0]]
            idx = range(len(comp.in_names)) if grp.late is None else grp.late
            late.setdefault(grp[0], set()).update(comp.in_names[j] for j in idx)
    wanted: dict[str, set[str]] = {}
    for key in keys:
        cname, _, vname = key.partition(".")
        wanted.setdefault(cname, set()).add(vname)
    plan = []
    for c, comp in enumerate(comps):
        st, ft = [], []
        names = wanted.get(comp.name, ())
        deps = comp.depends_by_mode["step"]
        connected = set(comp.out_names)
        for v in comp.md.modelVariables:
            n = v.name
            if n not in names or n in connected or v.causality != "output":
                continue
            if ssp_type(v) != "Real":
                continue
            d = deps.get(n)
            if not d:
                st.append(n)
            elif c in visited and c not in looped and not (d & late.get(c, set())):
                ft.append(n)
        plan.append((st, ft))
    return plan


def open_results(out, names: list[str], units: dict[str, str], meta: dict) -> ResultWriter:
    """The CSV writer of ``time`` and ``names`` (units from ``units``, "1" if unknown)."""
    try:
        return ResultWriter(
            out, [("time", "s")] + [(n, units.get(n, "1")) for n in names], meta=meta
        )
    except OSError as exc:
        raise MasterError(f"--out {out}: cannot write the results: {exc.strerror or exc}") from None


def _check_row(system, names: list[str], row: list[float]) -> None:
    for key, v in zip(names, row, strict=True):
        if not math.isfinite(v):
            comp, vname = system.component(key)
            raise FMUValueError(comp, vname, v, t=system.time)


def _grid(every: float | None, t0: float):
    """The rows to write after each accepted one: all of them (``every`` None), or the
    points t0 + k every that lie up to it, linearly interpolated between the accepted
    rows around them (between two communication points the master knows no other value)."""
    state = {"k": 0, "prev": None}

    def rows_upto(row: list[float]) -> list[list[float]]:
        if every is None:
            return [row]
        out, prev = [], state["prev"]
        while True:
            t = exact_time(t0, state["k"], every)  # 4.975, not 4.9750000000000005
            if t > row[0] * (1.0 + 1e-12) + 1e-12:
                break
            if prev is None or t >= row[0]:
                out.append([t, *row[1:]])
            else:
                w = (t - prev[0]) / (row[0] - prev[0])
                out.append([t, *(a + w * (b - a) for a, b in zip(prev[1:], row[1:], strict=True))])
            state["k"] += 1
        state["prev"] = row
        return out

    return rows_upto


def record(system, names, getter, stop_time: float, step: float, writer, progress: bool,
           run) -> list:  # fmt: skip
    """Step ``system`` to ``stop_time`` (``run``: a :class:`~.stepping.Run`, which takes
    each accepted step: fixed ones of ``step``, or controlled), a row of ``getter()`` at
    the start and after each accepted step (or on ``run.control.output_grid``); rows go
    to ``writer`` (if any) as they come. On a failure the writer keeps what it has and a
    MasterError says where."""
    from ..progress import Progress  # tqdm on a terminal, plain lines otherwise

    fixed = run.control.fixed
    n_steps = count_steps(system.time, stop_time, step) if fixed else 1000
    bar = Progress(n_steps, "simulate", "steps" if fixed else "permille", enabled=progress,
                   delay=1.0)  # fmt: skip
    rows: list = []
    t0 = system.time
    emit = _grid(run.control.output_grid, t0)
    max_rows = run.control.max_rows
    try:
        k = 0
        while True:
            if k:
                row = run.advance(getter, k, stop_time)
            else:
                row = getter()
            s = sum(row)
            if s - s != 0.0:  # a NaN or inf (or an overflow of the sum)
                _check_row(system, names, row)
            for r in emit([system.time, *row]):
                rows.append(r)
                if writer:
                    writer.write(r)
            if max_rows is not None and len(rows) > max_rows:
                raise MasterError(
                    f"the run wrote {len(rows)} rows by t = {fmt_t(system.time)} s, more than "
                    f"--max-rows {max_rows}; give --output-grid, a larger --min-step or "
                    "--tolerance, or raise --max-rows"
                )
            bar.n = k if fixed else int(1000 * (system.time - t0) / (stop_time - t0))
            if (k == n_steps) if fixed else system.time >= stop_time:
                break
            k += 1
    except BaseException as exc:
        bar.close()
        from ..runctl import received  # a signal that surfaced as an FMU's fmi2Error

        said = interruption(exc, received(), system.time)  # None unless a signal ended the run
        if said and isinstance(exc, MasterError):
            exc.args = (said,)  # the signal's doing, not the component's
        if writer:
            kept = writer.close(complete=False, error=said or str(exc))
            last = rows[-1][0] if rows else None
            upto = f"t = {fmt_t(last)} s" if last is not None else "no row"
            if isinstance(exc, MasterError):
                exc.args = (f"{exc} (results up to {upto} kept in {kept})",)
            with contextlib.suppress(AttributeError, TypeError):  # a signal's exception too:
                exc.results = kept  # the command line says where the rows are
                exc.results_upto = upto
        raise
    bar.close()
    return rows
