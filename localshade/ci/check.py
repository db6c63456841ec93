r"""CI error thresholds: render every case of a suite, compare it with its cached reference, judge it.

``localshade check SUITE.toml`` and the pytest plugin (:mod:`localshade.ci.pytest_plugin`) both run
this module.  For each :class:`~localshade.ci.suite.Case`:

1. the local model (preset + ``shading``/``specular``/``shadows`` + ``set`` overrides) renders the
   scene (:func:`localshade.local.render.render_local`);
2. the **reference** (Mitsuba ``direct`` or ``path``, same sensor, spp and seed, so registered
   sample for sample) comes from the content-addressed :class:`~localshade.reference.cache.ReferenceCache`,
   or is rendered and stored there;
3. a **second reference** at seed ``seed + 1`` (also cached) gives the **noise floor**: every
   metric between the two references, measured on the same pixels with the same parameters
   (:func:`localshade.measure.compare.compare_frames` ``noise_floor=``);
4. every ``fail`` and ``warn`` limit is applied to every requested layer.  A limit stricter than
   the noise floor is *flagged* (a warning): a perfect local model could not meet it reliably.

Verdicts and exit status
------------------------
=========  ==================================================================  ==========
status     meaning                                                             exit code
=========  ==================================================================  ==========
``pass``   no ``fail`` limit violated (``warn`` violations are reported)       0
``fail``   some ``fail`` limit violated                                        1
``error``  bad input in the case (scene, overrides, layers): one-line message  2
=========  ==================================================================  ==========

The run's exit code is the worst of its cases' (error > fail > pass).

The reference cache key
-----------------------
:func:`localshade.reference.cache.reference_key` over the scene fingerprint (the XML and every file it
loads, with ``$params``), the reference settings (:func:`reference_settings`: spp, seed,
resolution, integrator, per-light mode rule, path depth, tessellation, box filter and float32
RGBA film, Mitsuba variant) and the installed versions of mitsuba, drjit and localshade.

Baselines (``update_references``)
---------------------------------
``update_references=True`` re-renders the reference and the noise-floor reference of every
selected case (``missing_only=True``: only those the cache lacks or holds corrupt) into a staging
cache inside the cache root, and publishes them only after **all** of them rendered: an
interrupted or failed update leaves the cache as it was.  Publishing is one atomic rename per
entry.  The check then runs as usual against the new references.

Concurrency and faults
----------------------
Entries are written by :meth:`ReferenceCache.put` (staged, flock-serialised per key, verified on
read), so several ``check`` processes may share a cache; a corrupt entry is discarded and
rendered again.  ``jobs > 1`` runs cases in a :class:`~concurrent.futures.ProcessPoolExecutor`
with the ``spawn`` start method; each worker calls :func:`localshade.plugins.ready`.  Output files
(JUnit, JSON, images) are written atomically (:mod:`localshade.io.atomic`).

What this module does not do: it never changes a limit, and it never turns a missing reference
into a pass.
"""
from __future__ import annotations

import dataclasses
import os
import platform
import re
import shutil
import tempfile
import time
import xml.etree.ElementTree as ET
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

from localshade._version import __version__
from localshade.io import atomic
from localshade.io.jsonio import dumps, format_number, jsonable
from localshade.reference.cache import ReferenceCache, current_versions, reference_key, scene_fingerprint, scene_files
from localshade.errors import InputError
from localshade.ci.suite import Case, Suite, load_suite, select

__all__ = [
    "PASS", "FAIL", "ERROR", "NOISE_SEED_OFFSET",
    "Row", "ReferenceUse", "CaseResult", "CheckResult",
    "run_check", "run_case", "case_model", "reference_settings",
    "format_table", "format_case", "to_junit", "to_json", "write_junit", "write_json",
]

PASS, FAIL, ERROR = "pass", "fail", "error"
#: The noise-floor reference uses seed + 1 (seed − 1 when seed + 1 would not fit 32 bits).
NOISE_SEED_OFFSET = 1
_U32 = 2 ** 32
BEAUTY = "beauty"
IMAGES = ("none", "failures", "all")


# ---- results ---------------------------------------------------------------------------------

