"""No crash in any host, at any time (issue 12 §1).

pythonfmu 0.7.0's binary corrupted the heap at process exit: its namespace-scope
``std::shared_ptr<PyState>`` was destroyed by the C++ runtime's exit handler and then
reset again by the library's ``__attribute__((destructor))``, which decremented a
reference count inside the freed block (see ftv/fmi/shim/ftv_fmi2_shim.c, point 4a).
Under glibc's allocator that write is silent or a "corrupted double-linked list" abort
depending on the heap's state. In a host that is not a Python process the interpreter was
also finalized too late: from an exit handler registered when pythonfmu's binary was
loaded, so after the exit handlers of every library Python loaded later (OpenSSL's
OPENSSL_cleanup, numpy's and scipy's C++ static destructors) had torn those libraries
down - a segfault in Py_Finalize's garbage collection in about one C-host run in five
(point 4d of the shim). So these tests:

* deterministic: every host runs under ``tests/fmi_fixtures/delete_guard.c`` (an
  LD_PRELOAD library that keeps deleted C++ blocks poisoned and checks them after the
  last library destructor): a write after delete is exit status 86, every time. The FMUs
  built before the fix fail this test, the FMUs built with it pass;
* deterministic: the C host under ``tests/fmi_fixtures/exit_order.c`` (an LD_PRELOAD
  library that reports the order in which exit handlers run): the shim's handler, which
  finalizes the interpreter, must run first, before OpenSSL's and numpy's;
* soak (marker ``soak``): many fresh processes of every host with the normal allocator -
  every FMU 50 times with ``fmpy.simulate_fmu`` in a venv holding only numpy, scipy and
  fmpy; 30 plain scripts that load the whole system, trim and exit normally; 30 runs of
  the C host; 20 libcosim runs. Zero crashes, zero non-zero exits.

The runs go through a small process pool (``FTV_SOAK_WORKERS``, default: the CPU count,
at most 4). ``FTV_SOAK_SCALE`` multiplies the run counts (default 1).
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import textwrap
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from fmpy import extract, read_model_description

import build_fmus

FIXTURES = Path(__file__).parent / "fmi_fixtures"
LIBCOSIM_RUNNER = Path(__file__).parent / "ssp_fixtures" / "run_libcosim.py"
ROOT = Path(__file__).resolve().parent.parent
MODELS = [model for _, model in build_fmus.FMUS]
GUARD_VIOLATION = 86  # delete_guard's exit status

SIMULATE = """
import sys
from fmpy import simulate_fmu
r = simulate_fmu(sys.argv[1], stop_time=0.05, output_interval=0.01)
assert len(r) > 0
print("ok", sys.argv[1])
"""

SYSTEM_TRIM = """
import math, sys
from ftv.master.system import CoSimSystem
from ftv.trim import api
with CoSimSystem(sys.argv[1]) as system:
    res = api.trim_phase(system, "cruise", V=80.0, h=0.0)
