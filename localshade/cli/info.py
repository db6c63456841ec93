"""``localshade info``: what a scene holds, how each object maps to the local model, and how each is
classified (exact / approximate / unsupported, ``docs/design.md`` §6)."""
from __future__ import annotations

import re

from localshade.cli.common import scene_params
from localshade.cli.departures import add_strict, report

HELP = "show a scene's sensor, emitters and BSDFs, how each maps to the local model, and every departure"

_TAG = {"exact": "exact", "approximate": "APPROXIMATE", "unsupported": "UNSUPPORTED"}


def add_arguments(p):
    p.add_argument("scene", help="Mitsuba scene XML file")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="XML $NAME substitution passed to mi.load_file (repeatable)")
    p.add_argument("--unsupported", choices=("error", "mask"), default="mask",
                   help="report unsupported BSDFs (mask, default) or fail on them (error)")
    add_strict(p)


def _shape_status(dep, sid: str) -> str:
    """The worst status among a shape's records: the shape, its instance and its BSDF."""
    found = {e.status for e in dep.entries
             if e.object in (f"shape '{sid}'", f"instance '{sid}'") or e.object.endswith(f"(shape '{sid}')")}
    for s in ("unsupported", "approximate", "exact"):
        if s in found:
            return s
    return "exact"


def _not_exact(text: str) -> str:
    """A mapping text with its claims of exactness removed (for an object that departs)."""
    return re.sub(r"\s*\(exact\)|^exact$", "", text).strip() or "see the departures below"


def run(args) -> int:
    from localshade.local.config import PHYSICAL
    from localshade.local.scene_import import import_scene
    from localshade.scene.loading import load_scene
    loaded = load_scene(args.scene, params=scene_params(args.param), check_memory=False)
    desc = import_scene(loaded, PHYSICAL, unsupported=args.unsupported)
    dep = desc.departures
    report(loaded.label, dep.lines() if args.strict else [], strict=args.strict)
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
        tag = _TAG.get(dep.status(f"emitter '{l.source or l.id}'") or "exact")
        print(f"  {l.id:<16} {l.kind:<12}{q}=({', '.join(f'{x:.4g}' for x in l.intensity)}){pos}{extra}  [{tag}]")
    if any(desc.ambient):
        print(f"  ambient          Ia=({', '.join(f'{x:.4g}' for x in desc.ambient)})  [{desc.ambient_source}]")
    print(f"\nshapes ({len(desc.shapes)})")
    for s, m in zip(desc.shapes, desc.materials):
        geo = f"mesh {s.face_count} tris" if s.is_mesh else f"analytic {s.kind}"
        status = _shape_status(dep, s.id)
        flag = "" if m.supported else "  [UNSUPPORTED: masked]"
        if m.supported:
            flag = f"  [{_TAG[status]}]"
        print(f"  {s.id:<16} {geo:<22} {m.bsdf:<22} Kd=({', '.join(f'{x:.3g}' for x in m.kd)}) "
              f"Ks=({', '.join(f'{x:.3g}' for x in m.ks)}) n={m.exponent:.4g}{flag}")
        mapping = m.mapping if status == "exact" else _not_exact(m.mapping)
        print(f"  {'':<16} {'':<22} ↳ {mapping}")
    for n in desc.notes:
        print(f"note: {n}")
    counts = {s: sum(e.status == s for e in dep.entries) for s in ("exact", "approximate", "unsupported")}
    print(f"\nclassification ({len(dep.entries)} records: {counts['exact']} exact, {counts['approximate']} "
          f"approximate, {counts['unsupported']} unsupported)")
    for e in dep.entries:
        tail = f" ({e.why})" if e.why else ""
        print(f"  {_TAG[e.status]:<12} {e.object}: {e.detail}{tail}")
    lines = dep.lines()
    print(f"\n{'exact: nothing departs' if not lines else f'{len(lines)} departure(s) from an exact reproduction:'}")
    for line in lines:
        print(f"  {line}")
    return 0
