"""Benchmark: every target of the speed issue (issue 30), before and after, in one run.

    python bench/bench_targets.py [--only rtf,study,trim,engines,rhs,load,serve]
                                  [--tree DIR ...] [--repeat 3] [--no-count]

Each figure is printed twice, as instructions (valgrind callgrind: the same count from one
run to the next to ~0.2 %, whatever else the machine does) and as wall or CPU time (medians
of ``--repeat`` runs, interleaved, with ``/proc/loadavg`` before -> after), each as a ratio
against its reference measured in the same run, the issue's target beside it. A row reads
``FIGURE UNIT ref REFERENCE UNIT (what) ratio FIGURE/REFERENCE x target ...``.

``--tree DIR`` measures another checkout (e.g. the base commit) in the same run, its rows
under the ones of this checkout: each tree runs its own code (``PYTHONPATH=DIR``, checked)
and its own ``ssp/CTAT.ssp``, with this interpreter. The references are measured once, with
this checkout's code, except the other engines' (they fly each tree's own archive), so the
ratios of two trees compare as their figures do.

Sections (``--only``; run one or a few at a time: each takes minutes under callgrind, the
longest, ``study`` and ``engines``, about 10 min a tree on 2 quiet cores, and several
times that on a loaded machine; the duration and load average close each section):

``rtf``  co-simulation real-time factor of ``ftv simulate ssp/CTAT.ssp --stop-time 15 --step
    0.01 --out F.csv --json`` (15 s / the ``wall_s`` it prints; every output recorded), from
    the shipped trimmed cruise and disturbed (``--set airframe.q_0=0.0349``, a pitch-rate
    kick), each with and without ``--no-error-estimate``; instructions per simulated second
    (the process flying ``--count-stop-time`` less the same process flying one step, over
    the difference in simulated time). Reference: the monolithic Python model of the same
    physics (engine bleed), trimmed in cruise and integrated with RK4 at the same 10 ms.
    Target RTF >= 50 (cruise), >= 35 (disturbed).
``study``  trims/s per worker over a whole ``ftv study run --workers 0`` (one worker,
    in-process) of bench/targets_cruise.toml (400 cruise points, a fresh process and an
    empty --out: system load, points and overhead counted) and bench/targets_turn.toml
    (400 turn points, 180-340 km/h x 0-45 deg: inside the envelope, see the spec) beside it:
    points / process wall; instructions per trim (the whole process / points, and inside
    the points: less the process of a 1-point study). A study that computes fewer points
    than it has, or any error point, is refused. Reference: JSBSim trimming c172x
    (``do_trim(1)``, bench_instructions' workload): trims/s = N / (wall of the process of
    N trims less that of 0), instructions the same difference / N. Target >= 300 trims/s
    (cruise).
``trim``  the whole process ``ftv trim cruise --speed "288 km/h" --json`` against JSBSim's
    process loading c172x and trimming once (bench_instructions' "jsb command"), wall and
    instructions. Target <= 2.0x in instructions.
``engines``  the whole ``ftv simulate`` process (15 s at 10 ms from the tree's archive, every
    output recorded) against the faster of Ecos (``ecospy``) and libcosim (``libcosimpy``)
    flying the same archive and recording nothing (tests/ssp_fixtures/run_ecos.py,
    run_libcosim.py), whole processes, wall and instructions; ``ftv simulate`` as a user
    runs it and with ``--no-error-estimate`` (the other engines estimate nothing). A run
    that does not reach 15 s is refused. ``--engines-count-stop-time`` shortens the
    counted flights (all three alike). Target <= 0.8x (wall).
``rhs``  one call of the monolithic right-hand side, engine bleed (a new state each call,
    as bench_speed's ``rhs``), us per call (best of timeit's 5 repeats of ``--rhs-calls``)
    and instructions per call (the process making 5 x ``--rhs-count-calls`` calls less the
    same process making the repeats without a call). Reference: the plain-float 6-DOF
    ``rigid_body.derivatives``. Target <= 30 us.
``load``  the first system load in a process (``CoSimSystem(ssp/CTAT.ssp)`` after the
    imports), CPU seconds and instructions (the process that loads less the one that
    only imports). Reference: JSBSim loading c172x the same way. Target <= 0.15 s CPU.
``serve``  bench/bench_serve.py (``ftv trim ... --server PATH`` client against JSBSim's
    process), run as it is (``--repeat``, and ``--no-callgrind`` when not counting, if it
    takes them), when this checkout has it; it measures this checkout only.

Needs valgrind (``apt-get install valgrind``; ``--no-count``: times only) and the ``bench``
extra (jsbsim, ecospy, libcosimpy). Nothing is asserted (bench/ convention); a run that
fails or prints no figure stops the benchmark, naming the command.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

from bench_instructions import TRIM_COMMAND, WORKLOAD  # noqa: E402
from bench_instructions import count as count_workload  # noqa: E402

SECTIONS = ("rtf", "study", "trim", "engines", "rhs", "load", "serve")
TARGETS = {
    "rtf cruise": ">= 50",
    "rtf disturbed": ">= 35",
    "study cruise": ">= 300/s",
    "trim": "<= 2.0x (instructions)",
    "engines": "<= 0.8x (wall)",
    "rhs": "<= 30 us",
    "load": "<= 0.15 s CPU",
}
STOP_S, STEP_S = 15.0, 0.01
KICK = ("--set", "airframe.q_0=0.0349")  # the disturbed flight: a pitch-rate kick
FIXTURES = ROOT / "tests" / "ssp_fixtures"
#: the engines section's ftv processes: as a user runs it, and without the error estimate
#: (the other engines estimate nothing)
ENGINE_FTV = ((), ("--no-error-estimate",))

#: one measured piece of work in a process of its own: ``MODE N [SSP]``, N = 0: the same
#: process without the work (what callgrind's difference leaves is the work's count).
#: Prints one JSON line: the work's wall (s) and CPU (s) as timed inside the process.
CHILD = textwrap.dedent(
    """
    import itertools, json, sys, time, timeit
    mode, n = sys.argv[1], int(sys.argv[2])
    out = {}
    X = [80.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0037, 0.0, 0.0, 0.0, 10.0]
    def timed(fn, number):  # best of 5 repeats, s per call (n = 0: the repeats, no call)
        best = min(timeit.repeat(fn, number=number, repeat=5))
        if n:
            out["per_call_s"] = best / number
    if mode == "rhs":
        from ftv.core.models.ctat import CTATModel
        c = dict(throttle_L=0.867, throttle_R=0.867, ms_pitch_L=-0.1386,
                 ms_pitch_R=-0.1386, ms_yaw=0.0)
        f = CTATModel(bleed="engine").rhs(c)
        ys = ([80.0 + 1e-6 * k, *X[1:], 0.9, 0.9] for k in itertools.count())
        timed(lambda: f(0.0, next(ys)), n)  # a new state each call: nothing memoised
    elif mode == "rhs-ref":
        from ftv.core.models.ctat import CTATModel
        from ftv.core.models.rigid_body import derivatives
        mp = CTATModel(bleed="engine").airframe.mass
        timed(lambda: derivatives(X, (100.0, 0.0, -20.0), (0.0, 5.0, 0.0), mp, 9.80665), n)
    elif mode == "load":
        from ftv.master.system import CoSimSystem
        if n:
            w, c = time.perf_counter(), time.process_time()
            s = CoSimSystem(sys.argv[3])
            out["wall_s"], out["cpu_s"] = time.perf_counter() - w, time.process_time() - c
            s.close()
    elif mode == "jsb-load":
        import jsbsim
        if n:
            w, c = time.perf_counter(), time.process_time()
            fdm = jsbsim.FGFDMExec(None)
            fdm.set_debug_level(0)
            fdm.load_model("c172x")
            fdm.disable_output()
            out["wall_s"], out["cpu_s"] = time.perf_counter() - w, time.process_time() - c
    elif mode.startswith("mono"):  # the monolithic model, trimmed, RK4 at 10 ms for n steps
        from ftv.core.models.ctat import CTATModel
        from ftv.core.models.integrators import rk4_step
        from ftv.trim import phases
        from ftv.trim.reference import CTATPlant
        from ftv.trim.solver import TrimSolver
        m = CTATModel(bleed="engine")
        r = TrimSolver(CTATPlant(m)).solve(phases.cruise(80.0))
        if not r.feasible:
            raise SystemExit(f"the monolithic cruise trim failed: {r.message}")
        jet, u = m.jet, r.controls
        y = [*r.state, jet.N_cmd(u["throttle_L"]), jet.N_cmd(u["throttle_R"])]
        y[4] += 0.0349 if mode == "mono-kick" else 0.0  # q, rad/s (the issue's kick)
        f = m.rhs(u)
        w = time.perf_counter()
        for k in range(n):
            y = rk4_step(lambda z, k=k: f(0.01 * k, z), y, 0.01)
        out["wall_s"] = time.perf_counter() - w
    else:
        raise SystemExit(f"unknown mode {mode}")
    print(json.dumps(out))
    """
)


class Tree:
    """A checkout to measure: its code (``PYTHONPATH``) and its shipped archive."""

    def __init__(self, path: Path, label: str, ssp: Path | None = None):
        self.path, self.label = path, label
        self.ssp = path / "ssp" / "CTAT.ssp" if ssp is None else ssp
        self.env = {**os.environ, "PYTHONPATH": str(path), "PYTHONHASHSEED": "0"}

    def check(self) -> None:
        """Refuse a tree whose ``ftv`` is not the one imported, or that has no archive."""
        if not self.ssp.is_file():
            raise SystemExit(f"--tree {self.path}: no {self.ssp} (build it: build_fmus.py)")
        _, out = run([sys.executable, "-c", "import ftv; print(ftv.__file__)"], self)
        got = Path(out.strip()).resolve()
        if not got.is_relative_to(self.path):
            raise SystemExit(f"--tree {self.path}: this interpreter imports ftv from {got}")


def own_ssp() -> Path:
    """This checkout's archive: ``ssp/CTAT.ssp``, else the default system built into the
    user's cache (as ``ftv`` itself finds it: a fresh clone needs no build first)."""
    sys.path.insert(0, str(ROOT))
    from ftv.builder.default_system import default_ssp

    return default_ssp(env=False)


