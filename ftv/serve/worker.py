"""One system loaded once, many ``ftv trim`` requests: each run through ``ftv trim``'s own
parser and command (:func:`ftv.cli.cmd_trim`) on the loaded system, its output and exit
code captured as the ``ftv trim`` process would have printed and ended with.

A request starts as a fresh process would: no warm start (the trim depends on the request
alone, not on the requests before it); after a request that did not end with a report
(exit code other than 0 or 3), the FMUs are reset (fmi2Reset, parameter sets applied
again), so that a component's error does not outlive the request that caused it.
"""

from __future__ import annotations

import contextlib
import io
import sys

from .. import cli, runctl
from ..messages import archive_paths

#: options of ``ftv trim`` that belong to the server's system (given to ``ftv serve``)
SYSTEM_OPTIONS = {
    "ssp": "--ssp",
    "variant": "--variant",
    "set": "--set",
    "swap": "--swap",
    "step_timeout": "--step-timeout",
}
#: options a request may not give: a file the server would write (``--log-file``), a
#: traceback past the server's handler (``--debug``), a server of a server
PROCESS_OPTIONS = {"log_file": "--log-file", "debug": "--debug", "server": "--server"}


class TrimWorker:
    """The system of ``ftv serve``'s options ``args`` (``--ssp``, ``--variant``, ``--set``,
    ``--swap``, ``--step-timeout``, as ``ftv trim`` takes them), loaded once; ``answer``
    runs one request. A context manager: leaving it closes the system (FMUs terminated
    and freed, work folder removed)."""

    def __init__(self, args):
        from ..trim.session import session_for

        self.args = args
        self.parser = cli.build_parser()  # the parser of every ftv command, made once
        self.system = cli.open_system(args)
        self.session = session_for(self.system)
        self.ssp = cli.ssp_path(args, build=False)

    def warm_up(self) -> None:
        """A first trim, its answer dropped (a cruise at ``ftv trim``'s default speed): the
        first evaluations' one-time costs (the FMUs' first initialization, tables made on
        first use) are paid here, not by the first request (0.28 s against 0.09 s)."""
        self.answer(["cruise", "--json"])

    def close(self) -> None:
        self.system.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def answer(self, argv: list[str]) -> tuple[int, str, str]:
        """``ftv trim ARGV`` on the loaded system: (exit code, stdout, stderr)."""
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = self._run(argv)
        if code not in (runctl.EXIT_OK, runctl.EXIT_INFEASIBLE):
            self.session.reset()
        return code, out.getvalue(), err.getvalue()

    def _run(self, argv: list[str]) -> int:
        try:
            args = self.parser.parse_args(["trim", *argv])
        except SystemExit as exc:  # a usage error (printed), or --help (printed, 0)
            return exc.code if isinstance(exc.code, int) else runctl.EXIT_USAGE
        given = [opt for dest, opt in {**SYSTEM_OPTIONS, **PROCESS_OPTIONS}.items()
                 if getattr(args, dest, None) not in (None, False)]  # fmt: skip
        if given:
            why = (
                "the server's system is given to 'ftv serve' (start a server with it)"
                if given[0] in SYSTEM_OPTIONS.values()
                else "a request to a server may not give it"
            )
            print(f"ftv: error: {given[0]}: {why}; the server serves {self.ssp} "
                  f"(variant {self.system.variant or 'default'})", file=sys.stderr)  # fmt: skip
            return runctl.EXIT_USAGE
        for dest in SYSTEM_OPTIONS:
            setattr(args, dest, getattr(self.args, dest, None))
        self.session.clear_warm_starts()
        try:
            return cli.cmd_trim(args, system=self.system)
        except (ValueError, RuntimeError, OSError) as exc:  # as ftv.cli.main reports them
            if runctl.received():  # the signal surfaced as an FMU's error: stopping
                raise runctl.Interrupted(runctl.received()) from None
            print(f"ftv: error: {archive_paths(str(exc), self.ssp)}", file=sys.stderr)
            return cli.exit_code(exc)
