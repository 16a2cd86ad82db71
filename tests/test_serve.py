"""The resident trim worker (issue 30): ``ftv serve --socket PATH`` and ``ftv trim ...
--server PATH``, real server and client processes on the repository's ``ssp/CTAT.ssp``.

The reference of every served answer is ``ftv trim`` run in-process on a freshly loaded
system (``ftv.cli.main``, which loads the SSP anew at each call): the served report must
carry the same numbers, compared as numbers with tolerance 0 (bit for bit: the server
trims each request cold, as a fresh process does), except ``wall_s``, the trim's own wall
time; errors must carry the same message with the same exit code. The refusals (other
users, malformed and hostile requests, a path that is not a stale socket of ours) and the
stop by a signal (exit status, socket removed, FMUs' work folder removed) are checked on
the real processes and, for the peer check, on a real socket pair.
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
import math
import os
import shlex
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from ftv import cli
from ftv.client import MAX_REQUEST_BYTES, ServeError, TrimClient
from ftv.serve import listen

ROOT = Path(__file__).resolve().parent.parent


@functools.lru_cache(maxsize=1)
def _ssp() -> Path:
    """The default system's archive: ssp/CTAT.ssp, or (a fresh clone) built into the cache."""
    from ftv.builder.default_system import default_ssp

    return default_ssp(env=False)


ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
#: the requests whose answers are compared, in the order they are sent: a turn, a cruise
#: at another point and a refused request (after which the FMUs are reset) between two
#: identical cruises, so that neither a warm start nor a reset may move a number
REQUESTS = [
    ["cruise", "--speed", "288 km/h", "--json"],
    ["turn", "--speed", "216 km/h", "--bank", "30deg", "--json"],
    ["cruise", "--speed", "150 km/h", "--altitude", "500 m", "--json"],
    ["cruise", "--speed", "288", "--json"],  # outside the engine's range: exit 2
    ["cruise", "--speed", "288 km/h", "--json"],
]


