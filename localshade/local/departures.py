"""Departure records: how the local model reproduces each object of a scene.

Every object of a scene (shape, instance, BSDF and each of its texture slots, emitter, sensor,
film) is classified once, while the local scene description is built
(:mod:`localshade.local.scene_import`):

* **exact** — the local model reproduces it (e.g. ``diffuse`` with a constant reflectance);
* **approximate** — a named *departure*: what departs and why (``spot 'proj': projection
  texture ignored``);
* **unsupported** — refused (:class:`~localshade.errors.UnsupportedError`), or masked out of
  the metrics on request (``--unsupported mask``).

The records travel with the render (EXR provenance ``localshade:departures``) into ``info``,
stderr (``departure: …`` lines), the JSON outputs, the ladder and the report.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Literal

Status = Literal["exact", "approximate", "unsupported"]
STATUSES: tuple[Status, ...] = ("exact", "approximate", "unsupported")


@dataclass(frozen=True)
class Classification:
    """One object's classification: ``object`` names it (``emitter 'lamp'``, ``bsdf 'red' (shape
    'ball')``, ``film``), ``detail`` says how it maps (exact) or what departs (otherwise), ``why``
    gives the reason."""

    object: str
    status: Status
    detail: str
    why: str = ""

    def line(self) -> str:
        """The one-line form printed on stderr: ``departure: <object>: <detail> (<why>)``."""
        tail = f" ({self.why})" if self.why else ""
        return f"departure: {self.object}: {self.detail}{tail}"


@dataclass
class Departures:
    """The classifications of one scene under one local model, in import order."""

    entries: list[Classification] = field(default_factory=list)

    def exact(self, obj: str, detail: str = "exact") -> None:
        self.entries.append(Classification(obj, "exact", detail))

    def approximate(self, obj: str, detail: str, why: str = "") -> None:
        self.entries.append(Classification(obj, "approximate", detail, why))

    def unsupported(self, obj: str, detail: str, why: str = "") -> None:
        self.entries.append(Classification(obj, "unsupported", detail, why))

    @property
    def departures(self) -> list[Classification]:
        """Everything that is not exact."""
        return [e for e in self.entries if e.status != "exact"]

    def lines(self) -> list[str]:
        return [e.line() for e in self.departures]

    def to_json(self) -> str:
        return json.dumps([asdict(e) for e in self.entries], sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> "Departures":
        return cls([Classification(**d) for d in json.loads(text)])
