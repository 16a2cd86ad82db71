"""Declared output ranges (issue 29 section 2): every connection of every variant feeds an
input that declares a range from an output that declares one too, and each declared
output range holds.

* The connections are read from each variant's .ssd as the build writes it, the ranges
  from the FMUs' modelDescription.xml (fmpy's reader): the connections still feeding an
  unranged output into a ranged input are listed with the reason (none now: 34 per
  variant before the output ranges), and so are those whose output range is wider than
  the input's (the input's range is the flight envelope or a table's end, refused at the
  input, naming it: the reason is stated for each).
* The ranges are checked against flights, not against themselves: every ranged output of
  a kicked closed-loop flight and of a kicked open-loop flight lies in its declared range
  at every step, and the limits that make the Controls' and the Autopilot's ranges true
  refuse what would break them.
"""

from __future__ import annotations

import json
import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from ftv.autopilot.ssp import CLOSED_LOOP_VARIANTS
from ftv.ssp.system import VARIANTS

SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"

#: connections with no declared output range into a ranged input, and why (empty: none)
UNRANGED: dict[tuple[str, str], str] = {}

#: output ranges wider than the input's: (output, input) -> why the input refuses the rest
WIDER = {
    ("Airframe.h", "TwinEngine.h"): "ISA range -500 .. 20000 m; the engine cycle's flight "
    "envelope ends at 3000 m (the engine refuses above, naming its range)",
    ("Airframe.h", "BleedPenaltyEngine.h"): "the engine's flight envelope, as TwinEngine's",
    ("Airframe.h", "BleedPenaltyExternal.h"): "the slot contract's flight envelope",
    ("Airframe.V", "TwinEngine.V"): "a speed is >= 0 m/s; the cycle's envelope ends at 195 m/s",
    ("Airframe.V", "BleedPenaltyEngine.V"): "the engine's flight envelope, as TwinEngine's",
    ("Airframe.V", "BleedPenaltyExternal.V"): "the slot contract's flight envelope",
    ("CoflowMapQuadratic.alpha_T_{s}", "FTVNozzle{net}.alpha_T_{s}"): "the slot contract "
    "bounds a deflection by +-pi/2; the nozzle model is valid to +-1.2 rad (the maps give "
    "at most delta_max = 30 deg, coflow.toml)",
    ("CoflowMapTabulated.alpha_T_{s}", "FTVNozzle{net}.alpha_T_{s}"): "as the quadratic map's",
    ("CoflowMap{map}.beta_T", "FTVNozzle{net}.beta_T"): "as alpha_T",
    ("CoflowMap{map}.ms_total_{s}", "BleedPenaltyEngine.ms_total_{s}"): "|pitch| + |yaw| "
    "of ratios bounded only below by the contract; the engine-bleed tables end at 0.29",
    ("CoflowMap{map}.ms_total_{s}", "BleedPenaltyExternal.ms_total_{s}"): "as above; the "
    "external supply is modelled up to 1",
    ("BleedPenalty{bleed}.bleed_fraction_{s}", "TwinEngine.bleed_fraction_{s}"): "a fraction "
    "is 0 .. 1; the engine's bleed tables end at 0.3",
    ("BleedPenalty{bleed}.fuel_factor_{s}", "TwinEngine.fuel_factor_{s}"): "a factor is >= 0; "
    "the engine accepts up to 3",
}


def _expand(pattern: str) -> set[str]:
    out = {pattern}
    for key, values in (("{s}", "LR"), ("{net}", ("", "Net")),
                        ("{map}", ("Quadratic", "Tabulated")),
                        ("{bleed}", ("Engine", "External"))):  # fmt: skip
        out = {p.replace(key, v, 1) for p in out for v in values} if key in pattern else out
    return out


_WIDER = {(a, b): why for (pa, pb), why in WIDER.items() for a in _expand(pa) for b in _expand(pb)
          if a.rsplit("_", 1)[-1] == b.rsplit("_", 1)[-1] or "{s}" not in pa}  # fmt: skip


@pytest.fixture(scope="module")
def ranges(built_fmus) -> dict[str, dict[str, tuple]]:
    from fmpy import read_model_description

    def num(x):
        return None if x is None else float(x)

    out = {}
    for fmu in built_fmus.glob("*.fmu"):
        md = read_model_description(str(fmu))
        out[fmu.stem] = {v.name: (v.causality, num(v.min), num(v.max)) for v in md.modelVariables}
    return out


@pytest.fixture(scope="module")
def ssd_dir(built_fmus, tmp_path_factory) -> Path:
    from ftv.autopilot.ssp import write_closed_loop_variants
    from ftv.ssp.write import write_ssp_directory

    d = tmp_path_factory.mktemp("ranges_ssp")
    write_ssp_directory(built_fmus, d, initial_state={"u_0": 80.0, "h_0": 0.0})
    shutil.copy2(Path(__file__).parents[1] / "ssp" / "resources" / "CTAT_autopilot.ssv",
                 d / "resources")  # fmt: skip
    write_closed_loop_variants(d, built_fmus)
    return d


