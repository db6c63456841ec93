"""The TOML schema helper shared by suite files (:mod:`localshade.ci.suite`) and study files
(:mod:`localshade.study.grid`): reading, type names, one-line messages, did-you-mean, and the
value validators.

Every validator takes a :class:`Where` (the file and the table being read), the key and the raw
value, and returns the normalised value or raises :class:`~localshade.errors.InputError` whose
one line names the file, the table, the key and the problem::

    ci.toml: case 'spot' (#2): key 'shading': 'phongg' is not one of 'unlit', 'flat', 'gouraud',
    'phong' (did you mean 'phong'?)

Bounds that hold everywhere (spp, seed, resolution) are not restated here: :meth:`Where.checked`
calls the function that states them (:func:`localshade.limits.check_spp`, ...) and re-labels its
error with the file, table and key.
"""
from __future__ import annotations

import difflib
import math
import os
import re
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from localshade.errors import InputError

__all__ = ["Where", "read_toml", "loads", "toml_type", "show", "show_value", "suggest", "one_of", "flatten",
           "string", "enum", "boolean", "number", "names", "table", "override_value", "SCALARS", "MAX_DEPTH"]

#: The TOML scalar types (as Python types) a scene parameter or override may take.
SCALARS = (str, int, float, bool)


# ---- words for messages ----------------------------------------------------------------------

def toml_type(v: object) -> str:
    """The TOML name of ``v``'s type (``boolean``, ``integer``, ``float``, ``string``, ``array``,
    ``table``; datetimes by their Python name)."""
    return {bool: "boolean", int: "integer", float: "float", str: "string", list: "array",
            dict: "table"}.get(type(v), type(v).__name__)


def show(v: object, limit: int = 60) -> str:
    """A value as it reads in a one-line message (TOML booleans, ``a table``, else ``repr``)."""
    if isinstance(v, bool):
        s = "true" if v else "false"
    elif isinstance(v, dict):
        s = "a table"
    else:
        s = repr(v)
    return s if len(s) <= limit else s[: limit - 3] + "..."


def show_value(v: object) -> str:
    """A grid or override value as a label shows it: ``true``, ``1,0,0.1``, ``0.3``."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return ",".join(show_value(x) for x in v)
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def suggest(word: object, choices: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest choice (case-insensitive first), else ``""``."""
    choices = list(choices)
    if not isinstance(word, str) or not choices:
        return ""
    lower = {c.lower(): c for c in choices}
    if word.lower() in lower:
        return f" (did you mean '{lower[word.lower()]}'?)"
    close = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def one_of(choices: Iterable[str]) -> str:
    """``'a', 'b', 'c'``."""
    return ", ".join(f"'{c}'" for c in choices)


def flatten(tbl: Mapping, prefix: str = "") -> list[tuple[str, Any]]:
    """Nested TOML tables → dotted keys (``set.attenuation.key``), in file order."""
    out: list[tuple[str, Any]] = []
    for k, v in tbl.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out += flatten(v, key + ".")
        else:
            out.append((key, v))
    return out


class Where:
    """Builds the errors of one table of one file.

    ``colon=True`` (suites): ``file: case 'x' (#2): key 'k': problem``; ``colon=False``
    (studies): ``file: [study] key 'k': problem``.
    """

    def __init__(self, path: str | os.PathLike, label: str, *, colon: bool = True):
        self.path = Path(path)
        self.label = label
        self.colon = colon

    def error(self, key: str | None, problem: str) -> InputError:
        if key is None:
            return InputError(self.path, f"{self.label}: {problem}")
        sep = ": " if self.colon else " "
        return InputError(self.path, f"{self.label}{sep}key {show(key)}: {problem}")

    def checked(self, key: str, fn: Callable[..., Any], *args, **kwargs) -> Any:
        """``fn(*args, **kwargs)``, its :class:`InputError` re-labelled with this file, table and key."""
        try:
            return fn(*args, **kwargs)
        except InputError as exc:
            raise self.error(key, exc.problem) from None


# ---- reading ---------------------------------------------------------------------------------

_TOML_POS = re.compile(r"\s*\(at (line \d+, column \d+|end of document)\)\s*$")


