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
        self.where = None if where is None else os.fspath(where)
        self.problem = problem
        super().__init__(f"{self.where}: {problem}" if self.where else problem)


class UnsupportedError(InputError):
    """A scene object the local model cannot represent (e.g. a dielectric BSDF)."""


class RuntimeSetupError(RuntimeError):
    """The runtime cannot start (no working libLLVM, no usable Mitsuba variant)."""
