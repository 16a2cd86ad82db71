"""The ``ftv`` command line: simulate, trim, paper (the main job), study.

Adding a subcommand: write a module with ``register(subparsers)`` that adds its parser
(``subparsers.add_parser(...)``, the options of :func:`system_options` and friends if it
loads a system) and sets ``parser.set_defaults(handler=fn)``, ``fn(args) -> exit code``;
then name the module in :data:`SUBCOMMANDS`. ``--debug`` and ``--log-file`` are added to
every subcommand; errors, signals and exit codes are handled here for all of them.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import re
import sys
from pathlib import Path

from . import __version__
from .builder.default_system import default_ssp
from .master.libc import answer_libc_lookup
from .outputs import DEFAULT_MAX_ROWS  # simulate and fly alike, typed once there
from .ssp.system import CLOSED_LOOP, SYSTEM, VARIANTS

#: modules whose ``register(subparsers)`` adds a subcommand (after the built-in ones)
SUBCOMMANDS: list[str] = [
    "ftv.study.cli",
    "ftv.builder.make",  # build, build-component (issue 17)
    "ftv.builder.conformance",  # check-component (issue 17)
    "ftv.mission.cli",  # fly, autopilot design (issue 16)
    "ftv.inference.cli",  # calibrate (issue 28)
    "ftv.serve.cli",  # serve: the resident trim worker (issue 30)
]

EPILOG = """\
quantities: a number and a unit, e.g. "288 km/h", 150kn, "1200 ft/min", 30deg, 2deg/s,
  "10 ms" (any unit pint reads); a bare number is SI, except angles and angular rates,
  which need their unit (30deg or 0.52rad).
exit codes: 0 done; 1 failed (a component, a file or a computation; the message says
  which); 2 usage (the command line or an input is wrong; nothing ran); 3 trim
  infeasible; 124 hang (an FMU exceeded --step-timeout); 130 interrupted (Ctrl-C;
  SIGTERM 143, SIGHUP 129: rows so far kept in NAME.partial, work folder removed).
outputs: written beside the target and renamed over it when complete; a device, FIFO,
  folder, or a link to one, or one of the run's inputs, is refused before anything runs.
"""


class UsageError(ValueError):
    """The command line is wrong (exit 2); the message says how to write it."""


# --------------------------------------------------------------------------- options
def _pairs(items: list[str] | None, flag: str) -> dict[str, str]:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise UsageError(f"{flag} {item!r}: write it as NAME=VALUE")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def ssp_option(p: argparse.ArgumentParser, positional: bool = False) -> None:
    """``--ssp`` (and, for ``simulate``, the same as an optional positional argument)."""
    if positional:
        p.add_argument(
            "ssp_pos", nargs="?", default=None, metavar="SSP", help="same as --ssp (positional)"
        )
    p.add_argument(
        "--ssp",
        default=None,
        help="the .ssp archive or an unpacked SSP folder (default: $FTV_SSP, else the "
        "repository's ssp/CTAT.ssp)",
    )


def _variant_name(text: str) -> str:
    """A --variant value: an empty one is refused (it read as the default variant)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(
            "an empty variant name; leave --variant out for the default variant"
        )
    return text


def system_options(p: argparse.ArgumentParser, positional: bool = False) -> None:
    """The options of every subcommand that loads a system: --ssp, --variant, --set,
    --swap, --step-timeout."""
    ssp_option(p, positional)
    p.add_argument(
        "--variant",
        default=None,
        type=_variant_name,
        help="SSP variant (default: default); each is listed below with what it assumes",
    )
    _list_variants(p)
    p.add_argument(
        "--set",
        action="append",
        metavar="COMP.PARAM=VALUE",
        help="override a parameter (value in its unit, or with a unit: 'airframe.m=50 kg')",
    )
    p.add_argument(
        "--swap",
        action="append",
        metavar="COMP=FILE.fmu",
        help="replace a component's FMU (connectors must match)",
    )
    p.add_argument(
        "--step-timeout",
        default=None,
        metavar="TIME",
        help="wall-clock limit of one communication step, e.g. 2s (exit 124 on a hang)",
    )


