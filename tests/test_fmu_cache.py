"""The user's cache of unpacked FMUs (ftv.master.fmu_cache, issue 30), as hostile input.

References, none of them the cache's own code: zipfile reading each FMU (the bytes a
cached tree must hold), the private unpacking (``FTV_FMU_CACHE=off``: the exact path,
whose trim the cached load must give bit for bit), hashlib over the FMU file (the SHA-256
the record names). Every change to an entry (a changed, truncated, added, removed or
linked file, a missing or cut manifest), an unsafe folder (another mode or owner, a
symbolic link) and two processes at once are tried on real FMUs.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from ftv.builder.default_system import default_ssp
from ftv.master import fmu_cache, fmus
from ftv.master.system import CoSimSystem

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def ssp() -> Path:
    return default_ssp(env=False)


def _load(ssp: Path) -> dict[str, Path]:
    """component -> the folder its FMU was loaded from, the system closed."""
    with CoSimSystem(ssp) as s:
        return {c.name: Path(c.unzipdir) for c in s.components}


def _members(ssp: Path, fmu_name: str) -> dict[str, bytes]:
    """The files of the FMU ``resources/<fmu_name>`` of the archive, read by zipfile."""
    with zipfile.ZipFile(ssp) as z, z.open(f"resources/{fmu_name}") as f:
        import io

        with zipfile.ZipFile(io.BytesIO(f.read())) as inner:
            return {i.filename: inner.read(i) for i in inner.infolist() if not i.is_dir()}


def _files(tree: Path) -> dict[str, bytes]:
    """The files of a cached tree, but the bytecode the cache adds: that of each module
    at the top of ``resources`` (checked to be nothing else)."""
    got = {p.relative_to(tree).as_posix(): p.read_bytes() for p in tree.rglob("*") if p.is_file()}
    tag = sys.implementation.cache_tag
    for mod in (tree / "resources").glob("*.py"):
        pyc = f"resources/__pycache__/{mod.stem}.{tag}.pyc"
        assert pyc in got, pyc
        if mod.name.startswith("_ftvslave_"):  # (what the FMU does not ship)
            del got[pyc]
    return got


def _writable(tree: Path) -> None:
    """Let this user change the (read-only) tree: as root nothing is needed, so that each
    change below is the only one; another user's chmod is a change found by itself."""
    if os.geteuid() == 0:
        return
    for p in [tree, *tree.rglob("*")]:
        if p.is_dir() and not p.is_symlink():
            p.chmod(0o700)


def _writable_file(path: Path) -> None:
    if os.geteuid() != 0:
        path.chmod(0o644)


def _report(ssp: Path) -> dict:
    from ftv.trim import api

    with CoSimSystem(ssp) as s:
        return api.report(api.trim_phase(s, "cruise", V=80.0), api.variant_of(s))


