"""Step 4 of loading (:mod:`.load`): the FMUs a system uses, unpacked and described.

The FMUs of an .ssp archive that a component uses are unpacked out of it in one pass,
refused if the archive changed since step 1 (:mod:`.unpack`) unpacked its other files;
then every FMU is unpacked into ``workdir/fmu_NNN`` within one byte budget for the whole
work directory (:data:`ftv.ssp.archive.MAX_BYTES`; an FMU file used by several
components once) and its modelDescription.xml read and validated (no DTD, the schema of
its standard, FMI 2.0 or FMI 3.0, fmpy's checks, a C identifier for the binary). No FMU
code runs here: the binary is loaded by the last step (:mod:`.adapter`).

With the user's FMU cache (:mod:`.fmu_cache`; ``FTV_FMU_CACHE=off`` switches it off) an
FMU unpacked by an earlier process is taken from there, checked unchanged, instead of
being unpacked again (and an archive's FMU is then not unpacked out of it at all); the
byte budget is charged the same bytes.
"""

from __future__ import annotations

import contextlib
import functools
import os
import re
from pathlib import Path

import fmpy.model_description
from fmpy import read_model_description
from fmpy.model_description import ValidationError
from fmpy.validation import validate_model_description

from ..messages import one_line
from ..ssp.archive import MAX_BYTES, SSPArchiveError, extract_ssp, unpack_counted
from .annotations import is_stateless, note_annotations, note_stateless
from .description_cache import open_descriptions
from .errors import InputFileError, MasterError
from .fmu_cache import FMUCache
from .paths import inside, rel, sha256, stamp, tree_size

#: fmpy's copies of the FMI schemas (what its read_model_description validates against)
_FMPY_SCHEMAS = os.path.join(os.path.dirname(fmpy.model_description.__file__), "schema")

_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class ArchivedFMUs:
    """The FMU files of an .ssp archive that step 1 left packed: each is unpacked into the
    archive's folder when a component of the chosen variant needs it (a variant uses some
    of the FMUs an SSP carries: the CTAT's default uses 6 of 10)."""

    def __init__(self, ssp: Path, root: Path, fmus: set[str], stamp: tuple):
        self.ssp, self.root, self.stamp = ssp, root, stamp
        self.pending = fmus  #: the archive's FMUs (names as extract_ssp's select sees them)

    def holds(self, path: Path) -> bool:
        """``path`` is an FMU of the archive not unpacked yet."""
        return inside(path, self.root) and rel(path, self.root) in self.pending

    def unpack(self, paths) -> None:
        """Unpack those of ``paths`` that are still packed (one pass over the archive),
        refused if the archive changed since its other files were unpacked."""
        wanted = {rel(p, self.root) for p in paths if self.holds(p)}
        if not wanted:
            return
        if stamp(self.ssp) != self.stamp:
            raise InputFileError(f"SSP {self.ssp} changed while it was being loaded; load it again")
        extract_ssp(self.ssp, self.root, select=wanted.__contains__)
        self.pending -= wanted


def _extract(name: str, path: Path, unzipdir: Path, max_bytes: int) -> int:
    """Unpack the FMU file of component ``name``; the bytes written."""
    try:
        return unpack_counted(path, unzipdir, max_bytes=max_bytes, require_ssd=False)
    except SSPArchiveError as exc:
        raise MasterError(f"component {name!r}: {exc}") from None


class Unpacker:
    """Unpacks FMUs into ``workdir/fmu_NNN`` within one byte budget for the whole work
    directory; an FMU file used by several components is unpacked once."""

    def __init__(self, workdir: Path):
        self.workdir = Path(workdir)
        self.budget = MAX_BYTES - tree_size(self.workdir)
        self._done: dict[Path, Path] = {}

    def unpack(self, name: str, path: Path, k: int) -> Path | None:
        """Where ``path`` is unpacked (None: no such file; :func:`open_fmu` says so)."""
        key = path.resolve() if path.exists() else path
        unzipdir = self._done.get(key)
        if unzipdir is None and path.is_file():
            unzipdir = self.workdir / f"fmu_{k:03d}"
            self.budget -= _extract(name, path, unzipdir, max(self.budget, 0))
            self._done[key] = unzipdir
        return unzipdir