def loadavg() -> str:
    """The 1, 5 and 15 min load averages (what else the machine was doing meanwhile)."""
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def run(argv: list[str], tree: Tree, cwd: Path | None = None) -> tuple[float, str]:
    """Wall time (s) and standard output of one process run with ``tree``'s code (in
    ``cwd``, default the tree); a failed run stops the benchmark, naming the command."""
    t0 = time.perf_counter()
    p = subprocess.run(argv, cwd=cwd or tree.path, env=tree.env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"{_said(argv)} failed ({p.returncode}):\n{p.stderr[-2000:]}")
    return wall, p.stdout


def _said(argv: list[str]) -> str:
    """The command as an error names it (the CHILD script as ``-c CHILD``)."""
    return " ".join("CHILD" if a == CHILD else a for a in argv)


def callgrind(argv: list[str], tree: Tree, cwd: Path | None = None) -> int:
    """Instructions callgrind counts for the whole process ``argv`` (``tree``'s code)."""
    p = subprocess.run(
        ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", *argv],
        capture_output=True,
        text=True,
        cwd=cwd or tree.path,
        env=tree.env,
    )
    m = re.search(r"Collected : (\d+)", p.stderr)
    if p.returncode != 0 or m is None:
        raise SystemExit(f"valgrind {_said(argv)} failed:\n{p.stderr[-2000:]}")
    return int(m.group(1))


