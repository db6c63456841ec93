"""Suggested limits: a suite file rewritten with every case's limits set from what was measured.

The analogue of pytest-regressions' ``--force-regen`` or Falcor's ``--gen-refs`` for error
*limits*: after a change that legitimately moves the numbers, ``localshade check SUITE
--suggest-limits OUT.toml`` writes the suite again with each limit replaced by

.. math::

    \\ell' = \\max(m \\cdot (1 + μ),\\; k \\cdot f)                  \\quad\\text{(lower is better)}

    \\ell' = \\min(m - 10\\log_{10}(1 + μ),\\; f - 10\\log_{10} k)    \\quad\\text{(PSNR, dB)}

where :math:`m` is the measured value, :math:`f` the noise floor of the same metric (the metric
between two references of different seeds, on the same pixels), :math:`μ` the margin
(default 5 %: a regression bound that fails when the local model departs further) and :math:`k`
the noise-floor factor (default 1.25: a limit below the noise floor is meaningless).  For PSNR,
:math:`10\\log_{10}(1+μ)` dB is the same margin expressed in MSE.  A pixel rule's ``fraction``
follows the lower-is-better form, capped at 1.

Every rewritten value carries a comment with the measured value and the noise floor, in the
style of the project's own suite (``measured 7.2e-15 (nf 1.3e-15)``).  The rest of the file —
comments, order, cases that were not run, ``[defaults]`` — is kept byte for byte (``tomlkit``
round-trips TOML), so a reviewer diffs the suggestion against the suite.  A limit inherited from
``[defaults]`` is written into the case's own table, so the diff shows which case moved.

Values that cannot carry a limit are left as they are and listed in
:attr:`Suggestion.kept` with the reason: a case that errored or was not run, a non-finite
measurement (PSNR ``inf`` of identical images), a suggestion of 0 (an exact render with a
round-off-free reference: 0 would fail on the next float difference), and layers whose values
disagree (a suite limit applies to every listed layer, so the largest value sets it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Protocol

import tomlkit

from localshade.errors import InputError
from localshade.io.jsonio import format_number

MARGIN = 0.05
NOISE_FLOOR_FACTOR = 1.25
HIGHER_IS_BETTER = frozenset({"psnr"})


class MeasuredRow(Protocol):
    """What a suggestion needs of one measured limit (the rows of a check result)."""

    case: str
    kind: str                  # "fail" or "warn"
    metric: str                # a metric name, or "pixels" for the idiff-style rule
    value: float | None
    noise_floor: float | None


@dataclass
class Suggestion:
    """The rewritten suite text, what changed and what was kept (with the reason)."""

    text: str
    changed: list[str] = field(default_factory=list)
    kept: list[str] = field(default_factory=list)


def suggest_value(metric: str, measured: float, noise_floor: float | None, *,
                  margin: float = MARGIN, floor_factor: float = NOISE_FLOOR_FACTOR) -> float | None:
    """The suggested limit for one metric (module formulas), or ``None`` when none can be set."""
    if measured is None or not math.isfinite(measured):
        return None
    nf = noise_floor if noise_floor is not None and math.isfinite(noise_floor) else None
    if metric in HIGHER_IS_BETTER:
        value = measured - 10.0 * math.log10(1.0 + margin)
        if nf is not None:
            value = min(value, nf - 10.0 * math.log10(floor_factor))
        return value
    value = measured * (1.0 + margin)
    if nf is not None:
        value = max(value, floor_factor * nf)
    if metric == "pixels":
        value = min(value, 1.0)
    return value if value > 0 else None


def _round_up(value: float, higher_is_better: bool) -> float:
    """Three significant digits, rounded away from failing (up for maxima, down for minima)."""
    if value == 0:
        return 0.0
    exp = math.floor(math.log10(abs(value))) - 2
    step = 10.0 ** exp
    q = value / step
    q = math.floor(q + 1e-9) if higher_is_better else math.ceil(q - 1e-9)
    return float(f"{q * step:.3g}")


def _case_tables(doc) -> dict[str, object]:
    cases = doc.get("case")
    if cases is None:
        return {}
    return {str(c.get("name")): c for c in cases if isinstance(c.get("name"), str)}


def limit_options(margin: float | None = None, floor_factor: float | None = None, *,
                  names: tuple[str, str] = ("--margin", "--noise-floor-factor")) -> dict:
    """``{"margin", "floor_factor"}`` for :func:`suggest_limits`: the defaults where None, checked
    (margin finite and ≥ 0, factor finite and ≥ 1; :class:`InputError` naming the option of
    ``names``, the CLI's or the pytest plugin's)."""
    margin = MARGIN if margin is None else margin
    floor_factor = NOISE_FLOOR_FACTOR if floor_factor is None else floor_factor
    if not (math.isfinite(margin) and margin >= 0):
        raise InputError(names[0], f"must be finite and >= 0, got {margin}")
    if not (math.isfinite(floor_factor) and floor_factor >= 1):
        raise InputError(names[1], f"must be finite and >= 1, got {floor_factor}")
    return {"margin": margin, "floor_factor": floor_factor}


def suggest_limits(suite_text: str, rows: Iterable[MeasuredRow], *, label: str = "suite",
                   errored: Iterable[str] = (), margin: float = MARGIN,
                   floor_factor: float = NOISE_FLOOR_FACTOR) -> Suggestion:
    """Rewrite ``suite_text`` with the limits suggested by ``rows`` (see the module docstring).

    ``rows`` are the measured limits of the cases that ran (one per case, kind, metric and
    layer); ``errored`` names cases that could not run (their limits are kept).
    """
    limit_options(margin, floor_factor)
    try:
        doc = tomlkit.parse(suite_text)
    except Exception as exc:  # tomlkit's ParseError carries line and column
        raise InputError(label, f"not valid TOML: {exc}") from None
    tables = _case_tables(doc)
    out = Suggestion(text="")
    for name in errored:
        out.kept.append(f"case '{name}': errored, limits kept")
    # one value per (case, kind, metric): the worst over the layers it applies to
    worst: dict[tuple[str, str, str], tuple[float | None, float | None]] = {}
    for row in rows:
        if row.value is None:
            continue
        key = (row.case, row.kind, row.metric)
        hib = row.metric in HIGHER_IS_BETTER
        if key in worst and worst[key][0] is not None:
            old_v, old_nf = worst[key]
            if (row.value < old_v) if hib else (row.value > old_v):
                worst[key] = (row.value, row.noise_floor)
        else:
            worst[key] = (row.value, row.noise_floor)
    for (case, kind, metric), (value, nf) in worst.items():
        table = tables.get(case)
        if table is None:
            out.kept.append(f"case '{case}': not in {label}")
            continue
        where = f"case '{case}' {kind}.{metric}"
        new = suggest_value(metric, value, nf, margin=margin, floor_factor=floor_factor)
        if new is None:
            out.kept.append(f"{where}: measured {format_number(value)}"
                            + (f" (nf {format_number(nf)})" if nf is not None else "")
                            + ": no finite, non-zero limit follows; kept")
            continue
        new = _round_up(new, metric in HIGHER_IS_BETTER)
        limits = table.get(kind)
        if limits is None:
            limits = tomlkit.table()
            table[kind] = limits
        comment = f"suggested: measured {format_number(value)}" + (
            f" (nf {format_number(nf)})" if nf is not None else "")
        if metric == "pixels":
            rule = limits.get("pixels")
            if rule is None or rule is False:
                out.kept.append(f"{where}: the pixel rule is inherited from [defaults]; set it in the case to suggest")
                continue
            old = rule.get("fraction")
            rule["fraction"] = new
            if isinstance(rule, tomlkit.items.InlineTable):   # a comment inside { } breaks the TOML
                rule.comment(comment)
            else:
                rule["fraction"].comment(comment)
        else:
            old = limits.get(metric)
            limits[metric] = new
            limits[metric].comment(comment)
        if old is None or float(old) != new:
            out.changed.append(f"{where}: {format_number(old) if old is not None else '(inherited)'} -> "
                               f"{format_number(new)}")
    out.text = tomlkit.dumps(doc)
    return out
