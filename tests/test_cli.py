"""The command line users rely on (issue 15): outputs that never destroy anything, signals
and exit codes, quantities that cannot be misread, one grammar, progress and messages.

Runs that load FMUs go through a subprocess (``python -m ftv.cli``) on the robustness
fixture system (two FtvFaulty lags: fast to load, misbehaving on request); the checks
that refuse an input before anything loads are shown to do so by the exit code (2, where
loading would fail with 1) and by the absence of the master's "loading FMU" lines.
"""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_robustness import faulty, write_system  # noqa: F401 - the fixture systems

ROOT = Path(__file__).resolve().parent.parent
FIX = ROOT / "tests" / "robustness_fixtures"


@pytest.fixture(scope="module")
def faulty_fmu(tmp_path_factory) -> Path:
    from ftv.fmi.build import build_fmu

    return build_fmu(FIX / "faulty_slave.py", tmp_path_factory.mktemp("cli_faulty_fmu"))


def _env(tmpdir: Path | None = None, **extra) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    if tmpdir is not None:
        env["TMPDIR"] = str(tmpdir)
    env.update(extra)
    return env


def ftv(*args, cwd=None, env=None, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ftv.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env=env or _env(),
    )


def _system(tmp_path: Path, fmu: Path, mode: int = 0, t_fail: float = 0.045) -> Path:
    return write_system(tmp_path / "ssp", fmu, faulty(mode, t_fail))


# ======================================================================== §1 outputs
def test_check_output_refuses_fifo_directory_links_and_inputs(tmp_path):
    from ftv.outputs import OutputError, check_output

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    d = tmp_path / "dir"
    d.mkdir()
    f = tmp_path / "input.ssp"
    f.write_bytes(b"PK")
    links = {}
    for name, target in (("to_fifo", fifo), ("to_dir", d), ("dangling", tmp_path / "nope")):
        links[name] = tmp_path / name
        links[name].symlink_to(target)
    for p, words in (
        (fifo, "FIFO"),
        (d, "directory"),
        (links["to_fifo"], "FIFO (named pipe) (through a symbolic link)"),
        (links["to_dir"], "directory (through a symbolic link)"),
        (links["dangling"], "symbolic link to nothing"),
    ):
        with pytest.raises(OutputError, match=r"\(") as info:
            check_output(p)
        assert words in str(info.value) and str(p) in str(info.value)
    with pytest.raises(OutputError, match="one of the run's inputs"):
        check_output(f, inputs=[f])
    (tmp_path / "link_to_input").symlink_to(f)
    with pytest.raises(OutputError, match="one of the run's inputs"):
        check_output(tmp_path / "link_to_input", inputs=[f])
    assert check_output(tmp_path / "new.csv") == tmp_path / "new.csv"
    assert check_output(f) == f  # a regular file that is not an input may be replaced
    assert check_output(d, folder=True) == d
    with pytest.raises(OutputError, match="regular file"):
        check_output(f, folder=True)
    assert fifo.exists() and os.path.isdir(d) and f.read_bytes() == b"PK"  # all untouched


def test_atomic_write_keeps_the_old_file_until_the_new_one_is_complete(tmp_path):
    from ftv.outputs import atomic_write_bytes

    p = tmp_path / "a.txt"
    p.write_text("old")

    class Boom(Exception):
        pass

    class Data(bytes):
        pass

    # a write that fails half-way leaves the old content and no temporary file
    import ftv.outputs as outputs

    real = os.fsync

    def fail(fd):
        raise Boom

    outputs.os.fsync = fail
    try:
        with pytest.raises(Boom):
            atomic_write_bytes(p, b"new content")
    finally:
        outputs.os.fsync = real
    assert p.read_text() == "old" and sorted(x.name for x in tmp_path.iterdir()) == ["a.txt"]
    atomic_write_bytes(p, b"new")
    assert p.read_text() == "new"


