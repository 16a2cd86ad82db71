"""Issue 30: the variable-level dependency graph and the declarations it is built from.

* Every component FMU's declared direct feed-through (ModelStructure/Outputs, as the
  master reads it) against a second method: perturb each input of the FMU through FMI
  at operating points taken from flights, and see which outputs move. An output that
  moves with an input it does not declare would let the master read it too early.
* The schedule :func:`ftv.master.graph.propagation_order` builds against an independent
  simulation of what a propagation makes final, on random systems whose component graph
  has cycles that the variable graph does not.
* The shipped systems flown and trimmed with the variable graph (no step-mode loop)
  against the graph per component (the engine / bleed-penalty loop, iterated to its
  exact fixed point, as the master did before): the same numbers, bit for bit.
"""

from __future__ import annotations

import random
from types import SimpleNamespace

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from ftv.master.adapter import _dependencies
from ftv.master.graph import WriteOnly, mode_orders, propagation_order
from tests.test_closed_loop import ssp_cl  # noqa: F401 (the SSP with the closed-loop variants)

#: (variant, parameter overrides): flights whose inputs are the operating points; the
#: co-flow commands are not 0, so that the bleed penalty's factors are not constant
_POINTS = (
    ("default", {"controls.ms_pitch_L_cmd": 0.12, "controls.ms_pitch_R_cmd": 0.05,
                 "controls.ms_yaw_cmd": 0.02}),
    ("external-air", {"controls.ms_pitch_L_cmd": 0.1, "controls.ms_yaw_cmd": -0.03}),
    ("tabulated-map", {"controls.ms_pitch_R_cmd": 0.15, "controls.ms_yaw_cmd": 0.04}),
    ("net-thrust", {"airframe.q_0": 0.0349}),
    ("closed-loop", {"airframe.q_0": 0.0349}),
)  # fmt: skip
#: relative size of an input's perturbation (absolute below 1)
_DELTA = 1e-6


def _orders(system, by: str) -> None:
    """The system's propagation orders from the graph ``by`` (as loading builds them)."""
    system._orders = mode_orders(system.components, by=by)
    system._use("step")


@pytest.fixture(scope="module")
def operating_points(ssp_cl):  # noqa: F811
    """FMU file name -> the connected inputs of its component at t = 0 and t = 0.5 s of
    each flight of ``_POINTS``."""
    from ftv.master.system import CoSimSystem

    points: dict[str, list[dict[str, float]]] = {}
    for variant, pars in _POINTS:
        with CoSimSystem(ssp_cl, variant, parameters=pars) as s:
            s.initialize(stop_time=0.5)
            s.exit_initialization()
            for t in (0.0, 0.5):
                if t:
                    s.simulate(t, 0.01, progress=False, initialized=True, estimate=False)
                for comp in s.components:
                    inputs = dict(zip(comp.in_names, comp._last_in or (), strict=True))
                    points.setdefault(comp.path.name, []).append(inputs)
    return points


def _moved_outputs(fmu_dir, name: str, points: list[dict[str, float]]):
    """(declared step-mode dependencies as the master reads them, output -> the inputs
    seen to move it), over the FMU's start values and ``points``."""
    path = fmu_dir / name
    md = read_model_description(str(path))
    declared = _dependencies(md)["step"]
    reals = {v.name: v for v in md.modelVariables if v.type == "Real"}
    inputs = [v for v in reals.values() if v.causality == "input"]
    outputs = [v for v in reals.values() if v.causality == "output"]
    unzipped = extract(str(path))
    ident = md.coSimulation.modelIdentifier
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=ident,
                    instanceName="probe")  # fmt: skip
    fmu.instantiate()
    moved: dict[str, set[str]] = {o.name: set() for o in outputs}
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        out_vr = [o.valueReference for o in outputs]
        for point in [{}, *points]:
            for k, v in point.items():
                fmu.setReal([reals[k].valueReference], [v])
            base = fmu.getReal(out_vr)
            for var in inputs:
                (v,) = fmu.getReal([var.valueReference])
                d = _DELTA * max(1.0, abs(v))
                new = v - d if var.max is not None and v + d > float(var.max) else v + d
                fmu.setReal([var.valueReference], [new])
                got = fmu.getReal(out_vr)
                fmu.setReal([var.valueReference], [v])
                for o, a, b in zip(outputs, base, got, strict=True):
                    if a != b:
                        moved[o.name].add(var.name)
                assert fmu.getReal(out_vr) == base  # restored: nothing else changed
    finally:
        fmu.terminate()
        fmu.freeInstance()
    return declared, moved


_FMUS = ("Airframe.fmu", "Autopilot.fmu", "BleedPenaltyEngine.fmu", "BleedPenaltyExternal.fmu",
         "CoflowMapQuadratic.fmu", "CoflowMapTabulated.fmu", "Controls.fmu", "FTVNozzle.fmu",
         "FTVNozzleNet.fmu", "TwinEngine.fmu")  # fmt: skip


