"""The turn radius of a trim: the closed form of a coordinated level turn, and a straight
path where the turn rate is round-off (issue 30's study: bank 0 printed radii of 1e16 to
1e20 m, the quotient of a turn rate the trim solves to zero within its tolerance).

A level coordinated turn (wind-axis bank mu, no side force: fy_wind = 0) holds the specific
force in the wind x-z plane, so its vertical part balances g and its horizontal part is the
centripetal acceleration: chi_dot = g tan(mu) / V, R = V^2 / (g tan(mu)), whatever the
airframe (a hand calculation, independent of the trim code).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from ftv.core.environment.atmosphere import G0
from ftv.master.system import CoSimSystem
from ftv.trim import api

V = 80.0  # m/s (the case-study 288 km/h)


@pytest.mark.parametrize("bank_deg", [15.0, 30.0, 45.0])
def test_turn_radius_is_the_coordinated_turn_closed_form(ssp_default, bank_deg):
    mu = math.radians(bank_deg)
    with CoSimSystem(ssp_default) as s:
        rep = api.report(api.trim_phase(s, "turn", V=V, bank=mu))
    assert rep["feasible"]
    # the residuals are solved to 1e-10 m/s^2: R to ~1e-10 relative; 1e-8 stated
    assert rep["radius_m"] == pytest.approx(V**2 / (G0 * math.tan(mu)), rel=1e-8)
    assert rep["turn_rate_deg_s"] == pytest.approx(math.degrees(G0 * math.tan(mu) / V), rel=1e-8)


def test_bank_zero_is_a_straight_path(ssp_default):
    with CoSimSystem(ssp_default) as s:
        res = api.trim_phase(s, "turn", V=V, bank=0.0)
        rep = api.report(res)
    assert rep["feasible"]
    # the turn rate is zero within the trim's tolerance, not exactly: its quotient was 1e20 m
    assert abs(res.condition.chi_dot * V) <= 1e-10
    assert rep["radius_m"] == math.inf
    assert "radius = infinite" in api.format_report(rep)


def test_cli_prints_no_round_off_radius(ssp_default):
    def run(*extra):
        cmd = [sys.executable, "-m", "ftv.launch", "trim", "turn", "--ssp", str(ssp_default)]
        return subprocess.run([*cmd, *extra], capture_output=True, text=True, check=True).stdout

    text = run("--bank", "0 deg")
    assert "radius = infinite" in text and "e+" not in text.split("radius")[1].splitlines()[0]
    rep = json.loads(run("--bank", "0 deg", "--json"))  # (Python's JSON reads Infinity)
    assert rep["radius_m"] == math.inf
