"""The master's parts on their own (no FMU): the propagation order against a second
method, value conversion against hand calculation, and the watchdog reporting what the
master told it it was calling."""

from __future__ import annotations

import itertools
import random
import threading
import time
from types import SimpleNamespace

import pytest
from fmpy.model_description import ScalarVariable

from ftv.master.errors import MasterError, StepTimeoutError
from ftv.master.graph import loop_entry_order, propagation_order, strongly_connected
from ftv.master.values import set_value
from ftv.master.watchdog import Calling, Watchdog


def _reach(succ):
    """Transitive closure by Floyd-Warshall (a method independent of Tarjan's)."""
    n = len(succ)
    r = [[i == j or j in succ[i] for j in range(n)] for i in range(n)]
    for k, i, j in itertools.product(range(n), repeat=3):
        r[i][j] = r[i][j] or (r[i][k] and r[k][j])
    return r


@pytest.mark.parametrize("seed", range(40))
def test_groups_are_the_mutual_reachability_classes_in_topological_order(seed):
    rng = random.Random(seed)
    n = rng.randint(1, 9)
    succ = [{j for j in range(n) if rng.random() < 0.25} for _ in range(n)]
    groups = strongly_connected(succ)
    r = _reach(succ)
    assert sorted(i for g in groups for i in g) == list(range(n))
    for g in groups:  # same group <=> each reaches the other
        for i in range(n):
            assert (i in g) == (r[g[0]][i] and r[i][g[0]])
    pos = {i: k for k, g in enumerate(groups) for i in g}
    for i in range(n):  # every edge between groups goes forward
        assert all(pos[j] >= pos[i] for j in succ[i])


def _member(outs, deps, links, step_deps=None, ins=None):
    """A stand-in component: its connected outputs, their dependencies in the current mode
    (and in step mode, if other), its input links ((source component, source slot), ...)
    and the names of those inputs (``ins``)."""
    depends = {n: set(deps.get(n, ())) for n in outs}
    step = depends if step_deps is None else {n: set(step_deps.get(n, ())) for n in outs}
    return SimpleNamespace(
        out_names=list(outs),
        depends=depends,
        depends_by_mode={"step": step},
        in_links=[SimpleNamespace(src=a, src_slot=k) for a, k in links],
        in_names=list(ins or ()),
    )


def _ctat_loop(init: bool):
    """The CTAT's loop written out: 0 a bleed penalty (every loop output feed-through),
    1 an engine (spool a state in step mode, every output feed-through at initialization),
    2 a component outside the loop."""
    bleed = _member(["tf", "b"], {"tf": {"spool", "mdot"}, "b": {"spool", "mdot"}},
                    [(1, 0), (1, 1)], ins=["spool", "mdot"])  # fmt: skip
    step = {"mdot": {"b"}, "thrust": {"tf"}}
    now = {n: {"b", "tf", "throttle"} for n in ("spool", "mdot", "thrust")} if init else step
    engine = _member(["spool", "mdot", "thrust"], now, [(0, 0), (0, 1)], step_deps=step,
                     ins=["tf", "b"])  # fmt: skip
    nozzle = _member(["F"], {"F": {"thrust"}}, [(1, 2)], ins=["thrust"])
    return [bleed, engine, nozzle]


