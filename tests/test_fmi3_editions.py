"""The FMI 3.0 editions of the components (issue 29 part 1): one declaration, two standards.

Each component is built as an FMI 2.0 FMU (pythonfmu) and an FMI 3.0 FMU (pythonfmu3) from
the same class (``built_fmus``: ``fmus/`` and ``fmus/fmi3/``). The references:

* the FMI 2.0 edition of the same component, run by fmpy with the same inputs (a second
  standard, a second binary, a second FMU wrapper): the outputs must agree bit for bit;
* the plain-Python component (the class imported in this process, driven by its methods,
  no FMU, no C): bit for bit;
* hand calculations: the Controls' schedule (values hold from each listed time on), the
  value an Enumeration reads back, the time FMI 3.0's independent variable reports;
* the standard: fmpy's validation of the FMI 3.0 archive and its schema.
"""

from __future__ import annotations

import math
import shutil
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from ftv.builder.make import FMUS

ROOT = Path(__file__).resolve().parent.parent
MODELS = [model for _, model in FMUS]
STEP = 0.01  # s
STOP = 0.05  # s: five communication steps


def _fmu3(built_fmus: Path, model: str) -> Path:
    return built_fmus / "fmi3" / f"{model}.fmu"


def _inputs(md) -> dict[str, float]:
    """Inputs away from their start values (a case the start values alone would not test):
    each Float64/Real input with a start, moved by 1 % of its range (or of itself) towards
    the range's middle."""
    values = {}
    for v in md.modelVariables:
        if v.causality != "input" or v.type not in ("Real", "Float64") or v.start is None:
            continue
        x = float(v.start)
        lo = None if v.min is None else float(v.min)
        hi = None if v.max is None else float(v.max)
        if lo is not None and hi is not None:
            values[v.name] = x + 0.01 * ((lo + hi) / 2.0 - x)
        else:
            values[v.name] = x * 1.01 if x else 0.0
    return values


def _run(fmu: Path, start_values=None):
    return simulate_fmu(
        str(fmu),
        stop_time=STOP,
        output_interval=STEP,
        step_size=STEP,
        fmi_type="CoSimulation",
        start_values=start_values or {},
    )


# ------------------------------------------------------------------ the archives
def test_every_component_has_an_fmi3_edition_that_validates(built_fmus):
    for model in MODELS:
        fmu = _fmu3(built_fmus, model)
        assert fmu.is_file(), model
        assert validate_fmu(str(fmu)) == [], model
        md = read_model_description(str(fmu))
        assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == model
        root = ElementTree.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
        cs = root.find("CoSimulation").attrib
        assert cs["canGetAndSetFMUState"] == cs["canSerializeFMUState"] == "true", model
        assert cs["needsExecutionTool"] == "false", model
        names = zipfile.ZipFile(fmu).namelist()
        assert f"binaries/x86_64-linux/{model}.so" in names
        assert "resources/pythonfmu3/fmi3slave.py" in names
        assert not [n for n in names if n.startswith("resources/pythonfmu/")]  # FMI 2.0's
        # the same variables as the FMI 2.0 edition (names, causality, units, ranges), and
        # the independent variable time FMI 3.0 requires
        md2 = read_model_description(str(built_fmus / f"{model}.fmu"))
        row = lambda v: (v.name, v.causality, v.variability, v.unit, v.min, v.max)  # noqa: E731
        three = [row(v) for v in md.modelVariables]
        assert three[:-1] == [row(v) for v in md2.modelVariables], model
        assert three[-1] == ("time", "independent", "continuous", "s", None, None)


def test_the_instantiation_token_is_a_hash_of_the_content(built_fmus):
    """As the FMI 2.0 GUID: the editions' tokens differ from each other and from their
    FMI 2.0 GUIDs (pythonfmu3's binary does not check it: the ftv C shim does)."""
    tokens = {read_model_description(str(_fmu3(built_fmus, m))).guid for m in MODELS}
    guids = {read_model_description(str(built_fmus / f"{m}.fmu")).guid for m in MODELS}
    assert len(tokens) == len(MODELS) and not tokens & guids
    assert all(t.startswith("{") and len(t) == 38 for t in tokens)


