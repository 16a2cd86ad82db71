"""The trim report's secondary-jet figure is the system's own vehicle's, or refused.

``ftv build`` writes the vehicle's record into every FMU (ftv/trim/jet_record.py); the
trim takes the cycle from the engine FMU's and the supply from the bleed-penalty FMU's
(ftv/trim/secondary_jet.py). Checked here:

- the CTAT's figure is the base's (a regression check against main before this change);
- a built vehicle whose secondary supply differs from the CTAT's (CTAT-H, slot fed at 1.15
  pt5 from a 263.15 K tank) gets its own figure: the slot pressure from the trim's own jet
  (pt5 from thrust, flows and EGT, unchoked nozzle) and the isentropic slot written here,
  with that vehicle's TOML values; and the CTAT's data would have given another number;
- a system whose vehicle cannot be established (an engine or bleed-penalty FMU with no
  record, a tampered record, an engine efficiency set away from the record) gets None and
  the reason, in the JSON and in the text line; hostile records are refused field by field.
"""

from __future__ import annotations

import json
import math
import shutil
import tomllib
import zipfile
from pathlib import Path

import pytest

from ftv import builder
from ftv.master.system import CoSimSystem
from ftv.trim import api
from ftv.trim.jet_record import RECORD_FILE, RecordError, parse_record

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ROOT / "examples" / "vehicles" / "ctat_heavy"
P0 = 101325.0  # ISA sea-level pressure, Pa
V = 80.0  # the case-study cruise, 288 km/h
#: the figure at the 288 km/h cruise of the default variant on main (commit 1c37d81, before
#: the figure read the FMUs' records), per engine; the trim converges to 1e-10 (residuals)
BASE_CTAT_N = 5.799562007565468
#: the built vehicle's secondary supply (coflow.toml), against the CTAT's 1.0 and 288.15 K
FACTOR, T_TANK = 1.15, 263.15


@pytest.fixture(scope="module")
def supplied(tmp_path_factory):
    """CTAT-H with another secondary supply, renamed CTAT-HS, built (FMI 2.0, untrimmed)."""
    vdir = tmp_path_factory.mktemp("vehicle") / "ctat_hs"
    shutil.copytree(HEAVY, vdir)
    air = vdir / "airframe.toml"
    air.write_text(air.read_text().replace('vehicle = "CTAT-H"', 'vehicle = "CTAT-HS"'))
    cof = vdir / "coflow.toml"
    text = cof.read_text()
    for old, new in (("supply_pressure_factor = { value = 1.0,", f"supply_pressure_factor = "
                      f"{{ value = {FACTOR},"), ("tank_temperature = { value = 288.15,",
                      f"tank_temperature = {{ value = {T_TANK},")):  # fmt: skip
        assert text.count(old) == 1
        text = text.replace(old, new)
    cof.write_text(text)
    out = tmp_path_factory.mktemp("build") / "out"
    built = builder.build(out, vdir, trim=False, verbose=False, standards=("2.0",))
    return vdir, built


def _toml(vdir: Path, name: str) -> dict:
    return tomllib.loads((vdir / name).read_text(encoding="utf-8"))


def _pt5_from_the_jet(rep: dict, egt: float, cp_g: float, g_g: float) -> float:
    """The primary nozzle's pt5 from the trim's own jet (unchoked: pe = p0): net thrust
    + ram drag = mdot_p Ve, Ve^2 = 2 cp_g (Tt5 - T5), Tt5 = EGT, T5/Tt5 = (p0/pt5)^k_g."""
    T, mp, mc = rep["thrust_N"][0], rep["primary_flow_kg_s"][0], rep["compressor_flow_kg_s"][0]
    Ve = (T + mc * V) / mp
    pt5 = P0 / (1.0 - Ve**2 / (2.0 * cp_g * egt)) ** (g_g / (g_g - 1.0))
    assert pt5 / P0 < ((g_g + 1.0) / 2.0) ** (g_g / (g_g - 1.0))  # unchoked, as assumed
    return pt5


def _slot(ms: float, Tt: float, pt: float, cp: float, g: float) -> float:
    """The isentropic slot of the module doc, written again: ms sqrt(2 cp Tt (1 -
    (p0/pt)^((g-1)/g)))."""
    return ms * math.sqrt(2.0 * cp * Tt * (1.0 - (P0 / pt) ** ((g - 1.0) / g)))


@pytest.mark.regression
def test_the_ctat_figure_is_the_base_one(ssp_default):
    """Regression check: the CTAT's figure at the 288 km/h cruise is main's, within 1e-8
    relative (the trim's convergence), and says whose data it is."""
    with CoSimSystem(ssp_default, "default") as s:
        rep = api.report(api.trim_phase(s, "cruise", V=V))
    assert rep["feasible"]
    assert rep["secondary_jet_thrust_N"] == pytest.approx([BASE_CTAT_N] * 2, rel=1e-8)
    assert rep["secondary_jet_refused"] is None
    assert rep["secondary_jet_source"].startswith("vehicle 'CTAT' (TwinEngine.fmu")


