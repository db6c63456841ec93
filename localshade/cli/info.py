"""``localshade info``: what a scene holds and how each emitter and BSDF maps to the local model."""
from __future__ import annotations

from localshade.cli.common import scene_params

HELP = "show a scene's sensor, emitters and BSDFs and how each maps to the local model"


def add_arguments(p):
    p.add_argument("scene", help="Mitsuba scene XML file")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--unsupported", choices=("error", "mask"), default="mask",
                   help="report unsupported BSDFs (mask, default) or fail on them (error)")


def run(args) -> int:
    from localshade.local.config import PHYSICAL
    from localshade.local.scene_import import import_scene
    from localshade.scene.loading import load_scene
    loaded = load_scene(args.scene, params=scene_params(args.param), check_memory=False)
    desc = import_scene(loaded, PHYSICAL, unsupported=args.unsupported)
    w, h = loaded.resolution
    print(f"scene   {loaded.label}")
    print(f"sensor  {loaded.scene.sensors()[0].class_name()}, {w}x{h}, {loaded.spp} spp "
          f"({loaded.scene.sensors()[0].sampler().class_name()}), camera at "
          + "(" + ", ".join(f"{x:.3g}" for x in desc.camera_position) + ")")
    print(f"\nlights ({len(desc.lights)})")
    for l in desc.lights:
        extra = ""
        if l.kind == "spot":
            extra = f", cone δ={l.cutoff_deg:g}°, beam {l.beam_width_deg:g}°"
        if l.normal is not None:
            extra += ", area-emitter point: I(θ)=I·cosθ"
        pos = "" if l.kind == "directional" else " at (" + ", ".join(f"{x:.3g}" for x in l.position) + ")"
        q = "E" if l.kind == "directional" else "I"
        print(f"  {l.id:<16} {l.kind:<12}{q}=({', '.join(f'{x:.4g}' for x in l.intensity)}){pos}{extra}")
    if any(desc.ambient):
        print(f"  ambient          Ia=({', '.join(f'{x:.4g}' for x in desc.ambient)})  [{desc.ambient_source}]")
    print(f"\nshapes ({len(desc.shapes)})")
    for s, m in zip(desc.shapes, desc.materials):
        geo = f"mesh {s.face_count} tris" if s.is_mesh else f"analytic {s.kind}"
        flag = "" if m.supported else "  [UNSUPPORTED: masked]"
        print(f"  {s.id:<16} {geo:<22} {m.bsdf:<22} Kd=({', '.join(f'{x:.3g}' for x in m.kd)}) "
              f"Ks=({', '.join(f'{x:.3g}' for x in m.ks)}) n={m.exponent:.4g}{flag}")
        print(f"  {'':<16} {'':<22} ↳ {m.mapping}")
    for n in desc.notes:
        print(f"note: {n}")
    return 0
