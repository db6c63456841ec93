"""CI suite files: parsing, defaults, error messages, -k selection; property tests on random suites."""
from __future__ import annotations

import math
import re
import string
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from localshade.limits import MAX_SEED, MAX_SPP

from localshade.ci import suite as S
from localshade.errors import InputError


# ---- a tiny TOML writer (what a person would type) ------------------------------------------

def _tstr(s: str) -> str:
    out = []
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _tval(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _tstr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_tval(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_tstr(k)} = {_tval(x)}" for k, x in v.items()) + "}"
    if hasattr(v, "isoformat"):
        return v.isoformat()
    raise TypeError(type(v))


def to_toml(doc: dict) -> str:
    """``defaults`` as a [defaults] table, ``case`` as [[case]] tables, anything else inline."""
    lines = [f"{_tstr(k)} = {_tval(v)}" for k, v in doc.items() if k not in ("defaults", "case")]
    if "defaults" in doc:
        lines.append("[defaults]")
        lines += [f"{_tstr(k)} = {_tval(v)}" for k, v in doc["defaults"].items()]
    for case in doc.get("case", []):
        lines.append("[[case]]")
        lines += [f"{_tstr(k)} = {_tval(v)}" for k, v in case.items()]
    return "\n".join(lines) + "\n"


# ---- fixtures --------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("suite")
    (d / "scene.xml").write_text("<scene version='3.0.0'/>")
    (d / "sub").mkdir()
    (d / "sub" / "other.xml").write_text("<scene version='3.0.0'/>")
    return d


def parse(root: Path, text: str) -> S.Suite:
    return S.parse_suite(text, root / "ci.toml")


def error_of(root: Path, text: str) -> str:
    with pytest.raises(InputError) as info:
        parse(root, text)
    msg = str(info.value)
    assert "\n" not in msg, msg
    assert msg.startswith(str(root / "ci.toml") + ": "), msg
    return msg


CASE = '[[case]]\nname = "a"\nscene = "scene.xml"\n'


# ---- valid suites ----------------------------------------------------------------------------

def test_minimal_case_gets_documented_defaults(root):
    (case,) = parse(root, CASE).cases
    assert case == S.Case(name="a", scene=root / "scene.xml", index=1)
    assert (case.model, case.shading, case.specular, case.shadows) == ("physical", "phong", None, None)
    assert (case.spp, case.seed, case.resolution, case.integrator) == (None, 0, None, "direct")
    assert (case.unsupported, case.layers, case.mask) == ("error", ("beauty",), ("coverage",))
    assert parse(root, CASE + "mask = []").cases[0].mask == ()          # every pixel
    assert not case.fail and not case.warn and case.overrides == {} and case.params == {}


def test_defaults_merge_into_every_case(root):
    text = """
[defaults]
model = "textbook"
spp = 16
resolution = "64x48"
set = { specular_cosine = false }
params = { res = 32 }
[defaults.fail]
relmse = 0.05
psnr = 30
[defaults.fail.pixels]
abs = 0.01
rel = 0.05
fraction = 0.01
[defaults.warn]
mae = 0.001

[[case]]
name = "inherits"
scene = "scene.xml"

[[case]]
name = "overrides"
scene = "sub/other.xml"
model = "physical"
spp = 4
resolution = [8, 6]
set = { two_sided = true }
[case.fail]
relmse = 0.2
psnr = false
pixels = { fraction = 0.5 }
"""
    a, b = parse(root, text).cases
    assert a.model == "textbook" and a.spp == 16 and a.resolution == (64, 48)
    assert a.fail == S.Thresholds((S.Limit("relmse", 0.05), S.Limit("psnr", 30.0)),
                                  S.PixelsLimit(0.01, 0.05, 0.01))
    assert a.warn == S.Thresholds((S.Limit("mae", 0.001),))
    assert a.overrides == {"specular_cosine": False} and a.params == {"res": 32}
    assert b.scene == root / "sub" / "other.xml" and b.index == 2
    assert b.model == "physical" and b.spp == 4 and b.resolution == (8, 6)
    # fail merges per key: relmse replaced, psnr removed, pixels merged per sub-key
    assert b.fail == S.Thresholds((S.Limit("relmse", 0.2),), S.PixelsLimit(0.01, 0.05, 0.5))
    assert b.warn == a.warn
    assert b.overrides == {"specular_cosine": False, "two_sided": True}
    assert b.metrics == ("mae", "relmse")


