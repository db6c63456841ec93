"""The command line as a user runs it: outputs, exit codes, one-line errors, no partial files."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

SCENE = """<scene version="3.0.0">
  <sensor type="perspective">
    <float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
    <sampler type="independent"><integer name="sample_count" value="2"/></sampler>
    <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="16"/></film>
  </sensor>
  <shape type="sphere" id="ball">
    <bsdf type="{bsdf}" id="mat">{bsdf_params}</bsdf>
  </shape>
  <emitter type="point" id="bulb">
    <point name="position" x="2" y="2" z="4"/>
    <rgb name="intensity" value="{intensity}"/>
  </emitter>
  {extra}
</scene>
"""


def write_scene(path, bsdf="diffuse", bsdf_params='<rgb name="reflectance" value="0.5"/>', intensity="20", extra=""):
    path.write_text(SCENE.format(bsdf=bsdf, bsdf_params=bsdf_params, intensity=intensity, extra=extra))
    return path


def run_cli(*args):
    from localshade.cli import main
    return main([str(a) for a in args])


@pytest.fixture
def scene(tmp_path):
    return write_scene(tmp_path / "scene.xml")


def test_render_writes_layers(tmp_path, scene, capsys, mi):
    out = tmp_path / "local.exr"
    assert run_cli("render", scene, "-o", out, "--spp", 2, "--model", "textbook", "--per-light") == 0
    from localshade.io.exr import read_exr
    f = read_exr(out)
    for c in ("R", "G", "B", "A", "ambient.R", "diffuse.G", "specular.B", "albedo.R", "N.X", "P.Z", "Z",
              "light_bulb.R"):
        assert c in f.channels, c
    assert f.size == (24, 16)
    assert f.attributes["spp"] == 2 and "scene_sha256" in f.attributes
    assert "wrote" in capsys.readouterr().out


def test_render_overrides_resolution_and_set(tmp_path, scene, mi):
    out = tmp_path / "o.exr"
    assert run_cli("render", scene, "-o", out, "--resolution", "8x6", "--set", "specular=blinn",
                   "--set", "attenuation.bulb=1,0,0.5", "--shading", "phong") == 0
    from localshade.io.exr import read_exr
    f = read_exr(out)
    assert f.size == (8, 6)
    assert '"specular": "blinn"' in f.attributes["settings"]


def test_reference_and_compare(tmp_path, scene, mi):
    ref, loc = tmp_path / "ref.exr", tmp_path / "loc.exr"
    assert run_cli("reference", scene, "-o", ref) == 0
    assert run_cli("render", scene, "-o", loc, "--shadows") == 0
    from localshade.io.exr import read_exr
    r, l = read_exr(ref), read_exr(loc)
    assert "variance.R" in r.channels
    # one point light, diffuse: the physical local model with shadows is the reference
    assert np.abs(r.rgb - l.rgb).max() <= 1e-5
    js = tmp_path / "c.json"
    assert run_cli("compare", ref, loc, "--json", js) == 0
    import json
    m = json.loads(js.read_text())["metrics"]
    assert set(m) >= {"mae", "rmse", "relmse", "smape", "psnr", "max_abs", "p99_abs", "flip"}


def test_info_lists_mapping(scene, capsys, mi):
    assert run_cli("info", scene) == 0
    out = capsys.readouterr().out
    assert "bulb" in out and "point" in out and "ball" in out and "Kd = reflectance" in out


def test_ladder_exact_on_delta_lights(tmp_path, mi, capsys):
    s = write_scene(tmp_path / "p.xml", bsdf="phong",
                    bsdf_params='<rgb name="diffuse_reflectance" value="0.4"/><rgb name="specular_reflectance" value="0.3"/>'
                                '<float name="exponent" value="40"/>',
                    extra='<emitter type="directional" id="sun"><vector name="direction" x="-1" y="-1" z="-1"/>'
                          '<rgb name="irradiance" value="0.5"/></emitter>')
    js = tmp_path / "ladder.json"
    assert run_cli("ladder", s, "--json", js, "--expect-exact") == 0
    out = capsys.readouterr().out
    assert "textbook" in out and "+ shadows" in out and "exact" in out
    import json
    rungs = json.loads(js.read_text())["rungs"]
    assert rungs[0]["metrics"]["relmse"] > 1e-3     # the textbook model departs
    assert rungs[-1]["metrics"]["relmse"] <= 1e-6   # the physical one with shadows does not


# ---- bad input: one line, exit 2, no traceback, no partial output ------------------------------

BAD = {
    "missing scene": lambda d: ["render", d / "nope.xml", "-o", d / "o.exr"],
    "malformed xml": lambda d: ["render", _w(d / "bad.xml", "<scene version='3.0.0'><shape type="), "-o", d / "o.exr"],
    "truncated xml": lambda d: ["render", _w(d / "t.xml", SCENE[:200]), "-o", d / "o.exr"],
    "missing mesh": lambda d: ["render", _w(d / "m.xml", SCENE.format(bsdf="diffuse", bsdf_params="", intensity="1",
                                 extra='<shape type="ply"><string name="filename" value="gone.ply"/></shape>')), "-o", d / "o.exr"],
    "unsupported bsdf": lambda d: ["render", write_scene(d / "u.xml", bsdf="dielectric", bsdf_params=""), "-o", d / "o.exr"],
    "nan intensity": lambda d: ["render", write_scene(d / "n.xml", intensity="nan"), "-o", d / "o.exr"],
    "negative intensity": lambda d: ["render", write_scene(d / "neg.xml", intensity="-3"), "-o", d / "o.exr"],
    "negative exponent": lambda d: ["render", write_scene(d / "e.xml", bsdf="phong",
                                    bsdf_params='<float name="exponent" value="-5"/>'), "-o", d / "o.exr"],
    "infinite exponent": lambda d: ["render", write_scene(d / "ie.xml", bsdf="phong",
                                    bsdf_params='<float name="exponent" value="inf"/>'), "-o", d / "o.exr"],
    "negative cone angle": lambda d: ["render", _spot(d / "cone.xml", cutoff="-10"), "-o", d / "o.exr"],
    "nan cone angle": lambda d: ["render", _spot(d / "cone2.xml", beam="nan"), "-o", d / "o.exr"],
    "infinite cone angle": lambda d: ["render", _spot(d / "cone3.xml", cutoff="inf"), "-o", d / "o.exr"],
    "unsupported emitter": lambda d: ["render", _w(d / "proj.xml", SCENE.format(bsdf="diffuse", bsdf_params="", intensity="1",
                                      extra='<emitter type="projector" id="proj"><float name="scale" value="1"/></emitter>')),
                                      "-o", d / "o.exr"],
    "negative warn exponent": lambda d: ["render", write_scene(d / "we.xml"), "-o", d / "o.exr", "--set", "warn_exponent=-1"],
    "nan attenuation": lambda d: ["render", write_scene(d / "a.xml"), "-o", d / "o.exr", "--set", "attenuation=nan,0,1"],
    "zero spp": lambda d: ["render", write_scene(d / "z.xml"), "-o", d / "o.exr", "--spp", "0"],
    "zero resolution": lambda d: ["render", write_scene(d / "r.xml"), "-o", d / "o.exr", "--resolution", "0x10"],
    "huge render": lambda d: ["render", write_scene(d / "h.xml"), "-o", d / "o.exr", "--resolution", "60000x60000",
                              "--spp", "64"],
    "render beyond memory": lambda d: ["render", write_scene(d / "hm.xml"), "-o", d / "o.exr", "--resolution",
                                       "40000x30000"],
    "unknown setting": lambda d: ["render", write_scene(d / "k.xml"), "-o", d / "o.exr", "--set", "shadow=true"],
    "unwritable folder": lambda d: ["render", write_scene(d / "w.xml"), "-o", d / "no" / "such" / "o.exr"],
    "output is input": lambda d: ["render", write_scene(d / "same.xml"), "-o", d / "same.xml"],
    "no emitters": lambda d: ["render", _w(d / "ne.xml", SCENE.format(bsdf="diffuse", bsdf_params="", intensity="1",
                              extra="").split("<emitter")[0] + "</scene>"), "-o", d / "o.exr"],
    "no sensor": lambda d: ["render", _w(d / "ns.xml", "<scene version='3.0.0'><shape type='sphere'/>"
                            "<emitter type='point'><rgb name='intensity' value='1'/></emitter></scene>"), "-o", d / "o.exr"],
    "corrupt exr": lambda d: ["compare", _w(d / "c1.exr", "garbage"), _w(d / "c2.exr", "garbage"), "--json", d / "o.exr"],
}


def _spot(path, cutoff="30", beam="20"):
    text = SCENE.format(bsdf="diffuse", bsdf_params="", intensity="1", extra="")
    head, _, tail = text.partition('<emitter type="point" id="bulb">')
    tail = tail.partition("</emitter>")[2]
    spot = (f'<emitter type="spot" id="bulb"><float name="cutoff_angle" value="{cutoff}"/>'
            f'<float name="beam_width" value="{beam}"/><rgb name="intensity" value="5"/>'
            '<transform name="to_world"><lookat origin="0,0,4" target="0,0,0" up="0,1,0"/></transform></emitter>')
    return _w(path, head + spot + tail)


def _w(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input(case, tmp_path, capsys, mi):
    before = set(tmp_path.rglob("*"))
    args = BAD[case](tmp_path)
    before = set(tmp_path.rglob("*"))
    code = run_cli(*args)
    err = capsys.readouterr().err.strip()
    print(case, "→", err)
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("localshade: ")
    assert "Traceback" not in err
    assert set(tmp_path.rglob("*")) == before, "no output file may be left behind"


def test_bad_input_in_a_real_process(tmp_path):
    env = dict(os.environ)
    r = subprocess.run([sys.executable, "-m", "localshade", "render", str(tmp_path / "missing.xml"), "-o",
                        str(tmp_path / "o.exr")], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip() == f"localshade: {tmp_path / 'missing.xml'}: no such scene file"
    assert not (tmp_path / "o.exr").exists()


def test_mismatched_sizes(tmp_path, capsys, mi):
    from localshade.io.exr import write_exr
    from localshade.io.frame import Frame
    a, b = tmp_path / "a.exr", tmp_path / "b.exr"
    write_exr(a, Frame({c: np.zeros((4, 4), np.float32) for c in "RGB"}))
    write_exr(b, Frame({c: np.zeros((5, 4), np.float32) for c in "RGB"}))
    assert run_cli("compare", a, b) == 2
    err = capsys.readouterr().err
    assert "a.exr" in err or "b.exr" in err


def test_every_option_has_help_with_its_default():
    """#15 item 11: `ladder --help` had no text for most options, `--shading/--specular` and
    `--unsupported` did not say their default."""
    import argparse
    from localshade.cli import build_parser
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    missing = []
    for name, p in sub.choices.items():
        for a in p._actions:
            if not a.option_strings or a.dest == "help":
                continue
            if not a.help:
                missing.append(f"{name} {a.option_strings[0]}: no help")
            elif a.default not in (None, False, [], argparse.SUPPRESS) and "default" not in a.help:
                missing.append(f"{name} {a.option_strings[0]}: no default in {a.help!r}")
    assert missing == []
    helps = {a.option_strings[0]: a.help for a in sub.choices["render"]._actions if a.option_strings}
    assert "default" in helps["--shading"] and "default" in helps["--specular"] and "default" in helps["--unsupported"]


def test_greedy_options_leave_the_positionals(tmp_path):
    """#15 item 10: `compare --fail relmse=0.01 ref.exr local.exr` lost its positionals."""
    from localshade.cli import build_parser
    p = build_parser()
    a = p.parse_args(["compare", "--fail", "relmse=0.01", "rmse=2", "ref.exr", "t.exr"])
    assert (a.reference, a.test, a.fail) == ("ref.exr", "t.exr", ["relmse=0.01", "rmse=2"])
    a = p.parse_args(["compare", "--layers", "diffuse", "specular", "ref.exr", "t.exr", "--json", "x.json"])
    assert (a.reference, a.test, a.layers) == ("ref.exr", "t.exr", ["diffuse", "specular"])
    a = p.parse_args(["compare", "--layers", "ref.exr", "t.exr"])
    assert (a.reference, a.test, a.layers) == ("ref.exr", "t.exr", [])
    a = p.parse_args(["render", "s.xml", "--variant", "llvm_ad_rgb", "-o", "o.exr"])
    assert a.variant == "llvm_ad_rgb"
    a = p.parse_args(["--variant", "llvm_ad_rgb", "render", "s.xml", "-o", "o.exr"])
    assert a.variant == "llvm_ad_rgb"
