"""The SSP of the CTAT: written from FMUs, valid SSP 1.0, consistent, packed safely, and
loadable by another engine (libcosim).

The FMUs are the real components (built once per session, tests/conftest.py); the
checks compare the written files with things that do not come
from the writer: the SSP 1.0 XSDs, the connection list in docs/CONNECTORS.md, the FMUs'
modelDescription.xml (read with fmpy), the vehicle data with hand-converted units, and
what libcosim computes when it runs the archive.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import stat
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from lxml import etree

from ftv.core.vehicle import load_vehicle
from ftv.ssp import (
    CONNECTIONS,
    VARIANTS,
    SSPArchiveError,
    SSPValidationError,
    SSPWriteError,
    SSPWriteWarning,
    extract_ssp,
    pack_ssp,
    validate_ssd,
    validate_ssv,
    write_ssp_directory,
)
from ftv.units import BASE_UNITS, UNITS
from tests.ssp_fixtures.build import AIRFRAME, build_fmu

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).resolve().parent / "ssp_fixtures"
SCHEMA_DIR = Path(fmpy.__file__).parent / "ssp" / "schema"
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
CONTROLS = {
    "throttle_L": 0.61,
    "throttle_R_cmd": {"value": 0.62, "source": "trim: 288 km/h cruise"},
    "ms_pitch_L": np.float64(0.11),  # a trim result may hold numpy numbers
    "ms_pitch_R": 0.12,
    "ms_yaw": -0.05,
}
INITIAL_STATE = {"u": "288 km/h", "theta_0": "2 deg", "h_0": 500.0}


@pytest.fixture(scope="module")
def fmu_dir(built_fmus) -> Path:
    return built_fmus


@pytest.fixture(scope="module")
def ssp_dir(fmu_dir, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ssp")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SSPWriteWarning)  # no engine.toml yet is fine
        write_ssp_directory(fmu_dir, out, controls=CONTROLS, initial_state=INITIAL_STATE)
    return out


@pytest.fixture(scope="module")
def archive(ssp_dir, tmp_path_factory) -> Path:
    return pack_ssp(ssp_dir, tmp_path_factory.mktemp("archive") / "CTAT.ssp")


def _schema(name: str) -> etree.XMLSchema:
    return etree.XMLSchema(etree.parse(str(SCHEMA_DIR / name)))


def _ssv_values(path: Path) -> dict[str, tuple[float, str | None, str]]:
    root = etree.parse(str(path)).getroot()
    out = {}
    for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS):
        typed = p[0]
        prov = p.find("ssv:Annotations/ssc:Annotation", NS)
        out[p.get("name")] = (typed.get("value"), typed.get("unit"), prov[0].get("source"))
    return out


def _dimension(unit: str | None) -> dict[str, int]:
    return BASE_UNITS[UNITS[unit or "1"][0]]


# ------------------------------------------------------------------- the files


def test_layout_variants_at_the_root(ssp_dir):
    """SSP 1.0 section 3: variants are further .ssd files at the archive root."""
    ssds = sorted(p.name for p in ssp_dir.glob("*.ssd"))
    assert ssds == sorted(v.file for v in VARIANTS.values())
    assert "SystemStructure.ssd" in ssds
    names = [etree.parse(str(ssp_dir / f)).getroot().get("name") for f in ssds]
    assert len(set(names)) == len(names), "root .ssd names must be unique (SSP 1.0 section 3)"
    for variant in VARIANTS.values():  # one set per component and variant
        for ssv in ("airframe", "nozzle", "engine", "controls"):
            assert (ssp_dir / "resources" / f"{variant.ssd_name}_{ssv}.ssv").is_file()


def test_written_files_validate_against_the_ssp_schemas(ssp_dir):
    ssd_schema = _schema("SystemStructureDescription.xsd")
    ssv_schema = _schema("SystemStructureParameterValues.xsd")
    for path in ssp_dir.glob("*.ssd"):
        doc = etree.parse(str(path))
        assert ssd_schema.validate(doc), (path, ssd_schema.error_log)
        validate_ssd(path)
    for path in (ssp_dir / "resources").glob("*.ssv"):
        doc = etree.parse(str(path))
        assert ssv_schema.validate(doc), (path, ssv_schema.error_log)
        validate_ssv(path)


def test_variants_swap_exactly_one_fmu_each(ssp_dir):
    def sources(file):
        root = etree.parse(str(ssp_dir / file)).getroot()
        return {c.get("name"): c.get("source") for c in root.iterfind(".//ssd:Component", NS)}

    default = sources("SystemStructure.ssd")
    assert default["coflow_map"] == "resources/CoflowMapQuadratic.fmu"
    assert default["bleed_penalty"] == "resources/BleedPenaltyEngine.fmu"
    for file, changed in {
        "tabulated-map.ssd": {"coflow_map": "resources/CoflowMapTabulated.fmu"},
        "external-air.ssd": {"bleed_penalty": "resources/BleedPenaltyExternal.fmu"},
        "tabulated-map-external-air.ssd": {
            "coflow_map": "resources/CoflowMapTabulated.fmu",
            "bleed_penalty": "resources/BleedPenaltyExternal.fmu",
        },
        "net-thrust.ssd": {"nozzle": "resources/FTVNozzleNet.fmu"},
    }.items():
        assert sources(file) == {**default, **changed}
        for src in changed.values():
            assert (ssp_dir / src).is_file()


def _doc_connections() -> set[tuple[str, str, str, str]]:
    """The connection list of docs/CONNECTORS.md, braces expanded."""
    text = (ROOT / "docs" / "CONNECTORS.md").read_text(encoding="utf-8")
    section = text.split("## connections", 1)[1].split("\n## ", 1)[0]

    def expand(name: str) -> list[str]:
        m = re.search(r"\{([^}]*)\}", name)
        if not m:
            return [name]
        return [
            x
            for alt in m.group(1).split(",")
            for x in expand(name[: m.start()] + alt.strip() + name[m.end() :])
        ]

    def split_top(s: str) -> list[str]:
        return [x.strip() for x in re.split(r",(?![^{]*\})", s) if x.strip()]

    out = set()
    for line in section.splitlines():
        if not line.startswith("- "):
            continue
        for stmt in line[2:].split(";"):
            left, right = (x.strip() for x in stmt.split("->"))
            src, first = left.split(".", 1)
            names = [n for part in split_top(first) for n in expand(part)]
            if "." in right:
                dst, dnames = right.split(".", 1)
                targets = [(dst, n) for part in split_top(dnames) for n in expand(part)]
                assert len(targets) == len(names)
                out |= {(src, a, d, b) for a, (d, b) in zip(names, targets, strict=True)}
            else:
                out |= {(src, n, dst, n) for dst in split_top(right) for n in names}
    return out


def test_connections_are_those_of_docs_connectors_md(ssp_dir):
    doc = _doc_connections()
    assert len(doc) == 42  # 36 + bleed fractions, ram drags, alpha and beta to the nozzle
    assert set(CONNECTIONS) == doc
    for variant in VARIANTS.values():
        root = etree.parse(str(ssp_dir / variant.file)).getroot()
        written = {
            (
                c.get("startElement"),
                c.get("startConnector"),
                c.get("endElement"),
                c.get("endConnector"),
            )
            for c in root.iterfind(".//ssd:Connection", NS)
        }
        assert written == doc


def test_every_connection_joins_an_output_to_an_input_of_the_same_dimension(ssp_dir):
    root = etree.parse(str(ssp_dir / "SystemStructure.ssd")).getroot()
    conn = {}
    for comp in root.iterfind(".//ssd:Component", NS):
        for c in comp.iterfind("ssd:Connectors/ssd:Connector", NS):
            conn[comp.get("name"), c.get("name")] = (c.get("kind"), c[0].get("unit"))
    driven = {}
    for c in root.iterfind(".//ssd:Connection", NS):
        s = conn[c.get("startElement"), c.get("startConnector")]
        e = conn[c.get("endElement"), c.get("endConnector")]
        assert (s[0], e[0]) == ("output", "input")
        assert _dimension(s[1]) == _dimension(e[1]), (c.attrib, s, e)
        key = (c.get("endElement"), c.get("endConnector"))
        driven[key] = driven.get(key, 0) + 1
    inputs = {k for k, (kind, _) in conn.items() if kind == "input"}
    # docs/CONNECTORS.md: every input of the six components has exactly one source
    assert driven == {k: 1 for k in inputs}


def test_connectors_and_units_are_those_of_the_fmus(ssp_dir, fmu_dir):
    root = etree.parse(str(ssp_dir / "SystemStructure.ssd")).getroot()
    units = {u.get("name"): u[0] for u in root.iterfind("ssd:Units/ssc:Unit", NS)}
    for comp in root.iterfind(".//ssd:Component", NS):
        md = fmpy.read_model_description(str(fmu_dir / Path(comp.get("source")).name))
        expected = {
            v.name: (v.causality, v.type, v.unit)
            for v in md.modelVariables
            if v.causality in ("input", "output", "parameter", "calculatedParameter")
            and not (v.causality == "parameter" and v.type == "String")  # off the main path
            and not (v.type == "Enumeration" and v.causality == "parameter")  # no connector
        }
        written = {
            c.get("name"): (c.get("kind"), etree.QName(c[0]).localname, c[0].get("unit"))
            for c in comp.iterfind("ssd:Connectors/ssd:Connector", NS)
        }
        assert written == expected
        for _, _, unit in written.values():
            if unit is not None:  # BaseUnit exponents as in ftv.units
                base = {k: int(v) for k, v in units[unit].attrib.items()}
                assert base == _dimension(unit)


def test_vehicle_parameters_with_unit_and_source(ssp_dir):
    vehicle = load_vehicle()
    air = _ssv_values(ssp_dir / "resources" / "CTAT_airframe.ssv")
    # mass and inertia, after the initial state (one set per component and variant)
    assert [n for n in air if not n.endswith("_0")] == ["m", "Ixx", "Iyy", "Izz", "Ixz"]
    assert air["m"] == ("46.0", "kg", "seed Table 2")  # seed Table 2: 46 kg
    assert float(air["Iyy"][0]) == vehicle.si("inertia.Iyy") and air["Iyy"][1] == "kg.m2"
    noz = _ssv_values(ssp_dir / "resources" / "CTAT_nozzle.ssv")
    assert {k: float(v[0]) for k, v in noz.items()} == {"XT": 0.91, "YT": 0.25, "ZT": 0.0}
    assert noz["XT"][2] == "seed Table 2"
    eng = _ssv_values(ssp_dir / "resources" / "CTAT_engine.ssv")
    for s in "LR":  # the start spools: from the controls' throttle (tests/test_engine_start.py)
        assert eng.pop(f"spool_{s}_0")[2].startswith("ftv.ssp.engine_start")
    for name, (_, _, source) in eng.items():  # whatever engine.toml provides
        (p,) = [
            p for p in vehicle.params.values() if p.file == "engine.toml" and p.name.endswith(name)
        ]
        assert source == p.source


def test_vehicle_values_in_other_units_are_converted(fmu_dir, tmp_path):
    data = tmp_path / "vehicle"
    data.mkdir()
    text = (ROOT / "ftv" / "data" / "ctat" / "airframe.toml").read_text(encoding="utf-8")
    text = text.replace('m = { value = 46.0, unit = "kg"', 'm = { value = 46500.0, unit = "g"')
    (data / "airframe.toml").write_text(text, encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SSPWriteWarning)
        write_ssp_directory(fmu_dir, tmp_path / "ssp", vehicle=data, copy_fmus=False)
    air = _ssv_values(tmp_path / "ssp" / "resources" / "CTAT_airframe.ssv")
    assert float(air["m"][0]) == pytest.approx(46.5) and air["m"][1] == "kg"  # 46500 g
    prov = etree.parse(str(tmp_path / "ssp" / "resources" / "CTAT_airframe.ssv")).find(
        ".//ssv:Parameter[@name='m']/ssv:Annotations/ssc:Annotation", NS
    )
    assert prov[0].get("value") == "46500.0" and prov[0].get("unit") == "g"


def test_controls_and_initial_state_from_the_caller(ssp_dir):
    ctl = _ssv_values(ssp_dir / "resources" / "CTAT_controls.ssv")
    assert {k: float(v[0]) for k, v in ctl.items() if k != "schedule"} == {
        "throttle_L_cmd": 0.61,
        "throttle_R_cmd": 0.62,
        "ms_pitch_L_cmd": 0.11,
        "ms_pitch_R_cmd": 0.12,
        "ms_yaw_cmd": -0.05,
    }
    assert ctl["throttle_R_cmd"][2] == "trim: 288 km/h cruise"
    ini = _ssv_values(ssp_dir / "resources" / "CTAT_airframe.ssv")
    ini = {k: v for k, v in ini.items() if k.endswith("_0")}
    assert float(ini["u_0"][0]) == pytest.approx(80.0)  # 288 / 3.6
    assert float(ini["theta_0"][0]) == pytest.approx(0.03490658503988659)  # 2 pi / 180
    assert ini["theta_0"][1] == "rad"
    assert float(ini["h_0"][0]) == 500.0
    # not given: the FMU's start value, and the file says so
    assert float(ini["v_0"][0]) == 0.0 and "start value in Airframe.fmu" in ini["v_0"][2]
    assert len(ini) == 12


def test_unknown_control_is_left_out_with_a_warning(fmu_dir, tmp_path):
    with pytest.warns(SSPWriteWarning, match="bogus"):
        write_ssp_directory(fmu_dir, tmp_path, controls={"bogus": 1.0}, copy_fmus=False)
    assert "bogus" not in _ssv_values(tmp_path / "resources" / "CTAT_controls.ssv")


def test_writing_is_deterministic(fmu_dir, ssp_dir, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SSPWriteWarning)
        write_ssp_directory(fmu_dir, tmp_path, controls=CONTROLS, initial_state=INITIAL_STATE)
    for p in ssp_dir.rglob("*"):
        if p.is_file():
            assert (tmp_path / p.relative_to(ssp_dir)).read_bytes() == p.read_bytes(), p


def test_missing_fmu_names_the_file_and_the_fix(fmu_dir, tmp_path):
    partial = tmp_path / "fmus"
    partial.mkdir()
    for f in fmu_dir.glob("*.fmu"):
        if f.name != "FTVNozzle.fmu":
            shutil.copy2(f, partial)
    with pytest.raises(SSPWriteError, match=r"FTVNozzle\.fmu.*build_fmus\.py"):
        write_ssp_directory(partial, tmp_path / "ssp")


def test_fmu_with_a_wrong_unit_is_refused_by_the_writer(fmu_dir, tmp_path):
    bad = tmp_path / "fmus"
    shutil.copytree(fmu_dir, bad)
    variables = [dict(v, unit="m") if v["name"] == "F_x" else v for v in AIRFRAME]
    build_fmu("Airframe", variables, bad)
    with pytest.raises(SSPWriteError, match=r"nozzle\.F_x -> airframe\.F_x.*'N'.*'m'"):
        write_ssp_directory(bad, tmp_path / "ssp")


# ------------------------------------------------------------------ validation


def _edited(ssp_dir: Path, tmp_path: Path, edit) -> Path:
    """A copy of the SSP directory with SystemStructure.ssd edited as text."""
    d = tmp_path / "edited"
    shutil.copytree(ssp_dir, d)
    ssd = d / "SystemStructure.ssd"
    ssd.write_text(edit(ssd.read_text(encoding="utf-8")), encoding="utf-8")
    return ssd


def _line_of(path: Path, text: str) -> int:
    for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if text in line:
            return i
    raise AssertionError(text)


def test_malformed_ssd(ssp_dir, tmp_path):
    ssd = _edited(ssp_dir, tmp_path, lambda s: s.replace("</ssd:Elements>", "", 1))
    with pytest.raises(SSPValidationError) as err:
        validate_ssd(ssd)
    assert err.value.file == str(ssd) and "not well-formed" in str(err.value)
    assert err.value.line is not None and str(ssd) in str(err.value)


def test_ssd_breaking_the_schema(ssp_dir, tmp_path):
    ssd = _edited(
        ssp_dir,
        tmp_path,
        lambda s: s.replace('name="throttle_L" kind="output"', 'name="throttle_L" kind="sideways"'),
    )
    with pytest.raises(SSPValidationError) as err:
        validate_ssd(ssd)
    assert err.value.line == _line_of(ssd, 'kind="sideways"')
    assert "Connector" in err.value.element and "sideways" in err.value.message


def test_connection_to_a_connector_that_does_not_exist(ssp_dir, tmp_path):
    ssd = _edited(
        ssp_dir,
        tmp_path,
        lambda s: s.replace(
            'endElement="engine" endConnector="throttle_R"',
            'endElement="engine" endConnector="throttle_X"',
        ),
    )
    with pytest.raises(SSPValidationError) as err:
        validate_ssd(ssd)
    assert err.value.element == "Connection controls.throttle_R -> engine.throttle_X"
    assert err.value.line == _line_of(ssd, 'endConnector="throttle_X"')
    assert "'throttle_X' is not a connector of element 'engine'" in err.value.message


def test_connection_with_units_that_do_not_convert(ssp_dir, tmp_path):
    """N -> m: the nozzle's F_x declared in m while the airframe takes N."""

    def edit(s: str) -> str:
        i = s.index('<ssd:Component name="nozzle"')
        j = s.index('<ssd:Connector name="F_x" kind="output"', i)
        k = s.index('unit="N"', j)
        return s[:k] + 'unit="m"' + s[k + len('unit="N"') :]

    ssd = _edited(ssp_dir, tmp_path, edit)
    # the connection check alone (no FMU look-up, which flags the connector too)
    with pytest.raises(SSPValidationError) as err:
        validate_ssd(ssd, check_fmus=False)
    assert err.value.element == "Connection nozzle.F_x -> airframe.F_x"
    assert "'m' does not convert to 'N'" in err.value.message
    assert err.value.line == _line_of(ssd, 'startElement="nozzle" startConnector="F_x"')
    with pytest.raises(SSPValidationError) as err:
        validate_ssd(ssd)
    messages = [m for _, _, m in err.value.problems]
    assert any("FTVNozzle.fmu declares 'N'" in m for m in messages)


