"""``localshade check``: verdicts and exit codes, the table, JUnit/JSON, the reference cache and
baselines, faults (corrupt entries, interrupted updates, concurrent processes), the pytest plugin.

The suite ``tests/data/check/suite_pass_fail.toml`` has one case that passes (the physical model
with shadows equals Mitsuba direct on a diffuse, point-lit scene) with a violated *warn* limit, and
one that fails (the textbook model under a spot light and a sun).  Renders are 32x32 and 48x32 at
4 spp; each run takes about a second.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from localshade.ci import check as C
from localshade.ci.json_out import to_json
from localshade.ci.junit import to_junit
from localshade.reference import service
from localshade.reference.cache import ReferenceCache
from localshade.cli import main
from localshade.errors import InputError

pytest_plugins = ["pytester"]

DATA = Path(__file__).parent / "data" / "check"
SCENES = ("diffuse_point.xml", "spot_sun.xml")
LOCALSHADE = Path(sys.executable).parent / "localshade"


@pytest.fixture
def suite(tmp_path) -> Path:
    """The pass+fail suite and its scenes, copied (scene paths are relative to the suite)."""
    d = tmp_path / "suite"
    d.mkdir()
    for name in SCENES:
        shutil.copy(DATA / name, d / name)
    shutil.copy(DATA / "suite_pass_fail.toml", d / "suite.toml")
    return d / "suite.toml"


@pytest.fixture
def cache(tmp_path) -> Path:
    return tmp_path / "cache"


@pytest.fixture
def renders(monkeypatch) -> list:
    """Counts reference renders (each call of the reference service's render) in this process,
    as (scene file, seed)."""
    calls: list = []
    real = service.render

    def counting(request, loaded=None):
        calls.append((request.scene.name, request.seed))
        return real(request, loaded)

    monkeypatch.setattr(service, "render", counting)
    return calls


def _fail_reference_of(monkeypatch, scene_name: str, message: str) -> None:
    """Make the reference service raise ``RuntimeError(message)`` for the scene ``scene_name``
    (as Mitsuba does for a bump map over a checkerboard), and render the others."""
    real = service.render

    def failing(request, loaded=None):
        if request.scene.name == scene_name:
            raise RuntimeError(message)
        return real(request, loaded)
    monkeypatch.setattr(service, "render", failing)


def _check(capsys, *args) -> tuple[int, str, str]:
    rc = main(["check", *map(str, args)])
    out, err = capsys.readouterr()
    return rc, out, err


def _entries(cache: Path) -> dict[str, dict]:
    return {e.key: e.meta for e in ReferenceCache(cache).entries()}


# ---- verdicts, table, JUnit, JSON ------------------------------------------------------------

def test_pass_and_fail_exit_1_table_junit_json(suite, cache, tmp_path, capsys, renders):
    junit, js = tmp_path / "out.xml", tmp_path / "out.json"
    rc, out, err = _check(capsys, suite, "--cache", cache, "--junit", junit, "--json", js)
    print(out)
    assert rc == 1, err
    lines = out.splitlines()
    head = next(ln for ln in lines if ln.startswith("case"))
    assert head.split() == ["case", "metric", "value", "limit", "noise", "floor", "verdict"]
    row = {(ln.split()[0], ln.split()[1]): ln for ln in lines if ln.startswith(("exact-", "textbook-"))}
    assert row[("exact-shadows", "relmse")].endswith("pass")
    assert row[("exact-shadows", "psnr")].endswith("WARN")            # the warn limit is shown ...
    assert row[("textbook-spot", "relmse")].endswith("FAIL")
    assert row[("textbook-spot", "pixels(|Δ|>0.01")].endswith("FAIL")
    assert "<= 1e-06" in row[("exact-shadows", "relmse")]
    assert "FAIL     textbook-spot: relmse" in out
    assert "warning  exact-shadows: warn limit: psnr" in out
    assert "0 hits, 4 rendered" in out and len(renders) == 4
    assert out.rstrip().endswith(f"wrote JSON {js}")

    # JUnit, read back by a JUnit parser
    junitparser = pytest.importorskip("junitparser")
    xml = junitparser.JUnitXml.fromfile(str(junit))
    suites = list(xml) if isinstance(xml, junitparser.JUnitXml) else [xml]
    assert len(suites) == 1 and suites[0].tests == 2 and suites[0].failures == 1 and suites[0].errors == 0
    cases = {c.name: c for c in suites[0]}
    assert cases["exact-shadows"].is_passed
    res = cases["textbook-spot"].result
    assert len(res) == 1 and isinstance(res[0], junitparser.Failure)
    assert "relmse" in res[0].message and "FAIL" in res[0].text
    assert "noise floor" in cases["exact-shadows"].system_out

    # JSON
    data = json.loads(js.read_text())
    assert data["status"] == "fail" and data["exit_code"] == 1
    assert {c["name"]: c["status"] for c in data["cases"]} == {"exact-shadows": "pass", "textbook-spot": "fail"}
    assert data["cache"]["rendered"] == 4 and data["cache"]["hits"] == 0
    exact = data["cases"][0]
    rel = next(r for r in exact["rows"] if r["metric"] == "relmse")
    assert rel["value"] < 1e-6 and rel["noise_floor"] < 1e-6 and rel["below_noise_floor"] is False
    assert exact["comparison"]["noise_floor"]["metrics"]["relmse"] == rel["noise_floor"]
    assert {r["role"] for r in exact["references"]} == {"reference", "noise floor"}
    assert [r["seed"] for r in exact["references"]] == [0, 1]


def test_only_passing_case_exits_0_with_warnings(suite, cache, capsys):
    rc, out, _ = _check(capsys, suite, "--cache", cache, "-k", "exact")
    assert rc == 0
    assert "textbook-spot" not in out
    assert "1 case: 1 passed, 0 failed, 0 errors, 1 warning" in out and out.count("WARN") == 1


def test_limit_below_noise_floor_is_flagged(tmp_path, cache, capsys):
    for name in SCENES:
        shutil.copy(DATA / name, tmp_path / name)
    s = tmp_path / "s.toml"
    # the reference is deterministic up to float round-off (noise floor ~1e-15): 1e-30 is below it
    s.write_text('[[case]]\nname = "strict"\nscene = "diffuse_point.xml"\nshadows = true\n'
                 'params = { spp = 4 }\nmask = ["coverage"]\n[case.fail]\nrelmse = 1e-30\nmax_abs = 1e-30\n')
    rc, out, _ = _check(capsys, s, "--cache", cache)
    assert rc == 1
    assert "FAIL (limit beyond noise floor)" in out
    assert "is below the noise floor" in out


# ---- the cache ------------------------------------------------------------------------------

def test_second_run_uses_the_cache(suite, cache, capsys, renders):
    assert _check(capsys, suite, "--cache", cache)[0] == 1
    assert len(renders) == 4
    keys = set(_entries(cache))
    assert len(keys) == 4
    renders.clear()
    rc, out, _ = _check(capsys, suite, "--cache", cache)
    assert rc == 1 and renders == []
    assert "4 hits, 0 rendered, 0 corrupt" in out
    assert set(_entries(cache)) == keys


def test_cache_from_environment(suite, cache, capsys, monkeypatch, renders):
    monkeypatch.setenv("LOCALSHADE_CACHE", str(cache))
    rc, out, _ = _check(capsys, suite, "-k", "exact")
    assert rc == 0 and f"cache {cache}:" in out and len(_entries(cache)) == 2


def test_entries_carry_provenance(suite, cache, capsys):
    _check(capsys, suite, "--cache", cache, "-k", "exact")
    metas = list(_entries(cache).values())
    assert sorted(m["role"] for m in metas) == ["noise floor", "reference"]
    for m in metas:
        assert m["scene"].endswith("diffuse_point.xml") and m["scene_files"] == ["diffuse_point.xml"]
        assert m["resolved"]["spp"] == 4 and m["resolved"]["resolution"] == [32, 32]
        assert m["settings"]["variant"] and m["versions"]["mitsuba"] and m["versions"]["drjit"]
        assert m["sha256"] and m["created"]


def test_corrupt_entry_is_rendered_again(suite, cache, capsys, renders):
    _check(capsys, suite, "--cache", cache, "-k", "exact")
    key = next(k for k, m in _entries(cache).items() if m["role"] == "reference")
    exr = ReferenceCache(cache).folder(key) / "reference.exr"
    data = bytearray(exr.read_bytes())
    data[len(data) // 2] ^= 0xFF                                   # one flipped byte
    exr.write_bytes(bytes(data))
    renders.clear()
    rc, out, _ = _check(capsys, suite, "--cache", cache, "-k", "exact")
    assert rc == 0
    assert renders == [("diffuse_point.xml", 0)]
    assert "1 hits, 1 rendered, 1 corrupt entries re-rendered" in out
    assert "was corrupt (reference.exr checksum mismatch); rendered again" in out
    assert ReferenceCache(cache).get(key) is not None               # whole again


def test_update_references_missing_only_then_all(suite, cache, capsys, renders):
    _check(capsys, suite, "--cache", cache, "-k", "exact")
    before = _entries(cache)
    renders.clear()
    rc, out, _ = _check(capsys, suite, "--cache", cache, "--update-references", "--missing-only")
    assert rc == 1
    assert sorted(renders) == [("spot_sun.xml", 0), ("spot_sun.xml", 1)]
    assert "references updated (missing-only) in cache" in out
    assert "2 rendered and published, 2 kept; the check read 4 from the cache" in out  # what was staged
    assert "0 rendered" not in out                  # not "2 rendered" and then "0 rendered"
    after = _entries(cache)
    assert len(after) == 4
    assert all(after[k]["created_unix"] == m["created_unix"] for k, m in before.items())  # kept as is

    renders.clear()
    rc, out, _ = _check(capsys, suite, "--cache", cache, "--update-references")
    assert rc == 1 and len(renders) == 4
    assert "4 rendered and published, 0 kept; the check read 4 from the cache" in out
    again = _entries(cache)
    assert set(again) == set(after)
    assert all(again[k]["created_unix"] > after[k]["created_unix"] for k in after)  # replaced
    assert not any((cache / ".staging").iterdir())


def test_interrupted_update_leaves_the_cache_as_it_was(suite, cache, capsys, monkeypatch):
    _check(capsys, suite, "--cache", cache)
    before = {k: (m["sha256"], m["created_unix"]) for k, m in _entries(cache).items()}
    real, calls = service.render, []

    def interrupted(request, loaded=None):
        calls.append(request.seed)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(request, loaded)

    monkeypatch.setattr(service, "render", interrupted)
    rc, _, err = _check(capsys, suite, "--cache", cache, "--update-references")
    assert rc == 130 and "interrupted" in err
    assert {k: (m["sha256"], m["created_unix"]) for k, m in _entries(cache).items()} == before
    assert not any((cache / ".staging").iterdir())
    assert all(ReferenceCache(cache).get(k) for k in before)


# ---- bad input ------------------------------------------------------------------------------

def test_bad_suite_exit_2_one_line(tmp_path, cache, capsys, renders):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[case]]\nname = "x"\nscene = "missing.xml"\n')
    rc, out, err = _check(capsys, bad, "--cache", cache)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("localshade: ") and "bad.toml" in err and "not found" in err
    assert renders == []


def test_bad_suite_exit_2_console_script(tmp_path):
    """The real command: one line on stderr, no traceback, and no Mitsuba start-up needed."""
    bad = tmp_path / "bad.toml"
    bad.write_text("[[case]\nname = 1\n")
    p = subprocess.run([str(LOCALSHADE), "check", str(bad)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stderr
    assert p.stderr.count("\n") == 1 and "bad.toml: malformed TOML at line 1" in p.stderr


@pytest.mark.parametrize("args, message", [
    (["--missing-only"], "--missing-only: only makes sense with --update-references"),
    (["--jobs", "0"], "--jobs: must be >= 1"),
    (["-k", "nothing-matches"], "-k: pattern 'nothing-matches' matches no case"),
    (["--junit", "/nonexistent/dir/out.xml"], "does not exist"),
])
def test_bad_options_exit_2(suite, cache, capsys, renders, args, message):
    rc, _, err = _check(capsys, suite, "--cache", cache, *args)
    assert rc == 2 and message in err and err.count("\n") == 1
    assert renders == []


def test_report_without_report_module(suite, cache, tmp_path, capsys, monkeypatch, renders):
    import importlib.util
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "localshade.report.html" else real(name, *a))
    rc, _, err = _check(capsys, suite, "--cache", cache, "--report", tmp_path / "rep")
    assert rc == 2 and "--report: report support not installed" in err and renders == []


def test_report(suite, cache, tmp_path, capsys, monkeypatch):
    pytest.importorskip("localshade.report.html")
    import tempfile
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    rep = tmp_path / "rep"
    rc, out, _ = _check(capsys, suite, "--cache", cache, "--report", rep)
    assert rc == 1 and f"wrote report {rep}" in out
    html = (rep / "index.html").read_text()
    assert "exact-shadows" in html and "textbook-spot" in html
    assert list((tmp_path / "tmp").iterdir()) == []            # the scratch images are gone


def test_bad_override_refuses_the_suite_before_rendering(suite, cache, tmp_path, capsys, renders):
    text = suite.read_text() + ('\n[[case]]\nname = "typo"\nscene = "diffuse_point.xml"\n'
                                'set = { shadwos = true }\n[case.fail]\nrelmse = 1\n')
    suite.write_text(text)
    junit = tmp_path / "out.xml"
    rc, out, err = _check(capsys, suite, "--cache", cache, "--junit", junit)
    assert rc == 2 and out == "" and renders == [] and not junit.exists()
    assert err.strip().splitlines() == [err.strip()]
    assert str(suite) in err and "case 'typo' (#3)" in err and "did you mean 'shadows'" in err


def test_case_that_raises_is_an_error_record(suite, cache, tmp_path, capsys, monkeypatch):
    """A reference Mitsuba cannot render (e.g. a bump map over a checkerboard) is an error record:
    the other case still runs, JUnit has <error>, the JSON says why, the exit status is 2."""
    _fail_reference_of(monkeypatch, "spot_sun.xml", "eval_1_grad(): not implemented!\nmore lines")
    junit, js = tmp_path / "out.xml", tmp_path / "out.json"
    rc, out, err = _check(capsys, suite, "--cache", cache, "--junit", junit, "--json", js)
    assert rc == 2
    assert "ERROR (RuntimeError)" in out and "1 passed, 0 failed, 1 errors" in out
    assert "case 'textbook-spot': RuntimeError: eval_1_grad(): not implemented!" in err
    doc = json.loads(js.read_text())
    assert doc["exit_code"] == 2
    bad = next(c for c in doc["cases"] if c["name"] == "textbook-spot")
    assert bad["status"] == "error" and bad["error_type"] == "RuntimeError" and "eval_1_grad" in bad["error"]
    junitparser = pytest.importorskip("junitparser")
    ts = next(iter(junitparser.JUnitXml.fromfile(str(junit))))
    assert ts.errors == 1 and ts.failures == 0 and ts.tests == 2
    assert 'type="localshade.RuntimeError"' in junit.read_text()


# ---- processes ------------------------------------------------------------------------------

def test_jobs_2_same_verdicts(suite, cache, capsys):
    rc, out, _ = _check(capsys, suite, "--cache", cache, "--jobs", "2")
    assert rc == 1
    assert "0 hits, 4 rendered" in out
    assert "2 cases: 1 passed, 1 failed" in out
    assert len(_entries(cache)) == 4


def test_two_processes_share_a_cache(suite, cache, tmp_path):
    """Two ``check`` processes on one empty cache: both finish, every entry verifies, nothing left
    half-written."""
    procs = [subprocess.Popen([str(LOCALSHADE), "check", str(suite), "--cache", str(cache),
                               "--json", str(tmp_path / f"{i}.json")],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [1, 1], outs
    c = ReferenceCache(cache)
    keys = set()
    for i in range(2):
        data = json.loads((tmp_path / f"{i}.json").read_text())
        keys |= {r["key"] for case in data["cases"] for r in case["references"]}
        assert data["cache"]["hits"] + data["cache"]["rendered"] == 4
    assert len(keys) == 4 and all(c.get(k) is not None for k in keys)
    assert not c.discarded
    assert not any((cache / ".staging").iterdir())
    leftovers = [p for p in tmp_path.rglob("*") if ".tmp" in p.name]
    assert leftovers == []


def test_killed_mid_write_leaves_no_partial_files(suite, cache, tmp_path):
    """SIGKILL while a reference is being written: no partial entry, EXR or JSON under a final name,
    and the next run completes the cache."""
    import signal
    import time
    js, junit = tmp_path / "out.json", tmp_path / "out.xml"
    p = subprocess.Popen([str(LOCALSHADE), "check", str(suite), "--cache", str(cache), "--json", str(js),
                          "--junit", str(junit)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    staging = cache / ".staging"
    deadline = time.monotonic() + 60
    while p.poll() is None and time.monotonic() < deadline:
        if staging.is_dir() and any(staging.iterdir()):      # a put() is writing its entry
            break
        time.sleep(0.001)
    killed = p.poll() is None
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=30)
    c = ReferenceCache(cache)
    for entry in c.entries():
        assert c.get(entry.key) is not None, entry                # whole, or not there at all
    assert not c.discarded
    if killed:                                                # (else it finished first: whole files)
        assert not js.exists() and not junit.exists()
    else:
        json.loads(js.read_text())
    rc = main(["check", str(suite), "--cache", str(cache), "--json", str(js)])
    assert rc == 1 and json.loads(js.read_text())["cache"]["corrupt"] == 0
    assert len(list(c.entries())) == 4


def test_failure_images(suite, cache, tmp_path, capsys):
    from localshade.io.exr import read_exr
    rc, out, _ = _check(capsys, suite, "--cache", cache, "--images", tmp_path / "img")
    assert rc == 1
    folder = tmp_path / "img" / "textbook-spot"
    assert sorted(p.name for p in folder.iterdir()) == ["error.exr", "local.exr", "reference.exr"]
    assert not (tmp_path / "img" / "exact-shadows").exists()
    err = read_exr(folder / "error.exr")
    assert {"error.Y", "flip.Y", "excluded.Y", "relmse.Y"} <= set(err.channels)
    assert read_exr(folder / "local.exr").has_layer("diffuse")


def test_library_api(suite, cache):
    res = C.run_check(suite, cache=cache, pattern="textbook")
    assert [c.name for c in res.cases] == ["textbook-spot"] and res.exit_code == 1
    assert to_junit(res).startswith("<?xml")
    assert json.loads(to_json(res))["cases"][0]["status"] == "fail"
    with pytest.raises(InputError, match="--missing-only"):
        C.run_check(suite, cache=cache, missing_only=True)


def test_case_ladder_uses_the_case_reference_and_mask(suite, cache):
    text = suite.read_text().replace('name = "textbook-spot"', 'name = "textbook-spot"\nladder = true')
    suite.write_text(text)
    res = C.run_check(suite, cache=cache, pattern="textbook")
    case = res.cases[0]
    names = [r["name"] for r in case.ladder]
    assert names[0] == "textbook" and names[-1] == "+ shadows" and "+ Mitsuba spot falloff" in names
    # the first rung is the case's own model, measured on the case's pixels
    assert case.ladder[0]["metrics"]["relmse"] == pytest.approx(case.comparison["metrics"]["relmse"], rel=1e-9)
    # the box is rough plastic, which the Phong lobe only approximates: close, not exact
    assert case.ladder[-1]["metrics"]["relmse"] < 1e-2 * case.ladder[0]["metrics"]["relmse"]
    assert C.run_check(suite, cache=cache, pattern="exact").cases[0].ladder is None


# ---- the pytest plugin ----------------------------------------------------------------------
# Every pytester run is a subprocess: an in-process run restores sys.modules afterwards, dropping
# modules first imported inside it (Dr.Jit's lazily imported submodules among them), and a later
# import of those crashes this process (infinite recursion in drjit's module __getattr__).

def _plugin_dir(pytester, name="localshade_demo.toml"):
    for scene in SCENES:
        shutil.copy(DATA / scene, pytester.path / scene)
    shutil.copy(DATA / "suite_pass_fail.toml", pytester.path / name)


def test_pytest_plugin_pass_and_fail(pytester, cache, monkeypatch):
    from localshade.io.exr import read_exr
    monkeypatch.setenv("LOCALSHADE_CACHE", str(cache))
    _plugin_dir(pytester)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-W", "ignore::DeprecationWarning")
    result.assert_outcomes(passed=1, failed=1, warnings=2)
    result.stdout.fnmatch_lines([
        "localshade suites: files named localshade_*.toml or *.localshade.toml under the paths",
        "*localshade case 'textbook-spot'*exceeded its fail limits*",
        "*case*metric*value*limit*noise floor*verdict*",
        "*textbook-spot*relmse*0.6*<= 0.01*FAIL*",
        "*FAIL relmse 0.6*> 0.01*",
        "*local: *localshade_demo*textbook-spot*local.exr*",
        "*LocalshadeWarning: exact-shadows: warn limit: psnr*",
    ])
    result.stdout.fnmatch_lines(["*localshade_demo.toml:8: LocalshadeWarning: exact-shadows*"])   # the case's line
    out = pytester.path / ".localshade-failures" / "localshade_demo" / "textbook-spot"
    assert sorted(p.name for p in out.iterdir()) == ["error.exr", "local.exr", "reference.exr"]
    assert "error.Y" in read_exr(out / "error.exr").channels
    assert not (out.parent / "exact-shadows").exists()


def test_pytest_plugin_suite_option_and_out(pytester, cache, monkeypatch, tmp_path):
    monkeypatch.setenv("LOCALSHADE_CACHE", str(cache))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    for scene in SCENES:
        shutil.copy(DATA / scene, elsewhere / scene)
    shutil.copy(DATA / "suite_pass_fail.toml", elsewhere / "ci.toml")   # name not matched by the globs
    pytester.makepyfile(test_plain="def test_plain():\n    pass\n")
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "--localshade-suite", str(elsewhere / "ci.toml"),
                                "--localshade-out", "fails", "-k", "textbook or plain")
    result.assert_outcomes(passed=1, failed=1, deselected=1)
    assert (pytester.path / "fails" / "ci" / "textbook-spot" / "error.exr").is_file()


@pytest.mark.parametrize("how", ["glob", "option"])
def test_pytest_plugin_bad_suite_is_a_collection_error(pytester, how):
    name = "localshade_bad" if how == "glob" else "bad"
    pytester.makefile(".toml", **{name: '[[case]]\nname = "x"\nscene = "nope.xml"\n'})
    pytester.makepyfile(test_plain="def test_plain():\n    pass\n")
    args = ["--localshade-suite", "bad.toml", "test_plain.py"] if how == "option" else []
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", *args)
    result.assert_outcomes(errors=1)
    result.stdout.fnmatch_lines([f"*localshade: *{name}.toml: case 'x' (#1): key 'scene'*not found*",
                                 "*Interrupted: 1 error during collection*"])


def test_pytest_plugin_case_that_cannot_run_is_an_error(pytester, cache, monkeypatch):
    """As in ``localshade check``: a case that cannot run is an error (JUnit <error>), not a failure."""
    monkeypatch.setenv("LOCALSHADE_CACHE", str(cache))
    shutil.copy(DATA / "diffuse_point.xml", pytester.path / "diffuse_point.xml")
    pytester.makefile(".toml", localshade_err='[[case]]\nname = "nolayer"\nscene = "diffuse_point.xml"\n'
                                              'layers = ["light_nope"]\n[case.fail]\nrelmse = 1\n')
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "--junitxml", "j.xml")
    result.assert_outcomes(errors=1)
    result.stdout.fnmatch_lines(["*CaseError: InputError: case 'nolayer': layer 'light_nope'*"])
    xml = (pytester.path / "j.xml").read_text()
    assert "<error" in xml and "<failure" not in xml


def test_pytest_plugin_says_why_ini_suites_are_not_collected(pytester):
    pytester.makeini("[pytest]\nlocalshade_suite = ci.toml\n")
    pytester.makepyfile(test_plain="def test_plain():\n    pass\n")
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "test_plain.py")
    result.assert_outcomes(passed=1)
    result.stdout.fnmatch_lines(["localshade: the ini option localshade_suite is not collected: positional "
                                 "arguments were given*"])


def test_pytest_plugin_does_not_import_mitsuba_without_a_suite(pytester):
    pytester.makepyfile(test_x="""
        import sys
        def test_no_mitsuba(request):
            assert request.config.pluginmanager.has_plugin("localshade")
            assert "mitsuba" not in sys.modules and "drjit" not in sys.modules
    """)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider")
    result.assert_outcomes(passed=1)


def test_huge_resolution_blames_the_suite_file_and_case(tmp_path, capsys, renders):
    shutil.copy(DATA / "diffuse_point.xml", tmp_path / "diffuse_point.xml")
    suite = tmp_path / "s.toml"
    suite.write_text('[[case]]\nname = "huge"\nscene = "diffuse_point.xml"\nresolution = "60000x60000"\n'
                     '[case.fail]\nrelmse = 1\n')
    rc, out, err = _check(capsys, suite, "--cache", tmp_path / "cache")
    assert rc == 2 and renders == []
    line = err.strip()
    assert line.count("\n") == 0 and "--resolution" not in line
    assert f"{suite}: case 'huge' (#1): key 'resolution'" in line and "lower the resolution" in line


def test_report_equal_to_images_is_refused_before_rendering(suite, cache, tmp_path, capsys, renders):
    rc, out, err = _check(capsys, suite, "--cache", cache, "--report", tmp_path / "r", "--images", tmp_path / "r")
    assert rc == 2 and renders == [] and not (tmp_path / "r").exists()
    assert "--images must not be the --report folder" in err


def test_departures_are_carried_and_a_vacuous_comparison_fails(suite, cache, tmp_path, capsys, monkeypatch):
    """Comparison.departures become `departure:` lines on stderr, JSON and JUnit entries; a
    vacuous comparison (here: made so by the wrapper) fails the case with the reason."""
    import localshade.measure.compare as compare_mod
    real = compare_mod.compare_frames

    def recorded(*a, **k):
        cmp = real(*a, **k)
        cmp.departures = [{"object": "spot 'proj'", "status": "approximate", "detail": "projection texture ignored",
                           "why": "no local equivalent"}]
        cmp.lit_pixels = 0
        return cmp

    monkeypatch.setattr(compare_mod, "compare_frames", recorded)
    junit, js = tmp_path / "j.xml", tmp_path / "c.json"
    rc, out, err = _check(capsys, suite, "--cache", cache, "-k", "exact", "--junit", junit, "--json", js)
    assert rc == 1
    assert "departure: exact-shadows: spot 'proj': projection texture ignored (no local equivalent)" in err
    assert "FAIL     exact-shadows: vacuous comparison: the reference and the local render are zero" in out
    case = json.loads(js.read_text())["cases"][0]
    assert case["status"] == "fail" and case["vacuous"].startswith("the reference and the local render are zero")
    assert case["departures"] == ["spot 'proj': projection texture ignored (no local equivalent)"]
    xml = junit.read_text()
    assert 'name="departure" value="spot' in xml and "vacuous comparison" in xml


def test_report_outputs_name_only_files_that_exist(suite, cache, tmp_path, capsys):
    """With --report the JSON and JUnit name no scratch file (the report takes the frames in
    memory): every path they name exists after the run (issue #15, item 1)."""
    js, junit, rep = tmp_path / "c.json", tmp_path / "j.xml", tmp_path / "rep"
    rc, out, _ = _check(capsys, suite, "--cache", cache, "--report", rep, "--json", js, "--junit", junit)
    assert rc == 1 and (rep / "index.html").is_file()
    doc = json.loads(js.read_text())
    paths = [p for c in doc["cases"] for p in list(c["images"].values()) + [r["path"] for r in c["references"]]]
    paths += [doc["cache"]["root"]]
    assert paths and all(Path(p).exists() for p in paths), [p for p in paths if not Path(p).exists()]
    assert "localshade-check-" not in js.read_text() + junit.read_text() + out
    html = (rep / "index.html").read_text()
    assert html.count('class="metrics"') == 2 and "error-flip.png" in html


def test_check_and_compare_measure_the_same_pixels_by_default(suite, cache, tmp_path, capsys):
    """One default (issue #15, item 2): a suite case without ``mask`` leaves out the background
    (coverage A < 0.5) as ``localshade compare`` does, so both give the same number on one pair."""
    suite.write_text("\n".join(l for l in suite.read_text().splitlines() if not l.startswith("mask")) + "\n")
    js, images = tmp_path / "c.json", tmp_path / "img"
    rc, _, _ = _check(capsys, suite, "--cache", cache, "-k", "textbook", "--json", js, "--images", images)
    assert rc == 1
    case = json.loads(js.read_text())["cases"][0]
    m = tmp_path / "m.json"
    assert main(["compare", case["images"]["reference"], case["images"]["local"], "--json", str(m)]) == 0
    capsys.readouterr()
    doc = json.loads(m.read_text())
    ours, theirs = case["comparison"]["metrics"]["relmse"], doc["metrics"]["relmse"]
    print("check relMSE", ours, "compare relMSE", theirs)
    assert ours == theirs and case["comparison"]["mask"]["compared"] == doc["mask"]["compared"]
    assert case["comparison"]["mask"]["compared"] < case["comparison"]["mask"]["pixels"]   # background left out


def test_reference_service_for_the_ladder_shares_check_entries(suite, cache, capsys, renders):
    """``service.reference_frame`` (what ladder and demo call) finds the entry check stored."""
    _check(capsys, suite, "--cache", cache, "-k", "exact")
    renders.clear()
    frame, use = service.reference_frame(suite.parent / "diffuse_point.xml", spp=4, cache=cache)
    assert use.status == "hit" and renders == [] and frame.size == (32, 32)
    frame2, use2 = service.reference_frame(suite.parent / "diffuse_point.xml", spp=4, seed=7, cache=cache)
    assert use2.status == "rendered" and renders == [("diffuse_point.xml", 7)]


# ---- suggested limits (issue 15 item 4) --------------------------------------------------------

_LIMIT_LINE = r"^\s*(relmse|max_abs|psnr|mae|rmse|flip|pixels)\s*="


def test_suggest_limits_diff_shows_only_limits_and_the_suggestion_passes(suite, cache, tmp_path, capsys):
    import difflib
    import re
    out_toml = suite.parent / "suggested.toml"       # beside the suite: its scene paths stay valid
    rc, out, _ = _check(capsys, suite, "--cache", cache, "--suggest-limits", out_toml, "--margin", "0.1")
    print(out)
    assert rc == 1                                   # textbook-spot fails its limits
    assert "wrote suggested limits" in out and "changed case 'textbook-spot' fail.relmse: 0.01 ->" in out
    old, new = suite.read_text().splitlines(), out_toml.read_text().splitlines()
    diff = [l for l in difflib.unified_diff(old, new, lineterm="", n=0)
            if l[:1] in "+-" and not l.startswith(("+++", "---"))]
    print("\n".join(diff))
    assert diff and all(re.match(_LIMIT_LINE, l[1:]) for l in diff), diff
    # the measured textbook relMSE x 1.1 is the new limit (rounded up to 3 digits)
    js = tmp_path / "first.json"
    _check(capsys, suite, "--cache", cache, "--json", js)
    rows = {(r["case"], r["kind"], r["name"]): r for c in json.loads(js.read_text())["cases"] for r in c["rows"]}
    measured = rows[("textbook-spot", "fail", "relmse")]["value"]
    limit = float(re.search(r"^relmse = ([^ #]+)", out_toml.read_text().split('"textbook-spot"')[1], re.M)[1])
    print("measured", measured, "limit", limit)
    assert measured * 1.1 <= limit <= measured * 1.1 * 1.01
    rc, out, _ = _check(capsys, out_toml, "--cache", cache)
    print(out)
    assert rc == 0 and "-> PASS" in out


def test_suggest_limits_keeps_errored_cases_and_checks_options_first(suite, cache, tmp_path, capsys, renders,
                                                                      monkeypatch):
    rc, _, err = _check(capsys, suite, "--cache", cache, "--margin", "0.1")
    assert rc == 2 and "--suggest-limits" in err and not renders
    rc, _, err = _check(capsys, suite, "--cache", cache, "--suggest-limits", tmp_path / "s.toml",
                        "--noise-floor-factor", "0.5")
    assert rc == 2 and ">= 1" in err and not renders and not (tmp_path / "s.toml").exists()
    rc, _, err = _check(capsys, suite, "--cache", cache, "--suggest-limits", tmp_path / "s.txt")
    assert rc == 2 and ".toml" in err and not renders
    _fail_reference_of(monkeypatch, "spot_sun.xml", "eval_1_grad(): not implemented!")
    text = suite.read_text()
    out_toml = tmp_path / "s.toml"
    rc, out, _ = _check(capsys, suite, "--cache", cache, "--suggest-limits", out_toml)
    print(out)
    assert rc == 2 and "kept    case 'textbook-spot': errored, limits kept" in out
    assert "changed case 'exact-shadows' fail.relmse: 1e-06 ->" in out
    new = out_toml.read_text()
    assert new.split('"textbook-spot"')[1] == text.split('"textbook-spot"')[1]   # untouched


def test_quiet_prints_only_the_result_and_ci_logs_get_one_line_per_case(suite, cache, capsys):
    import re
    rc, out, err = _check(capsys, suite, "--cache", cache, "--quiet")
    assert rc == 1 and out.strip().splitlines() == [out.strip()] and out.strip().endswith("-> FAIL")
    assert "exact-shadows" not in err
    rc, out, err = _check(capsys, suite, "--cache", cache)       # capsys: stdout is not a terminal
    progress = re.compile(r"(exact-shadows|textbook-spot) \w+ \d+\.\d\d s")
    lines = [l for l in out.splitlines() if progress.fullmatch(l)]
    assert [l.split()[:2] for l in lines] == [["exact-shadows", "pass"], ["textbook-spot", "fail"]]
    assert out.index("textbook-spot fail") < out.index("suite ")     # the lines come before the table
    assert not any(progress.fullmatch(l) for l in err.splitlines())  # stderr: one-line messages only
    rc, out, err = _check(capsys, suite, "--cache", cache, "--no-progress")
    assert not any(progress.fullmatch(l) for l in out.splitlines())


def test_demo_writes_everything_inside_its_out_folder(suite, cache, tmp_path, capsys):
    """#11: ``demo --out DIR`` writes DIR/index.html and DIR/results.json, not DIR.json beside it;
    its progress is one line per case in a log (#15 item 6)."""
    out = tmp_path / "rep" / "demo"
    rc, log, _ = (main(["demo", "--suite", str(suite), "--out", str(out), "--cache", str(cache)]),
                  *capsys.readouterr())
    assert rc == 1
    assert (out / "index.html").is_file() and json.loads((out / "results.json").read_text())["exit_code"] == 1
    assert sorted(p.name for p in out.parent.iterdir()) == ["demo"]
    assert any(l.startswith("textbook-spot fail ") for l in log.splitlines())


def test_pytest_plugin_update_references_and_suggest_limits(pytester, cache, monkeypatch):
    """#15 item 4 from pytest: --localshade-update-references renders the references again;
    --localshade-suggest-limits writes a suite whose diff holds only limits and that passes."""
    import difflib
    import re
    monkeypatch.setenv("LOCALSHADE_CACHE", str(cache))
    _plugin_dir(pytester)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "--localshade-update-references",
                                           "--localshade-suggest-limits", "suggested.toml")
    result.assert_outcomes(passed=1, failed=1, warnings=2)
    result.stdout.fnmatch_lines(["*localshade suggested limits*",
                                 "wrote suggested limits *suggested.toml (from localshade_demo.toml): * changed, 0 kept",
                                 "  changed case 'textbook-spot' fail.relmse: 0.01 -> *"])
    assert len(_entries(cache)) == 4
    created = {k: m["created_unix"] for k, m in _entries(cache).items()}
    old = (pytester.path / "localshade_demo.toml").read_text().splitlines()
    new = (pytester.path / "suggested.toml").read_text().splitlines()
    diff = [l for l in difflib.unified_diff(old, new, lineterm="", n=0)
            if l[:1] in "+-" and not l.startswith(("+++", "---"))]
    assert diff and all(re.match(_LIMIT_LINE, l[1:]) for l in diff), diff
    (pytester.path / "suggested.toml").rename(pytester.path / "localshade_demo.toml")
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "--localshade-update-references")
    result.assert_outcomes(passed=2)
    assert all(m["created_unix"] > created[k] for k, m in _entries(cache).items())     # rendered again
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "--localshade-margin", "0.1")
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    result.stderr.fnmatch_lines(["*--localshade-margin only makes sense with --localshade-suggest-limits*"])


