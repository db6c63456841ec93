"""CI suite files: which scenes ``localshade check`` renders, how, and the error limits they must meet.

A suite is a TOML file.  Each ``[[case]]`` renders one scene with the local model and compares it
with a Mitsuba reference render; its ``[case.fail]`` limits decide the verdict (exit status 1 when
any is exceeded) and its ``[case.warn]`` limits only report.  A ``[defaults]`` table holds values
every case inherits.  The user's manual of the format is ``docs/suite-format.md``.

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
    layers = ["beauty", "light_key"]
    [case.fail]
    relmse = 0.2                # replaces the default relmse; psnr and pixels are inherited
    psnr = false                # `false` removes an inherited limit

Top level: ``defaults`` (optional table: any case key except ``name``, inherited by every case)
and ``case`` (array of tables ``[[case]]``, at least one).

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
``spp``          integer             samples per pixel, both renders, 1 … 2²⁰ (the scene's own)
``seed``         integer             sampler seed, both renders, 0 … 2³¹−1 (``0``)
``resolution``   ``"WxH"`` | [W, H]  film size, each ≥ 1 (the scene's own)
``integrator``   string              the reference's: ``"direct"`` | ``"path"`` (``"direct"``)
``unsupported``  string              BSDFs with no Phong equivalent: ``"error"`` | ``"mask"``
                                     (``"error"``); ``"mask"`` implies ``"unsupported"`` in mask
``layers``       array of strings    compared, each against every limit: ``beauty`` and
                                     ``light_<id>`` (nothing else has a reference counterpart)
``mask``         array of strings    pixels left out of every metric: ``"coverage"`` (A < 0.5:
                                     background), ``"unsupported"`` (``["coverage"]``, the
                                     default of ``compare``; ``[]`` measures every pixel)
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

``pixels = { abs = A, rel = R, fraction = F }`` is the idiff-style rule (:class:`PixelsLimit`):
violated when more than the fraction ``F`` (0 ≤ F ≤ 1) of the (unmasked) pixels have both
``|Δ| > A`` and ``|Δ|/|r| > R`` in some channel (the metric ``fail_fraction``).  ``fraction`` is
required, ``abs`` and ``rel`` default to 0; ``pixels = false`` removes an inherited rule.

Merging ``[defaults]``: a case's value wins; ``fail``, ``warn``, ``set``, ``params`` merge by key.

Errors
------
One line naming the file, the case (``case 'name' (#2)``, ``#`` counting ``[[case]]`` tables
from 1) or ``[defaults]``, and the key (:mod:`localshade.io.toml_schema`)::

    ci.toml: case 'spot' (#2): key 'shading': 'phongg' is not one of 'unlit', 'flat',
    'gouraud', 'phong' (did you mean 'phong'?)

Two case names that clean up to the same image folder (``x y``, ``x_y``, ``x/y``) are refused.
The API: :func:`load_suite`, :func:`parse_suite` (text), :func:`select` (``-k``), the records.
"""
from __future__ import annotations

import fnmatch
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator, get_args

from localshade.errors import InputError
from localshade.io import toml_schema as schema
from localshade.io.toml_schema import Where, show
from localshade.limits import check_seed, check_spp
from localshade.local.config import PRESETS, Shading, Specular
from localshade.reference.service import INTEGRATORS
from localshade.scene.loading import parse_resolution
from localshade.ci.judge import higher_is_better, pixels_label, violates

__all__ = [
    "METRICS", "HIGHER_IS_BETTER", "MODELS", "SHADINGS", "SPECULARS", "INTEGRATORS",
    "UNSUPPORTED", "MASKS", "LAYERS", "CASE_KEYS",
    "Limit", "PixelsLimit", "Thresholds", "Case", "Suite",
    "load_suite", "parse_suite", "select", "folder_name", "case_model", "reference_request",
]

