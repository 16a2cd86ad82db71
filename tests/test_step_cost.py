"""The per-step cuts of issue 30 give the numbers of the code they replaced, bit for bit.

* the error estimate's re-take takes its row as the run's rows are taken (the recorder:
  the connected outputs as the propagation read them, the others read): at every step of
  a flight from the trim, kicked in pitch rate and closed loop, that row is, bit for bit,
  what one fmi2GetReal of every recorded output of every FMU returns then (the reference:
  the FMUs' own values, ``CoSimSystem.vr_getter``);
* the clip of extrapolated inputs and the scaled error, their ``min``/``max`` written out
  as comparisons, equal the builtins' expressions they replaced (the reference, written
  out here) on values full of signed zeros, NaN, infinities and ties;
* an FMU state: restored twice, the instance equals a ``copy.deepcopy`` of its attributes
  taken at the save (an attribute added since is removed, the infrastructure kept); a
  state read back from its bytes (no list of copied names) restores the same;
* a result row's text is ``repr`` of each value as a float: it reads back as the same
  bits (the csv module's reading, struct-packed);
* the run's rows, with the recorded outputs nobody is connected to read with the
  connected ones (``recorder.CARRY``), are at every step what one fmi2GetReal of every
  recorded output returns then (the FMUs' own values), in the three flights and under
  step-size control (midpoint re-takes, rollbacks);
* issue 30's cuts of 25 Dec 2026 (those carried outputs; a restore that forgets the
  inputs a re-take changed instead of writing them back, ``Snapshot.write_back``; a
  declared-stateless FMU's step leaving its outputs read,
  ``FMUComponent.CLEAN_STATELESS_STEPS``) against the old path with all three off: rows,
  CSV, summary and every step tried equal bit for bit, with fewer FMI calls.
"""

from __future__ import annotations

import copy
import csv
import math
import struct
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from ftv.master import recorder, stepping
from ftv.master.adapter import FMUComponent
from ftv.master.results import ResultWriter
from ftv.master.system import CoSimSystem

ROOT = Path(__file__).resolve().parent.parent
SPECIAL = [0.0, -0.0, 1.0, -1.0, 2.5, -2.5, math.inf, -math.inf, math.nan, 1e-300, -1e300, 0.5]


def _bits(values) -> list[bytes]:
    return [struct.pack("<d", v) for v in values]


@pytest.mark.parametrize(
    ("variant", "params"),
    [(None, {}), (None, {"airframe.q_0": 0.0349}), ("closed-loop", {"airframe.q_0": 0.0349})],
    ids=["trim", "kick", "closed-loop"],
)
def test_the_retakes_row_is_what_the_fmus_hold(ctat_ssp, variant, params, monkeypatch):
    checked = []
    init = stepping.Run.__init__

    def watched(self, system, names, units, control):
        init(self, system, names, units, control)
        row, direct = self.direct, system.vr_getter(self.names)

        def both():
            got = row()
            assert _bits(got) == _bits(direct()), f"t = {system.time}"
            checked.append(system.time)
            return got

        self.direct = both

    monkeypatch.setattr(stepping.Run, "__init__", watched)
    with CoSimSystem(ctat_ssp, variant, parameters=params) as s:
        out = s.simulate(0.3, 0.01, progress=False)
    assert out["steps"] == 30
    assert len(checked) >= 25  # (a step whose FMUs all hold their inputs takes no re-take)
    if params:
        assert out["max_error_estimate"] > 0.0


def _clip_reference(held, bounds):
    """The clip as it was written before (the builtins)."""

    def inside(v, lo, hi):
        v = v if hi is None else min(hi, v)
        return v if lo is None else max(lo, v)

    return [
        None if vs is None else [inside(v, lo, hi) for v, (lo, hi) in zip(vs, lims, strict=True)]
        for vs, lims in zip(held, bounds, strict=True)
    ]


def test_the_clip_and_the_scaled_error_equal_the_builtins():
    sides = [None, 0.0, -0.0, 1.0, -1.0, math.inf, -math.inf, math.nan]
    lims = [(lo, hi) for lo in sides for hi in sides]
    for v in SPECIAL:
        held = [[v] * len(lims), None, []]
        bounds = [lims, [], []]
        got, want = stepping._clip(held, bounds), _clip_reference(held, bounds)
        assert got[1:] == [None, []]
        assert _bits(got[0]) == _bits(want[0]), v
    row = [a for a in SPECIAL for _ in SPECIAL]
    row1 = [b for _ in SPECIAL for b in SPECIAL]
    fake = SimpleNamespace()
    err = stepping.Run._error(fake, row, row1)
    diffs = [abs(y1 - y) for y, y1 in zip(row, row1, strict=True)]
    scaled = [d / max(abs(y), stepping.ABS_FLOOR) for d, y in zip(diffs, row, strict=True)]
    assert _bits(fake._diffs[0]) == _bits(diffs)
    assert _bits(fake._diffs[1]) == _bits(scaled)
    assert math.isnan(err)  # (a NaN among them: the step's error is NaN)
    total = sum(scaled[:5]) + 1.0
    assert stepping.Run._error(fake, row[:5], row1[:5]) == max(scaled[:5]) < total