def _numbers(obj, path=""):
    """Every number of a report, by its place (the wall time left out)."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            if "wall" not in k and not k.endswith("_ms"):
                yield from _numbers(v, f"{path}.{k}")
    elif isinstance(obj, list):
        for k, v in enumerate(obj):
            yield from _numbers(v, f"{path}[{k}]")
    elif isinstance(obj, int | float) and not isinstance(obj, bool):
        yield path, obj


def test_a_cached_load_holds_the_fmus_bytes_and_trims_bit_for_bit(ssp, cache, monkeypatch):
    first = _load(ssp)  # fills the cache
    again = _load(ssp)  # served by it
    assert first == again and all(cache in d.parents for d in again.values())
    airframe = again["airframe"]
    assert _files(airframe) == _members(ssp, "Airframe.fmu")
    digest = airframe.parent.name
    with zipfile.ZipFile(ssp) as z:
        assert hashlib.sha256(z.read("resources/Airframe.fmu")).hexdigest() == digest
    cached = dict(_numbers(_report(ssp)))
    monkeypatch.setenv("FTV_FMU_CACHE", "off")
    assert all(cache not in d.parents for d in _load(ssp).values())  # the private path
    exact = dict(_numbers(_report(ssp)))
    assert len(exact) > 20 and cached == exact  # bit for bit


@pytest.mark.parametrize(
    "change",
    [
        "a byte",
        "truncated",
        "a file added",
        "a file removed",
        "a link",
        "chmod",
        "no manifest",
        "a cut manifest",
    ],  # fmt: skip
)
def test_a_changed_entry_is_unpacked_again(ssp, cache, change):
    tree = _load(ssp)["nozzle"]
    entry = tree.parent
    md = tree / "modelDescription.xml"
    before = (entry / "manifest.json").read_text()  # the lstat of every file, as written
    _writable(tree)
    if change == "a byte":
        data = bytearray(md.read_bytes())
        data[data.index(b"modelName")] ^= 0x20  # same size
        _writable_file(md)
        md.write_bytes(bytes(data))
    elif change == "truncated":
        _writable_file(md)
        os.truncate(md, 100)
    elif change == "a file added":
        (tree / "resources" / "extra.py").write_text("x = 1\n")
    elif change == "a file removed":
        md.unlink()
    elif change == "a link":
        md.unlink()
        md.symlink_to(ROOT / "README.md")
    elif change == "chmod":
        md.chmod(0o666)
    elif change == "no manifest":
        (entry / "manifest.json").unlink()
    else:
        text = (entry / "manifest.json").read_text()
        (entry / "manifest.json").write_text(text[: len(text) // 2])
    got = _load(ssp)["nozzle"]
    assert got == tree  # the same place, unpacked again (a new manifest: other ctimes)
    assert (entry / "manifest.json").read_text() != before
    assert _files(got) == _members(ssp, "FTVNozzle.fmu")
    assert not (got / "resources" / "extra.py").exists() and not md.is_symlink()
    assert [p.name for p in cache.iterdir() if p.name.startswith(("tmp-", "trash-"))] == []


def _unsafe_folder(kind: str, root: Path) -> None:
    if kind == "mode 0755":
        root.mkdir(mode=0o755)
        root.chmod(0o755)
    elif kind == "another owner":
        if os.geteuid() != 0:
            pytest.skip("making a folder of another user needs root")
        root.mkdir(mode=0o700)
        os.chown(root, 65534, 65534)
    elif kind == "a symbolic link":
        real = root.with_name("real")
        real.mkdir(mode=0o700)
        root.symlink_to(real)
    else:
        root.write_text("not a folder")


@pytest.mark.parametrize("kind", ["mode 0755", "another owner", "a symbolic link", "a file"])
def test_an_unsafe_cache_folder_is_not_used(ssp, cache, kind, caplog):
    _unsafe_folder(kind, cache)
    with caplog.at_level(logging.WARNING, logger="ftv.master"):
        dirs = _load(ssp)
    assert all(cache not in d.parents and "fmus" not in d.parts for d in dirs.values())
    assert "FMU cache not used" in caplog.text
    assert fmu_cache.FMUCache.open(cache) is None
    if kind == "a symbolic link":
        assert list(cache.resolve().iterdir()) == []  # nothing written through it


def test_a_record_naming_another_fmu_is_not_followed(ssp, cache):
    dirs = _load(ssp)
    c = fmu_cache.FMUCache(cache)
    records = list((cache / "index").iterdir())
    assert len(records) == 6
    airframe = dirs["airframe"].parent.name
    for rec in records:  # every record now names the airframe's FMU
        data = json.loads(rec.read_text())
        data["sha256"] = airframe
        rec.write_text(json.dumps(data))
    got = _load(ssp)
    assert got == dirs  # each from its own entry (hashed again, the size/CRC-32 differ)
    assert c.entry(airframe) is not None


def test_the_byte_budget_holds_for_cached_fmus(ssp, cache, monkeypatch):
    from ftv.master.errors import MasterError

    _load(ssp)
    total = sum(json.loads((d / "manifest.json").read_text())["bytes"]
                for d in cache.iterdir() if len(d.name) == 64)  # fmt: skip
    monkeypatch.setattr(fmus, "MAX_BYTES", total - 1)  # one byte short for the six
    with pytest.raises(MasterError, match=r"more than the limit of"):
        _load(ssp)


_CHILD = """
import sys, time
from pathlib import Path
from ftv.master.system import CoSimSystem
while time.time() < float(sys.argv[2]):
    time.sleep(0.001)
