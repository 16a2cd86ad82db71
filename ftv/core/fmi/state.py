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
Which values are plain is found by C-level iteration (``map`` over the values' types, a
container of plain values copied by its own constructor): a Python-backed FMU saves its
state at every step of the error estimate (:mod:`ftv.master.stepping`), and a loop over
its some 80 attributes in Python was most of that cost (issue 30).
"""

from __future__ import annotations

import copy
import pickle
from dataclasses import dataclass
from itertools import compress, filterfalse
from operator import not_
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


#: the types whose values a state keeps as they are (immutable, and holding no object)
_KEPT = frozenset((float, int, bool, str, bytes, type(None)))
_is_kept = _KEPT.__contains__


def _all_kept(values) -> bool:
    """Every one of ``values`` is of a kept type (C-level iteration: no Python loop)."""
    return all(map(_is_kept, map(type, values)))


def copy_state(values: dict[str, Any], inst) -> dict[str, Any]:
    """A copy of the attribute values ``values`` (``deepcopy``'s, cheaper: see the module
    doc); a reference to ``inst`` itself stays a reference to it."""
    return _copied_values(dict(values), inst)


def _copied_values(new: dict[str, Any], inst) -> dict[str, Any]:
    """``new`` (a dict of its own) with each value that is not kept replaced by its copy."""
    others = list(compress(new, map(not_, map(_is_kept, map(type, new.values())))))
    if others:
        memo: dict[int, Any] = {id(inst): inst}
        for k in others:
            new[k] = _copy(new[k], memo)
    return new


def _copy(value: Any, memo: dict[int, Any]) -> Any:
    """``copy.deepcopy(value, memo)``: a list, tuple, set or dict element by element (a
    kept element as it is; one of kept elements only by its constructor), anything else
    by ``deepcopy``."""
    kind = type(value)
    if kind is tuple:  # immutable: the same tuple unless an element had to be copied
        if _all_kept(value):
            return value
        items = [v if type(v) in _KEPT else _copy(v, memo) for v in value]
        return value if all(a is b for a, b in zip(items, value)) else tuple(items)
    if kind not in (list, set, dict):
        return copy.deepcopy(value, memo)
    done = memo.get(id(value))
    if done is not None:
        return done
    if kind is dict:
        if _all_kept(value) and _all_kept(value.values()):
            new = memo[id(value)] = dict(value)
            return new
        new = memo[id(value)] = {}
        for k, v in value.items():
            new[k if type(k) in _KEPT else _copy(k, memo)] = (
                v if type(v) in _KEPT else _copy(v, memo)
            )
        return new
    if kind is set:  # elements are hashable: a kept one as it is
        if _all_kept(value):
            new = memo[id(value)] = set(value)
            return new
        new = memo[id(value)] = set()
        new.update(v if type(v) in _KEPT else _copy(v, memo) for v in value)
        return new
    if _all_kept(value):
        new = memo[id(value)] = list(value)
        return new
    new = memo[id(value)] = []
    new.extend([v if type(v) in _KEPT else _copy(v, memo) for v in value])
    return new


def save_state(inst) -> FmuState:
    """The state of ``inst`` (its ``_ftv_infra`` attributes left out); raises on failure."""
    d = inst.__dict__
    keys = list(filterfalse(inst._ftv_infra.__contains__, d))
    return FmuState(inst.modelName, _copied_values(dict(zip(keys, map(d.__getitem__, keys))), inst))


def restore_state(inst, state: FmuState) -> None:
    """Make ``inst`` what it was when ``state`` was saved (a fresh copy of it: the state
    may be restored again); FmuUsageError if ``state`` is not a usable state of it."""
    if not isinstance(state, FmuState):
        raise FmuUsageError(f"{type(state).__name__} is not an FMU state of this FMU")
    if state.error is not None or state.snapshot is None:
        raise FmuUsageError(f"the FMU state is unusable: {state.error}")
    if state.model != inst.modelName:
        raise FmuUsageError(f"the FMU state belongs to FMU {state.model!r}")
    new = copy_state(state.snapshot, inst)
    d = inst.__dict__
    for k in (d.keys() - new.keys()).difference(inst._ftv_infra):  # added since: removed
        del d[k]
    d.update(new)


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
