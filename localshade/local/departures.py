"""Departure records: how the local model reproduces each object of a scene.

Every object of a scene (shape, instance, BSDF and each of its texture slots, emitter, sensor,
film) is classified once, while the local scene description is built
(:mod:`localshade.local.scene_import`):

* **exact** — the local model reproduces it (e.g. ``diffuse`` with a constant reflectance);
* **approximate** — a named *departure*: what departs and why (``spot 'proj': projection
  texture ignored``);
* **unsupported** — refused (:class:`~localshade.errors.UnsupportedError`), or masked out of
  the metrics on request (``--unsupported mask``).

The records travel with the render (EXR provenance ``departures``) into ``info``,
stderr (``departure: …`` lines), the JSON outputs, the ladder and the report.

Nothing is silent (pbrt's rule: a parameter nothing used is an error).  Importers read a plugin's
traversed parameters through :class:`Params`, which records every key read; whatever is left
unread is a departure (``bsdf 'm': parameter 'foo' not used by the local model``), so a parameter
or plugin that Mitsuba adds later is caught too::

    params = Params(bsdf)                      # mi.traverse(bsdf), reads recorded
    kd = params.get("reflectance.value")       # consumed
    params.consume("reflectance")              # a whole texture slot, evaluated per hit
    params.record_unused(departures, "bsdf 'm' (shape 'ball')")

Parameters that change how Mitsuba *samples* but not the expected image (``sampling_weight``,
``silhouette_sampling_weight``, ``*_sampling_rate``) count as consumed (:data:`SAMPLING_ONLY`).
"""
from __future__ import annotations

import fnmatch
import json
from dataclasses import asdict, dataclass, field
from typing import Any, Iterable, Literal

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

    def _add(self, entry: Classification) -> None:
        """Append ``entry``: once (a BSDF shared by several shapes classifies its slots once), and
        an object is *exact* only while nothing about it departs — a departure replaces the
        object's exact record, and an exact record after a departure is dropped."""
        if entry in self.entries:
            return
        same = [e for e in self.entries if e.object == entry.object]
        if entry.status == "exact":
            if any(e.status != "exact" for e in same):
                return
        else:
            self.entries = [e for e in self.entries if not (e.object == entry.object and e.status == "exact")]
        self.entries.append(entry)

    def exact(self, obj: str, detail: str = "exact") -> None:
        self._add(Classification(obj, "exact", detail))

    def approximate(self, obj: str, detail: str, why: str = "") -> None:
        self._add(Classification(obj, "approximate", detail, why))

    def unsupported(self, obj: str, detail: str, why: str = "") -> None:
        self._add(Classification(obj, "unsupported", detail, why))

    def about(self, obj: str) -> list[Classification]:
        """The entries of ``obj`` and of its parts (``bsdf 'm'`` also gives ``bsdf 'm'.reflectance``)."""
        return [e for e in self.entries if e.object == obj or e.object.startswith(obj + ".")
                or e.object.startswith(obj + " ")]

    def has(self, obj: str) -> bool:
        return bool(self.about(obj))

    def status(self, obj: str) -> Status | None:
        """The worst status among ``obj``'s entries (unsupported > approximate > exact), or None."""
        found = {e.status for e in self.about(obj)}
        for s in ("unsupported", "approximate", "exact"):
            if s in found:
                return s  # type: ignore[return-value]
        return None

    @property
    def exact_overall(self) -> bool:
        """True when nothing departs."""
        return not self.departures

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


def lines_of(records: Iterable[dict]) -> list[str]:
    """``departure: …`` lines of serialised records (``to_json`` dicts), non-exact ones only."""
    return [Classification(**r).line() for r in records if r.get("status") != "exact"]


def records_from_attribute(text: str | None) -> list[dict]:
    """The records stored in a frame's ``departures`` attribute ('' or None: none)."""
    if not text:
        return []
    try:
        data = json.loads(text)
    except (TypeError, ValueError):
        return [asdict(Classification("provenance", "approximate", "unreadable departure record",
                                      "the EXR's 'departures' attribute is not JSON"))]
    return [d for d in data if isinstance(d, dict)]


