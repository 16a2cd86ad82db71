"""Robustness of the master: malformed files, faulty FMUs, reproducibility.

The master is fed files from other teams and tools. These tests hold it to: never write
outside its work directory, never hang, never crash on a bad file, and always say what
is wrong (one line naming the file and the element, or the FMU, the time and what it
returned), keeping the results computed up to a failure; and the same run twice gives
byte-identical result files that record what produced them.

The faulty FMUs are built here from ``robustness_fixtures/faulty_slave.py`` (an FtvSlave
that, from ``t_fail`` on, fails, discards, hangs or returns NaN, by its ``mode``
parameter) and ``robustness_fixtures/guid_fmu.c`` (a C FMU that checks its GUID).
"""

from __future__ import annotations

import csv
import gc
import json
import math
import os
import shutil
import stat
import subprocess
import sys
import tempfile
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lxml import etree

import ftv
from ftv.master.errors import (
    AlgebraicLoopError,
    FMUStatusError,
    FMUValueError,
    MasterError,
    StepTimeoutError,
)
from ftv.master.ssd import SSDError
from ftv.master.system import CoSimSystem
from ftv.ssp.archive import SSPArchiveError, extract_ssp

ROOT = Path(__file__).resolve().parent.parent
FIX = Path(__file__).resolve().parent / "robustness_fixtures"
OWN_ERRORS = (MasterError, SSDError, SSPArchiveError)

SSD_NS = (
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"'
)
SSV_NS = (
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"'
)


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def faulty_fmu(tmp_path_factory) -> Path:
    """FtvFaulty.fmu, built from the fixture slave (see its docstring for the modes)."""
    from ftv.fmi.build import build_fmu

    return build_fmu(FIX / "faulty_slave.py", tmp_path_factory.mktemp("faulty_fmu"))


@pytest.fixture()
def workdirs(tmp_path, tmp_path_factory, monkeypatch) -> Path:
    """The master's temporary directories go here (so a test can see what is left). The
    FMUs' private copies of their code (docs/FMU_HOSTS.md) are kept elsewhere."""
    d = tmp_path / "tmp"
    d.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(d))
    stage = tmp_path_factory.getbasetemp() / "fmu-stage"
    stage.mkdir(mode=0o700, exist_ok=True)
    monkeypatch.setenv("FTV_FMU_STAGING_DIR", str(stage))
    return d


def _connector(name: str, kind: str) -> str:
    return f'<ssd:Connector name="{name}" kind="{kind}"><ssc:Real unit="1"/></ssd:Connector>'


def _ssv(name: str, params: dict) -> str:
    rows = []
    for pname, spec in params.items():
        typ, value, *unit = spec
        u = f' unit="{unit[0]}"' if unit else ""
        rows.append(
            f'<ssv:Parameter name="{pname}"><ssv:{typ} value="{value}"{u}/></ssv:Parameter>'
        )
    return (
        f'<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet {SSV_NS} version="1.0" '
        f'name="{name}">\n  <ssv:Parameters>\n    ' + "\n    ".join(rows) + "\n  </ssv:Parameters>"
        "\n</ssv:ParameterSet>\n"
    )


def write_system(
    d: Path,
    fmu: Path,
    src: dict | None = None,
    sink: dict | None = None,
    *,
    loop: bool = False,
    connect: bool = True,
) -> Path:
    """An SSP directory: components ``src`` and ``sink`` (both FtvFaulty), ``src.y ->
    sink.u`` and ``sink.y -> src.u`` (states: no algebraic loop), or with ``loop`` the
    feed-through outputs ``src.e -> sink.u``, ``sink.e -> src.u`` (an algebraic loop)."""
    (d / "resources").mkdir(parents=True, exist_ok=True)
    shutil.copy(fmu, d / "resources" / fmu.name)
    comps = []
    for name, params in (("src", src), ("sink", sink)):
        binding = ""
        if params:
            (d / "resources" / f"{name}.ssv").write_text(_ssv(name, params))
            binding = (
                "<ssd:ParameterBindings>"
                f'<ssd:ParameterBinding source="resources/{name}.ssv"/>'
                "</ssd:ParameterBindings>"
            )
        conns = "".join(_connector(n, k) for n, k in (("u", "input"), ("y", "output"),
                                                        ("e", "output")))  # fmt: skip
        comps.append(
            f'<ssd:Component name="{name}" type="application/x-fmu-sharedlibrary" '
            f'source="resources/{fmu.name}">\n'
            f"        <ssd:Connectors>{conns}</ssd:Connectors>\n        {binding}\n"
            "      </ssd:Component>"
        )
    out = "e" if loop else "y"
    connections = (
        "<ssd:Connections>\n"
        f'      <ssd:Connection startElement="src" startConnector="{out}" endElement="sink" '
        'endConnector="u"/>\n'
        f'      <ssd:Connection startElement="sink" startConnector="{out}" endElement="src" '
        'endConnector="u"/>\n'
        "    </ssd:Connections>"
        if connect
        else ""
    )
    ssd = (
        f'<?xml version="1.0" encoding="UTF-8"?>\n<ssd:SystemStructureDescription {SSD_NS} '
        'version="1.0" name="Faulty">\n  <ssd:System name="Faulty">\n    <ssd:Elements>\n'
        "      " + "\n      ".join(comps) + "\n    </ssd:Elements>\n    " + connections + "\n"
        '  </ssd:System>\n  <ssd:DefaultExperiment startTime="0" stopTime="0.2"/>\n'
        "</ssd:SystemStructureDescription>\n"
    )
    (d / "SystemStructure.ssd").write_text(ssd)
    return d


def faulty(mode: int, t_fail: float = 0.045) -> dict:
    return {"mode": ("Integer", mode), "t_fail": ("Real", t_fail, "s")}


def one_line(exc: BaseException) -> str:
    msg = str(exc)
    assert msg.strip() and "\n" not in msg, repr(msg)
    assert "Traceback" not in msg
    return msg


def read_rows(path: Path) -> list[list[str]]:
    with path.open(newline="") as fh:
        return list(csv.reader(fh))


def tree(d: Path) -> set[str]:
    return {p.relative_to(d).as_posix() for p in d.rglob("*")}


