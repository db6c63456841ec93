"""Frame comparisons, error maps and the ``localshade compare`` command."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from localshade.measure import compare as C
from localshade.measure import metrics as M
from localshade.cli import main
from localshade.errors import InputError
from localshade.io.exr import read_exr, write_exr
from localshade.io.frame import Frame

H, W = 12, 16
REPO = Path(__file__).resolve().parents[1]


def make_frame(seed=0, *, bump=0.0, alpha=None, unsupported=None, layers=("diffuse", "specular"),
               extra=True, size=(H, W), source=None) -> Frame:
    """A small frame: a ramp beauty, layers that sum to it, N and depth; ``bump`` adds to a block."""
    h, w = size
    rng = np.random.default_rng(seed)
    ramp = np.linspace(0.1, 2.0, w)[None, :] * np.ones((h, 1))
    rgb = np.stack([ramp * s for s in (1.0, 0.8, 0.6)], -1) + 0.01 * rng.random((h, w, 3))
    rgb[2:5, 3:7, 0] += bump
    f = Frame({})
    f.set_layer("", rgb, ("R", "G", "B"))
    f.channels["A"] = np.ones((h, w), np.float32) if alpha is None else np.asarray(alpha, np.float32)
    for i, name in enumerate(layers):
        f.set_layer(name, rgb * (0.5 if i == 0 else 0.5), ("R", "G", "B"))
    if extra:
        f.set_layer("N", np.dstack([np.zeros((h, w)), np.zeros((h, w)), np.ones((h, w))]), ("X", "Y", "Z"))
        f.set_layer("depth", np.full((h, w), 3.0), ("Z",))
    if unsupported is not None:
        f.channels["mask.Y"] = np.asarray(unsupported, np.float32)
    if source:
        f.attributes["source"] = source
    return f


# ---- compare_frames --------------------------------------------------------------------------------

def test_identical_frames():
    f = make_frame()
    cmp = C.compare_frames(f, f.copy())
    assert list(cmp.metrics) == list(C.METRIC_KEYS)
    for k in ("mae", "rmse", "relmse", "smape", "max_abs", "p99_abs", "flip"):
        assert cmp.metrics[k] == 0.0, k
    assert cmp.metrics["psnr"] == math.inf
    assert set(cmp.layers) == {"diffuse", "specular"}            # N and depth skipped by default
    assert "flip" not in cmp.layers["diffuse"]
    assert cmp.mask.compared == H * W and cmp.mask.excluded_fraction == 0.0


def test_metric_values_match_metrics_module():
    r, t = make_frame(), make_frame(bump=1.0)
    cmp = C.compare_frames(r, t, relmse_eps=0.05)
    assert cmp.metrics["mae"] == pytest.approx(M.mae(r.rgb, t.rgb))
    assert cmp.metrics["relmse"] == pytest.approx(M.relmse(r.rgb, t.rgb, eps=0.05))
    assert cmp.metrics["psnr"] == pytest.approx(M.psnr(r.rgb, t.rgb))
    assert cmp.metrics["flip"] > 0
    assert cmp.layers["diffuse"]["max_abs"] == pytest.approx(0.5, rel=1e-6)
    assert cmp.parameters["relmse_eps"] == 0.05
    assert cmp.parameters["psnr_peak"]["beauty"] == pytest.approx(float(r.rgb.max()))
    assert cmp.parameters["psnr_peak"]["diffuse"] == pytest.approx(float(r.rgb.max()) / 2)
    f = cmp.parameters["flip"]
    assert {"start_exposure", "stop_exposure", "num_exposures", "ppd", "tonemapper"} <= set(f)
    assert cmp.flip_map.shape == (H, W)


def test_pinned_parameters_are_recorded():
    cmp = C.compare_frames(make_frame(), make_frame(bump=0.5), psnr_peak=4.0, flip_exposures=(-1.0, 2.0))
    assert cmp.parameters["psnr_peak"] == {"beauty": 4.0, "diffuse": 4.0, "specular": 4.0}
    assert cmp.parameters["psnr_peak_rule"] == "given"
    assert (cmp.parameters["flip"]["start_exposure"], cmp.parameters["flip"]["stop_exposure"]) == (-1.0, 2.0)


def test_layers_explicit_and_skipped():
    r = make_frame(layers=("diffuse", "albedo"))
    t = make_frame(layers=("diffuse",))
    cmp = C.compare_frames(r, t)
    assert set(cmp.layers) == {"diffuse"}
    assert "albedo" in cmp.skipped and "reference" in cmp.skipped["albedo"]
    cmp = C.compare_frames(r, t, layers=["N", "depth"])
    assert set(cmp.layers) == {"N", "depth"}
    assert C.compare_frames(r, t, layers=[]).layers == {}
    with pytest.raises(InputError, match="albedo"):
        C.compare_frames(r, t, layers=["albedo"])


def test_light_layers_compared_by_default():
    r = make_frame(layers=("diffuse", "light_key"))
    cmp = C.compare_frames(r, r.copy())
    assert "light_key" in cmp.layers


def test_coverage_mask_excludes_background():
    alpha = np.ones((H, W))
    alpha[:, :4] = 0.0                    # background
    alpha[:, 4] = 0.6                     # partly covered edge: kept
    r = make_frame(alpha=alpha)
    t = make_frame(alpha=alpha)
    t.channels["R"][:, :4] += 50.0        # huge error, but in the background
    cmp = C.compare_frames(r, t)
    assert cmp.metrics["max_abs"] == 0.0 and cmp.metrics["flip"] == 0.0
    assert cmp.mask.reasons["coverage"] == 4 * H
    assert cmp.mask.compared == (W - 4) * H
    assert cmp.mask.excluded_fraction == pytest.approx(4 / W)
    off = C.compare_frames(r, t, coverage=None)
    assert off.metrics["max_abs"] == pytest.approx(50.0, rel=1e-5)


def test_coverage_of_either_frame_counts():
    alpha = np.ones((H, W))
    alpha[0, 0] = 0.0
    cmp = C.compare_frames(make_frame(), make_frame(alpha=alpha))
    assert cmp.mask.reasons["coverage"] == 1


def test_unsupported_mask_from_either_frame_excludes():
    uns = np.zeros((H, W))
    uns[2:5, 3:7] = 0.25                  # any unsupported sample excludes the pixel
    t = make_frame(bump=3.0, unsupported=uns)
    cmp = C.compare_frames(make_frame(), t)
    assert cmp.metrics["max_abs"] < 0.02
    assert cmp.mask.reasons["unsupported"] == 12
    cmp2 = C.compare_frames(make_frame(unsupported=uns), make_frame(bump=3.0))
    assert cmp2.mask.reasons["unsupported"] == 12


def test_user_mask_and_all_excluded():
    mask = np.ones((H, W), bool)
    mask[2:5, 3:7] = False
    cmp = C.compare_frames(make_frame(), make_frame(bump=3.0), mask=mask)
    assert cmp.metrics["max_abs"] < 0.02 and cmp.mask.reasons["user"] == 12
    with pytest.raises(InputError, match="no pixel left"):
        C.compare_frames(make_frame(), make_frame(), mask=np.zeros((H, W), bool))
    with pytest.raises(InputError, match="boolean"):
        C.compare_frames(make_frame(), make_frame(), mask=np.ones((H, W)))


def test_size_mismatch_names_both_files():
    r = make_frame(source="ref.exr")
    t = make_frame(size=(H, W + 2), source="local.exr")
    with pytest.raises(InputError) as exc:
        C.compare_frames(r, t)
    msg = str(exc.value)
    assert "ref.exr" in msg and "local.exr" in msg and f"{W}×{H}" in msg and f"{W + 2}×{H}" in msg


def test_channel_mismatch_in_a_layer():
    r = make_frame(source="ref.exr")
    t = make_frame(layers=(), source="local.exr")
    t.set_layer("diffuse", np.ones((H, W)), ("Y",))
    with pytest.raises(InputError, match="channels"):
        C.compare_frames(r, t)


def test_missing_beauty_is_an_input_error():
    t = Frame({"diffuse.R": np.zeros((H, W), np.float32)}, {"source": "x.exr"})
    with pytest.raises(InputError, match="x.exr.*beauty"):
        C.compare_frames(make_frame(), t)


def test_non_finite_test_is_an_input_error():
    t = make_frame(source="local.exr")
    t.channels["G"][1, 1] = np.nan
    with pytest.raises(InputError, match="local.exr.*NaN"):
        C.compare_frames(make_frame(), t)


def test_black_specular_layer_has_undefined_psnr_not_an_error():
    r = make_frame()
    t = make_frame()
    r.set_layer("specular", np.zeros((H, W, 3)), ("R", "G", "B"))
    t.set_layer("specular", np.full((H, W, 3), 0.1), ("R", "G", "B"))
    cmp = C.compare_frames(r, t)
    assert math.isnan(cmp.layers["specular"]["psnr"])
    assert cmp.parameters["psnr_peak"]["specular"] is None


def test_noise_floor_uses_the_same_parameters():
    ref, ref2, test = make_frame(0), make_frame(1), make_frame(0, bump=1.0)
    cmp = C.compare_frames(ref, test, noise_floor=ref2)
    nf = cmp.noise_floor
    assert nf is not None and 0 < nf.metrics["rmse"] < cmp.metrics["rmse"]
    assert nf.parameters["psnr_peak"] == cmp.parameters["psnr_peak"]
    for k in ("start_exposure", "stop_exposure", "num_exposures"):
        assert nf.parameters["flip"][k] == cmp.parameters["flip"][k]
    assert set(nf.layers) == set(cmp.layers)
    assert cmp.below_noise_floor("rmse", nf.metrics["rmse"] / 2) is True
    assert cmp.below_noise_floor("rmse", cmp.metrics["rmse"]) is False
    assert cmp.below_noise_floor("psnr", nf.metrics["psnr"] + 1) is True
    direct = C.noise_floor(ref, ref2)
    assert isinstance(direct, C.Comparison)
    assert direct.metrics["mae"] == pytest.approx(nf.metrics["mae"])


def test_to_json_structure():
    cmp = C.compare_frames(make_frame(), make_frame(bump=0.5), noise_floor=make_frame(2), fail_tol=(0.01, 0.01))
    d = json.loads(cmp.to_json())
    assert set(C.METRIC_KEYS) <= set(d["metrics"]) and "fail_fraction" in d["metrics"]
    assert set(d["layers"]) == {"diffuse", "specular"}
    assert set(d["noise_floor"]["metrics"]) == set(d["metrics"])
    assert {"relmse_eps", "psnr_peak", "flip"} <= set(d["parameters"])
    assert {"pixels", "compared", "excluded_fraction", "reasons"} <= set(d["mask"])
    same = json.loads(C.compare_frames(make_frame(), make_frame()).to_json())
    assert same["metrics"]["psnr"] == "inf" and float(same["metrics"]["psnr"]) == math.inf


# ---- error maps ------------------------------------------------------------------------------------

def test_error_maps():
    r, t = make_frame(), make_frame(bump=1.0)
    a = C.error_map(r, t, "abs")
    assert a.shape == (H, W) and a.dtype == np.float32
    assert a.mean() == pytest.approx(M.mae(r.rgb, t.rgb), rel=1e-5)
    rel = C.error_map(r, t, "relmse")
    assert rel.mean() == pytest.approx(M.relmse(r.rgb, t.rgb), rel=1e-5)
    f = C.error_map(r, t, "flip")
    assert f.max() > 0 and f.max() <= 1
    assert C.error_map(r, t, "rel")[3, 4] > 0
    mask = np.ones((H, W), bool)
    mask[3, 4] = False
    assert C.error_map(r, t, "abs", mask=mask)[3, 4] == 0.0
    with pytest.raises(ValueError, match="abs, rel, relmse, flip"):
        C.error_map(r, t, "ssim")


def test_write_error_exr_roundtrip(tmp_path):
    e = np.arange(H * W, dtype=np.float32).reshape(H, W)
    path = tmp_path / "err.exr"
    C.write_error_exr(path, e, flip=e / e.max(), excluded=np.zeros((H, W)), attributes={"error": "|t-r|"})
    fr = read_exr(path)
    assert {"error.Y", "flip.Y", "excluded.Y"} <= set(fr.channels)
    np.testing.assert_array_equal(fr.channels["error.Y"], e)
    import OpenEXR
    with OpenEXR.File(str(path)) as f:
        header = dict(f.header())     # (copy inside: OpenEXR clears the header on close)
    assert header["localshade:error"] == "|t-r|"


def test_write_error_png(tmp_path):
    e = np.zeros((H, W), np.float32)
    e[3, 3] = 2.0
    path = tmp_path / "err.png"
    vmax = C.write_error_png(path, e, label="|t − r|")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert vmax > 0
    assert C.write_error_png(path, e, vmax=1.0) == 1.0
    assert C.write_error_png(path, np.zeros((H, W))) == 1.0           # all-zero map still drawn
    assert sorted(p.name for p in tmp_path.iterdir()) == ["err.png"]   # no temporary left over


# ---- CLI ------------------------------------------------------------------------------------------

@pytest.fixture
def exrs(tmp_path):
    paths = {}
    for name, fr in (("ref", make_frame(0)), ("ref2", make_frame(1)), ("test", make_frame(0, bump=1.0)),
                     ("small", make_frame(size=(4, 4)))):
        paths[name] = tmp_path / f"{name}.exr"
        write_exr(paths[name], fr)
    (tmp_path / "corrupt.exr").write_bytes(b"not an exr at all")
    paths["corrupt"] = tmp_path / "corrupt.exr"
    return paths


def _listing(folder):
    return sorted(p.name for p in folder.iterdir())


def test_cli_writes_json_and_maps(exrs, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    rc = main(["compare", str(exrs["ref"]), str(exrs["test"]), "--json", str(out / "c.json"),
               "--error-map", str(out / "e.exr"), "--png", str(out / "e.png"), "--eps", "0.02",
               "--noise-floor", str(exrs["ref2"])])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "relmse" in printed and "ε = 0.02" in printed and "flip" in printed
    d = json.loads((out / "c.json").read_text())
    assert set(C.METRIC_KEYS) <= set(d["metrics"])
    assert d["parameters"]["relmse_eps"] == 0.02
    assert d["noise_floor"] is not None
    assert d["reference"] == str(exrs["ref"])
    e = read_exr(out / "e.exr")
    assert {"error.Y", "flip.Y", "relmse.Y", "excluded.Y"} <= set(e.channels)
    assert (out / "e.png").read_bytes()[:4] == b"\x89PNG"
    assert _listing(out) == ["c.json", "e.exr", "e.png"]


def test_cli_fail_limits(exrs, capsys):
    args = ["compare", str(exrs["ref"]), str(exrs["test"])]
    assert main(args + ["--fail", "rmse=100", "psnr=1"]) == 0
    assert main(args + ["--fail", "rmse=1e-6"]) == 1
    out = capsys.readouterr().out
    assert "FAIL" in out and "rmse" in out
    assert main(args + ["--fail", "psnr=200"]) == 1            # psnr fails when below its limit
    assert main(args + ["--fail", "diffuse.mae=10"]) == 0
    assert main(args + ["--tol", "0.01", "0.01", "--fail", "fail_fraction=0.5"]) == 0
    assert main(args + ["--tol", "0", "0", "--fail", "fail_fraction=0.01"]) == 1


def test_cli_noise_floor_note(exrs, capsys):
    rc = main(["compare", str(exrs["ref"]), str(exrs["test"]), "--noise-floor", str(exrs["ref2"]),
               "--fail", "mae=1e-9"])
    assert rc == 1
    assert "noise floor" in capsys.readouterr().out


@pytest.mark.parametrize("case", ["missing", "corrupt", "size", "same_output", "no_folder", "bad_fail",
                                  "missing_layer", "bad_exposures"])
def test_cli_bad_input_exits_2_without_output(exrs, tmp_path, capsys, case):
    ref, test = str(exrs["ref"]), str(exrs["test"])
    json_out = tmp_path / "ok.json"
    png_out = tmp_path / "ok.png"
    extra = ["--json", str(json_out), "--png", str(png_out)]
    args = {
        "missing": [ref, str(tmp_path / "nope.exr")] + extra,
        "corrupt": [ref, str(exrs["corrupt"])] + extra,
        "size": [ref, str(exrs["small"])] + extra,
        "same_output": [ref, test, "--json", str(json_out), "--error-map", test],
        "no_folder": [ref, test, "--json", str(json_out), "--png", str(tmp_path / "nodir" / "x.png")],
        "bad_fail": [ref, test, "--fail", "rmse<3"] + extra,
        "missing_layer": [ref, test, "--layers", "albedo"] + extra,
        "bad_exposures": [ref, test, "--exposures", "3", "1"] + extra,
    }[case]
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    rc = main(["compare"] + args)
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("localshade: ") and "Traceback" not in err and err.count("\n") == 1
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    assert after == before            # nothing written, inputs untouched
    if case == "size":
        assert "small.exr" in err and "ref.exr" in err


def test_cli_subprocess_exit_codes(exrs, tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    cmd = [sys.executable, "-m", "localshade", "compare"]
    ok = subprocess.run(cmd + [str(exrs["ref"]), str(exrs["ref"]), "--json", str(tmp_path / "c.json")],
                        capture_output=True, text=True, env=env, cwd=REPO)
    assert ok.returncode == 0, ok.stderr
    assert json.loads((tmp_path / "c.json").read_text())["metrics"]["psnr"] == "inf"
    bad = subprocess.run(cmd + [str(exrs["ref"]), str(exrs["corrupt"])], capture_output=True, text=True,
                         env=env, cwd=REPO)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "corrupt.exr" in bad.stderr


@pytest.mark.parametrize("spec, word", [("relmse=inf", "infinite"), ("psnr=-inf", "infinite"),
                                        ("rmse=-0.1", "negative"), ("mae=nan", "NaN")])
def test_cli_fail_limit_must_be_finite_and_non_negative(exrs, tmp_path, capsys, spec, word):
    """#11: ``--fail relmse=inf`` would pass everything; negative and NaN limits nothing."""
    js = tmp_path / "c.json"
    rc = main(["compare", str(exrs["ref"]), str(exrs["test"]), "--fail", spec, "--json", str(js)])
    err = capsys.readouterr().err
    print(err)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and word in err and "Traceback" not in err
    assert not js.exists()
