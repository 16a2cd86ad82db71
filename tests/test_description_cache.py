"""The user's cache of validated descriptions (ftv.master.description_cache, issue 30), as
hostile input.

References, none of them the cache's code: fmpy's own reader (``read_model_description``
with its validation) and an lxml parse of the same modelDescription.xml, and the full
reading path of the .ssd and .ssv files (``cache=None``) in another folder. Every change
to an entry (a changed or cut byte, a forged entry with a consistent digest that would
run code, name a path for the binary or hold something else) must leave the result the
file's own and run nothing; an unsafe folder and ``FTV_FMU_CACHE=off`` keep nothing.
"""

from __future__ import annotations

import os
import shutil
import zipfile
from pathlib import Path

import pytest
import test_fmu_cache
from fmpy import read_model_description
from lxml import etree
from master_cases.cache_damage import damage

from ftv.master import fmus
from ftv.master.annotations import declares_stateless, is_stateless
from ftv.master.description_cache import DescriptionCache, open_descriptions
from ftv.master.fmu_cache import FMUCache
from ftv.master.ssd import read_parameter_sets, read_ssd
from ftv.master.system import CoSimSystem

ssp = test_fmu_cache.ssp  # the archive (the fixture of test_fmu_cache)


@pytest.fixture
def trees(ssp, cache) -> dict[str, Path]:
    """component -> the folder its FMU was loaded from (the cache's)."""
    with CoSimSystem(ssp) as s:
        return {c.name: Path(c.unzipdir) for c in s.components}


def _descriptions() -> DescriptionCache:
    d = open_descriptions(FMUCache.open())
    assert d is not None
    return d


def _facts(md) -> dict:
    """What the master takes from a description, as plain data."""
    return {
        "guid": md.guid,
        "ident": md.coSimulation.modelIdentifier,
        "vars": [(v.name, v.valueReference, v.causality, v.variability, v.type, v.start,
                  v.unit, v.declaredType and v.declaredType.name) for v in md.modelVariables],
        "outputs": [(u.variable.name, None if u.dependencies is None
                     else [d.name for d in u.dependencies]) for u in md.outputs],
        "initial": [(u.variable.name, None if u.dependencies is None
                     else [d.name for d in u.dependencies]) for u in md.initialUnknowns],
    }  # fmt: skip


def _count_reads(monkeypatch) -> list:
    calls = []
    real = fmus._read_description

    def counted(*args):
        calls.append(args[2])
        return real(*args)

    monkeypatch.setattr(fmus, "_read_description", counted)
    return calls


def test_a_cached_description_is_the_files_own(trees, monkeypatch):
    calls = _count_reads(monkeypatch)
    d = _descriptions()
    for name, tree in trees.items():
        md_file = tree / "modelDescription.xml"
        ref = read_model_description(str(md_file), validate=True)  # fmpy's, no cache
        stateless = declares_stateless(etree.parse(str(md_file)).getroot())
        got = fmus.read_fmu_description(name, Path(f"{name}.fmu"), tree, d)
        assert _facts(got) == _facts(ref), name
        assert is_stateless(got) is stateless, name
    assert calls == []  # every one from the cache (the load above kept them)


def _forge(d: DescriptionCache, key: str, obj) -> None:
    """A consistent entry (its digest right) holding ``obj``: what a forger writes."""
    d.discard(key)
    d.put(key, obj, False)


class _RunsCode:
    """Unpickled, it would call os.system (a forged entry that runs code)."""

    def __init__(self, sentinel: Path):
        self.sentinel = sentinel

    def __reduce__(self):
        return (os.system, (f"touch {self.sentinel}",))


@pytest.mark.parametrize("change", ["byte", "cut", "code", "path", "other"])
def test_a_changed_or_forged_description_is_not_used(trees, tmp_path, monkeypatch, change):
    name, tree = next(iter(trees.items()))
    md_file = tree / "modelDescription.xml"
    d = _descriptions()
    key = d.key(md_file.read_bytes())
    entry = d.folder / key
    assert entry.is_file() and (entry.stat().st_mode & 0o777) == 0o400
    sentinel = tmp_path / "ran"
    if change in ("byte", "cut"):
        damage(entry, change)
    elif change == "code":
        _forge(d, key, _RunsCode(sentinel))
    elif change == "path":
        forged = read_model_description(str(md_file), validate=False)
        forged.coSimulation.modelIdentifier = "../../../tmp/evil"
        _forge(d, key, forged)
    else:
        _forge(d, key, {"not": "a description"})
    calls = _count_reads(monkeypatch)
    got = fmus.read_fmu_description(name, Path(f"{name}.fmu"), tree, d)
    assert not sentinel.exists()  # nothing of the entry was called
    assert calls == [md_file]  # read from the file again
    assert _facts(got) == _facts(read_model_description(str(md_file), validate=True))
    again = d.get(key)  # and kept again, as read
    assert again is not None and _facts(again[0]) == _facts(got)


