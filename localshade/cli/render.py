"""``localshade render``: render a scene with the local Phong model into a layered EXR."""
from __future__ import annotations

from localshade.cli.common import add_scene_arguments, check_render_command, progress_enabled, scene_params
from localshade.cli.departures import add_strict, report

HELP = "render a scene with the local Phong model (EXR with ambient/diffuse/specular/... layers)"


def add_arguments(p):
    add_scene_arguments(p)
    p.add_argument("--model", default="physical", choices=("textbook", "physical"),
                   help="preset: textbook or physical (default: physical)")
    p.add_argument("--shading", choices=("unlit", "flat", "gouraud", "phong"), default=None,
                   help="interpolation of the shading (default: the preset's, phong in both)")
    p.add_argument("--specular", choices=("phong", "blinn", "none"), default=None,
                   help="specular lobe (default: the preset's, phong in both)")
    p.add_argument("--shadows", action="store_true", default=None,
                   help="trace shadow rays to each light (default: no shadows, as the local model)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any local-model setting, e.g. attenuation.key=1,0.1,0.01 (repeatable; "
                        "default: none)")
    p.add_argument("--per-light", action="store_true",
                   help="also write one light_<id> layer per light (default: off)")
    p.add_argument("--cryptomatte", action="store_true",
                   help="also write Cryptomatte 1.2 ID mattes: CryptoObject (shape ids) and CryptoMaterial "
                        "(BSDF ids), 3 layers = 6 ranks each (docs/exr-layers.md; default: off)")
    add_strict(p)


def build_model(args):
    from localshade.local.config import apply_overrides, preset
    model = preset(args.model)
    sets = list(args.set)
    if args.shading:
        sets.insert(0, f"shading={args.shading}")
    if args.specular:
        sets.insert(0, f"specular={args.specular}")
    if args.shadows:
        sets.insert(0, "shadows=true")
    return apply_overrides(model, sets)


check = check_render_command   # run by the CLI before Mitsuba starts


def run(args) -> int:
    from localshade.io.exr import write_exr
    from localshade.scene.loading import parse_resolution
    out = check(args)
    model = build_model(args)
    from localshade.local.render import render_local
    frame = render_local(args.scene, model, spp=args.spp, seed=args.seed,
                         resolution=parse_resolution(args.resolution), per_light=args.per_light,
                         unsupported=args.unsupported, progress=progress_enabled(args),
                         params=scene_params(args.param), cryptomatte=args.cryptomatte)
    from localshade.local.departures import Departures
    report(args.scene, Departures.from_json(frame.attributes["departures"]).lines(), strict=args.strict)
    write_exr(out, frame, compression=args.compression)
    w, h = frame.size
    print(f"wrote {out} ({w}x{h}, {frame.attributes['spp']} spp, layers: "
          f"{', '.join(l or ','.join(frame.layer_channels('')) for l in frame.layers())})")
    return 0
