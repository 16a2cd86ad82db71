"""The ``ftv`` console script: the signal handlers first, then the command line.

Importing :mod:`ftv.cli` takes 0.1-0.3 s (more on a loaded machine): a Ctrl-C in that time
used to print a ``KeyboardInterrupt`` traceback from inside an import and end the process
with status -2. This module imports only :mod:`ftv.runctl` (the standard library) before it
installs the handlers, so a signal at any moment of a start ends the command with the
README's status (130, 143, 129) and one line, like a signal during the run.
"""

from __future__ import annotations

import sys


def entry() -> None:
    """Console-script entry (``ftv = "ftv.launch:entry"``): :func:`ftv.cli.entry`, with
    the handlers installed before it is imported."""
    from . import runctl

    try:
        runctl.install()
        from . import client  # the standard library only

        if client.wants_server(sys.argv[1:]):  # ftv trim ... --server PATH: nothing heavy
            code = client.forward(sys.argv[1:])
            runctl.ending()
            sys.exit(code)
        from . import cli
    except KeyboardInterrupt as exc:  # a signal while the command line was imported
        sig = getattr(exc, "signum", None) or runctl.received() or 2
        print(f"ftv: interrupted ({runctl.signal_name(sig)})", file=sys.stderr)
        runctl.ending()
        sys.exit(runctl.exit_status(sig))
    cli.entry()


if __name__ == "__main__":
    entry()
