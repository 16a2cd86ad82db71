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
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ftv.master.system import CoSimSystem
from tests.test_fmi_infra import c_host  # noqa: F401 - the compiled C host (a fixture)

FIXTURES = Path(__file__).parent / "ssp_fixtures"
STEPS, H = 1500, 0.01
#: agreement asked on every airframe output: |a - b| <= REL max(|b|, 1) (SI units)
REL = 1e-6


def _airframe_outputs(system) -> list[str]:
    return [n for n, _ in system.output_names() if n.startswith("airframe.")]


def _fmpy_ssp(archive: Path, names: list[str], hand_set: str = "") -> dict:
    """fmpy.ssp.simulate_ssp in a subprocess, with no parameter set (``hand_set`` "") or
    with the one run_fmpy_ssp.py builds from the bound .ssv files (``"bound"``), or that
    and the engine's throttle inputs (``"bound+throttle"``): the last values."""
    code = (
        "import json, sys\n"
        f"sys.path.insert(0, {str(FIXTURES)!r})\n"
        "from fmpy.ssp.simulation import simulate_ssp\n"
        "from fmpy.ssp.ssd import Parameter\n"
        "from run_fmpy_ssp import parameter_set\n"
        f"ps = parameter_set({str(archive)!r}) if {bool(hand_set)!r} else None\n"
        f"if {hand_set == 'bound+throttle'!r}:\n"
        "    v = {p.name: p.value for p in ps.parameters}\n"
        "    ps.parameters += [Parameter(name=f'engine.throttle_{s}', type='Real',\n"
        "                      value=v[f'controls.throttle_{s}_cmd']) for s in 'LR']\n"
        f"res = simulate_ssp({str(archive)!r}, stop_time={(STEPS - 0.5) * H!r}, "
        f"step_size={H!r}, parameter_set=ps)\n"
        "print(json.dumps({'rows': len(res), "
        f"'values': {{n: float(res[-1][n]) for n in {names!r}}}}}))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-4000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def _master_with_fmpy_first_step(
    archive: Path, steps: int = STEPS, parameters: dict | None = None
) -> tuple[dict[str, float], int]:
    """Our master (Jacobi coupling, the archive's parameter sets applied, then
    ``parameters``) stepped as fmpy.ssp steps: after initialisation every connected input
    is set to 0.0 (fmpy's connector start), then each step's inputs are the outputs after
    the last step; ``steps`` steps of H."""
    with CoSimSystem(archive, parameters=parameters, algorithm="jacobi") as s:
        names = _airframe_outputs(s)
        s.initialize(0.0, steps * H)
        s.exit_initialization()
        for c in s.structure.connections:
            s.set(f"{c.end_element}.{c.end_connector}", 0.0)
        for comp in s.components:
            comp.forget_inputs()  # the master's book no longer knows what they hold
        for _ in range(steps - 1):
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
    from ftv.builder.regenerate_start import trim_default

    before = ts.TRIMMED_START_FILE.read_bytes()
    trim = trim_default(built_fmus)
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
        from ftv.core.start_point import start_value  # the tracked trimmed start

        assert h.get("throttle_L") == pytest.approx(
            start_value("controls", "throttle_L_cmd", "1"), abs=1e-12
        )
    finally:
        h.close()


@pytest.fixture(scope="module")
def external_air(ctat_ssp, tmp_path_factory) -> Path:
    """The external-air variant as fmpy.ssp can open it: the archive with its
    external-air.ssd as the SystemStructure.ssd (fmpy.ssp reads no other)."""
    import zipfile

    out = tmp_path_factory.mktemp("ea") / "external-air.ssp"
    with zipfile.ZipFile(ctat_ssp) as src:
        files = {i.filename: src.read(i.filename) for i in src.infolist() if not i.is_dir()}
    files["SystemStructure.ssd"] = files["external-air.ssd"]
    with zipfile.ZipFile(out, "w") as dst:
        for name, data in files.items():
            dst.writestr(name, data)
    return out


