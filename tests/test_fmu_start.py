"""The FMUs fly as shipped (issue 29 section 2): their own start values are the default
system's trimmed cruise, and fmi2DoStep refuses a communication point that is not the
FMU's time.

* ``fmpy.ssp.simulate_ssp`` applies no parameter set: the default system's archive
  flies the trimmed cruise on the FMUs' start values alone (it fell out of the ISA range at
  t = 10.4 s before), and agrees to 1e-6 with our master run on the archive's parameter
  sets (the full-precision trim) with fmpy.ssp's own first step: fmpy.ssp sets every
  connector to 0.0 before its first fmi2DoStep, so our master's Jacobi run here does the
  same (every connected input set to 0.0 after initialisation, then Jacobi steps). The
  agreement then checks that the FMUs' start values are the trimmed start (rounded to 12
  digits: ftv/data/ctat/trimmed_start.json) as the parameter sets give it.
* The tracked trimmed start agrees with a fresh trim (a regression check of the data file
  against the trim it comes from), and the check names a value that moved.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from ftv.master.system import CoSimSystem

FIXTURES = Path(__file__).parent / "ssp_fixtures"
STEPS, H = 1500, 0.01
#: agreement asked on every airframe output: |a - b| <= REL max(|b|, 1) (SI units)
REL = 1e-6


def _airframe_outputs(system) -> list[str]:
    return [n for n, _ in system.output_names() if n.startswith("airframe.")]


def _fmpy_ssp(archive: Path, names: list[str], extra: str = "") -> dict:
    """fmpy.ssp.simulate_ssp with no parameter set, in a subprocess: the last values."""
    code = (
        "import json, sys\n"
        "from fmpy.ssp.simulation import simulate_ssp\n"
        f"res = simulate_ssp({str(archive)!r}, stop_time={(STEPS - 0.5) * H!r}, "
        f"step_size={H!r})\n"
        "print(json.dumps({'rows': len(res), "
        f"'values': {{n: float(res[-1][n]) for n in {names!r}}}}}))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-4000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def _master_with_fmpy_first_step(archive: Path) -> tuple[dict[str, float], int]:
    """Our master (Jacobi coupling, the archive's parameter sets applied) stepped as
    fmpy.ssp steps: after initialisation every connected input is set to 0.0 (fmpy's
    connector start), then each step's inputs are the outputs after the last step."""
    with CoSimSystem(archive, algorithm="jacobi") as s:
        names = _airframe_outputs(s)
        s.initialize(0.0, STEPS * H)
        s.exit_initialization()
        for c in s.structure.connections:
            s.set(f"{c.end_element}.{c.end_connector}", 0.0)
        for comp in s.components:
            comp.forget_inputs()  # the master's book no longer knows what they hold
        for _ in range(STEPS - 1):
            s.step(H)
        # the last step without the propagation after it: fmpy.ssp reads the outputs
        # after each step before it sets the next inputs
        s.do_steps(s.components, s.time, H)
        return {n: s.get(n) for n in names}, len(names)


@pytest.fixture(scope="module")
def master_run(ctat_ssp):
    return _master_with_fmpy_first_step(ctat_ssp)


def test_fmpy_ssp_flies_the_archive_on_the_fmus_start_values(ctat_ssp, master_run):
    pytest.importorskip("fmpy.ssp.simulation")
    ref, n = master_run
    out = _fmpy_ssp(ctat_ssp, sorted(ref))
    assert out["rows"] == STEPS
    worst, where = max((abs(out["values"][k] - b) / max(abs(b), 1.0), k) for k, b in ref.items())
    print(f"\nfmpy.ssp (nothing applied) vs our master ({n} airframe outputs): {worst:.2e} "
          f"(worst {where})")  # fmt: skip
    assert worst <= REL
    # and that is the trimmed cruise, disturbed only by fmpy's zero-input first step
    # (10 ms without thrust or throttle): within a few metres and 0.5 m/s after 15 s
    assert abs(out["values"]["airframe.h"]) < 10.0
    assert out["values"]["airframe.V"] == pytest.approx(80.0, abs=0.5)


def test_the_fmus_start_values_are_the_tracked_trimmed_start(built_fmus):
    from fmpy import read_model_description

    from ftv.core.start_point import start_value

    def starts(model: str) -> dict[str, float]:
        md = read_model_description(str(built_fmus / f"{model}.fmu"))
        return {v.name: float(v.start) for v in md.modelVariables if v.start is not None
                and v.type == "Real"}  # fmt: skip

    ctl, air, eng = starts("Controls"), starts("Airframe"), starts("TwinEngine")
    for n in ("throttle_L", "throttle_R", "ms_pitch_L", "ms_pitch_R", "ms_yaw"):
        assert ctl[f"{n}_cmd"] == start_value("controls", f"{n}_cmd", "1")
    for n, u in (("u", "m/s"), ("w", "m/s"), ("theta", "rad"), ("h", "m"), ("q", "rad/s")):
        assert air[f"{n}_0"] == start_value("airframe", f"{n}_0", u)
    assert eng["throttle_L"] == eng["throttle_R"] == ctl["throttle_L_cmd"]
    # the data's state is a level cruise at the system.toml [start] speed (hand check)
    assert math.hypot(air["u_0"], air["w_0"]) == pytest.approx(80.0, rel=1e-9)
    assert air["theta_0"] == pytest.approx(math.atan2(air["w_0"], air["u_0"]), abs=1e-9)


def test_the_tracked_trimmed_start_agrees_with_a_fresh_trim(built_fmus):
    # regression check of ftv/data/ctat/trimmed_start.json against the trim it comes from
    from ftv.builder import trimmed_start as ts

    before = ts.TRIMMED_START_FILE.read_bytes()
    trim = ts.trim_default(built_fmus)
    assert ts.check(trim) == []
    ts.require_current(trim)
    moved = {k: dict(v) for k, v in trim.items()}
    moved["controls"]["throttle_L_cmd"] *= 1.0 + 1e-6  # beyond TRIM (1e-9 relative)
    with pytest.raises(ts.StaleStartError, match=r"controls\.throttle_L_cmd.*--write"):
        ts.require_current(moved)
    moved["controls"]["throttle_L_cmd"] = trim["controls"]["throttle_L_cmd"] * (1 + 1e-11)
    assert ts.check(moved) == []  # another machine's last digits: agrees
    assert ts.TRIMMED_START_FILE.read_bytes() == before  # the check never writes


def test_a_step_from_another_time_than_the_fmus_is_refused(built_fmus, tmp_path):
    # FMI 2.0 4.2.4: a step starts where the last ended; the refusal is fmi2Error (3) with
    # a message naming both times, and leaves the instance as it was
    from tests.test_fmi_infra import FMI2_ERROR, Host, status_of

    h = Host(built_fmus / "Controls.fmu", tmp_path / "c", instance="c")
    try:
        h.init()
        t = 0.0
        for _ in range(10):  # the host sums its steps: t differs from n h by round-off
            h.fmu.doStep(t, 0.1)
            t += 0.1
        assert t != 1.0 and status_of(lambda: h.fmu.doStep(1.0, 0.1)) == 0  # round-off
        assert status_of(lambda: h.fmu.doStep(1.2, 0.1)) == FMI2_ERROR  # skips 1.1 .. 1.2
        msg = h.errors()[-1]
        assert "fmi2DoStep" in msg and "currentCommunicationPoint 1.2 s" in msg
        assert "the FMU's time 1.1 s" in msg and "ahead by 0.1 s" in msg
        assert status_of(lambda: h.fmu.doStep(1.0, 0.1)) == FMI2_ERROR
        assert "behind" in h.errors()[-1]
        assert status_of(lambda: h.fmu.doStep(1.1, 0.1)) == 0  # not failed by the refusals
        assert h.get("throttle_L") == pytest.approx(0.785209952209, abs=1e-12)
    finally:
        h.close()