def test_report_shows_settings_layers_violated_limits_and_error_by_object(suite, cache, tmp_path, capsys):
    """#15 item 8: what produced a case, its local layers with a switch, which limit failed and by
    how much, and the error by object from the local render's Cryptomatte mattes."""
    import re
    import numpy as np
    from localshade.io import cryptomatte
    from localshade.io.exr import read_exr
    js, rep, imgs = tmp_path / "c.json", tmp_path / "rep", tmp_path / "imgs"
    rc, out, _ = _check(capsys, suite, "--cache", cache, "--report", rep, "--json", js, "--images", imgs)
    assert rc == 1
    html = (rep / "index.html").read_text()
    tb = html[html.index('<section class="case" id="case-002"'):]
    for key, value in (("model", "textbook"), ("spp", "4"), ("seed", "0"), ("resolution", "48x32"),
                       ("reference integrator", "direct"), ("shadows", "False"), ("set", "none")):
        assert re.search(rf"<th>{re.escape(key)}</th><td>{re.escape(value)}</td>", tb), key
    for layer in ("beauty", "ambient", "diffuse", "specular", "light_spot", "light_sun"):
        assert f'data-layer="{layer}"' in tb, layer
    doc = json.loads(js.read_text())
    case = next(c for c in doc["cases"] if c["name"] == "textbook-spot")
    relmse = next(r for r in case["rows"] if r["name"] == "relmse" and r["kind"] == "fail")["value"]
    head = html[:html.index('<section class="case"')]
    expect = f"relmse {relmse:.4g} &gt; 0.01 ({relmse / 0.01:.3g}×)"
    print(expect)
    assert expect in head                               # the summary says which limit and by how much
    # error by object, recomputed here from the written local.exr's mattes with numpy
    objects = case["objects"]["objects"]
    print(objects)
    assert "Error by object" in tb and len(objects) >= 2
    local = read_exr(imgs / "textbook-spot" / "local.exr")
    ref = read_exr(imgs / "textbook-spot" / "reference.exr")
    mattes = cryptomatte.decode(local, cryptomatte.OBJECT)
    stack = np.stack([mattes[n] for n in mattes])
    for name, o in objects.items():
        i = list(mattes).index(name)
        own = (np.argmax(stack, 0) == i) & (stack.max(0) >= 0.5)
        mae = float(np.mean(np.abs(local.rgb[own].astype(np.float64) - ref.rgb[own])))
        print(name, o["pixels"], int(own.sum()), o["mae"], mae)
        assert o["pixels"] == int(own.sum()) and o["mae"] == pytest.approx(mae, rel=1e-5)
    exact = next(c for c in doc["cases"] if c["name"] == "exact-shadows")["objects"]["objects"]
    assert all(o["relmse"] is None or o["relmse"] < 1e-6 for o in exact.values())