def test_a_loop_is_entered_where_its_inputs_are_most_up_to_date():
    # after a step: the bleed penalty's spool input is the engine's state (1 of 2 stale),
    # every engine input from the loop is a feed-through output (2 of 2)
    comps = _ctat_loop(init=False)
    assert loop_entry_order([0, 1], comps) == [0, 1]
    assert propagation_order(comps) == ([[0, 1], [2]], [[0, 1]])
    # at initialization every loop input is stale: the engine (a state output, 1 of its 2
    # loop outputs feed-through by its step-mode dependencies) before the bleed penalty
    comps = _ctat_loop(init=True)
    assert loop_entry_order([0, 1], comps) == [1, 0]
    assert propagation_order(comps) == ([[1, 0], [2]], [[1, 0]])
    # equal on both counts: by index; a member without inputs from the loop counts as stale
    twin = _member(["y"], {"y": {"u"}}, [(0, 0)])
    assert loop_entry_order([0, 1], [_member(["y"], {"y": {"u"}}, [(1, 0)]), twin]) == [0, 1]
    sink = _member([], {}, [(1, 0)])  # reads the loop, feeds none of it back
    assert loop_entry_order([0, 1], [sink, _member(["y"], {"y": {"u"}}, [])]) == [0, 1]
    assert loop_entry_order([0, 1], [sink, _member(["y"], {}, [])]) == [0, 1]  # by (1)
    # 1 reads a state output of 0, 0 a feed-through output of 1: 1 first, by (1)
    a, b = _member(["x"], {}, [(1, 0)]), _member(["y"], {"y": {"x"}}, [(0, 0)])
    assert loop_entry_order([0, 1], [a, b]) == [1, 0]


def test_the_loop_entry_order_leaves_every_trim_bit_for_bit(ssp_default):
    """The engine / bleed-penalty loop at initialization in its order (the engine first)
    or in index order: every trim the same to the last bit
    (the loop stops at an exact fixed point), in as many plant evaluations."""
    from ftv.master.system import CoSimSystem
    from ftv.trim import api

    results = []
    for by_index in (False, True):
        with CoSimSystem(ssp_default) as s:
            names = {
                m: [[s.components[c].name for c in g] for g in o[1]] for m, o in s._orders.items()
            }
            # (after a step no loop since issue 30: the bleed factors do not depend on the
            # engine's primary flow, tests/test_dependencies.py)
            assert names == {"init": [["engine", "bleed_penalty"]], "step": []}
            if by_index:
                for groups, _loops in s._orders.values():
                    for g in groups:
                        if isinstance(g, list):
                            g.sort()
            rows = []
            for phase, kw in (("cruise", {"V": 80.0}), ("turn", {"V": 60.0, "bank": 0.5})):
                r = api.trim_phase(s, phase, warm=False, **kw)
                rows.append((r.z, r.evaluations, sorted(r.outputs.items())))
            results.append(rows)
    assert results[0] == results[1]


def _comp(var):
    written = []
    comp = SimpleNamespace(
        name="airframe",
        path=SimpleNamespace(name="Airframe.fmu"),
        vars={var.name: var},
        set_value=lambda v, value, origin: written.append(value),
    )
    return comp, written


def test_real_values_convert_to_the_variables_unit_and_respect_its_range():
    var = ScalarVariable(name="m", valueReference=1, type="Real", causality="parameter",
                         unit="kg", min="0.5", max="100")  # fmt: skip
    comp, written = _comp(var)
    set_value(comp, "m", "2 lb", None, "--set")  # 2 lb = 2 * 0.45359237 kg (exact, NIST)
    set_value(comp, "m", 5000.0, "g", "file.ssv:3")
    assert written == [pytest.approx(0.90718474, rel=1e-15), pytest.approx(5.0, rel=1e-15)]
    with pytest.raises(MasterError, match=r"outside the range \[0.5, 100.0\] kg"):
        set_value(comp, "m", "101", None, "--set")
    with pytest.raises(MasterError, match="not a finite number"):
        set_value(comp, "m", float("nan"), None, "--set")


def test_integer_and_boolean_values_are_refused_unless_exact():
    ivar = ScalarVariable(name="n", valueReference=2, type="Integer", causality="parameter")
    comp, written = _comp(ivar)
    set_value(comp, "n", 3.0, None, "set")
    set_value(comp, "n", " -7 ", None, "set")
    assert written == [3, -7]
    for bad in (2.5, True, 2**31):
        with pytest.raises(MasterError):
            set_value(comp, "n", bad, None, "set")
    bvar = ScalarVariable(name="on", valueReference=3, type="Boolean", causality="input")
    comp, written = _comp(bvar)
    for text in ("yes", "off", 1):
        set_value(comp, "on", text, None, "set")
    assert written == [True, False, True]
    with pytest.raises(MasterError, match="not a Boolean"):
        set_value(comp, "on", "maybe", None, "set")