class Bench:
    """The run's options, its scratch folder and its counting pool."""

    def __init__(self, args, trees: list[Tree]):
        self.args, self.trees, self.here = args, trees, trees[0]
        self.scratch = Path(tempfile.mkdtemp(prefix="ftv-bench-targets-"))
        self.count_on = not args.no_count and shutil.which("valgrind") is not None
        self._n = 0

    def fresh(self, name: str) -> Path:
        """A new empty folder in the scratch folder (nothing of the user's overwritten)."""
        self._n += 1
        d = self.scratch / f"{self._n:03d}-{name}"
        d.mkdir()
        return d

    def counts(self, jobs: dict) -> dict:
        """{key: instructions} of ``jobs`` {key: (argv, tree, cwd)}, counted in parallel;
        {} when not counting."""
        if not self.count_on:
            return {}
        with ThreadPoolExecutor(max_workers=self.args.jobs) as pool:
            fut = {k: pool.submit(callgrind, *job) for k, job in jobs.items()}
            return {k: f.result() for k, f in fut.items()}

    def timed(self, cases: dict) -> tuple[dict, str]:
        """({key: median figure}, "load BEFORE -> AFTER") of ``cases`` {key: callable
        returning a figure}, each run once to warm up (bytecode, staged FMU code), then
        ``--repeat`` times, interleaved."""
        la0 = loadavg()
        for fn in cases.values():
            fn()
        got: dict = {k: [] for k in cases}
        for _ in range(self.args.repeat):
            for k, fn in cases.items():
                got[k].append(fn())
        return {k: statistics.median(v) for k, v in got.items()}, f"load {la0} -> {loadavg()}"


