"""Slots: contracts, base classes, ``ftv build-component`` and ``ftv check-component``.

The checker must accept every shipped component in its slot, refuse one built for another
slot (naming the mismatch), refuse a component that breaks a slot assumption (a map whose
deflection is not odd in the command), and refuse a bad table before any build. The user's
co-flow map (examples/my_coflow_map.py, from examples/my_coflow_table.csv) is built once,
checked, swapped into the system; its trim is checked against the closed-form inverse of
the polynomial the table was generated from.
"""

import contextlib
import io
import math
import runpy
import sys
from pathlib import Path

import pytest

import ftv
from ftv import builder, cli
from ftv.builder.conformance import check_component
from ftv.core import slots

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
SHIPPED = [
    ("CoflowMapQuadratic", "coflow_map"),
    ("CoflowMapTabulated", "coflow_map"),
    ("BleedPenaltyEngine", "bleed_penalty"),
    ("BleedPenaltyExternal", "bleed_penalty"),
    ("TwinEngine", "engine"),
]


@pytest.fixture(scope="session")
def my_map_fmu(tmp_path_factory):
    out = tmp_path_factory.mktemp("my_map") / "my_map.fmu"
    rep = builder.build_component(f"{EXAMPLES / 'my_coflow_map.py'}:MyCoflowMap", "coflow_map", out)
    assert rep.fits and rep.ran
    return out