def open_fmu(
    name: str,
    fmu_path: Path,
    workdir: Path,
    *,
    dirname: str | None = None,
    unzipdir: Path | None = None,
    max_bytes: int = MAX_BYTES,
):
    """(the folder it is unpacked in, its validated modelDescription) of the FMU file of
    component ``name``; unpacked (safely) into ``workdir/<dirname>`` unless ``unzipdir``
    is given (unpacked there already)."""
    if not fmu_path.is_file():
        raise MasterError(
            f"component {name!r}: FMU {fmu_path} not found; run 'python build_fmus.py' "
            "or correct the component's source"
        )
    if unzipdir is None:
        safe = re.sub(r"[^A-Za-z0-9_.-]", "_", name)[:40]
        unzipdir = Path(workdir) / (dirname or f"fmu_{safe}")
        _extract(name, fmu_path, unzipdir, max_bytes)
    unzipdir = Path(unzipdir)
    return unzipdir, read_fmu_description(name, fmu_path, unzipdir)


class FMUFile:
    """The FMU of one component, unpacked and described: what the checks (:mod:`.checks`)
    and the instance (:class:`~.adapter.FMUComponent`) take: the component's ``name``,
    the FMU file ``path``, its ``source`` as the .ssd (or the swap) gives it, ``swapped``,
    the folder ``unzipdir`` it is unpacked in, fmpy's ModelDescription ``md`` and its
    ``vars`` by name (a plain class: see :class:`~.unpack.Unpacked`)."""

    __slots__ = ("name", "path", "source", "swapped", "unzipdir", "md", "vars", "sha256")

    def __init__(self, name: str, path: Path, source: str, swapped: bool, unzipdir: Path, md,
                 sha256: str | None = None):  # fmt: skip
        self.name, self.path, self.source, self.swapped = name, path, source, swapped
        self.unzipdir, self.md, self.sha256 = unzipdir, md, sha256  # (sha256: if known)
        self.vars = {v.name: v for v in md.modelVariables}


def read_fmus(sources: dict, workdir: Path, packed: ArchivedFMUs | None) -> list[FMUFile]:
    """The FMUs of ``sources`` (component -> (FMU file, source as recorded, swapped?), in
    the system's order): those the FMU cache holds taken from it (:func:`_cached`), those
    of an archive ``packed`` unpacked out of it, then every other one unpacked within the
    work directory's budget; all described."""
    unpacker = Unpacker(workdir)
    cache = FMUCache.open()
    cached = {} if cache is None else _cached(cache, sources, packed, unpacker)
    descriptions = open_descriptions(cache)  # (validated descriptions, by content)
    if packed is not None:
        packed.unpack(path for name, (path, _, swapped) in sources.items()
                      if not swapped and name not in cached)  # fmt: skip
    out = []
    for k, (name, (path, source, swapped)) in enumerate(sources.items()):
        unzipdir, digest = cached.get(name) or (None, None)
        if digest is None:
            unzipdir = unpacker.unpack(name, path, k)
            if unzipdir is None:  # (no such file: open_fmu says so)
                open_fmu(name, path, workdir)
        # (an archive's FMU served by the cache is not unpacked out of it)
        md = read_fmu_description(name, path, unzipdir, descriptions)
        out.append(FMUFile(name, path, source, swapped, unzipdir, md, digest))
    return out


def _identities(sources: dict, packed: ArchivedFMUs | None) -> dict[str, list]:
    """component -> what the cache's index knows its FMU file by: (kind, size, mtime,
    inode, device, ctime of the file, and for an archive's member its name, CRC-32, size
    and offset); components whose FMU file is not there are left out."""
    members = {}
    if packed is not None and any(packed.holds(path) for path, _, _ in sources.values()):
        import zipfile

        if stamp(packed.ssp) != packed.stamp:
            raise InputFileError(
                f"SSP {packed.ssp} changed while it was being loaded; load it again"
            )
        with zipfile.ZipFile(packed.ssp) as zf:
            members = {i.filename: i for i in zf.infolist()}
    out = {}
    for name, (path, _source, _swapped) in sources.items():
        if packed is not None and packed.holds(path):
            info = members.get(rel(path, packed.root))
            if info is not None:
                out[name] = ["member", *packed.stamp, info.filename, info.CRC, info.file_size,
                             info.header_offset]  # fmt: skip
        elif path.is_file():
            out[name] = ["file", *stamp(path)]
    return out