def _unpacked(ssp: Path, where: Path) -> Path:
    with zipfile.ZipFile(ssp) as z:
        for i in z.infolist():
            if i.filename.endswith((".ssd", ".ssv")):
                z.extract(i, where)
    return where


def test_a_cached_structure_is_the_full_reading_in_another_folder(ssp, cache, tmp_path):
    d = _descriptions()
    a = _unpacked(ssp, tmp_path / "a")
    b = _unpacked(ssp, tmp_path / "b")
    s_a = read_ssd(a / "SystemStructure.ssd", a, d)  # kept
    p_a = read_parameter_sets(s_a, a, d)
    n_kept = len(list(d.folder.iterdir()))
    assert n_kept >= 2
    s_b = read_ssd(b / "SystemStructure.ssd", b, d)  # from the cache, in folder b
    p_b = read_parameter_sets(s_b, b, d)
    assert len(list(d.folder.iterdir())) == n_kept  # nothing new: every one was kept
    assert s_b == read_ssd(b / "SystemStructure.ssd", b)  # the full reading, no cache
    assert p_b == read_parameter_sets(s_b, b)
    assert {
        k: [(v.name, v.type, v.value, v.unit, v.line) for v in vs] for k, vs in p_a.items()
    } == {k: [(v.name, v.type, v.value, v.unit, v.line) for v in vs] for k, vs in p_b.items()}
    assert all(b in ssv.parents for c in s_b.components.values() for ssv in c.parameter_sets)
    assert all(v.file is not None and b in v.file.parents for vs in p_b.values() for v in vs)


def test_a_changed_file_is_another_entry_and_a_forged_structure_is_not_used(ssp, cache,
                                                                          tmp_path):  # fmt: skip
    d = _descriptions()
    a = _unpacked(ssp, tmp_path / "a")
    ssd = a / "SystemStructure.ssd"
    first = read_ssd(ssd, a, d)
    text = ssd.read_text(encoding="utf-8")
    assert 'stopTime="' in text
    head, tail = text.split('stopTime="', 1)
    ssd.write_text(head + 'stopTime="123.5' + tail[tail.index('"') :], encoding="utf-8")
    changed = read_ssd(ssd, a, d)
    assert changed.stop_time == 123.5 != first.stop_time  # not the kept one
    keyed = ssd.read_bytes()
    where = os.path.relpath(ssd, a).encode() + b"\0"
    key = d.key(where + keyed, "ssd")
    _forge(d, key, _RunsCode(tmp_path / "ran"))
    assert read_ssd(ssd, a, d) == read_ssd(ssd, a)
    assert not (tmp_path / "ran").exists()
    _forge(d, key, {"components": "forged"})
    assert read_ssd(ssd, a, d) == read_ssd(ssd, a)


def test_no_cache_off_or_in_an_unsafe_folder(ssp, cache, tmp_path, monkeypatch):
    monkeypatch.setenv("FTV_FMU_CACHE", "off")
    assert open_descriptions(FMUCache.open()) is None
    with CoSimSystem(ssp):
        pass
    assert not cache.exists()  # nothing kept anywhere
    monkeypatch.setenv("FTV_FMU_CACHE", str(cache))
    folder = _descriptions().folder
    shutil.rmtree(folder)
    folder.mkdir(mode=0o755)
    os.chmod(folder, 0o755)
    assert open_descriptions(FMUCache.open()) is None  # (not 0700: not used)
    os.rmdir(folder)
    os.symlink(tmp_path, folder)
    assert open_descriptions(FMUCache.open()) is None  # (a symbolic link: not used)
    with CoSimSystem(ssp):  # the system still loads, reading every file
        pass
    assert [p for p in tmp_path.iterdir() if len(p.name) == 64] == []  # none through it