def _list_variants(p: argparse.ArgumentParser) -> None:
    """The --help of a command with --variant ends with the variants, one line each, from
    the system catalog (``SystemCatalog.variant_line``); the description is wrapped here,
    since the list keeps its lines (RawDescriptionHelpFormatter)."""
    import textwrap

    names = [*VARIANTS, *CLOSED_LOOP.open_loop]
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.description = textwrap.fill(p.description or "", 79)
    p.epilog = "variants (--variant NAME; what each assumes):\n" + "\n".join(
        f"  {n}: {SYSTEM.variant_line(n)}" for n in names
    )


def _note(msg: str) -> None:
    print(f"ftv: {msg}", file=sys.stderr, flush=True)


def ssp_path(args, build: bool = True) -> Path:
    """The run's SSP; with none given the default system (built on first use unless
    ``build`` is false: then only its path, e.g. to refuse it as an output)."""
    pos = getattr(args, "ssp_pos", None)
    if pos is not None and args.ssp is not None and Path(pos) != Path(args.ssp):
        raise UsageError(f"two SSPs given ({pos} and --ssp {args.ssp}); give one")
    return Path(pos or args.ssp or default_ssp(build=build, log=_note))


def inputs_of(args) -> list[Path]:
    """The files a run reads (refused as outputs)."""
    out = [ssp_path(args, build=False)] if hasattr(args, "ssp") else []
    out += [Path(v) for v in _pairs(getattr(args, "swap", None), "--swap").values()]
    return out


def quantity(text, si: str, option: str, *, low=None, high=None, open_low=False,
             open_high=False, unit_shown: str | None = None) -> float:  # fmt: skip
    """A quantity option in SI; bare angles refused; outside [low, high] refused."""
    from .units import UnitError, from_si, parse_quantity

    try:
        v = parse_quantity(text, si, bare_angles=False)
    except UnitError as exc:
        raise UsageError(f"{option}: {exc}") from None
    shown = unit_shown or si
    lo_bad = low is not None and (v <= low if open_low else v < low)
    hi_bad = high is not None and (v >= high if open_high else v > high)
    if lo_bad or hi_bad:
        lo = "-inf" if low is None else f"{from_si(low, shown):g}"
        hi = "inf" if high is None else f"{from_si(high, shown):g}"
        br = ("(" if open_low or low is None else "[") + f"{lo}, {hi}"
        br += ")" if open_high or high is None else "]"
        raise UsageError(
            f"{option} {text}: outside the plausible range {br} {shown} "
            f"(got {from_si(v, shown):.6g} {shown})"
        )
    return v


def step_timeout(args) -> float | None:
    raw = getattr(args, "step_timeout", None)
    if raw is None:
        return None
    return quantity(raw, "s", "--step-timeout", low=0.0, open_low=True, high=1e7)


def check_out(path, args, folder: bool = False) -> Path:
    from .outputs import OutputError, check_output

    try:
        return check_output(path, inputs=inputs_of(args), folder=folder)
    except OutputError as exc:
        raise UsageError(str(exc)) from None


def _open_system(args, **kw):
    from .master.system import CoSimSystem

    if args.swap:
        from .builder.conformance import check_swaps

        check_swaps(_pairs(args.swap, "--swap"))  # a swapped-in FMU must fit its slot
    with _long_lived():  # the FMUs' code and tables: loaded once, kept to the end
        return CoSimSystem(
            ssp_path(args),
            args.variant,
            parameters=_pairs(args.set, "--set"),
            swaps=_pairs(args.swap, "--swap"),
            step_timeout=step_timeout(args),
            **kw,
        )


open_system = _open_system  # public: ftv.serve loads its system as ftv trim does


# --------------------------------------------------------------------------- simulate
#: subcommand defined here -> (one-line help, description)
_TEXTS = {
    "simulate": (
        "co-simulate an SSP system and record every connector (CSV)",
        "Co-simulate an SSP system from its start time; every output at every communication "
        "point goes to --out (CSV, header 'name [unit]') with a provenance sidecar "
        "OUT.meta.json.",
    ),
    "trim": (
        "trim the composed system in a flight phase",
        "Trim the composed FMU system in a flight phase of the seed. Exit 3 when the phase "
        "cannot be trimmed (the limiting variable is named).",
    ),
    "paper": (
        "the main job: reproduce the seed's study and write the report",
        "Trim the paper's phases on the packed system and write report.md, its tables (CSV) "
        "and figures (PNG and SVG) into --out.",
    ),
}