@dataclass
class Row:
    """One limit applied to one layer of one case: a line of the table.

    ``metric`` is a metric name or ``"pixels"`` (the idiff-style rule, whose ``value`` and
    ``noise_floor`` are fractions of pixels).  ``kind`` is ``"fail"`` or ``"warn"``.  ``verdict``:
    ``"pass"``, ``"fail"`` (a violated fail limit), ``"warn"`` (a violated warn limit) or
    ``"skip"`` (not measurable on this layer, see ``note``).  ``below_noise_floor`` is True when
    the limit is stricter than the noise floor (None when unknown).
    """

    case: str
    layer: str
    metric: str
    value: float | None
    limit: float
    kind: str
    noise_floor: float | None
    verdict: str
    below_noise_floor: bool | None = None
    higher_is_better: bool = False
    label: str = ""          # e.g. "pixels(|Δ|>0.01 & relΔ>0.05)"
    note: str = ""

    @property
    def name(self) -> str:
        """``relmse`` for the beauty, ``diffuse.relmse`` for a layer."""
        m = self.label or self.metric
        return m if self.layer == BEAUTY else f"{self.layer}.{m}"

    @property
    def limit_text(self) -> str:
        op = ">=" if self.higher_is_better else "<="
        return f"{op} {self.limit:g}" + (" (warn)" if self.kind == "warn" else "")

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["name"] = self.name
        return d


@dataclass
class ReferenceUse:
    """Where one reference of a case came from.

    ``role``: ``"reference"`` or ``"noise floor"``; ``status``: ``"hit"`` (read from the cache),
    ``"rendered"`` (rendered and stored) or ``"uncached"`` (rendered, not stored: the stored entry
    verified but could not be read back); ``discarded``: why a corrupt entry was thrown away
    first, if one was.
    """

    role: str
    seed: int
    key: str
    status: str
    path: str | None
    discarded: str | None = None


@dataclass
class CaseResult:
    """Everything one case produced (plain data: it crosses process boundaries)."""

    name: str
    scene: str
    status: str
    rows: list[Row] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    error: str | None = None
    seconds: float = 0.0
    references: list[ReferenceUse] = field(default_factory=list)
    comparison: dict | None = None
    images: dict[str, str] = field(default_factory=dict)
    description: str = ""
    #: exactness-ladder rungs ``{name, change, metrics}`` when the case asks for them
    ladder: list | None = None

    @property
    def passed(self) -> bool:
        return self.status == PASS

    # ---- the record protocol of localshade.report.html.write_check_report ----------------------
    @property
    def local(self) -> str | None:
        """The local render's EXR, when images were written."""
        return self.images.get("local")

    @property
    def reference(self) -> str | None:
        """The reference EXR (the written copy, else the cache entry)."""
        return self.images.get("reference") or (self.references[0].path if self.references else None)

    @property
    def noise_floor(self) -> str | None:
        """The noise-floor reference EXR (the cache entry)."""
        return self.references[1].path if len(self.references) > 1 else None

    @property
    def verdicts(self) -> list[dict]:
        """The limit rows as plain records (metric, layer, kind, op, limit, value, noise floor, status)."""
        out = []
        for r in self.rows:
            notes = [n for n in (r.note, "limit beyond the noise floor" if r.below_noise_floor else "") if n]
            out.append({"metric": r.label or r.metric, "layer": r.layer, "kind": r.kind,
                        "op": ">=" if r.higher_is_better else "<=", "limit": r.limit, "value": r.value,
                        "noise_floor": r.noise_floor, "status": r.verdict, "note": "; ".join(notes)})
        return out

    @property
    def info(self) -> dict:
        refs = ", ".join(f"{r.role} seed {r.seed}: {r.status}" for r in self.references)
        return {"scene": self.scene, "seconds": f"{self.seconds:.2f}", "references": refs,
                **({"warnings": "; ".join(self.warnings)} if self.warnings else {})}

    def to_dict(self) -> dict:
        return {
            "name": self.name, "description": self.description, "scene": self.scene,
            "status": self.status, "seconds": self.seconds, "error": self.error,
            "failures": list(self.failures), "warnings": list(self.warnings),
            "rows": [r.to_dict() for r in self.rows],
            "references": [dataclasses.asdict(r) for r in self.references],
            "images": dict(self.images), "comparison": self.comparison,
        }


