"""The trim session (plant, warm starts, counters of one system) and the phase registry.

Checked against a second method: a warm-started trim against the cold trim of a fresh
session of another system (the same point: the same answer, fewer evaluations); the
refusals a session counts against the refusals the test itself catches; the registry's
bounds against the refusals of the command line and of the Python API.
"""

from __future__ import annotations

import math

import pytest

from ftv.master.system import CoSimSystem
from ftv.trim import api, phases
from ftv.trim.plant import PlantError
from ftv.trim.session import TrimSession, session_for

DEG = math.pi / 180


@pytest.fixture(scope="module")
def ssp(ssp_default):
    return ssp_default


def test_warm_start_gives_the_cold_answer_in_fewer_evaluations(ssp):
    with CoSimSystem(ssp, "external-air") as a, CoSimSystem(ssp, "external-air") as b:
        warm_session, cold_session = TrimSession(a), TrimSession(b)
        warm_session.trim_phase("turn", V=60.0, bank=28 * DEG)  # the neighbour in a sweep
        warm = warm_session.trim_phase("turn", V=60.0, bank=30 * DEG)
        cold = cold_session.trim_phase("turn", V=60.0, bank=30 * DEG)
        assert warm.feasible and cold.feasible
        assert warm.evaluations < cold.evaluations
        for k in ("alpha", "beta"):  # the trim is unique: both converge to it (tol 1e-10)
            assert getattr(warm.condition, k) == pytest.approx(getattr(cold.condition, k), abs=1e-8)
        for k, v in cold.controls.items():
            assert warm.controls[k] == pytest.approx(v, abs=1e-8)
        assert warm_session.trims == 2 and cold_session.trims == 1


def test_forgotten_warm_starts_and_a_flight_give_the_cold_trim_exactly(ssp):
    with CoSimSystem(ssp, "external-air") as a, CoSimSystem(ssp, "external-air") as b:
        ref = TrimSession(b).trim_phase("cruise", V=70.0)  # cold, on a fresh system
        s = TrimSession(a)
        first = s.trim_phase("cruise", V=90.0)
        s.clear_warm_starts()
        again = s.trim_phase("cruise", V=70.0)
        assert again.z == ref.z and again.evaluations == ref.evaluations
        plant = s.plant
        s.check_flight(first, 0.05, 0.01)  # the system steps: the next trim resets it
        assert a.mode == "stepping"
        after = s.trim_phase("cruise", V=70.0)
        assert s.plant is not plant and a.mode == "initialization"
        assert after.z == ref.z and after.evaluations == ref.evaluations  # no warm start


def test_session_counts_the_refusals_it_sees(ssp):
    with CoSimSystem(ssp, "default") as sys_:
        s = session_for(sys_)
        assert session_for(sys_) is s and session_for(s) is s
        res = api.trim_phase(sys_, "cruise", V=80.0)  # the functions use the system's session
        assert s.trims == 1 and api.plant_for(sys_) is s.plant
        n0, e0 = s.evaluations, s.plant_errors
        assert n0 >= res.evaluations
        caught = 0
        for ms in (0.5, 0.9, 0.0):  # more secondary flow than the engine bleed can give
            try:
                s.plant.evaluate(res.state, {**res.controls, "ms_pitch_L": ms, "ms_pitch_R": ms})
            except PlantError:
                caught += 1
        assert caught >= 1  # the bleed penalty refuses ms = 0.9 (its declared range)
        assert s.plant_errors - e0 == caught
        assert s.evaluations - n0 == 3
    assert session_for(sys_) is not s  # a closed system's session is gone


def test_the_registry_poses_each_phase_it_lists():
    assert phases.PHASES == ("transition", "cruise", "pullup", "turn")
    for name, p in phases.REGISTRY.items():
        assert set(p.required) <= set(p.inputs) <= set(phases.CONDITIONS)
        kw = {c.argument: c.default for c in phases.CONDITIONS.values()}
        kw.update(V=50.0, throttle=0.7)
        spec = phases.spec_of(name, **kw)
        spec.validate()
        assert spec.phase == name
    with pytest.raises(ValueError, match="choose from"):
        phases.spec_of("hover", V=1.0)


@pytest.mark.parametrize(
    ("option", "name", "inside", "outside", "bounds"),
    [
        ("--bank", "bank", 89.0, 90.0, "(-90, 90) deg"),  # the --help text's ranges
        ("--gamma", "gamma", 90.0, 90.5, "[-90, 90] deg"),
        ("--speed", "speed", 1000.0, 0.0, "(0, 1000] m/s"),
    ],
)
def test_the_cli_and_the_api_refuse_what_the_registry_bounds(option, name, inside, outside, bounds):
    from ftv.api import _plausible
    from ftv.cli import UsageError, build_parser, cmd_trim

    unit = phases.CONDITIONS[name].unit_shown
    to_si = DEG if unit == "deg" else 1.0
    assert _plausible(inside * to_si, name) == pytest.approx(inside * to_si)
    with pytest.raises(ValueError, match="outside the plausible range") as err:
        _plausible(outside * to_si, name)
    assert bounds in str(err.value)
    args = build_parser().parse_args(["trim", "turn", option, f"{outside}{unit}"])
    with pytest.raises(UsageError, match="outside the plausible range") as err:
        cmd_trim(args)  # refused before any FMU is loaded
    assert bounds in str(err.value)
