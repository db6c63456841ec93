"""CI suite files: which scenes ``localshade check`` renders, how, and the error limits they must meet.

A suite is a TOML file.  Each ``[[case]]`` renders one scene with the local model and compares it
with a Mitsuba reference render; its ``[case.fail]`` limits decide the verdict (exit status 1 when
any is exceeded) and its ``[case.warn]`` limits only report.  A ``[defaults]`` table holds values
every case inherits.

Example
-------
.. code-block:: toml

    # ci.toml: paths are relative to this file's folder
    [defaults]
    model = "physical"          # local-model preset: "textbook" or "physical"
    spp = 16
    seed = 0
    resolution = "64x64"        # or [64, 64]; leave out to use the scene's own film size
    mask = ["coverage"]

    [defaults.fail]
    relmse = 0.05
    psnr = 30                   # psnr is "higher is better": the limit is a MINIMUM
    [defaults.fail.pixels]      # idiff-style: fail when more than 1 % of the pixels have
    abs = 0.01                  #   |Δ| > 0.01 and relΔ > 0.05
    rel = 0.05
    fraction = 0.01

    [[case]]
    name = "simple-phong"
    scene = "../shared/scenes/tutorials_simple/simple.xml"
    shading = "phong"
    specular = "blinn"
    # local-model overrides (localshade.local.config field names; dotted keys address one light)
    set = { specular_cosine = false, "attenuation.light1" = [1.0, 0.0, 0.1] }
    [case.warn]
    mae = 0.002

    [[case]]
    name = "spot-textbook"
    scene = "/abs/path/emitter_spot_no_texture.xml"
    model = "textbook"
    shadows = true
    unsupported = "mask"        # pixels of BSDFs with no Phong equivalent leave the metrics
    layers = ["beauty", "diffuse"]
    [case.fail]
    relmse = 0.2                # replaces the default relmse; psnr and pixels are inherited
    psnr = false                # `false` removes an inherited limit

Top level
---------
============  ===========================================================================
``defaults``  optional table: any case key except ``name``; every case inherits it
``case``      array of tables (``[[case]]``), at least one
============  ===========================================================================

Case keys
---------
===============  ==================  ===========================================================
key              type                meaning (default)
===============  ==================  ===========================================================
``name``         string, required    unique; used by ``-k`` and in reports
``description``  string              free text for reports (``""``)
``scene``        string, required    Mitsuba scene file, relative to the suite file's folder or
                                     absolute (``~`` expanded); must exist
``params``       table               scene ``$parameters`` passed to the loader, name → string,
                                     integer, float or boolean (``{}``)
``model``        string              local-model preset ``"textbook"`` | ``"physical"``
                                     (``"physical"``)
``shading``      string              ``"unlit"`` | ``"flat"`` | ``"gouraud"`` | ``"phong"``
                                     (``"phong"``)
``specular``     string              ``"phong"`` | ``"blinn"`` | ``"none"`` (the preset's)
``shadows``      boolean             shadow rays in the local model (the preset's)
``set``          table               local-model overrides ``KEY = value`` (``{}``); nested tables
                                     flatten to dotted keys (``set.a.b = 1`` ≡ ``"a.b" = 1``);
                                     checked later by :func:`localshade.local.config.apply_overrides`;
                                     ``shading``/``specular``/``shadows`` are refused here (use
                                     the case keys)
``spp``          integer ≥ 1         samples per pixel, both renders (the scene's own)
``seed``         integer ≥ 0         sampler seed, both renders, < 2³² (``0``)
``resolution``   ``"WxH"`` | [W, H]  film size, each ≥ 1 (the scene's own)
``integrator``   string              the reference's: ``"direct"`` | ``"path"`` (``"direct"``)
``unsupported``  string              BSDFs with no Phong equivalent: ``"error"`` | ``"mask"``
                                     (``"error"``); ``"mask"`` implies ``"unsupported"`` in mask
``layers``       array of strings    layers compared, each against every limit:
                                     ``beauty`` (the Frame's ``""`` layer), ``ambient``,
                                     ``diffuse``, ``specular``, ``albedo``, ``N``, ``P``,
                                     ``depth``, ``variance``, ``light_<id>`` (``["beauty"]``)
``mask``         array of strings    pixels left out of every metric: ``"coverage"`` (no
                                     geometry hit), ``"unsupported"`` (``[]``)
``fail``         table               limits whose violation fails the case (``{}``)
``warn``         table               limits whose violation is reported only (``{}``)
``ladder``       boolean             also run the exactness ladder against the case's reference
                                     and show it in reports; no verdict (``false``)
===============  ==================  ===========================================================

Limits (``fail`` and ``warn`` tables)
-------------------------------------
``METRIC = number`` for a metric of :mod:`localshade.measure.metrics`: ``mae``, ``rmse``, ``relmse``,
``smape``, ``max_abs``, ``p99_abs``, ``flip`` are "lower is better" — violated when the measured
value is **greater** than the limit; ``psnr`` (dB) is "higher is better" — violated when the
measured value is **less** than the limit.  Equality passes; a NaN measurement always violates.
Limits are finite and ≥ 0.  ``METRIC = false`` removes a limit inherited from ``[defaults]``.

``pixels = { abs = A, rel = R, fraction = F }`` is the idiff-style rule: violated when more than
the fraction ``F`` (0 ≤ F ≤ 1) of the (unmasked) pixels have both ``|Δ| > A`` and
``|Δ|/|r| > R`` in some channel — the fraction
``localshade.measure.metrics.fail_fraction(ref, test, abs_tol=A, rel_tol=R, mask=…)`` measures.
``fraction`` is required, ``abs`` and ``rel`` default to 0; ``pixels = false`` removes an
inherited rule.

Merging ``[defaults]``
----------------------
A case's own value wins.  ``fail``, ``warn`` (and their ``pixels``), ``set`` and ``params`` merge
key by key; every other key is replaced whole.

Errors
------
Every problem raises :class:`~localshade.errors.InputError` with a one-line message naming the
file, the case (``case 'name' (#2)``, or ``case #2`` when it has no usable name; ``#`` counts
``[[case]]`` tables from 1) or ``[defaults]``, and the key::

    ci.toml: case 'spot' (#2): key 'shading': 'phongg' is not one of 'unlit', 'flat',
    'gouraud', 'phong' (did you mean 'phong'?)

The API: :func:`load_suite` (a file), :func:`parse_suite` (text, for tests), :func:`select`
(``-k PATTERN``) and the frozen records :class:`Suite`, :class:`Case`, :class:`Thresholds`,
:class:`Limit`, :class:`PixelLimit`.
"""
from __future__ import annotations

