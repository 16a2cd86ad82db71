"""Build every component FMU into fmus/ and pack the SSP system into ssp/CTAT.ssp.

    python build_fmus.py [--fmus-only] [--no-trim]

Each FMU is a pythonfmu FMI 2.0 co-simulation FMU that carries its own copy of the
physics core (see ftv.fmi.build). The SSP's Controls and initial-state parameter sets are
the trimmed 288 km/h cruise of the default system (trimmed on the FMUs just built);
``--no-trim`` writes the untrimmed defaults. Fails loudly (exit 1) on a broken component.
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

#: FMUS: (slave script, class name) of the FMUs, and the 288 km/h cruise (seed case study)
#: at which the packed SSP starts: ftv.builder reads them from ftv/data/ctat/system.toml
from ftv.builder import CRUISE_ALTITUDE_M, CRUISE_SPEED_M_S, FMUS  # noqa: E402


def build_all(verbose: bool = True, dest: Path = FMU_DIR) -> list[Path]:
    """Build every component FMU of the CTAT into ``dest``; return their paths."""
    from ftv.builder import build_fmus

    return build_fmus(dest, None, verbose=verbose)  # what `ftv build` runs


def cruise_trim(variant: str = "default") -> tuple[dict, dict]:
    """Trim a variant of the system (as just written) at the case-study cruise."""
    from ftv.core.models.rigid_body import STATE_NAMES
    from ftv.master.system import CoSimSystem
    from ftv.trim import api

    with CoSimSystem(SSP_DIR, variant) as system:
        res = api.trim_phase(system, "cruise", V=CRUISE_SPEED_M_S, h=CRUISE_ALTITUDE_M)
    if not res.feasible:
        raise SystemExit(
            f"build_fmus: the 288 km/h cruise of variant {variant!r} does not trim: {res.message}"
        )
    controls = {f"{k}_cmd": v for k, v in res.controls.items()}
    state = {f"{n}_0": v for n, v in zip(STATE_NAMES, res.state, strict=True)}
    return controls, state


def write_ssp(controls=None, initial_state=None, variant_trims=None) -> Path:
    from ftv.ssp.archive import pack_ssp
    from ftv.ssp.write import write_ssp_directory

    write_ssp_directory(
        FMU_DIR,
        SSP_DIR,
        controls=controls,
        initial_state=initial_state,
        copy_fmus=True,
        variant_trims=variant_trims,
    )
    from ftv.autopilot.ssp import AUTOPILOT_SSV, write_closed_loop_variants

    if (SSP_DIR / AUTOPILOT_SSV).is_file():  # closed-loop variants (issue 16)
        write_closed_loop_variants(SSP_DIR, FMU_DIR)
    else:
        print(f"  no {AUTOPILOT_SSV}: closed-loop variants left out (`ftv autopilot design`)")
    pack_ssp(SSP_DIR, SSP_FILE)
    return SSP_FILE


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmus-only", action="store_true", help="build the FMUs, not the SSP")
    ap.add_argument("--no-trim", action="store_true", help="SSP with untrimmed controls")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    try:
        print(f"building {len(FMUS)} FMUs into {FMU_DIR.relative_to(ROOT)}/")
        build_all()
        if not args.fmus_only:
            write_ssp(initial_state={"h_0": CRUISE_ALTITUDE_M, "u_0": CRUISE_SPEED_M_S})
            if not args.no_trim:
                from ftv.ssp.system import VARIANTS

                trims = {}  # each variant flies from its own trim (issue 12)
                for name in VARIANTS:
                    c, x = cruise_trim(name)
                    src = f"trimmed 288 km/h cruise of variant {name!r} (build_fmus.py)"
                    trims[name] = dict(
                        controls=c, initial_state=x, controls_source=src, initial_state_source=src
                    )
                controls, state = trims["default"]["controls"], trims["default"]["initial_state"]
                write_ssp(controls, state, variant_trims=trims)
                print(
                    f"  SSP controls: trimmed 288 km/h cruise, throttle "
                    f"{controls['throttle_L_cmd']:.4f}, ms_pitch {controls['ms_pitch_L_cmd']:.4f}"
                )
            print(f"  packed {SSP_FILE.relative_to(ROOT)}")
    except FmuBuildError as exc:
        print(f"build_fmus: FAILED: {exc}", file=sys.stderr)
        return 1
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
