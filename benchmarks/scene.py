"""The benchmark scene, built in Python: a bumpy tessellated blob on a ground plane, k point lights.

==============  =================================================================================
blob            UV sphere of radius 1 with a radial bump ``1 + 0.08 sin(5θ) cos(7φ)``, smooth
                (area-weighted) vertex normals, ``triangles`` faces (≈, the grid is rounded);
                ``roughplastic`` (α = 0.2 → local Phong n = 48, Ks = F0(1.49) ≈ 0.039)
ground          a 12 × 12 ``rectangle`` at y = −1.1, ``diffuse`` 0.6
lights          ``lights`` point lights on a ring above the blob (radius 4, heights 2.5 … 4.5),
                total intensity 60 W/sr shared equally, so the image brightness does not change
                with their number
camera          perspective, 40° horizontal field of view, box filter, ``independent`` sampler
==============  =================================================================================

The mesh is written as a PLY file into a temporary folder (``mi.Mesh.write_ply``) that lives as
long as the returned :class:`BenchScene`; the scene is a plain ``mi.load_dict`` dictionary, so it
goes through :func:`localshade.scene.loading.load_scene` like any other scene.
"""
from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass, field

import numpy as np

import localshade

TOTAL_INTENSITY = 60.0


def blob_mesh(triangles: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions float32 (V,3), faces uint32 (F,3), unit vertex normals float32 (V,3)).

    A ``rows × 2·rows`` latitude/longitude grid gives ``4·rows²`` triangles (the poles keep
    their degenerate quads' triangles, which the renderer never hits).
    """
    rows = max(2, int(round(math.sqrt(max(triangles, 16) / 4.0))))
    cols = 2 * rows
    theta = np.linspace(0.0, math.pi, rows + 1)
    phi = np.linspace(0.0, 2.0 * math.pi, cols + 1)[:-1]
    t, p = np.meshgrid(theta, phi, indexing="ij")
    r = 1.0 + 0.08 * np.sin(5.0 * t) * np.cos(7.0 * p)
    pos = np.stack([r * np.sin(t) * np.cos(p), r * np.cos(t), r * np.sin(t) * np.sin(p)], -1).reshape(-1, 3)
    idx = np.arange((rows + 1) * cols).reshape(rows + 1, cols)
    a, b = idx[:-1, :], idx[1:, :]
    c, d = np.roll(idx[1:, :], -1, axis=1), np.roll(idx[:-1, :], -1, axis=1)
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    v0, v1, v2 = (pos[faces[:, k]] for k in range(3))
    if np.sum(np.cross(v1 - v0, v2 - v0) * (v0 + v1 + v2)) < 0:   # make the winding outward
        faces = faces[:, [0, 2, 1]]
        v1, v2 = v2, v1
    cross = np.cross(v1 - v0, v2 - v0)
    nrm = np.zeros_like(pos)
    for k in range(3):
        np.add.at(nrm, faces[:, k], cross)
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    return pos.astype(np.float32), faces.astype(np.uint32), nrm.astype(np.float32)


def light_positions(count: int) -> list[tuple[float, float, float]]:
    """``count`` positions on a ring of radius 4 above the blob, heights varying 2.5 … 4.5."""
    out = []
    for i in range(count):
        a = 2.0 * math.pi * (i + 0.25) / count + 0.3
        out.append((4.0 * math.cos(a), 3.5 + math.sin(3.0 * a), 4.0 * math.sin(a) + 1.0))
    return out


@dataclass
class BenchScene:
    """A scene dictionary plus the temporary folder holding its mesh.

    The folder is deleted when this object is: keep it alive while ``scene`` is loaded.
    """

    scene: dict
    triangles: int
    lights: int
    resolution: tuple[int, int]
    spp: int
    _tmp: tempfile.TemporaryDirectory | None = field(default=None, repr=False)

    def describe(self) -> dict:
        return {"triangles": self.triangles, "ground_triangles": 2, "lights": self.lights,
                "light_type": "point", "resolution": f"{self.resolution[0]}x{self.resolution[1]}",
                "spp": self.spp, "bsdfs": {"blob": "roughplastic(alpha=0.2)", "ground": "diffuse(0.6)"},
                "filter": "box", "sampler": "independent"}


def build_scene(*, triangles: int = 100_000, lights: int = 4, resolution=(1024, 1024), spp: int = 1) -> BenchScene:
    """The benchmark scene (see the module notes) as a ``mi.load_dict`` dictionary."""
    mi = localshade.init()
    pos, faces, nrm = blob_mesh(triangles)
    mesh = mi.Mesh("blob", pos.shape[0], faces.shape[0], has_vertex_normals=True)
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(pos.ravel())
    params["faces"] = mi.UInt32(faces.ravel())
    params["vertex_normals"] = mi.Float(nrm.ravel())
    params.update()
    tmp = tempfile.TemporaryDirectory(prefix="localshade-bench-")
    ply = os.path.join(tmp.name, "blob.ply")
    mesh.write_ply(ply)
    w, h = int(resolution[0]), int(resolution[1])
    T = mi.ScalarTransform4f
    scene = {
        "type": "scene",
        "sensor": {"type": "perspective", "fov": 40.0, "fov_axis": "x",
                   "to_world": T().look_at(origin=[0.0, 1.5, 4.2], target=[0.0, -0.1, 0.0], up=[0.0, 1.0, 0.0]),
                   "film": {"type": "hdrfilm", "width": w, "height": h, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": int(spp)}},
        "blob": {"type": "ply", "filename": ply,
                 "bsdf": {"type": "roughplastic", "alpha": 0.2,
                          "diffuse_reflectance": {"type": "rgb", "value": [0.5, 0.3, 0.2]}}},
        "ground": {"type": "rectangle",
                   "to_world": T().translate([0.0, -1.1, 0.0]).rotate([1.0, 0.0, 0.0], -90.0).scale(6.0),
                   "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.6, 0.6, 0.6]}}},
    }
    each = TOTAL_INTENSITY / lights
    for i, p in enumerate(light_positions(lights)):
        scene[f"light{i}"] = {"type": "point", "position": list(p),
                              "intensity": {"type": "rgb", "value": [each, each * 0.95, each * 0.9]}}
    return BenchScene(scene=scene, triangles=int(faces.shape[0]), lights=lights, resolution=(w, h),
                      spp=int(spp), _tmp=tmp)


def _matrix(t) -> str:
    m = np.array(t.matrix, dtype=np.float64).reshape(4, 4)
    return " ".join(repr(float(x)) for x in m.ravel())


def write_xml(bench: BenchScene, folder: str, *, integrator: str | None = None, film: str = "") -> str:
    """Write ``bench`` as a Mitsuba XML file in ``folder`` (the mesh copied beside it); return its path.

    ``integrator`` is an XML fragment placed in the scene (e.g. Mitsuba's ``aov`` + ``direct``
    for the ``mitsuba`` executable) and ``film`` one placed in the film (e.g.
    ``<string name="component_format" value="float32"/>``).
    """
    import shutil
    s = bench.scene
    os.makedirs(folder, exist_ok=True)
    ply = os.path.join(folder, "blob.ply")
    shutil.copyfile(s["blob"]["filename"], ply)
    sen = s["sensor"]
    w, h = bench.resolution
    kd = s["blob"]["bsdf"]["diffuse_reflectance"]["value"]
    g = s["ground"]["bsdf"]["reflectance"]["value"]
    out = ['<scene version="3.0.0">', integrator or "",
           '  <sensor type="perspective">', f'    <float name="fov" value="{sen["fov"]}"/>',
           f'    <string name="fov_axis" value="{sen["fov_axis"]}"/>',
           f'    <transform name="to_world"><matrix value="{_matrix(sen["to_world"])}"/></transform>',
           f'    <film type="hdrfilm"><integer name="width" value="{w}"/><integer name="height" value="{h}"/>'
           f'<rfilter type="box"/>{film}</film>',
           f'    <sampler type="independent"><integer name="sample_count" value="{bench.spp}"/></sampler>',
           '  </sensor>',
           f'  <shape type="ply" id="blob"><string name="filename" value="{ply}"/>'
           f'<bsdf type="roughplastic"><float name="alpha" value="0.2"/>'
           f'<rgb name="diffuse_reflectance" value="{kd[0]}, {kd[1]}, {kd[2]}"/></bsdf></shape>',
           f'  <shape type="rectangle" id="ground"><transform name="to_world"><matrix value="{_matrix(s["ground"]["to_world"])}"/>'
           f'</transform><bsdf type="diffuse"><rgb name="reflectance" value="{g[0]}, {g[1]}, {g[2]}"/></bsdf></shape>']
    for k, v in s.items():
        if k.startswith("light"):
            p, c = v["position"], v["intensity"]["value"]
            out.append(f'  <emitter type="point" id="{k}"><point name="position" x="{p[0]}" y="{p[1]}" z="{p[2]}"/>'
                       f'<rgb name="intensity" value="{c[0]}, {c[1]}, {c[2]}"/></emitter>')
    out.append("</scene>")
    path = os.path.join(folder, "bench.xml")
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")
    return path
