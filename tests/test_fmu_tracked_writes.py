"""Tracked writes in the FMU base class (issue 30): an input or parameter is checked at the
first check point after it was written, not every one at every check point; and the FMU
state copies plain values without ``deepcopy``.

The reference is the path it replaced, kept behind ``FTV_FMU_CHECK_ALL=1`` (every input
and parameter checked at every check point): the same FMI calls on an instance of each
path give the same returns, values and log messages, call by call, over random call
sequences full of refused values; a trim through the FMUs gives the same bits. The
refusals a user sees are also checked against messages written out by hand, and the
state copy against ``copy.deepcopy``.
"""

from __future__ import annotations

import copy
import gc
import math
import random
import sys
from pathlib import Path

from ftv.core.fmi.slave import FtvSlave, Var
from ftv.core.fmi.state import copy_state

ROOT = Path(__file__).resolve().parent.parent


class Probe(FtvSlave):
    """Every kind of checked variable: Real inputs with and without a range, a ranged
    Integer input, a Boolean input; tunable and fixed Real parameters with ranges, a
    ranged Integer parameter, Boolean and String parameters. ``initialize`` and
    ``outputs`` read all of them."""

    model_name = "FtvTestProbe"
    description = "checks of every kind of variable (tests/test_fmu_tracked_writes.py)"
    variables = (
        Var("u", "input", start=0.0, unit="1", range=(-1.0, 1.0), description="ranged"),
        Var("w", "input", start=0.0, unit="1", description="no range: only finite"),
        Var("mode", "input", type=int, start=1, range=(0, 2), description="ranged Integer"),
        Var("flag", "input", type=bool, start=False, description="not checked"),
        Var("gain", "parameter", "tunable", start=1.0, unit="1", range=(0.0, 10.0),
            description="tunable, ranged"),
        Var("tau", "parameter", start=0.5, unit="s", range=(1e-3, None),
            description="fixed, open above"),
        Var("n", "parameter", type=int, start=2, range=(1, 5), description="fixed Integer"),
        Var("on", "parameter", type=bool, start=True, description="a Boolean parameter"),
        Var("label", "parameter", type=str, start="p", description="a String parameter"),
        Var("y", "output", unit="1", depends_on=(), description="the state"),
        Var("e", "output", unit="1", depends_on=("u", "w", "mode", "flag"),
            description="gain u + w + mode + flag + y"),
    )  # fmt: skip

    def initialize(self, t0: float) -> None:
        self.x = self.tau * self.n + (0.5 if self.on else 0.0) + len(self.label)
        self.history = [self.x]

    def outputs(self, t: float) -> None:
        self.y = self.x
        self.e = self.gain * self.u + self.w + self.mode + self.flag + self.x

    def step(self, t: float, dt: float) -> None:
        self.x += dt * (self.gain * self.u + self.w - self.x / self.tau)
        self.history.append(self.x)


_VR = {s.name: s.vr for s in Probe._ftv_table}
_REAL = ("u", "w", "gain", "tau", "y", "e")
#: values of the Real inputs and parameters: in range (most), at a bound, within rounding
#: of a bound (taken as the bound), outside, NaN, infinite
_REAL_VALUES = {
    "u": (0.3, -0.2, 0.7, -1.0, 1.0, 1.0 + 2e-16, -1.0 - 4e-16, 1.5, -3.0, math.nan, math.inf),
    "w": (2.5, -7.0, 0.1, 3.0, 1e300, math.nan, -math.inf),
    "gain": (0.0, 10.0, 3.0, 0.5, 2.0, 10.0 + 1e-15, 11.0, -0.1, math.nan),
    "tau": (1e-3, 0.25, 0.5, 2.0, 1e-3 * (1 - 1e-16), 1e-4, 0.0, math.inf),
}


def _instance(monkeypatch, check_all: bool) -> Probe:
    if check_all:
        monkeypatch.setenv("FTV_FMU_CHECK_ALL", "1")
    else:
        monkeypatch.delenv("FTV_FMU_CHECK_ALL", raising=False)
    inst = Probe(instance_name="probe", resources=None)
    assert inst._ftv_check_all is check_all
    return inst


