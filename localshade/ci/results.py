"""The result model of ``localshade check``: one :class:`Row` per (layer, limit), one
:class:`CaseResult` per case, one :class:`CheckResult` per run — plain data, picklable (it crosses
process boundaries), turned into text (:mod:`localshade.ci.table`), JUnit (:mod:`localshade.ci.junit`)
and JSON (:mod:`localshade.ci.json_out`).

Statuses and exit status
------------------------
=========  ==========================================================================  ====
status     meaning                                                                     exit
=========  ==========================================================================  ====
``pass``   no ``fail`` limit violated (``warn`` violations are reported)               0
``fail``   some ``fail`` limit violated, or the comparison measured nothing (vacuous)  1
``error``  the case could not run: bad input, or a render/compare that raised          2
=========  ==========================================================================  ====

The run's exit status is the worst of its cases' by the precedence **error (2) > fail (1) >
pass (0)**: a run with one errored and one failed case exits 2 — a case that could not be
judged is a broken gate, worse than a measured failure.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from localshade.measure.compare import BEAUTY_NAME
from localshade.reference.service import ReferenceUse

__all__ = ["PASS", "FAIL", "ERROR", "Row", "ReferenceUse", "CaseResult", "CheckResult", "BEAUTY_NAME"]

PASS, FAIL, ERROR = "pass", "fail", "error"


@dataclass
class Row:
    """One limit applied to one layer of one case: a line of the table.

    ``metric`` is a metric name or ``"pixels"`` (the idiff-style rule, whose ``value`` and
    ``noise_floor`` are fractions of pixels).  ``kind`` is ``"fail"`` or ``"warn"``.  ``verdict``:
    ``"pass"``, ``"fail"`` (a violated fail limit), ``"warn"`` (a violated warn limit) or
    ``"skip"`` (not measurable on this layer, see ``note``).  ``below_noise_floor`` is True when
    the limit is stricter than the noise floor (None when unknown).
    """

    case: str
    layer: str
    metric: str
    value: float | None
    limit: float
    kind: str
    noise_floor: float | None
    verdict: str
    below_noise_floor: bool | None = None
    higher_is_better: bool = False
    label: str = ""          # e.g. "pixels(|Δ|>0.01 & relΔ>0.05)"
    note: str = ""

    @property
    def name(self) -> str:
        """``relmse`` for the beauty, ``diffuse.relmse`` for a layer."""
        m = self.label or self.metric
        return m if self.layer == BEAUTY_NAME else f"{self.layer}.{m}"

    @property
    def limit_text(self) -> str:
        op = ">=" if self.higher_is_better else "<="
        return f"{op} {self.limit:g}" + (" (warn)" if self.kind == "warn" else "")

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["name"] = self.name
        return d


@dataclass
class CaseResult:
    """Everything one case produced (plain data: it crosses process boundaries).

    ``error`` says why an ``error`` case could not run and ``error_type`` what raised
    (``InputError``, ``UnsupportedError``, or the exception class of a render that failed).
    ``departures`` are the comparison's named departures of the local model from the scene
    (``docs/design.md`` §6), ``vacuous`` the reason its comparison measured nothing (then the
    case fails).  ``frames`` holds the in-memory reference, noise-floor reference, local render
    and :class:`~localshade.measure.compare.Comparison` when the run keeps them for a report
    (``keep_frames``); it is never written to JSON.
    """

    name: str
    scene: str
    status: str
    rows: list[Row] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    error: str | None = None
    seconds: float = 0.0
    references: list[ReferenceUse] = field(default_factory=list)
    comparison: dict | None = None
    images: dict[str, str] = field(default_factory=dict)
    description: str = ""
    #: exactness-ladder rungs ``{name, change, metrics}`` when the case asks for them
    ladder: list | None = None
    error_type: str | None = None
    departures: list[str] = field(default_factory=list)
    vacuous: str | None = None
    #: the traceback of an exception other than InputError (a bug, or Mitsuba refusing the scene)
    traceback: str | None = None
    frames: dict = field(default_factory=dict, repr=False, compare=False)
    #: what produced the numbers: model, shading, specular, shadows, spp, seed, resolution, params,
    #: set overrides, reference integrator, layers, mask
    settings: dict = field(default_factory=dict)
    #: error by object (:func:`localshade.measure.objects.error_by_object`) when a report is written
    objects: dict | None = None

    @property
    def passed(self) -> bool:
        return self.status == PASS

    # ---- the record protocol of localshade.report.html.write_check_report ----------------------
    @property
    def local(self):
        """The local render: the in-memory Frame when kept, else its written EXR (or None)."""
        return self.frames.get("local") or self.images.get("local")

    @property
    def reference(self):
        """The reference: the in-memory Frame when kept, else the written copy or the cache entry."""
        return self.frames.get("reference") or self.images.get("reference") or \
            (self.references[0].path if self.references else None)

    @property
    def noise_floor(self):
        """The noise-floor reference: the in-memory Frame when kept, else the cache entry."""
        return self.frames.get("noise") or (self.references[1].path if len(self.references) > 1 else None)

    @property
    def compared(self):
        """The :class:`~localshade.measure.compare.Comparison` (masks, FLIP map) when kept."""
        return self.frames.get("comparison")

    @property
    def verdicts(self) -> list[dict]:
        """The limit rows as plain records (metric, layer, kind, op, limit, value, noise floor, status)."""
        out = []
        for r in self.rows:
            notes = [n for n in (r.note, "limit beyond the noise floor" if r.below_noise_floor else "") if n]
            out.append({"metric": r.label or r.metric, "layer": r.layer, "kind": r.kind,
                        "op": ">=" if r.higher_is_better else "<=", "limit": r.limit, "value": r.value,
                        "noise_floor": r.noise_floor, "status": r.verdict, "note": "; ".join(notes)})
        return out

    @property
    def info(self) -> dict:
        refs = ", ".join(f"{r.role} seed {r.seed}: {r.status}" for r in self.references)
        settings = {k: _setting_text(v) for k, v in self.settings.items()}
        return {"scene": self.scene, **settings, "seconds": f"{self.seconds:.2f}", "references": refs,
                **({"warnings": "; ".join(self.warnings)} if self.warnings else {}),
                **({"departures": "; ".join(self.departures)} if self.departures else {}),
                **({"vacuous": self.vacuous} if self.vacuous else {})}

    def to_dict(self) -> dict:
        return {
            "name": self.name, "description": self.description, "scene": self.scene,
            "status": self.status, "seconds": self.seconds, "error": self.error,
            "error_type": self.error_type, "failures": list(self.failures), "warnings": list(self.warnings),
            "departures": list(self.departures), "vacuous": self.vacuous, "traceback": self.traceback,
            "rows": [r.to_dict() for r in self.rows],
            "references": [dataclasses.asdict(r) for r in self.references],
            "images": dict(self.images), "comparison": self.comparison,
            "settings": dict(self.settings), "objects": self.objects,
        }


def _setting_text(v) -> str:
    """A setting as the report shows it: ``{}`` as "none", a mapping as ``k=v, …``."""
    if isinstance(v, dict):
        return ", ".join(f"{k}={x}" for k, x in v.items()) or "none"
    if isinstance(v, (list, tuple)):
        return ", ".join(map(str, v)) or "none"
    return str(v)


@dataclass
class CheckResult:
    """The result of :func:`run_check`: the cases in suite order plus cache statistics."""

    suite: str
    cases: list[CaseResult]
    cache: str
    seconds: float = 0.0
    jobs: int = 1
    updated: dict | None = None     # {"rendered": [...], "kept": [...]} with update_references
    versions: dict = field(default_factory=dict)

    @property
    def failed(self) -> list[CaseResult]:
        return [c for c in self.cases if c.status == FAIL]

    @property
    def errors(self) -> list[CaseResult]:
        return [c for c in self.cases if c.status == ERROR]

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.cases)

    @property
    def status(self) -> str:
        return ERROR if self.errors else FAIL if self.failed else PASS

    @property
    def exit_code(self) -> int:
        """0 all pass, 1 some case failed, 2 some case had bad input."""
        return {PASS: 0, FAIL: 1, ERROR: 2}[self.status]

    @property
    def cache_stats(self) -> dict:
        """How the references were obtained: ``hits``, ``rendered``, ``corrupt`` (discarded and
        rendered again) and ``uncached``."""
        refs = [r for c in self.cases for r in c.references]
        return {"hits": sum(r.status == "hit" for r in refs),
                "rendered": sum(r.status == "rendered" for r in refs),
                "uncached": sum(r.status == "uncached" for r in refs),
                "corrupt": sum(r.discarded is not None for r in refs)}

    def to_dict(self) -> dict:
        return {"suite": self.suite, "status": self.status, "exit_code": self.exit_code,
                "passed": self.passed, "seconds": self.seconds, "jobs": self.jobs,
                "cache": {"root": self.cache, **self.cache_stats},
                "updated": self.updated, "versions": self.versions,
                "counts": {"cases": len(self.cases), "passed": sum(c.passed for c in self.cases),
                           "failed": len(self.failed), "errors": len(self.errors)},
                "cases": [c.to_dict() for c in self.cases]}
