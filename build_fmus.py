"""Build every component FMU into fmus/ and pack the SSP system into ssp/CTAT.ssp.

    python build_fmus.py [--fmus-only] [--no-trim] [--fmi 2|3|both]

Each component is built twice from its one class (``--fmi`` picks one): an FMI 2.0
co-simulation FMU (pythonfmu) into fmus/ and an FMI 3.0 one (pythonfmu3) into fmus/fmi3/;
each carries its own copy of the physics core (see ftv.fmi.build). The SSP's Controls
and initial-state parameter sets are the trimmed 288 km/h cruise of the default system
(trimmed on the FMUs just built);
``--no-trim`` packs the archives with the untrimmed defaults (the tracked ssp/ folder keeps
the trimmed system). Fails loudly (exit 1) on a broken component.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))

from ftv.fmi.build import FmuBuildError, build_fmu  # noqa: E402, F401 (build_fmu: re-exported)

COMPONENTS = ROOT / "components"
FMU_DIR = ROOT / "fmus"
SSP_DIR = ROOT / "ssp"
SSP_FILE = SSP_DIR / "CTAT.ssp"

from ftv.builder.cruise import cruise_label, untrimmed_start  # noqa: E402

#: (slave script, class name) -> FMU model name; the list lives in ftv.builder.make (ftv build)
from ftv.builder.make import FMUS  # noqa: E402


def build_all(
    verbose: bool = True, dest: Path = FMU_DIR, standards: tuple[str, ...] = ("2.0", "3.0")
) -> list[Path]:
    """Build every component FMU of the CTAT into ``dest`` (the FMI 3.0 editions into
    ``dest/fmi3``); return their paths, the FMI 2.0 editions first."""
    from ftv.builder.make import build_fmus

    return build_fmus(dest, None, verbose=verbose, standards=standards)  # as `ftv build`


def cruise_trim(variant: str = "default") -> tuple[dict, dict]:
    """Trim a variant of the system (as just written) at the case-study cruise."""
    from ftv.builder.default_system import cruise_trim as trim

    return trim(SSP_DIR, variant)


def write_ssp(controls=None, initial_state=None, variant_trims=None) -> Path:
    from ftv.builder.default_system import write_ssp as write

    return write(FMU_DIR, SSP_DIR, SSP_FILE, controls, initial_state, variant_trims)


def compile_host_code() -> None:
    """Write the bytecode of the host package ``ftv/`` at build time, as an installed package
    has it: a process started with PYTHONDONTWRITEBYTECODE (or from a read-only checkout)
    then does not compile the ~45 modules a command imports at every start (~0.2-0.3 s of
    CPU of ``ftv trim cruise``, measured). Python checks each file's time stamp: an edited
    module is compiled again, never run stale. The FMUs never carry it (ftv.fmi.build)."""
    import compileall

    compileall.compile_dir(ROOT / "ftv", quiet=1)


def write_untrimmed() -> None:
    """``--no-trim``: pack ssp/CTAT.ssp, ssp/CTAT-fmi3.ssp and the variant archives with
    the untrimmed defaults, written in a temporary copy of ssp/: the tracked folder keeps
    the trimmed system (a build rewrites no tracked file)."""
    import shutil
    import tempfile

    from ftv.builder.default_system import SSP_FMI3_NAME, write_fmi3_ssp
    from ftv.builder.default_system import write_ssp as write

    x0 = untrimmed_start()
    untrimmed = {"default": {"controls": None, "initial_state": x0}}
    with tempfile.TemporaryDirectory(prefix="ftv-untrimmed-") as tmp:
        d = Path(tmp) / "ssp"
        shutil.copytree(SSP_DIR, d, ignore=shutil.ignore_patterns("*.fmu", "*.ssp", "variants"))
        write(FMU_DIR, d, SSP_FILE, None, x0)  # (the variant archives: ssp/variants/)
        write_fmi3_ssp(FMU_DIR / "fmi3", d, SSP_DIR / SSP_FMI3_NAME, untrimmed)
    print("  --no-trim: the untrimmed system packed; the ssp/ folder keeps the trimmed one")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmus-only", action="store_true", help="build the FMUs, not the SSP")
    ap.add_argument("--no-trim", action="store_true", help="SSP with untrimmed controls")
    ap.add_argument(
        "--fmi",
        choices=("2", "3", "both"),
        default="both",
        help="FMI standard: 2 (fmus/), 3 (fmus/fmi3/; no SSP) or both (default)",
    )
    args = ap.parse_args(argv)
    from ftv.builder.make import fmi_standards

    standards = fmi_standards(args.fmi)
    t0 = time.perf_counter()
    try:
        eds = " and ".join(f"FMI {s}" for s in standards)
        print(f"building {len(FMUS)} FMUs ({eds}) into {FMU_DIR.relative_to(ROOT)}/")
        build_all(standards=standards)
        if "2.0" not in standards:
            print("  --fmi 3: no SSP written (it is written from the FMI 2.0 editions)")
        elif not args.fmus_only:
            if args.no_trim:
                write_untrimmed()
            else:  # each variant flies from its own trim (issue 12)
                from ftv.builder.default_system import trim_and_write

                controls = trim_and_write(FMU_DIR, SSP_DIR, SSP_FILE)
                print(
                    f"  SSP controls: trimmed {cruise_label()} cruise, throttle "
                    f"{controls['throttle_L_cmd']:.4f}, ms_pitch {controls['ms_pitch_L_cmd']:.4f}"
                )
            print(f"  packed {SSP_FILE.relative_to(ROOT)}")
    except FmuBuildError as exc:
        print(f"build_fmus: FAILED: {exc}", file=sys.stderr)
        return 1
    compile_host_code()
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
