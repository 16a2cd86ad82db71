"""The study's Parquet columns (ftv.study.arrow_columns) against pyarrow's own
``pa.array`` of the same values (the reference: an independent construction), and the
reason for them: a study's Parquet table is written without importing pandas."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

pa = pytest.importorskip("pyarrow")

from ftv.study.arrow_columns import column_array  # noqa: E402

TYPES = {"float": pa.float64(), "int": pa.int64(), "bool": pa.bool_(), "str": pa.string()}

CASES = [
    ("float", [1.5, None, -0.0, 1e-300, math.inf, 2.0**53 + 1]),
    ("float", [None, None]),
    ("float", []),
    ("int", [0, None, -(2**63), 2**63 - 1, 7]),
    ("int", [3, 1, 2]),
    ("bool", [True, None, False, True, True, False, False, True, None, True]),
    ("bool", [False] * 17),
    ("str", ["", "ok", "Schubdüse ±3°", "a,b", "x" * 1000]),
    ("str", []),
]


@pytest.mark.parametrize(("kind", "values"), CASES)
def test_column_array_is_pa_array(kind, values):
    got = column_array(pa, kind, values)
    ref = pa.array(values, TYPES[kind])
    got.validate(full=True)
    assert got.type == ref.type
    assert got.null_count == ref.null_count
    assert got.to_pylist() == ref.to_pylist()
    assert got.equals(ref)


def test_nan_stays_a_value_not_a_null():
    got = column_array(pa, "float", [math.nan, None])
    assert got.null_count == 1
    assert math.isnan(got.to_pylist()[0])


def test_no_pandas_import():
    code = (
        "import sys, pyarrow as pa, io, pyarrow.parquet as pq\n"
        "from ftv.study.arrow_columns import column_array\n"
        "cols = [column_array(pa, k, v) for k, v in "
        "[('float', [1.0, None]), ('int', [1, None]), ('bool', [True, None]), "
        "('str', ['a', 'b'])]]\n"
        "t = pa.Table.from_arrays(cols, names=list('abcd'))\n"
        "pq.write_table(t, io.BytesIO())\n"
        "print('pandas' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
