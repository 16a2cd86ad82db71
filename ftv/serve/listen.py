"""The socket of ``ftv serve``: a Unix socket only its user reaches, and requests read
within bounds.

- The socket file is made under ``umask 0o177`` (mode 0600: only its owner may connect),
  in a folder that nobody else can write to (or a sticky one, such as ``/tmp``, where
  nobody else may remove or replace it); a missing last folder is made with mode 0700.
- A path that exists is taken over only if it is a socket of this user on which nobody
  listens (one left by a server that was killed); anything else is refused and left as it
  is (a user's file is never removed). At the end the socket is removed only if it is
  still the one this server made.
- Every connection's peer user id is checked (``SO_PEERCRED``); a request has
  :data:`ftv.client.MAX_REQUEST_BYTES` and a deadline at most, and must be the protocol's
  JSON object with a list of strings; anything else is refused with a message.
"""

from __future__ import annotations

import json
import os
import socket
import stat
from pathlib import Path

from ..client import (
    MAX_ARG_CHARS,
    MAX_ARGS,
    MAX_PATH_BYTES,
    MAX_REQUEST_BYTES,
    PROTOCOL,
    peer_credentials,
    read_message,
)

#: connections the kernel queues while the server answers one (they wait their turn)
BACKLOG = 64


class SocketError(ValueError):
    """The socket cannot be made at that path (the message says why and what to do)."""


class Refused(ValueError):
    """A request refused before it ran (``code``: the exit code the client gets)."""

    def __init__(self, message: str, code: int = 2):
        super().__init__(message)
        self.code = code


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "folder"), (stat.S_ISLNK, "symbolic link"),
                       (stat.S_ISREG, "file"), (stat.S_ISFIFO, "FIFO"),
                       (stat.S_ISSOCK, "socket")):  # fmt: skip
        if test(mode):
            return name
    return "device"


def check_folder(folder: Path, uid: int) -> None:
    """Refuse a folder in which another user could replace the socket: the folder or any
    folder above it (one that another user could rename the folder out of) that group or
    others may write to without the sticky bit, or that another user owns (not root)."""
    st = os.stat(folder)
    if not stat.S_ISDIR(st.st_mode):
        raise SocketError(f"--socket: {folder} is not a folder")
    real = Path(os.path.realpath(folder))
    for where in (real, *real.parents):
        st = os.stat(where)
        open_to_others = st.st_mode & 0o022 and not st.st_mode & stat.S_ISVTX
        if open_to_others or st.st_uid not in (uid, 0):
            above = "" if where == real else f" (above the socket's folder {folder})"
            raise SocketError(
                f"--socket: the folder {where}{above} (mode {stat.S_IMODE(st.st_mode):04o}, "
                f"owner {st.st_uid}) lets another user replace the socket; put it in a "
                "folder of your own (mode 0700), e.g. under $XDG_RUNTIME_DIR or your home"
            )


