"""Property-based tests of the study parser: valid grids expand to their product, anything else
is an InputError naming the study file."""
from __future__ import annotations

import math
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from localshade.errors import InputError
from localshade.study.grid import expand, parse_study

DATA = Path(__file__).resolve().parent / "data" / "study"
STUDY_FILE = DATA / "generated.toml"   # never written: it only anchors the relative scene path

AXES = {
    "model": st.sampled_from(["textbook", "physical"]),
    "shading": st.sampled_from(["phong", "gouraud", "flat", "unlit"]),
    "set.specular": st.sampled_from(["phong", "blinn", "none"]),
    "set.warn_exponent": st.floats(min_value=0.0, max_value=64.0, allow_nan=False),
    "set.shadows": st.booleans(),
    "param.alpha": st.sampled_from([0.05, 0.1, 0.2, 0.3, 0.5]),
}


@st.composite
def valid_studies(draw):
    keys = draw(st.lists(st.sampled_from(sorted(AXES)), min_size=1, max_size=3, unique=True))
    grid = {k: draw(st.lists(AXES[k], min_size=1, max_size=3, unique=True)) for k in keys}
    doc = {"study": {"name": draw(st.text("abcdefghij_-", min_size=1, max_size=12)),
                     "scenes": ["tiny_sphere.xml"], "spp": draw(st.integers(1, 8)),
                     "resolution": [draw(st.integers(1, 64)), draw(st.integers(1, 64))]},
           "grid": grid}
    if "shading" in grid and any(s in ("flat", "gouraud") for s in grid["shading"]):
        doc["set"] = {"tessellate": 8}   # the tiny scene's sphere is analytic
    return doc


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(valid_studies())
def test_valid_grids_expand_to_their_product(doc):
    study = parse_study(doc, STUDY_FILE)
    cells = expand(study)
    assert len(cells) == math.prod(len(v) for v in doc["grid"].values())
    assert {a.key for a in study.axes} == set(doc["grid"])


toml_scalars = st.one_of(st.none(), st.booleans(), st.integers(-5, 1 << 40), st.floats(allow_nan=True),
                         st.text(max_size=8))
toml_values = st.recursive(toml_scalars, lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                                 st.dictionaries(st.text(max_size=8), inner, max_size=3)),
                           max_leaves=10)


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.sampled_from(["study", "grid", "set", "params", "scenes", "metrics", "junk"]),
                       toml_values, max_size=4))
def test_random_documents_raise_only_input_error(doc):
    try:
        study = parse_study(doc, STUDY_FILE)
        expand(study)
    except InputError as e:
        assert "generated.toml" in str(e) and "\n" not in str(e)


@settings(max_examples=100, deadline=None)
@given(key=st.sampled_from(["spp", "seed", "resolution", "reference", "name", "scenes", "ladder", "metrics"]),
       value=toml_values)
def test_random_values_for_study_keys(key, value):
    doc = {"study": {"name": "s", "scenes": ["tiny_sphere.xml"], key: value}, "grid": {"model": ["textbook"]}}
    try:
        parse_study(doc, STUDY_FILE)
    except InputError as e:
        assert "generated.toml" in str(e) and key in str(e)
