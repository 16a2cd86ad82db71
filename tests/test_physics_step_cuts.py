"""Issue 30's per-step cuts of the propulsion physics give the numbers of the code they
replaced, bit for bit (tolerance 0, compared as IEEE bits).

* ``EngineBleedPenalty.for_ratio`` gives its last answer again for the same arguments:
  over a sequence of calls with repeats, the ``air`` flag switched and signed zeros, every
  answer equals a fresh penalty's (one that has answered nothing: no memo), and a zero
  argument is computed again, not taken for -0.0's;
* ``TwinEngine.outputs``, each side written out: its outputs equal the loop over the sides
  it replaced (written out here, the reference: ``MicroJet.outputs`` per side), with the
  two sides at different spools, factors and bleed fractions.
"""

from __future__ import annotations

import struct

import pytest

from components.twin_engine_fmu import TwinEngine
from ftv.core.environment.atmosphere import isa
from ftv.core.propulsion.bleed import EngineBleedPenalty
from ftv.core.vehicle import load_vehicle

V = load_vehicle()


def _bits(values) -> list[bytes]:
    return [struct.pack("<d", float(v)) for v in values]


def test_bleed_for_ratio_memo_answers_as_a_fresh_penalty(monkeypatch) -> None:
    atm = isa(120.0)
    T, p = atm.T_K, atm.p_Pa
    calls = [  # (r, V m/s, spool, air): repeats, the flag switched, another engine
        (0.11, 80.0, 0.9, False), (0.11, 80.0, 0.9, False), (0.11, 80.0, 0.9, True),
        (0.11, 80.0, 0.9, True), (0.12, 80.0, 0.9, False), (0.11, 80.0, 0.9, False),
        (0.05, 60.0, 0.8, False), (0.05, 60.0, 0.8, False), (0.05, 60.0, 0.85, False),
    ]  # fmt: skip
    pen = EngineBleedPenalty.from_vehicle(V)
    for r, v, n, air in calls:
        got = pen.for_ratio(r, T, p, v, n, air)
        ref = EngineBleedPenalty.from_vehicle(V).for_ratio(r, T, p, v, n, air)
        assert len(got) == (4 if air else 3)
        assert _bits(got) == _bits(ref), (r, v, n, air)
    # the repeats were answered from the memo: 6 distinct questions computed
    computed = []
    real = EngineBleedPenalty._for_ratio

    def spy(self, *args):
        computed.append(args)
        return real(self, *args)

    monkeypatch.setattr(EngineBleedPenalty, "_for_ratio", spy)
    pen = EngineBleedPenalty.from_vehicle(V)
    for r, v, n, air in calls:
        pen.for_ratio(r, T, p, v, n, air)
    assert len(computed) == 6
    # a zero argument is asked again (0.0 == -0.0 would answer one for the other)
    computed.clear()
    for v in (0.0, -0.0, 0.0):
        pen.for_ratio(0.05, T, p, v, 0.8)
    assert len(computed) == 3


@pytest.mark.parametrize("h", [0.0, 350.0])
def test_twin_engine_outputs_equal_the_loop_over_the_sides(tmp_path, h) -> None:
    inst = TwinEngine(instance_name="t", resources=str(tmp_path))
    inst.setup()
    inst.initialize(0.0)
    inst.h, inst.V = h, 74.0
    inst.N = [0.93, 0.88]  # the two sides apart
    inst.thrust_factor_L, inst.thrust_factor_R = 0.61, 0.57
    inst.fuel_factor_L, inst.fuel_factor_R = 1.01, 1.02
    inst.bleed_fraction_L, inst.bleed_fraction_R = 0.12, 0.16
    inst.outputs(0.0)
    atm, jet = isa(h), inst.jet
    total = 0.0
    for i, s in enumerate(("L", "R")):  # the replaced loop, its expressions
        out = jet.outputs(inst.N[i], atm.T_K, atm.p_Pa, inst.V,
                          getattr(inst, f"thrust_factor_{s}"), getattr(inst, f"fuel_factor_{s}"),
                          getattr(inst, f"bleed_fraction_{s}"))  # fmt: skip
        want = {
            "thrust": out.thrust_N, "mdot_p": out.mdot_p_kg_s, "mdot_c": out.mdot_air_kg_s,
            "ram_drag": out.mdot_air_kg_s * inst.V, "mdot_bleed": out.mdot_bleed_kg_s,
            "fuel_flow": out.mdot_fuel_kg_s, "EGT": out.EGT_K, "spool": inst.N[i],
        }  # fmt: skip
        got = {k: getattr(inst, f"{k}_{s}") for k in want}
        assert _bits(got.values()) == _bits(want.values()), s
        assert out.mdot_bleed_kg_s > 0.0  # (a bled point: the bled branch is compared)
        total += out.mdot_fuel_kg_s
    assert _bits([inst.fuel_flow]) == _bits([total])
    assert inst.thrust_L != inst.thrust_R