def _cli(argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = cli.main(argv)
    return rc, buf.getvalue()


@pytest.mark.parametrize(("model", "slot"), SHIPPED)
def test_shipped_components_fit_their_slot(built_fmus, model, slot):
    rc, out = _cli(["check-component", str(built_fmus / f"{model}.fmu"), "--slot", slot])
    assert rc == 0, out
    assert f"FITS slot {slot!r}" in out and "DOES NOT FIT" not in out
    assert "state save/restore" in out  # the shipped FMUs can get and set their state
    if slot == "engine":  # the throttle sweep saw the steady thrust: the rated 190 N at
        # full throttle (seed Table 1), not the thrust of the spools the FMU starts at
        assert "steady thrust does not fall with the throttle (max 190 N static)" in out, out


def test_component_of_another_slot_is_refused_with_the_mismatch(built_fmus):
    rc, out = _cli(["check-component", str(built_fmus / "BleedPenaltyEngine.fmu"),
                    "--slot", "coflow_map"])  # fmt: skip
    assert rc == 1
    assert "DOES NOT FIT: alpha_T_L: missing (output, [rad])" in out
    assert "looks built for slot 'bleed_penalty'" in out
    rep = check_component(built_fmus / "TwinEngine.fmu", "bleed_penalty")
    assert not rep.fits and not rep.ran  # interface misfit: the FMU's code is not run


def test_shipped_components_match_the_contract_declarations():
    # the base classes declare exactly the contract's connectors (one source of truth)
    for slot, base in slots.BASE_CLASSES.items():
        declared = {s.name: s for s in base._ftv_table}
        for c in slots.CONTRACTS[slot].connectors:
            assert declared[c.name].causality == c.causality
            assert (declared[c.name].unit or "1") == c.unit


def test_user_map_builds_fits_and_swaps_in(my_map_fmu, ssp_default):
    with ftv.open_system(ssp_default) as s:
        shipped = s.trim("cruise", speed="288 km/h").to_dict()
    with ftv.open_system(ssp_default, swaps={"coflow_map": my_map_fmu}) as s:
        assert s.get("coflow_map.r_dead") == pytest.approx(0.02)
        yours = s.trim("cruise", speed="288 km/h").to_dict()
    assert shipped["feasible"] and yours["feasible"]
    # the deflection the airframe needs is the same; the map is what differs
    assert yours["tv_pitch_left_deg"] == pytest.approx(shipped["tv_pitch_left_deg"], abs=0.05)
    # closed-form inverse of the table's generating polynomial 0.8 x + 0.02 x^2 (deg, %)
    d = abs(yours["tv_pitch_left_deg"])
    x = (-0.8 + math.sqrt(0.64 + 0.08 * d)) / 0.04
    assert yours["secondary_flow_pct"][0] == pytest.approx(2.0 + x, abs=0.03)
    assert yours["secondary_flow_pct"][0] > shipped["secondary_flow_pct"][0]  # a weaker map


def test_swap_example_compares_trims(my_map_fmu, ssp_default, monkeypatch, capsys):
    argv = ["--fmu", str(my_map_fmu), "--ssp", str(ssp_default), "--phases", "cruise"]
    monkeypatch.setattr(sys, "argv", ["swap_coflow_map.py", *argv])
    rows = runpy.run_path(str(EXAMPLES / "swap_coflow_map.py"), run_name="example")["main"](argv)
    assert rows[("cruise", "yours")]["feasible"]
    assert "cruise" in capsys.readouterr().out


def test_swap_of_a_misfit_is_refused_before_loading(built_fmus, ssp_default):
    with pytest.raises(ValueError, match="does not fit slot 'coflow_map'"):
        ftv.open_system(ssp_default, swaps={"coflow_map": built_fmus / "TwinEngine.fmu"})


def test_bad_table_is_refused_before_the_build(tmp_path):
    lines = (EXAMPLES / "my_coflow_table.csv").read_text().splitlines()
    bad = [ln.replace("12,10.0000", "12,4.0000") for ln in lines]  # not monotonic
    (tmp_path / "my_coflow_table.csv").write_text("\n".join(bad) + "\n")
    (tmp_path / "my_coflow_map.py").write_text((EXAMPLES / "my_coflow_map.py").read_text())
    with pytest.raises(builder.BuildError, match=r"line \d+, column 'deflection': not monotonic"):
        builder.build_component(f"{tmp_path / 'my_coflow_map.py'}:MyCoflowMap", "coflow_map",
                                tmp_path / "x.fmu")  # fmt: skip
    units = [ln.replace("deflection [deg]", "deflection [furlong]") for ln in lines]
    (tmp_path / "my_coflow_table.csv").write_text("\n".join(units) + "\n")
    with pytest.raises(builder.BuildError, match="furlong"):
        builder.build_component(f"{tmp_path / 'my_coflow_map.py'}:MyCoflowMap", "coflow_map",
                                tmp_path / "x.fmu")  # fmt: skip
    assert not (tmp_path / "x.fmu").exists()


def test_wrong_base_class_and_existing_out_are_refused(tmp_path, my_map_fmu):
    with pytest.raises(builder.BuildError, match="not a subclass of ftv.core.slots.EngineSlot"):
        builder.build_component(f"{EXAMPLES / 'my_coflow_map.py'}:MyCoflowMap", "engine",
                                tmp_path / "x.fmu")  # fmt: skip
    with pytest.raises(builder.BuildError, match="exists"):
        builder.build_component(f"{EXAMPLES / 'my_coflow_map.py'}:MyCoflowMap", "coflow_map",
                                my_map_fmu)  # fmt: skip


EVEN_MAP = """
from ftv.core.propulsion.coflow import QuadraticCoflowMap
from ftv.core.slots import CoflowMapSlot


class EvenMap(CoflowMapSlot):
    description = "a broken map: the deflection ignores the sign of the command"

    def make_map(self):
        return QuadraticCoflowMap(0.0112, 0.1386, 0.241, 7.0, 0.5236)

    def outputs(self, t):
        super().outputs(t)
        self.alpha_T_L = abs(self.alpha_T_L)
        self.alpha_T_R = abs(self.alpha_T_R)
"""


def test_component_breaking_an_assumption_is_not_written(tmp_path):
    (tmp_path / "even_map.py").write_text(EVEN_MAP)
    with pytest.raises(builder.BuildError, match="deflection odd in the command"):
        builder.build_component(f"{tmp_path / 'even_map.py'}:EvenMap", "coflow_map",
                                tmp_path / "even.fmu")  # fmt: skip
    assert not (tmp_path / "even.fmu").exists()


def test_slots_doc_is_current():
    from ftv.core.slots import contracts_markdown

    doc = (ROOT / "docs" / "SLOTS.md").read_text(encoding="utf-8")
    assert contracts_markdown() in doc, "regenerate: python -m ftv.core.slots > docs/SLOTS.md"


@pytest.mark.parametrize("variant", ["external-air-net-thrust", "external-air"])
def test_user_engine_deck_builds_fits_and_trims(tmp_path, ssp_default, variant):
    """The example engine deck swapped in trims the cruise at the throttle of its own closed
    form. With the nozzle turning the net thrust (seed eq. 5) the thrust the cruise needs is
    the airframe's, whatever engine makes it; turning the jet (gross thrust) it also depends
    on the engine's ram drag (its intake flow), so there only the closed form is checked
    (before: one xfail test, 0.08 % apart on the gross-thrust nozzle)."""
    fmu = tmp_path / "my_engine.fmu"
    rep = builder.build_component(f"{EXAMPLES / 'my_engine_deck.py'}:MyEngineDeck", "engine", fmu)
    assert rep.fits and rep.ran, rep.format()
    with ftv.open_system(ssp_default, variant) as s:
        shipped = s.trim("cruise", speed="288 km/h").to_dict()
    with ftv.open_system(ssp_default, variant, swaps={"engine": fmu}) as s:
        assert s.get("engine.T0") == pytest.approx(200.0)
        yours = s.trim("cruise", speed="288 km/h").to_dict()
    assert shipped["feasible"] and yours["feasible"]
    if variant == "external-air-net-thrust":
        assert yours["thrust_N"][0] == pytest.approx(shipped["thrust_N"][0], rel=1e-6)
    # external air: no bleed penalty, so the deck's closed form T = 200 N^2 - 0.4 N V at
    # sea level gives the spool speed, and throttle = (N - idle) / (1 - idle)
    T, V = yours["thrust_N"][0], yours["V_m_s"]
    N = (0.4 * V + math.sqrt((0.4 * V) ** 2 + 4 * 200.0 * T)) / (2 * 200.0)
    assert yours["throttle"][0] == pytest.approx((N - 0.3) / 0.7, rel=1e-6)


def test_cli_swap_runs_the_check_first(built_fmus, ssp_default, capsys):
    bad = built_fmus / "TwinEngine.fmu"
    rc = cli.main(["trim", "cruise", "--ssp", str(ssp_default), "--swap", f"coflow_map={bad}"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "does not fit slot 'coflow_map'" in err and "looks built for slot 'engine'" in err


def test_bleed_base_class_matches_the_shipped_component(built_fmus, tmp_path):
    # a subclass of BleedPenaltySlot (run as plain Python) against the shipped FMU
    from ftv.builder.conformance import _Unit
    from ftv.core.propulsion.bleed import EngineBleedPenalty
    from ftv.core.vehicle import load_vehicle

    class MyBleed(slots.BleedPenaltySlot):
        description = "engine bleed through the base class"

        def make_penalty(self):
            return EngineBleedPenalty.from_vehicle(load_vehicle())

    mine = MyBleed(instance_name="t", resources=".")
    mine.setup_experiment(0.0)
    mine.enter_initialization_mode()
    u = _Unit(built_fmus / "BleedPenaltyEngine.fmu", tmp_path)
    try:
        u.start()
        for ms, V, spool in ((0.0, 0.0, 0.9), (0.1386, 80.0, 0.87), (0.05, 60.0, 1.0)):
            inputs = dict(ms_total_L=ms, ms_total_R=0.5 * ms, h=500.0, V=V, spool_L=spool,
                          spool_R=spool, mdot_p_L=0.38, mdot_p_R=0.38)  # fmt: skip
            u.set(**inputs)
            for k, v in inputs.items():
                setattr(mine, k, v)
            mine.outputs(0.0)
            for name in ("thrust_factor_L", "fuel_factor_R", "bleed_fraction_L", "supply_power"):
                assert getattr(mine, name) == pytest.approx(u.get(name), rel=1e-12, abs=1e-15)
    finally:
        u.close()


@pytest.mark.parametrize("fmu", ["BleedPenaltyEngine.fmu", "BleedPenaltyExternal.fmu"])
def test_every_spool_an_engine_may_report_is_accepted_by_the_bleed_penalty(built_fmus, fmu):
    """The engine slot's spool bound (what any engine may output) lies inside the range
    each shipped bleed penalty declares for its spool inputs (it was 1.1 vs 1.05)."""
    from fmpy import read_model_description

    lo, hi = slots.CONTRACTS["engine"].by_name()["spool_L"].bounds
    md = read_model_description(str(built_fmus / fmu))
    for v in md.modelVariables:
        if v.name in ("spool_L", "spool_R"):
            assert v.causality == "input"
            assert float(v.min) <= lo and hi <= float(v.max), (fmu, v.name, v.min, v.max, hi)


def _users_bleed(penalty_class):
    """A user's bleed component on the slot's base class, with the slot's declarations."""
    from ftv.core.vehicle import load_vehicle

    class MyBleed(slots.BleedPenaltySlot):
        description = "a bleed penalty through the base class"

        def make_penalty(self):
            return penalty_class.from_vehicle(load_vehicle())

    mine = MyBleed(instance_name="t", resources=".")
    mine.setup_experiment(0.0)
    mine.enter_initialization_mode()
    return mine


def _bleed_at(mine, mdot_p):
    for k, v in dict(ms_total_L=0.12, ms_total_R=0.06, h=500.0, V=70.0, spool_L=0.9,
                     spool_R=0.9, mdot_p_L=mdot_p, mdot_p_R=mdot_p).items():  # fmt: skip
        setattr(mine, k, v)
    mine.outputs(0.0)
    names = [f"{f}_{s}" for f in ("thrust_factor", "fuel_factor", "bleed_fraction") for s in "LR"]
    return [getattr(mine, n) for n in names], mine.supply_power


def test_a_users_bleed_component_declares_no_mdot_p_loop():
    """The slot declares each side's factors on (ms_total, h, V, spool), not on the engine's
    mdot_p (issue 30): a user's component on BleedPenaltySlot has no engine <-> bleed loop.
    The declaration is checked true by behaviour: mdot_p changes the supply power alone."""
    from ftv.core.propulsion.bleed import EngineBleedPenalty, ExternalAirSupply

    engine = _users_bleed(EngineBleedPenalty)
    table = {s.name: s for s in type(engine)._ftv_table}
    for side in "LR":
        for f in ("thrust_factor", "fuel_factor", "bleed_fraction"):
            assert f"mdot_p_{side}" not in table[f"{f}_{side}"].depends_on
    assert {"mdot_p_L", "mdot_p_R"} <= set(table["supply_power"].depends_on)
    factors, _ = _bleed_at(engine, 0.2)
    assert factors[0] < 1.0 and factors[4] > 0.0  # a real penalty: bled air costs thrust
    assert _bleed_at(engine, 0.4)[0] == factors
    # external air: the supply power is the flow supplied (ms_total x mdot_p) times a power
    # per unit flow: twice the primary flow, twice the power (a hand relation)
    external = _users_bleed(ExternalAirSupply)
    p1, p2 = _bleed_at(external, 0.2)[1], _bleed_at(external, 0.4)[1]
    assert p1 > 0.0 and p2 == pytest.approx(2.0 * p1, rel=1e-12)
