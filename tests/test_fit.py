"""``localshade fit``: AD gradients against finite differences, recovery of known parameters, the
fitted error below the mapped one, and the fitted EXR measuring what its JSON says."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import persp_sensor

PHONG_TRUE = {"kd": (0.5, 0.2, 0.1), "ks": (0.3, 0.25, 0.2), "exponent": 60.0}


def phong(kd=PHONG_TRUE["kd"], ks=PHONG_TRUE["ks"], n=PHONG_TRUE["exponent"]):
    return {"type": "phong", "diffuse_reflectance": {"type": "rgb", "value": list(kd)},
            "specular_reflectance": {"type": "rgb", "value": list(ks)}, "exponent": float(n)}


def roughplastic(alpha=0.15):
    return {"type": "roughplastic", "alpha": alpha, "diffuse_reflectance": {"type": "rgb", "value": [0.5, 0.2, 0.1]}}


def ball_scene(mi, bsdf, size=32):
    """A sphere lit by one point light from the upper right (the highlight well inside)."""
    return {"type": "scene", "sensor": persp_sensor(mi, size, fov=30),
            "ball": {"type": "sphere", "bsdf": bsdf},
            "bulb": {"type": "point", "position": [2, 2, 4], "intensity": {"type": "rgb", "value": 30.0}}}


def shadows_model():
    from localshade.local.config import apply_overrides, preset
    return apply_overrides(preset("physical"), ["shadows=true"])


def objective_for(mi, bsdf_ref, size=24):
    """The relMSE objective of a phong ball against the reference of ``bsdf_ref``."""
    from localshade.fit import Objective
    from localshade.measure.compare import compare_frames
    from localshade.local.render import render_local
    from localshade.reference.direct import render_reference
    from localshade.scene.loading import load_scene
    loaded = load_scene(ball_scene(mi, bsdf_ref, size))
    ref = render_reference(None, loaded=loaded)
    model = shadows_model()
    included = compare_frames(ref, render_local(None, model, loaded=loaded)).included
    return Objective(loaded, model, ref, included)


# ---- gradients ---------------------------------------------------------------------------------

def test_ad_gradients_match_central_differences(mi):
    """d relMSE / d(Kd, Ks, n) by reverse-mode AD against central differences of the same loss.

    Evaluated away from the optimum (reference: the true phong; test: Kd, Ks, n off) so every
    gradient is O(loss/parameter).  The loss is float32: steps h = 2 % of each value keep the
    difference quotient's round-off below 1e-4 relative; its truncation error is O(h²·L''').
    Stated agreement: 5e-3 relative per component (measured: <= 2e-5 for Kd, Ks; 7e-4 for n),
    and cosine(AD, FD) > 0.9999.
    """
    import drjit as dr
    obj = objective_for(mi, phong())
    x0 = {"kd": [0.4, 0.25, 0.12], "ks": [0.2, 0.3, 0.15], "n": 35.0}

    def tables(kd, ks, n):
        return mi.Color3f(*kd), mi.Color3f(*ks), mi.Float(n)

    def loss(kd, ks, n):
        return float(obj(*tables(kd, ks, n))[0])

    kd, ks, n = tables(x0["kd"], x0["ks"], x0["n"])
    dr.enable_grad(kd, ks, n)
    value = obj(kd, ks, n)
    dr.backward(value)
    ad = [float(dr.grad(kd)[c][0]) for c in range(3)] + [float(dr.grad(ks)[c][0]) for c in range(3)] + \
        [float(dr.grad(n)[0])]
    fd = []
    for which in range(7):
        def at(sign):
            kd_, ks_, n_ = list(x0["kd"]), list(x0["ks"]), x0["n"]
            if which < 3:
                h = 0.02 * kd_[which]
                kd_[which] += sign * h
            elif which < 6:
                h = 0.02 * ks_[which - 3]
                ks_[which - 3] += sign * h
            else:
                h = 0.02 * n_
                n_ += sign * h
            return loss(kd_, ks_, n_), h
        (lp, h), (lm, _) = at(+1), at(-1)
        fd.append((lp - lm) / (2 * h))
    names = ["Kd.r", "Kd.g", "Kd.b", "Ks.r", "Ks.g", "Ks.b", "n"]
    worst = 0.0
    for name, a, f in zip(names, ad, fd):
        rel = abs(a - f) / max(abs(f), 1e-30)
        worst = max(worst, rel)
        print(f"d loss/d {name}: AD {a:+.6e}  central FD {f:+.6e}  relative difference {rel:.2e}")
        assert rel < 5e-3, name
    cos = float(np.dot(ad, fd) / (np.linalg.norm(ad) * np.linalg.norm(fd)))
    print(f"loss {float(value[0]):.6e}; worst relative difference {worst:.2e}; cosine(AD, FD) = {cos:.8f}")
    assert cos > 0.9999


# ---- recovery and the fitted error --------------------------------------------------------------

def test_phong_recovers_exponent_and_ks_from_a_wrong_start(mi):
    """The reference is the phong BSDF, which the physical model with shadows reproduces exactly:
    from n = 15, Ks = 0.1 the fit must come back to n = 60, Ks = (0.3, 0.25, 0.2)."""
    from localshade.fit import fit_scene
    res = fit_scene(ball_scene(mi, phong()), shadows_model(), params="ks,exponent",
                    start=["exponent=15,ks=0.1"], iterations=150)
    got = res.materials["ball"]["fitted"]
    n_err = abs(got["exponent"] - PHONG_TRUE["exponent"]) / PHONG_TRUE["exponent"]
    ks_err = max(abs(a - b) / b for a, b in zip(got["ks"], PHONG_TRUE["ks"]))
    print(f"exponent {got['exponent']:.4f} (true 60, error {n_err:.2e}); Ks {got['ks']} (true {PHONG_TRUE['ks']}, "
          f"max error {ks_err:.2e}); loss {res.loss[0]:.3e} -> {min(res.loss):.3e}")
    assert n_err < 0.03 and ks_err < 0.03
    assert res.materials["ball"]["fitted"]["kd"] == res.materials["ball"]["mapped"]["kd"]  # not fitted
    assert res.fitted.metrics["relmse"] < 1e-5 < res.loss[0]


def test_intensity_scale_is_recovered(mi):
    """Lambert ball, exact model: a light started at half its intensity comes back to ×1."""
    from localshade.fit import fit_scene
    diffuse = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.6, 0.4, 0.2]}}
    res = fit_scene(ball_scene(mi, diffuse, 16), shadows_model(), params="intensity", start=["intensity=0.5"],
                    iterations=120)
    scale = res.lights["bulb"]["scale"]
    print(f"intensity scale {scale} (true 1); relMSE {res.mapped.metrics['relmse']:.2e} (start at 1) -> "
          f"{res.fitted.metrics['relmse']:.2e}")
    assert all(abs(s - 1) < 0.01 for s in scale)
    assert res.lights["bulb"]["fitted"] == pytest.approx([30.0 * s for s in scale])


def test_loss_at_the_start_is_the_mapped_relmse_and_the_render_path_is_render_local(mi):
    """With 0 iterations: the loss is compare_frames' relMSE of the mapped render (float32
    vs float64), and the fitted frame (render_with_parameters, mapped values) equals
    render_local bit for bit."""
    from localshade.fit import fit_scene
    res = fit_scene(ball_scene(mi, roughplastic()), shadows_model(), iterations=0)
    a, b = res.loss[0], res.mapped.metrics["relmse"]
    print(f"loss at start {a:.9e}, compare_frames relMSE {b:.9e}, relative {abs(a - b) / b:.1e}")
    assert abs(a - b) / b < 1e-5
    for k, v in res.mapped_frame.channels.items():
        assert np.array_equal(v, res.frame.channels[k]), k
    assert res.fitted.metrics["relmse"] == b


def test_cli_roughplastic_fit_below_mapped_and_exr_measures_what_the_json_says(mi, tmp_path):
    from localshade.cli import main
    from localshade.io.exr import read_exr
    from localshade.measure.compare import compare_frames
    from localshade.reference.direct import render_reference
    scene = tmp_path / "rp.xml"
    scene.write_text(ROUGHPLASTIC_XML)
    out, js = tmp_path / "fit.exr", tmp_path / "fit.json"
    rc = main(["fit", str(scene), "-o", str(out), "--json", str(js), "--shadows", "--iterations", "120",
               "--no-progress"])
    assert rc == 0
    data = json.loads(js.read_text())
    mapped, fitted = data["relmse"]["mapped"], data["relmse"]["fitted"]
    m = data["materials"]["ball"]
    print(f"roughplastic α=0.15: relMSE mapped {mapped:.4e} -> fitted {fitted:.4e} (×{fitted / mapped:.3f}); "
          f"n {m['mapped']['exponent']:.2f} -> {m['fitted']['exponent']:.2f}")
    assert fitted < 0.3 * mapped
    assert len(data["loss"]["curve"]) == 121 and data["loss"]["metric"]["eps"] == 1e-2
    assert set(data["metrics"]["mapped"]) >= {"mae", "rmse", "relmse", "smape", "psnr", "flip"}
    assert isinstance(data["departures"], list) and data["settings"]["iterations"] == 120
    # independently: a fresh reference render, the EXR read back, compare_frames
    ref = render_reference(str(scene))
    frame = read_exr(out)
    again = compare_frames(ref, frame).metrics["relmse"]
    print(f"EXR measured again: {again:.12e}; JSON: {fitted:.12e}")
    assert again == pytest.approx(fitted, rel=1e-9)
    prov = json.loads(frame.attributes["localshade:fitted"] if "localshade:fitted" in frame.attributes
                      else frame.attributes["fitted"])
    assert prov["materials"]["ball"]["exponent"] == pytest.approx(m["fitted"]["exponent"])
    assert frame.has_layer("specular") and frame.has_layer("diffuse")


ROUGHPLASTIC_XML = """<scene version="3.0.0">
  <sensor type="perspective"><float name="fov" value="30"/>
    <transform name="to_world"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
    <sampler type="stratified"><integer name="sample_count" value="1"/><boolean name="jitter" value="false"/></sampler>
    <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="32"/><rfilter type="box"/></film>
  </sensor>
  <shape type="sphere" id="ball"><bsdf type="roughplastic"><float name="alpha" value="0.15"/>
    <rgb name="diffuse_reflectance" value="0.5,0.2,0.1"/></bsdf></shape>
  <emitter type="point" id="bulb"><point name="position" x="2" y="2" z="4"/><rgb name="intensity" value="30"/></emitter>