def test_the_watchdog_names_the_call_the_master_told_it():
    """A call overrunning the timeout is interrupted; the report names the component and
    the FMI function written into the Calling record, not a guess from the stack."""
    calling = Calling()
    who = SimpleNamespace(name="engine_L", path=SimpleNamespace(name="Engine.fmu"), failed=0,
                          pop_error=lambda: None)  # fmt: skip

    def stuck():
        calling.component, calling.function = who, "fmi2DoStep"
        t_end = time.monotonic() + 10.0
        while time.monotonic() < t_end:  # Python bytecode: the interruption is delivered
            pass

    wd = Watchdog(0.2, calling, lambda: 1.25)
    try:
        t0 = time.monotonic()
        with pytest.raises(StepTimeoutError) as err:
            wd.run("the communication step", stuck)
        assert time.monotonic() - t0 < 5.0
    finally:
        wd.close()
    msg = str(err.value)
    assert msg.startswith(
        "component 'engine_L' (Engine.fmu) did not return from fmi2DoStep at t = 1.25 s "
        "within the step timeout of 0.2 s, in test_master_parts.py:"
    )
    assert who.failed == 3
    assert calling.function == "fmi2DoStep"  # the record is the master's, left as it was


def test_the_watchdog_runs_calls_off_the_caller_and_gives_up_a_native_hang():
    """Guarded calls run on the worker thread (values and exceptions come back as they
    are); a call blocked in native code is given up after the grace period, and from
    then on the Calling record refuses every FMI call the master would start."""
    calling = Calling()
    wd = Watchdog(0.1, calling, lambda: 0.5)
    try:
        assert wd.run("a call", threading.get_ident) != threading.get_ident()
        assert wd.run("a call", lambda a, b: a + b, 2, 3) == 5
        with pytest.raises(KeyError, match="x"):
            wd.run("a call", {}.__getitem__, "x")
        who = SimpleNamespace(name="nozzle", path=SimpleNamespace(name="N.fmu"), failed=0,
                              hung=False, pop_error=lambda: None)  # fmt: skip

        def blocked():
            calling.component, calling.function = who, "fmi2GetReal"
            time.sleep(4.0)  # native: the interruption waits until the sleep ends

        t0 = time.monotonic()
        with pytest.raises(StepTimeoutError, match="did not free it") as err:
            wd.run("the propagation", blocked)
        assert 1.0 <= time.monotonic() - t0 < 3.0  # timeout 0.1 s + grace 1 s
        assert "'nozzle' (N.fmu) did not return from fmi2GetReal at t = 0.5 s" in str(err.value)
        assert who.hung and wd.busy
        with pytest.raises(StepTimeoutError, match="no FMU call of this system can run"):
            calling.component = who
        with pytest.raises(StepTimeoutError, match="cannot run any more"):
            wd.run("a call", int)
    finally:
        wd.close()


def test_a_timeout_shorter_than_the_hand_over_still_fires():
    """A call that takes longer than the timeout fails even when the worker only started
    it after the deadline (the new-user trial's --step-timeout 1e-9s ran to the end)."""
    calling = Calling()
    wd = Watchdog(1e-9, calling, lambda: 0.0)
    try:
        with pytest.raises(StepTimeoutError, match="within the step timeout of 1e-09 s"):
            wd.run("the communication step", time.sleep, 0.01)
    finally:
        wd.close()
    wd = Watchdog(5.0, calling, lambda: 0.0)  # a generous timeout: the same call passes
    try:
        assert wd.run("the communication step", time.sleep, 0.01) is None
    finally:
        wd.close()