def _cached(cache: FMUCache, sources: dict, packed: ArchivedFMUs | None,
            unpacker: Unpacker) -> dict[str, tuple[Path, str]]:  # fmt: skip
    """component -> (its FMU's folder in the cache, the FMU's SHA-256). An FMU the index
    knows (by :func:`_identities`) is not hashed, nor unpacked out of the archive; any
    other is (unpacked out of the archive first), then taken from the cache or unpacked
    into it. The bytes each FMU file unpacks to are charged to ``unpacker``'s budget
    once; one beyond it is left to the private unpacking (which refuses it)."""
    ids = _identities(sources, packed)
    found: dict[tuple, tuple] = {}  # identity -> (entry or None, SHA-256)
    for ident in ids.values():
        digest = cache.known(ident)
        entry = None if digest is None else cache.entry(digest)
        if entry is not None and _matches(entry, ident):
            found[tuple(ident)] = (entry, digest)
    missing = [n for n, ident in ids.items() if tuple(ident) not in found]
    if packed is not None and missing:
        packed.unpack(sources[n][0] for n in missing if not sources[n][2])
    out, charged = {}, set()
    for name, ident in ids.items():
        key = tuple(ident)
        if key not in found:
            found[key] = _add(cache, name, sources[name][0], ident, unpacker)
        entry, digest = found[key]
        if entry is None:
            continue
        if key not in charged:
            if entry.bytes > unpacker.budget:
                found[key] = (None, digest)
                continue
            unpacker.budget -= entry.bytes
            charged.add(key)
        out[name] = (entry.tree, digest)
    return out


def _matches(entry, ident: list) -> bool:
    """``entry`` is of the file ``ident`` names: its size (an archive member's: and CRC-32)."""
    if ident[0] == "member":
        return (entry.size, entry.crc32) == (ident[8], ident[7])
    return entry.size == ident[1]


def _add(cache: FMUCache, name: str, path: Path, ident: list, unpacker: Unpacker) -> tuple:
    """(the cache's entry of the FMU file ``path``, unpacked into it if missing, or None;
    its SHA-256); the index records it under ``ident``."""
    digest = sha256(path)
    entry = cache.entry(digest)
    if entry is None:
        try:
            entry = cache.add(digest, path, max(unpacker.budget, 0))
        except SSPArchiveError as exc:
            raise MasterError(f"component {name!r}: {exc}") from None
        except OSError:
            return None, digest  # (a full disk, ...): unpacked privately
    if entry is not None:
        cache.remember(ident, digest, ident[5])
    return entry, digest


#: the standards the master runs: fmiVersion -> fmpy's schema folder
STANDARDS = {"2.0": "fmi2", "3.0": "fmi3"}


@functools.lru_cache(maxsize=2)
def _schema(version: str):
    """fmpy's modelDescription schema of FMI ``version`` (what read_model_description
    checks against)."""
    from lxml import etree

    folder = STANDARDS[version]
    return etree.XMLSchema(
        file=os.path.join(_FMPY_SCHEMAS, folder, f"{folder}ModelDescription.xsd")
    )


