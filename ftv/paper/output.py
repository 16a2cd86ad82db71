"""Output of the report: everything is written into a work folder inside ``--out`` and
moved into place at the end, ``report.md`` last, so that an interrupted or failed run
leaves ``--out`` as it was; only folders and a report this package wrote are replaced."""

from __future__ import annotations

import os
from pathlib import Path

from ..outputs import atomic_write_text, replace_into
from .plan import PaperError

SUBDIRS = ("figures", "data")
#: marks the directories and the report this package wrote (it only ever replaces those)
MARKER = ".ftv-paper"
REPORT_TAG = "<!-- written by ftv paper (ftv.paper.run_paper) -->"


def check_out_dir(out_dir: Path) -> None:
    """Refuse to replace a report.md, figures/ or data/ that this package did not write."""
    rep = out_dir / "report.md"
    if rep.exists():
        with open(rep, encoding="utf-8", errors="replace") as fh:
            first = fh.readline().strip()
        if first != REPORT_TAG:
            raise PaperError(
                f"{rep} exists and was not written by 'ftv paper'; choose another --out "
                "directory or remove it"
            )
    for sub in SUBDIRS:
        d = out_dir / sub
        if d.exists() and not (d / MARKER).is_file():
            raise PaperError(
                f"{d} exists and was not written by 'ftv paper' (the run replaces its "
                f"{', '.join(SUBDIRS)} folders); choose another --out directory or remove it"
            )


def make_work_dirs(work: Path) -> tuple[Path, Path]:
    """The work folder's figures/ and data/, each marked as this package's."""
    figs, data = work / "figures", work / "data"
    for d in (figs, data):
        d.mkdir()
        (d / MARKER).write_text("written by ftv paper; replaced by its next run\n")
    return figs, data


def install(work: Path, out_dir: Path, text: str) -> Path:
    """Write the report into the work folder, then move the finished files into place,
    report.md last (a rename within one file system: atomic)."""
    atomic_write_text(work / "report.md", text)
    old = out_dir / "report.md"
    if old.exists():  # no report.md while its figures and data are being swapped
        os.replace(old, work / "old-report.md")
    for sub in SUBDIRS:
        dest = out_dir / sub
        if dest.exists():
            os.replace(dest, work / f"old-{sub}")
        os.replace(work / sub, dest)
    return replace_into(work / "report.md", out_dir / "report.md")
