"""The master's step path made cheaper (issue 30) gives the numbers of the full path:

* an extrapolated re-take steps an FMU held at the inputs it holds once, as the run's
  step (``stepping.Run.share_steps``): rows, CSV and error estimate equal to the run in
  which every FMU is re-taken (the reference path, ``share_steps = False``), tolerance 0,
  on the CTAT from its trim and kicked in pitch rate;
* the recorded rows gathered in one pick equal each variable read on its own (fmpy's
  getter, a second path);
* the times of a fixed-step run, in integers, equal the Fraction sum they replace;
* a result row's text equals the csv module's row of ``repr`` floats, byte for byte.
"""

from __future__ import annotations

import csv
import io
import math
import random
import struct
from fractions import Fraction
from pathlib import Path

import pytest

from ftv.master import stepping
from ftv.master.results import ResultWriter
from ftv.master.system import CoSimSystem

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def ctat(ctat_ssp) -> Path:
    return ctat_ssp


def _bits(rows) -> list[list[bytes]]:
    """Every value as its 8 bytes (tolerance 0, signed zeros and NaN payloads too)."""
    return [[struct.pack("<d", v) for v in row] for row in rows]


def _run(ssp, tmp_path, tag, share, monkeypatch, **params):
    """0.3 s at 10 ms with the CSV written; the FMUs each do_steps call stepped."""
    monkeypatch.setattr(stepping.Run, "share_steps", share)
    calls = []
    real = CoSimSystem.do_steps

    def spy(comps, t, h):
        calls.append([c.name for c in comps])
        return real(comps, t, h)

    monkeypatch.setattr(CoSimSystem, "do_steps", staticmethod(spy))
    with CoSimSystem(ssp, parameters=params) as s:
        res = s.simulate(0.3, 0.01, out=tmp_path / f"{tag}.csv", progress=False)
    return res, calls


@pytest.mark.parametrize("params", [{}, {"airframe.q_0": 0.0349}], ids=["trim", "kick"])
def test_shared_steps_give_the_reference_path_s_numbers_bit_for_bit(
    ctat, tmp_path, monkeypatch, params
):
    ref, _ = _run(ctat, tmp_path, "ref", False, monkeypatch, **params)
    new, calls = _run(ctat, tmp_path, "new", True, monkeypatch, **params)
    assert _bits(new["rows"]) == _bits(ref["rows"])
    assert (tmp_path / "new.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
    for key in stepping.SUMMARY_KEYS:
        assert new[key] == ref[key], key  # the estimate's numbers too, exactly
    assert new["max_error_estimate"] > 0.0
    # the path was taken: the controls (no input) and the co-flow map (its inputs, the
    # controls', constant) stepped once, before the re-take, at every extrapolated step
    shared = [names for names in calls if "engine" not in names]  # (its inputs move)
    assert len(shared) == new["steps"] - 1  # (the first step is a midpoint one)
    assert all({"controls", "coflow_map"} <= set(names) for names in shared)


def test_rows_gathered_in_one_pick_equal_each_variable_read_alone(ctat):
    with CoSimSystem(ctat) as s:
        s.initialize()
        s.exit_initialization()
        s.step(0.01)
        keys = [n for n, _ in s.output_names()]
        random.Random(3).shuffle(keys)  # not in the order the FMUs are read
        keys = keys[:50] + ["airframe.u_0", keys[0]]  # a parameter; a key twice
        rows = [s.recorder(keys)(), s.vr_getter(keys)()]
        alone = [s.get(k) for k in keys]  # fmpy's getter, one variable a call
    assert _bits(rows) == _bits([alone, alone])


def test_fixed_step_times_equal_the_fraction_sum():
    rng = random.Random(7)
    cases = [(0.0, 0.01), (0.0, 0.025), (1.5, 0.001), (-2.0, 0.1), (0.3, 1e-5)]
    cases += [(round(rng.uniform(-10, 10), rng.randint(0, 6)), 10.0 ** -rng.randint(1, 6))
              for _ in range(20)]  # fmt: skip
    for t0, h in cases:
        for k in (0, 1, 2, 7, 199, 1500, 123_457):
            want = float(Fraction(repr(t0)) + k * Fraction(repr(h)))
            assert stepping.exact_time(t0, k, h) == want, (t0, h, k)
    assert stepping.exact_time(0.0, 199, 0.025) == 4.975


def test_a_result_row_is_the_csv_module_s_row_of_repr_floats(tmp_path):
    rng = random.Random(11)
    special = [0.0, -0.0, math.inf, -math.inf, math.nan, 5, True, 1e-300, -1.5e300, 0.1]
    rows = [[rng.uniform(-1e3, 1e3) for _ in range(6)] + special for _ in range(3)]
    rows.append(list(rows[0]))  # a row of values written before
    rows.append([-0.0] * 6 + [0.0] * 10)  # signed zeros after zeros
    w = ResultWriter(tmp_path / "r.csv", [(f"c{j}", "1") for j in range(16)])
    for row in rows:
        w.write(row)
    w.close(complete=True)
    want = io.StringIO(newline="")
    ref = csv.writer(want)
    ref.writerow([f"c{j} [1]" for j in range(16)])
    for row in rows:
        ref.writerow([repr(float(v)) for v in row])
    assert (tmp_path / "r.csv").read_bytes() == want.getvalue().encode()


@pytest.mark.parametrize("write_back", [True, False], ids=["written-back", "forgotten"])
def test_a_shared_fmu_gets_back_the_inputs_the_book_says_it_holds(ctat, monkeypatch, write_back):
    """The airframe stepped once (shared), then a re-take's propagation wrote other
    forces into it: the restore writes back the inputs the book holds (the old path,
    ``Snapshot.write_back``), or forgets them (the book then knows none, the FMU is
    dirty) and the next propagation writes them; either way the FMU then holds the book's
    inputs, as it reports them (fmi2GetReal of its inputs), and its outputs are read
    again."""
    monkeypatch.setattr(stepping.Snapshot, "write_back", write_back)
    with CoSimSystem(ctat) as s:
        s.initialize()
        s.exit_initialization()
        s.step(0.01)
        comp = s.components[s.index["airframe"]]
        vrs = [comp.vr[n] for n in comp.in_names]
        book = list(comp._last_in)
        snap = stepping.Snapshot(s, s.components)
        snap.shared = [comp]
        comp._in_val[:] = [1.5 * x + 1.0 for x in book]  # as a re-take's propagation writes
        comp.write_reals(comp._in_vr, comp._in_val)
        comp._last_in = list(comp._in_val)
        assert comp.get_values("Real", vrs) != book
        snap.restore()
        snap.free()
        assert comp.dirty
        if not write_back:
            assert comp._last_in is None
            s.propagate()  # (the sources hold the book's values: it writes the same inputs)
        holds = comp.get_values("Real", vrs)
    assert _bits([holds, comp._last_in]) == _bits([book, book])