@pytest.mark.parametrize("name", _FMUS)
def test_no_output_moves_with_an_input_it_does_not_declare(built_fmus, operating_points, name):
    """Perturbing each input (1e-6 relative) through FMI at the FMU's start values and at
    the operating points of the flights: every output that moves depends on that input
    by the modelDescription (what the master orders the propagation by)."""
    assert name in operating_points or name == "Controls.fmu", sorted(operating_points)
    declared, moved = _moved_outputs(built_fmus, name, operating_points.get(name, []))
    undeclared = {o: sorted(ins - declared[o]) for o, ins in moved.items() if ins - declared[o]}
    assert not undeclared, f"{name}: outputs move with inputs they do not declare: {undeclared}"
    assert any(moved.values()) or name == "Controls.fmu"  # the probe sees feed-through


@pytest.mark.parametrize("name", ["BleedPenaltyEngine.fmu", "BleedPenaltyExternal.fmu"])
def test_the_bleed_factors_declare_exactly_what_moves_them(built_fmus, operating_points, name):
    """The declarations that remove the engine / bleed-penalty loop are not only safe but
    tight: each side's factors move with that side's co-flow and spool and with h and V
    (engine bleed), or with nothing (external air); none with the engine's mdot_p."""
    declared, moved = _moved_outputs(built_fmus, name, operating_points[name])
    for s in ("L", "R"):
        for f in ("thrust_factor", "fuel_factor", "bleed_fraction"):
            out = f"{f}_{s}"
            want = set() if "External" in name else {f"ms_total_{s}", f"spool_{s}", "h", "V"}
            assert declared[out] == want, (out, declared[out])
            assert moved[out] == want, (out, moved[out])


def test_an_output_without_declared_dependencies_depends_on_every_input():
    """FMI 2.0: ``dependencies`` omitted means every input, empty means none (the master
    reads a swapped FMU that declares nothing as the component graph did)."""
    kinds = (("u", "input"), ("w", "input"), ("y", "output"), ("z", "output"))
    u, w, y, z = (SimpleNamespace(name=n, causality=c) for n, c in kinds)
    md = SimpleNamespace(
        modelVariables=[u, w, y, z],
        outputs=[SimpleNamespace(variable=y, dependencies=None),
                 SimpleNamespace(variable=z, dependencies=[])],
        initialUnknowns=[],
    )  # fmt: skip
    deps = _dependencies(md)
    assert deps["step"] == {"y": {"u", "w"}, "z": set()} == deps["init"]


# ------------------------------------------------------------------ the schedule
def _component(outs: dict[str, set[str]], links: list[tuple[int, int, str]]):
    """A stand-in component: connected outputs -> the inputs each depends on; its
    connected inputs as (source component, source slot, input name)."""
    return SimpleNamespace(
        out_names=list(outs),
        depends=outs,
        depends_by_mode={"step": outs},
        in_links=[SimpleNamespace(src=a, src_slot=k) for a, k, _ in links],
        in_names=[n for _, _, n in links],
    )


def _final_after(components, steps) -> tuple[set, set]:
    """What a propagation of ``steps`` (no loops) makes final, simulated by hand: an
    output read is final when every input it depends on was written from a final
    output (a :class:`WriteOnly` step writes its late inputs only); state outputs
    (depending on nothing) and inputs that are not connected are final from the start.
    Returns (the outputs never read final, the inputs not final at the end)."""
    final = {(c, k) for c, comp in enumerate(components)
             for k, n in enumerate(comp.out_names) if not comp.depends[n]}  # fmt: skip
    written = {(c, n): False for c, comp in enumerate(components) for n in comp.in_names}
    for step in steps:
        (c,) = step
        comp = components[c]
        late = step.late if isinstance(step, WriteOnly) else None  # (None: every input)
        for j, (link, name) in enumerate(zip(comp.in_links, comp.in_names, strict=True)):
            if late is None or j in late:
                written[(c, name)] = (link.src, link.src_slot) in final
        if isinstance(step, WriteOnly):
            continue
        for k, n in enumerate(comp.out_names):
            if comp.depends[n] and all(written.get((c, i), True) for i in comp.depends[n]):
                final.add((c, k))
    every = {(c, k) for c, comp in enumerate(components) for k in range(len(comp.out_names))}
    return every - final, {k for k, ok in written.items() if not ok}


def _random_system(rng: random.Random, n: int):
    """``n`` components with 1-3 outputs each; every output gets a rank, and depends on
    inputs fed by outputs of lower rank only: no cycle of variables, but the components
    feed each other both ways."""
    rank, outs = {}, []
    for c in range(n):
        outs.append([f"y{k}" for k in range(rng.randint(1, 3))])
        for k in range(len(outs[c])):
            rank[(c, k)] = rng.random()
    comps = []
    for c in range(n):
        links, deps = [], {o: set() for o in outs[c]}
        for i in range(rng.randint(0, 4)):
            src = rng.choice(sorted(rank))
            if src[0] == c:
                continue
            name = f"u{i}"
            links.append((src[0], src[1], name))
            for k, o in enumerate(outs[c]):
                if rank[src] < rank[(c, k)] and rng.random() < 0.6:
                    deps[o].add(name)
        comps.append(_component(deps, links))
    return comps