@dataclass
class CheckResult:
    """The result of :func:`run_check`: the cases in suite order plus cache statistics."""

    suite: str
    cases: list[CaseResult]
    cache: str
    seconds: float = 0.0
    jobs: int = 1
    updated: dict | None = None     # {"rendered": [...], "kept": [...]} with update_references
    versions: dict = field(default_factory=dict)

    @property
    def failed(self) -> list[CaseResult]:
        return [c for c in self.cases if c.status == FAIL]

    @property
    def errors(self) -> list[CaseResult]:
        return [c for c in self.cases if c.status == ERROR]

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.cases)

    @property
    def status(self) -> str:
        return ERROR if self.errors else FAIL if self.failed else PASS

    @property
    def exit_code(self) -> int:
        """0 all pass, 1 some case failed, 2 some case had bad input."""
        return {PASS: 0, FAIL: 1, ERROR: 2}[self.status]

    @property
    def cache_stats(self) -> dict:
        """How the references were obtained: ``hits``, ``rendered``, ``corrupt`` (discarded and
        rendered again) and ``uncached``."""
        refs = [r for c in self.cases for r in c.references]
        return {"hits": sum(r.status == "hit" for r in refs),
                "rendered": sum(r.status == "rendered" for r in refs),
                "uncached": sum(r.status == "uncached" for r in refs),
                "corrupt": sum(r.discarded is not None for r in refs)}

    def to_dict(self) -> dict:
        return {"suite": self.suite, "status": self.status, "exit_code": self.exit_code,
                "passed": self.passed, "seconds": self.seconds, "jobs": self.jobs,
                "cache": {"root": self.cache, **self.cache_stats},
                "updated": self.updated, "versions": self.versions,
                "counts": {"cases": len(self.cases), "passed": sum(c.passed for c in self.cases),
                           "failed": len(self.failed), "errors": len(self.errors)},
                "cases": [c.to_dict() for c in self.cases]}


# ---- the case's model, scene and reference settings -----------------------------------------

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


def _param_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"     # Mitsuba's XML booleans (str(True) is refused)
    return str(v)


def scene_params(case: Case) -> dict[str, str]:
    """The case's ``$parameters`` as the strings Mitsuba's loader takes."""
    return {k: _param_text(v) for k, v in case.params.items()}


def noise_seed(seed: int) -> int:
    """The seed of the noise-floor reference: ``seed + 1`` (``seed − 1`` at the top of 32 bits)."""
    return seed + NOISE_SEED_OFFSET if seed + NOISE_SEED_OFFSET < _U32 else seed - NOISE_SEED_OFFSET


def reference_settings(case: Case, loaded, seed: int, *, tessellate: int = 0) -> dict:
    """Everything a reference render depends on besides the scene files and software versions.

    ``loaded`` is the :class:`~localshade.scene.loading.LoadedScene` (its resolved spp and resolution).
    """
    from localshade import runtime
    return {
        "renderer": "localshade.reference.direct.render_reference",
        "integrator": case.integrator,
        "mode": "auto",                       # each delta emitter alone when all are delta
        "max_depth": 6 if case.integrator == "path" else None,
        "spp": int(loaded.spp),
        "seed": int(seed),
        "resolution": [int(loaded.resolution[0]), int(loaded.resolution[1])],
        "tessellate": int(tessellate),
        "film": {"type": "hdrfilm", "rfilter": "box", "pixel_format": "rgba", "component_format": "float32"},
        "variant": runtime.variant() or runtime.resolve_variant(),
    }


def _load(case: Case, model):
    from localshade.scene.loading import load_scene
    kw = {"tessellate": model.tessellate} if model.tessellate else {}
    return load_scene(case.scene, resolution=case.resolution, spp=case.spp, params=scene_params(case), **kw)


def _render_reference(case: Case, loaded, seed: int):
    """Render one reference of ``case`` (module level so that tests can count calls)."""
    from localshade.reference.direct import render_reference
    return render_reference(None, loaded=loaded, seed=seed, integrator=case.integrator)


def _render_local(case: Case, model, loaded):
    from localshade.local.render import render_local
    per_light = any(layer.startswith("light_") for layer in case.layers)
    return render_local(None, model, loaded=loaded, seed=case.seed, per_light=per_light,
                        unsupported=case.unsupported)


