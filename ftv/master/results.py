"""Result files: CSV with units in the header, written as the run goes, and a provenance
sidecar.

The file is written as ``NAME.partial`` (beside the target) and renamed over ``NAME`` only
when the run ends normally, so an interrupted run keeps every row it computed, nothing
half-written is presented as complete, and the previous complete ``NAME`` (with its
``NAME.meta.json``) stays until the new one replaces it. A failed run leaves
``NAME.partial`` plus ``NAME.error.txt`` (and ``NAME.partial.meta.json``). Rows are flushed
at least once a second. The target and every sidecar must be a new path or a regular
file (:func:`ftv.outputs.check_output`): a device, a FIFO, a folder, or a link to one, is
refused before anything is written.

Units in the header are written in one syntax that pint parses (``m/s**2``, ``N*m``, ``1``
for dimensionless: :func:`ftv.units.header_unit`).

The CSV is plain (one header row ``name [unit]``, then one row of ``repr`` floats per
communication point: numpy.genfromtxt, pandas and the csv module read it as is, and the
numbers round-trip exactly). What produced it is recorded beside it, in
``NAME.meta.json`` (``NAME.partial.meta.json`` for an incomplete run): the ftv version, each
FMU (name, GUID, generation tool, file and its SHA-256), the parameter values applied,
the variant, the step, the algorithm, the number of rows. The sidecar holds no time stamp
and no wall-clock time, so the same run twice gives byte-identical files.
"""

from __future__ import annotations

import json
import math
import os
from itertools import compress, repeat
from operator import is_
from pathlib import Path

from ..outputs import FlushedCsv, OutputError, atomic_write_text, check_output
from ..units import header_unit

#: at most this many values' texts kept (a run's constant columns repeat theirs)
_TEXTS = 4096


def _jsonable(value):
    """JSON-safe copy: non-finite floats become strings ("nan", "inf"), paths strings."""
    if isinstance(value, float):
        return value if math.isfinite(value) else repr(value)
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, Path):
        return str(value)
    return value


class ResultWriter:
    """Stream rows of (time, values...) to a CSV whose header is ``name [unit]``.

    ``meta``: provenance (a JSON-ready dict) written to the sidecar when the file is
    closed, completed with ``columns``, ``rows``, ``complete`` and, for a failed run,
    ``error``.
    """

    def __init__(
        self,
        path: str | Path,
        columns: list[tuple[str, str]],
        flush_every: int = 200,
        meta: dict | None = None,
        flush_seconds: float = 1.0,
    ):
        self.path = Path(path)
        self.partial = self.path.with_name(self.path.name + ".partial")
        self.error_file = self.path.with_name(self.path.name + ".error.txt")
        self.meta = meta
        self.columns = [f"{n} [{header_unit(u)}]" for n, u in columns]
        for f in self.files(self.path):
            check_output(f, what="--out" if f == self.path else "result sidecar")
        self.check_replaceable(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # the leftovers of an earlier failed run (never the previous complete result)
        for stale in (self.partial, self.error_file, self.meta_path(self.partial)):
            if stale.is_file() or stale.is_symlink():
                stale.unlink()
        # rows reach the disk at least every flush_seconds (also while a step hangs) and
        # every flush_every rows; never written through a link (ftv.outputs.FlushedCsv)
        self._file = FlushedCsv(self.partial, self.columns, seconds=flush_seconds,
                                every=flush_every, name="ftv-results")  # fmt: skip
        self.closed = False
        self._texts: dict[float, str] = {}  # value -> its repr, for the values that repeat

    @property
    def rows(self) -> int:
        """Rows written so far."""
        return self._file.rows

    @classmethod
    def check_replaceable(cls, path: str | Path) -> None:
        """A file already at ``path`` is replaced only if it is an earlier complete result
        of this writer (its sidecar ``NAME.meta.json`` says ftv wrote it, for this name);
        any other file there is the user's and is refused (OutputError names the fix)."""
        p = Path(path)
        if not p.is_file():
            return  # a new path (what else may stand there, check_output names)
        meta = cls.meta_path(p)
        try:
            d = json.loads(meta.read_text(encoding="utf-8"))
            ours = (
                str(d.get("producer", "")).startswith("ftv ")
                and d.get("data_file") == p.name
                and d.get("complete") is True
            )
        except (OSError, ValueError, AttributeError):
            ours = False
        if not ours:
            raise OutputError(
                f"--out {p}: the file exists and is not an earlier result of ftv (no "
                f"{meta.name} beside it that names it); refusing to replace it: give another "
                "--out, or remove the file"
            )

    @staticmethod
    def meta_path(data_file: Path) -> Path:
        return data_file.with_name(data_file.name + ".meta.json")

    @classmethod
    def files(cls, path: str | Path) -> list[Path]:
        """Every file a run into ``path`` may write: the result and its sidecars."""
        p = Path(path)
        partial = p.with_name(p.name + ".partial")
        return [
            p,
            partial,
            p.with_name(p.name + ".error.txt"),
            cls.meta_path(p),
            cls.meta_path(partial),
        ]

    def write(self, row) -> None:
        """One row: ``repr`` of each value as a float (the shortest text that reads back
        as the same float); a value written before takes its text from ``_texts``, the
        others are found by C-level iteration (callgrind, rows of 81 values of the 15 s
        flights: 382 k / 503 k instructions a row from the trim / kicked with a loop over
        every value, 381 k / 500 k so; ``repr`` of every value, no cache, 480 k / 472 k)."""
        texts = self._texts
        fields = list(map(texts.get, row))
        if None in fields:
            for j in compress(range(len(fields)), map(is_, fields, repeat(None))):
                x = float(row[j])
                fields[j] = text = repr(x)
                if x != 0.0 and x == x:  # (0.0 == -0.0 as a key; NaN is no key)
                    texts[x] = text
            if len(texts) > _TEXTS:
                texts.clear()
        self._file.writeline(fields)

    def close(self, complete: bool, error: str | None = None) -> Path:
        """Finish the file: rename to the final name if complete, else keep ``.partial``.

        Idempotent: a second call returns the file the first one left."""
        if self.closed:
            return self.path if self._complete else self.partial
        self.closed = True
        self._complete = complete
        self._file.close()
        final = self.path if complete else self.partial
        if complete:
            check_output(self.path, what="--out")  # (still a regular file or new)
            os.replace(self.partial, self.path)
        else:
            atomic_write_text(
                self.error_file,
                f"run did not complete; {self.rows} rows kept in {self.partial.name}\n"
                f"{error or ''}\n",
            )
        if self.meta is not None:
            meta = dict(self.meta)
            meta.update(
                data_file=final.name,
                columns=self.columns,
                rows=self.rows,
                complete=complete,
            )
            if not complete:
                meta["error"] = error or ""
            text = json.dumps(_jsonable(meta), indent=1, sort_keys=False, allow_nan=False)
            atomic_write_text(self.meta_path(final), text + "\n")
        return final
