"""The SHA-256 of a file noted by its identity in the user's FMU cache (issue 30):
``ftv simulate --out`` recorded the digest of the 30 MB default SSP by hashing it in every
process (callgrind: 841 M instructions of a ~3 G process). Checked against hashlib, and
that the index answers only for the very file: any change (a write changes the ctime) is
hashed again, a file changed less than a second before it was hashed is not noted, and an
index entry is only trusted for the identity it was written for.
"""

from __future__ import annotations

import hashlib
import json
import os
import time

from ftv.master.fmu_cache import FMUCache, file_identity, file_sha256


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _settled(path) -> None:
    """Back-date nothing: wait until the file's ctime is over a second old."""
    while time.time_ns() - os.stat(path).st_ctime_ns < 1_100_000_000:
        time.sleep(0.1)


def test_file_sha256_is_hashlibs_and_noted_for_that_file_only(tmp_path):
    cache = FMUCache.open(tmp_path / "cache")
    f = tmp_path / "system.ssp"
    f.write_bytes(os.urandom(3 << 20))
    with open(f, "rb") as fh:  # changed just now: hashed, not noted
        assert file_sha256(fh, cache) == _digest(f)
    assert cache.known(file_identity(os.stat(f))) is None
    _settled(f)
    with open(f, "rb") as fh:
        assert file_sha256(fh, cache) == _digest(f)
    ident = file_identity(os.stat(f))
    assert cache.known(ident) == _digest(f)
    # the index answers for this identity (a planted digest comes back: no hashing)
    rec = cache._record(ident)
    rec.write_text(json.dumps({"identity": ident, "sha256": "0" * 64}), encoding="utf-8")
    with open(f, "rb") as fh:
        assert file_sha256(fh, cache) == "0" * 64
    # the same size and mtime, other bytes: the ctime moved, so it is hashed again
    st = os.stat(f)
    with open(f, "r+b") as fh:
        fh.write(b"\0" * 16)
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))
    with open(f, "rb") as fh:
        assert file_sha256(fh, cache) == _digest(f) != "0" * 64
    # an entry for another identity is not taken
    rec2 = cache._record(file_identity(os.stat(f)))
    rec2.parent.mkdir(exist_ok=True)
    rec2.write_text(json.dumps({"identity": ident, "sha256": "1" * 64}), encoding="utf-8")
    with open(f, "rb") as fh:
        assert file_sha256(fh, cache) == _digest(f)


def test_without_a_cache_the_file_is_hashed(tmp_path, monkeypatch):
    monkeypatch.setenv("FTV_FMU_CACHE", "off")
    f = tmp_path / "x.bin"
    f.write_bytes(b"abc" * 1000)
    with open(f, "rb") as fh:
        assert file_sha256(fh) == _digest(f)
