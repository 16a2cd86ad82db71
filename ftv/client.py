"""The client of a resident trim worker (``ftv serve``, :mod:`ftv.serve`), and its protocol.

``ftv trim PHASE [options] --server PATH`` sends the trim's options to the server listening
on the Unix socket ``PATH`` and prints what the server's ``ftv trim`` printed, with its exit
code: the same JSON, text and error messages as ``ftv trim`` without ``--server`` on the
server's system (the SSP, variant, ``--set`` and ``--swap`` given to ``ftv serve``). From
Python: ``TrimClient(PATH).trim("cruise", speed="288 km/h")`` returns the report as a dict.

This module is the standard library only (no numpy, fmpy, pint or ``ftv.master``; the
socket module's C part, ``_socket``, without the enums ``socket`` builds): the
``ftv`` command (:mod:`ftv.launch`) dispatches here before it imports anything heavy, so a
client call costs an interpreter start and one round trip.

The protocol (one request, one answer per connection):

- request: one JSON object on one line, ``{"ftv": 1, "argv": [str, ...]}``, at most
  :data:`MAX_REQUEST_BYTES`; ``argv`` is what follows ``ftv trim`` on a command line;
- answer: one JSON object, ``{"ftv": 1, "code": int, "stdout": str, "stderr": str}``, at
  most :data:`MAX_ANSWER_BYTES`, then the server closes the connection.

Both ends check the other's user id (``SO_PEERCRED``): the server answers only its own
user, and the client believes only a server of its own user (another user's process at
that path could answer numbers of its own).
"""

from __future__ import annotations

# _socket, the C module under socket: ``import socket`` makes its enums (AddressFamily,
# SocketKind, ...) at import, 21 M of the client process's 144 M instructions (callgrind)
import _socket as socket
import contextlib
import json
import os
import struct
import sys
import time

#: protocol version, the ``"ftv"`` key of every request and answer
PROTOCOL = 1
#: the largest request a server reads, bytes (a trim's options take a few hundred)
MAX_REQUEST_BYTES = 64 * 1024
#: the most arguments, and the longest argument (characters), a request may carry
MAX_ARGS, MAX_ARG_CHARS = 256, 4096
#: the largest answer a client reads, bytes (a trim's JSON report is ~3 KiB; a minimum-air
#: trim's, with every combination of slot states, some tens of KiB)
MAX_ANSWER_BYTES = 16 * 1024 * 1024
#: how long a client waits for its answer by default, s (a minimum-air trim tries every
#: combination of slot states: seconds; the server answers one request at a time)
ANSWER_TIMEOUT_S = 600.0
#: the longest socket path the kernel takes (``sun_path`` is 108 bytes with its NUL)
MAX_PATH_BYTES = 107
#: exit code of a call that failed (the README's exit codes, ``ftv.runctl.EXIT_FAILED``)
EXIT_FAILED = 1


class ServeError(RuntimeError):
    """A call through a server failed: no server, another user's, a broken answer, or the
    trim's own error (``code``: the exit code ``ftv trim`` would have ended with)."""

    def __init__(self, message: str, code: int = EXIT_FAILED):
        super().__init__(message)
        self.code = code


def peer_credentials(sock: socket.socket) -> tuple[int, int, int]:
    """(pid, uid, gid) of the process at the other end of a connected Unix socket
    (``SO_PEERCRED``; for a client: the server's, as it was when it called ``listen``)."""
    raw = sock.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, struct.calcsize("3i"))
    pid, uid, gid = struct.unpack("3i", raw)
    return pid, uid, gid


def start_hint(path: str) -> str:
    """How to get a server at ``path`` (the fix in every "no server" message)."""
    return (
        f"start one with 'ftv serve --socket {path}' (with the --ssp, --variant, --set, "
        "--swap of the trims you want), or trim without --server"
    )


def encode(obj: dict) -> bytes:
    """One protocol message: compact JSON on one line."""
    return (json.dumps({"ftv": PROTOCOL, **obj}, separators=(",", ":")) + "\n").encode()


def read_message(sock: socket.socket, limit: int, deadline: float | None = None) -> bytes:
    """The bytes the peer sends until it closes its side or sends a newline, at most
    ``limit`` (more: :class:`ValueError` naming the limit), by ``deadline`` (a
    ``time.monotonic()``; later: :class:`TimeoutError`, however slowly the bytes come)."""
    chunks, size = [], 0
    while True:
        if deadline is not None:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("deadline passed")
            sock.settimeout(left)
        chunk = sock.recv(min(65536, limit + 1 - size))
        if not chunk:
            break
        chunks.append(chunk)
        size += len(chunk)
        if size > limit:
            raise ValueError(f"more than {limit} bytes")
        if chunk.endswith(b"\n"):
            break
    return b"".join(chunks)