def row(
    what: str, figure: float, unit: str, ref: float, ref_what: str, target: str, note: str = ""
) -> None:
    """One printed figure: FIGURE UNIT ref REFERENCE UNIT (what) ratio x target."""
    print(
        f"  {what:44s} {figure:10.4g} {unit:9s} ref {ref:10.4g} {unit:9s} ({ref_what})"
        f"  ratio {figure / ref:8.4g}x  target {target}{'  ' + note if note else ''}"
    )


def child(b: Bench, tree: Tree, mode: str, n: int, *extra: str) -> dict:
    """The JSON a CHILD process prints (``tree``'s code)."""
    _, out = run(child_argv(mode, n, *extra), tree, b.fresh("child"))
    return json.loads(out.strip().splitlines()[-1])


def child_argv(mode: str, n: int, *extra: str) -> list[str]:
    return [sys.executable, "-c", CHILD, mode, str(n), *extra]


# ------------------------------------------------------------------------------ rtf
def simulate_argv(tree: Tree, out: Path, stop: float, *flags: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "ftv.cli",
        "simulate",
        str(tree.ssp),
        "--stop-time",
        repr(stop),
        "--step",
        repr(STEP_S),
        "--out",
        str(out),
        "--json",
        *flags,
    ]


RTF_CASES = {
    "cruise": (),
    "cruise --no-error-estimate": ("--no-error-estimate",),
    "disturbed": KICK,
    "disturbed --no-error-estimate": (*KICK, "--no-error-estimate"),
}


def section_rtf(b: Bench) -> None:
    def sim(tree: Tree, flags: tuple) -> float:
        out = b.fresh("simulate") / "F.csv"
        _, text = run(simulate_argv(tree, out, STOP_S, *flags), tree)
        return STOP_S / json.loads(text)["wall_s"]

    def mono(mode: str) -> float:
        return STOP_S / child(b, b.here, mode, round(STOP_S / STEP_S))["wall_s"]

    cases = {
        (t.label, k): (lambda t=t, f=f: sim(t, f)) for t in b.trees for k, f in RTF_CASES.items()
    }
    cases.update(
        {("ref", "mono"): lambda: mono("mono"), ("ref", "mono-kick"): lambda: mono("mono-kick")}
    )
    got, load = b.timed(cases)
    for t in b.trees:
        for k in RTF_CASES:
            ref_key = "mono-kick" if k.startswith("disturbed") else "mono"
            row(
                f"RTF {k} [{t.label}]",
                got[(t.label, k)],
                "",
                got[("ref", ref_key)],
                "monolithic RK4",
                TARGETS["rtf " + k.split()[0]],
                load,
            )
    _rtf_counts(b)


