"""``localshade ladder``: attribute the local model's error term by term."""
from __future__ import annotations

from localshade.cli.common import check_spp_seed, progress_enabled, scene_params
from localshade.cli.departures import add_strict, report

HELP = "the exactness ladder: textbook → physical one term at a time, each compared with the reference"


def add_arguments(p):
    p.add_argument("scene", help="Mitsuba scene XML file")
    p.add_argument("--spp", type=int, default=None, help="samples per pixel (default: the scene's sampler)")
    p.add_argument("--seed", type=int, default=0, help="sampler seed (default 0)")
    p.add_argument("--resolution", default=None, metavar="WxH", help="film size (default: the scene's)")
    p.add_argument("--shading", choices=("flat", "gouraud", "phong"), default="phong",
                   help="local shading of every rung (default phong)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="XML $NAME substitution passed to mi.load_file (repeatable)")
    p.add_argument("--unsupported", choices=("error", "mask"), default="error",
                   help="BSDFs with no Phong equivalent: refuse (error, default) or mask them out of the metrics")
    p.add_argument("--tessellate", type=int, default=0, metavar="N", help="tessellate analytic spheres (N segments)")
    p.add_argument("--integrator", choices=("direct", "path"), default="direct",
                   help="reference integrator (default direct; a path reference is never exact)")
    p.add_argument("--cache", default=None, metavar="DIR",
                   help="reference cache folder, shared with check, study and demo (default: LOCALSHADE_CACHE, "
                        "else the user cache folder)")
    p.add_argument("--no-cache", action="store_true", help="render the reference without the cache")
    p.add_argument("--json", default=None, help="write the ladder, its verdict and departures as JSON")
    p.add_argument("--expect-exact", action="store_true",
                   help="exit 1 unless the ladder ends exact: last rung relMSE <= 1e-6, something measured, "
                        "no departure recorded, no reference warning")
    add_strict(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from localshade.io.atomic import write_text
    from localshade.io.jsonio import dumps
    from localshade.local.departures import lines_of
    from localshade.measure.ladder import format_table, run_ladder, verdict
    from localshade.scene.loading import parse_resolution
    from localshade.cli.common import check_output
    check_spp_seed(args)
    if args.json:
        check_output(args.json, args.scene)
    resolution, params = parse_resolution(args.resolution), scene_params(args.param)
    reference = None
    if not args.no_cache:   # the one reference service: the same key as check and study
        from localshade.reference.service import reference_frame
        reference, _ = reference_frame(args.scene, params=params, spp=args.spp, seed=args.seed,
                                       resolution=resolution, integrator=args.integrator,
                                       tessellate=args.tessellate, cache=args.cache)
    rungs, reference = run_ladder(args.scene, spp=args.spp, seed=args.seed, resolution=resolution,
                                  unsupported=args.unsupported, shading=args.shading, params=params,
                                  progress=progress_enabled(args), tessellate=args.tessellate,
                                  integrator=args.integrator, reference=reference)
    v = verdict(rungs, reference)
    report(args.scene, lines_of(v.departures), v.warnings, strict=args.strict)
    print(format_table(rungs))
    last = rungs[-1].metrics["relmse"]
    print(f"\nlast rung relMSE = {last:.3e} ({v.text})")
    if args.json:
        write_text(args.json, dumps({"scene": args.scene, "rungs": [
            {"name": r.name, "change": r.change, "metrics": r.metrics, "compared": r.compared,
             "lit_pixels": r.lit_pixels} for r in rungs], "exact": v.exact, "verdict": v.to_dict(),
            "departures": v.departures, "warnings": v.warnings, "vacuous": v.vacuous}, indent=2))
    return 1 if (args.expect_exact and not v.exact) else 0
