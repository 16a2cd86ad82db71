"""The default system (the CTAT's FMUs and SSP) for every command and API call given no SSP.

Resolution (:func:`default_ssp`): ``$FTV_SSP`` if set (commands only, as before); else, in
a source checkout, the ``ssp/CTAT.ssp`` that ``python build_fmus.py`` packs (the developer
path of the README); else the system built from the package's own data on first use into
a user cache, ``$XDG_CACHE_HOME/ftv/<digest>/ssp/CTAT.ssp`` (default ``~/.cache``).
The digest covers the package version, every source and data file of ``ftv/`` and the
component scripts, so a changed package builds a new system and never uses a stale one.
The cache build is done once: under a lock (a second process waits for the first), into a
temporary folder renamed into place when complete, so an interrupted build leaves nothing
that looks finished.

:func:`build_system` is the build itself (FMUs, SSP, the per-variant cruise trims, the
closed-loop variants with the shipped autopilot gain schedule, and every variant also as
an archive of its own, ``ssp/variants/<variant>.ssp``, whose SystemStructure.ssd is that
variant: :func:`write_variant_archives`); ``build_fmus.py`` runs the same function on the
repository's ``fmus/`` and ``ssp/``.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import tempfile
from pathlib import Path

from .. import __version__
from ..resources import CHECKOUT, PACKAGE_DIR, in_checkout, source_path
from .cruise import cruise_label, untrimmed_start

SSP_NAME = "CTAT.ssp"
#: the default system with the FMI 3.0 editions (``fmus/fmi3``), packed next to SSP_NAME
SSP_FMI3_NAME = "CTAT-fmi3.ssp"
#: the folder beside SSP_NAME of the one-variant archives, ``<variant>.ssp`` (issue 29)
VARIANTS_DIR = "variants"
_DIGEST_SUFFIXES = {".py", ".toml", ".json", ".csv", ".c", ".in"}


def default_ssp(env: bool = True, build: bool = True, log=None) -> Path:
    """The default system's SSP (see the module docstring); ``env``: honour ``$FTV_SSP``;
    ``build=False``: the path only, nothing is built (for messages)."""
    if env and os.environ.get("FTV_SSP"):
        return Path(os.environ["FTV_SSP"])
    if in_checkout() and (CHECKOUT / "ssp" / SSP_NAME).exists():
        return CHECKOUT / "ssp" / SSP_NAME
    return cached_ssp(log=log) if build else cache_dir() / "ssp" / SSP_NAME


def cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "ftv"


def source_digest() -> str:
    """SHA-256 (16 hex digits) of the version, the package's files and the components."""
    h = hashlib.sha256(__version__.encode())
    comp = source_path("components")
    files = [p for p in sorted(PACKAGE_DIR.rglob("*")) if p.suffix in _DIGEST_SUFFIXES]
    files += sorted(comp.glob("*.py"))
    for p in files:
        if {"__pycache__", "_derived"} & set(p.parts):  # caches the build itself writes
            continue
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    return cache_root() / f"{__version__}-{source_digest()}"


def cached_ssp(log=None) -> Path:
    """The cached default system's SSP, built on first use (under a lock, atomically)."""
    final = cache_dir()
    ssp = final / "ssp" / SSP_NAME
    if ssp.is_file():
        return ssp
    final.parent.mkdir(parents=True, exist_ok=True)
    with _locked(final.with_name(final.name + ".lock")):
        if ssp.is_file():  # another process built it while this one waited
            return ssp
        if log:
            log(f"building the default system into {final} (first use, about a minute)")
        tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}-", dir=final.parent))
        try:
            build_system(tmp / "fmus", tmp / "ssp", tmp / "ssp" / SSP_NAME, log=None)
            if final.exists():  # an interrupted build of an older layout: replace it
                shutil.rmtree(final)
            os.replace(tmp, final)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return ssp


@contextlib.contextmanager
def _locked(path: Path):
    """An exclusive lock on ``path`` held for the block (blocks until it is free)."""
    with open(path, "a+b") as fh:
        if os.name == "nt":  # pragma: no cover - Windows
            import msvcrt

            fh.seek(0)
            msvcrt.locking(fh.fileno(), msvcrt.LK_LOCK, 1)
        else:
            import fcntl

            fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            if os.name != "nt":
                import fcntl

                fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