def _connections(path: Path):
    root = ET.parse(path).getroot()
    model = {c.get("name"): Path(c.get("source")).stem for c in root.iter(f"{SSD}Component")}
    for c in root.iter(f"{SSD}Connection"):
        yield (f"{model[c.get('startElement')]}.{c.get('startConnector')}",
               f"{model[c.get('endElement')]}.{c.get('endConnector')}")  # fmt: skip


def test_every_ranged_input_is_fed_by_a_ranged_output(ranges, ssd_dir):
    unranged, wider, n = {}, {}, 0
    files = sorted(ssd_dir.glob("*.ssd"))
    assert len(files) == len(VARIANTS) + len(CLOSED_LOOP_VARIANTS)
    for ssd in files:
        for a, b in _connections(ssd):
            n += 1
            (ma, va), (mb, vb) = a.split("."), b.split(".")
            _, alo, ahi = ranges[ma][va]
            _, blo, bhi = ranges[mb][vb]
            if (blo, bhi) == (None, None):
                continue
            if (alo, ahi) == (None, None):
                unranged.setdefault((a, b), []).append(ssd.stem)
            elif (blo is not None and (alo is None or alo < blo)) or (
                bhi is not None and (ahi is None or ahi > bhi)
            ):
                wider.setdefault((a, b), []).append(ssd.stem)
    print(f"\n{n} connections in {len(files)} variants; unranged into ranged: "
          f"{sum(map(len, unranged.values()))}; output range wider than the input's: "
          f"{sum(map(len, wider.values()))} ({len(wider)} distinct)")  # fmt: skip
    for key in sorted(wider):
        print(f"  {key[0]} -> {key[1]}: {_WIDER.get(key, '(no reason given)')}")
    assert {k: v for k, v in unranged.items() if k not in UNRANGED} == {}
    assert sorted(k for k in wider if k not in _WIDER) == []


def _flight_stays_in_range(ranges, archive, variant, kick, seconds=3.0):
    from ftv.master.system import CoSimSystem

    with CoSimSystem(archive, variant, parameters=kick) as s:
        model = {c.name: c.path.stem for c in s.components}
        keyed = {}
        for n, _ in s.output_names():
            comp, var = n.split(".", 1)
            _, lo, hi = ranges[model[comp]][var]
            if (lo, hi) != (None, None):
                keyed[n] = (lo, hi)
        res = s.simulate(seconds, 0.01, record=list(keyed), progress=False)
    names, rows = res["names"], res["rows"]
    bad = []
    for row in rows:
        for n, v in zip(names, row[1:], strict=True):  # (row[0]: the time)
            lo, hi = keyed[n]
            if (lo is not None and v < lo) or (hi is not None and v > hi):
                bad.append((n, v, lo, hi))
    return len(keyed), len(rows), bad


@pytest.mark.parametrize("variant", ["default", "closed-loop"])
def test_kicked_flights_stay_in_the_declared_output_ranges(ranges, ctat_ssp, variant):
    # a pitch-rate kick of 0.2 rad/s (11 deg/s): the autopilot saturates its commands
    n, rows, bad = _flight_stays_in_range(ranges, ctat_ssp, variant, {"airframe.q_0": 0.2})
    print(f"\n{variant}: {n} ranged outputs x {rows} rows checked")
    assert n >= 30 and rows >= 300
    assert bad == []


def test_the_limits_behind_the_command_ranges_refuse_what_breaks_them():
    from ftv.core.autopilot import GainSchedule, ScheduleError, default_schedule_text

    sys_path = str(Path(__file__).parents[1] / "components")
    sys.path.insert(0, sys_path)
    try:
        from controls_fmu import parse_schedule
    finally:
        sys.path.remove(sys_path)
    assert parse_schedule("0 0.5 0.5 0.1 0.1 0; 2 1 1 -1 -1 1")[1] == (2.0, [1, 1, -1, -1, 1])
    with pytest.raises(ValueError, match=r"throttle_R = 1\.2 is outside \[0, 1\]"):
        parse_schedule("0 0.5 1.2 0 0 0")
    with pytest.raises(ValueError, match=r"ms_yaw = nan is outside \[-1, 1\]"):
        parse_schedule("0 0.5 0.5 0 0 nan")
    data = json.loads(default_schedule_text())
    GainSchedule(data)
    with pytest.raises(ScheduleError, match="throttle_limits"):
        GainSchedule(dict(data, throttle_limits=[0.0, 1.2]))
    with pytest.raises(ScheduleError, match="r_max"):
        GainSchedule(dict(data, r_max=1.5))
