"""``localshade report``: a static HTML report (one folder, no network) of a reference/test pair."""
from __future__ import annotations

from pathlib import Path

HELP = "build a static HTML report folder from a reference EXR and a test EXR"
RENDERS = False  # reads EXRs only: no Mitsuba variant, no plugins


def add_arguments(p):
    p.add_argument("reference", help="reference EXR (e.g. from `localshade reference`)")
    p.add_argument("test", help="test EXR (e.g. from `localshade render`)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="report folder (written to a temporary sibling, then renamed into place)")
    p.add_argument("--name", default=None, help="case name shown in the report (default: the test file name)")
    p.add_argument("--noise-floor", default=None, metavar="EXR",
                   help="a second reference render (another seed): each metric's noise floor")


def run(args) -> int:
    from localshade.errors import InputError
    from localshade.report.html import write_case_report
    out = Path(args.out)
    for opt, v in (("reference", args.reference), ("test", args.test), ("--noise-floor", args.noise_floor)):
        if v is not None and not Path(v).is_file():
            raise InputError(v, "no such EXR file")
        if v is not None and out.exists() and Path(v).resolve().is_relative_to(out.resolve()):
            raise InputError(v, f"{opt} lies inside the report folder {out}, which is replaced; copy it elsewhere")
    _check_sizes(args.reference, args.test, args.noise_floor)
    index = write_case_report(args.reference, args.test, out, name=args.name, noise_floor=args.noise_floor)
    print(f"wrote {index}")
    return 0


def _check_sizes(reference, test, noise_floor) -> None:
    """Refuse, before any folder is written, a pair (or noise floor) whose image sizes differ."""
    from localshade.errors import InputError
    from localshade.io.exr import read_exr
    ref = read_exr(reference)
    size = ref.size
    for v in (test, noise_floor):
        if v is None:
            continue
        fr = read_exr(v)
        if fr.size != size:
            raise InputError(v, f"is {fr.size[0]}x{fr.size[1]} but the reference {reference} is "
                                f"{size[0]}x{size[1]}: the images cannot be compared")
