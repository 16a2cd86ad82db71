"""The command-line options of a master run's coupling-error estimate, step-size control,
output grid and loops (``ftv simulate``; :mod:`.stepping`, :mod:`.loops`), and the
keywords of :meth:`~.system.CoSimSystem.simulate` they give."""

from __future__ import annotations

import math

from ..units import UnitError, parse_quantity
from .errors import MasterError
from .stepping import LOOP_MODES, Control


def add_run_options(s) -> None:
    """``ftv simulate``'s options of the coupling-error estimate, step control and loops."""
    s.add_argument(
        "--tolerance",
        default=None,
        metavar="TOL",
        help="control the communication step: the estimated local coupling error of every "
        "step (the largest over the outputs of |error| / max(|value|, 1 unit of the output)) "
        "at most TOL per second of simulated time, TOL h / 1 s (e.g. 1e-3); --step is then "
        "the first step; a rejected step is retried from the saved FMU states. Every output "
        "counts (derivatives too)",
    )
    s.add_argument("--min-step", default=None, metavar="TIME",
                   help="with --tolerance: the smallest step (default 1e-6 s)")  # fmt: skip
    s.add_argument("--max-step", default=None, metavar="TIME",
                   help="with --tolerance: the largest step (default 10 --step)")  # fmt: skip
    s.add_argument(
        "--output-grid",
        default=None,
        metavar="TIME",
        help="write the rows on this fixed time grid (linear interpolation between the "
        "communication points) instead of at every communication point",
    )
    s.add_argument(
        "--loops",
        choices=LOOP_MODES,
        default="iterate",
        help="algebraic loops: iterate at each instant (fixed point, Newton fallback; the "
        "default) or lag (one pass with the previous instant's values)",
    )
    s.add_argument(
        "--no-error-estimate",
        action="store_true",
        help="skip the coupling-error estimate (it re-takes every step once: 3.2 times the "
        "instructions per step of the default system with every output written)",
    )


def _positive(value: float, raw: str, flag: str) -> float:
    """``value`` if positive and finite; else a MasterError echoing ``raw`` as typed."""
    if not (math.isfinite(value) and value > 0):
        raise MasterError(f"{flag} {raw}: give a positive, finite number")
    return value


def run_options(args, step: float) -> dict:
    """The keywords of :meth:`CoSimSystem.simulate` from the flags of
    :func:`add_run_options` (checked; MasterError naming the flag). ``args.retrim`` and
    ``args.max_rows``: ``ftv simulate``'s."""
    tol = None
    if args.tolerance is not None:
        try:
            tol = float(args.tolerance)
        except ValueError:
            raise MasterError(
                f"--tolerance {args.tolerance!r}: give a number such as 1e-3"
            ) from None
        _positive(tol, args.tolerance, "--tolerance")

    def time_of(raw, flag):
        if raw is None:
            return None
        try:
            value = parse_quantity(raw, "s", bare_angles=False)
        except UnitError as exc:
            raise MasterError(f"{flag}: {exc}") from None
        return _positive(value, raw, flag)

    opts = {
        "tolerance": tol,
        "min_step": time_of(args.min_step, "--min-step"),
        "max_step": time_of(args.max_step, "--max-step"),
        "loops": args.loops,
        "output_grid": time_of(args.output_grid, "--output-grid"),
        "estimate": not args.no_error_estimate,
    }
    Control.checked(step, **opts)
    if args.retrim and (tol is not None or args.loops != "iterate" or opts["output_grid"]):
        raise MasterError("--retrim flies the trim's check run: no --tolerance, --loops lag or "
                          "--output-grid with it")  # fmt: skip
    if args.retrim:
        return {}
    opts["max_rows"] = args.max_rows
    return {k: v for k, v in opts.items() if v is not None}
