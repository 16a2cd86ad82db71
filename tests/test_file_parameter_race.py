"""A file parameter is checked and read through one descriptor (issue 12 §4).

``read_file_parameter`` used to be ``resolve_file_parameter``: it checked the path
(location, ``stat``: regular, size) and returned it, and the caller opened the path again
to read it. Whatever was at the path by then was read: a table swapped for a link to
/etc/passwd, a FIFO or a huge file after the check went through. These tests make that
swap happen at the worst moment - just before the file is opened, after the path was
checked - by wrapping ``os.open`` as the files module sees it, and show that the swapped
file is refused, and that without a swap the bytes returned are the file's own.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from components.coflow_map_fmu import CoflowMapTabulated
from ftv.core.fmi import files
from ftv.core.fmi.files import FileParameterError, read_file_parameter
from ftv.core.vehicle import load_vehicle

SHIPPED_CSV = Path(load_vehicle().directory) / "coflow_table.csv"


@pytest.fixture()
def resources(tmp_path) -> Path:
    d = tmp_path / "fmu" / "resources"
    d.mkdir(parents=True)
    shutil.copy(SHIPPED_CSV, d / "table.csv")
    return d


def _swap_before_open(monkeypatch, swap):
    """Run ``swap()`` once, right before the files module opens the checked path."""
    real_open = os.open
    done = []

    def open_after_swap(path, flags, *args, **kwargs):
        if not done:
            done.append(path)
            swap()
        return real_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(files.os, "open", open_after_swap)
    return done


def test_the_bytes_are_the_files_own(resources):
    path, data = read_file_parameter("table_file", "table.csv", resources)
    assert path == Path(os.path.realpath(resources / "table.csv"))
    assert data == SHIPPED_CSV.read_bytes()  # byte for byte the file on disk


def test_a_link_swapped_in_after_the_check_is_refused(resources, monkeypatch):
    target = resources / "table.csv"

    def swap():
        target.unlink()
        target.symlink_to("/etc/passwd")

    done = _swap_before_open(monkeypatch, swap)
    with pytest.raises(FileParameterError, match="cannot be read") as info:
        read_file_parameter("table_file", "table.csv", resources)
    assert done and "root:" not in str(info.value)


def test_a_folder_link_swapped_in_after_the_check_is_refused(tmp_path, monkeypatch):
    """A folder of the checked path becomes a link out of the resources: the descriptor
    names a file outside, so it is refused although its last part is no link."""
    res = tmp_path / "fmu" / "resources"
    (res / "tables").mkdir(parents=True)
    shutil.copy(SHIPPED_CSV, res / "tables" / "t.csv")
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "t.csv").write_text("SECRET-LINE-do-not-echo\n")

    def swap():
        (res / "tables").rename(tmp_path / "old_tables")
        (res / "tables").symlink_to(outside)

    _swap_before_open(monkeypatch, swap)
    with pytest.raises(FileParameterError, match="was replaced while it was being opened") as e:
        read_file_parameter("table_file", "tables/t.csv", res)
    assert "SECRET" not in str(e.value)


def test_a_fifo_swapped_in_after_the_check_is_refused_without_blocking(resources, monkeypatch):
    target = resources / "table.csv"

    def swap():
        target.unlink()
        os.mkfifo(target)  # no writer: a blocking open would hang the test

    _swap_before_open(monkeypatch, swap)
    with pytest.raises(FileParameterError, match="is not a regular file"):
        read_file_parameter("table_file", "table.csv", resources)


def test_a_bigger_file_swapped_in_after_the_check_is_refused(resources, monkeypatch):
    target = resources / "table.csv"
    big = resources / "big.tmp"
    with big.open("wb") as f:
        f.truncate(files.MAX_FILE_BYTES + 1)

    _swap_before_open(monkeypatch, lambda: big.replace(target))
    with pytest.raises(FileParameterError, match="more than the limit"):
        read_file_parameter("table_file", "table.csv", resources)


def test_the_fmu_builds_its_map_from_the_bytes_that_were_checked(resources, monkeypatch):
    """The tabulated map FMU reads its table once: a table whose rows change after the
    read does not change the map (the old code parsed the path again)."""
    inst = CoflowMapTabulated(instance_name="t", resources=str(resources))
    inst.table_file = "table.csv"
    shipped = CoflowMapTabulated(instance_name="s", resources=str(resources)).make_map()
    real_read = files.read_file_parameter
    read = []

    def read_then_overwrite(*args, **kwargs):
        out = real_read(*args, **kwargs)
        read.append(out)
        (resources / "table.csv").write_text("this,is\nnot,a table\n")
        return out

    monkeypatch.setattr("components.coflow_map_fmu.read_file_parameter", read_then_overwrite)
    m = inst.make_map()
    assert len(read) == 1
    for r in (0.0, 0.05, 0.1, 0.2):  # the shipped table's numbers, not a parse error
        assert m.angle(r) == shipped.angle(r) and m.thrust_ratio(r) == shipped.thrust_ratio(r)