def _subcommand(sub, name: str, handler):
    """The parser of subcommand ``name`` (texts from ``_TEXTS``), running ``handler(args)``."""
    summary, description = _TEXTS[name]
    p = sub.add_parser(name, help=summary, description=description)
    p.set_defaults(handler=handler)
    return p


def register_simulate(sub) -> None:
    s = _subcommand(sub, "simulate", cmd_simulate)
    system_options(s, positional=True)
    s.add_argument(
        "--stop-time",
        default=None,
        metavar="TIME",
        help="end time, e.g. 15 or '15 s' (default: the SSD's stopTime, else 15 s)",
    )
    s.add_argument(
        "--step", default="0.01", metavar="TIME", help="communication step, e.g. 0.01 or '10 ms'"
    )
    s.add_argument(
        "--max-rows",
        type=int,
        default=DEFAULT_MAX_ROWS,
        metavar="N",
        help=f"refuse a run of more result rows than N (default {DEFAULT_MAX_ROWS})",
    )
    s.add_argument("--out", default="results.csv", help="CSV result file (default results.csv)")
    s.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    s.add_argument(
        "--retrim",
        action="store_true",
        help="trim a cruise at the start point's speed and altitude first, then fly from it",
    )
    from .master.options import add_run_options

    add_run_options(s)


def cmd_simulate(args) -> int:
    if args.max_rows < 1:
        raise UsageError(f"--max-rows {args.max_rows}: give a positive number of rows")
    step = quantity(args.step, "s", "--step")
    if not step > 0:
        raise UsageError(f"--step {args.step}: the communication step must be positive")
    stop = None
    if args.stop_time is not None:
        stop = quantity(args.stop_time, "s", "--stop-time")
    check_out(args.out, args)
    from .master.results import ResultWriter
    from .outputs import OutputError, check_outputs

    try:  # the sidecars too; a file at --out only if it is an earlier result
        check_outputs(ResultWriter.files(args.out)[1:], inputs=inputs_of(args), what="sidecar")
        ResultWriter.check_replaceable(args.out)
    except OutputError as exc:
        raise UsageError(str(exc)) from None
    from .master.errors import MasterError
    from .master.options import run_options

    try:
        run_opts = run_options(args, step)
    except MasterError as exc:
        raise UsageError(str(exc)) from None
    with _open_system(args) as system:
        start = system.structure.start_time or 0.0
        if stop is None:
            stop = system.structure.stop_time or 15.0
        if not stop > start:
            raise UsageError(f"--stop-time {stop:g} s must be after the start time {start:g} s")
        _check_rows(args, start, stop, step, run_opts)
        from .trim.flight import fly  # warns when a --swap moves the trim (issue 12)

        if args.retrim:
            _refuse_closed_loop_trim(getattr(args, "variant", None), "--retrim")

        res = fly(
            system,
            stop,
            step,
            args.out,
            not args.json,
            swapped=bool(args.swap),
            retrim=args.retrim,
            warn=lambda m: print(f"ftv: warning: {m}", file=sys.stderr),
            **run_opts,
        )
        units = dict(system.output_names())
    _say_simulated(args, res, stop, units)
    return 0


def _check_rows(args, start: float, stop: float, step: float, run_opts: dict) -> None:
    """The step divides the run (unless controlled) and the rows fit in --max-rows."""
    n = (stop - start) / step
    k = round(n)
    grid = run_opts.get("output_grid")
    if grid is not None:  # rows on the grid; else, with --tolerance, counted as it goes
        from .master.errors import MasterError
        from .master.recorder import count_steps
        from .master.stepping import GRID_NAMES

        try:
            k = count_steps(start, stop, grid, GRID_NAMES)
        except MasterError as exc:
            raise UsageError(str(exc)) from None
    elif "tolerance" in run_opts:
        k = 0
    elif k < 1 or abs(k * step - (stop - start)) > 1e-9 * max(1.0, abs(stop)):
        from .master.errors import step_hint  # round steps that divide, nearest first

        raise UsageError(
            f"--step {step:g} s does not divide the run from {start:g} s to {stop:g} s "
            f"({n:.6g} steps); give a step that does, {step_hint(start, stop, step)}"
        )
    if k + 1 > args.max_rows:
        raise UsageError(
            f"the run from {start:g} s to {stop:g} s in steps of {step:g} s writes "
            f"{k + 1} rows, more than --max-rows {args.max_rows}; give a larger --step, "
            "a shorter --stop-time, or raise --max-rows"
        )


