"""The FMI 3.0 shim (ftv/fmi/shim/ftv_fmi3_shim.c) in front of pythonfmu3, in every host.

The FMU under test is built here with pythonfmu3's own builder from
``tests/fmi_fixtures/lag3_slave.py`` (a first-order lag with a closed form); the test puts
the compiled shim in front of pythonfmu3's binary by hand, as the ftv build does: the shim
becomes ``binaries/x86_64-linux/Lag3.so`` and pythonfmu3's binary
``libpythonfmu-export.so``, the instantiationToken goes into the shim's slot. The same FMU
without the shim ("raw") is the control: the tests that show a pythonfmu3 bug run it too
and expect the bug, so they fail the day pythonfmu3 fixes it (and the workaround can go).

Hosts: ``tests/fmi_fixtures/c_host3.c`` (a plain C host against fmpy's FMI 3.0 headers) and
fmpy (Python 3.11, in-process and ``simulate_fmu`` in a venv holding only numpy, scipy and
fmpy). References: the lag's closed form ``y = k u + (y0 - k u) exp(-t / tau)``; FMU-state
restore and deserialize compared with the first pass of the same steps (bit for bit: the
promise of canGetAndSetFMUState); a normal instance's reference count as the reference of
a failed one's.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from ftv.fmi.shim import REAL_LIB_NAME, compiled_shim, with_guid

FIXTURES = Path(__file__).parent / "fmi_fixtures"
MODEL = "Lag3"
BIN = Path("binaries") / "x86_64-linux"
GUARD_VIOLATION = 86  # delete_guard's exit status
U, TAU = 2.0, 0.5  # the input the closed-form runs set, the slave's default time constant


def _cc() -> str:
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:
        pytest.fail("no C compiler (cc/gcc) for the FMI 3.0 test host")
    return cc


def _libpython() -> str:
    lib = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    if not lib.is_file():
        pytest.fail(f"{lib}: this Python has no shared libpython (a C host needs one)")
    return str(lib)


def _site_packages() -> str:
    import numpy

    return str(Path(numpy.__file__).resolve().parents[1])


def _env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "LD_", "FTV_"))}
    env["PYTHONPATH"] = _site_packages()
    env.update({k: str(v) for k, v in extra.items()})
    return env


def _zip_dir(d: Path, out: Path) -> Path:
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(d.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(d).as_posix())
    return out


@pytest.fixture(scope="module")
def lag3(tmp_path_factory) -> dict:
    """The test FMU, extracted: "raw" (pythonfmu3 as built) and "shim" (ours in front)."""
    from pythonfmu3.builder import FmuBuilder

    d = tmp_path_factory.mktemp("lag3")
    fmu = FmuBuilder.build_FMU(FIXTURES / "lag3_slave.py", dest=d / "build",
                               needsExecutionTool=False, canGetAndSetFMUState=True,
                               canSerializeFMUState=True)  # fmt: skip
    md = read_model_description(fmu)
    out = {"md": md, "token": md.guid, "vr": {v.name: v.valueReference for v in md.modelVariables}}
    for kind in ("raw", "shim"):
        out[kind] = d / kind
        with zipfile.ZipFile(fmu) as z:
            z.extractall(out[kind])
    b = out["shim"] / BIN
    (b / f"{MODEL}.so").rename(b / REAL_LIB_NAME)
    (b / f"{MODEL}.so").write_bytes(with_guid(compiled_shim("3.0"), md.guid, MODEL))
    (out["shim"] / "resources" / "ftv_libpython.txt").write_text(_libpython() + "\n")
    out["shim_fmu"] = _zip_dir(out["shim"], d / f"{MODEL}.fmu")
    return out


def _build_so(tmp_path_factory, name: str, *flags: str) -> Path:
    out = tmp_path_factory.mktemp(name) / f"{name}.so"
    subprocess.run([_cc(), "-shared", "-fPIC", "-O1", FIXTURES / f"{name}.c", "-o", out, *flags],
                   check=True)  # fmt: skip
    return out


@pytest.fixture(scope="module")
def c_host3(tmp_path_factory) -> Path:
    import fmpy

    exe = tmp_path_factory.mktemp("chost3") / "c_host3"
    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([_cc(), "-O1", "-Wall", f"-I{include}", FIXTURES / "c_host3.c", "-o", exe,
                    "-ldl"], check=True)  # fmt: skip
    return exe


def _host(c_host3, lag3, kind="shim", *opts, steps=6, dt=0.1, token=None, env=None):
    argv = [c_host3, *opts, lag3[kind], MODEL, token or lag3["token"], steps, dt, lag3["vr"]["y"]]
    return subprocess.run([str(a) for a in argv], capture_output=True, text=True, timeout=300,
                          env=env or _env())  # fmt: skip


def _rows(stdout: str) -> dict[str, list[list[float]]]:
    """c_host3's lines "[R |S ]t v1 v2 ...", by tag ("" the first pass)."""
    rows: dict[str, list[list[float]]] = {"": [], "R": [], "S": []}
    for line in stdout.splitlines():
        parts = line.split()
        tag = parts.pop(0) if parts[0] in ("R", "S") else ""
        rows[tag].append([float(x) for x in parts])
    return rows