def test_docstring_example_parses(root):
    block = re.search(r"code-block:: toml\n\n(.*?)\n\S", S.__doc__, re.S).group(1)
    text = re.sub(r'scene = "[^"]*"', 'scene = "scene.xml"', block)
    a, b = parse(root, text).cases
    assert a.specular == "blinn" and a.overrides == {"specular_cosine": False,
                                                     "attenuation.light1": [1.0, 0.0, 0.1]}
    assert b.mask == ("coverage", "unsupported") and b.shadows is True
    assert b.fail.get("psnr") is None and b.fail.get("relmse").value == 0.2
    assert b.fail.pixels == a.fail.pixels == S.PixelsLimit(0.01, 0.05, 0.01)


def test_scene_paths(root, monkeypatch):
    monkeypatch.setenv("HOME", str(root))
    text = ('[[case]]\nname="abs"\nscene = ' + _tstr(str(root / "scene.xml")) +
            '\n[[case]]\nname="home"\nscene="~/sub/other.xml"')
    a, b = parse(root, text).cases
    assert a.scene == root / "scene.xml" and b.scene == root / "sub" / "other.xml"
    assert a.scene.is_absolute()


@pytest.mark.parametrize("value, expected", [('"64x48"', (64, 48)), ('" 7 X 5 "', (7, 5)),
                                             ("[1, 2]", (1, 2))])
def test_resolution_forms(root, value, expected):
    assert parse(root, CASE + f"resolution = {value}").cases[0].resolution == expected


def test_set_tables_flatten_to_dotted_keys(root):
    text = CASE + 'set.attenuation.key = [1, 0, 0.5]\nset."flaps.key" = [[0, 0, 1, 0]]\nset.two_sided = true'
    case = parse(root, text).cases[0]
    assert case.overrides == {"attenuation.key": [1, 0, 0.5], "flaps.key": [[0, 0, 1, 0]],
                              "two_sided": True}


def test_unsupported_mask_implies_mask(root):
    case = parse(root, CASE + 'unsupported = "mask"\nmask = ["coverage"]').cases[0]
    assert case.mask == ("coverage", "unsupported")


def test_load_suite_reads_a_file(root):
    (root / "ci.toml").write_text(CASE)
    suite = S.load_suite(root / "ci.toml")
    assert suite.path == root / "ci.toml" and suite.names == ("a",) and len(suite) == 1


# ---- limits ----------------------------------------------------------------------------------

def test_limit_directions():
    mae = S.Limit("mae", 0.1)
    assert not mae.violated(0.1) and not mae.violated(0.05) and mae.violated(0.1000001)
    psnr = S.Limit("psnr", 30.0)  # a minimum
    assert psnr.higher_is_better and not psnr.violated(30.0) and not psnr.violated(45.0)
    assert psnr.violated(29.9)
    assert mae.violated(float("nan")) and psnr.violated(float("nan"))
    assert str(psnr) == "psnr >= 30" and str(mae) == "mae <= 0.1"
    px = S.PixelsLimit(0.01, 0.05, 0.02)
    assert not px.violated(0.02) and px.violated(0.021) and px.violated(float("nan"))


def test_metric_names_agree_with_metrics_module():
    metrics = pytest.importorskip("localshade.measure.metrics")
    assert set(S.METRICS) <= set(metrics.METRICS)
    for name in S.METRICS:
        assert (metrics.spec(name).better == "higher") == (name in S.HIGHER_IS_BETTER), name


# ---- errors: one line naming file, case and key ----------------------------------------------