class _Ref:
    """The key and provenance of one reference of one case."""

    def __init__(self, case: Case, loaded, seed: int, role: str, model, fingerprint: str, files):
        self.case, self.loaded, self.seed, self.role = case, loaded, seed, role
        self.settings = reference_settings(case, loaded, seed, tessellate=model.tessellate)
        self.versions = current_versions()
        self.key = reference_key(case.scene, self.settings, self.versions,
                                 params=scene_params(case), fingerprint=fingerprint)
        self.provenance = {
            "scene": str(case.scene), "scene_fingerprint": fingerprint, "scene_files": files,
            "params": scene_params(case), "settings": self.settings, "versions": self.versions,
            "role": role, "case": case.name, "renderer": f"mitsuba:{case.integrator}",
            "host": platform.node(), "python": platform.python_version(),
            "written_by": f"localshade {__version__} check",
        }

    def render_into(self, holder: dict) -> Callable[[Path], None]:
        def writer(path: Path) -> None:
            from localshade.io.exr import write_exr
            frame = _render_reference(self.case, self.loaded, self.seed)
            holder["frame"] = frame
            write_exr(path, frame)
        return writer


def _references(case: Case, loaded, model) -> list[_Ref]:
    params = scene_params(case)
    fp = scene_fingerprint(case.scene, params)
    files = [r.written for r in scene_files(case.scene, params)]
    return [_Ref(case, loaded, case.seed, "reference", model, fp, files),
            _Ref(case, loaded, noise_seed(case.seed), "noise floor", model, fp, files)]


def _obtain(cache: ReferenceCache, ref: _Ref):
    """The reference Frame of ``ref`` from ``cache``, rendering and storing it when missing.

    A corrupt entry (``get`` verifies size and checksum) is discarded by the cache; an entry that
    verifies but does not read back as this render (wrong size, no beauty) is evicted here; both
    are rendered again.
    """
    before = len(cache.discarded)
    reasons: list[str] = []
    path = cache.get(ref.key)
    reasons += [why for _, why in cache.discarded[before:]]
    if path is not None:
        frame = _read_checked(path, ref)
        if frame is not None:
            frame.attributes["source"] = str(path)
            return frame, ReferenceUse(ref.role, ref.seed, ref.key, "hit", str(path))
        reasons.append("the entry verifies but does not read back as this render")
        _evict(cache, ref.key)
    holder: dict = {}
    before = len(cache.discarded)
    path = cache.put(ref.key, ref.render_into(holder), ref.provenance)
    reasons += [why for _, why in cache.discarded[before:]]
    status = "rendered"
    frame = holder.get("frame")
    if frame is None:                # another process stored it while this one waited for the lock
        frame = _read_checked(path, ref)
        status = "hit"
        if frame is None:
            frame, status = _render_reference(ref.case, ref.loaded, ref.seed), "uncached"
    frame.attributes["source"] = str(path)
    return frame, ReferenceUse(ref.role, ref.seed, ref.key, status, str(path), "; ".join(reasons) or None)


def _read_checked(path: Path, ref: _Ref):
    from localshade.io.exr import read_exr
    try:
        frame = read_exr(path)
    except InputError:
        return None
    if tuple(frame.size) != tuple(ref.loaded.resolution) or not all(c in frame.channels for c in "RGB"):
        return None
    return frame


# ---- judging ---------------------------------------------------------------------------------

def _single_light_layers(case: Case, loaded, local, *references) -> None:
    """With one emitter the reference renders it jointly (no ``light_<id>`` layer), and its beauty
    *is* that light's contribution: add it under the local render's name for the light."""
    if len(loaded.scene.emitters()) != 1:
        return
    for name in case.layers:
        if name.startswith("light_") and local.has_layer(name):
            for fr in references:
                if not fr.has_layer(name):
                    fr.set_layer(name, fr.rgb, ("R", "G", "B"))


def _check_layers(case: Case, reference, local) -> list[str]:
    layers = []
    for name in case.layers:
        if name == BEAUTY:
            continue
        missing = [role for role, fr in (("reference", reference), ("local render", local)) if not fr.has_layer(name)]
        if missing:
            ref_layers = ", ".join(l for l in reference.layers() if l) or "none"
            raise InputError(None, f"layer '{name}' is not in the {' or the '.join(missing)} "
                                   f"(the reference has: beauty, {ref_layers}; per-light layers exist only "
                                   f"when the reference renders each delta emitter alone)")
        layers.append(name)
    return layers


def _arrays(frame, layer: str, names):
    return frame.rgb if layer == BEAUTY else frame.layer(layer, names)


def _pixel_fraction(reference, test, layer, included, rule) -> float:
    from localshade.measure import metrics
    names = None if layer == BEAUTY else tuple(reference.layer_channels(layer))
    r = _arrays(reference, layer, names)
    t = _arrays(test, layer, names)
    return float(metrics.compute("fail_fraction", r, t, mask=included,
                                 abs_tol=rule.abs, rel_tol=rule.rel).value)


