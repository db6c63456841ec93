"""The ``localshade`` command line: a table of subcommands that also feeds ``--help``.

Each subcommand lives in its own module ``localshade.cli.<name>`` with ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``; optionally ``check(args)``, run before
Mitsuba starts, for the checks that need no scene (options, output locations), and
``RENDERS = False`` for commands that never load a scene.  This module is the only place that turns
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
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n")

    def parse_known_args(self, args=None, namespace=None):
        if args is not None:
            args = _split_greedy(self, list(args))
        return super().parse_known_args(args, namespace)


_FILE_SUFFIXES = (".exr", ".xml", ".toml", ".json", ".png", ".html", ".csv")


def _split_greedy(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """Let options of several values (``--fail M=L …``, ``--layers L …``) stand before positionals.

    argparse hands such an option every following word, so ``compare --fail relmse=0.01 ref.exr
    t.exr`` lost its positionals.  The option's values end at the first file name (a known suffix
    or a ``/``) and, for ``NAME=VALUE`` options, at a later word without ``=`` (the first is
    kept, for the option's own check to name it); the option with its values moves to the end of
    the line, where it can take nothing else.
    """
    greedy = {}
    for action in parser._actions:
        if action.nargs in ("+", "*") and action.option_strings:
            kv = "=" in str(action.metavar or "")
            for o in action.option_strings:
                greedy[o] = kv
    if not greedy:
        return argv
    out: list[str] = []
    tail: list[str] = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok == "--":
            return out + tail + argv[i:]
        if tok in greedy:
            kv = greedy[tok]
            j = i + 1
            while j < len(argv) and not argv[j].startswith("-"):
                w = argv[j]
                if "/" in w or w.lower().endswith(_FILE_SUFFIXES) or (kv and "=" not in w and j > i + 1):
                    break
                j += 1
            tail += argv[i:j]
            i = j
            continue
        out.append(tok)
        i += 1
    return out + tail


def build_parser() -> argparse.ArgumentParser:
    from localshade._version import __version__
    from localshade.cli.common import fill_help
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
        # global options are accepted after the subcommand too (SUPPRESS: absent, it keeps the
        # value parsed before the subcommand)
        p.add_argument("--variant", default=argparse.SUPPRESS,
                       help="Mitsuba variant, as before the subcommand (default: auto)")
        fill_help(p)
        p.set_defaults(_run=mod.run, _renders=getattr(mod, "RENDERS", True), _check=getattr(mod, "check", None))
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; return its exit status (the table above).  Warnings print as one line."""
    import warnings
    shown = warnings.showwarning
    warnings.showwarning = _one_line_warning
    try:
        return _main(argv)
    finally:
        warnings.showwarning = shown


def _main(argv):
    from localshade.errors import InputError, RuntimeSetupError
    from localshade.runtime import defer_interrupts
    try:
        # Start-up (imports, libLLVM, the Mitsuba variant, plugin registration) is not safe to
        # interrupt: a KeyboardInterrupt inside an import or a C call leaves half-made modules
        # (NameError later) or a SystemError.  Ctrl-C is held until it is done, then honoured.
        with defer_interrupts():
            parser = build_parser()
            args = parser.parse_args(argv)
            if not getattr(args, "_run", None):
                parser.print_help()
                return 2
            if args.variant:
                from localshade import runtime
                runtime.resolve_variant(args.variant)
                import os
                os.environ["LOCALSHADE_VARIANT"] = args.variant
            _precheck_outputs(args)
            if args._check is not None:  # options and outputs, before Mitsuba starts (fast refusals)
                args._check(args)
            if args._renders:  # commands that load scenes: libLLVM, variant, localshade's plugins
                from localshade import plugins
                plugins.ready()
        return int(args._run(args) or 0)
    except (InputError, RuntimeSetupError) as exc:
        print(f"localshade: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("localshade: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except MemoryError:
        print("localshade: out of memory (lower --resolution or --spp)", file=sys.stderr)
        return 2
    except OSError as exc:  # the environment, not a bug: disk full, a name too long, permissions
        where = f"{_short_name(exc.filename)}: " if exc.filename else ""
        print(f"localshade: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except UnicodeEncodeError as exc:  # a non-UTF-8 file name reached a library that needs UTF-8
        bad = ascii(exc.object[exc.start:exc.end])
        print(f"localshade: a file name contains bytes that are not UTF-8 ({bad}); rename it", file=sys.stderr)
        return 2


#: output options of every subcommand: dest -> (option, folder?, required suffix)
OUTPUTS = {"output": ("-o", False, None), "json": ("--json", False, None), "junit": ("--junit", False, None),
           "png": ("--png", False, ".png"), "error_map": ("--error-map", False, ".exr"),
           "report": ("--report", True, None), "images": ("--images", True, None), "out": ("--out", True, None)}


def _precheck_outputs(args) -> None:
    """Refuse, before anything renders, an output no command could write (under /proc or /sys,
    under a file, a FIFO/device/folder in place of a file, a file in place of a folder, a name
    too long).  Each command checks the rest (e.g. a missing folder) itself."""
    from localshade.io.atomic import refuse_unusable
    for dest, (opt, folder, suffix) in OUTPUTS.items():
        value = getattr(args, dest, None)
        if isinstance(value, str) and value:
            refuse_unusable(value, folder=folder, what=opt, suffix=suffix)


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings as one line ``localshade: warning: …`` (no source file and line of the library)."""
    text = " ".join(str(message).split())
    kind = "" if issubclass(category, UserWarning) else f" ({category.__name__})"
    print(f"localshade: warning{kind}: {text}", file=file or sys.stderr)


def _short_name(name) -> str:
    text = str(name)
    return text if len(text) <= 120 else text[:60] + "…"


def entry() -> None:  # console script
    try:
        code = main()
    except KeyboardInterrupt:  # between start-up and the command's own handling
        print("localshade: interrupted", file=sys.stderr)
        code = 130
    sys.exit(code)
