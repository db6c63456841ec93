"""``localshade check SUITE.toml`` — the CI gate: render each case, compare with its cached reference,
apply the suite's limits.

Prints one table (case, metric, value, limit, noise floor, verdict), then failures, warnings and
the cache statistics; on stderr one ``departure: CASE: …`` line per departure of the local model
and one ``localshade: …`` line per case that could not run.  Exit status: 0 when every case
passes (warnings are shown), 1 when some ``fail`` limit is exceeded or a comparison is vacuous,
2 on bad input (the suite, an option) or when some case could not run — 2 wins over 1.  JUnit XML, JSON and images are written
atomically, also when cases fail or have bad input.

The reference cache lives in ``--cache DIR``, else ``$LOCALSHADE_CACHE``, else
``$XDG_CACHE_HOME/localshade/references`` (``~/.cache/localshade/references``).
"""
from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path

from localshade.errors import InputError
from localshade.cli.common import check_output

HELP = "CI gate: render a suite's cases, compare with cached references, apply the error limits"


def add_arguments(p) -> None:
    p.add_argument("suite", metavar="SUITE.toml", help="suite file ([[case]] tables with fail/warn limits)")
    p.add_argument("--junit", metavar="OUT.xml", help="write a JUnit XML report (atomically)")
    p.add_argument("--json", metavar="OUT.json", help="write the results as JSON (atomically)")
    p.add_argument("--report", metavar="DIR", help="write an HTML report folder (every case, with images, error maps and limits)")
    p.add_argument("-k", dest="pattern", action="append", default=[], metavar="PATTERN",
                   help="run only cases whose name contains PATTERN (or matches a glob); repeatable")
    p.add_argument("--jobs", "-j", type=int, default=1, metavar="N",
                   help="run cases in N worker processes (default 1)")
    p.add_argument("--cache", metavar="DIR", default=None,
                   help="reference cache folder (default: $LOCALSHADE_CACHE or ~/.cache/localshade/references)")
    p.add_argument("--update-references", action="store_true",
                   help="re-render every selected case's references (staged: published only when all "
                        "rendered), then check")
    p.add_argument("--missing-only", action="store_true",
                   help="with --update-references: render only references the cache lacks (or holds corrupt)")
    p.add_argument("--images", metavar="DIR", default=None,
                   help="write local.exr, reference.exr and error.exr of each failing case (of every case "
                        "with --report) to DIR/<case>/")
    p.add_argument("--suggest-limits", metavar="OUT.toml", default=None,
                   help="after the run, write the suite with every case's limits set from the measured "
                        "values (measured x (1 + margin), never below factor x the noise floor; comments "
                        "and order kept, so it diffs against SUITE) and print what changed; errored "
                        "cases keep their limits")
    p.add_argument("--margin", type=float, default=None, metavar="M",
                   help="with --suggest-limits: relative margin over the measured value (default 0.05)")
    p.add_argument("--noise-floor-factor", type=float, default=None, metavar="K",
                   help="with --suggest-limits: a limit is never below K x the noise floor (default 1.25)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress on stderr (default: a bar on a terminal, else one line per finished "
                        "case: NAME VERDICT SECONDS)")
    p.add_argument("--quiet", "-q", action="store_true",
                   help="print only the result: the summary line (and why cases errored); no table, no progress")


def _report_module():
    if importlib.util.find_spec("localshade.report.html") is None:
        raise InputError("--report", "report support not installed (the module localshade.report.html is missing)")
    mod = importlib.import_module("localshade.report.html")
    if not hasattr(mod, "write_check_report"):
        raise InputError("--report", "report support not installed (localshade.report.html has no write_check_report)")
    return mod


