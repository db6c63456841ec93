"""Departure and warning lines on stderr, and ``--strict`` (``docs/design.md`` §6).

Every rendering and measuring subcommand prints each departure of the local model as one stderr
line ``departure: <object>: <detail> (<why>)`` and each warning as ``warning: <text>``.  With
``--strict`` any of them is bad input instead: exit 2 with one line naming how many and the first,
and no output file is written.
"""
from __future__ import annotations

import sys

from localshade.errors import InputError

STRICT_HELP = "treat any departure of the local model (or warning) as an error: exit 2, one line, no output"


def add_strict(p) -> None:
    p.add_argument("--strict", action="store_true", help=STRICT_HELP)


def report(where, departure_lines: list[str], warnings: list[str] = (), *, strict: bool = False) -> None:
    """Print the lines on stderr, or with ``strict`` raise :class:`InputError` if there are any."""
    departure_lines, warnings = list(departure_lines), list(warnings)
    if strict and (departure_lines or warnings):
        parts = []
        if departure_lines:
            parts.append(f"{len(departure_lines)} departure(s)")
        if warnings:
            parts.append(f"{len(warnings)} warning(s)")
        first = (departure_lines or [f"warning: {w}" for w in warnings])[0]
        raise InputError(where, f"--strict: {' and '.join(parts)} from an exact reproduction (first: {first}); "
                                "run without --strict to see them all")
    for line in departure_lines:
        print(line, file=sys.stderr)
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
