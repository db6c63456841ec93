"""Hardening: fuzzed EXR input, determinism across processes, Ctrl-C leaves nothing behind."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from conftest import interrupt_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from localshade.errors import InputError
from localshade.io.exr import read_exr, write_exr
from localshade.io.frame import Frame


@pytest.fixture(scope="module")
def good_exr(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    rng = np.random.default_rng(0)
    f = Frame({})
    f.set_layer("", rng.random((24, 20, 4), dtype=np.float32), ("R", "G", "B", "A"))
    f.set_layer("diffuse", rng.random((24, 20, 3), dtype=np.float32), ("R", "G", "B"))
    f.attributes["spp"] = 3
    out = d / "good.exr"
    write_exr(out, f, compression="zip")
    return out.read_bytes()


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(min_value=0, max_value=4000),
       flips=st.lists(st.tuples(st.integers(min_value=0, max_value=4000), st.integers(min_value=1, max_value=255)),
                      max_size=12))
def test_exr_reader_fuzz(good_exr, tmp_path_factory, cut, flips):
    """Truncated and garbled files: a clean InputError or a well-formed Frame, nothing else."""
    data = bytearray(good_exr[: max(1, len(good_exr) - cut)] if cut % 3 else good_exr)
    for pos, x in flips:
        if pos < len(data):
            data[pos] ^= x
    path = tmp_path_factory.mktemp("f") / "x.exr"
    path.write_bytes(bytes(data))
    try:
        f = read_exr(path)
    except InputError as e:
        assert str(path) in str(e) and "\n" not in str(e)
    else:
        w, h = f.size
        assert w > 0 and h > 0
        assert all(v.dtype == np.float32 and v.shape == (h, w) for v in f.channels.values())


SCRIPT = textwrap.dedent("""
    import sys, hashlib, json
    import localshade
    mi = localshade.init("llvm_ad_rgb")
    from localshade.local.config import PHYSICAL
    from localshade.local.render import render_local
    from localshade.reference.direct import render_reference
    scene = {"type": "scene",
             "sensor": {"type": "perspective", "fov": 40,
                        "to_world": mi.ScalarTransform4f().look_at(origin=[0, -3, 2], target=[0, 0, 0], up=[0, 0, 1]),
                        "film": {"type": "hdrfilm", "width": 32, "height": 24},
                        "sampler": {"type": "independent", "sample_count": 4}},
             "ball": {"type": "sphere", "bsdf": {"type": "phong", "exponent": 50.0}},
             "a": {"type": "point", "position": [1, -1, 2], "intensity": {"type": "rgb", "value": 5}},
             "b": {"type": "point", "position": [-1, -1, 2], "intensity": {"type": "rgb", "value": 5}}}
    h = {}
    for seed in (0, 1):
        loc = render_local(scene, PHYSICAL, seed=seed)
        ref = render_reference(scene, seed=seed)
        h[seed] = [hashlib.sha256(b"".join(v.tobytes() for v in f.channels.values())).hexdigest() for f in (loc, ref)]
    again = render_local(scene, PHYSICAL, seed=0)
    h["again"] = hashlib.sha256(b"".join(v.tobytes() for v in again.channels.values())).hexdigest()
    print(json.dumps(h))
""")


def test_bit_identical_across_processes(tmp_path):
    outs = []
    for _ in range(2):
        r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        outs.append(json.loads(r.stdout.strip().splitlines()[-1]))
    a, b = outs
    print(a)
    assert a == b                              # across processes
    assert a["again"] == a["0"][0]             # within one process
    assert a["0"] != a["1"]                    # and the seed matters


@pytest.mark.slow
def test_ctrl_c_leaves_no_partial_file(tmp_path):
    scene = tmp_path / "big.xml"
    scene.write_text("""<scene version="3.0.0">
      <sensor type="perspective"><float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="4096"/></sampler>
        <film type="hdrfilm"><integer name="width" value="1024"/><integer name="height" value="1024"/></film>
      </sensor>
      <shape type="sphere"><bsdf type="diffuse"/></shape>
      <emitter type="point"><point name="position" x="1" y="1" z="3"/><rgb name="intensity" value="10"/></emitter>
    </scene>""")
    out = tmp_path / "o.exr"
    p = subprocess.Popen([sys.executable, "-m", "localshade", "render", str(scene), "-o", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(6)
    p.send_signal(signal.SIGINT)
    try:
        _, err = p.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        p.kill()
        raise
    assert p.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["big.xml"]


BIG_SCENE = """<scene version="3.0.0">
  <sensor type="perspective"><float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
    <sampler type="independent"><integer name="sample_count" value="4096"/></sampler>
    <film type="hdrfilm"><integer name="width" value="1024"/><integer name="height" value="1024"/></film>
  </sensor>
  <shape type="sphere" id="ball"><bsdf type="diffuse"/></shape>
  <emitter type="point" id="bulb"><point name="position" x="1" y="1" z="3"/><rgb name="intensity" value="10"/></emitter>