@pytest.mark.parametrize("text, parts", [
    # unknown keys, with suggestions
    (CASE + "shadow = true", ["case 'a' (#1)", "key 'shadow'", "unknown key", "did you mean 'shadows'"]),
    ('[[case]]\nnam = "a"', ["case #1", "key 'nam'", "did you mean 'name'"]),
    (CASE + "zzzz = 1", ["key 'zzzz'", "unknown key", "valid keys: name"]),
    ("[default]\nspp = 1\n" + CASE, ["unknown top-level key 'default'", "did you mean 'defaults'"]),
    ("spp = 1\n" + CASE, ["unknown top-level key 'spp'", "inside [[case]] or [defaults]"]),
    (CASE + "[case.fail]\nrmse_ = 1", ["case 'a' (#1)", "key 'fail.rmse_'", "unknown metric",
                                       "did you mean 'rmse'"]),
    (CASE + "[case.warn.pixels]\nfrac = 1", ["key 'warn.pixels.frac'", "did you mean 'fraction'"]),
    # wrong types
    (CASE + 'spp = "16"', ["key 'spp'", "integer in 1 … 1048576", "'16'"]),
    (CASE + "spp = 1.5", ["key 'spp'", "1.5"]),
    (CASE + "spp = true", ["key 'spp'", "True"]),
    (CASE + "seed = -1", ["key 'seed'", "0 … 2147483647", "-1"]),
    (CASE + "seed = 4294967296", ["key 'seed'", "0 … 2147483647"]),
    (CASE + "spp = 4294967295", ["key 'spp'", "1 … 1048576"]),
    (CASE + "set = {attenuation = [true, false, false]}", ["key 'set.attenuation'", "no booleans inside"]),
    (CASE + "set = {specular_cosine = 3}", ["key 'set.specular_cosine'", "true/false"]),
    (CASE + "[case.fail]\nrelmse = inf", ["key 'fail.relmse'", "finite"]),
    (CASE + "[case.fail]\nrelmse = -1", ["key 'fail.relmse'", ">= 0"]),
    (CASE + "[case.fail]\nrelmse = nan", ["key 'fail.relmse'", "nan"]),
    (CASE + 'shadows = "yes"', ["key 'shadows'", "boolean", "'yes'"]),
    (CASE + "resolution = [64]", ["key 'resolution'", "two integers"]),
    (CASE + 'resolution = "64"', ["key 'resolution'", "WIDTHxHEIGHT"]),
    (CASE + 'resolution = "0x4"', ["key 'resolution'", "must be >= 1"]),
    (CASE + 'resolution = "100000x4"', ["case 'a' (#1): key 'resolution'", "65536"]),
    (CASE + "layers = 'beauty'", ["key 'layers'", "array of layer names"]),
    (CASE + "layers = []", ["key 'layers'", "at least one"]),
    (CASE + 'layers = ["beauty", "beauty"]', ["key 'layers'", "listed twice"]),
    (CASE + "set = 3", ["key 'set'", "must be a table"]),
    (CASE + "set = { a = 1979-05-27 }", ["key 'set.a'", "date"]),
    (CASE + "set = { a = [{b = 1}] }", ["key 'set.a'", "array"]),
    (CASE + "set = { shadows = true }", ["key 'set.shadows'", "use the case key 'shadows'"]),
    (CASE + "set." + "a." * 5000 + "b = 1", ["key 'set.a.a.a", "nested more than 8 deep"]),
    (CASE + "set.x = " + "[" * 50 + "]" * 50, ["key 'set.x'", "nested at most 8 deep"]),
    (CASE + "params = { 'a-b' = 1 }", ["key 'params.a-b'", "letters, digits"]),
    (CASE + "fail = { mae = '0.1' }", ["key 'fail.mae'", "number"]),
    (CASE + "fail = { mae = true }", ["key 'fail.mae'", "false to remove"]),
    (CASE + "fail = { pixels = 0.1 }", ["key 'fail.pixels'", "abs = .., rel = .., fraction"]),
    (CASE + 'name = "b"', ["malformed TOML at line 4"]),
    # bad enum values list the valid ones
    (CASE + 'model = "pbr"', ["key 'model'", "'pbr' is not one of 'textbook', 'physical'"]),
    (CASE + 'shading = "Phong"', ["key 'shading'", "'unlit', 'flat', 'gouraud', 'phong'",
                                  "did you mean 'phong'"]),
    (CASE + 'specular = "blin"', ["key 'specular'", "did you mean 'blinn'"]),
    (CASE + 'integrator = "volpath"', ["key 'integrator'", "'direct', 'path'"]),
    (CASE + 'unsupported = "skip"', ["key 'unsupported'", "'error', 'mask'"]),
    (CASE + 'mask = ["background"]', ["key 'mask'", "'coverage', 'unsupported'"]),
    (CASE + 'layers = ["beuty"]', ["key 'layers'", "did you mean 'beauty'"]),
    (CASE + 'layers = ["diffuse"]', ["key 'layers'", "'diffuse'"]),   # the reference has no such layer
    # limits
    (CASE + "fail = { mae = nan }", ["case 'a' (#1)", "key 'fail.mae'", "nan"]),
    (CASE + "warn = { psnr = -3 }", ["key 'warn.psnr'", ">= 0", "-3"]),
    (CASE + "fail = { rmse = inf }", ["key 'fail.rmse'", "finite"]),
    (CASE + "fail = { pixels = { fraction = 1.5 } }", ["key 'fail.pixels.fraction'", "between 0 and 1"]),
    (CASE + "fail = { pixels = { abs = 0.1 } }", ["key 'fail.pixels'", "needs 'fraction'"]),
    ("[defaults.fail]\nmae = -1\n" + CASE, ["[defaults]: key 'fail.mae'", ">= 0"]),
    # missing/duplicate
    ('[[case]]\nscene = "scene.xml"', ["case #1", "key 'name'", "missing"]),
    ('[[case]]\nname = "  "\nscene = "scene.xml"', ["case #1", "key 'name'", "empty"]),
    ('[[case]]\nname = "a"', ["case 'a' (#1)", "key 'scene'", "missing"]),
    ('[[case]]\nname = "a"\nscene = "nope.xml"', ["case 'a' (#1)", "key 'scene'", "nope.xml", "not found"]),
    ('[[case]]\nname = "a"\nscene = "sub"', ["key 'scene'", "not a file"]),
    ('[[case]]\nname = "a"\nscene = "' + "x" * 5000 + '"', ["key 'scene'", "cannot use"]),
    (CASE + CASE, ["case 'a' (#2)", "key 'name'", "duplicate name 'a' (also case #1)"]),
    (CASE.replace('"a"', '"x y"') + CASE.replace('"a"', '"x/y"'),
     ["case 'x/y' (#2)", "key 'name'", "image folder 'x_y' is also that of case 'x y' (#1)", "rename one"]),
    ('[defaults]\nname = "x"\n' + CASE, ["[defaults]: key 'name'", "cannot have a default"]),
    ("[defaults]\nshading = 1\n" + CASE, ["[defaults]: key 'shading'", "integer"]),
    # structure
    ("", ["no cases"]),
    ('[case]\nname = "a"', ["write [[case]], not [case]"]),
    ("case = 3", ["'case' must be a non-empty array"]),
    ("case = [1]", ["case #1", "must be a table"]),
    ("defaults = 1\n" + CASE, ["'defaults' must be a table"]),
])
def test_errors_name_file_case_and_key(root, text, parts):
    msg = error_of(root, text)
    for part in parts:
        assert part in msg, f"{part!r} not in {msg!r}"


