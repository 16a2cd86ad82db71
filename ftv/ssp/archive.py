"""Pack and unpack SSP archives (.ssp, SSP 1.0 section 3: a ZIP file).

:func:`pack_ssp` writes a reproducible archive: the root .ssd files (SystemStructure.ssd
first, then the variants), then ``resources/`` (FMUs, .ssv) and, if present,
``documentation/`` and ``extra/``; entries sorted, every timestamp 1980-01-01 00:00,
mode 0644, deflate (stored for the already-compressed FMUs), no encryption, no ZIP64 --
as SSP 1.0 requires (method 0 or 8, "version needed to extract" at most 2.0).

:func:`extract_ssp` is safe on untrusted archives: it checks every entry before writing
anything and refuses entries that would land outside ``dest`` (``..``, absolute or drive
paths, backslashes), symbolic links, encrypted entries, duplicate names, more than
:data:`MAX_FILES` entries or more than :data:`MAX_BYTES` unpacked (counted while
writing too, not only from the headers, which can lie; what was written is then removed,
and so are the folders it created, ``dest`` included). A corrupt, truncated or encrypted
entry, or a compression method Python cannot read, raises :class:`SSPArchiveError` too,
never a zipfile/zlib exception.
"""

from __future__ import annotations

import contextlib
import os
import stat
import struct
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path, PurePosixPath

from ..messages import one_line

#: refuse archives with more entries than this
MAX_FILES = 10_000
#: refuse archives that unpack to more bytes than this (2 GiB)
MAX_BYTES = 2 * 1024**3
#: entry prefixes SSP 1.0 allows besides the root .ssd files
PREFIXES = ("resources/", "documentation/", "extra/")
_EPOCH = (1980, 1, 1, 0, 0, 0)
_CHUNK = 1 << 20
#: a ZIP local file header's signature and the lengths of the name and the extra field
#: (APPNOTE 4.3.7: 30 bytes; zipfile.structFileHeader, only the fields read here)
_LOCAL_HEADER = struct.Struct("<4s22xHH")


class SSPArchiveError(ValueError):
    """An SSP archive cannot be packed or is unsafe or invalid to unpack."""


def _members(ssp_dir: Path, fmu_dir: Path | None) -> list[tuple[str, Path]]:
    ssds = sorted(p for p in ssp_dir.glob("*.ssd") if p.is_file())
    if not any(p.name == "SystemStructure.ssd" for p in ssds):
        raise SSPArchiveError(
            f"{ssp_dir} has no SystemStructure.ssd; write it first "
            f"(ftv.ssp.write_ssp_directory or `python build_fmus.py`)"
        )
    ssds.sort(key=lambda p: (p.name != "SystemStructure.ssd", p.name))
    out = [(p.name, p) for p in ssds]
    names = {n for n, _ in out}
    for prefix in PREFIXES:
        top = ssp_dir / prefix.rstrip("/")
        if not top.is_dir():
            continue
        for p in sorted(top.rglob("*")):
            if p.is_symlink():
                raise SSPArchiveError(f"{p} is a symbolic link; an SSP holds regular files only")
            if p.is_file() and "__pycache__" not in p.parts:
                name = p.relative_to(ssp_dir).as_posix()
                out.append((name, p))
                names.add(name)
    # FMUs that the .ssd files reference but the directory lacks come from fmu_dir
    if fmu_dir is not None:
        from .validate import NS, _parse

        for _, ssd in out[: len(ssds)]:
            for comp in _parse(ssd).getroot().iterfind(".//ssd:Component", NS):
                src = comp.get("source", "")
                if src.startswith("resources/") and src not in names:
                    candidate = Path(fmu_dir) / PurePosixPath(src).name
                    if not candidate.is_file():
                        raise SSPArchiveError(
                            f"{ssd.name} references {src}, which is neither in {ssp_dir} nor "
                            f"in {fmu_dir}; run `python build_fmus.py`"
                        )
                    out.append((src, candidate))
                    names.add(src)
    head, rest = out[: len(ssds)], sorted(out[len(ssds) :])
    return head + rest