# ------------------------------------------------------------------ numbers
def test_c_host3_closed_form_and_fmu_state(c_host3, lag3):
    """y = k u (1 - exp(-t/tau)) from y0 = 0 (closed form, 1e-12 relative); the steps
    repeated after fmi3SetFMUState and after fmi3DeserializeFMUState give the first pass's
    numbers exactly (tolerance 0: a restored state is the same state). Python is loaded
    by the shim (resources/ftv_libpython.txt): the host has none."""
    p = _host(c_host3, lag3, "shim", "--set", lag3["vr"]["u"], U, "--state")
    assert p.returncode == 0, p.stdout + p.stderr
    rows = _rows(p.stdout)
    assert [t for t, _ in rows[""]] == pytest.approx([0.1 * (k + 1) for k in range(6)])
    for t, y in rows[""]:
        assert y == pytest.approx(U * (1.0 - math.exp(-t / TAU)), rel=1e-12)
    assert rows["R"] == rows[""][3:] and rows["S"] == rows[""][3:]


def test_c_host3_initialises_with_nothing_set(c_host3, lag3):
    """No value set: the FMU starts from its start values (u = 0, y0 = 0): y stays 0."""
    p = _host(c_host3, lag3)
    assert p.returncode == 0, p.stdout + p.stderr
    assert [y for _, y in _rows(p.stdout)[""]] == [0.0] * 6


# ------------------------------------------------------------------ statuses
def test_an_error_the_python_side_logs_is_fmi3error(c_host3, lag3):
    """pythonfmu3 returns fmi3OK when do_step logs an error and returns; the shim fmi3Error
    (3), and the message reaches the host's logMessage with logging off."""
    raw = _host(c_host3, lag3, "raw", "--libpython", _libpython(), "--seti",
                lag3["vr"]["fail_mode"], 2, steps=1)  # fmt: skip
    assert "FAILED" not in raw.stdout  # the control: pythonfmu3 alone reports fmi3OK
    p = _host(c_host3, lag3, "shim", "--seti", lag3["vr"]["fail_mode"], 2, steps=1)
    assert p.returncode == 2 and "FAILED fmi3DoStep" in p.stdout and "status=3" in p.stdout
    assert "LOG 3 logStatusError: fail_mode 2: do_step logs an error on purpose" in p.stderr


def test_a_python_exception_is_fatal_and_the_instance_is_freed_safely(c_host3, lag3):
    """An exception reaching pythonfmu3 is fmi3Fatal (4); the host then frees the instance
    and exits: no crash (exit 2, not a signal)."""
    p = _host(c_host3, lag3, "shim", "--seti", lag3["vr"]["fail_mode"], 1, steps=1)
    assert p.returncode == 2, p.stdout + p.stderr
    assert "status=4" in p.stdout and "fail_mode 1: do_step raises on purpose" in p.stderr


REFCOUNT = """
import os, sys
from fmpy import read_model_description
from fmpy.fmi3 import FMU3Slave
d, fail = sys.argv[1], int(sys.argv[2])
md = read_model_description(d)
changes = []
for k in range(3):
    f = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="Lag3", instanceName=f"i{k}")
    f.instantiate()
    cls = sys.modules["lag3_slave"].Lag3
    before = sys.getrefcount(cls)
    f.setInt32([5], [fail])
    f.enterInitializationMode(); f.exitInitializationMode()
    try:
        f.doStep(0.0, 0.1)
    except Exception:
        pass
    f.freeInstance()
    changes.append(sys.getrefcount(cls) - before)
    del cls
print("CHANGES", *changes)
sys.stdout.flush()
if sys.argv[3] == "raw":  # the control: raw pythonfmu3 aborts at exit (4a), not this test's
    os._exit(0)  # subject; through the shim the process exits as any other (checked)
"""