def test_connection_from_an_input(ssp_dir, tmp_path):
    ssd = _edited(
        ssp_dir,
        tmp_path,
        lambda s: s.replace(
            'startElement="controls" startConnector="throttle_L" endElement="engine" '
            'endConnector="throttle_L"',
            'startElement="engine" startConnector="throttle_L" endElement="controls" '
            'endConnector="throttle_L"',
        ),
    )
    with pytest.raises(SSPValidationError, match="connects a input to a output"):
        validate_ssd(ssd)


def test_missing_component_source(ssp_dir, tmp_path):
    ssd = _edited(ssp_dir, tmp_path, lambda s: s)
    (ssd.parent / "resources" / "TwinEngine.fmu").unlink()
    with pytest.raises(SSPValidationError) as err:
        validate_ssd(ssd)
    assert err.value.element == "Component 'engine'"
    assert "resources/TwinEngine.fmu" in err.value.message


def test_ssv_errors(ssp_dir, tmp_path):
    src = ssp_dir / "resources" / "CTAT_airframe.ssv"
    bad = tmp_path / "bad.ssv"
    bad.write_text(src.read_text().replace('unit="kg"/>', 'unit="slug"/>'))
    with pytest.raises(SSPValidationError) as err:
        validate_ssv(bad)
    assert err.value.element == "Parameter 'm'" and "'slug' is not defined" in err.value.message
    bad.write_text(src.read_text().replace('<ssc:BaseUnit kg="1"/>', '<ssc:BaseUnit kg="2"/>'))
    with pytest.raises(SSPValidationError, match="Unit 'kg'.*BaseUnit says kg=2"):
        validate_ssv(bad)
    bad.write_text(src.read_text().replace("<ssv:Parameters>", "<ssv:Parameterz>", 1))
    with pytest.raises(SSPValidationError, match="not well-formed"):
        validate_ssv(bad)