def _start(sock: Path, *extra: str) -> subprocess.Popen:
    """``ftv serve`` (the console script's module), returned once it says it serves."""
    p = subprocess.Popen(
        [sys.executable, "-m", "ftv.launch", "serve", "--socket", str(sock), "--ssp", str(_ssp()),
         *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
    )  # fmt: skip
    line = p.stderr.readline()  # the first line: "serving ..." (or the refusal)
    assert "ftv serve: serving" in line, (line, p.poll())
    return p


def _stop(p: subprocess.Popen, sig: int = signal.SIGTERM) -> tuple[int, str]:
    p.send_signal(sig)
    try:
        _, err = p.communicate(timeout=60)
    except subprocess.TimeoutExpired:  # pragma: no cover - a server that does not stop
        p.kill()
        raise
    return p.returncode, err


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("serve") / "run"  # made by the server, mode 0700
    sock = folder / "trim.sock"
    p = _start(sock, "--request-timeout", "1 s")
    yield sock, p
    if p.poll() is None:
        _stop(p)


def _client(sock: Path, *argv: str) -> subprocess.CompletedProcess:
    """``ftv trim ARGV --server SOCK`` as a user runs it (the console script's module)."""
    return subprocess.run(
        [sys.executable, "-m", "ftv.launch", "trim", *argv, "--server", str(sock)],
        capture_output=True, text=True, env=ENV, timeout=300,
    )  # fmt: skip


def _in_process(*argv: str) -> tuple[int, str, str]:
    """``ftv trim ARGV --ssp SSP`` in this process, on a system loaded for this call."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main(["trim", *argv, "--ssp", str(_ssp())])
        except SystemExit as exc:  # argparse's usage error
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def _same_numbers(a, b, where: str = "") -> None:
    """Equal as numbers, tolerance 0 (NaN equals NaN); dicts and lists walked."""
    if isinstance(a, dict):
        assert set(a) == set(b), where
        for k in a:
            if k != "wall_s":  # the trim's own wall time
                _same_numbers(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same_numbers(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert a == b or (math.isnan(a) and math.isnan(b)), (where, a, b)
    else:
        assert a == b, (where, a, b)


def test_served_trims_carry_the_in_process_trims_numbers(server):
    sock, _ = server
    served = []
    for argv in REQUESTS:
        p = _client(sock, *argv)
        assert p.returncode == (2 if "288" in argv else 0), p.stderr
        served.append(json.loads(p.stdout) if p.returncode == 0 else None)
    _same_numbers(served[0], served[4], "the same request twice")
    for argv, got in zip(REQUESTS[:3], served, strict=False):
        code, out, _ = _in_process(*argv)
        assert code == 0
        ref = json.loads(out)
        assert ref["feasible"] and ref["evaluations"] > 5, ref  # a real trim, not a stub
        _same_numbers(got, ref, " ".join(argv))
    # through ftv.cli's parser (python -m ftv.cli, where the README's commands run): the same
    argv = [sys.executable, "-m", "ftv.cli", "trim", *REQUESTS[0], "--server", str(sock)]
    p = subprocess.run(argv, capture_output=True, text=True, env=ENV, timeout=300)
    assert p.returncode == 0, p.stderr
    _same_numbers(json.loads(p.stdout), served[0])
    # and from Python: the same report as the served command line's
    _same_numbers(TrimClient(sock).trim("turn", speed="216 km/h", bank="30deg"), served[1])


@pytest.mark.parametrize(
    "argv",
    [
        ["cruise", "--speed", "576 km/h", "--json"],  # infeasible: exit 3, with its report
        ["cruise", "--speed", "576 km/h"],  # the same as text
        ["cruise", "--speed", "288"],  # outside the engine FMU's declared range: exit 2
        ["cruise", "--speed", "-5 m/s"],  # outside the phase registry's range: exit 2
        ["custom", "--speed", "288 km/h"],  # custom without --free: exit 2
        ["glide", "--speed", "288 km/h"],  # no such phase: argparse's exit 2
        ["cruise", "--minimize", "fuel"],  # an unknown objective: exit 2
    ],
)
def test_errors_and_infeasible_trims_come_back_as_ftv_trim_ends(server, argv):
    sock, _ = server
    p = _client(sock, *argv)
    code, out, err = _in_process(*argv)
    assert p.returncode == code and code in (2, 3), (p.returncode, code, p.stderr)
    if "--json" in argv:
        _same_numbers(json.loads(p.stdout), json.loads(out))
    else:
        assert p.stdout == out  # text: the same lines
    # (the in-process run's first line, "loading the system", is not the server's to say)
    last = [ln for ln in err.splitlines() if ln.strip() and "loading the system" not in ln][-1:]
    assert [ln for ln in p.stderr.splitlines() if ln.strip()][-1:] == last, p.stderr


def _raw(sock: Path, payload: bytes, close_write: bool = True) -> dict:
    """Send ``payload`` on a connection of its own; the server's answer as a dict."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(60)
        s.connect(str(sock))
        with contextlib.suppress(OSError):  # the server may refuse before reading it all
            s.sendall(payload)
        if close_write:
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_WR)
        data = b""
        while chunk := s.recv(65536):
            data += chunk
    return json.loads(data)


