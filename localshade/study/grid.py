"""The study grid: parse and validate a study file (:func:`load_study`, :func:`parse_study`) and
expand it into cells (:func:`expand`) — scenes × the product of the grid axes, each with its hash
and its reference (the reference service's :class:`~localshade.reference.service.ReferenceRequest`,
tessellated as the cell's local model is).  The file format is described in :mod:`localshade.study`.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, get_args

from localshade.errors import InputError
from localshade.io.toml_schema import Where, flatten, override_value, read_toml, show_value, suggest, toml_type
from localshade.limits import check_seed, check_spp
from localshade.local.config import PRESETS, LocalModel, Shading, apply_overrides, preset
from localshade.reference.fingerprint import canonical_json, param_text, scene_files
from localshade.reference.service import INTEGRATORS, ReferenceRequest, request_key

__all__ = ["Axis", "Cell", "Study", "load_study", "parse_study", "expand", "DEFAULT_METRICS", "FORMAT"]

#: Bumped when a cell record or the cell-hash recipe changes (2: the reference service's keys).
FORMAT = 2
DEFAULT_METRICS = ("relmse", "rmse", "flip")
SHADINGS = get_args(Shading)
LADDER_SHADINGS = ("flat", "gouraud", "phong")
REFERENCES = INTEGRATORS
TOP_KEYS = ("study", "grid", "set", "params", "scenes", "metrics")
STUDY_KEYS = ("name", "description", "scenes", "spp", "seed", "resolution", "reference", "model", "metrics",
              "layers", "noise_floor", "ladder", "fit", "unsupported", "save_images", "report_cases")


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
        xs = [as_number(v) for v in self.values]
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
    #: what the reference of this cell is (the reference service's request, tessellated as the model)
    request: ReferenceRequest | None = None

    @property
    def label(self) -> str:
        parts = [f"scene={self.scene_label}"] + [f"{k}={show_value(v)}" for k, v in self.values]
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
    #: fit the local model's parameters per cell too (``localshade.fit``): mapped and fitted errors
    fit: bool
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
                "layers": list(self.layers), "noise_floor": self.noise_floor, "ladder": self.ladder, "fit": self.fit,
                "unsupported": self.unsupported, "save_images": self.save_images,
                "axes": {a.key: list(a.values) for a in self.axes},
                "set": dict(self.fixed_set), "params": dict(self.fixed_params)}


# ---- parsing ---------------------------------------------------------------------------------

def as_number(v) -> float | None:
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


class _Err:
    """``err(where, key, problem)``: ``file: [study] key 'k': problem`` (:class:`~localshade.io.toml_schema.Where`)."""

    def __init__(self, path: Path):
        self.path = path

    def __call__(self, where: str, key: str | None, problem: str) -> InputError:
        return Where(self.path, where, colon=False).error(key, problem)


def load_study(path: str | os.PathLike) -> Study:
    """Read and validate a study file (see :mod:`localshade.study`); :class:`InputError` on any problem."""
    _, data = read_toml(path, "study file")
    return parse_study(data, path)


def parse_study(data: Mapping, path: str | os.PathLike) -> Study:
    """Validate an already parsed study document; ``path`` names it and anchors relative scenes."""
    path = Path(path)
    err = _Err(path)
    for k in data:
        if k not in TOP_KEYS:
            raise err("top level", k, f"unknown key{suggest(k, TOP_KEYS)}; valid: {', '.join(TOP_KEYS)}")
    st = data.get("study")
    if st is None:
        raise err("top level", None, "missing the [study] table (name, scenes, spp, ...)")
    if not isinstance(st, dict):
        raise err("top level", "study", f"must be a table [study], got {toml_type(st)}")
    for k in st:
        if k not in STUDY_KEYS:
            raise err("[study]", k, f"unknown key{suggest(k, STUDY_KEYS)}; valid: {', '.join(STUDY_KEYS)}")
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
            raise err(where, key, f"must be a non-empty string, got {toml_type(v)} {v!r}"
                      if not isinstance(v, str) else "must not be empty")
        if isinstance(v, str) and any(ord(c) < 32 for c in v):
            raise err(where, key, "must not contain control characters")
        return v

    def integer(key, default, lo, hi=2**32 - 1):
        v, where = get(key, default)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int):
            raise err(where, key, f"must be an integer >= {lo}, got {toml_type(v)} {v!r}")
        if not lo <= v <= hi:
            raise err(where, key, f"must be in {lo}..{hi}, got {v}")
        return v

    def boolean(key, default):
        v, where = get(key, default)
        if not isinstance(v, bool):
            raise err(where, key, f"must be true or false, got {toml_type(v)} {v!r}")
        return v

    def choice(key, default, choices):
        v, where = get(key, default)
        if not isinstance(v, str) or v not in choices:
            raise err(where, key, f"{v!r} is not one of {', '.join(choices)}{suggest(v, choices)}")
        return v

    def strings(key, default, *, top=False):
        v, where = get(key, default, top=top)
        if v is None:
            return None, where
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise err(where, key, f"must be an array of strings, got {toml_type(v)} {v!r}")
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
    spp_v, where_ = get("spp")
    spp = None if spp_v is None else Where(path, where_, colon=False).checked("spp", check_spp, spp_v, "spp")
    seed_v, where_ = get("seed", 0)
    seed = Where(path, where_, colon=False).checked("seed", check_seed, seed_v, "seed")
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
            raise err(mwhere, "metrics", f"unknown metric '{m}'{suggest(m, METRIC_KEYS)}; "
                                         f"valid: {', '.join(METRIC_KEYS)}")
    layers, lwhere = strings("layers", [])
    for lay in layers:
        if lay in ("", "beauty"):
            raise err(lwhere, "layers", "the beauty is always compared; list only other layers")
    noise = boolean("noise_floor", True)
    ladder = boolean("ladder", False)
    fit = boolean("fit", False)
    unsupported = choice("unsupported", "error", ("error", "mask"))
    save_images = boolean("save_images", True)
    report_cases = integer("report_cases", 24, 0, 10_000)

    # ---- fixed overrides ------------------------------------------------------------------
    fixed_set = _table_items(data, "set", err)
    for k, v in fixed_set:
        override_value(Where(path, "[set]", colon=False), k, v)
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
        raise err("top level", "grid", f"must be a table [grid], got {toml_type(grid)}")
    axes = []
    from dataclasses import fields as dc_fields
    field_names = [f.name for f in dc_fields(LocalModel) if f.name not in ("attenuation_by_light",)]
    valid_keys = ["model", "shading"] + [f"set.{f}" for f in field_names]
    for key, values in flatten(grid):
        G = "[grid]"
        head, _, rest = key.partition(".")
        if head not in ("model", "shading", "set", "param") or (head in ("model", "shading") and rest) \
                or (head in ("set", "param") and not rest):
            if head in ("set", "param") and not rest:
                problem = f"needs a name: {head}.<{'field' if head == 'set' else 'name'}>"
            elif key in field_names:
                problem = f"unknown grid axis (did you mean 'set.{key}'?)"
            else:
                problem = (f"unknown grid axis{suggest(key, valid_keys)}; valid: model, shading, "
                           "set.<local-model field>, param.<scene $parameter>")
            raise err(G, key, problem)
        if not isinstance(values, list):
            raise err(G, key, f"must be an array of values, got {toml_type(values)} {values!r}")
        if not values:
            raise err(G, key, "must list at least one value")
        seen = []
        for v in values:
            c = json.dumps(v, sort_keys=True)
            if c in seen:
                raise err(G, key, f"lists {show_value(v)} twice")
            seen.append(c)
        if head == "model":
            for v in values:
                if not isinstance(v, str) or v not in PRESETS:
                    raise err(G, key, f"{v!r} is not a preset ({', '.join(PRESETS)}){suggest(v, PRESETS)}")
        elif head == "shading":
            for v in values:
                if not isinstance(v, str) or v not in SHADINGS:
                    raise err(G, key, f"{v!r} is not one of {', '.join(SHADINGS)}{suggest(v, SHADINGS)}")
        elif head == "set":
            if rest == "shading" and any(a.key == "shading" for a in axes) or \
                    rest == "shading" and "shading" in grid:
                raise err(G, key, "duplicates the 'shading' axis; give one of them")
            field0 = rest.split(".")[0]
            if field0 not in field_names and field0 not in ("attenuation", "flaps"):
                near = suggest(field0, field_names)
                raise err(G, key, f"unknown local-model setting '{field0}'{near}; valid: {', '.join(field_names)}")
            for v in values:
                if isinstance(v, dict):
                    raise err(G, key, "values must be scalars or arrays, got a table")
                override_value(Where(path, G, colon=False), key, v)
                try:
                    apply_overrides(base_model, {rest: v})
                except InputError as exc:
                    raise err(G, key, f"value {show_value(v)}: {exc.problem}") from None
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
                    raise err(where, key, f"scene '{label}' has no ${p}{suggest(p, used)} (its parameters: {have})")
    return Study(path=Path(os.path.abspath(path)), name=name, description=description,
                 scenes=tuple(scene_paths), scene_labels=tuple(scenes), spp=spp, seed=seed,
                 resolution=resolution, reference=reference, model=model, metrics=tuple(metrics_v),
                 layers=tuple(layers), noise_floor=noise, ladder=ladder, fit=fit, unsupported=unsupported,
                 save_images=save_images, report_cases=report_cases, axes=tuple(axes),
                 fixed_set=tuple(fixed_set), fixed_params=tuple(fixed_params))


def _table_items(data, key, err) -> list[tuple[str, Any]]:
    t = data.get(key, {})
    if not isinstance(t, dict):
        raise err("top level", key, f"must be a table [{key}], got {toml_type(t)}")
    return flatten(t)


def _check_param_value(err, where, key, v):
    if isinstance(v, (list, dict)) or not isinstance(v, (str, int, float, bool)):
        raise err(where, key, f"scene parameters are strings, numbers or booleans, got {toml_type(v)} {v!r}")
    if isinstance(v, float) and not math.isfinite(v):
        raise err(where, key, f"must be finite, got {v}")


def _scene_parameters(scene: Path, err) -> set[str]:
    """Every ``$name`` the scene and the XML files it includes mention."""
    import re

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
    return hashlib.sha256(canonical_json(doc).encode()).hexdigest()


def expand(study: Study) -> list[Cell]:
    """Every cell of the study: scenes × the product of the grid axes, in file order.

    Cells with equal content (e.g. two axis values that resolve to the same model) share a hash.
    Raises :class:`InputError` naming the cell when a combination of overrides is invalid.
    """
    from localshade.reference.fingerprint import scene_fingerprint
    fingerprints: dict = {}
    cells = []
    combos = list(itertools.product(*[a.values for a in study.axes])) if study.axes else [()]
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
                desc = ", ".join(f"{k}={show_value(v)}" for k, v in values)
                raise InputError(study.path, f"[grid] cell ({desc}): {exc.problem}") from None
            ptext = tuple(sorted((k, param_text(v)) for k, v in params.items()))
            fk = (str(scene), ptext)
            if fk not in fingerprints:
                fingerprints[fk] = scene_fingerprint(scene, dict(ptext))
            fp = fingerprints[fk]
            request = ReferenceRequest(scene, ptext, spp=study.spp, seed=study.seed, resolution=study.resolution,
                                       integrator=study.reference, tessellate=int(model.tessellate or 0))
            ref_key = request_key(request, fingerprint=fp)     # the key ``check`` computes too
            content = {"format": FORMAT, "kind": "cell", "reference": ref_key, "model": model.to_dict(),
                       "layers": list(study.layers), "unsupported": study.unsupported}
            if study.fit:   # a fitted cell is another result (the key is unchanged without a fit)
                content["fit"] = True
            h = _digest(content)
            cells.append(Cell(scene=scene, scene_label=label, values=values, model=model, params=ptext,
                              hash=h, reference_key=ref_key, request=request))
    return cells


