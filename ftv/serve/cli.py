"""``ftv serve --socket PATH``: the resident trim worker's subcommand and its loop.

Wired into ``ftv/cli.py`` through its ``SUBCOMMANDS`` (``register(subparsers)``).

The server makes its socket first (a refused path fails at once, before the system
loads), then loads the system, then answers one connection at a time until a signal:
SIGTERM, SIGINT (Ctrl-C) or SIGHUP. A request in flight when it comes is refused (its
client gets exit 1 and a message saying the server stopped); then the socket is removed,
the system closed (every FMU terminated and freed, the work folder removed) and the
process ends with the README's status for the signal: 143, 130, 129. It ends with 2 if
the socket path is refused, 1 if the system fails to load.
"""

from __future__ import annotations

import contextlib
import os
import socket
import sys
import time

from ..client import encode, start_hint

SERVE_HELP = "answer 'ftv trim ... --server PATH' from one system loaded once (a Unix socket)"
SERVE_DESCRIPTION = (
    "Load one system (the --ssp, --variant, --set, --swap given here) and answer trims "
    "sent by 'ftv trim PHASE ... --server PATH' (or ftv.client.TrimClient) on the Unix "
    "socket PATH, one at a time, each with exactly what 'ftv trim PHASE ...' prints on "
    "this system. Only your own user may connect (socket mode 0600, peer user id checked). "
    "Runs until SIGTERM (exit 143), Ctrl-C (130) or SIGHUP (129): the socket is removed "
    "and the FMUs terminated first."
)


def register(subparsers) -> None:
    """Add ``serve`` to an argparse subparsers object."""
    from .. import cli

    p = subparsers.add_parser("serve", help=SERVE_HELP, description=SERVE_DESCRIPTION)
    p.add_argument(
        "--socket",
        required=True,
        metavar="PATH",
        help="the Unix socket to make (its folder: yours, or sticky like /tmp; made with "
        "mode 0700 if missing); a stale socket of a killed server there is replaced, "
        "anything else refused",
    )
    cli.system_options(p)
    p.add_argument(
        "--request-timeout",
        default="10 s",
        metavar="TIME",
        help="the longest a client may take to send its request (default 10 s); the answer "
        "is then sent within the same time",
    )
    p.set_defaults(handler=cmd_serve)


def cmd_serve(args) -> int:
    from .. import cli
    from . import listen
    from .worker import TrimWorker

    timeout = cli.quantity(args.request_timeout, "s", "--request-timeout", low=0.0,
                           open_low=True, high=3600.0)  # fmt: skip
    from ..ssp.system import CLOSED_LOOP

    open_loop = CLOSED_LOOP.open_loop.get(args.variant or "")
    if open_loop is not None:  # every request would be refused (ftv trim's own check)
        raise cli.UsageError(
            f"--variant {args.variant}: a closed-loop variant, which no trim "
            f"can use; serve its open-loop variant (--variant {open_loop})"
        )
    try:
        listener = listen.bind(args.socket)
    except listen.SocketError as exc:
        raise cli.UsageError(str(exc)) from None
    with contextlib.ExitStack() as stack:
        stack.enter_context(listener)
        worker = stack.enter_context(TrimWorker(args))
        stack.callback(listener.close)  # on the way out: the socket first, then the FMUs
        worker.warm_up()
        print(
            f"ftv serve: serving {worker.ssp} (variant {worker.system.variant or 'default'}) "
            f"on {listener.path} (pid {os.getpid()}); stop with SIGTERM or Ctrl-C",
            file=sys.stderr,
            flush=True,
        )
        while True:
            conn, _ = listener.sock.accept()
            with conn:
                _answer_one(conn, worker, timeout, str(listener.path))


def _answer_one(conn, worker, timeout: float, path: str) -> None:
    """Read, run and answer one connection's request (refusals answered too)."""
    from .. import runctl
    from . import listen

    deadline = time.monotonic() + timeout
    try:
        listen.check_peer(conn, os.getuid())
        argv = listen.read_request(conn, deadline)
    except listen.Refused as exc:
        print(f"ftv serve: refused a request: {exc}", file=sys.stderr, flush=True)
        _reply(conn, exc.code, "", f"ftv: error: the server at {path} refused: {exc}\n", timeout)
        return
    try:
        code, out, err = worker.answer(argv)
    except KeyboardInterrupt as exc:  # stopping: the request in flight is refused
        sig = getattr(exc, "signum", None) or runctl.received() or 2
        why = (f"ftv: error: the server at {path} stopped ({runctl.signal_name(sig)}) "
               f"before answering: {start_hint(path)}\n")  # fmt: skip
        _reply(conn, runctl.EXIT_FAILED, "", why, timeout)
        raise
    _reply(conn, code, out, err, timeout)


#: what the server reads (and drops) of a request it refused unread, after its answer, bytes:
#: closing a Unix socket with unread bytes resets it, and the client lost the answer
DRAIN_BYTES = 1024 * 1024


def _reply(conn, code: int, out: str, err: str, timeout: float) -> None:
    """Send one answer, then read what the client still sends (at most
    :data:`DRAIN_BYTES`, for at most 1 s) until it closes; a client that has gone is noted
    on stderr, not an error."""
    try:
        conn.settimeout(timeout)
        conn.sendall(encode({"code": code, "stdout": out, "stderr": err}))
        conn.shutdown(socket.SHUT_WR)
        conn.settimeout(1.0)
        left = DRAIN_BYTES
        while left > 0 and (chunk := conn.recv(min(65536, left))):
            left -= len(chunk)
    except TimeoutError:
        pass
    except OSError as exc:
        print(f"ftv serve: a client left before its answer ({exc})", file=sys.stderr, flush=True)