def test_malformed_and_hostile_requests_are_refused_and_the_server_keeps_serving(server, tmp_path):
    sock, p = server
    log = tmp_path / "written.log"
    cases = {
        b"not json\n": "not a JSON object",
        b"\xff\xfe\n": "not a JSON object",
        b"[1, 2]\n": "not an object of protocol",
        b'{"argv": ["cruise"]}\n': "not an object of protocol",
        b'{"ftv": 1, "argv": "cruise"}\n': "not a list of strings",
        b'{"ftv": 1, "argv": ["cruise", 288]}\n': "not a list of strings",
        b'{"ftv": 1, "argv": ["' + b"x" * 5000 + b'"]}\n': "longer than 4096",
        b"{" + b" " * (MAX_REQUEST_BYTES + 10) + b"}\n": f"more than {MAX_REQUEST_BYTES} bytes",
        json.dumps({"ftv": 1, "argv": ["cruise", "--log-file", str(log)]}).encode(): "--log-file",
        json.dumps({"ftv": 1, "argv": ["cruise", "--log", str(log)]}).encode(): "--log-file",
        json.dumps({"ftv": 1, "argv": ["cruise", "--ssp", str(log)]}).encode(): "--ssp",
        json.dumps({"ftv": 1, "argv": ["cruise", "--set", "airframe.m=50 kg"]}).encode(): "--set",
        json.dumps({"ftv": 1, "argv": ["cruise", "--debug"]}).encode(): "--debug",
    }
    for payload, words in cases.items():
        ans = _raw(sock, payload)
        assert ans["code"] == 2 and words in ans["stderr"], (payload[:60], ans)
        assert ans["stdout"] == ""
    assert not log.exists()  # no request made the server write a file
    # a client that sends nothing: refused after the server's --request-timeout (1 s)
    t0 = time.monotonic()
    ans = _raw(sock, b"", close_write=False)
    assert ans["code"] == 2 and "--request-timeout" in ans["stderr"]
    assert 0.9 < time.monotonic() - t0 < 30.0
    # a client that leaves before its answer
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.connect(str(sock))
        s.sendall(json.dumps({"ftv": 1, "argv": ["cruise", "--json"]}).encode() + b"\n")
    assert p.poll() is None
    ok = _client(sock, "cruise", "--speed", "288 km/h", "--json")
    assert ok.returncode == 0 and json.loads(ok.stdout)["feasible"], ok.stderr


def test_the_peer_check_refuses_another_user_id():
    """SO_PEERCRED on a real socket pair: this process's uid passes, any other is refused."""
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    with a, b:
        assert listen.check_peer(a, os.getuid()) == os.getpid()
        with pytest.raises(listen.Refused, match=f"user id {os.getuid()} .* is not this"):
            listen.check_peer(a, os.getuid() + 1)


def test_the_socket_is_private_and_a_users_files_are_never_taken(tmp_path, server):
    sock, p = server
    st, folder = os.lstat(sock), os.stat(sock.parent)
    assert stat.S_ISSOCK(st.st_mode) and stat.S_IMODE(st.st_mode) == 0o600
    assert stat.S_IMODE(folder.st_mode) == 0o700 and st.st_uid == os.getuid()
    # a server's socket in use: a second server is refused (exit 2), the first serves on
    second = subprocess.run(
        [sys.executable, "-m", "ftv.launch", "serve", "--socket", str(sock), "--ssp", str(_ssp())],
        capture_output=True, text=True, env=ENV, timeout=120,
    )  # fmt: skip
    assert second.returncode == 2 and f"listens there already (pid {p.pid})" in second.stderr
    # a user's file at the path: refused, left as it was
    mine = tmp_path / "notes.txt"
    mine.write_text("mine")
    with pytest.raises(listen.SocketError, match="a file is there, not a socket of yours"):
        listen.bind(mine)
    assert mine.read_text() == "mine"
    # a symbolic link to the live socket: refused, left as it was
    link = tmp_path / "link.sock"
    link.symlink_to(sock)
    with pytest.raises(listen.SocketError, match="a symbolic link is there"):
        listen.bind(link)
    assert link.is_symlink()
    # a folder anyone may write to (no sticky bit): refused
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    with pytest.raises(listen.SocketError, match="lets another user replace the socket"):
        listen.bind(shared / "s.sock")
    # a stale socket (bound, nobody listens): taken over; at the end removed
    stale = tmp_path / "stale.sock"
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.bind(str(stale))
    s.close()
    with listen.bind(stale) as lst:
        assert stat.S_IMODE(os.lstat(stale).st_mode) == 0o600
        assert lst.path == stale
    assert not stale.exists()