assert res.feasible and math.isfinite(res.controls["throttle_L"]), res.message
print("ok", res.controls["throttle_L"])
"""


def _scale(n: int) -> int:
    return max(1, round(n * float(os.environ.get("FTV_SOAK_SCALE", "1"))))


def _workers() -> int:
    return int(os.environ.get("FTV_SOAK_WORKERS", min(4, os.cpu_count() or 1)))


def _run_all(jobs: list[tuple[list, dict]], timeout: float = 600) -> list[str]:
    """Run every (argv, env) in a fresh process, a few at a time; return the failures."""

    def one(job):
        argv, env = job
        try:
            p = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=timeout)
        except subprocess.TimeoutExpired:
            return f"{argv[-1]}: timed out after {timeout} s"
        if p.returncode != 0:
            tail = (p.stderr or p.stdout).strip().splitlines()[-3:]
            return f"{' '.join(map(str, argv[1:]))}: exit {p.returncode}: {' | '.join(tail)}"
        return None

    with ThreadPoolExecutor(_workers()) as pool:
        return [r for r in pool.map(one, jobs) if r is not None]


def _clean_env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "LD_"))}
    env.update({k: str(v) for k, v in extra.items()})
    return env


def _site_packages(*modules: str) -> str:
    import importlib

    paths = [str(Path(importlib.import_module(m).__file__).resolve().parents[1]) for m in modules]
    return os.pathsep.join(dict.fromkeys(paths))


def _cc() -> str:
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:  # the FMU build needs one too
        pytest.fail("no C compiler (cc/gcc) for the test hosts")
    return cc


@pytest.fixture(scope="module")
def delete_guard(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("guard") / "delete_guard.so"
    subprocess.run([_cc(), "-shared", "-fPIC", "-O1", FIXTURES / "delete_guard.c", "-o", out],
                   check=True)  # fmt: skip
    return out


@pytest.fixture(scope="module")
def exit_order(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("exit_order") / "exit_order.so"
    subprocess.run([_cc(), "-shared", "-fPIC", "-O1", FIXTURES / "exit_order.c", "-o", out,
                    "-ldl"], check=True)  # fmt: skip
    return out


@pytest.fixture(scope="module")
def c_host_exe(tmp_path_factory) -> Path:
    import fmpy

    exe = tmp_path_factory.mktemp("chost") / "c_host"
    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([_cc(), "-O1", f"-I{include}", FIXTURES / "c_host.c", "-o", exe, "-ldl"],
                   check=True)  # fmt: skip
    return exe


@pytest.fixture(scope="module")
def scripts(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("soak_scripts")
    out = {}
    for name, text in (("simulate", SIMULATE), ("system", SYSTEM_TRIM)):
        out[name] = d / f"{name}.py"
        out[name].write_text(textwrap.dedent(text))
    return out


def _c_host_job(c_host_exe: Path, fmu_dir: Path, md) -> tuple[list, dict]:
    vr = {v.name: v.valueReference for v in md.modelVariables}
    argv = [c_host_exe, fmu_dir, md.coSimulation.modelIdentifier, md.guid, "5", "0.01",
            vr["ms_pitch_L"], "0.2", vr["alpha_T_L"], vr["thrust_ratio_L"]]  # fmt: skip
    return [str(a) for a in argv], _clean_env(PYTHONPATH=_site_packages("numpy", "scipy"))


@pytest.fixture(scope="module")
def tabulated_dir(built_fmus, tmp_path_factory):
    """CoflowMapTabulated extracted (the C host takes an extracted FMU)."""
    fmu = built_fmus / "CoflowMapTabulated.fmu"
    d = Path(extract(fmu, unzipdir=tmp_path_factory.mktemp("tab") / "fmu"))
    return d, read_model_description(fmu)


# ------------------------------------------------------------------ deterministic
def test_delete_guard_catches_a_write_after_delete(delete_guard, tmp_path):
    """The detector works: a C++ program that writes into a deleted block is caught."""
    src = tmp_path / "uad.cpp"
    src.write_text(
        textwrap.dedent("""
        #include <cstdio>
        int main(int argc, char **) {
            int *p = new int[32];
            p[3] = 1;
            delete[] p;
            if (argc > 1) p[3] -= 1;  /* the write after delete */
            std::puts("done");
            return 0;
        }
    """)
    )
    cxx = shutil.which("c++") or shutil.which("g++")
    if cxx is None:
        pytest.fail("no C++ compiler (c++/g++)")
    exe = tmp_path / "uad"
    subprocess.run([cxx, "-O0", src, "-o", exe], check=True)
    env = dict(os.environ, LD_PRELOAD=str(delete_guard))
    clean = subprocess.run([exe], capture_output=True, text=True, env=env)
    dirty = subprocess.run([exe, "write"], capture_output=True, text=True, env=env)
    assert (clean.returncode, clean.stderr) == (0, "")
    assert dirty.returncode == GUARD_VIOLATION
    assert "written to after their delete" in dirty.stderr


def test_no_host_writes_into_freed_memory_at_exit(
    built_fmus, clean_venv, scripts, delete_guard, c_host_exe, tabulated_dir, ssp_default
):
    """Every FMU with fmpy, the C host and a trim of the whole system, under the guard."""
    guard = {"LD_PRELOAD": delete_guard}
    jobs = [([str(clean_venv), "-I", str(scripts["simulate"]), str(built_fmus / f"{m}.fmu")],
             _clean_env(**guard)) for m in MODELS]  # fmt: skip
    argv, env = _c_host_job(c_host_exe, *tabulated_dir)
    jobs.append((argv, dict(env, **{k: str(v) for k, v in guard.items()})))
    jobs.append(([sys.executable, str(scripts["system"]), str(ssp_default)],
                 _clean_env(PYTHONPATH=ROOT, **guard)))  # fmt: skip
    assert _run_all(jobs) == []


def test_c_host_finalizes_python_before_the_libraries_python_loaded(
    c_host_exe, tabulated_dir, exit_order
):
    """The shim's exit handler (Py_Finalize) runs before every other exit handler, in
    particular before OPENSSL_cleanup (hashlib's library, loaded by the FMU's digest
    checks) and numpy's C++ static destructors: Python objects that use those libraries
    are freed while the libraries still work, as in a Python host. Before the fix the
    handler was registered when pythonfmu's binary was loaded and ran after them."""
    argv, env = _c_host_job(c_host_exe, *tabulated_dir)
    env = dict(env, LD_PRELOAD=str(exit_order))
    p = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    order = [line.split()[2] for line in p.stderr.splitlines() if line.startswith("EXIT ")]
    shim = tabulated_dir[1].coSimulation.modelIdentifier + ".so"
    assert order and order[0] == shim, order[:8]
    later = set(order[1:])
    assert any(n.startswith("libcrypto") for n in later), order
    assert any(n.startswith("_multiarray_umath") for n in later), order


