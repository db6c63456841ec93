"""``localshade ladder``: attribute the local model's error term by term."""
from __future__ import annotations

import json

from localshade.cli.common import check_spp_seed, progress_enabled, scene_params

HELP = "the exactness ladder: textbook → physical one term at a time, each compared with the reference"


def add_arguments(p):
    p.add_argument("scene", help="Mitsuba scene XML file")
    p.add_argument("--spp", type=int, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resolution", default=None, metavar="WxH")
    p.add_argument("--shading", choices=("flat", "gouraud", "phong"), default="phong")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--unsupported", choices=("error", "mask"), default="error")
    p.add_argument("--tessellate", type=int, default=0, metavar="N", help="tessellate analytic spheres (N segments)")
    p.add_argument("--json", default=None, help="write the ladder as JSON")
    p.add_argument("--expect-exact", action="store_true",
                   help="exit 1 unless the last rung matches the reference (relMSE <= 1e-6)")
    p.add_argument("--no-progress", action="store_true")


def run(args) -> int:
    from localshade.io.atomic import write_text
    from localshade.measure.ladder import EXACT_RELMSE, format_table, run_ladder
    from localshade.scene.loading import parse_resolution
    from localshade.cli.common import check_output
    check_spp_seed(args)
    if args.json:
        check_output(args.json, args.scene)
    rungs, _ = run_ladder(args.scene, spp=args.spp, seed=args.seed, resolution=parse_resolution(args.resolution),
                          unsupported=args.unsupported, shading=args.shading, params=scene_params(args.param),
                          progress=progress_enabled(args), tessellate=args.tessellate)
    print(format_table(rungs))
    last = rungs[-1].metrics["relmse"]
    exact = last <= EXACT_RELMSE
    print(f"\nlast rung relMSE = {last:.3e} ({'exact: the local model reproduces the reference' if exact else 'not exact'})")
    if args.json:
        write_text(args.json, json.dumps({"scene": args.scene, "rungs": [
            {"name": r.name, "change": r.change, "metrics": r.metrics} for r in rungs], "exact": exact}, indent=2))
    return 1 if (args.expect_exact and not exact) else 0
