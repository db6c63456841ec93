"""Formatting for report pages: escaping (:func:`_e`), links inside the report (:func:`_u`),
numbers (:func:`_fmt`), status badges and key/value tables — the one home of how a report writes a
value."""
from __future__ import annotations

import html
import os
import urllib.parse
from typing import Any, Iterable

import numpy as np

from localshade.io.jsonio import format_number, number

__all__ = ["_e", "_u", "_fmt", "_status_badge", "_kv_table"]


def _e(x) -> str:
    """Escape any value for HTML text or a quoted attribute."""
    return html.escape("" if x is None else str(x), quote=True)


def _u(rel: str) -> str:
    """A relative URL of a file inside the report, quoted and escaped."""
    rel = str(rel).replace(os.sep, "/")
    if rel.startswith(("/", "\\")) or "://" in rel or ".." in rel.split("/"):
        raise ValueError(f"report link {rel!r} leaves the report folder")
    return _e(urllib.parse.quote(rel))




_PAGE_WORDS = {"nan": "—", "inf": "∞", "-inf": "−∞"}


def _fmt(v) -> str:
    """A value as a report cell shows it: 4 significant digits (:func:`~localshade.io.jsonio.format_number`),
    ``—`` for NaN, ``∞`` for infinity, booleans and integers as they are, None as nothing."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)) or (isinstance(v, str) and v in _PAGE_WORDS):
        text = format_number(number(v))
        return _PAGE_WORDS.get(text, text)
    return "" if v is None else str(v)


def _status_badge(status) -> str:
    if not status:
        return ""
    s = str(status)
    return f' <span class="status {_e(s.lower())}">{_e(s.upper())}</span>'


def _kv_table(rows: Iterable[tuple[str, Any]]) -> str:
    rows = list(rows)
    if not rows:
        return ""
    body = "".join(f"<tr><th>{_e(k)}</th><td>{_e(_fmt(v) if not isinstance(v, str) else v)}</td></tr>"
                   for k, v in rows)
    return f'<table class="info">{body}</table>'
