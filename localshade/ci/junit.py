"""JUnit XML of a ``localshade check`` run: one ``<testsuite>`` named after the suite file, one
``<testcase>`` per case; ``<failure type="localshade.threshold">`` for violated ``fail`` limits and
vacuous comparisons, ``<error type="localshade.InputError">`` (or the class of what raised) for a
case that could not run; the case's text (table, departures, warnings) in ``<system-out>``."""
from __future__ import annotations

import os
import platform
import time
import xml.etree.ElementTree as ET
from pathlib import Path

from localshade.io import atomic
from localshade.ci.results import ERROR, FAIL, CheckResult
from localshade.ci.table import format_case

__all__ = ["to_junit", "write_junit", "error_type"]


def error_type(case) -> str:
    """The JUnit ``<error type=…>`` of an errored case: ``localshade.InputError`` for bad input,
    ``localshade.<Class>`` for what else raised (shared with the pytest plugin)."""
    return f"localshade.{case.error_type or 'InputError'}"


def to_junit(result: CheckResult) -> str:
    """The run as JUnit XML: one ``<testsuite>`` named after the suite file, one ``<testcase>`` per
    case, ``<failure>`` for violated fail limits, ``<error>`` for bad input, the case's table in
    ``<system-out>``."""
    stem = Path(result.suite).name.removesuffix(".toml")
    root = ET.Element("testsuites", name="localshade check", tests=str(len(result.cases)),
                      failures=str(len(result.failed)), errors=str(len(result.errors)),
                      time=f"{result.seconds:.3f}")
    ts = ET.SubElement(root, "testsuite", name=stem, tests=str(len(result.cases)),
                       failures=str(len(result.failed)), errors=str(len(result.errors)), skipped="0",
                       time=f"{result.seconds:.3f}", hostname=platform.node(),
                       timestamp=time.strftime("%Y-%m-%dT%H:%M:%S"))
    props = ET.SubElement(ts, "properties")
    s = result.cache_stats
    for k, v in [("suite", result.suite), ("cache", result.cache), *sorted((f"version.{k}", str(v))
                                                                        for k, v in result.versions.items()),
                 ("cache.hits", s["hits"]), ("cache.rendered", s["rendered"]), ("cache.corrupt", s["corrupt"])]:
        ET.SubElement(props, "property", name=k, value=str(v))
    for c in result.cases:
        tc = ET.SubElement(ts, "testcase", classname=f"localshade.{stem}", name=c.name,
                           time=f"{c.seconds:.3f}", file=c.scene)
        if c.departures:
            tprops = ET.SubElement(tc, "properties")
            for d in c.departures:
                ET.SubElement(tprops, "property", name="departure", value=d)
        if c.status == FAIL:
            el = ET.SubElement(tc, "failure", message="; ".join(c.failures), type="localshade.threshold")
            el.text = format_case(c)
        elif c.status == ERROR:
            el = ET.SubElement(tc, "error", message=c.error or "error", type=error_type(c))
            el.text = c.error
        out = ET.SubElement(tc, "system-out")
        out.text = format_case(c)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def write_junit(result: CheckResult, path: str | os.PathLike) -> None:
    """Write :func:`to_junit` to ``path`` atomically."""
    atomic.write_text(path, to_junit(result))