def test_binding_a_parameter_the_component_lacks(ssp_dir, tmp_path):
    ssd = _edited(ssp_dir, tmp_path, lambda s: s)
    ssv = ssd.parent / "resources" / "CTAT_nozzle.ssv"
    ssv.write_text(ssv.read_text().replace('name="XT"', 'name="XQ"'))
    with pytest.raises(SSPValidationError) as err:
        validate_ssd(ssd)
    assert "parameter 'XQ'" in err.value.element and "no connector" in err.value.message


# --------------------------------------------------------------------- archive


def test_archive_layout_and_reproducibility(ssp_dir, archive, tmp_path):
    with zipfile.ZipFile(archive) as zf:
        infos = zf.infolist()
    names = [i.filename for i in infos]
    assert names[0] == "SystemStructure.ssd"
    assert set(names) == {
        p.relative_to(ssp_dir).as_posix() for p in ssp_dir.rglob("*") if p.is_file()
    }
    assert all(n.endswith(".ssd") and "/" not in n or n.startswith("resources/") for n in names)
    for i in infos:  # SSP 1.0 section 3: stored or deflated, version <= 2.0, no encryption
        assert i.compress_type in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED)
        assert i.extract_version <= 20 and not i.flag_bits & 0x1
        assert i.date_time == (1980, 1, 1, 0, 0, 0)
    again = pack_ssp(ssp_dir, tmp_path / "again.ssp")
    assert again.read_bytes() == archive.read_bytes()


