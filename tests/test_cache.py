"""The reference cache: scene fingerprints, keys, verified entries, atomic and concurrent puts."""
from __future__ import annotations

import json
import multiprocessing
import os
import shutil
import time
from pathlib import Path

import pytest

from localshade.reference import cache as C
from localshade.errors import InputError

KEY = "ab" + "0" * 62
SETTINGS = {"spp": 16, "seed": 0, "resolution": [64, 64], "integrator": "direct",
            "per_light": True, "variant": "llvm_ad_rgb"}
VERSIONS = {"mitsuba": "3.9.1", "drjit": "1.5.0", "localshade": "0.1.0"}


# ---- a scene with referenced files -----------------------------------------------------------

@pytest.fixture
def scene(tmp_path) -> Path:
    d = tmp_path / "scene"
    (d / "meshes").mkdir(parents=True)
    (d / "include").mkdir()
    (d / "textures").mkdir()
    (d / "meshes" / "teapot.ply").write_bytes(b"ply\nnot really a mesh\n")
    (d / "textures" / "wood.png").write_bytes(b"\x89PNG fake")
    (d / "spd.spd").write_text("400:1 700:1\n")
    (d / "include" / "lights.xml").write_text("""<scene version="3.0.0">
    <shape type="obj" id="lamp"><string name="filename" value="meshes/$lamp"/></shape>
</scene>""")
    (d / "meshes" / "lamp.obj").write_text("v 0 0 0\n")
    xml = d / "main.xml"
    xml.write_text("""<scene version="3.0.0">
    <default name="lamp" value="lamp.obj"/>
    <shape type="ply" id="teapot">
        <string name="filename" value="meshes/teapot.ply"/>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="textures/wood.png"/>
            </texture>
        </bsdf>
    </shape>
    <emitter type="point"><spectrum name="intensity" filename="spd.spd"/></emitter>
    <include filename="include/lights.xml"/>
</scene>""")
    return xml


def test_scene_files_follow_includes_params_and_filename_attributes(scene):
    refs = C.scene_files(scene)
    assert [(r.kind, r.written) for r in refs] == [
        ("xml", "main.xml"), ("xml", "include/lights.xml"), ("file", "meshes/teapot.ply"),
        ("file", "textures/wood.png"), ("file", "spd.spd"), ("file", "meshes/lamp.obj")]
    assert refs[2].element == "shape 'teapot' (ply)" and refs[2].path == scene.parent / "meshes/teapot.ply"


def test_fingerprint_changes_with_every_referenced_file(scene):
    fp = C.scene_fingerprint(scene)
    assert fp == C.scene_fingerprint(scene) and len(fp) == 64
    seen = {fp}
    for rel in ("meshes/teapot.ply", "textures/wood.png", "spd.spd", "include/lights.xml",
                "meshes/lamp.obj", "main.xml"):
        p = scene.parent / rel
        p.write_bytes(p.read_bytes() + b" ")
        new = C.scene_fingerprint(scene)
        assert new not in seen, rel
        seen.add(new)


def test_fingerprint_is_relocatable_and_sees_params(scene, tmp_path):
    copy = tmp_path / "elsewhere"
    shutil.copytree(scene.parent, copy)
    assert C.scene_fingerprint(copy / "main.xml") == C.scene_fingerprint(scene)
    (scene.parent / "meshes" / "other.obj").write_text("v 1 1 1\n")
    with_param = C.scene_fingerprint(scene, {"lamp": "other.obj"})
    assert with_param != C.scene_fingerprint(scene)
    assert C.scene_files(scene, {"lamp": "other.obj"})[-1].written == "meshes/other.obj"


def test_path_tag_and_search_order(tmp_path):
    (tmp_path / "common" / "meshes").mkdir(parents=True)
    (tmp_path / "docs" / "include").mkdir(parents=True)
    (tmp_path / "common" / "meshes" / "m.serialized").write_bytes(b"x")
    (tmp_path / "docs" / "include" / "inner.xml").write_text(
        '<scene version="2.1.0"><shape type="serialized"><string name="filename" '
        'value="meshes/m.serialized"/></shape></scene>')
    main = tmp_path / "docs" / "main.xml"
    main.write_text('<scene version="2.1.0"><path value="../common"/>'
                    '<include filename="include/inner.xml"/></scene>')
    refs = C.scene_files(main)
    assert refs[-1].path == tmp_path / "common" / "meshes" / "m.serialized"