def _zip(path: Path, entries: list[tuple[str, bytes]], symlinks: dict | None = None) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in entries:
            zf.writestr(name, data)
        for name, target in (symlinks or {}).items():
            info = zipfile.ZipInfo(name)
            info.create_system = 3
            info.external_attr = (stat.S_IFLNK | 0o777) << 16
            zf.writestr(info, target)
    return path


# --------------------------------------------------------------------------- archives
ESCAPES = [
    "../escaped.txt",
    "resources/../../escaped.txt",
    "..\\escaped.txt",
    "C:/escaped.txt",
]


@pytest.mark.parametrize("bad_entry", ESCAPES + ["ABSOLUTE", "SYMLINK"])
def test_zip_slip_ssp_leaves_nothing_outside_the_work_directory(tmp_path, workdirs, bad_entry):
    """A crafted .ssp whose entry escapes (.., absolute, backslash, drive, a symbolic
    link pointing out): refused before anything is written; the work dir is removed."""
    inbox = tmp_path / "in" / "deep"
    inbox.mkdir(parents=True)
    absolute = tmp_path / "abs_escaped.txt"
    entries = [("SystemStructure.ssd", b"<x/>"), ("resources/ok.ssv", b"ok")]
    symlinks = None
    if bad_entry == "ABSOLUTE":
        entries.append((str(absolute), b"x"))
    elif bad_entry == "SYMLINK":
        symlinks = {"resources/link": str(tmp_path)}
        entries.append(("resources/link/escaped.txt", b"x"))
    else:
        entries.append((bad_entry, b"x"))
    ssp = _zip(inbox / "evil.ssp", entries, symlinks)
    before = tree(tmp_path)
    with pytest.raises(SSPArchiveError) as info:
        CoSimSystem(ssp)
    assert "evil.ssp" in one_line(info.value)
    assert tree(tmp_path) == before  # nothing new anywhere under tmp_path ...
    assert not any(workdirs.iterdir())  # ... and the master's work directory is gone
    assert not absolute.exists()


@pytest.mark.parametrize("bad_entry", ["../../../escaped.txt", "ABSOLUTE", "SYMLINK"])
def test_zip_slip_fmu_leaves_nothing_outside_the_work_directory(
    tmp_path, workdirs, faulty_fmu, bad_entry
):
    d = write_system(tmp_path / "ssp", faulty_fmu)
    absolute = tmp_path / "abs_escaped.txt"
    with zipfile.ZipFile(faulty_fmu) as zf:
        entries = [(i.filename, zf.read(i)) for i in zf.infolist()]
    symlinks = None
    if bad_entry == "ABSOLUTE":
        entries.append((str(absolute), b"x"))
    elif bad_entry == "SYMLINK":
        symlinks = {"resources/link": "/"}
    else:
        entries.append((bad_entry, b"x"))
    _zip(d / "resources" / faulty_fmu.name, entries, symlinks)
    before = tree(tmp_path)
    with pytest.raises(MasterError) as info:
        CoSimSystem(d)
    msg = one_line(info.value)
    assert "component 'src'" in msg and faulty_fmu.name in msg
    assert tree(tmp_path) == before
    assert not any(workdirs.iterdir())
    assert not absolute.exists()


def test_component_names_and_sources_cannot_reach_outside(tmp_path, workdirs, faulty_fmu):
    """A component named like a path is only a name (with '..' it is refused); a source
    outside the SSP (.., an absolute path, a URL) and a variant with a path are refused."""
    d = write_system(tmp_path / "ssp", faulty_fmu)
    ssd = d / "SystemStructure.ssd"
    text = ssd.read_text()
    ssd.write_text(text.replace('"src"', '"/tmp/x/escaped_component"'))
    before = tree(tmp_path)
    with CoSimSystem(d) as s:
        res = s.simulate(0.02, 0.01, out=tmp_path / "r.csv", progress=False)
    assert tree(tmp_path) - before == {"r.csv", "r.csv.meta.json"}
    assert "/tmp/x/escaped_component.y" in res["final"]
    ssd.write_text(text.replace('"src"', '"../../../../escaped_component"'))
    with pytest.raises(SSDError, match="a component name may not contain '.'"):
        CoSimSystem(d)
    outside = tmp_path / "outside.fmu"
    shutil.copy(faulty_fmu, outside)
    for source in ("../outside.fmu", str(outside), "file://" + str(outside),
                   "http://example.com/x.fmu"):  # fmt: skip
        ssd.write_text(
            text.replace(f'source="resources/{faulty_fmu.name}"', f'source="{source}"', 1)
        )
        with pytest.raises(SSDError, match=r"SystemStructure\.ssd:\d+: <ssd:Component name='src'>"):
            CoSimSystem(d)
    ssd.write_text(text)
    with pytest.raises(MasterError, match="a variant is the name of an .ssd"):
        CoSimSystem(d, "../ssp/SystemStructure")
    assert not any(workdirs.iterdir())


def _lie_about_size(path: Path, claimed: int) -> None:
    """Patch the central directory's uncompressed size of every entry to ``claimed``."""
    data = bytearray(path.read_bytes())
    i = 0
    while (i := data.find(b"PK\x01\x02", i)) >= 0:
        data[i + 24 : i + 28] = claimed.to_bytes(4, "little")
        i += 4
    path.write_bytes(bytes(data))