with CoSimSystem(sys.argv[1]) as s:
    print(*sorted(str(c.unzipdir) for c in s.components))
"""


def test_processes_filling_the_cache_at_once(ssp, cache):
    import time

    start = f"{time.time() + 3.0}"  # every child loads from this moment on
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([sys.executable, "-c", _CHILD, str(ssp), start], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(3)]  # fmt: skip
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], [e[-2000:] for _, e in outs]
    assert len({o for o, _ in outs}) == 1  # the same six entries for all three
    entries = [d for d in cache.iterdir() if len(d.name) == 64]
    assert len(entries) == 6
    assert [p.name for p in cache.iterdir() if p.name.startswith(("tmp-", "trash-"))] == []
    c = fmu_cache.FMUCache(cache)
    assert all(c.entry(d.name) is not None for d in entries)
    for d in entries:  # each the bytes of the FMU whose SHA-256 names it
        assert _files(d / "tree") == _members(ssp, _fmu_of(ssp, d.name))


def _fmu_of(ssp: Path, digest: str) -> str:
    """The name of the FMU of the archive whose SHA-256 is ``digest``."""
    with zipfile.ZipFile(ssp) as z:
        for name in z.namelist():
            if name.endswith(".fmu") and hashlib.sha256(z.read(name)).hexdigest() == digest:
                return name.split("/")[-1]
    raise AssertionError(digest)


_WRITING = """
import sys
import importlib._bootstrap_external as be
compiled = []  # the sources the import system compiles (as bench/bench_startup.py counts)
to_code = be.SourceLoader.source_to_code
def counted(self, data, path, *, _optimize=-1):
    compiled.append(path)
    return to_code(self, data, path, _optimize=_optimize)
be.SourceLoader.source_to_code = counted
from ftv.master.system import CoSimSystem
with CoSimSystem(sys.argv[1]) as s:
    pass
print(len([p for p in compiled if "_ftvslave_" in p]))
"""


def test_a_process_that_writes_bytecode_leaves_the_entries_as_they_are(ssp, cache):
    """With bytecode writing on (and run by root, whom read-only folders do not stop), the
    entry modules' bytecode made with the entry is used, none is written into it: the
    entries stay as their manifests say, no FMU entry module is compiled again."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(ROOT)

    def run(**more) -> int:
        p = subprocess.run([sys.executable, "-c", _WRITING, str(ssp)], env={**env, **more},
                           timeout=300, capture_output=True, text=True)  # fmt: skip
        assert p.returncode == 0, p.stderr[-2000:]
        return int(p.stdout.split()[-1])

    assert run(FTV_FMU_CACHE="off") == 6  # privately unpacked: each compiled at import
    run()  # fills the cache
    manifests = {d.name: (d / "manifest.json").read_text() for d in cache.iterdir()
                 if len(d.name) == 64}  # fmt: skip
    assert len(manifests) == 6
    assert run() == 0  # the six entry modules' bytecode read, not compiled
    assert {d: (cache / d / "manifest.json").read_text() for d in manifests} == manifests
    c = fmu_cache.FMUCache(cache)
    assert all(c.entry(d) is not None for d in manifests)


