"""The results of a study in its output directory:

- ``points.csv``: the journal; one row per finished point, appended (and flushed) as the
  results arrive, in completion order. An interrupted study keeps every row written.
- ``results.csv``: the final table, every point of the spec sorted by point id; written
  (atomically) only when no point is missing, so it is never a partial table.
- ``study.json``: the sidecar: the columns with their units and meaning, the spec, the
  state (``running``, ``interrupted``, ``incomplete``, ``complete``), counts and runs.
- ``spec.toml``: a copy of the spec the directory was computed from.

Both CSV files have the header ``name [unit]``; floats are written so that they read back
exactly. Resume matches rows to points by their ``key`` (a hash of the point's
definition), so the rows of points that did not change are reused.
"""

from __future__ import annotations

import csv
import io
import json
import os
import time
from pathlib import Path

from .columns import fmt
from .spec import StudySpec, StudySpecError

FORMAT = "ftv-study/1"
JOURNAL = "points.csv"
RESULTS = "results.csv"
SIDECAR = "study.json"
SPEC_COPY = "spec.toml"
#: statuses that a resume computes again (``error`` too with retry_errors)
REDO = ("lost",)


class StudyStoreError(ValueError):
    """An output directory that does not fit the study (message says what to do)."""


def _read_journal(path: Path, repair: bool = False) -> tuple[list[str] | None, list[list[str]]]:
    """Header and rows of a journal; a torn last line (killed while writing) is dropped,
    and with ``repair`` cut from the file so that appending goes on cleanly."""
    if not path.is_file():
        return None, []
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        cut = data.rfind(b"\n") + 1
        if repair:
            with open(path, "r+b") as f:
                f.truncate(cut)
        data = data[:cut]
    if not data:
        return None, []
    reader = csv.reader(io.StringIO(data.decode("utf-8"), newline=""))
    rows = list(reader)
    header, body = rows[0], rows[1:]
    return header, [r for r in body if len(r) == len(header)]