def test_a_failed_instance_releases_its_python_objects_once(lag3, tmp_path):
    """Point 4c: after fmi3Fatal pythonfmu3 has released the instance's class reference
    (handle_py_exception -> cleanPyObject) and ~PySlaveInstance releases it again. The
    reference: a normal instance's cycle changes the slave class's reference count by
    the same amount as a failed one's must. Raw pythonfmu3 loses one reference more per
    failed instance (the class is freed under the module after enough of them)."""
    script = tmp_path / "refcount.py"
    script.write_text(REFCOUNT)

    def changes(kind: str, fail: int) -> list[int]:
        p = subprocess.run([sys.executable, str(script), str(lag3[kind]), str(fail), kind],
                           capture_output=True, text=True, timeout=300, env=_env())  # fmt: skip
        assert p.returncode == 0, p.stdout + p.stderr
        line = [ln for ln in p.stdout.splitlines() if ln.startswith("CHANGES ")][-1]
        return [int(x) for x in line.split()[1:]]

    normal = changes("shim", 0)
    assert len(set(normal)) == 1
    assert changes("shim", 1) == normal
    assert [c - n for c, n in zip(changes("raw", 1), normal)] == [-1, -1, -1]  # the bug


STATE_REUSE = """
import os, sys
from ctypes import byref
from fmpy import read_model_description
from fmpy.fmi3 import FMU3Slave, fmi3FMUState
d = sys.argv[1]
md = read_model_description(d)
f = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="Lag3")
f.instantiate()
f.enterInitializationMode(); f.exitInitializationMode()
tag = sys.modules["lag3_slave"].STATE_TAG
before = sys.getrefcount(tag)
state = fmi3FMUState()
for k in range(10):
    f.doStep(0.1 * k, 0.1)
    f.fmi3GetFMUState(f.component, byref(state))  # the same state, updated
print("LIVE", sys.getrefcount(tag) - before)
f.freeFMUState(state)
print("AFTER_FREE", sys.getrefcount(tag) - before)
sys.stdout.flush()
if sys.argv[2] == "raw":  # the control: raw pythonfmu3 aborts at exit (4a), not this test's
    os._exit(0)  # subject; through the shim the process exits as any other (checked)
"""


def test_a_state_updated_in_place_is_not_leaked(lag3, tmp_path):
    """Point 4g: a host that passes back its state to fmi3GetFMUState holds one state;
    pythonfmu3 alone keeps every earlier one alive (10 after 10 updates)."""
    script = tmp_path / "state_reuse.py"
    script.write_text(STATE_REUSE)

    def live(kind: str) -> list[int]:
        p = subprocess.run([sys.executable, str(script), str(lag3[kind]), kind],
                           capture_output=True, text=True, timeout=300, env=_env())  # fmt: skip
        assert p.returncode == 0, p.stdout + p.stderr
        lines = p.stdout.splitlines()
        return [int(ln.split()[1]) for ln in lines if ln.startswith(("LIVE ", "AFTER_FREE "))]

    assert live("shim") == [1, 0]
    assert live("raw") == [10, 9]  # the control


SERIALIZE = """
import os, sys
from ctypes import byref, c_size_t
from fmpy import read_model_description
from fmpy.fmi3 import FMU3Slave, fmi3Byte, fmi3FMUState
d, kind = sys.argv[1], sys.argv[2]
md = read_model_description(d)
f = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="Lag3")
f.instantiate()
f.enterInitializationMode(); f.exitInitializationMode()
f.doStep(0.0, 0.1)
state = f.getFMUState()
ref = f.serializeFMUState(state)  # fmpy asks the size, then serializes into it
size = c_size_t()
f.fmi3SerializedFMUStateSize(f.component, state, byref(size))
n = size.value
def serialize(m):
    buf = (fmi3Byte * m)(*[0xAB] * m)
    try:
        status = f.fmi3SerializeFMUState(f.component, state, buf, m)
    except Exception as exc:  # fmpy raises on fmi3Error
        status = type(exc).__name__
    return status, bytes(buf)
st_big, big = serialize(n + 64)
st_small, small = serialize(n - 1)
print("SIZE", n, len(ref))
print("BIG", st_big, big[:n] == ref, big[n:] == b"\\xab" * 64)
print("SMALL", st_small, small == b"\\xab" * (n - 1))
tag = sys.modules["lag3_slave"].STATE_TAG
before = sys.getrefcount(tag)
for _ in range(100):
    f.setFMUState(state)
print("RESTORES", sys.getrefcount(tag) - before)
f.freeFMUState(state)
sys.stdout.flush()
if kind == "raw":  # the control: raw pythonfmu3 aborts at exit (4a), not this test's
    os._exit(0)  # subject; through the shim the process exits as any other (checked)
"""


