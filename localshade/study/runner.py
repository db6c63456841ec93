r"""Parameter studies: sweep any local-model setting or scene parameter over a grid, scene by scene.

A study renders every **cell** of a grid — one scene × one combination of grid values — with the
local model, compares it with the Mitsuba reference of the same scene, parameters, spp, seed and
resolution (registered sample for sample), and tabulates the metrics.  It answers questions like
"how does the error of the textbook specular term grow with the exponent, per shading mode?" or
"how fast does flat shading converge with tessellation?".

Study file (TOML)
-----------------
.. code-block:: toml

    # exponent.toml — paths are relative to this file's folder
    [study]
    name = "exponent"                     # required
    scenes = ["../mitsuba_scenes/glossy_sphere.xml"]   # required (or top-level `scenes = [...]`)
    spp = 8                               # both renders (default: the scene's sampler)
    seed = 0
    resolution = "64x32"                  # or [64, 32] (default: the scene's film)
    reference = "direct"                  # Mitsuba integrator of the reference: direct | path
    metrics = ["relmse", "rmse", "flip"]  # table/plot metrics (or top-level `metrics = [...]`)
    ladder = true                         # also run the exactness ladder per (scene, params, shading)

    [grid]                                # axis -> list of values; cells = scenes × product
    model = ["textbook", "physical"]      # local-model presets
    shading = ["flat", "gouraud", "phong"]
    "param.exponent" = [1, 10, 100, 1000] # XML $exponent (dotted keys work too: param.exponent = …)
    "set.specular" = ["phong", "blinn"]   # any LocalModel field (localshade.local.config)

    [set]                                 # fixed local-model overrides for every cell
    specular_cosine = false
    [params]                              # fixed XML $parameters for every cell
    segments = 32

``[study]`` keys
~~~~~~~~~~~~~~~~
==================  =====================  =====================================================
key                 type                   meaning (default)
==================  =====================  =====================================================
``name``            string, required       names the study in tables, plots and the report
``description``     string                 free text for the report (``""``)
``scenes``          array of strings       scene files, relative to the study file; required
``spp``             integer ≥ 1            samples per pixel of both renders (the scene's own)
``seed``            integer ≥ 0            sampler seed of both renders (``0``)
``resolution``      ``"WxH"`` | [W, H]     film size (the scene's own)
``reference``       string                 ``"direct"`` | ``"path"`` (``"direct"``)
``model``           string                 preset of cells without a ``model`` axis
                                           (``"physical"``)
``metrics``         array of strings       of :data:`localshade.measure.compare.METRIC_KEYS`
                                           (:data:`DEFAULT_METRICS`)
``layers``          array of strings       layers compared besides the beauty, e.g.
                                           ``["light_key"]`` (local per-light layers follow; the
                                           reference has them for scenes with several delta
                                           lights); ``[]``
``noise_floor``     boolean                render a second reference (seed + 1) per reference
                                           and report each metric's noise floor (``true``)
``ladder``          boolean                run the exactness ladder (``false``)
``unsupported``     string                 ``"error"`` | ``"mask"`` (``"error"``)
``save_images``     boolean                keep each cell's local render as
                                           ``cells/<hash>.exr`` for the report (``true``)
``report_cases``    integer ≥ 0            cells shown with image panels in the report (24)
==================  =====================  =====================================================

``[grid]`` keys: ``model`` (preset names), ``shading`` (``unlit|flat|gouraud|phong``; the same as
``set.shading``, give one), ``set.<field>`` (a :class:`~localshade.local.config.LocalModel` field, or
``set.attenuation.<light_id>`` / ``set.flaps.<light_id>``; values as :func:`~localshade.local.config.
apply_overrides` takes them, e.g. ``[[1, 0, 0.1], "physical"]`` for attenuation), ``param.<name>``
(an XML ``$name`` the scene uses: strings, integers, floats or booleans).  Every list is non-empty
and without repeats.  An empty ``[grid]`` gives one cell per scene.

Every problem is an :class:`~localshade.errors.InputError` with one line naming the file and the
key, with a did-you-mean for misspelt keys and values::

    exponent.toml: [grid] key 'shadng': unknown grid axis (did you mean 'shading'?)

Outputs (``--out DIR``)
-----------------------
::

    DIR/study.json            the study as parsed (settings, axes, cells)
    DIR/results.csv           the tidy table (below)
    DIR/results.json          the same rows plus the study's settings
    DIR/plots/*.png           metric vs each numeric axis; bars for categorical grids; ladders
    DIR/index.html, report/   the HTML report (localshade.report.html)
    DIR/cells/<hash>.json     one finished cell (metrics, full comparison, settings, timings)
    DIR/cells/<hash>.exr      its local render (``save_images``)
    DIR/references/<key>.exr  references (``<key>.noise.exr``: the seed + 1 noise-floor render)
    DIR/ladders/<hash>.json   ladders (``ladder = true``)
    DIR/failures.json         cells that raised, one line each (only when some did)

**The table is tidy — one row per cell × layer × metric** (an observation is one number), with
columns ``study, cell, scene, <one column per grid axis>, layer, metric, value, noise_floor,
better``.  ``cell`` is the first 12 hex digits of the cell's hash; ``layer`` is ``beauty`` or a
compared layer; ``noise_floor`` is the same metric between the reference and its seed + 1 twin
(empty without one); ``better`` says whether lower or higher is better.  Non-finite values are
written ``inf``/``nan`` (in JSON as the strings ``"inf"``, ``"nan"``).  This shape goes straight
into pandas/seaborn (``hue=`` any axis) and into spreadsheets' pivot tables.

Resuming and sharing
--------------------
A cell's **hash** covers everything its numbers depend on: the scene's content and every file it
loads (:func:`localshade.reference.cache.scene_fingerprint`), the XML parameters, the fully resolved local
model, spp, seed, resolution, reference integrator, compared layers, the unsupported rule and the
software versions — not the study's name or axis names, so equal cells of different studies share
results.  A finished cell is ``cells/<hash>.json``, written atomically after its EXR; with
``--resume`` (the default) such cells are read back, not recomputed.  References are keyed the same
way without the local model and are rendered **once** per (scene, params, spp, seed, resolution,
integrator), then shared by all cells of that key.

Execution
---------
``jobs == 1``: in this process.  ``jobs > 1``: a :class:`~concurrent.futures.ProcessPoolExecutor`
(spawn context; each worker calls :func:`localshade.plugins.ready` and gets ``cores // jobs`` Dr.Jit
threads).  ``scheduler``: a Dask distributed cluster (``dask.distributed.Client(address)``), the
same task functions submitted with ``client.submit``; references are futures that cells depend on,
so Dask ships a reference to the workers that need it.  Results come back to this process, which
alone writes files.  A cell that raises is recorded in ``failures.json``; the others go on; the run
then raises :class:`InputError` (the CLI exits 2) after writing the table of finished cells.
"""
from __future__ import annotations

