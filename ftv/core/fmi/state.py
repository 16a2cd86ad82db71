"""FMU state of a component instance: save, restore, serialize (the adapter's
fmi2GetFMUstate ... fmi2DeSerializeFMUstate call these and report a failure).

A state is a deep copy of every attribute that is not FMU infrastructure (``_ftv_infra``,
with ``state_exclude``), pickled behind a magic header when serialized; a state that
could not be saved serializes as an error record, which fails to restore with the reason.

The copy (:func:`copy_state`) is ``copy.deepcopy``'s, made cheaper where the values are
plain: an immutable scalar (float, int, bool, str, bytes, None) is kept, not copied (as
``deepcopy`` keeps it: the same object), a list, tuple, set or dict is copied element by
element the same way, anything else goes to ``deepcopy``; one memo serves them all, so an
object two attributes share is copied once and stays shared, as with ``deepcopy`` alone.

Cost (issue 30): a Python-backed FMU saves its state at every step of the error estimate
(:mod:`ftv.master.stepping`) and restores it after the re-take, and the airframe has some
80 attributes. A bytecode a value is ~100 instructions on this interpreter, so no step
goes over the values in Python: the dict is copied whole by ``dict``, the infrastructure
popped (a few names), the values' types looked up by ``map`` over a dict's ``get`` (a
bound ``frozenset.__contains__`` is a slot wrapper, several times dearer a call), and a
container of plain values copied by its own constructor. A state keeps the names of its
copied values (``FmuState.copied``), so a restore copies those and takes the rest as they
are; the checks' pending sets are int bit masks (:func:`.checks.bit_mask`), kept as they
are. Callgrind, the instances of the default system in its cruise, the Python side of one
fmi2GetFMUstate / fmi2SetFMUstate, 25 Dec 2026: airframe 222 k -> 101 k / 224 k -> 70 k
instructions, engine 108 k -> 54 k / 107 k -> 32 k, controls 74 k -> 52 k / 73 k -> 32 k.
"""

from __future__ import annotations

import copy
import pickle
from collections import deque
from dataclasses import dataclass
from itertools import compress, repeat
from operator import is_
from typing import Any

from .errors import FmuUsageError, describe

__all__ = [
    "FmuState",
    "copy_state",
    "restore_state",
    "save_state",
    "state_from_bytes",
    "state_to_bytes",
]

_STATE_MAGIC = b"FTVSTATE1\n"
_STATE_ERROR_MAGIC = b"FTVSTATE-ERROR\n"


@dataclass
class FmuState:
    """An FMU state: a deep copy of every non-infrastructure attribute of an instance."""

    model: str | None
    snapshot: dict[str, Any] | None
    error: str | None = None
    blob: bytes | None = None  # serialized form, computed once (size and bytes must agree)
    #: the names whose values in ``snapshot`` are copies (not kept as they were): a
    #: restore copies these again; None: not known (a de-serialized state), found then
    copied: list[str] | None = None


#: runs an iterator to its end, keeping nothing (the recipe of itertools' documentation)
_consume = deque(maxlen=0).extend

#: the types whose values a state keeps as they are (immutable, and holding no object)
_KEPT = frozenset((float, int, bool, str, bytes, type(None)))
#: type -> False for a kept type: ``get(type, True)`` is True for a value to be copied
_COPIED = dict.fromkeys(_KEPT, False).get


def _to_copy(values: dict[str, Any]) -> list[str]:
    """The names in ``values`` whose values are not of a kept type (C-level iteration)."""
    return list(compress(values, map(_COPIED, map(type, values.values()), repeat(True))))


def copy_state(values: dict[str, Any], inst) -> dict[str, Any]:
    """A copy of the attribute values ``values`` (``deepcopy``'s, cheaper: see the module
    doc); a reference to ``inst`` itself stays a reference to it."""
    new = dict(values)
    _copy_values(new, _to_copy(new), inst)
    return new


def _copy_values(new: dict[str, Any], names: list[str], inst) -> None:
    """Replace the values of ``names`` in ``new`` (a dict of its own) by their copies."""
    if names:
        memo: dict[int, Any] = {id(inst): inst}
        for k in names:
            new[k] = _copy(new[k], memo)