def _judge(case: Case, reference, noise, local, cmp) -> tuple[list[Row], list[str], list[str]]:
    rows: list[Row] = []
    failures: list[str] = []
    warnings: list[str] = []
    for layer in case.layers:
        for kind, th in (("fail", case.fail), ("warn", case.warn)):
            for lim in th.limits:
                hib = lim.higher_is_better
                if lim.metric == "flip" and layer != BEAUTY:
                    rows.append(Row(case.name, layer, lim.metric, None, lim.value, kind, None, "skip",
                                    None, hib, note="FLIP is measured on the beauty only"))
                    continue
                value = float(cmp.value(lim.metric, layer))
                nf = float(cmp.noise_floor.value(lim.metric, layer))
                below = cmp.below_noise_floor(lim.metric, lim.value, layer)
                bad = lim.violated(value)
                rows.append(Row(case.name, layer, lim.metric, value, lim.value, kind, nf,
                                ("fail" if kind == "fail" else "warn") if bad else "pass", below, hib))
            if th.pixels is not None:
                rule = th.pixels
                value = _pixel_fraction(reference, local, layer, cmp.included, rule)
                nf = _pixel_fraction(reference, noise, layer, cmp.included, rule)
                label = f"pixels(|Δ|>{rule.abs:g} & relΔ>{rule.rel:g})"
                rows.append(Row(case.name, layer, "pixels", value, rule.fraction, kind, nf,
                                ("fail" if kind == "fail" else "warn") if rule.violated(value) else "pass",
                                rule.fraction < nf, False, label=label))
    for row in rows:
        if row.verdict in ("fail", "warn"):
            op = "<" if row.higher_is_better else ">"
            msg = f"{row.name} {format_number(row.value)} {op} {row.limit:g}"
            (failures if row.verdict == "fail" else warnings).append(msg if row.verdict == "fail"
                                                                     else f"warn limit: {msg}")
        if row.below_noise_floor:
            rel = "above" if row.higher_is_better else "below"
            warnings.append(f"{row.kind} limit {row.name} {row.limit_text.split(' (')[0]} is {rel} the noise floor "
                            f"{format_number(row.noise_floor)}: a perfect local model could not meet it reliably")
    if not case.fail:
        warnings.append("the case has no fail limits: it can never fail")
    return rows, failures, warnings


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "case"


def _write_images(out_dir: Path, case: Case, reference, local, cmp, ref_path: str | None) -> dict[str, str]:
    from localshade.measure.compare import error_map, write_error_exr
    from localshade.io.exr import write_exr
    folder = Path(out_dir) / _safe_name(case.name)
    folder.mkdir(parents=True, exist_ok=True)
    out = {"local": str(folder / "local.exr"), "reference": str(folder / "reference.exr"),
           "error": str(folder / "error.exr")}
    write_exr(out["local"], local)
    if ref_path and Path(ref_path).is_file():
        with atomic.atomic_path(out["reference"]) as tmp:
            shutil.copyfile(ref_path, tmp)
    else:
        write_exr(out["reference"], reference)
    inc = cmp.included
    write_error_exr(out["error"], error_map(reference, local, "abs", mask=inc), flip=cmp.flip_map,
                    excluded=(~inc).astype("float32"),
                    extra={"rel": error_map(reference, local, "rel", mask=inc),
                           "relmse": error_map(reference, local, "relmse", mask=inc)},
                    attributes={"error": "error.Y = mean over R,G,B of |local - reference|; rel.Y = mean "
                                         "|Δ|/(|r|+0.01); relmse.Y = mean Δ²/(r²+0.01); excluded.Y = 1 where "
                                         "not measured", "case": case.name, "scene": str(case.scene)})
    return out