def test_c_host_output_of_the_tabulated_map(c_host_exe, tabulated_dir):
    """The C host's numbers are the physics core's (so the soak runs do real work)."""
    argv, env = _c_host_job(c_host_exe, *tabulated_dir)
    p = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    rows = [[float(x) for x in line.split()] for line in p.stdout.splitlines()]
    assert len(rows) == 5 and all(math.isfinite(x) for r in rows for x in r)
    assert [r[0] for r in rows] == pytest.approx([0.01 * (k + 1) for k in range(5)])
    assert len({(r[1], r[2]) for r in rows}) == 1  # a static map: the same outputs


# ------------------------------------------------------------------ soak
@pytest.mark.soak
def test_soak_every_fmu_with_fmpy_simulate_fmu(built_fmus, clean_venv, scripts):
    n = _scale(50)
    jobs = [([str(clean_venv), "-I", str(scripts["simulate"]), str(built_fmus / f"{m}.fmu")],
             _clean_env()) for m in MODELS for _ in range(n)]  # fmt: skip
    t0 = time.perf_counter()
    failures = _run_all(jobs)
    print(f"soak: {len(jobs)} simulate_fmu runs, {len(failures)} failed, "
          f"{time.perf_counter() - t0:.0f} s")  # fmt: skip
    assert failures == []


@pytest.mark.soak
def test_soak_plain_script_trims_the_system_and_exits(ssp_default, scripts):
    jobs = [([sys.executable, str(scripts["system"]), str(ssp_default)],
             _clean_env(PYTHONPATH=ROOT))] * _scale(30)  # fmt: skip
    assert _run_all(jobs) == []


@pytest.mark.soak
def test_soak_c_host(c_host_exe, tabulated_dir):
    jobs = [_c_host_job(c_host_exe, *tabulated_dir)] * _scale(30)
    assert _run_all(jobs) == []


@pytest.mark.soak
def test_soak_libcosim(ssp_default, tmp_path):
    import libcosimpy  # noqa: F401  (a test dependency: no skip)

    from ftv.ssp.archive import pack_ssp

    archive = pack_ssp(ssp_default, tmp_path / "CTAT.ssp")
    jobs = [([sys.executable, str(LIBCOSIM_RUNNER), str(archive), "10"],
             _clean_env(PYTHONPATH=ROOT))] * _scale(20)  # fmt: skip
    assert _run_all(jobs) == []
