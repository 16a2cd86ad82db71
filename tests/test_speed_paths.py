"""Fast paths give the same numbers as the full ones (issue 14): the scipy-free PCHIP of
the tabulated co-flow map against scipy's PchipInterpolator, bit for bit."""

import math

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from ftv.core.propulsion.coflow import TabulatedCoflowMap, pchip_coefficients
from ftv.core.vehicle import load_vehicle


@pytest.mark.parametrize("seed", range(6))
def test_pchip_coefficients_equal_scipys(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 30))
    x = np.cumsum(rng.uniform(0.01, 1.0, n))
    y = rng.normal(size=n) if seed % 2 else np.cumsum(rng.uniform(0.0, 1.0, n))
    if seed == 4:
        y[3:6] = y[3]  # flat run: zero slopes
    assert np.array_equal(pchip_coefficients(x, y), PchipInterpolator(x, y).c)


def test_tabulated_map_uses_scipys_pchip():
    """The map's cell coefficients are scipy's (so its angles and thrust ratios are the
    ones it gave with scipy), and its angles agree with scipy's evaluation to round-off."""
    m = TabulatedCoflowMap.from_vehicle(load_vehicle())
    ref = PchipInterpolator(m._r, m._d, extrapolate=False)
    assert np.array_equal(np.array(m._cd).T, ref.c)
    r = np.linspace(m.r_dead, m.r_max, 97)[1:-1]
    assert np.allclose([m.angle(float(v)) for v in r], ref(r), rtol=1e-14, atol=1e-16)


def test_recorder_rows_equal_direct_reads_bit_for_bit(ssp_default):
    """simulate() records the connected outputs from the values the propagation read; the
    rows equal those of one fmi2GetReal of every output per FMU and step, bit for bit."""
    import math

    from ftv.master.system import CoSimSystem
    from ftv.trim import api

    with CoSimSystem(ssp_default) as s:
        res = api.trim_phase(s, "cruise", V=80.0)
        x0 = list(res.state)
        x0[0] += 3.0
        x0[4] += math.radians(2.0)
        runs = []
        for direct in (False, True):
            if direct:
                s.recorder = s.vr_getter  # the per-FMU read of every recorded output
            api.plant_for(s).evaluate(x0, res.controls)
            out = s.simulate(s.time + 1.0, 0.01, progress=False, initialized=True)
            runs.append(out)
    a, b = runs
    assert a["names"] == b["names"] and len(a["names"]) > 40
    assert len(a["rows"]) == 101
    assert a["rows"] == b["rows"]
    assert a["rows"][-1] != a["rows"][0]


def test_parsed_vehicle_snapshot_equals_the_toml_and_is_used_only_for_its_text(
    tmp_path, monkeypatch
):
    """An FMU reads its vehicle from the build's JSON snapshot of the parsed TOML: the
    parameters (values, types, order) equal tomllib's; an edited TOML file is parsed again."""
    import shutil
    import tomllib

    from ftv.core import vehicle as V

    d = tmp_path / "ctat"
    shutil.copytree(V.CTAT_DIR, d)
    ref = V.load_vehicle(d)
    assert V.write_parsed_snapshot(d) == d / V.PARSED_SNAPSHOT
    calls = []
    real_loads = tomllib.loads
    monkeypatch.setattr(tomllib, "loads", lambda t: calls.append(t) or real_loads(t))
    fast = V.load_vehicle(d)
    assert calls == []  # every file from the snapshot
    assert list(fast.params.items()) == list(ref.params.items()) and fast.name == ref.name
    assert all(type(fast.value(k)) is type(ref.value(k)) for k in ref.params)
    # an edit of one file after the build: that file is parsed from its text, the rest not
    f = d / "engine.toml"
    f.write_text(f.read_text().replace("tau_spool = { value = ", "tau_spool = { value = 9"))
    edited = V.load_vehicle(d)
    assert len(calls) == 1
    assert edited["engine.tau_spool"].value != ref["engine.tau_spool"].value
    parsed = real_loads(f.read_text())["engine"]["tau_spool"]["value"]
    assert edited["engine.tau_spool"].value == parsed