@pytest.mark.parametrize("body, parts", [
    ('<shape type="ply" id="floor"><string name="filename" value="meshes/floor.ply"/></shape>',
     ["shape 'floor' (ply)", "'meshes/floor.ply'", "not found"]),
    ('<include filename="nope.xml"/>', ["included file 'nope.xml' not found"]),
    ('<shape type="obj"><string name="filename" value="$mesh"/></shape>', ["$mesh", "no <default>"]),
    ('<path value="no_such_dir"/>', ["<path> folder 'no_such_dir' not found"]),
    ('<shape type="obj">', ["not well-formed XML"]),
])
def test_scene_errors_name_scene_and_file(tmp_path, body, parts):
    xml = tmp_path / "s.xml"
    xml.write_text(f'<scene version="3.0.0">{body}</scene>')
    with pytest.raises(InputError) as info:
        C.scene_fingerprint(xml)
    msg = str(info.value)
    assert msg.startswith(f"{xml}: ") and "\n" not in msg
    for part in parts:
        assert part in msg, msg


def test_missing_file_in_include_names_the_include(tmp_path):
    (tmp_path / "inc.xml").write_text('<scene><shape type="obj"><string name="filename" value="gone.obj"/></shape></scene>')
    (tmp_path / "s.xml").write_text('<scene><include filename="inc.xml"/></scene>')
    with pytest.raises(InputError, match=r"s\.xml: inc\.xml: shape \(obj\) references 'gone\.obj'"):
        C.scene_fingerprint(tmp_path / "s.xml")


def test_real_scenes_fingerprint():
    shared = Path(__file__).resolve().parents[1].parent / "shared" / "scenes"
    xml = shared / "data_spot" / "docs" / "scenes" / "emitter_spot_no_texture.xml"
    if not xml.is_file():
        pytest.skip(f"third-party scenes not found at {shared}")
    written = [r.written for r in C.scene_files(xml)]
    assert written == ["emitter_spot_no_texture.xml", "include/emitter_scene.xml",
                       "meshes/matpreview.serialized"]


# ---- keys ------------------------------------------------------------------------------------

def test_reference_key_depends_on_scene_settings_and_versions(scene):
    key = C.reference_key(scene, SETTINGS, VERSIONS)
    assert len(key) == 64 and key == C.reference_key(scene, dict(reversed(SETTINGS.items())), VERSIONS)
    assert key == C.reference_key(scene, {**SETTINGS, "resolution": (64, 64)}, VERSIONS)
    others = {
        C.reference_key(scene, {**SETTINGS, "spp": 32}, VERSIONS),
        C.reference_key(scene, {**SETTINGS, "seed": 1}, VERSIONS),
        C.reference_key(scene, {**SETTINGS, "per_light": False}, VERSIONS),
        C.reference_key(scene, SETTINGS, {**VERSIONS, "mitsuba": "3.9.2"}),
        C.reference_key(scene, SETTINGS, {**VERSIONS, "localshade": "0.2.0"}),
        C.reference_key(scene, SETTINGS, VERSIONS, params={"lamp": "lamp.obj"}),
    }
    assert key not in others and len(others) == 6
    fp = C.scene_fingerprint(scene)
    assert C.reference_key(scene, SETTINGS, VERSIONS, fingerprint=fp) == key
    (scene.parent / "meshes" / "teapot.ply").write_bytes(b"changed")
    assert C.reference_key(scene, SETTINGS, VERSIONS) != key


def test_canonical_json_refuses_what_it_cannot_hash():
    assert C.canonical_json({"b": (1, 2), "a": Path("x/y")}) == '{"a":"x/y","b":[1,2]}'
    with pytest.raises(ValueError):
        C.canonical_json({"x": float("nan")})
    with pytest.raises(TypeError):
        C.canonical_json({"x": object()})


def test_current_versions():
    v = C.current_versions()
    assert set(v) == {"mitsuba", "drjit", "localshade"} and v["localshade"]