# ------------------------------------------------------------------ the build
def cruise_trim(ssp_dir: Path, variant: str = "default") -> tuple[dict, dict]:
    """Trim a variant of the system (as just written) at the case-study cruise."""
    from .cruise import cruise_trim as trim

    def refuse(why: str) -> SystemExit:
        return SystemExit(
            f"build_fmus: the {cruise_label()} cruise of variant {variant!r} does not trim: {why}"
        )

    return trim(ssp_dir, variant, refuse=refuse)


def write_ssp(fmu_dir: Path, ssp_dir: Path, ssp_file: Path, controls=None, initial_state=None,
              variant_trims=None, log=print, standard: str = "2.0",
              variants_dir: Path | None = None) -> Path:  # fmt: skip
    """Write the SSP folder of the FMUs in ``fmu_dir`` (closed-loop variants if the
    autopilot's parameter set is there) and pack it into ``ssp_file``, and each variant
    into ``variants_dir`` (default: VARIANTS_DIR beside ``ssp_file``); ``standard``: the
    FMI standard of those FMUs (:func:`ftv.ssp.write.write_ssp_directory`)."""
    from ..autopilot.ssp import AUTOPILOT_SSV, write_closed_loop_variants
    from ..ssp.archive import pack_ssp
    from ..ssp.write import write_ssp_directory

    write_ssp_directory(fmu_dir, ssp_dir, controls=controls, initial_state=initial_state,
                        copy_fmus=True, variant_trims=variant_trims,
                        standard=standard)  # fmt: skip
    if (ssp_dir / AUTOPILOT_SSV).is_file():  # closed-loop variants (issue 16)
        write_closed_loop_variants(ssp_dir, fmu_dir)
    elif log:
        log(f"  no {AUTOPILOT_SSV}: closed-loop variants left out (`ftv autopilot design`)")
    pack_ssp(ssp_dir, ssp_file)
    write_variant_archives(ssp_dir, variants_dir or Path(ssp_file).parent / VARIANTS_DIR)
    return ssp_file


def variant_files() -> dict[str, str]:
    """Every variant's name -> its .ssd at the SSP root (open-loop, then closed-loop)."""
    from ..ssp.system import CLOSED_LOOP, VARIANTS

    return {n: v.file for n, v in VARIANTS.items()} | {n: f"{n}.ssd" for n in CLOSED_LOOP.open_loop}


def write_variant_archives(ssp_dir: Path, out_dir: Path) -> list[Path]:
    """``out_dir/<variant>.ssp`` for every variant written in ``ssp_dir``: an archive whose
    ``SystemStructure.ssd`` is that variant (``ftv.ssp.archive.pack_variant``), for the
    engines that read only ``SystemStructure.ssd`` (fmpy.ssp, Ecos)."""
    from ..ssp.archive import pack_variant

    ssp_dir = Path(ssp_dir)
    return [
        pack_variant(ssp_dir / file, Path(out_dir) / f"{name}.ssp")
        for name, file in variant_files().items()
        if (ssp_dir / file).is_file()  # closed-loop: only with the autopilot's set
    ]