def test_a_built_vehicle_gets_its_own_figure(supplied):
    """External air (tank), net thrust turned: the figure is the slot of CTAT-HS's own
    supply (1.15 pt5, 263.15 K) by a hand calculation from its TOML values; the CTAT's
    supply (1.0 pt5, 288.15 K) would have given a number 8 % smaller."""
    vdir, built = supplied
    with CoSimSystem(built["ssp"], "external-air-net-thrust") as s:
        rep = api.report(api.trim_phase(s, "cruise", V=V))
        egt = s.get("engine.EGT_L")
    assert rep["feasible"] and rep["bleed_fraction_pct"] == [0.0, 0.0]
    cyc = _toml(vdir, "engine.toml")["cycle"]
    sup = _toml(vdir, "coflow.toml")["secondary_supply"]
    assert (sup["supply_pressure_factor"]["value"], sup["tank_temperature"]["value"]) == (
        FACTOR,
        T_TANK,
    )
    assert sup["tank_temperature"]["unit"] == "K" and cyc["cp_gas"]["unit"] == "J/(kg.K)"
    cp_a, g_a = cyc["cp_air"]["value"], cyc["gamma_air"]["value"]
    pt5 = _pt5_from_the_jet(rep, egt, cyc["cp_gas"]["value"], cyc["gamma_gas"]["value"])
    ms = rep["secondary_flow_kg_s"][0]
    F = _slot(ms, T_TANK, FACTOR * pt5, cp_a, g_a)
    assert rep["secondary_jet_thrust_N"] == pytest.approx([F, F], rel=1e-6)
    assert rep["secondary_jet_pct_of_thrust"][0] == pytest.approx(100 * F / rep["thrust_N"][0],
                                                                  rel=1e-6)  # fmt: skip
    assert rep["secondary_jet_source"].startswith("vehicle 'CTAT-HS'")
    ctat = _slot(ms, 288.15, pt5, cp_a, g_a)  # what the CTAT's data give at this point
    assert F / ctat - 1.0 > 0.05
    assert "data of vehicle 'CTAT-HS'" in api.format_report(rep)


def test_a_built_vehicle_bleeding_its_engines_gets_its_own_figure(supplied):
    """Default variant (bled air, at the compressor exit's Tt3): the slot pressure is
    1.15 x the bled engine's pt5 (from the trim's own jet, as above) and the figure lies
    between the slot's at the free stream's Tt2 and at the EGT."""
    vdir, built = supplied
    par = {"bleed_penalty.tabulated": False}  # the bleed fraction of the Newton solve
    with CoSimSystem(built["ssp"], "default", parameters=par) as s:
        res = api.trim_phase(s, "cruise", V=V)
        rep = api.report(res)
        egt, spool = s.get("engine.EGT_L"), s.get("engine.spool_L")
    assert rep["feasible"] and rep["bleed_fraction_pct"][0] > 0
    cyc = _toml(vdir, "engine.toml")["cycle"]
    cp_a, g_a = cyc["cp_air"]["value"], cyc["gamma_air"]["value"]
    pt5 = _pt5_from_the_jet(rep, egt, cyc["cp_gas"]["value"], cyc["gamma_gas"]["value"])
    ms = rep["secondary_flow_kg_s"][0]
    Tt2 = 288.15 + V**2 / (2 * cp_a)
    F = rep["secondary_jet_thrust_N"][0]
    assert _slot(ms, Tt2, FACTOR * pt5, cp_a, g_a) < F < _slot(ms, egt, FACTOR * pt5, cp_a, g_a)
    from ftv.trim.secondary_jet import secondary_jet

    jet = secondary_jet(res.jet_data, ms, spool, rep["bleed_fraction_pct"][0] / 100, V, 0.0)
    assert jet["supply_pressure_Pa"] == pytest.approx(FACTOR * pt5, rel=1e-6)
    assert F == pytest.approx(_slot(ms, jet["supply_temperature_K"], FACTOR * pt5, cp_a, g_a),
                              rel=1e-6)  # fmt: skip


