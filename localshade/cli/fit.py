"""``localshade fit``: the best the local model can do — its parameters fitted to the reference.

Renders Mitsuba's ``direct`` reference once, then minimises relMSE (or ``--metric``) over the
chosen per-material parameters with Adam through the differentiable local integrator
(:mod:`localshade.fit`).  Writes the local render with the fitted parameters (``-o``, EXR with
the usual layers; provenance ``localshade:fitted`` records the values) and ``--json``: per
material ``{"mapped": {...}, "fitted": {...}}``, ``"relmse": {"mapped": x, "fitted": y}``, every
beauty metric before and after, the loss curve, the settings and the scene's departures.
"""
from __future__ import annotations

import sys

from localshade.cli.common import add_scene_arguments, check_output, check_spp_seed, progress_enabled, scene_params
from localshade.errors import InputError

HELP = "fit the local model's Kd, Ks, n to the reference by AD: mapping error vs model error"


def add_arguments(p):
    add_scene_arguments(p)
    p.add_argument("--json", required=True, metavar="FIT.json", help="write the fit's numbers here")
    p.add_argument("--params", default="kd,ks,exponent",
                   help="what to fit, comma-separated: kd, ks, exponent, intensity (default kd,ks,exponent)")
    p.add_argument("--materials", default=None, metavar="ID,...",
                   help="shape ids whose materials are fitted (default: every supported one)")
    p.add_argument("--start", action="append", default=[], metavar="KEY=VALUE,...",
                   help="start values instead of the mapped ones, e.g. exponent=10,ks=0.1 or "
                        "ball.kd=0.5,0.2,0.1 (repeatable)")
    p.add_argument("--iterations", type=int, default=100, help="Adam iterations (default 100)")
    p.add_argument("--metric", default="relmse", help="loss: relmse (default), rmse, mae, smape")
    p.add_argument("--eps", type=float, default=None, help="ε of relmse/smape (default 1e-2)")
    p.add_argument("--learning-rate", type=float, default=1.0,
                   help="factor on the step sizes (Kd, Ks 0.02; ln n 0.05; ln intensity 0.02)")
    p.add_argument("--fit-spp", type=int, default=1, help="1-spp renders averaged per iteration (default 1)")
    p.add_argument("--energy-conserving", action="store_true", help="keep Kd + Ks <= 1 per channel")
    p.add_argument("--model", default="physical", help="preset: textbook or physical (default)")
    p.add_argument("--shading", choices=("unlit", "flat", "gouraud", "phong"), default=None)
    p.add_argument("--specular", choices=("phong", "blinn", "none"), default=None)
    p.add_argument("--shadows", action="store_true", default=None, help="trace shadow rays to each light")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any local-model setting (repeatable)")


class _Progress:
    """Iterations and loss: a rewritten line on a TTY, else one line per 10 %."""

    def __init__(self, tty: bool):
        self.tty = tty
        self.next_tenth = 1

    def __call__(self, it, total, loss):
        if self.tty:
            print(f"\rfit: iteration {it}/{total}  loss {loss:.6g}", end="" if it < total else "\n",
                  file=sys.stderr, flush=True)
            return
        while total and it * 10 >= self.next_tenth * total and self.next_tenth <= 10:
            print(f"fit: {self.next_tenth * 10}% (iteration {it}/{total}) loss {loss:.6g}", file=sys.stderr, flush=True)
            self.next_tenth += 1


def run(args) -> int:
    from localshade.cli.render import build_model
    from localshade.fit import fit_scene
    from localshade.io import atomic
    from localshade.io.exr import write_exr
    from localshade.io.jsonio import dumps
    from localshade.scene.loading import parse_resolution
    check_spp_seed(args)
    out = check_output(args.output, args.scene)
    js = check_output(args.json, args.scene)
    if out.resolve() == js.resolve():
        raise InputError(js, "--json and -o name the same file")
    if args.iterations < 0:
        raise InputError("--iterations", f"must be >= 0, got {args.iterations}")
    model = build_model(args)
    materials = None if args.materials is None else [m.strip() for m in args.materials.split(",") if m.strip()]
    if materials is not None and not materials:
        raise InputError("--materials", "no material id given")
    show = not args.no_progress
    progress = _Progress(progress_enabled(args)) if show else None
    res = fit_scene(args.scene, model, params=args.params, materials=materials, start=args.start or None,
                    iterations=args.iterations, metric=args.metric, eps=args.eps, spp=args.spp,
                    fit_spp=args.fit_spp, seed=args.seed, resolution=parse_resolution(args.resolution),
                    scene_params=scene_params(args.param), energy_conserving=args.energy_conserving,
                    learning_rate=args.learning_rate, unsupported=args.unsupported, progress=progress)
    data = res.to_dict()
    data["output"] = str(out)
    for line in res.departures.lines():
        print(line, file=sys.stderr)
    write_exr(out, res.frame, compression=args.compression)
    atomic.write_text(js, dumps(data) + "\n")
    name = data["settings"]["loss"]["name"]
    print(f"wrote {out} and {js}: relMSE mapped {data['relmse']['mapped']:.4g} -> fitted "
          f"{data['relmse']['fitted']:.4g} ({args.iterations} iterations, loss {name}, best at {res.best_iteration})")
    for sid, m in data["materials"].items():
        if m["fitted_params"]:
            a, b = m["mapped"], m["fitted"]
            print(f"  {sid}: n {a['exponent']:.4g} -> {b['exponent']:.4g}; "
                  f"Ks {_rgb(a['ks'])} -> {_rgb(b['ks'])}; Kd {_rgb(a['kd'])} -> {_rgb(b['kd'])}")
    for src, light in data["lights"].items():
        print(f"  light {src}: intensity x {_rgb(light['scale'])}")
    return 0


def _rgb(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"