def pack_ssp(ssp_dir: str | Path, out_file: str | Path, fmu_dir: str | Path | None = None) -> Path:
    """Zip the SSP directory ``ssp_dir`` into ``out_file`` (reproducibly); return its path.

    Packs the root ``*.ssd`` files and everything under ``resources/`` (and
    ``documentation/``, ``extra/``); other files in ``ssp_dir`` are not part of an SSP
    and are left out. FMUs an .ssd references as ``resources/<X>.fmu`` that are not in
    ``ssp_dir/resources`` are taken from ``fmu_dir``.
    """
    ssp_dir, out_file = Path(ssp_dir), Path(out_file)
    members = _members(ssp_dir, Path(fmu_dir) if fmu_dir is not None else None)
    return _write_zip(members, out_file)


def variant_members(ssd: str | Path) -> list[tuple[str, Path]]:
    """The entries of an archive of the one variant ``ssd`` (an .ssd at the root of an SSP
    folder): the .ssd as ``SystemStructure.ssd``, then the files of ``resources/`` it
    references (its components' FMUs, its parameter sets), sorted. Anything else of the
    folder (the other variants, their FMUs and sets) is left out."""
    from .validate import NS, _parse

    ssd = Path(ssd)
    refs: set[str] = set()
    for el in _parse(ssd).getroot().iter(f"{{{NS['ssd']}}}Component",
                                         f"{{{NS['ssd']}}}ParameterBinding"):  # fmt: skip
        src = el.get("source")
        if src is None:
            continue
        if not src.startswith("resources/") or not (ssd.parent / src).is_file():
            raise SSPArchiveError(
                f"{ssd}: {el.get('name') or 'a binding'} references {src!r}, which is not a file "
                f"under resources/ of {ssd.parent}; run `python build_fmus.py`"
            )
        refs.add(src)
    return [("SystemStructure.ssd", ssd)] + [(r, ssd.parent / r) for r in sorted(refs)]


def pack_variant(ssd: str | Path, out_file: str | Path) -> Path:
    """Zip the variant ``ssd`` alone into ``out_file`` (:func:`variant_members`, as
    reproducibly as :func:`pack_ssp`): an archive whose ``SystemStructure.ssd`` is that
    variant, for engines that read only ``SystemStructure.ssd`` (fmpy.ssp, Ecos)."""
    return _write_zip(variant_members(ssd), Path(out_file))


def _write_zip(members: list[tuple[str, Path]], out_file: Path) -> Path:
    """Write ``members`` ((entry name, file)) into the archive ``out_file`` (atomically)."""
    out_file.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_file.with_name(out_file.name + ".part")
    try:
        with zipfile.ZipFile(tmp, "w", allowZip64=False) as zf:
            for name, path in members:
                info = zipfile.ZipInfo(name, date_time=_EPOCH)
                info.external_attr = (stat.S_IFREG | 0o644) << 16
                info.create_system = 3  # unix, so that the mode above is read as such
                if name.endswith((".fmu", ".ssp", ".zip")):
                    info.compress_type = zipfile.ZIP_STORED
                else:
                    info.compress_type = zipfile.ZIP_DEFLATED
                with path.open("rb") as src, zf.open(info, "w") as dst:
                    while chunk := src.read(_CHUNK):
                        dst.write(chunk)
        os.replace(tmp, out_file)
    except BaseException:
        tmp.unlink(missing_ok=True)  # no half-written archive left behind
        raise
    return out_file


def check_ssp_folder(root: str | Path, *, max_files: int = MAX_FILES) -> None:
    """Refuse an SSP given as a folder if a symbolic link in it leads out of it.

    An archive may hold no link at all; a folder may hold links that stay inside it. A
    link that leaves the folder, or that cannot be resolved, raises SSPArchiveError
    naming it; so do more than ``max_files`` entries.
    """
    root = Path(root)
    real_root = Path(os.path.realpath(root))
    count = 0
    for base, dirs, files in os.walk(root, followlinks=False):
        for name in (*dirs, *files):
            count += 1
            if count > max_files:
                raise SSPArchiveError(f"SSP folder {root}: more than {max_files} entries")
            path = Path(base) / name
            if not path.is_symlink():
                continue
            target = Path(os.path.realpath(path))
            if target != real_root and real_root not in target.parents:
                raise SSPArchiveError(
                    f"SSP folder {root}: {path.relative_to(root)} is a symbolic link that "
                    f"leads out of the SSP (to {target}); an SSP carries its own files - "
                    "copy the file in instead of linking it"
                )
            if not target.exists():
                raise SSPArchiveError(
                    f"SSP folder {root}: {path.relative_to(root)} is a dangling symbolic link"
                )