def test_a_relative_cache_path_is_refused_and_the_fmus_load_privately(
    ssp, tmp_path, monkeypatch, caplog
):
    """FTV_FMU_CACHE=relcache (relative to which folder?) switches the cache off with a
    warning naming it and an absolute example; the system loads from private copies (it
    failed at fmi2Instantiate with a GUID message before); a relative XDG_CACHE_HOME is
    ignored, as the XDG rule says."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("FTV_FMU_CACHE", "relcache")
    fmu_cache._WARNED.clear()
    with caplog.at_level(logging.WARNING, logger="ftv.master"):
        dirs = _load(ssp)
    assert "FTV_FMU_CACHE='relcache' is not an absolute path" in caplog.text
    assert not (tmp_path / "relcache").exists()
    assert all("relcache" not in d.parts for d in dirs.values())
    monkeypatch.delenv("FTV_FMU_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", "relxdg")
    assert fmu_cache.default_root() == Path.home() / ".cache" / "ftv" / "fmus"


def _bootstrap_manifests(ssp: Path, fmu_name: str) -> tuple[dict, dict[str, bytes]]:
    """(package -> manifest, as the FMU's bootstrap carries them; the FMU's files), both
    read out of the archive by zipfile (not from the cache)."""
    import ast

    files = _members(ssp, fmu_name)
    boot = [n for n in files if n.startswith("resources/_ftvboot_")]
    assert len(boot) == 1
    found = {}
    for node in ast.parse(files[boot[0]]).body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "").startswith(
            ("_FTV_PACKAGES", "_FTV_PYTHONFMU_MANIFEST")
        ):
            found[node.targets[0].id] = ast.literal_eval(node.value)
    return {**found["_FTV_PACKAGES"], "pythonfmu": found["_FTV_PYTHONFMU_MANIFEST"]}, files


def test_the_code_is_checked_once_against_the_bootstraps_digests(ssp, cache):
    tree = _load(ssp)["nozzle"]
    code = json.loads((tree.parent / "manifest.json").read_text())["code"]
    manifests, files = _bootstrap_manifests(ssp, "FTVNozzle.fmu")
    assert set(code) == set(manifests) and len(code) == 3  # core, component, pythonfmu
    for name, manifest in manifests.items():
        for rel, sha in manifest.items():  # the archive's bytes have the carried digests
            assert hashlib.sha256(files[f"resources/{name}/{rel}"]).hexdigest() == sha
        rows = "".join(sorted(f"{rel}\0{sha}\n" for rel, sha in manifest.items()))
        assert code[name] == hashlib.sha256(rows.encode()).hexdigest()
        here = str(tree / "resources")
        assert fmu_cache.vouched(here, name, manifest)  # this process took it from there
        other = dict(manifest)
        rel = next(iter(other))
        other[rel] = "0" * 64
        assert not fmu_cache.vouched(here, name, other)  # another manifest: hashed
        assert not fmu_cache.vouched(str(tree.parent), name, manifest)  # not an entry


CHANGED_AFTER_CHECK = """
import pathlib, sys, tempfile
from ftv.master import load as L
ssp, change = sys.argv[1], sys.argv[2] == "change"
wd = pathlib.Path(tempfile.mkdtemp())
u = L.unpack(ssp, None, wd)
st, ps = L.read(u)
fm = L.describe(u, L.resolve(u, st, {}), wd)
links = L.check(st, fm, {})
res = [f for f in fm if f.name == "nozzle"][0].unzipdir / "resources"
if change:  # after the master's check of the entry, before the FMU imports its code
    src = sorted(res.glob("_ftvcomp_*/*.py"))[0]
    src.chmod(0o644)
    with open(src, "ab") as fh:
        fh.write(b"# changed\\n")
try:
    L.instantiate(ssp, fm, links, wd, u.root, [], say=print, warn=print, calling=None)
    print("LOADED")
except Exception as exc:
    print("REFUSED", exc)
"""


@pytest.mark.parametrize("change", ["none", "change"])
def test_a_file_changed_after_the_check_is_hashed_and_refused(ssp, cache, change):
    _load(ssp)  # fills the cache (code checked once)
    env = {**os.environ, "FTV_FMU_CACHE": str(cache), "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-c", CHANGED_AFTER_CHECK, str(ssp), change],
                       capture_output=True, text=True, env=env, timeout=300)  # fmt: skip
    out = p.stdout + p.stderr
    if change == "none":
        assert "LOADED" in out, out[-2000:]
    else:
        assert "REFUSED" in out and "LOADED" not in out, out[-2000:]
        assert "does not have the SHA-256 this FMU carries" in out, out[-2000:]