def test_the_fmi3_core_imports_the_fmi3_adapter(built_fmus):
    """The component script keeps ``from ftv.core.fmi.slave import FtvSlave``; in the FMI
    3.0 core that module is slave3.py, whose FtvSlave is the FMI 3.0 adapter."""
    z = zipfile.ZipFile(_fmu3(built_fmus, "Controls"))
    slave = [n for n in z.namelist() if n.endswith("/core/fmi/slave.py")]
    assert len(slave) == 1
    assert z.read(slave[0]) == (ROOT / "ftv" / "core" / "fmi" / "slave3.py").read_bytes()
    z2 = zipfile.ZipFile(built_fmus / "Controls.fmu")
    (slave2,) = [n for n in z2.namelist() if n.endswith("/core/fmi/slave.py")]
    assert slave2.split("/")[1] != slave[0].split("/")[1]  # two cores: side by side


# ------------------------------------------------------------------ the same numbers
@pytest.mark.parametrize("model", MODELS)
def test_fmi3_edition_gives_the_fmi2_editions_outputs_bit_for_bit(built_fmus, model):
    """fmpy runs both editions in this one process (side by side), nothing set, then with
    every input moved off its start value."""
    fmu2, fmu3 = built_fmus / f"{model}.fmu", _fmu3(built_fmus, model)
    inputs = _inputs(read_model_description(str(fmu2)))
    for start in ({}, inputs):
        r2, r3 = _run(fmu2, start), _run(fmu3, start)
        assert r2.dtype.names == r3.dtype.names and len(r2) == len(r3) >= 2, model
        for name in r2.dtype.names:
            assert np.array_equal(r2[name], r3[name], equal_nan=True), (model, name, start)


def _python_outputs(model: str, inputs: dict[str, float]) -> dict[str, list[float]]:
    """The component class in this process (no FMU): the same calls fmpy makes (its
    communication points are start + k h, its steps their differences)."""
    from ftv.fmi.component import isolated_imports, load_component_class

    script = dict((m, s) for s, m in FMUS)[model]
    with isolated_imports():
        cls = load_component_class(ROOT / "components" / script, model)
        inst = cls(instance_name="python", resources=str(ROOT / "components"))
    table = cls._ftv_table
    reals = [s for s in table if s.type == "Real" and s.causality == "output"]
    inst.setup_experiment(0.0)
    inst.enter_initialization_mode()
    by_name = {s.name: s for s in table}
    for name, value in inputs.items():
        inst.set_real([by_name[name].vr], [value])
    inst.exit_initialization_mode()
    rows = {s.name: [] for s in reals}
    for k in range(round(STOP / STEP) + 1):
        for s, v in zip(reals, inst.get_real([s.vr for s in reals]), strict=True):
            rows[s.name].append(v)
        t, t_next = k * STEP, (k + 1) * STEP  # fmpy's communication points and steps
        assert inst.do_step(t, t_next - t)
    return rows


@pytest.mark.parametrize("model", ["Controls", "TwinEngine", "FTVNozzle", "Airframe"])
def test_fmi3_edition_gives_the_plain_python_components_outputs(built_fmus, model):
    fmu3 = _fmu3(built_fmus, model)
    inputs = _inputs(read_model_description(str(fmu3)))
    r3 = _run(fmu3, inputs)
    ref = _python_outputs(model, inputs)
    for name, values in ref.items():
        assert np.array_equal(r3[name], np.array(values[: len(r3)]), equal_nan=True), name


