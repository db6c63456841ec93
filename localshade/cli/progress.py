"""Progress of ``check``, ``study`` and ``demo``: a bar on a terminal, lines in a CI log.

* **stdout not a terminal** (a CI log, a pipe): one line per finished case or cell on stdout,
  ``NAME VERDICT SECONDS s`` (e.g. ``exact-shadows pass 0.41 s``), flushed at once so the log
  shows it while the run goes on, before the result table.  stderr keeps only the one-line
  messages (``localshade: …``, ``departure: …``).
* **A terminal**: one bar line on stderr, redrawn in place (``[###-----] 3/8 NAME VERDICT``); while one item
  takes longer than :data:`TICK_AFTER` seconds, the bar shows the elapsed time every
  :data:`TICK_EVERY` seconds, so a long render is never silent.
* ``--quiet``: nothing (only the result: the table, the exit status); ``--no-progress`` the same
  for progress only.
"""
from __future__ import annotations

import sys
import threading
import time

__all__ = ["Progress", "TICK_AFTER", "TICK_EVERY"]

TICK_AFTER = 2.0
TICK_EVERY = 1.0
_WIDTH = 24


class Progress:
    """``done(name, verdict, seconds)`` after each item; ``close()`` at the end (or ``with``)."""

    def __init__(self, total: int = 0, *, enabled: bool = True, stream=None, tty: bool | None = None,
                 label: str = ""):
        self.total, self.count, self.label = total, 0, label
        if tty is None:
            tty = sys.stdout.isatty() if stream is None else bool(getattr(stream, "isatty", lambda: False)())
        self.tty = tty
        # the log lines go with the result (stdout: what a CI log shows in order); the bar to the
        # terminal's stderr; stderr stays one line per error either way
        self.stream = stream if stream is not None else (sys.stderr if tty else sys.stdout)
        self.enabled = enabled
        self._since = time.monotonic()
        self._last = ""
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._ticker = None
        if self.enabled and self.tty:
            self._ticker = threading.Thread(target=self._tick, daemon=True)
            self._ticker.start()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _bar(self, text: str) -> str:
        n = self.total or 1
        filled = round(_WIDTH * self.count / n)
        return f"\r{self.label}[{'#' * filled}{'-' * (_WIDTH - filled)}] {self.count}/{self.total} {text}\033[K"

    def _tick(self) -> None:
        while not self._stop.wait(TICK_EVERY):
            elapsed = time.monotonic() - self._since
            if elapsed > TICK_AFTER and self.count < self.total:
                with self._lock:
                    self.stream.write(self._bar(f"{self._last}  (next running {elapsed:.0f} s)"))
                    self.stream.flush()

    def done(self, name: str, verdict: str, seconds: float, count: int | None = None,
             total: int | None = None) -> None:
        """One item finished: a line (no terminal) or the bar redrawn (terminal).  ``count`` and
        ``total``, when given, replace the running count and the total (a study knows its total
        only once it has looked at what is already done)."""
        with self._lock:
            self.count = self.count + 1 if count is None else count
            self.total = self.total if total is None else total
            self._since = time.monotonic()
            if not self.enabled:
                return
            if self.tty:
                self._last = f"{name} {verdict}"
                self.stream.write(self._bar(f"{name} {verdict} ({seconds:.1f} s)"))
            else:
                self.stream.write(f"{name} {verdict} {seconds:.2f} s\n")
            self.stream.flush()

    def close(self) -> None:
        self._stop.set()
        if self._ticker is not None:
            self._ticker.join(timeout=2 * TICK_EVERY)
            self._ticker = None
            if self.enabled and self.count:
                with self._lock:
                    self.stream.write("\n")
                    self.stream.flush()