def test_cli_refuses_outputs_before_anything_runs(tmp_path, faulty_fmu):
    d = _system(tmp_path, faulty_fmu)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    (tmp_path / "outdir").mkdir()
    (tmp_path / "link").symlink_to(fifo)
    fmu = d / "resources" / faulty_fmu.name
    before = fmu.read_bytes()
    cases = [
        (["simulate", d, "--out", fifo], "FIFO"),
        (["simulate", d, "--out", tmp_path / "link"], "FIFO"),
        (["simulate", d, "--out", tmp_path / "outdir"], "directory"),
        (["simulate", d, "--swap", f"src={fmu}", "--out", fmu], "one of the run's inputs"),
        (["simulate", "--ssp", d, "--out", d], "directory"),
        (["paper", "--out", fifo], "FIFO"),
        (["study", "run", ROOT / "studies" / "example.toml", "--out", fifo], "FIFO"),
    ]
    for args, words in cases:
        p = ftv(*args)
        assert p.returncode == 2, (args, p.stderr)
        assert words in p.stderr and "loading FMU" not in p.stderr, (args, p.stderr)
        assert "Traceback" not in p.stderr
    assert fifo.is_fifo() and (tmp_path / "outdir").is_dir() and fmu.read_bytes() == before
    # a sidecar that is a FIFO is refused the same way
    os.mkfifo(tmp_path / "r.csv.meta.json")
    p = ftv("simulate", d, "--out", tmp_path / "r.csv")
    assert p.returncode == 2 and "r.csv.meta.json" in p.stderr and "FIFO" in p.stderr
    assert not (tmp_path / "r.csv").exists()


def test_failed_run_keeps_the_previous_result(tmp_path, faulty_fmu):
    d = _system(tmp_path, faulty_fmu, mode=0)
    out = tmp_path / "r.csv"
    good = ftv("simulate", d, "--stop-time", "0.1", "--out", out)
    assert good.returncode == 0, good.stderr
    data, meta = out.read_bytes(), (tmp_path / "r.csv.meta.json").read_bytes()
    assert len(data.splitlines()) == 1 + 11  # header + t = 0, 0.01, ..., 0.1
    bad = ftv("simulate", d, "--stop-time", "0.1", "--set", "src.mode=1", "--out", out)
    assert bad.returncode == 1, bad.stderr  # a failed component: exit 1
    assert "fmi2Error" in bad.stderr and "r.csv.partial" in bad.stderr
    assert out.read_bytes() == data and (tmp_path / "r.csv.meta.json").read_bytes() == meta
    rows = list(csv.reader((tmp_path / "r.csv.partial").open()))
    assert rows[-1][0] == repr(0.05)  # the failed run's rows, up to the failing step
    assert json.loads((tmp_path / "r.csv.partial.meta.json").read_text())["complete"] is False
    again = ftv("simulate", d, "--stop-time", "0.1", "--out", out)  # a good run replaces it
    assert again.returncode == 0 and not (tmp_path / "r.csv.partial").exists()
    assert not (tmp_path / "r.csv.error.txt").exists()


def test_a_file_ftv_did_not_write_is_not_replaced(tmp_path, faulty_fmu):
    """``--out`` over a file of the user's (no ftv sidecar naming it, or a sidecar of
    something else) is refused before the run (exit 2), the file as it was; an earlier
    complete result of ftv is replaced (previous test)."""
    d = _system(tmp_path, faulty_fmu, mode=0)
    mine = tmp_path / "mine.csv"
    mine.write_text("my own data\n")
    p = ftv("simulate", d, "--stop-time", "0.1", "--out", mine)
    assert p.returncode == 2 and "is not an earlier result of ftv" in p.stderr, p.stderr
    assert "mine.csv.meta.json" in p.stderr and mine.read_text() == "my own data\n"
    assert not (tmp_path / "mine.csv.partial").exists()
    (tmp_path / "mine.csv.meta.json").write_text('{"producer": "ftv 0.1.0", "data_file": "x.csv"}')
    p = ftv("simulate", d, "--stop-time", "0.1", "--out", mine)  # a sidecar, of another file
    assert p.returncode == 2 and mine.read_text() == "my own data\n", p.stderr
    from ftv.master.results import ResultWriter
    from ftv.outputs import OutputError

    with pytest.raises(OutputError, match="not an earlier result"):  # the Python API too
        ResultWriter(mine, [("time", "s")], meta={})
    assert mine.read_text() == "my own data\n"