</scene>
"""


# ---- ranges -------------------------------------------------------------------------------------

def test_energy_projection_hand_values(mi):
    import drjit as dr
    from localshade.fit.parameters import project_pair
    kd = mi.Float([0.5, 0.9, -0.5, 0.7, 0.3])
    ks = mi.Float([0.3, 0.5, 2.0, -0.2, 0.9])
    t = mi.Bool(True)
    a, b = project_pair(dr, kd, ks, t, t)
    want = [(0.5, 0.3), (0.7, 0.3), (0.0, 1.0), (0.7, 0.0), (0.2, 0.8)]
    got = list(zip(np.array(a).tolist(), np.array(b).tolist()))
    print("projected", got)
    assert np.allclose(got, want, atol=1e-6)
    a, b = project_pair(dr, mi.Float(0.6), mi.Float(0.7), mi.Bool(False), mi.Bool(True))  # Kd fixed
    assert float(a[0]) == pytest.approx(0.6) and float(b[0]) == pytest.approx(0.4)


def test_energy_conserving_fit_stays_in_range(mi):
    from localshade.fit import fit_scene
    bright = phong(kd=(0.8, 0.8, 0.8), ks=(0.6, 0.6, 0.6), n=20)   # Kd + Ks = 1.4: outside
    res = fit_scene(ball_scene(mi, bright, 16), shadows_model(), energy_conserving=True, iterations=30)
    f = res.materials["ball"]["fitted"]
    sums = [a + b for a, b in zip(f["kd"], f["ks"])]
    print("Kd + Ks after an energy-conserving fit:", sums)
    assert all(s <= 1 + 1e-6 for s in sums) and min(f["kd"] + f["ks"]) >= 0


# ---- bad input ------------------------------------------------------------------------------------

@pytest.mark.parametrize("argv, needle", [
    (["--materials", "nope"], "unknown material (shape) id 'nope'"),
    (["--params", "kd,shininess"], "unknown parameter 'shininess'"),
    (["--iterations", "-1"], "--iterations: must be >= 0"),
    (["--start", "exponent=0"], "log space"),
    (["--start", "wall.exponent=5"], "unknown material (shape) id"),
    (["--metric", "flip"], "has no gradient"),
])
def test_cli_bad_input_one_line_exit_2_no_output(mi, tmp_path, capsys, argv, needle):
    from localshade.cli import main
    scene = tmp_path / "rp.xml"
    scene.write_text(ROUGHPLASTIC_XML.replace('value="32"', 'value="8"'))
    out, js = tmp_path / "f.exr", tmp_path / "f.json"
    rc = main(["fit", str(scene), "-o", str(out), "--json", str(js), "--iterations", "2", "--no-progress"] + argv)
    err = capsys.readouterr().err.strip()
    print(err)
    assert rc == 2 and needle in err and len(err.splitlines()) == 1
    assert not out.exists() and not js.exists()


def test_nothing_to_fit_is_an_input_error(mi):
    from localshade.errors import InputError
    from localshade.fit import fit_scene
    scene = ball_scene(mi, {"type": "dielectric"}, 8)
    with pytest.raises(InputError, match="nothing to fit"):
        fit_scene(scene, shadows_model(), unsupported="mask", iterations=1)


def test_fit_cell_reports_mapped_and_fitted_side_by_side(mi):
    from localshade.fit import fit_cell
    from localshade.reference.direct import render_reference
    scene = ball_scene(mi, roughplastic(0.3), 16)
    ref = render_reference(scene)
    out = fit_cell({"hash": "x", "scene": scene, "params": [], "model": shadows_model(), "spp": None, "seed": 0,
                    "resolution": None, "unsupported": "error", "layers": [], "fit": {"iterations": 60}},
                   {"reference": ref, "noise": None})
    r = out["relmse"]
    print(f"fit cell: relMSE mapped {r['mapped']:.4e}, fitted {r['fitted']:.4e}")
    assert r["fitted"] < r["mapped"]
    assert out["comparison"]["metrics"]["relmse"] == r["mapped"]
    assert out["fitted_comparison"]["metrics"]["relmse"] == r["fitted"]
    assert math.isfinite(out["fit"]["materials"]["ball"]["fitted"]["exponent"])


def test_materials_are_fitted_separately_and_an_unseen_one_is_flagged(mi):
    """Two visible balls with different true exponents, one ball behind the camera: each
    visible one recovers its own n; the unseen one keeps its mapped values and is flagged."""
    from localshade.fit import fit_scene
    T = mi.ScalarTransform4f
    scene = {"type": "scene", "sensor": persp_sensor(mi, 32, fov=45),
             "left": {"type": "sphere", "to_world": T().translate([-1.1, 0, 0]), "bsdf": phong(n=20)},
             "right": {"type": "sphere", "to_world": T().translate([1.1, 0, 0]), "bsdf": phong(n=120)},
             "hidden": {"type": "sphere", "to_world": T().translate([0, 0, 9]), "bsdf": phong(n=50)},
             "bulb": {"type": "point", "position": [0, 2, 4], "intensity": {"type": "rgb", "value": 40.0}}}
    res = fit_scene(scene, shadows_model(), params="exponent", materials=["left", "right", "hidden"],
                    start=["exponent=60"], iterations=150)
    got = {k: v["fitted"]["exponent"] for k, v in res.materials.items()}
    print("fitted exponents", got, "influences", {k: v["influences_loss"] for k, v in res.materials.items()})
    assert got["left"] == pytest.approx(20, rel=0.03) and got["right"] == pytest.approx(120, rel=0.03)
    assert res.materials["hidden"]["influences_loss"] is False and res.materials["left"]["influences_loss"] is True
    assert got["hidden"] == pytest.approx(60)   # started at 60, never moved


def test_progress_one_line_per_ten_percent_when_not_a_tty(capsys):
    from localshade.cli.fit import _Progress
    p = _Progress(tty=False)
    for i in range(0, 51):
        p(i, 50, 1.0 / (i + 1))
    lines = capsys.readouterr().err.strip().splitlines()
    print(lines)
    assert len(lines) == 10 and lines[0].startswith("fit: 10% (iteration 5/50)") and "100%" in lines[-1]