def test_archive_round_trip_and_fmpy_reads_it(ssp_dir, archive, tmp_path):
    out = extract_ssp(archive, tmp_path / "x")
    for p in ssp_dir.rglob("*"):
        if p.is_file():
            assert (out / p.relative_to(ssp_dir)).read_bytes() == p.read_bytes()
    validate_ssd(out / "SystemStructure.ssd")
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(archive))  # another reader, with its own schema check
    assert [c.name for c in ssd.system.elements] == [
        "controls",
        "coflow_map",
        "bleed_penalty",
        "engine",
        "nozzle",
        "airframe",
    ]


def _zip(path: Path, entries: list[tuple[str, bytes]], symlink: str | None = None) -> Path:
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("SystemStructure.ssd", b"<x/>")
        for name, data in entries:
            zf.writestr(name, data)
        if symlink is not None:
            info = zipfile.ZipInfo(symlink)
            info.create_system = 3
            info.external_attr = (stat.S_IFLNK | 0o777) << 16
            zf.writestr(info, "/etc")
    return path


@pytest.mark.parametrize(
    "entries, symlink, match",
    [
        ([("resources/ok.ssv", b"ok"), ("../evil.txt", b"x")], None, r"'\.\.'"),
        ([("resources/../../evil.txt", b"x")], None, r"'\.\.'"),
        ([("/tmp/evil_abs.txt", b"x")], None, "absolute"),
        ([("C:/evil.txt", b"x")], None, "absolute"),
        ([("..\\evil.txt", b"x")], None, "backslash"),
        ([], "resources/link", "symbolic link"),
    ],
)
def test_zip_slip_is_refused_and_nothing_is_written(tmp_path, entries, symlink, match):
    bad = _zip(tmp_path / "bad.ssp", entries, symlink)
    dest = tmp_path / "a" / "dest"
    with pytest.raises(SSPArchiveError, match=match):
        extract_ssp(bad, dest)
    assert not (tmp_path / "a" / "evil.txt").exists() and not (tmp_path / "evil.txt").exists()
    assert not Path("/tmp/evil_abs.txt").exists()
    assert not dest.exists() or not any(dest.iterdir())


