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

No file is written through a symbolic link: the directory itself, and every entry a run
reads or writes (the files above, the ``*.tmp`` files the tables are written to before
they are renamed into place, the uncertainty tables), must not be a link, a FIFO or a
device; a run refuses such an entry naming it, before it writes anything. Every file is
opened with ``O_NOFOLLOW`` (a temporary file created with ``O_EXCL``), so a link planted
while the run goes on is refused too, never followed.

``study.json`` is read back on ``--resume`` and checked field by field before anything is
removed or written: a damaged sidecar is refused naming the field, and the results stay.

A resume is refused when the spec, the system (the ``.ssp`` archive or the files of an SSP
folder) or a swapped FMU differs from what the directory was computed from (their SHA-256
are in ``study.json`` under ``inputs``); the message names what changed.

Both CSV files have the header ``name [unit]``; floats are written so that they read back
exactly. Resume matches rows to points by their ``key`` (a hash of the point's
definition), so the rows of points that did not change are reused.
"""

from __future__ import annotations

import csv
import errno
import hashlib
import io
import json
import os
import shlex
import stat
import time
from pathlib import Path

from ..inputs import InputError, decode, read_bytes, read_text
from ..outputs import file_kind
from ..units import header_unit
from .columns import fmt
from .errors import StudySpecError
from .model import StudySpec

FORMAT = "ftv-study/1"
JOURNAL = "points.csv"
RESULTS = "results.csv"
SIDECAR = "study.json"
SPEC_COPY = "spec.toml"
PARQUET = "results.parquet"
LOCK = ".lock"
#: the suffix of the file a table is written to before it is renamed into place
TMP = ".tmp"
#: written by ftv.study.uncertainty into a finished study's directory
UNCERTAINTY = ("uncertainty.csv", "sensitivity.csv")
#: every entry of the directory a run reads or writes: none may be a link (module doc)
ENTRIES = (JOURNAL, RESULTS, SIDECAR, SPEC_COPY, PARQUET, LOCK, *UNCERTAINTY) + tuple(
    n + TMP for n in (RESULTS, SIDECAR, SPEC_COPY, PARQUET, *UNCERTAINTY)
)
#: statuses that a resume computes again (``error`` too with retry_errors)
REDO = ("lost",)


class StudyStoreError(ValueError):
    """An output directory that does not fit the study (message says what to do)."""


_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)
_BINARY = getattr(os, "O_BINARY", 0)


def _link_refused(f: Path) -> StudyStoreError:
    try:
        to = os.readlink(f)
    except OSError:
        to = "?"
    return StudyStoreError(
        f"{f} is a symbolic link (to {to}); a study writes no file through a link (it would "
        f"overwrite {to}): remove the link (rm {shlex.quote(str(f))}) and run again, or "
        "choose another --out"
    )


def _check_entry(f: Path) -> None:
    """Refuse an entry of the study directory that is a link or not a regular file."""
    try:
        st = os.lstat(f)
    except FileNotFoundError:
        return
    if stat.S_ISLNK(st.st_mode):
        raise _link_refused(f)
    if not stat.S_ISREG(st.st_mode):
        raise StudyStoreError(
            f"{f} is {file_kind(st.st_mode)}, not a regular file; refusing to write over it: "
            "remove it, or choose another --out"
        )


def _open_entry(f: Path, flags: int, mode: int = 0o644) -> int:
    """``os.open`` of an entry of the study directory, never through a link (``O_NOFOLLOW``),
    never blocking on a FIFO (``O_NONBLOCK``) and only a regular file (checked on the
    descriptor); returns the descriptor."""
    try:
        fd = os.open(f, flags | _NOFOLLOW | _NONBLOCK | _CLOEXEC | _BINARY, mode)
    except FileExistsError:  # O_EXCL: the name was taken (by a link, or another process)
        if os.path.islink(f):
            raise _link_refused(f) from None
        raise StudyStoreError(
            f"{f} appeared while this run was about to write it: is another process writing "
            f"into {f.parent}? Run again once it ended, or choose another --out"
        ) from None
    except OSError as exc:
        if exc.errno in (errno.ELOOP, errno.EMLINK) or os.path.islink(f):
            raise _link_refused(f) from None
        raise
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise StudyStoreError(
            f"{f} is {file_kind(st.st_mode)}, not a regular file; refusing to use it: remove it, "
            "or choose another --out"
        )
    return fd


def _write_new(final: Path, write, text: bool = True) -> Path:
    """Write ``final`` through a new file beside it (``final`` + ``.tmp``, created with
    ``O_EXCL | O_NOFOLLOW``; a regular leftover of a killed run is removed first, a link
    refused), renamed over ``final`` once complete. ``write(f)`` writes the content to
    ``f`` (text: UTF-8, no newline translation; else binary)."""
    tmp = final.with_name(final.name + TMP)
    _check_entry(tmp)
    tmp.unlink(missing_ok=True)
    fd = _open_entry(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL)
    try:
        kw = {"encoding": "utf-8", "newline": ""} if text else {}
        with open(fd, "w" if text else "wb", **kw) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, final)  # (a rename replaces a link at final, never writes through it)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return final


def _csv_rows(text: str, path: Path, error=None) -> list[list[str]]:
    """The rows of a CSV text; no field is too long for it (csv's default limit, 128 KiB,
    raised to the text's length for this read), a malformed one raises ``error``."""
    error = error or StudyStoreError
    old = csv.field_size_limit()
    csv.field_size_limit(max(old, len(text) + 1))
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        return list(reader)
    except csv.Error as exc:
        raise error(
            f"{path}: line {reader.line_num}: not a CSV row ({exc}); it was damaged or edited"
        ) from None
    finally:
        csv.field_size_limit(old)


def _read_journal(path: Path, repair: bool = False) -> tuple[list[str] | None, list[list[str]]]:
    """Header and rows of a journal; a torn last line (killed while writing) is dropped,
    and with ``repair`` cut from the file so that appending goes on cleanly."""
    if not os.path.lexists(path):
        return None, []
    fix = "start the study over with --force (it discards the rows), or choose another --out"
    try:
        data = read_bytes(path, "study journal", max_bytes=None, follow=False)
    except InputError as exc:
        raise StudyStoreError(f"{exc}; or {fix}") from None
    if data and not data.endswith(b"\n"):
        cut = data.rfind(b"\n") + 1
        if repair:
            fd = _open_entry(path, os.O_RDWR)
            try:
                os.ftruncate(fd, cut)
            finally:
                os.close(fd)
        data = data[:cut]
    if not data:
        return None, []
    try:
        text = decode(data, path, "study journal")
    except InputError as exc:
        raise StudyStoreError(f"{exc}; or {fix}") from None
    try:
        rows = _csv_rows(text, path)
    except StudyStoreError as exc:
        raise StudyStoreError(f"{exc}: {fix}") from None
    header, body = rows[0], rows[1:]
    return header, [r for r in body if len(r) == len(header)]


def _sha256(path: Path) -> str:
    """The SHA-256 of the regular file ``path``, through the user's FMU cache's index of
    file digests (:func:`ftv.master.fmu_cache.file_sha256`: by the file's identity; the
    default SSP is 30 MB, which was hashed in every study process)."""
    from ..master.fmu_cache import file_sha256

    fd = os.open(path, os.O_RDONLY | _NONBLOCK | _CLOEXEC | _BINARY)  # (a FIFO: no wait)
    with open(fd, "rb") as f:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise StudyStoreError(
                f"{path}: is {file_kind(mode)}, not a regular file; the study's system "
                "and FMUs must be files: give the path of the file"
            )
        return file_sha256(f)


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

    def _check_dir(self) -> None:
        """Refuse a directory that is a link (a study writes into its folder itself) or a
        file."""
        d = self.dir
        if os.path.islink(d):
            raise StudyStoreError(
                f"--out {d} is a symbolic link (to {os.readlink(d)}); a study writes into "
                "a folder itself, never through a link: give the folder "
                f"(--out {shlex.quote(os.path.realpath(d))}) or another --out"
            )
        if d.exists() and not d.is_dir():
            raise StudyStoreError(f"--out {d} is a file, not a directory")

    def check(self, resume: bool = False, force: bool = False) -> None:
        """Read what the directory holds and refuse what does not fit; writes nothing."""
        self._check_dir()
        journal = self.dir / JOURNAL
        for name in ENTRIES:  # no link, FIFO or device among them: before reading any
            f = self.dir / name
            _check_entry(f)
            if name != SPEC_COPY and f.exists() and os.path.samefile(f, self.spec.path):
                raise StudyStoreError(f"{f} is the study spec; choose another --out")
        exists = journal.is_file() or (self.dir / SIDECAR).is_file()
        if exists and not (resume or force):
            raise StudyStoreError(
                f"{self.dir} already holds a study; add --resume to compute only what is "
                "missing, or --force to start it over (or choose another --out)"
            )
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
        old = None
        if exists and resume:
            old = self._read_sidecar() or {}  # checked field by field (refused if damaged)
            before = old.get("inputs")
            if before is None:
                raise StudyStoreError(
                    f"{self.dir}: its study.json is missing or records no digests of the "
                    "spec and system it was computed from, so a resume cannot tell whether "
                    "they changed; use --force to start over (or another --out)"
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
        self.runs = list(old.get("runs", [])) if old else []

    def lock(self) -> None:
        """Hold the directory's lock (refused if another run holds it, or if the directory
        or its lock file is a link)."""
        self._check_dir()
        self.dir.mkdir(parents=True, exist_ok=True)
        self._check_dir()  # (made by another process as a link meanwhile)
        fd = _open_entry(self.dir / LOCK, os.O_RDWR | os.O_CREAT)
        f = open(fd, "r+", encoding="utf-8")  # noqa: SIM115 - held for the run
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
        self._check_dir()
        self.dir.mkdir(parents=True, exist_ok=True)
        if self._wipe:  # (unlinking a link removes the link, never its target)
            for name in (JOURNAL, RESULTS, SIDECAR, SPEC_COPY, PARQUET):
                (self.dir / name).unlink(missing_ok=True)
        header, _ = _read_journal(journal, repair=True)
        (self.dir / RESULTS).unlink(missing_ok=True)  # about to change: no stale final table
        (self.dir / PARQUET).unlink(missing_ok=True)
        fd = _open_entry(journal, os.O_WRONLY | os.O_APPEND | os.O_CREAT)
        self._f = open(fd, "a", encoding="utf-8", newline="")  # noqa: SIM115 - for the run
        self._writer = csv.writer(self._f, lineterminator="\n")
        if header is None:
            self._writer.writerow(self.headers)
            self._f.flush()
        _write_new(self.dir / SPEC_COPY, lambda f: f.write(self.spec.text))
        self.write_sidecar("running")

    def _read_sidecar(self) -> dict | None:
        """``study.json`` checked field by field (None: there is none); a damaged one is
        refused naming the field, so that nothing is removed or written on its word."""
        f = self.dir / SIDECAR
        if not os.path.lexists(f):
            return None
        fix = (
            f"restore it, or start the study over with --force (it discards the results in "
            f"{self.dir}), or choose another --out"
        )
        try:
            data = read_bytes(f, "study sidecar", max_bytes=None, follow=False)
            doc = json.loads(decode(data, f, "study sidecar"))
        except InputError as exc:
            raise StudyStoreError(f"{exc}; or {fix}") from None
        except (ValueError, RecursionError) as exc:
            raise StudyStoreError(f"{f}: not valid JSON ({exc}): {fix}") from None
        return _checked_sidecar(doc, f, fix)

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

            def table(f) -> None:
                w = csv.writer(f, lineterminator="\n")
                w.writerow(self.headers)
                for p in self.spec.points:  # sorted by point id
                    row = list(self.rows[p.key])
                    row[self._point_i] = str(p.id)
                    w.writerow(row)

            final = _write_new(self.dir / RESULTS, table)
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
        _write_new(self.dir / SIDECAR, lambda f: f.write(json.dumps(doc, indent=1, default=str)))

    def write_parquet(self) -> Path | None:
        """The final table as Parquet (pyarrow), units and descriptions in the schema."""
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:  # an optional part: the CSV is the reference
            return None
        from .arrow_columns import column_array

        cols = self.spec.columns
        arrays, fields = [], []
        rows = [self.rows[p.key] for p in self.spec.points]
        for i, c in enumerate(cols):
            texts = [str(p.id) if i == self._point_i else r[i] for p, r in
                     zip(self.spec.points, rows, strict=True)]  # fmt: skip
            kind, floats = _kind_of(c, texts)
            if kind == "float":
                values = floats
            elif kind == "int":
                values = [int(t) if t != "" else None for t in texts]
            elif kind == "bool":
                values = [None if t == "" else t == "true" for t in texts]
            else:
                values = texts
            arr = column_array(pa, kind, values)  # (pa.array's, without importing pandas)
            meta = {"unit": header_unit(c.unit) if c.unit else "", "description": c.description,
                    "header": c.header}  # fmt: skip
            fields.append(pa.field(c.name, arr.type, metadata=meta))
            arrays.append(arr)
        schema = pa.schema(fields, metadata={"ftv": json.dumps({"study": self.spec.name,
                                                                "format": FORMAT})})  # fmt: skip
        table = pa.Table.from_arrays(arrays, schema=schema)
        return _write_new(self.dir / PARQUET, lambda f: pq.write_table(table, f), text=False)


def _checked_sidecar(doc, f: Path, fix: str) -> dict:
    """The sidecar ``doc`` of ``f`` if every field a resume reads has the type ftv writes;
    else StudyStoreError naming the field."""

    def bad(field: str, want: str, got) -> StudyStoreError:
        return StudyStoreError(
            f"{f}: {field} is {_json_kind(got)}, not {want} as ftv writes it; the file was "
            f"damaged or edited: {fix}"
        )

    if not isinstance(doc, dict):
        raise bad("the document", "an object", doc)
    if doc.get("format") != FORMAT:
        raise StudyStoreError(
            f"{f}: format is {doc.get('format')!r}, not {FORMAT!r}: not the sidecar of a study "
            f"this ftv wrote: {fix}"
        )
    inputs = doc.get("inputs")
    if inputs is not None:
        if not isinstance(inputs, dict):
            raise bad('"inputs"', "an object of SHA-256 digests", inputs)
        for k, v in inputs.items():
            if not isinstance(v, str):
                raise bad(f'"inputs" {k!r}', "a SHA-256 digest (a string)", v)
    runs = doc.get("runs", [])
    if not isinstance(runs, list):
        raise bad('"runs"', "a list of runs", runs)
    for i, r in enumerate(runs):
        if not isinstance(r, dict):
            raise bad(f'"runs" [{i}]', "an object (one run)", r)
    return doc


_JSON_KINDS = {dict: "an object", list: "a list", str: "a string", bool: "a boolean",
               type(None): "null", int: "a number", float: "a number"}  # fmt: skip


def _json_kind(v) -> str:
    """What a JSON value is, for a message (its text cut short)."""
    kind = _JSON_KINDS.get(type(v), "a value")
    text = json.dumps(v, default=str)
    return f"{kind} ({text if len(text) <= 40 else text[:40] + '...'})"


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
    if given.exists() and not (given.is_file() or given.is_dir()):
        raise StudySpecError(
            f"{given}: is {file_kind(given.stat().st_mode)}, not a study's folder or table; give "
            "the folder of 'ftv study run --out', or its results.csv / results.parquet"
        )
    d = given.parent if given.is_file() else given
    side = {}
    try:  # (what it adds is the units and the state: a table without it still plots)
        side = json.loads(read_text(d / SIDECAR, "study sidecar", max_bytes=None))
    except (InputError, ValueError, RecursionError):
        pass
    if not isinstance(side, dict):
        side = {}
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
    try:  # (a FIFO is refused unopened; an invalid byte named by its offset)
        text = decode(read_bytes(path, "study table", max_bytes=None), path, "study table")
    except InputError as exc:
        raise StudySpecError(f"{exc}; or run the study again into a new --out") from None
    rows = _csv_rows(text, path, StudySpecError)
    if not rows:
        raise StudySpecError(f"{path} is empty")
    header = rows[0]
    latest: dict[str, dict[str, str]] = {}
    for r in rows[1:]:
        if len(r) == len(header):
            d_ = dict(zip(header, r, strict=True))
            latest[d_.get("key", str(len(latest)))] = d_

    def point(r: dict) -> int:
        try:
            return int(r.get("point") or 0)
        except ValueError:
            raise StudySpecError(
                f"{path}: point {r.get('point')!r} is not a point number (the file was "
                "damaged or edited); run the study again into a new --out"
            ) from None

    out = sorted(latest.values(), key=point)
    side["_table"] = path.name
    return header, out, side