import difflib
import fnmatch
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator, Mapping

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from localshade.errors import InputError

__all__ = [
    "METRICS", "HIGHER_IS_BETTER", "MODELS", "SHADINGS", "SPECULARS", "INTEGRATORS",
    "UNSUPPORTED", "MASKS", "LAYERS", "CASE_KEYS",
    "Limit", "PixelLimit", "Thresholds", "Case", "Suite",
    "load_suite", "parse_suite", "select",
]

#: Metric names a limit may use (keep in step with :mod:`localshade.measure.metrics`).
METRICS = ("mae", "rmse", "relmse", "smape", "psnr", "max_abs", "p99_abs", "flip")
#: Metrics for which a larger value is better: their limit is a minimum.
HIGHER_IS_BETTER = frozenset({"psnr"})
MODELS = ("textbook", "physical")
SHADINGS = ("unlit", "flat", "gouraud", "phong")
SPECULARS = ("phong", "blinn", "none")
INTEGRATORS = ("direct", "path")
UNSUPPORTED = ("error", "mask")
MASKS = ("coverage", "unsupported")
#: Layer names ``layers`` accepts, besides ``light_<id>``; ``beauty`` is the Frame's ``""`` layer.
LAYERS = ("beauty", "ambient", "diffuse", "specular", "albedo", "N", "P", "depth", "variance")
PIXEL_KEYS = ("abs", "rel", "fraction")
CASE_KEYS = ("name", "description", "scene", "params", "model", "shading", "specular", "shadows",
             "set", "spp", "seed", "resolution", "integrator", "unsupported", "layers", "mask",
             "fail", "warn", "ladder")
