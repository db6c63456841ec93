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

Verdicts and exit status: :mod:`localshade.ci.results` (pass 0, fail 1, error 2; the run exits
with the worst, error > fail > pass).  A case that raises — bad input, or a reference Mitsuba
cannot render ("eval_1_grad not implemented") — is an ``error`` record and the other cases still
run.  A case whose comparison is vacuous (nothing measured) fails with the reason.  Every
departure of the local model the comparison records is printed as a ``departure: …`` line on
stderr and carried by the JSON, the JUnit and the report.

The reference cache key
-----------------------
The reference service's (:mod:`localshade.reference.service`, ``docs/design.md`` §7): the scene
fingerprint (the XML and every file it loads, with ``$params``), the request's settings (spp,
seed, resolution, integrator, per-light mode rule, path depth, tessellation, film, variant) and
the installed versions of mitsuba, drjit and localshade — the same key a study computes.

Baselines (``update_references``)
---------------------------------
:mod:`localshade.ci.baselines` (staged, published only when all rendered), then the check runs
as usual against the new references.

Concurrency and faults
----------------------
Entries are written by :meth:`ReferenceCache.put` (staged, flock-serialised per key, verified on
read), so several ``check`` processes may share a cache; a corrupt entry is discarded and
rendered again.  ``jobs > 1`` runs cases in a :class:`~concurrent.futures.ProcessPoolExecutor`
(:mod:`localshade.ci.pool`).  Every run first cleans what killed writers left in the cache
(:meth:`ReferenceCache.prune`).  Output files
(JUnit, JSON, images) are written atomically (:mod:`localshade.io.atomic`).

What this module does not do: it never changes a limit, and it never turns a missing reference
into a pass.
"""
from __future__ import annotations

import os
import shutil
import time
import traceback
from pathlib import Path
from typing import Callable, Iterable

from localshade.io import atomic
from localshade.io.jsonio import jsonable
from localshade.errors import InputError, RuntimeSetupError
from localshade.reference import service
from localshade.reference.cache import ReferenceCache, current_versions
from localshade.reference.fingerprint import scene_fingerprint
from localshade.ci import baselines
from localshade.ci.judge import judge_case
from localshade.ci.pool import map_in_order, process_pool
from localshade.ci.results import BEAUTY_NAME, ERROR, FAIL, PASS, CaseResult, CheckResult
from localshade.ci.suite import Case, Suite, case_model, load_suite, reference_request, select

__all__ = ["run_check", "run_case", "IMAGES"]

IMAGES = ("none", "failures", "all")
#: ``where`` of the loader's errors that a suite key causes: re-labelled with the suite file and case
_SUITE_KEYS = {"--resolution": "resolution", "--spp": "spp", "--seed": "seed", "--tessellate": "set"}


def _render_local(case: Case, model, loaded, *, for_report: bool = False):
    """The local render; for a report also every ``light_<id>`` layer and the Cryptomatte mattes
    (neither changes the beauty: the same samples, more outputs)."""
    from localshade.local.render import render_local
    per_light = for_report or any(layer.startswith("light_") for layer in case.layers)
    return render_local(None, model, loaded=loaded, seed=case.seed, per_light=per_light,
                        unsupported=case.unsupported, cryptomatte=for_report)


def _settings(case: Case, model, loaded) -> dict:
    """What produced a case's numbers (shown by the report, carried by the JSON)."""
    w, h = (int(x) for x in loaded.resolution)
    return {"model": case.model, "shading": model.shading, "specular": model.specular,
            "shadows": bool(model.shadows), "spp": int(loaded.spp), "seed": case.seed,
            "resolution": f"{w}x{h}", "params": dict(case.params), "set": dict(case.overrides),
            "reference integrator": case.integrator, "layers": list(case.layers), "mask": list(case.mask)}