# ======================================================================== §2 signals
def _wait_for_rows(proc, partial, lines: int) -> None:
    """Until the running command has flushed ``lines`` lines to ``partial`` (it must still
    run, and do so within 120 s)."""
    t0 = time.monotonic()
    while not (partial.is_file() and partial.read_text().count("\n") >= lines):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < 120, "no rows flushed"
        time.sleep(0.05)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test_signals_keep_rows_remove_the_work_folder_and_exit_128_plus_signal(
    tmp_path, faulty_fmu, sig
):
    """Mode 3: the FMU spins in Python code in the step from t = 0.5 s. The 51 rows before
    are fewer than the 200 of the row-count flush, so rows on disk while the step hangs
    show the once-a-second flush."""
    d = _system(tmp_path, faulty_fmu, mode=3, t_fail=0.495)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "r.csv"
    partial = tmp_path / "r.csv.partial"
    proc = subprocess.Popen(
        [sys.executable, "-m", "ftv.cli", "simulate", d, "--stop-time", "1", "--out", out],
        env=_env(tmp),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        t0 = time.monotonic()
        _wait_for_rows(proc, partial, 52)
        seen = time.monotonic()
        time.sleep(0.3)
        assert list(tmp.glob("ftv_master_*")), "the work folder exists while it runs"
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert seen - t0 < 120
    assert proc.returncode == 128 + sig, err
    assert f"interrupted ({signal.Signals(sig).name})" in err, err
    assert "ftv: error" not in err  # not reported as the component failing
    assert f"kept in {partial}" in err, err  # says where the rows are
    assert not list(tmp.glob("ftv_master_*"))  # the unpacked FMUs are gone
    rows = list(csv.reader(partial.open()))
    assert [float(r[0]) for r in rows[1:]] == pytest.approx([k * 0.01 for k in range(51)])
    assert not out.exists()


@pytest.mark.parametrize("mode", [4, 6])
def test_an_fmu_that_cannot_be_interrupted_exits_124_like_any_hang(tmp_path, faulty_fmu, mode):
    """Mode 4 sleeps in native code, mode 6 swallows the interruption: the step is given
    up, the command ends through its normal error path (one error line, the rows kept,
    the work folder removed) with the hang status - not through an emergency exit."""
    d = _system(tmp_path, faulty_fmu, mode=mode, t_fail=0.05)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "r.csv"
    p = ftv("simulate", d, "--stop-time", "0.2", "--step-timeout", "0.3 s", "--out", out,
            env=_env(tmp), timeout=120)  # fmt: skip
    assert p.returncode == 124, p.stderr
    err = [x for x in p.stderr.splitlines() if x.startswith("ftv: error:")]
    assert len(err) == 1 and "did not return from fmi2DoStep at t = 0.05 s" in err[0], p.stderr
    assert "did not free it" in err[0] and "Traceback" not in p.stderr
    rows = list(csv.reader((tmp_path / "r.csv.partial").open()))
    assert [float(r[0]) for r in rows[1:]] == pytest.approx([k * 0.01 for k in range(6)])
    assert not out.exists() and not list(tmp.glob("ftv_master_*"))


def test_a_signal_during_a_guarded_native_hang_ends_the_run_as_interrupted(tmp_path, faulty_fmu):
    """SIGTERM while a step under --step-timeout sleeps in native code (a long timeout, so
    the signal comes first): the master tries to stop the call, gives it up and the
    command exits 143 as for any SIGTERM, the rows kept."""
    d = _system(tmp_path, faulty_fmu, mode=4, t_fail=0.05)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    partial = tmp_path / "r.csv.partial"
    proc = subprocess.Popen(
        [sys.executable, "-m", "ftv.cli", "simulate", d, "--stop-time", "1",
         "--step-timeout", "60 s", "--out", tmp_path / "r.csv"],
        env=_env(tmp), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        _wait_for_rows(proc, partial, 6)
        time.sleep(0.3)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "interrupted (SIGTERM)" in err, err
    assert not list(tmp.glob("ftv_master_*"))
    rows = list(csv.reader(partial.open()))
    assert [float(r[0]) for r in rows[1:]] == pytest.approx([k * 0.01 for k in range(6)])


def test_stale_work_folders_of_dead_processes_are_removed(tmp_path):
    from ftv import runctl

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    live = os.getppid()
    mine = tmp_path / f"ftv_master_{dead.pid}_{runctl.owner_tag()}_abc"
    (mine / "fmu_000").mkdir(parents=True)
    (mine / "fmu_000" / "x.so").write_bytes(b"x" * 1000)
    alive = tmp_path / f"ftv_master_{live}_def"
    alive.mkdir()
    other = tmp_path / "ftv_master_xyz"  # no pid in the name (older ftv): left alone
    other.mkdir()
    removed = runctl.remove_stale_workdirs(tmp_path)
    assert removed == [mine] and not mine.exists() and alive.exists() and other.exists()


def test_exit_codes_are_documented():
    from ftv import runctl

    p = ftv("--help")
    assert p.returncode == 0
    text = " ".join(p.stdout.split())
    for code, word in ((0, "done"), (1, "failed"), (2, "usage"), (3, "trim infeasible"),
                       (124, "hang"), (130, "interrupted")):  # fmt: skip
        assert f"{code} {word}" in text.replace(";", ""), (code, text)
    readme = (ROOT / "README.md").read_text()
    for code in (0, 1, 2, 3, 124, 130):
        assert f"| {code} |" in readme
    assert runctl.EXIT_HANG == 124 and runctl.EXIT_INTERRUPTED == 130


def test_step_timeout_on_the_command_line(tmp_path, faulty_fmu):
    d = _system(tmp_path, faulty_fmu, mode=3, t_fail=0.05)
    t0 = time.monotonic()
    p = ftv("simulate", d, "--stop-time", "0.2", "--step-timeout", "1s", "--out",
            tmp_path / "r.csv")  # fmt: skip
    assert p.returncode == 124, p.stderr
    assert "src" in p.stderr and time.monotonic() - t0 < 120
    for sub in (["trim", "cruise"], ["study", "run", "x.toml", "--out", "o"]):
        h = ftv(*sub, "--help")
        assert "--step-timeout" in h.stdout, sub


# ======================================================================== §3 quantities
def test_unit_table_agrees_with_pint():
    """Every unit of the FMI table converts as pint converts it (so the fast table and
    pint give one answer), and every header unit parses with pint."""
    from ftv.units import UNITS, header_unit, pint_registry

    ureg = pint_registry()
    for u, (si, factor, offset) in UNITS.items():
        pu, psi = ("dimensionless" if x == "1" else header_unit(x) for x in (u, si))
        for x in (0.0, 1.0, 37.5):
            want = ureg.Quantity(x, pu).to(psi).magnitude
            assert x * factor + offset == pytest.approx(want, rel=1e-12, abs=1e-12), u
        ureg.Unit(header_unit(u))  # parses
    assert header_unit("m/s2") == "m/s**2" and header_unit("-") == "1"


def test_user_quantities_in_field_units():
    from ftv.units import UnitError, parse_quantity

    # hand conversions: 1 kn = 1852/3600 m/s, 1 ft = 0.3048 m, 1 lbf = 4.4482216152605 N
    assert parse_quantity("150 kn", "m/s") == pytest.approx(150 * 1852 / 3600)
    assert parse_quantity("1200 ft/min", "m/s") == pytest.approx(1200 * 0.3048 / 60)
    assert parse_quantity("100 mph", "m/s") == pytest.approx(100 * 1609.344 / 3600)
    assert parse_quantity("3000 ft", "m") == pytest.approx(914.4)
    assert parse_quantity("30 lbf", "N") == pytest.approx(30 * 4.4482216152605)
    assert parse_quantity("10 ms", "s") == pytest.approx(0.01)
    assert parse_quantity("2deg/s", "rad/s") == pytest.approx(0.0349065850398866)
    for bad in ("30", 30, "0.5"):
        with pytest.raises(UnitError, match=r"30deg or 0\.52rad"):
            parse_quantity(bad, "rad", bare_angles=False)
    with pytest.raises(UnitError, match="deg/s"):
        parse_quantity("2", "rad/s", bare_angles=False)
    with pytest.raises(UnitError, match="lbf is a unit of N, not of m/s"):
        parse_quantity("30 lbf", "m/s")
    # a length given for a speed: the refusal says what it is and shows speeds
    with pytest.raises(UnitError, match=r"'80 furlongs': furlongs is a unit of m, not of m/s: "
                       r"write e\.g\. '288 km/h', '150 kn' or '80 m/s'"):  # fmt: skip
        parse_quantity("80 furlongs", "m/s")
    with pytest.raises(UnitError, match="unknown unit"):
        parse_quantity("3 blorbs", "m")
    with pytest.raises(UnitError, match="not finite"):
        parse_quantity("1e999 m", "m")


@pytest.mark.parametrize(
    "args, words",
    [
        (["trim", "turn", "--speed", "216 km/h", "--bank", "30"], "30deg or 0.52rad"),
        (["trim", "turn", "--bank", "1e308deg"], "outside the plausible range (-90, 90) deg"),
        (["trim", "turn", "--bank", "90deg"], "(-90, 90) deg"),
        (["trim", "cruise", "--speed", "-5 m/s"], "--speed -5 m/s: outside"),
        (["trim", "cruise", "--speed", "0 km/h"], "(0, 1000] m/s"),
        (["trim", "transition", "--gamma", "100deg"], "[-90, 90] deg"),
        (["trim", "cruise", "--altitude", "30 km"], "[-500, 20000] m"),
        (["trim", "cruise", "--speed", "288 lbf"], "lbf is a unit of N, not of m/s"),
        (["trim", "pullup", "--pitch-rate", "2"], "2deg/s"),
        (["trim", "pullup", "--throttle", "1.5"], "[0, 1]"),
        (["simulate", "--step", "-1"], "communication step must be positive"),
        (["simulate", "--stop-time", "soon"], "cannot read 'soon'"),
    ],
)
def test_implausible_quantities_are_usage_errors_before_loading(tmp_path, args, words):
    p = ftv(*args, "--ssp", tmp_path / "no-such.ssp")  # loading it would fail with exit 1
    assert p.returncode == 2, (args, p.stderr)
    assert words in p.stderr and "Traceback" not in p.stderr, (args, p.stderr)


def test_step_must_divide_the_run_and_rows_are_bounded(tmp_path, faulty_fmu):
    d = _system(tmp_path, faulty_fmu)  # the SSD's stopTime is 0.2 s
    out = tmp_path / "r.csv"
    for args, words in (
        (["--stop-time", "1", "--step", "0.3"], "does not divide the run from 0 s to 1 s"),
        (["--stop-time", "1", "--step", "5"], "does not divide"),
        (["--step", "1e-6", "--max-rows", "1000"], "200001 rows, more than --max-rows 1000"),
    ):
        p = ftv("simulate", d, *args, "--out", out)
        assert p.returncode == 2 and words in p.stderr, (args, p.stderr)
        assert not out.exists()
    p = ftv("simulate", d, "--stop-time", "0.15 s", "--step", "50 ms", "--json", "--out", out)
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)
    assert summary["steps"] == 3
    # every final value carries its unit, the one of its CSV column's header
    header = next(csv.reader(out.open()))
    assert set(summary["units"]) == set(summary["final"])
    assert {f"{k} [{u}]" for k, u in summary["units"].items()} <= set(header), header
    assert [r[0] for r in csv.reader(out.open())][1:] == [
        "0.0",
        "0.05",
        "0.1",
        "0.15",  # k h in the times' decimals (3 x 0.05 in floating point: 0.15000000000000002)
    ]


def test_the_api_refuses_a_step_that_does_not_divide(tmp_path, faulty_fmu):
    code = (
        "import sys\nfrom ftv.master.errors import MasterError\n"
        "from ftv.master.system import CoSimSystem\n"
        f"s = CoSimSystem({str(_system(tmp_path, faulty_fmu))!r})\n"
        "try:\n    s.simulate(1.0, 0.3, progress=False)\n"
        "except MasterError as e:\n    print(e); sys.exit(0)\n"
        "sys.exit(1)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env=_env(), timeout=120)  # fmt: skip
    assert p.returncode == 0 and "does not divide" in p.stdout and "4 steps" in p.stdout


# ======================================================================== §4 grammar
def test_bare_ftv_is_a_usage_error():
    p = ftv()
    assert p.returncode == 2 and p.stderr.startswith("usage: ftv")


def test_every_option_has_help_and_debug_goes_anywhere():
    from ftv.cli import build_parser

    parser = build_parser()
    seen = []

    def walk(p, path):
        for a in p._actions:
            if a.__class__.__name__ == "_SubParsersAction":
                for name, sp in a.choices.items():
                    walk(sp, path + [name])
            elif a.dest != "help":
                assert a.help, (path, a.option_strings or a.dest)
                seen.append((tuple(path), a.dest))

    walk(parser, [])
    for sub in (["simulate"], ["trim"], ["paper"], ["study", "run"], ["study", "swap"]):
        assert (tuple(sub), "debug") in seen, sub
    for sub in (["simulate"], ["trim"], ["paper"], ["study", "swap"]):
        assert (tuple(sub), "ssp") in seen, sub  # one name for the system everywhere
    assert parser.parse_args(["trim", "cruise", "--debug"]).debug is True
    assert parser.parse_args(["--debug", "trim", "cruise"]).debug is True
    assert parser.parse_args(["simulate", "x.ssp"]).ssp_pos == "x.ssp"
    assert parser.parse_args(["simulate", "--ssp", "x.ssp"]).ssp == "x.ssp"


def test_building_the_command_line_loads_no_heavy_module():
    """Every subcommand's parser is built (``ftv --help``, ``ftv trim ...``) without loading
    the physics core, the FMU builder, the study spec, the master or scipy/pint/pandas/
    matplotlib/dask: each command imports what it runs (issue 14: startup time, memory)."""
    code = "import sys; from ftv.cli import build_parser; build_parser(); print(*sys.modules)"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env=_env(), timeout=120)  # fmt: skip
    assert p.returncode == 0, p.stderr
    loaded = set(p.stdout.split())
    assert "ftv.trim.phases" in loaded  # what the trim's choices come from (the test sees)
    heavy = {"ftv.core.slots", "ftv.core.fmi.slave", "ftv.fmi.build", "ftv.study.spec",
             "ftv.study.load", "ftv.master.system", "scipy", "pint",
             "pandas", "matplotlib", "dask"}  # fmt: skip
    assert not heavy & loaded, sorted(heavy & loaded)


def test_check_component_help_names_every_slot():
    from ftv.builder.conformance import SLOTS_HELP
    from ftv.core.slots import CONTRACTS

    assert SLOTS_HELP.split(", ") == list(CONTRACTS)


def test_unknown_variant_lists_default(tmp_path, faulty_fmu):
    d = _system(tmp_path, faulty_fmu)
    p = ftv("simulate", d, "--variant", "nope", "--out", tmp_path / "r.csv")
    assert p.returncode == 2, p.stderr
    assert "['default']" in p.stderr and "SystemStructure" not in p.stderr


# ======================================================================== §5 progress
def test_progress_plain_lines_when_not_a_terminal():
    from ftv.progress import Progress

    buf = io.StringIO()
    p = Progress(10, "study", "points", stream=buf, plain_every=0.2,
                 counts=("feasible", "infeasible", "error"))  # fmt: skip
    p.set_stage("loading the system")
    time.sleep(0.5)  # nothing done yet: still a line that shows the loading
    p.add(3, feasible=2, infeasible=1)
    p.add(1, error=1)
    time.sleep(0.5)
    p.close()
    lines = buf.getvalue().splitlines()
    assert "\r" not in buf.getvalue() and len(lines) >= 3
    assert "loading the system" in lines[0] and "0/10" in lines[0]
    assert "4/10 points" in lines[-1] and "feasible 2, infeasible 1, error 1" in lines[-1]


def test_fmu_messages_lose_escapes_and_are_cut():
    from ftv.messages import MAX_MESSAGE, archive_paths, clean_fmu_text

    text = "\x1b[31mred\x1b[0m \x1b]0;evil title\x07ok\r\n\x08next " + "x" * 2000
    out = clean_fmu_text(text)
    assert out.startswith("red ok next x") and "\x1b" not in out and "\r" not in out
    assert len(out) < MAX_MESSAGE + 60 and "more characters in the log" in out
    msg = "/tmp/x/ftv_master_123_ab9_z/ssp/SystemStructure.ssd:5: <ssd:Connector> bad"
    assert (
        archive_paths(msg, "ssp/CTAT.ssp") == "CTAT.ssp:SystemStructure.ssd:5: <ssd:Connector> bad"
    )


def test_errors_inside_an_archive_name_the_archive_member(tmp_path, faulty_fmu):
    from ftv.ssp.archive import pack_ssp

    d = _system(tmp_path, faulty_fmu)
    ssd = d / "SystemStructure.ssd"
    ssd.write_text(ssd.read_text().replace('kind="input"', 'kind="sideways"', 1))
    arc = pack_ssp(d, tmp_path / "Bad.ssp") or tmp_path / "Bad.ssp"
    p = ftv("simulate", arc, "--out", tmp_path / "r.csv")
    assert p.returncode != 0
    assert "Bad.ssp:SystemStructure.ssd:" in p.stderr and "ftv_master_" not in p.stderr, p.stderr


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (("simulate", "{tmp}/nosuch.ssp", "--out", "{tmp}/x.csv"), "nosuch.ssp not found"),
        (("trim", "cruise", "--ssp", "{tmp}/nosuch/CTAT.ssp"), "CTAT.ssp not found"),
        (("fly", "{tmp}/nosuch.toml", "--out", "{tmp}/m"), "nosuch.toml does not exist"),
    ],
    ids=["simulate-ssp", "trim-ssp", "fly-mission"],
)
def test_a_missing_input_file_is_a_usage_error(tmp_path, args, names):
    """README exit codes: 2 = an input is wrong, nothing ran (a missing file is one)."""
    p = ftv(*(a.format(tmp=tmp_path) for a in args))
    assert p.returncode == 2, p.stderr
    assert names in p.stderr
    assert not (tmp_path / "x.csv").exists() and not (tmp_path / "m").exists()