def _check_name(name: str) -> tuple[str, ...]:
    """The parts of an entry's name (as ``PurePosixPath(name).parts``: no empty or "."
    parts), refused if it could land outside the destination."""
    if not name or "\x00" in name:
        raise SSPArchiveError(f"entry {name!r}: empty name or NUL byte")
    if "\\" in name:
        raise SSPArchiveError(f"entry {name!r}: backslash in the name (a Windows path escape)")
    if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        raise SSPArchiveError(f"entry {name!r}: absolute path, would be written outside dest")
    parts = tuple(part for part in name.split("/") if part not in ("", "."))
    if ".." in parts:
        raise SSPArchiveError(f"entry {name!r}: '..' in the path, would be written outside dest")
    return parts


def extract_ssp(path: str | Path, dest: str | Path, **options) -> Path:
    """Unpack the SSP archive ``path`` into ``dest`` safely (see the module docstring):
    :func:`unpack_counted` (its ``options``), returning ``dest``."""
    unpack_counted(path, dest, **options)
    return Path(dest)


def unpack_counted(
    path: str | Path,
    dest: str | Path,
    *,
    max_files: int = MAX_FILES,
    max_bytes: int = MAX_BYTES,
    require_ssd: bool | None = None,
    select: Callable[[str], bool] | None = None,
) -> int:
    """Unpack the archive ``path`` into ``dest`` safely (see the module docstring); the
    bytes written (what a byte budget counts, without walking the files again).

    Any ZIP can be unpacked so (an FMU too); ``require_ssd`` (default: if ``path`` ends
    in ``.ssp``) also refuses an archive without SystemStructure.ssd at its root. Every
    entry is checked before anything is written; on a refused archive nothing is
    written. ``select(name)``: write only the files whose name (relative, "/"-separated,
    as checked) it accepts (all entries are checked all the same).
    Raises :class:`SSPArchiveError`.
    """
    path, dest = Path(path), Path(dest)
    if require_ssd is None:
        require_ssd = path.suffix.lower() == ".ssp"
    with _open_zip(path, max_bytes) as zf, _entry_reader(path) as data:
        plan, total = _plan(path, zf, max_files, max_bytes, require_ssd)
        made = [p for p in (dest, *dest.parents) if not p.exists() and not p.is_symlink()]
        try:
            dest.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SSPArchiveError(f"{path}: cannot create {dest}: {exc.strerror or exc}") from None
        root = str(dest.resolve())
        created: list = list(reversed(made))  # outermost first, as they were made
        dirs: dict[tuple[str, ...], str] = {(): root}  # the folders this call made or checked
        try:
            written = 0
            for info, parts in plan:
                if select is not None and (info.is_dir() or not select("/".join(parts))):
                    continue  # (the folders of the selected files are made for them)
                if info.is_dir():
                    _safe_mkdir(root, parts, created, dirs)
                    continue
                parent = _safe_mkdir(root, parts[:-1], created, dirs)
                written = _write_entry(
                    path,
                    zf,
                    info,
                    f"{parent}/{parts[-1]}",
                    created,
                    written,
                    (total, max_bytes),
                    data,
                )
        except BaseException:
            _undo(created)  # leave dest as it was
            raise
    return written


def _open_zip(path: Path, max_bytes: int) -> zipfile.ZipFile:
    """The archive, opened once its size on disk is within ``max_bytes``."""
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise SSPArchiveError(f"{path}: cannot read the archive ({exc.strerror or exc})") from None
    if size > max_bytes:
        raise SSPArchiveError(
            f"{path}: the archive is {size} bytes, more than the limit of {max_bytes}; "
            f"refusing to unpack"
        )
    try:
        return zipfile.ZipFile(path)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, ValueError, EOFError,
            NotImplementedError) as exc:  # fmt: skip
        raise SSPArchiveError(f"{path}: not a readable ZIP archive ({one_line(exc)})") from None