TOP_KEYS = ("defaults", "case")
#: ``set`` keys refused because a case key says the same thing.
_SET_RESERVED = {"model": "model", "preset": "model", "shading": "shading",
                 "specular": "specular", "shadows": "shadows"}
_U32 = 2 ** 32


# ---- records --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Limit:
    """One metric limit.  ``value`` is a maximum, except for metrics in :data:`HIGHER_IS_BETTER`
    (``psnr``), where it is a minimum."""

    metric: str
    value: float

    @property
    def higher_is_better(self) -> bool:
        return self.metric in HIGHER_IS_BETTER

    def violated(self, measured: float) -> bool:
        """True when ``measured`` breaks the limit: ``measured > value`` ("lower is better"), or
        ``measured < value`` for ``psnr``.  Equality passes; NaN always violates."""
        measured = float(measured)
        if math.isnan(measured):
            return True
        return measured < self.value if self.higher_is_better else measured > self.value

    def __str__(self) -> str:
        return f"{self.metric} {'>=' if self.higher_is_better else '<='} {self.value:g}"


@dataclass(frozen=True)
class PixelLimit:
    """The idiff-style rule: at most ``fraction`` of the pixels may have both ``|Δ| > abs`` and
    ``relΔ > rel``."""

    abs: float
    rel: float
    fraction: float

    def violated(self, exceeding_fraction: float) -> bool:
        """True when ``exceeding_fraction`` (the measured fraction of pixels with both
        ``|Δ| > abs`` and ``relΔ > rel``) is greater than ``fraction``; NaN always violates."""
        f = float(exceeding_fraction)
        return math.isnan(f) or f > self.fraction

    def __str__(self) -> str:
        return f"pixels(|Δ|>{self.abs:g} & relΔ>{self.rel:g}) <= {self.fraction:g}"


@dataclass(frozen=True)
class Thresholds:
    """The limits of one ``fail`` or ``warn`` table; empty when the table is absent."""

    limits: tuple[Limit, ...] = ()
    pixels: PixelLimit | None = None

    def __bool__(self) -> bool:
        return bool(self.limits) or self.pixels is not None

    @property
    def metrics(self) -> tuple[str, ...]:
        return tuple(lim.metric for lim in self.limits)

    def get(self, metric: str) -> Limit | None:
        return next((lim for lim in self.limits if lim.metric == metric), None)

    def violations(self, measured: Mapping[str, float],
                   pixel_fraction: float | None = None) -> list[str]:
        """Messages for the limits that ``measured`` (metric → value) breaks, e.g.
        ``"relmse 0.08 > 0.05"``.  A limited metric missing from ``measured`` raises KeyError;
        so does a pixel rule without ``pixel_fraction``."""
        out = []
        for lim in self.limits:
            if lim.metric not in measured:
                raise KeyError(f"no measured value for metric '{lim.metric}'")
            v = float(measured[lim.metric])
            if lim.violated(v):
                op = "<" if lim.higher_is_better else ">"
                out.append(f"{lim.metric} {v:.6g} {op} {lim.value:g}")
        if self.pixels is not None:
            if pixel_fraction is None:
                raise KeyError("no measured pixel fraction for the 'pixels' rule")
            if self.pixels.violated(pixel_fraction):
                out.append(f"{float(pixel_fraction):.6g} of pixels have |Δ|>{self.pixels.abs:g} "
                           f"and relΔ>{self.pixels.rel:g} > {self.pixels.fraction:g}")
        return out