def test_a_client_without_a_server_names_the_socket_and_the_fix(tmp_path):
    gone = tmp_path / "gone.sock"
    p = _client(gone, "cruise", "--speed", "288 km/h", "--json")
    assert p.returncode == 1 and p.stdout == ""
    assert f"no ftv server at {gone} (no such socket)" in p.stderr
    assert f"start one with 'ftv serve --socket {gone}'" in p.stderr
    with pytest.raises(ServeError, match="no ftv server at"):
        TrimClient(gone).trim("cruise", speed="288 km/h")


def test_the_client_process_imports_nothing_heavy(tmp_path):
    """``-X importtime`` lists every module the client process imports: no numpy, fmpy,
    pint, scipy, nor the master, trim or command-line modules of ftv."""
    p = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "ftv.launch", "trim", "cruise", "--server",
         str(tmp_path / "none.sock")],
        capture_output=True, text=True, env=ENV, timeout=120,
    )  # fmt: skip
    mods = [ln.split("|")[-1].strip() for ln in p.stderr.splitlines() if "import time:" in ln]
    assert "ftv.client" in mods and "json" in mods, mods  # the list is read right
    heavy = ("numpy", "fmpy", "pint", "scipy", "ftv.master", "ftv.trim", "ftv.cli", "ftv.serve")
    assert not [m for m in mods if any(m == h or m.startswith(h + ".") for h in heavy)]
    assert p.returncode == 1


