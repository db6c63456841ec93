"""Errors that localshade raises for bad input.

Library code raises :class:`InputError` (or a subclass); only the CLI turns it into a one-line
message on stderr and exit status 2.
"""
from __future__ import annotations

import os


class InputError(Exception):
    """Bad input from the user: a file, a parameter or a combination of options.

    The message always names *where* (a file, a scene object, a CLI option or a config key)
    and *what* is wrong, so that it reads well on one line::

        scene.xml: shape 'floor' uses BSDF 'dielectric', which has no Phong equivalent ...
    """

    def __init__(self, where: str | os.PathLike | None, problem: str):
        self.where = None if where is None else _one_line(os.fspath(where))
        self.problem = _one_line(str(problem))
        super().__init__(f"{self.where}: {self.problem}" if self.where else self.problem)


def _one_line(text: str) -> str:
    """Escape line breaks and other control characters (a key or a path may contain them), so
    that every message stays on one line."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else ascii(c)[1:-1] for c in text)


class UnsupportedError(InputError):
    """A scene object the local model cannot represent (e.g. a dielectric BSDF)."""


class RuntimeSetupError(RuntimeError):
    """The runtime cannot start (no working libLLVM, no usable Mitsuba variant)."""