def test_malformed_toml_reports_line_and_column(root):
    msg = error_of(root, '[[case]]\nname = "a"\nspp = = 3\n')
    assert "malformed TOML at line 3, column 7" in msg


def test_case_from_defaults_scene_not_found(root):
    msg = error_of(root, '[defaults]\nscene = "gone.xml"\n[[case]]\nname = "a"')
    assert "case 'a' (#1): key 'scene'" in msg and "gone.xml" in msg


@pytest.mark.parametrize("setup, problem", [
    (lambda p: None, "no such suite file"),
    (lambda p: p.mkdir(), "is a folder"),
    (lambda p: p.write_bytes(b'name = "\xff"'), "not UTF-8"),
])
def test_load_suite_file_errors(tmp_path, setup, problem):
    p = tmp_path / "ci.toml"
    setup(p)
    with pytest.raises(InputError, match=problem) as info:
        S.load_suite(p)
    assert str(info.value).startswith(str(p))


# ---- -k selection ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def four(root):
    text = "".join(f'[[case]]\nname = "{n}"\nscene = "scene.xml"\n'
                   for n in ("cbox-flat", "cbox-phong", "spot-Phong", "teapot"))
    return parse(root, text)


@pytest.mark.parametrize("pattern, names", [
    ("cbox", ("cbox-flat", "cbox-phong")),
    ("phong", ("cbox-phong", "spot-Phong")),           # case-insensitive substring
    ("*-phong", ("cbox-phong", "spot-Phong")),        # glob over the whole name
    ("cbox-?lat", ("cbox-flat",)),
    ("t*t", ("teapot",)),
    (["teapot", "flat"], ("cbox-flat", "teapot")),    # union, file order
    (None, ("cbox-flat", "cbox-phong", "spot-Phong", "teapot")),
    ([], ("cbox-flat", "cbox-phong", "spot-Phong", "teapot")),
])
def test_select(four, pattern, names):
    assert S.select(four, pattern).names == names