def test_a_signal_stops_the_server_cleanly(tmp_path):
    """SIGTERM while a slow request (a minimum-air trim) runs: its client gets the answer
    or the refusal saying the server stopped; the server exits 143 with its socket and its
    FMUs' work folder removed. Ctrl-C (SIGINT) on an idle server: exit 130."""
    sock = tmp_path / "sig.sock"
    p = _start(sock)
    work = list(Path(tempfile.gettempdir()).glob(f"ftv_master_{p.pid}_*"))
    assert work, "the server's work folder (its unpacked FMUs)"
    client = subprocess.Popen(
        [sys.executable, "-m", "ftv.launch", "trim", "cruise", "--speed", "288 km/h",
         "--minimize", "secondary-air", "--json", "--server", str(sock)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
    )  # fmt: skip
    time.sleep(1.5)
    code, err = _stop(p)
    out, cerr = client.communicate(timeout=120)
    assert code == 143 and "ftv: interrupted (SIGTERM)" in err, err
    assert not sock.exists() and not any(w.exists() for w in work)
    if client.returncode == 1:  # refused in flight
        assert f"the server at {sock} stopped (SIGTERM) before answering" in cerr, cerr
    else:  # finished before the signal
        assert client.returncode == 0 and json.loads(out)["feasible"], cerr
    p = _start(sock)
    code, err = _stop(p, signal.SIGINT)
    assert code == 130 and not sock.exists(), err


def _readme_example() -> list[list[str]]:
    """The commands of the README's ``ftv serve`` example (its bash block), as argv lists
    without the program; ``&`` and comments left out."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("### Many trims from one loaded system") :]
    block = section[
        section.index("```bash\n") + 8 : section.index("```", section.index("```bash") + 7)
    ]
    cmds = []
    for line in block.splitlines():
        words = shlex.split(line.split("#", 1)[0].replace("&", " "))
        if words and Path(words[0]).name == "ftv":
            cmds.append(words[1:])
    return cmds


def test_the_readme_example_runs_as_written(tmp_path):
    """The README's example, in a fresh folder: the server line, the client line (its
    report has the in-process trim's numbers on the same variant), then SIGTERM: 143."""
    serve, trim = _readme_example()
    assert serve[0] == "serve" and trim[0] == "trim" and "--server" in trim
    env = {**ENV, "FTV_SSP": str(_ssp())}
    p = subprocess.Popen([sys.executable, "-m", "ftv.launch", *serve], cwd=tmp_path, env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    assert "ftv serve: serving" in p.stderr.readline()
    got = subprocess.run([sys.executable, "-m", "ftv.launch", *trim], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    code, err = _stop(p)
    assert got.returncode == 0 and code == 143, (got.stderr, err)
    variant = serve[serve.index("--variant") + 1]
    i = trim.index("--server")
    ref = _in_process(*trim[1:i], *trim[i + 2 :], "--variant", variant)
    assert ref[0] == 0
    _same_numbers(json.loads(got.stdout), json.loads(ref[1]))
    assert json.loads(got.stdout)["variant"]["name"] == variant
    assert list(tmp_path.iterdir()) == []  # the socket removed, nothing left behind


LISTEN_AS_NOBODY = """
import os, socket, sys
s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
s.bind(sys.argv[1])
s.listen()
print("listening", flush=True)
c, _ = s.accept()
c.sendall(b'{"ftv": 1, "code": 0, "stdout": "{}", "stderr": ""}\\n')
c.recv(10)
"""


@pytest.mark.skipif(os.getuid() != 0, reason="running a process as another user needs root")
def test_a_client_refuses_a_server_of_another_user():
    """A real process of user 65534 (nobody) listening at the path, ready to answer: the
    client refuses it (SO_PEERCRED) before it reads any answer."""
    # a python that nobody may run (the venv's may lie in a folder closed to it)
    python = next((p for p in ("/usr/bin/python3", "/usr/local/bin/python3") if os.path.exists(p)),
                  None)  # fmt: skip
    if python is None:
        pytest.skip("no system python3 for user nobody")
    folder = Path(tempfile.mkdtemp(prefix="ftv-serve-other-"))
    folder.chmod(0o777)  # nobody may make its socket here (a shared folder)
    sock = folder / "other.sock"
    p = subprocess.Popen([python, "-c", LISTEN_AS_NOBODY, str(sock)], stdout=subprocess.PIPE,
                         text=True, user=65534, cwd="/")  # fmt: skip
    try:
        assert p.stdout.readline().strip() == "listening"
        assert os.lstat(sock).st_uid == 65534
        with pytest.raises(ServeError, match="the server there runs as user id 65534, not"):
            TrimClient(sock).trim("cruise", speed="288 km/h")
    finally:
        p.kill()
        p.wait()
        sock.unlink(missing_ok=True)
        folder.rmdir()


def test_a_folder_or_another_protocol_is_named(tmp_path, server):
    """A folder given as --server, and a server or request of another protocol version:
    each message names what is wrong and the fix."""
    import threading

    with pytest.raises(ServeError, match="a folder, not a socket") as err:
        TrimClient(tmp_path).trim("cruise")
    assert f"ftv serve --socket {tmp_path / 'trim.sock'}" in str(err.value)
    sock, _ = server
    ans = _raw(sock, b'{"ftv": 2, "argv": ["cruise"]}\n')
    assert ans["code"] == 2 and "of protocol 2, this server speaks protocol 1" in ans["stderr"]
    # a listener that answers in protocol 2 (a later server): the client names both versions
    path = tmp_path / "v2.sock"
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as lsn:
        lsn.bind(str(path))
        lsn.listen(1)

        def answer():
            conn, _ = lsn.accept()
            with conn:
                conn.recv(65536)
                conn.sendall(b'{"ftv": 2, "code": 0, "stdout": "", "stderr": ""}\n')

        t = threading.Thread(target=answer, daemon=True)
        t.start()
        with pytest.raises(ServeError, match="speaks protocol 2, this client protocol 1"):
            TrimClient(path, timeout=30).run(["cruise"])
        t.join(30)


def test_a_folder_above_the_socket_open_to_others_is_refused(tmp_path):
    """Another user could rename the socket's own (private) folder out of a folder above
    it that anyone may write to (no sticky bit): refused, naming that folder."""
    from ftv.serve.listen import SocketError, bind

    shared = tmp_path / "shared"
    mine = shared / "mine"
    mine.mkdir(parents=True, mode=0o700)
    shared.chmod(0o777)
    try:
        with pytest.raises(SocketError, match=f"the folder {shared} \\(above the socket's"):
            bind(mine / "trim.sock")
        assert not (mine / "trim.sock").exists()
        shared.chmod(0o1777)  # sticky: only the owner may rename what is in it
        bind(mine / "trim.sock").close()
    finally:
        shared.chmod(0o700)