def _rtf_counts(b: Bench) -> None:
    if not b.count_on:
        return
    T = b.args.count_stop_time
    steps = round(T / STEP_S)
    jobs = {}
    for t in b.trees:
        for k, flags in RTF_CASES.items():
            jobs[(t.label, k)] = (simulate_argv(t, b.fresh("sim") / "F.csv", T, *flags), t, None)
        for est in ((), ("--no-error-estimate",)):  # one step: the process without the flight
            jobs[(t.label, "step", est)] = (
                simulate_argv(t, b.fresh("sim") / "F.csv", STEP_S, *est),
                t,
                None,
            )
    for mode in ("mono", "mono-kick"):
        jobs[("ref", mode, 1)] = (child_argv(mode, steps), b.here, b.fresh("child"))
    jobs[("ref", "mono", 0)] = (child_argv("mono", 1), b.here, b.fresh("child"))
    c = b.counts(jobs)
    sim_s = T - STEP_S
    for t in b.trees:
        for k in RTF_CASES:
            est = ("--no-error-estimate",) if "--no-error-estimate" in k else ()
            per_s = (c[(t.label, k)] - c[(t.label, "step", est)]) / sim_s
            mode = "mono-kick" if k.startswith("disturbed") else "mono"
            ref = (c[("ref", mode, 1)] - c[("ref", "mono", 0)]) / sim_s
            row(
                f"instructions per simulated s, {k} [{t.label}]",
                per_s / 1e6,
                "M",
                ref / 1e6,
                "monolithic RK4",
                "-",
                f"over {T:g} s",
            )


# ---------------------------------------------------------------------------- study
STUDY_SPECS = {
    "cruise": ROOT / "bench" / "targets_cruise.toml",
    "turn": ROOT / "bench" / "targets_turn.toml",
}


def study_spec(b: Bench, tree: Tree, which: str, one_point: bool = False) -> Path:
    """A copy of bench/targets_WHICH.toml flying ``tree``'s archive (``one_point``: at
    288 km/h only, the process of a baseline: load and overhead without the sweep)."""
    text = STUDY_SPECS[which].read_text(encoding="utf-8")
    line = f"ssp = {json.dumps(tree.ssp.as_posix())}"
    text, n = re.subn(r"(?m)^\[system\]$", lambda m: f"[system]\n{line}", text)
    if n != 1 or re.search(r"(?m)^ssp = ", text.replace(line, "")):
        raise SystemExit(f"{STUDY_SPECS[which]}: needs one [system] table without an ssp")
    if one_point:
        text, n = re.subn(r"(?m)^speed = \{.*\}$", 'speed = "288 km/h"', text)
        if n != 1:
            raise SystemExit(f"{STUDY_SPECS[which]}: no single 'speed = {{...}}' line")
    p = b.fresh(f"spec-{which}") / f"{which}.toml"
    p.write_text(text, encoding="utf-8")
    return p


def study_argv(spec: Path, out: Path) -> list[str]:
    return [
        sys.executable,
        "-m",
        "ftv.cli",
        "study",
        "run",
        str(spec),
        "--out",
        str(out),
        "--workers",
        "0",
        "--json",
        "--quiet",
    ]