def _say_simulated(args, res: dict, stop: float, units: dict) -> None:
    """simulate's warnings (stderr) and summary (stdout: JSON, or two lines)."""
    from .master.stepping import SUMMARY_KEYS, warnings
    from .units import header_unit

    for line in warnings(res):
        print(f"ftv: warning: {line}", file=sys.stderr)
    keys = ("final", "steps", "wall_s", "csv", "meta", *SUMMARY_KEYS)
    summary = {k: res[k] for k in keys if k in res}
    # the unit of each final value, written as the CSV's headers write it (one syntax
    # pint parses: "N*m", "m/s**2"; "1" for a dimensionless one)
    summary["units"] = {k: header_unit(units.get(k)) for k in summary.get("final", {})}
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(
            f"{res['steps']} steps to t = {stop:g} s in {res['wall_s']:.3f} s wall "
            f"(real-time factor {stop / max(res['wall_s'], 1e-9):.3g}); results: {res['csv']}"
        )
        if res.get("max_error_estimate") is not None:
            rejected = f", {res['steps_rejected']} rejected" if res.get("step_control") else ""
            print(
                f"largest estimated local coupling error {res['max_error_estimate']:.3g} "
                f"(|error| / max(|value|, 1 unit)){rejected}"
            )


# --------------------------------------------------------------------------- trim
def register_trim(sub) -> None:
    from .trim.phases import PHASES  # the phase registry

    t = _subcommand(sub, "trim", cmd_trim)
    t.add_argument("phase", choices=[*PHASES, "custom"], help="the flight phase")
    system_options(t)
    t.add_argument(
        "--speed", default="288 km/h", help="airspeed > 0, e.g. '288 km/h', 150kn (SI: m/s)"
    )
    t.add_argument(
        "--gamma",
        default="0deg",
        help="flight-path angle in [-90, 90] deg, e.g. 20deg (transition)",
    )
    t.add_argument("--bank", default="30deg", help="bank angle in (-90, 90) deg, e.g. 30deg (turn)")
    t.add_argument("--pitch-rate", default="2deg/s", help="pull-up pitch rate, e.g. 2deg/s")
    t.add_argument(
        "--throttle", default=None, help="pull-up throttle in [0, 1] (default: the cruise trim's)"
    )
    t.add_argument(
        "--altitude",
        default="0 m",
        help="altitude in the ISA range [-500, 20000] m, e.g. '500 m', '3000 ft'",
    )
    t.add_argument("--free", default=None, help="custom: comma list of free variables")
    t.add_argument("--residuals", default=None, help="custom: comma list of residuals")
    t.add_argument(
        "--fix",
        action="append",
        metavar="NAME=VALUE",
        help="custom: fixed condition or control with its unit (alpha=2deg, throttle_L=0.8)",
    )
    t.add_argument(
        "--minimize",
        default=None,
        metavar="OBJECTIVE",
        help="secondary-air: the trim with the least secondary air (the redundant controls "
        "optimised, every slot on/off combination tried; ftv/trim/min_air.py)",
    )
    t.add_argument("--json", action="store_true", help="print JSON on stdout")
    t.add_argument(
        "--server",
        default=None,
        metavar="PATH",
        help="trim on the system of the 'ftv serve --socket PATH' listening there (same "
        "output and exit code; the system's options are the server's)",
    )


def _refuse_closed_loop_trim(variant: str | None, what: str) -> None:
    """A trim sets the Controls' commands; a closed-loop variant has the Autopilot there."""
    open_loop = CLOSED_LOOP.open_loop.get(variant or "")
    if open_loop is not None:
        raise UsageError(
            f"{what}: variant {variant!r} flies the {CLOSED_LOOP.model} in place of the "
            f"{CLOSED_LOOP.replaces}, whose commands a trim sets: trim its open-loop variant "
            f"(--variant {open_loop}); the closed-loop variant starts from that trim"
        )  # (it failed as exit 1: "the system has no variable 'controls.throttle_L_cmd'")