def read_fmu_description(name: str, fmu_path: Path, unzipdir: Path, descriptions=None):
    """The unpacked FMU's modelDescription.xml, validated (the FMI 2.0 or 3.0 schema its
    fmiVersion names, and fmpy's checks); one-line MasterError naming the file and the
    problem. ``descriptions``: a :class:`~.description_cache.DescriptionCache` it is taken
    from (checked again) or kept in once validated."""
    label = f"component {name!r}: {fmu_path.name}: modelDescription.xml"
    md_file = unzipdir / "modelDescription.xml"
    if not md_file.is_file():
        raise MasterError(f"{label} is missing; not an FMU")
    if descriptions is None:
        return _read_description(label, fmu_path, md_file)
    try:
        data = md_file.read_bytes()
    except OSError:
        return _read_description(label, fmu_path, md_file)  # (which says why)
    key = descriptions.key(data)
    got = descriptions.get(key)
    if got is not None:
        try:  # our checks again: an entry that fails them was not written by a load
            if type(got[0]).__name__ != "ModelDescription":
                raise MasterError(f"{label}: not a description")
            md = _check_description(label, fmu_path, got[0])
        except (MasterError, AttributeError, TypeError):
            descriptions.discard(key)
        else:
            if got[1]:
                note_stateless(md)
            return md
    md = _read_description(label, fmu_path, md_file)
    with contextlib.suppress(OSError):
        if md_file.read_bytes() == data:  # (the bytes validated are the bytes keyed)
            descriptions.put(key, md, is_stateless(md))
    return md


def _read_description(label: str, fmu_path: Path, md_file: Path):
    """read_fmu_description's reading and validating of ``md_file`` (the hardened parser
    and lxml imported here: a load that takes every description from the cache imports
    neither)."""
    from ..ssp.xmlsafe import DTDError, XMLSyntaxError, parse_without_dtd

    try:  # a DTD anywhere in the file (not only in its first bytes) is refused
        tree = parse_without_dtd(md_file)
    except OSError as exc:
        raise MasterError(f"{label}: cannot read: {exc.strerror or exc}") from None
    except XMLSyntaxError as exc:
        raise MasterError(f"{label}: not well-formed XML: {one_line(exc.msg)}") from None
    except DTDError as exc:
        raise MasterError(
            f"{label}: declares a DTD ({exc.dtd}), which FMI does not use; refusing to read it"
        ) from None
    root = tree.getroot()
    version = root.get("fmiVersion")
    if root.tag != "fmiModelDescription" or version not in STANDARDS:
        what = f"fmiVersion {version!r}" if version is not None else f"a <{root.tag}> root"
        raise MasterError(
            f"{label}: {what}; this master runs FMI 2.0 and FMI 3.0 co-simulation FMUs only "
            "(give the component's FMI 2.0 or 3.0 edition)"
        )
    try:  # fmpy's two checks of validate=True: the FMI schema (parsed once per process,
        # where fmpy parses it at every call: ~3 ms), then its own rules of the content
        schema = _schema(version)
        if not schema.validate(tree):
            raise ValidationError([
                f"{e.level_name} (line {e.line}, column {e.column}): {e.message}"
                for e in schema.error_log
            ])  # fmt: skip
        md = read_model_description(str(md_file), validate=False)
        problems = validate_model_description(md)
        if problems:
            raise ValidationError(problems)
    except Exception as exc:  # noqa: BLE001 - fmpy raises ValidationError, lxml errors, ...
        problems = getattr(exc, "problems", None)
        if problems:
            more = f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""
            raise MasterError(
                f"{label} does not validate (FMI {version}): {one_line(problems[0])}{more}"
            ) from None
        raise MasterError(f"{label} cannot be read: {one_line(exc)}") from None
    note_annotations(md, tree.getroot())
    return _check_description(label, fmu_path, md)


def _check_description(label: str, fmu_path: Path, md):
    """``md`` if the master can run it (FMI 2.0 or 3.0 co-simulation, a C identifier, a
    GUID or instantiationToken)."""
    if md.fmiVersion not in STANDARDS:
        raise MasterError(
            f"{label}: fmiVersion {md.fmiVersion!r}; the master runs FMI 2.0 and 3.0 FMUs"
        )
    if md.coSimulation is None:
        raise MasterError(
            f"{label}: no <CoSimulation> element; {fmu_path.name} is not a co-simulation FMU"
        )
    ident = md.coSimulation.modelIdentifier or ""
    if not _IDENT.match(ident):
        raise MasterError(
            f"{label}: <CoSimulation modelIdentifier={ident!r}> is not a C identifier "
            "(it names the binary file; refusing a path)"
        )
    if not md.guid:
        token = "instantiationToken" if md.fmiVersion == "3.0" else "guid"
        raise MasterError(f"{label}: <fmiModelDescription> has no {token}")
    return md