def test_extract_does_not_follow_a_symlink_in_dest(tmp_path):
    good = _zip(tmp_path / "good.ssp", [("resources/a.ssv", b"data")])
    outside = tmp_path / "outside"
    outside.mkdir()
    dest = tmp_path / "dest"
    dest.mkdir()
    os.symlink(outside, dest / "resources")
    with pytest.raises(SSPArchiveError, match="symbolic link"):
        extract_ssp(good, dest)
    assert not any(outside.iterdir())


def test_extract_limits(tmp_path):
    many = _zip(tmp_path / "many.ssp", [(f"resources/{i}.ssv", b"x") for i in range(20)])
    with pytest.raises(SSPArchiveError, match="21 entries, more than the limit of 10"):
        extract_ssp(many, tmp_path / "d1", max_files=10)
    big = _zip(tmp_path / "big.ssp", [("resources/big.bin", b"\0" * 100_000)])
    with pytest.raises(SSPArchiveError, match="more than the limit of 50000"):
        extract_ssp(big, tmp_path / "d2", max_bytes=50_000)
    assert not (tmp_path / "d1").exists() and not (tmp_path / "d2").exists()
    not_ssp = tmp_path / "not.ssp"
    with zipfile.ZipFile(not_ssp, "w") as zf:
        zf.writestr("resources/a.ssv", b"x")
    with pytest.raises(SSPArchiveError, match="no SystemStructure.ssd"):
        extract_ssp(not_ssp, tmp_path / "d3")


