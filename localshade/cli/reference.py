"""``localshade reference``: the physically based reference (Mitsuba direct/path) as EXR."""
from __future__ import annotations

from localshade.cli.common import add_scene_arguments, check_render_command, progress_enabled, scene_params
from localshade.cli.departures import add_strict, report

HELP = "render the physically based reference with Mitsuba's direct (or path) integrator"


def add_arguments(p):
    add_scene_arguments(p)
    p.add_argument("--integrator", choices=("direct", "path"), default="direct",
                   help="Mitsuba integrator (default: direct)")
    p.add_argument("--max-depth", type=int, default=6,
                   help="path length for --integrator path, -1 (unbounded) or 1 … 1024 (default 6)")
    p.add_argument("--tessellate", type=int, default=0, metavar="N",
                   help="replace analytic spheres by N-segment meshes (as render --set tessellate=N), "
                        "0 or 3 … 4096 (default 0: off)")
    p.add_argument("--mode", choices=("auto", "one_pass", "per_light", "joint"), default="auto",
                   help="auto (default): one_pass for several delta emitters, else Mitsuba's direct; "
                        "one_pass: every delta emitter's direct contribution summed in one kernel; "
                        "per_light: each emitter rendered alone and summed (the audit path); "
                        "joint: as Mitsuba would")
    add_strict(p)


check = check_render_command   # run by the CLI before Mitsuba starts


def run(args) -> int:
    from localshade.io.exr import write_exr
    from localshade.scene.loading import parse_resolution
    out = check(args)
    from localshade.reference.direct import reference_warnings, render_reference
    report(args.scene, [], reference_warnings(args.integrator), strict=args.strict)
    frame = render_reference(args.scene, spp=args.spp, seed=args.seed, resolution=parse_resolution(args.resolution),
                             integrator=args.integrator, mode=args.mode, max_depth=args.max_depth,
                             progress=progress_enabled(args), params=scene_params(args.param),
                             tessellate=args.tessellate)
    write_exr(out, frame, compression=args.compression)
    w, h = frame.size
    print(f"wrote {out} ({w}x{h}, {frame.attributes['spp']} spp, {args.integrator}, layers: "
          f"{', '.join(l or ','.join(frame.layer_channels('')) for l in frame.layers())})")
    return 0
