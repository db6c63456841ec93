"""The text table of a ``localshade check`` run (what the terminal and the CI log show) and the
per-case text that pytest and JUnit ``<system-out>`` carry."""
from __future__ import annotations

from typing import Iterable

from localshade.io.jsonio import format_number
from localshade.ci.results import ERROR, CaseResult, CheckResult

__all__ = ["format_table", "format_case"]

_VERDICT = {"pass": "pass", "fail": "FAIL", "warn": "WARN", "skip": "n/a"}
_HEAD = ("case", "metric", "value", "limit", "noise floor", "verdict")


def _table_rows(cases: Iterable[CaseResult]) -> list[tuple[str, ...]]:
    lines = []
    for c in cases:
        if c.status == ERROR:
            lines.append((c.name, "—", "—", "—", "—", f"ERROR ({c.error_type or 'error'})"))
            continue
        if not c.rows:
            lines.append((c.name, "—", "—", "—", "—", "pass (no limits)"))
        for r in c.rows:
            verdict = _VERDICT[r.verdict]
            if r.below_noise_floor:
                verdict += " (limit beyond noise floor)"
            if r.note:
                verdict += f" ({r.note})"
            lines.append((c.name, r.name, format_number(r.value), r.limit_text, format_number(r.noise_floor), verdict))
    return lines


def _render_table(lines: list[tuple[str, ...]]) -> str:
    rows = [_HEAD] + lines
    widths = [max(len(r[i]) for r in rows) for i in range(len(_HEAD))]
    right = {2, 4}
    out = []
    for r in rows:
        cells = [r[i].rjust(widths[i]) if i in right else r[i].ljust(widths[i]) for i in range(len(r) - 1)]
        out.append("  ".join(cells + [r[-1]]).rstrip())
    out.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(out)


def format_case(case: CaseResult) -> str:
    """The table of one case followed by its failures, warnings or error (pytest messages)."""
    text = [_render_table(_table_rows([case]))]
    text += [f"FAIL {m}" for m in case.failures]
    text += [f"warning: {m}" for m in case.warnings]
    text += [f"departure: {d}" for d in case.departures]
    if case.vacuous:
        text.append(f"FAIL vacuous comparison: {case.vacuous}")
    if case.error:
        text.append(f"ERROR {case.error}")
    refs = ", ".join(f"{r.role} seed {r.seed}: {r.status}" for r in case.references)
    if refs:
        text.append(f"references: {refs}")
    for what, path in case.images.items():
        text.append(f"{what:>9}: {path}")
    return "\n".join(text)


def format_table(result: CheckResult, *, show_images: bool = True) -> str:
    """The one table of a run (case, metric, value, limit, noise floor, verdict) and a summary.

    ``show_images=False`` leaves out the image paths (when they live in a scratch folder).
    """
    out = [f"suite {result.suite}", "", _render_table(_table_rows(result.cases)), ""]
    for c in result.cases:
        for m in c.failures:
            out.append(f"FAIL     {c.name}: {m}")
        for m in c.warnings:
            out.append(f"warning  {c.name}: {m}")
        for d in c.departures:
            out.append(f"departure {c.name}: {d}")
        if c.error:
            out.append(f"ERROR    {c.error}")
        for what, path in (c.images.items() if show_images else ()):
            out.append(f"images   {c.name}: {what} {path}")
    s = result.cache_stats
    if result.updated is not None:
        # one account of the references: the update rendered them, the check then read them (hits);
        # not "N rendered" followed by "0 rendered"
        u = result.updated
        extra = [f"{s['rendered']} more rendered by the check"] if s["rendered"] else []
        extra += [f"{s['corrupt']} corrupt entries re-rendered"] if s["corrupt"] else []
        extra += [f"{s['uncached']} uncached"] if s["uncached"] else []
        out.append(f"references updated ({u['mode']}) in cache {result.cache}: {len(u['rendered'])} rendered "
                   f"and published, {len(u['kept'])} kept; the check read {s['hits']} from the cache"
                   + "".join(f", {e}" for e in extra))
    else:
        out.append(f"cache {result.cache}: {s['hits']} hits, {s['rendered']} rendered, "
                   f"{s['corrupt']} corrupt entries re-rendered"
                   + (f", {s['uncached']} uncached" if s["uncached"] else ""))
    counts = (f"{len(result.cases)} case{'s' if len(result.cases) != 1 else ''}: "
              f"{sum(c.passed for c in result.cases)} passed, {len(result.failed)} failed, "
              f"{len(result.errors)} errors")
    nwarn = sum(len(c.warnings) for c in result.cases)
    out.append(f"{counts}, {nwarn} warning{'s' if nwarn != 1 else ''} ({result.seconds:.1f} s) "
               f"-> {result.status.upper()}")
    return "\n".join(out)
