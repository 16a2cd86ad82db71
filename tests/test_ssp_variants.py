"""Every variant as its own archive, in every engine (issue 29 section 2).

``build_fmus.py`` packs, beside ``ssp/CTAT.ssp``, ``ssp/variants/<variant>.ssp``: an
archive whose ``SystemStructure.ssd`` is that variant (the engines that read only
``SystemStructure.ssd``, fmpy.ssp and Ecos, open every variant so), and each variant
binds one parameter-set name. The matrix flies each archive in libcosim (libcosimpy),
Ecos (ecospy), fmpy.ssp (``fmpy.ssp.simulate_ssp``) and cofmupy (through
``ftv.master.cofmupy``), one subprocess per engine for all its flights
(``ssp_fixtures/run_engine_matrix.py``), and compares each with our master's Jacobi
coupling (``CoSimSystem(..., algorithm="jacobi")``, the coupling of all four) on the same
archive: the trimmed 15 s flight the archive starts in, and a disturbed one (5 s from
``airframe.q_0 = 0.0349 rad/s``, set the way each engine allows). Nothing is compared
with stored numbers. Run with ``-s`` to see every agreement figure (docs/FMU_HOSTS.md).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from ftv.builder.default_system import VARIANTS_DIR, variant_files, write_variant_archives
from ftv.core.models.rigid_body import STATE_NAMES
from ftv.master.ssd import read_parameter_sets
from ftv.master.system import CoSimSystem
from ftv.ssp.archive import extract_ssp
from ftv.ssp.system import CLOSED_LOOP, SYSTEM, VARIANTS
from ftv.ssp.validate import validate_ssd
from ftv.ssp.write import parameter_set_name

FIXTURES = Path(__file__).parent / "ssp_fixtures"
H = 0.01
#: case -> (stop time [s], values set before initialisation)
CASES = {"trimmed": (15.0, {}), "disturbed": (5.0, {"airframe.q_0": 0.0349})}
#: the variants fmpy.ssp also flies disturbed (engine-bleed and external-air, open and
#: closed loop)
DISTURBED_FMPY = ("default", "external-air", "closed-loop", "closed-loop-external-air")
ALL = list(variant_files())
OPEN = [v for v in ALL if v not in CLOSED_LOOP.open_loop]
#: agreement |a - b| <= tol * max(|b|, 1) (SI) asked of an engine, per kind of output:
#: a state of the airframe (its outputs that depend on no input) as our Jacobi master
#: steps it, to 1e-9; every airframe output to 1e-5: the derivatives and load factors
#: depend on the inputs, which libcosim's observer and cofmupy read before the last
#: exchange (O(h) behind in a moving flight: 1.5e-6 measured, disturbed case)
STATE_TOL, OUTPUT_TOL = 1e-9, 1e-5
#: (states, outputs) asked of a closed-loop variant. Its engines start at the trim's spools
#: and its autopilot's integrators at the trim (no algebraic loop at t = 0, no spool-up:
#: test_closed_loop_start, test_closed_loop_level), so every engine starts where our master
#: does: Ecos measured 0 (bit for bit), libcosim's states 2.2e-14; libcosim's outputs
#: 1.76e-5 (closed-loop-external-air disturbed, der_q; 2.2e-14 trimmed): its observer reads
#: the airframe's inputs of t - 10 ms (F_x measured equal to ours of t - h to 2e-15), and the
#: autopilot moves the controls in every step of the disturbed flight (1.72e-3 while the
#: engines spooled up from the trim toward the command of integrators left at 0): the
#: margin is 3x that figure
CLOSED_LOOP_TOL = {"libcosim": (STATE_TOL, 5e-5), "ecos": (STATE_TOL, OUTPUT_TOL)}
#: the airframe's inputs, the nozzle's loads (libcosim's observer: checked one step behind)
LOADS = [f"airframe.{n}" for n in ("F_x", "F_y", "F_z", "M_x", "M_y", "M_z")]


def _base(variant: str) -> str:
    return CLOSED_LOOP.open_loop.get(variant, variant)


@pytest.fixture(scope="module")
def archives(ctat_ssp, tmp_path_factory) -> dict[str, Path]:
    """The one-variant archives the build wrote beside the default system's archive;
    packed here from that archive (by the build's own function) if they are missing or
    older than it (a checkout built before they existed)."""
    d = Path(ctat_ssp).parent / VARIANTS_DIR
    paths = {v: d / f"{v}.ssp" for v in ALL}
    built = ctat_ssp.stat().st_mtime
    if all(p.is_file() and p.stat().st_mtime >= built for p in paths.values()):
        return paths
    tmp = tmp_path_factory.mktemp("variants")
    extract_ssp(ctat_ssp, tmp / "ssp")
    write_variant_archives(tmp / "ssp", tmp / "variants")
    return {v: tmp / "variants" / f"{v}.ssp" for v in ALL}


def test_each_variant_archive_is_that_variant_alone(archives, ctat_ssp, tmp_path):
    with zipfile.ZipFile(ctat_ssp) as whole:
        for variant, path in archives.items():
            with zipfile.ZipFile(path) as zf:
                names = zf.namelist()
                # its SystemStructure.ssd is the variant's .ssd of CTAT.ssp, byte for byte
                assert zf.read("SystemStructure.ssd") == whole.read(variant_files()[variant])
                for name in names[1:]:  # and every other file is one of CTAT.ssp's
                    assert zf.read(name) == whole.read(name), (variant, name)
            assert names[0] == "SystemStructure.ssd"
            assert not [n for n in names[1:] if n.endswith(".ssd")], variant  # no other variant
            root = extract_ssp(path, tmp_path / variant)
            info = validate_ssd(root / "SystemStructure.ssd")  # SSP 1.0 schemas + meaning
            # exactly what the variant uses: its components' FMUs and its parameter sets
            used = {c.source for c in info.components.values()} | {
                src for c in info.components.values() for src, _ in c.parameter_sets
            }
            assert set(names[1:]) == used, variant


def test_every_variant_binds_one_parameter_set_name(archives, tmp_path):
    # Ecos applies the sets of one name: every set a variant binds carries the variant's
    # one name (the closed-loop ones: their open-loop variant's, autopilot included)
    for variant, path in archives.items():
        root = extract_ssp(path, tmp_path / variant)
        info = validate_ssd(root / "SystemStructure.ssd")
        names = {ps.name for c in info.components.values() for _, ps in c.parameter_sets}
        assert names == {parameter_set_name(VARIANTS[_base(variant)])}, variant
        bound = {n for n, c in info.components.items() if c.parameter_sets}
        assert bound >= {"airframe", "engine", "nozzle"}, variant
        if variant in CLOSED_LOOP.open_loop:
            assert CLOSED_LOOP.instance in bound


def test_ftv_simulate_flies_a_variant_archive_as_that_variant(archives, ctat_ssp, tmp_path):
    out = tmp_path / "ext.csv"
    p = subprocess.run(
        [sys.executable, "-m", "ftv.cli", "simulate", str(archives["external-air"]),
         "--stop-time", "1", "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr[-3000:]
    meta = json.loads(Path(f"{out}.meta.json").read_text(encoding="utf-8"))
    assert meta["variant"] == "external-air"  # known by its .ssd's name, not "default"
    header, *rows = out.read_text(encoding="utf-8").splitlines()
    cols = [c.split(" [")[0] for c in header.split(",")]
    last = dict(zip(cols, map(float, rows[-1].split(",")), strict=True))
    assert last["time"] == pytest.approx(1.0)
    # the same flight as the variant of the whole archive, bit for bit
    names = [n for n in cols if n.startswith("airframe.")]
    with CoSimSystem(ctat_ssp, "external-air") as s:
        ref = s.simulate(1.0, H, record=names, progress=False)["final"]
    for n in names:
        assert last[n] == pytest.approx(ref[n], rel=1e-15, abs=1e-15), n


# ------------------------------------------------------------------ the engine matrix
@pytest.fixture(scope="module")
def reference(archives) -> dict:
    """Our master (Jacobi) on every archive, both cases: ``{(variant, case): {"final":
    airframe outputs, "parameters": every bound Real parameter's value, "lagged": the
    airframe's inputs LOADS one step before the end}}``."""
    out = {}
    for variant, path in archives.items():
        for case, (stop, values) in CASES.items():
            with CoSimSystem(path, parameters=values, algorithm="jacobi") as s:
                names = [n for n, _ in s.output_names() if n.startswith("airframe.")]
                bound = [
                    f"{comp}.{p.name}"
                    for comp, ps in read_parameter_sets(s.structure, s.root).items()
                    for p in ps
                    if p.type == "Real"
                ]
                res = s.simulate(stop, H, record=names + LOADS, progress=False)
                pars = {n: float(s.get(n)) for n in bound}
            assert res["steps"] == round(stop / H)
            final = {n: res["final"][n] for n in names}
            lagged = dict(zip(LOADS, res["rows"][-2][1 + len(names) :], strict=True))
            out[variant, case] = {"final": final, "parameters": pars | values, "lagged": lagged}
    return out


def test_the_open_loop_archives_start_in_trim(reference):
    # the trimmed case compares flights that stay where the build's trim put them
    for v in OPEN:
        final = reference[v, "trimmed"]["final"]
        assert final["airframe.V"] == pytest.approx(SYSTEM.si("start.speed"), rel=1e-4), v
        assert abs(final["airframe.h"] - SYSTEM.si("start.altitude")) < 0.05, v


def _matrix(engine: str, jobs: list[dict], tmp_path: Path, python=sys.executable) -> dict:
    spec = tmp_path / f"{engine}.jobs.json"
    spec.write_text(json.dumps(jobs), encoding="utf-8")
    p = subprocess.run(
        [str(python), str(FIXTURES / "run_engine_matrix.py"), engine, str(spec)],
        capture_output=True, text=True, timeout=1800,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr[-4000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def _job(variant: str, case: str, path, names, **kw) -> dict:
    stop, values = CASES[case]
    return {"id": f"{variant}/{case}", "path": str(path), "steps": round(stop / H), "step": H,
            "names": list(names), "set": values, "parameter_set": None, **kw}  # fmt: skip


def _worst(values: dict, ref: dict) -> tuple[float, str]:
    worst, where = 0.0, ""
    for n, b in ref.items():
        a = values[n]
        err = abs(a - b) / max(abs(b), 1.0) if math.isfinite(a) else math.inf
        if err >= worst:
            worst, where = err, n
    return worst, where


def _compare(engine: str, out: dict, reference: dict, tol: dict[str, float]) -> None:
    """Every job's airframe states and outputs against our master's, printed; then the
    asserts (all printed first, so that one run shows the whole matrix)."""
    failed = []
    for key, got in out.items():
        variant, case = key.split("/")
        assert "error" not in got, (engine, key, got.get("error"))
        stop = CASES[case][0]
        assert got["time"] == pytest.approx(stop), (engine, key)
        ref = reference[variant, case]["final"]
        states = {n: ref[n] for n in ref if n.split(".", 1)[1] in STATE_NAMES}
        ws, wo = _worst(got["values"], states), _worst(got["values"], ref)
        t = tol.get(variant, (STATE_TOL, OUTPUT_TOL))
        print(f"\n{engine} {variant} {case} ({stop:g} s): states {ws[0]:.2e} ({ws[1]}), "
              f"outputs {wo[0]:.2e} ({wo[1]})")  # fmt: skip
        if ws[0] > t[0] or wo[0] > t[1]:
            failed.append((key, ws, wo, t))
    assert not failed, f"{engine}: beyond tolerance: {failed}"


def _applied(engine: str, out: dict, reference: dict) -> None:
    """Every bound Real parameter (and the disturbance) holds in the engine the value our
    master applied: the engine applied the variant's whole parameter set."""
    for key, got in out.items():
        variant, case = key.split("/")
        pars = reference[variant, case]["parameters"]
        wrong = {n: (got["values"][n], v) for n, v in pars.items() if got["values"][n] != v}
        print(f"\n{engine} {key}: {len(pars) - len(wrong)} of {len(pars)} bound values applied")
        assert not wrong, (engine, key, wrong)


@pytest.mark.slow
def test_libcosim_flies_every_variant_archive_like_our_master(archives, reference, tmp_path):
    pytest.importorskip("libcosimpy")
    out = _every_variant("libcosim", archives, reference, tmp_path)  # set: real_initial_value
    # why its input-dependent outputs differ (OUTPUT_TOL, CLOSED_LOOP_TOL): its observer
    # holds the airframe's inputs of the exchange before the last, ours of t - h
    for key, got in out.items():
        lagged = reference[tuple(key.split("/"))]["lagged"]
        worst, where = _worst(got["values"], lagged)
        print(f"\nlibcosim {key}: airframe inputs against ours of t - h: {worst:.2e} ({where})")
        assert worst <= STATE_TOL, key


@pytest.mark.slow
def test_ecos_flies_every_variant_archive_like_our_master(archives, reference, tmp_path):
    pytest.importorskip("ecospy")
    from master_cases import engines as E

    def adapt(job: dict, variant: str, case: str) -> dict:
        job["parameter_set"] = parameter_set_name(VARIANTS[_base(variant)])
        if job["set"]:
            # Ecos's set_real before init is overwritten by the parameter set it applies
            # (q_0 stays 0): the disturbance goes into a copy of the set
            where = tmp_path / variant / case
            job["path"] = str(E.edited_ssp(Path(job["path"]), where, "SystemStructure.ssd",
                                           job.pop("set")))  # fmt: skip
            job |= {"set": {}, "parameter_set": E.SET_NAME}
        return job

    _every_variant("ecos", archives, reference, tmp_path, adapt)


def _every_variant(engine: str, archives, reference, tmp_path, adapt=None) -> dict:
    """Every archive, both cases, in ``engine``: every bound value applied, every flight
    our master's (the closed loop to CLOSED_LOOP_TOL); the engine's values."""
    jobs = []
    for v in ALL:
        for case in CASES:
            r = reference[v, case]
            job = _job(v, case, archives[v], [*r["final"], *r["parameters"], *LOADS])
            jobs.append(adapt(job, v, case) if adapt else job)
    out = _matrix(engine, jobs, tmp_path)
    _applied(engine, out, reference)
    _compare(engine, out, reference, dict.fromkeys(CLOSED_LOOP.open_loop, CLOSED_LOOP_TOL[engine]))
    return out


@pytest.fixture(scope="module")
def cofmupy_python():
    from tests.ssp_fixtures import cofmupy_env
    from tests.test_ssp_engines import _cofmupy_python_or_skip

    return _cofmupy_python_or_skip(lambda: cofmupy_env.python(log=print))


#: cofmupy on a closed-loop variant (states, outputs): the states as in the open loop;
#: the outputs that depend on inputs (der_u, der_q) read before cofmupy's last exchange,
#: as in the open loop, but the autopilot moves the controls in every step: measured
#: 1.76e-5 (der_q, closed-loop-external-air disturbed 5 s; 1.7e-3 before its integrators
#: were bound at its trim), 3x margin
COFMUPY_CLOSED_LOOP_TOL = (STATE_TOL, 5e-5)


def _not_start(path: Path) -> list[str]:
    """The bound Boolean and Integer values of an archive other than the FMU's start:
    cofmupy's FMI 2.0 calls (fmi2SetReal) cannot set them. None since every variant
    starts its engines at bound spools, Reals (engine.start_steady false is the FMU's
    start; the refusal of one that differs: tests/test_autopilot_modes.py)."""
    out = []
    with CoSimSystem(path) as s:
        for comp, ps in read_parameter_sets(s.structure, s.root).items():
            for p in (p for p in ps if p.type in ("Boolean", "Integer")):
                start = s.components[s.index[comp]].vars[p.name].start
                if p.value != (start in ("true", "1") if p.type == "Boolean" else int(start)):
                    out.append(f"{comp}.{p.name}")
    return out


@pytest.mark.slow
def test_cofmupy_flies_every_variant_archive_like_our_master(
    archives, reference, cofmupy_python, tmp_path
):
    from ftv.master.cofmupy import write_configuration

    jobs = []
    for v in ALL:
        assert not _not_start(archives[v]), v  # every archive is cofmupy's to fly
        for case, (_, values) in CASES.items():
            config = write_configuration(archives[v], tmp_path / v / case, parameters=values)
            jobs.append(_job(v, case, config, reference[v, case]["final"]))
    out = _matrix("cofmupy", jobs, tmp_path, python=cofmupy_python)
    for key, got in out.items():
        order = got["sequence_order"]
        if key.split("/")[0] in CLOSED_LOOP.open_loop:  # one loop, closed by the autopilot
            assert len(order) == 1 and CLOSED_LOOP.instance in order[0], key
        else:  # controls and co-flow map first, then the loop
            assert order[:2] == [["controls"], ["coflow_map"]], key
    _compare("cofmupy", out, reference, dict.fromkeys(CLOSED_LOOP.open_loop,
                                                      COFMUPY_CLOSED_LOOP_TOL))  # fmt: skip


@pytest.mark.slow
def test_fmpy_ssp_flies_every_variant_archive_like_our_master(archives, reference, tmp_path):
    # fmpy.ssp (0.3.32) applies no binding (the runner passes the bound sets as its
    # parameter_set, as a user would), sets no input before initialisation (the engine's
    # throttle inputs start at the FMU's start value, the default variant's trim; every
    # variant binds its spools, so that is no start: in an open-loop variant they go in
    # the parameter set too, as a user may, and change nothing: tests/test_fmu_start.py)
    # and starts every connector at 0.0 (its first step runs on zero inputs). Our master
    # steps so too here (test_fmu_start: every connected input 0.0 after initialisation).
    # It sets only the inputs the .ssd lists: the autopilot's references are no
    # connectors (ftv.ssp.write.is_connector), so they keep the FMU's start values.
    from tests.test_fmu_start import STEPS, _master_with_fmpy_first_step

    # The disturbed case: the kick given to both in the parameter set (fmpy.ssp) and as a
    # parameter (our master), on DISTURBED_FMPY.
    assert round(CASES["trimmed"][0] / H) == STEPS
    jobs, ref = [], {}
    cases = [(v, "trimmed") for v in ALL] + [(v, "disturbed") for v in DISTURBED_FMPY]
    for v, case in cases:
        pars = reference[v, "trimmed"]["parameters"]
        job = _job(v, case, archives[v], reference[v, "trimmed"]["final"])
        if v in OPEN:
            job["set"] = {f"engine.throttle_{s}": pars[f"controls.throttle_{s}_cmd"] for s in "LR"}
        job["set"] = job["set"] | CASES[case][1]
        jobs.append(job)
        ours = _master_with_fmpy_first_step(archives[v], job["steps"], CASES[case][1] or None)
        ref[v, case] = {"final": ours[0]}
        if case == "disturbed":  # the kick is felt: not the undisturbed flight
            calm = _master_with_fmpy_first_step(archives[v], job["steps"])[0]
            assert _worst(ours[0], calm)[0] > 1e-4, v  # (the closed loop damps it in 5 s)
        elif v in CLOSED_LOOP.open_loop:  # a flight: the autopilot holds 80 m/s and h_ref 0
            print(f"\nour master, fmpy's way, {v} after 15 s: V {ours[0]['airframe.V']:.3f} "
                  f"m/s, h {ours[0]['airframe.h']:.3f} m")  # fmt: skip
            assert ours[0]["airframe.V"] == pytest.approx(SYSTEM.si("start.speed"), abs=1.0), v
            assert abs(ours[0]["airframe.h"]) < 5.0, v
    out = _matrix("fmpy.ssp", jobs, tmp_path)
    _compare("fmpy.ssp", out, ref, {})


def test_the_catalog_names_every_variant_by_its_ssd_name():
    for v in ALL:
        assert SYSTEM.variant_named(f"{SYSTEM.name}-{v}" if v != "default" else SYSTEM.name) == v
    assert SYSTEM.variant_named("someone-else") is None


def test_a_variant_archive_refuses_a_file_its_ssd_lacks(ctat_ssp, tmp_path):
    from ftv.ssp.archive import SSPArchiveError, pack_variant

    root = extract_ssp(ctat_ssp, tmp_path / "ssp")
    (root / "resources" / "CTAT-external-air_engine.ssv").unlink()
    with pytest.raises(SSPArchiveError, match=r"CTAT-external-air_engine\.ssv.*build_fmus"):
        pack_variant(root / "external-air.ssd", tmp_path / "external-air.ssp")
    assert not (tmp_path / "external-air.ssp").exists()  # nothing half-written