def test_slave_batched_read_equals_per_variable_reads_bit_for_bit():
    """fmi2GetReal of an array of value references (one prepared getter per array) gives,
    bit for bit, the values of the variables read one at a time, and a bad value
    reference still fails that element only (NaN, an error logged)."""
    import math
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "components"))
    from twin_engine_fmu import TwinEngine

    # (the read plans are the class's: other tests of the session may have made some)
    before = set(TwinEngine._ftv_read_plans.get("Real", {}))
    s = TwinEngine(instance_name="batched", resources=None)
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    table = [v for v in TwinEngine._ftv_table if v.type == "Real"]
    vrs = [v.vr for v in table]
    for k in range(3):
        assert s.do_step(0.01 * k, 0.01)
        s.set_real([TwinEngine._ftv_by_name["throttle_L"].vr], [0.5 + 0.1 * k])
        batched = s.get_real(vrs)
        assert batched == s.get_real(vrs)  # the prepared getter, reused
        single = [s.get_real([vr])[0] for vr in vrs]
        direct = [float(getattr(s, v.attr)) for v in table]
        assert [x.hex() for x in batched] == [x.hex() for x in single]
        assert [x.hex() for x in batched] == [x.hex() for x in direct]
    # one prepared getter for the array read every step (the single reads have theirs)
    plans = TwinEngine._ftv_read_plans["Real"]
    assert tuple(vrs) in plans
    assert [k for k in plans if len(k) > 1 and k not in before] in ([tuple(vrs)], [])
    n_err = sum(m.status >= 3 for m in s.log_queue)
    mixed = s.get_real([vrs[0], 99999, vrs[1]])
    assert mixed[0] == batched[0] and math.isnan(mixed[1]) and mixed[2] == batched[1]
    assert sum(m.status >= 3 for m in s.log_queue) == n_err + 1