def test_check_prints_departures_not_exact_records(tmp_path, capsys):
    """stderr carries one ``departure:`` line per non-exact record of a case, none for exact ones."""
    from localshade.cli import main
    probes = Path(__file__).resolve().parent / "data" / "probes"
    suite = tmp_path / "s.toml"
    suite.write_text("\n".join([
        "[[case]]", 'name = "exact"', f'scene = "{probes / "phong_quad.xml"}"', "shadows = true",
        "[case.fail]", "relmse = 1e-6",
        "[[case]]", 'name = "smooth"', f'scene = "{probes / "smooth_plastic.xml"}"', "shadows = true",
        "[case.fail]", "relmse = 1.0", ""]))
    rc = main(["check", str(suite), "--cache", str(tmp_path / "cache")])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("departure:")]
    print(err)
    assert rc == 0
    assert not [ln for ln in err if ln.startswith("departure: exact:")]
    assert any("smooth plastic: delta lobe mapped to n = 10000" in ln for ln in err)
    assert not [ln for ln in err if ": exact (" in ln]


def test_help_states_the_suggestion_defaults_the_code_uses():
    """The CLI and the pytest plugin print the margin and noise-floor factor defaults as literals
    (the parser must not import the suggestion code at start-up): they must be the constants."""
    from localshade.ci import pytest_plugin
    from localshade.ci.suggest import MARGIN, NOISE_FLOOR_FACTOR
    from localshade.cli import build_parser

    class Options:
        def __init__(self):
            self.help = {}

        def getgroup(self, *a, **k):
            return self

        def addoption(self, name, **kw):
            self.help[name] = kw.get("help", "")

        def addini(self, *a, **k):
            pass

    plugin = Options()
    pytest_plugin.pytest_addoption(plugin)
    check = next(a.choices["check"] for a in build_parser()._actions if getattr(a, "choices", None)
                 and "check" in a.choices)
    cli = {o: a.help for a in check._actions for o in a.option_strings}
    for helps, margin, factor in ((cli, "--margin", "--noise-floor-factor"),
                                  (plugin.help, "--localshade-margin", "--localshade-noise-floor-factor")):
        print(helps[margin], "|", helps[factor])
        assert f"(default {MARGIN:g})" in helps[margin]
        assert f"(default {NOISE_FLOOR_FACTOR:g})" in helps[factor]
