"""Arguments and checks shared by the rendering subcommands."""
from __future__ import annotations

import os
import sys
from pathlib import Path

from localshade.errors import InputError


def add_scene_arguments(p, *, output: bool = True):
    p.add_argument("scene", help="Mitsuba scene XML file")
    if output:
        p.add_argument("-o", "--output", required=True, help="output EXR path")
    p.add_argument("--spp", type=int, default=None, help="samples per pixel (default: the scene's sampler)")
    p.add_argument("--seed", type=int, default=0, help="sampler seed (default 0)")
    p.add_argument("--resolution", default=None, metavar="WxH", help="film size (default: the scene's)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="XML $NAME substitution passed to mi.load_file (repeatable)")
    p.add_argument("--unsupported", choices=("error", "mask"), default="error",
                   help="BSDFs with no Phong equivalent: refuse (error) or render black and mask them out of metrics")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--compression", default="zip", help="EXR compression: zip (default), piz, zips, rle, none; dwaa/dwab are lossy")


def scene_params(items) -> dict:
    out = {}
    for it in items:
        if "=" not in it:
            raise InputError(f"--param {it}", "expected NAME=VALUE")
        k, v = it.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def check_spp_seed(args):
    if args.spp is not None and args.spp < 1:
        raise InputError("--spp", f"must be >= 1, got {args.spp}")
    if args.seed < 0:
        raise InputError("--seed", f"must be >= 0, got {args.seed}")


def check_output(output, *inputs) -> Path:
    """Refuse an output path that is one of the inputs or sits in a folder that cannot be written."""
    out = Path(output)
    for i in inputs:
        if i is not None and Path(i).exists() and out.exists() and os.path.samefile(out, i):
            raise InputError(out, "output path is the same file as an input; choose another name")
        if i is not None and Path(i).resolve() == out.resolve():
            raise InputError(out, "output path is the same file as an input; choose another name")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(out, f"cannot write: folder '{parent}' does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(out, f"cannot write: folder '{parent}' is not writable")
    if out.is_dir():
        raise InputError(out, "output path is a folder")
    return out


def progress_enabled(args) -> bool:
    return not getattr(args, "no_progress", False) and sys.stderr.isatty()
