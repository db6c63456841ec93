"""A study cell with the fit: the mapped and the fitted error of one scene × model, side by side.

:func:`fit_cell` takes the arguments of the study runner's ``cell_task`` (a cell spec and its
reference) and returns the same keys, plus the fit: the study's ``fit = true`` axis calls it
instead of ``cell_task``.
"""
from __future__ import annotations

import os
import time

from localshade.fit.core import fit_scene
from localshade.io.jsonio import jsonable
from localshade.measure.compare import compare_frames

#: fit settings a cell spec may carry under ``"fit"`` (defaults as ``localshade fit``)
FIT_DEFAULTS = {"params": "kd,ks,exponent", "materials": None, "start": None, "iterations": 100,
                "metric": "relmse", "energy_conserving": False, "fit_spp": 1, "learning_rate": 1.0}


def _frame(x):
    if x is None or not isinstance(x, (str, os.PathLike)):
        return x
    from localshade.io.exr import read_exr
    f = read_exr(x)
    f.attributes["source"] = os.fspath(x)
    return f


def fit_cell(spec: dict, ref: dict) -> dict:
    """Fit one study cell and measure mapped and fitted parameters against its reference.

    Parameters
    ----------
    spec : dict
        ``hash, scene, params, model (LocalModel), spp, seed, resolution, unsupported, layers``
        (as ``cell_task``), optionally ``fit``: a dict of :data:`FIT_DEFAULTS` keys.
    ref : dict
        ``{"reference": Frame | EXR path, "noise": Frame | path | None}``; the reference must be
        the one ``load_scene(scene, spp, resolution, params)`` renders with ``seed``.

    Returns
    -------
    dict
        ``hash``; ``comparison`` — the *mapped* comparison (what ``cell_task`` reports, noise
        floor included); ``fitted_comparison`` — the same for the fitted parameters; ``fit`` —
        :meth:`FitResult.to_dict` (per-material mapped/fitted values, relMSE mapped/fitted, the
        loss curve); ``relmse`` — ``{"mapped", "fitted"}``; ``local`` — the fitted Frame;
        ``mapped_local`` — the mapped Frame; ``seconds``; ``host``; ``variant``.
    """
    import socket

    import mitsuba as mi
    reference, noise = _frame(ref["reference"]), _frame(ref.get("noise"))
    opts = dict(FIT_DEFAULTS, **(spec.get("fit") or {}))
    req = spec.get("request")        # the study's cell spec carries a ReferenceRequest
    scene, spp, seed, resolution, params = ((str(req.scene), req.spp, req.seed, req.resolution, req.param_dict)
                                            if req is not None else
                                            (spec["scene"], spec["spp"], spec["seed"], spec["resolution"],
                                             dict(spec.get("params") or ())))
    t0 = time.perf_counter()
    res = fit_scene(scene, spec["model"], spp=spp, seed=seed, resolution=resolution,
                    scene_params=params, unsupported=spec.get("unsupported", "error"),
                    reference=reference, **opts)
    t1 = time.perf_counter()
    layers = [lay for lay in spec.get("layers", ()) if res.frame.has_layer(lay) and reference.has_layer(lay)]
    mapped = compare_frames(reference, res.mapped_frame, layers=layers, noise_floor=noise)
    fitted = compare_frames(reference, res.frame, layers=layers, noise_floor=noise)
    t2 = time.perf_counter()
    return {"hash": spec.get("hash"), "comparison": jsonable(mapped.to_dict()),
            "fitted_comparison": jsonable(fitted.to_dict()), "fit": jsonable(res.to_dict()),
            "relmse": {"mapped": mapped.metrics["relmse"], "fitted": fitted.metrics["relmse"]},
            "local": res.frame, "mapped_local": res.mapped_frame,
            "seconds": {"fit": t1 - t0, "compare": t2 - t1}, "host": f"{socket.gethostname()}:{os.getpid()}",
            "variant": mi.variant()}
