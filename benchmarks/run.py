"""Benchmark entry point: ``make bench-quick`` / ``make bench`` (see ``benchmarks/README.md``).

    .venv/bin/python benchmarks/run.py --quick     # < 3 min on 2 cores
    .venv/bin/python benchmarks/run.py --full      # adds scaling curves and `localshade check`

Writes ``reports/bench/latest.json`` and ``reports/bench/runs/<mode>.json`` atomically (and
``reports/bench/runs/scaling.png`` with ``--full``), all git-ignored, and prints a table: a
benchmark run rewrites no tracked file.  ``--publish`` also copies the run to the tracked, curated
``reports/bench/<mode>.json`` (and ``scaling.png``), to be committed deliberately.  Exit status: 0 when every target passes, 1 when one fails
(a verdict, like ``localshade check``), 2 on bad arguments.

Before Dr.Jit loads, ``DRJIT_CACHE_DIR`` is pointed at a fresh temporary folder (removed at the
end) so that cold timings compile from scratch and the user's ``~/.drjit`` is left alone.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _parse(argv):
    p = argparse.ArgumentParser(prog="benchmarks/run.py", description=__doc__.split("\n")[0])
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_const", dest="mode", const="quick", help="headline ratios (default)")
    g.add_argument("--full", action="store_const", dest="mode", const="full", help="plus scaling curves and check")
    g.add_argument("--tiny", action="store_const", dest="mode", const="tiny", help="smoke test sizes")
    p.add_argument("--out", default=str(REPO / "reports" / "bench" / "latest.json"),
                   help="JSON output (default reports/bench/latest.json, git-ignored)")
    p.add_argument("--no-rss", action="store_true", help="skip the 1080p peak-memory subprocess")
    p.add_argument("--rss-child", metavar="WxH", help=argparse.SUPPRESS)
    p.add_argument("--big-child", metavar="WxH", help=argparse.SUPPRESS)
    p.add_argument("--renderer", default="local", help=argparse.SUPPRESS)
    p.add_argument("--publish", action="store_true",
                   help="also copy the run to the tracked reports/bench/<mode>.json (and scaling.png): a curated "
                        "copy, committed deliberately")
    p.add_argument("--triangles", type=int, default=100_000, help=argparse.SUPPRESS)
    p.add_argument("--lights", type=int, default=4, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    args.mode = args.mode or "quick"
    return args


def main(argv=None) -> int:
    args = _parse(argv)
    sys.path.insert(0, str(REPO))
    if args.rss_child:                       # the peak-memory subprocess (see measure.peak_rss)
        w, h = (int(x) for x in args.rss_child.lower().split("x"))
        from benchmarks.measure import rss_child
        print(json.dumps(rss_child((w, h), args.triangles, args.lights)))
        return 0
    if args.big_child:                       # a child of benchmarks.scale.big_mesh
        w, h = (int(x) for x in args.big_child.lower().split("x"))
        from benchmarks.scale import rss_child as big_child
        print(json.dumps(big_child((w, h), args.triangles, args.renderer)))
        return 0
    from benchmarks.timing import PRIVATE_CACHE_ENV
    cache_dir = tempfile.mkdtemp(prefix="localshade-bench-drjit-")
    os.environ["DRJIT_CACHE_DIR"] = cache_dir
    os.environ[PRIVATE_CACHE_ENV] = cache_dir
    try:
        from dataclasses import replace

        from benchmarks import harness
        from benchmarks.modes import MODES
        from localshade.io.atomic import write_text
        cfg = MODES[args.mode]
        if args.no_rss:
            cfg = replace(cfg, rss=False)
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        runs = out.parent / "runs"                        # git-ignored, like latest.json
        runs.mkdir(parents=True, exist_ok=True)
        doc = harness.run(cfg, REPO, scaling_png=runs / "scaling.png")
        text = json.dumps(doc, indent=2, allow_nan=False) + "\n"
        write_text(out, text)
        write_text(runs / f"{cfg.mode}.json", text)       # the last run of each mode
        if args.publish:                                  # the curated, tracked copy
            published = REPO / "reports" / "bench"
            write_text(published / f"{cfg.mode}.json", text)
            if (runs / "scaling.png").is_file() and cfg.scaling:
                shutil.copyfile(runs / "scaling.png", published / "scaling.png")
        print(harness.format_table(doc))
        failed = [k for k, e in doc["ratios"].items() if e.get("pass") is False]
        return 1 if failed else 0
    finally:
        shutil.rmtree(cache_dir, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