def _look(inst: Probe, ret) -> tuple:
    """Everything a host could see after a call: what it returned, the values of the
    variables and the messages logged since the last look (taken off the queue)."""
    msgs = [(m.status, m.category, m.msg) for m in inst.log_queue]
    inst.log_queue.clear()
    values = [repr(getattr(inst, s.attr)) for s in Probe._ftv_table if hasattr(inst, s.attr)]
    return repr(ret), values, msgs, inst._ftv_phase, inst._ftv_failed


def _random_call(rng: random.Random, states: list, t: list):
    """One FMI call (a function of the instance), drawn at random."""
    kind = rng.choice("rrrrrriibsgggdddpq")
    if kind == "r":
        names = rng.sample(["u", "w", "gain", "tau"], rng.randint(1, 3))
        vals = [rng.choice(_REAL_VALUES[n]) for n in names]
        return lambda s: s.set_real([_VR[n] for n in names], vals)
    if kind == "i":
        names = rng.sample(["mode", "n"], rng.randint(1, 2))
        vals = [rng.choice((0, 1, 2, 1, 2, 3, -1, 5, 6)) for _ in names]
        return lambda s: s.set_integer([_VR[n] for n in names], vals)
    if kind == "b":
        name, val = rng.choice(["flag", "on"]), rng.random() < 0.5
        return lambda s: s.set_boolean([_VR[name]], [val])
    if kind == "s":
        val = rng.choice(["p", "probe"])
        return lambda s: s.set_string([_VR["label"]], [val])
    if kind == "g":
        names = rng.sample(_REAL, rng.randint(1, 4))
        return lambda s: s.get_real([_VR[n] for n in names])
    if kind == "d":
        t[0] += 0.01
        now = t[0]
        return lambda s: s.do_step(now, 0.01)
    if kind == "p":  # save a state of each instance (by the instance's id)
        states.append({})
        slot = states[-1]
        return lambda s: slot.setdefault(id(s), s._get_fmu_state()) and None
    if not states:
        return lambda s: None
    slot = rng.choice(states)
    return lambda s: s._set_fmu_state(slot[id(s)])


def _run_both(monkeypatch, seed: int) -> list[str]:
    """One random call sequence on both instances, compared call by call; the messages
    the tracked instance logged."""
    rng = random.Random(seed)
    tracked, ref = _instance(monkeypatch, False), _instance(monkeypatch, True)
    states: list = []
    t = [0.0]
    seen = []
    for s in (tracked, ref):
        s.setup_experiment(0.0)
        s.enter_initialization_mode()
    for k in range(160):
        if k == 40:
            call = lambda s: s.exit_initialization_mode()  # noqa: E731
        else:
            call = _random_call(rng, states, t)
        got = [_look(s, call(s)) for s in (tracked, ref)]
        assert got[0] == got[1], (seed, k)
        seen += [m.split(": ", 1)[1] for _, _, m in got[0][2]]
    return seen


def test_random_calls_refuse_and_answer_as_checking_everything(monkeypatch):
    """The same random FMI calls (values in, out of, and within rounding of a range,
    NaN, inf; reads, steps, states saved and restored) on an instance that tracks its
    writes and on one that checks every value at every check point (the reference):
    the same returns, values and log messages, call by call, over 40 sequences that
    refuse values of every kind."""
    seen = set()
    for seed in range(40):
        seen.update(_run_both(monkeypatch, seed))
    kinds = {
        "input 'u' = ": "is outside its range",
        "input 'mode' = ": "is outside its range",
        "input 'u' is ": "every input must be a finite number",
        "input 'w' is ": "every input must be a finite number",
        "parameter 'gain' = ": "is outside its range",
        "parameter 'tau' = ": "is outside its range",
        "parameter 'n' = ": "is outside its range",
        "parameter 'tau' is ": "it must be a finite number",
        "parameter 'gain' is ": "it must be a finite number",
        "parameter 'tau' is fixed": "set it before fmi2ExitInitializationMode",
    }
    for start, part in kinds.items():
        assert any(m.startswith(start) and part in m for m in seen), start


