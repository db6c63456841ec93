"""Shared fixtures: the Mitsuba variant, tiny scenes built in the test, the shared scenes folder."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import localshade

ROOT = Path(__file__).resolve().parents[1]

# references rendered by the tests (ladder, demo, check without --cache) go to a private cache,
# never the user's: one folder per test session, inherited by the CLI subprocesses
if "LOCALSHADE_CACHE" not in os.environ:
    import tempfile
    os.environ["LOCALSHADE_CACHE"] = tempfile.mkdtemp(prefix="localshade-test-cache-")
SHARED_SCENES = Path(os.environ.get("LOCALSHADE_SHARED_SCENES", ROOT.parent / "shared" / "scenes"))


@pytest.fixture(scope="session")
def mi():
    return localshade.init("llvm_ad_rgb")


@pytest.fixture
def shared_scenes():
    if not SHARED_SCENES.is_dir():
        pytest.skip(f"third-party scenes not found at {SHARED_SCENES} (set LOCALSHADE_SHARED_SCENES)")
    return SHARED_SCENES


def ortho_sensor(mi, size=32, *, origin=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0), scale=1.2):
    """An orthographic camera looking down -z at pixel centres (stratified, no jitter)."""
    T = mi.ScalarTransform4f
    return {"type": "orthographic",
            "to_world": T().look_at(origin=list(origin), target=list(target), up=list(up)) @ T().scale([scale, scale, 1]),
            "film": {"type": "hdrfilm", "width": size, "height": size, "rfilter": {"type": "box"}},
            "sampler": {"type": "stratified", "sample_count": 1, "jitter": False}}


def persp_sensor(mi, size=32, *, origin=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0), fov=40):
    T = mi.ScalarTransform4f
    return {"type": "perspective", "fov": fov,
            "to_world": T().look_at(origin=list(origin), target=list(target), up=list(up)),
            "film": {"type": "hdrfilm", "width": size, "height": size, "rfilter": {"type": "box"}},
            "sampler": {"type": "stratified", "sample_count": 1, "jitter": False}}


def uv_sphere_mesh(mi, segments, *, bsdf=None, name="ball", radius=1.0, center=(0, 0, 0)):
    """A Mitsuba mesh of localshade's UV sphere (for flat/Gouraud tests)."""
    from localshade.scene.tessellation import uv_sphere
    pos, faces, nrm = uv_sphere(segments)
    pos = pos * radius + np.array(center)
    props = mi.Properties()
    if bsdf is not None:
        props["bsdf"] = mi.load_dict(bsdf)
    m = mi.Mesh(name, len(pos), len(faces), props=props, has_vertex_normals=True)
    p = mi.traverse(m)
    p["vertex_positions"] = mi.Float(pos.astype(np.float32).reshape(-1))
    p["faces"] = mi.UInt32(faces.astype(np.uint32).reshape(-1))
    p["vertex_normals"] = mi.Float(nrm.astype(np.float32).reshape(-1))
    p.update()
    m.set_id(name)
    return m, pos, faces


def interrupt_cli(args, cwd, delay: float, *, timeout: float = 180):
    """Run ``python -m localshade ARGS`` in ``cwd``, send it SIGINT after ``delay`` seconds;
    return (exit status, stderr).  (Tests import it: ``from conftest import interrupt_cli``.)"""
    p = subprocess.Popen([sys.executable, "-m", "localshade", *args], cwd=cwd, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    p.send_signal(signal.SIGINT)
    try:
        _, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        raise
    return p.returncode, err
