"""Arguments and checks shared by the rendering subcommands.

Everything that can be checked before a render is checked here, before anything renders: the
numeric options against :mod:`localshade.limits`, the EXR compression, and every output location
(:func:`localshade.io.atomic.check_target`).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from localshade.errors import InputError

COMPRESSIONS = ("zip", "piz", "zips", "rle", "none", "dwaa", "dwab")


def add_scene_arguments(p, *, output: bool = True):
    p.add_argument("scene", help="Mitsuba scene XML file")
    if output:
        p.add_argument("-o", "--output", required=True, metavar="OUT.exr", help="output EXR path (must end in .exr)")
    p.add_argument("--spp", type=int, default=None,
                   help="samples per pixel, 1 … 2^20 (default: the scene's sampler)")
    p.add_argument("--seed", type=int, default=0, help="sampler seed, 0 … 2^31-1 (default 0)")
    p.add_argument("--resolution", default=None, metavar="WxH", help="film size (default: the scene's)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="XML $NAME substitution passed to mi.load_file (repeatable; default: none)")
    p.add_argument("--unsupported", choices=("error", "mask"), default="error",
                   help="BSDFs with no Phong equivalent: refuse (error, default) or render black and mask "
                        "them out of metrics (mask)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (default: a bar on a terminal)")
    p.add_argument("--compression", default="zip", metavar="NAME",
                   help="EXR compression: zip (default), piz, zips, rle, none; dwaa/dwab are lossy")


#: help of the options several subcommands share, for a subcommand that adds one without text
#: (filled in by :func:`localshade.cli.build_parser`); ``%(default)s`` is argparse's
SHARED_HELP = {
    "--spp": "samples per pixel, 1 … 2^20 (default: the scene's sampler)",
    "--seed": "sampler seed, 0 … 2^31-1 (default %(default)s)",
    "--resolution": "film size WIDTHxHEIGHT (default: the scene's)",
    "--param": "XML $NAME substitution passed to mi.load_file (repeatable; default: none)",
    "--unsupported": "BSDFs with no Phong equivalent: refuse (error) or render black and mask them out "
                     "of metrics (mask) (default: %(default)s)",
    "--shading": "shading of the local model's rungs (default: %(default)s)",
    "--tessellate": "replace analytic spheres by N-segment meshes, 0 or 3 … 4096 (default %(default)s: off)",
    "--no-progress": "no progress bar (default: a bar on a terminal)",
    "--json": "also write the result as JSON to this file (default: none)",
}


def fill_help(parser) -> None:
    """Give every option of ``parser`` a help text that states its default: the shared text
    where the subcommand gave none, else ``(default: …)`` appended where its text has none."""
    import argparse
    for action in parser._actions:
        if not action.option_strings or action.help == argparse.SUPPRESS or action.dest == "help":
            continue
        if isinstance(action, (argparse._VersionAction,)):
            continue
        opt = next((o for o in action.option_strings if o.startswith("--")), action.option_strings[0])
        if not action.help:
            action.help = SHARED_HELP.get(opt)
        if not action.help:
            action.help = "(default: %(default)s)" if not isinstance(action, argparse._StoreTrueAction) \
                else "(default: off)"
        elif "default" not in action.help and not (action.default is None or action.default is False
                                                    or action.default == [] or action.default is argparse.SUPPRESS):
            action.help += " (default: %(default)s)"


def scene_params(items) -> dict:
    out = {}
    for it in items:
        if "=" not in it:
            raise InputError(f"--param {it}", "expected NAME=VALUE")
        k, v = it.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def check_spp_seed(args):
    """Check every numeric option a rendering subcommand has (``--spp``, ``--seed``,
    ``--tessellate``, ``--max-depth``) and ``--compression`` against their bounds, before rendering."""
    from localshade import limits
    if getattr(args, "spp", None) is not None:
        limits.check_spp(args.spp, "--spp")
    if getattr(args, "seed", None) is not None:
        limits.check_seed(args.seed, "--seed")
    if getattr(args, "tessellate", None) is not None:
        limits.check_tessellate(args.tessellate, "--tessellate")
    if getattr(args, "max_depth", None) is not None:
        limits.check_max_depth(args.max_depth, "--max-depth")
    comp = getattr(args, "compression", None)
    if comp is not None and comp not in COMPRESSIONS:
        raise InputError("--compression", f"unknown EXR compression '{comp}' (choose from {', '.join(COMPRESSIONS)})")
    if getattr(args, "resolution", None) is not None:
        from localshade.scene.loading import parse_resolution
        parse_resolution(args.resolution)


def check_output(output, *inputs, what: str | None = None, suffix: str | None = None) -> Path:
    """Refuse, before any work, an output path that is one of the inputs, that is not a regular
    file (a folder, FIFO, device), lies under a folder that cannot be written, has a name too
    long for the file system or lacks ``suffix``.  Returns the path (a symbolic link stays a
    link: writes go through it to its target)."""
    from localshade.io.atomic import check_target
    out = Path(output)
    for i in inputs:
        if i is None:
            continue
        try:
            same = os.path.samefile(out, i)          # hard links and symlinks too
        except OSError:                              # one of them does not exist (yet)
            same = False
        if same or os.path.realpath(i) == os.path.realpath(out):
            raise InputError(out, "output path is the same file as an input; choose another name")
    check_target(out, what=what, suffix=suffix)
    return out


def check_scene_path(scene) -> None:
    """A scene path Mitsuba can open: a UTF-8 name (its loader takes only UTF-8)."""
    from localshade.scene.loading import check_scene_name
    check_scene_name(scene)


def check_render_command(args):
    """What ``render`` and ``reference`` check before Mitsuba starts: spp and seed, the scene's
    name, the ``-o`` location (an ``.exr`` file that can be written).  Returns the output path."""
    check_spp_seed(args)
    check_scene_path(args.scene)
    return check_output(args.output, args.scene, what="-o", suffix=".exr")


def progress_enabled(args) -> bool:
    return not getattr(args, "no_progress", False) and sys.stderr.isatty()