def test_zip_bombs_are_refused_with_the_limit_stated(tmp_path, workdirs):
    # headers that claim 3 GiB: refused from the headers, against the stated limit (2 GiB)
    bomb = _zip(tmp_path / "bomb.ssp", [("SystemStructure.ssd", b"<x/>"),
                                        ("resources/big.bin", b"\0" * 1000)])  # fmt: skip
    _lie_about_size(bomb, 3 * 1024**3)
    with pytest.raises(SSPArchiveError, match=r"more than the limit of 2147483648") as info:
        CoSimSystem(bomb)
    one_line(info.value)
    # honest headers, small limit: refused before writing
    big = _zip(tmp_path / "big.ssp", [("SystemStructure.ssd", b"<x/>"),
                                      ("resources/big.bin", b"\0" * 5_000_000)])  # fmt: skip
    with pytest.raises(SSPArchiveError, match="more than the limit of 1000000"):
        extract_ssp(big, tmp_path / "d1", max_bytes=1_000_000)
    # headers that understate: the data does not match them, nothing is left
    liar = _zip(tmp_path / "liar.ssp", [("SystemStructure.ssd", b"<x/>"),
                                        ("resources/big.bin", b"\0" * 5_000_000)])  # fmt: skip
    _lie_about_size(liar, 10)
    with pytest.raises(SSPArchiveError, match="cannot be unpacked") as info:
        extract_ssp(liar, tmp_path / "d2" / "dest")
    one_line(info.value)
    assert not (tmp_path / "d2").exists()  # the folders it made are gone too
    # too many entries (the default limit, 10 000)
    many = tmp_path / "many.ssp"
    with zipfile.ZipFile(many, "w") as zf:
        zf.writestr("SystemStructure.ssd", b"<x/>")
        for k in range(10_000):
            zf.writestr(f"resources/{k}", b"")
    with pytest.raises(SSPArchiveError, match="10001 entries, more than the limit of 10000"):
        CoSimSystem(many)
    # not a zip at all, a truncated one
    (tmp_path / "junk.ssp").write_bytes(b"PK\x03\x04 certainly not a zip")
    with pytest.raises(SSPArchiveError, match="not a readable ZIP"):
        CoSimSystem(tmp_path / "junk.ssp")
    assert not any(workdirs.iterdir())


def test_an_archive_unpacks_the_fmus_of_its_variant_only(ssp_default, tmp_path, monkeypatch):
    """An .ssp archive's FMUs are unpacked when a component of the variant loaded needs
    them (the default variant uses 6 of the 10); the same archive changed between its
    other files and its FMUs is refused, not loaded half old, half new."""
    from ftv.master import sources
    from ftv.ssp.archive import pack_ssp

    arc = pack_ssp(ssp_default, tmp_path / "CTAT.ssp")
    with zipfile.ZipFile(arc) as zf:
        in_archive = {n for n in zf.namelist() if n.endswith(".fmu")}
    with CoSimSystem(arc) as s:
        unpacked = {p.relative_to(s.root).as_posix() for p in s.root.rglob("*.fmu")}
        used = {s.fmu_files[c.name].relative_to(s.root).as_posix() for c in s.components}
        s.initialize()  # (and the system runs from them)
    assert unpacked == used and len(used) == 6 < len(in_archive), (unpacked, in_archive)
    with CoSimSystem(arc, "external-air") as s:  # another variant: its own FMUs
        names = {p.name for p in s.root.rglob("*.fmu")}
    assert "BleedPenaltyExternal.fmu" in names and "BleedPenaltyEngine.fmu" not in names
    unpack = sources.ArchivedFMUs.unpack

    def changed_meanwhile(self, paths):
        os.utime(arc, ns=(time.time_ns(), time.time_ns() + 10**9))
        return unpack(self, paths)

    monkeypatch.setattr(sources.ArchivedFMUs, "unpack", changed_meanwhile)
    with pytest.raises(MasterError, match="changed while it was being loaded; load it again"):
        CoSimSystem(arc)


def test_work_directory_is_removed_on_every_exit_path(tmp_path, workdirs, faulty_fmu):
    d = write_system(tmp_path / "ok", faulty_fmu)
    with CoSimSystem(d) as s:  # normal close
        s.simulate(0.02, 0.01, progress=False)
    assert not any(workdirs.iterdir())
    s = CoSimSystem(d)  # never closed: garbage collection removes it
    del s
    gc.collect()
    assert not any(workdirs.iterdir())

    def interrupt(msg):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):  # interrupted while loading
        CoSimSystem(d, log=interrupt)
    assert not any(workdirs.iterdir())
    bad = write_system(tmp_path / "bad", faulty_fmu, faulty(1))
    with CoSimSystem(bad) as s, pytest.raises(FMUStatusError):  # a failed run
        s.simulate(0.2, 0.01, progress=False)
    assert not any(workdirs.iterdir())
    # a process that exits without closing: the finalizer runs at interpreter exit
    script = f"""
import sys, tempfile
sys.path.insert(0, {str(ROOT)!r})
tempfile.tempdir = {str(workdirs)!r}
from ftv.master.system import CoSimSystem
s = CoSimSystem({str(d)!r})
s.initialize()
"""
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert not any(workdirs.iterdir())


# ----------------------------------------------------------------------- untrusted code
def test_master_names_every_fmu_before_running_any(tmp_path, faulty_fmu, monkeypatch):
    from ftv.master.adapter import FMUComponent

    events = []
    real = FMUComponent.instantiate

    def instantiate(self):
        events.append(("instantiate", self.name))
        real(self)

    monkeypatch.setattr(FMUComponent, "instantiate", instantiate)
    d = write_system(tmp_path / "ssp", faulty_fmu)
    guid = read_model_description(str(faulty_fmu)).guid
    with CoSimSystem(d, log=lambda m: events.append(("log", m))) as s:
        assert [e[0] for e in events] == ["log", "log", "instantiate", "instantiate"]
        for (_, msg), name in zip(events[:2], ("src", "sink"), strict=True):
            assert f"component {name!r}: FtvFaulty {guid}" in msg
            assert "generated by ftv" in msg and "PythonFMU" in msg
            assert "resources/FtvFaulty.fmu" in msg and "Python-backed" in msg
        assert [i["guid"] for i in s.loaded] == [guid, guid]
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Security note", 1)[1]
    assert "arbitrary" in section and "step_timeout" in section


# ---------------------------------------------------------------------- malformed input
def test_ssd_failing_the_schema_names_file_line_and_element(tmp_path, faulty_fmu):
    d = write_system(tmp_path / "ssp", faulty_fmu)
    ssd = d / "SystemStructure.ssd"
    text = ssd.read_text()
    ssd.write_text(text.replace('kind="input"', 'kind="inptu"', 1))
    with pytest.raises(SSDError) as info:
        CoSimSystem(d)
    msg = one_line(info.value)
    assert str(ssd) in msg and "SSP 1.0 schema" in msg
    assert "ssd:Connector" in msg and "'inptu'" in msg
    line = int(msg.split(str(ssd) + ":", 1)[1].split(":", 1)[0])
    assert 'kind="inptu"' in ssd.read_text().splitlines()[line - 1]
    doctype = '<?xml version="1.0"?><!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>'
    ssd.write_text(text.replace('<?xml version="1.0" encoding="UTF-8"?>', doctype))
    with pytest.raises(SSDError, match="DOCTYPE declaration"):
        CoSimSystem(d)
    ssd.write_text(text.replace('stopTime="0.2"', 'stopTime="NaN"'))
    with pytest.raises(SSDError, match=r"DefaultExperiment>: stopTime='NaN' is not finite"):
        CoSimSystem(d)