#: the warning a path-traced reference carries into its EXR and every comparison against it
PATH_WARNING = "reference integrator 'path' includes indirect light no local model produces: never exact"


# ---- consumed-key bookkeeping -----------------------------------------------------------------

#: Traversed keys that change how Mitsuba samples, not the expected image (glob patterns).
SAMPLING_ONLY: tuple[str, ...] = ("sampling_weight", "silhouette_sampling_weight", "*_sampling_rate",
                                  "*.sampling_weight", "*.silhouette_sampling_weight")


def traversed(obj) -> dict:
    """``mi.traverse(obj)`` as a plain dict; a value Mitsuba cannot hand to Python (some plugins
    expose parameters whose read fails) is kept as ``None``, so its key still counts."""
    import mitsuba as mi
    params = mi.traverse(obj)
    out = {}
    for key in params.keys():
        try:
            out[key] = params[key]
        except Exception:
            out[key] = None
    return out


class Params:
    """A plugin's traversed parameters (``mi.traverse``) that remember which keys were read.

    Parameters
    ----------
    obj : Mitsuba object, optional
        Traversed with ``mi.traverse``; or give ``values`` (a mapping) directly.
    prefix : str
        Read keys relative to this prefix (``"brdf_0."`` for a ``twosided``'s nested BRDF); only
        keys under it are checked by :meth:`unused`.
    exclude : iterable of str
        Leading names of nested objects owned by someone else (a shape's ``bsdf``, ``emitter``):
        never reported.

    Reading (:meth:`get`, ``[]``) consumes a key; :meth:`consume` consumes a name and everything
    below it (a texture slot evaluated per hit); :meth:`unused` lists the leading names of the keys
    nobody consumed, and :meth:`record_unused` turns each into a departure.  ``in`` and
    :meth:`keys_under` do not consume.
    """

    def __init__(self, obj: Any = None, *, values: dict | None = None, prefix: str = "",
                 exclude: Iterable[str] = ()):
        if values is None:
            values = traversed(obj) if obj is not None else {}
        self.values = dict(values)
        self.prefix = prefix
        self.exclude = tuple(exclude)
        self.read: set[str] = set()

    def _full(self, key: str) -> str:
        return self.prefix + key

    def __contains__(self, key: str) -> bool:
        return self._full(key) in self.values

    def __getitem__(self, key: str):
        full = self._full(key)
        self.read.add(full)
        return self.values[full]

    def get(self, key: str, default=None):
        full = self._full(key)
        self.read.add(full)
        return self.values.get(full, default)

    def keys_under(self, name: str) -> list[str]:
        """Keys (relative to the prefix) equal to ``name`` or below it."""
        full = self._full(name)
        return [k[len(self.prefix):] for k in self.values if k == full or k.startswith(full + ".")]

    def is_texture(self, name: str) -> bool:
        """True when slot ``name`` holds a texture other than a constant (``name.value`` alone)."""
        keys = self.keys_under(name)
        return bool(keys) and keys not in ([name + ".value"], [name])

    def consume(self, *names: str) -> None:
        """Mark ``names`` and every key below them as consumed."""
        for name in names:
            for k in self.keys_under(name):
                self.read.add(self._full(k))

    def _leading(self, key: str) -> str:
        rel = key[len(self.prefix):]
        head = rel.split(".")[0]
        return head

    def unused(self) -> list[str]:
        """Leading names (relative to the prefix) of keys nobody consumed, sorted."""
        out = set()
        for k in self.values:
            if not k.startswith(self.prefix) or k in self.read:
                continue
            rel = k[len(self.prefix):]
            if any(rel == e or rel.startswith(e + ".") for e in self.exclude):
                continue
            if any(fnmatch.fnmatchcase(rel, pat) for pat in SAMPLING_ONLY):
                continue
            out.add(self._leading(k))
        return sorted(out)

    def record_unused(self, departures: "Departures", obj: str, *,
                      why: str = "the local model does not read it: its effect is not reproduced") -> list[str]:
        """Record ``<obj>: parameter 'name' not used by the local model`` for each unused name."""
        names = self.unused()
        for name in names:
            departures.approximate(obj, f"parameter '{name}' not used by the local model", why)
        return names
