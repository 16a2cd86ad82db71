"""What a process that loads the default system does not import (issue 30: the ``ftv trim``
process's instructions), checked in fresh processes (``sys.modules``):

* lxml and ``ftv.ssp.validate`` are imported only where an .ssd, .ssv or modelDescription
  is parsed (``ftv.master.ssd``, ``ftv.master.fmus``): a load whose files the user's cache
  of validated descriptions holds parses none (~50 M instructions of the 1.33 G process);
  without the cache (``FTV_FMU_CACHE=off``) every file is parsed and validated again, and
  both loads give the same system;
* ``ftv trim`` and ``ftv simulate`` run OpenBLAS with one thread unless the user set
  ``OPENBLAS_NUM_THREADS`` (its idle pool spun ~21 M instructions).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

_LOAD = """
import json, sys
from ftv.master.system import CoSimSystem
s = CoSimSystem(sys.argv[1])
st = s.structure
print(json.dumps({
    "lxml": sorted(m for m in sys.modules if m == "lxml" or m.startswith("lxml.")),
    "validate": "ftv.ssp.validate" in sys.modules,
    "components": {n: [c.source, len(c.connectors)] for n, c in st.components.items()},
    "connections": len(st.connections),
    "variables": {c.name: len(c.md.modelVariables) for c in s.components},
    "guids": {c.name: c.md.guid for c in s.components},
}))
s.close()
"""


def _load(ssp, cache: str, cwd) -> dict:
    env = {**os.environ, "FTV_FMU_CACHE": cache}
    p = subprocess.run([sys.executable, "-c", _LOAD, str(ssp)], capture_output=True,
                       text=True, env=env, cwd=cwd, timeout=300)  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_load_from_the_cache_imports_no_xml_parser(ctat_ssp, tmp_path):
    cache = tmp_path / "fmus"
    cache.mkdir(mode=0o700)
    first = _load(ctat_ssp, str(cache), tmp_path)  # a new cache: every file parsed, kept
    assert first["lxml"] and first["validate"]
    again = _load(ctat_ssp, str(cache), tmp_path)  # every file from the cache
    assert again["lxml"] == [] and not again["validate"], again["lxml"]
    off = _load(ctat_ssp, "off", tmp_path)  # no cache: parsed and validated again
    assert "lxml.etree" in off["lxml"] and off["validate"]
    keys = ("components", "connections", "variables", "guids")
    assert {k: again[k] for k in keys} == {k: off[k] for k in keys} == {k: first[k] for k in keys}
    assert len(again["components"]) == 6 and again["connections"] > 0


_BLAS = """
import json, os, sys
from ftv import cli
cli._one_blas_thread(sys.argv[1:])
print(json.dumps([os.environ.get("OPENBLAS_NUM_THREADS"), "numpy" in sys.modules]))
"""


def _blas(argv: list[str], given: str | None) -> list:
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if given is not None:
        env["OPENBLAS_NUM_THREADS"] = given
    p = subprocess.run([sys.executable, "-c", _BLAS, *argv], capture_output=True, text=True,
                       env=env, timeout=120)  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout)


def test_trim_and_simulate_use_one_blas_thread_unless_told():
    assert _blas(["trim", "cruise", "--speed", "288 km/h"], None) == ["1", False]
    assert _blas(["--debug", "simulate"], None) == ["1", False]
    assert _blas(["trim", "cruise"], "2") == ["2", False]  # the user's setting is kept
    assert _blas(["paper", "--quick"], None) == [None, False]  # other commands: untouched
    assert _blas(["study", "run"], None) == [None, False]