def test_a_state_is_serialized_into_the_buffer_given_and_no_further(lag3, tmp_path):
    """Point 4h: a buffer larger than the state gets exactly the state (the bytes fmpy's
    own two-call serialization gives) and keeps the rest; a smaller one is refused with
    nothing written. Raw pythonfmu3 copies the host's size: it writes past the state's
    end into the larger buffer and a cut state into the smaller one (the control).
    Point 4j: 100 restores of one state keep no reference to it."""
    script = tmp_path / "serialize.py"
    script.write_text(SERIALIZE)

    def run(kind: str) -> dict[str, list[str]]:
        p = subprocess.run([sys.executable, str(script), str(lag3[kind]), kind],
                           capture_output=True, text=True, timeout=300, env=_env())  # fmt: skip
        assert p.returncode == 0, p.stdout + p.stderr
        return {ln.split()[0]: ln.split()[1:] for ln in p.stdout.splitlines() if ln[:1].isupper()}

    shim = run("shim")
    n, fmpy_n = (int(x) for x in shim["SIZE"])
    assert n == fmpy_n > 1
    assert shim["BIG"] == ["0", "True", "True"]  # fmi3OK, the state, the tail untouched
    assert shim["SMALL"] == ["FMICallException", "True"]  # refused, nothing written
    assert shim["RESTORES"] == ["0"]
    raw = run("raw")
    assert raw["BIG"][:2] == ["0", "True"] and raw["BIG"][2] == "False"  # read past its end
    assert raw["SMALL"] == ["0", "False"]  # the bug: a cut state, fmi3OK


def test_a_resource_path_with_percent20_is_refused_by_name(c_host3, lag3, tmp_path):
    """Point 4i: pythonfmu3 reads "%20" in the (native) resourcePath as a space, so it would
    look for the FMU's code in another folder: the shim refuses, naming the path and what
    to do. Raw pythonfmu3 hangs in fmi3InstantiateCoSimulation (seen: > 300 s; the control
    gives it 10 s)."""
    moved = {}
    for kind in ("shim", "raw"):
        moved[kind] = tmp_path / "a%20b" / kind
        shutil.copytree(lag3[kind], moved[kind])
    shim = _host(c_host3, {**lag3, "shim": moved["shim"]})
    assert shim.returncode == 2 and "FAILED fmi3InstantiateCoSimulation" in shim.stdout
    said = f'resourcePath ({moved["shim"]}/resources/) contains "%20", which pythonfmu3 0.3.4'
    assert said in shim.stderr, shim.stderr
    argv = [c_host3, "--libpython", _libpython(), moved["raw"], MODEL, lag3["token"], 1, 0.1, 0]
    with pytest.raises(subprocess.TimeoutExpired):  # the control
        subprocess.run([str(a) for a in argv], capture_output=True, timeout=10, env=_env())


def test_the_instantiation_token_is_checked(c_host3, lag3):
    p = _host(c_host3, lag3, token="{00000000-0000-0000-0000-000000000000}")
    assert p.returncode == 2 and "FAILED fmi3InstantiateCoSimulation" in p.stdout
    assert "is not this FMU's (" + lag3["token"] + ")" in p.stderr