def test_an_unquoted_quantity_gets_a_hint_to_quote_it():
    p = ftv("trim", "cruise", "--speed", "-5", "m/s")
    assert p.returncode == 2
    assert "unrecognized arguments: m/s (a quantity with its unit is one argument: quote it" in (
        p.stderr
    ), p.stderr
    p = ftv("trim", "cruise", "--step-timeout", "-1s")  # taken for an option by argparse
    assert p.returncode == 2 and "goes after '='" in p.stderr, p.stderr
    p = ftv("trim", "cruise", "--variant", "")  # it read as the default variant
    assert p.returncode == 2 and "an empty variant name" in p.stderr, p.stderr
    p = ftv("trim", "cruise", "--bogus")  # not a unit: argparse's message alone
    assert p.returncode == 2 and p.stderr.rstrip().endswith("unrecognized arguments: --bogus")


def test_a_trim_whose_calls_overrun_the_step_timeout_exits_124_not_infeasible():
    """A timed-out evaluation is no verdict on the trim point: the run stops as a hang
    (it was reported "NOT TRIMMABLE", exit 3), and a timeout shorter than the master's
    hand-over to its worker still fires (it ran to the end, exit 0)."""
    p = ftv("trim", "cruise", "--speed", "288 km/h", "--step-timeout", "1e-9 s")
    assert p.returncode == 124, (p.stdout, p.stderr)
    assert "within the step timeout of 1e-09 s" in p.stderr and "TRIMMABLE" not in p.stdout