class TrimClient:
    """Trims through the server listening on the Unix socket ``path`` (``ftv serve``).

    ``run(argv)`` is ``ftv trim ARGV`` on the server's system: (exit code, stdout, stderr);
    ``trim(phase, **options)`` is the JSON report of ``ftv trim PHASE --json`` as a dict
    (an infeasible trim too, with ``"feasible": false``); any other ending raises
    :class:`ServeError` with the trim's message and exit code.
    """

    def __init__(self, path: str | os.PathLike, timeout: float = ANSWER_TIMEOUT_S):
        self.path = os.fspath(path)
        self.timeout = timeout

    def _connect(self) -> socket.socket:
        if len(os.fsencode(self.path)) > MAX_PATH_BYTES:
            raise ServeError(f"--server {self.path}: longer than {MAX_PATH_BYTES} bytes, "
                             "the most a Unix socket path may be; give a shorter path")  # fmt: skip
        if os.path.isdir(self.path):
            raise ServeError(
                f"--server {self.path}: a folder, not a socket; give the socket's path; "
                f"to serve in this folder, {start_hint(os.path.join(self.path, 'trim.sock'))}"
            )
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.settimeout(self.timeout)
        try:
            sock.connect(self.path)
        except (FileNotFoundError, ConnectionRefusedError, NotADirectoryError) as exc:
            sock.close()
            why = "no such socket" if isinstance(exc, FileNotFoundError) else "nobody listens"
            raise ServeError(
                f"no ftv server at {self.path} ({why}): {start_hint(self.path)}"
            ) from None
        except OSError as exc:
            sock.close()
            raise ServeError(
                f"--server {self.path}: cannot connect ({exc.strerror or exc})"
            ) from None
        _, uid, _ = peer_credentials(sock)
        if uid != os.getuid():
            sock.close()
            raise ServeError(
                f"--server {self.path}: the server there runs as user id {uid}, not yours "
                f"({os.getuid()}): refused (its answers could be anyone's); "
                f"{start_hint(self.path)} in a folder of your own"
            )
        return sock

    def run(self, argv: list[str]) -> tuple[int, str, str]:
        """``ftv trim ARGV`` on the server: (exit code, stdout, stderr)."""
        sock = self._connect()
        with contextlib.closing(sock):
            try:
                sock.sendall(encode({"argv": [str(a) for a in argv]}))
                sock.shutdown(socket.SHUT_WR)
                raw = read_message(sock, MAX_ANSWER_BYTES)
            except TimeoutError:
                raise ServeError(f"the server at {self.path} gave no answer within "
                                 f"{self.timeout:g} s") from None  # fmt: skip
            except (OSError, ValueError) as exc:
                raise ServeError(
                    f"the server at {self.path}: the answer broke off ({exc})"
                ) from None
        msg = None
        try:
            msg = json.loads(raw)
            code, out, err = msg["code"], msg["stdout"], msg["stderr"]
            ok = msg.get("ftv") == PROTOCOL and isinstance(code, int)
            ok = ok and isinstance(out, str) and isinstance(err, str)
        except (ValueError, KeyError, TypeError):
            ok = False
        other = msg.get("ftv") if isinstance(msg, dict) else None
        if isinstance(other, int) and other != PROTOCOL:
            raise ServeError(
                f"the server at {self.path} speaks protocol {other}, this client protocol "
                f"{PROTOCOL}: run the client of the server's ftv version, or restart the "
                "server with this one"
            )
        if not ok:
            raise ServeError(
                f"the server at {self.path} sent no answer of protocol {PROTOCOL} (it "
                "stopped mid-answer, or it is not ftv serve)"
            )
        return code, out, err

    def trim(self, phase: str, **options) -> dict:
        """The report of ``ftv trim PHASE --json`` with ``options`` as its options (a
        keyword ``pitch_rate="2deg/s"`` is ``--pitch-rate 2deg/s``; a list value repeats
        the option, e.g. ``fix=["alpha=2deg"]``)."""
        argv = [phase, "--json"]
        for key, value in options.items():
            for v in value if isinstance(value, list | tuple) else [value]:
                argv += [f"--{key.replace('_', '-')}", str(v)]
        code, out, err = self.run(argv)
        if code in (0, 3):  # done, or "this cannot be trimmed" (the report says why)
            return json.loads(out)
        lines = [ln for ln in err.splitlines() if ln.strip()]
        raise ServeError(lines[-1] if lines else f"the trim ended with exit code {code}", code)


def split_server(argv: list[str]) -> tuple[str | None, list[str]]:
    """``(PATH, the rest)`` of a command line holding ``--server PATH`` (or
    ``--server=PATH``); ``(None, argv)`` without one."""
    rest, path, i = [], None, 0
    while i < len(argv):
        a = argv[i]
        if a == "--server" and i + 1 < len(argv):
            path, i = argv[i + 1], i + 2
            continue
        if a.startswith("--server="):
            path = a.split("=", 1)[1]
        else:
            rest.append(a)
        i += 1
    return path, rest


def forward(argv: list[str]) -> int:
    """``ftv [OPTIONS] trim ... --server PATH`` (``argv``: the command line after ``ftv``):
    the server's output printed here, its exit code returned; a call that fails prints one
    line and returns 1. Options before ``trim`` (``--debug``, ``--log-file``) go to the
    server after the trim's, which refuses them as ``ftv trim``'s own."""
    path, rest = split_server(argv)
    if path is None or "trim" not in rest:
        print("ftv: error: --server PATH goes with 'ftv trim PHASE ...'", file=sys.stderr)
        return 2
    i = rest.index("trim")
    try:
        code, out, err = TrimClient(path).run(rest[i + 1 :] + rest[:i])
    except ServeError as exc:
        print(f"ftv: error: {exc}", file=sys.stderr)
        return exc.code
    sys.stdout.write(out)
    sys.stderr.write(err)
    sys.stdout.flush()
    return code


def wants_server(argv: list[str]) -> bool:
    """Does this command line trim through a server (``trim ... --server PATH``)?"""
    return bool(argv) and argv[0] == "trim" and split_server(argv)[0] is not None
