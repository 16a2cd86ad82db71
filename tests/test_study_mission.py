"""Mission sweeps through the study runner (issue 16 section 3): studies/mission_sweep.toml
flown in-process, each row against the sizing.json of the same mission flown directly."""

from __future__ import annotations

import csv
import json
import re
import shutil

import pytest

from tests.conftest import ROOT
from tests.test_closed_loop import ssp_cl  # noqa: F401 - the closed-loop SSP fixture

COLUMNS = {  # table header -> sizing.json total key
    "secondary_air [kg]": "secondary_air_kg",
    "peak_secondary_flow [kg/s]": "peak_secondary_flow_kg_s",
    "peak_supply_power [W]": "peak_supply_power_W",
    "tank_volume [L]": "tank_volume_L",
    "tank_loaded_mass [kg]": "tank_loaded_mass_kg",
    "compressor_battery_mass [kg]": "compressor_battery_mass_kg",
    "bleed_extra_fuel [kg]": "bleed_extra_fuel_kg",
}


@pytest.fixture(scope="module")
def sweep_files(ssp_cl, tmp_path_factory):  # noqa: F811
    """The shipped spec and mission, the mission's SSP pointed at the test build."""
    d = tmp_path_factory.mktemp("mission_sweep")
    (d / "missions").mkdir()
    (d / "studies").mkdir()
    mission = (ROOT / "missions" / "short.toml").read_text()
    mission = re.sub(r'^ssp = ".*"$', f'ssp = "{ssp_cl.as_posix()}"', mission, flags=re.M)
    (d / "missions" / "short.toml").write_text(mission)
    shutil.copy(ROOT / "studies" / "mission_sweep.toml", d / "studies")
    return d


@pytest.fixture(scope="module")
def sweep(sweep_files, tmp_path_factory):
    from ftv.study.runner import run_study

    out = tmp_path_factory.mktemp("sweep_out") / "out"
    summary = run_study(sweep_files / "studies" / "mission_sweep.toml", out, workers=0,
                        progress=False)  # fmt: skip
    with open(out / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return summary, rows, out


def test_each_row_is_the_sizing_of_the_mission_flown_directly(sweep, sweep_files, ssp_cl, tmp_path):  # noqa: F811
    from ftv.mission.fly import fly_mission_file

    summary, rows, out = sweep
    assert summary["state"] == "complete" and summary["counts"]["ok"] == 3
    banks = [float(r["turn.bank [deg]"]) for r in rows]
    assert banks == [20.0, 30.0, 40.0]
    assert all(r["status"] == "ok" and r["complete"] == "true" for r in rows)
    # each point flies on a system of its own: three loads, each timed (no "0 loads, 0 s")
    assert summary["system_loads"] == 3 and summary["load_s"] > 0.0
    side = json.loads((out / "study.json").read_text())
    units = {c["header"]: c.get("unit") for c in side["columns"]}
    assert "secondary_air [kg]" in units and "tank_volume [L]" in units
    # a second path: the mission file edited by hand (bank 40 deg) and flown with ftv.mission
    text = (sweep_files / "missions" / "short.toml").read_text()
    assert 'bank = "30 deg"' in text
    edited = tmp_path / "short40.toml"
    edited.write_text(text.replace('bank = "30 deg"', 'bank = "40 deg"'))
    res = fly_mission_file(edited, tmp_path / "direct", progress=False)
    doc = json.loads((tmp_path / "direct" / "sizing.json").read_text())
    assert res.complete and doc["complete"]
    for header, key in COLUMNS.items():
        assert float(rows[2][header]) == pytest.approx(doc["total"][key], rel=1e-9, abs=1e-12)
    assert int(rows[2]["flown_rows [1]"]) == res.rows


def test_peak_secondary_flow_grows_with_the_bank(sweep):
    """A level turn at bank phi needs the load factor n = 1/cos(phi): more lift, a higher
    angle of attack and a larger nose-up trim moment from the vectored thrust, hence more
    secondary flow at the same speed (and, with it, a larger compressor power)."""
    _, rows, _ = sweep
    flow = [float(r["peak_secondary_flow [kg/s]"]) for r in rows]
    power = [float(r["peak_supply_power [W]"]) for r in rows]
    assert flow[0] < flow[1] < flow[2]
    assert power[0] < power[1] < power[2]
    # the heading change is fixed: the turn rate g tan(phi)/V shortens the turn, so fewer
    # rows are flown at the higher bank
    n = [int(r["flown_rows [1]"]) for r in rows]
    assert n[0] > n[1] > n[2]


@pytest.mark.parametrize(
    "inputs, message",
    [
        ('"turn.bnak" = { values = ["20 deg"] }', "did you mean 'turn.bank'"),
        ('"loiter.speed" = { values = ["70 m/s"] }', "sweepable: launch.speed"),
        ('"turn.bank" = { values = ["20 m/s"] }', "does not convert to rad"),
        ('"turn.bank" = { from = "0 deg", to = "9 deg", distribution = "uniform" }',
         "not random"),
    ],
)  # fmt: skip
def test_bad_sweep_is_refused_naming_the_valid_names(sweep_files, inputs, message):
    from ftv.study.load import load_spec
    from ftv.study.spec import StudySpecError

    spec = sweep_files / "studies" / "bad.toml"
    spec.write_text(f'[mission]\nfile = "../missions/short.toml"\n[inputs]\n{inputs}\n')
    with pytest.raises(StudySpecError, match=re.escape(message)):
        load_spec(spec)