def cmd_trim(args, system=None) -> int:
    """``ftv trim``; ``system``: an open system to trim on (ftv.serve), not closed here."""
    from .trim import api

    _refuse_closed_loop_trim(args.variant, "ftv trim")
    from .trim.phases import CONDITIONS
    from .units import UnitError, parse_quantity

    def condition(name: str, option: str) -> float:  # units and ranges: the phase registry
        c = CONDITIONS[name]
        text = getattr(args, option[2:].replace("-", "_"))
        return quantity(text, c.unit, option, low=c.low, high=c.high, open_low=c.open_low,
                        open_high=c.open_high, unit_shown=c.unit_shown)  # fmt: skip

    kw = dict(V=condition("speed", "--speed"), h=condition("altitude", "--altitude"))
    gamma = condition("gamma", "--gamma")
    bank = condition("bank", "--bank")
    rate = condition("pitch_rate", "--pitch-rate")
    throttle = None
    if args.throttle is not None:
        throttle = condition("throttle", "--throttle")
    fixed = {}
    if args.phase == "custom":
        if not args.free or not args.residuals:
            raise UsageError("trim custom needs --free and --residuals")
        for k, v in _pairs(args.fix, "--fix").items():
            try:
                fixed[k] = parse_quantity(v)
            except UnitError as exc:
                raise UsageError(f"--fix {k}={v}: {exc}") from None
    if args.minimize:  # refused before the system loads: a phase with nothing redundant
        from .trim.min_air import MinAirError, check_objective

        try:
            check_objective(args.minimize, args.phase)
        except MinAirError as exc:
            raise UsageError(f"--minimize {exc}") from None  # "--minimize fuel: unknown ..."
    if not args.json and system is None:
        print(f"ftv: loading the system ({ssp_path(args)}) and trimming ...", file=sys.stderr)
    with _open_system(args) if system is None else contextlib.nullcontext(system) as system:
        from .trim.conditions import CONDITION_OUTPUTS, check_declared_ranges

        texts = {cond: getattr(args, opt[2:]) for cond, opt, _ in CONDITION_OUTPUTS}
        check_declared_ranges(system, texts, kw)
        if args.minimize:
            m = api.trim_min_air(system, args.phase, kw.pop("V"), args.minimize, gamma=gamma,
                                 bank=bank, **kw)  # fmt: skip
        elif args.phase == "custom":
            res = api.trim_custom(
                system, kw["V"], kw["h"], args.free.split(","), args.residuals.split(","), fixed
            )
        else:
            res = api.trim_phase(
                system, args.phase, gamma=gamma, bank=bank, pitch_rate=rate, throttle=throttle,
                **kw,
            )  # fmt: skip
        variant = api.variant_of(system)  # what it assumes: air supply, thrust turned
    rep = api.report_min_air(m, variant) if args.minimize else api.report(res, variant)
    if args.json:
        print(json.dumps(rep, indent=1))
    else:
        print(api.format_report(rep))
    return 0 if rep["feasible"] else 3


# --------------------------------------------------------------------------- paper
def register_paper(sub) -> None:
    p = _subcommand(sub, "paper", cmd_paper)
    p.add_argument("--out", default="report", help="output folder (default report)")
    ssp_option(p)
    p.add_argument("--quick", action="store_true", help="fewer points (for tests)")


def cmd_paper(args) -> int:
    from .paper import run_paper

    out = check_out(args.out, args, folder=True)
    run_paper(out, ssp_path(args), quick=args.quick)
    return 0


# --------------------------------------------------------------------------- the parser
class _Parser(argparse.ArgumentParser):
    def error(self, message):  # usage errors: exit 2 with the usage line
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}{_usage_hint(message)}\n")


def _usage_hint(message: str) -> str:
    """What argparse's message leaves out: a unit left over as an argument (``--speed -5
    m/s`` unquoted): quote it; a value starting with ``-`` taken for an option: use ``=``."""
    head = "unrecognized arguments: "
    if message.startswith(head) and any(
        re.fullmatch(r"[A-Za-z][\w/*.^-]*", tok) for tok in message[len(head) :].split()
    ):
        return " (a quantity with its unit is one argument: quote it, e.g. --speed '288 km/h')"
    if message.endswith("expected one argument"):
        return " (a value that starts with '-' goes after '=', e.g. --speed=-5m/s)"
    return ""


