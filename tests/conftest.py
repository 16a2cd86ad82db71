"""Test configuration: the repository root is importable (``ftv``, ``components``)."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory) -> Path:
    """The eight component FMUs, built once per test session from components/."""
    import build_fmus

    d = tmp_path_factory.mktemp("built_fmus")
    build_fmus.build_all(verbose=False, dest=d)
    return d


@pytest.fixture(scope="session")
def ssp_default(built_fmus, tmp_path_factory) -> Path:
    """An SSP directory of the real FMUs (untrimmed controls, sea-level 80 m/s start)."""
    from ftv.ssp.write import write_ssp_directory

    out = tmp_path_factory.mktemp("ssp_default")
    write_ssp_directory(built_fmus, out, initial_state={"u_0": 80.0, "h_0": 0.0})
    return out


_EXIT_STATUS = {}


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS["status"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """End the test process without interpreter finalization once pytest is done.

    pythonfmu 0.7's binary can corrupt the heap while the interpreter finalizes after
    FMUs were loaded in-process ("corrupted double-linked list", seen at random at exit),
    which would turn a green run into a crash. Everything is reported and flushed by now;
    the exit status is pytest's own.
    """
    import os
    import sys

    if "status" in _EXIT_STATUS:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT_STATUS["status"])
