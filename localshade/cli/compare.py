"""``localshade compare REFERENCE.exr TEST.exr`` — every metric between two EXRs, with optional gates.

Prints a table (metric, value, noise floor, formula) of the beauty and the shared radiance layers,
writes the comparison as JSON, the error maps as EXR (``error.Y`` = mean |Δ| over R,G,B,
``relmse.Y``, ``flip.Y``, ``excluded.Y``) and a false-colour PNG — all atomically and only once
everything has been computed, so bad input leaves no partial output.

Exit status: 0; 1 when a ``--fail METRIC=LIMIT`` is exceeded (PSNR: when it is *below* its
limit; a NaN value always fails); 2 on bad input (missing or corrupt EXR, size mismatch, an output
path equal to an input, a missing or unwritable output folder, a malformed option).
"""
from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path

from localshade.cli.departures import add_strict, report
from localshade.errors import InputError
from localshade.io.jsonio import format_number


def _fmt(v) -> str:
    return format_number(v, 6)


HELP = "compare a test EXR with a reference EXR (MAE, RMSE, relMSE, SMAPE, PSNR, FLIP, ...)"
RENDERS = False  # reads EXRs only: no Mitsuba variant, no plugins

_PNG_MAPS = ("abs", "rel", "relmse", "flip")


def add_arguments(p) -> None:
    p.add_argument("reference", metavar="REFERENCE.exr", help="reference render (e.g. Mitsuba direct)")
    p.add_argument("test", metavar="TEST.exr", help="test render (e.g. the local model)")
    p.add_argument("--json", metavar="OUT.json", help="write the comparison as JSON")
    p.add_argument("--error-map", metavar="OUT.exr",
                   help="write error maps: error.Y (mean |t−r| over R,G,B), relmse.Y, flip.Y, excluded.Y")
    p.add_argument("--png", metavar="OUT.png", help="write a false-colour error PNG with a colour bar")
    p.add_argument("--png-map", choices=_PNG_MAPS, default="abs",
                   help="which error the PNG shows (default: abs; flip uses the fixed scale 0–1)")
    p.add_argument("--eps", type=float, default=None, metavar="E",
                   help="relMSE ε in radiance² (default 1e-2)")
    p.add_argument("--smape-eps", type=float, default=None, metavar="E", help="SMAPE ε (default 1e-2)")
    p.add_argument("--peak", type=float, default=None, metavar="P",
                   help="PSNR peak for all layers (default: max of the reference layer over the mask)")
    p.add_argument("--exposures", type=float, nargs=2, default=None, metavar=("START", "STOP"),
                   help="HDR-FLIP start and stop exposure in stops (default: FLIP's rule on the reference)")
    p.add_argument("--layers", nargs="*", default=None, metavar="LAYER",
                   help="layers to compare besides the beauty (default: ambient, diffuse, specular, "
                        "albedo, light_* where both files have them; give none for the beauty only)")
    p.add_argument("--fail", action="extend", nargs="+", default=[], metavar="METRIC=LIMIT",
                   help="exit 1 when METRIC (or LAYER.METRIC) exceeds LIMIT (psnr: falls below it)")
    p.add_argument("--tol", type=float, nargs=2, default=None, metavar=("ABS", "REL"),
                   help="idiff-style tolerances: report fail_fraction, the fraction of pixels with "
                        "|Δ| > ABS and |Δ|/|r| > REL in some channel")
    p.add_argument("--noise-floor", metavar="REFERENCE2.exr",
                   help="a second reference render (other seed): report the noise floor of each metric")
    p.add_argument("--coverage", type=float, default=None, metavar="T",
                   help="exclude pixels whose coverage A < T in either file (default 0.5)")
    p.add_argument("--no-coverage-mask", action="store_true", help="keep pixels whatever their coverage")
    add_strict(p)


# ---- argument checks -------------------------------------------------------------------------

