"""Result files: CSV with units in the header, written as the run goes, and a provenance
sidecar.

The file is written as ``NAME.partial`` and renamed to ``NAME`` only when the run ends
normally, so an interrupted run keeps every row it computed and nothing half-written is
presented as complete. A failed run leaves ``NAME.partial`` plus ``NAME.error.txt``.

The CSV is plain (one header row ``name [unit]``, then one row of ``repr`` floats per
communication point: numpy.genfromtxt, pandas and the csv module read it as is, and the
numbers round-trip exactly). What produced it is recorded beside it, in
``NAME.meta.json`` (``NAME.partial.meta.json`` for an incomplete run): the ftv version, each
FMU (name, GUID, generation tool, file and its SHA-256), the parameter values applied,
the variant, the step, the algorithm, the number of rows. The sidecar holds no time stamp
and no wall-clock time, so the same run twice gives byte-identical files.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path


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
    ):
        self.path = Path(path)
        self.partial = self.path.with_name(self.path.name + ".partial")
        self.error_file = self.path.with_name(self.path.name + ".error.txt")
        self.meta = meta
        self.columns = [f"{n} [{u or '1'}]" for n, u in columns]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for stale in (
            self.path,
            self.partial,
            self.error_file,
            self.meta_path(self.path),
            self.meta_path(self.partial),
        ):
            if stale.is_file() or stale.is_symlink():
                stale.unlink()
        # "x": never through a symbolic link or over a file that appeared meanwhile
        self._fh = open(self.partial, "x", newline="", encoding="utf-8")  # noqa: SIM115
        self._csv = csv.writer(self._fh)
        self._csv.writerow(self.columns)
        self._n = 0
        self._flush_every = flush_every
        self.rows = 0
        self.closed = False

    @staticmethod
    def meta_path(data_file: Path) -> Path:
        return data_file.with_name(data_file.name + ".meta.json")

    def write(self, row) -> None:
        self._csv.writerow([repr(float(v)) for v in row])
        self.rows += 1
        self._n += 1
        if self._n >= self._flush_every:
            self._fh.flush()
            self._n = 0

    def close(self, complete: bool, error: str | None = None) -> Path:
        """Finish the file: rename to the final name if complete, else keep ``.partial``.

        Idempotent: a second call returns the file the first one left."""
        if self.closed:
            return self.path if self._complete else self.partial
        self.closed = True
        self._complete = complete
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
        final = self.path if complete else self.partial
        if complete:
            os.replace(self.partial, self.path)
        else:
            self.error_file.write_text(
                f"run did not complete; {self.rows} rows kept in {self.partial.name}\n"
                f"{error or ''}\n",
                encoding="utf-8",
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
            self.meta_path(final).write_text(text + "\n", encoding="utf-8")
        return final