def test_cache_dir_precedence(monkeypatch, tmp_path):
    monkeypatch.delenv(C.ENV_VAR, raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert C.cache_dir() == tmp_path / ".cache" / "localshade" / "references"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert C.cache_dir() == tmp_path / "xdg" / "localshade" / "references"
    monkeypatch.setenv(C.ENV_VAR, str(tmp_path / "env"))
    assert C.cache_dir() == tmp_path / "env"
    assert C.cache_dir(tmp_path / "flag") == tmp_path / "flag"
    assert C.cache_dir("~/rel") == tmp_path / "rel"


# ---- entries ---------------------------------------------------------------------------------

def writer(data: bytes, calls: list | None = None):
    def write(path: Path) -> None:
        if calls is not None:
            calls.append(path)
        path.write_bytes(data)
    return write


PROV = {"scene": "/x/main.xml", "settings": SETTINGS, "versions": VERSIONS}


def leftovers(root: Path) -> list[Path]:
    return [p for sub in (".staging", ".trash") if (root / sub).is_dir() for p in (root / sub).iterdir()]


def test_put_get_round_trip(tmp_path):
    cache = C.ReferenceCache(tmp_path / "c")
    assert cache.get(KEY) is None and not (tmp_path / "c").exists()
    calls: list = []
    exr = cache.put(KEY, writer(b"EXR-DATA", calls), PROV)
    assert exr == tmp_path / "c" / "ab" / KEY / "reference.exr" and exr.read_bytes() == b"EXR-DATA"
    assert cache.get(KEY) == exr and KEY in cache
    meta = json.loads((exr.parent / "meta.json").read_text())
    assert meta["key"] == KEY and meta["settings"] == SETTINGS and meta["versions"] == VERSIONS
    assert meta["scene"] == "/x/main.xml" and meta["bytes"] == 8 and len(meta["sha256"]) == 64
    assert meta["created"].endswith("+00:00")
    assert json.loads((cache.folder(KEY) / "meta.json").read_text())["sha256"] == meta["sha256"]
    # a second put of a verified key does not render again
    assert cache.put(KEY, writer(b"OTHER", calls), PROV) == exr and len(calls) == 1
    assert exr.read_bytes() == b"EXR-DATA"
    assert [e.key for e in cache.entries()] == [KEY] and leftovers(cache.root) == []


def test_nothing_visible_while_writing(tmp_path):
    cache = C.ReferenceCache(tmp_path)

    def write(path: Path):
        path.write_bytes(b"half")
        assert cache.get(KEY) is None and not cache.folder(KEY).exists()
        path.write_bytes(b"half and the rest")

    cache.put(KEY, write, PROV)
    assert cache.get(KEY).read_bytes() == b"half and the rest"


@pytest.mark.parametrize("damage", [
    lambda e: e.write_bytes(b"EXR-DATX"),                 # same size, different bytes
    lambda e: e.write_bytes(b"EXR"),                      # truncated
    lambda e: e.unlink(),                                 # EXR gone
    lambda e: (e.parent / "meta.json").unlink(),          # no provenance
    lambda e: (e.parent / "meta.json").write_text("{"),   # torn meta.json
    lambda e: (e.parent / "meta.json").write_text(json.dumps({"format": 1, "key": "cd" * 32})),
])
def test_corrupt_entry_is_a_miss_and_rendered_again(tmp_path, damage):
    cache = C.ReferenceCache(tmp_path)
    exr = cache.put(KEY, writer(b"EXR-DATA"), PROV)
    damage(exr)
    assert cache.get(KEY) is None
    assert not cache.folder(KEY).exists() and cache.discarded and cache.discarded[0][0] == KEY
    calls: list = []
    assert cache.put(KEY, writer(b"EXR-DATA", calls), PROV) == exr and len(calls) == 1
    assert cache.get(KEY) == exr and leftovers(tmp_path) == []


def test_put_replaces_a_corrupt_entry_directly(tmp_path):
    cache = C.ReferenceCache(tmp_path)
    exr = cache.put(KEY, writer(b"old"), PROV)
    exr.write_bytes(b"rot")
    assert cache.put(KEY, writer(b"new"), PROV).read_bytes() == b"new"


@pytest.mark.parametrize("exc", [RuntimeError("render failed"), KeyboardInterrupt()])
def test_writer_exception_leaves_no_entry_and_no_staging(tmp_path, exc):
    cache = C.ReferenceCache(tmp_path)

    def write(path: Path):
        path.write_bytes(b"partial")
        raise exc

    with pytest.raises(type(exc)):
        cache.put(KEY, write, PROV)
    assert cache.get(KEY) is None and not cache.folder(KEY).exists()
    assert list((tmp_path / ".staging").iterdir()) == []
    assert list(cache.entries()) == []


def test_writer_that_writes_nothing(tmp_path):
    cache = C.ReferenceCache(tmp_path)
    with pytest.raises(RuntimeError, match="wrote nothing"):
        cache.put(KEY, lambda p: None, PROV)
    assert list((tmp_path / ".staging").iterdir()) == [] and cache.get(KEY) is None


def test_bad_keys_and_reserved_provenance(tmp_path):
    cache = C.ReferenceCache(tmp_path)
    for bad in ("../../etc", "AB" * 32, "ab"):
        with pytest.raises(ValueError):
            cache.get(bad)
    with pytest.raises(ValueError, match="sha256"):
        cache.put(KEY, writer(b"x"), {"sha256": "0"})


def test_losing_a_publish_race_keeps_the_winner(tmp_path):
    """Without the lock (timeout 0, the lock is held), both render; the first rename wins."""
    cache = C.ReferenceCache(tmp_path, lock_timeout=0.0)

    def outer(path: Path):
        path.write_bytes(b"loser")
        cache.put(KEY, writer(b"winner"), PROV)  # finishes while the outer one is staged

    assert cache.put(KEY, outer, PROV).read_bytes() == b"winner"
    assert cache.get(KEY).read_bytes() == b"winner"
    assert list((tmp_path / ".staging").iterdir()) == [] and len(list(cache.entries())) == 1


def test_prune(tmp_path):
    cache = C.ReferenceCache(tmp_path)
    good = cache.put(KEY, writer(b"good"), PROV)
    bad_key = "cd" * 32
    cache.put(bad_key, writer(b"bad"), PROV).write_bytes(b"rot")
    stale = tmp_path / ".staging" / f"{KEY}.dead"
    stale.mkdir()
    old = time.time() - 3 * 86400
    os.utime(stale, (old, old))
    fresh = tmp_path / ".staging" / f"{bad_key}.killed"     # a kill -9 a moment ago: no writer holds its lock
    fresh.mkdir()
    assert cache.prune() == 2 and not stale.exists() and not fresh.exists()
    assert cache.folder(bad_key).exists()                   # not verified without verify=True
    assert cache.prune(verify=True) == 1
    assert cache.get(KEY) == good and not cache.folder(bad_key).exists()
    assert cache.prune(older_than=0.0) == 1 and cache.get(KEY) is None


# ---- two processes ---------------------------------------------------------------------------

def _put_in_process(root: str, tag: str, lock_timeout: float, barrier) -> None:
    cache = C.ReferenceCache(root, lock_timeout=lock_timeout)

    def write(path: Path):
        with open(Path(root) / "calls.log", "a") as log:
            log.write(tag + "\n")
        path.write_bytes(b"start-" + tag.encode())
        time.sleep(0.3)
        with open(path, "ab") as f:
            f.write(b"-end")

    barrier.wait(timeout=30)
    cache.put(KEY, write, {"writer": tag})


@pytest.mark.parametrize("lock_timeout", [60.0, 0.0], ids=["locked", "lock-timed-out"])
def test_two_processes_one_key(tmp_path, lock_timeout):
    ctx = multiprocessing.get_context("spawn")
    barrier = ctx.Barrier(2)
    procs = [ctx.Process(target=_put_in_process, args=(str(tmp_path), tag, lock_timeout, barrier))
             for tag in ("p1", "p2")]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    assert [p.exitcode for p in procs] == [0, 0]
    cache = C.ReferenceCache(tmp_path)
    entries = list(cache.entries())
    assert len(entries) == 1
    exr = cache.get(KEY)
    winner = entries[0].meta["writer"]
    assert exr.read_bytes() == f"start-{winner}-end".encode()
    assert list((tmp_path / ".staging").iterdir()) == []
    calls = (tmp_path / "calls.log").read_text().split()
    if lock_timeout > 0:
        assert calls == [winner]   # the second writer found the first one's entry
    else:
        assert sorted(calls) == ["p1", "p2"] or calls == [winner]


def test_fingerprint_accepts_comments_mitsuba_accepts(tmp_path):
    """Mitsuba's XML parser takes a comment holding "--" (Python's expat does not): the cache key
    of such a scene is computed (its bytes still enter the key, like any other byte)."""
    from localshade.reference.fingerprint import scene_files, scene_fingerprint
    (tmp_path / "mesh.ply").write_bytes(b"ply")
    body = '<scene version="3.0.0"><shape type="ply"><string name="filename" value="mesh.ply"/></shape></scene>'
    a = tmp_path / "s.xml"
    a.write_text('<?xml version="1.0"?>\n<!-- use --resolution to override -->\n' + body)
    key = scene_fingerprint(a)
    assert len(key) == 64 and [f.written for f in scene_files(a)] == ["s.xml", "mesh.ply"]
    a.write_text('<?xml version="1.0"?>\n<!-- another -- comment -->\n' + body)
    assert scene_fingerprint(a) != key


@pytest.mark.parametrize("where, file, expect", [
    ("file/sub", "file", "Not a directory"),
    ("c", "c/.staging", "is a file where the cache keeps a folder"),
    ("c", "c", "is a file, not a cache folder"),
], ids=["under-a-file", "staging-is-a-file", "cache-is-a-file"])
def test_unusable_cache_is_one_line_before_rendering(tmp_path, capsys, where, file, expect):
    """An unusable --cache is refused up front in one line (exit 2), not as one error per case."""
    from localshade.cli import main
    (tmp_path / file).parent.mkdir(parents=True, exist_ok=True)
    (tmp_path / file).write_text("x")
    suite = Path(__file__).resolve().parent / "data" / "check" / "suite_pass_fail.toml"
    rc = main(["check", str(suite), "--cache", str(tmp_path / where)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and expect in err[0] and "--cache" in err[0], err
