"""The fmpy master on the composed CTAT system: accuracy against a monolithic integration
of the same equations, swaps, and the errors promised for bad systems."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ftv.core.models.ctat import CTATModel
from ftv.core.models.rigid_body import STATE_NAMES
from ftv.master.errors import MasterError
from ftv.master.ssd import SSDError
from ftv.master.system import CoSimSystem
from ftv.trim import api

REC = [f"airframe.{n}" for n in STATE_NAMES]


@pytest.fixture(scope="module")
def trimmed(ssp_default):
    """The 288 km/h cruise trim of the external-air variant, and a perturbed start."""
    with CoSimSystem(ssp_default, "external-air") as s:
        res = api.trim_phase(s, "cruise", V=80.0)
    assert res.feasible
    return res


def _cosim(ssp_dir, res, x0, h, T=15.0):
    with CoSimSystem(ssp_dir, "external-air") as s:
        plant = api.plant_for(s)
        plant.evaluate(x0, res.controls)
        out = s.simulate(T, h, record=REC, progress=False, initialized=True)
    return np.array(out["rows"])


def _monolithic(res, x0, T=15.0):
    model = CTATModel(bleed="external")
    jet = model.jet
    N0 = [jet.N_cmd(res.controls["throttle_L"]), jet.N_cmd(res.controls["throttle_R"])]
    return solve_ivp(model.rhs(res.controls), (0, T), [*x0, *N0], method="DOP853",
                     rtol=1e-10, atol=1e-10, dense_output=True)  # fmt: skip


def test_cosimulation_converges_to_the_monolithic_integration(ssp_default, trimmed):
    """A disturbed cruise (u + 3 m/s, theta + 1 deg, q + 2 deg/s): the co-simulation with
    a zero-order hold of the propulsive loads differs from the monolithic integration by
    O(h) (first order, the master's promise), and by < 1e-3 m/s, 1e-3 deg at h = 10 ms
    over 15 s (measured: 4.5e-4 m/s, 5.0e-4 deg, 6 mm of altitude)."""
    x0 = list(trimmed.state)
    x0[0] += 3.0
    x0[7] += math.radians(1.0)
    x0[4] += math.radians(2.0)
    ref = _monolithic(trimmed, x0)
    errs = {}
    for h in (0.04, 0.02, 0.01):
        rows = _cosim(ssp_default, trimmed, x0, h)
        t = rows[:, 0]
        y = ref.sol(t)[:12].T
        du = np.max(np.abs(rows[:, 1] - y[:, 0]))
        dth = np.max(np.abs(rows[:, 8] - y[:, 7]))
        errs[h] = (du, dth)
    # first order: halving the step about halves the error
    for a, b in ((0.04, 0.02), (0.02, 0.01)):
        assert 1.6 < errs[a][0] / errs[b][0] < 2.6, errs
        assert 1.6 < errs[a][1] / errs[b][1] < 2.6, errs
    du, dth = errs[0.01]
    assert du < 1e-3 and math.degrees(dth) < 1e-3, errs


def test_trimmed_cruise_stays_put(ssp_default, trimmed):
    rows = _cosim(ssp_default, trimmed, trimmed.state, 0.01, T=15.0)
    assert np.max(np.abs(rows[:, 1] - trimmed.state[0])) < 1e-6
    assert np.max(np.abs(rows[:, 12] - trimmed.state[11])) < 1e-5


def test_swapping_the_bleed_penalty_changes_what_it_should(ssp_default, trimmed):
    keys_map = [f"coflow_map.{n}" for n in ("alpha_T_L", "beta_T", "ms_total_L")]
    keys_engine = ["engine.thrust_L", "engine.fuel_flow", "bleed_penalty.thrust_factor_L"]
    vals = {}
    for variant in ("external-air", None):
        with CoSimSystem(ssp_default, variant) as s:
            plant = api.plant_for(s)
            plant.evaluate(trimmed.state, trimmed.controls)
            vals[variant] = ([s.get(k) for k in keys_map], [s.get(k) for k in keys_engine])
    assert vals["external-air"][0] == vals[None][0]  # the map: bit-identical
    assert vals["external-air"][1][2] == 1.0 and vals[None][1][2] < 0.9  # the penalty
    assert vals[None][1][0] < vals["external-air"][1][0]  # less thrust at that throttle


def test_swap_from_the_command_line_equals_the_variant(ssp_default, built_fmus, trimmed):
    with CoSimSystem(
        ssp_default, swaps={"bleed_penalty": built_fmus / "BleedPenaltyExternal.fmu"}
    ) as s:  # noqa: E501
        a = api.trim_phase(s, "cruise", V=80.0)
    assert a.controls == pytest.approx(trimmed.controls, abs=1e-10)


def test_swap_with_other_connectors_is_refused(ssp_default, built_fmus):
    with pytest.raises(MasterError, match=r"swap coflow_map=.*TwinEngine\.fmu.*ms_pitch_L"):
        CoSimSystem(ssp_default, swaps={"coflow_map": built_fmus / "TwinEngine.fmu"})
    with pytest.raises(MasterError, match="no component 'wing'"):
        CoSimSystem(ssp_default, swaps={"wing": built_fmus / "TwinEngine.fmu"})


def _copy(ssp_dir, tmp_path):
    d = tmp_path / "ssp"
    shutil.copytree(ssp_dir, d)
    return d


def test_bad_systems_give_errors_naming_the_thing(ssp_default, tmp_path):
    d = _copy(ssp_default, tmp_path)
    ssd = d / "SystemStructure.ssd"
    text = ssd.read_text()
    ssd.write_text(text.replace("</ssd:System>", "", 1))
    with pytest.raises(SSDError, match=r"SystemStructure\.ssd:\d+: not well-formed"):
        CoSimSystem(d)
    ssd.write_text(text.replace('endConnector="F_x"', 'endConnector="F_q"'))
    with pytest.raises(SSDError, match=r"airframe\.F_q, which does not exist"):
        CoSimSystem(d)
    ssd.write_text(text)
    (d / "resources" / "FTVNozzle.fmu").unlink()
    with pytest.raises(MasterError, match=r"'nozzle'.*FTVNozzle\.fmu not found.*build_fmus"):
        CoSimSystem(d)
    with pytest.raises(MasterError, match=r"variant 'no-such'.*external-air"):
        CoSimSystem(ssp_default, "no-such")
    with pytest.raises(MasterError, match=r"no variable 'mass'"):
        with CoSimSystem(ssp_default, parameters={"airframe.mass": 3.0}) as s:
            s.initialize()


def test_parameter_override_with_unit(ssp_default):
    with CoSimSystem(ssp_default, parameters={"airframe.m": "50000 g"}) as s:
        s.initialize()
        assert s.get("airframe.m") == pytest.approx(50.0)


def test_cli_simulate_writes_csv_with_units_and_json(ssp_default, tmp_path):
    out = tmp_path / "r.csv"
    cmd = [
        sys.executable,
        "-m",
        "ftv.cli",
        "simulate",
        str(ssp_default),
        "--variant",
        "external-air",
        "--stop-time",
        "0.5",
        "--step",
        "0.01",
        "--out",
        str(out),
        "--json",
    ]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)
    assert summary["steps"] == 50 and "airframe.u" in summary["final"]
    header = out.read_text().splitlines()[0].split(",")
    assert header[0] == "time [s]" and "airframe.u [m/s]" in header
    assert "engine.thrust_L [N]" in header
    assert not out.with_name("r.csv.partial").exists()
    bad = subprocess.run(cmd[:5] + ["--step", "-1"], capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert bad.returncode == 2 and "communication step must be positive" in bad.stderr
    assert "Traceback" not in bad.stderr
