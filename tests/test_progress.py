"""Progress on stderr (#15 item 6): a line per finished item in a log, a bar on a terminal that
keeps moving while one item runs long, nothing when disabled."""
from __future__ import annotations

import io
import time

from localshade.cli import progress as P


def test_log_lines_one_per_item():
    s = io.StringIO()
    with P.Progress(2, stream=s, tty=False) as p:
        p.done("a", "pass", 0.5)
        p.done("b", "fail", 1.25)
    print(s.getvalue())
    assert s.getvalue() == "a pass 0.50 s\nb fail 1.25 s\n"


def test_terminal_bar_and_ticks_during_a_long_item(monkeypatch):
    monkeypatch.setattr(P, "TICK_AFTER", 0.05)
    monkeypatch.setattr(P, "TICK_EVERY", 0.05)
    s = io.StringIO()
    with P.Progress(2, stream=s, tty=True) as p:
        p.done("a", "pass", 0.1)
        time.sleep(0.4)                      # the second item "renders": the bar shows it is running
        text = s.getvalue()
        p.done("b", "pass", 0.4)
    print(repr(s.getvalue()))
    assert "\r[" in text and "1/2 a pass (0.1 s)" in text
    assert "(next running 0 s)" in text or "(next running" in text
    assert "2/2 b pass (0.4 s)" in s.getvalue() and s.getvalue().endswith("\n")
    assert "\n" not in text                   # redrawn in place, no new lines while running


def test_disabled_writes_nothing():
    s = io.StringIO()
    with P.Progress(1, stream=s, tty=True, enabled=False) as p:
        p.done("a", "pass", 0.1)
    assert s.getvalue() == ""


def test_a_long_single_pass_render_is_not_silent_on_a_terminal(monkeypatch):
    """``render_frame``'s single-pass ticker: after ``after`` s on a terminal, an elapsed line on
    stderr, cleared at the end; nothing when stderr is not a terminal."""
    import io
    import time as _time
    from localshade.local.render import _elapsed

    class Tty(io.StringIO):
        def isatty(self):
            return True
    tty = Tty()
    monkeypatch.setattr("sys.stderr", tty)
    with _elapsed("local", True, after=0.05, every=0.05):
        _time.sleep(0.3)
    out = tty.getvalue()
    assert "local: rendering … 0 s" in out and out.endswith("\r\033[K"), repr(out)
    log = io.StringIO()
    monkeypatch.setattr("sys.stderr", log)
    with _elapsed("local", True, after=0.0, every=0.01):
        _time.sleep(0.05)
    assert log.getvalue() == ""