import csv
import difflib
import hashlib
import io
import itertools
import json
import math
import os
import socket
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from localshade.io import atomic
from localshade.io.jsonio import dumps, jsonable, number
from localshade.local.config import PRESETS, LocalModel, apply_overrides, preset
from localshade.errors import InputError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["Axis", "Cell", "Study", "StudyResult", "load_study", "parse_study", "expand", "run_study",
           "DEFAULT_METRICS", "FORMAT", "reference_task", "cell_task", "ladder_task", "tidy_rows"]

FORMAT = 1
DEFAULT_METRICS = ("relmse", "rmse", "flip")
NOISE_SEED_OFFSET = 1
MAX_PLOT_LINES = 8
MAX_BARS = 40
SHADINGS = ("unlit", "flat", "gouraud", "phong")
LADDER_SHADINGS = ("flat", "gouraud", "phong")
REFERENCES = ("direct", "path")
TOP_KEYS = ("study", "grid", "set", "params", "scenes", "metrics")
STUDY_KEYS = ("name", "description", "scenes", "spp", "seed", "resolution", "reference", "model", "metrics",
              "layers", "noise_floor", "ladder", "unsupported", "save_images", "report_cases")


# ---- the parsed study ------------------------------------------------------------------------

@dataclass(frozen=True)
class Axis:
    """One grid axis: ``key`` as written (``model``, ``shading``, ``set.<field>``, ``param.<name>``)."""

    key: str
    values: tuple

    @property
    def kind(self) -> str:
        return self.key.split(".", 1)[0] if "." in self.key else self.key

    @property
    def name(self) -> str:
        """The field or parameter name (``exponent`` for ``param.exponent``)."""
        return self.key.split(".", 1)[1] if "." in self.key else self.key

    @property
    def numeric(self) -> bool:
        """Every value a number (strings of numbers count for ``param.*``), at least two distinct."""
        if self.kind in ("model", "shading"):
            return False
        xs = [_as_number(v) for v in self.values]
        return all(x is not None for x in xs) and len(set(xs)) >= 2


@dataclass(frozen=True)
class Cell:
    """One render-and-compare: a scene with one combination of grid values."""

    scene: Path                 # absolute
    scene_label: str            # as written in the study file
    values: tuple               # (axis key, value) in grid order
    model: LocalModel
    params: tuple               # (name, string value) sorted, what Mitsuba gets
    hash: str
    reference_key: str

    @property
    def label(self) -> str:
        parts = [f"scene={self.scene_label}"] + [f"{k}={_show_value(v)}" for k, v in self.values]
        return ", ".join(parts)

    def value(self, key: str):
        return dict(self.values).get(key)


@dataclass(frozen=True)
class Study:
    path: Path
    name: str
    description: str
    scenes: tuple               # absolute paths
    scene_labels: tuple         # as written
    spp: int | None
    seed: int
    resolution: tuple | None
    reference: str
    model: str
    metrics: tuple
    layers: tuple
    noise_floor: bool
    ladder: bool
    unsupported: str
    save_images: bool
    report_cases: int
    axes: tuple                 # of Axis
    fixed_set: tuple            # (key, value)
    fixed_params: tuple         # (name, value)

    def settings(self) -> dict:
        """Plain data for study.json / results.json."""
        return {"name": self.name, "description": self.description, "file": str(self.path),
                "scenes": list(self.scene_labels), "spp": self.spp, "seed": self.seed,
                "resolution": list(self.resolution) if self.resolution else None,
                "reference": self.reference, "model": self.model, "metrics": list(self.metrics),
                "layers": list(self.layers), "noise_floor": self.noise_floor, "ladder": self.ladder,
                "unsupported": self.unsupported, "save_images": self.save_images,
                "axes": {a.key: list(a.values) for a in self.axes},
                "set": dict(self.fixed_set), "params": dict(self.fixed_params)}


# ---- parsing ---------------------------------------------------------------------------------

def _toml_type(v) -> str:
    return {bool: "boolean", int: "integer", float: "float", str: "string", list: "array",
            dict: "table"}.get(type(v), type(v).__name__)


def _show_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return ",".join(_show_value(x) for x in v)
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _suggest(word, choices) -> str:
    choices = list(choices)
    if not isinstance(word, str) or not choices:
        return ""
    lower = {c.lower(): c for c in choices}
    if word.lower() in lower:
        return f" (did you mean '{lower[word.lower()]}'?)"
    near = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    return f" (did you mean '{near[0]}'?)" if near else ""


def _as_number(v) -> float | None:
    if isinstance(v, bool):
        return None
    if isinstance(v, (int, float)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, str):
        try:
            x = float(v)
        except ValueError:
            return None
        return x if math.isfinite(x) else None
    return None


def _param_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def _flatten(table: Mapping, prefix: str = "") -> list[tuple[str, Any]]:
    """Nested TOML tables → dotted keys (``set.attenuation.key``), in file order."""
    out = []
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out += _flatten(v, key + ".")
        else:
            out.append((key, v))
    return out


class _Err:
    def __init__(self, path: Path):
        self.path = path

    def __call__(self, where: str, key: str | None, problem: str) -> InputError:
        loc = f"{where} key '{key}'" if key else where
        return InputError(self.path, f"{loc}: {problem}")