#: Metric names a limit may use (keep in step with :mod:`localshade.measure.metrics`).
METRICS = ("mae", "rmse", "relmse", "smape", "psnr", "max_abs", "p99_abs", "flip")
#: Metrics for which a larger value is better: their limit is a minimum.
HIGHER_IS_BETTER = frozenset(m for m in METRICS if higher_is_better(m))
MODELS, SHADINGS, SPECULARS = tuple(PRESETS), get_args(Shading), get_args(Specular)   # declared in local.config
UNSUPPORTED = ("error", "mask")
MASKS = ("coverage", "unsupported")
#: Layers ``layers`` accepts besides ``light_<id>`` (``beauty`` is the Frame's ``""`` layer): the
#: reference has no ambient/diffuse/specular split, albedo, N, P or Z to compare with.
LAYERS = ("beauty",)
PIXEL_KEYS = ("abs", "rel", "fraction")
CASE_KEYS = ("name", "description", "scene", "params", "model", "shading", "specular", "shadows", "set", "spp",
             "seed", "resolution", "integrator", "unsupported", "layers", "mask", "fail", "warn", "ladder")
TOP_KEYS = ("defaults", "case")
#: ``set`` keys refused because a case key says the same thing.
_SET_RESERVED = {"model": "model", "preset": "model", "shading": "shading", "specular": "specular", "shadows": "shadows"}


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
        """:func:`localshade.ci.judge.violates`: ``measured > value`` ("lower is better"), or
        ``measured < value`` for ``psnr``.  Equality passes; NaN always violates."""
        return violates(self.metric, measured, self.value)

    def __str__(self) -> str:
        return f"{self.metric} {'>=' if self.higher_is_better else '<='} {self.value:g}"


@dataclass(frozen=True)
class PixelsLimit:
    """The ``pixels`` rule (idiff-style): at most ``fraction`` of the pixels may have both
    ``|Δ| > abs`` and ``relΔ > rel``; the measured fraction is the metric ``fail_fraction`` of
    :mod:`localshade.measure.metrics` (``compare --tol`` states the same rule on the command line)."""

    abs: float
    rel: float
    fraction: float

    def violated(self, exceeding_fraction: float) -> bool:
        """True when ``exceeding_fraction`` is greater than ``fraction``; NaN always violates."""
        return violates("fail_fraction", exceeding_fraction, self.fraction)

    def __str__(self) -> str:
        return f"{pixels_label(self)} <= {self.fraction:g}"


@dataclass(frozen=True)
class Thresholds:
    """The limits of one ``fail`` or ``warn`` table; empty when the table is absent."""

    limits: tuple[Limit, ...] = ()
    pixels: PixelsLimit | None = None

    def __bool__(self) -> bool:
        return bool(self.limits) or self.pixels is not None

    @property
    def metrics(self) -> tuple[str, ...]:
        return tuple(lim.metric for lim in self.limits)

    def get(self, metric: str) -> Limit | None:
        return next((lim for lim in self.limits if lim.metric == metric), None)