@dataclass(frozen=True)
class Case:
    """One ``[[case]]`` with ``[defaults]`` merged in and every value resolved.

    ``scene`` is absolute; ``resolution`` is ``(width, height)`` or None for the scene's own;
    ``spp`` None is the scene's own sample count; ``specular``/``shadows`` None are the preset's.
    ``overrides`` is the TOML ``set`` table (dotted key → value).  ``index`` counts ``[[case]]``
    tables from 1.  The dict fields take no part in hashing.
    """

    name: str
    scene: Path
    index: int = 0
    description: str = ""
    model: str = "physical"
    shading: str = "phong"
    specular: str | None = None
    shadows: bool | None = None
    spp: int | None = None
    seed: int = 0
    resolution: tuple[int, int] | None = None
    integrator: str = "direct"
    unsupported: str = "error"
    params: dict = field(default_factory=dict, hash=False)
    overrides: dict = field(default_factory=dict, hash=False)
    layers: tuple[str, ...] = ("beauty",)
    mask: tuple[str, ...] = ()
    fail: Thresholds = Thresholds()
    warn: Thresholds = Thresholds()
    ladder: bool = False

    @property
    def metrics(self) -> tuple[str, ...]:
        """Every metric a ``fail`` or ``warn`` limit names, in :data:`METRICS` order."""
        used = set(self.fail.metrics) | set(self.warn.metrics)
        return tuple(m for m in METRICS if m in used)

    def override_strings(self) -> list[str]:
        """``overrides`` as ``KEY=VALUE`` strings (booleans ``true``/``false``, arrays
        comma-separated, arrays of arrays ``a,b;c,d``), the form the CLI's ``--set`` takes.
        :func:`localshade.local.config.apply_overrides` also takes ``overrides`` itself."""
        return [f"{k}={_format_value(v)}" for k, v in self.overrides.items()]


@dataclass(frozen=True)
class Suite:
    """A parsed suite file: its absolute path and its cases in file order."""

    path: Path
    cases: tuple[Case, ...]

    def __iter__(self) -> Iterator[Case]:
        return iter(self.cases)

    def __len__(self) -> int:
        return len(self.cases)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cases)

    def case(self, name: str) -> Case:
        for c in self.cases:
            if c.name == name:
                return c
        raise KeyError(name)


# ---- message helpers ------------------------------------------------------------------------

def _show(v: object, limit: int = 60) -> str:
    """A value as it reads in a one-line message."""
    if isinstance(v, bool):
        s = "true" if v else "false"
    elif isinstance(v, dict):
        s = "a table"
    else:
        s = repr(v)
    return s if len(s) <= limit else s[: limit - 3] + "..."


def _toml_type(v: object) -> str:
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, int):
        return "integer"
    if isinstance(v, float):
        return "float"
    if isinstance(v, str):
        return "string"
    if isinstance(v, list):
        return "array"
    if isinstance(v, dict):
        return "table"
    return type(v).__name__  # datetime, date, time


def _suggest(word: object, choices: Iterable[str]) -> str:
    if not isinstance(word, str):
        return ""
    choices = list(choices)
    lower = {c.lower(): c for c in choices}
    if word.lower() in lower:
        return f" (did you mean '{lower[word.lower()]}'?)"
    close = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _one_of(choices: Iterable[str]) -> str:
    return ", ".join(f"'{c}'" for c in choices)


def _format_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        sep = ";" if any(isinstance(x, list) for x in v) else ","
        return sep.join(_format_value(x) for x in v)
    return str(v)


class _Where:
    """Builds errors for one table of one file: ``file: case 'x' (#2): key 'k': problem``."""

    def __init__(self, path: Path, label: str):
        self.path = path
        self.label = label

    def error(self, key: str | None, problem: str) -> InputError:
        if key is None:
            return InputError(self.path, f"{self.label}: {problem}")
        return InputError(self.path, f"{self.label}: key {_show(key)}: {problem}")


# ---- value validators (each returns the normalised value) ------------------------------------

def _string(w: _Where, key: str, v: object, *, nonempty: bool = False) -> str:
    if not isinstance(v, str):
        raise w.error(key, f"must be a string, got {_toml_type(v)} {_show(v)}")
    if nonempty and not v.strip():
        raise w.error(key, "must not be empty")
    if any(ord(ch) < 32 or ord(ch) == 127 for ch in v):
        raise w.error(key, f"must not contain control characters, got {_show(v)}")
    return v