def test_the_schedule_makes_every_value_final_without_loops():
    """On 300 random systems without a cycle of variables (48 with cycles of
    components): no loop, and the steps leave every connected output read after what it
    depends on and every connected input written from a final value."""
    rng = random.Random(30)
    with_cycles = 0
    for _ in range(300):
        comps = _random_system(rng, rng.randint(2, 7))
        steps, loops = propagation_order(comps)
        assert loops == []
        assert _final_after(comps, steps) == (set(), set())
        with_cycles += bool(propagation_order(comps, by="component")[1])
    assert with_cycles >= 40  # (48) the component graph would have iterated these


def test_the_ctat_engine_and_bleed_penalty_are_no_loop_in_step_mode():
    """The CTAT written out: 0 co-flow map, 1 bleed penalty (factors on the co-flow and
    the engine's spool, a state; the supply power on the engine's primary flow), 2 engine
    (primary flow on the bleed fraction, thrust on the thrust factor), 3 nozzle. By
    variable: co-flow, bleed penalty, engine, nozzle, then the bleed penalty's mdot_p
    written (the supply power is not connected); by component: the engine /
    bleed-penalty loop."""
    coflow = _component({"ms": {"cmd"}}, [])
    bleed = _component({"tf": {"ms", "spool"}, "b": {"ms", "spool"}},
                       [(0, 0, "ms"), (2, 0, "spool"), (2, 1, "mdot")])  # fmt: skip
    engine = _component({"spool": set(), "mdot": {"b"}, "thrust": {"tf"}},
                        [(1, 0, "tf"), (1, 1, "b")])  # fmt: skip
    nozzle = _component({"F": {"thrust", "mdot"}}, [(2, 2, "thrust"), (2, 1, "mdot")])
    comps = [coflow, bleed, engine, nozzle]
    steps, loops = propagation_order(comps)
    assert steps == [[0], [1], [2], [3], (1,)] and loops == []
    assert isinstance(steps[-1], WriteOnly) and steps[-1].late == (2,)  # mdot alone
    assert _final_after(comps, steps) == (set(), set())
    steps, loops = propagation_order(comps, by="component")
    assert steps == [[0], [1, 2], [3]] and loops == [[1, 2]]
    # the bleed factors declared on mdot_p (a component may declare it): a loop of variables
    bleed.depends["tf"] = bleed.depends["b"] = {"ms", "spool", "mdot"}
    steps, loops = propagation_order(comps)
    assert loops == [[1, 2]] and steps == [[0], [1, 2], [3]]


# ------------------------------------------------------------------ the shipped systems
@pytest.mark.parametrize("variant", ["default", "external-air", "closed-loop"])
def test_no_loop_is_left_in_step_mode(ssp_cl, variant):  # noqa: F811
    """The engine / bleed-penalty loop was the only one after a step; at initialization
    the loops stay (the FMUs declare no InitialUnknowns dependencies: every input)."""
    from ftv.master.system import CoSimSystem

    with CoSimSystem(ssp_cl, variant) as s:
        names = {m: [[s.components[c].name for c in g] for g in o[1]] for m, o in s._orders.items()}
        assert names["step"] == []
        assert names["init"] and all("engine" in g and "bleed_penalty" in g for g in names["init"])
        _orders(s, "component")
        old = [[s.components[c].name for c in g] for g in s._orders["step"][1]]
        assert old == ([] if "external" in variant else [["bleed_penalty", "engine"]])


@pytest.mark.parametrize("variant", ["default", "external-air", "closed-loop"])
def test_the_variable_graph_flies_and_trims_as_the_component_graph(ssp_cl, variant):  # noqa: F811
    """The start point flown 0.5 s (every output, the coupling-error estimate on), a
    pitch-rate kick flown 0.5 s, and a cruise trim (open loop): the rows and the trim
    with the graph per variable (no loop after a step) equal those with the graph per
    component (the loop iterated to its exact fixed point), bit for bit; the loop is
    solved no more."""
    from ftv.master.system import CoSimSystem
    from ftv.trim import api

    runs = []
    for by in ("variable", "component"):
        got = []
        for pars in ({}, {"airframe.q_0": 0.0349}):
            with CoSimSystem(ssp_cl, variant, parameters=pars) as s:
                _orders(s, by)
                res = s.simulate(0.5, 0.01, progress=False)
                got.append((res["rows"], res["max_error_estimate"]))
                got.append(res["loops"]["solves"])
        if variant != "closed-loop":  # (the trim sets the controls' commands)
            with CoSimSystem(ssp_cl, variant) as s:
                _orders(s, by)
                r = api.trim_phase(s, "cruise", V=80.0, warm=False)
                got.append((r.z, r.evaluations, sorted(r.outputs.items())))
        runs.append(got)
    new, old = runs
    assert [x for x in new if not isinstance(x, int)] == [x for x in old if not isinstance(x, int)]
    assert new[1] == new[3] == 0  # no loop solved after a step
    assert old[1] == old[3] == (0 if "external" in variant else 50)