def _repack(fmu: Path, out: Path, edit) -> Path:
    with zipfile.ZipFile(fmu) as zf:
        entries = [(i.filename, zf.read(i)) for i in zf.infolist()]
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in entries:
            zf.writestr(name, edit(data) if name == "modelDescription.xml" else data)
    return out


def test_model_description_failing_fmi_validation(tmp_path, faulty_fmu):
    d = write_system(tmp_path / "ssp", faulty_fmu)
    target = d / "resources" / faulty_fmu.name
    cases = {
        b'causality="output"': (b'causality="outptu"', "does not validate"),
        b'unit="s"': (b'unit="parsec"', "does not validate"),
        b'modelIdentifier="FtvFaulty"': (b'modelIdentifier="../../lib/evil"', "C identifier"),
    }
    for old, (new, match) in cases.items():
        _repack(faulty_fmu, target, lambda data, o=old, n=new: data.replace(o, n, 1))
        with pytest.raises(MasterError) as info:
            CoSimSystem(d)
        msg = one_line(info.value)
        assert "component 'src'" in msg and f"{faulty_fmu.name}: modelDescription.xml" in msg
        assert match in msg


def test_guid_mismatch_is_reported_from_fmi2instantiate(tmp_path):
    """A C FMU that checks its GUID (as exporters do) refuses a modelDescription.xml that
    is not its own: the master names the component, the GUID and the FMU's reason."""
    import fmpy

    built_for = "{11111111-2222-3333-4444-555555555555}"
    so = tmp_path / "GuidCheck.so"
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    subprocess.run(
        [cc, "-shared", "-fPIC", "-O1", f"-I{Path(fmpy.__file__).parent / 'c-code'}",
         f'-DFMU_GUID="{built_for}"', str(FIX / "guid_fmu.c"), "-o", str(so)],
        check=True, capture_output=True, timeout=120,
    )  # fmt: skip

    def fmu(guid: str) -> Path:
        md = textwrap.dedent(f"""\
            <?xml version="1.0" encoding="UTF-8"?>
            <fmiModelDescription fmiVersion="2.0" modelName="GuidCheck" guid="{guid}"
                generationTool="a C exporter">
              <CoSimulation modelIdentifier="GuidCheck"/>
              <ModelVariables>
                <ScalarVariable name="y" valueReference="0" causality="output"
                    variability="discrete" initial="exact"><Real start="0"/></ScalarVariable>
              </ModelVariables>
              <ModelStructure><Outputs><Unknown index="1" dependencies=""/></Outputs>
              </ModelStructure>
            </fmiModelDescription>
            """)
        d = tmp_path / guid.strip("{}")[:8]
        (d / "resources").mkdir(parents=True)
        with zipfile.ZipFile(d / "resources" / "GuidCheck.fmu", "w") as zf:
            zf.writestr("modelDescription.xml", md)
            zf.write(so, "binaries/linux64/GuidCheck.so")
        (d / "SystemStructure.ssd").write_text(
            f'<?xml version="1.0" encoding="UTF-8"?>\n<ssd:SystemStructureDescription '
            f'{SSD_NS} version="1.0" name="G"><ssd:System name="G"><ssd:Elements>'
            '<ssd:Component name="c" source="resources/GuidCheck.fmu"/>'
            "</ssd:Elements></ssd:System></ssd:SystemStructureDescription>"
        )
        return d

    with CoSimSystem(fmu(built_for)) as s:  # the right GUID: it runs (the fixture works)
        res = s.simulate(0.03, 0.01, record=["c.y"], progress=False)
        assert res["final"]["c.y"] == 3.0
    wrong = "{99999999-2222-3333-4444-555555555555}"
    with pytest.raises(MasterError) as info:
        CoSimSystem(fmu(wrong))
    msg = one_line(info.value)
    assert "component 'c' (GuidCheck.fmu): fmi2Instantiate failed for GUID " + wrong in msg
    assert "GUID mismatch: this binary was built for GUID " + built_for in msg


def test_connections_to_connectors_that_do_not_exist(tmp_path, faulty_fmu):
    d = write_system(tmp_path / "ssp", faulty_fmu)
    ssd = d / "SystemStructure.ssd"
    text = ssd.read_text()
    ssd.write_text(text.replace('startConnector="y"', 'startConnector="w"', 1))
    with pytest.raises(SSDError, match=r"SystemStructure\.ssd:\d+: connection names connector "
                                       r"src\.w, which does not exist"):  # fmt: skip
        CoSimSystem(d)
    ssd.write_text(text.replace('name="e" kind="output"', 'name="z" kind="output"', 1))
    with pytest.raises(SSDError, match=r"SystemStructure\.ssd:\d+: connector src\.z has no "
                                       r"variable in FtvFaulty\.fmu"):  # fmt: skip
        CoSimSystem(d)
    ssd.write_text(text.replace('name="y" kind="output"', 'name="y" kind="input"', 1))
    with pytest.raises(SSDError, match=r"connector src\.y is input but the FMU variable is output"):
        CoSimSystem(d)