def _parse_fail(specs: list[str], tol) -> list[tuple[str, str, float]]:
    from localshade.measure.compare import BEAUTY_NAME, METRIC_KEYS

    known = METRIC_KEYS + ("fail_fraction",)
    out = []
    for s in specs:
        key, sep, lim = s.partition("=")
        layer, dot, metric = key.strip().rpartition(".")
        layer = layer if dot else BEAUTY_NAME
        if not sep or not metric:
            raise InputError("--fail", f"'{s}' is not METRIC=LIMIT (e.g. relmse=0.05 or diffuse.rmse=0.01)")
        if metric not in known:
            raise InputError("--fail", f"unknown metric '{metric}' in '{s}' (valid: {', '.join(known)})")
        if metric == "flip" and layer != BEAUTY_NAME:
            raise InputError("--fail", f"'{s}': flip is measured on the beauty only")
        if metric == "fail_fraction" and tol is None:
            raise InputError("--fail", "fail_fraction needs --tol ABS REL")
        try:
            limit = float(lim)
        except ValueError:
            raise InputError("--fail", f"limit '{lim}' in '{s}' is not a number") from None
        if not math.isfinite(limit) or limit < 0:
            what = "NaN" if math.isnan(limit) else "infinite" if math.isinf(limit) else "negative"
            raise InputError("--fail", f"limit in '{s}' is {what} (a limit is a finite number >= 0)")
        out.append((layer, metric, limit))
    return out


