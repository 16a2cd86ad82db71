"""Output files that never destroy anything.

Every file a command writes (a result CSV, its sidecars, a report, a figure, a study's
tables) goes through two rules:

1. :func:`check_output` before anything runs: the target must be a new path or a regular
   file (or, for a folder output, a folder); a device, a FIFO, a socket, a directory where
   a file is wanted, a symbolic link to any of these, or one of the run's own inputs (the
   ``.ssp``, a ``--swap`` FMU, the study spec) is refused with a message naming it.
2. :func:`atomic_write_bytes` / :func:`atomic_write_text` / :func:`replace_into`: the
   content is written to a new file beside the target and renamed over it only once it is
   complete, so the previous file stays until then (a rename within a folder is atomic on
   POSIX and Windows).
"""

from __future__ import annotations

import csv
import os
import stat
import threading
from collections.abc import Iterable
from pathlib import Path

from .interrupts import shielded

#: a run writing more result rows than this is refused unless --max-rows (max_rows=) is
#: raised: ``ftv simulate`` and ``ftv fly`` alike (a 1e-9 s step ran until killed)
DEFAULT_MAX_ROWS = 1_000_000


class OutputError(ValueError):
    """An output path that would destroy something (message names it and the fix)."""


#: (test of a st_mode, what a message calls such a file), the first that holds names it
_FILE_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISREG, "a regular file"),
)


def file_kind(mode: int) -> str:
    """What a file of ``st_mode`` ``mode`` is, in words ("a folder", "a FIFO", ...)."""
    return next((kind for test, kind in _FILE_KINDS if test(mode)), "not a regular file")


def _same(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def _is_input(path: Path, inputs: Iterable) -> Path | None:
    for raw in inputs:
        if raw is None:
            continue
        inp = Path(raw)
        if _same(path, inp):
            return inp
    return None


def check_output(
    path: str | Path, *, inputs: Iterable = (), what: str = "--out", folder: bool = False
) -> Path:
    """Refuse an output path that is not a new path or a regular file (``folder``: a
    directory), or that is one of ``inputs``; returns the path. Writes nothing."""
    p = Path(path)
    if str(path) == "":
        raise OutputError(f"{what}: empty path; give a file name")
    if not folder and str(path).endswith(("/", os.sep)):  # Path() drops the slash: a new
        # 'outdir/' was written as a file named outdir
        raise OutputError(
            f"{what} {path}: names a folder (it ends in '/'); give a file name, e.g. "
            f"{Path(path) / 'results.csv'}"
        )
    try:
        st = os.stat(p)  # follows a symbolic link: what would be written over
    except FileNotFoundError:
        st = None
        if p.is_symlink():
            raise OutputError(
                f"{what} {p}: a symbolic link to nothing ({os.readlink(p)}); remove it or "
                "give another path"
            ) from None
    except OSError as exc:
        raise OutputError(f"{what} {p}: cannot inspect it ({exc.strerror or exc})") from None
    link = " (through a symbolic link)" if p.is_symlink() else ""
    if st is not None:
        ok = stat.S_ISDIR(st.st_mode) if folder else stat.S_ISREG(st.st_mode)
        if not ok:
            want = "a folder" if folder else "a regular file or a new path"
            raise OutputError(
                f"{what} {p}: is {file_kind(st.st_mode)}{link}; refusing to write over it "
                f"(give {want})"
            )
    inp = _is_input(p, inputs)
    if inp is not None:
        raise OutputError(
            f"{what} {p}: is one of the run's inputs ({inp}); refusing to write over it "
            "(give another path)"
        )
    parent = p.parent
    # the nearest existing ancestor must be a folder
    anc = parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if anc.exists() and not anc.is_dir():
        raise OutputError(f"{what} {p}: {anc} is not a folder")
    return p


def check_outputs(paths: Iterable, *, inputs: Iterable = (), what: str = "--out") -> None:
    inputs = list(inputs)
    for p in paths:
        check_output(p, inputs=inputs, what=what)


def _temp_beside(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def replace_into(tmp: str | Path, path: str | Path) -> Path:
    """Rename a finished file over ``path`` (after checking ``path`` once more)."""
    path = Path(path)
    check_output(path, what="output")
    os.replace(tmp, path)
    return path


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to a new file beside ``path``, then rename it over ``path``."""
    path = Path(path)
    check_output(path, what="output")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_beside(path)
    try:
        with open(tmp, "xb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def save_figure(fig, path: str | Path, dpi: int = 150) -> list[Path]:
    """Save a matplotlib figure as PNG (``dpi``, at least 150) and as SVG beside it, each
    written beside its target and renamed into place; returns both paths."""
    path = Path(path)
    out = []
    for p, fmt in ((path.with_suffix(".png"), "png"), (path.with_suffix(".svg"), "svg")):
        check_output(p, what="figure")
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = _temp_beside(p)
        try:
            fig.savefig(tmp, format=fmt, dpi=max(dpi, 150), metadata=_fig_meta(fmt))
            os.replace(tmp, p)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        out.append(p)
    return out


def _fig_meta(fmt: str) -> dict:
    # no dates or versions in the files: the same figure twice gives the same bytes
    if fmt == "svg":
        return {"Date": None, "Creator": None}
    if fmt == "png":
        return {"Software": None}
    return {}


class FlushedCsv:
    """A CSV file written row by row into a new file (``open(..., "x")``: never through a
    symbolic link or over a file that appeared meanwhile), on disk at least every
    ``seconds`` - also while the writer waits (a step that hangs): a flusher thread - and
    every ``every`` rows. The one row-streaming file of ``ftv simulate``'s results
    (:class:`ftv.master.results.ResultWriter`) and ``ftv fly``'s trajectory."""

    def __init__(self, path: str | Path, header: list[str], *, seconds: float = 1.0,
                 every: int | None = None, name: str = "ftv-csv"):  # fmt: skip
        self._fh = open(path, "x", newline="", encoding="utf-8")  # noqa: SIM115
        self._csv = csv.writer(self._fh)
        self._csv.writerow(header)
        self._fh.flush()
        self.rows = 0
        self._every, self._n = every, 0
        self._seconds = seconds
        self._lock = threading.Lock()
        self._dirty = False
        self._stop = threading.Event()
        self._flusher = threading.Thread(target=self._flush_loop, name=name, daemon=True)
        self._flusher.start()

    def _flush_loop(self) -> None:
        while not self._stop.wait(self._seconds):
            with self._lock:
                if self._dirty and not self._fh.closed:
                    try:
                        self._fh.flush()
                    except (OSError, ValueError):  # (a full disk shows at close)
                        return
                    self._dirty = False

    def writerow(self, text: list[str]) -> None:
        self._put(self._csv.writerow, text)

    def writeline(self, fields: list[str]) -> None:
        """A row of fields that need no quoting (numbers), joined as the csv module joins
        them (its "\r\n" line end): :meth:`writerow`'s bytes without its scan of every
        character (a third of a result row's cost)."""
        self._put(self._fh.write, ",".join(fields) + "\r\n")

    def _put(self, write, row) -> None:
        # shielded: a signal between the write and the count made a flight's note say 162
        # rows of a file that held 163 (CI, stop 34); it is delivered when the row is done
        with shielded(), self._lock:
            write(row)
            self._dirty = True
            self.rows += 1
            if self._every is not None:
                self._n += 1
                if self._n >= self._every:
                    self._fh.flush()
                    self._n = 0
                    self._dirty = False

    def close(self) -> None:
        """Stop the flusher, write everything through to the disk (fsync) and close."""
        self._stop.set()
        with self._lock:
            self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
