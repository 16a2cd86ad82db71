"""The tracked trimmed start (``ftv/data/ctat/trimmed_start.json``): checked, or written.

The FMUs' own start values are the default system's trimmed cruise
(:mod:`ftv.core.start_point`). The build checks the file against its fresh trim of the
default variant (:func:`check`, called by ``ftv.builder.default_system.trim_and_write``)
and never writes it: another machine's trim differs in the last digits. When the physics
moved the trim beyond ``ftv.ssp.generated.TRIM``, the build fails naming the number, and
a maintainer writes the file again (then rebuilds, so the FMUs carry it)::

    .venv/bin/python -m ftv.builder.trimmed_start --write   # trims fmus/ (build them first)
    .venv/bin/python build_fmus.py

Without ``--write`` the command checks the file against a fresh trim and exits 1 if it is
stale; ``--write`` writes it only then (or when it is missing or malformed), atomically.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

from ..core.start_point import (
    SIGNIFICANT_DIGITS,
    TRIMMED_START_FILE,
    StartPointError,
    start_value,
)
from ..fmi.errors import FmuBuildError
from ..ssp.generated import TRIM

__all__ = ["StaleStartError", "check", "main", "render", "trim_default"]

SOURCE = (
    "trim of the default system by build_fmus.py (ftv.builder.default_system.cruise_trim: "
    "variant 'default' at the system.toml [start] speed and altitude, 288 km/h at sea level)"
)
_WRITE = "python -m ftv.builder.trimmed_start --write"


class StaleStartError(FmuBuildError):
    """The tracked trimmed start disagrees with a fresh trim beyond the tolerance (a build
    error: ``build_fmus.py`` and ``ftv build`` fail with its message)."""


def _groups(trim: dict) -> dict[str, dict[str, float]]:
    """``{"controls": {...}, "airframe": {...}}`` of a ``cruise_trim``-style result."""
    return {"controls": dict(trim["controls"]), "airframe": dict(trim["initial_state"])}


def _units() -> dict[str, dict[str, str]]:
    """The unit of every value (those the FMU variables declare)."""
    from ..core.models.rigid_body import STATE_NAMES, STATE_UNITS

    controls = ("throttle_L", "throttle_R", "ms_pitch_L", "ms_pitch_R", "ms_yaw")
    return {
        "controls": {f"{n}_cmd": "1" for n in controls},
        "airframe": {f"{n}_0": u for n, u in zip(STATE_NAMES, STATE_UNITS, strict=True)},
    }


def render(trim: dict) -> str:
    """The file's text for a fresh trim (``{"controls": ..., "initial_state": ...}``)."""
    units, groups = _units(), _groups(trim)
    data = {
        "description": "the default system's trimmed cruise start: the Controls' commands and "
        "the Airframe's initial state, the FMUs' own start values (ftv.core.start_point)",
        "source": SOURCE,
        "significant_digits": SIGNIFICANT_DIGITS,
        "check": f"the build compares a fresh trim with these values to {TRIM.rtol:g} "
        f"relative, {TRIM.atol:g} absolute (ftv.ssp.generated.TRIM) and never writes this "
        f"file; `{_WRITE}` does (docs/MAINTAINING.md)",
    }
    lines = [json.dumps(data, indent=2)[:-2] + ","]  # the header, then a group a line each
    for k, (g, names) in enumerate(units.items()):
        rows = [
            f'    "{n}": {{"value": {float(f"{groups[g][n]:.{SIGNIFICANT_DIGITS}g}") + 0.0!r}, '
            f'"unit": "{u}"}}'
            for n, u in names.items()
        ]
        end = "," if k < len(units) - 1 else ""
        lines.append(f'  "{g}": {{\n' + ",\n".join(rows) + f"\n  }}{end}")
    return "\n".join(lines) + "\n}\n"


def check(trim: dict) -> list[str]:
    """What of the tracked file disagrees with ``trim`` beyond ``TRIM`` (empty: agrees)."""
    groups, bad = _groups(trim), []
    for g, names in _units().items():
        for n, unit in names.items():
            old, new = start_value(g, n, unit), groups[g][n]
            if not TRIM.agree(old, new):
                bad.append(f"{g}.{n}: file {old!r} {unit}, fresh trim {new!r} {unit}")
    return bad


def require_current(trim: dict) -> None:
    """Raise :class:`StaleStartError` naming what moved, and the command that writes it."""
    bad = check(trim)
    if bad:
        raise StaleStartError(
            f"{TRIMMED_START_FILE} (the FMUs' start values) is stale beyond {TRIM}: "
            + "; ".join(bad)
            + f". If the trim moved as your change should move it, run `{_WRITE}`, then "
            "`python build_fmus.py`, and commit the file (docs/MAINTAINING.md)"
        )


def trim_default(fmu_dir: Path) -> dict:
    """The default variant's cruise trim on the FMUs of ``fmu_dir`` (an untrimmed SSP is
    written to a temporary folder for it)."""
    from .default_system import CRUISE_ALTITUDE_M, CRUISE_SPEED_M_S, cruise_trim, write_ssp

    with tempfile.TemporaryDirectory(prefix="ftv-start-") as tmp:
        d = Path(tmp) / "ssp"
        x0 = {"h_0": CRUISE_ALTITUDE_M, "u_0": CRUISE_SPEED_M_S}
        write_ssp(Path(fmu_dir), d, d / "CTAT.ssp", initial_state=x0, log=None)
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