def run_case(case: Case, *, cache: ReferenceCache | str | os.PathLike | None = None,
             out_dir: str | os.PathLike | None = None, images: str = "failures") -> CaseResult:
    """Render, compare and judge one case; bad input becomes ``status == "error"``.

    ``out_dir`` with ``images`` ``"failures"`` (default) or ``"all"``: write ``local.exr`` (the
    current render with all its layers), ``reference.exr`` and ``error.exr`` (``error.Y``,
    ``rel.Y``, ``relmse.Y``, ``flip.Y``, ``excluded.Y``) into ``out_dir/<case name>/``.
    Exceptions other than :class:`~localshade.errors.InputError` propagate (they are bugs).
    """
    if images not in IMAGES:
        raise ValueError(f"images must be one of {IMAGES}, got {images!r}")
    cache = cache if isinstance(cache, ReferenceCache) else ReferenceCache(cache)
    t0 = time.monotonic()
    res = CaseResult(case.name, str(case.scene), PASS, description=case.description)
    try:
        from localshade import plugins
        plugins.ready()
        from localshade.measure.compare import COVERAGE_THRESHOLD, compare_frames
        model = case_model(case)
        loaded = _load(case, model)
        local = _render_local(case, model, loaded)
        frames = []
        for ref in _references(case, loaded, model):
            frame, use = _obtain(cache, ref)
            frames.append(frame)
            res.references.append(use)
            if use.discarded:
                res.warnings.append(f"cache entry {use.key[:12]} ({use.role}) was corrupt "
                                    f"({use.discarded}); rendered again")
        reference, noise = frames
        _single_light_layers(case, loaded, local, reference, noise)
        layers = _check_layers(case, reference, local)
        cmp = compare_frames(reference, local, layers=layers, noise_floor=noise,
                             coverage=COVERAGE_THRESHOLD if "coverage" in case.mask else None)
        res.rows, res.failures, warnings = _judge(case, reference, noise, local, cmp)
        res.warnings += warnings
        res.status = FAIL if res.failures else PASS
        res.comparison = jsonable(cmp.to_dict())
        if case.ladder:
            res.ladder = _ladder(case, model, loaded, reference)
        if out_dir is not None and (images == "all" or (images == "failures" and res.status == FAIL)):
            res.images = _write_images(Path(out_dir), case, reference, local, cmp, res.references[0].path)
    except InputError as exc:
        res.status = ERROR
        res.error = f"case '{case.name}': {exc}"
    res.seconds = time.monotonic() - t0
    return res


# ---- baselines -------------------------------------------------------------------------------

def _stage_case(case: Case, staging_root: str, main_root: str, missing_only: bool) -> list[dict]:
    """Render the references of ``case`` into the staging cache (worker side of an update)."""
    from localshade import plugins
    plugins.ready()
    main = ReferenceCache(main_root)
    staging = ReferenceCache(staging_root)
    model = case_model(case)
    loaded = _load(case, model)
    out = []
    for ref in _references(case, loaded, model):
        item = {"case": case.name, "role": ref.role, "seed": ref.seed, "key": ref.key,
                "provenance": ref.provenance}
        if missing_only and main.get(ref.key) is not None:
            item["status"] = "kept"
        else:
            staging.put(ref.key, ref.render_into({}), ref.provenance)
            item["status"] = "rendered"
        out.append(item)
    return out


def _evict(cache: ReferenceCache, key: str) -> None:
    """Move the entry of ``key`` out of the way (one rename into ``.trash``), then delete it.

    ReferenceCache.put() keeps a verified entry, so replacing one needs this first.
    """
    folder = cache.folder(key)
    if not folder.is_dir():
        return
    trash = cache.root / ".trash"
    trash.mkdir(parents=True, exist_ok=True)
    dest = Path(tempfile.mkdtemp(prefix=f"{key}.", dir=trash))
    try:
        os.rename(folder, dest / "entry")
    except FileNotFoundError:
        pass
    shutil.rmtree(dest, ignore_errors=True)


def _update(cases: list[Case], cache: ReferenceCache, *, missing_only: bool, pool=None) -> dict:
    """Stage every reference of ``cases``, then publish them all (see the module notes)."""
    (cache.root / ".staging").mkdir(parents=True, exist_ok=True)
    staging_root = Path(tempfile.mkdtemp(prefix="update-", dir=cache.root / ".staging"))
    try:
        args = [(c, str(staging_root), str(cache.root), missing_only) for c in cases]
        items: list[dict] = []
        errors: list[str] = []
        results = _map(_stage_case_safe, args, pool)
        for r in results:
            if isinstance(r, str):
                errors.append(r)
            else:
                items += r
        if errors:
            raise InputError(None, f"references not updated (the cache is unchanged): {errors[0]}")
        staging = ReferenceCache(staging_root)
        rendered, kept = [], []
        for it in items:
            if it["status"] == "kept":
                kept.append({k: it[k] for k in ("case", "role", "seed", "key")})
                continue
            src = staging.get(it["key"])
            if src is None:
                raise RuntimeError(f"staged reference {it['key']} does not verify")
            if not missing_only:
                _evict(cache, it["key"])
            cache.put(it["key"], lambda p, src=src: shutil.copyfile(src, p), it["provenance"])
            rendered.append({k: it[k] for k in ("case", "role", "seed", "key")})
        return {"mode": "missing-only" if missing_only else "all", "rendered": rendered, "kept": kept}
    finally:
        shutil.rmtree(staging_root, ignore_errors=True)


