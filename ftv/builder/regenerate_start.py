"""Regenerate the tracked trimmed start (``ftv/data/ctat/trimmed_start.json``) from a
fresh trim of the default system (docs/MAINTAINING.md)::

    .venv/bin/python -m ftv.builder.regenerate_start [--write] [--fmus DIR]

Trims the default variant of the built FMUs (``fmus/``: run ``python build_fmus.py``
first) and compares the trim with the file (:mod:`.trimmed_start`, to ``TRIM``). Without
``--write`` it only checks (exit 1 if stale); with ``--write`` it writes the file, only
when it is stale, missing or malformed (a trim within ``TRIM`` is another machine's last
digits: nothing is written), atomically. Then rebuild: the FMUs carry the file.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from ..core.start_point import TRIMMED_START_FILE, StartPointError
from ..ssp.generated import TRIM
from .trimmed_start import check, render

__all__ = ["main", "trim_default"]


def trim_default(fmu_dir: Path) -> dict:
    """The default variant's cruise trim on the FMUs of ``fmu_dir`` (an untrimmed SSP is
    written to a temporary folder for it)."""
    from .cruise import untrimmed_start
    from .default_system import cruise_trim, write_ssp

    with tempfile.TemporaryDirectory(prefix="ftv-start-") as tmp:
        d = Path(tmp) / "ssp"
        write_ssp(Path(fmu_dir), d, d / "CTAT.ssp", initial_state=untrimmed_start(), log=None)
        controls, state = cruise_trim(d, "default")
    return {"controls": controls, "initial_state": state}


def main(argv: list[str] | None = None) -> int:
    from ..resources import CHECKOUT

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmus", type=Path, default=CHECKOUT / "fmus",
                    help="the built FMUs to trim (default: the checkout's fmus/)")  # fmt: skip
    ap.add_argument("--write", action="store_true", help=f"write {TRIMMED_START_FILE.name}")
    args = ap.parse_args(argv)
    trim = trim_default(args.fmus)
    try:
        bad = check(trim)
    except StartPointError as exc:  # missing or malformed: only --write mends it
        bad = [str(exc)]
    if not bad:  # another machine's last digits: nothing to write
        print(f"{TRIMMED_START_FILE.name} agrees with the fresh trim to {TRIM}; not written")
        return 0
    print("\n".join(bad))
    if not args.write:
        return 1
    tmp = TRIMMED_START_FILE.with_name(TRIMMED_START_FILE.name + ".part")
    tmp.write_text(render(trim), encoding="utf-8")
    os.replace(tmp, TRIMMED_START_FILE)
    print(f"wrote {TRIMMED_START_FILE}; now run `python build_fmus.py`")
    return 0


if __name__ == "__main__":
    sys.exit(main())