def _plan(path: Path, zf: zipfile.ZipFile, max_files: int, max_bytes: int, require_ssd: bool):
    """Every entry checked before anything is written: ``([(info, relative path)], total
    bytes the headers announce)``."""
    infos = zf.infolist()
    if len(infos) > max_files:
        raise SSPArchiveError(
            f"{path}: {len(infos)} entries, more than the limit of {max_files}; refusing to unpack"
        )
    total = sum(i.file_size for i in infos)
    if total > max_bytes:
        raise SSPArchiveError(
            f"{path}: unpacks to {total} bytes, more than the limit of {max_bytes}; "
            f"refusing to unpack"
        )
    seen: set[str] = set()
    plan = []
    for info in infos:
        try:
            parts = _check_name(info.filename)
        except SSPArchiveError as exc:
            raise SSPArchiveError(f"{path}: {exc}") from None
        mode = info.external_attr >> 16
        if stat.S_ISLNK(mode):
            raise SSPArchiveError(f"{path}: entry {info.filename!r} is a symbolic link")
        if info.flag_bits & 0x1:
            raise SSPArchiveError(f"{path}: entry {info.filename!r} is encrypted")
        key = "/".join(parts)
        if key in seen:
            raise SSPArchiveError(f"{path}: entry {info.filename!r} appears twice")
        seen.add(key)
        plan.append((info, parts))
    if require_ssd and "SystemStructure.ssd" not in seen:
        raise SSPArchiveError(f"{path}: no SystemStructure.ssd at the root; not an SSP")
    return plan, total


@contextlib.contextmanager
def _entry_reader(path: Path):
    """(a descriptor of the archive for reading entries in place (os.pread), its size in
    bytes), or None if it cannot be opened (then zipfile reads every entry). Read
    piecewise, neither mapped (a map of a file that another program truncates meanwhile
    would end the process with SIGBUS instead of an error) nor read whole (an SSP's FMUs
    are megabytes each)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        yield None
        return
    try:
        yield fd, os.fstat(fd).st_size
    finally:
        os.close(fd)


def _stored_bytes(path: Path, info, reader) -> memoryview | None:
    """A stored (uncompressed) entry's bytes read in place from the archive (``reader``:
    :func:`_entry_reader`'s), its local header and CRC-32 checked as zipfile checks them;
    None for any other entry. One read for the header, the name, the extra field and the
    bytes when the local header's name and extra field are as long as the central
    directory's (as every writer but a hand-made one writes them), else two."""
    if (
        reader is None
        or info.compress_type != zipfile.ZIP_STORED
        or info.flag_bits & 0x1
        or info.file_size != info.compress_size  # (headers that disagree: zipfile says how)
    ):
        return None
    fd, size = reader
    start = info.header_offset
    if start + _LOCAL_HEADER.size + info.compress_size > size:
        # (checked before reading: a header may claim more bytes than the file holds; a
        # file that shrinks later gives a short read: "truncated" below)
        raise SSPArchiveError(f"{path}: entry {info.filename!r} cannot be unpacked: truncated")
    name = info.orig_filename.encode("utf-8" if info.flag_bits & 0x800 else "cp437")
    guess = _LOCAL_HEADER.size + len(name) + len(info.extra) + info.compress_size
    raw = os.pread(fd, min(guess, size - start), start)
    if len(raw) < _LOCAL_HEADER.size:
        raise SSPArchiveError(f"{path}: entry {info.filename!r}: truncated local header")
    sig, n_name, n_extra = _LOCAL_HEADER.unpack_from(raw)
    skip = _LOCAL_HEADER.size + n_name + n_extra
    if skip + info.compress_size > len(raw) == guess:  # a longer local extra field
        raw += os.pread(fd, skip + info.compress_size - len(raw), start + len(raw))
    end = _LOCAL_HEADER.size + n_name
    if sig != zipfile.stringFileHeader or raw[_LOCAL_HEADER.size : end] != name:
        raise SSPArchiveError(
            f"{path}: entry {info.filename!r} cannot be unpacked: its local header does not "
            "match the central directory"
        )
    body = memoryview(raw)[skip : skip + info.compress_size]
    if len(body) != info.compress_size:
        fault = "truncated"
    elif zlib.crc32(body) != info.CRC:
        fault = "Bad CRC-32"
    else:
        return body
    body.release()
    raise SSPArchiveError(f"{path}: entry {info.filename!r} cannot be unpacked: {fault}")