def test_each_quantity_is_that_of_the_fmu_that_uses_it(supplied, ssp_default):
    """The CTAT system with CTAT-HS's tank supply swapped in: the CTAT engine's cycle (its
    pt5, from the trim's own jet) and CTAT-HS's supply (1.15 pt5, 263.15 K), both named."""
    vdir, built = supplied
    swap = {"bleed_penalty": built["fmus"][0].parent / "BleedPenaltyExternal.fmu"}
    with CoSimSystem(ssp_default, "external-air-net-thrust", swaps=swap) as s:
        rep = api.report(api.trim_phase(s, "cruise", V=V))
        egt = s.get("engine.EGT_L")
    assert rep["feasible"]
    cyc = _toml(vdir, "engine.toml")["cycle"]  # the gas data: the CTAT's and CTAT-HS's alike
    cp_a, g_a = cyc["cp_air"]["value"], cyc["gamma_air"]["value"]
    pt5 = _pt5_from_the_jet(rep, egt, cyc["cp_gas"]["value"], cyc["gamma_gas"]["value"])
    F = _slot(rep["secondary_flow_kg_s"][0], T_TANK, FACTOR * pt5, cp_a, g_a)
    assert rep["secondary_jet_thrust_N"] == pytest.approx([F, F], rel=1e-6)
    assert rep["secondary_jet_source"] == (
        "the cycle of vehicle 'CTAT' (TwinEngine.fmu), the supply of vehicle 'CTAT-HS' "
        "(BleedPenaltyExternal.fmu)"
    )


