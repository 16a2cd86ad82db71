"""The engines start at the trim's spools with no Boolean set (issue 29: cofmupy's FMI 2.0
calls set Reals only).

* Every variant's engine set (open and closed loop) binds ``spool_L_0``, ``spool_R_0`` =
  the steady spool of its trimmed throttle, checked by hand against N/Nmax = N_idle/N_max +
  throttle (1 - N_idle/N_max) with the seed's 108,000 rpm (Table 1) and the data's
  36,000 rpm idle, and binds no Boolean (``start_steady`` false is the FMU's start).
* An open-loop variant flies bit for bit as started steady at its throttle (our master,
  ``engine.start_steady = true`` set: the start every open-loop variant had before): the
  written spool is the float the steady start computes.
* A vehicle of one's own (``ftv build --vehicle``) binds the spools of its own engine (its
  idle speed), a folder without an engine the CTAT's.
* The TwinEngine FMU with nothing set starts steady at the default trim's throttle start:
  its spool stays put over a step (the exact first-order response of a steady spool).
"""

from __future__ import annotations

import shutil
import warnings
import zipfile
from pathlib import Path

import pytest
from lxml import etree

from ftv.builder.default_system import variant_files
from ftv.master.system import CoSimSystem
from ftv.ssp.system import CLOSED_LOOP, VARIANTS
from ftv.ssp.validate import NS

#: seed Table 1 (N_max) and engine.toml's idle, typed here as the hand check's inputs
N_MAX_RPM, N_IDLE_RPM = 108000.0, 36000.0
IDLE = N_IDLE_RPM / N_MAX_RPM


def _bound(z: zipfile.ZipFile, ssd_name: str, instance: str) -> dict[str, tuple[str, str]]:
    """name -> (type, value) of the set ``instance`` binds in the .ssd ``ssd_name``."""
    ssd = etree.fromstring(z.read(ssd_name))
    comp = ssd.find(f".//ssd:Component[@name='{instance}']", NS)
    source = comp.find("ssd:ParameterBindings/ssd:ParameterBinding", NS).get("source")
    root = etree.fromstring(z.read(source))
    return {
        p.get("name"): (etree.QName(p[0]).localname, p[0].get("value"))
        for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS)
    }


def test_every_variant_binds_its_trims_spools_and_no_boolean(ctat_ssp):
    controls_of = {**{v: v for v in VARIANTS}, **CLOSED_LOOP.open_loop}
    with zipfile.ZipFile(ctat_ssp) as z:
        for variant, ssd_name in variant_files().items():
            engine = _bound(z, ssd_name, "engine")
            base_ssd = variant_files()[controls_of[variant]]
            controls = _bound(z, base_ssd, "controls")
            assert not [n for n, (typ, _) in engine.items() if typ == "Boolean"], variant
            for s in "LR":
                thr = float(controls[f"throttle_{s}_cmd"][1])
                typ, N = engine[f"spool_{s}_0"]
                assert typ == "Real", (variant, s)
                assert float(N) == pytest.approx(IDLE + thr * (1.0 - IDLE), rel=1e-14), variant
            if variant in CLOSED_LOOP.open_loop:  # the open-loop variant's set, as it is
                assert engine == _bound(z, base_ssd, "engine"), variant


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_an_open_loop_variant_flies_as_started_steady(ctat_ssp, variant):
    # 1 s (100 steps): the start is the only place the two can part; a different start
    # would show at once (a spool 1 ulp off moves the thrust at the first step)
    finals = {}
    for steady in (False, True):
        pars = {"engine.start_steady": True} if steady else None
        with CoSimSystem(ctat_ssp, variant, parameters=pars) as s:
            names = [n for n, _ in s.output_names()]
            s.initialize()
            start = {n: s.get(f"engine.spool_{n}") for n in "LR"}
            res = s.simulate(1.0, 0.01, record=names, progress=False, initialized=True)
        finals[steady] = (start, res["final"])
    (start, final), (start_steady, final_steady) = finals[False], finals[True]
    assert start == start_steady, variant  # bit for bit
    differ = {n: (final[n], final_steady[n]) for n in final if final[n] != final_steady[n]}
    assert not differ, (variant, differ)


def test_the_engine_fmu_with_nothing_set_starts_steady_at_the_trimmed_throttle(built_fmus):
    from fmpy import simulate_fmu

    from ftv.core.start_point import start_value

    thr = start_value("controls", "throttle_L_cmd", "1")
    res = simulate_fmu(str(built_fmus / "TwinEngine.fmu"), stop_time=0.5, output_interval=0.1,
                       output=["spool_L", "spool_R"])  # fmt: skip
    for s in ("spool_L", "spool_R"):
        assert res[s][0] == pytest.approx(IDLE + thr * (1.0 - IDLE), rel=1e-12), s
        assert res[s][-1] == res[s][0], s  # a steady spool: N_cmd + (N - N_cmd) e^(-t/tau)


@pytest.mark.parametrize("own_engine", [True, False], ids=["own-engine", "no-engine"])
def test_the_spools_are_those_of_the_engine_the_vehicle_gives(built_fmus, tmp_path, own_engine):
    """``ftv build --vehicle``: the FMUs carry that vehicle's idle and maximum spool speeds
    (no FMU parameters), so its sets bind N_cmd of that engine: here an idle of 30,000 rpm
    (a copy of examples/vehicles/ctat_heavy with N_idle changed; hand check with 108,000 rpm)
    instead of the CTAT's 36,000. A folder with no engine binds values over the CTAT's FMUs:
    the CTAT's idle."""
    from ftv.ssp.write import SSPWriteWarning, write_ssp_directory

    data = tmp_path / "vehicle"
    heavy = Path(__file__).resolve().parent.parent / "examples" / "vehicles" / "ctat_heavy"
    shutil.copytree(heavy, data)
    toml = data / "engine.toml"
    text = toml.read_text(encoding="utf-8")
    assert "N_idle = { value = 36000.0," in text
    toml.write_text(text.replace("N_idle = { value = 36000.0,", "N_idle = { value = 30000.0,"),
                    encoding="utf-8")  # fmt: skip
    if not own_engine:
        for f in data.iterdir():
            if f.name != "airframe.toml":
                f.unlink()
    idle = (30000.0 if own_engine else N_IDLE_RPM) / N_MAX_RPM
    out = tmp_path / "ssp"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SSPWriteWarning)
        write_ssp_directory(built_fmus, out, vehicle=data, controls={"throttle_L": 0.61,
                            "throttle_R": 0.62}, copy_fmus=False)  # fmt: skip
    ssd = etree.parse(str(out / variant_files()["default"]))

    def values(instance: str) -> dict[str, str]:
        comp = ssd.find(f".//ssd:Component[@name='{instance}']", NS)
        src = comp.find("ssd:ParameterBindings/ssd:ParameterBinding", NS).get("source")
        root_el = etree.parse(str(out / src)).getroot()
        return {p.get("name"): p[0].get("value")
                for p in root_el.iterfind("ssv:Parameters/ssv:Parameter", NS)}  # fmt: skip

    thr, engine = values("controls"), values("engine")
    for s, t in (("L", 0.61), ("R", 0.62)):
        assert float(thr[f"throttle_{s}_cmd"]) == t
        assert float(engine[f"spool_{s}_0"]) == pytest.approx(idle + t * (1.0 - idle), rel=1e-14)
