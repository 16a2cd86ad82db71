"""FMUs unpacked once per user, not once per process (issue 30): a cache that step 4 of
loading (:mod:`.fmus`) takes an FMU's folder from instead of unpacking it again.

Unpacking and checking the six FMUs of the default system cost ~300 M instructions and
most of the ~19 000 system calls of an ``ftv trim`` process. The cache keeps each FMU
unpacked under the SHA-256 of its file, in a folder of the user's:

* ``$FTV_FMU_CACHE`` (a folder; ``off`` or ``0``: no cache, every FMU unpacked into the
  run's private work folder as before), else ``$XDG_CACHE_HOME/ftv/fmus``, else
  ``~/.cache/ftv/fmus``; used only if it is a real folder (not a symbolic link) owned by
  the user with mode 0700 in a parent no one else can write; otherwise the run unpacks
  privately and says why (a warning of the ``ftv.master`` logger, once per process);
* ``<sha256>/tree``: the FMU unpacked by the same checked unpacking as a private copy
  (:func:`ftv.ssp.archive.unpack_counted`: every entry checked, CRC-32s, no link), made
  read-only (files 0444, folders 0555), then published by one ``rename`` of a finished
  folder (two processes at once: one wins, the other uses the winner's after checking it;
  a killed process leaves a ``tmp-*`` folder, never a half entry);
* ``<sha256>/manifest.json``: the file's size and CRC-32 and the ``lstat`` of every folder
  and file of the tree as written (type, mode, size, inode, mtime, ctime). An entry is used
  only if every one is unchanged: a file changed, truncated, replaced or chmod-ed changes
  its ctime (which no program can set back), a file added or removed changes its folder's;
  a changed entry is moved aside, removed and unpacked again;
* ``index/<key>``: which SHA-256 a source's bytes have, by the source's identity (an SSP
  archive's member: the archive's size, mtime, ctime, inode, device and the member's name,
  CRC-32, size, offset; a file: its own), so that a load does not hash 12 MB of FMUs
  (28 instructions a byte without SHA instructions). A record is written only for a source
  unchanged for a second (a change within the clock's tick keeps the ctime), and checked
  against the entry's size and CRC-32 when read.

What it protects against: other users (the folder and owner checks), accidental changes,
interrupted and concurrent builds. A process of the same user that forges a consistent
record could make that user's runs use it, as it could edit the user's SSP itself.

The FMU's code is checked once per content: when an FMU of ours is unpacked into the cache,
every file of its vendored packages (and of pythonfmu) is checked against the SHA-256 its
bootstrap carries (``code`` in the manifest, :func:`_code_checks`); at instantiation its
bootstrap asks :func:`vouched` (in this process) and copies unhashed only a package checked
against the same manifest whose files are unchanged now (their ``lstat``); any other host,
package or doubt: the bootstrap hashes every file as before, and refuses a changed one.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import shutil
import stat
import tempfile
import time
import zlib
from pathlib import Path

from ..ssp.archive import unpack_counted

ENV = "FTV_FMU_CACHE"
_OFF = ("off", "0", "no", "false")
_LOG = logging.getLogger("ftv.master")
_WARNED: set[str] = set()
#: a source's identity is recorded only once it is this old (a change within the same
#: tick of the file system's clock keeps the ctime)
SETTLED_NS = 1_000_000_000
_READ_ONLY = {True: 0o555, False: 0o444}  # folder?: mode
#: entries kept (an FMU is ~2 MB unpacked; the default system uses 6, the SSP holds 10)
MAX_ENTRIES = 64
#: an entry is removed to make room only if no process used it for this long (seconds)
IDLE_S = 3600.0


def _warn(why: str) -> None:
    if why not in _WARNED:
        _WARNED.add(why)
        _LOG.warning("FMU cache not used (FMUs unpacked privately for this run): %s", why)


def default_root() -> Path | None:
    """The cache folder the environment names (None: ``FTV_FMU_CACHE=off``)."""
    given = os.environ.get(ENV, "").strip()
    if given.lower() in _OFF:
        return None
    if given:
        if not os.path.isabs(given):  # relative to which folder? (each process its own)
            _warn(f"{ENV}={given!r} is not an absolute path: give one, e.g. {ENV}="
                  f"{os.path.join(os.path.expanduser('~'), '.cache', 'ftv', 'fmus')}")  # fmt: skip
            return None
        return Path(given)
    base = os.environ.get("XDG_CACHE_HOME", "")
    if not os.path.isabs(base):  # the XDG rule: a relative XDG_CACHE_HOME is ignored
        base = os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "ftv" / "fmus"


def _unsafe(root: Path) -> str | None:
    """Why ``root`` cannot hold a cache (None: it can)."""
    uid = os.geteuid()
    try:
        st = os.lstat(root)
        up = os.stat(root.parent)
    except OSError as exc:
        return f"{root}: {exc.strerror or exc}"
    if stat.S_ISLNK(st.st_mode) or not stat.S_ISDIR(st.st_mode):
        return f"{root} is not a folder (a symbolic link or a file)"
    if st.st_uid != uid:
        return f"{root} belongs to another user (uid {st.st_uid}); remove it or name another"
    if stat.S_IMODE(st.st_mode) & 0o077:
        return f"{root} has mode {stat.S_IMODE(st.st_mode):04o}, not 0700 (chmod 700 it)"
    if up.st_uid not in (uid, 0) or (up.st_mode & 0o022 and not up.st_mode & stat.S_ISVTX):
        return f"{root.parent} can be written by another user"
    return None


def _tree_stats(tree: Path) -> dict[str, list[int]]:
    """rel path ("" the tree itself) -> [mode, size, inode, mtime_ns, ctime_ns] (lstat)."""
    out = {}
    for base, dirs, files in os.walk(tree):
        rel = os.path.relpath(base, tree)
        for name in ("", *dirs, *files):
            path = os.path.join(base, name) if name else base
            key = os.path.normpath(os.path.join(rel, name)) if name else os.path.normpath(rel)
            st = os.lstat(path)
            out["" if key == "." else key] = [st.st_mode, st.st_size, st.st_ino,
                                              st.st_mtime_ns, st.st_ctime_ns]  # fmt: skip
    return out


def _compile_entry_modules(resources: Path) -> None:
    """The bytecode of the modules at the top of an FMU's ``resources`` that it ships
    without (pythonfmu's entry module, ``_ftvslave_*.py``), compiled from the unpacked
    source as the import would: else every process compiles them again and, run by root
    (whom the read-only folders do not stop), writes it into the entry, which then no
    longer matches its manifest and is unpacked again at every load."""
    import importlib.util
    import py_compile

    if not resources.is_dir():
        return
    mode = py_compile.PycInvalidationMode.TIMESTAMP  # (the import's own check)
    for src in resources.glob("*.py"):
        pyc = importlib.util.cache_from_source(str(src))
        if not os.path.exists(pyc):
            with contextlib.suppress(py_compile.PyCompileError, OSError):
                py_compile.compile(str(src), cfile=pyc, doraise=True, invalidation_mode=mode)


def _make_writable_and_remove(path: Path) -> None:
    for base, dirs, _files in os.walk(path):
        for d in (base, *(os.path.join(base, d) for d in dirs)):
            with contextlib.suppress(OSError):
                if not os.path.islink(d):
                    os.chmod(d, 0o700)
    shutil.rmtree(path, ignore_errors=True)


def manifest_digest(manifest: dict) -> str:
    """One SHA-256 over a package's manifest (file -> SHA-256), as a bootstrap carries it."""
    rows = sorted(f"{rel}\0{sha}\n" for rel, sha in manifest.items())
    return hashlib.sha256("".join(rows).encode()).hexdigest()


def _package_matches(root: Path, manifest: dict) -> bool:
    """``root`` holds exactly the files of ``manifest`` (bytecode it did not ship aside,
    as the bootstrap ignores it), each a regular file of its SHA-256."""
    found = set()
    for base, _dirs, files in os.walk(root):
        for name in files:
            path = os.path.join(base, name)
            rel = os.path.relpath(path, root).replace(os.sep, "/")
            want = manifest.get(rel)
            if want is None and os.path.basename(base) == "__pycache__":
                continue
            if want is None or not stat.S_ISREG(os.lstat(path).st_mode):
                return False
            with open(path, "rb") as fh:
                if hashlib.sha256(fh.read()).hexdigest() != want:
                    return False
            found.add(rel)
    return found == set(manifest)


def _code_checks(resources: Path) -> dict[str, str]:
    """{package: :func:`manifest_digest`} of an FMU's vendored packages (and pythonfmu)
    whose every file has the SHA-256 the FMU's bootstrap carries: what the bootstrap checks
    at every load, checked once when the FMU is unpacked into the cache ({}: no bootstrap
    of ours, or one that carries no digests)."""
    import ast

    boots = list(resources.glob("_ftvboot_*.py"))
    if len(boots) != 1:
        return {}
    found, names = {}, ("_FTV_PACKAGES", "_FTV_PYTHONFMU_MANIFEST")
    try:
        for node in ast.parse(boots[0].read_bytes()).body:
            target = node.targets[0] if isinstance(node, ast.Assign) else None
            if isinstance(target, ast.Name) and target.id in names:
                found[target.id] = ast.literal_eval(node.value)
        packages = dict(found.get("_FTV_PACKAGES") or {})
        if found.get("_FTV_PYTHONFMU_MANIFEST"):
            packages["pythonfmu"] = found["_FTV_PYTHONFMU_MANIFEST"]
        return {name: manifest_digest(m) for name, m in packages.items()
                if isinstance(m, dict) and _package_matches(resources / name, m)}  # fmt: skip
    except (SyntaxError, ValueError, TypeError, AttributeError, OSError):
        return {}


#: the cache entries this process took FMUs from: realpath of the tree's ``resources``
#: -> (tree, its stats as written, the code checked when it was written)
_VOUCHED: dict[str, tuple] = {}


def vouched(here: str, name: str, manifest: dict) -> bool:
    """Asked by an FMU's bootstrap (in this process) before it hashes the files of its
    package ``name`` in its resources folder ``here``: True if ``here`` is a cache entry
    this process took the FMU from, whose files of that package were checked against this
    same ``manifest`` when the entry was written, and are unchanged now (the ``lstat`` of
    every one, :meth:`FMUCache.entry`'s check); then the bootstrap copies them unhashed."""
    try:
        got = _VOUCHED.get(os.path.realpath(here))
        if got is None or got[2].get(name) != manifest_digest(manifest):
            return False
        tree, stats = got[0], got[1]
        top = f"resources/{name}"
        mine = {k: v for k, v in stats.items() if k == top or k.startswith(top + "/")}
        return bool(mine) and FMUCache._unchanged(tree, mine)
    except Exception:  # noqa: BLE001 - anything odd: the bootstrap hashes as without
        return False


class Entry:
    """A verified cached FMU: its unpacked ``tree``, the ``bytes`` unpacked, the FMU's
    ``sha256``, ``size`` and ``crc32`` (made known to :func:`vouched`)."""

    __slots__ = ("tree", "bytes", "sha256", "size", "crc32")

    def __init__(self, tree: Path, manifest: dict):
        self.tree, self.bytes, self.sha256 = tree, manifest["bytes"], manifest["sha256"]
        self.size, self.crc32 = manifest["size"], manifest["crc32"]
        code = manifest.get("code")
        if isinstance(code, dict) and code:
            res = os.path.realpath(os.path.join(tree, "resources"))
            _VOUCHED[res] = (tree, manifest["stats"], code)


class FMUCache:
    """The cache in folder ``root`` (made 0700 if missing); :meth:`open` checks it."""

    def __init__(self, root: Path):
        self.root = Path(root)

    @classmethod
    def open(cls, root: Path | None = None) -> FMUCache | None:
        """The cache (``root``, else :func:`default_root`), or None: switched off, or a
        folder that is not safe to use (warned once)."""
        root = default_root() if root is None else Path(root)
        if root is None:
            return None
        try:
            os.makedirs(root.parent, exist_ok=True)
            os.mkdir(root, 0o700)
        except FileExistsError:
            pass
        except OSError as exc:
            _warn(f"cannot create {root}: {exc.strerror or exc}")
            return None
        why = _unsafe(root)
        if why is not None:
            _warn(why)
            return None
        return cls(root)

    # ------------------------------------------------------------------ entries
    def entry(self, digest: str) -> Entry | None:
        """The verified entry of the FMU of SHA-256 ``digest``, or None (none, or one that
        changed: then it is removed)."""
        if len(digest) != 64 or not all(c in "0123456789abcdef" for c in digest):
            return None
        folder = self.root / digest
        try:
            with open(folder / "manifest.json", "rb") as fh:
                manifest = json.loads(fh.read())
            tree = folder / "tree"
            if manifest["sha256"] == digest and self._unchanged(tree, manifest["stats"]):
                with contextlib.suppress(OSError):
                    os.utime(folder)  # when it was last used (what :meth:`_evict` keeps)
                return Entry(tree, manifest)
        except FileNotFoundError:
            if not folder.exists():
                return None
        except (OSError, ValueError, KeyError, TypeError):
            pass
        self._discard(folder)  # changed, truncated or half-written: unpacked again
        return None

    @staticmethod
    def _unchanged(tree: Path, stats: dict) -> bool:
        """Every path of ``stats`` (relative to ``tree``, "" the tree) has the ``lstat``
        recorded (:func:`_tree_stats`); ~900 paths a load: plain strings, no Path."""
        base, lstat = os.fspath(tree), os.lstat
        for rel, want in stats.items():
            st = lstat(f"{base}{os.sep}{rel}" if rel else base)
            if [st.st_mode, st.st_size, st.st_ino, st.st_mtime_ns, st.st_ctime_ns] != want:
                return False
        return True

    def _discard(self, folder: Path) -> None:
        aside = self.root / f"trash-{os.getpid()}-{time.monotonic_ns()}"
        try:
            os.rename(folder, aside)
        except OSError:
            return  # gone already (another process), or not there
        _make_writable_and_remove(aside)

    def add(self, digest: str, fmu: Path, max_bytes: int) -> Entry | None:
        """Unpack the FMU file ``fmu`` (SHA-256 ``digest``) into the cache within
        ``max_bytes``; its entry (None: it could not be published, e.g. a full disk).
        Raises :class:`~ftv.ssp.archive.SSPArchiveError` for an archive refused."""
        tmp = Path(tempfile.mkdtemp(prefix="tmp-", dir=self.root))
        try:
            written = unpack_counted(fmu, tmp / "tree", max_bytes=max_bytes, require_ssd=False)
            _compile_entry_modules(tmp / "tree" / "resources")
            code = _code_checks(tmp / "tree" / "resources")  # (before anything can change)
            crc, size = 0, 0
            with open(fmu, "rb") as fh:
                while chunk := fh.read(1 << 20):
                    crc, size = zlib.crc32(chunk, crc), size + len(chunk)
            for base, dirs, files in os.walk(tmp / "tree", topdown=False):
                for name in files:
                    os.chmod(os.path.join(base, name), _READ_ONLY[False])
                for name in (*dirs, ""):
                    os.chmod(os.path.join(base, name) if name else base, _READ_ONLY[True])
            manifest = {"sha256": digest, "size": size, "crc32": crc, "bytes": written,
                        "stats": _tree_stats(tmp / "tree"), "code": code}  # fmt: skip
            with open(tmp / "manifest.json", "x", encoding="utf-8") as fh:
                json.dump(manifest, fh)
            try:
                os.rename(tmp, self.root / digest)
            except OSError:  # another process published it first: use that one
                _make_writable_and_remove(tmp)
                return self.entry(digest)
            self._evict(keep=digest)
            return Entry(self.root / digest / "tree", manifest)
        except BaseException:
            _make_writable_and_remove(tmp)
            raise

    def _evict(self, keep: str) -> None:
        """Beyond :data:`MAX_ENTRIES` entries, remove the least recently used ones not used
        for :data:`IDLE_S` (and ``tmp-``/``trash-`` folders as old: killed builds)."""
        now, entries = time.time(), []
        for d in os.scandir(self.root):
            with contextlib.suppress(OSError):
                idle = now - d.stat(follow_symlinks=False).st_mtime
                if d.name.startswith(("tmp-", "trash-")) and idle > IDLE_S:
                    _make_writable_and_remove(Path(d.path))
                elif len(d.name) == 64 and d.name != keep:
                    entries.append((idle, d.name))
        entries.sort(reverse=True)  # the longest idle first
        for idle, name in entries[: max(len(entries) + 1 - MAX_ENTRIES, 0)]:
            if idle > IDLE_S:
                self._discard(self.root / name)

    # ------------------------------------------------------------------ the index
    def _record(self, identity: list) -> Path:
        key = hashlib.sha256(json.dumps(identity).encode()).hexdigest()[:40]
        return self.root / "index" / key

    def known(self, identity: list) -> str | None:
        """The SHA-256 recorded for the source of ``identity`` (None: not recorded)."""
        try:
            with open(self._record(identity), "rb") as fh:
                rec = json.loads(fh.read())
        except (OSError, ValueError):
            return None
        if not isinstance(rec, dict) or rec.get("identity") != identity:
            return None
        digest = rec.get("sha256")
        return digest if isinstance(digest, str) else None

    def remember(self, identity: list, digest: str, ctime_ns: int) -> None:
        """Record that the source of ``identity`` (changed last at ``ctime_ns``) has
        SHA-256 ``digest``; not for a source changed less than :data:`SETTLED_NS` ago."""
        if time.time_ns() - ctime_ns < SETTLED_NS:
            return
        path = self._record(identity)
        with contextlib.suppress(FileExistsError):
            os.mkdir(path.parent, 0o700)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="tmp-")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                json.dump({"identity": identity, "sha256": digest}, fh)
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise


def file_identity(st: os.stat_result) -> list:
    """What the cache's index knows a file by (``["file", *paths.stamp]``: size, mtime,
    inode, device, ctime; any write changes the ctime, which no program sets back)."""
    return ["file", st.st_size, st.st_mtime_ns, st.st_ino, st.st_dev, st.st_ctime_ns]


def file_sha256(fh, cache: FMUCache | None = None) -> str:
    """The SHA-256 of the regular file open as ``fh`` (binary), from the index of ``cache``
    (default: the user's, :meth:`FMUCache.open`; none with ``FTV_FMU_CACHE=off``) when an
    earlier process hashed this very file (:func:`file_identity`; noted only once it was
    unchanged for :data:`SETTLED_NS` before it was hashed, and unchanged while it was),
    else hashed and noted: the default SSP is 30 MB, ~840 M instructions of hashing for
    each result file's record of it (``ftv simulate --out``) or each study."""
    ident = file_identity(os.fstat(fh.fileno()))
    cache = FMUCache.open() if cache is None else cache
    known = None if cache is None else cache.known(ident)
    if known is not None:
        return known
    h = hashlib.sha256()
    for block in iter(lambda: fh.read(1 << 20), b""):
        h.update(block)
    digest = h.hexdigest()
    if cache is not None and file_identity(os.fstat(fh.fileno())) == ident:
        with contextlib.suppress(OSError):
            cache.remember(ident, digest, ident[5])
    return digest