@pytest.mark.parametrize(("offset_s", "word"), [(0.05, "skipped ahead"), (-0.05, "went back")])
def test_a_first_step_off_the_start_time_is_refused(c_host3, lag3, offset_s, word):
    """The first step starts 0.05 s away from the start time 0 s of
    fmi3EnterInitializationMode: fmi3Error, both times named (the shim's check: the
    Python side is not told the start time by pythonfmu3)."""
    p = _host(c_host3, lag3, "shim", "--skip", 0, offset_s, steps=4)
    assert p.returncode == 2 and "FAILED fmi3DoStep" in p.stdout and "status=3" in p.stdout
    assert _rows(p.stdout.split("FAILED")[0])[""] == []
    m = re.search(r"currentCommunicationPoint = (\S+) s is not the FMU's time (\S+) s", p.stderr)
    assert m and word in p.stderr, p.stderr
    assert [float(m[1]), float(m[2])] == pytest.approx([offset_s, 0.0], abs=1e-15)


UNSUPPORTED = """
import sys
from fmpy import read_model_description
from fmpy.fmi3 import FMU3Slave
md = read_model_description(sys.argv[1])
f = FMU3Slave(guid=md.guid, unzipDirectory=sys.argv[1], modelIdentifier="Lag3")
f.instantiate()
try:
    f.getFloat32([0])
except Exception as e:
    print("refused:", e)
f.freeInstance()
"""


def test_a_function_pythonfmu3_lacks_is_fmi3error_not_an_abort(lag3, tmp_path):
    """pythonfmu3 throws a C++ exception through fmi3GetFloat32 (and 29 more): the host
    aborts. Through the shim it is fmi3Error with a message."""
    script = tmp_path / "unsupported.py"
    script.write_text(UNSUPPORTED)
    argv = [sys.executable, str(script)]
    run = {k: subprocess.run([*argv, str(lag3[k])], capture_output=True, text=True,
                             timeout=300, env=_env()) for k in ("raw", "shim")}  # fmt: skip
    assert run["raw"].returncode < 0 and "refused" not in run["raw"].stdout  # SIGABRT
    assert run["shim"].returncode == 0, run["shim"].stdout + run["shim"].stderr
    assert "refused:" in run["shim"].stdout and "status 3" in run["shim"].stdout


def test_a_host_without_python_is_told_what_is_missing(c_host3, lag3):
    p = _host(c_host3, lag3, env=_env(FTV_FMU_LIBPYTHON="/nonexistent/libpython3.11.so"))
    assert p.returncode == 2 and "FAILED fmi3InstantiateCoSimulation" in p.stdout
    assert "FTV_FMU_LIBPYTHON=/nonexistent/libpython3.11.so cannot be loaded" in p.stderr


# ------------------------------------------------------------------ exit
def test_no_write_into_freed_memory_at_exit(c_host3, lag3, tmp_path_factory):
    """Point 4a under delete_guard (deterministic): pythonfmu3 alone writes into its freed
    PyState control block at exit (status 86, or the abort it causes), the shim not."""
    guard = _build_so(tmp_path_factory, "delete_guard")
    shim = _host(c_host3, lag3, "shim", "--state", env=_env(LD_PRELOAD=guard))
    assert (shim.returncode, "delete_guard" in shim.stderr) == (0, False), shim.stderr[-2000:]
    raw = _host(c_host3, lag3, "raw", "--libpython", _libpython(), "--state",
                env=_env(LD_PRELOAD=guard))  # fmt: skip
    assert raw.returncode in (GUARD_VIOLATION, -6), raw.stderr[-2000:]


def test_c_host3_finalizes_python_before_the_libraries_python_loaded(
    c_host3, lag3, tmp_path_factory
):
    """Point 4d: the shim's exit handler (Py_Finalize) runs first, before numpy's C++
    static destructors (numpy is loaded by the FMU's first step)."""
    order_so = _build_so(tmp_path_factory, "exit_order", "-ldl")
    p = _host(c_host3, lag3, "shim", env=_env(LD_PRELOAD=order_so))
    assert p.returncode == 0, p.stdout + p.stderr
    order = [line.split()[2] for line in p.stderr.splitlines() if line.startswith("EXIT ")]
    assert order and order[0] == f"{MODEL}.so", order[:8]
    assert any(n.startswith("_multiarray_umath") for n in order[1:]), order


# ------------------------------------------------------------------ the ftv FMI 3.0 editions
FTV_MODELS = ("Airframe", "TwinEngine")

