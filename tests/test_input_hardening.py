"""Files from other people cannot make the master or an FMU read what they should not
(issue 12 §4): file parameters, DTDs anywhere in an XML file, symbolic links out of an SSP
folder."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from components.coflow_map_fmu import CoflowMapTabulated
from ftv.core.fmi.files import MAX_FILE_BYTES, FileParameterError, read_file_parameter
from ftv.core.vehicle import load_vehicle
from ftv.master.adapter import read_fmu_description
from ftv.master.errors import MasterError
from ftv.master.system import CoSimSystem
from ftv.ssp.archive import SSPArchiveError
from ftv.ssp.validate import SSPValidationError, validate_ssv

SHIPPED_CSV = Path(load_vehicle().directory) / "coflow_table.csv"
SECRET = "SECRET-LINE-do-not-echo"


# ------------------------------------------------------------------ table_file
def _tabulated(resources: Path, table_file: str):
    inst = CoflowMapTabulated(instance_name="t", resources=str(resources))
    inst.table_file = table_file
    return inst


@pytest.fixture()
def resources(tmp_path) -> Path:
    d = tmp_path / "fmu" / "resources"
    d.mkdir(parents=True)
    return d


def test_table_in_the_resources_or_the_ssp_folder_is_read(resources, tmp_path):
    shutil.copy(SHIPPED_CSV, resources / "mine.csv")
    ssp = tmp_path / "ssp"
    (ssp / "resources").mkdir(parents=True)
    (ssp / "SystemStructure.ssd").write_text("<x/>")
    shutil.copy(SHIPPED_CSV, ssp / "resources" / "table.csv")
    shipped = _tabulated(resources, "").make_map()
    for value in ("mine.csv", str(resources / "mine.csv"), str(ssp / "resources" / "table.csv")):
        m = _tabulated(resources, value).make_map()
        for r in (0.0, 0.05, 0.1, 0.2):  # the same file as the shipped table: same numbers
            assert m.angle(r) == shipped.angle(r) and m.thrust_ratio(r) == shipped.thrust_ratio(r)


@pytest.mark.parametrize("target", ["/etc/passwd", "/dev/zero", "/dev/stdin"])
def test_table_outside_is_refused_without_echo(resources, target):
    with pytest.raises(FileParameterError) as info:
        _tabulated(resources, target).make_map()
    assert "neither inside this FMU's resources nor inside the folder of an SSP" in str(info.value)
    assert "root:" not in str(info.value)  # /etc/passwd's first line


def test_a_link_out_of_the_resources_is_refused(resources):
    (resources / "passwd.csv").symlink_to("/etc/passwd")
    with pytest.raises(FileParameterError, match="neither inside"):
        _tabulated(resources, "passwd.csv").make_map()


def test_a_fifo_a_device_link_and_a_folder_are_refused(resources):
    os.mkfifo(resources / "fifo.csv")  # opening it would block: it must not be opened
    (resources / "zero.csv").symlink_to("/dev/zero")
    (resources / "dir.csv").mkdir()
    for name in ("fifo.csv", "dir.csv"):
        with pytest.raises(FileParameterError, match="is not a regular file"):
            _tabulated(resources, name).make_map()
    with pytest.raises(FileParameterError, match="neither inside"):  # /dev is outside
        _tabulated(resources, "zero.csv").make_map()


def test_a_big_file_is_refused_and_a_bad_table_is_not_quoted(resources):
    big = resources / "big.csv"
    with big.open("wb") as f:
        f.truncate(MAX_FILE_BYTES + 1)
    with pytest.raises(FileParameterError, match=f"more than the limit of {MAX_FILE_BYTES}"):
        _tabulated(resources, "big.csv").make_map()
    (resources / "bad.csv").write_text(f"# a comment\n{SECRET} [%],x [deg]\n1,2\n")
    with pytest.raises(FileParameterError, match=r"bad.csv, line 2 is not a co-flow table") as e:
        _tabulated(resources, "bad.csv").make_map()
    assert SECRET not in str(e.value)
    (resources / "bin.csv").write_bytes(b"\xff\xfe" + SECRET.encode())
    with pytest.raises(FileParameterError) as e:
        _tabulated(resources, "bin.csv").make_map()
    assert SECRET not in str(e.value)


def test_read_file_parameter_needs_resources_for_a_relative_path():
    with pytest.raises(FileParameterError, match="relative path needs"):
        read_file_parameter("f", "x.csv", None)


# ------------------------------------------------------------------ DTDs
_PAD = "<!--" + "x" * 5120 + "-->"


def _with_dtd(xml: bytes, root_tag: str) -> bytes:
    head, sep, rest = xml.partition(b"?>")
    assert sep, "no XML declaration"
    dtd = f'{_PAD}<!DOCTYPE {root_tag} [<!ENTITY e "INJECTED">]>'.encode()
    return head + sep + dtd + rest


def test_a_model_description_with_a_dtd_after_5_kb_is_refused(built_fmus, tmp_path):
    from fmpy import extract

    d = Path(extract(built_fmus / "Controls.fmu", unzipdir=tmp_path / "c"))
    md = d / "modelDescription.xml"
    read_fmu_description("controls", built_fmus / "Controls.fmu", d)  # as built: fine
    text = md.read_bytes().replace(b'description="', b'description="&e; ', 1)
    md.write_bytes(_with_dtd(text, "fmiModelDescription"))
    assert md.read_bytes().index(b"<!DOCTYPE") > 5000
    with pytest.raises(MasterError, match="declares a DTD .*refusing to read it"):
        read_fmu_description("controls", built_fmus / "Controls.fmu", d)


def test_a_parameter_set_with_a_dtd_after_5_kb_is_refused(ssp_default, tmp_path):
    (ssv,) = [p for p in (ssp_default / "resources").glob("*.ssv")][:1]
    validate_ssv(ssv)  # as written: fine
    bad = tmp_path / ssv.name
    bad.write_bytes(_with_dtd(ssv.read_bytes(), "ssv:ParameterSet"))
    with pytest.raises(SSPValidationError, match="declares a DTD"):
        validate_ssv(bad)


# ------------------------------------------------------------------ SSP folder links
def _copy_ssp(src: Path, dest: Path) -> Path:
    shutil.copytree(src, dest)
    return dest


def test_an_ssp_folder_with_a_link_out_of_it_is_refused(ssp_default, built_fmus, tmp_path):
    ssp = _copy_ssp(ssp_default, tmp_path / "ssp")
    with CoSimSystem(ssp):  # as written (no link): loads
        pass
    fmu = ssp / "resources" / "Controls.fmu"
    fmu.unlink()
    fmu.symlink_to(built_fmus / "Controls.fmu")  # the same FMU, but outside the folder
    with pytest.raises(SSPArchiveError, match=r"resources/Controls.fmu is a symbolic link that"):
        CoSimSystem(ssp)
    fmu.unlink()
    shutil.copy(built_fmus / "Controls.fmu", fmu)
    (ssv,) = [p for p in (ssp / "resources").glob("*.ssv")][:1]
    outside = tmp_path / "outside.ssv"
    shutil.move(ssv, outside)
    ssv.symlink_to(outside)
    with pytest.raises(SSPArchiveError, match=f"{ssv.name} is a symbolic link that leads out"):
        CoSimSystem(ssp)
    ssv.unlink()
    shutil.move(outside, ssv)
    inner = ssp / "resources" / "alias.fmu"  # a link that stays inside is fine
    inner.symlink_to(fmu)
    with CoSimSystem(ssp):
        pass


def test_an_fmi3_fmu_is_named_as_fmi3_not_as_an_unreadable_file(tmp_path):
    """Issue 33: an FMI 3.0 FMU given to the FMI 2.0 master failed with "cannot be read:
    'ScalarVariable'" (fmpy's FMI 2 reader on FMI 3 elements); it says what it is. Since
    issue 29 the master runs FMI 3.0 FMUs (read against the FMI 3.0 schema); a standard
    it does not run is named."""
    from ftv.master.adapter import read_fmu_description
    from ftv.master.errors import MasterError

    (tmp_path / "modelDescription.xml").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<fmiModelDescription fmiVersion="3.0" modelName="M" instantiationToken="{x}">\n'
        '  <CoSimulation modelIdentifier="M"/>\n'
        '  <ModelVariables><Float64 name="time" valueReference="0" causality="independent"'
        ' variability="continuous"/><Float64 name="y" valueReference="1" causality="output"/>'
        "</ModelVariables>\n"
        '  <ModelStructure><Output valueReference="1"/></ModelStructure>\n'
        "</fmiModelDescription>\n"
    )
    md = read_fmu_description("engine", tmp_path / "M.fmu", tmp_path)
    assert md.fmiVersion == "3.0" and [v.type for v in md.modelVariables] == ["Float64"] * 2
    md_file = tmp_path / "modelDescription.xml"
    md_file.write_text(md_file.read_text().replace('fmiVersion="3.0"', 'fmiVersion="4.0"'))
    with pytest.raises(MasterError) as err:
        read_fmu_description("engine", tmp_path / "M.fmu", tmp_path)
    msg = str(err.value)
    assert "fmiVersion '4.0'" in msg and "FMI 2.0 and FMI 3.0" in msg
    assert "ScalarVariable" not in msg
    (tmp_path / "modelDescription.xml").write_text("<notAnFmu/>\n")
    with pytest.raises(MasterError, match="a <notAnFmu> root"):
        read_fmu_description("engine", tmp_path / "M.fmu", tmp_path)