def loads(text: str, path: str | os.PathLike) -> dict:
    """Parse TOML ``text`` read from ``path``; a syntax error is one line with its position."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else "invalid TOML"
        m = _TOML_POS.search(msg)
        if not m:
            raise InputError(path, f"malformed TOML: {msg}") from None
        at = m.group(1)
        if at == "end of document":
            last = text.rsplit("\n", 1)[-1]
            at = f"line {text.count(chr(10)) + 1}, column {len(last) + 1} (end of document)"
        raise InputError(path, f"malformed TOML at {at}: {msg[: m.start()].strip()}") from None
    except RecursionError:
        raise InputError(path, "malformed TOML: values nested too deeply") from None


def read_toml(path: str | os.PathLike, what: str) -> tuple[str, dict]:
    """Read the UTF-8 TOML file ``path`` (a ``what``: "suite file", "study file"); return
    ``(text, document)``."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, f"no such {what}")
    if path.is_dir():
        raise InputError(path, f"is a folder, not a {what}")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(path, f"cannot read {what} ({exc.strerror or exc})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(path, f"not UTF-8 text (byte {exc.start}): TOML files are UTF-8") from None
    return text, loads(text, path)


# ---- value validators (each returns the normalised value) ------------------------------------

def string(w: Where, key: str, v: object, *, nonempty: bool = False) -> str:
    """A string without control characters (``nonempty``: not blank)."""
    if not isinstance(v, str):
        raise w.error(key, f"must be a string, got {toml_type(v)} {show(v)}")
    if nonempty and not v.strip():
        raise w.error(key, "must not be empty")
    if any(ord(ch) < 32 or ord(ch) == 127 for ch in v):
        raise w.error(key, f"must not contain control characters, got {show(v)}")
    return v


def enum(w: Where, key: str, v: object, choices: tuple[str, ...]) -> str:
    """One of ``choices`` (with a did-you-mean)."""
    if not isinstance(v, str):
        raise w.error(key, f"must be a string, one of {one_of(choices)}; got {toml_type(v)} {show(v)}")
    if v not in choices:
        raise w.error(key, f"{show(v)} is not one of {one_of(choices)}{suggest(v, choices)}")
    return v


def _typed(w: Where, key: str, v: object, ok: bool, what: str):
    if not ok:
        raise w.error(key, f"must be {what}, got {toml_type(v)} {show(v)}")
    return v


def boolean(w: Where, key: str, v: object) -> bool:
    """``true`` or ``false``."""
    return _typed(w, key, v, isinstance(v, bool), "a boolean (true or false)")


def number(w: Where, key: str, v: object, *, hi: float | None = None) -> float:
    """A finite number ≥ 0 (≤ ``hi`` when given); NaN, ±inf and negatives are refused."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise w.error(key, f"must be a number >= 0, got {toml_type(v)} {show(v)}")
    x = float(v)
    if math.isnan(x):
        raise w.error(key, "must be a number, got nan")
    if math.isinf(x):
        raise w.error(key, f"must be finite, got {show(v)}")
    if x < 0:
        raise w.error(key, f"must be >= 0, got {v}")
    if hi is not None and x > hi:
        raise w.error(key, f"must be between 0 and {hi:g}, got {v}")
    return x


def table(w: Where, key: str, v: object) -> dict:
    """A TOML table."""
    return _typed(w, key, v, isinstance(v, dict), "a table")


def names(w: Where, key: str, v: object, valid: tuple[str, ...], *,
          extra: re.Pattern | None = None, what: str) -> tuple[str, ...]:
    """An array of distinct names from ``valid`` (or matching ``extra``, e.g. ``light_<id>``)."""
    if not isinstance(v, list):
        raise w.error(key, f"must be an array of {what} names, e.g. [{one_of(valid[:2])}]; "
                           f"got {toml_type(v)} {show(v)}")
    out: list[str] = []
    for i, item in enumerate(v):
        if not isinstance(item, str):
            raise w.error(key, f"item {i + 1} must be a string, got {toml_type(item)} {show(item)}")
        if item not in valid and not (extra is not None and extra.fullmatch(item)):
            more = " or 'light_<id>'" if extra is not None else ""
            raise w.error(key, f"{show(item)} is not one of {one_of(valid)}{more}{suggest(item, valid)}")
        if item in out:
            raise w.error(key, f"{show(item)} is listed twice")
        out.append(item)
    return tuple(out)


#: How deep arrays of arrays (flap planes ``[[A, B, C, D], ...]``) and ``set`` tables may nest.
MAX_DEPTH = 8


def _array_ok(x: object, depth: int) -> bool:
    if isinstance(x, list):
        return depth < MAX_DEPTH and all(_array_ok(y, depth + 1) for y in x)
    return isinstance(x, (int, float, str)) and not isinstance(x, bool)


def override_value(w: Where, key: str, x: object) -> object:
    """A local-model override value: a scalar (string, number, boolean), or an array of numbers
    or strings, nested at most :data:`MAX_DEPTH` deep.  Booleans inside arrays are refused
    (``attenuation = [true, false, false]`` is no attenuation triple); non-finite numbers too."""
    if isinstance(x, SCALARS):
        ok = not (isinstance(x, float) and not math.isfinite(x))
    else:
        ok = isinstance(x, list) and _array_ok(x, 1)
        ok = ok and all(math.isfinite(y) for y in _leaves(x) if isinstance(y, float))
    if not ok:
        raise w.error(key, f"must be a string, number, boolean or an array of numbers or strings "
                           f"(nested at most {MAX_DEPTH} deep, finite, no booleans inside), "
                           f"got {toml_type(x)} {show(x)}")
    return x


def _leaves(x):
    if isinstance(x, list):
        for y in x:
            yield from _leaves(y)
    else:
        yield x