def test_a_parameter_written_after_a_read_is_seen_and_a_bad_one_refused():
    """Initialization mode, as a trim uses it: the airframe's initial state written,
    read, written again: each read gives the state just written (the outputs ``u`` and
    ``alpha = atan2(w, u)``, by hand). A parameter set out of its range is refused at
    the read after it (fmi2Error with the message below, written out by hand), at every
    later read and when initialization ends, until a value in range is written."""
    sys.path.insert(0, str(ROOT / "components"))
    try:
        from airframe_fmu import Airframe
    finally:
        sys.path.remove(str(ROOT / "components"))
    vr = {s.name: s.vr for s in Airframe._ftv_table}
    a = Airframe(instance_name="trim", resources=None)
    a.setup_experiment(0.0)
    a.enter_initialization_mode()
    read = [vr["u"], vr["alpha"]]
    for u, w in ((70.0, 4.0), (60.0, -3.0), (60.0, 2.0)):
        a.set_real([vr["u_0"], vr["w_0"]], [u, w])
        assert a.get_real(read) == [u, math.atan2(w, u)]
    a.set_real([vr["max_substep"]], [0.0])
    msg = "parameter 'max_substep' = 0.0 s is outside its range [1e-06, +inf] s"
    for _ in range(2):
        assert math.isnan(a.get_real(read)[0])
        assert [m.msg.split(": ", 1)[1] for m in a.log_queue if m.status >= 3] == [msg]
        a.log_queue.clear()
    a.set_real([vr["u_0"]], [65.0])  # another parameter written: still refused
    a.exit_initialization_mode()
    assert [m.msg.split(": ", 1)[1] for m in a.log_queue if m.status >= 3] == [msg]
    assert a._ftv_failed  # initialization failed: the instance cannot step
    b = Airframe(instance_name="trim2", resources=None)
    b.setup_experiment(0.0)
    b.enter_initialization_mode()
    b.set_real([vr["max_substep"]], [0.0])
    assert math.isnan(b.get_real(read)[0])
    b.set_real([vr["max_substep"]], [1e-6 * (1 - 2e-16)])  # rounding of the bound: taken
    b.log_queue.clear()
    u0, w0 = (Airframe._ftv_by_name[n].start for n in ("u_0", "w_0"))
    assert b.get_real(read) == [u0, math.atan2(w0, u0)] and b.max_substep == 1e-6
    assert not [m for m in b.log_queue if m.status >= 3]


class _Thing:
    def __init__(self, items):
        self.items = items


def test_state_copy_is_deepcopys():
    """``copy_state`` makes what ``copy.deepcopy`` makes: equal values, no mutable object
    shared with the original, objects shared between attributes still shared, the
    instance itself referenced, not copied; plain values kept as they are."""
    inst = object()
    shared = [1.0, 2.0]
    values = {
        "x": 1.5, "n": 3, "b": True, "s": "text", "none": None, "raw": b"\x00",
        "list": [0.1, [0.2, shared], (0.3, shared)],
        "again": shared,
        "tuple": (1.0, 2.0), "tuple_list": (1.0, shared),
        "dict": {"k": shared, (1, 2): [3.0]}, "set": {1, 2, "a"},
        "thing": _Thing([shared, inst]), "me": inst,
    }  # fmt: skip
    cycle: list = [1.0]
    cycle.append(cycle)
    values["cycle"] = cycle
    ours, ref = copy_state(values, inst), copy.deepcopy(values, {id(inst): inst})
    assert repr(ours) == repr(ref).replace(hex(id(ref["thing"])), hex(id(ours["thing"])))
    assert ours["x"] is values["x"] and ours["tuple"] is values["tuple"]
    assert ours["again"] is not shared and ours["again"] == shared
    assert ours["again"] is ours["list"][1][1] is ours["list"][2][1] is ours["dict"]["k"]
    assert ours["again"] is ours["tuple_list"][1] is ours["thing"].items[0]
    assert ours["me"] is inst and ours["thing"].items[1] is inst
    assert ours["cycle"][1] is ours["cycle"] and ours["cycle"] is not cycle
    assert ours["set"] == values["set"] and ours["set"] is not values["set"]
    ours["again"].append(3.0)
    assert shared == [1.0, 2.0]


