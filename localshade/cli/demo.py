"""``localshade demo``: the main job — the default suite end to end, with its HTML report."""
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
    argv = ["check", str(suite), "--report", str(out), "--json", str(out.parent / f"{out.name}.json")]
    if args.cache:
        argv += ["--cache", args.cache]
    code = main(argv)
    if code in (0, 1) and (out / "index.html").is_file():
        print(f"\nopen the report: file://{(out / 'index.html').resolve()}")
    return code