def test_cycle_without_a_state_is_iterated_and_reported_if_it_diverges(tmp_path, faulty_fmu):
    gain = {"gain": ("Real", 0.5)}
    ok = write_system(tmp_path / "ok", faulty_fmu, gain, gain, loop=True)
    with CoSimSystem(ok) as s:  # e = u/2 + y around the loop: a contraction, converges
        assert s.loops
        res = s.simulate(0.02, 0.01, record=["src.e", "sink.e"], progress=False)
        y = res["rows"][0]  # at t = 0: e = 0.5 e + 1 on both sides: e = 2
        assert y[1] == pytest.approx(2.0, rel=1e-10) and y[2] == pytest.approx(2.0, rel=1e-10)
    gain = {"gain": ("Real", 2.0)}  # e = 2 e + 1: the fixed point diverges, Newton solves
    newton = write_system(tmp_path / "newton", faulty_fmu, gain, gain, loop=True)
    with CoSimSystem(newton) as s:
        res = s.simulate(0.02, 0.01, record=["src.e", "sink.e"], progress=False)
        assert res["rows"][0][1:] == pytest.approx([-1.0, -1.0], rel=1e-10)
        assert res["loops"]["newton_solves"] >= 1
    gain = {"gain": ("Real", 1.0)}  # e = e + 1: no solution
    bad = write_system(tmp_path / "bad", faulty_fmu, gain, gain, loop=True)
    with CoSimSystem(bad) as s, pytest.raises(AlgebraicLoopError) as info:
        s.simulate(0.02, 0.01, progress=False)
    msg = one_line(info.value)
    assert str(bad / "SystemStructure.ssd") in msg
    assert "src.e -> sink.u (line" in msg and "sink.e -> src.u (line" in msg
    assert "did not converge" in msg and "at t = 0 s" in msg


@pytest.mark.parametrize(
    "params, match",
    [
        (
            {"t_fail": ("Boolean", "true")},
            r"src\.t_fail is of type Real in FtvFaulty\.fmu "
            r"but the parameter set gives a Boolean",
        ),
        ({"mode": ("Real", 1.5)}, r"src\.mode is of type Integer .* gives a Real"),
        ({"t_fail": ("Real", 1.0, "kg")}, r"cannot convert 'kg'"),
        ({"t_fail": ("Real", 1.0, "furlong")}, r"unknown unit 'furlong'"),
        ({"mode": ("Integer", 9)}, r"src\.mode = 9: outside the range \[0, 6\]"),
        ({"t_fail": ("Real", "INF")}, r"'INF' is not a finite Real"),
        ({"mode": ("Integer", "2.5")}, r"'2\.5' is not a valid"),
        ({"bogus": ("Real", 1.0)}, r"component 'src' has no variable 'bogus'"),
        ({"y": ("Real", 1.0)}, r"src\.y is an output of FtvFaulty\.fmu"),
    ],
)
def test_parameters_of_the_wrong_type_unit_or_range(tmp_path, faulty_fmu, params, match):
    d = write_system(tmp_path / "ssp", faulty_fmu, params)
    with pytest.raises(OWN_ERRORS) as info:
        with CoSimSystem(d) as s:
            s.initialize()
    msg = one_line(info.value)
    assert str(d / "resources" / "src.ssv") + ":" in msg  # file and line
    assert __import__("re").search(match, msg), msg


def test_overrides_of_the_wrong_type_unit_or_range(tmp_path, faulty_fmu):
    d = write_system(tmp_path / "ssp", faulty_fmu)
    for key, value, match in [
        ("src.t_fail", "3 kg", r"'3 kg': kg is a unit of kg, not of s: write e.g. '2 s'"),
        ("src.t_fail", "nan", "cannot read 'nan' as a quantity"),
        ("src.t_fail", float("inf"), "not a finite number"),
        ("src.t_fail", True, "a Boolean is not a Real"),
        ("src.mode", "two", "invalid literal"),
        ("src.mode", 7, r"outside the range \[0, 6\]"),
        ("src.nothing", 1.0, "no variable 'nothing'"),
        ("nowhere.mode", 1, "no component 'nowhere'"),
    ]:
        with pytest.raises(MasterError) as info:
            with CoSimSystem(d, parameters={key: value}) as s:
                s.initialize()
        msg = one_line(info.value)
        assert key.split(".")[0] in msg and __import__("re").search(match, msg), msg


def test_cli_errors_are_one_line_with_a_nonzero_exit(tmp_path, faulty_fmu, capsys):
    from ftv.cli import main

    d = write_system(tmp_path / "ssp", faulty_fmu, faulty(1))
    ssd = d / "SystemStructure.ssd"
    text = ssd.read_text()
    out = tmp_path / "r.csv"
    cases = [
        text.replace('kind="input"', 'kind="sideways"', 1),  # schema
        text.replace('startConnector="y"', 'startConnector="w"', 1),  # no such connector
        text,  # a faulty FMU (mode 1: fmi2Error at t = 0.05 s)
    ]
    for new in cases:
        ssd.write_text(new)
        rc = main(["simulate", str(d), "--stop-time", "0.1", "--out", str(out), "--json"])
        err = capsys.readouterr().err
        assert rc != 0
        lines = [x for x in err.splitlines() if x.strip()]
        assert len([x for x in lines if x.startswith("ftv: error: ")]) == 1, err
        assert all(x.startswith("ftv: ") for x in lines), err  # (and the loaded FMUs)
        assert "Traceback" not in err


# ------------------------------------------------------------------------ faulty FMUs
def _run_faulty(tmp_path, fmu, mode, **kw):
    d = write_system(tmp_path / "ssp", fmu, faulty(mode))
    out = tmp_path / "out" / "results.csv"
    t0 = time.perf_counter()
    with CoSimSystem(d, **kw) as s, pytest.raises(MasterError) as info:
        s.simulate(0.2, 0.01, out=out, progress=False)
    return one_line(info.value), out, time.perf_counter() - t0


def _check_kept(out: Path, last_t: float) -> None:
    """The partial file holds every row up to last_t, exactly as computed; no final file."""
    partial = out.with_name(out.name + ".partial")
    assert not out.exists() and partial.is_file()
    assert out.with_name(out.name + ".error.txt").is_file()
    rows = read_rows(partial)
    assert rows[0][:2] == ["time [s]", "src.y [1]"]
    times = [float(r[0]) for r in rows[1:]]
    assert times == [k * 0.01 for k in range(len(times))] and times[-1] == pytest.approx(last_t)
    meta = json.loads(out.with_name(out.name + ".partial.meta.json").read_text())
    assert meta["complete"] is False and meta["rows"] == len(times) and meta["error"]