REFERENCE2 = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu, steps, dt, names = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4:]
md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
f = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ref")
f.instantiate()
f.setupExperiment(startTime=0.0)
f.enterInitializationMode(); f.exitInitializationMode()
t = 0.0
for k in range(steps):
    f.doStep(t, dt)
    t += dt
    print("ROW", t, *f.getReal([vr[n] for n in names]))
f.terminate(); f.freeInstance()
"""


@pytest.fixture(scope="module")
def ftv3(built_fmus, tmp_path_factory) -> dict:
    """Airframe and TwinEngine, FMI 3.0 editions (extracted) and their first 4 outputs."""
    out = {}
    for model in FTV_MODELS:
        fmu = built_fmus / "fmi3" / f"{model}.fmu"
        d = tmp_path_factory.mktemp(f"{model}3")
        with zipfile.ZipFile(fmu) as z:
            z.extractall(d)
        md = read_model_description(fmu)
        outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Float64"]
        out[model] = {"dir": d, "token": md.guid, "outputs": outputs[:4]}
    return out


def _ftv3_argv(c_host3, ftv3, model: str, *opts, steps=6, dt=0.01) -> list[str]:
    e = ftv3[model]
    vrs = [v.valueReference for v in e["outputs"]]
    return [str(a) for a in (c_host3, *opts, e["dir"], model, e["token"], steps, dt, *vrs)]


@pytest.mark.parametrize("model", FTV_MODELS)
def test_ftv_fmi3_edition_in_c_host3_is_the_fmi2_edition(
    c_host3, ftv3, built_fmus, model, tmp_path
):
    """The FMI 3.0 edition, nothing set, 6 steps of 10 ms in the C host (Python loaded by
    the shim), FMU state restored and deserialized: the same numbers as the FMI 2.0
    edition of the same component run by fmpy's FMI 2.0 binding (1e-12 relative), and the
    repeated steps the first pass's exactly."""
    p = subprocess.run(_ftv3_argv(c_host3, ftv3, model, "--state"), capture_output=True,
                       text=True, timeout=300, env=_env())  # fmt: skip
    assert p.returncode == 0, p.stdout + p.stderr[-3000:]
    rows = _rows(p.stdout)
    assert rows["R"] == rows[""][3:] and rows["S"] == rows[""][3:]
    script = tmp_path / "reference2.py"
    script.write_text(REFERENCE2)
    names = [v.name for v in ftv3[model]["outputs"]]
    ref = subprocess.run([sys.executable, str(script), str(built_fmus / f"{model}.fmu"), "6",
                          "0.01", *names], capture_output=True, text=True, timeout=300,
                         env=_env())  # fmt: skip
    assert ref.returncode == 0, ref.stdout + ref.stderr[-3000:]
    ref_rows = [[float(x) for x in ln.split()[1:]] for ln in ref.stdout.splitlines()
                if ln.startswith("ROW ")]  # fmt: skip
    assert len(ref_rows) == len(rows[""]) == 6
    for got, want in zip(rows[""], ref_rows):
        assert got == pytest.approx(want, rel=1e-12, abs=1e-300), (names, got, want)


@pytest.mark.parametrize("k", [0, 3])
def test_ftv_fmi3_edition_refuses_a_step_off_its_time(c_host3, ftv3, k):
    """A step 5 ms ahead of the Airframe's time: the first one refused by the shim (it
    knows the start time), a later one by the ftv Python adapter (it knows the time of
    a restored state): fmi3Error either way, after k good steps."""
    argv = _ftv3_argv(c_host3, ftv3, "Airframe", "--skip", k, 0.005)
    p = subprocess.run(argv, capture_output=True, text=True, timeout=300, env=_env())
    assert p.returncode == 2 and "FAILED fmi3DoStep" in p.stdout and "status=3" in p.stdout
    assert len(_rows(p.stdout.split("FAILED")[0])[""]) == k
    assert ("fmi3DoStep refused" in p.stderr) == (k == 0), p.stderr[-2000:]
    assert re.search(r"is not the (FMU|instance)'s time", p.stderr), p.stderr[-2000:]


