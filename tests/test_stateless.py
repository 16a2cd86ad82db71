"""Declared-stateless FMUs (issue 30): the claim holds, and the master's skip of them in
the error estimate's re-take gives the old path's numbers bit for bit.

* every component FMU that declares itself stateless (the ``ftv`` vendor annotation of its
  modelDescription) is stepped through two different histories of its inputs that end at
  the same inputs (the inputs it saw in a closed-loop flight, in order and reversed), reading its
  outputs at every step in one and never in the other: its outputs at the end are equal
  bit for bit (the claim: a function of the current inputs and parameters only);
* the check can fail: the engine (spool dynamics), built in the test with a false
  declaration, is caught by it;
* ``stepping.Run.skip_stateless`` True against False (the old path: every FMU saved,
  restored and stepped again): rows, CSV and every summary number of a fixed-step run
  with the estimate equal, tolerance 0, from the trim, kicked in pitch rate and closed
  loop; and the skip was taken (the stateless FMUs stepped once per step).
"""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from lxml import etree

from ftv.master import stepping
from ftv.master.annotations import declares_stateless
from ftv.master.system import CoSimSystem

ROOT = Path(__file__).resolve().parent.parent
H = 0.01  # s, the communication step of the histories


@pytest.fixture(scope="module")
def ctat(ctat_ssp) -> Path:
    return ctat_ssp


def _bits(values) -> list[bytes]:
    """Every value as its 8 bytes (signed zeros and NaN payloads too)."""
    return [struct.pack("<d", v) for v in values]


def _declared(fmu: Path) -> bool:
    with __import__("zipfile").ZipFile(fmu) as z:
        root = etree.fromstring(z.read("modelDescription.xml"))
    return declares_stateless(root)


def _outputs_after(fmu: Path, names: list[str], history: list[list[float]], read: bool,
                   tmp: Path) -> list[float]:  # fmt: skip
    """A fresh instance of ``fmu`` (fmpy, start values) stepped by H with the inputs
    ``names`` set to each row of ``history`` before each step (its outputs read after each
    step if ``read``); its outputs after the last step."""
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    d = extract(str(fmu), unzipdir=str(tmp))
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, instanceName=tmp.name,
                  modelIdentifier=md.coSimulation.modelIdentifier)  # fmt: skip
    s.instantiate()
    try:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        for k, u in enumerate(history):
            s.setReal([vr[n] for n in names], u)
            s.doStep(k * H, H)
            if read:
                s.getReal(outs)
        return s.getReal(outs)
    finally:
        s.terminate()
        s.freeInstance()


def history_independent(fmu: Path, names: list[str], seen: list[list[float]],
                        tmp: Path) -> bool:  # fmt: skip
    """The check of a stateless declaration: ``fmu``'s outputs after the inputs ``seen``
    (in order, outputs read at every step) equal bit for bit its outputs after the same
    inputs reversed but for the last (never read before the end), and after the last
    inputs held throughout."""
    a = _outputs_after(fmu, names, seen, True, tmp / "a")
    b = _outputs_after(fmu, names, seen[-2::-1] + seen[-1:], False, tmp / "b")
    c = _outputs_after(fmu, names, seen[-1:] * len(seen), False, tmp / "c")
    return _bits(a) == _bits(b) == _bits(c)


@pytest.fixture(scope="module")
def flight(ctat, built_fmus):
    """Per component of a closed-loop flight kicked in pitch rate (the autopilot moves the
    controls; 0.4 s at 10 ms, no estimate): its
    FMU (built from components/ as the archive's are), its connected inputs and the
    values they held at each step."""
    seen: dict[str, list[list[float]]] = {}
    real = CoSimSystem.do_steps

    def spy(comps, t, h):
        for c in comps:
            if c.in_names and c._last_in is not None:
                seen.setdefault(c.name, []).append(list(c._last_in))
        return real(comps, t, h)

    mp = pytest.MonkeyPatch()
    mp.setattr(CoSimSystem, "do_steps", staticmethod(spy))
    try:
        with CoSimSystem(ctat, "closed-loop", parameters={"airframe.q_0": 0.0349}) as s:
            comps = {
                c.name: (built_fmus / c.path.name, list(c.in_names), c.stateless)
                for c in s.components
            }  # fmt: skip
            s.simulate(0.4, H, progress=False, estimate=False)
    finally:
        mp.undo()
    return {n: (*comps[n], rows) for n, rows in seen.items()}