def section_study(b: Bench) -> None:
    points: dict = {}

    def study(tree: Tree, which: str) -> float:
        spec = study_spec(b, tree, which)
        wall, text = run(study_argv(spec, b.fresh("study") / "out"), tree)
        s = json.loads(text)
        if s["computed"] != s["points"] or s["counts"].get("error", 0):
            raise SystemExit(f"{which} study [{tree.label}]: {s['counts']} of {s['points']}")
        points[which] = s["points"]
        return s["points"] / wall

    n_jsb = b.args.jsbsim_trims

    def jsbsim_wall(n: int) -> float:
        return run(
            [sys.executable, "-c", WORKLOAD, "jsb-trims", str(n), "-", str(ROOT)],
            b.here,
            b.fresh("jsbsim"),
        )[0]

    cases = {(t.label, w): (lambda t=t, w=w: study(t, w)) for t in b.trees for w in STUDY_SPECS}
    cases[("ref", n_jsb)] = lambda: jsbsim_wall(n_jsb)
    cases[("ref", 0)] = lambda: jsbsim_wall(0)
    got, load = b.timed(cases)
    jsb_rate = n_jsb / (got[("ref", n_jsb)] - got[("ref", 0)])
    for t in b.trees:
        for w in STUDY_SPECS:
            row(
                f"trims/s per worker, whole run, {w} {points[w]} [{t.label}]",
                got[(t.label, w)],
                "1/s",
                jsb_rate,
                "JSBSim c172x trims",
                TARGETS.get("study " + w, "-"),
                load,
            )
    if not b.count_on:
        return
    jobs = {
        (t.label, w): (study_argv(study_spec(b, t, w), b.fresh("study") / "out"), t, None)
        for t in b.trees
        for w in STUDY_SPECS
    }
    for t in b.trees:  # the process of a 1-point study: load and overhead without the points
        jobs[(t.label, 1)] = (
            study_argv(study_spec(b, t, "cruise", one_point=True), b.fresh("study") / "out"),
            t,
            None,
        )
    c = b.counts(jobs)
    jsb = (count_workload("jsb-trims", 12, "-") - count_workload("jsb-trims", 0, "-")) / 12
    for t in b.trees:
        for w in STUDY_SPECS:
            n = points[w]
            row(
                f"instructions per trim, whole run, {w} [{t.label}]",
                c[(t.label, w)] / n / 1e6,
                "M",
                jsb / 1e6,
                "JSBSim c172x trim",
                "-",
            )
            inside = (c[(t.label, w)] - c[(t.label, 1)]) / (n - 1)
            row(
                f"instructions per trim, inside the points, {w} [{t.label}]",
                inside / 1e6,
                "M",
                jsb / 1e6,
                "JSBSim c172x trim",
                "-",
            )


# ----------------------------------------------------------------------------- trim
def section_trim(b: Bench) -> None:
    def jsbsim_argv(n: int) -> list[str]:
        return [sys.executable, "-c", WORKLOAD, "jsb-trims", str(n), "-", str(ROOT)]

    cases = {t.label: (lambda t=t: run([sys.executable, *TRIM_COMMAND], t)[0]) for t in b.trees}
    cases["ref"] = lambda: run(jsbsim_argv(1), b.here, b.fresh("jsbsim"))[0]
    got, load = b.timed(cases)
    what = f"`ftv {' '.join(TRIM_COMMAND[2:])}` process"
    for t in b.trees:
        row(
            f"{what}, wall [{t.label}]",
            got[t.label],
            "s",
            got["ref"],
            "JSBSim load + trim process",
            "(beside) " + TARGETS["trim"],
            load,
        )
    jobs = {t.label: ([sys.executable, *TRIM_COMMAND], t, None) for t in b.trees}
    c = b.counts(jobs)
    if c:
        jsb = count_workload("jsb-trims", 1, "-")
        for t in b.trees:
            row(
                f"{what}, instructions [{t.label}]",
                c[t.label] / 1e9,
                "G",
                jsb / 1e9,
                "JSBSim load + trim process",
                TARGETS["trim"],
            )


# -------------------------------------------------------------------------- engines
def _parameter_set(tree: Tree) -> str:
    """The name of the default variant's parameter sets in ``tree`` (what Ecos applies)."""
    code = (
        "from ftv.ssp.system import VARIANTS; from ftv.ssp.write import "
        "parameter_set_name; print(parameter_set_name(VARIANTS['default']))"
    )
    return run([sys.executable, "-c", code], tree)[1].strip()


def engine_argvs(b: Bench, tree: Tree, stop: float) -> dict[str, list[str]]:
    """The three whole processes of the engines section, flying ``stop`` s at 10 ms."""
    steps = str(round(stop / STEP_S))
    return {
        **{
            _ftv_name(est): simulate_argv(tree, b.fresh("engines") / "F.csv", stop, *est)
            for est in ENGINE_FTV
        },
        "libcosim": [
            sys.executable,
            str(FIXTURES / "run_libcosim.py"),
            str(tree.ssp),
            steps,
            repr(STEP_S),
        ],
        "Ecos": [
            sys.executable,
            str(FIXTURES / "run_ecos.py"),
            str(tree.ssp),
            steps,
            repr(STEP_S),
            _parameter_set(tree),
            "airframe.V",
        ],
    }