def _stage_case_safe(case, staging_root, main_root, missing_only):
    try:
        return _stage_case(case, staging_root, main_root, missing_only)
    except InputError as exc:
        return f"case '{case.name}': {exc}"


# ---- the run ---------------------------------------------------------------------------------

def _worker_init(variant: str | None) -> None:
    if variant:
        os.environ["LOCALSHADE_VARIANT"] = variant
    from localshade import plugins
    plugins.ready()


def _case_worker(case: Case, cache_root: str, lock_timeout: float, out_dir, images) -> CaseResult:
    return run_case(case, cache=ReferenceCache(cache_root, lock_timeout=lock_timeout),
                    out_dir=out_dir, images=images)


def _map(fn, arglist, pool, on_done=None) -> list:
    """``fn(*args)`` for each args, in order; through ``pool`` when given."""
    if pool is None:
        out = []
        for i, a in enumerate(arglist):
            out.append(fn(*a))
            if on_done:
                on_done(i, out[-1])
        return out
    futures = {pool.submit(fn, *a): i for i, a in enumerate(arglist)}
    out = [None] * len(arglist)
    for fut in as_completed(futures):
        i = futures[fut]
        out[i] = fut.result()
        if on_done:
            on_done(i, out[i])
    return out


def _open_cache(cache) -> ReferenceCache:
    c = cache if isinstance(cache, ReferenceCache) else ReferenceCache(cache)
    if c.root.exists() and not c.root.is_dir():
        raise InputError("--cache", f"'{c.root}' is a file, not a cache folder")
    probe = c.root
    while not probe.exists():
        probe = probe.parent
    if not os.access(probe, os.W_OK):
        raise InputError("--cache", f"cannot write the cache folder '{c.root}' ('{probe}' is not writable)")
    return c


def run_check(suite: Suite | str | os.PathLike, *, cache: ReferenceCache | str | os.PathLike | None = None,
              jobs: int = 1, update_references: bool = False, missing_only: bool = False,
              pattern: str | Iterable[str] | None = None, out_dir: str | os.PathLike | None = None,
              images: str = "failures",
              on_case: Callable[[CaseResult, int, int], None] | None = None) -> CheckResult:
    """Run every (selected) case of ``suite`` and return the :class:`CheckResult`.

    Parameters
    ----------
    suite : Suite or path
        A parsed suite or a suite file.
    cache : ReferenceCache, path or None
        The reference cache; None: ``$LOCALSHADE_CACHE`` or the user cache folder
        (:func:`localshade.reference.cache.cache_dir`).
    jobs : int, default 1
        Worker processes (``spawn``); 1 runs in this process.
    update_references, missing_only : bool
        Re-render the references (all, or only the missing/corrupt ones) staged, then check.
    pattern : str or list of str, optional
        ``-k``: case-name substring or glob (:func:`localshade.ci.suite.select`).
    out_dir, images
        Where and when to write ``local.exr``/``reference.exr``/``error.exr`` (:func:`run_case`).
    on_case : callable, optional
        ``on_case(result, done, total)`` after each case (progress).

    Raises
    ------
    InputError
        A bad suite, pattern, option or cache folder; an update whose references could not all be
        rendered.  Bad input inside one case does not raise: that case has ``status == "error"``.
    """
    t0 = time.monotonic()
    if not isinstance(suite, Suite):
        suite = load_suite(suite)
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InputError("--jobs", f"must be an integer >= 1, got {jobs!r}")
    if missing_only and not update_references:
        raise InputError("--missing-only", "only makes sense with --update-references")
    if images not in IMAGES:
        raise InputError("--images", f"must be one of {', '.join(IMAGES)}, got {images!r}")
    cache = _open_cache(cache)
    cases = list(select(suite, pattern).cases)
    n = len(cases)
    pool = None
    if jobs > 1 and n > 1:
        import multiprocessing
        from localshade import runtime
        pool = ProcessPoolExecutor(max_workers=min(jobs, n), mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_worker_init, initargs=(runtime.variant() or os.environ.get("LOCALSHADE_VARIANT"),))
    try:
        updated = _update(cases, cache, missing_only=missing_only, pool=pool) if update_references else None
        done = [0]

        def progress(i, r):
            done[0] += 1
            if on_case:
                on_case(r, done[0], n)

        args = [(c, str(cache.root), cache.lock_timeout, None if out_dir is None else str(out_dir), images)
                for c in cases]
        results = _map(_case_worker, args, pool, progress)
    except BaseException:
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
            pool = None
        raise
    finally:
        if pool is not None:
            pool.shutdown(wait=True)
    return CheckResult(suite=str(suite.path), cases=results, cache=str(cache.root),
                       seconds=time.monotonic() - t0, jobs=jobs, updated=updated,
                       versions=current_versions())


