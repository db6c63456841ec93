"""The ``localshade`` command line: a table of subcommands that also feeds ``--help``.

Each subcommand lives in its own module ``localshade.cli.<name>`` with ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``.  This module is the only place that turns
errors into exit codes:

====  =======================================================================
0     success
1     ``check``/``compare`` thresholds failed (a verdict, not an error)
2     bad input: one line ``localshade: <file>: <problem>`` on stderr, no traceback
130   interrupted (Ctrl-C); no partial output is left behind
====  =======================================================================
"""
from __future__ import annotations

import argparse
import importlib
import sys

#: name -> module; order is the order of ``localshade --help``.
COMMANDS = {
    "demo": "localshade.cli.demo",
    "render": "localshade.cli.render",
    "reference": "localshade.cli.reference",
    "compare": "localshade.cli.compare",
    "ladder": "localshade.cli.ladder",
    "info": "localshade.cli.info",
    "check": "localshade.cli.check",
    "study": "localshade.cli.study",
    "fit": "localshade.cli.fit",
    "report": "localshade.cli.report",
}


def _available():
    mods = {}
    for name, modname in COMMANDS.items():
        try:
            mods[name] = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name != modname:
                raise
    return mods


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    from localshade._version import __version__
    parser = _Parser(prog="localshade",
                     description="Measure how far the local Phong model departs from Mitsuba's "
                                 "physically based direct illumination.")
    parser.add_argument("--version", action="version", version=f"localshade {__version__}")
    parser.add_argument("--variant", default=None,
                        help="Mitsuba variant: auto (default: cuda_ad_rgb with a GPU, else llvm_ad_rgb), "
                             "llvm_ad_rgb or cuda_ad_rgb; env LOCALSHADE_VARIANT")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, mod in _available().items():
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run, _renders=getattr(mod, "RENDERS", True))
    return parser


def main(argv: list[str] | None = None) -> int:
    from localshade.errors import InputError, RuntimeSetupError
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        if args.variant:
            from localshade import runtime
            runtime.resolve_variant(args.variant)
            import os
            os.environ["LOCALSHADE_VARIANT"] = args.variant
        if args._renders:  # commands that load scenes: libLLVM, variant, localshade's plugins
            from localshade import plugins
            plugins.ready()
        return int(args._run(args) or 0)
    except InputError as exc:
        print(f"localshade: {exc}", file=sys.stderr)
        return 2
    except RuntimeSetupError as exc:
        print(f"localshade: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("localshade: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


def entry() -> None:  # console script
    sys.exit(main())