def test_the_error_maxima_equal_the_loop_they_replaced():
    n = len(SPECIAL)
    fake = SimpleNamespace(estimated=0, err_max=[0.0] * n, err_time=[math.nan] * n,
                           scaled_max=[0.0] * n)  # fmt: skip
    ref_max, ref_time, ref_scaled = [0.0] * n, [math.nan] * n, [0.0] * n
    for k, t in enumerate((0.01, 0.02, 0.03)):
        diffs = [abs(x) * (k + 1) if k != 1 else abs(x) for x in SPECIAL]
        scaled = [d / 2.0 for d in reversed(diffs)]
        fake._diffs = diffs, scaled
        stepping.Run._keep(fake, [], [], t)
        for i, d in enumerate(diffs):  # the loop as it was written before
            if d > ref_max[i]:
                ref_max[i], ref_time[i] = d, t
            if scaled[i] > ref_scaled[i]:
                ref_scaled[i] = scaled[i]
    assert _bits(fake.err_max) == _bits(ref_max)
    assert _bits(fake.err_time) == _bits(ref_time)
    assert _bits(fake.scaled_max) == _bits(ref_scaled)
    assert fake.estimated == 3


def test_a_restored_state_is_the_deep_copy_taken_at_the_save():
    sys.path.insert(0, str(ROOT / "components"))
    try:
        from airframe_fmu import Airframe
    finally:
        sys.path.remove(str(ROOT / "components"))
    from ftv.core.fmi.state import state_from_bytes, state_to_bytes

    s = Airframe(instance_name="state", resources=None)
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    outs = [v.vr for v in Airframe._ftv_table if v.causality == "output"]
    assert s.do_step(0.0, 0.01)
    s.get_real(outs)  # (the airframe keeps the derivative it computed: a tuple with a list)
    infra = {k: s.__dict__[k] for k in s._ftv_infra if k in s.__dict__}

    def held():
        return {k: v for k, v in s.__dict__.items() if k not in s._ftv_infra}

    want = repr(copy.deepcopy(held()))
    state = s._get_fmu_state()
    again = state_from_bytes(state_to_bytes(state))
    assert again.copied is None and state.copied
    for st in (state, state, again):
        assert s.do_step(s.time, 0.01)
        s.x.append(1.0)  # a list of the state changed in place
        s.added_since = [2.0]  # an attribute the state does not have
        s._set_fmu_state(st)
        assert repr(held()) == want
        assert "added_since" not in s.__dict__
        assert all(s.__dict__[k] is v for k, v in infra.items())
    assert repr(state.snapshot) == want  # the state itself untouched by the restores


def test_a_result_rows_text_reads_back_as_the_same_bits(tmp_path):
    names = [f"v{i}" for i in range(len(SPECIAL))]
    w = ResultWriter(tmp_path / "r.csv", [("time", "s")] + [(n, "1") for n in names])
    rows = [[0.0, *SPECIAL], [1e16, *reversed(SPECIAL)], [0.1 + 0.2, *[x / 3 for x in SPECIAL]]]
    for r in rows:
        w.write(r)
    w.write([3, *[True] * len(SPECIAL)])  # ints and bools are written as floats
    w.close(complete=True)
    with open(tmp_path / "r.csv", newline="") as f:
        got = list(csv.reader(f))[1:]
    assert got[-1] == ["3.0", *["1.0"] * len(SPECIAL)]
    for text, r in zip(got, rows, strict=False):
        assert text == [repr(float(x)) for x in r]
        assert _bits(map(float, text)) == _bits(r)


FLIGHTS = [(None, {}), (None, {"airframe.q_0": 0.0349}), ("closed-loop", {"airframe.q_0": 0.0349})]
FLIGHT_IDS = ["trim", "kick", "closed-loop"]