def test_select_no_match(four):
    with pytest.raises(InputError) as info:
        S.select(four, "sp*t")
    msg = str(info.value)
    assert msg.startswith("-k: pattern 'sp*t' matches no case in ci.toml") and "teapot" in msg
    with pytest.raises(InputError, match="'zzz'"):
        S.select(four, ["cbox", "zzz"])


# ---- property tests --------------------------------------------------------------------------

_names = st.text(st.characters(blacklist_categories=("Cc", "Cs")), min_size=1, max_size=12) \
    .filter(lambda s: s.strip())
_ident = st.text(string.ascii_letters + "_", min_size=1, max_size=6).filter(
    lambda s: s not in ("model", "preset", "shading", "specular", "shadows"))
_scalar = st.one_of(st.booleans(), st.integers(-2**63, 2**63 - 1),
                    st.floats(allow_nan=False), st.text(max_size=8))
_limit = st.floats(0, 1e6)
_pixels = st.fixed_dictionaries({}, optional={"abs": _limit, "rel": _limit,
                                              "fraction": st.floats(0, 1)})
_limits = st.dictionaries(st.sampled_from(S.METRICS), st.one_of(_limit, st.just(False)), max_size=4) \
    | st.tuples(st.dictionaries(st.sampled_from(S.METRICS), _limit, max_size=2),
                st.one_of(_pixels, st.just(False))).map(lambda t: {**t[0], "pixels": t[1]})
_resolution = st.tuples(st.integers(1, 65536), st.integers(1, 65536))
#: valid local-model overrides (the suite checks ``set`` against localshade.local.config)
_sets = st.fixed_dictionaries({}, optional={"specular_cosine": st.booleans(), "attenuation_clamp": st.booleans(),
                                            "ambient_intensity": st.floats(0, 10)})


def _case_fields(with_scene: bool):
    return {
        "description": st.text(st.characters(blacklist_categories=("Cc", "Cs")), max_size=10),
        "model": st.sampled_from(S.MODELS),
        "shading": st.sampled_from(S.SHADINGS),
        "specular": st.sampled_from(S.SPECULARS),
        "shadows": st.booleans(),
        "spp": st.integers(1, MAX_SPP),
        "seed": st.integers(0, MAX_SEED),
        "resolution": _resolution.flatmap(lambda wh: st.sampled_from(
            [f"{wh[0]}x{wh[1]}", list(wh)])),
        "integrator": st.sampled_from(S.INTEGRATORS),
        "unsupported": st.sampled_from(S.UNSUPPORTED),
        "set": _sets,
        "params": st.dictionaries(_ident, _scalar, max_size=3),
        "layers": st.lists(st.sampled_from(S.LAYERS + ("light_key", "light_2")), min_size=1,
                           max_size=4, unique=True),
        "mask": st.lists(st.sampled_from(S.MASKS), unique=True),
        "fail": _limits,
        "warn": _limits,
        **({"scene": st.sampled_from(["scene.xml", "sub/other.xml", "ABS"])} if with_scene else {}),
    }


@st.composite
def suites(draw):
    defaults = draw(st.fixed_dictionaries({}, optional=_case_fields(True)))
    names = draw(st.lists(_names, min_size=1, max_size=4, unique_by=lambda n: S.folder_name(n).lower()))
    cases = []
    for name in names:
        optional = _case_fields(with_scene="scene" in defaults)
        required = {"name": st.just(name)}
        if "scene" not in defaults:
            required["scene"] = _case_fields(True)["scene"]
        cases.append(draw(st.fixed_dictionaries(required, optional=optional)))
    doc = {"case": cases}
    if defaults or draw(st.booleans()):
        doc["defaults"] = defaults
    return doc


