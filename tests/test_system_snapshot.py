"""The system catalog's parse kept as JSON (``ftv.ssp.system.SNAPSHOT``, issue 30): what a
process reads from it is what tomllib parses from the same text, a snapshot of another
text (or another Python) is never used, and a process that finds it imports no tomllib."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib

import pytest

from ftv.ssp import system


@pytest.fixture
def snapshot(tmp_path, monkeypatch):
    """A private snapshot file in place of the package's (which is left alone), written
    as in a process that writes bytecode (CI may run with PYTHONDONTWRITEBYTECODE, under
    which no snapshot is written: tested on its own below)."""
    path = tmp_path / "__pycache__" / "system_toml.json"
    monkeypatch.setattr(system, "SNAPSHOT", path)
    monkeypatch.setattr(sys, "dont_write_bytecode", False)
    return path


def _parsed(path=system.SYSTEM_TOML):
    return tomllib.loads(path.read_text(encoding="utf-8"))


def test_the_snapshot_holds_what_tomllib_parses(snapshot):
    assert not snapshot.exists()
    first = system._parse(system.SYSTEM_TOML, "catalog")  # a miss: parsed, then kept
    assert snapshot.is_file()
    again = system._parse(system.SYSTEM_TOML, "catalog")  # from the snapshot
    reference = _parsed()  # the independent parse of the same text
    # equal as values and as types (JSON keeps int/float/bool/str apart)
    dump = json.dumps(reference, sort_keys=True)
    assert first == again == reference
    assert json.dumps(again, sort_keys=True) == dump
    cat = system.load_system()
    assert cat.variants.keys() == system.VARIANTS.keys()
    assert cat.connections == system.CONNECTIONS and cat.closed_loop == system.CLOSED_LOOP


def test_a_snapshot_of_another_text_is_not_used(snapshot):
    system._parse(system.SYSTEM_TOML, "catalog")
    snap = json.loads(snapshot.read_text(encoding="utf-8"))
    forged = {**snap["data"], "system": {"name": "FORGED"}}
    for key in (["0" * 64, snap["key"][1]], [snap["key"][0], "another Python"]):
        snapshot.write_text(json.dumps({"key": key, "data": forged}), encoding="utf-8")
        got = system._parse(system.SYSTEM_TOML, "catalog")
        assert got["system"]["name"] == _parsed()["system"]["name"] != "FORGED"
        # ... and the stale one was replaced by this text's
        assert json.loads(snapshot.read_text(encoding="utf-8"))["key"] == snap["key"]
    snapshot.write_text("{not json", encoding="utf-8")  # a torn file: parsed again
    assert system._parse(system.SYSTEM_TOML, "catalog") == _parsed()


def test_another_catalog_is_parsed_and_nothing_is_kept_for_it(snapshot, tmp_path):
    other = tmp_path / "system.toml"
    text = system.SYSTEM_TOML.read_text(encoding="utf-8").replace('name = "CTAT"', 'name = "X"', 1)
    other.write_text(text, encoding="utf-8")
    assert system._parse(other, str(other)) == tomllib.loads(text)
    assert not snapshot.exists()  # only the package's own catalog has one


def test_an_unwritable_folder_keeps_no_snapshot_and_still_reads(tmp_path, monkeypatch):
    if os.geteuid() == 0:
        blocked = tmp_path / "file"  # (root writes any folder: a file in the way instead)
        blocked.write_text("", encoding="utf-8")
        monkeypatch.setattr(system, "SNAPSHOT", blocked / "system_toml.json")
    else:
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        monkeypatch.setattr(system, "SNAPSHOT", ro / "__pycache__" / "system_toml.json")
    assert system._parse(system.SYSTEM_TOML, "catalog") == _parsed()
    assert not system.SNAPSHOT.exists()


def test_no_snapshot_is_written_where_python_writes_no_bytecode(snapshot, monkeypatch):
    monkeypatch.setattr(sys, "dont_write_bytecode", True)
    assert system._parse(system.SYSTEM_TOML, "catalog") == _parsed()
    assert not snapshot.exists()


def test_a_process_that_finds_the_snapshot_imports_no_tomllib(tmp_path):
    code = (
        "import sys, ftv.ssp.system as s; "
        "print(s.SNAPSHOT.is_file(), 'tomllib' in sys.modules, len(s.VARIANTS))"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    runs = [
        subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            env=env,
            cwd=tmp_path,
            timeout=120,
        )  # fmt: skip
        for _ in range(2)
    ]  # the first may write it (a fresh checkout), the second finds it
    assert all(r.returncode == 0 for r in runs), runs[-1].stderr[-2000:]
    found, imported, n = runs[-1].stdout.split()
    if found == "False":
        pytest.skip("the package folder is not writable here: no snapshot to find")
    assert imported == "False" and int(n) == len(system.VARIANTS)


def _key_of_this_text():
    return system._snapshot_key(system.SYSTEM_TOML.read_text(encoding="utf-8"))


@pytest.mark.parametrize(
    "damage",
    ["nested", "fifo", "device", "oversize", "no models", "empty data", "bad number"],
)
def test_a_damaged_snapshot_is_parsed_again_and_replaced(snapshot, damage):
    """Found by a trial: a snapshot nested past the recursion limit, a FIFO or /dev/zero in
    its place, or one with this text's key and data the checks refuse, had crashed (or
    hung) every command at import. Each is now read as no snapshot (or, for refused data,
    the text is parsed again) and the catalog is the text's own."""
    snapshot.parent.mkdir(parents=True)
    key = _key_of_this_text()
    data = _parsed()
    if damage == "nested":
        snapshot.write_text("[" * 100_000, encoding="utf-8")
    elif damage == "fifo":
        os.mkfifo(snapshot)
    elif damage == "device":
        snapshot.symlink_to("/dev/zero")
    elif damage == "oversize":
        pad = "x" * (system.SNAPSHOT_MAX_BYTES + 1)
        snapshot.write_text(json.dumps({"key": key, "data": data, "pad": pad}), encoding="utf-8")
    else:
        if damage == "no models":
            del data["models"]
        elif damage == "empty data":
            data = {}
        else:
            data["start"]["speed"] = "fast"
        snapshot.write_text(json.dumps({"key": key, "data": data}), encoding="utf-8")
    cat = system.load_system()
    assert cat.models == system.SYSTEM.models and cat.variants.keys() == system.VARIANTS.keys()
    assert cat.numbers["start.speed"] == system.SYSTEM.numbers["start.speed"]
    if damage in ("no models", "empty data", "bad number", "nested", "oversize"):
        # replaced by the text's own parse (a FIFO or a link is replaced too, by rename)
        assert json.loads(snapshot.read_text(encoding="utf-8"))["data"] == _parsed()


def test_a_catalog_without_models_is_refused_in_one_line(tmp_path):
    other = tmp_path / "system.toml"
    text = system.SYSTEM_TOML.read_text(encoding="utf-8")
    other.write_text(text.replace("[models]", "[not_models]", 1), encoding="utf-8")
    with pytest.raises(system.SystemCatalogError, match="missing or malformed entry 'models'"):
        system.load_system(other)