def run(args) -> int:
    from localshade.ci.check import run_check
    from localshade.ci.json_out import write_json
    from localshade.ci.junit import write_junit
    from localshade.ci.suite import load_suite
    from localshade.ci.table import format_table

    if args.jobs < 1:
        raise InputError("--jobs", f"must be >= 1, got {args.jobs}")
    if args.missing_only and not args.update_references:
        raise InputError("--missing-only", "only makes sense with --update-references")
    json_in_report = bool(args.json and args.report and _same_or_inside(Path(args.json).parent, Path(args.report)))
    for o in (args.junit, None if json_in_report else args.json):
        if o:
            check_output(o, args.suite)
    suggest = _suggest_options(args)
    if args.junit and args.json and Path(args.junit).resolve() == Path(args.json).resolve():
        raise InputError(args.json, "--junit and --json name the same file")
    report = None
    if args.report:
        report = _report_module()
        rep = Path(args.report)
        if rep.exists() and not rep.is_dir():
            raise InputError(rep, "--report names a file, not a folder")
        marker = getattr(report, "MARKER", None)
        if marker and rep.is_dir() and any(rep.iterdir()) and not (rep / marker).exists():
            raise InputError(rep, f"exists and is not a localshade report (no {marker} file); "
                                  "choose another folder")
    if args.images:
        if Path(args.images).exists() and not Path(args.images).is_dir():
            raise InputError(args.images, "--images names a file, not a folder")
        if args.report and _same_or_inside(Path(args.images), Path(args.report)):
            raise InputError(args.images, f"--images must not be the --report folder {args.report} "
                                          "(the report replaces its folder)")
    suite = load_suite(args.suite)

    from localshade.ci.suite import select
    from localshade.cli.progress import Progress
    progress = Progress(len(select(suite, args.pattern or None).cases),
                        enabled=not (args.no_progress or args.quiet))

    def on_case(res, done, total):
        progress.done(res.name, res.status, res.seconds)

    # The report takes the frames, masks and FLIP maps in memory (keep_frames): no scratch folder,
    # and the JUnit/JSON name only files that exist after the run (--images, the cache).
    with progress:
        result = run_check(suite, cache=args.cache, jobs=args.jobs, update_references=args.update_references,
                           missing_only=args.missing_only, pattern=args.pattern or None,
                           out_dir=args.images, images="all" if (report and args.images) else "failures",
                           on_case=on_case, keep_frames=report is not None)
    table = format_table(result)
    print(table.splitlines()[-1] if args.quiet else table)
    if args.junit:
        write_junit(result, args.junit)
    if args.json and not json_in_report:
        write_json(result, args.json)
    if report is not None:
        report.write_check_report(result, args.report)
    if json_in_report:               # after the report: its folder is replaced as a whole
        write_json(result, args.json)
    if suggest is not None:
        _write_suggestion(result, suite, args, quiet=args.quiet, **suggest)
    for what, path in (("JUnit", args.junit), ("JSON", args.json), ("report", args.report)):
        if path and not args.quiet:
            print(f"wrote {what} {path}")
    for c in ([] if args.quiet else result.cases):      # --quiet: they stay in the JSON/JUnit/report
        for d in c.departures:
            print(f"departure: {c.name}: {d}", file=sys.stderr)
    for c in result.errors:
        print(f"localshade: {c.error}", file=sys.stderr)
    return result.exit_code


def _same_or_inside(a: Path, b: Path) -> bool:
    a, b = a.resolve(), b.resolve()
    return a == b or b in a.parents


def _suggest_options(args) -> dict | None:
    """Check ``--suggest-limits``/``--margin``/``--noise-floor-factor`` before anything renders."""
    from localshade.ci.suggest import limit_options, suggest_limits
    if args.suggest_limits is None:
        for opt, v in (("--margin", args.margin), ("--noise-floor-factor", args.noise_floor_factor)):
            if v is not None:
                raise InputError(opt, "only makes sense with --suggest-limits OUT.toml")
        return None
    check_output(args.suggest_limits, args.suite, suffix=".toml")
    for other in (args.junit, args.json):
        if other and Path(other).resolve() == Path(args.suggest_limits).resolve():
            raise InputError(args.suggest_limits, "--suggest-limits names the same file as --junit/--json")
    opts = limit_options(args.margin, args.noise_floor_factor)
    try:
        text = Path(args.suite).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(args.suite, f"cannot read the suite: {exc}") from None
    suggest_limits(text, [], label=args.suite, **opts)      # validates margin, factor, TOML
    return opts


def _write_suggestion(result, suite, args, *, quiet: bool, margin: float, floor_factor: float) -> None:
    """Write the suggested suite atomically and print what changed (and what was kept, why)."""
    from localshade.ci.suggest import suggest_limits
    from localshade.io.atomic import write_text
    text = Path(suite.path).read_text(encoding="utf-8")
    rows = [r for c in result.cases if c.status != "error" for r in c.rows]
    sug = suggest_limits(text, rows, label=str(suite.path), errored=[c.name for c in result.errors],
                         margin=margin, floor_factor=floor_factor)
    write_text(args.suggest_limits, sug.text)
    print(f"wrote suggested limits {args.suggest_limits} (margin {margin:g}, noise-floor factor "
          f"{floor_factor:g}): {len(sug.changed)} limit(s) changed, {len(sug.kept)} kept"
          + ("" if sug.changed else " — the suite is unchanged"))
    if not quiet:
        for line in sug.changed:
            print(f"  changed {line}")
        for line in sug.kept:
            print(f"  kept    {line}")