def test_ftv_fmi3_edition_exits_cleanly_in_c_host3(c_host3, ftv3, tmp_path_factory):
    """The Airframe's FMI 3.0 edition in the C host: no write into freed memory at exit
    (delete_guard), and the shim's exit handler (Py_Finalize) first, before OpenSSL's
    (hashlib: the FMU's digest checks) and numpy's."""
    guard = _build_so(tmp_path_factory, "delete_guard")
    order_so = _build_so(tmp_path_factory, "exit_order", "-ldl")
    argv = _ftv3_argv(c_host3, ftv3, "Airframe", "--state")
    g = subprocess.run(argv, capture_output=True, text=True, timeout=300,
                       env=_env(LD_PRELOAD=guard))  # fmt: skip
    assert (g.returncode, "delete_guard" in g.stderr) == (0, False), g.stderr[-2000:]
    p = subprocess.run(argv, capture_output=True, text=True, timeout=300,
                       env=_env(LD_PRELOAD=order_so))  # fmt: skip
    assert p.returncode == 0, p.stdout + p.stderr[-2000:]
    order = [line.split()[2] for line in p.stderr.splitlines() if line.startswith("EXIT ")]
    assert order and order[0] == "Airframe.so", order[:8]
    assert any(n.startswith("libcrypto") for n in order[1:]), order
    assert any(n.startswith("_multiarray_umath") for n in order[1:]), order


# ------------------------------------------------------------------ soak
SIMULATE = """
import sys
from fmpy import simulate_fmu
r = simulate_fmu(sys.argv[1], stop_time=0.5, output_interval=0.1, start_values={"u": 2.0})
y = r["y"][-1]
assert abs(y - 2.0 * (1 - 2.718281828459045 ** (-0.5 / 0.5))) < 1e-9, y
print("ok", y)
"""


def _run_many(jobs: list[tuple[list, dict]]) -> list[str]:
    from concurrent.futures import ThreadPoolExecutor

    def one(job):
        argv, env = job
        p = subprocess.run([str(a) for a in argv], capture_output=True, text=True, env=env,
                           timeout=600)  # fmt: skip
        if p.returncode != 0:
            return f"exit {p.returncode}: {(p.stderr or p.stdout).strip().splitlines()[-3:]}"
        return None

    workers = int(os.environ.get("FTV_SOAK_WORKERS", min(4, os.cpu_count() or 1)))
    with ThreadPoolExecutor(workers) as pool:
        return [r for r in pool.map(one, jobs) if r is not None]


def _n(n: int) -> int:
    return max(1, round(n * float(os.environ.get("FTV_SOAK_SCALE", "1"))))


@pytest.mark.soak
def test_soak_c_host3(c_host3, lag3):
    """Fresh C-host processes with the normal allocator, FMU state round trip included:
    every one exits 0 (no crash at exit)."""
    argv = [c_host3, "--state", lag3["shim"], MODEL, lag3["token"], 6, 0.1, lag3["vr"]["y"]]
    assert _run_many([(argv, _env())] * _n(40)) == []


@pytest.mark.soak
def test_soak_fmpy_simulate_fmu(lag3, clean_venv, tmp_path):
    """fmpy.simulate_fmu (FMI 3.0) in a venv holding only numpy, scipy and fmpy: every run
    exits 0 and ends on the closed form (1e-9 absolute)."""
    script = tmp_path / "simulate3.py"
    script.write_text(textwrap.dedent(SIMULATE))
    job = ([clean_venv, "-I", script, lag3["shim_fmu"]], _env())
    assert _run_many([job] * _n(30)) == []


SIMULATE_ANY = """
import sys
from fmpy import simulate_fmu
r = simulate_fmu(sys.argv[1], stop_time=0.05, output_interval=0.01)
assert len(r) > 0
print("ok", sys.argv[1])
"""


@pytest.mark.soak
def test_soak_ftv_fmi3_editions(c_host3, ftv3, built_fmus, clean_venv, tmp_path):
    """The ftv FMI 3.0 editions: Airframe and TwinEngine in fresh C-host processes (state
    round trip included), every FMI 3.0 edition with fmpy.simulate_fmu in the clean venv:
    every run exits 0."""
    jobs = [(_ftv3_argv(c_host3, ftv3, m, "--state"), _env()) for m in FTV_MODELS] * _n(20)
    script = tmp_path / "simulate_any.py"
    script.write_text(textwrap.dedent(SIMULATE_ANY))
    fmus = sorted((built_fmus / "fmi3").glob("*.fmu"))
    assert len(fmus) >= 10, fmus
    jobs += [([clean_venv, "-I", script, f], _env()) for f in fmus] * _n(5)
    assert _run_many(jobs) == []