def _expected(doc: dict, root: Path) -> list[S.Case] | str:
    """The oracle: what parse_suite must return for ``doc`` (or the error it must raise)."""
    defaults = doc.get("defaults", {})
    out = []
    for i, raw in enumerate(doc["case"], start=1):
        v = dict(defaults)
        for k, x in raw.items():
            if k in ("fail", "warn") and k in v:
                merged = dict(v[k])
                for m, lim in x.items():
                    if m == "pixels" and isinstance(lim, dict) and isinstance(merged.get(m), dict):
                        merged[m] = {**merged[m], **lim}
                    else:
                        merged[m] = lim
                v[k] = merged
            elif k in ("set", "params") and k in v:
                v[k] = {**v[k], **x}
            else:
                v[k] = x

        def thresholds(t):
            t = t or {}
            px = t.get("pixels")
            if isinstance(px, dict) and "fraction" not in px:
                raise ValueError("fraction")
            return S.Thresholds(
                tuple(S.Limit(m, float(t[m])) for m in S.METRICS
                      if m in t and t[m] is not False),
                S.PixelsLimit(float(px.get("abs", 0)), float(px.get("rel", 0)), float(px["fraction"]))
                if isinstance(px, dict) else None)

        try:
            fail, warn = thresholds(v.get("fail")), thresholds(v.get("warn"))
        except ValueError:
            return "fraction"
        res = v.get("resolution")
        if isinstance(res, str):
            res = tuple(int(n) for n in res.split("x"))
        mask = tuple(v.get("mask", ("coverage",)))
        if v.get("unsupported") == "mask" and "unsupported" not in mask:
            mask += ("unsupported",)
        scene = v["scene"]
        out.append(S.Case(
            name=v["name"], scene=root / "scene.xml" if scene == "ABS" else root / scene, index=i,
            description=v.get("description", ""), model=v.get("model", "physical"),
            shading=v.get("shading", "phong"), specular=v.get("specular"),
            shadows=v.get("shadows"), spp=v.get("spp"), seed=v.get("seed", 0),
            resolution=None if res is None else tuple(res), integrator=v.get("integrator", "direct"),
            unsupported=v.get("unsupported", "error"), params=v.get("params", {}),
            overrides=v.get("set", {}), layers=tuple(v.get("layers", ("beauty",))), mask=mask,
            fail=fail, warn=warn))
    return out


def _absolutise(doc: dict, root: Path) -> dict:
    for table in [doc.get("defaults", {})] + doc["case"]:
        if table.get("scene") == "ABS":
            table["scene"] = str(root / "scene.xml")
    return doc


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(doc=suites())
def test_random_valid_suites_round_trip(root, doc):
    expected = _expected(doc, root)
    text = to_toml(_absolutise(doc, root))
    if expected == "fraction":
        with pytest.raises(InputError, match="needs 'fraction'"):
            parse(root, text)
        return
    assert list(parse(root, text).cases) == expected


_toml_scalar = st.one_of(st.booleans(), st.integers(-2**63, 2**63 - 1), st.floats(),
                         st.text(max_size=10), st.datetimes(), st.dates())
_key = st.one_of(st.sampled_from(S.CASE_KEYS + ("pixels", "abs", "fraction") + S.METRICS),
                 st.text(max_size=6))
_toml_value = st.recursive(
    _toml_scalar,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(_key, inner, max_size=4),
    max_leaves=12)
_garbage_case = st.dictionaries(_key, _toml_value, max_size=6) | _toml_value


@settings(max_examples=200, deadline=None)
@given(doc=st.dictionaries(st.sampled_from(["defaults", "case"]) | st.text(max_size=5),
                           st.one_of(_toml_value, st.lists(_garbage_case, max_size=3)), max_size=3))
def test_random_structures_raise_only_input_error(root, doc):
    text = "\n".join(f"{_tstr(k)} = {_tval(v)}" for k, v in doc.items())
    try:
        parse(root, text)
    except InputError as exc:
        assert "\n" not in str(exc)


@settings(max_examples=200, deadline=None)
@given(text=st.text(max_size=200) | st.sampled_from([CASE]).flatmap(
    lambda c: st.text(max_size=40).map(lambda t: c + t)))
def test_random_text_raises_only_input_error(root, text):
    try:
        parse(root, text)
    except InputError as exc:
        assert "\n" not in str(exc)



def test_ladder_key(root):
    s = parse(root, CASE + "ladder = true\n" + '[[case]]\nname = "b"\nscene = "scene.xml"\n')
    assert [c.ladder for c in s.cases] == [True, False]
    assert "ladder" in error_of(root, CASE + 'ladder = "yes"\n')