def test_every_declared_stateless_fmu_s_outputs_follow_from_its_inputs(flight, tmp_path):
    declared = {n: v for n, v in flight.items() if v[2]}
    # the components the task names declare it, the ones with state do not
    assert {"nozzle", "coflow_map", "bleed_penalty"} <= set(declared), sorted(declared)
    assert not {"airframe", "engine", "controls"} & set(declared)
    for name, (path, names, _, rows) in declared.items():
        assert _declared(path), name  # what the master read is in the file
        assert rows[0] != rows[-1], f"{name}: its inputs did not move in the flight"
        assert history_independent(path, names, rows, tmp_path / name), name


def test_a_false_declaration_is_caught(flight, tmp_path):
    """The engine (spool lag) built as stateless: its annotation says so, the check fails."""
    path, names, stateless, rows = flight["engine"]
    assert not stateless and rows[0] != rows[-1]
    src = tmp_path / "twin_engine_fmu.py"  # (the build names its files after the script)
    line = '    model_name = "TwinEngine"\n'
    text = (ROOT / "components" / "twin_engine_fmu.py").read_text()
    assert text.count(line) == 1
    src.write_text(text.replace(line, line + "    stateless = True  # false: the spool lags\n"))
    out = tmp_path / "out"
    code = f"from ftv.fmi.build import build_fmu; build_fmu({str(src)!r}, {str(out)!r})"
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]  # (a process of its own, as the build's)
    fmu = out / "TwinEngine.fmu"
    assert _declared(fmu)
    assert not history_independent(fmu, names, rows, tmp_path / "e")


def _run(ssp, tmp_path, tag, skip, variant=None, **params):
    """0.3 s at 10 ms, the estimate on, the CSV written; per step the FMUs stepped."""
    mp = pytest.MonkeyPatch()
    mp.setattr(stepping.Run, "skip_stateless", skip)
    steps: list[str] = []
    real = CoSimSystem.do_steps

    def spy(comps, t, h):
        steps.extend(c.name for c in comps)
        return real(comps, t, h)

    mp.setattr(CoSimSystem, "do_steps", staticmethod(spy))
    try:
        with CoSimSystem(ssp, variant, parameters=params) as s:
            free = [c.name for c in s.components if c.stateless]
            res = s.simulate(0.3, H, out=tmp_path / f"{tag}.csv", progress=False)
    finally:
        mp.undo()
    return res, steps, free


@pytest.mark.parametrize(
    "variant,params",
    [(None, {}), (None, {"airframe.q_0": 0.0349}), ("closed-loop", {"airframe.q_0": 0.0349})],
    ids=["trim", "kick", "closed-loop"],
)
def test_skipping_stateless_fmus_gives_the_old_path_s_numbers_bit_for_bit(
    ctat, tmp_path, variant, params
):
    ref, _, _ = _run(ctat, tmp_path, "ref", False, variant, **params)
    new, steps, free = _run(ctat, tmp_path, "new", True, variant, **params)
    assert [_bits(r) for r in new["rows"]] == [_bits(r) for r in ref["rows"]]
    assert (tmp_path / "new.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
    for key in stepping.SUMMARY_KEYS:
        assert new[key] == ref[key], key  # the estimate's numbers too, exactly
    assert new["max_error_estimate"] > 0.0
    # the skip was taken: each stateless FMU took one fmi2DoStep per step through the
    # system's step calls (the first step, a midpoint one, steps it in the run only)
    assert free
    for name in free:
        assert steps.count(name) == new["steps"], name


def test_the_step_size_control_s_rollback_gives_the_old_path_s_numbers_bit_for_bit(ctat):
    """Midpoint re-takes and rejected steps rolled back (a tolerance the kicked flight's
    first steps miss): every step tried, its error and the rows equal, tolerance 0."""
    runs = []
    for skip in (False, True):
        mp = pytest.MonkeyPatch()
        mp.setattr(stepping.Run, "skip_stateless", skip)
        try:
            with CoSimSystem(ctat, parameters={"airframe.q_0": 0.0349}) as s:
                s.step_history = []
                res = s.simulate(0.3, 0.05, progress=False, tolerance=1e-4)
                runs.append((res, s.step_history))
        finally:
            mp.undo()
    (ref, ref_steps), (new, new_steps) = runs
    assert ref["steps_rejected"] > 0  # the rollback was taken
    assert new_steps == ref_steps  # (t, h, error, accepted) of every step tried, exactly
    assert [_bits(r) for r in new["rows"]] == [_bits(r) for r in ref["rows"]]
    for key in stepping.SUMMARY_KEYS:
        assert new[key] == ref[key], key