def _objects(reference, local) -> dict | None:
    """Error by object from the local render's Cryptomatte mattes (:mod:`localshade.measure.objects`)."""
    from localshade.measure.objects import error_by_object
    return jsonable(error_by_object(reference, local, local))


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
        if name == BEAUTY_NAME:
            continue
        missing = [role for role, fr in (("reference", reference), ("local render", local)) if not fr.has_layer(name)]
        if missing:
            ref_layers = ", ".join(l for l in reference.layers() if l) or "none"
            raise InputError(None, f"layer '{name}' is not in the {' or the '.join(missing)} "
                                   f"(the reference has: beauty, {ref_layers}; per-light layers exist only "
                                   f"when the reference renders each delta emitter alone)")
        layers.append(name)
    return layers


def _write_images(out_dir: Path, case: Case, reference, local, cmp, ref_path: str | None) -> dict[str, str]:
    from localshade.measure.compare import error_map, write_error_exr
    from localshade.io.exr import write_exr
    folder = Path(out_dir) / (case.folder or "case")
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


def _ladder(case: Case, model, loaded, reference) -> list[dict]:
    """The exactness ladder of ``case`` against its own (cached) reference."""
    from localshade.measure.ladder import run_ladder
    shading = case.shading if case.shading in ("flat", "gouraud", "phong") else "phong"
    rungs, _ = run_ladder(case.scene, spp=loaded.spp, seed=case.seed, resolution=loaded.resolution,
                          unsupported=case.unsupported, shading=shading, reference=reference,
                          params=service.ReferenceRequest.of(case.scene, case.params).param_dict or None, tessellate=model.tessellate)
    return [{"name": r.name, "change": r.change, "metrics": jsonable(r.metrics)} for r in rungs]


def _departures(cmp) -> list[str]:
    """The comparison's departures (its non-exact records) as one line each:
    ``object: detail (why)``, as the CLI prints them after ``departure: CASE:``."""
    return [line.removeprefix("departure: ") for line in cmp.departure_lines()]


def _vacuous(cmp) -> str | None:
    if not cmp.vacuous:
        return None
    if cmp.mask.compared == 0:
        return "no pixel was compared (every pixel is masked out)"
    return "the reference and the local render are zero on every compared pixel"