class Store:
    """The output directory of one study."""

    def __init__(self, out_dir: str | Path, spec: StudySpec):
        self.dir = Path(out_dir)
        self.spec = spec
        self.headers = spec.headers
        self._key_i = self.headers.index("key")
        self._status_i = self.headers.index("status")
        self._point_i = self.headers.index("point")
        self.rows: dict[str, list[str]] = {}  # key -> row (text), latest wins
        self.stale = 0  # journal rows of points no longer in the spec
        self._f = None
        self._writer = None
        self._last_sync = 0.0
        self._wipe = False
        self.runs: list[dict] = []

    # ------------------------------------------------------------------ opening
    def open(self, resume: bool = False, force: bool = False) -> None:
        self.check(resume, force)
        self.begin()

    def check(self, resume: bool = False, force: bool = False) -> None:
        """Read what the directory holds and refuse what does not fit; writes nothing."""
        journal = self.dir / JOURNAL
        exists = journal.is_file() or (self.dir / SIDECAR).is_file()
        if exists and not (resume or force):
            raise StudyStoreError(
                f"{self.dir} already holds a study; add --resume to compute only what is "
                "missing, or --force to start it over (or choose another --out)"
            )
        if self.dir.exists() and not self.dir.is_dir():
            raise StudyStoreError(f"--out {self.dir} is a file, not a directory")
        self._wipe = exists and force and not resume
        self.rows = {}
        if self._wipe:
            return
        header, body = _read_journal(journal)
        if header is not None and header != self.headers:
            added = [h for h in self.headers if h not in header]
            gone = [h for h in header if h not in self.headers]
            raise StudyStoreError(
                f"{journal} has other columns than this spec records (new: {added or '-'}; "
                f"no longer: {gone or '-'}): the inputs, units or what to record changed; "
                "write to another --out, or use --force to start over"
            )
        keys = {p.key for p in self.spec.points}
        for row in body:
            k = row[self._key_i]
            if k in keys:
                self.rows[k] = row
        self.stale = len({r[self._key_i] for r in body} - keys)
        old = self._read_sidecar()
        if old:
            self.runs = old.get("runs", [])

    def begin(self) -> None:
        """Start writing: the journal opened for appending, the spec copy, the sidecar."""
        journal = self.dir / JOURNAL
        self.dir.mkdir(parents=True, exist_ok=True)
        if self._wipe:
            for name in (JOURNAL, RESULTS, SIDECAR, SPEC_COPY):
                (self.dir / name).unlink(missing_ok=True)
        header, _ = _read_journal(journal, repair=True)
        (self.dir / RESULTS).unlink(missing_ok=True)  # about to change: no stale final table
        self._f = open(journal, "a", encoding="utf-8", newline="")
        self._writer = csv.writer(self._f, lineterminator="\n")
        if header is None:
            self._writer.writerow(self.headers)
            self._f.flush()
        (self.dir / SPEC_COPY).write_text(self.spec.text, encoding="utf-8")
        self.write_sidecar("running")

    def _read_sidecar(self) -> dict | None:
        try:
            return json.loads((self.dir / SIDECAR).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None

    def todo(self, retry_errors: bool = False) -> list:
        """The points of the spec that have no finished row."""
        redo = REDO + (("error",) if retry_errors else ())
        out = []
        for p in self.spec.points:
            row = self.rows.get(p.key)
            if row is None or row[self._status_i] in redo:
                out.append(p)
        return out

    # ------------------------------------------------------------------ writing
    def append(self, point, outputs: dict) -> list[str]:
        """Write the row of one finished point to the journal (flushed)."""
        values = {"point": point.id, "key": point.key, "case": point.case, "phase": point.phase}
        values.update(point.values)
        values.update(outputs)
        row = [fmt(values.get(h)) for h in self.headers]
        self._writer.writerow(row)
        self._f.flush()
        now = time.monotonic()
        if now - self._last_sync > 2.0:
            os.fsync(self._f.fileno())
            self._last_sync = now
        self.rows[point.key] = row
        return row

    def counts(self) -> dict[str, int]:
        c = {"ok": 0, "infeasible": 0, "error": 0, "lost": 0}
        for p in self.spec.points:
            row = self.rows.get(p.key)
            if row is not None:
                s = row[self._status_i]
                c[s] = c.get(s, 0) + 1
        c["missing"] = len(self.spec.points) - sum(c.values())
        return c

    def limiting_counts(self) -> dict[str, int]:
        i = self.headers.index("limiting") if "limiting" in self.headers else None
        out: dict[str, int] = {}
        if i is None:
            return out
        for p in self.spec.points:
            row = self.rows.get(p.key)
            if row is not None and row[self._status_i] == "infeasible":
                out[row[i] or "?"] = out.get(row[i] or "?", 0) + 1
        return out

    def complete(self) -> bool:
        c = self.counts()
        return c["missing"] == 0 and c["lost"] == 0

    def finish(self, state: str, run: dict | None = None) -> Path | None:
        """Close the journal; write the final table if every point has its row."""
        if self._f is not None:
            self._f.flush()
            os.fsync(self._f.fileno())
            self._f.close()
            self._f = None
        if run is not None:
            self.runs.append(run)
        final = None
        if self.complete():
            final = self.dir / RESULTS
            tmp = final.with_suffix(".csv.tmp")
            with open(tmp, "w", encoding="utf-8", newline="") as f:
                w = csv.writer(f, lineterminator="\n")
                w.writerow(self.headers)
                for p in self.spec.points:  # sorted by point id
                    row = list(self.rows[p.key])
                    row[self._point_i] = str(p.id)
                    w.writerow(row)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, final)
            state = "complete"
        self.write_sidecar(state)
        return final

    def write_sidecar(self, state: str) -> None:
        spec = self.spec
        doc = {
            "format": FORMAT,
            "study": spec.name,
            "description": spec.description,
            "state": state,
            "spec_file": str(spec.path.resolve()),
            "points": len(spec.points),
            "counts": self.counts(),
            "limiting": self.limiting_counts(),
            "stale_journal_rows": self.stale,
            "final_table": RESULTS if state == "complete" else None,
            "journal": JOURNAL,
            "columns": [
                {"header": c.header, "name": c.name, "unit": c.unit, "description": c.description}
                for c in spec.columns
            ],
            "groups": [g.as_dict() for g in spec.groups],
            "cases": spec.cases,
            "analyses": spec.analyses,
            "runs": self.runs,
        }
        tmp = self.dir / (SIDECAR + ".tmp")
        tmp.write_text(json.dumps(doc, indent=1, default=str), encoding="utf-8")
        os.replace(tmp, self.dir / SIDECAR)


def read_table(out_dir: str | Path) -> tuple[list[str], list[dict[str, str]], dict]:
    """(headers, rows as dicts of text, sidecar) of a study directory: the final table if
    there is one, else the journal (latest row per point)."""
    d = Path(out_dir)
    side = {}
    try:
        side = json.loads((d / SIDECAR).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        pass
    path = d / RESULTS
    if not path.is_file():
        path = d / JOURNAL
    if not path.is_file():
        raise StudySpecError(f"{d}: no {RESULTS} or {JOURNAL}; run 'ftv study run SPEC --out {d}'")
    with open(path, encoding="utf-8", newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise StudySpecError(f"{path} is empty")
    header = rows[0]
    latest: dict[str, dict[str, str]] = {}
    for r in rows[1:]:
        if len(r) == len(header):
            d_ = dict(zip(header, r, strict=True))
            latest[d_.get("key", str(len(latest)))] = d_
    out = sorted(latest.values(), key=lambda r: int(r.get("point") or 0))
    side["_table"] = path.name
    return header, out, side