def claim(path: Path, uid: int) -> None:
    """Make ``path`` free for the socket: nothing there, or a stale socket of this user
    (removed); anything else is refused and left as it is."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    if not stat.S_ISSOCK(st.st_mode) or st.st_uid != uid:
        whose = "" if st.st_uid == uid else f" of user id {st.st_uid}"
        raise SocketError(
            f"--socket {path}: a {_kind(st.st_mode)}{whose} is there, not a socket of yours "
            "left by a stopped server: it is left as it is; give another path"
        )
    probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    probe.settimeout(2.0)
    try:
        probe.connect(str(path))
    except ConnectionRefusedError:  # nobody listens: a killed server's socket
        os.unlink(path)
        return
    except OSError as exc:
        raise SocketError(f"--socket {path}: cannot tell whether a server listens there "
                          f"({exc.strerror or exc}); give another path") from None  # fmt: skip
    else:
        pid = peer_credentials(probe)[0]
        raise SocketError(
            f"--socket {path}: a server listens there already (pid {pid}): use it, stop it "
            f"(kill {pid}), or give another path"
        )
    finally:
        probe.close()


class Listener:
    """A listening Unix socket at ``path`` (:func:`bind`); ``close()`` removes the socket
    file if it is still this one (same device and inode)."""

    def __init__(self, sock: socket.socket, path: Path, ident: tuple[int, int]):
        self.sock, self.path, self._ident = sock, path, ident

    def close(self) -> None:
        if self.sock is None:
            return
        self.sock.close()
        self.sock = None
        try:
            st = os.lstat(self.path)
        except FileNotFoundError:
            return
        if (st.st_dev, st.st_ino) == self._ident:
            os.unlink(self.path)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def bind(path: str | os.PathLike) -> Listener:
    """The socket at ``path``, listening, mode 0600 (:func:`check_folder`, :func:`claim`)."""
    path = Path(path)
    if len(os.fsencode(path)) > MAX_PATH_BYTES:
        raise SocketError(f"--socket {path}: longer than {MAX_PATH_BYTES} bytes, the most a "
                          "Unix socket path may be; give a shorter path")  # fmt: skip
    uid = os.getuid()
    folder = path.parent
    if not folder.exists():
        try:
            folder.mkdir(mode=0o700)
        except OSError as exc:
            raise SocketError(f"--socket {path}: cannot make its folder ({exc.strerror}); "
                              "give a path in a folder that exists") from None  # fmt: skip
    check_folder(folder, uid)
    claim(path, uid)
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    old = os.umask(0o177)
    try:
        sock.bind(str(path))
    except OSError as exc:
        sock.close()
        raise SocketError(f"--socket {path}: cannot bind ({exc.strerror or exc})") from None
    finally:
        os.umask(old)
    st = os.lstat(path)
    if stat.S_IMODE(st.st_mode) & 0o077:  # pragma: no cover - umask is the kernel's rule
        sock.close()
        os.unlink(path)
        raise SocketError(f"--socket {path}: the socket was made with mode "
                          f"{stat.S_IMODE(st.st_mode):04o}, not 0600; refused")  # fmt: skip
    sock.listen(BACKLOG)
    return Listener(sock, path, (st.st_dev, st.st_ino))


def check_peer(conn: socket.socket, uid: int) -> int:
    """The pid of the peer of ``conn`` if it runs as ``uid``; else :class:`Refused`."""
    pid, peer_uid, _ = peer_credentials(conn)
    if peer_uid != uid:
        raise Refused(
            f"user id {peer_uid} (pid {pid}) is not this server's user ({uid}): a server "
            "answers its own user only; start one of your own",
            code=1,
        )
    return pid


def read_request(conn: socket.socket, deadline: float) -> list[str]:
    """The ``argv`` of one request on ``conn`` (:mod:`ftv.client`'s protocol), read by
    ``deadline`` (``time.monotonic()``); anything else is :class:`Refused`."""
    try:
        raw = read_message(conn, MAX_REQUEST_BYTES, deadline)
    except ValueError:
        raise Refused(f"a request of more than {MAX_REQUEST_BYTES} bytes") from None
    except TimeoutError:
        raise Refused("no complete request before the server's --request-timeout") from None
    try:
        msg = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        raise Refused("the request is not a JSON object in UTF-8 (ftv.client's protocol)") from None
    if isinstance(msg, dict) and isinstance(msg.get("ftv"), int) and msg["ftv"] != PROTOCOL:
        raise Refused(
            f"the request is of protocol {msg['ftv']}, this server speaks protocol "
            f"{PROTOCOL}: use the client of the server's ftv version"
        )
    if not isinstance(msg, dict) or msg.get("ftv") != PROTOCOL:
        raise Refused(f'the request is not an object of protocol {PROTOCOL} ({{"ftv": '
                      f'{PROTOCOL}, "argv": [...]}})')  # fmt: skip
    argv = msg.get("argv")
    if not isinstance(argv, list) or not all(isinstance(a, str) for a in argv):
        raise Refused('the request\'s "argv" is not a list of strings')
    if len(argv) > MAX_ARGS or any(len(a) > MAX_ARG_CHARS or "\0" in a for a in argv):
        raise Refused(f"the request has more than {MAX_ARGS} arguments, one longer than "
                      f"{MAX_ARG_CHARS} characters, or a NUL character")  # fmt: skip
    return argv