@dataclass(frozen=True)
class Case:
    """One ``[[case]]`` with ``[defaults]`` merged in and every value resolved.

    ``scene`` is absolute; ``resolution`` is ``(width, height)`` or None for the scene's own;
    ``spp`` None is the scene's own sample count; ``specular``/``shadows`` None are the preset's.
    ``overrides`` is the TOML ``set`` table (dotted key → value).  ``index`` counts ``[[case]]``
    tables from 1.  ``folder`` is the case's image folder name (unique in its suite, stable).
    The dict fields take no part in hashing.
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
    mask: tuple[str, ...] = ("coverage",)
    fail: Thresholds = Thresholds()
    warn: Thresholds = Thresholds()
    ladder: bool = False
    folder: str = field(default="", compare=False)
    suite: Path | None = field(default=None, compare=False)

    @property
    def metrics(self) -> tuple[str, ...]:
        """Every metric a ``fail`` or ``warn`` limit names, in :data:`METRICS` order."""
        used = set(self.fail.metrics) | set(self.warn.metrics)
        return tuple(m for m in METRICS if m in used)

    @property
    def where(self) -> Where:
        """Errors about this case: ``suite.toml: case 'name' (#i): key 'k': problem``."""
        return Where(self.suite or self.scene, f"case {show(self.name)} (#{self.index})")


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


def folder_name(name: str) -> str:
    """A case's image folder: runs of characters but ``[A-Za-z0-9._-]`` → ``_`` (else ``case``)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "case"


_LIGHT_LAYER = re.compile(r"light_[A-Za-z0-9_]+")
_PARAM_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _params(w: Where, key: str, v: object) -> dict:
    out = {}
    for k, x in schema.table(w, key, v).items():
        if not _PARAM_NAME.fullmatch(k):
            raise w.error(f"{key}.{k}", "scene parameter names are letters, digits and '_'")
        if not isinstance(x, schema.SCALARS):
            raise w.error(f"{key}.{k}", f"must be a string, integer, float or boolean, "
                                        f"got {schema.toml_type(x)} {show(x)}")
        out[k] = x
    return out


def _overrides(w: Where, key: str, v: object) -> dict:
    out: dict = {}

    def walk(prefix: str, tbl: dict, depth: int = 0) -> None:
        if depth > schema.MAX_DEPTH:
            raise w.error(f"{key}.{prefix[:-1]}", f"tables nested more than {schema.MAX_DEPTH} deep")
        for k, x in tbl.items():
            if not k or not k.strip():
                raise w.error(f"{key}.{prefix}{k}", "override keys must not be empty")
            full = f"{prefix}{k}"
            if isinstance(x, dict):
                walk(full + ".", x, depth + 1)
                continue
            if full in _SET_RESERVED:
                raise w.error(f"{key}.{full}", f"use the case key '{_SET_RESERVED[full]}' instead")
            schema.override_value(w, f"{key}.{full}", x)
            if full in out:
                raise w.error(f"{key}.{full}", "given twice (as a dotted key and a nested table)")
            out[full] = x

    walk("", schema.table(w, key, v))
    return out


def _limits(w: Where, key: str, v: object) -> dict:
    """``fail``/``warn``: metric → float or None (``false``: drop); ``pixels`` → partial dict or None."""
    valid = METRICS + ("pixels",)
    out: dict = {}
    for k, x in schema.table(w, key, v).items():
        sub = f"{key}.{k}"
        if k not in valid:
            raise w.error(sub, f"unknown metric; limits take {schema.one_of(valid)}{schema.suggest(k, valid)}")
        if x is False:
            out[k] = None
        elif k == "pixels":
            if not isinstance(x, dict):
                raise w.error(sub, f"must be a table {{abs = .., rel = .., fraction = ..}} or false, "
                                   f"got {schema.toml_type(x)} {show(x)}")
            px = {}
            for pk, pv in x.items():
                if pk not in PIXEL_KEYS:
                    raise w.error(f"{sub}.{pk}", f"unknown key; pixels takes {schema.one_of(PIXEL_KEYS)}"
                                                 f"{schema.suggest(pk, PIXEL_KEYS)}")
                px[pk] = schema.number(w, f"{sub}.{pk}", pv, hi=1.0 if pk == "fraction" else None)
            out[k] = px
        else:
            if x is True:
                raise w.error(sub, "must be a number (or false to remove an inherited limit), got true")
            out[k] = schema.number(w, sub, x)
    return out


def _scene(w: Where, key: str, v: object, base: Path) -> Path:
    s = schema.string(w, key, v, nonempty=True)
    return Path(os.path.abspath(base / Path(s).expanduser()))


def _layers(w: Where, key: str, v: object) -> tuple[str, ...]:
    out = schema.names(w, key, v, LAYERS, extra=_LIGHT_LAYER, what="layer")
    if not out:
        raise w.error(key, "must name at least one layer")
    return out


#: key → validator(w, key, value, base folder) of every case key but ``name``
_VALIDATORS = {
    "description": lambda w, k, v, b: schema.string(w, k, v),
    "scene": _scene,
    "params": lambda w, k, v, b: _params(w, k, v),
    "model": lambda w, k, v, b: schema.enum(w, k, v, MODELS),
    "shading": lambda w, k, v, b: schema.enum(w, k, v, SHADINGS),
    "specular": lambda w, k, v, b: schema.enum(w, k, v, SPECULARS),
    "shadows": lambda w, k, v, b: schema.boolean(w, k, v),
    "ladder": lambda w, k, v, b: schema.boolean(w, k, v),
    "set": lambda w, k, v, b: _overrides(w, k, v),
    "spp": lambda w, k, v, b: w.checked(k, check_spp, v, k),
    "seed": lambda w, k, v, b: w.checked(k, check_seed, v, k),
    "resolution": lambda w, k, v, b: w.checked(k, parse_resolution, v),
    "integrator": lambda w, k, v, b: schema.enum(w, k, v, INTEGRATORS),
    "unsupported": lambda w, k, v, b: schema.enum(w, k, v, UNSUPPORTED),
    "layers": lambda w, k, v, b: _layers(w, k, v),
    "mask": lambda w, k, v, b: schema.names(w, k, v, MASKS, what="mask"),
    "fail": lambda w, k, v, b: _limits(w, k, v),
    "warn": lambda w, k, v, b: _limits(w, k, v),
}


def _validate(w: Where, raw: dict, base: Path, *, defaults: bool) -> dict:
    """Check one ``[[case]]`` or ``[defaults]`` table; return its keys normalised."""
    out: dict = {}
    for key, v in raw.items():
        if key not in CASE_KEYS:
            hint = schema.suggest(key, CASE_KEYS)
            raise w.error(key, "unknown key" + (hint or f"; valid keys: {', '.join(CASE_KEYS)}"))
        if key == "name":
            if defaults:
                raise w.error(key, "cannot have a default (every case needs its own name)")
            out[key] = schema.string(w, key, v, nonempty=True)
        else:
            out[key] = _VALIDATORS[key](w, key, v, base)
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


def _thresholds(w: Where, key: str, table: dict | None) -> Thresholds:
    if not table:
        return Thresholds()
    limits = tuple(Limit(m, table[m]) for m in METRICS if table.get(m) is not None)
    px = table.get("pixels")
    pixels = None
    if px is not None:
        if "fraction" not in px:
            raise w.error(f"{key}.pixels", "needs 'fraction' (the largest allowed fraction of "
                                           "pixels exceeding both abs and rel, 0..1)")
        pixels = PixelsLimit(abs=px.get("abs", 0.0), rel=px.get("rel", 0.0), fraction=px["fraction"])
    return Thresholds(limits, pixels)


def _resolve(w: Where, index: int, v: dict, suite: Path) -> Case:
    if "name" not in v:
        raise w.error("name", "missing (every case needs a unique name)")
    if "scene" not in v:
        raise w.error("scene", "missing (the Mitsuba scene file to render)")
    scene: Path = v["scene"]
    try:
        exists, is_file = scene.exists(), scene.is_file()
    except OSError as exc:  # e.g. a name too long for the file system
        raise w.error("scene", f"cannot use '{scene}' ({exc.strerror or exc})") from None
    if not (exists and is_file):
        raise w.error("scene", f"scene file '{scene}' not found" if not exists else f"'{scene}' is not a file")
    unsupported, mask = v.get("unsupported", "error"), tuple(v.get("mask", ("coverage",)))
    mask += ("unsupported",) if unsupported == "mask" and "unsupported" not in mask else ()
    case = Case(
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
        folder=folder_name(v["name"]), suite=suite,
    )
    try:
        case_model(case)                    # the overrides make a valid local model
    except InputError as exc:
        field_ = (exc.where or "").removeprefix("--set ").removeprefix("model.").split("=")[0]
        raise w.error(f"set.{field_}" if field_ else "set", exc.problem) from None
    return case


def case_model(case: Case):
    """The :class:`~localshade.local.config.LocalModel` of ``case``: its preset, then ``shading``,
    ``specular``, ``shadows``, then the ``set`` overrides."""
    from localshade.local.config import apply_overrides, preset
    sets: dict = {"shading": case.shading}
    if case.specular is not None:
        sets["specular"] = case.specular
    if case.shadows is not None:
        sets["shadows"] = case.shadows
    sets.update(case.overrides)
    return apply_overrides(preset(case.model), sets)


def reference_request(case: Case, model=None):
    """The :class:`~localshade.reference.service.ReferenceRequest` of ``case`` (tessellated as
    its local model is: ``model`` or :func:`case_model`)."""
    from localshade.reference.service import ReferenceRequest
    model = model if model is not None else case_model(case)
    return ReferenceRequest.of(case.scene, case.params, spp=case.spp, seed=case.seed, resolution=case.resolution,
                               integrator=case.integrator, tessellate=int(model.tessellate or 0))


# ---- entry points ----------------------------------------------------------------------------

def parse_suite(text: str, path: str | os.PathLike) -> Suite:
    """Parse suite ``text`` as if read from ``path`` (relative scenes resolve against its folder).

    Raises :class:`InputError` for anything wrong (see the module docstring).
    """
    path = Path(os.path.abspath(path))
    return _parse(schema.loads(text, path), path)


def load_suite(path: str | os.PathLike) -> Suite:
    """Read and parse the suite file ``path``."""
    _, data = schema.read_toml(path, "suite file")
    return _parse(data, Path(os.path.abspath(path)))


def _parse(data: dict, path: Path) -> Suite:
    base = path.parent
    for key in data:
        if key not in TOP_KEYS:
            hint = schema.suggest(key, TOP_KEYS)
            if not hint and key in CASE_KEYS:
                hint = " (case keys go inside [[case]] or [defaults])"
            raise InputError(path, f"unknown top-level key {show(key)}{hint or '; valid: defaults, case'}")

    defaults: dict = {}
    if "defaults" in data:
        raw = data["defaults"]
        if not isinstance(raw, dict):
            raise InputError(path, f"'defaults' must be a table ([defaults]), got {schema.toml_type(raw)}")
        defaults = _validate(Where(path, "[defaults]"), raw, base, defaults=True)

    raw_cases = data.get("case")
    if raw_cases is None:
        raise InputError(path, "no cases: add at least one [[case]] table with name and scene")
    if isinstance(raw_cases, dict):
        raise InputError(path, "'case' must be an array of tables: write [[case]], not [case]")
    if not isinstance(raw_cases, list) or not raw_cases:
        raise InputError(path, "'case' must be a non-empty array of tables ([[case]])")

    cases: list[Case] = []
    seen: dict[str, int] = {}
    folders: dict[str, Case] = {}
    for i, raw in enumerate(raw_cases, start=1):
        w = Where(path, f"case #{i}")
        if not isinstance(raw, dict):
            raise w.error(None, f"must be a table ([[case]]), got {schema.toml_type(raw)} {show(raw)}")
        name = raw.get("name")
        if isinstance(name, str) and name.strip():
            w = Where(path, f"case {show(name)} (#{i})")
        own = _validate(w, raw, base, defaults=False)
        case = _resolve(w, i, _merge(defaults, own), path)
        if case.name in seen:
            raise w.error("name", f"duplicate name {show(case.name)} (also case #{seen[case.name]})")
        other = folders.get(case.folder.lower())
        if other is not None:
            raise w.error("name", f"its image folder '{case.folder}' is also that of case {show(other.name)} "
                                  f"(#{other.index}): names that differ only in characters other than "
                                  f"letters, digits, '.', '_', '-' (or in case) collide; rename one")
        seen[case.name] = i
        folders[case.folder.lower()] = case
        cases.append(case)
    return Suite(path=path, cases=tuple(cases))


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
            raise InputError("-k", f"pattern {show(pat)} matches no case in {suite.path.name} "
                                   f"(cases: {names})")
        keep |= hit
    return Suite(path=suite.path, cases=tuple(c for c in suite.cases if c.name in keep))
