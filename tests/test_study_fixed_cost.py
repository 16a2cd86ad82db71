"""The fixed cost of a study process (issue 30), as hostile input: the SSP's digest taken
from the FMU cache's index, and the spec validation leaving the archive's FMUs packed.

References, none of them the code under test: hashlib over the file's bytes (the digest a
study records), zipfile reading the FMU out of the archive and fmpy reading its
modelDescription from those bytes (the variables the validation must see).
"""

from __future__ import annotations

import hashlib
import io
import os
import shutil
import zipfile
from pathlib import Path

import pytest

from ftv.master import fmu_cache
from ftv.master.fmu_cache import file_identity as _identity
from ftv.study.errors import StudySpecError
from ftv.study.store import _sha256
from ftv.study.system_info import _SystemInfo


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _known(path: Path) -> str | None:
    return fmu_cache.FMUCache.open().known(_identity(os.stat(path)))


def test_digest_from_the_index_is_the_files_and_follows_every_change(cache, tmp_path, monkeypatch):
    monkeypatch.setattr(fmu_cache, "SETTLED_NS", 0)  # (no second's wait before recording)
    f = tmp_path / "system.ssp"
    f.write_bytes(os.urandom(3 << 20))
    first = _sha256(f)
    assert first == _digest(f)
    assert _known(f) == first  # recorded under the file's identity
    assert _sha256(f) == first  # (taken from the index)
    # the same size, the mtime set back: another ctime, so another identity, hashed again
    st = os.stat(f)
    data = bytearray(f.read_bytes())
    data[12345] ^= 0xFF
    f.write_bytes(bytes(data))
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert _sha256(f) == _digest(f) != first
    # a file put in its place (another inode) is hashed too
    g = tmp_path / "other.ssp"
    g.write_bytes(os.urandom(1 << 20))
    os.replace(g, f)
    assert _sha256(f) == _digest(f)


def test_digest_of_a_file_just_changed_is_not_recorded(cache, tmp_path):
    f = tmp_path / "fresh.ssp"
    f.write_bytes(b"changed less than a second ago")
    assert _sha256(f) == _digest(f)
    assert _known(f) is None  # (SETTLED_NS: it may change again within the same tick)


def test_digest_without_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("FTV_FMU_CACHE", "off")
    f = tmp_path / "s.ssp"
    f.write_bytes(os.urandom(1000))
    assert _sha256(f) == _digest(f)
    assert not (tmp_path / "fmus").exists()


def _archive_variables(ssp: Path, fmu: str) -> dict:
    """The modelDescription variables of ``resources/<fmu>``, read out of the archive."""
    from fmpy import read_model_description

    with zipfile.ZipFile(ssp) as z:
        data = z.read(f"resources/{fmu}")
    md = read_model_description(io.BytesIO(data), validate=False)
    return {v.name: (v.causality, v.start) for v in md.modelVariables}


def test_validation_leaves_the_fmus_packed_and_reads_one_when_asked(ctat_ssp, tmp_path):
    ssp = tmp_path / "CTAT.ssp"
    shutil.copyfile(ctat_ssp, ssp)
    info = _SystemInfo(ssp, "[system] ssp")
    try:
        st, _, _ = info.structure("default", "v")
        info.check_sources("default", {}, "v")
        assert not list(info._tmp.rglob("*.fmu"))  # every source checked, none unpacked
        comp = "airframe"
        fmu = Path(st.components[comp].source).name
        got = info.variables("default", comp, {}, "v")
        assert {n: (v.causality, v.start) for n, v in got.items()} == _archive_variables(ssp, fmu)
        assert [p.name for p in info._tmp.rglob("*.fmu")] == [fmu]  # that one only
    finally:
        info.close()


def test_validation_refuses_an_archive_changed_meanwhile(ctat_ssp, tmp_path):
    ssp = tmp_path / "CTAT.ssp"
    shutil.copyfile(ctat_ssp, ssp)
    info = _SystemInfo(ssp, "[system] ssp")
    try:
        info.check_sources("default", {}, "v")
        os.utime(ssp, ns=(0, 0))  # another stamp: it may hold other FMUs now
        with pytest.raises(StudySpecError, match="changed while it was being loaded"):
            info.variables("default", "airframe", {}, "v")
    finally:
        info.close()