def trim_and_write(fmu_dir: Path, ssp_dir: Path, ssp_file: Path, log=print) -> dict:
    """The SSP with every variant starting from its own trimmed cruise (issue 12).

    The variants are trimmed on an untrimmed system written to a temporary folder, so
    ``ssp_dir`` is written once, with the trims, and only where a number moved beyond the
    trim tolerance (``ftv.ssp.generated``): its files are tracked in the repository."""
    import tempfile

    from ..ssp.system import VARIANTS

    x0 = untrimmed_start()
    trims = {}
    with tempfile.TemporaryDirectory(prefix="ftv-trim-") as tmp:
        untrimmed = Path(tmp) / "ssp"
        write_ssp(fmu_dir, untrimmed, untrimmed / "CTAT.ssp", initial_state=x0, log=None)
        for name in VARIANTS:
            trims[name] = cruise_trim(untrimmed, name)
    from .trimmed_start import require_current  # the FMUs' start values (never written)

    require_current(dict(zip(("controls", "initial_state"), trims["default"], strict=True)))
    for name, (c, x) in trims.items():
        src = f"trimmed {cruise_label()} cruise of variant {name!r} (build_fmus.py)"
        trims[name] = dict(
            controls=c, initial_state=x, controls_source=src, initial_state_source=src
        )
    controls, state = trims["default"]["controls"], trims["default"]["initial_state"]
    write_ssp(fmu_dir, ssp_dir, ssp_file, controls, state, variant_trims=trims, log=log)
    write_fmi3_ssp(Path(fmu_dir) / "fmi3", ssp_dir, Path(ssp_file).with_name(SSP_FMI3_NAME),
                   trims, log)  # fmt: skip
    return controls


def write_fmi3_ssp(fmu3_dir: Path, ssp_dir: Path, ssp_file: Path, trims: dict, log=print):
    """The default system with the FMI 3.0 editions in ``fmu3_dir``, packed into
    ``ssp_file``; None (said) if the editions are not built. Written by the same writer
    with the FMI 2.0 system's trims ``trims``, over a copy of the FMI 2.0 system's .ssd
    and .ssv files of ``ssp_dir`` (the autopilot's parameter set too): a number the trims
    moved less than the trim tolerance keeps the FMI 2.0 system's digits
    (:mod:`ftv.ssp.generated`), so both start from the same values bit for bit."""
    import tempfile

    if not (Path(fmu3_dir) / "Airframe.fmu").is_file():
        if log:
            log(f"  no FMI 3.0 editions in {fmu3_dir}: {ssp_file.name} not written")
        return None
    c, x = trims["default"]["controls"], trims["default"]["initial_state"]
    with tempfile.TemporaryDirectory(prefix="ftv-fmi3-") as tmp:
        d = Path(tmp) / "ssp"
        shutil.copytree(ssp_dir, d, ignore=shutil.ignore_patterns("*.fmu", "*.ssp"))
        # (its one-variant archives: VARIANTS_DIR/fmi3/, beside the FMI 2.0 system's)
        write_ssp(fmu3_dir, d, ssp_file, c, x, variant_trims=trims, log=log, standard="3.0",
                  variants_dir=Path(ssp_file).parent / VARIANTS_DIR / "fmi3")  # fmt: skip
    if log:
        log(f"  packed {ssp_file.name} (the FMI 3.0 editions of {fmu3_dir})")
    return ssp_file


def fmi3_ssp(build: bool = True, log=None) -> Path:
    """The default system with the FMI 3.0 editions: ``ssp/CTAT-fmi3.ssp`` of a source
    checkout (``python build_fmus.py``), else the user cache's (built with the FMI 2.0
    system, :func:`default_ssp`)."""
    if in_checkout() and (CHECKOUT / "ssp" / SSP_FMI3_NAME).exists():
        return CHECKOUT / "ssp" / SSP_FMI3_NAME
    return (cached_ssp(log=log) if build else cache_dir() / "ssp" / SSP_NAME).with_name(
        SSP_FMI3_NAME
    )


def build_system(fmu_dir: Path, ssp_dir: Path, ssp_file: Path, log=print) -> Path:
    """The default system from the package's data: every FMU, the autopilot's parameter
    set from the shipped gain schedule (if the repository's is not there), the trimmed
    SSP with its closed-loop variants."""
    from ..autopilot.ssp import AUTOPILOT_SSV, write_autopilot_ssv
    from ..core.autopilot import OuterLoops, default_schedule_text
    from .make import build_fmus

    build_fmus(fmu_dir, None, verbose=bool(log))
    ap = Path(ssp_dir) / AUTOPILOT_SSV
    if not ap.is_file() and default_schedule_text():
        write_autopilot_ssv(ap, default_schedule_text(), OuterLoops())
    trim_and_write(Path(fmu_dir), Path(ssp_dir), Path(ssp_file), log=log)
    return Path(ssp_file)