def _common(p: argparse.ArgumentParser, top: bool = False) -> None:
    d = {} if top else {"default": argparse.SUPPRESS}
    p.add_argument("--debug", action="store_true", help="show tracebacks on errors", **d)
    p.add_argument(
        "--log-file",
        metavar="FILE",
        help="write the full log (every FMU message, untruncated) to FILE",
        **({"default": None} if top else d),
    )


def _add_common_everywhere(parser: argparse.ArgumentParser) -> None:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sp in set(action.choices.values()):
                if "--debug" not in sp._option_string_actions:
                    _common(sp)
                _add_common_everywhere(sp)


def command_of(argv: list[str]) -> str | None:
    """The built-in subcommand (:data:`_TEXTS`) or the one of :data:`_ALONE` ``argv`` runs,
    else None (the word after ``--debug``/``--log-file FILE``; None for ``--help``, another
    subcommand, ...)."""
    k = 0
    while k < len(argv) and (argv[k] == "--debug" or argv[k].startswith("--log-file")):
        k += 2 if argv[k] == "--log-file" else 1
    return argv[k] if k < len(argv) and (argv[k] in _TEXTS or argv[k] in _ALONE) else None


_REGISTER = {"simulate": register_simulate, "trim": register_trim, "paper": register_paper}
#: a subcommand of :data:`SUBCOMMANDS` whose module registers it alone (``ftv study``: the
#: other subcommands' parsers and modules, ~130 M instructions of a study process)
_ALONE = {"study": "ftv.study.cli"}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand, or of built-in ``command`` only (:func:`command_of`;
    the same parser of it; ``ftv trim``: 78 M instructions less, the others' imports)."""
    import importlib

    parser = _Parser(
        prog="ftv",
        description="Co-flow FTV trim and secondary-air sizing for the CTAT (FMI 2.0 / SSP 1.0)",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"ftv {__version__}")
    _common(parser, top=True)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    if command in _REGISTER or command in _ALONE:
        if command in _REGISTER:
            _REGISTER[command](sub)
        else:
            importlib.import_module(_ALONE[command]).register(sub)
        _add_common_everywhere(parser)
        return parser
    register_simulate(sub)
    register_trim(sub)
    for name in SUBCOMMANDS:
        importlib.import_module(name).register(sub)
    register_paper(sub)
    _add_common_everywhere(parser)
    return parser


# --------------------------------------------------------------------------- running
#: True in the ``ftv`` process (:func:`entry`), False when :func:`main` is called from Python
_PROCESS = False


@contextlib.contextmanager
def _long_lived():
    """In the ``ftv`` process: what is made inside (imported modules, a loaded system's FMU
    code and tables) lives until the process ends, so no cycle collection runs while it is
    made, and it is then moved out of the collector's walks (``gc.freeze``); later
    collections, and the interpreter's final ones at exit, scan only what the command made
    since. ``ftv trim cruise``: ~0.3-0.5 s of CPU less, most of it at exit (measured)."""
    if not _PROCESS:
        yield
        return
    import gc

    gc.disable()
    try:
        yield
    finally:
        gc.freeze()
        gc.enable()


def _usage_types():
    from .master.errors import InputFileError
    from .mission.spec import MissionError
    from .outputs import OutputError
    from .study.errors import StudySpecError
    from .study.store import StudyStoreError
    from .trim.conditions import ConditionRangeError
    from .trim.solver import TrimSpecError
    from .units import UnitError

    return (UsageError, UnitError, OutputError, StudySpecError, StudyStoreError, InputFileError,
            MissionError, ConditionRangeError, TrimSpecError)  # fmt: skip


def _exit_code(exc: BaseException) -> int:
    from . import runctl
    from .master.errors import StepTimeoutError

    if isinstance(exc, StepTimeoutError):
        return runctl.EXIT_HANG
    if isinstance(exc, _usage_types()):
        return runctl.EXIT_USAGE
    msg = str(exc)
    # the master names the option at fault: a wrong value on the command line
    if msg.startswith(("--", "variant ")) and "returned fmi2" not in msg:
        return runctl.EXIT_USAGE
    return runctl.EXIT_FAILED


exit_code = _exit_code  # public: ftv.serve answers a request's error as this process would


def _log_to(path: str | None) -> None:
    if not path:
        return
    import logging

    from .outputs import check_output

    check_output(path, what="--log-file")
    h = logging.FileHandler(path, encoding="utf-8")
    h.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s %(message)s"))
    h.setLevel(logging.DEBUG)
    lg = logging.getLogger("ftv")  # ftv.master's records reach it too (once each: the
    lg.addHandler(h)  # handler on both loggers wrote every master line twice)
    lg.setLevel(logging.DEBUG)
    logging.getLogger("ftv.master").setLevel(logging.DEBUG)


def main(argv: list[str] | None = None) -> int:
    from . import runctl

    with _long_lived():  # the modules the parser imports
        parser = build_parser(command_of(sys.argv[1:] if argv is None else argv))
    args = parser.parse_args(argv)
    if getattr(args, "server", None) is not None:  # ftv trim ... --server PATH
        from .client import forward

        return forward(sys.argv[1:] if argv is None else list(argv))
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_usage(sys.stderr)
        print(
            "ftv: error: give a command (simulate, trim, paper, study, ...); "
            "'ftv --help' lists them",
            file=sys.stderr,
        )
        return runctl.EXIT_USAGE
    runctl.install()
    runctl.remove_stale_workdirs()
    answer_libc_lookup()  # before fmpy is imported: no `ldconfig -p` fork
    ssp = getattr(args, "ssp", None) or getattr(args, "ssp_pos", None)
    try:
        _log_to(getattr(args, "log_file", None))
        code = handler(args)
    except KeyboardInterrupt as exc:
        sig = getattr(exc, "signum", None) or runctl.received() or 2
        kept = getattr(exc, "results", None)
        upto = getattr(exc, "results_upto", None)
        more = f"; results up to {upto} kept in {kept}" if kept else ""
        print(f"ftv: interrupted ({_signame(sig)}){more}", file=sys.stderr)
        return runctl.exit_status(sig)
    except (ValueError, RuntimeError, OSError) as exc:
        if runctl.received():  # the signal surfaced as an FMU's error
            sig = runctl.received()
            kept = getattr(exc, "results", None)
            more = f"; results so far kept in {kept}" if kept else ""
            print(f"ftv: interrupted ({_signame(sig)}){more}", file=sys.stderr)
            return runctl.exit_status(sig)
        if getattr(args, "debug", False):
            raise
        from .messages import archive_paths

        print(f"ftv: error: {archive_paths(str(exc), ssp or default_ssp(build=False))}",
              file=sys.stderr)  # fmt: skip
        return _exit_code(exc)
    finally:
        sys.stdout.flush()
    if runctl.received():
        sig = runctl.received()
        print(f"ftv: interrupted ({_signame(sig)})", file=sys.stderr)
        return runctl.exit_status(sig)
    return code


def _signame(sig: int) -> str:
    import signal

    try:
        return signal.Signals(sig).name
    except ValueError:
        return f"signal {sig}"


#: the built-in commands whose linear algebra is a few small matrices (the trim's Jacobian)
_ONE_BLAS_THREAD = ("simulate", "trim")


def _one_blas_thread(argv: list[str]) -> None:
    """``ftv trim`` and ``ftv simulate``: OpenBLAS with one thread unless the user set
    ``OPENBLAS_NUM_THREADS`` (before numpy is imported): its pool of threads, started at
    numpy's import, only spins in these commands (~21 M instructions, measured)."""
    if command_of(argv) in _ONE_BLAS_THREAD and "numpy" not in sys.modules:
        import os

        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def entry() -> None:
    """Console-script entry: run and exit with the command's status."""
    global _PROCESS
    _PROCESS = True
    _one_blas_thread(sys.argv[1:])
    from . import runctl

    try:
        code = main()
    except KeyboardInterrupt as exc:  # a signal outside main's own handling (its start)
        sig = getattr(exc, "signum", None) or runctl.received() or 2
        print(f"ftv: interrupted ({runctl.signal_name(sig)})", file=sys.stderr)
        code = runctl.exit_status(sig)
    runctl.ending()  # a late copy of the signal must not kill the exiting process
    import gc

    gc.freeze()  # the interpreter still finalizes (atexit, modules), without walking these
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    entry()