def test_fmu_returning_fmi2error(tmp_path, faulty_fmu):
    msg, out, _ = _run_faulty(tmp_path, faulty_fmu, 1)
    assert msg.startswith(
        "component 'src' (FtvFaulty.fmu) returned fmi2Error from fmi2DoStep at t = 0.05 s "
        "(h = 0.01 s): RuntimeError: mode 1: the step from t=0.05 s fails on purpose"
    ), msg  # the FMU's own "FtvFaulty instance 'src', fmi2DoStep at t=0.05 s: " is not repeated
    assert "results up to t = 0.05 s kept in" in msg and "results.csv.partial" in msg
    _check_kept(out, 0.05)


def test_an_fmu_message_keeps_what_the_masters_line_does_not_already_say():
    """The master drops an ftv FMU's own prefix only where it repeats the master's line
    (the same instance, function and time); another instance's, function's or time's
    prefix, and a message of another tool's FMU, are kept whole."""
    from ftv.master.errors import _own_words

    msg = "Lag instance 'a', fmi2DoStep at t=0.05 s: RuntimeError: boom"
    assert _own_words(msg, "a", "fmi2DoStep", 0.05) == "RuntimeError: boom"
    for name, fn, t in (("b", "fmi2DoStep", 0.05), ("a", "fmi2GetReal", 0.05),
                        ("a", "fmi2DoStep", 0.06), ("a", "fmi2DoStep", None)):  # fmt: skip
        assert _own_words(msg, name, fn, t) == msg
    assert _own_words("[ERROR] step failed", "a", "fmi2DoStep", 0.05) == "[ERROR] step failed"


def test_fmu_returning_fmi2discard(tmp_path, faulty_fmu):
    msg, out, _ = _run_faulty(tmp_path, faulty_fmu, 2)
    assert msg.startswith(
        "component 'src' (FtvFaulty.fmu) returned fmi2Discard from fmi2DoStep at t = 0.05 s"
    ), msg
    assert "did not complete the step" in msg
    _check_kept(out, 0.05)


def test_fmu_returning_nan(tmp_path, faulty_fmu):
    msg, out, _ = _run_faulty(tmp_path, faulty_fmu, 5)
    assert msg.startswith(
        "component 'src' (FtvFaulty.fmu) returned y = nan from fmi2GetReal at t = 0.05 s"
    ), msg
    _check_kept(out, 0.04)
    # a NaN in a recorded output that no connection carries is caught as well
    d = write_system(tmp_path / "lone", faulty_fmu, faulty(5), connect=False)
    with CoSimSystem(d) as s, pytest.raises(FMUValueError, match=r"'src'.* y = nan .*t = 0\.05"):
        s.simulate(0.2, 0.01, record=["src.y", "sink.y"], progress=False)


def test_fmu_hanging_in_python_is_stopped_by_the_step_timeout(tmp_path, faulty_fmu):
    msg, out, wall = _run_faulty(tmp_path, faulty_fmu, 3, step_timeout=0.5)
    assert msg.startswith(
        "component 'src' (FtvFaulty.fmu) did not return from fmi2DoStep at t = 0.05 s within "
        "the step timeout of 0.5 s, in faulty_slave.py:"
    ), msg
    assert "(step)" in msg and "interrupted" in msg
    assert wall < 10.0
    _check_kept(out, 0.05)
    with pytest.raises(StepTimeoutError):  # also through simulate(step_timeout=...)
        d = write_system(tmp_path / "again", faulty_fmu, faulty(3))
        with CoSimSystem(d) as s:
            s.simulate(0.2, 0.01, progress=False, step_timeout=0.3)


@pytest.mark.parametrize("mode, what", [(4, "native sleep"), (6, "swallows the exception")])
def test_fmu_hanging_beyond_interruption_is_given_up(tmp_path, faulty_fmu, mode, what):
    """An FMU blocked in native code, or one that ignores the interruption, cannot be
    freed: the master gives the call up, keeps the results and raises StepTimeoutError
    in the user's script, which goes on and ends normally (exit 0, nothing on stderr
    but the master's log line) although the call is still running in the process."""
    d = write_system(tmp_path / "ssp", faulty_fmu, faulty(mode))
    out = tmp_path / "out" / "results.csv"
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    script = f"""
import sys
sys.path.insert(0, {str(ROOT)!r})
from ftv.master.errors import MasterError, StepTimeoutError
from ftv.master.system import CoSimSystem
with CoSimSystem({str(d)!r}, step_timeout=0.3) as s:
    try:
        s.simulate(0.2, 0.01, out={str(out)!r}, progress=False)
    except StepTimeoutError as exc:
        print("ERROR", exc)
    try:
        s.step(0.01)
    except StepTimeoutError as exc:
        print("AGAIN", exc)
    try:
        s.get("src.y")
    except MasterError as exc:  # get() names what it read, around the refusal
        print("GET", exc)
print("script ends")
"""
    env = dict(os.environ, TMPDIR=str(tmpdir), FTV_FMU_CACHE=str(tmp_path / "cache"))
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120, env=env)  # fmt: skip
    assert run.returncode == 0, (what, run.stdout, run.stderr)
    assert time.perf_counter() - t0 < 60
    lines = run.stdout.splitlines()
    assert lines[-1] == "script ends", run.stdout
    err = [x for x in lines if x.startswith("ERROR ")]
    assert len(err) == 1, run.stdout
    assert "component 'src' (FtvFaulty.fmu) did not return from fmi2DoStep at t = 0.05 s" in err[0]
    assert "faulty_slave.py:" in err[0] and "did not free it" in err[0]
    assert "results up to t = 0.05 s kept in" in err[0]
    # every later call of the system is refused, naming the call that was given up
    for tag in ("AGAIN ", "GET "):
        again = [x for x in lines if x.startswith(tag)]
        assert len(again) == 1 and "did not return from fmi2DoStep" in again[0], run.stdout
    assert "Traceback" not in run.stderr and "Fatal" not in run.stderr, run.stderr
    _check_kept(out, 0.05)
    assert not any(p.name.startswith("ftv_master_") for p in tmpdir.iterdir())


