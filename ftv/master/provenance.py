"""What a result file records about its run: every FMU (name, GUID, generation tool,
file and its SHA-256, the digest of the Python code it ran), the parameter sets, the
overrides and every parameter as the FMUs hold it, and the versions of what computed it.
JSON-ready and free of time stamps, so that the same run twice records the same."""

from __future__ import annotations

import sys
from pathlib import Path

from .. import __version__ as FTV_VERSION
from ..fmi.provenance import code_digest
from .errors import MasterError
from .paths import rel, sha256


def describe_fmu(
    comp,
    source: str,
    path: Path,
    shown: str,
    swapped: bool,
    *,
    private: bool = False,
    known: str | None = None,
) -> dict:
    """One FMU as the log names it before loading and the result file records it.

    ``private``: ``path`` is the master's own copy, unpacked from the SSP archive into its
    work directory (0700, nothing else writes it): its SHA-256 is taken when a record
    first asks for it (:func:`fmu_records`), not at every load (about 11 ms per FMU on a
    2-core test machine; most loads - trims, studies - write no record). A file of the
    user's (an SSP folder, a swapped-in FMU) is hashed now, as it was loaded, unless its
    SHA-256 is ``known`` (the FMU cache's, which knows the file by its identity)."""
    md = comp.md
    return {
        "component": comp.name,
        "model_name": md.modelName,
        "guid": md.guid,
        "generation_tool": md.generationTool,
        "generation_date": md.generationDateAndTime,
        "fmi_version": md.fmiVersion,
        "source": source,
        "file": shown,
        "sha256": known if known is not None or private else sha256(path),
        # the Python code the FMU verified and ran: read from the folder it was unpacked
        # to (the FMU's own bytes; another open of the archive costs ~3 ms per FMU)
        "code_sha256": code_digest(comp.unzipdir),
        "python_backed": comp.python_backed,
        "swapped": swapped,
    }


def fmu_records(loaded: list[dict], files: dict[str, Path]) -> list[dict]:
    """The FMU records of a result file: ``loaded`` (describe_fmu's), each with its
    SHA-256 (taken now, from ``files``, for the master's own copies not yet hashed)."""
    out = []
    for info in loaded:
        if info["sha256"] is None:
            path = files[info["component"]]
            if not path.is_file():
                raise MasterError(
                    f"the record of FMU {info['component']!r}: its unpacked copy {path} is "
                    "gone (the system was closed); take the provenance before close()"
                )
            info["sha256"] = sha256(path)
        out.append(dict(info))
    return out


def parameter_values(components) -> dict[str, object]:
    """Every parameter of every FMU as the FMU holds it now: {"comp.var": value}."""
    out: dict[str, object] = {}
    for comp in components:
        if comp.fmu is None:
            continue
        by_type: dict[str, list] = {}
        for v in comp.md.modelVariables:
            if v.causality == "parameter":
                by_type.setdefault(v.type, []).append(v)
        for vtype, vs in by_type.items():
            try:
                values = comp.get_values(vtype, [v.valueReference for v in vs])
            except Exception:  # noqa: BLE001 - record what can be read
                comp.pop_error()
                values = [None] * len(vs)
            if values is None:  # a type the master has no getter for (FMI 3.0's Binary)
                continue
            for v, value in zip(vs, values, strict=True):
                if vtype == "Boolean" and value is not None:  # (FMI 2.0's is an int)
                    value = bool(value)
                out[f"{comp.name}.{v.name}"] = value
    return out


def _ssp_sha256(ssp: Path) -> str | None:
    """The SHA-256 of the system's .ssp file (None: a folder), through the FMU cache's
    index of file digests (:func:`~.fmu_cache.file_sha256`)."""
    from .fmu_cache import file_sha256

    if not ssp.is_file():
        return None
    with open(ssp, "rb") as fh:
        return file_sha256(fh)


def provenance(system, **run) -> dict:
    """The record of ``system`` (a CoSimSystem) and of the run ``run`` describes."""
    import fmpy
    import numpy
    import scipy

    from ..ssp.system import SYSTEM

    ssp = Path(system.ssp)
    return {
        "producer": f"ftv {FTV_VERSION} (ftv.master)",
        "ftv_version": FTV_VERSION,
        "python": sys.version.split()[0],
        "fmpy": fmpy.__version__,
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "ssp": str(system.ssp),
        "ssp_sha256": _ssp_sha256(ssp),
        "ssd": rel(system.structure.path, system.root),
        "variant": system.variant or SYSTEM.variant_named(system.structure.name) or "default",
        "algorithm": system.algorithm,
        "loop_tol": system.loop_tol,
        "loop_max_iter": system.loop_max_iter,
        **run,
        "fmus": fmu_records(system.loaded, system.fmu_files),
        "parameter_sets": {
            name: [rel(p, system.root) for p in decl.parameter_sets]
            for name, decl in system.structure.components.items()
        },
        "overrides": dict(system.overrides),
        "parameters": parameter_values(system.components),
    }