def test_external_air_with_a_hand_built_set_flies_like_our_master(external_air):
    # issue 29: with the parameter set built by hand from the bound .ssv files,
    # external-air ended 53 m high and 3.9 m/s slow (the docs said 33 m, for default):
    # fmpy.ssp sets no input before initialisation, and the engine, started steady at its
    # throttle inputs' start value (the default trim's 0.785, where external-air trims at
    # 0.594), climbed it into a phugoid. Its set now binds the spools (the steady spool of
    # its own trimmed throttle, Reals): the bound set alone is our master's run with
    # fmpy's first step (the zero-input step is all that is left of the difference, -5.9
    # m after 15 s in both), and the throttle inputs set too change nothing
    pytest.importorskip("fmpy.ssp.simulation")
    ref, _ = _master_with_fmpy_first_step(external_air)
    names = ["airframe.h", "airframe.V", "airframe.theta"]
    bound = _fmpy_ssp(external_air, names, "bound")["values"]
    fixed = _fmpy_ssp(external_air, names, "bound+throttle")["values"]
    print(f"\nexternal-air, fmpy.ssp, bound .ssv values: h = {bound['airframe.h']:.3f} m, "
          f"V = {bound['airframe.V']:.3f} m/s; with the engine's throttle inputs: h = "
          f"{fixed['airframe.h']:.3f} m, V = {fixed['airframe.V']:.3f} m/s (our master, "
          f"fmpy's first step: {ref['airframe.h']:.3f} m, {ref['airframe.V']:.3f} m/s)"
          )  # fmt: skip
    for n in names:
        assert bound[n] == pytest.approx(ref[n], rel=REL, abs=REL), n
        assert fixed[n] == pytest.approx(ref[n], rel=REL, abs=REL), n


def test_the_fmu_says_what_the_host_needs(built_fmus):
    # needsExecutionTool="false", yet the FMU needs a CPython shared library with numpy
    # and scipy: in the description, the vendor annotation and documentation/index.html,
    # with the versions of pyproject.toml (read here with tomllib: the reference)
    import html
    import tomllib
    import zipfile

    from lxml import etree

    project = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]
    deps = {d.split(">=")[0]: ">=" + d.split(">=")[1] for d in project["dependencies"]
            if d.split(">=")[0] in ("numpy", "scipy")}  # fmt: skip
    with zipfile.ZipFile(built_fmus / "TwinEngine.fmu") as z:
        root = etree.fromstring(z.read("modelDescription.xml"))
        doc = html.unescape(z.read("documentation/index.html").decode())
    assert root.find("CoSimulation").get("needsExecutionTool") == "false"
    rt = root.find("VendorAnnotations/Tool[@name='ftv.runtime']/Runtime")
    assert rt.get("python") == project["requires-python"] == ">=3.11"
    assert {r.get("name"): r.get("version") for r in rt.findall("Requires")} == deps
    desc = root.get("description")
    assert "CPython >=3.11 shared library" in desc and "numpy >=1.26 and scipy >=1.11" in desc
    for text in ("FTV_FMU_LIBPYTHON", "PYTHONPATH", ">=1.26", ">=1.11", "needsExecutionTool"):
        assert text in doc, text


def test_a_host_without_numpy_is_told_what_is_missing(built_fmus, tmp_path, c_host):  # noqa: F811
    # a C host whose Python finds no numpy (a stand-in package that fails to import as a
    # missing one does): fmi2Instantiate fails, the log names numpy and what to set
    import sysconfig

    from fmpy import extract, read_model_description

    fake = tmp_path / "fake" / "numpy"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text(
        "raise ModuleNotFoundError(\"No module named 'numpy'\", name='numpy')\n"
    )
    path = built_fmus / "Airframe.fmu"
    md = read_model_description(str(path))
    fmu_dir = extract(str(path), unzipdir=str(tmp_path / "fmu"))
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "LD_"))}
    env.update(PYTHONPATH=str(fake.parent), PYTHONNOUSERSITE="1",
               FTV_FMU_CACHE=str(tmp_path / "cache"))  # fmt: skip
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    run = subprocess.run(
        [c_host, "--libpython", str(libpython), fmu_dir, md.coSimulation.modelIdentifier,
         md.guid, "1", "0.01", "0", "100.0", "39"],
        capture_output=True, text=True, env=env, timeout=120,
    )  # fmt: skip
    assert run.returncode == 2 and "FAILED fmi2Instantiate" in run.stdout, run.stdout
    assert "FMU Airframe needs numpy and scipy importable by the host's Python" in run.stderr
    assert "No module named 'numpy'" in run.stderr and "set PYTHONPATH" in run.stderr