def test_a_failed_fmu_is_marked_and_the_error_says_what_and_when(tmp_path, faulty_fmu):
    d = write_system(tmp_path / "ssp", faulty_fmu, faulty(1))
    with CoSimSystem(d) as s:
        with pytest.raises(FMUStatusError) as info:
            s.simulate(0.2, 0.01, progress=False)
        assert info.value.component == "src" and info.value.status == 3
        assert info.value.time == pytest.approx(0.05)
        assert s.components[s.index["src"]].failed == 3
    # closing freed the failed instance without fmi2Terminate (FMI: only fmi2FreeInstance)


# -------------------------------------------------------------------- reproducibility
def test_same_run_twice_is_bit_identical_and_records_what_produced_it(
    ssp_default, tmp_path, monkeypatch
):
    """Two runs of an .ssp archive (each unpacked to its own random work directory), and
    a third from the command line: byte-identical CSV and provenance."""
    from ftv.ssp.archive import pack_ssp

    ssp = pack_ssp(ssp_default, tmp_path / "CTAT.ssp")
    args = dict(parameters={"controls.throttle_L_cmd": "0.7"})
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}" / "results.csv"
        with CoSimSystem(ssp, "external-air", **args) as s:
            res = s.simulate(0.3, 0.01, out=out, progress=False)
        assert res["csv"] == str(out) and res["meta"] == str(out) + ".meta.json"
        outs.append(out)
    a, b = outs
    assert a.read_bytes() == b.read_bytes()
    meta_a, meta_b = (Path(str(p) + ".meta.json") for p in outs)
    assert meta_a.read_bytes() == meta_b.read_bytes()
    # CSV readers read the file as it is
    rows = read_rows(a)
    assert rows[0][0] == "time [s]" and len(rows) == 32
    named = np.genfromtxt(a, delimiter=",", names=True)
    assert named.shape == (31,) and len(named.dtype.names) == len(rows[0])
    values = np.genfromtxt(a, delimiter=",", skip_header=1)
    assert values.shape == (31, len(rows[0])) and np.all(np.isfinite(values))
    assert values.tolist() == res["rows"]
    # the provenance: versions, every FMU's GUID, the parameter values applied
    meta = json.loads(meta_a.read_text())
    assert meta["ftv_version"] == ftv.__version__ and meta["complete"] is True
    assert meta["variant"] == "external-air" and meta["step_s"] == 0.01
    assert meta["algorithm"] == "gauss-seidel" and meta["rows"] == 31
    assert meta["columns"] == rows[0]
    assert meta["ssp"] == str(ssp) and len(meta["ssp_sha256"]) == 64
    assert {i["component"] for i in meta["fmus"]} == set(s.index)
    import hashlib
    import zipfile

    for info in meta["fmus"]:
        md = read_model_description(str(ssp_default / info["source"]))
        assert info["guid"] == md.guid and info["generation_tool"] == md.generationTool
        assert info["file"] == f"{ssp}:{info['source']}"
        # the digest of the FMU as the archive holds it (taken when the record asked)
        with zipfile.ZipFile(ssp) as z:
            assert info["sha256"] == hashlib.sha256(z.read(info["source"])).hexdigest()
    # without the FMU cache the master's own unpacked copies are gone once the system is
    # closed: a record asked for then is refused, naming the fix (never a record without
    # the digests); from the cache every digest is known at load (the cache's key, the
    # SHA-256 of the FMU file), so the record after close is the one taken before it
    s = CoSimSystem(ssp, "external-air")
    before = s.provenance()["fmus"]
    s.close()
    assert s.provenance()["fmus"] == before
    assert [i["sha256"] for i in before] == [i["sha256"] for i in meta["fmus"]]
    monkeypatch.setenv("FTV_FMU_CACHE", "off")
    s = CoSimSystem(ssp, "external-air")
    s.close()
    with pytest.raises(MasterError, match="take the provenance before close"):
        s.provenance()
    assert meta["parameters"]["controls.throttle_L_cmd"] == 0.7
    assert meta["overrides"] == {"controls.throttle_L_cmd": "0.7"}
    assert isinstance(meta["parameters"]["airframe.m"], float)
    # and another process (the command line) writes the same bytes
    out = tmp_path / "cli" / "results.csv"
    cmd = [sys.executable, "-m", "ftv.cli", "simulate", str(ssp), "--variant",
           "external-air", "--set", "controls.throttle_L_cmd=0.7", "--stop-time", "0.3",
           "--step", "0.01", "--out", str(out), "--json"]  # fmt: skip
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    assert out.read_bytes() == a.read_bytes()
    cli_meta = json.loads(Path(str(out) + ".meta.json").read_text())
    for key in ("fmus", "parameters", "columns", "rows", "ftv_version", "step_s", "ssp_sha256"):
        assert cli_meta[key] == meta[key], key


# ------------------------------------------------------------------ property-based
_SPECIAL = ["", "0", "-1", "1e308", "-1e308", "1e-320", "NaN", "INF", "-0", "true", "maybe",
            "../../../escaped", "/etc/passwd", "resources/../../x.fmu", "http://example.com/x",
            "x" * 300, "output", "input", "parameter", "inout", "Real", "Integer", "src", "sink",
            "u", "y", "e", "m", "kg", "s", "deg", "résumé", "中"]  # fmt: skip
_TAGS = ["Component", "Connector", "Connection", "Real", "Integer", "Boolean", "Parameter",
         "ParameterBinding", "X"]  # fmt: skip
_XML_TEXT = st.text(
    alphabet=st.characters(codec="utf-8", exclude_categories=("Cs", "Cc")), max_size=12
)
_VALUES = st.one_of(
    st.sampled_from(_SPECIAL),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(2**40), 2**40).map(str),
    _XML_TEXT,
)


_OPS = ["attr"] * 8 + ["attr_del"] * 2 + ["attr_add", "drop", "drop", "dup", "dup", "rename",
                                           "move", "cut", "byte", "byte"]  # fmt: skip


def _tokens(files: dict[str, bytes]) -> list[str]:
    """Every attribute value of the files: mutations that stay plausible get past the
    schema to the deeper checks (a source naming another FMU, a connector of another)."""
    out = set()
    for data in files.values():
        for el in etree.fromstring(data).iter():
            if isinstance(el.tag, str):
                out.update(el.attrib.values())
    return sorted(out)


