"""The user's cache of parsed TOML texts (ftv.master.parsed_toml, issue 30) as hostile
input. References, not the cache's code: ``tomllib.loads`` of each file's text and
``load_vehicle`` without the cache. A changed, cut or forged entry (one that would run
code, one holding other data) must leave the numbers the files' own and run nothing;
``FTV_FMU_CACHE=off`` keeps nothing."""

from __future__ import annotations

import os
import tomllib

import pytest
from master_cases.cache_damage import damage
from test_description_cache import _RunsCode  # (a forged entry that would run code)

from ftv.core import vehicle as vmod
from ftv.core.vehicle import CTAT_DIR, SYSTEM_FILE, load_vehicle
from ftv.master import fmu_cache
from ftv.master.parsed_toml import open_parsed_toml


class _Forgets(dict):
    def __setitem__(self, key, value):
        pass


@pytest.fixture
def cache(tmp_path, monkeypatch):
    root = tmp_path / "fmus"
    monkeypatch.setenv("FTV_FMU_CACHE", str(root))
    monkeypatch.setattr(vmod, "_LOADED", _Forgets())  # (no per-process result kept)
    fmu_cache._WARNED.clear()
    return root


def _texts() -> dict[str, str]:
    return {
        p.name: p.read_text(encoding="utf-8")
        for p in sorted(CTAT_DIR.glob("*.toml"))
        if p.name != SYSTEM_FILE
    }


def _parses(monkeypatch) -> list:
    seen = []
    real = tomllib.loads
    monkeypatch.setattr(tomllib, "loads", lambda t, **k: seen.append(t) or real(t, **k))
    return seen


def _values(v) -> dict:
    return {k: (p.value, p.unit, p.source, p.file, p.line) for k, p in v.params.items()}


def test_kept_parse_is_the_files_own(cache, monkeypatch):
    want = _values(load_vehicle())  # no cache: parsed
    parsed = open_parsed_toml()
    assert parsed is not None
    seen = _parses(monkeypatch)
    first = load_vehicle(parsed=parsed)
    assert len(seen) == len(_texts())  # parsed, and kept
    again = load_vehicle(parsed=open_parsed_toml())
    assert len(seen) == len(_texts())  # nothing parsed again
    assert _values(first) == want and _values(again) == want
    for name, text in _texts().items():  # each kept entry is tomllib's parse of the text
        assert parsed.get(text) == tomllib.loads(text), name
    folder = parsed.entries.folder
    assert (os.stat(folder).st_mode & 0o777) == 0o700


@pytest.mark.parametrize("change", ["byte", "cut", "code", "list"])
def test_changed_or_forged_entry_not_used(cache, tmp_path, monkeypatch, change):
    want = _values(load_vehicle())
    parsed = open_parsed_toml()
    load_vehicle(parsed=parsed)  # kept
    text = _texts()["engine.toml"]
    key = parsed._key(text)
    entry = parsed.entries.folder / key
    assert entry.is_file() and (entry.stat().st_mode & 0o777) == 0o400
    sentinel = tmp_path / "ran"
    if change in ("byte", "cut"):
        damage(entry, change)
    else:
        forged = {"code": _RunsCode(sentinel), "list": [1, 2, 3]}.get(change)
        parsed.entries.discard(key)
        parsed.entries.put(key, forged)
    seen = _parses(monkeypatch)
    got = load_vehicle(parsed=open_parsed_toml())
    assert not sentinel.exists()  # nothing of the entry was called
    assert text in seen  # parsed from the file again
    assert _values(got) == want
    assert parsed.get(text) == tomllib.loads(text)  # and kept again, as parsed


def test_off_keeps_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("FTV_FMU_CACHE", "off")
    assert open_parsed_toml() is None
    assert load_vehicle(parsed=None).params  # the plain parse