def test_extract_unpacks_any_zip_such_as_an_fmu(fmu_dir, tmp_path):
    """The same safe unpacking serves FMUs (no SystemStructure.ssd needed but in .ssp)."""
    out = extract_ssp(fmu_dir / "Controls.fmu", tmp_path / "fmu")
    assert (out / "modelDescription.xml").is_file()
    with zipfile.ZipFile(fmu_dir / "Controls.fmu") as zf:
        assert sorted(
            p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()
        ) == sorted(i.filename for i in zf.infolist() if not i.is_dir())
    with pytest.raises(SSPArchiveError, match="no SystemStructure.ssd"):
        extract_ssp(fmu_dir / "Controls.fmu", tmp_path / "again", require_ssd=True)


def test_extract_writes_every_entry_as_zipfile_reads_it(fmu_dir, tmp_path):
    """Stored entries are written straight from the mapped archive, the others through
    zipfile: every file's bytes are zipfile's own reading of the entry (a second reader)."""
    fmu = fmu_dir / "TwinEngine.fmu"
    out = extract_ssp(fmu, tmp_path / "fmu")
    with zipfile.ZipFile(fmu) as zf:
        infos = [i for i in zf.infolist() if not i.is_dir()]
        kinds = {i.compress_type for i in infos}
        assert zipfile.ZIP_STORED in kinds  # (both paths are taken by an FMU)
        for i in infos:
            assert (out / i.filename).read_bytes() == zf.read(i), i.filename
    # an SSP archive whose stored entries are not what their headers say is refused,
    # and nothing it wrote is left
    member = b"resources/a.ssv"
    good = tmp_path / "good.ssp"
    with zipfile.ZipFile(good, "w", zipfile.ZIP_STORED) as zf:
        zf.writestr("SystemStructure.ssd", b"<x/>")
        zf.writestr(member.decode(), b"parameter values " * 100)
    raw = good.read_bytes()
    body = raw.index(b"parameter values")
    flipped = raw[:body] + b"P" + raw[body + 1 :]  # one byte of the data: CRC-32 differs
    renamed = raw.replace(member, b"resources/b.ssv", 1)  # local header != central dir
    for name, data, match in (("crc", flipped, "Bad CRC-32"),
                              ("name", renamed, "local header does not match")):  # fmt: skip
        bad = tmp_path / f"{name}.ssp"
        bad.write_bytes(data)
        with pytest.raises(SSPArchiveError, match=match):
            extract_ssp(bad, tmp_path / name / "dest")
        assert not (tmp_path / name).exists()