def _enum(w: _Where, key: str, v: object, choices: tuple[str, ...]) -> str:
    if not isinstance(v, str):
        raise w.error(key, f"must be a string, one of {_one_of(choices)}; got {_toml_type(v)} {_show(v)}")
    if v not in choices:
        raise w.error(key, f"{_show(v)} is not one of {_one_of(choices)}{_suggest(v, choices)}")
    return v


def _boolean(w: _Where, key: str, v: object) -> bool:
    if not isinstance(v, bool):
        raise w.error(key, f"must be a boolean (true or false), got {_toml_type(v)} {_show(v)}")
    return v


def _integer(w: _Where, key: str, v: object, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise w.error(key, f"must be an integer >= {lo}, got {_toml_type(v)} {_show(v)}")
    if v < lo:
        raise w.error(key, f"must be an integer >= {lo}, got {v}")
    if v >= hi:
        raise w.error(key, f"must be less than 2^32, got {v}")
    return v


_RES = re.compile(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*")


def _resolution(w: _Where, key: str, v: object) -> tuple[int, int]:
    wh: tuple[object, object]
    if isinstance(v, str):
        m = _RES.fullmatch(v)
        if not m:
            raise w.error(key, f"must be \"WxH\" (e.g. \"64x48\") or [W, H], got {_show(v)}")
        wh = (int(m.group(1)), int(m.group(2)))
    elif isinstance(v, list):
        if len(v) != 2 or any(isinstance(x, bool) or not isinstance(x, int) for x in v):
            raise w.error(key, f"must be [W, H] with two integers, got {_show(v)}")
        wh = (v[0], v[1])
    else:
        raise w.error(key, f"must be \"WxH\" or [W, H], got {_toml_type(v)} {_show(v)}")
    for name, n in zip(("width", "height"), wh):
        if not 1 <= n < _U32:  # type: ignore[operator]
            raise w.error(key, f"{name} must be an integer >= 1, got {n}")
    return wh  # type: ignore[return-value]


def _names(w: _Where, key: str, v: object, valid: tuple[str, ...], *,
           extra: re.Pattern | None = None, what: str) -> tuple[str, ...]:
    if not isinstance(v, list):
        raise w.error(key, f"must be an array of {what} names, e.g. [{_one_of(valid[:2])}]; "
                           f"got {_toml_type(v)} {_show(v)}")
    out: list[str] = []
    for i, item in enumerate(v):
        if not isinstance(item, str):
            raise w.error(key, f"item {i + 1} must be a string, got {_toml_type(item)} {_show(item)}")
        if item not in valid and not (extra is not None and extra.fullmatch(item)):
            more = " or 'light_<id>'" if extra is not None else ""
            raise w.error(key, f"{_show(item)} is not one of {_one_of(valid)}{more}"
                               f"{_suggest(item, valid)}")
        if item in out:
            raise w.error(key, f"{_show(item)} is listed twice")
        out.append(item)
    return tuple(out)


_LIGHT_LAYER = re.compile(r"light_[A-Za-z0-9_]+")
_PARAM_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_SCALARS = (str, int, float, bool)


def _table(w: _Where, key: str, v: object) -> dict:
    if not isinstance(v, dict):
        raise w.error(key, f"must be a table, got {_toml_type(v)} {_show(v)}")
    return v


def _params(w: _Where, key: str, v: object) -> dict:
    out = {}
    for k, x in _table(w, key, v).items():
        if not _PARAM_NAME.fullmatch(k):
            raise w.error(f"{key}.{k}", "scene parameter names are letters, digits and '_'")
        if not isinstance(x, _SCALARS):
            raise w.error(f"{key}.{k}", f"must be a string, integer, float or boolean, "
                                        f"got {_toml_type(x)} {_show(x)}")
        out[k] = x
    return out


_MAX_DEPTH = 8


def _plain(x: object, depth: int = 0) -> bool:
    """A scalar, or an array of scalars and arrays (e.g. flap planes [[A, B, C, D], ...])."""
    if isinstance(x, list):
        return depth < _MAX_DEPTH and all(_plain(y, depth + 1) for y in x)
    return isinstance(x, _SCALARS)


def _overrides(w: _Where, key: str, v: object) -> dict:
    out: dict = {}

    def walk(prefix: str, table: dict, depth: int = 0) -> None:
        if depth > _MAX_DEPTH:
            raise w.error(f"{key}.{prefix[:-1]}", f"tables nested more than {_MAX_DEPTH} deep")
        for k, x in table.items():
            if not k or not k.strip():
                raise w.error(f"{key}.{prefix}{k}", "override keys must not be empty")
            full = f"{prefix}{k}"
            if isinstance(x, dict):
                walk(full + ".", x, depth + 1)
                continue
            if full in _SET_RESERVED:
                raise w.error(f"{key}.{full}", f"use the case key '{_SET_RESERVED[full]}' instead")
            if not _plain(x):
                raise w.error(f"{key}.{full}", f"must be a string, number, boolean or an array of "
                                               f"them (nested at most {_MAX_DEPTH} deep), "
                                               f"got {_toml_type(x)} {_show(x)}")
            if full in out:
                raise w.error(f"{key}.{full}", "given twice (as a dotted key and a nested table)")
            out[full] = x

    walk("", _table(w, key, v))
    return out


def _number(w: _Where, key: str, v: object, *, hi: float | None = None) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise w.error(key, f"must be a number >= 0, got {_toml_type(v)} {_show(v)}")
    x = float(v)
    if math.isnan(x):
        raise w.error(key, "must be a number, got nan")
    if math.isinf(x):
        raise w.error(key, f"must be finite, got {_show(v)}")
    if x < 0:
        raise w.error(key, f"must be >= 0, got {v}")
    if hi is not None and x > hi:
        raise w.error(key, f"must be between 0 and {hi:g}, got {v}")
    return x


def _limits(w: _Where, key: str, v: object) -> dict:
    """``fail``/``warn``: metric → float or None (``false``: drop); ``pixels`` → partial dict or None."""
    valid = METRICS + ("pixels",)
    out: dict = {}
    for k, x in _table(w, key, v).items():
        sub = f"{key}.{k}"
        if k not in valid:
            raise w.error(sub, f"unknown metric; limits take {_one_of(valid)}{_suggest(k, valid)}")
        if x is False:
            out[k] = None
        elif k == "pixels":
            if not isinstance(x, dict):
                raise w.error(sub, f"must be a table {{abs = .., rel = .., fraction = ..}} or false, "
                                   f"got {_toml_type(x)} {_show(x)}")
            px = {}
            for pk, pv in x.items():
                if pk not in PIXEL_KEYS:
                    raise w.error(f"{sub}.{pk}", f"unknown key; pixels takes {_one_of(PIXEL_KEYS)}"
                                                 f"{_suggest(pk, PIXEL_KEYS)}")
                px[pk] = _number(w, f"{sub}.{pk}", pv, hi=1.0 if pk == "fraction" else None)
            out[k] = px
        else:
            if x is True:
                raise w.error(sub, "must be a number (or false to remove an inherited limit), got true")
            out[k] = _number(w, sub, x)
    return out


def _validate(w: _Where, raw: dict, base: Path, *, defaults: bool) -> dict:
    """Check one ``[[case]]`` or ``[defaults]`` table; return its keys normalised."""
    out: dict = {}
    for key, v in raw.items():
        if key not in CASE_KEYS:
            hint = _suggest(key, CASE_KEYS)
            raise w.error(key, "unknown key" + (hint or f"; valid keys: {', '.join(CASE_KEYS)}"))
        if key == "name":
            if defaults:
                raise w.error(key, "cannot have a default (every case needs its own name)")
            out[key] = _string(w, key, v, nonempty=True)
        elif key == "description":
            out[key] = _string(w, key, v)
        elif key == "scene":
            s = _string(w, key, v, nonempty=True)
            out[key] = Path(os.path.abspath(base / Path(s).expanduser()))
        elif key == "params":
            out[key] = _params(w, key, v)
        elif key == "model":
            out[key] = _enum(w, key, v, MODELS)
        elif key == "shading":
            out[key] = _enum(w, key, v, SHADINGS)
        elif key == "specular":
            out[key] = _enum(w, key, v, SPECULARS)
        elif key in ("shadows", "ladder"):
            out[key] = _boolean(w, key, v)
        elif key == "set":
            out[key] = _overrides(w, key, v)
        elif key == "spp":
            out[key] = _integer(w, key, v, 1, _U32)
        elif key == "seed":
            out[key] = _integer(w, key, v, 0, _U32)
        elif key == "resolution":
            out[key] = _resolution(w, key, v)
        elif key == "integrator":
            out[key] = _enum(w, key, v, INTEGRATORS)
        elif key == "unsupported":
            out[key] = _enum(w, key, v, UNSUPPORTED)
        elif key == "layers":
            out[key] = _names(w, key, v, LAYERS, extra=_LIGHT_LAYER, what="layer")
            if not out[key]:
                raise w.error(key, "must name at least one layer")
        elif key == "mask":
            out[key] = _names(w, key, v, MASKS, what="mask")
        elif key in ("fail", "warn"):
            out[key] = _limits(w, key, v)
    return out


# ---- merging and resolving -------------------------------------------------------------------

def _merge(defaults: dict, case: dict) -> dict:
    out = dict(defaults)
    for key, v in case.items():
        if key in ("set", "params") and key in out:
            out[key] = {**out[key], **v}
        elif key in ("fail", "warn") and key in out:
            merged = dict(out[key])
            for k, x in v.items():
                if k == "pixels" and x is not None and isinstance(merged.get(k), dict):
                    merged[k] = {**merged[k], **x}
                else:
                    merged[k] = x
            out[key] = merged
        else:
            out[key] = v
    return out


def _thresholds(w: _Where, key: str, table: dict | None) -> Thresholds:
    if not table:
        return Thresholds()
    limits = tuple(Limit(m, table[m]) for m in METRICS if table.get(m) is not None)
    px = table.get("pixels")
    pixels = None
    if px is not None:
        if "fraction" not in px:
            raise w.error(f"{key}.pixels", "needs 'fraction' (the largest allowed fraction of "
                                           "pixels exceeding both abs and rel, 0..1)")
        pixels = PixelLimit(abs=px.get("abs", 0.0), rel=px.get("rel", 0.0), fraction=px["fraction"])
    return Thresholds(limits, pixels)


def _resolve(w: _Where, index: int, v: dict) -> Case:
    if "name" not in v:
        raise w.error("name", "missing (every case needs a unique name)")
    if "scene" not in v:
        raise w.error("scene", "missing (the Mitsuba scene file to render)")
    scene: Path = v["scene"]
    try:
        exists, is_file = scene.exists(), scene.is_file()
    except OSError as exc:  # e.g. a name too long for the file system
        raise w.error("scene", f"cannot use '{scene}' ({exc.strerror or exc})") from None
    if not exists:
        raise w.error("scene", f"scene file '{scene}' not found")
    if not is_file:
        raise w.error("scene", f"'{scene}' is not a file")
    unsupported = v.get("unsupported", "error")
    mask = v.get("mask", ())
    if unsupported == "mask" and "unsupported" not in mask:
        mask = tuple(mask) + ("unsupported",)
    return Case(
        name=v["name"], scene=scene, index=index,
        description=v.get("description", ""),
        model=v.get("model", "physical"),
        shading=v.get("shading", "phong"),
        specular=v.get("specular"),
        shadows=v.get("shadows"),
        spp=v.get("spp"),
        seed=v.get("seed", 0),
        resolution=v.get("resolution"),
        integrator=v.get("integrator", "direct"),
        unsupported=unsupported,
        params=dict(v.get("params", {})),
        overrides=dict(v.get("set", {})),
        layers=tuple(v.get("layers", ("beauty",))),
        mask=tuple(mask),
        fail=_thresholds(w, "fail", v.get("fail")),
        warn=_thresholds(w, "warn", v.get("warn")),
        ladder=bool(v.get("ladder", False)),
    )


# ---- entry points ----------------------------------------------------------------------------

_TOML_POS = re.compile(r"\s*\(at (line \d+, column \d+|end of document)\)\s*$")


def _loads(text: str, path: Path) -> dict:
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


def parse_suite(text: str, path: str | os.PathLike) -> Suite:
    """Parse suite ``text`` as if read from ``path`` (relative scenes resolve against its folder).

    Raises :class:`InputError` for anything wrong (see the module docstring).
    """
    path = Path(os.path.abspath(path))
    base = path.parent
    data = _loads(text, path)

    for key in data:
        if key not in TOP_KEYS:
            hint = _suggest(key, TOP_KEYS)
            if not hint and key in CASE_KEYS:
                hint = " (case keys go inside [[case]] or [defaults])"
            raise InputError(path, f"unknown top-level key {_show(key)}{hint or '; valid: defaults, case'}")

    defaults: dict = {}
    if "defaults" in data:
        raw = data["defaults"]
        if not isinstance(raw, dict):
            raise InputError(path, f"'defaults' must be a table ([defaults]), got {_toml_type(raw)}")
        defaults = _validate(_Where(path, "[defaults]"), raw, base, defaults=True)

    raw_cases = data.get("case")
    if raw_cases is None:
        raise InputError(path, "no cases: add at least one [[case]] table with name and scene")
    if isinstance(raw_cases, dict):
        raise InputError(path, "'case' must be an array of tables: write [[case]], not [case]")
    if not isinstance(raw_cases, list) or not raw_cases:
        raise InputError(path, "'case' must be a non-empty array of tables ([[case]])")

    cases: list[Case] = []
    seen: dict[str, int] = {}
    for i, raw in enumerate(raw_cases, start=1):
        w = _Where(path, f"case #{i}")
        if not isinstance(raw, dict):
            raise w.error(None, f"must be a table ([[case]]), got {_toml_type(raw)} {_show(raw)}")
        name = raw.get("name")
        if isinstance(name, str) and name.strip():
            w = _Where(path, f"case {_show(name)} (#{i})")
        own = _validate(w, raw, base, defaults=False)
        case = _resolve(w, i, _merge(defaults, own))
        if case.name in seen:
            raise w.error("name", f"duplicate name {_show(case.name)} (also case #{seen[case.name]})")
        seen[case.name] = i
        cases.append(case)
    return Suite(path=path, cases=tuple(cases))


def load_suite(path: str | os.PathLike) -> Suite:
    """Read and parse the suite file ``path``."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "no such suite file")
    if path.is_dir():
        raise InputError(path, "is a folder, not a suite file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(path, f"cannot read suite file ({exc.strerror or exc})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(path, f"not UTF-8 text (byte {exc.start}): TOML files are UTF-8") from None
    return parse_suite(text, path)


def select(suite: Suite, pattern: str | Iterable[str] | None) -> Suite:
    """The cases whose names match ``pattern`` (``-k``), in file order.

    A pattern with ``*``, ``?`` or ``[`` is an fnmatch glob matched against the whole name;
    any other pattern matches as a substring.  Matching ignores case.  Several patterns
    (a list, e.g. from repeated ``-k``) select the union.  None or an empty list selects all.
    A pattern that matches no case raises :class:`InputError`.
    """
    if pattern is None:
        return suite
    patterns = [pattern] if isinstance(pattern, str) else list(pattern)
    if not patterns:
        return suite
    keep: set[str] = set()
    for pat in patterns:
        p = pat.lower()
        if any(ch in p for ch in "*?["):
            hit = {c.name for c in suite.cases if fnmatch.fnmatchcase(c.name.lower(), p)}
        else:
            hit = {c.name for c in suite.cases if p in c.name.lower()}
        if not hit:
            names = ", ".join(suite.names[:12]) + (", ..." if len(suite) > 12 else "")
            raise InputError("-k", f"pattern {_show(pat)} matches no case in {suite.path.name} "
                                   f"(cases: {names})")
        keep |= hit
    return Suite(path=suite.path, cases=tuple(c for c in suite.cases if c.name in keep))