# ---- text table ------------------------------------------------------------------------------



_VERDICT = {"pass": "pass", "fail": "FAIL", "warn": "WARN", "skip": "n/a"}
_HEAD = ("case", "metric", "value", "limit", "noise floor", "verdict")


def _table_rows(cases: Iterable[CaseResult]) -> list[tuple[str, ...]]:
    lines = []
    for c in cases:
        if c.status == ERROR:
            lines.append((c.name, "—", "—", "—", "—", "ERROR"))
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
    if case.error:
        text.append(f"ERROR {case.error}")
    refs = ", ".join(f"{r.role} seed {r.seed}: {r.status}" for r in case.references)
    if refs:
        text.append(f"references: {refs}")
    for what, path in case.images.items():
        text.append(f"{what:>9}: {path}")
    return "\n".join(text)


def _ladder(case: Case, model, loaded, reference) -> list[dict]:
    """The exactness ladder of ``case`` against its own (cached) reference."""
    from localshade.measure.ladder import run_ladder
    shading = case.shading if case.shading in ("flat", "gouraud", "phong") else "phong"
    rungs, _ = run_ladder(case.scene, spp=loaded.spp, seed=case.seed, resolution=loaded.resolution,
                          unsupported=case.unsupported, shading=shading, reference=reference,
                          params=scene_params(case) or None, tessellate=model.tessellate)
    return [{"name": r.name, "change": r.change, "metrics": jsonable(r.metrics)} for r in rungs]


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
        if c.error:
            out.append(f"ERROR    {c.error}")
        for what, path in (c.images.items() if show_images else ()):
            out.append(f"images   {c.name}: {what} {path}")
    s = result.cache_stats
    if result.updated is not None:
        u = result.updated
        out.append(f"references updated ({u['mode']}): {len(u['rendered'])} rendered and published, "
                   f"{len(u['kept'])} kept")
    out.append(f"cache {result.cache}: {s['hits']} hits, {s['rendered']} rendered, "
               f"{s['corrupt']} corrupt entries re-rendered" + (f", {s['uncached']} uncached" if s["uncached"] else ""))
    counts = (f"{len(result.cases)} case{'s' if len(result.cases) != 1 else ''}: "
              f"{sum(c.passed for c in result.cases)} passed, {len(result.failed)} failed, "
              f"{len(result.errors)} errors")
    nwarn = sum(len(c.warnings) for c in result.cases)
    out.append(f"{counts}, {nwarn} warning{'s' if nwarn != 1 else ''} ({result.seconds:.1f} s) "
               f"-> {result.status.upper()}")
    return "\n".join(out)


# ---- JUnit and JSON --------------------------------------------------------------------------

def to_json(result: CheckResult, *, indent: int | None = 2) -> str:
    """The run as JSON (strict: non-finite numbers are the strings ``"inf"``, ``"-inf"``, ``"nan"``)."""
    return dumps(result.to_dict(), indent=indent)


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
        if c.status == FAIL:
            el = ET.SubElement(tc, "failure", message="; ".join(c.failures), type="localshade.threshold")
            el.text = format_case(c)
        elif c.status == ERROR:
            el = ET.SubElement(tc, "error", message=c.error or "error", type="localshade.InputError")
            el.text = c.error
        out = ET.SubElement(tc, "system-out")
        out.text = format_case(c)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def write_junit(result: CheckResult, path: str | os.PathLike) -> None:
    """Write :func:`to_junit` to ``path`` atomically."""
    atomic.write_text(path, to_junit(result))


def write_json(result: CheckResult, path: str | os.PathLike) -> None:
    """Write :func:`to_json` to ``path`` atomically."""
    atomic.write_text(path, to_json(result))