</scene>"""


def _interrupt(args, cwd, wait=6.0):
    return interrupt_cli(args, cwd, wait)


def _partial_files(root):
    return [p for p in root.rglob("*") if p.is_file() and (".tmp" in p.name or p.name.startswith("."))
            and ".locks" not in p.parts]


@pytest.mark.slow
def test_ctrl_c_during_check(tmp_path):
    (tmp_path / "big.xml").write_text(BIG_SCENE)
    (tmp_path / "suite.toml").write_text('[[case]]\nname = "big"\nscene = "big.xml"\n[case.fail]\nrelmse = 1\n')
    code, err = _interrupt(["check", "suite.toml", "--json", "out.json", "--junit", "out.xml", "--cache", "cache"],
                           tmp_path)
    assert code == 130, err
    assert not (tmp_path / "out.json").exists() and not (tmp_path / "out.xml").exists()
    assert _partial_files(tmp_path) == []
    cache = tmp_path / "cache"
    assert not cache.exists() or not list(cache.glob("??/*/reference.exr"))


@pytest.mark.slow
def test_ctrl_c_during_study(tmp_path):
    (tmp_path / "big.xml").write_text(BIG_SCENE)
    (tmp_path / "s.toml").write_text('[study]\nname = "big"\nscenes = ["big.xml"]\n[grid]\nmodel = ["textbook", "physical"]\n')
    code, err = _interrupt(["study", "s.toml", "--out", "out"], tmp_path)
    assert code == 130, err
    assert _partial_files(tmp_path) == []


@settings(max_examples=300, deadline=None)
@given(w=st.integers(1, 4096), h=st.integers(1, 4096), spp=st.integers(1, 1 << 20),
       sampler=st.sampled_from(["IndependentSampler", "StratifiedSampler", "LowDiscrepancySampler",
                                "MultijitterSampler"]))
def test_pass_schedule_keeps_each_pixel_in_one_block(w, h, spp, sampler):
    """Every pass fits the pass budget, keeps each pixel's samples inside one Dr.Jit LLVM block
    (its count divides the block, or the pass is one block), is a count the sampler keeps, and
    the passes add up to spp — the conditions of a bit-for-bit repeatable render."""
    from localshade.local.render import LLVM_BLOCK, SAMPLES_PER_PASS, _sampler_takes, pass_schedule
    sched = pass_schedule((w, h), spp, sampler=sampler)
    assert sum(sched) == spp
    cap = 1
    while cap * 4 <= min(SAMPLES_PER_PASS // (w * h), LLVM_BLOCK):
        cap *= 4
    assert len(sched) <= spp // cap + 3 * 10 + 1          # full passes, then at most 3 per power of 4
    for s in sched:
        assert w * h * s <= max(SAMPLES_PER_PASS, w * h)
        assert LLVM_BLOCK % s == 0 or w * h * s <= LLVM_BLOCK
        assert len(sched) == 1 or _sampler_takes(sampler, s)


def test_pass_seeds_fit_32_bits_and_differ():
    from localshade.limits import MAX_SEED
    from localshade.local.render import pass_seed
    seeds = [pass_seed(MAX_SEED, i) for i in range(1 << 12)] + [pass_seed(MAX_SEED, (1 << 20) - 1)]
    assert all(0 <= s < 1 << 32 for s in seeds)
    assert len(set(seeds)) == len(seeds)
    assert pass_seed(7, 0) == 7 and pass_seed(0, 1) == 1_000_003       # unchanged where it fitted