def test_slave_batched_write_sets_what_per_variable_writes_set():
    """fmi2SetReal of an array (its prepared plan) sets what the value-by-value path sets,
    raises the same flags (the outputs computed again), and a fixed parameter in the array
    is refused after initialization even once the plan is prepared."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "components"))
    from twin_engine_fmu import TwinEngine

    by = TwinEngine._ftv_by_name
    ins = [by[n].vr for n in ("throttle_L", "throttle_R", "V", "h")]
    thr = [by["thrust_L"].vr, by["thrust_R"].vr]
    fixed = [by["tau_spool"].vr, by["throttle_L"].vr]
    a = TwinEngine(instance_name="batched", resources=None)
    b = TwinEngine(instance_name="each", resources=None)
    for s in (a, b):
        s.setup_experiment(0.0)
        s.enter_initialization_mode()
        s.set_real(fixed, [0.7, 0.6])  # in initialization mode: allowed
        s.exit_initialization_mode()
    for k in range(3):
        vals = [0.5 + 0.1 * k, 0.55, 60.0 + k, 100.0]
        a.set_real(ins, vals)  # the prepared plan (after the first)
        for vr, v in zip(ins, vals, strict=True):
            b.set_real([vr], [v])
        assert a.get_real(thr) == b.get_real(thr)
        assert a.do_step(0.01 * k, 0.01) and b.do_step(0.01 * k, 0.01)
    n_err = sum(m.status >= 3 for m in a.log_queue)
    a.set_real(fixed, [0.9, 0.5])  # the same array once the FMU steps: refused, named
    assert a.tau_spool == 0.7
    assert sum(m.status >= 3 for m in a.log_queue) == n_err + 1
    assert "tau_spool" in a.log_queue[-1].msg


def test_batched_propagation_equals_per_variable_fmi_calls_bit_for_bit(ssp_default):
    """The master writes each FMU's connected inputs with one fmi2SetReal of prepared
    arrays and reads its outputs with one fmi2GetReal: after steps, every connected input
    the FMUs hold (read one variable at a time through fmpy) equals its source output
    (read so too) times the unit factor plus offset, bit for bit."""
    from ftv.master.system import CoSimSystem
    from ftv.trim import api

    with CoSimSystem(ssp_default) as s:
        res = api.trim_phase(s, "cruise", V=80.0)
        api.plant_for(s).evaluate(list(res.state), res.controls)
        s.simulate(s.time + 0.05, 0.01, progress=False, initialized=True)
        checked = 0
        for dst in s.components:
            for name, link in zip(dst.in_names, dst.in_links, strict=True):
                src = s.components[link.src]
                out = src.fmu.getReal([src.vr[src.out_names[link.src_slot]]])[0]
                held = dst.fmu.getReal([dst.vr[name]])[0]
                assert (out * link.factor + link.offset).hex() == held.hex(), (dst.name, name)
                assert src.out_val[link.src_slot].hex() == out.hex()
                checked += 1
        assert checked > 30


def _components_on_path():
    import sys
    from pathlib import Path

    path = str(Path(__file__).resolve().parent.parent / "components")
    if path not in sys.path:
        sys.path.insert(0, path)


def _started(cls, name):
    s = cls(instance_name=name, resources=None)
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    return s


def test_state_outputs_are_what_outputs_gives_bit_for_bit():
    """The outputs that depend on no input, computed alone (``state_outputs``: what a
    Gauss-Seidel master reads before it sets the inputs) are bit for bit the values the
    full ``outputs`` gives them: the airframe over random states in its aerodynamic
    envelope (and a hover below the air-data speed), the engines' spools; and they are
    exactly the outputs the FMU declares free of inputs (step mode: ``depends_on=()``;
    initialization: an ``initial_depends_on`` naming no input - the engines' spools there
    follow the throttle)."""
    import random

    _components_on_path()
    from airframe_fmu import Airframe
    from twin_engine_fmu import TwinEngine

    from ftv.core.models.rigid_body import STATE_NAMES

    air_data = {"alpha", "beta", "V", "Mach", "qbar", "gamma", "alpha_stall"}
    names = {
        mode: {Airframe._ftv_by_vr[vr].name for vr in vrs}
        for mode, vrs in Airframe._ftv_state_only.items()
    }
    assert list(names.values()) == [set(STATE_NAMES) | air_data] * 2
    eng = {
        m: {TwinEngine._ftv_by_vr[vr].name for vr in v}
        for m, v in TwinEngine._ftv_state_only.items()
    }
    assert sorted(map(sorted, eng.values())) == [[], ["spool_L", "spool_R"]]

    rng = random.Random(14)
    a = _started(Airframe, "state-only")
    cases = [
        [u := rng.uniform(20, 150), rng.uniform(-0.15, 0.15) * u, rng.uniform(-0.15, 0.5) * u,
         *(rng.uniform(-1, 1) for _ in range(3)), rng.uniform(-1.5, 1.5),
         rng.uniform(-1.4, 1.4), rng.uniform(-3, 3), rng.uniform(-1e3, 1e3),
         rng.uniform(-1e3, 1e3), rng.uniform(0, 3000)]
        for _ in range(40)
    ]  # fmt: skip
    cases += [[1e-4, 0, 0, 0, 0, 0, 0, 0.1, 0, 0, 0, 10.0], [40.0, 6.0, -5.0, *[0.0] * 9]]
    state_names = sorted(names["step mode"])
    for x in cases:
        a.x = [float(v) for v in x]
        a.F_x, a.F_z, a.M_y = rng.uniform(-60, 60), rng.uniform(-60, 60), rng.uniform(-5, 5)
        a.state_outputs(0.0)
        alone = [getattr(a, n).hex() for n in state_names]
        a.outputs(0.0)
        assert alone == [getattr(a, n).hex() for n in state_names], x
    e = _started(TwinEngine, "spools")
    e.N = [0.61, 0.97]
    e.state_outputs(0.0)
    assert (e.spool_L, e.spool_R) == (0.61, 0.97)


def test_a_host_reading_the_state_outputs_first_is_charged_for_them_alone():
    """Through the FMI calls: after fmi2DoStep (step mode) or a state written in
    initialization mode (a trim), reading only the input-free outputs runs no ``outputs``
    (no aerodynamics); the loads set then and every output read give, bit for bit, what a
    second instance gives that read every output right after the step and again after the
    loads (the eager order). The outputs after a step are computed when first read."""
    _components_on_path()
    from airframe_fmu import Airframe

    table = [v for v in Airframe._ftv_table if v.type == "Real" and v.causality == "output"]
    every = [v.vr for v in table]
    state = sorted(Airframe._ftv_state_only["step mode"])
    loads = [Airframe._ftv_by_name[n].vr for n in ("F_x", "F_z", "M_y")]
    lazy, eager = _started(Airframe, "lazy"), _started(Airframe, "eager")
    calls = []
    lazy.outputs = lambda t, full=lazy.outputs: (calls.append(t), full(t))[1]
    for k in range(4):
        values = [30.0 + k, -12.0 * k, 0.4 - 0.1 * k]
        for s in (lazy, eager):
            assert s.do_step(0.01 * k, 0.01)
        first = eager.get_real(every)  # the outputs at the new state with the old loads
        del calls[:]
        assert lazy.get_real(state) == [first[every.index(vr)] for vr in state]
        assert calls == []  # the state and air data alone
        for s in (lazy, eager):
            s.set_real(loads, values)
        got = lazy.get_real(every)
        assert len(calls) == 1
        assert [x.hex() for x in got] == [x.hex() for x in eager.get_real(every)]
        assert got != first  # the loads changed the feed-through outputs
    # initialization mode, as a trim writes it: the state, then the loads
    x0 = [Airframe._ftv_by_name[f"{n}_0"].vr for n in ("u", "w", "theta", "h")]
    lazy = Airframe(instance_name="lazy-init", resources=None)
    eager = Airframe(instance_name="eager-init", resources=None)
    calls = []
    lazy.outputs = lambda t, full=lazy.outputs: (calls.append(t), full(t))[1]
    for s in (lazy, eager):
        s.setup_experiment(0.0)
        s.enter_initialization_mode()
        s.set_real(x0, [70.0, 4.0, 0.05, 500.0])
    alpha = lazy.get_real([Airframe._ftv_by_name["alpha"].vr])[0]
    assert calls == [] and alpha == math.atan2(4.0, 70.0)  # the angle of attack, by hand
    for s in (lazy, eager):
        s.set_real(loads, [25.0, -3.0, 0.2])
    assert [x.hex() for x in lazy.get_real(every)] == [x.hex() for x in eager.get_real(every)]
    assert len(calls) == 1


@pytest.mark.parametrize("variant", ["default", "external-air"])
def test_the_loop_entry_and_start_fly_and_trim_as_the_plain_gauss_seidel_did(ssp_default, variant):
    """The master enters an algebraic loop by ``loop_entry_order`` and starts it from the
    values it holds (reading only members it never read in the mode). The plain
    Gauss-Seidel it replaced - index order, every member that stepped read first - flies
    the start point and a perturbed turn and trims the turn to the same bits, in as many
    evaluations: the loop stops at an exact fixed point wherever it starts."""
    from ftv.master.system import CoSimSystem
    from ftv.trim import api
    from tests.ssp_fixtures.plain_gauss_seidel import PlainGaussSeidel

    runs = []
    for cls in (CoSimSystem, PlainGaussSeidel):
        with cls(ssp_default, variant) as s:
            start = s.simulate(1.0, 0.01, progress=False)["rows"]
            res = api.trim_phase(s, "turn", V=60.0, bank=0.5)
            x0 = list(res.state)
            x0[0] += 2.0
            x0[4] += 0.05
            api.plant_for(s).evaluate(x0, res.controls)
            out = s.simulate(s.time + 1.0, 0.01, progress=False, initialized=True)
            runs.append((start, res.z, res.evaluations, out["rows"]))
    assert runs[0] == runs[1]
    assert len(runs[0][0]) == len(runs[0][3]) == 101 and runs[0][3][-1] != runs[0][3][0]
