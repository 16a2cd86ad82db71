"""The value checks of the component contract: NaN/inf and declared ranges.

A value within rounding of a declared bound is the bound itself (:func:`bound_tolerance`).
The checks are methods of :class:`~.contract.Component`, run when initialization ends,
before each step and before the outputs are recomputed; a refused value raises
FmuInputError (the call fails, the state is untouched).

Tracked writes: a value is checked once, at the first check point after it was written.
The adapter notes what each fmi2Set* writes (``_ftv_pending_params``: value references of
parameters; ``_ftv_pending_inputs``: positions in the input checks,
``_ftv_input_checks``; each an int, bit n for n: :func:`bit_mask`); a check looks only at
those, in the order the full check would (table order, the Real inputs before the Integer
ones), and forgets each one that passed when all of them did. A refused value stays
pending, so every later check point refuses it again, as when every value was checked at
every check point. A write whose checked inputs (parameters) all pass the check's first
test (inside the bounds) notes none of them (the adapter tests them as it writes). A new
instance, or one whose ``_ftv_check_all`` is set (the reference path:
``FTV_FMU_CHECK_ALL=1``), checks every value, as before.
"""

from __future__ import annotations

import math
import sys

from .errors import FmuInputError

_MAX_FLOAT = sys.float_info.max

__all__ = [
    "bit_mask",
    "bits",
    "bound_tolerance",
    "check_inputs",
    "check_parameters",
    "check_tables",
    "snap_to_bound",
]


def bound_tolerance(bound: float, scale: float = 0.0) -> float:
    """How far outside a declared bound a Real is still taken as the bound itself.

    The larger of 4 float64 ulps (a master's coupling or fixed-point iteration) and half a
    float32 ulp of the bound (a value that went through single precision, e.g.
    ``float32(1.0)`` read back as 1.0000000149011612 in a master that stores its
    connectors as float32). The ulps are those of the larger of the bound and ``scale``,
    the magnitude of the values near it (:func:`snap_to_bound`: the range's larger
    bound, 1 for a range that only has a bound of 0): a value near a bound of 0 is the
    difference of values of that magnitude, so a fixed point converging on ``ms_total =
    0`` of a range [0, 0.29] lands at -1.8e-17, 4 ulps of 0 (2e-323) would refuse it.
    Symmetric on both sides of the bound.
    """
    b = abs(float(bound))
    _, e = math.frexp(b)  # b = m 2**e, 0.5 <= m < 1
    half_ulp32 = 2.0 ** (max(e, -125) - 25) if b > 0.0 else 2.0**-150
    return max(4.0 * math.ulp(max(b, abs(float(scale)))), half_ulp32)


def snap_to_bound(v: float, lo: float | None, hi: float | None) -> float | None:
    """The bound ``v`` rounds to (see :func:`bound_tolerance`), or None if it is outside."""
    scale = max(abs(lo or 0.0), abs(hi or 0.0)) or 1.0
    if lo is not None and v < lo and lo - v <= bound_tolerance(lo, scale):
        return lo
    if hi is not None and v > hi and v - hi <= bound_tolerance(hi, scale):
        return hi
    return None


def _check_parameter(inst, s) -> None:
    """Refuse parameter ``s`` if NaN/inf or outside its range; snap it onto a bound it
    is within rounding of."""
    v = getattr(inst, s.attr)
    if s.type == "Real" and not math.isfinite(v):
        raise FmuInputError(
            f"parameter {s.name!r} is {v!r}; it must be a finite number in {s.unit}"
        )
    if (s.lo is not None and v < s.lo) or (s.hi is not None and v > s.hi):
        bound = snap_to_bound(v, s.lo, s.hi) if s.type == "Real" else None
        if bound is None:
            raise FmuInputError(
                f"parameter {s.name!r} = {v!r}"
                + (f" {s.unit}" if s.unit else "")
                + f" is outside its range {s.range_text()}"
            )
        setattr(inst, s.attr, bound)


