"""``ftv simulate|trim|paper|study`` builds the parser of that subcommand only (issue 30: the
other subcommands' modules cost ~78 M instructions of an ``ftv trim`` process, ~60 M of an
``ftv study run``). The reference is
the full parser (every subcommand, as ``ftv --help`` builds it): for each command line
below both parse to the same arguments, print the same help and refuse the same errors."""

from __future__ import annotations

import argparse
import contextlib
import io

import pytest

from ftv import cli

LINES = [
    ["trim", "cruise"],
    ["trim", "turn", "--bank", "20deg", "--speed", "150kn", "--json", "--debug"],
    ["--debug", "trim", "pullup", "--set", "airframe.m=50 kg", "--set", "engine.x=1"],
    ["--log-file", "x.log", "trim", "custom", "--free", "a,b", "--residuals", "c,d"],
    ["--log-file=x.log", "simulate", "x.ssp", "--step", "10 ms", "--out", "r.csv"],
    ["simulate", "--ssp", "x.ssp", "--retrim", "--variant", "external-air"],
    ["paper", "--out", "rep", "--quick"],
    ["study", "run", "s.toml", "--out", "o", "--workers", "0", "--json", "--quiet"],
    ["--debug", "study", "status", "o"],
    ["study", "run"],
    ["study", "nope"],
]


def _parse(parser, argv):
    """(the parsed arguments as a dict, or the exit status and stderr of a refusal)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            ns = vars(parser.parse_args(argv))
        except SystemExit as exc:
            return ("exit", exc.code, err.getvalue())
    ns.pop("handler")
    # (a parser kept in the arguments, e.g. ``ftv study``'s own: compared by its help)
    return {k: v.format_help() if isinstance(v, argparse.ArgumentParser) else v
            for k, v in ns.items()}  # fmt: skip


@pytest.mark.parametrize("argv", LINES + [["trim", "nope"], ["trim", "cruise", "--bad"]])
def test_the_subset_parses_as_the_full_parser(argv):
    command = cli.command_of(argv)
    assert command == next(a for a in argv if a in ("simulate", "trim", "paper", "study"))
    got = _parse(cli.build_parser(command), argv)
    assert got == _parse(cli.build_parser(), argv)


@pytest.mark.parametrize("command", ["simulate", "trim", "paper", "study"])
def test_the_subset_prints_the_same_help(command):
    def help_of(parser):
        out = io.StringIO()
        with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
            parser.parse_args([command, "--help"])
        return out.getvalue()

    assert help_of(cli.build_parser(command)) == help_of(cli.build_parser())


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["--help"],
        ["--version"],
        ["fly"],
        ["nope"],
        ["--log-file"],
        ["--debug"],
        ["-h", "trim"],
    ],  # fmt: skip
)
def test_anything_else_builds_every_subcommand(argv):
    assert cli.command_of(argv) is None
    parser = cli.build_parser(cli.command_of(argv))
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert {"simulate", "trim", "paper", "study", "fly", "calibrate"} <= set(sub.choices)