def load_study(path: str | os.PathLike) -> Study:
    """Read and validate a study file (see the module docstring); :class:`InputError` on any problem."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such study file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InputError(path, "not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(path, f"not valid TOML ({exc})") from None
    return parse_study(data, path)


def parse_study(data: Mapping, path: str | os.PathLike) -> Study:
    """Validate an already parsed study document; ``path`` names it and anchors relative scenes."""
    path = Path(path)
    err = _Err(path)
    for k in data:
        if k not in TOP_KEYS:
            raise err("top level", k, f"unknown key{_suggest(k, TOP_KEYS)}; valid: {', '.join(TOP_KEYS)}")
    st = data.get("study")
    if st is None:
        raise err("top level", None, "missing the [study] table (name, scenes, spp, ...)")
    if not isinstance(st, dict):
        raise err("top level", "study", f"must be a table [study], got {_toml_type(st)}")
    for k in st:
        if k not in STUDY_KEYS:
            raise err("[study]", k, f"unknown key{_suggest(k, STUDY_KEYS)}; valid: {', '.join(STUDY_KEYS)}")
    W = "[study]"

    def get(key, default=None, *, top=False):
        if top and key in data:
            if key in st:
                raise err(W, key, "given both in [study] and at the top level; give it once")
            return data[key], "top level"
        return st.get(key, default), W

    def string(key, default=None, *, required=False):
        v, where = get(key, default)
        if v is None and required:
            raise err(where, key, "is required")
        if v is not None and (not isinstance(v, str) or (required and not v.strip())):
            raise err(where, key, f"must be a non-empty string, got {_toml_type(v)} {v!r}"
                      if not isinstance(v, str) else "must not be empty")
        if isinstance(v, str) and any(ord(c) < 32 for c in v):
            raise err(where, key, "must not contain control characters")
        return v

    def integer(key, default, lo, hi=2**32 - 1):
        v, where = get(key, default)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int):
            raise err(where, key, f"must be an integer >= {lo}, got {_toml_type(v)} {v!r}")
        if not lo <= v <= hi:
            raise err(where, key, f"must be in {lo}..{hi}, got {v}")
        return v

    def boolean(key, default):
        v, where = get(key, default)
        if not isinstance(v, bool):
            raise err(where, key, f"must be true or false, got {_toml_type(v)} {v!r}")
        return v

    def choice(key, default, choices):
        v, where = get(key, default)
        if not isinstance(v, str) or v not in choices:
            raise err(where, key, f"{v!r} is not one of {', '.join(choices)}{_suggest(v, choices)}")
        return v

    def strings(key, default, *, top=False):
        v, where = get(key, default, top=top)
        if v is None:
            return None, where
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise err(where, key, f"must be an array of strings, got {_toml_type(v)} {v!r}")
        if len(set(v)) != len(v):
            dup = next(x for x in v if v.count(x) > 1)
            raise err(where, key, f"lists '{dup}' twice")
        return v, where

    name = string("name", required=True)
    description = string("description", "") or ""
    scenes, swhere = strings("scenes", None, top=True)
    if not scenes:
        raise err(swhere, "scenes", "is required: an array of at least one scene file")
    base = path.parent
    scene_paths = []
    for s in scenes:
        p = Path(s).expanduser()
        p = p if p.is_absolute() else base / p
        if not p.is_file():
            raise err(swhere, "scenes", f"scene '{s}' not found (looked for {os.path.normpath(p)})")
        scene_paths.append(Path(os.path.abspath(p)))
    spp = integer("spp", None, 1, 2**31 - 1)
    seed = integer("seed", 0, 0)
    res_v, rwhere = get("resolution")
    resolution = None
    if res_v is not None:
        from localshade.scene.loading import parse_resolution
        try:
            resolution = parse_resolution(res_v)
        except InputError as exc:
            raise err(rwhere, "resolution", exc.problem) from None
    reference = choice("reference", "direct", REFERENCES)
    model = choice("model", "physical", tuple(PRESETS))
    from localshade.measure.compare import METRIC_KEYS
    metrics_v, mwhere = strings("metrics", None, top=True)
    if metrics_v is None:
        metrics_v = list(DEFAULT_METRICS)
    if not metrics_v:
        raise err(mwhere, "metrics", "must list at least one metric")
    for m in metrics_v:
        if m not in METRIC_KEYS:
            raise err(mwhere, "metrics", f"unknown metric '{m}'{_suggest(m, METRIC_KEYS)}; "
                                         f"valid: {', '.join(METRIC_KEYS)}")
    layers, lwhere = strings("layers", [])
    for lay in layers:
        if lay in ("", "beauty"):
            raise err(lwhere, "layers", "the beauty is always compared; list only other layers")
    noise = boolean("noise_floor", True)
    ladder = boolean("ladder", False)
    unsupported = choice("unsupported", "error", ("error", "mask"))
    save_images = boolean("save_images", True)
    report_cases = integer("report_cases", 24, 0, 10_000)

    # ---- fixed overrides ------------------------------------------------------------------
    fixed_set = _table_items(data, "set", err)
    fixed_params = _table_items(data, "params", err)
    for k, v in fixed_params:
        _check_param_value(err, "[params]", k, v)
    base_model = preset(model)
    if fixed_set:
        for k, _ in fixed_set:
            if k in ("model",):
                raise err("[set]", k, "choose the preset with [study] model")
        try:
            base_model = apply_overrides(base_model, dict(fixed_set))
        except InputError as exc:
            key = (exc.where or "").removeprefix("--set ").removeprefix("model.") or None
            raise err("[set]", key, exc.problem) from None

    # ---- grid -------------------------------------------------------------------------------
    grid = data.get("grid", {})
    if not isinstance(grid, dict):
        raise err("top level", "grid", f"must be a table [grid], got {_toml_type(grid)}")
    axes = []
    from dataclasses import fields as dc_fields
    field_names = [f.name for f in dc_fields(LocalModel) if f.name not in ("attenuation_by_light",)]
    valid_keys = ["model", "shading"] + [f"set.{f}" for f in field_names]
    for key, values in _flatten(grid):
        G = "[grid]"
        head, _, rest = key.partition(".")
        if head not in ("model", "shading", "set", "param") or (head in ("model", "shading") and rest) \
                or (head in ("set", "param") and not rest):
            if head in ("set", "param") and not rest:
                problem = f"needs a name: {head}.<{'field' if head == 'set' else 'name'}>"
            elif key in field_names:
                problem = f"unknown grid axis (did you mean 'set.{key}'?)"
            else:
                problem = (f"unknown grid axis{_suggest(key, valid_keys)}; valid: model, shading, "
                           "set.<local-model field>, param.<scene $parameter>")
            raise err(G, key, problem)
        if not isinstance(values, list):
            raise err(G, key, f"must be an array of values, got {_toml_type(values)} {values!r}")
        if not values:
            raise err(G, key, "must list at least one value")
        seen = []
        for v in values:
            c = json.dumps(v, sort_keys=True)
            if c in seen:
                raise err(G, key, f"lists {_show_value(v)} twice")
            seen.append(c)
        if head == "model":
            for v in values:
                if not isinstance(v, str) or v not in PRESETS:
                    raise err(G, key, f"{v!r} is not a preset ({', '.join(PRESETS)}){_suggest(v, PRESETS)}")
        elif head == "shading":
            for v in values:
                if not isinstance(v, str) or v not in SHADINGS:
                    raise err(G, key, f"{v!r} is not one of {', '.join(SHADINGS)}{_suggest(v, SHADINGS)}")
        elif head == "set":
            if rest == "shading" and any(a.key == "shading" for a in axes) or \
                    rest == "shading" and "shading" in grid:
                raise err(G, key, "duplicates the 'shading' axis; give one of them")
            field0 = rest.split(".")[0]
            if field0 not in field_names and field0 not in ("attenuation", "flaps"):
                near = _suggest(field0, field_names)
                raise err(G, key, f"unknown local-model setting '{field0}'{near}; valid: {', '.join(field_names)}")
            for v in values:
                if isinstance(v, dict):
                    raise err(G, key, "values must be scalars or arrays, got a table")
                try:
                    apply_overrides(base_model, {rest: v})
                except InputError as exc:
                    raise err(G, key, f"value {_show_value(v)}: {exc.problem}") from None
        else:  # param
            for v in values:
                _check_param_value(err, G, key, v)
            if any(k == rest for k, _ in fixed_params):
                raise err(G, key, "is also fixed in [params]; give it once")
        axes.append(Axis(key, tuple(values)))
    # the scene must use every parameter the study sets
    param_names = [a.name for a in axes if a.kind == "param"] + [k for k, _ in fixed_params]
    if param_names:
        for sp, label in zip(scene_paths, scenes):
            used = _scene_parameters(sp, err)
            for p in param_names:
                if p not in used:
                    where = "[params]" if p in dict(fixed_params) else "[grid]"
                    key = p if where == "[params]" else f"param.{p}"
                    have = ", ".join(f"${u}" for u in sorted(used)) or "none"
                    raise err(where, key, f"scene '{label}' has no ${p}{_suggest(p, used)} (its parameters: {have})")
    return Study(path=Path(os.path.abspath(path)), name=name, description=description,
                 scenes=tuple(scene_paths), scene_labels=tuple(scenes), spp=spp, seed=seed,
                 resolution=resolution, reference=reference, model=model, metrics=tuple(metrics_v),
                 layers=tuple(layers), noise_floor=noise, ladder=ladder, unsupported=unsupported,
                 save_images=save_images, report_cases=report_cases, axes=tuple(axes),
                 fixed_set=tuple(fixed_set), fixed_params=tuple(fixed_params))


def _table_items(data, key, err) -> list[tuple[str, Any]]:
    t = data.get(key, {})
    if not isinstance(t, dict):
        raise err("top level", key, f"must be a table [{key}], got {_toml_type(t)}")
    return _flatten(t)


def _check_param_value(err, where, key, v):
    if isinstance(v, (list, dict)) or not isinstance(v, (str, int, float, bool)):
        raise err(where, key, f"scene parameters are strings, numbers or booleans, got {_toml_type(v)} {v!r}")
    if isinstance(v, float) and not math.isfinite(v):
        raise err(where, key, f"must be finite, got {v}")


def _scene_parameters(scene: Path, err) -> set[str]:
    """Every ``$name`` the scene and the XML files it includes mention."""
    import re

    from localshade.reference.cache import scene_files
    texts = [scene.read_text(encoding="utf-8", errors="replace")]
    try:
        refs = scene_files(scene)
    except InputError:
        refs = []  # a $name without default inside an include: fall back to the top file
    for r in refs:
        if r.kind == "xml" and r.path != scene:
            texts.append(Path(r.path).read_text(encoding="utf-8", errors="replace"))
    return set(re.findall(r"\$([A-Za-z_][A-Za-z0-9_]*)", "\n".join(texts)))


# ---- expansion into cells ----------------------------------------------------------------------

def _digest(doc) -> str:
    from localshade.reference.cache import canonical_json
    return hashlib.sha256(canonical_json(doc).encode()).hexdigest()


def reference_settings(study: Study) -> dict:
    return {"spp": study.spp, "seed": study.seed,
            "resolution": list(study.resolution) if study.resolution else None,
            "integrator": study.reference, "mode": "auto",
            "noise_floor_seed": study.seed + NOISE_SEED_OFFSET if study.noise_floor else None}


def expand(study: Study) -> list[Cell]:
    """Every cell of the study: scenes × the product of the grid axes, in file order.

    Cells with equal content (e.g. two axis values that resolve to the same model) share a hash.
    Raises :class:`InputError` naming the cell when a combination of overrides is invalid.
    """
    from localshade.reference.cache import current_versions, scene_fingerprint
    versions = current_versions()
    fingerprints: dict = {}
    cells = []
    combos = list(itertools.product(*[a.values for a in study.axes])) if study.axes else [()]
    ref_settings = reference_settings(study)
    for scene, label in zip(study.scenes, study.scene_labels):
        for combo in combos:
            values = tuple((a.key, v) for a, v in zip(study.axes, combo))
            model_name = study.model
            sets = list(study.fixed_set)
            params = dict(study.fixed_params)
            for key, v in values:
                kind, _, rest = key.partition(".")
                if kind == "model":
                    model_name = v
                elif kind == "shading":
                    sets.append(("shading", v))
                elif kind == "set":
                    sets.append((rest, v))
                else:
                    params[rest] = v
            try:
                model = apply_overrides(preset(model_name), dict(sets))
            except InputError as exc:
                desc = ", ".join(f"{k}={_show_value(v)}" for k, v in values)
                raise InputError(study.path, f"[grid] cell ({desc}): {exc.problem}") from None
            ptext = tuple(sorted((k, _param_text(v)) for k, v in params.items()))
            fk = (str(scene), ptext)
            if fk not in fingerprints:
                fingerprints[fk] = scene_fingerprint(scene, dict(ptext))
            fp = fingerprints[fk]
            ref_key = _digest({"format": FORMAT, "kind": "reference", "scene": fp, "settings": ref_settings,
                               "versions": versions})
            h = _digest({"format": FORMAT, "kind": "cell", "reference": ref_key, "model": model.to_dict(),
                         "layers": list(study.layers), "unsupported": study.unsupported})
            cells.append(Cell(scene=scene, scene_label=label, values=values, model=model, params=ptext,
                              hash=h, reference_key=ref_key))
    return cells


# ---- tasks (run in workers: plain, picklable arguments) -----------------------------------------

def _init_runtime(variant=None):
    from localshade import plugins
    plugins.ready(variant)


def _worker_init(variant, threads):
    """ProcessPoolExecutor initializer: set up Dr.Jit/Mitsuba once per worker process."""
    if variant:
        os.environ["LOCALSHADE_VARIANT"] = variant
    _init_runtime()
    if threads:
        import drjit as dr
        dr.set_thread_count(int(threads))


def _host() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


_FRAME_CACHE: dict = {}


def _frame(x):
    """A Frame passes through; an EXR path is read (and kept, the last few, per worker)."""
    from localshade.io.frame import Frame
    if x is None or isinstance(x, Frame):
        return x
    path = os.fspath(x)
    try:
        st = os.stat(path)
        key = (path, st.st_mtime_ns, st.st_size)   # a rewritten file is read again
    except OSError:
        key = (path, None, None)
    if key not in _FRAME_CACHE:
        from localshade.io.exr import read_exr
        if len(_FRAME_CACHE) >= 4:
            _FRAME_CACHE.pop(next(iter(_FRAME_CACHE)))
        f = read_exr(path)
        f.attributes["source"] = path
        _FRAME_CACHE[key] = f
    return _FRAME_CACHE[key]


def reference_task(spec: dict) -> dict:
    """Render the reference (and its noise-floor twin) of one reference key.

    ``spec``: ``key, scene, params, spp, seed, resolution, integrator, noise_seed`` (None: no
    twin), ``variant``.  Returns ``{"key", "reference": Frame, "noise": Frame | None, "seconds",
    "host", "variant"}``.
    """
    _init_runtime(spec.get("variant"))
    from localshade import runtime
    from localshade.reference.direct import render_reference
    from localshade.scene.loading import load_scene
    t0 = time.perf_counter()
    loaded = load_scene(spec["scene"], resolution=spec["resolution"], spp=spec["spp"], params=dict(spec["params"]))
    ref = render_reference(None, loaded=loaded, seed=spec["seed"], integrator=spec["integrator"])
    noise = None
    if spec.get("noise_seed") is not None:
        noise = render_reference(None, loaded=loaded, seed=spec["noise_seed"], integrator=spec["integrator"])
    return {"key": spec["key"], "reference": ref, "noise": noise, "seconds": time.perf_counter() - t0,
            "host": _host(), "variant": runtime.variant()}


def cell_task(spec: dict, ref: dict) -> dict:
    """Render one cell with the local model and compare it with its reference.

    ``spec``: ``hash, scene, params, model (LocalModel), spp, seed, resolution, unsupported,
    layers, variant``; ``ref``: ``{"reference": Frame | EXR path, "noise": Frame | path | None}``
    (a :func:`reference_task` result does).  Returns ``{"hash", "comparison": dict,
    "local": Frame, "seconds": {...}, "host", "variant"}``.
    """
    _init_runtime(spec.get("variant"))
    from localshade import runtime
    from localshade.measure.compare import compare_frames
    from localshade.local.render import render_local
    reference = _frame(ref["reference"])
    noise = _frame(ref.get("noise"))
    layers = list(spec["layers"])
    t0 = time.perf_counter()
    local = render_local(spec["scene"], spec["model"], spp=spec["spp"], seed=spec["seed"],
                         resolution=spec["resolution"], params=dict(spec["params"]),
                         per_light=any(lay.startswith("light_") for lay in layers),
                         unsupported=spec["unsupported"])
    t1 = time.perf_counter()
    cmp = compare_frames(reference, local, layers=layers, noise_floor=noise)
    t2 = time.perf_counter()
    return {"hash": spec["hash"], "comparison": jsonable(cmp.to_dict()), "local": local,
            "seconds": {"local": t1 - t0, "compare": t2 - t1}, "host": _host(), "variant": runtime.variant()}


def ladder_task(spec: dict, ref: dict) -> dict:
    """Run the exactness ladder of one (scene, params, shading) against its shared reference."""
    _init_runtime(spec.get("variant"))
    from localshade.measure.ladder import run_ladder
    t0 = time.perf_counter()
    rungs, _ = run_ladder(spec["scene"], spp=spec["spp"], seed=spec["seed"], resolution=spec["resolution"],
                          unsupported=spec["unsupported"], shading=spec["shading"], params=dict(spec["params"]),
                          reference=_frame(ref["reference"]))
    return {"hash": spec["hash"], "rungs": [{"name": r.name, "change": r.change, "metrics": jsonable(r.metrics)}
                                            for r in rungs],
            "seconds": time.perf_counter() - t0, "host": _host()}


# ---- results ----------------------------------------------------------------------------------

@dataclass
class StudyResult:
    """What :func:`run_study` did and found."""

    study: Study
    out: Path
    cells: list                      # Cell, in grid order
    records: dict                    # hash -> cell record (dict, as in cells/<hash>.json)
    ladders: list = field(default_factory=list)   # ladder records
    failures: list = field(default_factory=list)  # {"cell", "hash", "error"}
    rendered: dict = field(default_factory=lambda: {"references": 0, "cells": 0, "ladders": 0})
    resumed: int = 0
    rows: list = field(default_factory=list)
    plots: list = field(default_factory=list)     # paths relative to out
    report: Path | None = None

    def record(self, cell: Cell) -> dict | None:
        return self.records.get(cell.hash)








def _read_record(path: Path, expect_hash: str) -> dict | None:
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(rec, dict) or rec.get("format") != FORMAT or rec.get("hash") != expect_hash:
        return None
    return rec


def tidy_rows(study: Study, cells: list[Cell], records: Mapping[str, dict]) -> list[dict]:
    """The tidy table: one row per cell × layer × metric (see the module docstring)."""
    from localshade.measure import metrics as M
    rows = []
    for cell in cells:
        rec = records.get(cell.hash)
        if rec is None:
            continue
        cmp = rec["comparison"]
        nf = cmp.get("noise_floor") or {}
        layer_tables = [("beauty", cmp.get("metrics", {}), nf.get("metrics", {}))]
        for lay, vals in cmp.get("layers", {}).items():
            layer_tables.append((lay, vals, (nf.get("layers") or {}).get(lay, {})))
        for lay, vals, nvals in layer_tables:
            for m in study.metrics:
                if m not in vals:
                    continue
                row = {"study": study.name, "cell": cell.hash[:12], "scene": cell.scene_label}
                for a in study.axes:
                    row[a.key] = _show_value(cell.value(a.key)) if isinstance(cell.value(a.key), list) \
                        else cell.value(a.key)
                row.update({"layer": lay, "metric": m, "value": number(vals[m]),
                            "noise_floor": number(nvals[m]) if m in nvals else None,
                            "better": M.spec(m).better})
                rows.append(row)
    return rows


def _columns(study: Study) -> list[str]:
    return ["study", "cell", "scene"] + [a.key for a in study.axes] + ["layer", "metric", "value",
                                                                         "noise_floor", "better"]


def _csv_text(study: Study, rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=_columns(study), lineterminator="\n")
    w.writeheader()
    for r in rows:
        out = {}
        for k, v in r.items():
            if isinstance(v, bool):
                v = "true" if v else "false"
            elif isinstance(v, float):
                v = repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
            elif v is None:
                v = ""
            out[k] = v
        w.writerow(out)
    return buf.getvalue()


# ---- running ------------------------------------------------------------------------------------

class _Deferred:
    """An in-process 'future': runs when its result is asked for (``jobs == 1``)."""

    def __init__(self, fn, args):
        self.fn, self.args = fn, args

    def result(self):
        return self.fn(*self.args)


def _dask_client(address):
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler", "needs dask.distributed: pip install 'localshade[dask]'") from None
    try:
        return Client(address, timeout="20s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise InputError("--scheduler", f"cannot connect to the Dask scheduler at {address} ({exc})") from None


def run_study(study: Study, out: str | os.PathLike, *, jobs: int = 1, scheduler=None, resume: bool = True,
              progress: bool = False, report: bool = True) -> StudyResult:
    """Run (or resume) ``study`` into the folder ``out``; return a :class:`StudyResult`.

    ``scheduler`` is a Dask scheduler address (``"tcp://host:8786"``) or a
    ``distributed.Client``.  Raises :class:`InputError` after writing everything when some
    cells failed (listed in ``failures.json``).
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(out, "--out must be a folder, and this is a file")
    if out.is_dir() and any(out.iterdir()) and not (out / "study.json").is_file():
        raise InputError(out, "exists and is not a localshade study folder (no study.json); choose a new or "
                              "empty folder")
    if not out.parent.is_dir():
        raise InputError(out, f"cannot create: folder '{out.parent}' does not exist")
    if jobs < 1:
        raise InputError("--jobs", f"must be >= 1, got {jobs}")
    cells = expand(study)
    for sub in ("cells", "references", "ladders", "plots"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    atomic.write_text(out / "study.json", dumps({"format": FORMAT, "study": study.settings(), "cells": [
        {"hash": c.hash, "reference_key": c.reference_key, "scene": c.scene_label,
         "values": {k: v for k, v in c.values}, "params": dict(c.params)} for c in cells]}))
    res = StudyResult(study=study, out=out, cells=cells, records={})
    variant = os.environ.get("LOCALSHADE_VARIANT") or None

    # ---- what is already done ------------------------------------------------------------------
    unique: dict[str, Cell] = {}
    for c in cells:
        unique.setdefault(c.hash, c)
    pending: list[Cell] = []
    for h, c in unique.items():
        rec = _read_record(out / "cells" / f"{h}.json", h) if resume else None
        if rec is not None:
            res.records[h] = rec
            res.resumed += 1
        else:
            pending.append(c)
    ladder_specs = _ladder_specs(study, cells, variant) if study.ladder else []
    pending_ladders = []
    for spec in ladder_specs:
        p = out / "ladders" / f"{spec['hash']}.json"
        rec = _read_record(p, spec["hash"]) if resume else None
        if rec is not None:
            res.ladders.append(rec)
        else:
            pending_ladders.append(spec)
    need_refs: dict[str, Cell] = {}
    for c in pending:
        need_refs.setdefault(c.reference_key, c)
    for spec in pending_ladders:
        need_refs.setdefault(spec["reference_key"], spec["cell"])
    ref_specs = {}
    ref_on_disk = {}
    for key, c in need_refs.items():
        rp, npth = _ref_paths(out, key)
        if resume and rp.is_file() and (not study.noise_floor or npth.is_file()) and \
                _readable(rp) and (not study.noise_floor or _readable(npth)):
            ref_on_disk[key] = {"reference": str(rp), "noise": str(npth) if study.noise_floor else None}
        else:
            ref_specs[key] = {"key": key, "scene": str(c.scene), "params": list(c.params), "spp": study.spp,
                              "seed": study.seed, "resolution": study.resolution, "integrator": study.reference,
                              "noise_seed": study.seed + NOISE_SEED_OFFSET if study.noise_floor else None,
                              "variant": variant}

    def cell_spec(c: Cell) -> dict:
        return {"hash": c.hash, "scene": str(c.scene), "params": list(c.params), "model": c.model,
                "spp": study.spp, "seed": study.seed, "resolution": study.resolution,
                "unsupported": study.unsupported, "layers": list(study.layers), "variant": variant}

    # ---- run ------------------------------------------------------------------------------------
    total = len(ref_specs) + len(pending) + len(pending_ladders)
    from tqdm import tqdm
    bar = tqdm(total=total, desc=study.name, unit="render", disable=not progress or total == 0, leave=False)
    cells_by_ref: dict[str, list[Cell]] = {}
    for c in pending:
        cells_by_ref.setdefault(c.reference_key, []).append(c)
    ladders_by_ref: dict[str, list[dict]] = {}
    for spec in pending_ladders:
        ladders_by_ref.setdefault(spec["reference_key"], []).append(spec)

    def on_reference(key, result):
        rp, npth = _ref_paths(out, key)
        from localshade.io.exr import write_exr
        write_exr(rp, result["reference"])
        if result.get("noise") is not None:
            write_exr(npth, result["noise"])
        res.rendered["references"] += 1

    def on_cell(c: Cell, result):
        rec = _cell_record(study, c, result, out)
        if study.save_images and result.get("local") is not None:
            from localshade.io.exr import write_exr
            write_exr(out / "cells" / f"{c.hash}.exr", result["local"])
        atomic.write_text(out / "cells" / f"{c.hash}.json", dumps(rec))
        res.records[c.hash] = json.loads(dumps(rec))
        res.rendered["cells"] += 1

    def on_ladder(spec, result):
        rec = {"format": FORMAT, "hash": spec["hash"], "scene": spec["cell"].scene_label,
               "params": dict(spec["params"]), "shading": spec["shading"], "reference_key": spec["reference_key"],
               "rungs": result["rungs"], "seconds": result["seconds"], "host": result["host"],
               "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        atomic.write_text(out / "ladders" / f"{spec['hash']}.json", dumps(rec))
        res.ladders.append(json.loads(dumps(rec)))
        res.rendered["ladders"] += 1

    def on_failure(what: str, h: str | None, exc: BaseException):
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        if not isinstance(exc, InputError):
            msg = f"{type(exc).__name__}: {msg}"
        res.failures.append({"task": what, "hash": h, "error": msg,
                             "traceback": "".join(traceback.format_exception(exc)) if not isinstance(exc, InputError)
                             else None})

    try:
        if scheduler is not None:
            _run_dask(scheduler, ref_specs, ref_on_disk, cells_by_ref, ladders_by_ref, cell_spec,
                      on_reference, on_cell, on_ladder, on_failure, bar)
        else:
            _run_local(out, jobs, variant, ref_specs, ref_on_disk, cells_by_ref, ladders_by_ref, cell_spec,
                       on_reference, on_cell, on_ladder, on_failure, bar)
    finally:
        bar.close()

    # ---- tables, plots, report --------------------------------------------------------------------
    order = {s["hash"]: i for i, s in enumerate(ladder_specs)}
    res.ladders.sort(key=lambda r: order.get(r["hash"], 0))
    res.rows = tidy_rows(study, cells, res.records)
    atomic.write_text(out / "results.csv", _csv_text(study, res.rows))
    atomic.write_text(out / "results.json", dumps({"format": FORMAT, "study": study.settings(),
                                                  "columns": _columns(study), "rows": res.rows}))
    if res.failures:
        atomic.write_text(out / "failures.json", dumps(res.failures))
    elif (out / "failures.json").exists():
        (out / "failures.json").unlink()
    from localshade.study import plots as study_plots
    res.plots = study_plots.write_plots(res)
    if report:
        from localshade.report.html import write_study_report
        res.report = write_study_report(res, out)
    if res.failures:
        first = res.failures[0]
        raise InputError(study.path, f"{len(res.failures)} of {total} render task(s) failed "
                                     f"(see {out / 'failures.json'}); first: {first['task']}: {first['error']}")
    return res


def _readable(path: Path) -> bool:
    """Whether a stored EXR reads back (a damaged reference is rendered again, not trusted)."""
    try:
        _frame(str(path))
    except InputError:
        return False
    return True


def _ref_paths(out: Path, key: str) -> tuple[Path, Path]:
    return out / "references" / f"{key}.exr", out / "references" / f"{key}.noise.exr"


def _ladder_specs(study: Study, cells: list[Cell], variant) -> list[dict]:
    shadings = [v for a in study.axes if a.key in ("shading", "set.shading") for v in a.values]
    shadings = [s for s in shadings if s in LADDER_SHADINGS] or ["phong"]
    specs, seen = [], set()
    for c in cells:
        for s in shadings:
            h = _digest({"format": FORMAT, "kind": "ladder", "reference": c.reference_key, "shading": s,
                         "unsupported": study.unsupported})
            if h in seen:
                continue
            seen.add(h)
            specs.append({"hash": h, "reference_key": c.reference_key, "cell": c, "scene": str(c.scene),
                          "params": list(c.params), "spp": study.spp, "seed": study.seed,
                          "resolution": study.resolution, "unsupported": study.unsupported, "shading": s,
                          "variant": variant})
    return specs


def _strip(spec: dict) -> dict:
    return {k: v for k, v in spec.items() if k != "cell"}


def _cell_record(study: Study, c: Cell, result: dict, out: Path) -> dict:
    cmp = result["comparison"]
    return {"format": FORMAT, "hash": c.hash, "reference_key": c.reference_key, "study": study.name,
            "scene": c.scene_label, "scene_path": str(c.scene), "values": {k: v for k, v in c.values},
            "params": dict(c.params), "model": c.model.to_dict(), "spp": study.spp, "seed": study.seed,
            "resolution": list(study.resolution) if study.resolution else None, "reference": study.reference,
            "layers": list(study.layers), "unsupported": study.unsupported,
            "metrics": cmp.get("metrics", {}),
            "noise_floor": (cmp.get("noise_floor") or {}).get("metrics"),
            "comparison": cmp, "seconds": result["seconds"], "host": result["host"],
            "variant": result.get("variant"),
            "local_exr": f"cells/{c.hash}.exr" if study.save_images else None,
            "reference_exr": f"references/{c.reference_key}.exr",
            "noise_exr": f"references/{c.reference_key}.noise.exr" if study.noise_floor else None,
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}


def _run_local(out, jobs, variant, ref_specs, ref_on_disk, cells_by_ref, ladders_by_ref, cell_spec,
               on_reference, on_cell, on_ladder, on_failure, bar):
    """In-process (jobs == 1) or a spawn-context process pool; references first, cells as they unblock."""
    import concurrent.futures as cf
    if jobs == 1:
        ex = None
        submit = lambda fn, *a: _Deferred(fn, a)  # noqa: E731
    else:
        import multiprocessing
        threads = max(1, (os.cpu_count() or 1) // jobs)
        ex = cf.ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
                                    initializer=_worker_init, initargs=(variant, threads))
        submit = ex.submit
    futures: dict = {}

    def dependants(key, ref):
        for c in cells_by_ref.get(key, []):
            futures[submit(cell_task, cell_spec(c), ref)] = ("cell", c)
        for spec in ladders_by_ref.get(key, []):
            futures[submit(ladder_task, _strip(spec), ref)] = ("ladder", spec)

    try:
        for key, spec in ref_specs.items():
            futures[submit(reference_task, spec)] = ("reference", key)
        for key, ref in ref_on_disk.items():
            dependants(key, ref)
        while futures:
            if ex is None:
                fut = next(iter(futures))
                done = [fut]
            else:
                done, _ = cf.wait(list(futures), return_when=cf.FIRST_COMPLETED)
            for fut in done:
                kind, what = futures.pop(fut)
                try:
                    result = fut.result()
                except Exception as exc:  # noqa: BLE001 - every failure is recorded, the rest go on
                    if kind == "reference":
                        for c in cells_by_ref.get(what, []):
                            on_failure(f"cell {c.label}", c.hash, exc)
                        for spec in ladders_by_ref.get(what, []):
                            on_failure(f"ladder {spec['cell'].scene_label} {spec['shading']}", spec["hash"], exc)
                        bar.update(1 + len(cells_by_ref.get(what, [])) + len(ladders_by_ref.get(what, [])))
                    else:
                        on_failure(*_task_label(kind, what), exc)
                        bar.update(1)
                    continue
                if kind == "reference":
                    on_reference(what, result)
                    # In-process: hand the frames on; a pool: the EXRs just written (no re-pickling).
                    if ex is None:
                        ref = {"reference": result["reference"], "noise": result.get("noise")}
                    else:
                        rp, npth = _ref_paths(out, what)
                        ref = {"reference": str(rp), "noise": str(npth) if result.get("noise") is not None else None}
                    dependants(what, ref)
                elif kind == "cell":
                    on_cell(what, result)
                else:
                    on_ladder(what, result)
                bar.update(1)
    except BaseException:
        if ex is not None:
            ex.shutdown(wait=False, cancel_futures=True)
            ex = None
        raise
    finally:
        if ex is not None:
            ex.shutdown(wait=True)


def _task_label(kind: str, what) -> tuple[str, str]:
    """(label, hash) of a cell or ladder task, for ``failures.json``."""
    if kind == "cell":
        return f"cell {what.label}", what.hash
    return f"ladder {what['cell'].scene_label}", what["hash"]


def _run_dask(scheduler, ref_specs, ref_on_disk, cells_by_ref, ladders_by_ref, cell_spec,
              on_reference, on_cell, on_ladder, on_failure, bar):
    """Submit everything to a Dask cluster: cells depend on their reference's future."""
    own = not hasattr(scheduler, "submit")
    client = _dask_client(scheduler) if own else scheduler
    from distributed import as_completed
    try:
        futures = {}
        ref_futs = {}
        for key, spec in ref_specs.items():
            f = client.submit(reference_task, spec, key=f"localshade-reference-{key}", pure=False)
            ref_futs[key] = f
            futures[f] = ("reference", key)
        for key, ref in ref_on_disk.items():
            # the workers may not see this machine's disk: ship the frames
            data = {"reference": _frame(ref["reference"]), "noise": _frame(ref.get("noise"))}
            ref_futs[key] = client.scatter([data], hash=False)[0]
        for key, rf in ref_futs.items():
            for c in cells_by_ref.get(key, []):
                f = client.submit(cell_task, cell_spec(c), rf, key=f"localshade-cell-{c.hash}", pure=False)
                futures[f] = ("cell", c)
            for spec in ladders_by_ref.get(key, []):
                f = client.submit(ladder_task, _strip(spec), rf, key=f"localshade-ladder-{spec['hash']}", pure=False)
                futures[f] = ("ladder", spec)
        for fut in as_completed(list(futures), loop=client.loop):
            kind, what = futures[fut]
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001
                if kind != "reference":
                    on_failure(*_task_label(kind, what), exc)
                bar.update(1)
                continue
            if kind == "reference":
                on_reference(what, result)
            elif kind == "cell":
                on_cell(what, result)
            else:
                on_ladder(what, result)
            bar.update(1)
    finally:
        if own:
            client.close()