def test_fmu_state_restores_every_component_bit_for_bit():
    """Each shipped component: stepped, its state saved, stepped on with other inputs,
    restored: every attribute that is state equals, bit for bit (repr of the whole
    value), what it held when the state was saved, twice over (a state restores any
    number of times); and the steps after a restore repeat those after the save."""
    sys.path.insert(0, str(ROOT / "components"))
    try:
        from airframe_fmu import Airframe
        from controls_fmu import Controls
        from twin_engine_fmu import TwinEngine
    finally:
        sys.path.remove(str(ROOT / "components"))
    for cls in (Airframe, TwinEngine, Controls):
        s = cls(instance_name="state", resources=None)
        s.setup_experiment(0.0)
        s.enter_initialization_mode()
        s.exit_initialization_mode()
        ins = [  # what a host changes: the Real inputs and tunable parameters
            v.vr
            for v in cls._ftv_table
            if v.type == "Real" and (v.causality == "input" or v.variability == "tunable")
        ]
        outs = [v.vr for v in cls._ftv_table if v.causality == "output" and v.type == "Real"]
        assert s.do_step(0.0, 0.01)
        s.get_real(outs)
        state = s._get_fmu_state()

        def held(s=s):
            return {k: repr(v) for k, v in s.__dict__.items() if k not in s._ftv_infra}

        saved = held()
        runs = []
        for _ in range(3):
            s.set_real(ins, [0.9 * v for v in s.get_real(ins)])
            run = [s.do_step(0.01 * k, 0.01) and s.get_real(outs) for k in range(1, 4)]
            runs.append(run)
            assert held() != saved, cls.__name__
            s._set_fmu_state(state)
            assert held() == saved, cls.__name__
        assert runs[0] == runs[1] == runs[2], cls.__name__


def _check_all_flags() -> list[bool]:
    """``_ftv_check_all`` of every live FtvSlave instance of the process (the FMUs'
    classes are the vendored core's: found by their attributes)."""
    flags = []
    for o in gc.get_objects():
        try:
            d = vars(o)
        except Exception:  # noqa: BLE001, S112 - an object without a __dict__
            continue
        if isinstance(d, dict) and "_ftv_pending_inputs" in d:
            flags.append(d["_ftv_check_all"])
    return flags


def test_a_trim_through_the_fmus_is_bit_for_bit_the_checking_everything_trim(
    ssp_default, monkeypatch
):
    """A cruise and a turn trim and a second of flight from the trim, through the FMUs
    of a system whose instances track their writes and of one whose instances check
    every value at every check point: the same bits, the same evaluations."""
    from ftv.master.system import CoSimSystem
    from ftv.trim import api

    runs = []
    for check_all in (False, True):
        if check_all:
            monkeypatch.setenv("FTV_FMU_CHECK_ALL", "1")
        else:
            monkeypatch.delenv("FTV_FMU_CHECK_ALL", raising=False)
        with CoSimSystem(ssp_default) as s:
            assert _check_all_flags().count(check_all) >= len(s.components) >= 6
            got = []
            for phase, kw in (("cruise", dict(V=80.0)), ("turn", dict(V=60.0, bank=0.5))):
                api.clear_warm_start(s)
                res = api.trim_phase(s, phase, **kw)
                got.append((res.z, res.state, res.controls, res.outputs, res.evaluations))
            out = s.simulate(s.time + 1.0, 0.01, progress=False, initialized=True)
            got.append(out["rows"])
        runs.append(got)
        gc.collect()
    assert len(runs[0][-1]) == 101 and runs[0][-1][-1] != runs[0][-1][0]
    assert runs[0][0][4] > 5
    assert repr(runs[0]) == repr(runs[1])
