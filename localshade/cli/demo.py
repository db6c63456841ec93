"""``localshade demo``: the main job — the default suite end to end, with its HTML report.

Writes ``DIR/index.html`` (the report) and ``DIR/results.json`` (the check's JSON) into the one
``--out DIR`` folder, nothing beside it.
"""
from __future__ import annotations

from pathlib import Path

from localshade.errors import InputError

HELP = "render the default suite locally and with Mitsuba, compare, and write the HTML report"

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_SUITE = "mitsuba_scenes/default_suite.toml"


def add_arguments(p):
    p.add_argument("--suite", default=None, help=f"suite file (default: {DEFAULT_SUITE})")
    p.add_argument("--out", default="reports/demo", help="report folder (default: reports/demo)")
    p.add_argument("--cache", default=None, help="reference cache folder (default: LOCALSHADE_CACHE or ~/.cache)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress on stderr (default: a bar on a terminal, else one line per finished case)")
    p.add_argument("--quiet", "-q", action="store_true", help="print only the result (the summary line)")


def _suite(arg) -> Path:
    if arg:
        return Path(arg)
    for base in (Path.cwd(), ROOT):
        if (base / DEFAULT_SUITE).is_file():
            return base / DEFAULT_SUITE
    raise InputError(DEFAULT_SUITE, "the default suite is not here; run from the localshade checkout or pass --suite")


def run(args) -> int:
    from localshade.cli import main
    suite = _suite(args.suite)
    out = Path(args.out)
    if not out.parent.is_dir():
        out.parent.mkdir(parents=True, exist_ok=True)
    # the JSON goes inside the report folder (written after the report: the folder is replaced)
    argv = ["check", str(suite), "--report", str(out), "--json", str(out / "results.json")]
    if args.cache:
        argv += ["--cache", args.cache]
    argv += ["--no-progress"] * args.no_progress + ["--quiet"] * args.quiet
    code = main(argv)
    if code in (0, 1) and (out / "index.html").is_file() and not args.quiet:
        print(f"\nopen the report: file://{(out / 'index.html').resolve()}")
    return code
