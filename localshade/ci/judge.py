"""The verdict: whether a measured value breaks a limit — THE one rule, used by ``check``, the pytest
plugin, the suite records (:class:`~localshade.ci.suite.Limit`) and ``localshade compare --fail``.

:func:`violates` is the rule: a "lower is better" metric (every metric of
:mod:`localshade.measure.metrics` but ``psnr``) breaks its limit when the measured value is
**greater** than the limit, a "higher is better" one (``psnr``) when it is **less**; equality
passes; a NaN measurement always breaks it (an undefined number never passes a gate).  The
``pixels`` rule is the metric ``fail_fraction`` under this same rule.

:func:`judge_case` applies every ``fail`` and ``warn`` limit of a suite case to every compared
layer of a :class:`~localshade.measure.compare.Comparison` and returns the table rows with the
failure and warning messages.
"""
from __future__ import annotations

import math

from localshade.io.jsonio import format_number
from localshade.ci.results import Row
from localshade.measure.compare import BEAUTY_NAME as BEAUTY

__all__ = ["violates", "higher_is_better", "verdict_word", "judge_case", "pixels_label"]


def higher_is_better(metric: str) -> bool:
    """Whether a larger value of ``metric`` is better (its limit is a minimum): ``psnr``."""
    from localshade.measure import metrics
    return metrics.spec(metric).better == "higher"


def violates(metric: str, value: float, limit: float) -> bool:
    """True when ``value`` of ``metric`` breaks ``limit`` (see the module docstring).

    >>> violates("relmse", 0.08, 0.05), violates("psnr", 20.0, 30.0), violates("mae", float("nan"), 1.0)
    (True, True, True)
    """
    value = float(value)
    if math.isnan(value):
        return True
    return value < limit if higher_is_better(metric) else value > limit


def verdict_word(kind: str, bad: bool) -> str:
    """The row verdict: ``"pass"``, or ``"fail"``/``"warn"`` after the table (``kind``) it came from."""
    return kind if bad else "pass"


def pixels_label(rule) -> str:
    """``pixels(|Δ|>A & relΔ>R)``: how the ``pixels`` rule reads in tables."""
    return f"pixels(|Δ|>{rule.abs:g} & relΔ>{rule.rel:g})"


def _pixels_fraction(reference, test, layer: str, included, rule) -> float:
    """The measured value of the ``pixels`` rule: the fraction of included pixels with both
    ``|Δ| > abs`` and ``|Δ|/|r| > rel`` in some channel (:func:`localshade.measure.metrics` ``fail_fraction``)."""
    from localshade.measure import metrics
    names = None if layer == BEAUTY else tuple(reference.layer_channels(layer))
    r = reference.rgb if layer == BEAUTY else reference.layer(layer, names)
    t = test.rgb if layer == BEAUTY else test.layer(layer, names)
    return float(metrics.compute("fail_fraction", r, t, mask=included, abs_tol=rule.abs, rel_tol=rule.rel).value)


def judge_case(case, reference, noise, local, cmp) -> tuple[list[Row], list[str], list[str]]:
    """Every limit of ``case`` (a :class:`~localshade.ci.suite.Case`) on every layer it compares.

    ``cmp`` is the :class:`~localshade.measure.compare.Comparison` of ``local`` against
    ``reference`` with the noise floor measured against ``noise``.  Returns ``(rows, failures,
    warnings)``: a row per (layer, limit); a failure message per violated ``fail`` limit; a warning
    per violated ``warn`` limit, per limit stricter than the noise floor, and one when the case has
    no ``fail`` limit at all (it can never fail).
    """
    rows: list[Row] = []
    for layer in case.layers:
        for kind, th in (("fail", case.fail), ("warn", case.warn)):
            for lim in th.limits:
                hib = higher_is_better(lim.metric)
                if lim.metric == "flip" and layer != BEAUTY:
                    rows.append(Row(case.name, layer, lim.metric, None, lim.value, kind, None, "skip",
                                    None, hib, note="FLIP is measured on the beauty only"))
                    continue
                value = float(cmp.value(lim.metric, layer))
                nf = float(cmp.noise_floor.value(lim.metric, layer))
                below = cmp.below_noise_floor(lim.metric, lim.value, layer)
                rows.append(Row(case.name, layer, lim.metric, value, lim.value, kind, nf,
                                verdict_word(kind, violates(lim.metric, value, lim.value)), below, hib))
            if th.pixels is not None:
                rule = th.pixels
                value = _pixels_fraction(reference, local, layer, cmp.included, rule)
                nf = _pixels_fraction(reference, noise, layer, cmp.included, rule)
                rows.append(Row(case.name, layer, "pixels", value, rule.fraction, kind, nf,
                                verdict_word(kind, violates("fail_fraction", value, rule.fraction)),
                                rule.fraction < nf, False, label=pixels_label(rule)))
    failures: list[str] = []
    warnings: list[str] = []
    for row in rows:
        if row.verdict in ("fail", "warn"):
            op = "<" if row.higher_is_better else ">"
            msg = f"{row.name} {format_number(row.value)} {op} {row.limit:g}"
            if row.verdict == "fail":
                failures.append(msg)
            else:
                warnings.append(f"warn limit: {msg}")
        if row.below_noise_floor:
            rel = "above" if row.higher_is_better else "below"
            warnings.append(f"{row.kind} limit {row.name} {row.limit_text.split(' (')[0]} is {rel} the noise floor "
                            f"{format_number(row.noise_floor)}: a perfect local model could not meet it reliably")
    if not case.fail:
        warnings.append("the case has no fail limits: it can never fail")
    return rows, failures, warnings
