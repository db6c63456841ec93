"""``localshade study``: sweep local-model settings and scene parameters over a grid of cells."""
from __future__ import annotations

import argparse

from localshade.cli.progress import Progress

HELP = "run a parameter study (TOML grid of model settings × scene parameters × scenes) into a folder"


def add_arguments(p):
    p.add_argument("study", help="study file (TOML; see `python -m pydoc localshade.study`)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder: results.csv/json, plots/, index.html, cells/ (resumable state)")
    p.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="worker processes (spawned; default 1: in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the cells on a Dask distributed cluster, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--resume", action=argparse.BooleanOptionalAction, default=True,
                   help="reuse finished cells and references found in DIR (default); --no-resume recomputes")
    p.add_argument("--cache", default=None, metavar="DIR",
                   help="reference cache folder (default: DIR/references inside --out); give check's "
                        "cache to share references with `localshade check`")
    p.add_argument("--no-report", action="store_true", help="skip the HTML report (the plots are still written)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress on stderr (default: a bar on a terminal, else one line per finished "
                        "reference/cell/ladder: NAME VERDICT SECONDS)")
    p.add_argument("--quiet", "-q", action="store_true", help="print only the result (no progress, no file list)")


def run(args) -> int:
    from localshade.errors import InputError
    from localshade.report.study import write_study_outputs
    from localshade.study.grid import load_study
    from localshade.study.runner import run_study
    if args.jobs < 1:
        raise InputError("--jobs", f"must be >= 1, got {args.jobs}")
    if args.scheduler is not None and args.jobs != 1:
        raise InputError("--jobs", "conflicts with --scheduler (the cluster decides the parallelism)")
    study = load_study(args.study)
    with Progress(enabled=not (args.no_progress or args.quiet), label=f"{study.name} ") as progress:
        res = run_study(study, args.out, jobs=args.jobs, scheduler=args.scheduler, resume=args.resume,
                        progress=progress.done, cache=args.cache,
                        report=lambda r: write_study_outputs(r, html=not args.no_report))
    print(f"study {study.name}: {len(res.cells)} cells ({res.rendered['cells']} rendered, {res.resumed} resumed), "
          f"{res.rendered['references']} reference(s) rendered")
    if args.quiet:
        return 0
    print(f"wrote {res.out / 'results.csv'}, {res.out / 'results.json'}, {len(res.plots)} plot(s)"
          + (f", {res.report}" if res.report else ""))
    return 0