def run_case(case: Case, *, cache: ReferenceCache | str | os.PathLike | None = None,
             out_dir: str | os.PathLike | None = None, images: str = "failures",
             keep_frames: bool = False) -> CaseResult:
    """Render, compare and judge one case; a case that cannot run becomes ``status == "error"``.

    ``out_dir`` with ``images`` ``"failures"`` (default) or ``"all"``: write ``local.exr`` (the
    current render with all its layers), ``reference.exr`` and ``error.exr`` (``error.Y``,
    ``rel.Y``, ``relmse.Y``, ``flip.Y``, ``excluded.Y``) into ``out_dir/<case folder>/``.
    ``keep_frames``: keep the frames and the Comparison in :attr:`CaseResult.frames` (for a report);
    the local render then also has its ``light_<id>`` layers and Cryptomatte mattes, and
    :attr:`CaseResult.objects` the error by object.
    Any exception but Ctrl-C is recorded: :class:`~localshade.errors.InputError` as bad input, any
    other with its class name and first line (its traceback in :attr:`CaseResult.traceback`, the
    JSON); a :class:`~localshade.errors.RuntimeSetupError` (no libLLVM, no variant) ends the run.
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
        request = reference_request(case, model)
        try:
            loaded = service.load(request)
        except InputError as exc:
            if exc.where in _SUITE_KEYS:      # the suite's value, not a command-line option
                raise case.where.error(_SUITE_KEYS[exc.where], exc.problem) from None
            raise
        res.settings = _settings(case, model, loaded)
        local = _render_local(case, model, loaded, for_report=keep_frames)
        fp = scene_fingerprint(request.scene, request.param_dict)
        frames = []
        for role, req in (("reference", request), ("noise floor", request.noise())):
            frame, use = service.obtain(cache, req, role=role, loaded=loaded, fingerprint=fp)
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
        res.rows, res.failures, warnings = judge_case(case, reference, noise, local, cmp)
        res.warnings += list(cmp.warnings or []) + warnings
        res.departures = _departures(cmp)
        res.vacuous = _vacuous(cmp)
        if res.vacuous:
            res.failures.append(f"vacuous comparison: {res.vacuous}")
        res.status = FAIL if res.failures else PASS
        res.comparison = jsonable(cmp.to_dict())
        if case.ladder:
            res.ladder = _ladder(case, model, loaded, reference)
        if keep_frames:
            res.frames = {"reference": reference, "noise": noise, "local": local, "comparison": cmp}
            try:
                res.objects = _objects(reference, local)
            except InputError as exc:
                res.warnings.append(f"error by object not measured: {exc}")
        if out_dir is not None and (images == "all" or (images == "failures" and res.status == FAIL)):
            res.images = _write_images(Path(out_dir), case, reference, local, cmp, res.references[0].path)
    except InputError as exc:
        res.status, res.error_type = ERROR, type(exc).__name__
        named = case.suite is not None and str(exc).startswith(str(case.suite))   # names file and case already
        res.error = str(exc) if named else f"case '{case.name}': {exc}"
    except RuntimeSetupError:
        raise
    except Exception as exc:  # noqa: BLE001 - a case that raises is an error record; the others run
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        res.status, res.error_type = ERROR, type(exc).__name__
        res.error = f"case '{case.name}': {type(exc).__name__}: {first or 'no message'}"
        res.traceback = "".join(traceback.format_exception(exc))
    res.seconds = time.monotonic() - t0
    return res


# ---- the run ---------------------------------------------------------------------------------

def _case_worker(case: Case, cache_root: str, lock_timeout: float, out_dir, images, keep_frames) -> CaseResult:
    return run_case(case, cache=ReferenceCache(cache_root, lock_timeout=lock_timeout),
                    out_dir=out_dir, images=images, keep_frames=keep_frames)


def _open_cache(cache) -> ReferenceCache:
    c = cache if isinstance(cache, ReferenceCache) else ReferenceCache(cache)
    return c.check_usable("--cache")


def run_check(suite: Suite | str | os.PathLike, *, cache: ReferenceCache | str | os.PathLike | None = None,
              jobs: int = 1, update_references: bool = False, missing_only: bool = False,
              pattern: str | Iterable[str] | None = None, out_dir: str | os.PathLike | None = None,
              images: str = "failures",
              on_case: Callable[[CaseResult, int, int], None] | None = None,
              keep_frames: bool = False) -> CheckResult:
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
    keep_frames : bool
        Keep each case's frames and Comparison in memory (:attr:`CaseResult.frames`) for a report.

    Raises
    ------
    InputError
        A bad suite, pattern, option or cache folder; an update whose references could not all be
        rendered.  A case that cannot run does not raise: that case has ``status == "error"``.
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
    if cache.root.is_dir():
        cache.prune()                       # what killed writers left: staging folders, trash
    cases = list(select(suite, pattern).cases)
    n = len(cases)
    from localshade import runtime
    variant = runtime.variant() or os.environ.get("LOCALSHADE_VARIANT")
    done = [0]

    def progress(i, r):
        done[0] += 1
        if on_case:
            on_case(r, done[0], n)

    with process_pool(min(jobs, n), variant) as pool:
        updated = baselines.update_references(cases, cache, missing_only=missing_only, pool=pool) if update_references else None
        args = [(c, str(cache.root), cache.lock_timeout, None if out_dir is None else str(out_dir), images,
                 keep_frames) for c in cases]
        results = map_in_order(_case_worker, args, pool, progress)
    return CheckResult(suite=str(suite.path), cases=results, cache=str(cache.root),
                       seconds=time.monotonic() - t0, jobs=jobs, updated=updated,
                       versions=current_versions())