def _write_entry(path: Path, zf, info, target: str, created: list, written: int,
                 limits: tuple[int, int], data=None) -> int:  # fmt: skip
    """Unpack one entry into ``target`` (never through a link); returns the bytes written
    so far, refusing more than ``limits`` = (bytes the headers said, max_bytes). ``data``:
    the archive's descriptor (a stored entry is then written from it in one call, the way most
    of an FMU is: no zipfile reader, no buffered file object)."""
    total, max_bytes = limits
    body = _stored_bytes(path, info, data)
    if body is not None:
        with body:
            if written + len(body) > max_bytes:
                raise _too_big(path, max_bytes, total)
            fd = _create(path, target, created)
            try:
                done = 0
                while done < len(body):
                    done += os.write(fd, body[done:])
            except OSError as exc:
                raise SSPArchiveError(
                    f"{path}: writing {target} failed: {exc.strerror or exc}"
                ) from None
            finally:
                os.close(fd)
        return written + done
    fd = _create(path, target, created)
    try:
        with os.fdopen(fd, "wb") as out, zf.open(info) as src:
            while chunk := src.read(_CHUNK):
                written += len(chunk)
                if written > max_bytes:
                    raise _too_big(path, max_bytes, total)
                out.write(chunk)
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError,
            RuntimeError, ValueError) as exc:  # fmt: skip
        raise SSPArchiveError(
            f"{path}: entry {info.filename!r} cannot be unpacked: {one_line(exc)}"
        ) from None
    except OSError as exc:
        raise SSPArchiveError(f"{path}: writing {target} failed: {exc.strerror or exc}") from None
    return written


def _too_big(path: Path, max_bytes: int, total: int) -> SSPArchiveError:
    """The refusal of an archive whose entries unpack to more than their headers said."""
    return SSPArchiveError(
        f"{path}: unpacks to more than {max_bytes} bytes (the headers said {total}); stopped"
    )


def _create(path: Path, target: str, created: list) -> int:
    """A new file ``target`` for writing (never through a link), recorded in ``created``."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(target, flags, 0o644)
    except OSError as exc:
        raise SSPArchiveError(f"{path}: cannot write {target}: {exc}") from None
    created.append(target)
    return fd


def _undo(created: list) -> None:
    """Remove what an unpacking created (paths, as Path or str), innermost first."""
    for p in reversed(created):
        p = os.fspath(p)
        if os.path.isdir(p) and not os.path.islink(p):
            try:
                os.rmdir(p)
            except OSError:
                pass
        else:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(p)


def _safe_mkdir(root: str, parts: tuple[str, ...], created: list, dirs: dict) -> str:
    """``mkdir -p root/parts`` that refuses to pass through any symbolic link. ``dirs``:
    the folders (by parts) this unpacking already made or checked, not checked again."""
    got = dirs.get(parts)
    if got is not None:
        return got
    cur = root
    for k, part in enumerate(parts):
        known = dirs.get(parts[: k + 1])
        if known is not None:
            cur = known
            continue
        cur = f"{cur}/{part}"
        if os.path.islink(cur):
            raise SSPArchiveError(f"{cur} is a symbolic link; refusing to unpack through it")
        if not os.path.lexists(cur):
            try:
                os.mkdir(cur)
            except OSError as exc:
                raise SSPArchiveError(f"cannot create {cur}: {exc.strerror or exc}") from None
            created.append(cur)
        elif not os.path.isdir(cur):
            raise SSPArchiveError(f"{cur} exists and is not a directory")
        dirs[parts[: k + 1]] = cur
    return cur
