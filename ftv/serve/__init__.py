"""``ftv serve``: a resident trim worker on a Unix socket private to its user.

One system (the SSP, variant, ``--set`` and ``--swap`` given to ``ftv serve``) is loaded
once and answers ``ftv trim`` requests (``ftv trim PHASE ... --server PATH``, or
:class:`ftv.client.TrimClient` from Python) with exactly what ``ftv trim`` prints on that
system: the same JSON or text, the same messages, the same exit code.

- :mod:`ftv.serve.listen`: the socket (its folder's and its own permissions, a stale
  socket told from a user's file), the peer's user id, one request read within bounds;
- :mod:`ftv.serve.worker`: the loaded system and a request run through ``ftv trim``'s own
  parser and command;
- :mod:`ftv.serve.cli`: the ``ftv serve`` subcommand and its loop (one request at a time,
  stopped by SIGTERM, SIGINT or SIGHUP: socket removed, FMUs terminated and freed).

The client and the protocol live in :mod:`ftv.client` (standard library only), so that a
client process never imports this package or anything heavy.
"""