def _ftv_name(est: tuple[str, ...]) -> str:
    return " ".join(("ftv simulate", *est))


def _engine_run(b: Bench, tree: Tree, name: str, argv: list[str]) -> float:
    """Wall (s) of one engine process; refused unless it flew the whole run."""
    wall, out = run(argv, tree, b.fresh("engine"))
    if name.startswith("ftv simulate"):  # its --json summary (indented)
        t_end = json.loads(out)["steps"] * STEP_S
    else:  # the fixtures' one JSON line, last
        t_end = json.loads(out.strip().splitlines()[-1]).get("time")
    if t_end is None or abs(t_end - STOP_S) > 1e-6:
        raise SystemExit(f"{name} [{tree.label}] stopped at {t_end} s, not {STOP_S:g} s")
    return wall


def section_engines(b: Bench) -> None:
    argvs = {t.label: engine_argvs(b, t, STOP_S) for t in b.trees}
    cases = {
        (t.label, k): (lambda t=t, k=k, a=a: _engine_run(b, t, k, a))
        for t in b.trees
        for k, a in argvs[t.label].items()
    }
    got, load = b.timed(cases)
    for t in b.trees:
        ref = min(("Ecos", "libcosim"), key=lambda k: got[(t.label, k)])
        for k in ("Ecos", "libcosim"):
            print(f"    {k} process [{t.label}] {got[(t.label, k)]:.4g} s wall")
        for est in ENGINE_FTV:
            k = _ftv_name(est)
            row(
                f"`{k}` process, wall [{t.label}]",
                got[(t.label, k)],
                "s",
                got[(t.label, ref)],
                f"{ref} process, the faster",
                TARGETS["engines"],
                load,
            )
    T = b.args.engines_count_stop_time
    jobs = {
        (t.label, k): (a, t, b.fresh("engine"))
        for t in b.trees
        for k, a in engine_argvs(b, t, T).items()
    }
    c = b.counts(jobs)
    for t in b.trees if c else ():
        ref = min(("Ecos", "libcosim"), key=lambda k: c[(t.label, k)])
        for est in ENGINE_FTV:
            k = _ftv_name(est)
            row(
                f"`{k}` process, instructions [{t.label}]",
                c[(t.label, k)] / 1e9,
                "G",
                c[(t.label, ref)] / 1e9,
                f"{ref} process, the fewer",
                "-",
                f"{T:g} s flown",
            )


# --------------------------------------------------------------------- rhs and load
def _child_pair(b: Bench, what: str, mode: tuple, ref: tuple, per: tuple, target: str) -> None:
    """Rows of a CHILD figure of each tree against a reference CHILD figure (this checkout's
    code): ``mode`` = (CHILD mode, N timed, output key, scale, unit), ``ref`` = (its
    CHILD mode, N timed, what), ``per`` = (N counted, divisor of the count difference
    N - 0, scale, unit)."""
    (m, n, key, scale, unit), (rm, rn, ref_what) = mode, ref

    def fig(tree: Tree, m: str, n: int) -> float:
        return scale * child(b, tree, m, n, str(tree.ssp))[key]

    cases = {t.label: (lambda t=t: fig(t, m, n)) for t in b.trees}
    cases["ref"] = lambda: fig(b.here, rm, rn)
    got, load = b.timed(cases)
    for t in b.trees:
        row(f"{what} [{t.label}]", got[t.label], unit, got["ref"], ref_what, target, load)
    nc, div, c_scale, c_unit = per
    jobs = {(t.label, m, k): (child_argv(m, k, str(t.ssp)), t, b.fresh("child"))
            for t in b.trees for k in (0, nc)}  # fmt: skip
    jobs.update({("ref", rm, k): (child_argv(rm, k, str(b.here.ssp)), b.here, b.fresh("child"))
                 for k in (0, nc)})  # fmt: skip
    c = b.counts(jobs)
    if not c:
        return
    r = c_scale * (c[("ref", rm, nc)] - c[("ref", rm, 0)]) / div
    for t in b.trees:
        f = c_scale * (c[(t.label, m, nc)] - c[(t.label, m, 0)]) / div
        row(f"{what}, instructions [{t.label}]", f, c_unit, r, ref_what, "-")