@st.composite
def _mutation(draw, files: dict[str, bytes], tokens: list[str]):
    """One file of the SSP, mutated 1-3 times: an attribute set to an odd or a plausible
    value, removed or added, an element dropped, duplicated, renamed or moved, or the
    bytes cut or corrupted. None: the files as they are (the overrides alone)."""
    if draw(st.integers(0, 5)) == 0:
        return None
    values = st.one_of(_VALUES, st.sampled_from(tokens), st.sampled_from(tokens))
    name = draw(st.sampled_from(sorted(files)))
    data = files[name]
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(_OPS))
        try:
            root = etree.fromstring(data)
        except etree.XMLSyntaxError:
            root = None
        if op in ("cut", "byte") or root is None:
            pos = draw(st.integers(0, max(len(data) - 1, 0)))
            if op == "cut":
                data = data[:pos]
            else:
                data = data[:pos] + bytes([draw(st.integers(0, 255))]) + data[pos + 1 :]
            continue
        elements = [el for el in root.iter() if isinstance(el.tag, str)]
        el = elements[draw(st.integers(0, len(elements) - 1))]
        parent = el.getparent()
        try:
            if op == "drop" and parent is not None:
                parent.remove(el)
            elif op == "dup" and parent is not None:
                parent.insert(parent.index(el), etree.fromstring(etree.tostring(el)))
            elif op == "rename":
                local = draw(st.sampled_from(_TAGS))
                el.tag = f"{{{etree.QName(el).namespace}}}{local}"
            elif op == "move" and parent is not None:
                other = elements[draw(st.integers(0, len(elements) - 1))]
                if other is not el and el not in other.iterancestors() and other is not root:
                    parent.remove(el)
                    other.append(el)
            elif op == "attr" and el.attrib:
                key = draw(st.sampled_from(sorted(el.attrib)))
                el.set(key, draw(values))
            elif op == "attr_del" and el.attrib:
                del el.attrib[draw(st.sampled_from(sorted(el.attrib)))]
            elif op == "attr_add":
                el.set(draw(st.sampled_from(["unit", "kind", "name", "source", "value",
                                             "type", "sourceBase", "prefix"])),
                       draw(values))  # fmt: skip
        except ValueError:  # lxml refuses a value that XML cannot hold: keep the file
            pass
        data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
    return name, data


_OVERRIDE_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**70), 2**70),
    st.booleans(),
    st.sampled_from(
        ["50 kg", "3 m/s", "nan m/s", "1e999", "", "abc", "true", "2", "-1", "0.5", "1 furlong"]
    ),  # fmt: skip
    _XML_TEXT,
)


def _property_run(base: Path, mutation, overrides, scratch: Path) -> None:
    d = Path(tempfile.mkdtemp(dir=scratch))
    try:
        shutil.copytree(base, d, dirs_exist_ok=True)
        if mutation is not None:
            name, data = mutation
            (d / name).write_bytes(data)
        try:
            with CoSimSystem(d, parameters=overrides, step_timeout=60) as s:
                s.simulate(0.03, 0.01, progress=False)
        except OWN_ERRORS as exc:  # the master stopped with one of its own messages
            one_line(exc)
    finally:
        shutil.rmtree(d)


def _files(base: Path) -> dict[str, bytes]:
    out = {"SystemStructure.ssd": (base / "SystemStructure.ssd").read_bytes()}
    for p in sorted((base / "resources").glob("*.ssv")):
        out[p.relative_to(base).as_posix()] = p.read_bytes()
    return out


_PROPERTY = settings(
    max_examples=200,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.function_scoped_fixture,
        HealthCheck.data_too_large,
    ],  # fmt: skip
)


def test_mutated_small_system_runs_or_stops_with_an_own_error(tmp_path, faulty_fmu, workdirs):
    """Mutated .ssd/.ssv files and parameter overrides of a two-FMU system: the master
    runs, or stops with one of its own one-line errors; never another exception, a hang
    (step timeout) or a crash. No work directory is left behind."""
    base = write_system(tmp_path / "base", faulty_fmu, faulty(0, 1.0), {"gain": ("Real", 0.5)})
    files = _files(base)
    keys = ["src.mode", "src.t_fail", "src.gain", "sink.y0", "sink.u", "src.y", "x.y", "src"]
    scratch = tmp_path / "scratch"
    scratch.mkdir()

    @_PROPERTY
    @given(
        mutation=_mutation(files, _tokens(files)),
        overrides=st.dictionaries(st.sampled_from(keys), _OVERRIDE_VALUES, max_size=2),
    )
    def prop(mutation, overrides):
        _property_run(base, mutation, overrides, scratch)

    prop()
    assert not any(workdirs.iterdir())


def test_mutated_ctat_system_runs_or_stops_with_an_own_error(ssp_default, tmp_path, workdirs):
    """The same property on the real CTAT system (fewer examples: it loads six FMUs)."""
    base = tmp_path / "base"
    shutil.copytree(ssp_default, base)
    files = _files(base)
    keys = ["airframe.m", "airframe.u_0", "engine.tau_spool", "controls.throttle_L_cmd",
            "nozzle.XT", "engine.start_steady", "controls.schedule",
            "coflow_map.r_dead"]  # fmt: skip
    scratch = tmp_path / "scratch"
    scratch.mkdir()

    @settings(_PROPERTY, max_examples=40)
    @given(
        mutation=_mutation(files, _tokens(files)),
        overrides=st.dictionaries(st.sampled_from(keys), _OVERRIDE_VALUES, max_size=2),
    )
    def prop(mutation, overrides):
        _property_run(base, mutation, overrides, scratch)

    prop()
    assert not any(workdirs.iterdir())


def test_results_keep_nan_out_and_numbers_exact(tmp_path, faulty_fmu):
    """The CSV's numbers are repr floats: they read back bit for bit."""
    d = write_system(tmp_path / "ssp", faulty_fmu, {"y0": ("Real", 1 / 3)})
    out = tmp_path / "r.csv"
    with CoSimSystem(d) as s:
        res = s.simulate(0.05, 0.01, out=out, record=["src.y", "sink.e"], progress=False)
    back = [[float(x) for x in r] for r in read_rows(out)[1:]]
    assert back == res["rows"]
    assert all(math.isfinite(v) for r in back for v in r)
