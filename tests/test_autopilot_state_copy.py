"""The Autopilot FMU's law in an FMU state (issue 30): its copies share the read-only gain
schedule and copy everything else, and a closed-loop run whose every step saves and
restores the autopilot (the error estimate's re-take) flies the same numbers, bit for bit,
as the run that never does. The schedule's ``trim`` keeps its last answer: the plain
schedule's, bit for bit, at every speed asked (repeats, zero, NaN).

References, each independent of the shared-schedule copy: ``copy.deepcopy`` of a plain
:class:`~ftv.core.autopilot.AutopilotLaw` (the copy the FMU state made before), and the
closed-loop run without the error estimate (no state saved or restored at all).
"""

from __future__ import annotations

import copy
import math

import numpy as np

from components.autopilot_fmu import _Law, _Schedule
from ftv.core.autopilot import (
    AutopilotLaw,
    GainSchedule,
    Measurements,
    References,
    default_schedule_text,
)
from ftv.master.system import CoSimSystem

H = 0.01  # s


def _inputs(k: int) -> tuple[Measurements, References]:
    """A short, changing flight near the schedule's speeds (step ``k``)."""
    s = 0.01 * k
    m = Measurements(80.0 + s, 0.1 * s, 3.0, 0.01, 0.02 * math.cos(s), 0.0, 0.02, 0.04,
                     0.0, 100.0 + s, 80.0 + s, 0.001, 0.8, 0.8)  # fmt: skip
    return m, References(82.0, 110.0, 0.0, 0.05, 0.0, 0.0, 1, 0)


def _fields(cmd) -> list[float]:
    return [*cmd.controls.values(), cmd.gamma_c, cmd.phi_c, cmd.V_c, *cmd.rates]


def test_copy_shares_the_schedule_and_copies_the_rest() -> None:
    sched = GainSchedule.from_json(default_schedule_text())
    law = _Law(sched)
    law.start(_inputs(0)[0])
    for k in range(5):
        law.advance(*_inputs(k), H)
    twin = copy.deepcopy(law)
    assert type(twin) is _Law
    assert twin.schedule is law.schedule  # shared: read-only data
    assert twin.xi is not law.xi and twin.loops is not law.loops
    assert twin.__dict__.keys() == law.__dict__.keys()
    assert twin.loops == law.loops and twin.xi.tolist() == law.xi.tolist()
    assert (twin.V_cmd, twin.gamma_cmd, twin.start_at) == (law.V_cmd, law.gamma_cmd, law.start_at)
    # the copy's state is its own: advancing it leaves the original where it was
    xi = law.xi.copy()
    twin.advance(*_inputs(5), H)
    assert np.array_equal(law.xi, xi) and not np.array_equal(twin.xi, xi)


def test_copied_law_flies_as_a_deep_copy_of_the_plain_law() -> None:
    """Both laws advanced alike, copied halfway (shared schedule / plain deepcopy), the
    copies advanced on: every command equal, tolerance 0."""
    sched = GainSchedule.from_json(default_schedule_text())
    ours, ref = _Law(sched), AutopilotLaw(GainSchedule.from_json(default_schedule_text()))
    for law in (ours, ref):
        law.start(_inputs(0)[0])
    for k in range(20):
        if k == 10:
            ours, ref = copy.deepcopy(ours), copy.deepcopy(ref)
        a, b = ours.advance(*_inputs(k), H), ref.advance(*_inputs(k), H)
        assert _fields(a) == _fields(b)
    assert ours.xi.tolist() == ref.xi.tolist()


def test_closed_loop_with_retakes_flies_the_run_without(ctat_ssp, tmp_path) -> None:
    """0.5 s closed loop, kicked in pitch rate: the run with the estimate (the autopilot's
    state saved and restored at every step) and the one without give the same rows."""
    rows = {}
    for est in (True, False):
        with CoSimSystem(ctat_ssp, "closed-loop", parameters={"airframe.q_0": 0.0349}) as s:
            res = s.simulate(0.5, H, out=tmp_path / f"{est}.csv", progress=False, estimate=est)
        rows[est] = res["rows"]
    assert len(rows[True]) == 51
    assert rows[True] == rows[False]


def test_schedule_trim_memo_answers_as_the_plain_schedule() -> None:
    """``_Schedule.trim`` over speeds with repeats, a zero and NaN: the plain schedule's
    answer every time (bits), a copy of its array (changing it changes no later answer)."""
    ours = _Schedule.from_json(default_schedule_text())
    ref = GainSchedule.from_json(default_schedule_text())
    for V in (82.0, 82.0, 82.0, 75.5, 82.0, 0.0, 0.0, math.nan, math.nan, 82.0, 82.0):
        a, s, c = ours.trim(V)
        ra, rs, rc = ref.trim(V)
        assert (math.isnan(a) and math.isnan(ra)) or [a, s, *c.tolist()] == [ra, rs, *rc.tolist()]
        c[:] = 1e9  # a caller's change stays its own
    assert type(ours.trim(82.0)[2][0]) is np.float64 and ours.trim(82.0)[2][0] != 1e9
