"""A study column as a pyarrow array, built from its buffers.

``pyarrow.array`` imports pandas on its first call (pyarrow looks for pandas objects
among the values): ~0.3 s of a 400-point ``ftv study run`` (issue 30), for a table of
floats, ints, booleans and strings that needs nothing of pandas. ``column_array`` makes
the array ``pyarrow.array`` would make of the same values (tests/test_study_arrow.py
compares them), from a validity bitmap and a value buffer (Arrow columnar format:
bitmaps least-significant bit first; a string column as int32 offsets into its UTF-8
bytes).
"""

from __future__ import annotations

import numpy as np

__all__ = ["column_array"]

#: the widest string column the int32 offsets of ``pa.string()`` hold (bytes)
_MAX_STRING_BYTES = 2**31 - 1


def column_array(pa, kind: str, values: list):
    """The pyarrow array (module ``pa``) of ``values`` of ``kind``: "float" (float or
    None), "int" (int or None), "bool" (bool or None) or "str" (str), as
    ``pa.array(values, TYPE)`` gives it: float64, int64, bool_ or string."""
    n = len(values)
    if kind == "str":
        data = [v.encode("utf-8") for v in values]
        offsets = np.zeros(n + 1, np.int64)
        np.cumsum([len(d) for d in data], out=offsets[1:])
        if offsets[-1] > _MAX_STRING_BYTES:  # (not a study's table; pa.array's large path)
            return pa.array(values, pa.string())
        buffers = [None, pa.py_buffer(offsets.astype(np.int32)), pa.py_buffer(b"".join(data))]
        return pa.Array.from_buffers(pa.string(), n, buffers, null_count=0)
    typ, dtype = {"float": (pa.float64(), np.float64), "int": (pa.int64(), np.int64),
                  "bool": (pa.bool_(), np.bool_)}[kind]  # fmt: skip
    valid = np.fromiter((v is not None for v in values), np.bool_, n)
    filled = np.fromiter((0 if v is None else v for v in values), dtype, n)
    data = np.packbits(filled, bitorder="little") if kind == "bool" else filled
    nulls = n - int(valid.sum())
    mask = pa.py_buffer(np.packbits(valid, bitorder="little")) if nulls else None
    return pa.Array.from_buffers(typ, n, [mask, pa.py_buffer(data)], null_count=nulls)