def check_parameters(inst, specs) -> None:
    """Refuse (FmuInputError) a parameter of ``specs`` that is NaN/inf or outside its
    range; one within rounding of a bound is set to the bound. Only those written since
    they were last checked (``_ftv_pending_params``), unless ``_ftv_check_all``."""
    if inst._ftv_check_all:
        for s in specs:
            _check_parameter(inst, s)
        inst._ftv_pending_params &= ~bit_mask(s.vr for s in specs)
        return
    pending = inst._ftv_pending_params
    if not pending:
        return
    checks = inst._ftv_param_checks
    if specs is not inst._ftv_params:  # some of them (the tunable ones)
        todo = [s.vr for s in specs if pending >> s.vr & 1]
    else:
        todo = bits(pending)  # table order
    for vr in todo:
        entry = checks.get(vr)  # (attr, lo, hi, spec); None: a String
        if entry is not None and not entry[1] <= getattr(inst, entry[0]) <= entry[2]:
            _check_parameter(inst, entry[3])
    inst._ftv_pending_params = pending & ~bit_mask(todo)


def _refuse_input(inst, entry) -> None:
    """Refuse (FmuInputError) the input of a ``_ftv_input_checks`` entry if its value is
    NaN/inf (a Real) or outside its range; snap a Real within rounding of a bound."""
    attr, _, _, s = entry
    name, lo, hi = s.name, s.lo, s.hi
    v = getattr(inst, attr)
    if s.type == "Real":
        if not math.isfinite(v):
            raise FmuInputError(
                f"input {name!r} is {v!r}; every input must be a finite number "
                f"(in {s.unit}); check the connection that feeds it"
            )
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            bound = snap_to_bound(v, lo, hi)
            if bound is None:
                raise FmuInputError(
                    f"input {name!r} = {v!r} {s.unit} is outside its range {s.range_text()}"
                )
            setattr(inst, attr, bound)  # a rounding of the bound is the bound
    elif (lo is not None and v < lo) or (hi is not None and v > hi):
        raise FmuInputError(f"input {name!r} = {v!r} is outside its range {s.range_text()}")


def check_inputs(inst) -> None:
    """Refuse (FmuInputError) a Real input that is NaN/inf, or an input outside its
    range; one within rounding of a bound is set to the bound. Only those written since
    they were last checked (``_ftv_pending_inputs``), unless ``_ftv_check_all``."""
    checks = inst._ftv_input_checks
    pending = inst._ftv_pending_inputs
    if inst._ftv_check_all:
        for entry in checks:
            _refuse_input(inst, entry)
    elif pending:
        for i in bits(pending):  # the Real inputs, then the Integer ones (as listed)
            attr, lo, hi, _ = entry = checks[i]
            if not lo <= getattr(inst, attr) <= hi:
                _refuse_input(inst, entry)
    inst._ftv_pending_inputs = 0


def bit_mask(numbers) -> int:
    """The int with bit n set for each n of ``numbers`` (>= 0): a set of the checks' as
    an immutable value, which an FMU state keeps without copying (:mod:`.state`)."""
    mask = 0
    for n in numbers:
        mask |= 1 << n
    return mask


def bits(mask: int) -> list[int]:
    """The n of every bit set in ``mask``, ascending (:func:`bit_mask` undone)."""
    out = []
    while mask:
        low = mask & -mask
        out.append(low.bit_length() - 1)
        mask ^= low
    return out


def check_tables(table) -> tuple[dict, tuple, dict]:
    """What the checks of a variable table look at: (parameter checks by value
    reference, input checks, each input check's position by value reference).

    An entry is ``(attr, lo, hi, spec)``: a value ``v`` with ``lo <= v <= hi`` passes
    at once, any other (NaN, inf, outside or near the range) takes the full check. An
    open side of a Real is the largest finite float (so an infinite value fails the
    test), of an Integer or Boolean infinity; a String is not checked. The input checks
    list the Real inputs, then the Integer inputs with a range, in table order."""

    def entry(s):
        big = _MAX_FLOAT if s.type == "Real" else math.inf
        lo = -big if s.lo is None else s.lo
        return (s.attr, lo, big if s.hi is None else s.hi, s)

    params = {s.vr: entry(s) for s in table if s.causality == "parameter" and s.type != "String"}
    inputs = [s for s in table if s.causality == "input"]
    checked = [s for s in inputs if s.type == "Real"]
    checked += [s for s in inputs if s.type == "Integer" and (s.lo, s.hi) != (None, None)]
    return params, tuple(map(entry, checked)), {s.vr: i for i, s in enumerate(checked)}
