"""Progress on stderr: a tqdm bar on a terminal, plain periodic lines otherwise.

A ticker thread redraws the display at least once a second (every 0.5 s on a terminal,
every ``plain_every`` seconds as a plain line when stderr is a file or a pipe), so a
stage that takes long (loading the FMUs, a slow point) still shows that time passes; the
work itself only sets counters (:meth:`Progress.to`, :meth:`Progress.add`), which costs
next to nothing per step. Nothing is shown for runs shorter than ``delay`` seconds.
"""

from __future__ import annotations

import sys
import threading
import time


class Progress:
    """``total`` items (steps, points); ``counts``: named counters shown beside the bar
    (``ok``, ``infeasible``, ``error``); ``stage``: what happens now (``loading``)."""

    def __init__(
        self,
        total: int,
        desc: str,
        unit: str = "it",
        *,
        initial: int = 0,
        enabled: bool = True,
        stream=None,
        delay: float = 0.0,
        plain_every: float = 5.0,
        counts: tuple[str, ...] = (),
    ):
        self.total = int(total)
        self.desc = desc
        self.unit = unit
        self.n = int(initial)
        self.initial = int(initial)
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.delay = delay
        self.plain_every = plain_every
        self.counts = {k: 0 for k in counts}
        self.stage = ""
        self.text = ""
        self.t0 = time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._bar = None
        self._shown = False
        self._last_plain = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None
        if enabled:
            self._thread = threading.Thread(target=self._tick, name="ftv-progress", daemon=True)
            self._thread.start()

    # -------------------------------------------------------------- the work's side
    def to(self, n: int, text: str = "") -> None:
        """Set the number done (and a short text such as ``t = 3.20 s``)."""
        self.n = n
        self.text = text

    def add(self, n: int = 1, **counts: int) -> None:
        self.n += n
        for k, v in counts.items():
            self.counts[k] = self.counts.get(k, 0) + v

    def set_stage(self, stage: str) -> None:
        self.stage = stage
        self.refresh()

    # -------------------------------------------------------------- display
    def _postfix(self) -> str:
        parts = [f"{k} {v}" for k, v in self.counts.items()]
        if self.text:
            parts.append(self.text)
        if self.stage:
            parts.append(self.stage)
        return ", ".join(parts)

    def line(self) -> str:
        el = time.perf_counter() - self.t0
        done = self.n - self.initial
        rate = done / el if el > 0 else 0.0
        left = self.total - self.n
        eta = f"{left / rate:.0f} s" if rate > 0 and left > 0 else "-"
        pct = 100.0 * self.n / self.total if self.total else 100.0
        post = self._postfix()
        return (
            f"{self.desc}: {self.n}/{self.total} {self.unit} ({pct:.1f}%), "
            f"{el:.0f} s elapsed, {rate:.1f} {self.unit}/s, ETA {eta}"
            + (f"; {post}" if post else "")
        )

    def refresh(self) -> None:
        if not self.enabled or time.perf_counter() - self.t0 < self.delay:
            return
        with self._lock:
            if self.tty:
                self._draw_tty()
            else:
                now = time.perf_counter()
                if self._last_plain is None or now - self._last_plain >= self.plain_every:
                    self._last_plain = now
                    print(self.line(), file=self.stream, flush=True)
                    self._shown = True

    def _draw_tty(self) -> None:
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(
                total=self.total,
                initial=self.initial,
                desc=self.desc,
                unit=self.unit,
                file=self.stream,
                dynamic_ncols=True,
                mininterval=0.0,
                leave=True,
            )
            self._shown = True
        self._bar.n = self.n
        self._bar.set_postfix_str(self._postfix(), refresh=False)
        self._bar.refresh()

    def _tick(self) -> None:
        period = 0.5 if self.tty else min(1.0, self.plain_every)
        while not self._stop.wait(period):
            try:
                self.refresh()
            except Exception:  # noqa: BLE001 - a display must never break the work
                return

    def close(self) -> None:
        """Stop the ticker and show the final state (if anything was shown)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
            self._thread = None
        if not self.enabled:
            return
        with self._lock:
            if self._bar is not None:
                self._bar.n = self.n
                self._bar.set_postfix_str(self._postfix(), refresh=False)
                self._bar.close()
                self._bar = None
            elif self._shown:
                print(self.line(), file=self.stream, flush=True)
        self.enabled = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