def _same_file(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return os.path.realpath(a) == os.path.realpath(b)


def _check_outputs(outputs: dict[str, Path], inputs: dict[str, Path]) -> None:
    seen: dict[str, str] = {}
    for opt, out in outputs.items():
        for role, inp in inputs.items():
            if _same_file(out, inp):
                raise InputError(out, f"{opt} would overwrite the {role} input")
        real = os.path.realpath(out)
        if real in seen:
            raise InputError(out, f"{opt} and {seen[real]} name the same output file")
        seen[real] = opt
        if out.is_dir():
            raise InputError(out, f"{opt} names a folder, not a file")
        parent = out.parent if str(out.parent) else Path(".")
        if not parent.is_dir():
            raise InputError(out, f"cannot write: folder '{parent}' does not exist")
        if not os.access(parent, os.W_OK):
            raise InputError(out, f"cannot write: folder '{parent}' is not writable")


# ---- output --------------------------------------------------------------------------------------



def _table(cmp) -> str:
    from localshade.measure import metrics

    p = cmp.parameters
    lines = []
    w, h = cmp.size
    lines.append(f"reference  {cmp.reference}  ({w}×{h})")
    lines.append(f"test       {cmp.test}")
    mk = cmp.mask
    r = mk.reasons
    lines.append(f"pixels     {mk.compared} of {mk.pixels} compared ({100 * mk.excluded_fraction:.1f} % excluded: "
                 f"coverage {r['coverage']}, unsupported {r['unsupported']}, user {r['user']})")
    nf = cmp.noise_floor
    f = p["flip"]
    hints = {
        "relmse": f"mean (t−r)²/(r²+ε), ε = {p['relmse_eps']:g}",
        "smape": f"mean |t−r|/(|t|+|r|+ε), ε = {p['smape_eps']:g}, range [0, 1)",
        "psnr": f"10·log10(peak²/MSE), peak = {_fmt(p['psnr_peak'].get('beauty'))} ({p['psnr_peak_rule']})",
        "flip": (f"mean HDR-FLIP, exposures {f['start_exposure']:.3f} … {f['stop_exposure']:.3f} "
                 f"({f['num_exposures']} steps, {f['tonemapper']}, {f['ppd']:.1f} ppd)"),
    }
    lines.append("")
    head = f"{'beauty R,G,B':<16}{'value':>14}" + (f"{'noise floor':>14}" if nf else "") + "   formula"
    lines.append(head)
    for k, v in cmp.metrics.items():
        unit = " dB" if k == "psnr" else ""
        row = f"  {k:<14}{_fmt(v) + unit:>14}"
        if nf:
            row += f"{_fmt(nf.metrics.get(k)) + (unit if nf.metrics.get(k) is not None else ''):>14}"
        hint = hints.get(k, metrics.spec(k).formula)
        if k == "fail_fraction":
            ft = p["fail_fraction"]
            hint = f"pixels with |Δ| > {ft['abs_tol']:g} and |Δ|/|r| > {ft['rel_tol']:g}"
        lines.append(row + "   " + hint)
    if cmp.layers:
        keys = list(next(iter(cmp.layers.values())))
        lines.append("")
        lines.append(f"{'layer':<16}" + "".join(f"{k:>14}" for k in keys))
        for name, vals in cmp.layers.items():
            lines.append(f"  {name:<14}" + "".join(f"{_fmt(vals[k]):>14}" for k in keys))
            if nf and name in nf.layers:
                lines.append(f"  {'  noise floor':<14}" + "".join(f"{_fmt(nf.layers[name][k]):>14}" for k in keys))
    if cmp.skipped:
        lines.append("")
        lines.append("skipped    " + "; ".join(f"{k} ({v})" for k, v in cmp.skipped.items()))
    return "\n".join(lines)


def _verdicts(cmp, gates) -> tuple[list[str], bool]:
    from localshade.ci.judge import higher_is_better, violates

    lines, failed = [], False
    if cmp.vacuous:  # nothing measured: no gate passes
        for layer, metric, limit in gates:
            name = metric if layer == "beauty" else f"{layer}.{metric}"
            lines.append(f"{'FAIL':<6}{name}: nothing measured")
        return lines, bool(gates)
    for layer, metric, limit in gates:
        try:
            value = cmp.value(metric, layer)
        except KeyError:
            raise InputError("--fail", f"layer '{layer}' was not compared (compared: beauty"
                                       f"{''.join(', ' + n for n in cmp.layers)})") from None
        name = metric if layer == "beauty" else f"{layer}.{metric}"
        bad = violates(metric, value, limit)     # the one verdict rule (check and pytest use it)
        if math.isnan(value):
            rel = "is undefined"
        elif higher_is_better(metric):
            rel = "<" if bad else "≥"
        else:
            rel = ">" if bad else "≤"
        failed |= bad
        text = f"{name} = {_fmt(value)}" + (" (undefined)" if math.isnan(value) else f" {rel} {limit:g}")
        lines.append(f"{'FAIL' if bad else 'ok':<6}{text}")
        if cmp.below_noise_floor(metric, limit, layer):
            floor = cmp.noise_floor.value(metric, layer)
            lines.append(f"{'note':<6}{name} limit {limit:g} is stricter than its noise floor "
                         f"{_fmt(floor)}: meaningless (a perfect renderer would fail it)")
    return lines, failed


def run(args) -> int:
    import numpy as np

    from localshade.io import atomic
    from localshade.measure import compare
    from localshade.io.exr import read_exr

    # ---- check everything that can be checked before reading -----------------------------------
    gates = _parse_fail(args.fail, args.tol)
    inputs = {"reference": Path(args.reference), "test": Path(args.test)}
    if args.noise_floor:
        inputs["noise-floor"] = Path(args.noise_floor)
    outputs = {opt: Path(v) for opt, v in (("--json", args.json), ("--error-map", args.error_map),
                                           ("--png", args.png)) if v}
    _check_outputs(outputs, inputs)
    if args.no_coverage_mask and args.coverage is not None:
        raise InputError("--coverage", "conflicts with --no-coverage-mask; give one of them")
    coverage = None if args.no_coverage_mask else (compare.COVERAGE_THRESHOLD if args.coverage is None
                                                   else args.coverage)
    opts = {}
    for opt, key, val in (("--eps", "relmse_eps", args.eps), ("--smape-eps", "smape_eps", args.smape_eps)):
        if val is not None:
            if not (math.isfinite(val) and val > 0):
                raise InputError(opt, f"must be a finite number > 0, got {val}")
            opts[key] = val
    if args.peak is not None and not (math.isfinite(args.peak) and args.peak > 0):
        raise InputError("--peak", f"must be a finite number > 0, got {args.peak}")
    if args.exposures is not None:
        start, stop = args.exposures
        if not (math.isfinite(start) and math.isfinite(stop) and start <= stop):
            raise InputError("--exposures", f"need finite START <= STOP, got {start} {stop}")
    if args.tol is not None and not all(math.isfinite(v) and v >= 0 for v in args.tol):
        raise InputError("--tol", f"ABS and REL must be finite numbers >= 0, got {args.tol}")

    # ---- read and compare ---------------------------------------------------------------------------
    frames = {}
    for role, path in inputs.items():
        fr = read_exr(path)
        fr.attributes["source"] = str(path)
        frames[role] = fr
    cmp = compare.compare_frames(frames["reference"], frames["test"], layers=args.layers,
                                 psnr_peak=args.peak, flip_exposures=args.exposures,
                                 noise_floor=frames.get("noise-floor"), coverage=coverage,
                                 fail_tol=args.tol, **opts)
    verdict_lines, failed = _verdicts(cmp, gates)
    report(args.test, cmp.departure_lines(), cmp.warnings, strict=args.strict)

    # ---- outputs: all staged, then renamed together ------------------------------------------------
    if outputs:
        ref, tst = frames["reference"], frames["test"]
        inc = cmp.included
        maps = {}
        if args.error_map or args.png:
            maps["abs"] = compare.error_map(ref, tst, "abs", mask=inc)
            maps["flip"] = np.where(inc, cmp.flip_map, 0).astype(np.float32)
            maps["relmse"] = compare.error_map(ref, tst, "relmse", mask=inc, eps=cmp.parameters["relmse_eps"])
            if args.png_map == "rel":
                maps["rel"] = compare.error_map(ref, tst, "rel", mask=inc)
        f = cmp.parameters["flip"]
        flip_text = (f"HDR-FLIP error in [0, 1], exposures {f['start_exposure']:.4g} to {f['stop_exposure']:.4g}, "
                     f"{f['num_exposures']} steps, {f['tonemapper']}, {f['ppd']:.4g} ppd")
        labels = {"abs": "|t − r| (W·m⁻²·sr⁻¹), mean of R,G,B",
                  "rel": "|t − r| / (|r| + 0.01), mean of R,G,B",
                  "relmse": f"(t − r)² / (r² + {cmp.parameters['relmse_eps']:g}), mean of R,G,B",
                  "flip": "HDR-FLIP error (unitless)"}
        with contextlib.ExitStack() as stack:
            if args.json:
                tmp = stack.enter_context(atomic.atomic_path(outputs["--json"]))
                tmp.write_text(cmp.to_json(), encoding="utf-8")
            if args.error_map:
                tmp = stack.enter_context(atomic.atomic_path(outputs["--error-map"]))
                compare.write_error_exr(tmp, maps["abs"], flip=maps["flip"],
                                        excluded=(~inc).astype(np.float32), extra={"relmse": maps["relmse"]},
                                        attributes={"error": labels["abs"], "relmse": labels["relmse"],
                                                    "flip": flip_text, "excluded": "1 = not measured",
                                                    "reference": str(args.reference), "test": str(args.test)})
            if args.png:
                tmp = stack.enter_context(atomic.atomic_path(outputs["--png"]))
                kind = args.png_map
                compare.write_error_png(tmp, maps[kind], mask=inc, label=labels[kind],
                                        vmax=1.0 if kind == "flip" else None,
                                        title=f"{Path(args.test).name} vs {Path(args.reference).name}: {kind}")

    if cmp.vacuous:
        mk = cmp.mask
        print(f"reference  {cmp.reference}\ntest       {cmp.test}")
        print(f"pixels     {mk.compared} of {mk.pixels} compared, {cmp.lit_pixels} lit")
        print(cmp.nothing_measured())
    else:
        print(_table(cmp))
    if verdict_lines:
        print()
        print("\n".join(verdict_lines))
    return 1 if failed else 0
