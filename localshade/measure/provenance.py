"""What a comparison carries besides its numbers: the test render's departure records, the
reference's warnings (a path-traced reference), provenance mismatches between the two files, and
the count of lit pixels that tells a vacuous comparison (``docs/design.md`` §6)."""
from __future__ import annotations

import json

import numpy as np

from localshade.io.frame import RGB, Frame
from localshade.local.departures import PATH_WARNING, records_from_attribute


def departure_records(test: Frame) -> list[dict]:
    """The departure records a local render stored in its ``departures`` attribute (non-exact and
    exact alike); [] for a frame without one (a reference, an older file)."""
    return records_from_attribute(test.attributes.get("departures"))


def reference_warnings(reference: Frame) -> list[str]:
    """The reference's own warnings (``warnings`` attribute, a JSON list), and a path-traced
    reference recognised from its ``integrator``/``renderer`` attributes even without them."""
    out: list[str] = []
    raw = reference.attributes.get("warnings")
    if raw:
        try:
            out = [str(w) for w in json.loads(raw)]
        except (TypeError, ValueError):
            out = [str(raw)]
    integ = reference.attributes.get("integrator") or str(reference.attributes.get("renderer", "")).removeprefix("mitsuba:")
    if integ == "path" and not any("'path'" in w for w in out):
        out.append(PATH_WARNING)
    return out


#: provenance attributes two renders of one comparison must share
PROVENANCE_KEYS = (("scene_sha256", "scene hash"), ("spp", "spp"), ("seed", "seed"), ("resolution", "resolution"))


def provenance_mismatches(reference: Frame, test: Frame) -> list[str]:
    """One line per provenance attribute both frames carry but with different values (scene hash,
    spp, seed, resolution): the two files are not renders of the same thing."""
    diffs = []
    for key, name in PROVENANCE_KEYS:
        a, b = reference.attributes.get(key), test.attributes.get(key)
        if a is None or b is None or str(a) == str(b):
            continue
        sa, sb = (str(a)[:12], str(b)[:12]) if key == "scene_sha256" else (str(a), str(b))
        diffs.append(f"{name} {sa} (reference) != {sb} (test)")
    if not diffs:
        return []
    return ["provenance differs: " + "; ".join(diffs) + ": the two files may not be renders of the same scene and settings"]


def lit_pixels(reference: Frame, test: Frame, included) -> int:
    """Compared pixels where the reference or the test beauty is non-zero in some channel."""
    lit = np.zeros(included.shape, bool)
    for fr in (reference, test):
        for c in RGB:
            lit |= fr.channels[c] != 0
    return int((lit & included).sum())