def section_rhs(b: Bench) -> None:
    n, m = b.args.rhs_calls, b.args.rhs_count_calls  # counted: timeit's 5 repeats of m calls
    what = "monolithic RHS, engine bleed, per call"
    _child_pair(b, what, ("rhs", n, "per_call_s", 1e6, "us"),
                ("rhs-ref", n, "plain-float 6-DOF RHS"),
                (m, 5 * m, 1e-3, "k"), TARGETS["rhs"])  # fmt: skip


def section_load(b: Bench) -> None:
    what = "first system load in a process (CPU s)"
    _child_pair(b, what, ("load", 1, "cpu_s", 1.0, "s"),
                ("jsb-load", 1, "JSBSim c172x load"),
                (1, 1, 1e-6, "M"), TARGETS["load"])  # fmt: skip


def section_serve(b: Bench) -> None:
    script = ROOT / "bench" / "bench_serve.py"
    if not script.is_file():
        print("  no bench/bench_serve.py in this checkout (no `ftv serve`): not measured")
        return
    argv = [sys.executable, str(script)]
    takes = run([*argv, "--help"], b.here)[1]
    argv += ["--repeat", str(b.args.repeat)] if "--repeat" in takes else []
    argv += ["--no-callgrind"] if not b.count_on and "--no-callgrind" in takes else []
    if len(b.trees) > 1:
        print("  (bench_serve.py measures this checkout only, not --tree)")
    print(f"  running {' '.join(argv[1:])} (load {loadavg()})", flush=True)
    p = subprocess.run(argv, cwd=ROOT, check=False)
    print(f"  (exit {p.returncode}; load {loadavg()})")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=",".join(SECTIONS), help=f"sections, of {SECTIONS}")
    ap.add_argument("--tree", action="append", default=[], help="another checkout to measure")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs of each case (medians)")
    ap.add_argument("--no-count", action="store_true", help="times only, no callgrind")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 2, help="callgrind runs at once")
    ap.add_argument(
        "--count-stop-time",
        type=float,
        default=3.0,
        help="rtf: simulated s of the counted flights (default 3)",
    )
    ap.add_argument(
        "--engines-count-stop-time",
        type=float,
        default=STOP_S,
        help="engines: simulated s of the counted whole processes (default 15)",
    )
    ap.add_argument(
        "--jsbsim-trims",
        type=int,
        default=100,
        help="study: JSBSim trims of the timed reference process (default 100)",
    )
    ap.add_argument("--rhs-calls", type=int, default=20000, help="rhs: calls per timed repeat")
    ap.add_argument(
        "--rhs-count-calls",
        type=int,
        default=400,
        help="rhs: calls per repeat of the counted processes (default 400)",
    )
    args = ap.parse_args(argv)
    only = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = sorted(set(only) - set(SECTIONS))
    if unknown or min(args.repeat, args.rhs_calls, args.rhs_count_calls) < 1:
        ap.error(f"--only {unknown} not of {SECTIONS}" if unknown else "give counts >= 1")
    trees = [Tree(ROOT, ROOT.name, ssp=own_ssp())]
    for d in args.tree:
        p = Path(d).resolve()
        trees.append(Tree(p, p.name if p.name not in [t.label for t in trees] else str(p)))
    for t in trees:
        t.check()
    b = Bench(args, trees)
    counting = "callgrind" if b.count_on else "no instruction counts (--no-count or no valgrind)"
    print(
        f"bench_targets: {', '.join(f'{t.label} = {t.path}' for t in trees)}; "
        f"{counting}; load {loadavg()}",
        flush=True,
    )
    try:
        for sec in only:
            t0 = time.perf_counter()
            print(f"[{sec}]", flush=True)
            globals()[f"section_{sec}"](b)
            print(f"  ({time.perf_counter() - t0:.0f} s, load {loadavg()})", flush=True)
    finally:
        shutil.rmtree(b.scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
