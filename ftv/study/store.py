"""The results of a study in its output directory:

- ``points.csv``: the journal; one row per finished point, appended (and flushed) as the
  results arrive, in completion order. An interrupted study keeps every row written.
- ``results.csv``: the final table, every point of the spec sorted by point id; written
  (atomically) only when no point is missing, so it is never a partial table.
- ``study.json``: the sidecar: the columns with their units and meaning, the spec, the
  state (``running``, ``interrupted``, ``incomplete``, ``complete``), counts and runs.
- ``spec.toml``: a copy of the spec the directory was computed from.
- ``results.parquet``: the final table again, typed (numbers as float64, flags as
  booleans), with each column's unit and description in the Parquet schema metadata
  (field metadata ``unit``, ``description``; table metadata ``ftv``: the sidecar).
- ``.lock``: held (``flock``) by the run writing into the directory; a second run into
  the same directory is refused while the first one runs. The empty file stays when the
  run ends (removing it would let two later runs lock two different files of one name).

A resume is refused when the spec, the system (the ``.ssp`` archive or the files of an SSP
folder) or a swapped FMU differs from what the directory was computed from (their SHA-256
are in ``study.json`` under ``inputs``); the message names what changed.

Both CSV files have the header ``name [unit]``; floats are written so that they read back
exactly. Resume matches rows to points by their ``key`` (a hash of the point's
definition), so the rows of points that did not change are reused.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import time
from pathlib import Path

from ..units import header_unit
from .columns import fmt
from .spec import StudySpec, StudySpecError

FORMAT = "ftv-study/1"
JOURNAL = "points.csv"
RESULTS = "results.csv"
SIDECAR = "study.json"
SPEC_COPY = "spec.toml"
PARQUET = "results.parquet"
LOCK = ".lock"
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


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def input_digests(spec: StudySpec) -> dict[str, str]:
    """SHA-256 of what a study's rows depend on: the spec text, each SSP (an archive, or
    every file of an SSP folder) and each swapped FMU."""
    out = {"spec": hashlib.sha256(spec.text.encode("utf-8")).hexdigest()}
    seen = set()
    for g in spec.groups:
        ssp = Path(g.ssp)
        if ssp not in seen:
            seen.add(ssp)
            if ssp.is_dir():
                for f in sorted(p for p in ssp.rglob("*") if p.is_file()):
                    out[f"system {ssp.name}/{f.relative_to(ssp).as_posix()}"] = _sha256(f)
            elif ssp.is_file():
                out[f"system {ssp.name}"] = _sha256(ssp)
        for comp, fmu in g.swaps:
            out[f"FMU {comp} ({Path(fmu).name})"] = _sha256(Path(fmu))
    return out


def _changed(old: dict, new: dict) -> list[str]:
    names = []
    for k in sorted(set(old) | set(new)):
        if old.get(k) != new.get(k):
            what = "new" if k not in old else ("gone" if k not in new else "changed")
            names.append(f"{k} ({what})")
    return names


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
        self._lock = None
        self.inputs: dict[str, str] | None = None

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
        for name in (JOURNAL, RESULTS, SIDECAR, SPEC_COPY, PARQUET):
            f = self.dir / name
            if (f.exists() or f.is_symlink()) and not (f.is_file() and not f.is_symlink()):
                raise StudyStoreError(
                    f"{f} is not a regular file (a folder, device, FIFO or link); refusing "
                    "to write over it: choose another --out"
                )
            if f.exists() and os.path.samefile(f, self.spec.path) and name != SPEC_COPY:
                raise StudyStoreError(f"{f} is the study spec; choose another --out")
        if self.inputs is None:
            self.inputs = input_digests(self.spec)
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
        if exists and resume:
            old = self._read_sidecar() or {}
            before = old.get("inputs")
            if before is None:
                raise StudyStoreError(
                    f"{self.dir}: its study.json records no digests of the spec and system "
                    "it was computed from, so a resume cannot tell whether they changed; "
                    "use --force to start over (or another --out)"
                )
            changed = _changed(before, self.inputs)
            if changed:
                raise StudyStoreError(
                    f"cannot resume into {self.dir}: since it was computed, "
                    + "; ".join(changed[:6])
                    + (f" and {len(changed) - 6} more" if len(changed) > 6 else "")
                    + "; rows would mix two studies: use --force to start over, or write "
                    "to another --out"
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

    def lock(self) -> None:
        """Hold the directory's lock (refused if another run holds it)."""
        self.dir.mkdir(parents=True, exist_ok=True)
        f = open(self.dir / LOCK, "a+", encoding="utf-8")  # noqa: SIM115 - held for the run
        try:
            import fcntl

            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # pragma: no cover - no flock (Windows): no lock
            pass
        except OSError:
            f.seek(0)
            who = f.read().strip()
            f.close()
            raise StudyStoreError(
                f"another 'ftv study run' is writing into {self.dir}"
                + (f" (process {who})" if who else "")
                + "; wait for it to end, or choose another --out"
            ) from None
        f.seek(0)
        f.truncate()
        f.write(f"{os.getpid()}\n")
        f.flush()
        self._lock = f

    def unlock(self) -> None:
        if self._lock is not None:
            try:
                self._lock.seek(0)
                self._lock.truncate()
            except OSError:
                pass
            self._lock.close()  # (closing releases the flock)
            self._lock = None

    def begin(self) -> None:
        """Start writing: the journal opened for appending, the spec copy, the sidecar."""
        journal = self.dir / JOURNAL
        self.dir.mkdir(parents=True, exist_ok=True)
        if self._wipe:
            for name in (JOURNAL, RESULTS, SIDECAR, SPEC_COPY, PARQUET):
                (self.dir / name).unlink(missing_ok=True)
        header, _ = _read_journal(journal, repair=True)
        (self.dir / RESULTS).unlink(missing_ok=True)  # about to change: no stale final table
        (self.dir / PARQUET).unlink(missing_ok=True)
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
            self.write_parquet()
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
                {
                    "header": c.header,
                    "name": c.name,
                    "unit": header_unit(c.unit) if c.unit else None,
                    "description": c.description,
                }
                for c in spec.columns
            ],
            "groups": [g.as_dict() for g in spec.groups],
            "cases": spec.cases,
            "analyses": spec.analyses,
            "inputs": self.inputs if self.inputs is not None else input_digests(spec),
            "final_parquet": PARQUET if state == "complete" else None,
            "runs": self.runs,
        }
        tmp = self.dir / (SIDECAR + ".tmp")
        tmp.write_text(json.dumps(doc, indent=1, default=str), encoding="utf-8")
        os.replace(tmp, self.dir / SIDECAR)

    def write_parquet(self) -> Path | None:
        """The final table as Parquet (pyarrow), units and descriptions in the schema."""
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:  # an optional part: the CSV is the reference
            return None
        cols = self.spec.columns
        arrays, fields = [], []
        rows = [self.rows[p.key] for p in self.spec.points]
        for i, c in enumerate(cols):
            texts = [str(p.id) if i == self._point_i else r[i] for p, r in
                     zip(self.spec.points, rows, strict=True)]  # fmt: skip
            kind, floats = _kind_of(c, texts)
            if kind == "float":
                arr = pa.array(floats, pa.float64())
            elif kind == "int":
                arr = pa.array([int(t) if t != "" else None for t in texts], pa.int64())
            elif kind == "bool":
                arr = pa.array([None if t == "" else t == "true" for t in texts], pa.bool_())
            else:
                arr = pa.array(texts, pa.string())
            meta = {"unit": header_unit(c.unit) if c.unit else "", "description": c.description,
                    "header": c.header}  # fmt: skip
            fields.append(pa.field(c.name, arr.type, metadata=meta))
            arrays.append(arr)
        schema = pa.schema(fields, metadata={"ftv": json.dumps({"study": self.spec.name,
                                                                "format": FORMAT})})  # fmt: skip
        table = pa.Table.from_arrays(arrays, schema=schema)
        final = self.dir / PARQUET
        tmp = self.dir / (PARQUET + ".tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, final)
        return final


def _kind_of(col, texts: list[str]) -> tuple[str, list[float | None] | None]:
    """The Parquet kind of a column's texts, and for "float" the values (parsed once)."""
    if col.name in ("point",):
        return "int", None
    if col.unit is None:
        vals = [t for t in texts if t != ""]
        if vals and all(t in ("true", "false") for t in vals):
            return "bool", None
        return "str", None
    try:
        return "float", [float(t) if t != "" else None for t in texts]
    except ValueError:
        return "str", None


def read_parquet(path: str | Path) -> tuple[list[str], list[dict[str, str]]]:
    """(headers, rows as text dicts) of a study's Parquet table (as read_table gives)."""
    import pyarrow.parquet as pq

    from .columns import fmt

    table = pq.read_table(path)
    headers = []
    for f in table.schema:
        md = {k.decode(): v.decode() for k, v in (f.metadata or {}).items()}
        headers.append(md.get("header", f.name))
    cols = [table.column(i).to_pylist() for i in range(table.num_columns)]
    rows = [
        {h: fmt(v) for h, v in zip(headers, vals, strict=True)} for vals in zip(*cols, strict=True)
    ]
    return headers, rows


def read_table(out_dir: str | Path) -> tuple[list[str], list[dict[str, str]], dict]:
    """(headers, rows as dicts of text, sidecar) of a study: ``out_dir`` is its directory
    (the final table, CSV or Parquet, if there is one, else the journal: latest row per
    point) or one of its tables (``results.csv``, ``results.parquet``, ``points.csv``)."""
    given = Path(out_dir)
    d = given.parent if given.is_file() else given
    side = {}
    try:
        side = json.loads((d / SIDECAR).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        pass
    if given.is_file():
        path = given
    else:
        path = next((d / n for n in (RESULTS, PARQUET, JOURNAL) if (d / n).is_file()), None)
    if path is None:
        raise StudySpecError(
            f"{d}: no {RESULTS}, {PARQUET} or {JOURNAL}; run 'ftv study run SPEC --out {d}'"
        )
    if path.suffix == ".parquet":
        try:
            header, out = read_parquet(path)
        except Exception as exc:  # noqa: BLE001 - pyarrow raises several kinds
            raise StudySpecError(f"{path}: cannot read it as Parquet: {exc}") from None
        side["_table"] = path.name
        return header, out, side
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