# --------------------------------------------------------------------- libcosim


def _run_libcosim(path: Path, steps: int, step_size: float | None = None) -> dict:
    pytest.importorskip("libcosimpy")
    cmd = [sys.executable, str(FIXTURES / "run_libcosim.py"), str(path), str(steps)]
    if step_size is not None:
        cmd.append(str(step_size))
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=path.parent)
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


def test_archive_runs_in_libcosim(archive):
    """libcosim (Open Simulation Platform) loads the .ssp and steps it; its values show
    the parameter sets applied and the connections carrying them."""
    result = _run_libcosim(archive, 10)
    s = result["slaves"]
    assert set(s) == set(VARIANTS["default"].models)
    assert result["time"] == pytest.approx(10 * 0.01)  # baseStepSize of the SSD
    assert s["controls"]["throttle_L_cmd"] == 0.61  # CTAT_controls.ssv
    assert s["controls"]["throttle_L"] == 0.61  # the stand-in copies the command
    assert s["engine"]["throttle_L"] == 0.61  # ... and the connection carries it
    assert s["coflow_map"]["ms_yaw"] == -0.05
    assert s["nozzle"]["XT"] == 0.91  # CTAT_nozzle.ssv
    assert s["engine"]["h"] == pytest.approx(500.0, abs=1.0)  # airframe.h -> engine (flying)
    assert s["airframe"]["u_0"] == pytest.approx(80.0)  # the first binding: initial state
    assert s["bleed_penalty"]["V"] == pytest.approx(80.0, abs=1.0)  # airframe.V (flying)


