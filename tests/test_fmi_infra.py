"""Tests of the FMU infrastructure (ftv.fmi): build, validate, run, errors, state, hosts.

The test component is a first-order lag (tests/fmi_fixtures/lag_slave.py) with a closed
form. It is built once per session (twice, under two model names, plus once without the
C shim); the FMUs run in this process through fmpy, in a fresh virtual environment that
has only numpy, scipy and fmpy, and in a C host.
"""

from __future__ import annotations

import importlib.util
import math
import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)
from fmpy.validation import validate_fmu
from lxml import etree

from ftv.core.fmi.slave import FmuDeclarationError, FtvSlave, Var
from ftv.fmi.build import FmuBuildError, build_fmu, rewrite_ftv_imports

slow = pytest.mark.slow  # registered in pyproject.toml

FIXTURES = Path(__file__).parent / "fmi_fixtures"
LAG_SCRIPT = FIXTURES / "lag_slave.py"
FMI2_ERROR, FMI2_DISCARD = 3, 2


# ------------------------------------------------------------------ fixtures / helpers
@pytest.fixture(scope="session")
def fmus(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("fmus")
    return {
        "A": build_fmu(LAG_SCRIPT, out),
        "B": build_fmu(
            LAG_SCRIPT, out, [FIXTURES / "extra_resource.txt"], model_name="FtvTestLagB"
        ),
        "noshim": build_fmu(LAG_SCRIPT, out, model_name="FtvTestLagNoShim", c_shim=False),
    }


@pytest.fixture(scope="session")
def lag_module():
    """The fixture script imported directly (the physics core, for direct calls)."""
    spec = importlib.util.spec_from_file_location("lag_slave_direct", LAG_SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class Host:
    """An fmpy FMU2Slave with a logger that records (status, category, message)."""

    def __init__(
        self, fmu: Path, unzipdir: Path, instance="inst", logging_on=False, instantiate=True
    ):
        self.md = read_model_description(fmu)
        self.dir = unzipdir if unzipdir.exists() else Path(extract(fmu, unzipdir=unzipdir))
        self.var = {v.name: v for v in self.md.modelVariables}
        self.msgs: list[tuple[int, str, str]] = []
        self.cb = fmi2CallbackFunctions()
        self.cb.logger = fmi2CallbackLoggerTYPE(self._log)
        self.cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        # no fmpy.logging.addLoggerProxy: it is process-global (the last instance's logger
        # gets every message). The message then arrives unformatted: the ftv shim passes
        # it as the format string with '%' doubled.
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=str(self.dir),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=instance,
        )
        if instantiate:
            self.fmu.instantiate(callbacks=self.cb, loggingOn=logging_on)

    def _log(self, env, inst, status, category, message):
        text = message.decode().replace("%%", "%")
        self.msgs.append((status, (category or b"").decode(), text))

    def errors(self) -> list[str]:
        return [m for s, _, m in self.msgs if s >= FMI2_ERROR]

    def set(self, **values):
        for name, value in values.items():
            v = self.var[name]
            setter = {
                "Real": self.fmu.setReal,
                "Integer": self.fmu.setInteger,
                "Boolean": self.fmu.setBoolean,
                "String": self.fmu.setString,
            }[v.type]
            setter([v.valueReference], [value])

    def get(self, *names):
        out = []
        for name in names:
            v = self.var[name]
            getter = {
                "Real": self.fmu.getReal,
                "Integer": self.fmu.getInteger,
                "Boolean": self.fmu.getBoolean,
                "String": self.fmu.getString,
            }[v.type]
            out.append(getter([v.valueReference])[0])
        return out if len(out) > 1 else out[0]

    def init(self, **values):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(**values)
        self.fmu.exitInitializationMode()

    def close(self):
        if self.fmu is not None:
            status_of(self.fmu.terminate)
            self.fmu.freeInstance()
            self.fmu = None


@pytest.fixture
def host(tmp_path):
    """Make Hosts (FMU instances) that are freed at teardown, whatever the test did."""
    made: list[Host] = []

    def make(fmu: Path, name: str = "x", **kwargs) -> Host:
        h = Host(fmu, tmp_path / name, **kwargs)
        made.append(h)
        return h

    yield make
    for h in made:
        h.close()


def status_of(call) -> int:
    try:
        call()
    except FMICallException as exc:
        return exc.status
    return 0


def _core_name(fmu: Path) -> str:
    import zipfile

    names = zipfile.ZipFile(fmu).namelist()
    return next(n.split("/")[1] for n in names if n.startswith("resources/_ftvcore_"))


def model_description_xml(fmu: Path):
    import zipfile

    with zipfile.ZipFile(fmu) as z:
        return etree.fromstring(z.read("modelDescription.xml"))


# ------------------------------------------------------------------ build and description
def test_built_fmus_validate_and_carry_what_they_need(fmus):
    import zipfile

    for fmu in fmus.values():
        assert validate_fmu(str(fmu)) == [], fmu
    names = zipfile.ZipFile(fmus["A"]).namelist()
    assert "binaries/linux64/FtvTestLag.so" in names  # the ftv shim
    assert "binaries/linux64/libpythonfmu-export.so" in names  # pythonfmu's binary
    assert "resources/pythonfmu/fmi2slave.py" in names  # pythonfmu's runtime, carried
    core = sorted({n.split("/")[1] for n in names if n.startswith("resources/_ftvcore_")})
    comp = sorted({n.split("/")[1] for n in names if n.startswith("resources/_ftvcomp_")})
    assert len(core) == 1 and len(comp) == 1 and comp[0].startswith("_ftvcomp_FtvTestLag_")
    slave = zipfile.ZipFile(fmus["A"]).read("resources/slavemodule.txt").decode().strip()
    assert slave.startswith("_ftvslave_FtvTestLag_") and f"resources/{slave}.py" in names
    vendored = [
        n for n in names if n.startswith((f"resources/{core[0]}/", f"resources/{comp[0]}/"))
    ]
    assert f"resources/{core[0]}/core/fmi/slave.py" in vendored
    assert f"resources/{comp[0]}/lag_slave.py" in vendored  # the component script
    # the core is the whole of ftv/core (shared by every FMU of the same core, issue 14)
    shipped = {n.split("/", 2)[2] for n in vendored if n.startswith(f"resources/{core[0]}/")}
    here = Path(__file__).resolve().parents[1] / "ftv"
    assert {p.relative_to(here).as_posix() for p in (here / "core").rglob("*.py")} <= shipped
    assert not [n for n in vendored if "/tests/" in n]
    # bytecode: the build's own compilation of each vendored module, one file per source
    tag = sys.implementation.cache_tag
    pycs = {n for n in vendored if "__pycache__" in n}
    sources = [n for n in vendored if n.endswith(".py")]
    assert pycs == {n.rsplit("/", 1)[0] + f"/__pycache__/{n.rsplit('/', 1)[1][:-3]}.{tag}.pyc"
                    for n in sources}  # fmt: skip
    assert f"resources/{core[0]}/fmi/build.py" not in vendored
    component = zipfile.ZipFile(fmus["A"]).read(f"resources/{comp[0]}/lag_slave.py").decode()
    assert f"from {core[0]}.core.fmi.slave import" in component and "from ftv" not in component
    assert "resources/extra_resource.txt" in zipfile.ZipFile(fmus["B"]).namelist()
    # the no-shim FMU runs pythonfmu's binary directly
    names = zipfile.ZipFile(fmus["noshim"]).namelist()
    assert "binaries/linux64/libpythonfmu-export.so" not in names


def test_units_display_units_and_unit_definitions(fmus):
    md = read_model_description(fmus["A"])
    var = {v.name: v for v in md.modelVariables}
    assert var["u"].unit == "m/s" and var["tau"].unit == "s" and var["k"].unit == "1"
    assert var["theta"].unit == "rad" and var["theta"].displayUnit == "deg"
    assert {v.unit for v in md.modelVariables if v.type == "Real"} == {
        u.name for u in md.unitDefinitions
    }
    root = model_description_xml(fmus["A"])
    base = {u.get("name"): dict(u.find("BaseUnit").attrib) for u in root.iter("Unit")}
    assert base["m/s"] == {"m": "1", "s": "-1"}
    assert base["rad"] == {"rad": "1"} and base["1"] == {}
    deg = root.find("UnitDefinitions/Unit[@name='rad']/DisplayUnit[@name='deg']")
    assert float(deg.get("factor")) == pytest.approx(180.0 / math.pi, rel=1e-15)
    assert all(sv.get("description") for sv in root.iter("ScalarVariable"))
    assert (float(var["u"].min), float(var["u"].max)) == (-100.0, 100.0)  # declared range


def test_dependencies_are_as_declared(fmus):
    md = read_model_description(fmus["A"])
    out = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    assert out == {"y": [], "e": ["u"], "theta": [], "n_steps": [], "holding": ["hold"]}
    init = {
        u.variable.name: None if u.dependencies is None else sorted(d.name for d in u.dependencies)
        for u in md.initialUnknowns
    }
    assert init == {
        "y": ["y0"],
        "e": ["k", "u", "y0"],
        "theta": ["v_ref", "y0"],
        "n_steps": [],
        "holding": None,  # not declared: depends on all knowns
    }
    root = model_description_xml(fmus["A"])
    y = root.find("ModelStructure/Outputs/Unknown[@index='9']")
    assert y.get("dependencies") == ""  # written, empty: depends on no input


def test_default_experiment_tool_and_repeatable_description(fmus, tmp_path):
    md = read_model_description(fmus["A"])
    de = md.defaultExperiment
    assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == (0.0, 2.0, 0.01)
    assert md.generationTool.startswith("ftv ") and "PythonFMU 0.7.0" in md.generationTool
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert not md.coSimulation.needsExecutionTool
    one, two = build_fmu(LAG_SCRIPT, tmp_path / "1"), build_fmu(LAG_SCRIPT, tmp_path / "2")
    a, b = model_description_xml(one), model_description_xml(two)
    for root in (a, b):
        root.attrib.pop("generationDateAndTime")
    if _core_name(one) == _core_name(two):  # same vendored content: same GUID
        assert etree.tostring(a) == etree.tostring(b)
    else:  # ftv changed in between (someone is editing it): only the GUID differs
        assert a.get("guid") != b.get("guid")
        for root in (a, b):
            root.attrib.pop("guid")
        assert etree.tostring(a) == etree.tostring(b)
    assert read_model_description(fmus["B"]).guid != md.guid


# ------------------------------------------------------------------ running
def test_simulate_equals_direct_core_and_closed_form(fmus, lag_module):
    k, u, tau, y0, dt = 1.5, 2.0, 0.3, 0.5, 0.01
    res = simulate_fmu(
        fmus["A"],
        start_values={"u": u, "k": k, "tau": tau, "y0": y0},
        output_interval=dt,
        output=["y", "e", "n_steps"],
    )
    core = lag_module.LagCore(tau, y0)
    direct = [core.y]
    for _ in range(len(res) - 1):
        core.advance(k * u, dt)
        direct.append(core.y)
    assert np.max(np.abs(res["y"] - np.array(direct))) <= 1e-12
    closed = k * u + (y0 - k * u) * np.exp(-res["time"] / tau)
    assert np.max(np.abs(res["y"] - closed)) <= 1e-12
    assert np.max(np.abs(res["e"] - (k * u - res["y"]))) <= 1e-12
    assert res["n_steps"][-1] == len(res) - 1
    # fmpy deletes its extraction folder after a run; a second run in this process must
    # still work (the vendored core runs from the per-user cache)
    res2 = simulate_fmu(fmus["A"], start_values={"u": u, "k": k, "tau": tau, "y0": y0})
    assert res2["y"][-1] == pytest.approx(closed[-1], abs=1e-12)


def test_direct_feedthrough_without_a_step(fmus, host):
    h = host(fmus["A"], "x")
    h.init(u=1.0)
    h.fmu.doStep(0.0, 0.1)
    y, e = h.get("y", "e")
    h.set(u=3.0, hold=True)
    assert h.get("y") == y  # no feed-through: unchanged until the next step
    assert h.get("e") == pytest.approx(3.0 - y, abs=1e-15)  # feed-through
    assert h.get("holding") == 1
    h.set(k=2.0)  # tunable parameter
    assert h.get("e") == pytest.approx(6.0 - y, abs=1e-15)
    h.fmu.doStep(0.1, 0.1)
    assert h.get("y") == y  # held


def test_python_exception_gives_fmi2error_and_a_log_message(fmus, host):
    h = host(fmus["A"], "x", instance="boom")
    h.init(u=1.0)
    h.fmu.doStep(0.0, 0.1)
    saved = h.fmu.getFMUstate()
    h.set(fail_mode=1)
    assert status_of(lambda: h.fmu.doStep(0.1, 0.1)) == FMI2_ERROR
    msg = h.errors()[-1]
    for part in (
        "FtvTestLag",
        "'boom'",
        "fmi2DoStep",
        "t=0.1 s",
        "ZeroDivisionError",
        "lag_slave.py:",
    ):
        assert part in msg, msg
    # the instance stays failed until a state is restored
    h.set(fail_mode=0)
    assert status_of(lambda: h.fmu.doStep(0.1, 0.1)) == FMI2_ERROR
    assert "failed earlier" in h.errors()[-1]
    h.fmu.setFMUstate(saved)
    h.fmu.doStep(0.1, 0.1)
    assert h.get("n_steps") == 2
    # an exception while computing outputs: they are computed when first read after the
    # step (from the inputs set then), so the read fails with it - fmi2Error, the message,
    # no value - and, outputs changing no state, the instance does not: the next read
    # computes them again
    h.set(fail_mode=2)
    assert status_of(lambda: h.fmu.doStep(0.2, 0.1)) == 0  # fmi2OK
    y_vr = h.var["y"].valueReference
    assert status_of(lambda: h.fmu.getReal([y_vr])) == FMI2_ERROR
    assert "RuntimeError: fail_mode 2" in h.errors()[-1]
    assert "fmi2GetReal" in h.errors()[-1]
    h.set(fail_mode=0)
    assert h.get("n_steps") == 3 and math.isfinite(h.get("y"))
    h.fmu.freeFMUstate(saved)
    # an exception in initialize
    h = host(fmus["A"], "x", instance="init")
    h.fmu.setupExperiment(startTime=0.0)
    h.fmu.enterInitializationMode()
    h.set(fail_mode=3)
    assert status_of(h.fmu.exitInitializationMode) == FMI2_ERROR
    assert "fmi2ExitInitializationMode" in h.errors()[-1]
    assert status_of(lambda: h.fmu.doStep(0.0, 0.1)) == FMI2_ERROR


def test_traceback_is_logged_at_debug_level_only_when_asked(fmus, host):
    quiet = host(fmus["A"], "x", instance="quiet")
    loud = host(fmus["A"], "x", instance="loud", logging_on=True)
    for h in (quiet, loud):
        h.init(fail_mode=1)
        assert status_of(lambda h=h: h.fmu.doStep(0.0, 0.1)) == FMI2_ERROR
    assert len(quiet.errors()) == 1 and len(quiet.msgs) == 1  # errors always get through
    assert any("Traceback" in m and c == "logAll" for _, c, m in loud.msgs)


def test_nan_and_out_of_range_inputs_fail_the_step_naming_them(fmus, host):
    h = host(fmus["A"], "x")
    h.init(u=1.0)
    h.fmu.doStep(0.0, 0.1)
    y1 = h.get("y")
    h.set(u=float("nan"))
    assert status_of(lambda: h.fmu.doStep(0.1, 0.1)) == FMI2_ERROR
    assert "input 'u' is nan" in h.errors()[-1]
    h.set(u=150.0)
    assert status_of(lambda: h.fmu.doStep(0.1, 0.1)) == FMI2_ERROR
    assert "input 'u' = 150.0 m/s is outside its range [-100.0, 100.0] m/s" in h.errors()[-1]
    h.set(u=1.0, k=20.0)
    assert status_of(lambda: h.fmu.doStep(0.1, 0.1)) == FMI2_ERROR
    assert "parameter 'k' = 20.0 1 is outside its range [0.0, 10.0] 1" in h.errors()[-1]
    # nothing was changed by the failed steps: correcting the input continues exactly
    h.set(k=1.0)
    h.fmu.doStep(0.1, 0.1)
    assert h.get("y") == pytest.approx(1.0 + (y1 - 1.0) * math.exp(-0.1 / 0.5), abs=1e-15)
    assert h.get("n_steps") == 2
    # a fixed parameter cannot change after initialization; a wrong type is refused
    assert status_of(lambda: h.set(tau=2.0)) == FMI2_ERROR
    assert "parameter 'tau' is fixed" in h.errors()[-1]
    assert status_of(lambda: h.fmu.getReal([h.var["n_steps"].valueReference])) == FMI2_ERROR
    assert "is Integer variable 'n_steps', not a Real" in h.errors()[-1]


def test_a_logged_warning_is_returned_as_fmi2warning(fmus, host):
    h = host(fmus["A"])
    h.init(u=60.0)
    assert h.fmu.fmi2DoStep(h.fmu.component, 0.0, 0.1, 1) == 1  # fmi2Warning
    assert [m for s, _, m in h.msgs if s == 1][-1].endswith("input u = 60.0 m/s is above 50 m/s")


def test_failing_setup_fails_instantiation_with_the_reason(fmus, tmp_path, monkeypatch):
    monkeypatch.setenv("FTV_TEST_LAG_SETUP_FAILS", "1")
    h = Host(fmus["A"], tmp_path / "x", instance="nosetup", instantiate=False)
    with pytest.raises(Exception, match="Failed to instantiate"):
        h.fmu.instantiate(callbacks=h.cb)
    h.fmu.freeLibrary()
    msg = h.errors()[-1]
    assert "FtvTestLag instance 'nosetup': setup failed" in msg
    assert "RuntimeError: setup fails on purpose" in msg


def test_without_the_shim_errors_are_discard_and_logged(fmus, host):
    h = host(fmus["noshim"], "x", logging_on=True)
    h.init(fail_mode=1)
    assert status_of(lambda: h.fmu.doStep(0.0, 0.1)) == FMI2_DISCARD
    assert "ZeroDivisionError" in h.errors()[-1]


def test_fmu_state_rolls_back_exactly(fmus, host):
    h = host(fmus["A"], "x")
    h.init(u=2.0, tau=0.2)
    t, dt = 0.0, 0.05
    for _ in range(5):
        h.fmu.doStep(t, dt)
        t += dt
    state, t_saved = h.fmu.getFMUstate(), t

    def run(u_values):
        nonlocal t
        out = []
        for u in u_values:
            h.set(u=u)
            h.fmu.doStep(t, dt)
            t += dt
            out.append((h.get("y"), h.get("e"), h.get("n_steps"), h.get("holding")))
        return out

    first = run([2.0, -1.0, 3.0, 0.5, 0.5])
    h.fmu.setFMUstate(state)
    t = t_saved
    assert run([2.0, -1.0, 3.0, 0.5, 0.5]) == first  # bit for bit, counter included
    h.fmu.setFMUstate(state)  # a state can be restored any number of times
    t = t_saved
    assert run([2.0, -1.0, 3.0, 0.5, 0.5]) == first
    blob = h.fmu.serializeFMUstate(state)
    restored = h.fmu.deSerializeFMUstate(blob)
    h.fmu.setFMUstate(restored)
    t = t_saved
    assert run([2.0, -1.0, 3.0, 0.5, 0.5]) == first
    h.fmu.freeFMUstate(state)
    h.fmu.freeFMUstate(restored)


def test_two_instances_in_one_process_are_independent(fmus, host, lag_module):
    a = host(fmus["A"], "x", instance="a")
    b = host(fmus["A"], "x", instance="b")
    a.init(u=1.0, tau=0.5)
    b.init(u=-4.0, tau=0.1, k=2.0)
    ca, cb = lag_module.LagCore(0.5, 0.0), lag_module.LagCore(0.1, 0.0)
    t = 0.0
    for n in range(20):
        a.fmu.doStep(t, 0.01)
        ca.advance(1.0, 0.01)
        if n % 2 == 0:  # b steps half as often, with twice the step
            b.fmu.doStep(t, 0.02)
            cb.advance(-8.0, 0.02)
        t += 0.01
    assert a.get("y") == pytest.approx(ca.y, abs=1e-12)
    assert b.get("y") == pytest.approx(cb.y, abs=1e-12)
    assert (a.get("n_steps"), b.get("n_steps")) == (20, 10)


def test_two_different_fmus_load_in_one_process(fmus, host):
    a = host(fmus["A"], "a")
    b = host(fmus["B"], "b")
    a.init(u=1.0)
    b.init(u=2.0)
    for i in range(3):
        a.fmu.doStep(i * 0.1, 0.1)
    b.fmu.doStep(0.0, 0.1)
    assert (a.get("n_steps"), b.get("n_steps")) == (3, 1)
    comps = {m.split(".")[0] for m in sys.modules if m.startswith("_ftvcomp_FtvTestLag")}
    assert any(c.startswith("_ftvcomp_FtvTestLag_") for c in comps)
    assert any(c.startswith("_ftvcomp_FtvTestLagB_") for c in comps)
    # one core for both: built from the same ftv/core, named by its content
    assert _core_name(fmus["A"]) == _core_name(fmus["B"]) in sys.modules


def test_many_instantiations_in_one_process(fmus, tmp_path):
    """pythonfmu 0.7.0 drops a borrowed reference to the entry module's __dict__ on each
    instantiation; the generated entry module gives it back (else: crash by the 3rd)."""
    made, counts = [], []
    for i in range(25):
        h = Host(fmus["A"], tmp_path / "x", instance=f"i{i}")
        made.append(h)
        h.init(u=float(i))
        h.fmu.doStep(0.0, 0.1)
        entry = next(m for m in list(sys.modules) if m.startswith("_ftvslave_FtvTestLag_"))
        counts.append(sys.getrefcount(sys.modules[entry].__dict__))
        if i % 3 == 0:
            h.close()
    assert len(set(counts[2:])) == 1, counts
    for i, h in enumerate(made):
        if h.fmu is not None:
            assert h.get("y") == pytest.approx(i * (1.0 - math.exp(-0.1 / 0.5)), abs=1e-12)
        h.close()


def test_reset_starts_over(fmus, host):
    h = host(fmus["A"], "x")
    h.init(u=1.0)
    h.fmu.doStep(0.0, 0.1)
    h.fmu.reset()
    h.init(u=1.0)
    assert (h.get("y"), h.get("n_steps")) == (0.0, 0)


# ------------------------------------------------------------------ other hosts
def _site_packages_with(*modules: str) -> list[str]:
    paths = []
    for name in modules:
        mod = importlib.import_module(name)
        paths.append(str(Path(mod.__file__).resolve().parents[1]))
    return list(dict.fromkeys(paths))


@slow
def test_fmu_runs_in_a_venv_with_only_numpy_scipy_fmpy(fmus, tmp_path, clean_venv):
    py = clean_venv
    script = tmp_path / "run.py"
    script.write_text(
        textwrap.dedent(
            """
            import importlib.util, sys
            from fmpy import simulate_fmu
            assert importlib.util.find_spec("pythonfmu") is None, "venv has pythonfmu"
            assert importlib.util.find_spec("ftv") is None, "venv has ftv"
            for fmu in sys.argv[1:]:
                r = simulate_fmu(fmu, start_values={"u": 2.0, "tau": 0.25}, stop_time=1.0,
                                 output_interval=0.01)
                print(repr(float(r["y"][-1])))
            """
        )
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env["FTV_FMU_CACHE"] = str(tmp_path / "cache")
    run = subprocess.run(
        [py, "-I", script, fmus["A"], fmus["B"]],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    expected = 2.0 * (1.0 - math.exp(-1.0 / 0.25))
    values = [float(x) for x in run.stdout.split()]
    assert values == pytest.approx([expected, expected], abs=1e-12)


@pytest.fixture(scope="session")
def c_host(tmp_path_factory) -> Path:
    import fmpy

    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:  # the FMU build needs one too; so does CI
        pytest.fail("no C compiler (cc/gcc) to build tests/fmi_fixtures/c_host.c")
    exe = tmp_path_factory.mktemp("chost") / "c_host"
    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(
        [cc, "-O1", f"-I{include}", FIXTURES / "c_host.c", "-o", exe, "-ldl"], check=True
    )
    return exe


@slow
@pytest.mark.parametrize("host_loads_libpython", [False, True])
def test_fmu_runs_in_a_c_host(fmus, tmp_path, c_host, host_loads_libpython):
    fmu_dir = Path(extract(fmus["A"], unzipdir=tmp_path / "fmu"))
    md = read_model_description(fmus["A"])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "LD_"))}
    env["PYTHONPATH"] = os.pathsep.join(_site_packages_with("numpy", "scipy"))
    env["FTV_FMU_CACHE"] = str(tmp_path / "cache")
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    pre = ["--libpython", str(libpython)] if host_loads_libpython else []
    args = [str(fmu_dir), md.coSimulation.modelIdentifier, md.guid, "5", "0.1", str(vr["u"])]

    run = subprocess.run(
        [c_host, *pre, *args, "2.0", str(vr["y"]), str(vr["e"])],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    rows = [[float(x) for x in line.split()] for line in run.stdout.splitlines()]
    assert len(rows) == 5
    for t, y, e in rows:
        assert y == pytest.approx(2.0 * (1.0 - math.exp(-t / 0.5)), abs=1e-12)
        assert e == pytest.approx(2.0 - y, abs=1e-15)

    bad = subprocess.run(
        [c_host, *pre, *args, "nan", str(vr["y"])],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert bad.returncode == 2
    assert "FAILED fmi2ExitInitializationMode(c) status=3" in bad.stdout
    assert "input 'u' is nan" in bad.stderr

    if not host_loads_libpython:  # no Python to be found: a clear message, no crash
        env["FTV_FMU_LIBPYTHON"] = str(tmp_path / "no" / "libpython3.11.so")
        none = subprocess.run(
            [c_host, *args, "1.0", str(vr["y"])], capture_output=True, text=True, env=env
        )
        assert none.returncode == 2 and "FAILED fmi2Instantiate" in none.stdout
        assert "FTV_FMU_LIBPYTHON=" in none.stderr and "cannot be loaded" in none.stderr


# ------------------------------------------------------------------ build errors
def _script(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "bad_slave.py"
    p.write_text("from ftv.core.fmi.slave import Experiment, FtvSlave, Var\n\n" + body)
    return p


_GOOD_TAIL = """
    description = "x"
    default_experiment = Experiment(start=0.0, stop=1.0, step=0.1)
"""


_D = 'description="x"'


@pytest.mark.parametrize(
    ("variables", "message"),
    [
        ('"u", "input", start=0.0, unit="1"', "'u' of FMU class Bad (Bad): it has no description"),
        (f'"u", "input", start=0.0, unit="furlong", {_D}', "unit 'furlong' is not defined"),
        (f'"u", "input", unit="1", {_D}', "an input needs a start value"),
        (f'"y", "output", unit="1", {_D}', "an output declares depends_on"),
        (f'"y", "output", unit="1", {_D}, depends_on=("q",)', "'q', which is not an input"),
        (f'"time", "input", start=0.0, unit="1", {_D}', "reserved"),
        (f'"u", "input", start=5.0, unit="1", {_D}, range=(0, 1)', "outside the range"),
    ],
)  # fmt: skip
def test_bad_declarations_fail_the_build_naming_the_problem(tmp_path, variables, message):
    script = _script(
        tmp_path, f"class Bad(FtvSlave):{_GOOD_TAIL}    variables = (Var({variables}),)\n"
    )
    with pytest.raises(FmuBuildError, match="bad_slave.py") as info:
        build_fmu(script, tmp_path / "out")
    assert message in str(info.value)
    assert not list((tmp_path / "out").glob("*")) if (tmp_path / "out").exists() else True


def test_undeclared_feedthrough_fails_the_build(tmp_path):
    body = """
        variables = (
            Var("u", "input", start=1.0, unit="1", description="in"),
            Var("y", "output", unit="1", description="out", depends_on=()),
        )

        def outputs(self, t):
            self.y = 2.0 * self.u
    """
    body = textwrap.indent(textwrap.dedent(body), "    ")
    script = _script(tmp_path, "class Leaky(FtvSlave):" + _GOOD_TAIL + body)
    with pytest.raises(FmuBuildError, match="output 'y' changes when input 'u' changes"):
        build_fmu(script, tmp_path / "out")
    assert not (tmp_path / "out" / "Leaky.fmu").exists()


def test_declaration_errors_are_raised_when_the_class_is_defined():
    with pytest.raises(FmuDeclarationError, match="a Real needs a unit"):

        class NoUnit(FtvSlave):
            variables = (Var("u", "input", start=0.0, description="x"),)

    with pytest.raises(FmuDeclarationError, match="model name"):

        class BadName(FtvSlave):
            model_name = "has space"
            variables = (Var("u", "input", start=0.0, unit="1", description="x"),)


def test_a_subclass_without_variables_shares_its_base_table_once_checked():
    """The FMU's entry class (made again at every instantiation) takes the base's checked
    table instead of checking it again; an attribute of its own that shadows a variable is
    still refused."""

    class Base(FtvSlave):
        variables = (
            Var("u", "input", start=0.0, unit="1", description="x"),
            Var("y", "output", unit="m", description="y", attr="y_m", depends_on=("u",)),
        )

    class Entry(Base):
        model_name = "Entry"

    assert Entry._ftv_table is Base._ftv_table
    assert Entry._ftv_model_name == "Entry" and Entry._ftv_by_name["y"].attr == "y_m"
    with pytest.raises(FmuDeclarationError, match=r"\['y_m'\] of the class shadow variables"):

        class Shadowing(Base):
            y_m = 1.0

    class Own(Base):  # a table of its own is checked as any
        variables = (Var("v", "input", start=0.0, unit="1", description="v"),)

    assert [s.name for s in Own._ftv_table] == ["v"]


def test_import_rewrite():
    src = textwrap.dedent(
        """\
        from __future__ import annotations
        import math, ftv.core.models.lag as lag
        from ftv.core.fmi.slave import (FtvSlave,
            Var)
        import ftv.core.models
        from ftvx import y
        def f():
            from ftv import vehicle
        """
    )
    out = rewrite_ftv_imports(src, "_P")
    assert "import math; import _P.core.models.lag as lag" in out
    assert "from _P.core.fmi.slave import FtvSlave, Var" in out
    assert "import _P.core.models; ftv = _P" in out
    assert "from ftvx import y" in out and "    from _P import vehicle" in out
    compile(out, "x", "exec")
    with pytest.raises(FmuBuildError, match="dynamically"):
        rewrite_ftv_imports("import importlib\nimportlib.import_module('ftv.core.models')\n", "_P")


STATE_UPDATE = """
import gc, sys, tempfile
from ctypes import byref
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2FMUstate
d = extract(sys.argv[1], tempfile.mkdtemp())
md = read_model_description(d)
f = FMU2Slave(guid=md.guid, unzipDirectory=d,
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="s")
f.instantiate()
f.setupExperiment(startTime=0.0)
f.enterInitializationMode()
f.exitInitializationMode()
live = lambda: sum(type(o).__name__ == "FmuState" for o in gc.get_objects())
before, state = live(), fmi2FMUstate()
for k in range(10):
    f.doStep(0.01 * k, 0.01)
    f.fmi2GetFMUstate(f.component, byref(state))  # the same state, updated
print("LIVE", live() - before)
f.freeFMUstate(state)
print("AFTER_FREE", live() - before)
f.terminate()
f.freeInstance()
"""


def test_a_state_updated_in_place_is_not_leaked(built_fmus, tmp_path):
    """The shim's point 4g: a host that passes its state back to fmi2GetFMUstate to have
    it updated (FMI 2.0 sec. 2.1.8) holds one live state, not one per call (pythonfmu
    0.7.0 alone kept all ten alive), and none once it freed it; the process exits 0."""
    script = tmp_path / "state_update.py"
    script.write_text(STATE_UPDATE)
    p = subprocess.run([sys.executable, str(script), str(built_fmus / "Controls.fmu")],
                       capture_output=True, text=True, timeout=300)  # fmt: skip
    assert p.returncode == 0, p.stdout + p.stderr
    got = [ln.split() for ln in p.stdout.splitlines() if ln.startswith(("LIVE", "AFTER"))]
    assert got == [["LIVE", "1"], ["AFTER_FREE", "0"]], p.stdout
