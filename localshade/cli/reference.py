"""``localshade reference``: the physically based reference (Mitsuba direct/path) as EXR."""
from __future__ import annotations

from localshade.cli.common import add_scene_arguments, check_output, check_spp_seed, progress_enabled, scene_params

HELP = "render the physically based reference with Mitsuba's direct (or path) integrator"


def add_arguments(p):
    add_scene_arguments(p)
    p.add_argument("--integrator", choices=("direct", "path"), default="direct")
    p.add_argument("--max-depth", type=int, default=6, help="path length for --integrator path")
    p.add_argument("--tessellate", type=int, default=0, metavar="N",
                   help="replace analytic spheres by N-segment meshes (as render --set tessellate=N)")
    p.add_argument("--mode", choices=("auto", "one_pass", "per_light", "joint"), default="auto",
                   help="one_pass: every delta emitter's direct contribution summed in one kernel (auto's "
                        "choice for several delta emitters); per_light: each emitter rendered alone and "
                        "summed (the audit path); joint: as Mitsuba would")


def run(args) -> int:
    from localshade.io.exr import write_exr
    from localshade.scene.loading import parse_resolution
    check_spp_seed(args)
    out = check_output(args.output, args.scene)
    from localshade.reference.direct import render_reference
    frame = render_reference(args.scene, spp=args.spp, seed=args.seed, resolution=parse_resolution(args.resolution),
                             integrator=args.integrator, mode=args.mode, max_depth=args.max_depth,
                             progress=progress_enabled(args), params=scene_params(args.param),
                             tessellate=args.tessellate)
    write_exr(out, frame, compression=args.compression)
    w, h = frame.size
    print(f"wrote {out} ({w}x{h}, {frame.attributes['spp']} spp, {args.integrator}, layers: "
          f"{', '.join(l or 'RGBA' for l in frame.layers())})")
    return 0
