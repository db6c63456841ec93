"""Runtime set-up: libLLVM discovery and variant selection, with clear errors."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from localshade import runtime
from localshade.errors import RuntimeSetupError


def test_old_llvm_is_refused_with_what_was_tried(monkeypatch):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    monkeypatch.setattr(runtime, "_wheel_candidates", lambda: [])
    monkeypatch.setattr(runtime, "_system_candidates",
                        lambda: ["/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1", "/usr/lib/llvm-14/lib/libLLVM-14.so"])
    with pytest.raises(RuntimeSetupError) as e:
        runtime.ensure_libllvm()
    msg = str(e.value)
    assert "LLVM 15 is too old" in msg and "LLVM 14 is too old" in msg and "karellen-llvm-core" in msg


def test_user_path_wins_and_missing_user_path_is_reported(monkeypatch, tmp_path):
    lib = tmp_path / "libLLVM.so.18"
    lib.write_bytes(b"")
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(lib))
    assert runtime.ensure_libllvm() == str(lib)
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(tmp_path / "gone.so"))
    monkeypatch.setattr(runtime, "_wheel_candidates", lambda: [])
    monkeypatch.setattr(runtime, "_system_candidates", lambda: [])
    with pytest.raises(RuntimeSetupError, match="gone.so: no such file"):
        runtime.ensure_libllvm()


def test_the_wheel_library_is_found():
    cands = runtime._wheel_candidates()
    assert cands and all(runtime._llvm_major(os.path.realpath(c)) >= runtime.MIN_LLVM for c in cands)


@pytest.mark.parametrize("variant, ok", [("auto", True), ("llvm_ad_rgb", True), ("scalar_rgb", False),
                                         ("nonsense", False)])
def test_resolve_variant(variant, ok):
    if ok:
        assert runtime.resolve_variant(variant) in ("llvm_ad_rgb", "cuda_ad_rgb")
    else:
        with pytest.raises(RuntimeSetupError, match="not supported"):
            runtime.resolve_variant(variant)


def test_cuda_without_a_gpu_is_a_clear_error(tmp_path):
    if runtime._has_cuda():
        pytest.skip("this machine has a CUDA device")
    r = subprocess.run([sys.executable, "-m", "localshade", "--variant", "cuda_ad_rgb", "render",
                        "mitsuba_scenes/lambert_sphere.xml", "-o", str(tmp_path / "o.exr")],
                       capture_output=True, text=True, timeout=120,
                       cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    assert r.returncode == 2, r.stderr[-2000:]
    assert r.stderr.strip().startswith("localshade: variant cuda_ad_rgb needs a CUDA GPU")
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o.exr").exists()


def test_deferred_syntax_keeps_mitsubas_python_integrators_working():
    """runtime.init defers Mitsuba's @dr.syntax transformations: prb must still render, and equal
    the eager start-up's render (a subprocess each, since the variant is set once per process)."""
    code = ("import localshade, numpy as np; mi = localshade.init('llvm_ad_rgb'); import drjit as dr\n"
            "d = mi.cornell_box(); d['sensor']['film'].update(width=16, height=16); s = mi.load_dict(d)\n"
            "img = mi.render(s, integrator=mi.load_dict({'type': 'prb', 'max_depth': 3}), spp=2)\n"
            "print(float(np.sum(np.array(img, dtype=np.float64))), dr.syntax.__module__)")
    out = {}
    for eager in ("0", "1"):
        env = dict(os.environ, LOCALSHADE_EAGER_SYNTAX=eager)
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
        assert p.returncode == 0, p.stderr[-2000:]
        total, module = p.stdout.split()
        out[eager] = float(total)
        assert "localshade" not in module          # dr.syntax itself is restored after set_variant
    print(out)
    assert out["0"] > 0 and out["0"] == out["1"]