def _fmu_with_record(src: Path, dst: Path, record: bytes | None) -> Path:
    """A copy of the FMU ``src`` with its vehicle record replaced by ``record`` (None:
    left out)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            if info.filename != f"resources/{RECORD_FILE}":
                zout.writestr(info, zin.read(info.filename))
        if record is not None:
            zout.writestr(f"resources/{RECORD_FILE}", record)
    return dst


def _refused(ssp, tmp_path, **kw) -> dict:
    with CoSimSystem(ssp, "default", **kw) as s:
        rep = api.report(api.trim_phase(s, "cruise", V=V))
    assert rep["feasible"]
    assert rep["secondary_jet_thrust_N"] == [None, None]
    assert rep["secondary_jet_pct_of_thrust"] == [None, None]
    assert rep["secondary_jet_source"] is None
    line = [ln for ln in api.format_report(rep).splitlines() if "secondary jet momentum" in ln]
    assert len(line) == 1 and ": not given: " in line[0] and "ftv build" in line[0]
    return rep


@pytest.mark.parametrize("inst", ["engine", "bleed_penalty"])
def test_an_fmu_without_a_record_refuses_the_figure(ssp_default, built_fmus, tmp_path, inst):
    """A user's own engine or bleed-penalty FMU (here the CTAT's with its record taken
    out, swapped in): None, and the reason names the component and the file."""
    model = {"engine": "TwinEngine", "bleed_penalty": "BleedPenaltyEngine"}[inst]
    fmu = _fmu_with_record(built_fmus / f"{model}.fmu", tmp_path / f"{model}.fmu", None)
    rep = _refused(ssp_default, tmp_path, swaps={inst: fmu})
    why = rep["secondary_jet_refused"]
    assert f"component {inst!r} ({model}.fmu) carries no vehicle record" in why


def test_a_tampered_record_refuses_the_figure(ssp_default, built_fmus, tmp_path):
    """A record whose supply factor is negative: None, the field named."""
    src = built_fmus / "BleedPenaltyEngine.fmu"
    with zipfile.ZipFile(src) as z:
        doc = json.loads(z.read(f"resources/{RECORD_FILE}"))
    doc["secondary_supply"]["supply_pressure_factor"] = -1.0
    fmu = _fmu_with_record(src, tmp_path / src.name, json.dumps(doc).encode())
    rep = _refused(ssp_default, tmp_path, swaps={"bleed_penalty": fmu})
    assert "supply_pressure_factor = -1.0 is outside (0, 10]" in rep["secondary_jet_refused"]


def test_an_engine_efficiency_away_from_the_record_refuses_the_figure(ssp_default, tmp_path):
    """``--set engine.eta_c``: the engine re-calibrates its cycle; the record's cycle is
    not the one it runs, so the figure is refused, naming the parameter."""
    rep = _refused(ssp_default, tmp_path, parameters={"engine.eta_c": 0.72})
    why = rep["secondary_jet_refused"]
    assert "engine.eta_c = 0.72 differs from the 'CTAT' record's 0.7" in why


def _good() -> dict:
    from ftv.core.vehicle import load_vehicle
    from ftv.trim.jet_record import record_of

    return record_of(load_vehicle())


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.pop("cycle"), "'cycle' is not a table of numbers"),
        (lambda d: d["cycle"].pop("PR_max"), "'cycle' lacks ['PR_max']"),
        (lambda d: d["cycle"].update(extra=1.0), "has unknown ['extra']"),
        (lambda d: d["cycle"].update(PR_max="4"), "cycle.PR_max = '4' is not a number"),
        (lambda d: d["cycle"].update(PR_max=True), "cycle.PR_max = True is not a number"),
        (lambda d: d["cycle"].update(eta_c=1.5), "cycle.eta_c = 1.5 is outside (0, 1]"),
        (lambda d: d["cycle"].update(gamma_air=1.0), "gamma_air = 1.0 is outside (1, 1.66667]"),
        (lambda d: d["cycle"].update(dp_comb=-0.1), "cycle.dp_comb = -0.1 is outside [0, 0.5]"),
        (lambda d: d["secondary_supply"].update(tank_temperature_K=0), "tank_temperature_K = 0"),
        # found by a new user's trial: each gave a traceback, an infinite or a plausible
        # but unphysical figure
        (lambda d: d["cycle"].update(PR_max=10**400), "cycle.PR_max = 1000000000"),
        (lambda d: d["secondary_supply"].update(tank_temperature_K=1e308), "outside (0, 3000]"),
        (lambda d: d["secondary_supply"].update(supply_pressure_factor=1e300), "outside (0, 10]"),
        (lambda d: d["cycle"].update(cp_air=1e308), "cycle.cp_air = 1e+308 is outside (0, 20000]"),
        (lambda d: d["cycle"].update(PR_max=1e-300), "cycle.PR_max = 1e-300 is outside (1, 100]"),
        (lambda d: d["cycle"].update(EGT_max_K=1e300), "cycle.EGT_max_K = 1e+300 is outside"),
        (lambda d: d.update(version=2), "version 2, this ftv reads 1"),
        (lambda d: d.update(format="x"), "not an ftv-cosim.vehicle-record"),
        (lambda d: d.update(vehicle=""), "'vehicle' is not a printable name"),
        (lambda d: d.update(vehicle="a\nb"), "'vehicle' is not a printable name"),
    ],
)
def test_hostile_records_are_refused_naming_the_field(change, message):
    doc = _good()
    change(doc)
    with pytest.raises(RecordError) as err:
        parse_record(json.dumps(doc).encode(), "rec")
    assert message in str(err.value)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"\xff\xfe", "not UTF-8 JSON"),
        (b"{", "not UTF-8 JSON"),
        (b"[]", "not an ftv-cosim.vehicle-record"),
        (b'{"cycle": {"PR_max": NaN}}', "not an ftv-cosim.vehicle-record"),
        (b" " * 20000, "more than a record's 16384 bytes"),
        (b"[" * 6000 + b"]" * 6000, "not UTF-8 JSON"),  # (RecursionError in json.loads)
        (b'{"format": "ftv-cosim.vehicle-record", "cycle": ' + b"[" * 6000, "not UTF-8 JSON"),
    ],
)
def test_records_that_are_not_json_records_are_refused(data, message):
    with pytest.raises(RecordError) as err:
        parse_record(data, "rec")
    assert message in str(err.value)


def test_a_nan_in_a_record_is_refused():
    text = json.dumps(_good()).replace('"PR_max": 4.0', '"PR_max": NaN')
    with pytest.raises(RecordError, match="cycle.PR_max = nan is not a finite number"):
        parse_record(text.encode(), "rec")


def test_an_efficiency_one_ulp_away_is_named_with_its_digits(ssp_default, tmp_path):
    """``--set "engine.eta_c=70 %"`` gives 0.7000000000000001 (pint): the engine FMU
    re-calibrates at any difference, so the figure is refused; the message shows the two
    values apart (it said "0.7 differs from ... 0.7")."""
    rep = _refused(ssp_default, tmp_path, parameters={"engine.eta_c": 0.7000000000000001})
    why = rep["secondary_jet_refused"]
    assert "engine.eta_c = 0.7000000000000001 differs from the 'CTAT' record's 0.7 " in why


def test_a_figure_the_cycle_cannot_give_says_why(ssp_default, built_fmus, tmp_path):
    """A record in range whose cycle the engine's point cannot be computed from (a
    pressure ratio of 1.01, the compressor does nothing): the figure is None and
    ``secondary_jet_refused`` names the engine and the cause (it was None with no reason)."""
    src = built_fmus / "TwinEngine.fmu"
    with zipfile.ZipFile(src) as z:
        doc = json.loads(z.read(f"resources/{RECORD_FILE}"))
    doc["cycle"]["PR_max"] = 1.01
    fmu = _fmu_with_record(src, tmp_path / src.name, json.dumps(doc).encode())
    with CoSimSystem(ssp_default, "default", swaps={"engine": fmu}) as s:
        rep = api.report(api.trim_phase(s, "cruise", V=V))
    assert rep["feasible"] and rep["secondary_jet_thrust_N"] == [None, None]
    why = rep["secondary_jet_refused"]
    assert why.startswith("engine L: ") and "'CTAT' record's cycle" in why
    line = [ln for ln in api.format_report(rep).splitlines() if "secondary jet momentum" in ln]
    assert line == [line[0]] and line[0].endswith(": not given: " + why)