def _copy(value: Any, memo: dict[int, Any]) -> Any:
    """``copy.deepcopy(value, memo)``: a list, tuple, set or dict element by element (a
    kept element as it is; one of kept elements only by its constructor), anything else
    by ``deepcopy``. (The tests of kept elements are written out, not called: a call is
    dear.)"""
    kind = type(value)
    if kind is tuple:  # immutable: the same tuple unless an element had to be copied
        if _KEPT.issuperset(map(type, value)):
            return value
        items = [v if type(v) in _KEPT else _copy(v, memo) for v in value]
        return value if all(map(is_, items, value)) else tuple(items)
    if kind not in (list, set, dict):
        return copy.deepcopy(value, memo)
    done = memo.get(id(value))
    if done is not None:
        return done
    if kind is list:
        if _KEPT.issuperset(map(type, value)):
            new = memo[id(value)] = list(value)
            return new
        new = memo[id(value)] = []
        new.extend([v if type(v) in _KEPT else _copy(v, memo) for v in value])
        return new
    if kind is set:  # elements are hashable: a kept one as it is
        if _KEPT.issuperset(map(type, value)):
            new = memo[id(value)] = set(value)
            return new
        new = memo[id(value)] = set()
        new.update(v if type(v) in _KEPT else _copy(v, memo) for v in value)
        return new
    if _KEPT.issuperset(map(type, value)) and _KEPT.issuperset(map(type, value.values())):
        new = memo[id(value)] = dict(value)
        return new
    new = memo[id(value)] = {}
    for k, v in value.items():
        new[k if type(k) in _KEPT else _copy(k, memo)] = v if type(v) in _KEPT else _copy(v, memo)
    return new


def save_state(inst) -> FmuState:
    """The state of ``inst`` (its ``_ftv_infra`` attributes left out); raises on failure."""
    snap = dict(inst.__dict__)
    _consume(map(snap.pop, inst._ftv_infra, repeat(None)))  # (C-level: a few names)
    copied = _to_copy(snap)
    _copy_values(snap, copied, inst)
    return FmuState(inst.modelName, snap, copied=copied)


def restore_state(inst, state: FmuState) -> None:
    """Make ``inst`` what it was when ``state`` was saved (a fresh copy of it: the state
    may be restored again); FmuUsageError if ``state`` is not a usable state of it."""
    if not isinstance(state, FmuState):
        raise FmuUsageError(f"{type(state).__name__} is not an FMU state of this FMU")
    if state.error is not None or state.snapshot is None:
        raise FmuUsageError(f"the FMU state is unusable: {state.error}")
    if state.model != inst.modelName:
        raise FmuUsageError(f"the FMU state belongs to FMU {state.model!r}")
    new = state.snapshot.copy()  # (dict.copy clones the table: dict() inserts each)
    _copy_values(new, _to_copy(new) if state.copied is None else state.copied, inst)
    d = inst.__dict__
    d.update(new)
    infra = inst._ftv_infra
    if len(d) != len(new) + sum(map(d.__contains__, infra)):  # attributes added since
        for k in (d.keys() - new.keys()).difference(infra):
            del d[k]


def state_to_bytes(state: FmuState) -> bytes:
    """The serialized state (computed once); never raises (a failure is an error record)."""
    try:
        if state.blob is None:
            if state.error is not None or state.snapshot is None:
                state.blob = _STATE_ERROR_MAGIC + str(state.error).encode()
            else:
                payload = (state.model, state.snapshot)
                state.blob = _STATE_MAGIC + pickle.dumps(payload, pickle.HIGHEST_PROTOCOL)
        return state.blob
    except BaseException as exc:
        return _STATE_ERROR_MAGIC + f"serializing failed: {describe(exc)}".encode()


def state_from_bytes(data: bytes) -> FmuState:
    """The state serialized as ``data``; never raises (a failure is an unusable state)."""
    try:
        data = bytes(data)
        if data.startswith(_STATE_ERROR_MAGIC):
            return FmuState(None, None, data[len(_STATE_ERROR_MAGIC) :].decode())
        if not data.startswith(_STATE_MAGIC):
            return FmuState(None, None, "the bytes are not a serialized ftv FMU state")
        model, snapshot = pickle.loads(data[len(_STATE_MAGIC) :])
        return FmuState(model, snapshot)
    except BaseException as exc:
        return FmuState(None, None, f"de-serializing failed: {describe(exc)}")