@pytest.mark.parametrize(
    ("variant", "params", "opts"),
    [(v, p, {"step": 0.01}) for v, p in FLIGHTS]
    + [(None, {"airframe.q_0": 0.0349}, {"step": 0.05, "tolerance": 1e-4})],
    ids=[*FLIGHT_IDS, "kick-tolerance"],
)
def test_the_runs_rows_are_what_the_fmus_hold(ctat_ssp, variant, params, opts, monkeypatch):
    checked = []
    real = CoSimSystem.recorder

    def watched(self, keys):
        row, direct = real(self, keys), self.vr_getter(keys)

        def both():
            got = row()
            assert _bits(got) == _bits(direct()), f"t = {self.time}"
            checked.append(self.time)
            return got

        return both

    monkeypatch.setattr(CoSimSystem, "recorder", watched)
    opts = dict(opts)
    with CoSimSystem(ctat_ssp, variant, parameters=params) as s:
        out = s.simulate(0.3, opts.pop("step"), progress=False, **opts)
        carried = {c.name for c in s.components if c.carried_names}
    assert len(checked) > out["steps"]  # (the run's rows and the re-takes' rows)
    assert {"engine", "nozzle"} <= carried  # (the path was taken)
    if "tolerance" in opts:
        assert out["steps_rejected"] > 0


def _flight(ssp, tmp_path, tag, new, variant, params, algorithm="gauss-seidel", **opts):
    """0.3 s from the trim, the CSV written: (result, steps tried, FMI calls by kind)."""
    mp = pytest.MonkeyPatch()
    mp.setattr(recorder, "CARRY", new)
    mp.setattr(stepping.Snapshot, "write_back", not new)
    mp.setattr(FMUComponent, "CLEAN_STATELESS_STEPS", new)
    calls: dict[str, int] = {}
    for name in ("read_reals", "write_reals", "do_step"):
        real = getattr(FMUComponent, name)

        def counted(self, *args, _real=real, _name=name):
            calls[_name] = calls.get(_name, 0) + 1
            return _real(self, *args)

        mp.setattr(FMUComponent, name, counted)
    try:
        with CoSimSystem(ssp, variant, parameters=params, algorithm=algorithm) as s:
            s.step_history = []
            res = s.simulate(0.3, opts.pop("step", 0.01), out=tmp_path / f"{tag}.csv",
                             progress=False, **opts)  # fmt: skip
            history = s.step_history
    finally:
        mp.undo()
    return res, history, calls


@pytest.mark.parametrize(
    ("variant", "params", "algorithm"),
    [(v, p, "gauss-seidel") for v, p in FLIGHTS] + [(None, {"airframe.q_0": 0.0349}, "jacobi")],
    ids=[*FLIGHT_IDS, "kick-jacobi"],
)
def test_the_cuts_give_the_old_paths_numbers_bit_for_bit(
    ctat_ssp, tmp_path, variant, params, algorithm
):
    ref, ref_steps, ref_calls = _flight(ctat_ssp, tmp_path, "ref", False, variant, params,
                                        algorithm)  # fmt: skip
    new, new_steps, new_calls = _flight(ctat_ssp, tmp_path, "new", True, variant, params,
                                        algorithm)  # fmt: skip
    assert [_bits(r) for r in new["rows"]] == [_bits(r) for r in ref["rows"]]
    assert (tmp_path / "new.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
    for key in stepping.SUMMARY_KEYS:
        assert new[key] == ref[key], key
    assert new_steps == ref_steps
    assert new["max_error_estimate"] > 0.0 or not params
    # fewer fmi2GetReal (the carried outputs) and fmi2SetReal (no write-back); the same
    # fmi2DoStep (every FMU steps at every step as before)
    assert new_calls["read_reals"] < ref_calls["read_reals"] or algorithm == "jacobi"
    assert new_calls["write_reals"] <= ref_calls["write_reals"]
    assert new_calls["do_step"] == ref_calls["do_step"]


def test_the_cuts_under_step_size_control_give_the_old_paths_numbers(ctat_ssp, tmp_path):
    """Midpoint re-takes and rejected steps rolled back (a tolerance the kicked flight's
    first steps miss): every step tried, its error and the rows equal, tolerance 0."""
    kick = {"airframe.q_0": 0.0349}
    ref, ref_steps, _ = _flight(ctat_ssp, tmp_path, "ref", False, None, kick, step=0.05,
                                tolerance=1e-4)  # fmt: skip
    new, new_steps, _ = _flight(ctat_ssp, tmp_path, "new", True, None, kick, step=0.05,
                                tolerance=1e-4)  # fmt: skip
    assert ref["steps_rejected"] > 0
    assert new_steps == ref_steps
    assert [_bits(r) for r in new["rows"]] == [_bits(r) for r in ref["rows"]]
    assert (tmp_path / "new.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
    for key in stepping.SUMMARY_KEYS:
        assert new[key] == ref[key], key