def test_a_condition_outside_a_components_declared_range_is_refused_before_the_trim():
    """``--speed 288`` is 288 m/s (SI), beyond the 195 m/s the engine FMU declares for its
    input V: refused as a usage error (exit 2) before any trim, naming the component, the
    input and its range, with how to write km/h; an altitude beyond the engine's 3000 m
    likewise; with its unit the same speed trims."""
    p = ftv("trim", "cruise", "--speed", "288")
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert "--speed 288: 288 m/s is outside [0, 195] m/s" in p.stderr
    assert "'engine' (TwinEngine.fmu) declares for its input V" in p.stderr
    assert "write --speed '288 km/h'" in p.stderr and "TRIMMABLE" not in p.stdout
    p = ftv("trim", "cruise", "--altitude", "30000 ft")
    assert p.returncode == 2 and "9144 m is outside [-500, 3000] m" in p.stderr, p.stderr
    assert "km/h" not in p.stderr
    p = ftv("trim", "cruise", "--speed", "288 km/h")
    assert p.returncode == 0 and "outside" not in p.stderr, p.stderr


def test_an_fmus_range_refusal_in_a_trim_is_not_repeated_and_names_the_value(ssp_default):
    """Where a component refuses a trial point (a Python API trim at 200 m/s: no CLI
    check; Mach 0.59, inside the airframe's data, beyond the engine's 195 m/s), the trim
    is not trimmable, its limiting names the value to 10 digits (200, not the airframe's
    199.99999999999997) and the master's line does not repeat the FMU's own prefix."""
    from ftv.master.system import CoSimSystem
    from ftv.trim import api

    with CoSimSystem(ssp_default) as s:
        rep = api.report(api.trim_phase(s, "cruise", V=200.0))
    assert not rep["feasible"] and rep["limiting"] == "engine.V = 200", rep["limiting"]
    assert rep["message"].count("instance 'engine'") == 0, rep["message"]
    assert "is outside its range [0.0, 195.0] m/s" in rep["message"]


def test_an_unknown_trim_variable_is_a_usage_error(ssp_default, capsys):
    """A --free or --residuals name the trim does not know: exit 2 (the command line is
    wrong), the names to choose from as words, not a Python list."""
    from ftv import cli

    for flag, other, words in (
        (
            "--free",
            ("--residuals", "du"),
            "free variable 'nosuch' is unknown; choose from V, alpha",
        ),
        ("--residuals", ("--free", "alpha"), "residual 'nosuch' is unknown; choose from "),
    ):
        rc = cli.main(["trim", "custom", "--ssp", str(ssp_default), flag, "nosuch", *other])
        err = capsys.readouterr().err
        assert rc == 2 and words in err and "[" not in err.split("unknown")[1], err