def test_variant_runs_in_libcosim(archive, tmp_path):
    out = extract_ssp(archive, tmp_path / "x")
    result = _run_libcosim(out / "external-air.ssd", 3, step_size=0.02)
    assert result["time"] == pytest.approx(0.06)
    assert "supply_power" in result["slaves"]["bleed_penalty"]


def test_one_parameter_set_name_per_variant_on_every_component(ssp_dir):
    # Ecos applies the sets of one name, libcosim the first binding of each component:
    # each component binds one .ssv, named after the variant, holding all its parameters
    from ftv.ssp.system import PARAMETER_SETS
    from ftv.ssp.write import parameter_set_file, parameter_set_name

    for variant in VARIANTS.values():
        root = etree.parse(str(ssp_dir / variant.file)).getroot()
        bound = {}
        for comp in root.iterfind(".//ssd:Component", NS):
            bindings = comp.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS)
            assert len(bindings) <= 1, comp.get("name")
            for b in bindings:
                assert b.get("source") == parameter_set_file(variant, comp.get("name"))
                ssv = etree.parse(str(ssp_dir / b.get("source"))).getroot()
                assert ssv.get("name") == parameter_set_name(variant)
                bound[comp.get("name")] = ssv
            # no String on the main path: neither a connector nor a bound value
            assert comp.find("ssd:Connectors/ssd:Connector/ssc:String", NS) is None
        assert set(bound) == {sp.instance for sp in PARAMETER_SETS}
        for ssv in bound.values():
            assert ssv.find("ssv:Parameters/ssv:Parameter/ssv:String", NS) is None
        assert len({parameter_set_name(v) for v in VARIANTS.values()}) == len(VARIANTS)


def test_each_variant_carries_its_own_trim(fmu_dir, tmp_path):
    trims = {"external-air": {"controls": {"throttle_L": 0.5}, "initial_state": {"u": 70.0}}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SSPWriteWarning)
        write_ssp_directory(
            fmu_dir, tmp_path, controls=CONTROLS, initial_state=INITIAL_STATE,
            variant_trims=trims, copy_fmus=False,
        )  # fmt: skip
    res = tmp_path / "resources"
    assert float(_ssv_values(res / "CTAT_controls.ssv")["throttle_L_cmd"][0]) == 0.61
    ext = _ssv_values(res / "CTAT-external-air_controls.ssv")
    assert float(ext["throttle_L_cmd"][0]) == 0.5
    # the variant's controls replace the common ones whole: not given, the FMU's start
    # value (its modelDescription's, the default system's trimmed cruise since issue 29)
    from fmpy import read_model_description

    md = read_model_description(str(fmu_dir / "Controls.fmu"))
    start = {v.name: float(v.start) for v in md.modelVariables if v.name == "throttle_R_cmd"}
    assert float(ext["throttle_R_cmd"][0]) == start["throttle_R_cmd"]
    assert "start value" in ext["throttle_R_cmd"][2]
    assert float(_ssv_values(res / "CTAT-external-air_airframe.ssv")["u_0"][0]) == 70.0
    # a variant not named keeps the common values
    assert float(_ssv_values(res / "CTAT-tabulated-map_controls.ssv")["throttle_L_cmd"][0]) == 0.61
    with pytest.raises(SSPWriteError, match="no variant"):
        write_ssp_directory(fmu_dir, tmp_path, variant_trims={"nope": {}}, copy_fmus=False)