def test_controls_schedule_gives_the_hand_values(built_fmus):
    """The schedule holds each row's values from its time on (hand: before 0.02 s the
    *_cmd values, from 0.02 s on the row's)."""
    sched = "0.02 0.5 0.6 0.1 -0.1 0.05"
    cmd = {"throttle_L_cmd": 0.3, "throttle_R_cmd": 0.4, "ms_yaw_cmd": -0.2}
    r = _run(_fmu3(built_fmus, "Controls"), {"schedule": sched, **cmd})
    for t, thr_l, thr_r, yaw in zip(r["time"], r["throttle_L"], r["throttle_R"], r["ms_yaw"]):
        if t < 0.02 - 1e-12:
            assert (thr_l, thr_r, yaw) == (0.3, 0.4, -0.2), t
        else:
            assert (thr_l, thr_r, yaw) == (0.5, 0.6, 0.05), t


# ------------------------------------------------------------------ the FMI 3.0 calls
class _Instance:
    """One FMU3Slave of an FMI 3.0 edition, unzipped into ``tmp``."""

    def __init__(self, fmu: Path, tmp: Path, log=None):
        from fmpy import extract

        self.md = read_model_description(str(fmu))
        self.dir = extract(str(fmu), unzipdir=str(tmp / fmu.stem))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []
        self.slave = FMU3Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="t",
        )
        self.slave.instantiate(logMessage=self._log)

    def _log(self, env, status, category, message):
        self.messages.append((int(status), message.decode()))

    def start(self):
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def floats(self, *names):
        return self.slave.getFloat64([self.vr[n] for n in names])

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def _outputs(md) -> list[str]:
    return [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Float64"]


@pytest.mark.parametrize("model", MODELS)
def test_state_get_set_serialize_round_trip_bit_for_bit(built_fmus, model, tmp_path):
    """Save after two steps, step three more; restore the saved state (and its serialized
    copy, de-serialized) and step the same three: the outputs are the same bits."""
    u = _Instance(_fmu3(built_fmus, model), tmp_path)
    try:
        u.start()
        names = _outputs(u.md)
        t = 0.0
        for _ in range(2):
            u.slave.doStep(t, STEP)
            t += STEP
        saved = u.slave.getFMUState()
        blob = u.slave.serializeFMUState(saved)

        def three_steps():
            rows, tt = [], t
            for _ in range(3):
                u.slave.doStep(tt, STEP)
                tt += STEP
                rows.append(u.floats(*names) + u.floats("time"))
            return rows

        first = three_steps()
        u.slave.setFMUState(saved)
        again = three_steps()
        u.slave.setFMUState(u.slave.deserializeFMUState(blob))
        thawed = three_steps()
        assert first == again == thawed, model
        assert first[-1][-1] == pytest.approx(5 * STEP, abs=1e-15)  # time: the last step's end
        u.slave.freeFMUState(saved)
    finally:
        u.close()


def test_enumeration_and_boolean_are_fmi3_types(built_fmus, tmp_path):
    """FTVNozzle's thrust_turned is an Enumeration (fmi3GetInt64/SetInt64: item number);
    setting it to item 2 ('net') gives the FMI 2.0 edition's numbers for the same item, and
    other numbers than item 1 ('gross') with a ram drag."""
    md = read_model_description(str(_fmu3(built_fmus, "FTVNozzle")))
    (tt,) = [v for v in md.modelVariables if v.name == "thrust_turned"]
    assert tt.type == "Enumeration" and tt.declaredType is not None
    items = [i.name for i in tt.declaredType.items]
    assert int(tt.start) == 1 and len(items) >= 2
    u = _Instance(_fmu3(built_fmus, "FTVNozzle"), tmp_path)
    try:
        u.slave.enterInitializationMode()
        assert u.slave.getInt64([tt.valueReference]) == [1]
        u.slave.setInt64([tt.valueReference], [2])
        u.slave.exitInitializationMode()
        assert u.slave.getInt64([tt.valueReference]) == [2]
    finally:
        u.close()
    name = _outputs(md)
    # a ram drag and an angle of attack: the item then matters (gross turns the jet only)
    case = {**_inputs(md), "ram_drag_L": 5.0, "ram_drag_R": 5.0, "alpha": 0.1}
    r2 = _run(built_fmus / "FTVNozzle.fmu", {**case, "thrust_turned": 2})
    r3 = _run(_fmu3(built_fmus, "FTVNozzle"), {**case, "thrust_turned": 2})
    r1 = _run(_fmu3(built_fmus, "FTVNozzle"), case)
    assert all(np.array_equal(r2[n], r3[n], equal_nan=True) for n in name)
    assert any(not np.array_equal(r1[n], r3[n]) for n in name)  # the item changes something


def test_a_refused_input_fails_the_step_and_the_instance_stays_usable(built_fmus, tmp_path):
    """An input out of its range fails fmi3DoStep (fmi3Error, a message naming the input
    and its range); with the input corrected the same step succeeds."""
    from fmpy.fmi1 import FMICallException

    u = _Instance(_fmu3(built_fmus, "TwinEngine"), tmp_path)
    try:
        u.start()
        (v,) = [x for x in u.md.modelVariables if x.name == "throttle_L"]
        good = u.floats("throttle_L")
        u.slave.setFloat64([v.valueReference], [float(v.max) + 1.0])
        with pytest.raises(FMICallException):
            u.slave.doStep(0.0, STEP)
        assert any(s == 3 and "throttle_L" in m and "range" in m for s, m in u.messages)
        u.slave.setFloat64([v.valueReference], good)
        u.slave.doStep(0.0, STEP)
        assert math.isfinite(u.floats("thrust_L")[0])
    finally:
        u.close()


def test_a_step_from_another_time_is_refused(built_fmus, tmp_path):
    """fmi3DoStep's communication point must be the end of the last step (FMI 3.0: the
    FMU's time) within round-off: a skip ahead fails, naming both times."""
    from fmpy.fmi1 import FMICallException

    u = _Instance(_fmu3(built_fmus, "Controls"), tmp_path)
    try:
        u.start()
        u.slave.doStep(0.0, STEP)
        with pytest.raises(FMICallException):
            u.slave.doStep(0.5, STEP)
        assert any(s == 3 and "0.5" in m and "0.01" in m for s, m in u.messages)
        u.slave.doStep(STEP, STEP)  # from the FMU's time: accepted
        assert u.floats("time") == [2 * STEP]
    finally:
        u.close()


def test_the_build_description_names_what_the_host_needs(built_fmus):
    """FMI 3.0's buildDescription: one configuration for the binary's platform, the
    CPython library, numpy and scipy as external libraries with pyproject.toml's
    version specifiers (read here from the file), no sources to compile."""
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    want = {"libpython3": project["requires-python"]}
    for dep in project["dependencies"]:
        for name in ("numpy", "scipy"):
            if dep.startswith(name):
                want[name] = dep[len(name) :]
    for model in MODELS:
        z = zipfile.ZipFile(_fmu3(built_fmus, model))
        root = ElementTree.fromstring(z.read("sources/buildDescription.xml"))
        (config,) = root.findall("BuildConfiguration")
        assert config.get("modelIdentifier") == model
        assert config.get("platform") == "x86_64-linux"
        assert config.findall("SourceFileSet") == []
        libs = {lib.get("name"): lib for lib in config.findall("Library")}
        assert {n: lib.get("version") for n, lib in libs.items()} == want, model
        assert all(lib.get("external") == "true" for lib in libs.values())
        # the archive's documentation says the same for this standard, not FMI 2.0's
        doc = z.read("documentation/index.html").decode()
        assert f"binaries/x86_64-linux/{model}.so" in doc and "sources/buildDescription" in doc
        assert "fmi3InstantiateCoSimulation" in doc
        assert "fmi2" not in doc and "linux64" not in doc, model
        doc2 = zipfile.ZipFile(built_fmus / f"{model}.fmu").read("documentation/index.html")
        assert f"binaries/linux64/{model}.so".encode() in doc2 and b"fmi2Instantiate" in doc2


def test_the_terminals_group_the_body_loads_and_each_engine_side(built_fmus):
    """terminalsAndIcons.xml of every edition: valid against the FMI 3.0 schema (fmpy's
    copy), every member a connector of the modelDescription; hand checks: the nozzle's
    body_loads are its six load outputs and the airframe's its six load inputs; every
    connection of the default system between two members of one engine side joins the
    same member name (so a bus joins what the SSP connects one by one)."""
    import os

    import fmpy
    from lxml import etree

    from ftv.ssp.system import CONNECTIONS, VARIANTS

    schema = etree.XMLSchema(file=os.path.join(
        os.path.dirname(fmpy.__file__), "schema", "fmi3", "fmi3TerminalsAndIcons.xsd"))  # fmt: skip
    members = {}
    for model in MODELS:
        z = zipfile.ZipFile(_fmu3(built_fmus, model))
        md = read_model_description(str(_fmu3(built_fmus, model)))
        causality = {v.name: v.causality for v in md.modelVariables}
        doc = etree.fromstring(z.read("terminalsAndIcons/terminalsAndIcons.xml"))
        assert schema.validate(doc), (model, schema.error_log)
        for t in doc.iter("Terminal"):
            assert t.get("matchingRule") == "bus"
            for m in t.iter("TerminalMemberVariable"):
                assert causality[m.get("variableName")] in ("input", "output"), model
                members[(model, m.get("variableName"))] = (t.get("name"), m.get("memberName"))
    loads = ["F_x", "F_y", "F_z", "M_x", "M_y", "M_z"]
    for model in ("FTVNozzle", "Airframe"):  # (its load outputs; its load inputs)
        got = [v for (mm, v), (t, _) in members.items() if mm == model and t == "body_loads"]
        assert got == loads, model
    assert members[("TwinEngine", "spool_L")] == ("engine_L", "spool")
    # the default system's connections (ftv/data/ctat/system.toml) between engine sides
    model_of = VARIANTS["default"].models
    joined = 0
    for c in CONNECTIONS:  # (start instance, connector, end instance, connector)
        a = members.get((model_of[c[0]], c[1]))
        b = members.get((model_of[c[2]], c[3]))
        if a and b and a[0].startswith("engine_"):
            assert a == b, (c, a, b)
            joined += 1
    assert joined >= 10  # (every side's throttle, flows, factors, spools, ratios)


# ------------------------------------------------------------------ the commands
def test_ftv_build_fmi_3_builds_the_fmi3_editions_only(tmp_path):
    from ftv import cli

    out = tmp_path / "b"
    assert cli.main(["build", "--only", "Controls", "--fmi", "3", "--out", str(out)]) == 0
    assert not (out / "fmus" / "Controls.fmu").exists()
    md = read_model_description(str(out / "fmus" / "fmi3" / "Controls.fmu"))
    assert md.fmiVersion == "3.0"


def test_build_component_fmi_both_writes_two_editions_that_agree(tmp_path, capsys):
    """A user's component: --fmi both writes FILE.fmu (FMI 2.0, slot-checked) and
    fmi3/FILE.fmu; fmpy gives both the same outputs bit for bit."""
    from ftv import cli

    out = tmp_path / "my_map.fmu"
    spec = f"{ROOT / 'examples' / 'my_coflow_map.py'}:MyCoflowMap"
    args = ["build-component", spec, "--slot", "coflow_map", "--out", str(out), "--fmi", "both"]
    assert cli.main(args) == 0
    three = tmp_path / "fmi3" / "my_map.fmu"
    assert read_model_description(str(out)).fmiVersion == "2.0"
    assert read_model_description(str(three)).fmiVersion == "3.0"
    inputs = _inputs(read_model_description(str(out)))
    r2, r3 = _run(out, inputs), _run(three, inputs)
    assert r2.dtype.names == r3.dtype.names
    for name in r2.dtype.names:
        assert np.array_equal(r2[name], r3[name], equal_nan=True), name
    # nothing the user owns is overwritten: a second run without --force is refused, also
    # when only the FMI 3.0 edition's file is there
    out.unlink()
    before = three.read_bytes()
    assert cli.main(args) == 2
    assert "exists" in capsys.readouterr().err and not out.exists()
    assert three.read_bytes() == before
