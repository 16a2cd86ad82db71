"""Result files: CSV with units in the header, written as the run goes.

The file is written as ``NAME.partial`` and renamed to ``NAME`` only when the run ends
normally, so an interrupted run keeps every row it computed and nothing half-written is
presented as complete. A failed run leaves ``NAME.partial`` plus ``NAME.error.txt``.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path


class ResultWriter:
    """Stream rows of (time, values...) to a CSV whose header is ``name [unit]``."""

    def __init__(self, path: str | Path, columns: list[tuple[str, str]], flush_every: int = 200):
        self.path = Path(path)
        self.partial = self.path.with_name(self.path.name + ".partial")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for stale in (self.path, self.path.with_name(self.path.name + ".error.txt")):
            if stale.exists():
                stale.unlink()
        self._fh = open(self.partial, "w", newline="", encoding="utf-8")  # noqa: SIM115
        self._csv = csv.writer(self._fh)
        self._csv.writerow([f"{n} [{u or '1'}]" for n, u in columns])
        self._n = 0
        self._flush_every = flush_every
        self.rows = 0

    def write(self, row) -> None:
        self._csv.writerow([repr(float(v)) for v in row])
        self.rows += 1
        self._n += 1
        if self._n >= self._flush_every:
            self._fh.flush()
            self._n = 0

    def close(self, complete: bool, error: str | None = None) -> Path:
        """Finish the file: rename to the final name if complete, else keep ``.partial``."""
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
        if complete:
            os.replace(self.partial, self.path)
            return self.path
        self.path.with_name(self.path.name + ".error.txt").write_text(
            f"run did not complete; {self.rows} rows kept in {self.partial.name}\n{error or ''}\n",
            encoding="utf-8",
        )
        return self.partial
